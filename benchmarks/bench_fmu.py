"""Closed-loop FMU through FMPy vs ``satexp run --no-record``: wall time per case (information only).

For each case: the FMU is built once (``satexp fmu``; its build time is
reported apart), then, side by side in this one process,

* ``satexp run EXP --case C --no-record`` (a subprocess: the CLI as a user runs it),
* ``python -m fmpy simulate FMU --output-interval dt`` (a subprocess),
* ``satexp.run`` in-process (the engine call of ``satexp run``, no storage),
* ``fmpy.simulate_fmu`` in-process, every output recorded at every dt,

each the best of --repeat runs.  FMPy's Python loop (one ``fmi2DoStep`` and
one ``fmi2GetReal`` per sample) is expected to dominate.

    python benchmarks/bench_fmu.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import fmpy  # noqa: E402

import satexp  # noqa: E402
from satexp.fmu import build_fmu  # noqa: E402

CASES = (("pendulum", "pd"), ("pendulum", "nn"), ("twolink", "nn"), ("flexible_sine", "nn"))


def best(f, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        f()
        ts.append(time.perf_counter() - t)
    return min(ts)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    print(f"load before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; best of {args.repeat}")
    print(f"{'case':22} {'samples':>8} {'build':>7} | {'satexp run CLI':>14} {'fmpy CLI':>9} {'ratio':>6} | "
          f"{'satexp.run':>10} {'simulate_fmu':>12} {'ratio':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        for exp, case in CASES:
            t = time.perf_counter()
            fmu = str(build_fmu(exp, case, out=Path(tmp) / f"{exp}_{case}.fmu"))
            t_build = time.perf_counter() - t
            md = fmpy.read_model_description(fmu)
            outs = [v.name for v in md.modelVariables if v.causality == "output"]
            dt = float(md.defaultExperiment.stepSize)
            n = round(float(md.defaultExperiment.stopTime) / dt) + 1
            runs_dir = Path(tmp) / "runs"
            cli = best(lambda: subprocess.run([sys.executable, "-m", "satexp.cli", "run", exp, "--case", case,
                                               "--no-record", "--runs-dir", str(runs_dir)], env=env, check=True,
                                              capture_output=True), args.repeat)
            fcli = best(lambda: subprocess.run([sys.executable, "-m", "fmpy", "simulate", fmu, "--output-interval",
                                                repr(dt), "--output-file", str(Path(tmp) / "o.csv")], env=env,
                                               check=True, capture_output=True), args.repeat)
            api = best(lambda: satexp.run(exp, cases=[case]), args.repeat)
            fapi = best(lambda: fmpy.simulate_fmu(fmu, output_interval=dt, output=outs), args.repeat)
            print(f"{exp + '/' + case:22} {n:8d} {t_build:6.1f}s | {cli:13.2f}s {fcli:8.2f}s {fcli / cli:5.1f}x | "
                  f"{api:9.3f}s {fapi:11.2f}s {fapi / api:5.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
