"""Build hook that pyproject.toml cannot express: the cffi extension.

``cffi_modules``: the C core (``csrc/sx_*.c``) and its cffi glue are compiled
into ``satexp._sx`` by the build backend (``src/satexp/engines/_build_ffi.py``
exposes the ``ffi`` object), so ``pip install .`` needs no ``make``.  The
experiment specs ship inside the package as ``satexp/experiments/specs/*.toml``
(package data, pyproject.toml).
"""

from __future__ import annotations

from setuptools import setup

setup(cffi_modules=["src/satexp/engines/_build_ffi.py:ffi"])
