"""Parameters of one closed loop, nested per block: the Python mirror of ``sx_params``.

One :class:`Params` describes one case of one experiment completely.  It nests
one table per block of the diagram (Figs. 3.1, 4.1, 6.2), with the same names
as the C structs of ``csrc/satexp.h`` (the binding fills ``sx_params`` by
walking its fields, :func:`satexp.engines.cbinding.to_c_params`)::

    Params
      plant: str             which plant table is live ("pendulum", "twolink", "flexible")
      dt, t_final, bound, x0
      pendulum: Pendulum     (3.30)
      twolink: TwoLink       (4.25), (4.27)
      flexible: Flexible     Ch. 6, Appendix A's reduced model (the fast loop's model on both flexible plants)
      flexible_arm: FlexibleArm  Ch. 6, the coupled arm (6.45)
      actuator: Actuator     (1.1)
      reference: Reference   Figs. 5.4, 5.8
      controller: Controller the tracking law (3.9) / (4.7) / (6.16)
      nn: NN                 NN (Ch. 3/4) or NN_R (Ch. 6)
      fast: FastLoop         (6.30)-(6.35), plants with a fast subsystem
      nnf: NN                NN_F (Ch. 6)

Every block has its own ``validate``; :meth:`Params.validate` runs them all,
and every engine entry calls it, so a :class:`Params` built in code gets the
same one-line errors as a spec.  The sizes of a configuration (:func:`sizes`)
mirror ``sx_sim_sizes`` and give the state layout both engines use.

Defaults are the numbers of the dissertation; every field names the equation
or section it comes from.  :func:`defaults` returns the default parameters of
a plant; the experiment specs override them.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from dataclasses import dataclass, field
from typing import Any, ClassVar

from ..errors import SatexpError

Errors = list[tuple[list[str], str]]
"""Violations: (the Params keys involved, most specific first; the message)."""


class ParamError(SatexpError):
    """A :class:`Params` that fails validation: one line naming the key.

    Parameters
    ----------
    where : str
        Where the parameters came from (``"Params"`` when built in code).
    key : str
        Dotted Params key, e.g. ``controller.Kv``.
    message : str
        What was expected.
    """

    def __init__(self, where: str, key: str, message: str) -> None:
        self.where, self.key, self.detail = where, key, message
        super().__init__(f"{where}: {key}: {message}")


# ------------------------------------------------------------------- plants
class PlantParams:
    """What every plant's parameter table declares: its sizes and the models it offers the laws.

    ``NJ`` joints (tracked outputs), ``NX`` states, ``NU`` inputs (actuator
    channels), ``NFAST`` fast states; ``MODELS`` the law hooks of its C ops
    table (``"affine"`` for (3.9), ``"lagrange"`` for (4.5)).
    """

    NJ: ClassVar[int]
    NX: ClassVar[int]
    NU: ClassVar[int]
    NFAST: ClassVar[int]
    MODELS: ClassVar[tuple[str, ...]]

    def validate(self, key: str) -> Errors:
        """Domain checks of the plant's parameters."""
        raise NotImplementedError


@dataclass
class Pendulum(PlantParams):
    """Pendulum-type Brunovsky system (3.30): x1' = x2, x2' = -a x1^3 - b x2 + g tau."""

    NJ: ClassVar[int] = 1
    NX: ClassVar[int] = 2
    NU: ClassVar[int] = 1
    NFAST: ClassVar[int] = 0
    MODELS: ClassVar[tuple[str, ...]] = ("affine",)

    a: float = 5.0  # (3.30)
    b: float = 2.0  # (3.30)
    g: float = 1.0  # (3.30): g(x) = 1

    def validate(self, key: str) -> Errors:
        """Domain checks (the C core's plant check)."""
        return [([f"{key}.g"], f"{key}.g (input gain g of (3.30)) must be non-zero")] if self.g == 0 else []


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
        errs += _length(self.td_amp, 2, f"{key}.td_amp", "tau_d of (4.27)")
        return errs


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
            errs += _length(getattr(self, name), n, f"{key}.{name}", "flexible-link model, Appendix A")
        return errs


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
            errs += _length(getattr(self, name), n, f"{key}.{name}", "coupled arm (6.45)")
        if errs:
            return errs
        M = self.M
        sym = M[1] == M[3] and M[2] == M[6] and M[5] == M[7]
        if not sym or _chol_fails(M):
            errs.append(([f"{key}.M"], f"{key}.M (mass matrix of (6.45)) must be symmetric positive definite"))
        return errs


def _chol_fails(M: list[float]) -> bool:
    """True unless the 3x3 M has a Cholesky factor: the test of the C core's ``sx_chol_solve``,
    through its op-for-op mirror in the reference engine."""
    from ..engines.reference.linalg import chol_solve

    return chol_solve(3, [float(v) for v in M], [0.0, 0.0, 0.0]) is None


PLANT_TYPES: dict[str, type[PlantParams]] = {"pendulum": Pendulum, "twolink": TwoLink, "flexible": Flexible,
                                "flexible_arm": FlexibleArm}
