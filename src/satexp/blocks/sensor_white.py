"""The sensor kind ``white``: zero-mean Gaussian white noise.  C twin: ``sx_sensor.c`` (``SX_SENSOR_WHITE``).

n_k,i = sigma_i g(seed, k, i), a pure function of (seed, k, i) (:func:`satexp.blocks._sensor.gauss`).
"""

from __future__ import annotations

from typing import Any

from ._base import Errors, Field, Signal
from ._sensor import Y_SIGNAL, white
from .linalg import Vec

NAME = "white"
C_ENUM = "SX_SENSOR_WHITE"
C_VALUE = 1
NSTATE = 0
FIELDS: tuple[Field, ...] = ()
SIGNALS: tuple[Signal, ...] = (Y_SIGNAL,)
NOISY = True


def validate(s: Any, key: str, dt: float) -> Errors:
    """No fields of its own (the sigmas are every kind's)."""
    return []


def reset(s: Any, seed: int, nj: int, nx: int) -> Vec:
    """Stateless."""
    return []


def output(s: Any, seed: int, nj: int, nx: int, state: Vec, k: int) -> Vec:
    """The noise of sample k."""
    return white(s, seed, nj, nx, k)


def commit(s: Any, seed: int, nj: int, nx: int, dt: float, state: Vec, k1: int) -> Vec:
    """Stateless."""
    return state
