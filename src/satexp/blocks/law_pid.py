"""PID = the PD law of the plant's family plus an integral term, with the anti-windup schemes of Sec. 1.2.

Parameters, metadata and reference ops; C twin ``sx_law_pid.c``.  u_p = w of the PD law (3.9) or (4.7), e_i =
y_d - y per joint, u_i the integrator state (torque units):

=====================  ==========================================  ==========================
scheme                 command w                                   u_i'
=====================  ==========================================  ==========================
``none``               u_p + u_i                                   Ki e_i
``vlpi``               u_p + clamp_e(u_i) (Safaric, Sec. 1.2)      Ki e_i, u_i := clamp_e(u_i)
``vlpi_zero``          u_p + clamp0_e(u_i) (second reading: the    Ki e_i, u_i := clamp0_e(u_i)
                       clamp never drives u_i past 0)
``conditional``        u_p + u_i                                   0 while saturated and
                                                                   e_i (u_p + u_i) > 0, else Ki e_i
``limited``            u_p + u_i                                   Ki e_i - K_dz dz_c(u_i) (Fig. 1.3)
``tracking_a``         sat_c(u_p + u_i)                            Ki e_i + (sat_c(v) - v)/T_t (Fig. 1.4a)
``tracking_b``         u_p + u_i                                   Ki e_i - dz_c(v)/T_t (Fig. 1.4b)
``modified_tracking``  sat_c(u_p + u_i)                            Ki e_i + (sat_c(v') - v')/T_t,
                                                                   v' = sat_c(u_p) + u_i (Fig. 1.5)
=====================  ==========================================  ==========================

Ki e_i, u_p and the saturation flag are held over the step; u_i is integrated
by the plant's RK4 step.  The choices the text leaves open: docs/fidelity.md.
"""

from __future__ import annotations

import math
from typing import Any

from . import law_brunovsky, law_lagrange
from ._base import Errors, Field, PlantParams, Signal, length, per_joint
from .linalg import Vec

ANTIWINDUP = ("none", "vlpi", "conditional", "limited", "tracking_a", "tracking_b", "modified_tracking", "vlpi_zero")
"""Anti-windup schemes of Sec. 1.2 (``sx_antiwindup_kind``)."""

NAME = "pid"
C_ENUM = "SX_LAW_PID"
C_VALUE = 3
NSTATE_PER_JOINT = 1
"""Continuous states per joint (``sx_law_ops.nstate``), checked against ``sx_sim_sizes`` at import."""
FIELDS: tuple[Field, ...] = (
    Field("antiwindup", "none", "the scheme of Sec. 1.2 (ANTIWINDUP)"),
    Field("Ki", [0.0], "u_i' = Ki (y_d - y) + anti-windup"),
    Field("Tt", 1.0, "tracking time constant T_t (Figs. 1.3-1.5)"),
    Field("u_min", -5.0, "the controller's model of the command range (3.31)"),
    Field("u_max", 5.0, ""),
    Field("Kdz", 100.0, "dead-zone gain of the limited integrator (Fig. 1.3), 'sufficiently high' "
          "(Sec. 1.2; docs/fidelity.md 5.1), 1/s"),
)
"""Its own fields of the ``controller`` table (``sx_controller_params``)."""
SIGNALS: tuple[Signal, ...] = (Signal("u_i", "controller", per_joint("u_i"), "N·m",
                                    "PID integrator output u_i, after its anti-windup scheme (Sec. 1.2)"),)


def available(pt: type[PlantParams]) -> bool:
    """Every plant: the PD law of its family (:func:`base_law`) plus an integral term."""
    return True


def validate(c: Any, key: str, nj: int) -> Errors:
    """Checks of its own fields (the C ops' ``check``)."""
    errs: Errors = []
    if c.antiwindup not in ANTIWINDUP:
        errs.append(([f"{key}.antiwindup"], f"{key}.antiwindup must be one of {', '.join(ANTIWINDUP)}, "
                     f"got {c.antiwindup!r}"))
    errs += length(c.Ki, nj, f"{key}.Ki", "one integral gain per joint", also="plant")
    if isinstance(c.Ki, (list, tuple)) and not all(k >= 0 for k in c.Ki):
        errs.append(([f"{key}.Ki"], f"{key}.Ki must be >= 0, got {list(c.Ki)!r}"))
    if not (c.Tt > 0 and math.isfinite(c.Tt)):
        errs.append(([f"{key}.Tt"], f"{key}.Tt (tracking time constant) must be > 0, got {c.Tt!r}"))
    if not (c.Kdz > 0 and math.isfinite(c.Kdz)):
        errs.append(([f"{key}.Kdz"], f"{key}.Kdz (dead-zone gain of the limited integrator) must be > 0, "
                     f"got {c.Kdz!r}"))
    if not c.u_min < c.u_max:
        errs.append(([f"{key}.u_min", f"{key}.u_max"],
                     f"{key}.u_min must be < {key}.u_max, got {c.u_min!r} >= {c.u_max!r}"))
    return errs


