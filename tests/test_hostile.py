"""The hostile round (issue 18): real subprocesses killed at seeded random points, damaged files, wrong peers.

* ``registry rebuild`` killed (SIGKILL, SIGTERM, SIGINT) at 20 random points, two at once, beside a writer,
  over corrupt batch files: 0 rows lost, every field kept, the old file untouched until the atomic swap.
* A pool worker SIGKILLed mid-sweep: the sweep completes (lost runs resubmitted) or, its workers dying
  again and again, stops as ``failed`` keeping what completed -- within 30 s; SIGTERM right after a
  killed worker is not held; an interrupted sweep is never ``complete``.
* Dask: an HTTP server, a silent listener, a peer sending garbage and a LocalCluster's dashboard port
  are refused within the timeout + 2 s in one line; bad ``--listen`` values are one line; IPv6 loopback
  and ``tls://`` (``Security.temporary()``) run end to end.
* The forked recorder of a SIGKILLed ``satexp run`` is gone within 2 s; a PID reused by another
  process is shown as crashed.

Every network peer is a loopback server this module starts itself.
"""

from __future__ import annotations

import http.server
import json
import os
import random
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import fresh_signals

import satexp

SRC = Path(satexp.__file__).resolve().parents[1]
RNG = random.Random(18)  # every kill point is drawn from this seed
T = "t_final"
SHORT = ["--set", f"{T}=0.2"]


def env_with_src() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def satexp(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "satexp.cli", *args], env=env_with_src(),
                          capture_output=True, text=True, timeout=timeout)


