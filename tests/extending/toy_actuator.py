"""The toy actuator of docs/extending.md, the ONE Python file it needs (satexp/blocks/actuator_quantizer.py).

A quantizer, tau = q round(u / q) clipped to [tau_min, tau_max].  C's round()
rounds half away from zero and keeps the sign of zero; Python's round() rounds
half to even and returns an int (so round(-0.3) * q is +0.0): the port uses
:func:`c_round`, and only a byte comparison of the two engines tells them apart.
"""

from __future__ import annotations

import math
from typing import Any

from ._actuator import commit_none, reset_none
from ._base import Errors, Field
from .linalg import Vec

NAME = "quantizer"
C_ENUM = "SX_ACT_QUANTIZER"
C_VALUE = 6
NSTATE = 0
FIELDS: tuple[Field, ...] = (Field("quantum", 0.25, "quantization step q > 0 (toy actuator, docs/extending.md)"),)


def validate(a: Any, key: str) -> Errors:
    """q > 0 and finite (the C check)."""
    if not (math.isfinite(a.quantum) and a.quantum > 0):
        return [([f"{key}.quantum"], f"{key}.quantum (quantization step) must be > 0, got {a.quantum!r}")]
    return []


def c_round(x: float) -> float:
    """C99 round(): half away from zero, -0.0 kept (not Python's round)."""
    if not math.isfinite(x):
        return x
    t = float(math.trunc(x))
    if abs(x - t) >= 0.5:
        t += math.copysign(1.0, x)
    return math.copysign(t, x)


reset = reset_none
commit = commit_none


def output(a: Any, state: Vec, t: float, u: float) -> float:
    """tau = clip(q round(u / q))."""
    v = a.quantum * c_round(u / a.quantum)
    if v >= a.tau_max:
        return a.tau_max
    if v <= a.tau_min:
        return a.tau_min
    return v
