"""Parameters of one closed loop: the Python mirror of ``sx_params`` (csrc/satexp.h).

One :class:`Params` describes one case of one experiment completely: plant,
actuator, tracking law, NN compensator(s), fast loop, initial conditions and
horizon.  Both engines (the C core through :mod:`satexp.engines.cbinding` and the numpy
reference :mod:`satexp.engines.reference`) take the same object, so a spec resolves to
exactly one thing that is simulated twice.

Defaults are the numbers of the dissertation; every field names the equation
or section it comes from.  :func:`defaults` returns the default parameters of a
plant; the experiment specs in ``experiments/*.toml`` override them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

PLANTS = ("pendulum", "twolink", "flexible")
LAWS = ("brunovsky", "lagrange")

PLANT_CODE = {"pendulum": 1, "twolink": 2, "flexible": 3}
LAW_CODE = {"brunovsky": 1, "lagrange": 2}


@dataclass
class Actuator:
    """Saturation (1.1) with limits tau_min < tau_max and slope m."""

    tau_max: float = 5.0  # (3.31)
    tau_min: float = -5.0  # (3.31)
    slope: float = 1.0  # m, (1.1)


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


@dataclass
class Reference:
    """Desired trajectory, one entry per joint.

    ``kind = "sine"``: yd_j = amp_j sin(omega t + phase_j) (Sec. 3.5, 4.4, 6.6.1).
    ``kind = "bangbang"``: rest-to-rest +a/-a acceleration profile out to theta_f
    and back, a = 4 theta_f / T^2 (Sec. 6.6.2; an assumption, docs/fidelity.md).
    """

    kind: str = "sine"
    amp: list[float] = field(default_factory=lambda: [1.0])
    omega: float = 1.0
    phase: list[float] = field(default_factory=lambda: [0.0])
    theta_f: float = 1.0
    T: float = 2.0


@dataclass
class Params:
    """Every number of one closed loop (mirror of ``sx_params``)."""

    plant: str = "pendulum"
    law: str = "brunovsky"
    dt: float = 1e-3  # Sec. 3.5, Appendix A time_step
    t_final: float = 20.0  # horizon [s]
    actuator: Actuator = field(default_factory=Actuator)
    reference: Reference = field(default_factory=Reference)

    # pendulum (3.30): x2' = -a x1^3 - b x2 + g tau
    pend_a: float = 5.0
    pend_b: float = 2.0
    pend_g: float = 1.0
    # two-link arm (4.25), disturbance (4.27)
    m1: float = 1.8
    m2: float = 2.0
    l1: float = 1.0
    l2: float = 1.0
    td_amp: list[float] = field(default_factory=lambda: [2.0, 2.0])
    td_omega: float = 1.0
    # flexible link, Appendix A
    flex_d: float = 0.0091  # flexibleR_dyn: qdd = -0.0091 qd + 0.4541 tau
    flex_g: float = 0.4541
    eps: float = 0.26  # (6.46)
    AF: list[float] = field(
        default_factory=lambda: [0, 0, 1, 0, 0, 0, 0, 1, -2238.1, 13051, 0, 0, 815.7292, -6860.2, 0, 0]
    )
    BF: list[float] = field(default_factory=lambda: [0, 0, 3.249, 14.7183])
    KffT_inv: list[float] = field(default_factory=lambda: [1.0511, 0, 0, 0.0657])
    Hff_inv: list[float] = field(default_factory=lambda: [0.001386, 0.002637, 0.002637, 0.007235])
    Vfr: list[float] = field(default_factory=lambda: [-0.042, 0.337])
    Bf: list[float] = field(default_factory=lambda: [3.2497, 14.7183])

    # initial conditions
    x0: list[float] = field(default_factory=lambda: [0.0, 0.0])
    zeta0: list[float] = field(default_factory=lambda: [0.1, 0.1, 0.1, 0.1])  # Appendix A xF
    zeta_hat0: list[float] = field(default_factory=lambda: [-0.001] * 4)  # Appendix A xFE
    uF0: float = 1.0  # Appendix A uF[0][0] = 1

    # tracking loop
    Kv: list[float] = field(default_factory=lambda: [10.0])  # Sec. 3.5
    lam: list[float] = field(default_factory=lambda: [2.0, 1.0])  # K = [2, 1], Sec. 3.5
    fhat: bool = True  # Sec. 3.5: fhat = f
    robust: bool = False  # Sec. 3.5: v = 0
    fM: float = 0.0
    tauM: float = 0.0
    nn: NN = field(default_factory=NN)

    # fast loop (flexible only)
    fast_on: bool = False
    KF: list[float] = field(default_factory=lambda: [0.0] * 4)
    robust_F: bool = False
    epsM: float = 0.0
    fast_err: str = "zeta"  # "zeta" (6.35 text) or "zeta_tilde" (Appendix A)
    nnf: NN = field(default_factory=lambda: NN(n_hidden=20, S=0.001, k=1e-6, v0_range=(-15.0, 16.0)))

    open_loop: bool = False
    bound: float = 1e6  # divergence bound on |state|

    # ----------------------------------------------------------- derived sizes
    @property
    def nj(self) -> int:
        """Number of joints / tracked outputs."""
        return 2 if self.plant == "twolink" else 1

    @property
    def nx(self) -> int:
        """Number of plant states (slow states for the flexible link)."""
        return 2 * self.nj

    @property
    def nn_in(self) -> int:
        """NN input size: [x_d, e] (3.13), [q_d, qd_d, e, e_dot] (4.11), (6.20)."""
        return 2 * self.nx

    @property
    def nnf_in(self) -> int:
        """NN_F input size: [zeta, zeta_tilde, u_F(previous sample)], Appendix A x_NNF."""
        return 9 if self.plant == "flexible" else 0

    @property
    def n_samples(self) -> int:
        """Samples t = k dt, k = 0..round(t_final/dt)."""
        return round(self.t_final / self.dt) + 1

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form (resolved spec), JSON/TOML friendly."""
        return dataclasses.asdict(self)

    def replace(self, **kw: Any) -> Params:
        """Copy with fields replaced (deep for nested dataclasses)."""
        d = self.to_dict()
        d.update(kw)
        return from_dict(d)