"""Plant kind -> its parameter table (the attribute of :class:`Params` of the same name)."""
PLANTS = tuple(PLANT_TYPES)


# ----------------------------------------------------------------- actuator
ACTUATORS = ("saturation", "deadzone", "backlash", "rate_limit", "lock_in_place")


@dataclass
class Actuator:
    """The actuator block (mirror of ``sx_actuator_params``), one model per ``kind``.

    ``saturation``: (1.1) with limits tau_min < tau_max and slope m.
    ``deadzone``: m_r (u - b_r) above b_r, m_l (u - b_l) below b_l, 0 between
    (Sec. 3.4, 7.2; Tao and Kokotovic's form), clipped to the limits.
    ``backlash``: (1.1) then a play of total width ``backlash`` (state: its output).
    ``rate_limit``: (1.1) then |d tau/dt| <= ``rate`` (state: last output and time).
    ``lock_in_place``: (1.1) until ``t_fail``, then stuck at the last output (Sec. 7.2).
    """

    kind: str = "saturation"
    tau_max: float = 5.0  # (3.31)
    tau_min: float = -5.0  # (3.31)
    slope: float = 1.0  # m, (1.1)
    dz_right: float = 0.5  # dead zone breakpoint b_r (Sec. 3.4 names the nonlinearity; value a choice)
    dz_left: float = -0.5  # dead zone breakpoint b_l
    dz_slope_right: float = 1.0  # m_r
    dz_slope_left: float = 1.0  # m_l
    backlash: float = 0.0  # total backlash width 2c
    rate: float = 1e9  # slew limit [N m/s]
    t_fail: float = 1e9  # lock-in-place failure time t_f [s]

    def validate(self, key: str) -> Errors:
        """Domain checks (the C core's actuator check)."""
        errs: Errors = []
        if self.kind not in ACTUATORS:
            return [([f"{key}.kind"], f"{key}.kind must be one of {', '.join(ACTUATORS)}, got {self.kind!r}")]
        if not self.tau_min < self.tau_max:
            errs.append(([f"{key}.tau_min", f"{key}.tau_max"],
                         f"{key}.tau_min must be < {key}.tau_max (1.1), got tau_min={self.tau_min!r} "
                         f">= tau_max={self.tau_max!r}"))
        if not self.slope > 0:
            errs.append(([f"{key}.slope"], f"{key}.slope m must be > 0 (1.1), got {self.slope!r}"))
        if self.kind == "deadzone":
            if not self.dz_left <= self.dz_right:
                errs.append(([f"{key}.dz_left", f"{key}.dz_right"],
                             f"{key}.dz_left must be <= {key}.dz_right, got {self.dz_left!r} > {self.dz_right!r}"))
            for nm in ("dz_slope_right", "dz_slope_left"):
                if not getattr(self, nm) > 0:
                    errs.append(([f"{key}.{nm}"], f"{key}.{nm} must be > 0, got {getattr(self, nm)!r}"))
        if self.kind == "backlash" and not self.backlash >= 0:
            errs.append(([f"{key}.backlash"], f"{key}.backlash (width) must be >= 0, got {self.backlash!r}"))
        if self.kind == "rate_limit" and not self.rate > 0:
            errs.append(([f"{key}.rate"], f"{key}.rate (slew limit) must be > 0, got {self.rate!r}"))
        if self.kind == "lock_in_place" and math.isnan(self.t_fail):
            errs.append(([f"{key}.t_fail"], f"{key}.t_fail must be a number"))
        return errs


# ---------------------------------------------------------------- reference
REFERENCE_KINDS = ("sine", "bangbang", "step")


@dataclass
class Reference:
    """Desired trajectory, one entry per joint.

    ``kind = "sine"``: yd_j = amp_j sin(omega t + phase_j) (Sec. 3.5, 4.4, 6.6.1).
    ``kind = "bangbang"``: rest-to-rest +a/-a acceleration profile out to theta_f
    and back, a = 4 theta_f / T^2 (Sec. 6.6.2; an assumption, docs/fidelity.md).
    ``kind = "step"``: a setpoint yd_j = amp_j for t >= 0, yd' = yd'' = 0 (the
    step response of the anti-windup schemes, Sec. 1.2).
    """

    kind: str = "sine"
    amp: list[float] = field(default_factory=lambda: [1.0])
    omega: float = 1.0
    phase: list[float] = field(default_factory=lambda: [0.0])
    theta_f: float = 1.0
    T: float = 2.0

    def validate(self, key: str, nj: int) -> Errors:
        """Domain checks; ``nj`` joints."""
        if self.kind not in REFERENCE_KINDS:
            return [([f"{key}.kind"], f"{key}.kind must be one of {', '.join(REFERENCE_KINDS)}, got {self.kind!r}")]
        errs: Errors = []
        if self.kind in ("sine", "step"):
            errs += _length(self.amp, nj, f"{key}.amp", "one per joint", also="plant")
            errs += _length(self.phase, nj, f"{key}.phase", "one per joint", also="plant")
        if self.kind == "bangbang" and not self.T > 0:
            errs.append(([f"{key}.T"], f"{key}.T must be > 0, got {self.T!r}"))
        return errs


