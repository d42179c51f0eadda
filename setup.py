"""Build hooks that pyproject.toml cannot express: the cffi extension and the experiment specs.

* ``cffi_modules``: the C core (``csrc/sx_*.c``) and its cffi glue are compiled
  into ``satexp._sx`` by the build backend (``src/satexp/engines/_build_ffi.py``
  exposes the ``ffi`` object), so ``pip install .`` needs no ``make``;
* the experiment specs ship inside the package as
  ``satexp/experiments/specs/*.toml`` (package data, see pyproject.toml).  While
  a checkout still keeps them in the top-level ``experiments/`` folder, they
  are copied into the built package next to the ``satexp.experiments`` modules
  (where its discovery looks), so an installed satexp finds them from any
  directory.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent


class BuildPy(build_py):
    """``build_py`` that also ships a top-level ``experiments/*.toml`` (transitional layout)."""

    def run(self) -> None:
        super().run()
        packaged = list((ROOT / "src" / "satexp" / "experiments" / "specs").glob("*.toml"))
        legacy = sorted((ROOT / "experiments").glob("*.toml"))
        if packaged or not legacy or self.editable_mode:
            return
        dest = Path(self.build_lib) / "satexp" / "experiments"
        dest.mkdir(parents=True, exist_ok=True)
        for f in legacy:
            shutil.copy2(f, dest / f.name)


setup(
    cffi_modules=["src/satexp/engines/_build_ffi.py:ffi"],
    cmdclass={"build_py": BuildPy},
)
