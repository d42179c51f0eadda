"""The PID law and the anti-windup schemes of Sec. 1.2, against independent oracles.

- windup: on a setpoint step that saturates the actuator (the ``step_*`` cases
  of experiments/antiwindup.toml), plain PI overshoots and every scheme
  overshoots less;
- boundedness: on an infeasible setpoint (the actuator can never deliver the
  holding torque, so the error never vanishes) the plain integrator grows
  without bound and every scheme's integrator settles;
- back-calculation (tracking_a, Fig. 1.4a) against a continuous-time
  implementation written here with scipy ``solve_ivp`` (zero-order hold of
  the PD part and the actuator output per sample), to 1e-9 (measured: 1e-13);
- (the C core against the reference engine, bit for bit, for every case of
  experiments/antiwindup.toml: tests/test_core_vs_reference.py).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from conftest import require_core
from scipy.integrate import solve_ivp

from satexp.core import params
from satexp.core.params import ANTIWINDUP, ParamError
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.experiments import load_experiment

SCHEMES = [s for s in ANTIWINDUP if s != "none"]


def _c0(a: np.ndarray) -> np.ndarray:
    """Column 0 of a signal (width-1 signals are 1-D)."""
    return a.reshape(a.shape[0], -1)[:, 0]


def _case(name: str, t_final: float | None = None) -> params.Params:
    p = load_experiment("antiwindup").resolve(cases=[name])[name]
    if t_final is not None:
        p.t_final = t_final
    return p


def _overshoot(p: params.Params, x1: np.ndarray) -> float:
    """max(0, max_t (y - y_d)) for a positive step (rad)."""
    return float(max(0.0, np.max(x1 - p.reference.amp[0])))


def test_plain_pi_winds_up_and_every_scheme_reduces_the_overshoot() -> None:
    require_core()
    base = _case("step_none")
    assert base.reference.kind == "step" and base.reference.amp[0] > 0
    plain = simulate(base, weights_for(base, 0), "c")
    ov_plain = _overshoot(base, plain.signals["x"][:, 0])
    # windup: the rise is saturated and the plain integrator overshoots by > 5 % of the step
    assert np.mean(np.abs(plain.signals["tau"]) >= base.actuator.tau_max - 1e-12) > 0.05
    assert ov_plain > 0.05 * base.reference.amp[0], ov_plain
    for s in SCHEMES:
        p = _case(f"step_{s}")
        r = simulate(p, weights_for(p, 0), "c")
        ov = _overshoot(p, r.signals["x"][:, 0])
        assert ov < 0.9 * ov_plain, (s, ov, ov_plain)
        # and the PID still reaches the setpoint (the integral supplies the holding torque)
        assert abs(r.signals["e"][-1, 0]) < 0.02, (s, r.signals["e"][-1, 0])


@pytest.mark.parametrize("scheme", SCHEMES)
def test_every_integrator_stays_bounded_where_plain_pi_grows(scheme: str) -> None:
    """Setpoint 1.2 rad needs 5 * 1.2^3 = 8.6 N m (3.30) against |tau| <= 3: e never vanishes."""
    require_core()

    def run(aw: str) -> tuple[np.ndarray, np.ndarray, params.Params]:
        p = _case(f"step_{aw}", t_final=20.0)
        p.reference.amp = [1.2]
        r = simulate(p, weights_for(p, 0), "c")
        assert r.status == "ok"
        return r.t, _c0(r.signals["u_i"]), p

    t, ui0, p = run("none")
    q = t >= 0.75 * t[-1]
    growth_plain = ui0[-1] - ui0[q][0]
    # the plain integrator keeps integrating a non-vanishing error: Ki |e| T/4 and more
    assert growth_plain > 0.5 * p.controller.Ki[0] * 0.1 * 5.0, growth_plain
    _, ui, _ = run(scheme)
    assert abs(ui[-1] - ui[q][0]) < 0.01, (scheme, ui[-1], ui[q][0])
    assert np.max(np.abs(ui)) < np.max(np.abs(ui0)), scheme


def _pendulum_oracle(p: params.Params, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time pendulum (3.30) + tracking_a back-calculation integrator, solve_ivp per sample.

    Written from the equations, not from the engines: e = x - x_d (3.3),
    r = k1 e1 + e2 (3.4), Y_d = -y_d'' + k1 e2 (3.5), u_p = (-fhat - Y_d - Kv r)/g
    (3.9) with fhat = 0, v = u_p + u_i, u = sat_c(v) (Fig. 1.4a), tau = sat(u) (1.1),
    u_i' = Ki (y_d - y) + (sat_c(u_p + u_i) - (u_p + u_i))/T_t with u_p, y_d - y
    and tau held over the sample.
    """
    c, pe, a = p.controller, p.pendulum, p.actuator
    assert not c.fhat and p.reference.kind == "step" and a.slope == 1.0
    k1, Kv, Ki, Tt = c.lam[0], c.Kv[0], c.Ki[0], c.Tt
    yd = p.reference.amp[0]
    sat_c = lambda v: min(max(v, c.u_min), c.u_max)  # noqa: E731
    y = np.array([p.x0[0], p.x0[1], 0.0])
    xs, uis = np.empty((n, 2)), np.empty(n)
    for k in range(n):
        xs[k], uis[k] = y[:2], y[2]
        e1, e2 = y[0] - yd, y[1]
        up = (-(k1 * e2) - Kv * (k1 * e1 + e2)) / pe.g
        tau = min(max(sat_c(up + y[2]), a.tau_min), a.tau_max)
        ei = -e1

        def f(_t: float, z: np.ndarray, up: float = up, tau: float = tau, ei: float = ei) -> list[float]:
            v = up + z[2]
            return [z[1], -pe.a * z[0] ** 3 - pe.b * z[1] + pe.g * tau, Ki * ei + (sat_c(v) - v) / Tt]

        sol = solve_ivp(f, (k * p.dt, (k + 1) * p.dt), y, method="DOP853", rtol=1e-11, atol=1e-12)
        y = sol.y[:, -1]
    return xs, uis