# --------------------------------------------------------------- controller
LAWS: dict[str, str] = {"brunovsky": "affine", "lagrange": "lagrange", "pid": "affine or lagrange"}
"""Tracking law -> the plant model it needs (the plant table's ``MODELS``).  ``pid`` is the PD law
of the plant's family (Brunovsky where the plant has an affine model and one joint, else Lagrange)
plus an integral term."""

ANTIWINDUP = ("none", "vlpi", "conditional", "limited", "tracking_a", "tracking_b", "modified_tracking")
"""Anti-windup schemes of Sec. 1.2 for the PID law (``sx_antiwindup_kind``)."""


def pid_base_law(plant: str) -> str:
    """The PD law the PID law extends on ``plant``: ``"brunovsky"`` or ``"lagrange"`` (``sx_law_pid.c``)."""
    pt = PLANT_TYPES[plant]
    return "brunovsky" if ("affine" in pt.MODELS and pt.NJ == 1) else "lagrange"


@dataclass
class Controller:
    """The tracking law: Brunovsky (3.3)-(3.9) or the filtered-error law (4.2)-(4.7)/(6.12)-(6.16)."""

    law: str = "brunovsky"
    Kv: list[float] = field(default_factory=lambda: [10.0])  # Sec. 3.5
    lam: list[float] = field(default_factory=lambda: [2.0, 1.0])  # K = [2, 1], Sec. 3.5
    fhat: bool = True  # Sec. 3.5: fhat = f (the plant's model)
    robust: bool = False  # Sec. 3.5: v = 0
    fM: float = 0.0  # bound of the robust term (3.17)/(4.14)/(6.22)
    tauM: float = 0.0  # (4.14)
    open_loop: bool = False  # u = the plant's inverse dynamics along the reference
    antiwindup: str = "none"  # PID only: the scheme of Sec. 1.2 (ANTIWINDUP)
    Ki: list[float] = field(default_factory=lambda: [0.0])  # PID only: u_i' = Ki (y_d - y) + anti-windup
    Tt: float = 1.0  # PID only: tracking time constant T_t (Figs. 1.3-1.5)
    u_min: float = -5.0  # PID only: the controller's model of the command range (3.31)
    u_max: float = 5.0  # PID only

    def validate(self, key: str, plant: str, nj: int) -> Errors:
        """Domain checks; the law must be available for ``plant``."""
        if self.law not in LAWS:
            return [([f"{key}.law"], f"{key}.law must be one of {', '.join(LAWS)}, got {self.law!r}")]
        ptype = PLANT_TYPES[plant]
        ok = [lw for lw, m in LAWS.items() if m in ptype.MODELS and (lw != "brunovsky" or ptype.NJ == 1)] + ["pid"]
        if self.law not in ok:
            return [([f"{key}.law", "plant"],
                     f"{key}.law {self.law!r} is not available for plant {plant!r} (use {' or '.join(ok)})")]
        errs = _length(self.Kv, nj, f"{key}.Kv", f"one per joint of plant {plant!r}", also="plant")
        if self.law == "pid":
            errs += self._validate_pid(key, nj)
        base_law = pid_base_law(plant) if self.law == "pid" else self.law
        if base_law == "brunovsky":
            errs += _length(self.lam, 2, f"{key}.lam", "K = [k1, 1] of (3.4)")
            if len(self.lam) == 2 and self.lam[1] != 1.0:
                errs.append(([f"{key}.lam"], f"{key}.lam[1] must be 1 for the Brunovsky law (K = [k1, 1], (3.4)), "
                              f"got {self.lam[1]!r}"))
        else:
            errs += _length(self.lam, nj, f"{key}.lam", f"Lambda = diag, one per joint (4.3) of plant {plant!r}",
                            also="plant")
        for nm in ("fM", "tauM"):
            if not getattr(self, nm) >= 0:
                errs.append(([f"{key}.{nm}"], f"{key}.{nm} (robust-term bound) must be >= 0, got {getattr(self, nm)!r}"))
        return errs

    def _validate_pid(self, key: str, nj: int) -> Errors:
        """The PID law's own fields (``sx_law_pid.c`` check)."""
        errs: Errors = []
        if self.antiwindup not in ANTIWINDUP:
            errs.append(([f"{key}.antiwindup"], f"{key}.antiwindup must be one of {', '.join(ANTIWINDUP)}, "
                         f"got {self.antiwindup!r}"))
        errs += _length(self.Ki, nj, f"{key}.Ki", "one integral gain per joint", also="plant")
        if isinstance(self.Ki, (list, tuple)) and not all(k >= 0 for k in self.Ki):
            errs.append(([f"{key}.Ki"], f"{key}.Ki must be >= 0, got {list(self.Ki)!r}"))
        if not (self.Tt > 0 and math.isfinite(self.Tt)):
            errs.append(([f"{key}.Tt"], f"{key}.Tt (tracking time constant) must be > 0, got {self.Tt!r}"))
        if not self.u_min < self.u_max:
            errs.append(([f"{key}.u_min", f"{key}.u_max"],
                         f"{key}.u_min must be < {key}.u_max, got {self.u_min!r} >= {self.u_max!r}"))
        return errs


