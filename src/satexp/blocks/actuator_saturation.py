"""Ideal saturation (1.1): limits tau_min < tau_max, slope m.  C twin: ``sx_actuator.c`` (``SX_ACT_SATURATION``)."""

from __future__ import annotations

from typing import Any

from ._actuator import commit_none, reset_none, saturate
from ._base import Errors, Field
from .linalg import Vec

NAME = "saturation"
C_ENUM = "SX_ACT_SATURATION"
C_VALUE = 1
NSTATE = 0
"""State doubles per channel (``sx_actuator_ops.nstate``), checked against ``sx_actuator_nstate`` at import."""
FIELDS: tuple[Field, ...] = ()
"""Its own fields of the ``actuator`` table (the limits and slope are every kind's)."""


def validate(a: Any, key: str) -> Errors:
    """Checks of its own fields: none beyond the limits every kind has."""
    return []


reset = reset_none
commit = commit_none


def output(a: Any, state: Vec, t: float, u: float) -> float:
    """tau = sat(u), eq. (1.1)."""
    return saturate(a, u)
