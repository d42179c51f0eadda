"""The output of one engine run (:class:`SimResult`) and the divergence message both engines share."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .params import Params


@dataclass
class SimResult:
    """Output of one engine run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times k*dt of the samples computed (n <= planned samples).
    signals : dict of str to ndarray
        Every signal of :func:`satexp.core.signals.catalogue`, shape (n,) for width 1 else (n, width).
    status : str
        ``"ok"``, ``"diverged"``, or ``"interrupted"`` (python engine, Ctrl-C).
    message : str
        Empty, or what went wrong and when.
    engine : str
        ``"c"`` or ``"python"``.
    weights_final : dict of str to ndarray
        Final W (and WF).
    """

    t: np.ndarray
    signals: dict[str, np.ndarray]
    status: str = "ok"
    message: str = ""
    engine: str = "c"
    weights_final: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n(self) -> int:
        """Number of samples computed."""
        return int(self.t.shape[0])


def divergence_message(p: Params, n_done: int, state: np.ndarray) -> str:
    """One line: when the run diverged and the plant state at that moment."""
    t = n_done * p.dt
    x = np.array2string(state[: p.ny], precision=4, separator=", ")
    extra = ""
    if p.nfast:
        extra = ", zeta = " + np.array2string(state[p.ny : p.ny + p.nfast], precision=4, separator=", ")
    return f"diverged at t = {t:.3f} s (bound {p.bound:g}): x = {x}{extra}"
