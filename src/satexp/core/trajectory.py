"""Reference command subsystem (Figs. 5.4, 5.8): desired y_d, y_d', y_d''.

The reference is sampled once, as columns shared by both engines, so the C
core and the numpy reference see the very same numbers.  A row is
``[yd_1..yd_nj, yd'_1..yd'_nj, yd''_1..yd''_nj]``.
"""

from __future__ import annotations

import numpy as np

from .params import Params, Reference


def sample_times(p: Params) -> np.ndarray:
    """Sample instants t_k = k dt, k = 0..n_samples-1 (computed as k*dt, not summed)."""
    return np.arange(p.n_samples, dtype=np.float64) * p.dt


def bangbang(t: np.ndarray, theta_f: float, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest bang-bang profile out to ``theta_f`` in ``T`` and back, repeated.

    +a for T/2 then -a for T/2 with a = 4 theta_f / T^2; the return leg is the
    mirror image; period 2T.  Sec. 6.6.2 gives no profile: this is our
    assumption (docs/fidelity.md).

    Parameters
    ----------
    t : ndarray
        Times [s].
    theta_f : float
        Travel [rad].
    T : float
        Duration of one leg [s].

    Returns
    -------
    y, yd, ydd : ndarray
        Position, velocity, acceleration.
    """
    a = 4.0 * theta_f / T**2
    tau = np.mod(t, 2.0 * T)
    back = tau >= T
    s = np.where(back, tau - T, tau)
    first = s < T / 2.0
    y = np.where(first, 0.5 * a * s**2, theta_f - 0.5 * a * (T - s) ** 2)
    yd = np.where(first, a * s, a * (T - s))
    ydd = np.where(first, a, -a)
    y = np.where(back, theta_f - y, y)
    yd = np.where(back, -yd, yd)
    ydd = np.where(back, -ydd, ydd)
    return y, yd, ydd


def reference_rows(p: Params, t: np.ndarray | None = None) -> np.ndarray:
    """Reference rows for every sample.

    Parameters
    ----------
    p : Params
    t : ndarray, optional
        Times; default :func:`sample_times`.

    Returns
    -------
    ndarray, shape (n, 3*nj), C-contiguous float64
    """
    if t is None:
        t = sample_times(p)
    ref: Reference = p.reference
    nj = p.nj
    out = np.empty((t.shape[0], 3 * nj))
    for j in range(nj):
        if ref.kind == "sine":
            A, ph, w = ref.amp[j], ref.phase[j], ref.omega
            s, c = np.sin(w * t + ph), np.cos(w * t + ph)
            out[:, j] = A * s
            out[:, nj + j] = A * w * c
            out[:, 2 * nj + j] = -A * w * w * s
        elif ref.kind == "step":  # setpoint yd = amp_j for t >= 0 (Sec. 1.2's step response)
            out[:, j] = ref.amp[j]
            out[:, nj + j] = 0.0
            out[:, 2 * nj + j] = 0.0
        elif ref.kind == "bangbang":
            y, yd, ydd = bangbang(t, ref.theta_f, ref.T)
            out[:, j], out[:, nj + j], out[:, 2 * nj + j] = y, yd, ydd
        else:
            raise ValueError(f"unknown reference kind {ref.kind!r}")
    return np.ascontiguousarray(out)
