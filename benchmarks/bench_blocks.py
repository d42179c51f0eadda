"""Benchmark of issue 14 (one home per block), old tree against this one, side by side in one run.

1. callgrind's instructions per sample step of ``sx_sim_run`` (flexible link, both NNs, every
   signal column: ``benchmarks/sx_bench_step.c``), built against each tree's ``build/libsatexp.a``;
   goal: within 5 % of the old count (the descriptor-table ``store`` vs the hand-written one).
2. Whole-process time of ``satexp run flexible_sine --no-record`` with each tree's package
   (``PYTHONPATH=<tree>/src``), alternated, median of N; goal: not worse.

Run: ``python benchmarks/bench_blocks.py [OLD_TREE] [N]`` (default OLD_TREE=/work/main, N=7),
after ``make binding`` in both trees.  Ratios are what to read.
"""

from __future__ import annotations

import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _timing import ROOT as NEW, callgrind_per_step


def cli_time(tree: Path, runs: Path, pyc: Path) -> float:
    # byte-compiled once into a cache of its own per tree (as an installed package is), not into the trees
    env = {**os.environ, "PYTHONPATH": str(tree / "src"), "SATEXP_RUNS_DIR": str(runs),
           "PYTHONPYCACHEPREFIX": str(pyc / tree.name)}
    env.pop("SATEXP_EXPERIMENTS", None)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "satexp.cli", "run", "flexible_sine", "--no-record"], cwd=runs, env=env,
                   check=True, capture_output=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    CPU.setdefault(tree, []).append(r1.ru_utime - r0.ru_utime + r1.ru_stime - r0.ru_stime)
    return wall


CPU: dict[Path, list[float]] = {}
"""CPU seconds (user + system) of each timed process, per tree: less sensitive to a loaded machine."""


def main() -> None:
    old = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("/work/main")
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 7
    print(f"old tree {old}, new tree {NEW}")
    if shutil.which("valgrind"):
        ir_old, ir_new = callgrind_per_step(old), callgrind_per_step(NEW)
        print(f"callgrind Ir/step of sx_sim_run: old {ir_old:.1f}, new {ir_new:.1f}, "
              f"new/old {ir_new / ir_old:.4f} (goal <= 1.05)")
    else:
        print("callgrind: valgrind not installed")
    with tempfile.TemporaryDirectory() as d:
        runs, pyc = Path(d) / "runs", Path(d) / "pyc"
        runs.mkdir()
        cli_time(old, runs, pyc), cli_time(NEW, runs, pyc)  # warm the page cache and the bytecode caches
        t_old, t_new = [], []
        for _ in range(n):
            t_old.append(cli_time(old, runs, pyc))
            t_new.append(cli_time(NEW, runs, pyc))
    mo, mn = statistics.median(t_old), statistics.median(t_new)
    print(f"satexp run flexible_sine --no-record (whole process, median of {n}): old {mo:.3f} s, new {mn:.3f} s, "
          f"new/old {mn / mo:.3f} (goal <= 1.00 within noise; old min {min(t_old):.3f}, new min {min(t_new):.3f})")
    co, cn = statistics.median(CPU[old][1:]), statistics.median(CPU[NEW][1:])
    print(f"  CPU time (user + sys) of the same processes, median: old {co:.3f} s, new {cn:.3f} s, new/old {cn / co:.3f}")


if __name__ == "__main__":
    main()
