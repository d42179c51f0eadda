"""The fast loop of the composite controller, Ch. 6: the mirror of ``sx_fast.c``.

u_F = -K_F zeta - NN_F - v_F (6.30), v_F = sign(B_F^T zeta) eps_M (6.34),
tau_F = actuator(u_F) (6.10), W_F' = (1/eps)(Gamma sigma_F e^T B_F - h Gamma ||e|| W_F)
(6.35); the estimator zeta_hat' = (A_S zeta_hat + B_F (u_F + NN_F)) / eps with
A_S = A_F - B_F K_F (6.32); flexible-mode outputs of Sec. 6.2 and (6.9).
"""

from __future__ import annotations

from ...core.params import Params
from .linalg import Vec, dot, mat_mul, mat_vec, norm, sign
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


def output(p: Params, kh: Vec, VF: Vec, vF0: Vec, x: Vec, zh: Vec, WF: Vec, tau: float, uF_prev: float,
           act: object, act_state: Vec, t: float) -> dict[str, object]:
    """Every fast-loop signal of one sample, the held inputs and the learning signal of (6.35)."""
    q, f = p.flexible, p.fast
    zeta = x[2:6]
    LF = p.nnf.n_hidden
    zt = [zeta[i] - zh[i] for i in range(4)]
    xb = xi_bar(p, kh, x[1], tau)
    e2 = q.eps * q.eps
    qf = [e2 * (zeta[i] + xb[i]) for i in range(2)]  # (6.9)
    qf_dot = [q.eps * zeta[2 + i] for i in range(2)]
    sF = sigma(VF, vF0, 9, LF, zeta + zt + [uF_prev]) if p.nnf.on else []  # Appendix A x_NNF
    if f.on and not p.controller.open_loop:
        wF = w_F(p, zeta)
        vF = robust(p, zeta)
        nnf = nn_output(WF, LF, 1, sF)[0] if p.nnf.on else 0.0
        uF = wF - nnf - vF  # (6.30)
    else:
        wF = vF = nnf = uF = 0.0
    tauF = act.output(p.actuator, act_state, t, uF)  # type: ignore[attr-defined]  # (6.10)
    err = zt if f.err == "zeta_tilde" else zeta
    aF = p.nnf.S * dot(err, q.BF) / q.eps if p.nnf.on else 0.0  # (6.35)
    cF = p.nnf.k * p.nnf.S * norm(err) / q.eps if (p.nnf.on and p.nnf.emod) else 0.0
    return {"zeta": list(zeta), "zeta_hat": list(zh), "zeta_tilde": zt, "xi_bar": xb, "qf": qf, "qf_dot": qf_dot,
            "w_F": wF, "v_F": vF, "u_F": uF, "tau_F": tauF, "delta_F": tauF - uF, "nnf_out": nnf,
            "sigmaF": sF, "uest": uF + nnf, "aF": aF, "cF": cF}


def rhs(p: Params, AS: Vec, zh: Vec, uest: float) -> Vec:
    """Estimator (Appendix A flexibleFE_dyn with A_S of (6.32)): (A_S zeta_hat + B_F uest) / eps."""
    ie = 1.0 / p.flexible.eps
    Az = mat_vec(AS, 4, 4, zh)
    return [ie * (Az[i] + p.flexible.BF[i] * uest) for i in range(4)]
