"""The flexible link as the coupled arm (6.45): the mirror of ``sx_plant_flexible_arm.c``.

M q'' + D q' + K q = B tau, q = [q_r, q_f1, q_f2], one input (the saturated
joint torque).  State [q_r, q_r', q_f1, q_f2, q_f1', q_f2'].  The controller
measures q, q' and forms eps^2 zeta = q_f, zeta1 = zeta - zeta_bar,
zeta2 = q_f'/eps (Sec. 6.2); its models are the reduced model's (Flexible).
"""

from __future__ import annotations

from ...core.params import Params
from . import plant_flexible
from .linalg import Vec, chol_solve
from .rk4 import RhsError

labels = ("q_r", "q_r_dot", "q_f1", "q_f2", "q_f1_dot", "q_f2_dot")
fast_in = 0
"""The fast torque shares joint 0's actuator with the slow torque: tau = sat(u_bar + u_F)."""


def init(p: Params) -> Vec:
    """Initial state [q_r, q_r', q_f0, q_f_dot0]."""
    a = p.flexible_arm
    return [float(p.x0[0]), float(p.x0[1]), float(a.qf0[0]), float(a.qf0[1]),
            float(a.qf_dot0[0]), float(a.qf_dot0[1])]


def rhs(p: Params, t: float, x: Vec, u: Vec) -> Vec:
    """q'' = M^{-1} (B tau - D q' - K q), (6.45), by Cholesky."""
    a = p.flexible_arm
    q, qd = [x[0], x[2], x[3]], [x[1], x[4], x[5]]
    b = []
    for i in range(3):
        d, k = a.D[3 * i:3 * i + 3], a.K[3 * i:3 * i + 3]
        Dq = 0.0 + d[0] * qd[0] + d[1] * qd[1] + d[2] * qd[2]
        Kq = 0.0 + k[0] * q[0] + k[1] * q[1] + k[2] * q[2]
        b.append(a.B[i] * u[0] - Dq - Kq)
    qdd = chol_solve(3, [float(v) for v in a.M], b)
    if qdd is None:
        raise RhsError("flexible-arm mass matrix is not positive definite")
    return [x[1], qdd[0], x[4], x[5], qdd[1], qdd[2]]


def inverse(p: Params, t: float, ref: Vec) -> Vec:
    """Rigid-body torque of (6.45) along the reference: M_rr q_d'' + D_rr q_d'."""
    return [p.flexible_arm.M[0] * ref[2] + p.flexible_arm.D[0] * ref[1]]


affine = plant_flexible.affine
lagrange = plant_flexible.lagrange


def fast(p: Params, x: Vec, zeta_bar: Vec) -> tuple[Vec, Vec, Vec]:
    """Sec. 6.2: eps^2 zeta = q_f, zeta1 = zeta - zeta_bar, zeta2 = q_f'/eps; and q_f, q_f'."""
    eps = p.flexible.eps
    e2 = eps * eps
    zeta = [x[2] / e2 - zeta_bar[0], x[3] / e2 - zeta_bar[1], x[4] / eps, x[5] / eps]
    return zeta, [x[2], x[3]], [x[4], x[5]]
