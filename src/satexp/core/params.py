"""Parameters of one closed loop, nested per block: the Python mirror of ``sx_params``.

One :class:`Params` describes one case of one experiment completely.  It nests
one table per block of the diagram (Figs. 3.1, 4.1, 6.2), with the same names
as the C structs of ``csrc/satexp.h`` (the binding fills ``sx_params`` by
walking its fields, :func:`satexp.engines.cbinding.to_c_params`).  The tables
of the block kinds come from :mod:`satexp.blocks` (one module per plant,
actuator and law): ``Params`` has one field per plant module, and the
``actuator`` / ``controller`` tables gain the ``FIELDS`` of each actuator /
law module, so a new kind needs no edit here::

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
      sensor: Sensor         measurement noise on the controller's side (issue 15 item 4; none: the text)

Every block has its own ``validate``; :meth:`Params.validate` runs them all
and marks the values validated.  A case is validated once, where it is made
(the spec, a stored request); every engine entry calls
:meth:`Params.ensure_valid`, which trusts only an unchanged validated
:class:`Params`, so one built or edited in code still gets the one-line errors.  The sizes of a configuration (:func:`sizes`)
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
import pickle
from dataclasses import dataclass, field, make_dataclass
from typing import Any

from .. import blocks
from ..blocks._base import Errors, PlantParams, finite_errors
from ..blocks._base import length as _length
from ..errors import SatexpError
from .signals import catalogue

__all__ = ["ACTUATORS", "ANTIWINDUP", "Actuator", "Controller", "Errors", "FastLoop", "NN", "PLANTS", "PLANT_TYPES",
           "ParamError", "Params", "PlantParams", "Reference", "Sizes", "base", "check_params", "defaults",
           "from_dict", "sizes"]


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


# --------------------------------------------------------- plants, actuator
PLANT_TYPES: dict[str, type[PlantParams]] = {name: m.TABLE for name, m in blocks.PLANTS.items()}
"""Plant kind -> its parameter table (the attribute of :class:`Params` of the same name), from :mod:`satexp.blocks`."""
PLANTS = tuple(PLANT_TYPES)
Pendulum = PLANT_TYPES["pendulum"]
TwoLink = PLANT_TYPES["twolink"]
Flexible = PLANT_TYPES["flexible"]
FlexibleArm = PLANT_TYPES["flexible_arm"]

ACTUATORS = tuple(blocks.ACTUATORS)
"""Actuator kinds, from :mod:`satexp.blocks` (the order of ``sx_actuator_kind``)."""


def _kind_fields(mods: Any) -> list[tuple[str, Any, Any]]:
    """The ``make_dataclass`` fields of every kind's ``FIELDS`` (a list default copied per instance)."""
    out: list[tuple[str, Any, Any]] = []
    for m in mods.values():
        for fl in m.FIELDS:
            d = fl.default
            dflt = field(default_factory=lambda d=d: list(d)) if isinstance(d, list) else field(default=d)
            tp = list[float] if isinstance(d, list) else type(d)
            out.append((fl.name, tp, dflt))
    return out


class _ActuatorBase:
    """The actuator block (mirror of ``sx_actuator_params``), one model per ``kind``.

    ``kind``, the limits ``tau_min < tau_max`` and the slope ``m`` of (1.1)
    are every kind's; each kind of :data:`satexp.blocks.ACTUATORS` adds its
    own fields (``FIELDS`` of its module: the dead zone's breakpoints, the
    backlash width, the slew rate, the failure time, ...).
    """

    def validate(self, key: str) -> Errors:
        """Domain checks (the C core's actuator check): the limits, then the kind's own."""
        errs: Errors = []
        if self.kind not in ACTUATORS:
            return [([f"{key}.kind"], f"{key}.kind must be one of {', '.join(ACTUATORS)}, got {self.kind!r}")]
        if not self.tau_min < self.tau_max:
            errs.append(([f"{key}.tau_min", f"{key}.tau_max"],
                         f"{key}.tau_min must be < {key}.tau_max (1.1), got tau_min={self.tau_min!r} "
                         f">= tau_max={self.tau_max!r}"))
        if not self.slope > 0:
            errs.append(([f"{key}.slope"], f"{key}.slope m must be > 0 (1.1), got {self.slope!r}"))
        return errs + blocks.ACTUATORS[self.kind].validate(self, key)


