"""The flexible link of Ch. 6 as Appendix A simulates it: the mirror of ``sx_plant_flexible.c``.

State [q_r, q_r', zeta1 (2), zeta2 (2)], inputs [tau, tau_F]:
q_r'' = -d q_r' + g tau (flexibleR_dyn);  zeta' = (A_F zeta + B_F tau_F) / eps (6.8).
"""

from __future__ import annotations

from ...core.params import Params
from .linalg import Vec, mat_vec

labels = ("q_r", "q_r_dot", "zeta1_1", "zeta1_2", "zeta2_1", "zeta2_2")
fast_in = 1
"""The fast torque has its own input channel (Appendix A's flexibleF_dyn)."""


def init(p: Params) -> Vec:
    """Initial state [q_r, q_r', zeta0]."""
    return [float(p.x0[0]), float(p.x0[1])] + [float(v) for v in p.flexible.zeta0]


def rhs(p: Params, t: float, x: Vec, u: Vec) -> Vec:
    """Slow (6.6) with Appendix A's numbers, fast (6.8) in t = eps*eta."""
    q = p.flexible
    ie = 1.0 / q.eps
    Az = mat_vec(q.AF, 4, 4, x[2:6])
    return [x[1], -q.d * x[1] + q.g * u[0]] + [ie * (Az[i] + q.BF[i] * u[1]) for i in range(4)]


def inverse(p: Params, t: float, ref: Vec) -> Vec:
    """Slow torque tau = (q_d'' - f(q_d')) / g, f = -d q_d'."""
    return [(ref[2] - -p.flexible.d * ref[1]) / p.flexible.g]


def affine(p: Params, x: Vec) -> tuple[float, float]:
    """Appendix A's slow loop: (Fhat = -0.0091 q_r', g = 0.4541)."""
    return -p.flexible.d * x[1], p.flexible.g


def lagrange(p: Params, x: Vec, a: Vec, b: Vec) -> Vec:
    """(6.15) with F = G = 0: fhat = M_r a + D_r b, M_r = 1/g, D_r = d/g (6.11)."""
    Mr, Dr = 1.0 / p.flexible.g, p.flexible.d / p.flexible.g
    return [Mr * a[0] + Dr * b[0]]


def fast(p: Params, x: Vec, zeta_bar: Vec) -> tuple[Vec, Vec, Vec]:
    """zeta = x[2:6] (the plant's own); q_f = eps^2 (zeta1 + zeta_bar), q_f' = eps zeta2 (6.9)."""
    eps = p.flexible.eps
    e2 = eps * eps
    zeta = list(x[2:6])
    return zeta, [e2 * (zeta[i] + zeta_bar[i]) for i in range(2)], [eps * zeta[2 + i] for i in range(2)]