def base_law(pt: type[PlantParams]) -> str:
    """The PD law the PID law extends on a plant: ``"brunovsky"`` or ``"lagrange"`` (``sx_law_pid.c``)."""
    return "brunovsky" if law_brunovsky.available(pt) else "lagrange"


NHELD = 3  # held per joint: [rate = Ki e_i, u_p, vlpi's clamped u_i]


def nstate(p: Any) -> int:
    """One integrator per joint."""
    return p.nj


def init(p: Any) -> Vec:
    """u_i(0) = 0."""
    return [0.0] * p.nj


def sat_c(p: Any, v: float) -> float:
    """The controller's model of the command range [u_min, u_max]."""
    c = p.controller
    if v > c.u_max:
        return c.u_max
    if v < c.u_min:
        return c.u_min
    return v


def dz_c(p: Any, v: float) -> float:
    """Its dead zone, dz_c(v) = v - sat_c(v) (Figs. 1.3, 1.4b)."""
    return v - sat_c(p, v)


def output(p: Any, plant: object, x: Vec, ref: Vec, xc: Vec) -> dict[str, object]:
    """The PD law's signals with w = the PID command; ``held`` [3 nj], ``u_i`` [nj]."""
    brunovsky = base_law(p.plant_type) == "brunovsky"
    lo = (law_brunovsky if brunovsky else law_lagrange).output(p, plant, x, ref)
    c = p.controller
    e, w = lo["e"], lo["w"]
    assert isinstance(e, list) and isinstance(w, list)
    nj = p.nj
    held = [0.0] * (NHELD * nj)
    ui_out = [0.0] * nj
    w_out = list(w)
    aw = c.antiwindup
    for j in range(nj):
        ei = -e[j] if brunovsky else e[j]  # y_d - y
        up = w[j]
        ui = xc[j]
        rate = c.Ki[j] * ei
        if aw in ("none", "limited", "tracking_b"):
            w_out[j] = up + ui
        elif aw == "vlpi":  # Sec. 1.2, steps 2-5
            if ei > 0.0 and c.u_max - up < ui:
                ui = c.u_max - up
            elif ei < 0.0 and c.u_min - up > ui:
                ui = c.u_min - up
            w_out[j] = up + ui
        elif aw == "vlpi_zero":  # the same limit; the clamp never drives u_i past 0 (the same comparisons as C)
            if ei > 0.0 and c.u_max - up < ui:
                lim = c.u_max - up
                if lim < 0.0:
                    lim = 0.0
                if ui > lim:
                    ui = lim
            elif ei < 0.0 and c.u_min - up > ui:
                lim = c.u_min - up
                if lim > 0.0:
                    lim = 0.0
                if ui < lim:
                    ui = lim
            w_out[j] = up + ui
        elif aw == "conditional":
            v = up + ui
            if (v > c.u_max or v < c.u_min) and ei * v > 0.0:
                rate = 0.0
            w_out[j] = v
        else:  # tracking_a, modified_tracking: the controller output is limited
            w_out[j] = sat_c(p, up + ui)
        ui_out[j] = ui
        held[j], held[nj + j], held[2 * nj + j] = rate, up, ui
    lo["w"] = w_out
    lo["u_i"] = ui_out
    lo["held"] = held
    return lo


def rhs(p: Any, held: Vec, xc: Vec) -> Vec:
    """u_i' with the held inputs."""
    c = p.controller
    nj = p.nj
    aw = c.antiwindup
    out = [0.0] * nj
    for j in range(nj):
        rate, up, ui = held[j], held[nj + j], xc[j]
        it = 1.0 / c.Tt
        if aw in ("none", "vlpi", "vlpi_zero", "conditional"):
            out[j] = rate
        elif aw == "limited":  # Fig. 1.3
            out[j] = rate - c.Kdz * dz_c(p, ui)
        elif aw == "tracking_a":  # Fig. 1.4a
            v = up + ui
            out[j] = rate + it * (sat_c(p, v) - v)
        elif aw == "tracking_b":  # Fig. 1.4b
            v = up + ui
            out[j] = rate - it * dz_c(p, v)
        else:  # modified_tracking, Fig. 1.5
            v = sat_c(p, up) + ui
            out[j] = rate + it * (sat_c(p, v) - v)
    return out


def commit(p: Any, held: Vec, xc: Vec) -> Vec:
    """VLPI: the integrator takes the clamped value the output used (before the RK4 step)."""
    if p.controller.antiwindup not in ("vlpi", "vlpi_zero"):
        return xc
    nj = p.nj
    return [held[2 * nj + j] for j in range(nj)]
