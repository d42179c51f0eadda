"""Planar two-link arm of Sec. 4.4 in the form (4.1): parameters, metadata and reference ops.

M(q) q'' + Vm(q, q') q' + tau_d = tau, G = 0, point masses at the link ends,
tau_d of (4.27); q'' by a Cholesky solve of the mass matrix.
C twin: ``csrc/sx_plant_twolink.c`` (``SX_PLANT_TWOLINK``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ._base import Errors, PlantParams, Signal, length
from .linalg import RhsError, Vec, chol_solve, mat_vec

NAME = "twolink"
C_ENUM = "SX_PLANT_TWOLINK"
C_VALUE = 2
LABELS = (("q1", "rad"), ("q2", "rad"), ("q1_dot", "rad/s"), ("q2_dot", "rad/s"))
"""State names (``sx_plant_ops.labels``) with their units."""
SIGNALS: tuple[Signal, ...] = ()
BASE: dict[str, Any] = {
    "t_final": 20.0,
    "actuator": {"kind": "saturation", "tau_max": 10.0, "tau_min": -10.0, "slope": 1.0},  # (4.26)
    "reference": {"kind": "sine", "amp": [1.0, 1.0], "omega": 1.0, "phase": [0.0, math.pi / 2]},
    "x0": [0.0, 0.0, 0.0, 0.0],
    "controller": {"law": "lagrange", "Kv": [500.0, 500.0], "lam": [10.0, 10.0], "fhat": False},  # Sec. 4.4
    "nn": {"n_hidden": 40, "S": 2.0, "k": 0.002},  # (4.28)
}
"""The text's case on this plant: overrides of the :class:`~satexp.core.params.Params` defaults (Sec. 4.4)."""


@dataclass
class TwoLink(PlantParams):
    """Planar two-link arm of Sec. 4.4 (4.25), point masses at the link ends; disturbance (4.27)."""

    NJ: ClassVar[int] = 2
    NX: ClassVar[int] = 4
    NU: ClassVar[int] = 2
    NFAST: ClassVar[int] = 0
    MODELS: ClassVar[tuple[str, ...]] = ("lagrange",)

    m1: float = 1.8  # (4.25)
    m2: float = 2.0  # (4.25)
    l1: float = 1.0  # (4.25)
    l2: float = 1.0  # (4.25)
    td_amp: list[float] = field(default_factory=lambda: [2.0, 2.0])  # (4.27)
    td_omega: float = 1.0  # (4.27)

    def validate(self, key: str) -> Errors:
        """Domain checks (the C core's plant check)."""
        errs: Errors = []
        for nm in ("m2", "l1", "l2"):
            if not getattr(self, nm) > 0:
                errs.append(([f"{key}.{nm}"], f"{key}.{nm} (4.25) must be > 0, got {getattr(self, nm)!r}"))
        if not self.m1 >= 0:
            errs.append(([f"{key}.m1"], f"{key}.m1 (4.25) must be >= 0, got {self.m1!r}"))
        errs += length(self.td_amp, 2, f"{key}.td_amp", "tau_d of (4.27)")
        return errs


TABLE = TwoLink
labels = tuple(n for n, _ in LABELS)
fast_in = 0
fast = None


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


def init(p: Any) -> Vec:
    """Initial state [q1, q2, q1', q2']."""
    return [float(v) for v in p.x0[:4]]


def rhs(p: Any, t: float, x: Vec, u: Vec) -> Vec:
    """(4.1) with G = 0: q'' = M^{-1}(tau - Vm q' - tau_d)."""
    tl = p.twolink
    q, qd = x[0:2], x[2:4]
    vq = mat_vec(Vm(tl, q, qd), 2, 2, qd)
    td = disturbance(tl, t)
    qdd = chol_solve(2, M(tl, q), [u[0] - vq[0] - td[0], u[1] - vq[1] - td[1]])
    if qdd is None:
        raise RhsError("two-link mass matrix is not positive definite")
    return [qd[0], qd[1]] + qdd


def inverse(p: Any, t: float, ref: Vec) -> Vec:
    """tau = M(q_d) q_d'' + Vm(q_d, q_d') q_d' + tau_d(t)."""
    tl = p.twolink
    Ma = mat_vec(M(tl, ref[0:2]), 2, 2, ref[4:6])
    Vb = mat_vec(Vm(tl, ref[0:2], ref[2:4]), 2, 2, ref[2:4])
    td = disturbance(tl, t)
    return [Ma[0] + Vb[0] + td[0], Ma[1] + Vb[1] + td[1]]


affine = None


def lagrange(p: Any, x: Vec, a: Vec, b: Vec) -> Vec:
    """(4.5) with the known model, G = 0: fhat = M(q) a + Vm(q, q') b."""
    tl = p.twolink
    Ma = mat_vec(M(tl, x[0:2]), 2, 2, a)
    Vb = mat_vec(Vm(tl, x[0:2], x[2:4]), 2, 2, b)
    return [Ma[0] + Vb[0], Ma[1] + Vb[1]]


def casadi_model(p: Any) -> Any:
    """The CasADi model of (4.1), (4.25) with the disturbance (4.27) as a function of t, for ``satexp floor``:
    x = [q1, q2, q1', q2'], u = [tau1, tau2] (:mod:`._casadi`)."""
    import casadi as ca
    import numpy as np

    from ._casadi import CasadiModel, vertcat

    tl = p.twolink
    a, b = tl.m2 * tl.l2 * tl.l2, tl.m2 * tl.l1 * tl.l2
    m11c = (tl.m1 + tl.m2) * tl.l1 * tl.l1 + a

    def rhs(t: Any, x: Any, u: Any) -> Any:  # (4.1) with G = 0, Sec. 4.4's M, Vm; tau_d (4.27)
        c2, s2 = ca.cos(x[1]), ca.sin(x[1])
        m11, m12, m22 = m11c + 2.0 * b * c2, a + b * c2, a
        s = b * s2
        qd1, qd2 = x[2], x[3]
        v1 = -s * qd2 * qd1 + -s * (qd1 + qd2) * qd2
        v2 = s * qd1 * qd1
        td1 = tl.td_amp[0] * ca.sin(tl.td_omega * t)
        td2 = tl.td_amp[1] * ca.cos(tl.td_omega * t)
        r1, r2 = u[0] - v1 - td1, u[1] - v2 - td2
        det = m11 * m22 - m12 * m12
        return vertcat(qd1, qd2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)

    return CasadiModel("twolink", 4, 2, 2, rhs, np.array(p.x0[:4], dtype=float), time_varying=True)
