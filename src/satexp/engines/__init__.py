"""The two engines behind one entry point.

* :mod:`satexp.engines.cbinding` -- the C core through its cffi binding ``satexp._sx``;
* :mod:`satexp.engines.reference` -- the numpy reference.

:func:`simulate` is the one entry point both engines share::

    result = simulate(params, weights, engine="c")       # C core
    result = simulate(params, weights, engine="python")  # numpy reference
"""

from __future__ import annotations

from ..core.params import Params
from ..core.result import SimResult
from ..core.trajectory import reference_rows
from ..core.weights import Weights
from .cbinding import CoreError, CoreSim, available

__all__ = ["ENGINES", "CoreError", "CoreSim", "available", "simulate"]

ENGINES = ("c", "python")


def simulate(p: Params, w: Weights, engine: str = "c") -> SimResult:
    """Simulate one closed loop over its whole horizon.

    Parameters
    ----------
    p : Params
        The case.
    w : Weights
        From :func:`satexp.core.weights.weights_for` -- the same arrays for both engines.
    engine : {"c", "python"}
        The C core or the numpy reference (:mod:`satexp.engines.reference`).

    Returns
    -------
    SimResult
        Every signal of :func:`satexp.core.signals.catalogue`; on divergence the
        samples computed so far, ``status="diverged"`` and a message.
    """
    if engine not in ENGINES:
        raise ValueError(f"unknown engine {engine!r}; expected one of {ENGINES}")
    p.ensure_valid()  # a validated Params is not checked again; one built by hand is (one-line ParamError)
    ref = reference_rows(p)
    if engine == "c":
        return CoreSim(p, w).run(ref)
    if engine == "python":
        from .reference import simulate_reference

        return simulate_reference(p, w, ref)
    raise ValueError(f"unknown engine {engine!r}; expected one of {ENGINES}")