Actuator = make_dataclass("Actuator", [
    ("kind", str, field(default="saturation")),
    ("tau_max", float, field(default=5.0)),  # (3.31)
    ("tau_min", float, field(default=-5.0)),  # (3.31)
    ("slope", float, field(default=1.0)),  # m, (1.1)
] + _kind_fields(blocks.ACTUATORS), bases=(_ActuatorBase,))
Actuator.__module__, Actuator.__doc__ = __name__, _ActuatorBase.__doc__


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
"""Tracking law -> the plant model it needs (the plant table's ``MODELS``); the laws themselves are
:data:`satexp.blocks.LAWS`."""
LAW_NAMES = tuple(blocks.LAWS)
ANTIWINDUP = blocks.LAWS["pid"].ANTIWINDUP
"""Anti-windup schemes of Sec. 1.2 for the PID law (``sx_antiwindup_kind``)."""


def pid_base_law(plant: str) -> str:
    """The PD law the PID law extends on ``plant``: ``"brunovsky"`` or ``"lagrange"`` (``sx_law_pid.c``)."""
    return str(blocks.LAWS["pid"].base_law(PLANT_TYPES[plant]))


class _ControllerBase:
    """The tracking law: Brunovsky (3.3)-(3.9) or the filtered-error law (4.2)-(4.7)/(6.12)-(6.16).

    The fields every law reads are below; each law of :data:`satexp.blocks.LAWS`
    adds its own (``FIELDS`` of its module: the PID's ``antiwindup, Ki, Tt,
    u_min, u_max``).
    """

    def validate(self, key: str, plant: str, nj: int) -> Errors:
        """Domain checks; the law must be available for ``plant``."""
        if self.law not in blocks.LAWS:
            return [([f"{key}.law"], f"{key}.law must be one of {', '.join(LAW_NAMES)}, got {self.law!r}")]
        ptype = PLANT_TYPES[plant]
        ok = [lw for lw, m in blocks.LAWS.items() if m.available(ptype)]
        if self.law not in ok:
            return [([f"{key}.law", "plant"],
                     f"{key}.law {self.law!r} is not available for plant {plant!r} (use {' or '.join(ok)})")]
        errs = _length(self.Kv, nj, f"{key}.Kv", f"one per joint of plant {plant!r}", also="plant")
        errs += blocks.LAWS[self.law].validate(self, key, nj)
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


Controller = make_dataclass("Controller", [
    ("law", str, field(default="brunovsky")),
    ("Kv", list[float], field(default_factory=lambda: [10.0])),  # Sec. 3.5
    ("lam", list[float], field(default_factory=lambda: [2.0, 1.0])),  # K = [2, 1], Sec. 3.5
    ("fhat", bool, field(default=True)),  # Sec. 3.5: fhat = f (the plant's model)
    ("robust", bool, field(default=False)),  # Sec. 3.5: v = 0
    ("fM", float, field(default=0.0)),  # bound of the robust term (3.17)/(4.14)/(6.22)
    ("tauM", float, field(default=0.0)),  # (4.14)
    ("open_loop", bool, field(default=False)),  # u = the plant's inverse dynamics along the reference
] + _kind_fields(blocks.LAWS), bases=(_ControllerBase,))
Controller.__module__, Controller.__doc__ = __name__, _ControllerBase.__doc__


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


# ------------------------------------------------------------------- sensor
SENSORS = tuple(blocks.SENSORS)
"""Sensor (measurement-noise) kinds, from :mod:`satexp.blocks` (the order of ``sx_sensor_kind``)."""


