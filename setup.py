"""Build hook that pyproject.toml cannot express: the cffi extension.

``cffi_modules``: the C core (``csrc/sx_*.c``) and its cffi glue are compiled
into ``satexp._sx`` by the build backend (``src/satexp/engines/_build_ffi.py``
exposes the ``ffi`` object), so ``pip install .`` needs no ``make``.  The
experiment specs ship inside the package as ``satexp/experiments/specs/*.toml``
(package data, pyproject.toml).

``build_py`` also copies the C core's sources (``csrc/satexp.h``,
``csrc/sx_*.[ch]``) and the real-time loop (``examples/realtime/sx_rt.c``)
into ``satexp/_csrc/``: ``satexp fmu`` and ``satexp rt`` compile them on the
spot, also from an installed wheel (docs/fmu.md).
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py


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


setup(cffi_modules=["src/satexp/engines/_build_ffi.py:ffi"], cmdclass={"build_py": build_py_with_csrc})
