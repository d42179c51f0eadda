"""Wall time of ``satexp run flexible_sine`` without and with recording.

Runs each command REPEAT times in fresh subprocesses (cold interpreter, as a
user would), into a throw-away runs directory, and prints the medians next to
the goals (< 0.5 s with ``--no-record``, < 1.5 s with the ``.rrd``).

Usage::

    python benchmarks/bench_cli.py [--repeat 5] [--experiment flexible_sine]

Uses the ``satexp`` console script when it is on PATH, else
``python -m satexp.cli`` with ``src/`` on PYTHONPATH.  Exit status 1 when a
median misses its goal.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOALS = {"--no-record": 0.5, "record": 1.5}


def command() -> tuple[list[str], dict[str, str]]:
    """The satexp command line and its environment."""
    env = dict(os.environ)
    exe = shutil.which("satexp")
    if exe:
        return [exe], env
    env["PYTHONPATH"] = str(ROOT / "src") + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return [sys.executable, "-m", "satexp.cli"], env


def time_once(argv: list[str], env: dict[str, str]) -> float:
    """Wall time of one subprocess [s]; raises if it fails."""
    t0 = time.perf_counter()
    r = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(argv)}\n{r.stderr}")
    return dt


def main() -> int:
    """Run the benchmark and print the medians."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--experiment", default="flexible_sine")
    args = ap.parse_args()
    base, env = command()
    ok = True
    with tempfile.TemporaryDirectory(prefix="satexp-bench-") as tmp:
        # warm the page cache / bytecode once, not timed
        time_once([*base, "run", args.experiment, "--no-record", "--runs-dir", tmp], env)
        for label, extra in (("--no-record", ["--no-record"]), ("record", [])):
            times = [time_once([*base, "run", args.experiment, *extra, "--runs-dir", tmp], env)
                     for _ in range(args.repeat)]
            med = statistics.median(times)
            goal = GOALS[label]
            verdict = "ok" if med < goal else "SLOW"
            ok &= med < goal
            print(f"satexp run {args.experiment} {label:<11}  median {med:.3f} s  "
                  f"(min {min(times):.3f}, max {max(times):.3f}, n={len(times)})  goal < {goal} s: {verdict}")
    print(f"command: {' '.join(base)}; python {sys.version.split()[0]}; cpus {os.cpu_count()}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