class _SensorBase:
    """The sensor block (mirror of ``sx_sensor_params``): measurement noise on the state the controller reads.

    Our extension (issue 15 item 4; the dissertation has no measurement noise, docs/fidelity.md
    "Sensor noise"): the tracking law, the NN input and the fast loop read y = x + n_k; the plant
    integrates the true x.  ``kind`` (``none`` = the text, ``white``, ``bandlimited``), the standard
    deviations ``sigma_q`` [rad] of each q, ``sigma_qdot`` [rad/s] of each q', ``sigma_fast`` of each
    state beyond [q, q'] (the flexible modes), the stream ``seed`` (-1: the run's seed), and each
    kind's own fields (``fc`` [Hz] of ``bandlimited``).
    """

    def validate(self, key: str, dt: float) -> Errors:
        """Domain checks (``sx_sensor.c``'s check): sigmas >= 0, the kind's own (fc below Nyquist)."""
        if self.kind not in SENSORS:
            return [([f"{key}.kind"], f"{key}.kind must be one of {', '.join(SENSORS)}, got {self.kind!r}")]
        errs: Errors = []
        for nm in ("sigma_q", "sigma_qdot", "sigma_fast"):
            if not getattr(self, nm) >= 0:
                errs.append(([f"{key}.{nm}"], f"{key}.{nm} (standard deviation) must be >= 0, got "
                              f"{getattr(self, nm)!r}"))
        if not -1 <= self.seed < 1 << 63:
            errs.append(([f"{key}.seed"], f"{key}.seed must be -1 (the run's seed) or an integer in "
                          f"[0, 2^63), got {self.seed!r}"))
        return errs + blocks.SENSORS[self.kind].validate(self, key, dt)


Sensor = make_dataclass("Sensor", [
    ("kind", str, field(default="none")),
    ("sigma_q", float, field(default=0.0)),
    ("sigma_qdot", float, field(default=0.0)),
    ("sigma_fast", float, field(default=0.0)),
    ("seed", int, field(default=-1)),
] + _kind_fields(blocks.SENSORS), bases=(_SensorBase,))
Sensor.__module__, Sensor.__doc__ = __name__, _SensorBase.__doc__


def sensor_seed(p: Any, run_seed: int) -> int:
    """The noise stream of a run: ``p.sensor.seed``, or the run's seed where it is -1 (the default)."""
    s = int(p.sensor.seed)
    return int(run_seed) if s < 0 else s


# ------------------------------------------------------------------- Params
MAX_BYTES_DEFAULT = 4 << 30
ENV_MAX_BYTES = "SATEXP_MAX_BYTES"


