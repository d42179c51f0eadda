"""What the actuator kinds share: the saturation (1.1) the others build on, the clip, the stateless defaults.

An actuator has parameters (the one ``actuator`` table, ``sx_actuator_params``)
and, per channel, a state of ``NSTATE`` floats.  Its output is a pure function
of the state, the time and the command (the output stage); the state changes
only in ``commit`` (the advance stage).
"""

from __future__ import annotations

from typing import Any

from .linalg import Vec


def saturate(a: Any, u: float) -> float:
    """tau = sat(u), eq. (1.1): tau_max for u >= tau_max/m, tau_min for u <= tau_min/m, m u between."""
    if u >= a.tau_max / a.slope:
        return a.tau_max
    if u <= a.tau_min / a.slope:
        return a.tau_min
    return a.slope * u


def clip(a: Any, v: float) -> float:
    """v limited to [tau_min, tau_max]."""
    if v >= a.tau_max:
        return a.tau_max
    if v <= a.tau_min:
        return a.tau_min
    return v


def reset_none(a: Any) -> Vec:
    """Initial state of one channel of a stateless actuator: none."""
    return []


def commit_none(a: Any, state: Vec, t: float, u: float, tau: float) -> Vec:
    """New state of a stateless actuator: unchanged (``commit = NULL`` in C)."""
    return state


def delta(tau: float, u: float) -> float:
    """Control the actuator cannot deliver, delta = tau - u, eq. (1.2)."""
    return tau - u
