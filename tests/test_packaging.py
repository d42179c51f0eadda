"""The package installs without the checkout: a wheel built by the build backend
(C core compiled by cffi_modules, no ``make``) works in a fresh venv from any directory.

Slow (a C build and a venv, about 15 s) but not skipped: CI runs it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ("pendulum", "twolink", "flexible_sine", "flexible_accel")

pytestmark = pytest.mark.slow


def _copy_tree(dest: Path) -> None:
    """The files a fresh clone would have (tracked + untracked-not-ignored), without build outputs."""
    try:
        out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, check=True,
                             capture_output=True).stdout
        files = [f for f in out.decode().split("\0") if f]
    except (OSError, subprocess.CalledProcessError):  # not a git checkout: everything but outputs
        files = [str(p.relative_to(ROOT)) for p in ROOT.rglob("*") if p.is_file()
                 and not {"build", "runs", ".git", "__pycache__"} & set(p.relative_to(ROOT).parts)
                 and p.suffix not in (".so", ".o", ".rrd")]
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "SATEXP_EXPERIMENTS", "SATEXP_RUNS_DIR", "VIRTUAL_ENV")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


def _run(argv: list[str], cwd: Path, env: dict[str, str], timeout: float = 120) -> subprocess.CompletedProcess:
    r = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    assert r.returncode == 0, f"{' '.join(argv)} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


def test_wheel_installs_and_runs_outside_the_checkout(tmp_path):
    src = tmp_path / "src"
    _copy_tree(src)
    assert not list(src.rglob("*.so")), "the copy must not carry a prebuilt extension"
    env = _clean_env()
    whl_dir = tmp_path / "wheels"
    # the installed build tools (setuptools, cffi, wheel); no network, no make
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(whl_dir), "."],
         cwd=src, env=env, timeout=180)
    (whl,) = whl_dir.glob("satexp-*.whl")
    names = zipfile.ZipFile(whl).namelist()
    assert [n for n in names if n.startswith("satexp/_sx") and n.endswith(".so")], names
    assert sum(n.endswith(".toml") and n.startswith("satexp/experiments/") for n in names) >= len(EXPERIMENTS)
    assert "satexp/report/templates/report.md.j2" in names, "the report templates are package data"

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], cwd=tmp_path, env=env)
    py = venv / "bin" / "python"
    exe = venv / "bin" / "satexp"
    _run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(whl)], cwd=tmp_path, env=env)

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    r = _run([str(py), "-c", "import satexp, satexp._sx, satexp.engines as e; "
                             "print(satexp.__file__); print(e.available())"], cwd=elsewhere, env=env)
    where, available = r.stdout.split()
    assert Path(where).resolve().is_relative_to(venv.resolve()), f"satexp imported from {where}, not the venv"
    assert available == "True"

    r = _run([str(exe), "list"], cwd=elsewhere, env=env)
    for name in EXPERIMENTS:
        assert name in r.stdout, f"`satexp list` does not list {name}:\n{r.stdout}"
    r = _run([str(exe), "run", "pendulum", "--no-record"], cwd=elsewhere, env=env)
    assert "pendulum seed" in r.stdout and ": ok ->" in r.stdout, r.stdout
    assert "e1_rms" in r.stdout
    run_dirs = list((elsewhere / "runs").iterdir())
    assert any((d / "signals.npz").is_file() for d in run_dirs), run_dirs
    # the FMU and the real-time loop build from the wheel's copy of the C sources (satexp/_csrc)
    assert "satexp/_csrc/satexp.h" in names and "satexp/_csrc/realtime/sx_rt.c" in names, names
    assert "satexp/fmu/sx_fmi2.c" in names and "satexp/fmu/sx_fmu_model.h" in names, names
    r = _run([str(exe), "fmu", "pendulum", "--case", "nn", "-o", "p.fmu"], cwd=elsewhere, env=env)
    r = _run([str(py), "-c", "from fmpy.validation import validate_fmu; import fmpy; "
                             "assert validate_fmu('p.fmu') == []; "
                             "r = fmpy.simulate_fmu('p.fmu', output_interval=0.001, stop_time=1.0, output=['tau']); "
                             "print(len(r))"], cwd=elsewhere, env=env)
    assert r.stdout.split() == ["1001"], r.stdout
