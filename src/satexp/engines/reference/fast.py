"""The fast loop of the composite controller, Ch. 6: the mirror of ``sx_fast.c``.

u_F = -K_F zeta - NN_F - v_F (6.30), v_F = sign(B_F^T zeta) eps_M (6.34),
tau_F = actuator(u_F) (6.10) on the plant's own fast channel, or tau = actuator(u_bar + u_F)
on a channel shared with the slow torque and tau_F = tau - tau_bar;
W_F' = (1/eps)(Gamma sigma_F e^T B_F - h Gamma ||e|| W_F) (6.35); the estimator
zeta_hat' = (A_S zeta_hat + B_F uest) / eps with A_S = A_F - B_F K_F (6.32),
uest = u_F + NN_F (+ K_F zeta for the stable estimator); zeta, q_f, q_f' from the
plant's ``fast`` hook (Sec. 6.2).
"""

from __future__ import annotations

from ...core.params import Params
from ...blocks.linalg import Vec, dot, mat_mul, mat_vec, norm, sign
from .nn import nn_output, sigma


def A_S(p: Params) -> Vec:
    """Stable closed-loop matrix A_S = A_F - B_F K_F [4x4], eq. (6.32)."""
    q = p.flexible
    return [q.AF[i * 4 + j] - q.BF[i] * p.fast.KF[j] for i in range(4) for j in range(4)]


def KH(p: Params) -> Vec:
    """Ktilde_ff^{-1} Hbar_ff^{-1} [2x2]."""
    return mat_mul(p.flexible.KffT_inv, 2, 2, p.flexible.Hff_inv, 2)


def xi_bar(p: Params, kh: Vec, qr_dot: float, tau: float) -> Vec:
    """Quasi-steady state zeta_bar = Ktilde^{-1} Hbar^{-1} (-Vbar_fr q_r' + Bbar_f tau), Sec. 6.2."""
    q = p.flexible
    vb = [-q.Vfr[0] * qr_dot + q.Bf[0] * tau, -q.Vfr[1] * qr_dot + q.Bf[1] * tau]
    return mat_vec(kh, 2, 2, vb)


def w_F(p: Params, zeta: Vec) -> float:
    """Fast stabiliser -K_F zeta, first term of eq. (6.30)."""
    return -dot(p.fast.KF, zeta)


def robust(p: Params, zeta: Vec) -> float:
    """v_F = sign(B_F^T zeta) eps_M, eq. (6.34)."""
    return sign(dot(p.flexible.BF, zeta)) * p.fast.epsM if p.fast.robust else 0.0


def output(p: Params, plant: object, kh: Vec, VF: Vec, vF0: Vec, x: Vec, zh: Vec, WF: Vec, tau: float,
           u_slow: float, uF_prev: float, act: object, act_state: Vec, t: float,
           x_true: Vec | None = None) -> dict[str, object]:
    """Every fast-loop signal of one sample, the held inputs and the learning signal of (6.35).

    ``tau`` and ``u_slow`` are tau_bar = sat(u_bar) and u_bar of the channel the
    fast torque shares (the coupled arm), or of joint 0; the returned ``u_in``
    and ``cmd_in`` are what the plant's fast input channel gets.  ``x`` is what the controller
    measures; under a sensor (``x_true`` given: the true state) the signals ``tip``, ``qf`` and
    ``qf_dot`` are from the true state, as ``sx_fast_output``.
    """
    q, f = p.flexible, p.fast
    LF = p.nnf.n_hidden
    xb = xi_bar(p, kh, x[1], tau)  # Sec. 6.2, from the slow torque
    zeta, qf, qf_dot = plant.fast(p, x, xb)  # type: ignore[attr-defined]  # what the controller measures
    if x_true is not None:  # a sensor: the recorded modes are the true ones
        _, qf, qf_dot = plant.fast(p, x_true, xi_bar(p, kh, x_true[1], tau))  # type: ignore[attr-defined]
    zt = [zeta[i] - zh[i] for i in range(4)]
    sF = sigma(VF, vF0, 9, LF, zeta + zt + [uF_prev]) if p.nnf.on else []  # Appendix A x_NNF
    if f.on and not p.controller.open_loop:
        wF = w_F(p, zeta)
        vF = robust(p, zeta)
        nnf = nn_output(WF, LF, 1, sF)[0] if p.nnf.on else 0.0
        uF = wF - nnf - vF  # (6.30)
    else:
        wF = vF = nnf = uF = 0.0
    if plant.fast_in < p.nj:  # type: ignore[attr-defined]  # one actuator for u_bar + u_F
        uc = u_slow + uF
        tc = act.output(p.actuator, act_state, t, uc)  # type: ignore[attr-defined]
        tauF = tc - tau  # the fast share of the one torque (6.10)
        u_in, cmd_in = tc, uc
    else:  # the fast subsystem's own input: tau_F = sat(u_F) (6.10)
        tauF = act.output(p.actuator, act_state, t, uF)  # type: ignore[attr-defined]
        u_in, cmd_in = tauF, uF
    uest = uF + nnf  # Appendix A: BF*(tauF + NNF) with tauF := uF
    if f.estimator == "stable":  # + the output injection B_F K_F zeta (docs/fidelity.md)
        uest = uest + dot(f.KF, zeta)
    err = zt if f.err == "zeta_tilde" else zeta
    aF = p.nnf.S * dot(err, q.BF) / q.eps if p.nnf.on else 0.0  # (6.35)
    cF = p.nnf.k * p.nnf.S * norm(err) / q.eps if (p.nnf.on and p.nnf.emod) else 0.0
    return {"zeta": list(zeta), "zeta_hat": list(zh), "zeta_tilde": zt, "xi_bar": xb, "qf": qf, "qf_dot": qf_dot,
            "w_F": wF, "v_F": vF, "u_F": uF, "tau_F": tauF, "delta_F": tauF - uF, "nnf_out": nnf,
            "sigmaF": sF, "uest": uest, "aF": aF, "cF": cF, "tip": (x if x_true is None else x_true)[0], "u_in": u_in, "cmd_in": cmd_in}


def rhs(p: Params, AS: Vec, zh: Vec, uest: float) -> Vec:
    """Estimator (Appendix A flexibleFE_dyn with A_S of (6.32)): (A_S zeta_hat + B_F uest) / eps."""
    ie = 1.0 / p.flexible.eps
    Az = mat_vec(AS, 4, 4, zh)
    return [ie * (Az[i] + p.flexible.BF[i] * uest) for i in range(4)]
