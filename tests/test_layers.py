"""The import graph of satexp: one-way layers and no circles (import-linter, contracts in .importlinter).

cli > api > runs > recording > experiments > engines > core > blocks > errors > _version:
a module may import from its own layer or below, never above, and no two
sibling modules (at any depth) import each other, directly or round about.
The contracts are first shown to fail on a planted upward import and a
planted circle, so a pass means something.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _lint(src: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    exe = shutil.which("lint-imports")
    argv = [exe] if exe else [sys.executable, "-c", "from importlinter.cli import lint_imports_command as c; c()"]
    return subprocess.run([*argv, "--config", str(ROOT / ".importlinter"), "--no-cache"], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300, check=False)


def _copy_package(dest: Path) -> Path:
    shutil.copytree(ROOT / "src" / "satexp", dest / "satexp",
                    ignore=shutil.ignore_patterns("*.so", "__pycache__", "*.c", "*.o"))
    return dest


def test_layers_and_no_circles_hold() -> None:
    r = _lint(ROOT / "src")
    assert r.returncode == 0, r.stdout[-4000:] + r.stderr[-2000:]
    assert "2 kept, 0 broken" in r.stdout


def test_an_upward_import_and_a_circle_are_caught(tmp_path: Path) -> None:
    src = _copy_package(tmp_path)
    result = src / "satexp" / "core" / "result.py"
    result.write_text(result.read_text() + "\nfrom ..runs import store  # planted: core reaching up into runs\n")
    base, lin = src / "satexp" / "blocks" / "_base.py", src / "satexp" / "blocks" / "linalg.py"
    base.write_text(base.read_text() + "\nfrom . import linalg  # planted circle\n")
    lin.write_text(lin.read_text() + "\nfrom . import _base  # planted circle\n")
    r = _lint(src)
    assert r.returncode != 0
    assert "satexp.core is not allowed to import satexp.runs" in r.stdout, r.stdout[-3000:]
    assert "No cycles are allowed in satexp.blocks" in r.stdout, r.stdout[-3000:]
