"""Build hook that pyproject.toml cannot express: the cffi extension.

``cffi_modules``: the C core (``csrc/sx_*.c``) and its cffi glue are compiled
into ``satexp._sx`` by the build backend (``src/satexp/engines/_build_ffi.py``
exposes the ``ffi`` object), so ``pip install .`` needs no ``make``.

The experiment specs live in the top-level ``experiments/`` of the checkout;
setuptools maps that folder into the package as ``satexp.experiments.specs``
(package data ``*.toml``, pyproject.toml), so the wheel carries them as
``satexp/experiments/specs/*.toml`` and ``satexp list`` works from any directory.

``build_py`` also copies the C core's sources (``csrc/satexp.h``,
``csrc/sx_*.[ch]``) and the real-time loop (``examples/realtime/sx_rt.c``)
into ``satexp/_csrc/``: ``satexp fmu`` and ``satexp rt`` compile them on the
spot, also from an installed wheel (docs/fmu.md).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

# `make install` builds the extension once (`make binding`) and then installs
# the package editable with SATEXP_PREBUILT=1: no second build of the core.
PREBUILT = os.environ.get("SATEXP_PREBUILT") == "1"


class build_py_with_csrc(build_py):  # noqa: N801 - setuptools command naming
    """build_py, plus the C sources the FMU and real-time builds need, in ``satexp/_csrc``."""

    def run(self) -> None:
        super().run()
        root = Path(__file__).resolve().parent
        dest = Path(self.build_lib) / "satexp" / "_csrc"
        (dest / "realtime").mkdir(parents=True, exist_ok=True)
        for f in [root / "csrc" / "satexp.h", *sorted((root / "csrc").glob("sx_*.[ch]"))]:
            shutil.copy2(f, dest / f.name)
        shutil.copy2(root / "examples" / "realtime" / "sx_rt.c", dest / "realtime" / "sx_rt.c")


setup(
    cffi_modules=[] if PREBUILT else ["src/satexp/engines/_build_ffi.py:ffi"],
    packages=find_packages("src") + ["satexp.experiments.specs"],
    package_dir={"": "src", "satexp.experiments.specs": "experiments"},
    cmdclass={"build_py": build_py_with_csrc},
)
