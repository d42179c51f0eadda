"""The SQLite registry: concurrent writers, queries with --where."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

import satexp
from satexp import cli
from satexp.errors import SatexpError
from satexp.runs.registry import Registry, flatten_params, parse_where

SRC = Path(satexp.__file__).resolve().parents[1]


def env_with_src() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def test_eight_processes_at_once_all_land(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    procs = [
        subprocess.Popen([sys.executable, "-m", "satexp.cli", "run", "pendulum", "--seed", str(i), "--no-record",
                          "--set", "t_final=0.2", "--runs-dir", str(runs)],
                         env=env_with_src(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for i in range(8)
    ]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
    con = sqlite3.connect(runs / "registry.sqlite")
    try:
        rows = con.execute("SELECT run_id, seed, status FROM runs").fetchall()
        mode = con.execute("PRAGMA journal_mode").fetchone()[0]
        nvals = con.execute("SELECT count(DISTINCT run_id) FROM vals WHERE kind = 'metric'").fetchone()[0]
    finally:
        con.close()
    assert mode.lower() == "wal"
    assert len(rows) == 8, rows
    assert sorted(int(r[1]) for r in rows) == list(range(8))
    assert all(r[2] == "ok" for r in rows)
    assert len({r[0] for r in rows}) == 8
    assert nvals == 8  # every run's metrics landed too
    assert len([d for d in runs.iterdir() if d.is_dir()]) == 8


def fake_run(reg: Registry, rid: str, exp: str, seed: int, status: str, metrics: dict[str, dict[str, float]],
             S: float = 5.0) -> None:
    spec = {"cases": {c: {"params": {"nn": {"S": S, "on": c == "nn"}, "Kv": [10.0], "plant": "pendulum"}}
                      for c in metrics}}
    reg.start(rid, exp, seed, "c", reg.runs_dir / rid, f"2025-01-01T00:00:0{seed}", list(metrics), [], spec,
              {"commit": None, "dirty": None})
    reg.finish(rid, status, "", f"2025-01-01T00:00:1{seed}", 0.1,
               {"cases": {c: {"metrics": m} for c, m in metrics.items()}})


@pytest.fixture()
def reg(tmp_path: Path) -> Registry:
    r = Registry(tmp_path / "runs")
    fake_run(r, "a", "pendulum", 0, "ok", {"pd": {"e1_rms": 0.5}, "nn": {"e1_rms": 0.01}}, S=5.0)
    fake_run(r, "b", "pendulum", 1, "ok", {"pd": {"e1_rms": 0.02}, "nn": {"e1_rms": 0.2}}, S=10.0)
    fake_run(r, "c", "twolink", 2, "diverged", {"pd": {"e1_rms": 3.0}, "nn": {"e1_rms": 0.05}})
    return r


def ids(rows: list[dict]) -> list[str]:
    return [r["run_id"] for r in rows]


def test_where_semantics(reg: Registry) -> None:
    assert ids(reg.query()) == ["a", "b", "c"]
    assert ids(reg.query("pendulum")) == ["a", "b"]
    assert ids(reg.query(where=[parse_where("nn.e1_rms<0.1")])) == ["a", "c"]  # case-qualified
    assert ids(reg.query(where=[parse_where("pd.e1_rms<0.1")])) == ["b"]
    assert ids(reg.query(where=[parse_where("e1_rms<0.02")])) == ["a"]  # any case
    assert ids(reg.query(where=[parse_where("e1_rms<=0.02")])) == ["a", "b"]
    assert ids(reg.query(where=[parse_where("status=diverged")])) == ["c"]
    assert ids(reg.query(where=[parse_where("status!=diverged"), parse_where("nn.e1_rms>0.1")])) == ["b"]
    assert ids(reg.query(where=[parse_where("seed>=1")])) == ["b", "c"]
    assert ids(reg.query(where=[parse_where("nn.S>6")])) == ["b"]  # a parameter, any case
    assert ids(reg.query(where=[parse_where("nn.nn.on=true")])) == ["a", "b", "c"]  # case nn, key nn.on
    assert ids(reg.query(where=[parse_where("pd.nn.on=1")])) == []
    assert ids(reg.query(where=[parse_where("Kv[0]=10")])) == ["a", "b", "c"]
    assert ids(reg.query(limit=1)) == ["c"]
    assert reg.query()[0]["metrics"] == {"pd": {"e1_rms": 0.5}, "nn": {"e1_rms": 0.01}}


def test_where_errors(reg: Registry) -> None:
    with pytest.raises(SatexpError, match="no run has a metric or parameter 'e9_rms'"):
        reg.query(where=[parse_where("e9_rms<1")])
    for bad in ("e1_rms", "<3", "e1_rms<", "e1_rms<abc"):
        with pytest.raises(SatexpError, match="--where"):
            parse_where(bad)


def test_flatten_params() -> None:
    f = flatten_params({"nn": {"S": 5.0, "v_range": [-1.0, 1.0]}, "Kv": [10.0], "plant": "pendulum"})
    assert f["nn.S"] == 5.0 and f["nn.v_range[1]"] == 1.0 and json.loads(f["Kv"]) == [10.0]
    assert f["plant"] == "pendulum"


def test_runs_command_filters(tmp_path: Path, reg: Registry, capsys: pytest.CaptureFixture[str]) -> None:
    rd = str(reg.runs_dir)
    assert cli.main(["runs", "--runs-dir", rd, "--where", "nn.e1_rms<0.1"]) == 0
    out = capsys.readouterr().out
    assert "twolink" in out and " a " in out and " b " not in out
    assert cli.main(["runs", "pendulum", "--runs-dir", rd]) == 0
    out = capsys.readouterr().out
    assert "twolink" not in out and "pendulum" in out
    assert cli.main(["runs", "--runs-dir", rd, "--where", "zz<1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("satexp: error: --where") and err.count("\n") == 1


def test_runs_without_registry(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["runs", "--runs-dir", str(tmp_path / "none")]) == 0
    assert "no runs" in capsys.readouterr().out


def test_registry_row_written_before_and_after(tmp_path: Path) -> None:
    r = Registry(tmp_path / "runs")
    r.start("x", "pendulum", "appendix", "python", tmp_path / "runs" / "x", "t0", ["pd"], ["nn.S=1"],
            {"cases": {}}, {"commit": "abc", "dirty": True})
    row = r.get("x")
    assert row is not None and row["status"] == "running" and row["seed"] == "appendix" and row["seed_num"] is None
    assert row["git_commit"] == "abc" and row["git_dirty"] == 1 and json.loads(row["sets"]) == ["nn.S=1"]
    r.finish("x", "interrupted", "stopped", "t1", 1.5, {})
    row = r.get("x")
    assert row is not None and row["status"] == "interrupted" and row["message"] == "stopped"
    assert r.count() == 1
