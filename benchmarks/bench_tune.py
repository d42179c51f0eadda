"""Benchmark of ``satexp tune``: trials per second on 2 workers against 1 (goal >= 1.7x).

The same study (pendulum, case nn, the spec's search space, 5 training seeds,
the full 20 s horizon, 48 trials in batches of 4) is run from scratch with a
process pool of 1 and of 2 workers, side by side in this run; the wall time
includes the pool's start and every registry write.  The two studies are
checked to be the same trial for trial (the sampler is seeded per batch).
The machine's load is printed: on a shared machine the ratio is a lower bound.

Run: ``PYTHONPATH=src python3 benchmarks/bench_tune.py [TRIALS]``.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from satexp import experiments  # noqa: E402
from satexp.optimize.tune import plan, tune_study  # noqa: E402


def study_time(pl, workers: int) -> tuple[float, float, list, float, float]:  # type: ignore[no-untyped-def]
    """Wall time of the whole study, the steady rate (trials/s after the first batch: no pool start-up),
    and the CPU seconds of the parent and of its (reaped) workers."""
    import resource

    marks: list[tuple[float, int]] = []
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p0 = time.process_time()
    with tempfile.TemporaryDirectory() as td:
        t0 = time.perf_counter()
        res = tune_study(pl, Path(td), "local", workers, holdout=False,
                         progress=lambda done, total, best: marks.append((time.perf_counter(), done)))
        wall = time.perf_counter() - t0
        assert res.done == pl.trials, res
    parent = time.process_time() - p0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    kids = (c1.ru_utime + c1.ru_stime) - (c0.ru_utime + c0.ru_stime)
    (ta, da), (tb, db) = marks[1], marks[-1]  # marks[0] is before any trial, marks[1] after the first batch
    return wall, (db - da) / (tb - ta), sorted((t["trial"], t["value"]) for t in res.trials), parent, kids


def main() -> None:
    import optuna  # noqa: F401  -- imported once, outside the timings

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 48
    spec = experiments.load_experiment("pendulum")
    pl = plan(spec, "nn", [], trials=n, train_seeds=list(range(5)), holdout_seeds=[5], batch=4)
    print(f"satexp tune benchmark: pendulum nn, {n} trials x 5 seeds x 20 s, batch 4; "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    w1, s1, t1, par1, kid1 = study_time(pl, 1)
    w2, s2, t2, par2, kid2 = study_time(pl, 2)
    assert t1 == t2, "the study depends on the worker count"
    r1, r2 = n / w1, n / w2
    print(f"  1 worker : {w1:7.2f} s  {r1:6.2f} trials/s overall, {s1:6.2f} trials/s after the first batch")
    print(f"  2 workers: {w2:7.2f} s  {r2:6.2f} trials/s overall, {s2:6.2f} trials/s after the first batch")
    print(f"  ratio 2/1: {r2 / r1:.2f}x overall, {s2 / s1:.2f}x steady (goal >= 1.7x); "
          f"load average {os.getloadavg()[0]:.1f} at end")
    # the parent's CPU is the serial part (sampling, checking, recording); with two batches in flight it
    # overlaps the workers' simulations
    print(f"  CPU: parent {par1:.2f} s, workers {kid1:.2f} s (1 worker); parent {par2:.2f} s, workers {kid2:.2f} s "
          f"(2 workers)")

if __name__ == "__main__":
    main()
