"""The flexible link as the coupled arm (6.45): parameters, metadata and reference ops.

M q'' + D q' + K q = B tau, q = [q_r, q_f1, q_f2], one input (the saturated
joint torque).  State [q_r, q_r', q_f1, q_f2, q_f1', q_f2'].  The controller
measures q, q' and forms eps^2 zeta = q_f, zeta1 = zeta - zeta_bar,
zeta2 = q_f'/eps (Sec. 6.2); its models are the reduced model's (Flexible).
C twin: ``csrc/sx_plant_flexible_arm.c`` (``SX_PLANT_FLEXIBLE_ARM``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from . import plant_flexible
from ._base import Errors, PlantParams, Signal, length
from .linalg import RhsError, Vec, chol_solve

NAME = "flexible_arm"
C_ENUM = "SX_PLANT_FLEXIBLE_ARM"
C_VALUE = 4
LABELS = (("q_r", "rad"), ("q_r_dot", "rad/s"), ("q_f1", "1"), ("q_f2", "1"), ("q_f1_dot", "1/s"),
          ("q_f2_dot", "1/s"))
"""State names (``sx_plant_ops.labels``) with their units."""
SIGNALS: tuple[Signal, ...] = ()
BASE: dict[str, Any] | None = None
"""None: not a named base (its cases start from the flexible link's, ``base = "flexible"``)."""


M_645 = [2.2024, 0.0517, 0.0410, 0.0517, 0.0026, 0.0036, 0.0410, 0.0036, 0.0080]
"""(6.45): the mass matrix M of the flexible link, q = [q_r, q_f1, q_f2]."""
D_645 = [0.0200, 0.0013, 0.0027, 0.0013, 0.0001, 0.0002, 0.0027, 0.0002, 0.0004]
"""(6.45): the damping matrix D."""
K_645 = [0.0, 0.0, 0.0, 0.0, 14.0733, 0.0, 0.0, 0.0, 225.1734]
"""(6.45): the stiffness matrix K."""
B_645 = [1.0000, 0.0668, 0.1337]
"""(6.45): the input vector B."""


@dataclass
class FlexibleArm(PlantParams):
    """The flexible link as the coupled arm of Sec. 6.6: M q'' + D q' + K q = B tau (6.45), F = G = 0.

    q = [q_r, q_f1, q_f2]; the state is [q_r, q_r', q_f1, q_f2, q_f1', q_f2'] and the
    one input is the saturated joint torque.  The composite controller measures
    q and q' and forms zeta as Sec. 6.2 defines it (eps^2 zeta = q_f, zeta1 =
    zeta - zeta_bar, zeta2 = q_f'/eps); its models (the slow loop's and the fast
    loop's A_F, B_F, zeta_bar) are the reduced model's, from :class:`Flexible`.
    """

    NJ: ClassVar[int] = 1
    NX: ClassVar[int] = 6
    NU: ClassVar[int] = 1
    NFAST: ClassVar[int] = 4
    MODELS: ClassVar[tuple[str, ...]] = ("affine", "lagrange")
    USES: ClassVar[tuple[str, ...]] = ("flexible",)  # the controller's model of the plant

    M: list[float] = field(default_factory=lambda: list(M_645))  # (6.45)
    D: list[float] = field(default_factory=lambda: list(D_645))  # (6.45)
    K: list[float] = field(default_factory=lambda: list(K_645))  # (6.45)
    B: list[float] = field(default_factory=lambda: list(B_645))  # (6.45)
    qf0: list[float] = field(default_factory=lambda: [0.0, 0.0])  # initial q_f: at rest (docs/fidelity.md)
    qf_dot0: list[float] = field(default_factory=lambda: [0.0, 0.0])  # initial q_f'

    def validate(self, key: str) -> Errors:
        """Domain checks (the C core's plant check): M symmetric positive definite."""
        errs: Errors = []
        for name, n in (("M", 9), ("D", 9), ("K", 9), ("B", 3), ("qf0", 2), ("qf_dot0", 2)):
            errs += length(getattr(self, name), n, f"{key}.{name}", "coupled arm (6.45)")
        if errs:
            return errs
        M = self.M
        sym = M[1] == M[3] and M[2] == M[6] and M[5] == M[7]
        if not sym or _chol_fails(M):
            errs.append(([f"{key}.M"], f"{key}.M (mass matrix of (6.45)) must be symmetric positive definite"))
        return errs


def _chol_fails(M: list[float]) -> bool:
    """True unless the 3x3 M has a Cholesky factor: the test of the C core's ``sx_chol_solve``,
    through its op-for-op mirror (:func:`satexp.blocks.linalg.chol_solve`)."""
    return chol_solve(3, [float(v) for v in M], [0.0, 0.0, 0.0]) is None


TABLE = FlexibleArm
labels = tuple(n for n, _ in LABELS)


fast_in = 0
"""The fast torque shares joint 0's actuator with the slow torque: tau = sat(u_bar + u_F)."""


def init(p: Any) -> Vec:
    """Initial state [q_r, q_r', q_f0, q_f_dot0]."""
    a = p.flexible_arm
    return [float(p.x0[0]), float(p.x0[1]), float(a.qf0[0]), float(a.qf0[1]),
            float(a.qf_dot0[0]), float(a.qf_dot0[1])]


def rhs(p: Any, t: float, x: Vec, u: Vec) -> Vec:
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


def inverse(p: Any, t: float, ref: Vec) -> Vec:
    """Rigid-body torque of (6.45) along the reference: M_rr q_d'' + D_rr q_d'."""
    return [p.flexible_arm.M[0] * ref[2] + p.flexible_arm.D[0] * ref[1]]


affine = plant_flexible.affine
lagrange = plant_flexible.lagrange


def fast(p: Any, x: Vec, zeta_bar: Vec) -> tuple[Vec, Vec, Vec]:
    """Sec. 6.2: eps^2 zeta = q_f, zeta1 = zeta - zeta_bar, zeta2 = q_f'/eps; and q_f, q_f'."""
    eps = p.flexible.eps
    e2 = eps * eps
    zeta = [x[2] / e2 - zeta_bar[0], x[3] / e2 - zeta_bar[1], x[4] / eps, x[5] / eps]
    return zeta, [x[2], x[3]], [x[4], x[5]]


def casadi_model(p: Any) -> Any:
    """The CasADi model of (6.45) for ``satexp floor`` (:mod:`._casadi`): M q'' + D q' + K q = B tau,
    x = [q_r, q_r', q_f1, q_f2, q_f1', q_f2'], u = [tau] (the one joint torque)."""
    import casadi as ca
    import numpy as np

    from ._casadi import CasadiModel, vertcat

    fa = p.flexible_arm
    M = np.array(fa.M, dtype=float).reshape(3, 3)
    D = np.array(fa.D, dtype=float).reshape(3, 3)
    K = np.array(fa.K, dtype=float).reshape(3, 3)
    B = np.array(fa.B, dtype=float)
    Mi = np.linalg.inv(M)
    MiD, MiK, MiB = Mi @ D, Mi @ K, Mi @ B

    def rhs(t: Any, x: Any, u: Any) -> Any:  # (6.45)
        q = vertcat(x[0], x[2], x[3])
        qd = vertcat(x[1], x[4], x[5])
        qdd = ca.DM(MiB) * u[0] - ca.mtimes(ca.DM(MiD), qd) - ca.mtimes(ca.DM(MiK), q)
        return vertcat(x[1], qdd[0], x[4], x[5], qdd[1], qdd[2])

    x0 = np.array([p.x0[0], p.x0[1], *fa.qf0, *fa.qf_dot0], dtype=float)
    return CasadiModel("flexible_arm", 6, 1, 1, rhs, x0)
