"""The core against oracles from outside our code: scipy's solve_ivp, analytic
properties of the two-link model, the definition (1.1)/(1.2), RK4's order, and
Microsoft's published rand() output."""

from __future__ import annotations

import math

import numpy as np
import pytest
import _book_access as book
from conftest import horizon, require_core
from scipy.integrate import solve_ivp

from satexp.core import params
from satexp.engines import simulate
from satexp.blocks import plant_twolink
from satexp.blocks import actuator_saturation as Saturation
from satexp.blocks._actuator import delta
from satexp.engines.cbinding import ffi, lib, to_c_params
from satexp.core.weights import MsvcRand, weights_for

# ------------------------------------------------------- pendulum vs solve_ivp


def test_pendulum_pd_loop_matches_solve_ivp() -> None:
    """PD-only pendulum loop (3.30), (3.9), (3.31) against an independent sampled-data
    simulation: the control law written here from the text, held over each sample,
    the plant integrated by scipy's DOP853 at rtol = atol = 1e-12."""
    require_core()
    p = params.defaults("pendulum")
    p.t_final = horizon(10.0)
    res = simulate(p, weights_for(p, 0), "c")
    dt, n = p.dt, p.n_samples

    def plant(_t: float, x: np.ndarray, tau: float) -> list[float]:
        return [x[1], -5.0 * x[0] ** 3 - 2.0 * x[1] + tau]  # (3.30)

    x = np.zeros(2)
    e_ref = np.empty((n, 2))
    for k in range(n):
        t = k * dt
        xd = np.array([math.sin(t), math.cos(t)])
        e = x - xd  # (3.3)
        r = 2.0 * e[0] + e[1]  # K = [2, 1], (3.4)
        Yd = math.sin(t) + 2.0 * e[1]  # -y_d'' + k1 e2, (3.5)
        fhat = -5.0 * x[0] ** 3 - 2.0 * x[1]  # fhat = f, Sec. 3.5
        u = -fhat - Yd - 10.0 * r  # (3.9), g = 1, Kv = 10, v = 0
        tau = min(max(u, -5.0), 5.0)  # (3.31)
        e_ref[k] = e
        if k + 1 < n:
            sol = solve_ivp(plant, (t, t + dt), x, args=(tau,), method="DOP853", rtol=1e-12, atol=1e-12)
            x = sol.y[:, -1]
    rms_core = np.sqrt(np.mean(res.signals["e"] ** 2, axis=0))
    rms_ivp = np.sqrt(np.mean(e_ref**2, axis=0))
    assert np.all(np.abs(rms_core - rms_ivp) < 1e-4), (rms_core, rms_ivp)
    # and pointwise, far tighter than the 1e-4 goal
    assert np.max(np.abs(res.signals["e"] - e_ref)) < 1e-7
    assert res.signals["tau"].max() == pytest.approx(5.0)  # the loop does saturate


# ----------------------------------------------------------------- RK4 order


