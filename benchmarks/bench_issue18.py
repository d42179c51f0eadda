"""The three performance goals of issue 18 (item 9), measured side by side in one run.

1. ``satexp run flexible_sine --no-record``, whole process (cold interpreter, bytecode cached as on a
   user's machine): goal <= 0.4 s;
2. the same with the recording: goal <= 2.0x (1);
3. 1000 seeds of flexible_sine / nn (``satexp sweep ... --case nn``, --record none) on the local pool with
   2 workers: goal <= 5 s, which is 1.25x the compute limit = (1000 x sx_sim_run) / 2, the C time of the
   same runs measured here in the same run (so the ratio holds on any machine; the absolute figure needs
   a quiet one).

Also printed: the machine's load average before and after (``os.getloadavg``), and a bare interpreter start
(``python -c pass``) and ``import numpy`` for scale.  The CLI commands alternate with each other so that both
see the same load.

Usage::

    python benchmarks/bench_issue18.py [--repeat 7] [--seeds 1000] [--workers 2]

Exit status 1 when a goal is missed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from _timing import ROOT, cli_env, time_once

sys.path.insert(0, str(ROOT / "src"))

CLI_GOAL, RATIO_GOAL, SWEEP_GOAL, SWEEP_RATIO_GOAL = 0.4, 2.0, 5.0, 1.25


def cli(repeat: int) -> tuple[float, float, float, float]:
    """Medians: no-record, recorded, `python -c pass`, `python -c 'import numpy'` [s]."""
    env = cli_env(cache_bytecode=True)
    base = [sys.executable, "-m", "satexp.cli", "run", "flexible_sine"]
    times: dict[str, list[float]] = {"off": [], "rec": [], "bare": [], "numpy": []}
    with tempfile.TemporaryDirectory(prefix="satexp-bench-") as tmp:
        time_once([*base, "--runs-dir", tmp], env)  # warm: bytecode, page cache (not timed)
        for _ in range(repeat):
            times["off"].append(time_once([*base, "--no-record", "--runs-dir", tmp], env))
            times["rec"].append(time_once([*base, "--runs-dir", tmp], env))
            times["bare"].append(time_once([sys.executable, "-c", "pass"], env))
            times["numpy"].append(time_once([sys.executable, "-c", "import numpy"], env))
    med = {k: statistics.median(v) for k, v in times.items()}
    return med["off"], med["rec"], med["bare"], med["numpy"]


def sweep(n: int, workers: int) -> tuple[float, float]:
    """(wall of the sweep [s], C time of the same n runs in this process [s])."""
    from satexp import experiments
    from satexp.core.trajectory import reference_rows
    from satexp.core.weights import weights_for
    from satexp.engines import CoreSim
    from satexp.runs.sweep import plan, run_sweep

    pl = plan(experiments.load_experiment("flexible_sine"), list(range(n)), ["nn"], [], [], "c")
    p = pl.params[(0, "nn")]
    ref = reference_rows(p)
    c_time = 0.0
    for s in range(n):  # sx_sim_run alone (with its column allocation), as the compute limit
        sim = CoreSim(p, weights_for(p, s))
        t0 = time.perf_counter()
        sim.run(ref)
        c_time += time.perf_counter() - t0
    with tempfile.TemporaryDirectory(prefix="satexp-bench-") as td:
        t0 = time.perf_counter()
        res = run_sweep(pl, Path(td), "local", workers, "none")
        wall = time.perf_counter() - t0
    assert res.done == n and res.status == "complete", res
    return wall, c_time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    load0 = os.getloadavg()
    off, rec, bare, npy = cli(args.repeat)
    wall, c_time = sweep(args.seeds, args.workers)
    load1 = os.getloadavg()
    limit = c_time / args.workers
    ok = [off <= CLI_GOAL, rec / off <= RATIO_GOAL, wall <= SWEEP_GOAL, wall / limit <= SWEEP_RATIO_GOAL]
    print(f"load average before {load0[0]:.2f} / {load0[1]:.2f} / {load0[2]:.2f}, after {load1[0]:.2f}; "
          f"{os.cpu_count()} cpus; python {sys.version.split()[0]}")
    print(f"python -c pass                       {bare:7.3f} s   import numpy {npy:.3f} s   (scale)")
    print(f"satexp run flexible_sine --no-record {off:7.3f} s   goal <= {CLI_GOAL} s: {'met' if ok[0] else 'NOT met'}"
          f"   ({off / bare:.1f}x a bare interpreter)")
    print(f"  with the recording                 {rec:7.3f} s   ratio {rec / off:.2f}  goal <= {RATIO_GOAL}: "
          f"{'met' if ok[1] else 'NOT met'}")
    print(f"sweep {args.seeds} seeds, {args.workers} workers       {wall:7.3f} s   goal <= {SWEEP_GOAL} s: "
          f"{'met' if ok[2] else 'NOT met'}")
    print(f"  compute limit {args.seeds} x sx_sim_run / {args.workers} {limit:7.3f} s   ratio {wall / limit:.2f}  goal <= "
          f"{SWEEP_RATIO_GOAL}: {'met' if ok[3] else 'NOT met'}  ({1000 * c_time / args.seeds:.2f} ms C per run, "
          f"{1000 * (wall * args.workers - c_time) / args.seeds:.2f} ms other per run per worker)")
    return 0 if all(ok) else 1


if __name__ == "__main__":
    sys.exit(main())
