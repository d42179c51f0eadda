"""PID = the PD law of the plant's family plus an integral term, with the anti-windup schemes of Sec. 1.2.

The mirror of ``sx_law_pid.c``.  u_p = w of the PD law (3.9) or (4.7), e_i =
y_d - y per joint, u_i the integrator state (torque units):

=====================  ==========================================  ==========================
scheme                 command w                                   u_i'
=====================  ==========================================  ==========================
``none``               u_p + u_i                                   Ki e_i
``vlpi``               u_p + clamp_e(u_i) (Safaric, Sec. 1.2)      Ki e_i, u_i := clamp_e(u_i)
``conditional``        u_p + u_i                                   0 while saturated and
                                                                   e_i (u_p + u_i) > 0, else Ki e_i
``limited``            u_p + u_i                                   Ki e_i - dz_c(u_i)/T_t (Fig. 1.3)
``tracking_a``         sat_c(u_p + u_i)                            Ki e_i + (sat_c(v) - v)/T_t (Fig. 1.4a)
``tracking_b``         u_p + u_i                                   Ki e_i - dz_c(v)/T_t (Fig. 1.4b)
``modified_tracking``  sat_c(u_p + u_i)                            Ki e_i + (sat_c(v') - v')/T_t,
                                                                   v' = sat_c(u_p) + u_i (Fig. 1.5)
=====================  ==========================================  ==========================

Ki e_i, u_p and the saturation flag are held over the step; u_i is integrated
by the plant's RK4 step.  The choices the text leaves open: docs/fidelity.md.
"""

from __future__ import annotations

from ...core.params import Params, pid_base_law
from . import law_brunovsky, law_lagrange
from .linalg import Vec

NHELD = 3  # held per joint: [rate = Ki e_i, u_p, vlpi's clamped u_i]


def nstate(p: Params) -> int:
    """One integrator per joint."""
    return p.nj


def init(p: Params) -> Vec:
    """u_i(0) = 0."""
    return [0.0] * p.nj


def sat_c(p: Params, v: float) -> float:
    """The controller's model of the command range [u_min, u_max]."""
    c = p.controller
    if v > c.u_max:
        return c.u_max
    if v < c.u_min:
        return c.u_min
    return v


def dz_c(p: Params, v: float) -> float:
    """Its dead zone, dz_c(v) = v - sat_c(v) (Figs. 1.3, 1.4b)."""
    return v - sat_c(p, v)


def output(p: Params, plant: object, x: Vec, ref: Vec, xc: Vec) -> dict[str, object]:
    """The PD law's signals with w = the PID command; ``held`` [3 nj], ``u_i`` [nj]."""
    brunovsky = pid_base_law(p.plant) == "brunovsky"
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


def rhs(p: Params, held: Vec, xc: Vec) -> Vec:
    """u_i' with the held inputs."""
    c = p.controller
    nj = p.nj
    aw = c.antiwindup
    out = [0.0] * nj
    for j in range(nj):
        rate, up, ui = held[j], held[nj + j], xc[j]
        it = 1.0 / c.Tt
        if aw in ("none", "vlpi", "conditional"):
            out[j] = rate
        elif aw == "limited":  # Fig. 1.3
            out[j] = rate - it * dz_c(p, ui)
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


def commit(p: Params, held: Vec, xc: Vec) -> Vec:
    """VLPI: the integrator takes the clamped value the output used (before the RK4 step)."""
    if p.controller.antiwindup != "vlpi":
        return xc
    nj = p.nj
    return [held[2 * nj + j] for j in range(nj)]