@pytest.mark.parametrize("plant", ["pendulum", "twolink"])
def test_rk4_global_error_order_four(plant: str) -> None:
    """Smooth case (open loop with a zero reference, so the held input is 0 and the
    two-link disturbance (4.27) is the only forcing): halving dt cuts the global
    error against solve_ivp (rtol 1e-13) about 16x."""
    require_core()
    T = 4.0
    p = params.base(plant)
    if plant == "pendulum":  # open loop along a zero reference: u = (0 - f(0))/g = 0
        p.controller.open_loop = True
    else:  # Kv = Lambda = 0, fhat = 0: w = 0, so the disturbance (4.27) is the only forcing
        p.controller.Kv, p.controller.lam, p.controller.fhat = [0.0, 0.0], [0.0, 0.0], False
    p.t_final = T
    p.reference.amp = [0.0] * p.nj
    p.x0 = [1.0, 0.0] if plant == "pendulum" else [0.5, -0.3, 0.4, 0.2]
    if plant == "pendulum":
        def f(_t: float, x: np.ndarray) -> list[float]:
            return [x[1], -5.0 * x[0] ** 3 - 2.0 * x[1]]
    else:
        def f(t: float, x: np.ndarray) -> np.ndarray:
            return np.array(plant_twolink.rhs(p, t, list(x), [0.0, 0.0]))
    exact = solve_ivp(f, (0, T), p.x0, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
    errs = []
    for dt in (0.02, 0.01, 0.005):
        p.dt = dt
        r = simulate(p, weights_for(p, 0), "c")
        errs.append(np.max(np.abs(r.signals["x"][-1] - exact)))
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(13.0 < q < 19.0 for q in ratios), (errs, ratios)  # 2^4 = 16


# ------------------------------------------------------------ two-link model


def _M(p: params.Params, q: np.ndarray) -> np.ndarray:
    out = ffi.new("double[4]")
    cp = to_c_params(p)  # kept alive while C reads its twolink member
    lib.sx_twolink_M(ffi.addressof(cp[0], "twolink"), ffi.new("double[2]", list(q)), out)
    return np.array(list(out)).reshape(2, 2)


def _Vm(p: params.Params, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    out = ffi.new("double[4]")
    cp = to_c_params(p)  # kept alive while C reads its twolink member
    lib.sx_twolink_Vm(ffi.addressof(cp[0], "twolink"), ffi.new("double[2]", list(q)), ffi.new("double[2]", list(qd)), out)
    return np.array(list(out)).reshape(2, 2)


def test_twolink_M_symmetric_positive_definite_and_from_kinematics() -> None:
    require_core()
    p = params.defaults("twolink")
    rng = np.random.default_rng(7)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-3, 3, 2)
        M = _M(p, q)
        assert np.allclose(M, M.T, atol=0)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        # kinetic energy of the two point masses from the kinematics of Fig. 4.2
        v1 = p.twolink.l1 * qd[0] * np.array([-np.sin(q[0]), np.cos(q[0])])
        v2 = v1 + p.twolink.l2 * (qd[0] + qd[1]) * np.array([-np.sin(q[0] + q[1]), np.cos(q[0] + q[1])])
        ke = 0.5 * p.twolink.m1 * v1 @ v1 + 0.5 * p.twolink.m2 * v2 @ v2
        assert 0.5 * qd @ M @ qd == pytest.approx(ke, rel=1e-12, abs=1e-12)


def test_twolink_property3_skew_symmetry() -> None:
    """M' - 2 Vm is skew-symmetric (Property 3), M' by central differences along q'."""
    require_core()
    p = params.defaults("twolink")
    rng = np.random.default_rng(11)
    h = 1e-6
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-3, 3, 2)
        Mdot = (_M(p, q + h * qd) - _M(p, q - h * qd)) / (2 * h)
        N = Mdot - 2 * _Vm(p, q, qd)
        assert np.max(np.abs(N + N.T)) < 1e-7
        assert np.max(np.abs(N)) > 0 or np.allclose(np.sin(q[1]), 0)


def test_twolink_free_motion_conserves_energy() -> None:
    """With tau = tau_d = 0 and no gravity the kinetic energy is an invariant of (4.1)."""
    require_core()
    p = params.defaults("twolink")
    p.controller.open_loop, p.t_final, p.twolink.td_amp = True, 3.0, [0.0, 0.0]
    p.reference.amp = [0.0, 0.0]
    p.x0 = [0.3, 1.1, 1.5, -2.0]
    r = simulate(p, weights_for(p, 0), "c")
    x = r.signals["x"]
    ke = np.array([0.5 * x[k, 2:] @ _M(p, x[k, :2]) @ x[k, 2:] for k in range(0, r.n, 100)])
    assert np.max(np.abs(ke - ke[0])) / ke[0] < 1e-9


# ------------------------------------------------------------ saturation (1.1)


@pytest.mark.parametrize(("tmin", "tmax", "m"), [(-5.0, 5.0, 1.0), (-1.0, 3.0, 1.0), (-2.0, 4.0, 2.5), (-3.0, 0.5, 0.4)])
def test_saturation_and_delta_at_breakpoints(tmin: float, tmax: float, m: float) -> None:
    require_core()
    a = ffi.new("sx_actuator_params *", {"kind": lib.SX_ACT_SATURATION, "tau_max": tmax, "tau_min": tmin, "slope": m})
    out = ffi.new("double *")

    def sat(u: float) -> float:
        assert lib.sx_actuator_output(a, ffi.NULL, 0.0, u, out) == 0
        return float(out[0])

    assert lib.sx_actuator_nstate(a) == 0 and lib.sx_actuator_reset(a, ffi.NULL) == 0
    us = [tmax / m, tmin / m, tmax / m - 1e-9, tmin / m + 1e-9, 0.0, 10 * tmax / m, 10 * tmin / m, 0.37]
    us += list(np.linspace(2 * tmin / m, 2 * tmax / m, 101))
    act = params.Actuator("saturation", tmax, tmin, m)
    for u in us:
        expected = min(max(m * u, tmin), tmax)  # (1.1) is clip(m u) for m > 0
        assert sat(u) == pytest.approx(expected, abs=1e-12)
        assert delta(sat(u), u) == pytest.approx(expected - u, abs=1e-12)  # (1.2)
        assert Saturation.output(act, [], 0.0, u) == sat(u)
    assert sat(tmax / m) == tmax  # (1.1): u >= tau_max/m -> tau_max
    assert sat(tmin / m) == tmin
    if m != 1.0:  # (1.2) middle branch: (m - 1) u
        u = 0.5 * tmax / m
        assert delta(sat(u), u) == pytest.approx((m - 1) * u, rel=1e-12)
    bad = ffi.new("sx_actuator_params *", {"kind": 99, "tau_max": tmax, "tau_min": tmin, "slope": m})
    assert lib.sx_actuator_output(bad, ffi.NULL, 0.0, 0.0, out) == lib.SX_E_ACTUATOR


