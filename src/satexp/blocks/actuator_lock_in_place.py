"""(1.1) until t_fail, then stuck at the last output (Sec. 7.2, Tao et al.).  C twin: ``sx_actuator.c`` (``SX_ACT_LOCK_IN_PLACE``)."""

from __future__ import annotations

import math
from typing import Any

from ._actuator import saturate
from ._base import Errors, Field
from .linalg import Vec

NAME = "lock_in_place"
C_ENUM = "SX_ACT_LOCK_IN_PLACE"
C_VALUE = 5
NSTATE = 1
FIELDS: tuple[Field, ...] = (Field("t_fail", 1e9, "lock-in-place failure time t_f [s]; inf: never", infinite_ok=True),)


def validate(a: Any, key: str) -> Errors:
    """t_fail a number."""
    if math.isnan(a.t_fail):
        return [([f"{key}.t_fail"], f"{key}.t_fail must be a number")]
    return []


def reset(a: Any) -> Vec:
    """Last output 0."""
    return [0.0]


def output(a: Any, state: Vec, t: float, u: float) -> float:
    """sat(u) before t_f, the held value from t_f on."""
    return state[0] if t >= a.t_fail else saturate(a, u)


def commit(a: Any, state: Vec, t: float, u: float, tau: float) -> Vec:
    """Keep the output while working."""
    return [tau] if t < a.t_fail else state