@dataclass
class NN:
    """Two-layer NN (2.6) with fixed first layer and tuned second layer."""

    on: bool = False  # NN output fed forward (3.11)/(4.10)/(6.19)/(6.30) and tuned
    emod: bool = True  # e-modification term of (3.18)/(4.15)/(6.23)/(6.35)
    n_hidden: int = 10  # L, Sec. 3.5
    S: float = 5.0  # learning rate S (3.32); Gamma for NN_F (6.49)
    k: float = 1e-4  # e-mod gain k (3.32); h for NN_F (6.49)
    v_range: tuple[float, float] = (-1.0, 1.0)  # V ~ U(v_range), Sec. 3.5
    v0_range: tuple[float, float] = (-15.0, 15.0)  # v0 ~ U(v0_range), Sec. 3.5

    def validate(self, key: str) -> Errors:
        """Domain checks."""
        errs: Errors = []
        if not self.n_hidden >= 1:
            errs.append(([f"{key}.n_hidden"], f"{key}.n_hidden (hidden layer size L) must be >= 1, got {self.n_hidden}"))
        if not self.S >= 0:
            errs.append(([f"{key}.S"], f"{key}.S (learning rate) must be >= 0, got {self.S!r}"))
        if not self.k >= 0:
            errs.append(([f"{key}.k"], f"{key}.k (e-modification gain) must be >= 0, got {self.k!r}"))
        for rk in ("v_range", "v0_range"):
            r = getattr(self, rk)
            if len(r) != 2:
                errs.append(([f"{key}.{rk}"], f"{key}.{rk} must be [low, high], got {list(r)!r}"))
            elif not r[0] <= r[1]:
                errs.append(([f"{key}.{rk}"], f"{key}.{rk} must be [low, high] with low <= high, got [{r[0]}, {r[1]}]"))
        return errs


FAST_ERRS = ("zeta", "zeta_tilde")
FAST_ESTIMATORS = ("stable", "appendix")


@dataclass
class FastLoop:
    """Fast loop of the composite controller (6.30)-(6.35), for plants with a fast subsystem."""

    on: bool = False  # apply u_F = -K_F zeta - NN_F - v_F (6.30); off: u_F = 0
    KF: list[float] = field(default_factory=lambda: [0.0] * 4)  # K_F of (6.30)
    robust: bool = False  # robust term (6.34)
    epsM: float = 0.0  # its bound (6.34)
    err: str = "zeta"  # learning signal of (6.35): "zeta" (the text) or "zeta_tilde" (Appendix A)
    zeta_hat0: list[float] = field(default_factory=lambda: [-0.001] * 4)  # Appendix A xFE
    uF0: float = 1.0  # Appendix A uF[0][0] = 1: u_F before t = 0 (NN_F input)
    estimator: str = "stable"  # zeta_hat: "stable" (from (6.31)-(6.32)) or "appendix" (flexibleFE_dyn)

    def validate(self, key: str) -> Errors:
        """Domain checks."""
        errs: Errors = []
        if self.err not in FAST_ERRS:
            errs.append(([f"{key}.err"], f"{key}.err must be one of {', '.join(FAST_ERRS)} (learning signal of "
                          f"(6.35)), got {self.err!r}"))
        if not self.epsM >= 0:
            errs.append(([f"{key}.epsM"], f"{key}.epsM (robust-term bound of (6.34)) must be >= 0, got {self.epsM!r}"))
        if self.estimator not in FAST_ESTIMATORS:
            errs.append(([f"{key}.estimator"], f"{key}.estimator must be one of {', '.join(FAST_ESTIMATORS)}, "
                          f"got {self.estimator!r}"))
        errs += _length(self.KF, 4, f"{key}.KF", "K_F of (6.30)")
        errs += _length(self.zeta_hat0, 4, f"{key}.zeta_hat0", "estimator state, Appendix A xFE")
        return errs


# ------------------------------------------------------------------- Params
MAX_BYTES_DEFAULT = 4 << 30
ENV_MAX_BYTES = "SATEXP_MAX_BYTES"


