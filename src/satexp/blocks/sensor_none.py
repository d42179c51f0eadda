"""The sensor kind ``none`` (the default, the text): y = x, no operation.  C twin: ``sx_sensor.c`` (``SX_SENSOR_NONE``).

Every loop is bit-identical to one without a sensor: nothing is drawn, nothing is added.
"""

from __future__ import annotations

from typing import Any

from ._base import Errors, Field, Signal

NAME = "none"
C_ENUM = "SX_SENSOR_NONE"
C_VALUE = 0
NSTATE = 0
FIELDS: tuple[Field, ...] = ()
SIGNALS: tuple[Signal, ...] = ()
NOISY = False


def validate(s: Any, key: str, dt: float) -> Errors:
    """No fields of its own."""
    return []
