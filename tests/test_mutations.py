"""Tests that kill the seven mutations which survived the suite (issue 18, item 8), each with an oracle of its own.

1. conditional integration never freezing at the *lower* limit;
2. the limited integrator's 1/Tt dropped (invisible where Tt = 1: here Tt = 0.25);
3. modified tracking fed u_p instead of sat(u_p);
4. e_rms / e_max pooled over the velocity errors too;
5. t_sat counting the last joint only;
6. the claims table's "> 5x?" flag inverted;
7. an interrupted sweep recorded as ``complete``.

Oracles for 1-3: the integrator state u_i of Sec. 1.2 between two samples is the solution of a scalar,
piecewise-linear ODE with the inputs held over the step (zero-order hold): u' = Ki e_i (conditional: 0 while
saturated with e_i v > 0) or u' = Ki e_i - dz_c(c + u)/Tt, with c = 0 (limited integrator, Fig. 1.3), c = u_p
(tracking, Fig. 1.4) or c = sat_c(u_p) (modified tracking, Fig. 1.5).  Where c + u stays on one side of the
limits over the step the solution is closed form (a ramp, or an exponential towards u* = limit - c + Ki e_i Tt);
RK4 on that linear ODE agrees with it to (dt/Tt)^5/120 ~ 1e-13.  u_p itself is recomputed from the logged
signals with the text's PD law (3.9) (step reference: y_d'' = 0, no model: fhat = 0).
Oracles for 4-5: numpy on synthetic signals; 6: a table rendered from metrics chosen so the flag is known;
7: a real sweep subprocess sent SIGINT, then its registry row.
"""

from __future__ import annotations

import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import fresh_signals, require_core

from satexp.core.params import Params, pid_base_law
from satexp.core.result import SimResult
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.experiments import load_experiment
from satexp.experiments.metrics import case_metrics

ROOT = Path(__file__).resolve().parents[1]
ENGINES = ["c", "python"]


def _case(name: str, engine: str, **over: object) -> tuple[Params, SimResult]:
    p = load_experiment("antiwindup").resolve(cases=[name])[name]
    for k, v in over.items():
        obj: object = p
        *head, last = k.split(".")
        for h in head:
            obj = getattr(obj, h)
        setattr(obj, last, v)
    if engine == "python":
        p.t_final = min(p.t_final, 2.0)  # the reference engine is slow; the saturated start is in the first 2 s
    p.validate()
    if engine == "c":
        require_core()
    return p, simulate(p, weights_for(p, 0), engine)


def _cols(a: np.ndarray) -> np.ndarray:
    return a.reshape(a.shape[0], -1)


def _ei(p: Params, r: SimResult) -> np.ndarray:
    """e_i = y_d - y per joint (Sec. 1.2): -e for the Brunovsky law (e = x - x_d (3.3)), e for (4.2)."""
    e = _cols(r.signals["e"])[:, : p.nj]
    return -e if pid_base_law(p.plant) == "brunovsky" else e


def _up_step(p: Params, r: SimResult) -> np.ndarray:
    """u_p of the PD law (3.9) on the step cases: (-fhat - Y_d + v - Kv r) / g with fhat = 0, y_d'' = 0,
    Y_d = k1 e2 (3.5), g = pendulum.g (3.30)."""
    c = p.controller
    assert p.plant == "pendulum" and p.reference.kind == "step" and not c.fhat
    e = _cols(r.signals["e"])
    rr = _cols(r.signals["r"])[:, 0]
    v = _cols(r.signals["v"])[:, 0]
    return (-(c.lam[0] * e[:, 1]) + v - c.Kv[0] * rr) / p.pendulum.g