class _ParamsBase:
    """Every number of one closed loop (mirror of ``sx_params``), nested per block.

    The fields are built from :mod:`satexp.blocks`: ``plant, dt, t_final,
    bound, x0``, one table per plant kind (its ``TABLE``, under its name),
    then ``actuator, reference, controller, nn, fast, nnf``.
    """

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
        """Raise :class:`ParamError` (one line naming the key) unless valid; return self, marked validated.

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
        return self.mark_validated()

    def _fingerprint(self) -> bytes:
        """Every value of every field (nested tables and lists too), as bytes."""
        return pickle.dumps([getattr(self, f.name) for f in dataclasses.fields(self)], 5)  # type: ignore[arg-type]

    def mark_validated(self) -> Params:
        """Record that these exact values passed :func:`check_params` (the spec layer calls it after its
        own check, which blames the file and key); any later change to any field drops the mark."""
        self.__dict__["_validated"] = self._fingerprint()
        return self  # type: ignore[return-value]

    @property
    def validated(self) -> bool:
        """True while the values are exactly those that passed validation (no silent trust: a
        :class:`Params` built or edited by hand is not validated until checked)."""
        tok = self.__dict__.get("_validated")
        return tok is not None and tok == self._fingerprint()

    def ensure_valid(self, where: str = "Params") -> Params:
        """Validate unless already validated with these values: what every engine entry calls.

        Raises
        ------
        ParamError
        """
        return self if self.validated else self.validate(where)  # type: ignore[return-value]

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


Params = make_dataclass("Params", [
    ("plant", str, field(default="pendulum")),
    ("dt", float, field(default=1e-3)),  # Sec. 3.5, Appendix A time_step
    ("t_final", float, field(default=20.0)),  # horizon [s]
    ("bound", float, field(default=1e6)),  # divergence bound on |plant state|; <= 0 disables
    ("x0", list[float], field(default_factory=lambda: [0.0, 0.0])),  # initial [q, q'] (Sec. 3.5: [0, 0])
] + [(name, cls, field(default_factory=cls)) for name, cls in PLANT_TYPES.items()] + [
    ("actuator", Actuator, field(default_factory=Actuator)),
    ("reference", Reference, field(default_factory=Reference)),
    ("controller", Controller, field(default_factory=Controller)),
    ("nn", NN, field(default_factory=NN)),
    ("fast", FastLoop, field(default_factory=FastLoop)),
    ("nnf", NN, field(default_factory=lambda: NN(n_hidden=20, S=0.001, k=1e-6, v0_range=(-15.0, 16.0)))),
    ("sensor", Sensor, field(default_factory=Sensor)),  # measurement noise (issue 15 item 4); none: the text
], bases=(_ParamsBase,))
Params.__module__, Params.__doc__ = __name__, _ParamsBase.__doc__


def _strip_key(msg: str, key: str) -> str:
    """Messages start with their key for the spec's blame; drop it when the caller prints the key."""
    return msg[len(key) + 1:].lstrip() if msg.startswith(key + " ") else msg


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
    errs += plant.validate(p.plant) or finite_errors(plant, p.plant)
    for other in getattr(p.plant_type, "USES", ()):  # tables the plant's controller model reads
        errs += getattr(p, other).validate(other) or finite_errors(getattr(p, other), other)
    errs += p.actuator.validate("actuator")
    errs += p.reference.validate("reference", p.nj)
    errs += p.nn.validate("nn")
    errs += p.fast.validate("fast")
    errs += p.nnf.validate("nnf")
    if p.dt > 0:
        errs += p.sensor.validate("sensor", p.dt)
    act = blocks.ACTUATORS.get(p.actuator.kind)
    if act is not None:  # the limits, the slope and the live kind's own fields: finite, as in C
        errs += finite_errors(p.actuator, "actuator", ["tau_max", "tau_min", "slope"] + [f.name for f in act.FIELDS],
                              [f.name for f in act.FIELDS if f.infinite_ok])
    law = blocks.LAWS.get(p.controller.law)
    if law is not None:
        errs += finite_errors(p.controller, "controller", [f.name for f in law.FIELDS],
                              [f.name for f in law.FIELDS if f.infinite_ok])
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


@functools.lru_cache(maxsize=None)
def _infinite_ok() -> frozenset[str]:
    """Fields a block declares may be +-inf (``Field.infinite_ok``: lock-in-place's ``t_fail = inf``, never)."""
    return frozenset(f.name for table in (blocks.ACTUATORS, blocks.LAWS) for m in table.values()
                     for f in getattr(m, "FIELDS", ()) if f.infinite_ok)


def leaf_errors(p: Any, prefix: str = "") -> Errors:
    """Every field of ``p`` (and its nested tables) against its annotation: types and finite numbers.

    So a :class:`Params` built in code meets the same rules as a spec (``S = "5"``, ``dt = None``,
    ``n_hidden = True``, ``Kv = ["20"]`` and ``S = inf`` are refused with the key), on either engine alike.
    A field a block declares ``infinite_ok`` may be +-inf (never NaN), as in C.
    """
    errs: Errors = []
    inf_ok = _infinite_ok()
    for name, kind, tp in _leaf_plan(type(p)):
        v = getattr(p, name)
        if kind != "dc" and _fast_ok(v, kind):
            continue
        if kind == "f" and name in inf_ok and type(v) is float and math.isinf(v):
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
    nsens: int = 0


