"""Rerun recordings of runs: write, lay out, read back, export.

* :mod:`~satexp.recording.record` -- write one run as one ``.rrd`` and open it
  (:func:`record_run`, :class:`RunRecorder`, :func:`view`, ...);
* :mod:`~satexp.recording.blueprint` -- the layout and the default views;
* :mod:`~satexp.recording.read` -- read a ``.rrd`` back;
* :mod:`~satexp.recording.export` -- ``signals.npz`` to CSV / Parquet (no rerun).

The names of :mod:`~satexp.recording.record` are re-exported here, loaded on
first access (PEP 562): importing this package alone, or
:mod:`satexp.recording.export`, does not import rerun; ``from satexp.recording
import record_run`` does, as ``satexp.recording`` did before it became a package.
"""

from __future__ import annotations

import importlib
from typing import Any

_FROM_RECORD = (
    "APPLICATION_ID", "CHUNK_ROWS", "RecordingError", "RunRecorder", "layout_entry",
    "record_run", "summary_markdown", "time_ns", "view", "viewer_command", "live", "spawn_viewer",
    "check_url", "grpc_url", "record_comparison", "has_display", "SPAWNED",
)

__all__ = list(_FROM_RECORD)


def __getattr__(name: str) -> Any:
    if name in _FROM_RECORD:
        value = getattr(importlib.import_module(".record", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_FROM_RECORD))