def test_back_calculation_matches_a_continuous_time_oracle() -> None:
    require_core()
    p = _case("step_tracking_a", t_final=3.0)
    r = simulate(p, weights_for(p, 0), "c")
    xs, uis = _pendulum_oracle(p, r.n)
    # the run saturates and the back-calculation is active for a good part of it
    assert np.mean(np.abs(r.signals["tau"]) >= p.actuator.tau_max - 1e-12) > 0.05
    np.testing.assert_allclose(r.signals["x"], xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_c0(r.signals["u_i"]), uis, rtol=0, atol=1e-9)


def _scheme_oracle(p: params.Params, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time pendulum (3.30) + the limited integrator (Fig. 1.3) or VLPI's second reading.

    Written from the equations (docs/fidelity.md 5.1), not from the engines, for a step without model:
    u_p = (-(k1 e2) - Kv (k1 e1 + e2))/g (3.9) with fhat = 0, tau = sat(u_p + u_i) (1.1);
    ``limited``: u_i' = Ki (y_d - y) - Kdz dz_c(u_i), dz_c(v) = v - sat_c(v), solved by solve_ivp
    through the dead zone's kink;  ``vlpi_zero``: at each sample u_i is clamped to the variable limit
    u_max - u_p (e > 0) / u_min - u_p (e < 0) but never moved past 0, then u_i' = Ki (y_d - y).
    u_p, y_d - y and tau are held over the sample.
    """
    c, pe, a = p.controller, p.pendulum, p.actuator
    assert not c.fhat and p.reference.kind == "step" and a.slope == 1.0
    k1, Kv, Ki = c.lam[0], c.Kv[0], c.Ki[0]
    yd = p.reference.amp[0]
    y = np.array([p.x0[0], p.x0[1], 0.0])
    xs, uis = np.empty((n, 2)), np.empty(n)
    for k in range(n):
        e1, e2 = y[0] - yd, y[1]
        up = (-(k1 * e2) - Kv * (k1 * e1 + e2)) / pe.g
        ei = -e1
        if c.antiwindup == "vlpi_zero":
            if ei > 0 and y[2] > c.u_max - up:  # down to the limit, but not below min(u_i, 0)
                y[2] = max(c.u_max - up, min(y[2], 0.0))
            elif ei < 0 and y[2] < c.u_min - up:  # up to the limit, but not above max(u_i, 0)
                y[2] = min(c.u_min - up, max(y[2], 0.0))
        xs[k], uis[k] = y[:2], y[2]
        tau = min(max(up + y[2], a.tau_min), a.tau_max)

        def f(_t: float, z: np.ndarray, tau: float = tau, ei: float = ei) -> list[float]:
            zi = z[2]
            dz = zi - c.u_max if zi > c.u_max else (zi - c.u_min if zi < c.u_min else 0.0)
            leak = c.Kdz * dz if c.antiwindup == "limited" else 0.0
            return [z[1], -pe.a * z[0] ** 3 - pe.b * z[1] + pe.g * tau, Ki * ei - leak]

        sol = solve_ivp(f, (k * p.dt, (k + 1) * p.dt), y, method="DOP853", rtol=1e-11, atol=1e-12)
        y = sol.y[:, -1]
    return xs, uis


@pytest.mark.parametrize("kdz", [1.0, 100.0])
def test_limited_integrator_gain_matches_a_continuous_time_oracle(kdz: float) -> None:
    """Fig. 1.3 with its own dead-zone gain (Sec. 1.2: 'sufficiently high'); the windup step of 3 s."""
    require_core()
    p = _case("step_limited", t_final=3.0)
    p.controller.Kdz = kdz
    r = simulate(p, weights_for(p, 0), "c")
    xs, uis = _scheme_oracle(p, r.n)
    ui = _c0(r.signals["u_i"])
    assert np.max(ui) > p.controller.u_max  # the dead zone is entered: the gain matters
    # one RK4 step per sample across the dead zone's kink, which u_i crosses every sample while it
    # rides the limit (measured max |u_i - oracle|: 2.3e-7 at Kdz = 1, 2.2e-5 at 100; x: 1.1e-8)
    tol = 1e-6 if kdz == 1.0 else 1e-4
    np.testing.assert_allclose(r.signals["x"], xs, rtol=0, atol=tol)
    np.testing.assert_allclose(ui, uis, rtol=0, atol=tol)
    # and the gain is what is tested: the oracle at the old 1/Tt is far off
    q = _case("step_limited", t_final=3.0)
    q.controller.Kdz = 1.0 / q.controller.Tt if kdz != 1.0 / q.controller.Tt else 10.0
    _, uis_other = _scheme_oracle(q, r.n)
    assert np.max(np.abs(ui - uis_other)) > 100 * tol


def test_limited_integrator_high_gain_holds_u_i_near_the_limit() -> None:
    """At Kdz = 100 the integrator overshoots the limit 3 by < 0.1 and the step by less than at 1/s
    (measured, 10 s: max u_i 4.47 -> 3.06, overshoot 0.0327 -> 0.0122 rad)."""
    require_core()
    out = {}
    for kdz in (1.0, 100.0):
        p = _case("step_limited")
        p.controller.Kdz = kdz
        r = simulate(p, weights_for(p, 0), "c")
        out[kdz] = (float(np.max(_c0(r.signals["u_i"]))), _overshoot(p, r.signals["x"][:, 0]))
    assert out[1.0][0] > 4.0 and out[100.0][0] < p.controller.u_max + 0.1, out
    assert out[100.0][1] < 0.5 * out[1.0][1], out


def test_vlpi_zero_matches_a_continuous_time_oracle() -> None:
    """VLPI's second reading: the oracle's clamp is written independently (max/min of the bounds)."""
    require_core()
    p = _case("step_vlpi_zero", t_final=3.0)
    r = simulate(p, weights_for(p, 0), "c")
    xs, uis = _scheme_oracle(p, r.n)
    np.testing.assert_allclose(r.signals["x"], xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_c0(r.signals["u_i"]), uis, rtol=0, atol=1e-9)
    # the literal reading drives u_i to -13 on this step (u_max - u_p with u_p far past the limit);
    # the second never leaves [0, ...) from u_i(0) = 0 on a positive step
    lit = simulate(_case("step_vlpi", t_final=3.0), weights_for(p, 0), "c")
    assert np.min(_c0(lit.signals["u_i"])) < -10.0
    assert np.min(uis) >= 0.0


def test_vlpi_keeps_the_variable_limit() -> None:
    """Sec. 1.2 steps 3-4: while e > 0 the command never exceeds u_max, while e < 0 never below u_min."""
    require_core()
    p = _case("step_vlpi")
    r = simulate(p, weights_for(p, 0), "c")
    ei = -r.signals["e"][:, 0]
    u = _c0(r.signals["u"])
    c = p.controller
    assert np.all(u[ei > 0] <= c.u_max + 1e-12)
    assert np.all(u[ei < 0] >= c.u_min - 1e-12)


def test_conditional_integrator_stops_while_saturated_with_the_same_sign() -> None:
    require_core()
    p = _case("step_conditional")
    r = simulate(p, weights_for(p, 0), "c")
    u, ui, ei = _c0(r.signals["u"]), _c0(r.signals["u_i"]), -r.signals["e"][:, 0]
    c = p.controller
    frozen = ((u > c.u_max) | (u < c.u_min)) & (ei * u > 0)
    assert frozen.sum() > 10
    k = np.flatnonzero(frozen[:-1])
    np.testing.assert_array_equal(ui[k + 1], ui[k])


def test_pid_parameters_are_validated() -> None:
    p = _case("pend_none")
    for field, val, key in (("antiwindup", "nope", "controller.antiwindup"), ("Tt", 0.0, "controller.Tt"),
                            ("Ki", [-1.0], "controller.Ki"), ("u_min", 9.0, "controller.u_min")):
        q = p.replace(controller={field: val})
        with pytest.raises(ParamError, match=re.escape(key)):
            q.validate()


def test_windup_metrics_and_ranking(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    """overshoot and u_i_max recomputed here from the signals; `compare RUN --rank` orders each group."""
    require_core()
    from satexp import cli
    from satexp.core.signals import catalogue
    from satexp.experiments.metrics import case_metrics, rank_cases

    p = _case("step_none")
    r = simulate(p, weights_for(p, 0), "c")
    m = case_metrics(p, r)
    assert {s.name for s in catalogue(p)} >= {"u_i"}
    assert m["overshoot"] == pytest.approx(float(np.max(r.signals["x"][:, 0])) - 0.8, abs=0)
    assert m["u_i_max"] == float(np.max(np.abs(r.signals["u_i"])))
    assert m["t_sat"] == pytest.approx(np.sum(np.abs(r.signals["tau"]) >= 3.0 - 1e-9) * p.dt)
    ranked = rank_cases({"a_x": {"e_rms": 2.0}, "b_y": {"e_rms": 1.0}, "a_z": {"e_rms": 1.0}, "a_w": {"e_rms": None}})
    assert list(ranked) == ["a", "b"] and [c for c, _ in ranked["a"]] == ["a_z", "a_x", "a_w"]
    runs = str(tmp_path / "runs")
    assert cli.main(["run", "antiwindup", "--case", "step_none", "--case", "step_vlpi", "--no-record",
                     "--runs-dir", runs]) == 0
    capsys.readouterr()
    assert cli.main(["compare", "latest", "--rank", "--by", "overshoot", "--runs-dir", runs]) == 0
    out = capsys.readouterr().out
    assert out.index("step_vlpi") < out.index("step_none")  # VLPI: no overshoot
    assert cli.main(["compare", "latest", "--rank", "--by", "nope", "--runs-dir", runs]) != 0
