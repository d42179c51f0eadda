"""The timing harness the benchmark scripts share (imported as ``_timing`` from ``benchmarks/``).

* :func:`cli_env` and :func:`time_once`: whole-process wall time of a ``satexp`` command, with this
  checkout's ``src/`` first on ``PYTHONPATH`` (bench_cli.py, bench_issue18.py);
* :func:`callgrind_per_step`: callgrind's instructions per sample step of ``sx_sim_run``
  (``benchmarks/sx_bench_step.c`` built against a tree's ``build/libsatexp.a``; bench_core.py,
  bench_blocks.py).
"""

from __future__ import annotations

import os
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
"""This checkout."""


def cli_env(cache_bytecode: bool = False) -> dict[str, str]:
    """The environment of a ``python -m satexp.cli`` subprocess that runs this checkout's code.

    Parameters
    ----------
    cache_bytecode : bool
        Drop ``PYTHONDONTWRITEBYTECODE``, so the interpreter caches bytecode as on a user's machine (time
        that, not compiling).
    """
    env = dict(os.environ)
    if cache_bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    env["PYTHONPATH"] = str(ROOT / "src") + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def time_once(argv: list[str], env: dict[str, str]) -> float:
    """Wall time of one subprocess [s]; exits with its stderr if it fails."""
    t0 = time.perf_counter()
    r = subprocess.run(argv, env=env, capture_output=True, text=True, check=False)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"failed ({r.returncode}): {' '.join(argv)}\n{r.stderr}")
    return dt


def callgrind_per_step(tree: Path = ROOT) -> float:
    """Ir per step of ``sx_sim_run``: (count at n = 12001 - count at n = 2001) / 10000.

    Parameters
    ----------
    tree : Path
        Checkout whose ``csrc/`` headers and ``build/libsatexp.a`` the step program is built against
        (the program itself is always this checkout's ``benchmarks/sx_bench_step.c``).
    """
    with tempfile.TemporaryDirectory() as d:
        exe = Path(d) / "bench"
        subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", f"-I{tree / 'csrc'}",
                        str(ROOT / "benchmarks" / "sx_bench_step.c"), str(tree / "build" / "libsatexp.a"), "-lm",
                        "-o", str(exe)], check=True)
        counts = []
        for n in (2001, 12001):
            out = Path(d) / f"cg.{n}"
            r = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}",
                                "--toggle-collect=sx_sim_run", str(exe), str(n)],
                               capture_output=True, text=True, check=True, env={**os.environ, "LC_ALL": "C"})
            counts.append(int([ln for ln in r.stderr.splitlines() if "Collected" in ln][-1].split(":")[-1]))
        return (counts[1] - counts[0]) / 10000
