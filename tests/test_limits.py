"""Limits before allocation (issue 18, item 3): the whole request is estimated arithmetically and refused
in one line before anything is allocated -- measured on real subprocesses (wall time, and peak RSS from
``os.wait4``'s rusage and ``/proc/PID/status``)."""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from satexp.core.params import signal_width
from satexp.core.signals import catalogue
from satexp.experiments import find_experiments, load_experiment
from satexp.runs import limits

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SATEXP_RECORDER="inline")
    env.pop("SATEXP_MAX_BYTES", None)
    env.update(extra)
    return env


_WRAP = """
import atexit, os, runpy, sys
def _hwm():
    with open("/proc/self/status") as f:
        v = next(x for x in f if x.startswith("VmHWM:"))
    with open(os.environ["SATEXP_TEST_HWM"], "w") as f:
        f.write(v.split()[1])
atexit.register(_hwm)
sys.argv = ["satexp", *sys.argv[1:]]
runpy.run_module("satexp.cli", run_name="__main__")
"""


def _measured(args: list[str], env: dict[str, str] | None = None, timeout: float = 120) -> tuple[int, str, float, int]:
    """Run ``satexp ARGS`` in a subprocess; (exit code, stderr, wall seconds, peak RSS in bytes).

    The peak is the process's own ``VmHWM`` (``/proc/self/status``: the high-water mark of its address space,
    which starts at exec), written by the process at exit (atexit) and also polled from ``/proc/PID/status``
    while it runs.  Not ``ru_maxrss``: Linux carries the spawning process's high-water mark into it across
    exec (a test process of 400 MB would read as a 400 MB child).
    """
    import tempfile
    import threading

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as td:
        hwm_file = Path(td) / "hwm"
        p = subprocess.Popen([sys.executable, "-c", _WRAP, *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             env={**(env or _env()), "SATEXP_TEST_HWM": str(hwm_file)}, text=True)
        hwm = [0]

        def poll() -> None:
            status = Path(f"/proc/{p.pid}/status")
            while time.perf_counter() - t0 < timeout:
                try:
                    text = status.read_text()
                except OSError:
                    return
                if "State:\tZ" in text:
                    return
                for line in text.splitlines():
                    if line.startswith("VmHWM:"):
                        hwm[0] = max(hwm[0], int(line.split()[1]) * 1024)
                time.sleep(0.005)

        th = threading.Thread(target=poll, daemon=True)
        th.start()
        try:
            _, err = p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            _, err = p.communicate()
        th.join(1)
        assert hwm_file.is_file(), f"the child did not report its peak RSS: {err}"
        own = int(hwm_file.read_text()) * 1024
    return p.returncode, err, time.perf_counter() - t0, max(hwm[0], own)


_wait4_rss = _measured


def test_signal_width_is_the_catalogues_width_on_every_shipped_case() -> None:
    """The arithmetic width against its oracle, the catalogue (which builds every label)."""
    n = 0
    for name in find_experiments():
        for c, p in load_experiment(name).resolve().items():
            assert signal_width(p) == 1 + sum(i.width for i in catalogue(p)), (name, c)
            n += 1
    assert n >= 60


def test_case_bytes_against_the_arrays_of_a_real_run() -> None:
    """The estimate covers the signal columns a run actually returns (its nbytes), within 5 %."""
    import satexp

    res = satexp.run("flexible_sine", seed=0, cases=["nn"], overrides={"t_final": 2.0})
    got = sum(a.nbytes for a in res["nn"].signals.values()) + res["nn"].t.nbytes
    est = limits.case_bytes(res["nn"].params)
    assert got <= est <= got * 1.05, (got, est)


def test_n_hidden_1e9_refused_fast_and_small(tmp_path: Path) -> None:
    rc, err, wall, rss = _wait4_rss(["run", "flexible_sine", "--no-record", "--set", "nn.n_hidden=1000000000",
                                     "--runs-dir", str(tmp_path)])
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "nn.n_hidden" in lines[0] and "SATEXP_MAX_BYTES=" in lines[0], err
    assert wall < 1.0 + _startup_slack(), wall
    assert rss < 200 << 20, rss
    assert not (tmp_path / "registry.sqlite").exists() or _rows(tmp_path) == []


def test_grid_of_1e8_points_refused_fast_and_small(tmp_path: Path) -> None:
    vals = ",".join(str(i + 1) for i in range(10_000))
    rc, err, wall, rss = _wait4_rss(["sweep", "pendulum", "--seeds", "0:1", "--grid", f"nn.S={vals}",
                                     "--grid", f"nn.k={vals}", "--runs-dir", str(tmp_path)])
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "100000000 grid point(s)" in lines[0] and "SATEXP_MAX_BYTES=" in lines[0], err
    assert wall < 1.0 + _startup_slack(), wall
    assert rss < 200 << 20, rss
    assert not (tmp_path / "registry.sqlite").exists()


def test_seed_range_of_1e8_is_estimated_and_refused_before_any_run(tmp_path: Path) -> None:
    rc, err, wall, rss = _wait4_rss(["run", "twolink", "--seeds", "0:100000000", "--no-record",
                                     "--runs-dir", str(tmp_path)])
    assert rc == 2, err
    line = err.strip()
    assert "\n" not in line and "100000000 run(s)" in line and "free" in line, err
    assert rss < 200 << 20 and wall < 1.0 + _startup_slack()
    assert not list(tmp_path.glob("twolink-*"))
    rc, err, wall, rss = _wait4_rss(["sweep", "twolink", "--seeds", "0:100000000", "--runs-dir", str(tmp_path)])
    assert rc == 2 and "needs about" in err and "SATEXP_MAX_BYTES=" in err and len(err.strip().splitlines()) == 1
    assert rss < 200 << 20


def test_large_seed_range_prints_its_disk_estimate_first(tmp_path: Path) -> None:
    env = _env()
    r = subprocess.run([sys.executable, "-m", "satexp.cli", "run", "pendulum", "--seeds", "0:10", "--no-record",
                        "--case", "pd", "--set", "t_final=0.05", "--runs-dir", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    first = r.stderr.splitlines()[0]
    assert first.startswith("10 run(s) x 1 case(s): about") and "on disk" in first, r.stderr
    # the estimate is an upper bound of what was written (every file of every run folder), and not a loose one
    written = sum(f.stat().st_size for f in tmp_path.glob("pendulum-*/*"))
    est = limits.estimate_run(load_experiment("pendulum").resolve(
        [_o("t_final=0.05")], cases=["pd"]).values(), 10, False).disk
    assert written <= est <= 3 * written, (written, est)
    r = subprocess.run([sys.executable, "-m", "satexp.cli", "sweep", "pendulum", "--seeds", "0:10", "--case", "pd",
                        "--set", "t_final=0.05", "--workers", "1", "--no-progress", "--runs-dir", str(tmp_path)],
                       capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "10 seed(s) x 1 case(s) = 10 runs: about" in r.stderr.splitlines()[0], r.stderr


def test_spec_with_3000_cases_refused_without_a_running_row(tmp_path: Path) -> None:
    d = tmp_path / "exp"
    d.mkdir()
    head = ['[experiment]', 'name = "big"', 'title = "t"', 'section = "s"', 'base = "flexible"',
            'description = "d"', 'seed = 0', '']
    body = [f'[case.c{i}]\ndescription = "x"\n' for i in range(3000)]
    (d / "big.toml").write_text("\n".join(head + body))
    rc, err, wall, rss = _measured(["run", "big", "--runs-dir", str(tmp_path / "runs")],
                                   env=_env(SATEXP_EXPERIMENTS=str(d)), timeout=120)
    assert rc == 2, err
    assert len(err.strip().splitlines()) == 1 and "3000 case(s)" in err and "SATEXP_MAX_BYTES=" in err, err
    assert rss < 500 << 20, rss
    runs = tmp_path / "runs"
    assert not (runs / "registry.sqlite").exists() or [r for r in _rows(runs) if r[1] == "running"] == []


def test_the_override_raises_the_limit(tmp_path: Path) -> None:
    """SATEXP_MAX_BYTES is the override the line names: a small limit refuses a normal run, a large one passes."""
    env = _env(SATEXP_MAX_BYTES="1M")
    r = subprocess.run([sys.executable, "-m", "satexp.cli", "run", "pendulum", "--no-record", "--runs-dir",
                        str(tmp_path)], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2 and "SATEXP_MAX_BYTES=" in r.stderr, r.stderr
    for _ in range(2):  # the per-case check (one case's columns), then the whole run's (both cases at once)
        want = r.stderr.split("SATEXP_MAX_BYTES=")[1].split()[0].rstrip(";,)")
        r = subprocess.run([sys.executable, "-m", "satexp.cli", "run", "pendulum", "--no-record", "--runs-dir",
                            str(tmp_path)], capture_output=True, text=True, env=_env(SATEXP_MAX_BYTES=want),
                           timeout=120)
        if r.returncode == 0:
            break
    assert r.returncode == 0, r.stderr


def test_api_refuses_before_computing() -> None:
    import satexp
    from satexp.errors import SatexpError

    with pytest.raises(SatexpError, match="SATEXP_MAX_BYTES="):
        satexp.run("flexible_sine", overrides={"t_final": 2000.0})
    with pytest.raises(SatexpError, match="nn.n_hidden"):
        satexp.run("pendulum", overrides={"nn.n_hidden": 10**9})


def test_workers_out_of_range_is_one_line(tmp_path: Path) -> None:
    for w in ("1e20", str(10**20), "0", "-3"):
        r = subprocess.run([sys.executable, "-m", "satexp.cli", "sweep", "pendulum", "--seeds", "0:2", "--workers", w,
                            "--runs-dir", str(tmp_path)], capture_output=True, text=True, env=_env(), timeout=60)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--workers" in r.stderr, r.stderr


# ---------------------------------------------------------------- helpers
def _o(s: str):  # noqa: ANN202
    from satexp.experiments.spec import parse_override

    return parse_override(s)


def _rows(runs: Path) -> list[tuple[str, str]]:
    with sqlite3.connect(runs / "registry.sqlite") as c:
        return list(c.execute("select run_id, status from runs"))


def _startup_slack() -> float:
    """Interpreter start-up of this machine (a bare `satexp --version`), so the bound is on satexp's own work."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "satexp.cli", "--version"], capture_output=True, env=_env(), timeout=60)
    return max(0.0, time.perf_counter() - t0 - 0.3)


def test_the_rss_measurement_sees_a_real_allocation(tmp_path: Path) -> None:
    """Positive control of :func:`_measured`: a run that does hold ~130 MB of signal columns reads above 100 MB
    (so the < 200 MB of the refusals above is a measurement, not a blind spot)."""
    rc, err, _, rss = _measured(["run", "flexible_sine", "--no-record", "--case", "nn", "--set", "t_final=200",
                                 "--runs-dir", str(tmp_path)])
    assert rc == 0, err
    p = load_experiment("flexible_sine").resolve([_o("t_final=200")], cases=["nn"])["nn"]
    assert rss > limits.case_bytes(p) > 100 << 20, (rss, limits.case_bytes(p))
