"""Running experiments: spec + seed -> signals + metrics -> a run directory + a registry row.

* :mod:`~satexp.runs.request` -- :class:`RunRequest`, :func:`make_request`, seed parsing;
* :mod:`~satexp.runs.compute` -- :func:`compute`, **pure**: request -> :class:`RunOutput`;
* :mod:`~satexp.runs.store` -- the run directory ``runs/<run-id>/`` (:func:`store`,
  :func:`find_run`, :func:`load_results`, ...);
* :mod:`~satexp.runs.execute` -- :func:`run`, the orchestration: allocate the run,
  registry row ``running``, compute, store, registry row final status;
* :mod:`~satexp.runs.rerun` -- :func:`rerun`: recompute a stored run and compare;
* :mod:`~satexp.runs.registry` -- the SQLite registry of runs;
* :mod:`~satexp.runs.envinfo` -- ``env.json``.

Note that the functions :func:`compute`, :func:`store` and :func:`rerun`
re-exported here shadow the submodules of the same name as attributes of this
package; import from the submodule (``from satexp.runs.compute import ...``)
to reach the module itself.
"""

from __future__ import annotations

from .compute import CaseOutput, RunOutput, compute, simulate_case
from .execute import RunSummary, run
from .registry import Registry
from .request import RunRequest, make_request, parse_seed, parse_seed_range
from .rerun import RerunReport, compare_signals, rerun
from .store import (
    ENV_FILE,
    ENV_RUNS_DIR,
    METRICS_FILE,
    SIGNALS_FILE,
    SPEC_FILE,
    WEIGHTS_FILE,
    allocate,
    find_run,
    load_results,
    load_signals,
    metrics_doc,
    new_run_id,
    read_json,
    record_to,
    runs_dir_default,
    store,
    summary_markdown,
)

__all__ = [
    "ENV_FILE", "ENV_RUNS_DIR", "METRICS_FILE", "SIGNALS_FILE", "SPEC_FILE", "WEIGHTS_FILE",
    "CaseOutput", "Registry", "RerunReport", "RunOutput", "RunRequest", "RunSummary",
    "allocate", "compare_signals", "compute", "find_run", "load_results", "load_signals", "make_request",
    "metrics_doc", "new_run_id", "parse_seed", "parse_seed_range", "read_json", "record_to", "rerun", "run",
    "runs_dir_default", "simulate_case", "store", "summary_markdown",
]
