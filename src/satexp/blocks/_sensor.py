"""What the sensor kinds share: the counter-based Gaussian g(seed, k, i) and the sigma per state.

The Python twin of ``csrc/sx_sensor.c``, by the same integer and IEEE
operations: the splitmix64 finaliser on Python ints masked to 64 bits, two
53-bit uniforms ``(m + 0.5) 2^-53`` in (0, 1), and Box-Muller with
:func:`math.log`, :func:`math.sqrt` and :func:`math.cos` (the C library's libm,
not numpy's vectorised functions, which may differ in the last ulp).
"""

from __future__ import annotations

import math
from typing import Any

from ._base import Signal

MASK = (1 << 64) - 1
STREAM = 0x6E6F697365  # "noise": the fixed stream constant of sx_sensor.c (SX_NOISE_STREAM)
TWO_PI = 6.283185307179586
_INV53 = 1.0 / 9007199254740992.0  # 2^-53


def mix64(z: int) -> int:
    """The splitmix64 finaliser on a 64-bit word (``mix64`` of ``sx_sensor.c``)."""
    z = (z + 0x9E3779B97F4A7C15) & MASK
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK
    return z ^ (z >> 31)


def _unit(h: int) -> float:
    return (float(h >> 11) + 0.5) * _INV53


def gauss(seed: int, k: int, i: int) -> float:
    """The standard normal draw of sample ``k``, component ``i`` of the stream ``seed`` (``sx_sensor_gauss``).

    Parameters
    ----------
    seed : int
        The noise stream (a C ``long long``: taken modulo 2^64 as C's cast does).
    k : int
        Sample index (>= 0).
    i : int
        Component (plant state) index.

    Returns
    -------
    float
        ``sqrt(-2 log u1) cos(2 pi u2)``, bit for bit the C value.
    """
    b = mix64(mix64((seed & MASK) ^ STREAM) ^ (k & MASK))
    u1 = _unit(mix64(b ^ ((2 * i) & MASK)))
    u2 = _unit(mix64(b ^ ((2 * i + 1) & MASK)))
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


def sigma_of(s: Any, nj: int, i: int) -> float:
    """Standard deviation of plant state ``i``: ``sigma_q`` (q), ``sigma_qdot`` (q'), ``sigma_fast`` (beyond)."""
    return float(s.sigma_q if i < nj else (s.sigma_qdot if i < 2 * nj else s.sigma_fast))


def white(s: Any, seed: int, nj: int, nx: int, k: int) -> list[float]:
    """n_k,i = sigma_i g(seed, k, i) for every plant state."""
    return [sigma_of(s, nj, i) * gauss(seed, k, i) for i in range(nx)]


Y_SIGNAL = Signal("y", "sensor", (), "rad, rad/s",
                  "measured state y = x + n_k that the controller side reads (the sensor block, "
                  "issue 15 item 4; one column per plant state)")
"""The signal both noisy kinds add (its labels are ``y_<state label>`` of the plant, width nx)."""
