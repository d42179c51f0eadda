"""Sweeps: grid x seeds x cases, identical metrics on the process pool and on Dask, resume, aggregates."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from satexp import cli, experiments
from satexp.runs.compute import simulate_case
from satexp.runs.registry import Registry
from satexp.runs.report import aggregate
from satexp.runs.sweep import plan, split_values

S_KEY, KV_KEY, T_KEY = "nn.S", "Kv", "t_final"  # replaced below by the actual Params paths

def param_key(suffix: str, plant: str = "pendulum") -> str:
    """The dotted --set key of a Params leaf ending in ``suffix`` (robust to the Params layout)."""
    from satexp.core.params import defaults
    from satexp.runs.registry import flatten_params

    keys = [k for k in flatten_params(defaults(plant).to_dict()) if "[" not in k]
    return next(k for k in keys if k == suffix or k.endswith("." + suffix))


S_KEY, KV_KEY, T_KEY = param_key("nn.S"), param_key("Kv"), param_key("t_final")
GRID = ["--grid", f"{S_KEY}=5,10", "--grid", f"{KV_KEY}=[5],[10],[20]"]
SHORT = ["--set", f"{T_KEY}=0.4"]


def leaf(d: dict, key: str):  # type: ignore[no-untyped-def]
    for k in key.split("."):
        d = d[k]
    return d


def sweep(tmp_path: Path, name: str, *extra: str) -> int:
    return cli.main(["sweep", "pendulum", "--seeds", "0:4", *GRID, *SHORT, "--no-progress",
                     "--runs-dir", str(tmp_path / name), *extra])


def metrics_by_run(runs_dir: Path) -> dict[str, dict]:
    return {r["run_id"]: r["metrics"] for r in Registry(runs_dir).query()}


def test_grid_of_2x3_with_4_seeds_gives_24_runs_per_case(tmp_path: Path) -> None:
    assert sweep(tmp_path, "a", "--workers", "2") == 0
    rs = Registry(tmp_path / "a").query()
    for case in ("pd", "nn"):
        assert sum(r["cases"] == case for r in rs) == 24
    assert len(rs) == 48 and {r["status"] for r in rs} == {"ok"}
    # the grid values reached the runs (through the spec's override machinery)
    spec = json.loads(next(r for r in rs if r["run_id"].endswith("g005-s3-nn"))["spec_json"])
    pd_ = spec["cases"]["nn"]["params"]
    assert leaf(pd_, KV_KEY) == [20.0] and leaf(pd_, S_KEY) == 10.0
    # and a run's metrics equal an independent single-process simulation
    from satexp.experiments.metrics import case_metrics, jsonable
    from satexp.core.params import from_dict

    p = from_dict(spec["cases"]["nn"]["params"])
    _, res = simulate_case(p, 3, "c")
    want = jsonable(case_metrics(p, res))
    got = next(r for r in rs if r["run_id"].endswith("g005-s3-nn"))["metrics"]["nn"]
    assert got == want


def test_dask_local_cluster_and_process_pool_give_identical_metrics(tmp_path: Path) -> None:
    assert sweep(tmp_path, "pool", "--workers", "2") == 0
    assert sweep(tmp_path, "dask", "--executor", "dask", "--workers", "2") == 0
    a, b = metrics_by_run(tmp_path / "pool"), metrics_by_run(tmp_path / "dask")
    assert len(a) == 48 and a == b  # same run ids (same definition), bit-identical metric floats


def test_same_command_resumes_and_resume_by_id(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sweep(tmp_path, "r") == 0
    reg = Registry(tmp_path / "r")
    (sw,) = reg.sweeps()
    # forget some runs, as if killed: both ways of resuming redo exactly those
    con = __import__("sqlite3").connect(tmp_path / "r" / "registry.sqlite")
    con.execute("DELETE FROM runs WHERE run_id LIKE '%-s2-%'")
    con.commit()
    con.close()
    before = metrics_by_run(tmp_path / "r")
    assert len(before) == 36
    capsys.readouterr()
    assert sweep(tmp_path, "r") == 0
    assert "12 runs done" in capsys.readouterr().out and len(reg.query()) == 48
    con = __import__("sqlite3").connect(tmp_path / "r" / "registry.sqlite")
    con.execute("DELETE FROM runs WHERE run_id LIKE '%-s0-%'")
    con.commit()
    con.close()
    assert cli.main(["sweep", "--resume", sw["sweep_id"][:16], "--no-progress", "--runs-dir", str(tmp_path / "r")]) == 0
    assert "12 runs done" in capsys.readouterr().out
    after = metrics_by_run(tmp_path / "r")
    assert len(after) == 48 and {k: after[k] for k in before} == before


def test_sweep_report_statistics_and_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sweep(tmp_path, "s") == 0
    capsys.readouterr()
    assert cli.main(["sweep-report", "sw-pendulum", "--runs-dir", str(tmp_path / "s"), "--csv",
                     str(tmp_path / "out.csv")]) == 0
    out = capsys.readouterr().out
    assert "95% CI" in out and f"{S_KEY}=10, {KV_KEY}=[20]" in out
    with open(tmp_path / "out.csv") as f:
        table = list(csv.DictReader(f))
    row = next(r for r in table if r["grid"] == f"{S_KEY}=5, {KV_KEY}=[10]" and r["case"] == "nn" and r["metric"] == "e1_rms")
    vals = np.array([r["metrics"]["nn"]["e1_rms"] for r in Registry(tmp_path / "s").query()
                     if r["run_id"].endswith(("-nn",)) and "-g001-" in r["run_id"]])
    assert vals.size == 4 and int(row["n"]) == 4
    from scipy import stats

    half = stats.t.ppf(0.975, 3) * vals.std(ddof=1) / math.sqrt(4)
    assert float(row["mean"]) == pytest.approx(vals.mean(), rel=1e-12)
    assert float(row["std"]) == pytest.approx(vals.std(ddof=1), rel=1e-12)
    assert float(row["min"]) == vals.min() and float(row["max"]) == vals.max()
    assert float(row["ci95_lo"]) == pytest.approx(vals.mean() - half, rel=1e-12)
    assert float(row["ci95_hi"]) == pytest.approx(vals.mean() + half, rel=1e-12)
    assert vals.std() > 0  # the seeds do change the NN's first layer


def test_record_summary_writes_distributions_and_envelope(tmp_path: Path) -> None:
    pytest.importorskip("rerun")
    assert cli.main(["sweep", "pendulum", "--seeds", "0:3", "--case", "nn", *SHORT, "--record", "summary",
                     "--no-progress", "--runs-dir", str(tmp_path / "m")]) == 0
    (sw,) = Registry(tmp_path / "m").sweeps()
    rrd = tmp_path / "m" / sw["sweep_id"] / f"{sw['sweep_id']}.rrd"
    assert rrd.is_file() and rrd.stat().st_size > 1000
    from satexp.runs.report import envelope

    env = envelope(tmp_path / "m", sw["sweep_id"])
    t, e = env["g000-nn"]
    assert e.shape == (3, t.size) and np.all(e[0] <= e[1]) and np.all(e[1] <= e[2])
    assert np.any(e[0] < e[2])


def test_record_all_writes_complete_run_folders(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sweep", "pendulum", "--seeds", "0:2", *SHORT, "--record", "all", "--no-progress",
                     "--runs-dir", str(tmp_path / "all")]) == 0
    from satexp.runs.store import verify_run

    rs = Registry(tmp_path / "all").query()
    assert len(rs) == 4
    for r in rs:
        assert verify_run(Path(r["path"])) == []
    capsys.readouterr()
    assert cli.main(["rerun", rs[0]["run_id"], "--runs-dir", str(tmp_path / "all")]) == 0
    assert "IDENTICAL" in capsys.readouterr().out


@pytest.mark.parametrize("argv, words", [
    (["--seeds", "3:1"], ["--seeds"]),
    (["--seeds", "0:2", "--grid", S_KEY], ["--grid"]),
    (["--seeds", "0:2", "--grid", "nn.Q=1,2"], ["nn.Q"]),
    (["--seeds", "0:2", "--grid", f"{S_KEY}=1,x"], [S_KEY]),
    (["--seeds", "0:2", "--grid", f"{S_KEY}=-1,2"], [f"--grid {S_KEY}=-1"]),
    (["--seeds", "0:2", "--executor", "spark"], ["--executor"]),
    (["--seeds", "0:2", "--workers", "0"], ["--workers"]),
    (["--seeds", "0:2", "--case", "zz"], ["zz"]),
    (["--resume", "sw-nothing"], ["sw-nothing"]),
])
def test_bad_sweep_arguments_one_line(tmp_path: Path, argv: list[str], words: list[str],
                                      capsys: pytest.CaptureFixture[str]) -> None:
    exp = [] if argv[0] == "--resume" else ["pendulum"]
    rc = cli.main(["sweep", *exp, *argv, "--no-progress", "--runs-dir", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("satexp: error: ") and err.count("\n") == 1, err
    for w in words:
        assert w in err, err


def test_split_values_and_plan_identity() -> None:
    assert split_values("1,2,[3,4],{ a = 1, b = 2 },'x,y'") == ["1", "2", "[3,4]", "{ a = 1, b = 2 }", "'x,y'"]
    spec = experiments.load_experiment("pendulum")
    g, t = [f"{S_KEY}=1,2"], [f"{T_KEY}=1"]
    a, b, c = plan(spec, [0, 1], None, g, t, "c"), plan(spec, [0, 1], None, g, t, "c"), plan(spec, [0, 1, 2], None, g, t, "c")
    assert a.sweep_id == b.sweep_id != c.sweep_id and a.n_runs == 2 * 2 * 2
