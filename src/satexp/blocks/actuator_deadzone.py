"""Dead zone then the limits (Sec. 3.4, 7.2; Tao and Kokotovic's form).  C twin: ``sx_actuator.c`` (``SX_ACT_DEADZONE``).

tau = m_r (u - b_r) above b_r, m_l (u - b_l) below b_l, 0 between, clipped to [tau_min, tau_max].
"""

from __future__ import annotations

from typing import Any

from ._actuator import clip, commit_none, reset_none
from ._base import Errors, Field
from .linalg import Vec

NAME = "deadzone"
C_ENUM = "SX_ACT_DEADZONE"
C_VALUE = 2
NSTATE = 0
FIELDS: tuple[Field, ...] = (
    Field("dz_right", 0.5, "dead zone breakpoint b_r (Sec. 3.4 names the nonlinearity; value a choice)"),
    Field("dz_left", -0.5, "dead zone breakpoint b_l"),
    Field("dz_slope_right", 1.0, "m_r"),
    Field("dz_slope_left", 1.0, "m_l"),
)


def validate(a: Any, key: str) -> Errors:
    """b_l <= b_r and positive slopes (the C check)."""
    errs: Errors = []
    if not a.dz_left <= a.dz_right:
        errs.append(([f"{key}.dz_left", f"{key}.dz_right"],
                     f"{key}.dz_left must be <= {key}.dz_right, got {a.dz_left!r} > {a.dz_right!r}"))
    for nm in ("dz_slope_right", "dz_slope_left"):
        if not getattr(a, nm) > 0:
            errs.append(([f"{key}.{nm}"], f"{key}.{nm} must be > 0, got {getattr(a, nm)!r}"))
    return errs


reset = reset_none
commit = commit_none


def output(a: Any, state: Vec, t: float, u: float) -> float:
    """tau = clip(D(u))."""
    if u >= a.dz_right:
        return clip(a, a.dz_slope_right * (u - a.dz_right))
    if u <= a.dz_left:
        return clip(a, a.dz_slope_left * (u - a.dz_left))
    return 0.0
