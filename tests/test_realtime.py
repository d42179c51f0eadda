"""The real-time loop (examples/realtime/sx_rt.c, ``satexp rt``).

What is asserted is what the loop computes and reports, never how fast it
is (timings are figures for docs/realtime.md, measured by ``satexp rt``):
the samples it computed in real time are byte-identical to ``satexp run``;
its JSON has the fields and counts the docs describe, consistent with the
raw per-step timings it wrote; the program builds warning-free under the
project's -Werror set (``make realtime``).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import satexp
from satexp.fmu import case_inputs
from satexp.realtime import build_rt, record_rt, run_rt, write_case

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def exe(tmp_path_factory):
    return build_rt(tmp_path_factory.mktemp("rt") / "sx_rt")


@pytest.mark.parametrize("exp,case", [("pendulum", "nn"), ("flexible_sine", "nn")])
def test_the_loop_computes_what_satexp_run_computes(exe, tmp_path, exp, case):
    dump = tmp_path / "dump.bin"
    figures, raw, text = run_rt(exp, case, seconds=0.2, dump=dump, exe=exe)
    res = satexp.run(exp, cases=[case], overrides={"t_final": 0.2})[case]
    n = res.params.n_samples - 1  # 0.2 s at 1 kHz: 200 steps, samples k = 0..199
    nj, ny = res.params.nj, res.params.ny
    d = np.fromfile(dump).reshape(-1, 1 + ny + 2 * nj)
    assert d.shape[0] == figures["steps"] == n
    assert d[:, 0].tobytes() == res.t[:n].tobytes()
    assert d[:, 1:1 + ny].tobytes() == res.signals["x"][:n].reshape(n, -1).tobytes()
    assert d[:, 1 + ny:1 + ny + nj].tobytes() == res.signals["u"][:n].reshape(n, -1).tobytes()
    assert d[:, 1 + ny + nj:].tobytes() == res.signals["tau"][:n].reshape(n, -1).tobytes()
    assert figures["status"] == "ok" and "step time" in text and "deadline misses" in text


def test_the_figures_agree_with_the_raw_timings(exe, tmp_path):
    jp = tmp_path / "rt.json"
    figures, raw, _ = run_rt("pendulum", "nn", seconds=0.3, json_path=jp, exe=exe)
    on_disk = json.loads(jp.read_text())
    assert on_disk["format"] == "satexp-rt/1" and on_disk["steps"] == 300 == raw.shape[0]
    late, out, step, cpu = raw[:, 0], raw[:, 1], raw[:, 2], raw[:, 3]
    for key, col in (("lateness_ns", late), ("output_ns", out), ("step_ns", step), ("step_cpu_ns", cpu)):
        s = np.sort(col)
        n = len(s)
        for q, name in ((0.5, "p50"), (0.99, "p99"), (0.999, "p99_9")):
            assert on_disk[key][name] == s[int(np.ceil(q * n)) - 1], (key, name)  # nearest rank
        assert on_disk[key]["max"] == s[-1] and on_disk[key]["min"] == s[0]
    assert on_disk["worst_lateness_ns"] == late.max()
    assert np.all(out <= step) and np.all(late >= 0) and np.all(cpu > 0)
    period = on_disk["period_ns"]
    missed = late + step > period
    assert on_disk["deadline_misses"] == int(missed.sum())
    assert on_disk["misses_compute"] == int((missed & (step > period)).sum())
    assert on_disk["misses_wakeup"] == int((missed & (step <= period)).sum())
    rrd = record_rt(tmp_path / "rt.rrd", figures, raw)
    from satexp.recording.read import read_rrd

    r = read_rrd(rrd)
    assert r.entities["/rt/step_us"].values[:, 0].tolist() == (step * 1e-3).tolist()
    assert "Deadline misses" in r.texts["/rt/summary"]


def test_case_file_and_prebuilt_program(exe, tmp_path):
    """`satexp rt --write-case` + the program alone (what `make realtime` users run)."""
    cf = write_case(case_inputs("twolink", "nn"), tmp_path / "case.bin", 0.05)
    r = subprocess.run([str(exe), str(cf), "--seconds", "0.05", "--json", str(tmp_path / "o.json")],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "o.json").read_text())["steps"] == 50
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not a case")
    r = subprocess.run([str(exe), str(bad)], capture_output=True, text=True, check=False)
    assert r.returncode == 2 and "not a satexp case file" in r.stderr and r.stderr.count("\n") == 1


def test_make_realtime_builds_warning_free(tmp_path):
    """`make realtime` in a copy of the Makefile and the sources (the tree's build/ may hold other
    objects, e.g. `make sanitize`'s), under the project's -Werror set."""
    import shutil

    for rel in ("Makefile", "csrc", "examples/realtime"):
        src, dst = ROOT / rel, tmp_path / rel
        if src.is_dir():
            shutil.copytree(src, dst)
        else:
            shutil.copy2(src, dst)
    env = {k: v for k, v in os.environ.items() if k not in ("CFLAGS", "MAKEFLAGS", "MFLAGS")}
    r = subprocess.run(["make", "-s", "realtime"], cwd=tmp_path, capture_output=True, text=True, env=env,
                       check=False, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    out = subprocess.run([str(tmp_path / "build" / "sx_rt")], capture_output=True, text=True, check=False)
    assert out.returncode == 2 and "usage" in out.stderr


def test_cli_rt_one_line_errors(tmp_path, capsys):
    from satexp.cli import main

    assert main(["rt", "pendulum", "--case", "nn", "--seconds", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--seconds" in err
    assert main(["rt", "pendulum", "--case", "nope", "--seconds", "0.1"]) == 2
