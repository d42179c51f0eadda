"""The numpy reference engine: the same algorithm as the C core, written for reading.

One function per equation, each citing its number in Gao (2005).  It is the
oracle the C port (csrc/) is tested against.  The loop is that of Appendix A
restructured as the S-function stages of Ch. 5: at each sample compute every
control from the current state and hold it (:func:`output`), then advance
every continuous state (plant, fast subsystem, estimator, NN weights) by one
RK4 step (:func:`rk4_step` of :func:`derivative`).

Arithmetic.  Vectors are plain Python lists of floats, and every sum is taken
left to right with ``math`` (C's libm) for exp/sin/cos -- the same operations
in the same order as the C core compiled with ``-ffp-contract=off``.  That is
deliberate: the Appendix A flexible-link parameter set with both NNs on is a
chaotic closed loop (finite-time Lyapunov exponent about 2.7 1/s, see
docs/fidelity.md), where any difference in the last bit grows to O(1) within
the 18 s horizon.  With the same IEEE-754 operations the two engines agree
bit for bit, and the comparison tests can hold every case to 1e-9 over the
whole horizon.

Sign conventions follow the text: e = x - x_d for the Brunovsky loop (3.3),
e = q_d - q for the Lagrangian loop (4.2).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..core.params import Actuator, Params
from ..core.result import SimResult, divergence_message
from ..core.signals import catalogue
from ..core.weights import Weights

Vec = list[float]

# ---------------------------------------------------------- linear algebra


def mat_vec(A: Vec, m: int, n: int, x: Vec) -> Vec:
    """y = A x for row-major A [m x n], sums left to right."""
    y = []
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += A[i * n + j] * x[j]
        y.append(s)
    return y


def mat_tvec(A: Vec, m: int, n: int, x: Vec) -> Vec:
    """y = A^T x for row-major A [m x n]."""
    y = [0.0] * n
    for i in range(m):
        for j in range(n):
            y[j] += A[i * n + j] * x[i]
    return y


def mat_mul(A: Vec, m: int, n: int, B: Vec, p: int) -> Vec:
    """C = A B, A [m x n], B [n x p], row-major."""
    C = []
    for i in range(m):
        for j in range(p):
            s = 0.0
            for k in range(n):
                s += A[i * n + k] * B[k * p + j]
            C.append(s)
    return C


def dot(a: Vec, b: Vec) -> float:
    """a . b, summed left to right."""
    s = 0.0
    for ai, bi in zip(a, b):
        s += ai * bi
    return s


def norm(a: Vec) -> float:
    """Euclidean norm; the Frobenius norm (2.2) of a flattened matrix."""
    return math.sqrt(dot(a, a))


def inv2(A: Vec) -> Vec:
    """Inverse of a 2x2 matrix by its adjugate."""
    det = A[0] * A[3] - A[1] * A[2]
    return [A[3] / det, -A[1] / det, -A[2] / det, A[0] / det]


def sign(v: float) -> float:
    """Standard sign function with sign(0) = 0 (as in Appendix A)."""
    return float((v > 0.0) - (v < 0.0))


# ----------------------------------------------------------------- actuator


def sat(u: float, a: Actuator) -> float:
    """Actuator output tau = sat(u), eq. (1.1)."""
    if u >= a.tau_max / a.slope:
        return a.tau_max
    if u <= a.tau_min / a.slope:
        return a.tau_min
    return a.slope * u


def delta(u: float, a: Actuator) -> float:
    """Control the actuator cannot deliver, delta = tau - u, eq. (1.2)."""
    return sat(u, a) - u


# ---------------------------------------------------------------------- NN


def sigma(V: Vec, v0: Vec, n_in: int, L: int, x: Vec) -> Vec:
    """Hidden layer with bias entry, sigma = [1, s(V^T x + v0)], eq. (2.6), Definition 3."""
    out = [1.0]
    for i in range(L):
        z = v0[i]
        for j in range(n_in):
            z += V[j * L + i] * x[j]
        out.append(1.0 / (1.0 + math.exp(-z)))
    return out


def nn_output(W: Vec, L: int, m: int, s: Vec) -> Vec:
    """NN output W^T sigma, eqs. (2.6), (3.13), (4.11), (6.20)."""
    return mat_tvec(W, L + 1, m, s)


def tuning_wdot(W: Vec, L: int, m: int, s: Vec, a: Vec, c: float) -> Vec:
    """Common form of the tuning laws, W' = sigma a^T - c W.

    (3.18): a = S g r, c = k S |r|;  (4.15)/(6.23): a = -S r, c = k S ||r||;
    (6.35): a = Gamma zeta^T B_F / eps, c = h Gamma ||zeta|| / eps.
    """
    return [s[i] * a[k] - c * W[i * m + k] for i in range(L + 1) for k in range(m)]


def tuning_rk4(W: Vec, L: int, m: int, s: Vec, a: Vec, c: float, h: float) -> Vec:
    """One RK4 step of :func:`tuning_wdot` with sigma, a, c held over the step.

    The law is then linear with constant coefficients, and the four RK4 stages
    collapse exactly to W + h P(ch) W',  P(z) = 1 - z/2 + z^2/6 - z^3/24.
    (Check: k2 = k1 (1 - z/2), k3 = k1 (1 - z/2 + z^2/4),
    k4 = k1 (1 - z + z^2/2 - z^3/4), (k1 + 2k2 + 2k3 + k4)/6 = k1 P(z).)
    """
    z = c * h
    hP = h * (1.0 - z / 2.0 + z * z / 6.0 - z * z * z / 24.0)
    wd = tuning_wdot(W, L, m, s, a, c)
    return [W[i] + hP * wd[i] for i in range(len(W))]


# ------------------------------------------------------------------ plants


def pendulum_f(p: Params, x: Vec) -> float:
    """f(x) = -a x1^3 - b x2 of the pendulum-type system (3.30)."""
    return -p.pend_a * x[0] * x[0] * x[0] - p.pend_b * x[1]


def pendulum_rhs(p: Params, x: Vec, tau: Vec) -> Vec:
    """Pendulum-type system (3.30): x1' = x2, x2' = f(x) + g tau."""
    return [x[1], pendulum_f(p, x) + p.pend_g * tau[0]]


def twolink_M(p: Params, q: Vec) -> Vec:
    """Inertia matrix M(q) [2x2] of the two-link arm, Sec. 4.4 (point masses at link ends)."""
    c2 = math.cos(q[1])
    a = p.m2 * p.l2 * p.l2
    b = p.m2 * p.l1 * p.l2
    m12 = a + b * c2
    return [(p.m1 + p.m2) * p.l1 * p.l1 + a + 2.0 * b * c2, m12, m12, a]


def twolink_Vm(p: Params, q: Vec, qd: Vec) -> Vec:
    """Coriolis/centripetal matrix Vm(q, q') [2x2] with M' - 2Vm skew-symmetric (Property 3)."""
    s = p.m2 * p.l1 * p.l2 * math.sin(q[1])
    return [-s * qd[1], -s * (qd[0] + qd[1]), s * qd[0], 0.0]


def twolink_disturbance(p: Params, t: float) -> Vec:
    """tau_d = [2 sin t, 2 cos t]^T, eq. (4.27)."""
    return [p.td_amp[0] * math.sin(p.td_omega * t), p.td_amp[1] * math.cos(p.td_omega * t)]


def twolink_rhs(p: Params, t: float, x: Vec, tau: Vec) -> Vec:
    """Two-link arm (4.1) with G = 0: q'' = M^{-1}(tau - Vm q' - tau_d)."""
    q, qd = x[0:2], x[2:4]
    vq = mat_vec(twolink_Vm(p, q, qd), 2, 2, qd)
    td = twolink_disturbance(p, t)
    rhs = [tau[0] - vq[0] - td[0], tau[1] - vq[1] - td[1]]
    return [qd[0], qd[1]] + mat_vec(inv2(twolink_M(p, q)), 2, 2, rhs)


def flex_slow_f(p: Params, x: Vec) -> float:
    """f of the slow subsystem as coded in Appendix A (flexibleR_dyn): -0.0091 q_r'."""
    return -p.flex_d * x[1]


def flex_slow_rhs(p: Params, x: Vec, tau: Vec) -> Vec:
    """Slow (rigid) subsystem (6.6) with Appendix A's numbers: q_r'' = f + g tau."""
    return [x[1], flex_slow_f(p, x) + p.flex_g * tau[0]]


def flex_fast_rhs(p: Params, A: Vec, zeta: Vec, inp: float) -> Vec:
    """Fast subsystem (6.8) in t = eps*eta: zeta' = (A zeta + B_F input) / eps."""
    ie = 1.0 / p.eps
    Az = mat_vec(A, 4, 4, zeta)
    return [ie * (Az[i] + p.BF[i] * inp) for i in range(4)]


def xi_bar(p: Params, qr_dot: float, tau: float) -> Vec:
    """Quasi-steady state zeta_bar = Ktilde^{-1} Hbar^{-1} (-Vbar_fr q_r' + Bbar_f tau), Sec. 6.2."""
    KH = mat_mul(p.KffT_inv, 2, 2, p.Hff_inv, 2)
    vb = [-p.Vfr[0] * qr_dot + p.Bf[0] * tau, -p.Vfr[1] * qr_dot + p.Bf[1] * tau]
    return mat_vec(KH, 2, 2, vb)


def A_S(p: Params) -> Vec:
    """Stable closed-loop matrix A_S = A_F - B_F K_F [4x4], eq. (6.32)."""
    return [p.AF[i * 4 + j] - p.BF[i] * p.KF[j] for i in range(4) for j in range(4)]


# ------------------------------------------------------------- controllers


def filtered_error_brunovsky(k1: float, e: Vec) -> float:
    """r = K^T e with K = [k1, 1], eq. (3.4)."""
    return k1 * e[0] + e[1]


def Yd_brunovsky(k1: float, e: Vec, ydd: float) -> float:
    """Y_d = -y_d^(n) + k1 e2, eq. (3.5) with n = 2."""
    return -ydd + k1 * e[1]


def robust_3_17(p: Params, r: float) -> float:
    """v = -f_M sign(r), eq. (3.17) (and (6.22))."""
    return -p.fM * sign(r) if p.robust else 0.0


def w_3_9(p: Params, fhat: float, Yd: float, v: float, r: float, g: float) -> float:
    """Tracking law w = (-fhat - Y_d + v - Kv r) / g, eq. (3.9)."""
    return (-fhat - Yd + v - p.Kv[0] * r) / g


def filtered_error_lagrange(p: Params, e: Vec, ed: Vec) -> Vec:
    """r = e' + Lambda e, eq. (4.3) / (6.13)."""
    return [ed[j] + p.lam[j] * e[j] for j in range(len(e))]


def fhat_4_5(p: Params, x: Vec, ref: Vec, e: Vec, ed: Vec) -> Vec:
    """f(x) = M (q_d'' + Lambda e') + Vm (q_d' + Lambda e) with the known model, eq. (4.5), G = 0."""
    a = [ref[4 + j] + p.lam[j] * ed[j] for j in range(2)]
    b = [ref[2 + j] + p.lam[j] * e[j] for j in range(2)]
    Ma = mat_vec(twolink_M(p, x[0:2]), 2, 2, a)
    Vb = mat_vec(twolink_Vm(p, x[0:2], x[2:4]), 2, 2, b)
    return [Ma[0] + Vb[0], Ma[1] + Vb[1]]


def slow_model(p: Params) -> tuple[float, float]:
    """M_r = 1/g and D_r = d/g of the flexible link's slow subsystem (6.11), Appendix A numbers."""
    return 1.0 / p.flex_g, p.flex_d / p.flex_g


def fhat_6_15(p: Params, ref: Vec, e: Vec, ed: Vec) -> float:
    """f(x) = M_r (q_d'' + Lambda e') + D_r (q_d' + Lambda e), eq. (6.15) with F = G = 0."""
    Mr, Dr = slow_model(p)
    return Mr * (ref[2] + p.lam[0] * ed[0]) + Dr * (ref[1] + p.lam[0] * e[0])


def robust_4_14(p: Params, r: Vec, nr: float) -> Vec:
    """v = -(f_M + tau_M) r / ||r||, eq. (4.14) (for one joint, -f_M sign(r), (6.22))."""
    if p.robust and nr > 0.0:
        return [-(p.fM + p.tauM) * r[j] / nr for j in range(len(r))]
    return [0.0] * len(r)


def w_4_7(p: Params, fhat: Vec, v: Vec, r: Vec) -> Vec:
    """Outer tracking law w = fhat - v + Kv r, eq. (4.7) (= (6.16))."""
    return [fhat[j] - v[j] + p.Kv[j] * r[j] for j in range(len(r))]


def w_F_6_30(p: Params, zeta: Vec) -> float:
    """Fast stabiliser -K_F zeta, first term of eq. (6.30)."""
    return -dot(p.KF, zeta)


def robust_6_34(p: Params, zeta: Vec) -> float:
    """v_F = sign(B_F^T zeta) eps_M, eq. (6.34)."""
    return sign(dot(p.BF, zeta)) * p.epsM if p.robust_F else 0.0


# ----------------------------------------------------------------- the loop


@dataclass
class Held:
    """Inputs held over one RK4 step (zero-order hold), set by :func:`output`."""

    tau: Vec = field(default_factory=lambda: [0.0, 0.0])
    tauF: float = 0.0
    uest: float = 0.0
    a: Vec = field(default_factory=lambda: [0.0, 0.0])
    c: float = 0.0
    aF: float = 0.0
    cF: float = 0.0
    sigma: Vec = field(default_factory=list)
    sigmaF: Vec = field(default_factory=list)
    uF: float = 0.0


class Layout:
    """Slices of the continuous state [x | zeta | zeta_hat | W | WF]."""

    def __init__(self, p: Params) -> None:
        nz = 4 if p.plant == "flexible" else 0
        self.nj, self.nx = p.nj, p.nx
        self.L, self.LF = p.nn.n_hidden, p.nnf.n_hidden
        self.x = slice(0, p.nx)
        self.z = slice(p.nx, p.nx + nz)
        self.zh = slice(p.nx + nz, p.nx + 2 * nz)
        self.W = slice(self.zh.stop, self.zh.stop + (self.L + 1) * p.nj)
        self.WF = slice(self.W.stop, self.W.stop + ((self.LF + 1) if nz else 0))
        self.n = self.WF.stop


def initial_state(p: Params, w: Weights, lay: Layout) -> Vec:
    """Initial conditions of Params and initial second-layer weights (zero, Sec. 3.4)."""
    s = [0.0] * lay.n
    s[lay.x] = [float(v) for v in p.x0[: p.nx]]
    if p.plant == "flexible":
        s[lay.z] = [float(v) for v in p.zeta0]
        s[lay.zh] = [float(v) for v in p.zeta_hat0]
        s[lay.WF] = w.WF0.ravel().tolist()
    s[lay.W] = w.W0.ravel().tolist()
    return s


@dataclass
class FirstLayers:
    """The fixed first layers as flat row-major lists."""

    V: Vec
    v0: Vec
    VF: Vec
    vF0: Vec


Signals = dict[str, "Vec | float"]


def output(p: Params, fl: FirstLayers, lay: Layout, s: Vec, ref: Vec, k: int, uF_prev: float,
           held: Held) -> Signals:
    """mdlOutputs: every control of one sample from the state ``s`` and reference row ``ref``.

    Fills ``held`` (the zero-order-hold inputs of the next RK4 step) and
    returns the sample's signals.
    """
    W = s[lay.W]
    out: Signals = {"t": k * p.dt, "x": list(s[lay.x])}
    if p.law == "brunovsky":
        output_brunovsky(p, fl, lay, s, ref, held, out)
    else:
        output_lagrange(p, fl, lay, s, ref, held, out)
    out["nn_wnorm"] = norm(W)  # ||W||_F (2.2)
    out["nn_W"] = list(W)
    if p.plant == "flexible":
        fast_output(p, fl, lay, s, uF_prev, held, out)
    return out


def output_brunovsky(p: Params, fl: FirstLayers, lay: Layout, s: Vec, ref: Vec, held: Held, out: Signals) -> None:
    """Ch. 3 loop (and Appendix A's slow loop of Ch. 6): (3.2)-(3.5), (3.9), (3.11), (3.13), (3.17), (3.18)."""
    x, W, L = s[lay.x], s[lay.W], lay.L
    g = p.pend_g if p.plant == "pendulum" else p.flex_g
    f = pendulum_f if p.plant == "pendulum" else flex_slow_f
    k1 = p.lam[0]
    xd = [ref[0], ref[1]]  # x_d = [y_d, y_d'] (3.2)
    e = [x[0] - xd[0], x[1] - xd[1]]  # (3.3)
    r = filtered_error_brunovsky(k1, e)  # (3.4)
    fhat = f(p, x) if p.fhat else 0.0  # (3.10)
    Yd = Yd_brunovsky(k1, e, ref[2])  # (3.5)
    v = robust_3_17(p, r)  # (3.17)
    wv = w_3_9(p, fhat, Yd, v, r, g)  # (3.9)
    held.sigma = sigma(fl.V, fl.v0, 4, L, xd + e)  # x_NN = [x_d, e] (Sec. 3.3)
    nn = nn_output(W, L, 1, held.sigma)[0] if p.nn.on else 0.0  # (3.13)
    u = wv - nn  # (3.11)
    if p.open_loop:  # feedforward along the reference
        u = (ref[2] - f(p, xd)) / g
    tau = sat(u, p.actuator)  # (1.1)
    held.tau = [tau]
    held.a = [p.nn.S * g * r if p.nn.on else 0.0]  # (3.18)
    held.c = p.nn.k * p.nn.S * abs(r) if (p.nn.on and p.nn.emod) else 0.0
    out.update(xd=xd, e=e, r=[r], w=[wv], v=[v], u=[u], tau=[tau], delta=[delta(u, p.actuator)], nn_out=[nn])


def output_lagrange(p: Params, fl: FirstLayers, lay: Layout, s: Vec, ref: Vec, held: Held, out: Signals) -> None:
    """Ch. 4 loop (4.2)-(4.15), and the text's form (6.12)-(6.23) of the Ch. 6 slow loop."""
    x, W, L, nj = s[lay.x], s[lay.W], lay.L, lay.nj
    xd = list(ref[0 : 2 * nj])  # [q_d, q_d']
    e = [ref[j] - x[j] for j in range(nj)]  # e = q_d - q (4.2)/(6.12)
    ed = [ref[nj + j] - x[nj + j] for j in range(nj)]
    r = filtered_error_lagrange(p, e, ed)  # (4.3)/(6.13)
    if not p.fhat:
        fhat = [0.0] * nj  # Sec. 4.4: fhat = 0
    elif p.plant == "twolink":
        fhat = fhat_4_5(p, x, ref, e, ed)  # (4.5)
    else:
        fhat = [fhat_6_15(p, ref, e, ed)]  # (6.15)
    nr = norm(r)
    v = robust_4_14(p, r, nr)  # (4.14) / (6.22)
    wv = w_4_7(p, fhat, v, r)  # (4.7) / (6.16)
    if p.nn.on:
        held.sigma = sigma(fl.V, fl.v0, 4 * nj, L, xd + e + ed)  # x_NN = [q_d, q_d', e, e']
        nn = nn_output(W, L, nj, held.sigma)  # (4.11) / (6.20)
    else:
        nn = [0.0] * nj
    u = [wv[j] - nn[j] for j in range(nj)]  # (4.10) / (6.19)
    if p.open_loop and p.plant == "twolink":  # inverse dynamics along q_d
        Ma = mat_vec(twolink_M(p, xd[0:2]), 2, 2, ref[4:6])
        Vb = mat_vec(twolink_Vm(p, xd[0:2], xd[2:4]), 2, 2, ref[2:4])
        u = [Ma[0] + Vb[0], Ma[1] + Vb[1]]
    elif p.open_loop:
        Mr, Dr = slow_model(p)
        u = [Mr * ref[2] + Dr * ref[1]]
    tau = [sat(u[j], p.actuator) for j in range(nj)]  # (1.1)
    held.tau = tau
    held.a = [-p.nn.S * r[j] if p.nn.on else 0.0 for j in range(nj)]  # (4.15) / (6.23)
    held.c = p.nn.k * p.nn.S * nr if (p.nn.on and p.nn.emod) else 0.0
    out.update(xd=xd, e=e + ed, r=r, w=wv, v=v, u=u, tau=tau, delta=[delta(u[j], p.actuator) for j in range(nj)], nn_out=nn)


def fast_output(p: Params, fl: FirstLayers, lay: Layout, s: Vec, uF_prev: float, held: Held,
                out: Signals) -> None:
    """Fast loop of the flexible link: (6.9), (6.30), (6.34), (6.35), (6.10)."""
    zeta, zh, WF = s[lay.z], s[lay.zh], s[lay.WF]
    LF = lay.LF
    zt = [zeta[i] - zh[i] for i in range(4)]
    tau = held.tau[0]
    xb = xi_bar(p, s[1], tau)
    e2 = p.eps * p.eps
    qf = [e2 * (zeta[i] + xb[i]) for i in range(2)]  # (6.9)
    qf_dot = [p.eps * zeta[2 + i] for i in range(2)]
    held.sigmaF = sigma(fl.VF, fl.vF0, 9, LF, zeta + zt + [uF_prev])  # Appendix A x_NNF
    if p.fast_on and not p.open_loop:
        wF = w_F_6_30(p, zeta)
        vF = robust_6_34(p, zeta)
        nnf = nn_output(WF, LF, 1, held.sigmaF)[0] if p.nnf.on else 0.0
        uF = wF - nnf - vF  # (6.30)
    else:
        wF = vF = nnf = uF = 0.0
    tauF = sat(uF, p.actuator)  # tau_F = sat(u_F) (6.10)
    held.tauF, held.uest, held.uF = tauF, uF + nnf, uF  # Appendix A: BF*(tauF + NNF), tauF := uF
    err = zt if p.fast_err == "zeta_tilde" else zeta
    held.aF = p.nnf.S * dot(err, p.BF) / p.eps if p.nnf.on else 0.0  # (6.35)
    held.cF = p.nnf.k * p.nnf.S * norm(err) / p.eps if (p.nnf.on and p.nnf.emod) else 0.0
    out.update(zeta=list(zeta), zeta_hat=list(zh), zeta_tilde=zt, xi_bar=xb, qf=qf, qf_dot=qf_dot,
               w_F=wF, v_F=vF, u_F=uF, tau_F=tauF, delta_F=delta(uF, p.actuator), nnf_out=nnf,
               nnf_wnorm=norm(WF), nnf_W=list(WF))


def derivative(p: Params, lay: Layout, AS: Vec, held: Held, t: float, s: Vec) -> Vec:
    """mdlDerivatives: d/dt of the plant, fast subsystem and estimator (s[:lay.W.start])
    with the held inputs; the weights are advanced by :func:`tuning_rk4`."""
    x = s[lay.x]
    if p.plant == "pendulum":
        ds = pendulum_rhs(p, x, held.tau)
    elif p.plant == "twolink":
        ds = twolink_rhs(p, t, x, held.tau)
    else:
        ds = flex_slow_rhs(p, x, held.tau)
        ds += flex_fast_rhs(p, p.AF, s[lay.z], held.tauF)
        ds += flex_fast_rhs(p, AS, s[lay.zh], held.uest)
    return ds


def advance(p: Params, lay: Layout, AS: Vec, held: Held, t: float, s: Vec) -> Vec:
    """One RK4 step of dt of every continuous state (zero-order hold on the inputs)."""
    dyn = rk4_step(lambda tt, y: derivative(p, lay, AS, held, tt, y), t, p.dt, s[: lay.W.start])
    W = tuning_rk4(s[lay.W], lay.L, lay.nj, held.sigma, held.a, held.c, p.dt) if p.nn.on else s[lay.W]
    WF = s[lay.WF]
    if p.plant == "flexible" and p.nnf.on:
        WF = tuning_rk4(WF, lay.LF, 1, held.sigmaF, [held.aF], held.cF, p.dt)
    return dyn + W + WF


def rk4_step(f: Callable[[float, Vec], Vec], t: float, h: float, x: Vec) -> Vec:
    """Classical RK4 step (Appendix A rk4()): x + h/6 (k1 + 2 k2 + 2 k3 + k4)."""
    h2 = 0.5 * h
    k = f(t, x)
    acc = list(k)
    k = f(t + h2, [xi + h2 * ki for xi, ki in zip(x, k)])
    acc = [a + 2.0 * ki for a, ki in zip(acc, k)]
    k = f(t + h2, [xi + h2 * ki for xi, ki in zip(x, k)])
    acc = [a + 2.0 * ki for a, ki in zip(acc, k)]
    k = f(t + h, [xi + h * ki for xi, ki in zip(x, k)])
    h6 = h / 6.0
    return [xi + h6 * (a + ki) for xi, a, ki in zip(x, acc, k)]


def diverged(p: Params, lay: Layout, s: Vec) -> bool:
    """Non-finite state, or |plant state| or |zeta| beyond ``p.bound`` (> 0)."""
    if not all(math.isfinite(v) for v in s):
        return True
    if p.bound > 0.0:
        watched = s[lay.x] + s[lay.z]
        return any(abs(v) > p.bound for v in watched)
    return False


def simulate_reference(p: Params, w: Weights, ref: np.ndarray) -> SimResult:
    """Run the whole horizon with the reference engine.

    Parameters
    ----------
    p : Params
    w : Weights
        The same arrays the C engine gets.
    ref : ndarray, shape (n, 3*nj)
        Reference rows (:func:`satexp.core.trajectory.reference_rows`).

    Returns
    -------
    SimResult
    """
    lay = Layout(p)
    AS = A_S(p)
    fl = FirstLayers(w.V.ravel().tolist(), w.v0.tolist(), w.VF.ravel().tolist(), w.vF0.tolist())
    s = initial_state(p, w, lay)
    held = Held()
    uF_prev = float(p.uF0)
    n = ref.shape[0]
    rows: list[Signals] = []
    status, message = "ok", ""
    ref_rows = ref.tolist()

    try:
        for k in range(n):
            out = output(p, fl, lay, s, ref_rows[k], k, uF_prev, held)
            rows.append(out)
            u_all = out["u"]
            uF = out.get("u_F", 0.0)
            assert isinstance(u_all, list) and isinstance(uF, float)
            if not all(math.isfinite(v) for v in u_all + [uF]):
                status, message = "diverged", divergence_message(p, k + 1, np.array(s))
                break
            if k + 1 == n:
                break
            s = advance(p, lay, AS, held, k * p.dt, s)
            uF_prev = held.uF
            if diverged(p, lay, s):
                status, message = "diverged", divergence_message(p, k + 1, np.array(s))
                break
    except KeyboardInterrupt:  # keep what was computed (the C engine's run is a single call)
        status, message = "interrupted", f"interrupted at t = {len(rows) * p.dt:.3f} s"
    m = len(rows)
    signals: dict[str, np.ndarray] = {}
    for info in catalogue(p):
        col = np.array([rows[i][info.name] for i in range(m)], dtype=np.float64).reshape(m, -1)
        signals[info.name] = col if (info.width > 1 or info.name in ("nn_W", "nnf_W")) else col[:, 0].copy()
    wf = {"W": np.array(s[lay.W]).reshape(lay.L + 1, lay.nj)}
    if p.plant == "flexible":
        wf["WF"] = np.array(s[lay.WF]).reshape(lay.LF + 1, 1)
    t = np.array([rows[i]["t"] for i in range(m)], dtype=np.float64)
    return SimResult(t=t, signals=signals, status=status, message=message, engine="python", weights_final=wf)
