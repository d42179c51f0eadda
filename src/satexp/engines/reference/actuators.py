"""The actuator block: the mirror of ``sx_actuator.c``.

An actuator has parameters and, per channel, a state of ``nstate`` floats.
Its output is a pure function of the state, the time and the command (the
output stage); the state changes only in ``commit`` (the advance stage).
"""

from __future__ import annotations

from ...core.params import Actuator
from .linalg import Vec


class Saturation:
    """Ideal saturation (1.1): tau_max for u >= tau_max/m, tau_min for u <= tau_min/m, m u between."""

    nstate = 0

    @staticmethod
    def reset(a: Actuator) -> Vec:
        """Initial state of one channel."""
        return []

    @staticmethod
    def output(a: Actuator, state: Vec, t: float, u: float) -> float:
        """tau = sat(u), eq. (1.1)."""
        if u >= a.tau_max / a.slope:
            return a.tau_max
        if u <= a.tau_min / a.slope:
            return a.tau_min
        return a.slope * u

    @staticmethod
    def commit(a: Actuator, state: Vec, t: float, u: float, tau: float) -> Vec:
        """New state after a sample with command u and output tau (stateless: unchanged)."""
        return state


def delta(tau: float, u: float) -> float:
    """Control the actuator cannot deliver, delta = tau - u, eq. (1.2)."""
    return tau - u
