"""(1.1) then a backlash (play) of total width 2c.  C twin: ``sx_actuator.c`` (``SX_ACT_BACKLASH``).

tau = max(s - c, min(s + c, tau_prev)), s = sat(u); state: its last output.
"""

from __future__ import annotations

from typing import Any

from ._actuator import saturate
from ._base import Errors, Field
from .linalg import Vec

NAME = "backlash"
C_ENUM = "SX_ACT_BACKLASH"
C_VALUE = 3
NSTATE = 1
FIELDS: tuple[Field, ...] = (Field("backlash", 0.0, "total backlash width 2c"),)


def validate(a: Any, key: str) -> Errors:
    """Width >= 0."""
    if not a.backlash >= 0:
        return [([f"{key}.backlash"], f"{key}.backlash (width) must be >= 0, got {a.backlash!r}")]
    return []


def reset(a: Any) -> Vec:
    """tau_prev = 0."""
    return [0.0]


def output(a: Any, state: Vec, t: float, u: float) -> float:
    """The play operator on s = sat(u)."""
    s = saturate(a, u)
    c = 0.5 * a.backlash
    hi, lo = s + c, s - c
    y = state[0] if state[0] < hi else hi
    return y if y > lo else lo


def commit(a: Any, state: Vec, t: float, u: float, tau: float) -> Vec:
    """Keep the output."""
    return [tau]
