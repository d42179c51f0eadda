"""The plants' CasADi models, for the optimal-control floor (:mod:`satexp.optimize.floor`): a lookup.

Each plant's model lives in its own block module, ``satexp/blocks/plant_<name>.py``, as
``casadi_model(p)`` (:mod:`satexp.blocks._casadi`): the same right-hand side as that module's reference
``rhs``, in CasADi's symbolic algebra so that IPOPT gets exact derivatives.  This module finds it through
the block registry (:data:`satexp.blocks.PLANTS`) and adds the simulator's RK4 step around it.
``tests/test_optimize_models.py`` checks every model against the reference engine's ``rhs``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..blocks import PLANTS
from ..blocks._casadi import CasadiModel as Model
from ..core.params import Params

__all__ = ["FLOOR_PLANTS", "Model", "floor_plants", "model", "rk4_function", "simulate_inputs"]


def floor_plants() -> tuple[str, ...]:
    """The plants with a CasADi model (a ``casadi_model`` in their block module), in the registry's order."""
    return tuple(name for name, m in PLANTS.items() if callable(getattr(m, "casadi_model", None)))


FLOOR_PLANTS = floor_plants()
"""The plants ``satexp floor`` can solve for."""


def model(p: Params) -> Model:
    """The CasADi model of ``p``'s plant (its block module's ``casadi_model``).

    Parameters
    ----------
    p : Params

    Returns
    -------
    Model

    Raises
    ------
    ValueError
        A plant without a floor model.
    """
    make = getattr(PLANTS.get(p.plant), "casadi_model", None)
    if not callable(make):
        raise ValueError(f"no floor model for plant {p.plant!r} (floor plants: {', '.join(FLOOR_PLANTS)})")
    m: Model = make(p)
    return m


def rk4_function(m: Model, dt: float) -> Any:
    """One RK4 step of the simulator (``sx_rk4_step``): ``F(x, u, t) -> x+``, u held, stages at t, t+h/2, t+h.

    Parameters
    ----------
    m : Model
    dt : float

    Returns
    -------
    casadi.Function
    """
    import casadi as ca

    x = ca.SX.sym("x", m.nx)
    u = ca.SX.sym("u", m.nu)
    t = ca.SX.sym("t")
    h, h2 = dt, 0.5 * dt
    k1 = m.rhs(t, x, u)
    k2 = m.rhs(t + h2, x + h2 * k1, u)
    k3 = m.rhs(t + h2, x + h2 * k2, u)
    k4 = m.rhs(t + h, x + h * k3, u)
    xn = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("rk4", [x, u, t], [xn], ["x", "u", "t"], ["xn"])


def simulate_inputs(m: Model, dt: float, U: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    """The state sequence of the inputs ``U`` (N, nu) from ``x0``, one RK4 step per sample.

    Returns
    -------
    ndarray, shape (N + 1, nx)
    """
    import casadi as ca

    F = rk4_function(m, dt)
    N = U.shape[0]
    acc = F.mapaccum("sim", N, [0], [0])  # x accumulates; u, t per step
    t = np.arange(N, dtype=np.float64) * dt
    X = np.asarray(acc(ca.DM(m.x0 if x0 is None else x0), ca.DM(U.T), ca.DM(t.reshape(1, -1))))
    return np.vstack([(m.x0 if x0 is None else x0).reshape(1, -1), X.T])
