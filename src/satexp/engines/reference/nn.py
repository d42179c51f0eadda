"""The two-layer NN (2.6) and its tuning law, and the NN compensator: the mirror of ``sx_nn.c``."""

from __future__ import annotations

import math

from ...blocks.linalg import Vec, mat_tvec


def sigma(V: Vec, v0: Vec, n_in: int, L: int, x: Vec) -> Vec:
    """Hidden layer with bias entry, sigma = [1, s(V^T x + v0)], eq. (2.6), Definition 3."""
    out = [1.0]
    for i in range(L):
        z = v0[i]
        for j in range(n_in):
            z += V[j * L + i] * x[j]
        out.append(logistic(z))
    return out


def logistic(z: float) -> float:
    """1 / (1 + exp(-z)) as C computes it: where exp overflows to inf, the result is 0."""
    try:
        return 1.0 / (1.0 + math.exp(-z))
    except OverflowError:
        return 0.0


def nn_output(W: Vec, L: int, m: int, s: Vec) -> Vec:
    """NN output W^T sigma, eqs. (2.6), (3.13), (4.11), (6.20)."""
    return mat_tvec(W, L + 1, m, s)


def tuning_wdot(W: Vec, L: int, m: int, s: Vec, a: Vec, c: float) -> Vec:
    """Common form of the tuning laws, W' = sigma a^T - c W.

    (3.18): a = S g r, c = k S |r|;  (4.15)/(6.23): a = -S r, c = k S ||r||;
    (6.35): a = Gamma zeta^T B_F / eps, c = h Gamma ||zeta|| / eps.
    """
    return [s[i] * a[k] - c * W[i * m + k] for i in range(L + 1) for k in range(m)]


def tuning_rk4(W: Vec, L: int, m: int, s: Vec, a: Vec, c: float, h: float) -> Vec:
    """One RK4 step of :func:`tuning_wdot` with sigma, a, c held over the step.

    The law is then linear with constant coefficients, and the four RK4 stages
    collapse exactly to W + h P(ch) W',  P(z) = 1 - z/2 + z^2/6 - z^3/24.
    (Check: k2 = k1 (1 - z/2), k3 = k1 (1 - z/2 + z^2/4),
    k4 = k1 (1 - z + z^2/2 - z^3/4), (k1 + 2k2 + 2k3 + k4)/6 = k1 P(z).)
    """
    z = c * h
    hP = h * (1.0 - z / 2.0 + z * z / 6.0 - z * z * z / 24.0)
    wd = tuning_wdot(W, L, m, s, a, c)
    return [W[i] + hP * wd[i] for i in range(len(W))]


def comp_output(on: bool, V: Vec, v0: Vec, n_in: int, L: int, m: int, W: Vec, xnn: Vec) -> tuple[Vec, Vec]:
    """The NN compensator (3.11)/(4.10)/(6.19): (sigma, phi_hat = W^T sigma); zeros when off."""
    if not on:
        return [], [0.0] * m
    s = sigma(V, v0, n_in, L, xnn)
    return s, nn_output(W, L, m, s)
