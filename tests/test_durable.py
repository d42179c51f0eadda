"""Durable runs under faults, each on a real subprocess: signals, a damaged registry, a full disk, a read-only dir."""

from __future__ import annotations

import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import fresh_signals

import satexp
from satexp import cli
from satexp.runs.registry import Registry
from satexp.runs.store import verify_run

SRC = Path(satexp.__file__).resolve().parents[1]
RNG_SEED = 20250110  # the random kill delays are drawn from this seed: deterministic

def param_key(suffix: str, plant: str = "pendulum") -> str:
    """The dotted --set key of a Params leaf ending in ``suffix`` (robust to the Params layout)."""
    from satexp.core.params import defaults
    from satexp.runs.registry import flatten_params

    keys = [k for k in flatten_params(defaults(plant).to_dict()) if "[" not in k]
    return next(k for k in keys if k == suffix or k.endswith("." + suffix))


T = param_key("t_final")




def env_with_src() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def satexp_proc(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "satexp.cli", *args], env=env_with_src(),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=fresh_signals)


def satexp_run(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "satexp.cli", *args], env=env_with_src(),
                          capture_output=True, text=True, timeout=timeout)


def rows(runs_dir: Path) -> list[dict]:
    return Registry(runs_dir).query()


def assert_one_line(err: str, *words: str) -> None:
    assert err.startswith("satexp: error: "), err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for w in words:
        assert w in err, err


def kill_at(proc: subprocess.Popen[str], sig: int, delay: float) -> tuple[str, str]:
    time.sleep(delay)
    if proc.poll() is None:
        proc.send_signal(sig)
    out, err = proc.communicate(timeout=300)
    return out, err


