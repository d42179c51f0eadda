"""Cost of the Rerun recording: write throughput and ``.rrd`` size against the raw data.

For every experiment (or the one given), in one process with rerun already
imported (its import is the CLI benchmark's business, ``bench_cli.py``):

* ``record_run`` alone on the computed run, REPEAT times: median wall time
  and the throughput in MB/s of raw signal data (goal >= 200 MB/s for
  flexible_sine);
* the ``.rrd`` size against the raw float64 bytes it holds (every signal
  array + t of every case), goal <= 1.5.

and, for the first experiment, ``runs.run`` with and without the recording
(informational).

Usage::

    python benchmarks/bench_recording.py [--experiment flexible_sine] [--repeat 5]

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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import numpy as np

from satexp import experiments, runs

THROUGHPUT_GOAL = 200e6  # bytes of raw signal data per second, record_run on flexible_sine
THROUGHPUT_EXPERIMENT = "flexible_sine"
SIZE_GOAL = 1.5


def raw_bytes(out: runs.RunOutput) -> int:
    """float64 bytes of every signal array and t of every case."""
    return sum(o.result.t.nbytes + sum(np.asarray(a).nbytes for a in o.result.signals.values())
               for o in out.cases.values())


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print one line per experiment."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", action="append", help="only this experiment (repeatable; default all)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    import rerun  # noqa: F401  (warm: the import is not part of the write)

    from satexp.recording import record_run
    from satexp.runs.store import summary_markdown

    names = args.experiment or list(experiments.find_experiments())
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'experiment':16s} {'raw MB':>8s} {'rrd MB':>8s} {'ratio':>6s}  {'write s':>8s} {'MB/s':>6s}")
        for name in names:
            req = runs.make_request(experiments.load_experiment(name))
            out = runs.compute(req)
            cases = {c: (o.params, o.result) for c, o in out.cases.items()}
            raw = raw_bytes(out)
            path = Path(tmp) / f"{name}.rrd"
            md = summary_markdown("bench", req, out)
            record_run(path, "warm", req.experiment, cases, req.figures, {"seed": str(req.seed)}, md)
            times = []
            for i in range(args.repeat):
                # a new file each time, as `satexp run` writes (renaming onto an existing file
                # makes ext4 flush it to disk first: auto_da_alloc)
                path.unlink()
                t0 = time.perf_counter()
                record_run(path, f"bench{i}", req.experiment, cases, req.figures, {"seed": str(req.seed)}, md)
                times.append(time.perf_counter() - t0)
            size = os.path.getsize(path)
            med = statistics.median(times)
            rate = raw / med
            size_ok = size <= SIZE_GOAL * raw
            rate_ok = rate >= THROUGHPUT_GOAL or name != THROUGHPUT_EXPERIMENT
            ok &= size_ok and rate_ok
            goal = f"(goal >= {THROUGHPUT_GOAL / 1e6:.0f}: {'ok' if rate_ok else 'MISSED'})" \
                if name == THROUGHPUT_EXPERIMENT else ""
            print(f"{name:16s} {raw / 1e6:8.2f} {size / 1e6:8.2f} {size / raw:6.3f}  {med:8.3f} {rate / 1e6:6.0f}"
                  f"  size {'ok' if size_ok else 'MISSED'} (<= {SIZE_GOAL}) {goal}  min {min(times):.3f} s")

        req = runs.make_request(experiments.load_experiment(names[0]))
        runs_dir = Path(tmp) / "runs"
        runs.run(req, runs_dir, record=True)  # warm-up
        t_off, t_on = [], []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            runs.run(req, runs_dir, record=False)
            t_off.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            runs.run(req, runs_dir, record=True)
            t_on.append(time.perf_counter() - t0)
        off, on = statistics.median(t_off), statistics.median(t_on)
        print(f"\n{names[0]}: runs.run without the recording {off * 1e3:.0f} ms, with it {on * 1e3:.0f} ms "
              f"(x{on / off:.2f}; medians of {args.repeat}, rerun already imported)")
    print(f"python {sys.version.split()[0]}; cpus {os.cpu_count()}; load {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
