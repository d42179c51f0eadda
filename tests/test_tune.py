"""satexp tune: deterministic given the sampler's seed, diverged trials recorded as the worst value,
an interrupted study resumes without repeating trials, the tuned overrides reproduce the best trial."""

from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

import pytest

pytest.importorskip("optuna")

import satexp  # noqa: E402
from satexp.cli import main  # noqa: E402
from satexp.errors import SatexpError  # noqa: E402
from satexp.optimize import tune as tune_mod  # noqa: E402

TINY = {"t_final": 1.0}  # 1 s horizon: each simulation takes milliseconds


def _tiny(runs: Path, **kw):
    args = dict(cases="nn", trials=8, train_seeds=[0, 1], holdout_seeds=[2, 3, 4], overrides=TINY,
                runs_dir=runs, workers=1)
    args.update(kw)
    return satexp.tune("pendulum", **args)["nn"]


def _trials(runs: Path, study: str) -> list[tuple[int, dict, float | None, str]]:
    con = sqlite3.connect(runs / "registry.sqlite")
    rows = con.execute("SELECT spec_json, metrics_json, status FROM runs WHERE sweep_id = ? AND run_id LIKE ? "
                       "ORDER BY run_id", (study, f"{study}-t%")).fetchall()
    out = []
    for spec, mets, status in rows:
        s, m = json.loads(spec), json.loads(mets)
        out.append((s["trial"], s["trial_params"], m["cases"]["nn"]["metrics"]["objective"], status))
    return out


def test_tiny_tune_is_deterministic_given_the_sampler_seed(tmp_path: Path) -> None:
    a = _tiny(tmp_path / "a", sampler_seed=3, holdout=False)
    b = _tiny(tmp_path / "b", sampler_seed=3, holdout=False, workers=2)  # the worker count does not matter
    c = _tiny(tmp_path / "c", sampler_seed=4, holdout=False)
    ta, tb, tc = _trials(tmp_path / "a", a.study_id), _trials(tmp_path / "b", b.study_id), _trials(tmp_path / "c", c.study_id)
    assert a.study_id == b.study_id != c.study_id
    assert len(ta) == 8 and ta == tb
    assert [t[1] for t in ta[1:]] != [t[1] for t in tc[1:]]  # another seed, other points
    assert ta[0][1] == {"controller.Kv": 10.0, "controller.lam[0]": 2.0, "nn.S": 5.0, "nn.k": 0.0001}  # spec's own
    assert a.best_value == min(t[2] for t in ta) and a.best_params == ta[a.best_trial][1]