def assert_stored_runs_complete(runs_dir: Path) -> None:
    """Every run whose row is finished has a complete, readable folder (all files, every case)."""
    for r in rows(runs_dir):
        if r["status"] in ("ok", "diverged", "interrupted") and r["path"]:
            d = Path(r["path"])
            assert verify_run(d) == [], (r["run_id"], r["status"], verify_run(d))
            spec = json.loads((d / "spec.json").read_text())
            mets = json.loads((d / "metrics.json").read_text())
            with __import__("numpy").load(d / "signals.npz") as z:
                have = {k.split("/")[0] for k in z.files}
            for c in spec["cases"]:
                assert c in have or c in mets["missing_cases"], (r["run_id"], c)
            if r["status"] == "ok":
                assert have == set(spec["cases"])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_signal_during_a_run_then_again(tmp_path: Path, sig: int) -> None:
    runs_dir = tmp_path / "runs"
    rng = random.Random(RNG_SEED + int(sig))
    args = ("run", "flexible_sine", "--no-record", "--set", f"{T}=6", "--runs-dir", str(runs_dir))
    assert satexp_run(*args[:-2], "--runs-dir", str(tmp_path / "warm")).returncode == 0  # warm caches
    outcomes = []
    for i in range(4):  # random points of a run after start-up: loading the spec, a case, writing
        ready = tmp_path / f"ready-{i}"
        p = subprocess.Popen([sys.executable, "-m", "satexp.cli", *args],
                             env={**env_with_src(), "SATEXP_READY_FILE": str(ready)},
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        t0 = time.monotonic()
        while not ready.exists() and p.poll() is None and time.monotonic() - t0 < 60:
            time.sleep(0.005)  # the signal goes only once satexp handles it (not during Python's site import)
        assert ready.exists(), "the run never reported it was past start-up"
        _, err = kill_at(p, sig, rng.uniform(0.0, 1.0))
        assert "Traceback" not in err and "Fatal Python error" not in err, err
        if sig != signal.SIGKILL:
            assert p.returncode in (0, 130), (p.returncode, err)
        outcomes.append(p.returncode)
    assert satexp_run(*args).returncode == 0  # "resume": the run again
    rs = rows(runs_dir)
    folders = [d for d in runs_dir.iterdir() if d.is_dir()]
    assert len({r["run_id"] for r in rs}) == len(rs)
    assert {r["run_id"] for r in rs} <= {d.name for d in folders}
    assert not [r for r in rs if r["status"] == "running"], rs  # killed ones show as crashed, never running
    if sig != signal.SIGKILL:
        assert all(rc in (0, 130) for rc in outcomes), outcomes
        assert {r["status"] for r in rs} <= {"ok", "interrupted"}
    assert_stored_runs_complete(runs_dir)
    assert sum(r["status"] == "ok" for r in rs) >= 1
    chk = satexp_run("registry", "check", "--runs-dir", str(runs_dir))
    assert "Traceback" not in chk.stderr
    if any(r["status"] == "crashed" for r in rs):
        assert "crashed" in chk.stdout


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_signal_during_a_sweep_then_resume(tmp_path: Path, sig: int) -> None:
    runs_dir = tmp_path / "runs"
    rng = random.Random(RNG_SEED * 3 + int(sig))
    args = ("sweep", "pendulum", "--seeds", "0:30", "--grid", f"{param_key('nn.S')}=5,10", "--set", f"{T}=2",
            "--record", "all", "--workers", "2", "--no-progress", "--runs-dir", str(runs_dir))
    p = satexp_proc(*args)
    _, err = kill_at(p, sig, rng.uniform(0.8, 2.0))
    started = (runs_dir / "registry.sqlite").exists()
    if not (p.returncode == -sig and sig != signal.SIGKILL and not started):
        # (a signal inside the interpreter's own start-up, before any satexp code ran, on a loaded
        # machine, is the one case Python reports itself: nothing was registered then)
        assert "Traceback" not in err, err
    if sig != signal.SIGKILL and started:
        assert p.returncode in (0, 130), (p.returncode, err)
    if sig == signal.SIGKILL:
        time.sleep(0.5)  # let the orphaned pool workers exit
    r = satexp_run(*args)
    assert r.returncode == 0, r.stderr
    rs = rows(runs_dir)
    assert len(rs) == 2 * 30 * 2 and len({x["run_id"] for x in rs}) == len(rs)
    assert {x["status"] for x in rs} == {"ok"}
    assert_stored_runs_complete(runs_dir)
    assert satexp_run("registry", "check", "--runs-dir", str(runs_dir)).returncode == 0
    # the sweep-level record says complete
    (sw,) = Registry(runs_dir).sweeps()
    assert sw["status"] == "complete"


@pytest.mark.parametrize("damage", ["truncated", "garbage", "deleted"])
def test_damaged_registry_detected_and_rebuilt(tmp_path: Path, damage: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    runs_dir = tmp_path / "runs"
    for seed in ("0", "1"):
        assert satexp_run("run", "pendulum", "--seed", seed, "--no-record", "--set", f"{T}=0.3",
                          "--runs-dir", str(runs_dir)).returncode == 0
    assert satexp_run("sweep", "pendulum", "--seeds", "0:3", "--set", f"{T}=0.3", "--no-progress",
                      "--runs-dir", str(runs_dir)).returncode == 0
    before = {r["run_id"]: (r["status"], r["metrics"]) for r in rows(runs_dir)}
    assert len(before) == 2 + 6
    reg = runs_dir / "registry.sqlite"
    for side in ("-wal", "-shm"):
        Path(f"{reg}{side}").unlink(missing_ok=True)
    if damage == "truncated":
        reg.write_bytes(b"")
    elif damage == "garbage":
        reg.write_bytes(random.Random(1).randbytes(8192))
    else:
        reg.unlink()
    n_folders = len(list(runs_dir.iterdir()))
    for argv in (["runs"], ["run", "pendulum", "--no-record", "--set", f"{T}=0.3"], ["registry", "check"]):
        r = satexp_run(*argv, "--runs-dir", str(runs_dir))
        assert r.returncode != 0 and "Traceback" not in r.stderr + r.stdout, r
        assert "satexp registry rebuild" in r.stderr + r.stdout, r
    assert len(list(runs_dir.iterdir())) == n_folders  # no empty run folder left behind
    assert (not reg.exists()) if damage == "deleted" else reg.exists()  # nothing recreated behind our back
    r = satexp_run("registry", "rebuild", "--runs-dir", str(runs_dir))
    assert r.returncode == 0 and "8 runs" in r.stdout, r
    after = {x["run_id"]: (x["status"], x["metrics"]) for x in rows(runs_dir)}
    assert after == before
    assert satexp_run("registry", "check", "--runs-dir", str(runs_dir)).returncode == 0
    assert satexp_run("sweep-report", "sw-pendulum", "--runs-dir", str(runs_dir)).returncode == 0


def test_fresh_runs_dir_creates_the_registry(tmp_path: Path) -> None:
    assert satexp_run("run", "pendulum", "--no-record", "--set", f"{T}=0.2",
                      "--runs-dir", str(tmp_path / "new")).returncode == 0
    assert (tmp_path / "new" / "registry.sqlite").read_bytes()[:16] == b"SQLite format 3\x00"


def _mount(*args: str) -> str | None:
    """Run mount; the reason it cannot, or None."""
    if os.geteuid() != 0:
        return "mounting a tmpfs needs root"
    r = subprocess.run(["mount", *args], capture_output=True, text=True)
    return None if r.returncode == 0 else f"mount {' '.join(args)} failed: {r.stderr.strip()}"


@pytest.fixture()
def small_tmpfs(tmp_path: Path):  # type: ignore[no-untyped-def]
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    why = _mount("-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt))
    if why:
        pytest.skip(why)
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_full_disk_is_one_line_and_the_row_failed(small_tmpfs: Path) -> None:
    # the whole runs dir (registry included) lives on a 1 MiB tmpfs; the signals (several MiB) do not fit.
    # The temporary file is removed on ENOSPC, so the registry (small) can still record the failure.
    runs_dir = small_tmpfs / "runs"
    args = ("run", "flexible_sine", "--case", "nn", "--no-record", "--set", f"{T}=6", "--runs-dir", str(runs_dir))
    r = satexp_run(*args)  # the estimate is above the free space: refused before anything is written
    assert r.returncode == 2, r
    assert_one_line(r.stderr, "would write about", "free", "SATEXP_MAX_DISK=")
    assert not runs_dir.exists() or not rows(runs_dir)
    # past the check (a file system that reports its free space wrongly), the real ENOSPC is one line too
    r = subprocess.run([sys.executable, "-m", "satexp.cli", *args], env={**env_with_src(), "SATEXP_MAX_DISK": "off"},
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r
    assert_one_line(r.stderr, "ENOSPC", "signals.npz")
    (row,) = rows(runs_dir)
    assert row["status"] == "failed" and "ENOSPC" in row["message"]
    assert not list(runs_dir.glob("*/.*.tmp"))  # no temporary left filling the disk


def test_read_only_runs_dir(small_tmpfs: Path) -> None:
    runs_dir = small_tmpfs / "runs"
    assert satexp_run("run", "pendulum", "--no-record", "--set", f"{T}=0.2",
                      "--runs-dir", str(runs_dir)).returncode == 0
    why = _mount("-o", "remount,ro", str(small_tmpfs))
    if why:
        pytest.skip(why)
    r = satexp_run("runs", "--runs-dir", str(runs_dir))  # read-only command: works
    assert r.returncode == 0 and "pendulum" in r.stdout and "Traceback" not in r.stderr, r
    r = satexp_run("run", "pendulum", "--no-record", "--set", f"{T}=0.2", "--runs-dir", str(runs_dir))
    assert r.returncode != 0
    assert_one_line(r.stderr, str(runs_dir), "read-only")
    r = satexp_run("sweep", "pendulum", "--seeds", "0:2", "--no-progress", "--runs-dir", str(runs_dir))
    assert r.returncode != 0
    assert_one_line(r.stderr, "read-only")


def test_runs_dir_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "afile"
    f.write_text("x")
    for argv in (["run", "pendulum", "--no-record"], ["runs"], ["sweep", "pendulum", "--seeds", "0:2"],
                 ["registry", "check"]):
        assert cli.main([*argv, "--runs-dir", str(f)]) != 0
        err = capsys.readouterr().err
        assert_one_line(err, str(f))


def test_corrupt_json_and_edited_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rd = ["--runs-dir", str(tmp_path / "runs")]
    assert cli.main(["run", "pendulum", "--no-record", "--set", f"{T}=0.2", *rd]) == 0
    d = next(x for x in (tmp_path / "runs").iterdir() if x.is_dir())
    capsys.readouterr()
    spec = json.loads((d / "spec.json").read_text())
    s_key = param_key("nn.S")
    node = spec["cases"]["nn"]["params"]
    for k in s_key.split(".")[:-1]:
        node = node[k]
    node[s_key.split(".")[-1]] = "fast"
    (d / "spec.json").write_text(json.dumps(spec))
    assert cli.main(["rerun", d.name, *rd]) == 2
    assert_one_line(capsys.readouterr().err, "spec.json", f"cases.nn.params.{s_key}")
    node[s_key.split(".")[-1]] = -3.0
    (d / "spec.json").write_text(json.dumps(spec))
    assert cli.main(["rerun", d.name, *rd]) == 2
    assert_one_line(capsys.readouterr().err, "spec.json", s_key)
    (d / "metrics.json").write_text("{ not json")
    assert cli.main(["show", d.name, *rd]) != 0
    assert_one_line(capsys.readouterr().err, "metrics.json", "corrupt JSON")
    (d / "spec.json").write_bytes(b"\xff\xfe garbage")
    assert cli.main(["rerun", d.name, *rd]) != 0
    assert_one_line(capsys.readouterr().err, "spec.json", "UTF-8")


def test_huge_seed_is_stored(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rd = ["--runs-dir", str(tmp_path / "runs")]
    rc = cli.main(["run", "pendulum", "--seed", str(2**70), "--no-record", "--set", f"{T}=0.2", *rd])
    err = capsys.readouterr().err
    assert rc == 0 or (err.startswith("satexp: error: ") and err.count("\n") == 1), err
    if rc == 0:
        (row,) = rows(tmp_path / "runs")
        assert row["seed"] == str(2**70) and row["seed_num"] is None


def test_unreadable_spec_breaks_neither_list_nor_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    exp = tmp_path / "exps"
    exp.mkdir()
    (exp / "latin.toml").write_bytes(b"[experiment]\nname = \"latin\"\ntitle = \"caf\xe9\"\n")
    monkeypatch.setenv("SATEXP_EXPERIMENTS", str(exp))
    assert cli.main(["list"]) == 0
    assert "latin" in capsys.readouterr().out
    assert cli.main(["run", "latin", "--no-record"]) != 0
    assert_one_line(capsys.readouterr().err, "latin.toml", "UTF-8")


def test_sigterm_row_marked_interrupted(tmp_path: Path) -> None:
    runs_dir = tmp_path / "runs"
    p = satexp_proc("run", "flexible_sine", "--engine", "python", "--no-record", "--set", f"{T}=5",
                    "--runs-dir", str(runs_dir))
    deadline = time.time() + 60
    while time.time() < deadline and not (runs_dir / "registry.sqlite").exists():
        time.sleep(0.05)
    time.sleep(1.0)  # inside the (slow) python-engine case
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130 and "Traceback" not in err, err
    (row,) = rows(runs_dir)
    assert row["status"] == "interrupted" and row["host"] and row["pid"]
    assert_stored_runs_complete(runs_dir)


def test_killed_run_shows_crashed(tmp_path: Path) -> None:
    runs_dir = tmp_path / "runs"
    p = satexp_proc("run", "flexible_sine", "--engine", "python", "--no-record", "--set", f"{T}=5",
                    "--runs-dir", str(runs_dir))
    deadline = time.time() + 60
    while time.time() < deadline and not rows_exist(runs_dir):
        time.sleep(0.05)
    p.kill()
    p.communicate(timeout=60)
    con = sqlite3.connect(runs_dir / "registry.sqlite")
    assert con.execute("SELECT status FROM runs").fetchone()[0] == "running"  # as stored
    con.close()
    (row,) = rows(runs_dir)
    assert row["status"] == "crashed"  # as shown
    r = satexp_run("runs", "--runs-dir", str(runs_dir))
    assert "crashed" in r.stdout
    # another host's running row stays running, with a note
    con = sqlite3.connect(runs_dir / "registry.sqlite")
    con.execute("UPDATE runs SET host = 'elsewhere'")
    con.commit()
    con.close()
    (row,) = rows(runs_dir)
    assert row["status"] == "running" and row["note"] == "on host elsewhere"


def rows_exist(runs_dir: Path) -> bool:
    try:
        return (runs_dir / "registry.sqlite").exists() and len(rows(runs_dir)) > 0
    except Exception:
        return False