@dataclass
class Params:
    """Every number of one closed loop (mirror of ``sx_params``), nested per block."""

    plant: str = "pendulum"
    dt: float = 1e-3  # Sec. 3.5, Appendix A time_step
    t_final: float = 20.0  # horizon [s]
    bound: float = 1e6  # divergence bound on |plant state|; <= 0 disables
    x0: list[float] = field(default_factory=lambda: [0.0, 0.0])  # initial [q, q'] (Sec. 3.5: [0, 0])
    pendulum: Pendulum = field(default_factory=Pendulum)
    twolink: TwoLink = field(default_factory=TwoLink)
    flexible: Flexible = field(default_factory=Flexible)
    flexible_arm: FlexibleArm = field(default_factory=FlexibleArm)
    actuator: Actuator = field(default_factory=Actuator)
    reference: Reference = field(default_factory=Reference)
    controller: Controller = field(default_factory=Controller)
    nn: NN = field(default_factory=NN)
    fast: FastLoop = field(default_factory=FastLoop)
    nnf: NN = field(default_factory=lambda: NN(n_hidden=20, S=0.001, k=1e-6, v0_range=(-15.0, 16.0)))

    # ----------------------------------------------------------- derived sizes
    @property
    def plant_type(self) -> type[PlantParams]:
        """The live plant table's class (sizes, models)."""
        return PLANT_TYPES[self.plant]

    @property
    def nj(self) -> int:
        """Number of joints / tracked outputs."""
        return int(self.plant_type.NJ)

    @property
    def ny(self) -> int:
        """Tracked states [q, q'] = 2 nj: the width of x, xd and e."""
        return 2 * self.nj

    @property
    def nx(self) -> int:
        """Number of plant states (the flexible link: [q_r, q_r', zeta])."""
        return int(self.plant_type.NX)

    @property
    def nfast(self) -> int:
        """Fast states of the plant (4 for the flexible link, else 0)."""
        return int(self.plant_type.NFAST)

    @property
    def nn_in(self) -> int:
        """NN input size: [x_d, e] (3.13), [q_d, qd_d, e, e_dot] (4.11), (6.20)."""
        return 2 * self.ny

    @property
    def nnf_in(self) -> int:
        """NN_F input size: [zeta, zeta_tilde, u_F(previous sample)], Appendix A x_NNF."""
        return 9 if self.nfast else 0

    @property
    def n_samples(self) -> int:
        """Samples t = k dt, k = 0..round(t_final/dt)."""
        return round(self.t_final / self.dt) + 1

    # --------------------------------------------------------------- checks
    def errors(self) -> Errors:
        """Every violation of every block (empty when valid); see :func:`check_params`."""
        return check_params(self)

    def validate(self, where: str = "Params") -> Params:
        """Raise :class:`ParamError` (one line naming the key) unless valid; return self.

        Parameters
        ----------
        where : str
            Shown before the key (``"Params"`` for parameters built in code).

        Raises
        ------
        ParamError
        """
        errs = check_params(self)
        if errs:
            paths, msg = errs[0]
            raise ParamError(where, paths[0], _strip_key(msg, paths[0]))
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (resolved spec), JSON/TOML friendly."""
        return dataclasses.asdict(self)

    def replace(self, **kw: Any) -> Params:
        """Copy with fields replaced (a nested table may be given as a dict of its fields)."""
        d = self.to_dict()
        for k, v in kw.items():
            if isinstance(v, dict) and isinstance(d.get(k), dict):
                d[k].update(v)
            elif dataclasses.is_dataclass(v) and not isinstance(v, type):
                d[k] = dataclasses.asdict(v)
            else:
                d[k] = v
        return from_dict(d)


def _strip_key(msg: str, key: str) -> str:
    """Messages start with their key for the spec's blame; drop it when the caller prints the key."""
    return msg[len(key) + 1:].lstrip() if msg.startswith(key + " ") else msg


def _length(v: list[Any], n: int, key: str, why: str, also: str = "") -> Errors:
    paths = [key, also] if also else [key]
    if not isinstance(v, (list, tuple)):
        return [(paths, f"{key} must be a list of {n} numbers ({why})")]
    return [] if len(v) == n else [(paths, f"{key} must have {n} entries ({why}), got {len(v)}")]


def check_params(p: Params) -> Errors:
    """Domain checks of a :class:`Params`: every block's ``validate``, then the sizes.

    Parameters
    ----------
    p : Params

    Returns
    -------
    list of (paths, message)
        Every violation; ``paths`` are the Params keys involved, most specific
        first.  Empty when ``p`` is valid.
    """
    bad = leaf_errors(p)
    if bad:  # a wrong type (S="5", dt=None, n_hidden=True, Kv=["20"]) or a non-finite number: nothing else fits
        return bad[:1]
    if p.plant not in PLANT_TYPES:
        return [(["plant"], f"plant must be one of {', '.join(PLANTS)}, got {p.plant!r}")]
    law = p.controller.validate("controller", p.plant, p.nj)
    if law and law[0][0][0] == "controller.law":  # unknown, or not available for this plant: nothing else fits
        return law[:1]
    errs: Errors = []
    if not p.dt > 0:
        errs.append((["dt"], f"dt must be > 0, got {p.dt!r}"))
    if not p.t_final > 0:
        errs.append((["t_final"], f"t_final must be > 0, got {p.t_final!r}"))
    if math.isnan(p.bound):
        errs.append((["bound"], "bound must be a number (<= 0 disables the divergence check)"))
    errs += law
    errs += _length(p.x0, p.ny, "x0", f"initial [q, q'] of plant {p.plant!r}", also="plant")
    plant: PlantParams = getattr(p, p.plant)
    errs += plant.validate(p.plant)
    for other in getattr(p.plant_type, "USES", ()):  # tables the plant's controller model reads
        errs += getattr(p, other).validate(other)
    errs += p.actuator.validate("actuator")
    errs += p.reference.validate("reference", p.nj)
    errs += p.nn.validate("nn")
    errs += p.fast.validate("fast")
    errs += p.nnf.validate("nnf")
    if not p.nfast:
        if p.fast.on:
            errs.append((["fast.on", "plant"], f"fast.on applies to plants with a fast subsystem ('flexible'), "
                         f"not {p.plant!r}"))
        if p.nnf.on:
            errs.append((["nnf.on", "plant"], f"nnf.on applies to plants with a fast subsystem ('flexible'), "
                         f"not {p.plant!r}"))
    if not errs:
        errs += size_errors(p)
    return errs


