"""Temporary shim: the Makefile runs ``python src/satexp/_build_ffi.py``.

The build script now lives in :mod:`satexp.engines._build_ffi`; this file runs
it as a script (or re-exports :func:`build` when imported).  To be deleted once
the Makefile points at the new path.
"""

from __future__ import annotations

import runpy
from pathlib import Path

_SCRIPT = Path(__file__).resolve().parent / "engines" / "_build_ffi.py"

if __name__ == "__main__":
    runpy.run_path(str(_SCRIPT), run_name="__main__")
else:
    from satexp.engines._build_ffi import build  # noqa: F401
