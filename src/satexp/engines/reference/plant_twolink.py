"""Planar two-link arm of Sec. 4.4 in the form (4.1): the mirror of ``sx_plant_twolink.c``.

M(q) q'' + Vm(q, q') q' + tau_d = tau, G = 0, point masses at the link ends,
tau_d of (4.27); q'' by a Cholesky solve of the mass matrix.
"""

from __future__ import annotations

import math

from ...core.params import Params, TwoLink
from .linalg import Vec, chol_solve, mat_vec
from .rk4 import RhsError

labels = ("q1", "q2", "q1_dot", "q2_dot")


def M(p: TwoLink, q: Vec) -> Vec:
    """Inertia matrix M(q) [2x2] of the two-link arm, Sec. 4.4 (point masses at link ends)."""
    c2 = math.cos(q[1])
    a = p.m2 * p.l2 * p.l2
    b = p.m2 * p.l1 * p.l2
    m12 = a + b * c2
    return [(p.m1 + p.m2) * p.l1 * p.l1 + a + 2.0 * b * c2, m12, m12, a]


def Vm(p: TwoLink, q: Vec, qd: Vec) -> Vec:
    """Coriolis/centripetal matrix Vm(q, q') [2x2] with M' - 2Vm skew-symmetric (Property 3)."""
    s = p.m2 * p.l1 * p.l2 * math.sin(q[1])
    return [-s * qd[1], -s * (qd[0] + qd[1]), s * qd[0], 0.0]


def disturbance(p: TwoLink, t: float) -> Vec:
    """tau_d = [2 sin t, 2 cos t]^T, eq. (4.27)."""
    return [p.td_amp[0] * math.sin(p.td_omega * t), p.td_amp[1] * math.cos(p.td_omega * t)]


def init(p: Params) -> Vec:
    """Initial state [q1, q2, q1', q2']."""
    return [float(v) for v in p.x0[:4]]


def rhs(p: Params, t: float, x: Vec, u: Vec) -> Vec:
    """(4.1) with G = 0: q'' = M^{-1}(tau - Vm q' - tau_d)."""
    tl = p.twolink
    q, qd = x[0:2], x[2:4]
    vq = mat_vec(Vm(tl, q, qd), 2, 2, qd)
    td = disturbance(tl, t)
    qdd = chol_solve(2, M(tl, q), [u[0] - vq[0] - td[0], u[1] - vq[1] - td[1]])
    if qdd is None:
        raise RhsError("two-link mass matrix is not positive definite")
    return [qd[0], qd[1]] + qdd


def inverse(p: Params, t: float, ref: Vec) -> Vec:
    """tau = M(q_d) q_d'' + Vm(q_d, q_d') q_d' + tau_d(t)."""
    tl = p.twolink
    Ma = mat_vec(M(tl, ref[0:2]), 2, 2, ref[4:6])
    Vb = mat_vec(Vm(tl, ref[0:2], ref[2:4]), 2, 2, ref[2:4])
    td = disturbance(tl, t)
    return [Ma[0] + Vb[0] + td[0], Ma[1] + Vb[1] + td[1]]


affine = None


def lagrange(p: Params, x: Vec, a: Vec, b: Vec) -> Vec:
    """(4.5) with the known model, G = 0: fhat = M(q) a + Vm(q, q') b."""
    tl = p.twolink
    Ma = mat_vec(M(tl, x[0:2]), 2, 2, a)
    Vb = mat_vec(Vm(tl, x[0:2], x[2:4]), 2, 2, b)
    return [Ma[0] + Vb[0], Ma[1] + Vb[1]]
