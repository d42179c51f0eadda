"""Benchmark of ``satexp floor``: IPOPT's solve time per experiment (goal <= 60 s for the pendulum and the
two-link arm over 20 s at dt = 1e-3).

Each floor is the shipped spec's full horizon at dt = 1e-3, warm-started from
the best of its controllers (seed 0), as ``satexp floor`` runs it.  Printed per
experiment: the NLP's size, the time to build it (with the JIT compile of its
derivatives where used), IPOPT's solve time and iterations, its status, and
the floor against the best controller.  The two-link arm and the coupled arm
use the compiled NLP (docs/tuning.md): the first solve of a structure
compiles it (in "build s"), a repeat finds it in the cache -- list an
experiment twice to see both.  The machine's load is printed: on a shared
machine the times are upper bounds.

Run: ``PYTHONPATH=src python3 benchmarks/bench_floor.py [EXPERIMENT:CASES ...]``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from satexp.optimize.floor import floor  # noqa: E402

DEFAULT = ["pendulum:pd,nn", "twolink:pd,nn", "flexible_sine:pd,nn,pd_appendix,nn_appendix",
           "flexible_sine:pd_arm,nn_arm"]


def main() -> None:
    jobs = sys.argv[1:] or DEFAULT
    print(f"satexp floor benchmark: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} at start")
    print(f"  {'experiment':<14} {'cases':<36} {'vars':>7} {'build s':>8} {'solve s':>8} {'iter':>5}  "
          f"{'status':<22} {'floor e_rms':>11} {'best ctrl':>10}")
    for job in jobs:
        exp, _, cases = job.partition(":")
        t0 = time.perf_counter()
        fr = floor(exp, cases.split(",") if cases else None)
        s = fr.solution
        best = fr.controllers[fr.best]["e_rms"] if fr.best else float("nan")
        print(f"  {exp:<14} {','.join(fr.cases):<36} {s.info['n_vars']:>7} {s.build_s:>8.1f} {s.solve_s:>8.1f} "
              f"{s.iterations:>5}  {s.ipopt_status:<22} {s.e_rms:>11.5g} {best:>10.5g}"
              f"  (jit {s.info['jit']}, {time.perf_counter() - t0:.0f} s in all, load "
              f"{os.getloadavg()[0]:.1f})", flush=True)


if __name__ == "__main__":
    main()
