"""The core against oracles from outside our code: scipy's solve_ivp, analytic
properties of the two-link model, the definition (1.1)/(1.2), RK4's order, and
Microsoft's published rand() output."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import horizon, require_core
from scipy.integrate import solve_ivp

from satexp.core import params
from satexp.engines import reference, simulate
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
    p.open_loop = True
    p.t_final = T
    p.reference.amp = [0.0] * p.nj
    p.x0 = [1.0, 0.0] if plant == "pendulum" else [0.5, -0.3, 0.4, 0.2]
    if plant == "pendulum":
        def f(_t: float, x: np.ndarray) -> list[float]:
            return [x[1], -5.0 * x[0] ** 3 - 2.0 * x[1]]
    else:
        def f(t: float, x: np.ndarray) -> np.ndarray:
            return np.array(reference.twolink_rhs(p, t, list(x), [0.0, 0.0]))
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
    lib.sx_twolink_M(to_c_params(p), ffi.new("double[2]", list(q)), out)
    return np.array(list(out)).reshape(2, 2)


def _Vm(p: params.Params, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    out = ffi.new("double[4]")
    lib.sx_twolink_Vm(to_c_params(p), ffi.new("double[2]", list(q)), ffi.new("double[2]", list(qd)), out)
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
        v1 = p.l1 * qd[0] * np.array([-np.sin(q[0]), np.cos(q[0])])
        v2 = v1 + p.l2 * (qd[0] + qd[1]) * np.array([-np.sin(q[0] + q[1]), np.cos(q[0] + q[1])])
        ke = 0.5 * p.m1 * v1 @ v1 + 0.5 * p.m2 * v2 @ v2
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
    p.open_loop, p.t_final, p.td_amp = True, 3.0, [0.0, 0.0]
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
    a = ffi.new("sx_actuator *", {"tau_max": tmax, "tau_min": tmin, "slope": m})
    us = [tmax / m, tmin / m, tmax / m - 1e-9, tmin / m + 1e-9, 0.0, 10 * tmax / m, 10 * tmin / m, 0.37]
    us += list(np.linspace(2 * tmin / m, 2 * tmax / m, 101))
    act = params.Actuator(tmax, tmin, m)
    for u in us:
        expected = min(max(m * u, tmin), tmax)  # (1.1) is clip(m u) for m > 0
        assert lib.sx_act_sat(a, u) == pytest.approx(expected, abs=1e-12)
        assert lib.sx_act_delta(a, u) == pytest.approx(expected - u, abs=1e-12)  # (1.2)
        assert reference.sat(u, act) == lib.sx_act_sat(a, u)
    assert lib.sx_act_sat(a, tmax / m) == tmax  # (1.1): u >= tau_max/m -> tau_max
    assert lib.sx_act_sat(a, tmin / m) == tmin
    assert lib.sx_act_delta(a, 0.0) == 0.0 or m != 1.0
    if m != 1.0:  # (1.2) middle branch: (m - 1) u
        u = 0.5 * tmax / m
        assert lib.sx_act_delta(a, u) == pytest.approx((m - 1) * u, rel=1e-12)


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
