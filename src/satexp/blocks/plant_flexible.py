"""The flexible link of Ch. 6 as Appendix A simulates it: parameters, metadata and reference ops.

State [q_r, q_r', zeta1 (2), zeta2 (2)], inputs [tau, tau_F]:
q_r'' = -d q_r' + g tau (flexibleR_dyn);  zeta' = (A_F zeta + B_F tau_F) / eps (6.8).
C twin: ``csrc/sx_plant_flexible.c`` (``SX_PLANT_FLEXIBLE``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from ._base import Errors, PlantParams, Signal, length
from .linalg import Vec, mat_vec

NAME = "flexible"
C_ENUM = "SX_PLANT_FLEXIBLE"
C_VALUE = 3
LABELS = (("q_r", "rad"), ("q_r_dot", "rad/s"), ("zeta1_1", "1"), ("zeta1_2", "1"), ("zeta2_1", "1"),
          ("zeta2_2", "1"))
"""State names (``sx_plant_ops.labels``) with their units."""
SIGNALS: tuple[Signal, ...] = ()
BASE: dict[str, Any] = {
    "t_final": 18.0,  # Appendix A tfinal
    "actuator": {"kind": "saturation", "tau_max": 2.5, "tau_min": -2.5, "slope": 1.0},  # (6.47)
    "controller": {"law": "brunovsky", "Kv": [12.0], "lam": [1.0, 1.0], "fhat": True},  # Sec. 6.6.1, Appendix A
    "nn": {"n_hidden": 10, "S": 35.0, "k": 0.6, "v0_range": (-20.0, 20.0)},  # (6.48), Sec. 6.6
    "fast": {"on": True, "KF": [-0.01085, 0.1223, 0.0047, 0.0474], "epsM": 0.01},  # Sec. 6.6.1, (6.49)
    "nnf": {"n_hidden": 20, "S": 0.001, "k": 1e-6, "v0_range": (-15.0, 16.0)},  # (6.49), Sec. 6.6
}
"""The text's case on this plant: overrides of the :class:`~satexp.core.params.Params` defaults (Sec. 6.6.1, Appendix A)."""


@dataclass
class Flexible(PlantParams):
    """Flexible link of Ch. 6 as Appendix A simulates it: slow (6.6) and fast (6.7) subsystems."""

    NJ: ClassVar[int] = 1
    NX: ClassVar[int] = 6
    NU: ClassVar[int] = 2
    NFAST: ClassVar[int] = 4
    MODELS: ClassVar[tuple[str, ...]] = ("affine", "lagrange")

    d: float = 0.0091  # Appendix A flexibleR_dyn: qdd = -0.0091 qd + 0.4541 tau
    g: float = 0.4541  # Appendix A g (= 1/M_rr of (6.45))
    eps: float = 0.26  # (6.46)
    AF: list[float] = field(
        default_factory=lambda: [0, 0, 1, 0, 0, 0, 0, 1, -2238.1, 13051, 0, 0, 815.7292, -6860.2, 0, 0]
    )  # Appendix A AF[4][4]
    BF: list[float] = field(default_factory=lambda: [0, 0, 3.249, 14.7183])  # Appendix A BF
    KffT_inv: list[float] = field(default_factory=lambda: [1.0511, 0, 0, 0.0657])  # Appendix A Kff_tilda_inv
    Hff_inv: list[float] = field(default_factory=lambda: [0.001386, 0.002637, 0.002637, 0.007235])  # Hff_bar_inv
    Vfr: list[float] = field(default_factory=lambda: [-0.042, 0.337])  # Appendix A VfrI_bar
    Bf: list[float] = field(default_factory=lambda: [3.2497, 14.7183])  # Appendix A Bf1_bar
    zeta0: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1, 0.1])  # Appendix A xF

    def validate(self, key: str) -> Errors:
        """Domain checks (the C core's plant check)."""
        errs: Errors = []
        if self.g == 0:
            errs.append(([f"{key}.g"], f"{key}.g (input gain of the slow subsystem) must be non-zero"))
        if not self.eps > 0:
            errs.append(([f"{key}.eps"], f"{key}.eps (6.46) must be > 0, got {self.eps!r}"))
        for name, n in (("AF", 16), ("BF", 4), ("KffT_inv", 4), ("Hff_inv", 4), ("Vfr", 2), ("Bf", 2), ("zeta0", 4)):
            errs += length(getattr(self, name), n, f"{key}.{name}", "flexible-link model, Appendix A")
        return errs


TABLE = Flexible
labels = tuple(n for n, _ in LABELS)


fast_in = 1
"""The fast torque has its own input channel (Appendix A's flexibleF_dyn)."""


def init(p: Any) -> Vec:
    """Initial state [q_r, q_r', zeta0]."""
    return [float(p.x0[0]), float(p.x0[1])] + [float(v) for v in p.flexible.zeta0]


def rhs(p: Any, t: float, x: Vec, u: Vec) -> Vec:
    """Slow (6.6) with Appendix A's numbers, fast (6.8) in t = eps*eta."""
    q = p.flexible
    ie = 1.0 / q.eps
    Az = mat_vec(q.AF, 4, 4, x[2:6])
    return [x[1], -q.d * x[1] + q.g * u[0]] + [ie * (Az[i] + q.BF[i] * u[1]) for i in range(4)]


def inverse(p: Any, t: float, ref: Vec) -> Vec:
    """Slow torque tau = (q_d'' - f(q_d')) / g, f = -d q_d'."""
    return [(ref[2] - -p.flexible.d * ref[1]) / p.flexible.g]


def affine(p: Any, x: Vec) -> tuple[float, float]:
    """Appendix A's slow loop: (Fhat = -0.0091 q_r', g = 0.4541)."""
    return -p.flexible.d * x[1], p.flexible.g


def lagrange(p: Any, x: Vec, a: Vec, b: Vec) -> Vec:
    """(6.15) with F = G = 0: fhat = M_r a + D_r b, M_r = 1/g, D_r = d/g (6.11)."""
    Mr, Dr = 1.0 / p.flexible.g, p.flexible.d / p.flexible.g
    return [Mr * a[0] + Dr * b[0]]


def fast(p: Any, x: Vec, zeta_bar: Vec) -> tuple[Vec, Vec, Vec]:
    """zeta = x[2:6] (the plant's own); q_f = eps^2 (zeta1 + zeta_bar), q_f' = eps zeta2 (6.9)."""
    eps = p.flexible.eps
    e2 = eps * eps
    zeta = list(x[2:6])
    return zeta, [e2 * (zeta[i] + zeta_bar[i]) for i in range(2)], [eps * zeta[2 + i] for i in range(2)]


def casadi_model(p: Any) -> Any:
    """The CasADi model for ``satexp floor`` (:mod:`._casadi`): only the slow loop q_r'' = -d q_r' + g tau
    (6.6); the fast subsystem (6.8) is driven by its own channel tau_F and never reaches q_r, so it cannot
    change the position error; x = [q_r, q_r'], u = [tau]."""
    import numpy as np

    from ._casadi import CasadiModel, vertcat

    fl = p.flexible

    def rhs(t: Any, x: Any, u: Any) -> Any:  # Appendix A flexibleR_dyn, (6.6)
        return vertcat(x[1], -fl.d * x[1] + fl.g * u[0])

    return CasadiModel("flexible", 2, 1, 1, rhs, np.array([p.x0[0], p.x0[1]], dtype=float))