def _region(s: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.where(s > hi, 1, np.where(s < lo, -1, 0))


def _check_back_calculation(p: Params, r: SimResult, c_of: np.ndarray, expect_ok: bool = True) -> tuple[int, int]:
    """u_i[k+1] against the closed form of u' = Ki e_i - dz_c(c + u)/Tt over [t_k, t_k + dt].

    Returns (steps checked, of which saturated), after asserting every checked step to 1e-10;
    with ``expect_ok=False`` (a wrong model), (steps the closed form rejects, 0).
    """
    cc = p.controller
    lo, hi, Tt, dt = cc.u_min, cc.u_max, cc.Tt, p.dt
    ui = _cols(r.signals["u_i"])[:, 0]
    rate = cc.Ki[0] * _ei(p, r)[:, 0]
    u0, u1, c, k = ui[:-1], ui[1:], c_of[:-1], rate[:-1]
    reg0, reg1 = _region(c + u0, lo, hi), _region(c + u1, lo, hi)
    same = reg0 == reg1
    lim = np.where(reg0 > 0, hi, lo)
    ustar = lim - c + k * Tt
    decay = math.exp(-dt / Tt)
    want = np.where(reg0 == 0, u0 + k * dt, ustar + (u0 - ustar) * decay)
    err = np.abs(want - u1)[same]
    tol = 1e-10 * np.maximum(1.0, np.abs(u1[same]))
    bad = np.flatnonzero(err > tol)
    if not expect_ok:
        return int(bad.size), 0
    assert bad.size == 0, (f"u_i step {np.flatnonzero(same)[bad[0]]}: engine {u1[same][bad[0]]!r}, closed form "
                           f"{want[same][bad[0]]!r}")
    return int(same.sum()), int((same & (reg0 != 0)).sum())


@pytest.mark.parametrize("engine", ENGINES)
def test_conditional_integrator_freezes_at_the_lower_limit_too(engine: str) -> None:
    """Mutation 1.  Sec. 1.2: the integrator stops while the command is saturated (above u_max *or below u_min*)
    and e_i v > 0; otherwise it integrates Ki e_i (a ramp over the step)."""
    p, r = _case("arm_conditional", engine)
    cc = p.controller
    v = _cols(r.signals["u"])[:, : p.nj]  # u = w = u_p + u_i (the NN is off in the PID cases)
    ei = _ei(p, r)
    ui = _cols(r.signals["u_i"])
    frozen = ((v > cc.u_max) | (v < cc.u_min)) & (ei * v > 0)
    lower = frozen & (v < cc.u_min)
    assert lower[:-1].sum() >= 20, "the case must freeze at the lower limit for the test to mean anything"
    for j in range(p.nj):
        k = np.flatnonzero(frozen[:-1, j])
        np.testing.assert_array_equal(ui[k + 1, j], ui[k, j])
        f = np.flatnonzero(~frozen[:-1, j])
        want = ui[f, j] + cc.Ki[j] * ei[f, j] * p.dt
        np.testing.assert_allclose(ui[f + 1, j], want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("engine", ENGINES)
def test_limited_integrator_with_tt_not_one(engine: str) -> None:
    """Mutation 2.  Fig. 1.3: u' = Ki e_i - Kdz dz_c(u), with Kdz = 4 = 1/Tt (Tt = 0.25, the closed form's)."""
    p, r = _case("step_limited", engine, **{"controller.Tt": 0.25, "controller.Kdz": 4.0, "controller.u_max": 1.0,
                                            "controller.u_min": -1.0})
    n, sat = _check_back_calculation(p, r, np.zeros(r.n))
    assert n > 0.95 * (r.n - 1) and sat >= 50, (n, sat)


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("scheme", ["tracking_a", "tracking_b", "modified_tracking"])
def test_tracking_schemes_against_the_closed_form(engine: str, scheme: str) -> None:
    """Mutation 3.  Fig. 1.4: c = u_p; Fig. 1.5 (modified tracking): c = sat_c(u_p).  On the step u_p starts far
    beyond the limits (|u_p| ~ Kv k1 0.8 = 16 > 3), where sat_c(u_p) + u and u_p + u differ."""
    p, r = _case(f"step_{scheme}", engine, **{"controller.Tt": 0.25})
    up = _up_step(p, r)
    cc = p.controller
    if scheme == "tracking_b":  # the command is not limited: u = u_p + u_i, a second oracle of u_p
        np.testing.assert_allclose(up, _cols(r.signals["u"])[:, 0] - _cols(r.signals["u_i"])[:, 0],
                                   rtol=1e-12, atol=1e-12)
    c = np.clip(up, cc.u_min, cc.u_max) if scheme == "modified_tracking" else up
    n, sat = _check_back_calculation(p, r, c)
    assert sat >= 50, sat
    # the oracle discriminates: the other scheme's model (u_p <-> sat_c(u_p)) is rejected on many steps
    if scheme != "tracking_b":
        other = up if scheme == "modified_tracking" else np.clip(up, cc.u_min, cc.u_max)
        rejected, _ = _check_back_calculation(p, r, other, expect_ok=False)
        assert rejected >= 20, rejected


# ---------------------------------------------------------------- metrics (mutations 4, 5)
def _synthetic_twolink(n: int = 400, seed: int = 3) -> tuple[Params, SimResult]:
    """Two joints; velocity errors 10x the position errors, joint 1 saturated where joint 2 is not."""
    from satexp.core.params import defaults

    p = defaults("twolink")
    p.t_final = (n - 1) * p.dt
    rng = np.random.default_rng(seed)
    t = np.arange(n) * p.dt
    e = np.column_stack([rng.normal(0, 0.1, n), rng.normal(0, 0.2, n), rng.normal(0, 3.0, n), rng.normal(0, 5.0, n)])
    hi, lo = p.actuator.tau_max, p.actuator.tau_min
    tau = np.zeros((n, 2))
    tau[: n // 4, 0] = hi  # joint 1 at its limit for the first quarter
    tau[n // 2: n // 2 + n // 8, 1] = lo  # joint 2 for an eighth, at another time
    tau[n // 8: n // 4, 1] = hi  # ... and overlapping joint 1's for an eighth
    sig: dict[str, np.ndarray] = {}
    from satexp.core.signals import catalogue

    for s in catalogue(p):
        sig[s.name] = np.zeros((n, s.width)) if s.width > 1 else np.zeros(n)
    sig["e"], sig["tau"], sig["u"] = e, tau, tau.copy()
    sig["nn_wnorm"] = np.ones(n)
    return p, SimResult(t=t, signals=sig)


def test_e_rms_and_e_max_are_over_position_errors_only() -> None:
    """Mutation 4 (docs/metrics.md: e_rms, e_max over the position errors of every joint), against numpy."""
    p, r = _synthetic_twolink()
    m = case_metrics(p, r)
    pos = r.signals["e"][:, : p.nj]
    assert m["e_rms"] == pytest.approx(float(np.sqrt(np.mean(pos ** 2))), rel=1e-12)
    assert m["e_max"] == float(np.max(np.abs(pos)))
    assert m["e_max"] < float(np.max(np.abs(r.signals["e"])))  # the velocity errors would change it


def test_t_sat_counts_every_joint() -> None:
    """Mutation 5: t_sat = dt x #samples where *any* joint is at its limit, against numpy."""
    p, r = _synthetic_twolink()
    m = case_metrics(p, r)
    tau = r.signals["tau"]
    any_lim = ((tau >= p.actuator.tau_max) | (tau <= p.actuator.tau_min)).any(axis=1)
    n = r.signals["tau"].shape[0]
    assert any_lim.sum() == n // 4 + n // 8  # the quarter of joint 1 and joint 2's eighth outside it
    assert m["t_sat"] == pytest.approx(any_lim.sum() * p.dt, rel=1e-12)
    last = ((tau[:, -1] >= p.actuator.tau_max) | (tau[:, -1] <= p.actuator.tau_min)).sum()
    assert m["t_sat"] != pytest.approx(last * p.dt)


# ---------------------------------------------------------------- claims (mutation 6)
def test_claims_flag_reads_yes_exactly_when_pd_over_nn_is_at_least_five(monkeypatch: pytest.MonkeyPatch) -> None:
    """Mutation 6.  Metrics chosen per row so the flag is known: ratios PD/NN of (RMS e1, max qf1, max qf2)."""
    from satexp.experiments import claims

    plan = {  # (experiment, plant) -> the three PD/NN ratios
        ("flexible_sine", "flexible"): (10.0, 6.0, 5.5),  # yes
        ("flexible_sine", "flexible_arm"): (10.0, 6.0, 4.0),  # no: qf2 only 4x
        ("flexible_accel", "flexible"): (4.9, 9.0, 9.0),  # no: e1 only 4.9x
        ("flexible_accel", "flexible_arm"): (5.0, 5.0, 5.0),  # yes: >= 5 exactly
    }
    assert {(e, pl) for e, *_ in claims.ROWS for pl in claims.PLANTS} == set(plan)

    class P:
        def __init__(self, exp: str, case: str, plant: str) -> None:
            self.exp, self.case, self.plant = exp, case, plant
            self.actuator = type("A", (), {"tau_max": 2.5})()

    def fake_run_metrics(p: P, seed: int) -> claims.RunMetrics:
        ratios = plan[(p.exp, p.plant)]
        pd = p.case in {r[2] for r in claims.ROWS}
        f = [x if pd else 1.0 for x in ratios]
        return claims.RunMetrics(e1_rms=f[0], e1_max_late=1.0, qf_max_late=(f[1], f[2]), sat_frac=0.0,
                                 fast_clip_frac=0.0, status="ok")

    monkeypatch.setattr(claims, "_case", lambda exp, case, plant: P(exp, case, plant))
    monkeypatch.setattr(claims, "run_metrics", fake_run_metrics)
    monkeypatch.setattr(claims, "tau_needed_max", lambda p: 1.0)
    monkeypatch.setattr(claims, "linear_max_re", lambda p: -1.0)
    table = claims.render(2)
    head = next(line for line in table.splitlines() if line.startswith("| experiment"))
    col = [c.strip() for c in head.strip("|").split("|")].index("> 5x?")
    got = {}
    for line in table.splitlines():
        if line.startswith("| flexible"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            plant = "flexible" if cells[2] == "reduced" else "flexible_arm"
            got[(cells[0], plant)] = cells[col]
    want = {k: "yes" if min(v) >= 5.0 else "no" for k, v in plan.items()}
    assert got == want


# ---------------------------------------------------------------- sweep status (mutation 7)
def test_an_interrupted_sweep_is_never_complete(tmp_path: Path) -> None:
    """Mutation 7: SIGINT in the middle of a sweep -> its registry row says ``interrupted``, with fewer runs
    finished than planned; the same command again completes it."""
    require_core()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    args = [sys.executable, "-m", "satexp.cli", "sweep", "pendulum", "--seeds", "0:400", "--case", "nn",
            "--workers", "1", "--no-progress", "--runs-dir", str(tmp_path),
            "--set", "t_final=60"]  # 60 s runs, ~25 ms each: about 10 s of work left after the first 10 rows
    # (the 20 s runs of before took 3.6 s in all on an idle machine: under load the first rows were seen late)
    p = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True,
                         preexec_fn=fresh_signals)
    reg = tmp_path / "registry.sqlite"
    t0 = time.monotonic()
    n_done = 0
    while time.monotonic() - t0 < 60:  # wait until some batches are in the registry, then interrupt
        if reg.exists():
            try:
                with sqlite3.connect(reg, timeout=1) as c:
                    n_done = c.execute("select count(*) from runs where status = 'ok'").fetchone()[0]
            except sqlite3.Error:
                n_done = 0
            if n_done >= 10:
                break
        time.sleep(0.05)
    assert n_done >= 10, "the sweep did not get going"
    status = Path(f"/proc/{p.pid}/status").read_text() if Path(f"/proc/{p.pid}/status").exists() else ""
    masks = {k: int(v, 16) for k, v in (ln.split(":\t") for ln in status.splitlines() if ln[:6] in ("SigIgn", "SigBlk"))}
    assert not any(m & (1 << (signal.SIGINT - 1)) for m in masks.values()), masks  # the child can see Ctrl-C
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, (out, err)
    with sqlite3.connect(reg) as c:
        status, note = c.execute("select status, message from sweeps").fetchone()
        n_ok = c.execute("select count(*) from runs where status = 'ok'").fetchone()[0]
    assert status == "interrupted", (status, note)
    assert 10 <= n_ok < 400
    assert f"after {n_ok} of 400 runs" in (note or ""), note
    r = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    with sqlite3.connect(reg) as c:
        assert c.execute("select status from sweeps").fetchone()[0] == "complete"
        assert c.execute("select count(*) from runs where status = 'ok'").fetchone()[0] == 400
