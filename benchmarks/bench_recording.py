"""Cost of the Rerun recording: wall time added to a run, and .rrd size against the raw data.

In one process (rerun already imported, so its ~0.3 s import is not counted),
REPEAT times each, interleaved:

* ``runs.run(req, record=False)`` -- compute every case, write
  signals.npz, weights, metrics, env, the registry row;
* ``runs.run(req, record=True)``  -- the same plus ``<run>.rrd``;

and prints the medians, the ratio and the overhead against the goal (< 25 %),
plus ``record_run`` alone.  Then, for every experiment, the ``.rrd`` size
against the raw float64 bytes it holds (every signal array + t of every
case), goal <= 1.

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

TIME_GOAL = 0.25
SIZE_GOAL = 1.0


def raw_bytes(out: runs.RunOutput) -> int:
    """float64 bytes of every signal array and t of every case."""
    return sum(o.result.t.nbytes + sum(np.asarray(a).nbytes for a in o.result.signals.values())
               for o in out.cases.values())


def pipelined_run(req: runs.RunRequest, runs_dir: Path) -> None:
    """``runs.run(record=True)`` as it could be: each case goes to the recorder as
    soon as it is computed, so Rerun encodes it while the next one is computed."""
    from satexp.runs import envinfo
    from satexp.experiments.metrics import case_metrics
    from satexp.recording import RunRecorder

    reg = runs.Registry(runs_dir)
    started = envinfo.now_iso()
    run_id, run_dir = runs.allocate(runs_dir, req.experiment, req.seed)
    reg.start(run_id, req.experiment, req.seed, req.engine, run_dir, started, list(req.cases),
              req.sets, req.spec_dict(), envinfo.git_info())
    t0 = time.perf_counter()
    with RunRecorder(run_dir / f"{run_id}.rrd", run_id, req.experiment, req.figures, params=req.cases) as rec:
        cases = {}
        for name, p in req.cases.items():
            w, res = runs.simulate_case(p, req.seed, req.engine)
            rec.add_case(name, p, res)
            cases[name] = runs.CaseOutput(name, p, w, res, case_metrics(p, res))
        out = runs.RunOutput(cases, "ok", "")
        doc = runs.store(run_dir, run_id, req, out, started, record=False)
        props = {"run_id": run_id, "seed": str(req.seed), "git_commit": envinfo.git_info().get("commit") or "",
                 "metrics": {c: o.metrics for c, o in out.cases.items()}}
        rec.finish(props, runs.summary_markdown(run_id, req, out))
    reg.finish(run_id, out.status, out.message, envinfo.now_iso(), time.perf_counter() - t0, doc)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="flexible_sine")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)

    import rerun  # noqa: F401  (warm: the import is not part of a run)

    from satexp.recording import record_run

    req = runs.make_request(experiments.load_experiment(args.experiment))
    n_samples = {c: p.n_samples for c, p in req.cases.items()}
    out = runs.compute(req)
    ncols = sum(int(np.prod(np.asarray(a).shape[1:])) for a in next(iter(out.cases.values())).result.signals.values())
    print(f"{args.experiment}: {len(req.cases)} cases x {max(n_samples.values())} samples x {ncols} columns, "
          f"raw float64 {raw_bytes(out) / 1e6:.1f} MB")

    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        runs_dir = Path(tmp) / "runs"
        runs.run(req, runs_dir, record=True)  # warm-up (page cache, first-call costs)
        t_off, t_on, t_rec, t_pipe = [], [], [], []
        for i in range(args.repeat):
            t0 = time.perf_counter()
            runs.run(req, runs_dir, record=False)
            t_off.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            runs.run(req, runs_dir, record=True)
            t_on.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            pipelined_run(req, runs_dir)
            t_pipe.append(time.perf_counter() - t0)
            cases = {c: (o.params, o.result) for c, o in out.cases.items()}
            t0 = time.perf_counter()
            record_run(Path(tmp) / f"alone{i}.rrd", f"bench{i}", req.experiment, cases, req.figures,
                       {"seed": req.seed}, "")
            t_rec.append(time.perf_counter() - t0)
        off, on, rec = (statistics.median(x) for x in (t_off, t_on, t_rec))
        over = on / off - 1.0
        verdict = "ok" if over < TIME_GOAL else "MISSED"
        ok &= over < TIME_GOAL
        print(f"run --no-record  median {off * 1e3:7.1f} ms  (min {min(t_off) * 1e3:.1f}, n={args.repeat})")
        print(f"run with .rrd    median {on * 1e3:7.1f} ms  (min {min(t_on) * 1e3:.1f}, n={args.repeat})")
        print(f"record_run alone median {rec * 1e3:7.1f} ms")
        print(f"ratio {on / off:.3f}: recording adds {over * 100:.0f} % (goal < {TIME_GOAL * 100:.0f} %): {verdict}")
        pipe = statistics.median(t_pipe)
        print(f"pipelined (RunRecorder, each case recorded while the next computes): median {pipe * 1e3:.1f} ms, "
              f"adds {(pipe / off - 1) * 100:.0f} %")

        print("\n.rrd size against the raw float64 data it holds (goal <= 1):")
        for name in experiments.find_experiments():
            r = runs.make_request(experiments.load_experiment(name))
            o = runs.compute(r)
            path = Path(tmp) / f"{name}.rrd"
            runs.record_to(path, f"size-{name}", r, o)
            raw, size = raw_bytes(o), os.path.getsize(path)
            ok &= size <= SIZE_GOAL * raw
            print(f"  {name:16s} rrd {size / 1e6:7.2f} MB  raw {raw / 1e6:7.2f} MB  ratio {size / raw:.3f}  "
                  f"{'ok' if size <= SIZE_GOAL * raw else 'MISSED'}")
    print(f"python {sys.version.split()[0]}; cpus {os.cpu_count()}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