# ------------------------------------------------------------- MSVC rand()


def test_msvc_rand_matches_published_sequence() -> None:
    g = MsvcRand(1)
    assert [g.rand() for _ in range(5)] == [41, 18467, 6334, 26500, 19169]


def test_appendix_initialiser_ranges() -> None:
    p = params.defaults("flexible")
    w = weights_for(p, "appendix")
    assert w.V.shape == (4, 10) and w.VF.shape == (9, 20)
    assert w.V.min() >= -1 and w.V.max() <= 1
    assert w.v0.min() >= -20 and w.v0.max() <= 20
    g = MsvcRand(10000)
    first = g.rand() / 32767.0 * 2.0 - 1.0
    assert w.V[0, 0] == first


def test_closed_form_weight_step_equals_staged_rk4() -> None:
    """sx_nn_rk4 (closed form) against four explicit RK4 stages (sx_rk4_step) of
    W' = sigma a^T - c W with sigma, a, c held: the same RK4 step."""
    require_core()
    rng = np.random.default_rng(3)
    L, m, h = 7, 2, 1e-3
    W0 = rng.normal(size=(L + 1) * m)
    sigma = np.concatenate(([1.0], rng.uniform(0, 1, L)))
    a = rng.normal(size=m)
    for c in (0.0, 0.3, 50.0):
        W = ffi.new("double[]", list(W0))
        lib.sx_nn_rk4(W, L, m, ffi.new("double[]", list(sigma)), ffi.new("double[]", list(a)), c, h)

        def f(_t: float, w: np.ndarray) -> np.ndarray:
            return (np.outer(sigma, a) - c * w.reshape(L + 1, m)).ravel()

        k1 = f(0, W0)
        k2 = f(0, W0 + h / 2 * k1)
        k3 = f(0, W0 + h / 2 * k2)
        k4 = f(0, W0 + h * k3)
        staged = W0 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(np.array(list(W)), staged, rtol=1e-14, atol=1e-15)


# ------------------------------------- the shipped specs' PD cases vs solve_ivp
# Same sampled-data oracle as above, on the cases resolved from experiments/*.toml.
# The law and the plant are written here from the text with the text's numbers
# (not read from the spec), the command is held over each sample (zero-order
# hold) and the plant is integrated over each sample by DOP853 at
# rtol = atol = 1e-12.
#
# Tolerance on e (rad, rad/s): 1e-8.  Both sides integrate the same sampled-data
# system; the core's RK4 at h = 1e-3 has a local error of order h^5 x^(5) ~ 1e-15
# and each solve_ivp call is good to ~1e-12, so over N <= 5000 samples of a loop
# that does not amplify errors the difference stays below N * 1e-12 = 5e-9
# (observed: ~3e-13 on the pendulum, ~3e-11 on the two-link arm).  On tau the
# same bound passes through the law's gain: |d tau| <= Kv (|d e'| + Lambda |d e|).
TOL_E = 1e-8


