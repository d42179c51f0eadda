"""The coupled flexible arm (6.45) against independent oracles.

* zeta_bar of the reduced model (Appendix A's Ktilde^-1 Hbar^-1, Vbar_fr1,
  Bbar_f1) is the quasi-steady state of (6.5) computed here from (6.45) and
  eps (6.46) alone, to the digits Appendix A prints (tests/test_book_numbers.py
  checks A_F, B_F and the other matrices entry by entry);
* with no control and D = 0 the arm conserves 1/2 q'^T M q' + 1/2 q^T K q;
* the stable estimator's error decays at the rate of A_S = A_F - B_F K_F (6.32)
  on the PD run;
* started at rest and driven by a slow torque the arm stays within O(eps) of
  the reduced model (6.9): the bound is measured;
* the measured zeta (Sec. 6.2) inverts the reduced model's q_f = eps^2 (zeta1 + zeta_bar).
The (6.45) numbers are typed here from the text, not read from satexp.
"""

from __future__ import annotations

import math

import numpy as np
from conftest import require_core

from satexp.core import params
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.blocks import plant_flexible, plant_flexible_arm
from satexp.engines.reference import fast
from satexp.engines.reference.rk4 import rk4_step
from satexp.experiments import load_experiment

M645 = np.array([[2.2024, 0.0517, 0.0410], [0.0517, 0.0026, 0.0036], [0.0410, 0.0036, 0.0080]])
D645 = np.array([[0.0200, 0.0013, 0.0027], [0.0013, 0.0001, 0.0002], [0.0027, 0.0002, 0.0004]])
K645 = np.diag([0.0, 14.0733, 225.1734])
B645 = np.array([1.0000, 0.0668, 0.1337])
EPS = 0.26  # (6.46)


def _zeta_bar_645(qr_dot: float, tau: float) -> np.ndarray:
    """Quasi-steady state of (6.5) from (6.45): q_f'' = q_f' = 0, q_r' given; zeta_bar = q_f / eps^2 (Sec. 6.2)."""
    H = np.linalg.inv(M645)
    Kl, Bl, Dl = H @ K645, H @ B645, H @ D645  # (6.5): K^l, B^l, D^l
    qf = np.linalg.solve(Kl[1:, 1:], Bl[1:] * tau - Dl[1:, 0] * qr_dot)
    return qf / EPS**2


def test_zeta_bar_follows_from_6_45() -> None:
    p = params.defaults("flexible")
    kh = fast.KH(p)
    for qr_dot, tau in ((0.0, 1.0), (1.0, 0.0), (-0.7, 2.5), (2.0, -1.3)):
        got = np.array(fast.xi_bar(p, kh, qr_dot, tau))
        want = _zeta_bar_645(qr_dot, tau)
        # Appendix A prints Hbar_ff^-1 to 4 significant digits and Ktilde^-1 to 5: 1e-3 relative
        np.testing.assert_allclose(got, want, rtol=1.5e-3, atol=1e-5 * abs(tau) + 1e-6,
                                   err_msg=f"zeta_bar(qr_dot={qr_dot}, tau={tau})")


def test_eps_is_the_smallest_stiffness() -> None:
    """Sec. 6.2: 1/eps^2 is the smallest stiffness of K_ff^l; with eps = 0.26 (6.46), to 2 digits."""
    Kl = np.linalg.inv(M645) @ K645
    # the text picks eps from K_ff = diag(14.07, 225.2): 1/0.26^2 = 14.79
    assert abs(1.0 / EPS**2 - K645[1, 1]) / K645[1, 1] < 0.06
    assert np.all(np.linalg.eigvals(Kl[1:, 1:]).real > 0)


def _energy(x: np.ndarray, qf: np.ndarray, qfd: np.ndarray) -> np.ndarray:
    q = np.column_stack([x[:, 0], qf])
    qd = np.column_stack([x[:, 1], qfd])
    return 0.5 * np.einsum("ni,ij,nj->n", qd, M645, qd) + 0.5 * np.einsum("ni,ij,nj->n", q, K645, q)


def test_arm_without_control_or_damping_conserves_energy() -> None:
    require_core()
    p = params.defaults("flexible").replace(plant="flexible_arm")
    p.flexible_arm.D = [0.0] * 9
    p.flexible_arm.qf0 = [0.01, -0.002]
    p.flexible_arm.qf_dot0 = [0.3, 0.1]
    p.x0 = [0.2, 0.5]
    p.reference.amp = [0.0]  # q_d = 0: the open-loop torque M_rr q_d'' + D_rr q_d' is 0
    p.controller.open_loop = True
    p.fast.on = False
    p.dt, p.t_final = 1e-5, 0.3  # RK4 energy error (omega dt)^6 ~ 1e-15 per step for the 355 rad/s mode
    r = simulate(p, weights_for(p, 0), "c")
    assert r.status == "ok"
    assert np.all(r.signals["tau"] == 0.0) and np.all(r.signals["tau_F"] == 0.0)
    E = _energy(r.signals["x"], r.signals["qf"], r.signals["qf_dot"])
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-9
    # not vacuous: energy moves between the rigid and the flexible coordinates
    ke_r = 0.5 * M645[0, 0] * r.signals["x"][:, 1] ** 2
    assert np.ptp(ke_r) > 1e-3 * E[0]