ACTUATOR_NSTATE = {name: int(m.NSTATE) for name, m in blocks.ACTUATORS.items()}
"""Actuator kind -> state doubles per channel (``NSTATE`` of its module; checked against C at import)."""
LAW_NSTATE_PER_JOINT = {name: int(m.NSTATE_PER_JOINT) for name, m in blocks.LAWS.items()}
"""Tracking law -> its continuous states per joint (``NSTATE_PER_JOINT`` of its module)."""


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
    nsens = int(getattr(blocks.SENSORS.get(p.sensor.kind), "NSTATE", 0)) * nx  # the sensor's state
    work = nstate + 3 * off_W + (p.nn.n_hidden + 1) + (p.nnf.n_hidden + 1 if nfast else 0) + nact + nsens
    return Sizes(nj=nj, ny=ny, nx=nx, nu=nu, nfast=nfast, nxc=nxc, nact=nact, nn_in=2 * ny, nnf_in=9 if nfast else 0,
                 nw=nw, nwf=nwf, off_c=off_c, off_W=off_W, off_WF=off_WF, nrk=off_W, nstate=nstate, nref=3 * nj,
                 work_len=work, nlaw=nlaw, off_law=off_law, nsens=nsens)


def signal_width(p: Params) -> int:
    """Doubles written per sample into the signal columns (every signal, plus t).

    Arithmetic on the sizes, never a label per weight (``catalogue(p)`` would build 10⁹ strings for
    ``nn.n_hidden = 1e9``): the catalogue of the same plant and law with no hidden neurons (cached, a few
    dozen entries), plus the weights, whose widths are linear in the layer sizes -- W is (L+1) x nj, W_F is
    (L_F+1).  tests/test_limits.py checks it equals ``1 + sum(i.width for i in catalogue(p))`` on every case.
    """
    from .signals import _catalogue

    nj, nfast = p.nj, p.nfast
    base = sum(info.width for info in _catalogue(p.plant, p.controller.law, 0, 0, str(p.sensor.kind)))
    return 1 + base + int(p.nn.n_hidden) * nj + (int(p.nnf.n_hidden) if nfast else 0)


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
_NESTED: dict[str, type] = {f.name: f.type for f in dataclasses.fields(Params)  # type: ignore[misc]
                            if isinstance(f.type, type) and dataclasses.is_dataclass(f.type)}
"""Params field -> its table's dataclass (every plant table, actuator, ..., nnf), derived from the fields."""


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
        A plant kind with a ``BASE`` in its module (``"pendulum"``, ``"twolink"``, ``"flexible"``, ...).

    Returns
    -------
    Params
        The PD-only case (NNs off); set ``nn.on`` / ``nnf.on`` for the NN case.
    """
    mod = blocks.PLANTS.get(plant)
    if mod is None or getattr(mod, "BASE", None) is None:
        raise ValueError(f"unknown plant {plant!r}; expected one of {tuple(BASE_PLANTS)}")
    p = Params()
    p.plant = plant
    for k, v in mod.BASE.items():  # the module's overrides, applied in place (a nested table as a dict)
        if isinstance(v, dict):
            table = getattr(p, k)
            for fk, fv in v.items():
                if not hasattr(table, fk):
                    raise TypeError(f"{plant} BASE: {k}.{fk} is not a field")
                setattr(table, fk, list(fv) if isinstance(fv, list) else fv)
        else:
            setattr(p, k, list(v) if isinstance(v, list) else v)
    return p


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


BASE_PLANTS = tuple(n for n, m in blocks.PLANTS.items() if getattr(m, "BASE", None) is not None)
"""Plants whose module gives the text's case (``BASE``): each is a named base of the specs."""
BASES: dict[str, Any] = {**{n: (lambda n=n: defaults(n)) for n in BASE_PLANTS},
                         "flexible_appendix": appendix_flexible}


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
