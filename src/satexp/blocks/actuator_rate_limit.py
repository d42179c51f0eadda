"""(1.1) then a slew limit |tau_k - tau_{k-1}| <= rate (t_k - t_{k-1}).  C twin: ``sx_actuator.c`` (``SX_ACT_RATE_LIMIT``).

State [tau_prev, t_prev] = [0, 0].
"""

from __future__ import annotations

from typing import Any

from ._actuator import saturate
from ._base import Errors, Field
from .linalg import Vec

NAME = "rate_limit"
C_ENUM = "SX_ACT_RATE_LIMIT"
C_VALUE = 4
NSTATE = 2
FIELDS: tuple[Field, ...] = (Field("rate", 1e9, "slew limit [N m/s]"),)


def validate(a: Any, key: str) -> Errors:
    """rate > 0."""
    if not a.rate > 0:
        return [([f"{key}.rate"], f"{key}.rate (slew limit) must be > 0, got {a.rate!r}")]
    return []


def reset(a: Any) -> Vec:
    """At rest at t = 0."""
    return [0.0, 0.0]


def output(a: Any, state: Vec, t: float, u: float) -> float:
    """Slew-limited sat(u)."""
    s = saturate(a, u)
    step = a.rate * (t - state[1])
    d = s - state[0]
    if d > step:
        return state[0] + step
    if d < -step:
        return state[0] - step
    return s


def commit(a: Any, state: Vec, t: float, u: float, tau: float) -> Vec:
    """Keep the output and its time."""
    return [tau, t]
