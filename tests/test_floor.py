"""satexp floor: IPOPT's optimum is <= every controller, is a trajectory of the simulator's own
discretisation inside the limits, converges as dt is halved; stored as a run; failures are one line."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("casadi")

from conftest import needs_ipopt  # noqa: E402

pytestmark = needs_ipopt  # IPOPT under the ASan runtime of `make sanitize`: see tests/conftest.py

import satexp  # noqa: E402
from satexp.cli import main  # noqa: E402
from satexp.core.trajectory import reference_rows  # noqa: E402
from satexp.blocks import PLANTS  # noqa: E402
from satexp.engines.reference.rk4 import rk4_step  # noqa: E402
from satexp.experiments import load_experiment  # noqa: E402
from satexp.optimize.floor import floor, position_cost, solve  # noqa: E402

# (experiment, controllers, overrides): short horizons; the floor from zero input (no warm start), so
# the comparison tests IPOPT's optimum, not the warm start
SHORT = [
    ("pendulum", ["pd", "nn"], {"t_final": 4.0}),
    ("twolink", ["pd", "nn"], {"t_final": 2.0, "dt": 0.002}),
    ("flexible_sine", ["pd", "nn", "pd_appendix", "nn_appendix"], {"t_final": 4.0}),
    ("flexible_sine", ["pd_arm", "nn_arm"], {"t_final": 2.0}),
    ("flexible_accel", ["open_loop", "pd", "nn"], {"t_final": 4.0}),
    ("flexible_accel", ["pd_arm", "nn_arm"], {"t_final": 2.0}),
    ("antiwindup", ["step_pd", "step_nn", "step_none", "step_vlpi", "step_conditional", "step_limited",
                    "step_tracking_a", "step_tracking_b", "step_modified_tracking"], {"t_final": 3.0}),
    ("antiwindup", ["arm_pd", "arm_vlpi", "arm_tracking_a"], {"t_final": 2.0, "dt": 0.002}),
    ("actuators", ["pend-deadzone_pd", "pend-deadzone_nn"], {"t_final": 3.0}),
    ("actuators", ["pend-rate_pd", "pend-rate_nn"], {"t_final": 3.0}),
    ("actuators", ["pend-lock_pd", "pend-lock_nn"], {"t_final": 3.0, "actuator.t_fail": 1.5}),
    ("actuators", ["pend-backlash_pd", "pend-backlash_nn"], {"t_final": 3.0}),
]
IDS = ["pendulum", "twolink", "flexible-reduced", "flexible-arm", "accel-reduced", "accel-arm", "antiwindup-step", "antiwindup-arm",
       "deadzone", "rate-limit", "lock-in-place", "backlash-relaxed"]


def _reference_resim(p, U: np.ndarray, nx: int) -> np.ndarray:
    """The input through the reference engine's own plant rhs and RK4 (an independent second path)."""
    plant = PLANTS[p.plant]
    x = list(plant.init(p))
    if p.plant == "flexible":
        x = x[:2] + [0.0] * 4  # the slow loop: the fast states never reach q_r
    out = [x[:nx]]
    for k in range(U.shape[0] - 1):
        u = list(U[k]) + ([0.0] if p.plant == "flexible" else [])
        x = rk4_step(lambda t, y: plant.rhs(p, t, y, u), k * p.dt, p.dt, x)
        out.append(x[:nx])
    return np.array(out)


@pytest.mark.parametrize("exp,cases,over", SHORT, ids=IDS)
def test_floor_is_below_every_controller(exp: str, cases: list[str], over: dict) -> None:
    fr = floor(exp, cases, seed=0, overrides=over, warm=False, jit=False)
    s = fr.solution
    assert s.status == "ok" and s.source == "ipopt", s.message
    from satexp.experiments.spec import parse_override

    sets = [f"{k}={v}" for k, v in over.items()]
    p = load_experiment(exp).resolve([parse_override(x) for x in sets], cases=cases[:1])[cases[0]]
    # x* is the simulator's trajectory of tau*: the reference engine's RK4 reproduces it
    X = _reference_resim(p, s.U, s.X.shape[1])
    assert np.allclose(X, s.X, rtol=0, atol=1e-9)
    assert s.U.min() >= p.actuator.tau_min and s.U.max() <= p.actuator.tau_max
    a = p.actuator
    if a.kind == "rate_limit":  # the slew constraint of sx_actuator.c, from tau = 0 at t = 0
        assert np.all(s.U[0] == 0.0) and np.all(np.abs(np.diff(s.U[:-1], axis=0)) <= a.rate * p.dt * (1 + 1e-12))
    if a.kind == "lock_in_place":  # the output before t_fail held from t_fail on
        kf = int(np.searchsorted(s.t, a.t_fail))
        assert np.all(s.U[kf:] == s.U[kf - 1])
    assert s.exact == (a.kind != "backlash")
    yd = reference_rows(p)[:, : p.nj]
    assert s.J == pytest.approx(position_cost(X[:, : p.nj] - yd, np.ones(p.nj)), rel=1e-9)
    for seed in (0, 1, 2):
        r = satexp.run(exp, seed=seed, cases=cases, overrides=over)
        for c in cases:
            e = r[c].metrics["e_rms"]
            # IPOPT stops at tol 1e-9 on J: where a controller tracks to ~1e-7 rad (flexible_accel's pd on the
            # reduced model) the cold-started floor is only known to ~1e-6 rad; the warm start closes that gap
            assert s.e_rms <= e * (1 + 1e-9) + 2e-6, (c, seed, s.e_rms, e)