def test_best_overrides_reproduce_the_best_trial(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    r = _tiny(tmp_path)
    f = r.study_dir / tune_mod.OVERRIDES
    assert f.is_file() and r.overrides and all(line in f.read_text() for line in r.overrides)
    # the tuned values through `satexp run --overrides FILE`, on a training seed: the trial's own number
    rc = main(["run", "pendulum", "--case", "nn", "--seed", "1", "--set", "t_final=1", "--overrides", str(f),
               "--no-record", "--runs-dir", str(tmp_path)])
    assert rc == 0
    row = sqlite3.connect(tmp_path / "registry.sqlite").execute(
        "SELECT metrics_json FROM runs WHERE sweep_id IS NULL").fetchone()
    e = json.loads(row[0])["cases"]["nn"]["metrics"]["e_rms"]
    trial = [t for t in _trials(tmp_path, r.study_id) if t[0] == r.best_trial][0]
    per_seed = json.loads(sqlite3.connect(tmp_path / "registry.sqlite").execute(
        "SELECT metrics_json FROM runs WHERE run_id = ?", (f"{r.study_id}-t{r.best_trial:05d}",)).fetchone()[0])
    assert e == per_seed["cases"]["nn"]["metrics"]["e_rms_s1"]
    assert trial[2] == pytest.approx(r.best_value)
    # hold-out: mean and a 95 % interval around it, on the hold-out seeds; the spec's values beside
    assert r.holdout is not None and r.baseline is not None and len(r.holdout.values) == 3
    assert r.holdout.ci95_lo <= r.holdout.mean <= r.holdout.ci95_hi
    assert r.holdout.mean == pytest.approx(sum(r.holdout.values) / 3)
    # the report's hook reads the finished study back without running anything; no study: None
    from satexp.optimize import tuned_overrides
    same = dict(overrides=TINY, train_seeds=[0, 1], holdout_seeds=[2, 3, 4])
    assert tuned_overrides("pendulum", "nn", runs_dir=tmp_path, **same) == r.overrides
    assert tuned_overrides("pendulum", "pd", runs_dir=tmp_path, **same) is None
    assert tuned_overrides("pendulum", "nn", runs_dir=tmp_path, sampler_seed=1, **same) is None


def test_a_diverged_trial_is_recorded_as_the_worst_value(tmp_path: Path) -> None:
    # without the limits and at dt = 0.01, Kv = 1000 is unstable in the sampled loop (the input held over
    # dt: Kv dt = 10 > 2), while the spec's own Kv = 10 (trial 0) is not
    r = satexp.tune("pendulum", "pd", trials=4, train_seeds=[0, 1], overrides={**TINY, "dt": 0.01,
                    "actuator.tau_max": 1e12, "actuator.tau_min": -1e12}, runs_dir=tmp_path, workers=1,
                    holdout=False, enqueue=[{"controller.Kv": 1000.0, "controller.lam[0]": 50.0}])["pd"]
    tr = _trials_pd(tmp_path, r.study_id)
    div = [t for t in tr if t[3] == "diverged"]
    assert div, tr
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    st = optuna.load_study(study_name=r.study_id,
                           storage=JournalStorage(JournalFileBackend(str(r.study_dir / tune_mod.JOURNAL))))
    vals = {t.number: t.value for t in st.trials}
    for num, _, obj, _ in div:
        assert vals[num] == math.inf and obj is None  # the worst value, in the study and in the registry
    ok = [t for t in tr if t[3] == "ok"]
    assert ok and r.best_trial in [t[0] for t in ok] and math.isfinite(r.best_value)


def _trials_pd(runs: Path, study: str) -> list[tuple[int, dict, float | None, str]]:
    con = sqlite3.connect(runs / "registry.sqlite")
    out = []
    for spec, mets, status in con.execute("SELECT spec_json, metrics_json, status FROM runs WHERE run_id LIKE ?",
                                          (f"{study}-t%",)):
        s, m = json.loads(spec), json.loads(mets)
        out.append((s["trial"], s["trial_params"], m["cases"]["pd"]["metrics"]["objective"], status))
    return sorted(out)


def test_an_interrupted_study_resumes_without_repeating_trials(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    full = _tiny(tmp_path / "full", holdout=False)
    want = _trials(tmp_path / "full", full.study_id)

    calls = {"n": 0}
    real_collect, real_submit = tune_mod._Evaluator.collect, tune_mod._Evaluator.submit

    def interrupted(self, handle):  # Ctrl-C while the second batch is being simulated
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real_collect(self, handle)

    monkeypatch.setattr(tune_mod._Evaluator, "collect", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _tiny(tmp_path / "cut", holdout=False)
    cut = tmp_path / "cut"
    first = _trials(cut, full.study_id)
    assert len(first) == 4  # the first batch is kept
    sw = sqlite3.connect(cut / "registry.sqlite").execute("SELECT status FROM sweeps").fetchone()
    assert sw[0] == "interrupted"

    evaluated: list[str] = []

    def counting(self, jobs, case):
        evaluated.extend(j[0] for j in jobs)
        return real_submit(self, jobs, case)

    monkeypatch.setattr(tune_mod._Evaluator, "collect", real_collect)
    monkeypatch.setattr(tune_mod._Evaluator, "submit", counting)
    again = _tiny(cut, holdout=False)
    assert again.skipped == 4 and again.done == 4
    trials_run = sorted({rid.rsplit("-s", 1)[0] for rid in evaluated})
    assert trials_run == [f"{full.study_id}-t{n:05d}" for n in range(4, 8)]  # none of the first four again
    assert _trials(cut, full.study_id) == want  # and the same study as without the interrupt


def test_search_space_errors_are_one_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    from satexp.experiments import SPECS_DIR

    src = SPECS_DIR / "pendulum.toml"
    bad = {
        '"actuator.tau_max" = { low = 1.0, high = 10.0 }': "cannot be searched",
        '"reference.omega" = { low = 1.0, high = 10.0 }': "cannot be searched",
        '"controller.u_max" = { low = 1.0, high = 10.0 }': "cannot be searched",
        '"controller.Kv" = { low = 10.0, high = 1.0 }': "low < high",
        '"controller.lam[5]" = { low = 1.0, high = 2.0 }': "out of range",
        '"controller.Kv" = { low = 0.0, high = 2.0, log = true }': "log range",
    }
    for i, (line, want) in enumerate(bad.items()):
        d = tmp_path / f"spec{i}"
        d.mkdir()
        text = src.read_text().replace('"controller.Kv" = { low = 0.1, high = 1000.0, log = true }', line)
        (d / "pendulum.toml").write_text(text)
        monkeypatch.setenv("SATEXP_EXPERIMENTS", str(d))
        rc = main(["tune", "pendulum", "--case", "pd", "--trials", "1", "--runs-dir", str(tmp_path / "r")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and want in err and "tune.space.pd" in err and len(err.splitlines()) == 1, err
    monkeypatch.delenv("SATEXP_EXPERIMENTS")
    with pytest.raises(SatexpError, match="no search space"):
        satexp.tune("flexible_accel", "open_loop", trials=1, runs_dir=tmp_path / "r")