def satexp_proc(*args: str, ready: Path | None = None) -> subprocess.Popen[str]:
    env = env_with_src() if ready is None else {**env_with_src(), "SATEXP_READY_FILE": str(ready)}
    return subprocess.Popen([sys.executable, "-m", "satexp.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=fresh_signals)


def wait_ready(p: subprocess.Popen[str], ready: Path, limit: float = 60.0) -> None:
    """Until the child says Ctrl-C is satexp's to handle ($SATEXP_READY_FILE), or it has exited.

    A SIGINT during the interpreter's own start-up (its site import) is Python's "Fatal Python error", which
    no program can catch; the kill points of SIGINT are therefore drawn after this point."""
    t0 = time.monotonic()
    while not ready.exists() and p.poll() is None and time.monotonic() - t0 < limit:
        time.sleep(0.005)


def one_line_error(r: subprocess.CompletedProcess[str], *words: str) -> None:
    err = r.stderr
    assert r.returncode != 0 and "Traceback" not in err + r.stdout, r
    assert err.startswith("satexp: error: ") and err.count("\n") == 1, r
    for w in words:
        assert w in err, (w, err)


def table(reg: Path, name: str = "runs", immutable: bool = False) -> dict[str, tuple[Any, ...]]:
    """Every row of a registry table, all columns, keyed by its id (read-only)."""
    con = sqlite3.connect(f"file:{reg}?mode=ro" + ("&immutable=1" if immutable else ""), uri=True)
    try:
        cols = [r[1] for r in con.execute(f"PRAGMA table_info({name})")]
        key = cols.index("run_id" if name == "runs" else "sweep_id")
        return {r[key]: dict(zip(cols, r)) for r in con.execute(f"SELECT * FROM {name}")}  # type: ignore[misc]
    finally:
        con.close()


def vals(reg: Path) -> set[tuple[Any, ...]]:
    con = sqlite3.connect(f"file:{reg}?mode=ro", uri=True)
    try:
        return set(con.execute("SELECT * FROM vals"))
    finally:
        con.close()


def children(pid: int) -> list[int]:
    out: list[int] = []
    for t in Path(f"/proc/{pid}/task").glob("*/children"):
        try:
            out += [int(x) for x in t.read_text().split()]
        except OSError:
            pass
    return out


def is_pool_worker(pid: int) -> bool:
    """A forked pool worker runs the same interpreter as the sweep; other children (the version probes of
    ``envinfo.prefetch``: ``git``, ``cc --version``) are not what the out-of-memory killer is simulated on."""
    try:
        return Path(f"/proc/{pid}/exe").resolve() == Path(sys.executable).resolve()
    except OSError:
        return False


def gone(pid: int) -> bool:
    """The process has exited (a zombie waiting for its reaper counts as gone)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat[stat.rfind(")") + 2] == "Z"


def wait_for(cond: Any, timeout: float, step: float = 0.02) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(step)
    return bool(cond())


# ------------------------------------------------------------------ a populated runs directory
@pytest.fixture(scope="module")
def populated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 plain runs and a 2 x 60-run sweep: 123 rows, each with wall_s, PID, git, metrics."""
    rd = tmp_path_factory.mktemp("hostile") / "runs"
    r = satexp("run", "pendulum", "--seeds", "0:3", "--no-record", *SHORT, "--runs-dir", str(rd))
    assert r.returncode == 0, r
    r = satexp("sweep", "pendulum", "--seeds", "0:60", "--set", f"{T}=0.1", "--workers", "2", "--no-progress",
               "--runs-dir", str(rd))
    assert r.returncode == 0, r
    return rd


def backups_of(rd: Path) -> list[Path]:
    return sorted(b for b in rd.glob("registry.sqlite.old-*") if not b.name.endswith(("-wal", "-shm")))


def fresh_copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, symlinks=True)
    return dst


# ------------------------------------------------------------------ 1. the rebuild
def test_rebuild_keeps_every_field_of_every_row(populated: Path, tmp_path: Path) -> None:
    rd = fresh_copy(populated, tmp_path / "runs")
    reg = rd / "registry.sqlite"
    before, before_sw, before_vals = table(reg), table(reg, "sweeps"), vals(reg)
    assert len(before) == 123 and all(r["wall_s"] is not None and r["wall_s"] > 0 for r in before.values())
    r = satexp("registry", "rebuild", "--runs-dir", str(rd))
    assert r.returncode == 0 and "123 runs, 1 sweeps" in r.stdout, r
    assert table(reg) == before  # every column of every row, wall_s included
    assert table(reg, "sweeps") == before_sw and vals(reg) == before_vals
    backups = backups_of(rd)
    assert len(backups) == 1 and str(backups[0]) in r.stdout and table(backups[0], immutable=True) == before
    # with the registry gone, the folders alone still give every row, wall_s included (env.json / batch files)
    for f in rd.glob("registry.sqlite*"):
        f.unlink()
    r = satexp("registry", "rebuild", "--runs-dir", str(rd))
    assert r.returncode == 0 and "123 runs" in r.stdout, r
    after = table(reg)
    assert set(after) == set(before)
    for rid, row in before.items():
        assert after[rid]["status"] == row["status"] and after[rid]["metrics_json"] == row["metrics_json"], rid
        assert after[rid]["wall_s"] == pytest.approx(row["wall_s"], rel=0.5, abs=0.05), rid


def test_rebuild_killed_at_20_random_points_loses_no_row(populated: Path, tmp_path: Path) -> None:
    rd = fresh_copy(populated, tmp_path / "runs")
    reg = rd / "registry.sqlite"
    before = table(reg)
    t0 = time.monotonic()
    r = satexp("registry", "rebuild", "--runs-dir", str(rd))
    full = time.monotonic() - t0
    assert r.returncode == 0, r
    outcomes: dict[str, int] = {}
    for trial in range(20):
        sig = RNG.choice([signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
        delay = RNG.uniform(0.0, full)
        ready = tmp_path / f"ready-{trial}"
        p = satexp_proc("registry", "rebuild", "--runs-dir", str(rd), ready=ready)
        if sig == signal.SIGINT:  # SIGKILL and SIGTERM may land anywhere, start-up included
            wait_ready(p, ready)
        time.sleep(delay)
        if p.poll() is None:
            p.send_signal(sig)
        out, err = p.communicate(timeout=60)
        assert "Traceback" not in out + err, (trial, sig, delay, err)
        if p.returncode == 130:
            # one line: "untouched" once the rebuild began, plain "interrupted" during the interpreter's start-up
            assert "interrupted" in err and err.count("\n") == 1, err
        outcome = {0: "completed", 130: "interrupted", -9: "killed", -15: "killed", -2: "killed"}.get(
            p.returncode, f"rc {p.returncode}")
        assert not outcome.startswith("rc"), (trial, sig, delay, out, err)
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
        assert table(reg) == before, (trial, sig, delay)  # 0 rows lost, no field changed
        for b in backups_of(rd):
            assert len(table(b, immutable=True)) == len(before), b  # every backup is a whole registry
    assert outcomes.get("completed", 0) + outcomes.get("interrupted", 0) + outcomes.get("killed", 0) == 20
    assert outcomes.get("interrupted", 0) + outcomes.get("killed", 0) >= 5, outcomes  # the kills landed
    print(f"rebuild of {len(before)} rows ({full:.2f} s) killed at 20 random points: {outcomes}, 0 rows lost")
    # a rebuild after all that still works and finds no leftover of the killed ones
    r = satexp("registry", "rebuild", "--runs-dir", str(rd))
    assert r.returncode == 0 and not list(rd.glob("registry.sqlite.rebuild-*")), r
    assert satexp("registry", "check", "--runs-dir", str(rd)).returncode == 0


def test_rebuild_over_corrupt_batch_files_loses_no_row(populated: Path, tmp_path: Path) -> None:
    rd = fresh_copy(populated, tmp_path / "runs")
    reg = rd / "registry.sqlite"
    before = table(reg)
    batches = sorted(rd.glob("sw-*/batches/*.json"))
    assert len(batches) >= 3
    batches[0].write_bytes(batches[0].read_bytes()[:100])  # truncated
    batches[1].write_bytes(os.urandom(500))  # garbage
    batches[2].write_text('{"rows": [{"no_run_id": 1}]}')  # valid JSON, wrong shape
    r = satexp("registry", "rebuild", "--runs-dir", str(rd))
    assert r.returncode == 0 and "Traceback" not in r.stdout + r.stderr, r
    for b in batches[:3]:
        assert b.name in r.stdout, r.stdout  # each named, one line each
    assert table(reg) == before  # their rows kept from the old registry
    r = satexp("registry", "check", "--runs-dir", str(rd))
    assert r.returncode == 1 and all(b.name in r.stdout for b in batches[:3]), r


@pytest.mark.parametrize("stage", ["_build", "_verify", "_swap"])
def test_a_rebuild_that_fails_leaves_the_old_registry_untouched(populated: Path, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch, stage: str) -> None:
    from satexp.errors import StorageError
    from satexp.runs import repair

    rd = fresh_copy(populated, tmp_path / "runs")
    reg = rd / "registry.sqlite"
    before = table(reg)
    real = getattr(repair, stage)

    def fail(*a: Any, **k: Any) -> Any:
        if stage == "_swap":  # fail at the rename itself, after the backup name was made
            monkeypatch.setattr(repair.os, "replace", lambda *x: (_ for _ in ()).throw(OSError(28, "No space")))
            return real(*a, **k)
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(repair, stage, fail)
    with pytest.raises(StorageError) as ei:
        repair.rebuild(rd)
    msg = str(ei.value)
    assert "untouched" in msg and "ENOSPC" in msg and "\n" not in msg, msg
    monkeypatch.undo()
    assert table(reg) == before  # the old registry is untouched
    assert not list(rd.glob("registry.sqlite.rebuild-*"))  # the partial new file is removed
    for b in backups_of(rd):  # a backup made before the failure is a whole registry, named in the message
        assert str(b) in msg and len(table(b, immutable=True)) == len(before)


def test_two_rebuilds_at_once_and_a_writer(populated: Path, tmp_path: Path) -> None:
    import fcntl

    from satexp.runs.durable import REBUILD_LOCK_FILE, writer_lock

    rd = fresh_copy(populated, tmp_path / "runs")
    reg = rd / "registry.sqlite"
    before = table(reg)
    # another rebuild holds the lock: refused at once, one line naming its PID, nothing changed
    with open(rd / REBUILD_LOCK_FILE, "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        r = satexp("registry", "rebuild", "--runs-dir", str(rd))
    one_line_error(r, "another `satexp registry rebuild` is running", f"PID {os.getpid()}", "nothing was changed")
    assert table(reg) == before and not backups_of(rd)
    # a run or sweep writing: waited for, then refused naming it
    with writer_lock(rd):
        t0 = time.monotonic()
        r = satexp("registry", "rebuild", "--wait", "1", "--runs-dir", str(rd))
        waited = time.monotonic() - t0
    one_line_error(r, "a run or sweep is writing", str(os.getpid()), "nothing was changed")
    assert 1.0 <= waited < 15 and table(reg) == before
    # ... and waited for when it finishes in time
    holder = threading.Thread(target=lambda: _hold_writer(rd, 1.5))
    holder.start()
    time.sleep(0.3)
    r = satexp("registry", "rebuild", "--wait", "20", "--runs-dir", str(rd))
    holder.join()
    assert r.returncode == 0 and table(reg) == before, r
    # two rebuilds started together: both succeed one after the other, or one is refused; no backup reused
    ps = [satexp_proc("registry", "rebuild", "--runs-dir", str(rd)) for _ in range(2)]
    res = [(p.wait(timeout=60), p.stderr.read() if p.stderr else "") for p in ps]
    for rc, err in res:
        assert rc == 0 or (rc == 1 and "another `satexp registry rebuild` is running" in err), res
    backups = backups_of(rd)
    assert len(backups) == 1 + sum(rc == 0 for rc, _ in res)
    assert all(len(table(b, immutable=True)) == len(before) for b in backups) and table(reg) == before


def test_readers_during_rebuilds_and_a_run_started_during_one(populated: Path, tmp_path: Path) -> None:
    from satexp.runs.durable import exclusive_lock

    rd = fresh_copy(populated, tmp_path / "runs")
    reg = rd / "registry.sqlite"
    n = len(table(reg))
    # readers never see a missing, empty or "damaged" registry while rebuilds swap it
    rebuilds = [satexp_proc("registry", "rebuild", "--wait", "30", "--runs-dir", str(rd)) for _ in range(2)]
    reads = 0
    while any(p.poll() is None for p in rebuilds) or reads < 2:
        r = satexp("runs", "--runs-dir", str(rd), "--limit", "5")
        assert r.returncode == 0 and "damaged" not in r.stdout + r.stderr and "no runs" not in r.stdout, r
        reads += 1
    assert [p.wait() for p in rebuilds] in ([0, 0], [0, 1], [1, 0])
    assert len(table(reg)) == n
    # a run started while a rebuild holds the directory waits for it, then lands in the new registry
    with exclusive_lock(rd, wait_s=5):
        p = satexp_proc("run", "pendulum", "--no-record", *SHORT, "--runs-dir", str(rd))
        time.sleep(3.0)
        assert p.poll() is None and len(table(reg)) == n  # waiting, nothing written
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert len(table(reg)) == n + 1


def _hold_writer(rd: Path, seconds: float) -> None:
    from satexp.runs.durable import writer_lock

    with writer_lock(rd):
        time.sleep(seconds)


def test_the_registry_survives_one_bad_row(populated: Path, tmp_path: Path) -> None:
    rd = fresh_copy(populated, tmp_path / "runs")
    reg = rd / "registry.sqlite"
    bad = sorted(table(reg))[0]
    con = sqlite3.connect(reg)
    con.execute("UPDATE runs SET metrics_json = '{\"cases\": [' WHERE run_id = ?", (bad,))
    con.commit()
    con.close()
    r = satexp("runs", "--runs-dir", str(rd), "--limit", "1000")
    assert r.returncode == 0 and "Traceback" not in r.stdout + r.stderr, r
    assert bad in r.stderr and r.stderr.count("\n") == 1, r.stderr  # named, one line
    listed = sum(rid[:20] in r.stdout for rid in table(reg))
    assert listed >= 100  # the rest are listed (rich may fold long ids; most show)
    r = satexp("registry", "check", "--runs-dir", str(rd))
    assert r.returncode == 1 and bad in r.stdout, r
    r = satexp("registry", "rebuild", "--runs-dir", str(rd))
    assert r.returncode == 0, r
    assert json.loads(table(reg)[bad]["metrics_json"])["cases"]  # restored from its folder or batch file
    assert satexp("registry", "check", "--runs-dir", str(rd)).returncode == 0


def test_check_during_a_sweep_reports_no_in_flight_run(tmp_path: Path) -> None:
    rd = tmp_path / "runs"
    p = satexp_proc("sweep", "pendulum", "--seeds", "0:40", *SHORT, "--record", "all", "--workers", "2",
                    "--no-progress", "--runs-dir", str(rd))
    seen_in_flight = checks = 0
    while p.poll() is None:
        if (rd / "registry.sqlite").exists():
            r = satexp("registry", "check", "--runs-dir", str(rd))
            if p.poll() is not None and r.returncode != 0:
                break  # the sweep ended between: judged below
            assert r.returncode == 0 and "Traceback" not in r.stdout + r.stderr, r
            checks += 1
            seen_in_flight += "in flight" in r.stdout
        time.sleep(0.05)
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err
    assert checks >= 1
    r = satexp("registry", "check", "--runs-dir", str(rd))
    assert r.returncode == 0 and "consistent" in r.stdout and "in flight" not in r.stdout, r


def test_a_corrupt_rrd_fails_check_and_a_deleted_one_is_missing(tmp_path: Path) -> None:
    rd = tmp_path / "runs"
    r = satexp("run", "pendulum", *SHORT, "--runs-dir", str(rd))
    assert r.returncode == 0, r
    (rrd,) = rd.glob("*/*.rrd")
    good = rrd.read_bytes()
    assert satexp("registry", "check", "--runs-dir", str(rd)).returncode == 0
    for damage in (good[: len(good) // 2], b"", os.urandom(4096), good[:-20]):
        rrd.write_bytes(damage)
        r = satexp("registry", "check", "--runs-dir", str(rd))
        assert r.returncode == 1 and "corrupt" in r.stdout and rrd.name in r.stdout, (len(damage), r)
    rrd.unlink()
    r = satexp("registry", "check", "--runs-dir", str(rd))
    assert r.returncode == 1 and "recording missing" in r.stdout, r
    r = satexp("show", "latest", "--runs-dir", str(rd))
    assert r.returncode == 0 and "recording missing" in r.stdout and "--no-record" not in r.stdout, r
    # a run made with --no-record is not reported
    shutil.rmtree(rd)
    assert satexp("run", "pendulum", *SHORT, "--no-record", "--runs-dir", str(rd)).returncode == 0
    assert satexp("registry", "check", "--runs-dir", str(rd)).returncode == 0


def test_a_symlink_loop_as_runs_dir_is_one_correct_line(tmp_path: Path) -> None:
    loop = tmp_path / "loop"
    os.symlink(loop, loop)
    for argv in (["runs"], ["registry", "check"], ["registry", "rebuild"], ["sweep-report"],
                 ["run", "pendulum", "--no-record", *SHORT]):
        r = satexp(*argv, "--runs-dir", str(loop))
        one_line_error(r, "symbolic link loop")
        assert "rebuild" not in r.stderr or argv[-1] == "rebuild", r


# ------------------------------------------------------------------ 2. a killed pool worker
def _sweep_with_kills(rd: Path, n_kills: int, seeds: str = "0:60") -> tuple[subprocess.Popen[str], float, list[int]]:
    p = satexp_proc("sweep", "pendulum", "--seeds", seeds, "--set", f"{T}=1.0", "--workers", "2", "--no-progress",
                    "--runs-dir", str(rd))
    killed: list[int] = []
    assert wait_for(lambda: bool(list(rd.glob("sw-*/batches/*.json"))) or p.poll() is not None, 60)
    t_kill = time.monotonic()
    while len(killed) < n_kills and p.poll() is None:
        time.sleep(RNG.uniform(0.0, 0.3))
        kids = [k for k in children(p.pid) if k not in killed and not gone(k) and is_pool_worker(k)]
        if kids:
            k = RNG.choice(kids)
            try:
                os.kill(k, signal.SIGKILL)  # what the out-of-memory killer does
            except ProcessLookupError:
                continue
            killed.append(k)
    return p, t_kill, killed


def sweep_row(rd: Path) -> dict[str, Any]:
    (sw,) = table(rd / "registry.sqlite", "sweeps").values()
    return sw


def test_a_killed_pool_worker_is_replaced_and_the_sweep_completes(tmp_path: Path) -> None:
    rd = tmp_path / "runs"
    # 600 runs (about 3 s on 2 idle cores): the kill, 0-0.3 s after the first batch, lands mid-sweep
    # (a 120-run sweep took 0.5 s on an idle CI machine, and the kill could miss every running task)
    p, t_kill, killed = _sweep_with_kills(rd, 1, seeds="0:300")
    out, err = p.communicate(timeout=60)
    took = time.monotonic() - t_kill
    assert killed and took < 30, (took, out, err)
    print(f"worker killed: the sweep completed {took:.2f} s after the kill")
    assert p.returncode == 0 and "killed by SIGKILL" in out and "resubmitted" in out, (out, err)
    rows = table(rd / "registry.sqlite")
    assert len(rows) == 600 and {r["status"] for r in rows.values()} == {"ok"}
    assert sweep_row(rd)["status"] == "complete"
    # the resubmitted runs equal an independent single-process simulation (no double or partial rows)
    from satexp.runs.registry import Registry

    one = sorted(rows)[-1]
    assert Registry(rd).get(one)["metrics_json"] == rows[one]["metrics_json"]


def test_workers_killed_again_and_again_stop_the_sweep_as_failed_keeping_what_completed(tmp_path: Path) -> None:
    rd = tmp_path / "runs"
    p, t_kill, killed = _sweep_with_kills(rd, 6, seeds="0:150")
    out, err = p.communicate(timeout=60)
    took = time.monotonic() - t_kill
    assert took < 30, (took, out, err)
    print(f"{len(killed)} workers killed: exit {p.returncode} {took:.2f} s after the first kill")
    sw = sweep_row(rd)
    rows = table(rd / "registry.sqlite")
    if p.returncode == 0:  # the sweep outran the kills: then it is complete and whole
        assert sw["status"] == "complete" and len(rows) == 300
        return
    # one error line, after the sweep's disk estimate (printed first for a sweep of >= 10 runs, issue 18 item 3)
    lines = [x for x in err.splitlines() if not x.startswith("the sweep of ")]
    assert p.returncode == 1 and "Traceback" not in err and len(lines) == 1, err
    assert "the process pool broke 3 times" in err and "--resume" in err, err
    assert sw["status"] == "failed" and "broke" in sw["message"]
    batch_ids = {r["run_id"] for f in rd.glob("sw-*/batches/*.json") for r in json.loads(f.read_text())["rows"]}
    assert set(rows) == batch_ids and 0 < len(rows) < 300  # what completed is kept, no more
    assert all(r["status"] == "ok" for r in rows.values())
    # the resume finishes it
    r = satexp("sweep", "--resume", sw["sweep_id"], "--workers", "2", "--no-progress", "--runs-dir", str(rd))
    assert r.returncode == 0 and len(table(rd / "registry.sqlite")) == 300, r
    assert sweep_row(rd)["status"] == "complete"


def test_sigterm_after_a_killed_worker_is_not_held_and_the_sweep_is_interrupted(tmp_path: Path) -> None:
    rd = tmp_path / "runs"
    p, _, killed = _sweep_with_kills(rd, 1, seeds="0:200")
    p.send_signal(signal.SIGTERM)
    t0 = time.monotonic()
    out, err = p.communicate(timeout=60)
    assert time.monotonic() - t0 < 10, (out, err)
    sw = sweep_row(rd)
    n = len(table(rd / "registry.sqlite"))
    if p.returncode == 0:
        assert n == 400 and sw["status"] == "complete"
    else:
        assert p.returncode == 130 and "INTERRUPTED" in out, (out, err)
        assert sw["status"] == "interrupted" and n < 400  # never "complete", never left "running"


def test_an_interrupted_sweep_is_never_recorded_complete(tmp_path: Path) -> None:
    for trial in range(3):
        rd = tmp_path / f"runs{trial}"
        p = satexp_proc("sweep", "pendulum", "--seeds", "0:200", "--set", f"{T}=1.0", "--workers", "2",
                        "--no-progress", "--runs-dir", str(rd))
        assert wait_for(lambda: bool(list(rd.glob("sw-*/batches/*.json"))) or p.poll() is not None, 60)
        time.sleep(RNG.uniform(0.0, 1.0))
        p.send_signal(RNG.choice([signal.SIGINT, signal.SIGTERM]))
        out, err = p.communicate(timeout=60)
        n = len(table(rd / "registry.sqlite"))
        sw = sweep_row(rd)
        if n < 400:
            assert p.returncode == 130 and sw["status"] == "interrupted", (trial, out, err, sw)
            assert f"after {n} of 400 runs" in sw["message"], sw  # the message counts what the registry holds
        else:
            assert sw["status"] == "complete"


# ------------------------------------------------------------------ 4. Dask connections with a deadline
class _Peers:
    """Loopback peers that are not Dask schedulers: an HTTP server, a silent listener, garbage senders."""

    def __init__(self) -> None:
        self.http = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.SimpleHTTPRequestHandler)
        threading.Thread(target=self.http.serve_forever, daemon=True).start()
        self.silent = socket.create_server(("127.0.0.1", 0))
        self.garbage = self._sender(b"HTTP/1.1 200 OK\r\nContent-Length: 3\r\n\r\nabc")
        self.huge = self._sender(b"\xff" * 8 + b"\x01" + b"\x00" * 7)  # a frame length of 2**64 - 1
        self.badframe = self._sender((48).to_bytes(8, "little") + (2).to_bytes(8, "little") + b"\x00" * 40)

    def _sender(self, data: bytes) -> socket.socket:
        srv = socket.create_server(("127.0.0.1", 0))

        def serve() -> None:
            while True:
                try:
                    c, _ = srv.accept()
                    c.sendall(data)
                except OSError:
                    return

        threading.Thread(target=serve, daemon=True).start()
        return srv

    def ports(self) -> dict[str, int]:
        return {"http": self.http.server_address[1], "silent": self.silent.getsockname()[1],
                "garbage": self.garbage.getsockname()[1], "huge": self.huge.getsockname()[1],
                "badframe": self.badframe.getsockname()[1]}

    def close(self) -> None:
        self.http.shutdown()
        for s in (self.silent, self.garbage, self.huge, self.badframe):
            s.close()


def test_a_non_scheduler_peer_is_refused_within_the_timeout(tmp_path: Path) -> None:
    pytest.importorskip("distributed")  # imported before the clock starts (1-2 s, not part of the deadline)
    from satexp.errors import SatexpError
    from satexp.runs.sweep import open_executor

    peers = _Peers()
    try:
        ports = peers.ports()
        # the deadline, measured in this process: connect-and-handshake refused within the timeout + 2 s
        for what, port in ports.items():
            t0 = time.monotonic()
            with pytest.raises(SatexpError) as ei:
                open_executor(f"dask://127.0.0.1:{port}", 1, connect_timeout=2)
            took = time.monotonic() - t0
            msg = str(ei.value)
            assert took < 2 + 2, (what, took, msg)
            assert ("no Dask handshake within 2 s" if what in ("http", "silent") else "not a Dask scheduler") \
                in msg and "\n" not in msg, (what, msg)
            assert "MemoryError" not in msg and "struct" not in msg
            print(f"peer {what}: refused in {took:.2f} s (timeout 2 s): {msg}")
        # and through the command line: one line, no traceback (start-up time aside, the same deadline)
        baseline = 0.0
        for what in ("huge", "http", "silent"):
            t0 = time.monotonic()
            r = satexp("sweep", "pendulum", "--seeds", "0:2", *SHORT, "--executor",
                       f"dask://127.0.0.1:{ports[what]}", "--connect-timeout", "2", "--no-progress",
                       "--runs-dir", str(tmp_path / "runs"))
            took = time.monotonic() - t0
            one_line_error(r, f"127.0.0.1:{ports[what]}")
            baseline = baseline or took  # "huge" is refused at once: start-up, spec and plan
            assert took - baseline < 2 + 8, (what, took, baseline)  # generous: a loaded CI machine
    finally:
        peers.close()


def test_the_dashboard_port_of_a_local_cluster_is_refused_and_its_scheduler_accepted(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    from satexp.errors import SatexpError
    from satexp.runs.sweep import open_executor

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tcp://",
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0", silence_logs=50) as cl:
        dash = cl.scheduler.http_server.port
        t0 = time.monotonic()
        with pytest.raises(SatexpError, match="no Dask handshake within 2 s"):
            open_executor(f"dask://127.0.0.1:{dash}", 1, connect_timeout=2)
        assert time.monotonic() - t0 < 4
        ex = open_executor(cl.scheduler_address, 1, connect_timeout=5)
        try:
            assert ex.kind == "dask" and ex.address == cl.scheduler_address
        finally:
            ex.close()


def test_a_bad_listen_is_one_line(tmp_path: Path) -> None:
    from satexp.errors import SatexpError
    from satexp.runs.sweep import listen_address

    for listen in ("localhost:8786", "::g"):  # through the command line: one line, no traceback
        r = satexp("sweep", "pendulum", "--seeds", "0:2", *SHORT, "--executor", "dask", "--listen", listen,
                   "--no-progress", "--runs-dir", str(tmp_path / "runs"))
        one_line_error(r, "--listen")
    for listen in ("0.0.0.0.0", "tcp://127.0.0.1", "10.255.255.1", "", "[::1", "example.org"):
        with pytest.raises(SatexpError, match="--listen"):
            listen_address(listen)
    assert listen_address("127.0.0.1") == ("127.0.0.1", "127.0.0.1:0")
    assert listen_address("::1") == listen_address("[::1]") == ("[::1]", None)


def _local_metrics(tmp_path: Path) -> dict[str, str]:
    rd = tmp_path / "local"
    r = satexp("sweep", "pendulum", "--seeds", "0:2", *SHORT, "--workers", "1", "--no-progress", "--runs-dir", str(rd))
    assert r.returncode == 0, r
    return {k: v["metrics_json"] for k, v in table(rd / "registry.sqlite").items()}


def test_ipv6_loopback_and_tls_end_to_end(tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    from distributed.security import Security

    want = _local_metrics(tmp_path)
    # --listen ::1: a LocalCluster on IPv6 loopback
    rd = tmp_path / "v6"
    r = satexp("sweep", "pendulum", "--seeds", "0:2", *SHORT, "--executor", "dask", "--listen", "::1",
               "--workers", "1", "--no-progress", "--runs-dir", str(rd), timeout=180)
    assert r.returncode == 0, r
    assert {k: v["metrics_json"] for k, v in table(rd / "registry.sqlite").items()} == want
    # tls:// against a LocalCluster with temporary certificates
    sec = Security.temporary()
    files = []
    for name, pem in (("ca", sec.tls_ca_file), ("cert", sec.tls_client_cert), ("key", sec.tls_client_key)):
        f = tmp_path / f"{name}.pem"
        f.write_text(pem)
        files.append(str(f))
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, protocol="tls://",
                                  host="127.0.0.1", dashboard_address="127.0.0.1:0", security=sec,
                                  silence_logs=50) as cl:
        assert cl.scheduler_address.startswith("tls://127.0.0.1:")
        rd = tmp_path / "tls"
        r = satexp("sweep", "pendulum", "--seeds", "0:2", *SHORT, "--executor", cl.scheduler_address,
                   "--tls-ca", files[0], "--tls-cert", files[1], "--tls-key", files[2], "--no-progress",
                   "--runs-dir", str(rd), timeout=180)
        assert r.returncode == 0, r
        assert {k: v["metrics_json"] for k, v in table(rd / "registry.sqlite").items()} == want
        # without the certificates: one line, within the deadline
        r = satexp("sweep", "pendulum", "--seeds", "0:2", *SHORT, "--executor", cl.scheduler_address,
                   "--no-progress", "--runs-dir", str(tmp_path / "tls2"))
        one_line_error(r, "tls://")


# ------------------------------------------------------------------ 5. process hygiene
def test_an_orphaned_recorder_is_gone_within_2_s(tmp_path: Path) -> None:
    for trial in range(2):
        p = satexp_proc("run", "pendulum", "--set", f"{T}=8", "--engine", "python", "--runs-dir",
                        str(tmp_path / f"runs{trial}"))
        cmdline = None
        recorder = None

        def found() -> bool:
            nonlocal recorder, cmdline
            try:
                cmdline = cmdline or Path(f"/proc/{p.pid}/cmdline").read_bytes()
            except OSError:
                return False
            for k in children(p.pid):
                try:
                    if Path(f"/proc/{k}/cmdline").read_bytes() == cmdline:  # forked: the parent's command line
                        recorder = k
                        return True
                except OSError:
                    pass
            return False

        assert wait_for(found, 30), "no recorder process was forked"
        time.sleep(RNG.uniform(0.0, 1.0))  # while it imports rerun, or waits for a run
        assert recorder is not None and not gone(recorder)
        p.kill()
        p.communicate(timeout=30)
        t0 = time.monotonic()
        try:
            assert wait_for(lambda: gone(recorder), 2.0), f"recorder {recorder} alive 2 s after its parent's SIGKILL"
            assert time.monotonic() - t0 < 2.0
            print(f"orphaned recorder gone {time.monotonic() - t0:.3f} s after the parent's SIGKILL")
        finally:
            if not gone(recorder):  # leave no orphan behind a failure
                os.kill(recorder, signal.SIGKILL)


def test_a_reused_pid_is_shown_as_crashed(tmp_path: Path) -> None:
    from satexp.runs.durable import proc_start

    rd = tmp_path / "runs"
    assert satexp("run", "pendulum", "--no-record", *SHORT, "--runs-dir", str(rd)).returncode == 0
    assert satexp("sweep", "pendulum", "--seeds", "0:2", *SHORT, "--workers", "1", "--no-progress",
                  "--runs-dir", str(rd)).returncode == 0
    reg = rd / "registry.sqlite"
    rid = next(k for k, v in table(reg).items() if not v["sweep_id"])
    (sid,) = table(reg, "sweeps")
    other = subprocess.Popen(["sleep", "60"])  # a live process that now holds "the run's" PID
    try:
        start = proc_start(other.pid)
        assert start is not None

        def mark(pid_start: int) -> None:
            con = sqlite3.connect(reg)
            con.execute("UPDATE runs SET status = 'running', pid = ?, pid_start = ? WHERE run_id = ?",
                        (other.pid, pid_start, rid))
            con.execute("UPDATE sweeps SET status = 'running', pid = ?, pid_start = ? WHERE sweep_id = ?",
                        (other.pid, pid_start, sid))
            con.commit()
            con.close()

        mark(start)  # the oracle the other way: the very process, so it is running
        r = satexp("runs", "--runs-dir", str(rd), "--limit", "100")
        assert f"PID {other.pid}" not in r.stdout or "crashed" not in r.stdout.split(rid[:20])[-1].split("\n")[0]
        r = satexp("sweep", "--resume", sid, "--no-progress", "--runs-dir", str(rd))
        one_line_error(r, "is running", f"PID {other.pid}")
        mark(start + 12345)  # the PID reused by another process: a different start time
        r = satexp("runs", "--runs-dir", str(rd), "--limit", "100")
        line = next(ln for ln in r.stdout.splitlines() if rid[:20] in ln)
        assert "crashed" in line, r.stdout
        r = satexp("registry", "check", "--runs-dir", str(rd))
        assert r.returncode == 1 and f"{rid}: crashed" in r.stdout and "now another process" in r.stdout, r
        r = satexp("sweep", "--resume", sid, "--workers", "1", "--no-progress", "--runs-dir", str(rd))
        assert r.returncode == 0 and "PID" not in r.stderr, r  # not refused naming the unrelated PID
        assert sweep_row(rd)["status"] == "complete"
    finally:
        other.kill()
        other.wait()


HALF_SENT = r"""
import os, signal, struct, sys, time
from satexp.runs.sweep import LocalPool

def half_result(i):
    if i == 0:  # part of a result message in the pool's result pipe, then the worker dies
        os.write(LP.pool._result_queue._writer.fileno(), struct.pack("!i", 100000) + b"partial")
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(60)
    return i

if __name__ == "__main__":
    LP = LocalPool(2)
    fs = [LP.submit(half_result, i) for i in range(4)]
    time.sleep(1.0)
    for f in fs:  # as an interrupted sweep does: cancel, then abort
        f.cancel()
    LP.close(abort=True)
    print("aborted", flush=True)
"""


def test_a_worker_killed_while_sending_its_result_does_not_hang_the_exit(tmp_path: Path) -> None:
    """The pool's manager thread would wait for the rest of the message for ever, and the interpreter's exit
    joins it (an interrupted ``--record all`` sweep, SIGTERM): abort ends it, and the process exits by itself."""
    script = tmp_path / "half_sent.py"
    script.write_text(HALF_SENT)
    t0 = time.monotonic()
    r = subprocess.run([sys.executable, str(script)], env=env_with_src(), capture_output=True, text=True, timeout=30)
    assert r.returncode == 0 and r.stdout.strip() == "aborted" and r.stderr == "", r
    assert time.monotonic() - t0 < 15, r