def from_dict(d: dict[str, Any]) -> Params:
    """Build :class:`Params` from its :meth:`Params.to_dict` form."""
    d = dict(d)
    for key, cls in (("actuator", Actuator), ("reference", Reference), ("nn", NN), ("nnf", NN)):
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
            law="lagrange",
            t_final=20.0,
            actuator=Actuator(10.0, -10.0, 1.0),  # (4.26)
            reference=Reference(kind="sine", amp=[1.0, 1.0], omega=1.0, phase=[0.0, math.pi / 2]),
            x0=[0.0, 0.0, 0.0, 0.0],
            Kv=[500.0, 500.0],
            lam=[10.0, 10.0],
            fhat=False,  # Sec. 4.4: fhat = 0
            nn=NN(n_hidden=40, S=2.0, k=0.002),  # (4.28)
        )
    if plant == "flexible":
        return Params(
            plant="flexible",
            law="brunovsky",
            t_final=18.0,  # Appendix A tfinal
            actuator=Actuator(2.5, -2.5, 1.0),  # (6.47)
            Kv=[12.0],  # Sec. 6.6.1
            lam=[1.0, 1.0],  # Sec. 6.6.1
            fhat=True,  # Appendix A: Fhat = -0.0091 x2 (= f)
            nn=NN(n_hidden=10, S=35.0, k=0.6, v0_range=(-20.0, 20.0)),  # (6.48), Sec. 6.6
            fast_on=True,
            KF=[-0.01085, 0.1223, 0.0047, 0.0474],  # Sec. 6.6.1
            epsM=0.01,  # (6.49)
            nnf=NN(n_hidden=20, S=0.001, k=1e-6, v0_range=(-15.0, 16.0)),  # (6.49), Sec. 6.6
        )
    raise ValueError(f"unknown plant {plant!r}; expected one of {PLANTS}")


def appendix_flexible() -> Params:
    """The flexible-link parameter set of Appendix A (where it differs from Sec. 6.6.1).

    Kv = 10, Lambda = [2, 1], S = 20, k = 2, G = 18, h = 0.2, f_M = 1.5 (v_R
    zeroed), K_F = [KpF, KdF], NN_F v0 in [-15, 15].  See docs/fidelity.md.
    """
    p = defaults("flexible")
    p.Kv = [10.0]
    p.lam = [2.0, 1.0]
    p.nn = NN(on=False, n_hidden=10, S=20.0, k=2.0, v0_range=(-20.0, 20.0))
    p.fM = 1.5
    p.KF = [-0.18479716427186, 1.12229191902755, 0.04679366635748, 0.47433958126960]
    p.nnf = NN(on=False, n_hidden=20, S=18.0, k=0.2, v0_range=(-15.0, 15.0))
    p.fast_err = "zeta_tilde"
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