def test_warm_started_floor_never_ends_above_the_controllers() -> None:
    fr = floor("pendulum", ["pd", "nn"], overrides={"t_final": 3.0}, jit=False)
    assert fr.best in ("pd", "nn")
    assert fr.solution.J <= min(d["J"] for d in fr.controllers.values())
    assert fr.solution.warm_J == pytest.approx(fr.controllers[fr.best]["J"], rel=1e-9)
    cold = floor("pendulum", ["pd", "nn"], overrides={"t_final": 3.0}, warm=False, jit=False)
    assert fr.solution.e_rms == pytest.approx(cold.solution.e_rms, rel=1e-6)  # the same optimum either way


def test_pendulum_floor_converges_as_dt_is_halved() -> None:
    p0 = load_experiment("pendulum").resolve(cases=["pd"])["pd"]
    e = [solve(p0.replace(t_final=5.0, dt=dt), jit=False).e_rms for dt in (0.02, 0.01, 0.005, 0.0025)]
    d = np.abs(np.diff(e))
    # first order (zero-order-hold input, sampled cost): each halving halves the change
    assert 0.35 < d[1] / d[0] < 0.65 and 0.35 < d[2] / d[1] < 0.65, (e, d)
    assert d[2] / e[-1] < 5e-4


def test_floor_cli_stores_a_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["floor", "pendulum", "--set", "t_final=2", "--no-record", "--runs-dir", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0, out
    con = sqlite3.connect(tmp_path / "registry.sqlite")
    rid, status, cases, mets = con.execute("SELECT run_id, status, cases, metrics_json FROM runs").fetchone()
    assert rid.startswith("fl-pendulum-pd-") and status == "ok" and cases == "pd,nn,floor"
    m = json.loads(mets)["cases"]["floor"]["metrics"]
    assert m["ipopt_success"] == 1.0 and m["iterations"] > 0 and m["solve_s"] > 0
    assert m["e_rms"] == pytest.approx(m["floor_e_rms"]) and m["e_rms"] <= m["ratio_pd"] * m["e_rms"]
    _, stored = satexp.runs.load_results(tmp_path / rid)
    p, r = stored["floor"]
    assert r.signals["x"].shape == (2001, 2) and np.all(np.abs(r.signals["tau"]) <= 5.0)
    assert np.allclose(r.signals["e"][:, 0], r.signals["x"][:, 0] - r.signals["xd"][:, 0])
    assert "floor e_rms" in out


def test_floor_failures_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["floor", "flexible_sine", "--case", "pd", "--case", "pd_arm", "--no-record",
               "--runs-dir", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and "not the same problem" in err[-1] and len([e for e in err if "error" in e]) == 1
    rc = main(["floor", "pendulum", "--set", "t_final=2", "--max-iter", "1", "--cold", "--no-record",
               "--runs-dir", str(tmp_path)])
    err = [e for e in capsys.readouterr().err.strip().splitlines() if "error" in e]
    assert rc == 1 and len(err) == 1 and "Maximum_Iterations_Exceeded" in err[0]
    row = sqlite3.connect(tmp_path / "registry.sqlite").execute("SELECT status FROM runs").fetchone()
    assert row[0] == "failed"  # the run is kept, with its status


def test_compiled_nlp_equals_the_virtual_machine(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The C-compiled NLP (long horizons) solves the same problem; a second solve finds it in the cache."""
    import shutil

    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("SATEXP_CACHE", str(tmp_path))
    p = load_experiment("twolink").resolve(cases=["pd"])["pd"].replace(t_final=0.5, dt=0.002)
    vm = solve(p, jit=False)
    c1 = solve(p, jit=True)
    c2 = solve(p, jit=True)
    assert c1.info["compiled"].startswith("compiled") and c2.info["compiled"] == "cached"
    assert len(list((tmp_path / "floor").glob("nlp-*.so"))) == 1
    assert vm.status == c1.status == "ok"
    assert c1.e_rms == pytest.approx(vm.e_rms, rel=1e-9) and c2.e_rms == c1.e_rms
