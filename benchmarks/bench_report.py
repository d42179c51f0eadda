"""Benchmark of ``satexp report``: wall time from an empty runs directory, then again with nothing changed.

Goal: the second generation (nothing changed) in <= 5 s.  Both runs are the CLI in a fresh process (the
import and start-up are part of what a user waits for), side by side in one invocation; a third run with
only the report's rendering invalidated (``--out`` elsewhere: every sweep reused, numbers, plots and
pages redone) shows what reuse of the sweeps alone saves.  CPU time (user + sys of the process and its
pool workers) is printed beside the wall time, since the wall time depends on how free the cores are.

Run: ``PYTHONPATH=src python3 benchmarks/bench_report.py [SEEDS [GAIN_SEEDS]]`` (defaults 0:50 and 0:20, the
report's own defaults; e.g. ``0:5 0:2`` for a quick look).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(argv: list[str]) -> tuple[float, float, str]:
    """Wall and CPU seconds of one CLI run in a fresh process, and its last line."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "satexp.cli", *argv], env=env, capture_output=True, text=True,
                       check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"satexp {' '.join(argv)} failed ({r.returncode}): {r.stderr.strip()[-500:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, r.stdout.strip().splitlines()[-1]


def main() -> None:
    seeds = sys.argv[1] if len(sys.argv) > 1 else "0:50"
    gain = sys.argv[2] if len(sys.argv) > 2 else "0:20"
    with tempfile.TemporaryDirectory() as td:
        runs, out = Path(td) / "runs", Path(td) / "out"
        args = ["report", "--seeds", seeds, "--gain-seeds", gain, "--runs-dir", str(runs), "--no-progress"]
        w1, c1, l1 = timed([*args, "--out", str(out)])
        w2, c2, l2 = timed([*args, "--out", str(out)])
        w3, c3, l3 = timed([*args, "--out", str(Path(td) / "out2")])
    print(f"satexp report --seeds {seeds} --gain-seeds {gain}, {os.cpu_count()} cores")
    print(f"  {'':40s} {'wall [s]':>9s} {'CPU [s]':>9s}")
    print(f"  {'empty runs directory':40s} {w1:9.1f} {c1:9.1f}")
    print(f"  {'nothing changed (goal <= 5 s)':40s} {w2:9.2f} {c2:9.2f}   {'MET' if w2 <= 5.0 else 'NOT MET'}")
    print(f"  {'sweeps reused, pages redrawn':40s} {w3:9.1f} {c3:9.1f}")
    print(f"  first/second: {w1 / w2:.0f}x")
    print(f"  last lines: {l1}\n              {l2}\n              {l3}")


if __name__ == "__main__":
    main()
