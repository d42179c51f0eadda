"""Wall time of ``satexp run flexible_sine`` without and with recording.

Runs each command REPEAT times in fresh subprocesses (cold interpreter, as a
user would), the two alternating so that both see the same machine load, into
a throw-away runs directory, and prints the medians next to the goals:
<= 0.4 s with ``--no-record``; with the ``.rrd`` at most 2.0 times that.

Usage::

    python benchmarks/bench_cli.py [--repeat 5] [--experiment flexible_sine]

Runs this checkout's code (``python -m satexp.cli`` with ``src/`` on
PYTHONPATH); ``--installed`` times the ``satexp`` console script on PATH instead.  Exit status 1 when a
median misses its goal.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile

from _timing import cli_env, time_once

NO_RECORD_GOAL = 0.4  # s
RATIO_GOAL = 2.0  # recorded / not recorded


def command(installed: bool = False) -> tuple[list[str], dict[str, str]]:
    """The satexp command line and its environment."""
    exe = shutil.which("satexp")
    if installed:
        if not exe:
            raise SystemExit("no satexp on PATH")
        return [exe], dict(os.environ)
    return [sys.executable, "-m", "satexp.cli"], cli_env()


def main() -> int:
    """Run the benchmark and print the medians."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--experiment", default="flexible_sine")
    ap.add_argument("--installed", action="store_true", help="time the satexp console script on PATH")
    args = ap.parse_args()
    base, env = command(args.installed)
    with tempfile.TemporaryDirectory(prefix="satexp-bench-") as tmp:
        # warm the page cache / bytecode once, not timed
        time_once([*base, "run", args.experiment, "--runs-dir", tmp], env)
        times: dict[str, list[float]] = {"--no-record": [], "record": []}
        for _ in range(args.repeat):
            for label, extra in (("--no-record", ["--no-record"]), ("record", [])):
                times[label].append(time_once([*base, "run", args.experiment, *extra, "--runs-dir", tmp], env))
    med = {k: statistics.median(v) for k, v in times.items()}
    for label, ts in times.items():
        print(f"satexp run {args.experiment} {label:<11}  median {med[label]:.3f} s  "
              f"(min {min(ts):.3f}, max {max(ts):.3f}, n={len(ts)})")
    ratio = med["record"] / med["--no-record"]
    ok_off, ok_ratio = med["--no-record"] <= NO_RECORD_GOAL, ratio <= RATIO_GOAL
    print(f"--no-record: goal <= {NO_RECORD_GOAL} s: {'ok' if ok_off else 'SLOW'}; "
          f"recorded / not recorded = {ratio:.2f} (goal <= {RATIO_GOAL}): {'ok' if ok_ratio else 'SLOW'}")
    ok = ok_off and ok_ratio
    print(f"command: {' '.join(base)}; python {sys.version.split()[0]}; cpus {os.cpu_count()}; "
          f"load {os.getloadavg()[0]:.2f}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
