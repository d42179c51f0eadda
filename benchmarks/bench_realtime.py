"""The real-time loop's figures for docs/realtime.md: pendulum nn and flexible_sine nn, 10 s each at 1 kHz.

Runs ``satexp rt`` (examples/realtime/sx_rt.c) for each case under SCHED_OTHER
and, where the process may, SCHED_FIFO, one after the other in one process,
and writes every figure with the machine's load to a JSON file.  On a shared
machine it first waits (up to --max-wait seconds) for the 1-minute load
average to fall below --quiet, and records the load it ran at.

    python benchmarks/bench_realtime.py --out build/rt_figures.json
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from satexp.realtime import build_rt, run_rt  # noqa: E402

CASES = (("pendulum", "nn"), ("flexible_sine", "nn"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--quiet", type=float, default=1.5, help="run once the 1-min load is below this")
    ap.add_argument("--max-wait", type=float, default=1800.0)
    ap.add_argument("--out", default="build/rt_figures.json")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        exe = build_rt(Path(tmp) / "sx_rt")
        t0 = time.time()
        while os.getloadavg()[0] >= args.quiet and time.time() - t0 < args.max_wait:
            time.sleep(15)
        rows = []
        for fifo in (False, True):
            for exp, case in CASES:
                load = os.getloadavg()
                fig, _, text = run_rt(exp, case, seconds=args.seconds, fifo=fifo, exe=exe)
                fig["load_avg"] = list(load)
                rows.append(fig)
                print(f"== {exp}/{case} {'SCHED_FIFO requested' if fifo else 'SCHED_OTHER'}, load {load}")
                print(text.rstrip())
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "processor": platform.processor()},
           "waited_s": round(time.time() - t0 - sum(r["seconds"] for r in rows), 1), "runs": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(f"written {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
