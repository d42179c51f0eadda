"""The sensor kind ``bandlimited``: first-order low-pass filtered white noise (AR(1)).  C twin: ``sx_sensor.c``
(``SX_SENSOR_BANDLIMITED``).

n_{k+1},i = a n_k,i + sqrt(1 - a^2) (sigma_i g(seed, k+1, i)),  a = exp(-2 pi fc dt),
n_0,i = sigma_i g(seed, 0, i): stationary from the first sample, standard deviation sigma_i, lag-1
autocorrelation a (the exact discretisation of a first-order Gauss-Markov process of corner fc).
"""

from __future__ import annotations

import math
from typing import Any

from ._base import Errors, Field, Signal
from ._sensor import TWO_PI, Y_SIGNAL, gauss, sigma_of, white
from .linalg import Vec

NAME = "bandlimited"
C_ENUM = "SX_SENSOR_BANDLIMITED"
C_VALUE = 2
NSTATE = 1
FIELDS: tuple[Field, ...] = (Field("fc", 20.0, "corner frequency of the band-limited noise [Hz], "
                                               "0 < fc < 1/(2 dt)"),)
SIGNALS: tuple[Signal, ...] = (Y_SIGNAL,)
NOISY = True


def validate(s: Any, key: str, dt: float) -> Errors:
    """0 < fc < the Nyquist frequency 1/(2 dt) (the C check ``fc < 0.5 / dt``)."""
    if not (s.fc > 0 and s.fc < 0.5 / dt):
        return [([f"{key}.fc"], f"{key}.fc (corner frequency) must be > 0 and below the Nyquist frequency "
                  f"1/(2 dt) = {0.5 / dt:g} Hz, got {s.fc!r}")]
    return []


def coefficient(s: Any, dt: float) -> float:
    """a = exp(-2 pi fc dt), the lag-1 autocorrelation of the noise."""
    return math.exp(-TWO_PI * s.fc * dt)


def reset(s: Any, seed: int, nj: int, nx: int) -> Vec:
    """n_0, drawn stationary."""
    return white(s, seed, nj, nx, 0)


def output(s: Any, seed: int, nj: int, nx: int, state: Vec, k: int) -> Vec:
    """The noise of this sample: its state."""
    return list(state)


def commit(s: Any, seed: int, nj: int, nx: int, dt: float, state: Vec, k1: int) -> Vec:
    """n_k -> n_{k+1} (the advance stage)."""
    a = math.exp(-TWO_PI * s.fc * dt)
    b = math.sqrt(1.0 - a * a)
    return [a * state[i] + b * (sigma_of(s, nj, i) * gauss(seed, k1, i)) for i in range(nx)]
