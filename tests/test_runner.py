"""Runs: directory contents, divergence, interruption, determinism, rerun on both engines."""

from __future__ import annotations

import importlib
import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import satexp
from satexp import cli, experiments, runs
from satexp.core.params import from_dict
from satexp.core.signals import catalogue

SRC = Path(satexp.__file__).resolve().parents[1]
SHORT = ["--set", "t_final=0.5"]


def env_with_src() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def run_cli(tmp_path: Path, *args: str) -> int:
    return cli.main([*args, "--runs-dir", str(tmp_path / "runs")])


def only_run(tmp_path: Path) -> Path:
    dirs = [d for d in (tmp_path / "runs").iterdir() if d.is_dir()]
    assert len(dirs) == 1, dirs
    return dirs[0]


def registry_rows(tmp_path: Path) -> list[sqlite3.Row]:
    con = sqlite3.connect(tmp_path / "runs" / "registry.sqlite")
    con.row_factory = sqlite3.Row
    try:
        return list(con.execute("SELECT * FROM runs ORDER BY started"))
    finally:
        con.close()


def load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_run_directory_contents(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(tmp_path, "run", "flexible_sine", "--no-record", *SHORT) == 0
    d = only_run(tmp_path)
    out = capsys.readouterr().out
    assert str(d) in out and "ok" in out
    for f in ("spec.json", "weights.npz", "signals.npz", "metrics.json", "env.json"):
        assert (d / f).is_file(), f
    assert not (d / f"{d.name}.rrd").exists()  # --no-record
    spec = json.loads((d / "spec.json").read_text())
    assert spec["experiment"] == "flexible_sine" and spec["seed"] == 0 and spec["engine"] == "c"
    assert set(spec["cases"]) == {"pd", "nn", "pd_appendix", "nn_appendix", "pd_arm", "nn_arm",
                                 "pd_arm_616", "pd_arm_long"}
    sig = load_npz(d / "signals.npz")
    for case, cd in spec["cases"].items():
        p = from_dict(cd["params"])
        assert p.t_final == 0.5
        assert sig[f"{case}/t"].shape == (p.n_samples,)
        for info in catalogue(p):
            a = sig[f"{case}/{info.name}"]
            assert a.shape[0] == p.n_samples
            assert (a.shape[1] if a.ndim == 2 else 1) == info.width
    w = load_npz(d / "weights.npz")
    assert str(w["seed"]) == "0"
    assert w["nn/V"].shape == (4, 10) and w["nn/VF"].shape == (9, 20) and "nn/W_final" in w
    m = json.loads((d / "metrics.json").read_text())
    assert m["status"] == "ok" and set(m["cases"]) == set(spec["cases"])
    assert "qf1_rms" in m["cases"]["nn"]["metrics"]
    env = json.loads((d / "env.json").read_text())
    for k in ("git", "packages", "compiler", "host", "started", "finished", "status"):
        assert k in env
    assert env["status"] == "ok" and env["finished"] and {"commit", "dirty"} <= set(env["git"])
    assert env["packages"]["numpy"] == np.__version__
    rows = registry_rows(tmp_path)
    assert len(rows) == 1 and rows[0]["status"] == "ok" and rows[0]["run_id"] == d.name


def test_case_selection_and_appendix_seed(tmp_path: Path) -> None:
    assert run_cli(tmp_path, "run", "flexible_sine", "--case", "nn_appendix", "--seed", "appendix",
                   "--no-record", *SHORT) == 0
    d = only_run(tmp_path)
    spec = json.loads((d / "spec.json").read_text())
    assert list(spec["cases"]) == ["nn_appendix"] and spec["seed"] == "appendix"
    from satexp.core.weights import draw_appendix

    w = load_npz(d / "weights.npz")
    ref = draw_appendix(from_dict(spec["cases"]["nn_appendix"]["params"]))
    np.testing.assert_array_equal(w["nn_appendix/V"], ref.V)
    np.testing.assert_array_equal(w["nn_appendix/vF0"], ref.vF0)


def test_forced_divergence(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rc = run_cli(tmp_path, "run", "pendulum", "--no-record", "--set", "bound=0.001", "--set", "t_final=2")
    assert rc != 0
    out = capsys.readouterr().out
    assert "DIVERGED" in out and "t =" in out
    d = only_run(tmp_path)
    m = json.loads((d / "metrics.json").read_text())
    assert m["status"] == "diverged"
    sig = load_npz(d / "signals.npz")
    for case in ("pd", "nn"):
        assert m["cases"][case]["status"] == "diverged" and "diverged at t" in m["cases"][case]["message"]
        n = sig[f"{case}/t"].shape[0]
        assert 0 < n < 2001  # partial signals kept
        assert sig[f"{case}/x"].shape[0] == n
        assert m["cases"][case]["metrics"]["n_samples"] == n
    rows = registry_rows(tmp_path)
    assert rows[0]["status"] == "diverged" and "diverged at t" in rows[0]["message"]
    assert json.loads((d / "env.json").read_text())["status"] == "diverged"


def test_divergence_with_huge_gain_one_case(tmp_path: Path) -> None:
    # an unlimited actuator and a destabilising gain in case nn only; pd is untouched
    rc = run_cli(tmp_path, "run", "pendulum", "--no-record", "--set", "t_final=2", "--set", "case.nn.controller.Kv=[-1e3]",
                 "--set", "case.nn.actuator={ tau_max = 1e12, tau_min = -1e12 }", "--set", "bound=1e3")
    assert rc == 1
    m = json.loads((only_run(tmp_path) / "metrics.json").read_text())
    assert m["cases"]["pd"]["status"] == "ok" and m["cases"]["nn"]["status"] == "diverged"


def test_interrupt_between_cases(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    compute_mod = importlib.import_module("satexp.runs.compute")  # the module, not runs.compute (the function)
    real = compute_mod.simulate_case
    calls: list[int] = []

    def flaky(p, seed, engine):  # type: ignore[no-untyped-def]
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(p, seed, engine)

    monkeypatch.setattr(compute_mod, "simulate_case", flaky)
    rc = run_cli(tmp_path, "run", "pendulum", "--no-record", *SHORT)
    assert rc == 130
    d = only_run(tmp_path)
    m = json.loads((d / "metrics.json").read_text())
    assert m["status"] == "interrupted" and list(m["cases"]) == ["pd"] and m["missing_cases"] == ["nn"]
    assert {k.split("/")[0] for k in load_npz(d / "signals.npz")} == {"pd"}
    assert registry_rows(tmp_path)[0]["status"] == "interrupted"
    assert "INTERRUPTED" in capsys.readouterr().out


@pytest.mark.parametrize("engine", ["c", "python"])
def test_rerun_bit_for_bit(tmp_path: Path, engine: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(tmp_path, "run", "pendulum", "--engine", engine, "--no-record", *SHORT) == 0
    d = only_run(tmp_path)
    capsys.readouterr()
    assert run_cli(tmp_path, "rerun", d.name) == 0
    out = capsys.readouterr().out
    assert "IDENTICAL" in out and f"engine {engine}" in out
    # tamper with one sample: the rerun must notice
    sig = load_npz(d / "signals.npz")
    sig["nn/tau"] = sig["nn/tau"].copy()
    sig["nn/tau"][3] = np.nextafter(sig["nn/tau"][3], np.inf)
    np.savez(d / "signals.npz", **sig)
    assert run_cli(tmp_path, "rerun", d.name) == 1
    out = capsys.readouterr().out
    assert "DIFFERS" in out and "nn/tau" in out and "sample 3" in out


def test_rerun_of_diverged_run_reproduces(tmp_path: Path) -> None:
    run_cli(tmp_path, "run", "pendulum", "--no-record", "--set", "bound=0.001", *SHORT)
    assert run_cli(tmp_path, "rerun", "latest") == 0


def test_same_seed_same_signals_in_two_processes(tmp_path: Path) -> None:
    dirs = []
    for i in range(2):
        rd = tmp_path / f"runs{i}"
        subprocess.run([sys.executable, "-m", "satexp.cli", "run", "flexible_sine", "--seed", "7", "--no-record",
                        "--runs-dir", str(rd), *SHORT], check=True, env=env_with_src(), capture_output=True)
        dirs.append(next(d for d in rd.iterdir() if d.is_dir()))
    a, b = load_npz(dirs[0] / "signals.npz"), load_npz(dirs[1] / "signals.npz")
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes(), k
    # and a different seed gives different NN signals (the seed is actually used)
    rd = tmp_path / "runs_other"
    subprocess.run([sys.executable, "-m", "satexp.cli", "run", "flexible_sine", "--seed", "8", "--no-record",
                    "--case", "nn", "--runs-dir", str(rd), *SHORT], check=True, env=env_with_src(), capture_output=True)
    c = load_npz(next(d for d in rd.iterdir() if d.is_dir()) / "signals.npz")
    assert c["nn/nn_W"].tobytes() != a["nn/nn_W"].tobytes()


def test_compute_is_pure(tmp_path: Path) -> None:
    spec = experiments.load_experiment("pendulum")
    req = runs.make_request(spec, seed=3, sets=["t_final=0.3"])
    o1, o2 = runs.compute(req), runs.compute(req)
    for c in req.cases:
        for k, v in o1.cases[c].result.signals.items():
            assert v.tobytes() == o2.cases[c].result.signals[k].tobytes()
        assert o1.cases[c].metrics == o2.cases[c].metrics
    # the request survives pickling (it can be shipped to a worker) and spec.json round trip
    import pickle

    req2 = pickle.loads(pickle.dumps(req))
    assert runs.RunRequest.from_spec_dict(json.loads(json.dumps(req2.spec_dict()))).cases == req.cases


def test_seed_range_makes_one_run_per_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert run_cli(tmp_path, "run", "pendulum", "--seeds", "2:5", "--no-record", *SHORT) == 0
    rows = registry_rows(tmp_path)
    assert sorted(r["seed"] for r in rows) == ["2", "3", "4"]
    assert len([d for d in (tmp_path / "runs").iterdir() if d.is_dir()]) == 3
    assert capsys.readouterr().out.count("->") == 3


def test_recording_written_and_shown(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("rerun")
    from satexp import recording  # noqa: F401  (the other helper's module must exist)

    assert run_cli(tmp_path, "run", "pendulum", *SHORT) == 0
    d = only_run(tmp_path)
    rrd = d / f"{d.name}.rrd"
    assert rrd.is_file() and rrd.stat().st_size > 0
    from satexp.recording.read import read_rrd

    r = read_rrd(rrd)
    assert set(r.cases()) >= {"pd", "nn"}
    capsys.readouterr()
    assert run_cli(tmp_path, "show", d.name) == 0
    out = capsys.readouterr().out
    assert "recording" in out and "e1_rms" in out and "signals.npz" in out


def test_experiments_from_env_var(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    exp = tmp_path / "exps"
    exp.mkdir()
    text = (Path(__file__).resolve().parents[1] / "experiments" / "pendulum.toml").read_text()
    (exp / "mypend.toml").write_text(text.replace('name = "pendulum"', 'name = "mypend"'))
    monkeypatch.setenv("SATEXP_EXPERIMENTS", str(exp))
    assert run_cli(tmp_path, "run", "mypend", "--no-record", *SHORT) == 0
    assert json.loads((only_run(tmp_path) / "spec.json").read_text())["experiment"] == "mypend"