# ------------------------------------------------------------ leaf types
@functools.lru_cache(maxsize=None)
def _leaf_hints(cls: type) -> tuple[tuple[str, Any], ...]:
    import typing

    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name]) for f in dataclasses.fields(cls))


def _leaf_error(v: Any, tp: Any, key: str) -> str | None:
    """Why ``v`` is not a ``tp`` (the rules of a spec, satexp.experiments.spec.coerce), or None.

    float: a real number (numpy scalars too), not a bool, finite; int: an integer, not a bool;
    list/tuple: element-wise (tuples of their length).
    """
    import numbers
    import typing

    origin = typing.get_origin(tp)
    if tp is float:
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            return f"{key} must be a number, got {type(v).__name__} {v!r}"
        if not math.isfinite(v):
            return f"{key} must be a finite number, got {v!r}"
        return None
    if tp is int:
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            return f"{key} must be an integer, got {type(v).__name__} {v!r}"
        return None
    if tp is bool:
        return None if isinstance(v, bool) else f"{key} must be true or false, got {type(v).__name__} {v!r}"
    if tp is str:
        return None if isinstance(v, str) else f"{key} must be a string, got {type(v).__name__} {v!r}"
    if origin in (list, tuple):
        args = typing.get_args(tp)
        if not isinstance(v, (list, tuple)):
            return f"{key} must be a list, got {type(v).__name__} {v!r}"
        if origin is tuple and len(v) != len(args):
            return f"{key} must have {len(args)} entries, got {len(v)}"
        for i, x in enumerate(v):
            why = _leaf_error(x, args[0] if origin is list else args[i], f"{key}[{i}]")
            if why:
                return why
    return None


@functools.lru_cache(maxsize=None)
def _leaf_plan(cls: type) -> tuple[tuple[str, str, Any], ...]:
    """Per field: (name, kind, type) with kind "f" (float), "i" (int), "lf" (list of float), "dc" (a table) or
    "?" (anything else: the general check)."""
    import typing

    out = []
    for name, tp in _leaf_hints(cls):
        if tp is float:
            kind = "f"
        elif tp is int:
            kind = "i"
        elif typing.get_origin(tp) is list and typing.get_args(tp) == (float,):
            kind = "lf"
        elif dataclasses.is_dataclass(tp):
            kind = "dc"
        else:
            kind = "?"
        out.append((name, kind, tp))
    return tuple(out)


def _fast_ok(v: Any, kind: str) -> bool:
    """The common valid cases, cheaply (plain finite floats, plain ints, lists of them); False: check fully."""
    isfinite = math.isfinite
    if kind == "f":
        return type(v) is float and isfinite(v)
    if kind == "i":
        return type(v) is int
    if kind == "lf":
        return type(v) is list and all(type(x) is float and isfinite(x) for x in v)
    return False


def leaf_errors(p: Any, prefix: str = "") -> Errors:
    """Every field of ``p`` (and its nested tables) against its annotation: types and finite numbers.

    So a :class:`Params` built in code meets the same rules as a spec (``S = "5"``, ``dt = None``,
    ``n_hidden = True``, ``Kv = ["20"]`` and ``S = inf`` are refused with the key), on either engine alike.
    """
    errs: Errors = []
    for name, kind, tp in _leaf_plan(type(p)):
        v = getattr(p, name)
        if kind != "dc" and _fast_ok(v, kind):
            continue
        key = f"{prefix}{name}"
        if dataclasses.is_dataclass(tp):
            if not isinstance(v, tp):
                errs.append(([key], f"{key} must be a {tp.__name__} table, got {type(v).__name__}"))
            else:
                errs += leaf_errors(v, key + ".")
            continue
        why = _leaf_error(v, tp, key)
        if why:
            errs.append(([why.split(" ", 1)[0]], why))  # the element's key (Kv[0]) where a list entry is wrong
    return errs