def test_stable_estimator_error_decays_at_the_rate_of_A_S() -> None:
    """On the PD run of the reduced model (fast torque unsaturated) zeta_tilde' = A_S zeta_tilde / eps."""
    require_core()
    p = load_experiment("flexible_sine").resolve(cases=["pd"])["pd"]
    assert p.fast.estimator == "stable"
    r = simulate(p, weights_for(p, 0), "c")
    assert np.all(r.signals["delta_F"] == 0.0)  # the fast channel never saturates here
    n = np.linalg.norm(r.signals["zeta_tilde"], axis=1)
    t = r.t
    assert n[-1] < 1e-4 * n[t < 1.0].max()
    AF = np.array(p.flexible.AF).reshape(4, 4)
    AS = AF - np.outer(p.flexible.BF, p.fast.KF)  # (6.32)
    rate = -np.max(np.linalg.eigvals(AS).real) / p.flexible.eps
    sel = (t > 4.0) & (t < 16.0)
    env = [n[(t >= a) & (t < a + 1.0)].max() for a in np.arange(4.0, 16.0, 1.0)]
    slope = -np.polyfit(np.arange(4.0, 16.0, 1.0) + 0.5, np.log(env), 1)[0]
    assert sel.any()
    assert abs(slope - rate) < 0.2 * rate, (slope, rate)


def test_appendix_estimator_is_kept_as_a_variant() -> None:
    """Appendix A's input B_F (u_F + NN_F) differs from the stable one only by B_F K_F zeta."""
    require_core()
    p = load_experiment("flexible_sine").resolve(cases=["pd"])["pd"]
    p.t_final = 1.0
    q = p.replace(fast={"estimator": "appendix"})
    a, b = simulate(p, weights_for(p, 0), "c"), simulate(q, weights_for(q, 0), "c")
    np.testing.assert_array_equal(a.signals["x"], b.signals["x"])  # the estimator does not act (err = zeta)
    assert np.abs(a.signals["zeta_hat"] - b.signals["zeta_hat"]).max() > 1e-3


def test_arm_stays_within_O_eps_of_the_reduced_model() -> None:
    """Slow torque tau = sin t, both models from rest (q_f = 0, zeta1(0) = -zeta_bar(0) = 0), 5 s, RK4 1 ms.

    (6.9): q_r = qbar_r + O(eps), q_f = eps^2 (zeta_bar + zeta1) + O(eps).  Measured (docs/fidelity.md):
    max|q_r - qbar_r| / max|q_r| = 5e-5 and max|q_f - eps^2 (zeta_bar + zeta1)| / max|q_f| = 0.012, far
    inside eps = 0.26.
    """
    p = params.defaults("flexible")
    kh = fast.KH(p)
    dt, n = 1e-3, 5000
    xa, xr = [0.0] * 6, [0.0] * 6
    dq = dqf = qr = qf = 0.0
    for k in range(n):
        t = k * dt
        tau = math.sin(t)
        xb = fast.xi_bar(p, kh, xr[1], tau)
        qf_red = [p.flexible.eps**2 * (xr[2 + i] + xb[i]) for i in range(2)]
        dq, qr = max(dq, abs(xa[0] - xr[0])), max(qr, abs(xa[0]))
        dqf = max(dqf, abs(xa[2] - qf_red[0]), abs(xa[3] - qf_red[1]))
        qf = max(qf, abs(xa[2]), abs(xa[3]))
        xa = rk4_step(lambda tt, y: plant_flexible_arm.rhs(p, tt, y, [tau]), t, dt, xa)
        xr = rk4_step(lambda tt, y: plant_flexible.rhs(p, tt, y, [tau, 0.0]), t, dt, xr)
    assert qr > 1.0 and qf > 1e-3  # the drive moves both
    assert dq / qr < 2e-4 < EPS
    assert dqf / qf < 0.02 < EPS


def test_measured_zeta_inverts_the_reduced_models_q_f() -> None:
    """Sec. 6.2 on the arm: eps^2 (zeta1 + zeta_bar) = q_f and eps zeta2 = q_f' (the reduced model's (6.9))."""
    require_core()
    p = load_experiment("flexible_sine").resolve(cases=["pd_arm"])["pd_arm"]
    p.t_final = 2.0
    r = simulate(p, weights_for(p, 0), "c")
    s = r.signals
    e2 = p.flexible.eps**2
    np.testing.assert_allclose(e2 * (s["zeta"][:, :2] + s["xi_bar"]), s["qf"], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(p.flexible.eps * s["zeta"][:, 2:], s["qf_dot"], rtol=1e-12, atol=1e-15)
    # one actuator: the torque the arm gets is tau + tau_F = sat(u + u_F), within the limits (6.47)
    tot = s["tau"] + s["tau_F"]
    assert np.all(np.abs(tot) <= 2.5 + 1e-12)
    np.testing.assert_allclose(tot, np.clip(s["u"] + s["u_F"], -2.5, 2.5), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(s["tip"], s["x"][:, 0])
