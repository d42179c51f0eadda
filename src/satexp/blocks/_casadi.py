"""What a plant offers ``satexp floor``: its CasADi model (:class:`CasadiModel`).

A plant module may define ``casadi_model(p) -> CasadiModel``: the same right-hand side as its
reference ``rhs`` (the mirror of its C ops), written in CasADi's symbolic algebra so that IPOPT gets
exact derivatives.  :mod:`satexp.optimize.models` finds it through the registry
(:data:`satexp.blocks.PLANTS`); a plant without one has no floor.  CasADi and numpy are imported
inside ``casadi_model`` only: the blocks stay importable without them.  ``tests/test_optimize_models.py``
checks every model against the reference ``rhs`` at random states, inputs and times (to ~1e-12).

A model is the *optimised* part of the plant (``x`` its first ``nx`` states, or the states that the
position error depends on; ``u`` the inputs that reach them).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass
class CasadiModel:
    """A plant as the floor sees it.

    Attributes
    ----------
    plant : str
    nx, nu, nj : int
        States, inputs, position components (the first ``nj`` states).
    rhs : callable
        ``rhs(t, x, u)`` on CasADi symbols (or numbers) -> the state derivative (casadi).
    x0 : ndarray, shape (nx,)
        The simulator's initial state.
    time_varying : bool
        The right-hand side depends on t (the two-link disturbance (4.27)).
    """

    plant: str
    nx: int
    nu: int
    nj: int
    rhs: Any
    x0: Any
    time_varying: bool = False


def vertcat(*xs: Any) -> Any:
    """``casadi.vertcat`` (imported here, lazily)."""
    import casadi as ca

    return ca.vertcat(*xs)