# ---------------------------------------------------------------- sizes
@dataclass(frozen=True)
class Sizes:
    """Sizes and state layout of a configuration: the mirror of ``sx_sizes`` (same names, same rule).

    Continuous state ``[plant (nx) | controller (nxc) | W (nw) | WF (nwf)]``;
    RK4 integrates the first ``nrk`` entries.
    """

    nj: int
    ny: int
    nx: int
    nu: int
    nfast: int
    nxc: int
    nact: int
    nn_in: int
    nnf_in: int
    nw: int
    nwf: int
    off_c: int
    off_W: int
    off_WF: int
    nrk: int
    nstate: int
    nref: int
    work_len: int
    nlaw: int = 0
    off_law: int = 0


ACTUATOR_NSTATE = {"saturation": 0, "deadzone": 0, "backlash": 1, "rate_limit": 2, "lock_in_place": 1}
"""Actuator kind -> state doubles per channel (mirror of the C ops tables)."""
LAW_NSTATE_PER_JOINT = {"brunovsky": 0, "lagrange": 0, "pid": 1}
"""Tracking law -> its continuous states per joint (mirror of ``sx_law_ops.nstate``)."""


def sizes(p: Params) -> Sizes:
    """The sizes of ``p``'s configuration, by the rule of ``sx_sim_sizes``.

    Parameters
    ----------
    p : Params

    Returns
    -------
    Sizes
    """
    pt = p.plant_type
    nj, nx, nu, nfast = pt.NJ, pt.NX, pt.NU, pt.NFAST
    ny = 2 * nj
    nlaw = LAW_NSTATE_PER_JOINT.get(p.controller.law, 0) * nj  # the law's states (sx_law_ops.nstate)
    off_law = nx + (4 if nfast else 0)
    nxc = (4 if nfast else 0) + nlaw
    nact = ACTUATOR_NSTATE.get(p.actuator.kind, 0) * nu
    nw = (p.nn.n_hidden + 1) * nj
    nwf = p.nnf.n_hidden + 1 if nfast else 0
    off_c = nx
    off_W = off_c + nxc
    off_WF = off_W + nw
    nstate = off_WF + nwf
    work = nstate + 3 * off_W + (p.nn.n_hidden + 1) + (p.nnf.n_hidden + 1 if nfast else 0) + nact
    return Sizes(nj=nj, ny=ny, nx=nx, nu=nu, nfast=nfast, nxc=nxc, nact=nact, nn_in=2 * ny, nnf_in=9 if nfast else 0,
                 nw=nw, nwf=nwf, off_c=off_c, off_W=off_W, off_WF=off_WF, nrk=off_W, nstate=nstate, nref=3 * nj,
                 work_len=work, nlaw=nlaw, off_law=off_law)


def signal_width(p: Params) -> int:
    """Doubles written per sample into the signal columns (every signal, plus t).

    Arithmetic on the sizes -- the twin of ``1 + sum(i.width for i in catalogue(p))``, which builds a label
    per weight (10⁹ strings for ``nn.n_hidden = 1e9``); tests/test_limits.py checks they agree on every case.
    """
    nj, ny = p.nj, p.ny
    w = 1 + 3 * ny + 8 * nj + 1 + (p.nn.n_hidden + 1) * nj  # t; xd x e; r w v u tau delta tau_needed nn_out; |W|; W
    if p.controller.law == "pid":
        w += nj  # u_i
    if p.nfast:
        w += 26 + p.nnf.n_hidden + 1  # zeta .. tip (26 columns), W_F
    return w


def max_bytes() -> int:
    """The size limit of one run's signals: ``$SATEXP_MAX_BYTES`` (e.g. ``8G``) or 4 GiB."""
    text = os.environ.get(ENV_MAX_BYTES, "").strip()
    if not text:
        return MAX_BYTES_DEFAULT
    try:
        return parse_bytes(text)
    except ValueError:
        raise SatexpError(f"${ENV_MAX_BYTES}={text!r}: expected a size such as 8G, 500M or 1e9") from None


def parse_bytes(text: str) -> int:
    """``"8G"``, ``"500M"``, ``"64k"``, ``"1e9"`` -> bytes (binary units)."""
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    mult = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}
    m = 1
    if t and t[-1] in mult:
        m, t = mult[t[-1]], t[:-1]
    v = float(t)
    if not math.isfinite(v) or v <= 0:
        raise ValueError(text)
    return int(v * m)


def estimate_bytes(p: Params) -> int:
    """Memory one case needs before anything is allocated: the signal columns and reference rows."""
    n = p.n_samples
    z = sizes(p)
    return 8 * n * (signal_width(p) + z.nref) + 8 * z.work_len