def test_shipped_pendulum_pd_matches_solve_ivp() -> None:
    """experiments/pendulum.toml case pd: (3.30), (3.9) with f^ = f, v = 0, K_v = 10,
    K = [2, 1] (Sec. 3.5), sat (3.31)."""
    require_core()
    p = book.resolve_cases("pendulum")["pd"]
    book.put(p, "t_final", horizon(5.0))
    res = book.simulate(p, book.weights_for(p, book.spec_seed("pendulum")), engine="c")
    assert res.status == "ok", res.message
    dt, n = 0.001, res.n  # Sec. 3.5
    assert n == round(horizon(5.0) / dt) + 1

    def f(x: np.ndarray) -> float:
        return -5.0 * x[0] ** 3 - 2.0 * x[1]  # (3.30)

    def plant(_t: float, x: np.ndarray, tau: float) -> list[float]:
        return [x[1], f(x) + 1.0 * tau]  # (3.30), g = 1

    x = np.array([0.0, 0.0])  # Sec. 3.5: initial conditions [0, 0]^T
    e_ref, tau_ref = np.empty((n, 2)), np.empty(n)
    for k in range(n):
        t = k * dt
        xd = np.array([math.sin(t), math.cos(t)])  # Sec. 3.5
        e = x - xd  # (3.3)
        r = 2.0 * e[0] + 1.0 * e[1]  # (3.4), K = [2, 1]
        Yd = -(-math.sin(t)) + 2.0 * e[1]  # (3.5): -y_d'' + k1 e2
        w = (-f(x) - Yd + 0.0 - 10.0 * r) / 1.0  # (3.9), f^ = f, v = 0, K_v = 10, g = 1
        tau = min(max(1.0 * w, -5.0), 5.0)  # u = w (no compensator), sat (1.1), (3.31)
        e_ref[k], tau_ref[k] = e, tau
        if k + 1 < n:
            x = solve_ivp(plant, (t, t + dt), x, args=(tau,), method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    de = np.max(np.abs(res.signals["e"] - e_ref))
    assert de < TOL_E, f"pendulum pd: max |e_core - e_ivp| = {de:.3e}"
    dtau = np.max(np.abs(res.signals["tau"] - tau_ref))
    assert dtau < 10.0 * (1.0 + 2.0) * TOL_E, f"pendulum pd: max |tau_core - tau_ivp| = {dtau:.3e}"
    assert np.max(np.abs(tau_ref)) == 5.0  # the loop does saturate


def test_shipped_twolink_pd_matches_solve_ivp() -> None:
    """experiments/twolink.toml case pd: the arm (4.1) with G = 0, point masses (docs/fidelity.md
    'Two-link arm') and (4.25), disturbance (4.27); law (4.7) with f^ = 0, v = 0,
    K_v = diag{500, 500}, Lambda = diag{10, 10} (Sec. 4.4), sat (4.26).  It saturates heavily."""
    require_core()
    p = book.resolve_cases("twolink")["pd"]
    book.put(p, "t_final", horizon(5.0))
    res = book.simulate(p, book.weights_for(p, book.spec_seed("twolink")), engine="c")
    assert res.status == "ok", res.message
    dt, n = 0.001, res.n  # Sec. 4.4
    assert n == round(horizon(5.0) / dt) + 1
    m1, m2, l1, l2 = 1.8, 2.0, 1.0, 1.0  # (4.25)

    def M(q: np.ndarray) -> np.ndarray:
        c2 = math.cos(q[1])
        m12 = m2 * l2**2 + m2 * l1 * l2 * c2
        return np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m12], [m12, m2 * l2**2]])

    def Vm(q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        s = m2 * l1 * l2 * math.sin(q[1])
        return s * np.array([[-qd[1], -(qd[0] + qd[1])], [qd[0], 0.0]])

    def plant(t: float, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        q, qd = x[:2], x[2:]
        tau_d = np.array([2.0 * math.sin(t), 2.0 * math.cos(t)])  # (4.27)
        return np.concatenate((qd, np.linalg.solve(M(q), tau - Vm(q, qd) @ qd - tau_d)))  # (4.1), G = 0

    x = np.zeros(4)  # Sec. 4.4: initially at rest, q1 = q2 = 0
    e_ref, tau_ref = np.empty((n, 4)), np.empty((n, 2))
    for k in range(n):
        t = k * dt
        q_d = np.array([math.sin(t), math.cos(t)])  # Sec. 4.4
        qd_d = np.array([math.cos(t), -math.sin(t)])
        e, ed = q_d - x[:2], qd_d - x[2:]  # (4.2)
        r = ed + 10.0 * e  # (4.3), Lambda = diag{10, 10}
        w = 0.0 - 0.0 + 500.0 * r  # (4.7), f^ = 0, v = 0, K_v = diag{500, 500}
        tau = np.clip(1.0 * w, -10.0, 10.0)  # u = w (no compensator), sat (1.1), (4.26)
        e_ref[k], tau_ref[k] = np.concatenate((e, ed)), tau
        if k + 1 < n:
            x = solve_ivp(plant, (t, t + dt), x, args=(tau,), method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    de = np.max(np.abs(res.signals["e"] - e_ref), axis=0)
    assert np.all(de < TOL_E), f"twolink pd: max |e_core - e_ivp| per component = {de}"
    dtau = np.max(np.abs(res.signals["tau"] - tau_ref))
    assert dtau < 500.0 * (1.0 + 10.0) * TOL_E, f"twolink pd: max |tau_core - tau_ivp| = {dtau:.3e}"
    rms_core = np.sqrt(np.mean(res.signals["e"][:, :2] ** 2, axis=0))
    rms_ivp = np.sqrt(np.mean(e_ref[:, :2] ** 2, axis=0))
    assert np.all(np.abs(rms_core - rms_ivp) < 1e-4), (rms_core, rms_ivp)
    at_limit = np.mean(np.abs(tau_ref) == 10.0, axis=0)
    assert at_limit[0] > 0.9 and at_limit[1] > 0.0, f"expected heavy saturation, fraction at the limit {at_limit}"

