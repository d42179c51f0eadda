"""Benchmark of ``satexp sweep``: 1000 seeds of flexible_sine, case nn, --record none.

Reports the wall time of the sweep on the local pool (all cores), the
single-process C time of the same runs (measured here, same machine), the
parallel efficiency, runs per second for 1 and 2 workers, and the Dask
LocalCluster's time against the local pool's (cluster start-up shown apart).

Run: ``PYTHONPATH=src python3 benchmarks/bench_sweep.py [N_SEEDS]``.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from satexp import experiments  # noqa: E402
from satexp.runs.compute import simulate_case  # noqa: E402
from satexp.experiments.metrics import case_metrics  # noqa: E402
from satexp.runs.sweep import open_executor, plan, run_sweep  # noqa: E402


def sweep_time(pl, executor: str, workers: int) -> float:  # type: ignore[no-untyped-def]
    with tempfile.TemporaryDirectory() as td:
        t0 = time.perf_counter()
        res = run_sweep(pl, Path(td), executor, workers, "none")
        wall = time.perf_counter() - t0
        assert res.done == pl.n_runs, res
    return wall


def main() -> None:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    cores = os.cpu_count() or 1
    spec = experiments.load_experiment("flexible_sine")
    pl = plan(spec, list(range(n)), ["nn"], [], [], "c")
    p = pl.params[(0, "nn")]
    print(f"{n} seeds of flexible_sine/nn, --record none, {cores} cores (machine shared with other users)")

    t0 = time.perf_counter()
    for s in range(n):
        _, res = simulate_case(p, s, "c")
        case_metrics(p, res)
    single = time.perf_counter() - t0
    print(f"single process, C engine + metrics, no I/O : {single:7.2f} s  ({n / single:6.1f} runs/s)")

    w1 = sweep_time(pl, "local", 1)
    print(f"sweep, local pool, 1 worker                : {w1:7.2f} s  ({n / w1:6.1f} runs/s)")
    w2 = sweep_time(pl, "local", cores)
    print(f"sweep, local pool, {cores} workers               : {w2:7.2f} s  ({n / w2:6.1f} runs/s)"
          f"   goal < 10 s: {'met' if w2 < 10 else 'NOT met'}")
    eff = single / (cores * w2)
    print(f"parallel efficiency single/(cores x wall)  : {eff:7.1%}   goal >= 80 %: {'met' if eff >= 0.8 else 'NOT met'}")

    t0 = time.perf_counter()
    ex = open_executor("dask", cores)
    start = time.perf_counter() - t0
    ex.close()
    wd = sweep_time(pl, "dask", cores)
    print(f"sweep, Dask LocalCluster, {cores} workers        : {wd:7.2f} s  ({n / wd:6.1f} runs/s), "
          f"of which ~{start:.2f} s cluster start-up")
    ratio, ratio_ex = wd / w2, (wd - start) / w2
    print(f"Dask / local pool                          : {ratio:7.2f}x (without start-up {ratio_ex:.2f}x)"
          f"   goal <= 1.3x: {'met' if ratio <= 1.3 else 'NOT met'}")


if __name__ == "__main__":
    main()
