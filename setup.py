"""Build hook that pyproject.toml cannot express: the cffi extension.

``cffi_modules``: the C core (``csrc/sx_*.c``) and its cffi glue are compiled
into ``satexp._sx`` by the build backend (``src/satexp/engines/_build_ffi.py``
exposes the ``ffi`` object), so ``pip install .`` needs no ``make``.

The experiment specs live in the top-level ``experiments/`` of the checkout;
setuptools maps that folder into the package as ``satexp.experiments.specs``
(package data ``*.toml``, pyproject.toml), so the wheel carries them as
``satexp/experiments/specs/*.toml`` and ``satexp list`` works from any directory.
"""

from __future__ import annotations

import os

from setuptools import find_packages, setup

# `make install` builds the extension once (`make binding`) and then installs
# the package editable with SATEXP_PREBUILT=1: no second build of the core.
PREBUILT = os.environ.get("SATEXP_PREBUILT") == "1"

setup(
    cffi_modules=[] if PREBUILT else ["src/satexp/engines/_build_ffi.py:ffi"],
    packages=find_packages("src") + ["satexp.experiments.specs"],
    package_dir={"": "src", "satexp.experiments.specs": "experiments"},
)
