"""Executing a run: allocate, register, compute, store, register the outcome.

:func:`run` is the orchestration; the calling process is the single writer
of the registry.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SatexpError, StorageError
from . import envinfo
from .compute import RunOutput, compute
from .durable import deferred_interrupts, interruptible, pending_interrupt
from .registry import Registry
from .request import RunRequest
from .store import _finish_env, allocate, metrics_doc, store


@dataclass
class RunSummary:
    """What :func:`run` returns (and the CLI prints)."""

    run_id: str
    run_dir: Path
    status: str
    message: str
    metrics: dict[str, Any]
    wall_s: float


def run(req: RunRequest, runs_dir: Path, record: bool = True, argv: list[str] | None = None,
        on_case: Callable[[str, str], None] | None = None, recorder: Any = None) -> RunSummary:
    """One run: allocate, register, compute, store, register the outcome.

    Parameters
    ----------
    req : RunRequest
    runs_dir : Path
    record : bool
        Write the ``.rrd`` recording.
    argv : list of str, optional
    on_case : callable, optional
        Progress callback of :func:`compute`.
    recorder : satexp.runs.recorder.RecorderProcess, optional
        Where the ``.rrd`` is written (see :func:`satexp.runs.store.store`).

    Returns
    -------
    RunSummary
        Status ``ok``, ``diverged`` or ``interrupted``; a KeyboardInterrupt
        while storing is re-raised after the registry row says
        ``interrupted``.
    """
    from .durable import writer_lock
    from .limits import check_run

    check_run(req.cases.values(), 1, record, runs_dir)  # before any row or folder (one line past the limits)
    Registry(runs_dir).ensure()  # a damaged registry is reported before any run folder is created
    envinfo.prefetch()  # git / compiler / package versions, while the cases compute
    with writer_lock(runs_dir):  # a `registry rebuild` waits for this run (and this run for it)
        return _run(req, runs_dir, record, argv, on_case, recorder)


def _run(req: RunRequest, runs_dir: Path, record: bool, argv: list[str] | None,
         on_case: Callable[[str, str], None] | None, recorder: Any) -> RunSummary:
    t0 = time.perf_counter()
    reg = Registry(runs_dir)
    reg.ensure()  # a damaged registry is reported before any run folder is created
    started = envinfo.now_iso()
    # Signals are held for the whole run except the computation itself, so
    # the row is registered, the files written and the row finished as units.
    with deferred_interrupts():
        run_id, run_dir = allocate(runs_dir, req.experiment, req.seed)
        reg.start(run_id, req.experiment, req.seed, req.engine, run_dir, started, list(req.cases),
                  req.sets, req.spec_dict(), envinfo.git_info())
        status, message, doc = "failed", "", {}
        try:
            try:
                with interruptible():  # Ctrl-C / SIGTERM here: status "interrupted", the cases done kept
                    out = compute(req, on_case)
            except SatexpError as e:
                message = str(e)
                store(run_dir, run_id, req, RunOutput({}, "failed", message), started, record=False, argv=argv)
                raise
            except KeyboardInterrupt:  # on entry, or between cases' bookkeeping
                out = RunOutput({}, "interrupted", "interrupted before the first case")
            except Exception as e:
                message = f"{type(e).__name__}: {e}"
                raise
            status, message = out.status, out.message
            doc = metrics_doc(run_id, req, out)
            try:
                store(run_dir, run_id, req, out, started, record=record, argv=argv, recorder=recorder)
            except Exception as e:
                status = "failed"
                message = (message + "; " if message else "") + f"writing the run failed: {e}"
                raise
            if pending_interrupt() and status != "interrupted":
                status = "interrupted"
                message = (message + "; " if message else "") + "interrupted while writing the run (files completed)"
        finally:
            finished = envinfo.now_iso()
            wall = time.perf_counter() - t0
            try:
                _finish_env(run_dir, finished, status, wall)
            except StorageError:
                pass  # the row below still records the outcome
            try:
                reg.finish(run_id, status, message, finished, wall, doc)
            except StorageError as e:
                if sys.exc_info()[0] is None:
                    raise
                _note(f"(the registry row could not be updated: {e})")
    return RunSummary(run_id, run_dir, status, message, doc, wall)


def _note(text: str) -> None:
    """Append a note to the error being raised (one line, printed by the CLI)."""
    exc = sys.exc_info()[1]
    if isinstance(exc, SatexpError) and exc.args:
        exc.args = (f"{exc.args[0]} {text}",)