def _human(b: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if b < 1024 or unit == "TiB":
            return f"{b:.3g} {unit}"
        b /= 1024
    return f"{b:.3g} TiB"  # pragma: no cover


def size_errors(p: Params) -> Errors:
    """The run is refused, before any allocation, when its estimate passes :func:`max_bytes`."""
    if not (p.dt > 0 and p.t_final > 0) or p.t_final / p.dt > 1e12:
        return [(["t_final", "dt"], f"t_final/dt = {p.t_final / p.dt:.3g} samples is not a usable horizon")]
    need = estimate_bytes(p)
    lim = max_bytes()
    if need <= lim:
        return []
    return [(["t_final", "dt", "nn.n_hidden"],
             f"this case needs about {_human(need)} of memory ({p.n_samples} samples x {signal_width(p)} signal "
             f"columns) and up to {_human(2.5 * need)} on disk (signals.npz and the .rrd), above the limit of "
             f"{_human(lim)}; shorten t_final, raise dt, or raise the limit with "
             f"{ENV_MAX_BYTES}={_human(need * 1.1).replace(' ', '').replace('iB', '')}")]


# ------------------------------------------------------------ from a dict
_NESTED: dict[str, type] = {
    "pendulum": Pendulum, "twolink": TwoLink, "flexible": Flexible, "flexible_arm": FlexibleArm, "actuator": Actuator,
    "reference": Reference, "controller": Controller, "nn": NN, "fast": FastLoop, "nnf": NN,
}


def from_dict(d: dict[str, Any]) -> Params:
    """Build :class:`Params` from its :meth:`Params.to_dict` form.

    Raises
    ------
    TypeError
        An unknown key (the spec layer reports it first, with its file).
    """
    d = dict(d)
    for key, cls in _NESTED.items():
        if key in d and isinstance(d[key], dict):
            sub = dict(d[key])
            for rk in ("v_range", "v0_range"):
                if rk in sub:
                    sub[rk] = tuple(sub[rk])
            d[key] = cls(**sub)
    return Params(**d)


def defaults(plant: str) -> Params:
    """Default parameters of a plant: the text's numbers (Secs. 3.5, 4.4, 6.6.1).

    Parameters
    ----------
    plant : str
        ``"pendulum"``, ``"twolink"`` or ``"flexible"``.

    Returns
    -------
    Params
        The PD-only case (NNs off); set ``nn.on`` / ``nnf.on`` for the NN case.
    """
    if plant == "pendulum":
        return Params()
    if plant == "twolink":
        return Params(
            plant="twolink",
            t_final=20.0,
            actuator=Actuator("saturation", 10.0, -10.0, 1.0),  # (4.26)
            reference=Reference(kind="sine", amp=[1.0, 1.0], omega=1.0, phase=[0.0, math.pi / 2]),
            x0=[0.0, 0.0, 0.0, 0.0],
            controller=Controller(law="lagrange", Kv=[500.0, 500.0], lam=[10.0, 10.0], fhat=False),  # Sec. 4.4
            nn=NN(n_hidden=40, S=2.0, k=0.002),  # (4.28)
        )
    if plant == "flexible":
        return Params(
            plant="flexible",
            t_final=18.0,  # Appendix A tfinal
            actuator=Actuator("saturation", 2.5, -2.5, 1.0),  # (6.47)
            controller=Controller(law="brunovsky", Kv=[12.0], lam=[1.0, 1.0], fhat=True),  # Sec. 6.6.1, Appendix A
            nn=NN(n_hidden=10, S=35.0, k=0.6, v0_range=(-20.0, 20.0)),  # (6.48), Sec. 6.6
            fast=FastLoop(on=True, KF=[-0.01085, 0.1223, 0.0047, 0.0474], epsM=0.01),  # Sec. 6.6.1, (6.49)
            nnf=NN(n_hidden=20, S=0.001, k=1e-6, v0_range=(-15.0, 16.0)),  # (6.49), Sec. 6.6
        )
    raise ValueError(f"unknown plant {plant!r}; expected one of {PLANTS}")


def appendix_flexible() -> Params:
    """The flexible-link parameter set of Appendix A (where it differs from Sec. 6.6.1).

    Kv = 10, Lambda = [2, 1], S = 20, k = 2, G = 18, h = 0.2, f_M = 1.5 (v_R
    zeroed), K_F = [KpF, KdF], NN_F v0 in [-15, 15].  See docs/fidelity.md.
    """
    p = defaults("flexible")
    p.controller = Controller(law="brunovsky", Kv=[10.0], lam=[2.0, 1.0], fhat=True, fM=1.5)
    p.nn = NN(on=False, n_hidden=10, S=20.0, k=2.0, v0_range=(-20.0, 20.0))
    p.fast = FastLoop(on=True, KF=[-0.18479716427186, 1.12229191902755, 0.04679366635748, 0.47433958126960],
                      epsM=0.01, err="zeta_tilde")
    p.nnf = NN(on=False, n_hidden=20, S=18.0, k=0.2, v0_range=(-15.0, 15.0))
    return p


BASES = {
    "pendulum": lambda: defaults("pendulum"),
    "twolink": lambda: defaults("twolink"),
    "flexible": lambda: defaults("flexible"),
    "flexible_appendix": appendix_flexible,
}


def base(name: str) -> Params:
    """Named base parameter set: a plant's text defaults, or ``"flexible_appendix"``.

    Parameters
    ----------
    name : str
        One of :data:`BASES`.

    Returns
    -------
    Params
    """
    try:
        return BASES[name]()
    except KeyError:
        raise ValueError(f"unknown base {name!r}; expected one of {sorted(BASES)}") from None
