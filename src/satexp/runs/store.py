"""Storing runs: the run directory ``runs/<run-id>/`` and reading it back.

:func:`store` writes ``spec.json``, ``weights.npz``, ``signals.npz``,
``metrics.json``, ``env.json`` and (unless ``record=False``) ``<run-id>.rrd``
(through :mod:`satexp.recording`, imported only then: rerun is slow to
import).  :func:`find_run`, :func:`load_signals` and :func:`load_results`
read a stored run back.
"""

from __future__ import annotations

import os
import shlex
import time
import zipfile
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..core.params import Params
from ..core.result import SimResult
from ..errors import RunNotFound, SatexpError
from ..experiments.metrics import jsonable
from . import envinfo
from .compute import RunOutput
from .durable import StorageError, fsync_dir, os_error, read_json_file, write_json, write_npz
from .request import RunRequest

ENV_RUNS_DIR = "SATEXP_RUNS_DIR"
SPEC_FILE = "spec.json"
SIGNALS_FILE = "signals.npz"
WEIGHTS_FILE = "weights.npz"
METRICS_FILE = "metrics.json"
ENV_FILE = "env.json"


def new_run_id(experiment: str, seed: int | str) -> str:
    """``<experiment>-s<seed>-<YYYYmmdd-HHMMSS>-<6 hex>`` (unique across processes)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return f"{experiment}-s{seed}-{stamp}-{os.urandom(3).hex()}"


def allocate(runs_dir: Path, experiment: str, seed: int | str) -> tuple[str, Path]:
    """Create a fresh run directory; returns (run_id, path).

    Raises
    ------
    StorageError
        The runs directory cannot be created or written (one line).
    """
    try:
        runs_dir.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise StorageError(f"--runs-dir {runs_dir}: exists and is not a directory") from None
    except OSError as e:
        raise os_error(runs_dir, e, "creating") from None
    while True:
        rid = new_run_id(experiment, seed)
        d = runs_dir / rid
        try:
            d.mkdir()
        except FileExistsError:  # pragma: no cover - 1 in 16M within one second
            continue
        except OSError as e:
            raise os_error(d, e, "creating") from None
        return rid, d


def allocate_named(runs_dir: Path, name: str) -> Path:
    """The run directory of a run with a fixed id (a sweep's run; reused when it is redone)."""
    d = runs_dir / name
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise os_error(d, e, "creating") from None
    return d


def metrics_doc(run_id: str, req: RunRequest, out: RunOutput) -> dict[str, Any]:
    """The ``metrics.json`` document."""
    return {
        "run_id": run_id, "experiment": req.experiment, "seed": req.seed, "engine": req.engine,
        "status": out.status, "message": out.message,
        "cases": {c: {"status": o.result.status, "message": o.result.message,
                      "description": req.descriptions.get(c, ""), "metrics": jsonable(o.metrics)}
                  for c, o in out.cases.items()},
        "missing_cases": [c for c in req.cases if c not in out.cases],
    }


def _write_json(path: Path, doc: Any, sync_dir: bool = True) -> None:
    write_json(path, doc, sync_dir=sync_dir)


def summary_markdown(run_id: str, req: RunRequest, out: RunOutput) -> str:
    """Markdown summary shown in the recording (:func:`satexp.recording.run.run_summary`)."""
    from ..recording.run import run_summary

    return run_summary(run_id, req, out)


def store(run_dir: Path, run_id: str, req: RunRequest, out: RunOutput, started: str,
          record: bool = True, argv: list[str] | None = None,
          extra_spec: dict[str, Any] | None = None, recorder: Any = None) -> dict[str, Any]:
    """Write the run directory.

    Parameters
    ----------
    run_dir : Path
    run_id : str
    req : RunRequest
    out : RunOutput
    started : str
        ISO start time.
    record : bool
        Also write ``<run-id>.rrd`` through :func:`satexp.recording.record_run`.
    argv : list of str, optional
    extra_spec : dict, optional
        Extra keys of ``spec.json`` (a sweep run's ``sweep_id``, ``grid_point``).
    recorder : satexp.runs.recorder.RecorderProcess, optional
        Write the recording in that process (rerun already imported there);
        in-process when absent or gone.

    Returns
    -------
    dict
        The metrics document.

    Notes
    -----
    Every file is written durably (temporary name, fsync, rename), in the
    order spec, weights, signals, metrics, env; the registry row is
    committed after them by the caller.
    """
    rrd = run_dir / f"{run_id}.rrd"
    submitted = False
    if record and out.cases and recorder is not None:  # the recorder writes the .rrd while this writes the rest
        from .recorder import RecorderGone

        try:
            recorder.submit(rrd, run_id, req, out)
            submitted = True
        except RecorderGone:
            pass
    spec = req.spec_dict()
    spec["run_id"] = run_id
    spec.update(extra_spec or {})
    # every file fsynced, the folder once after the last of them (one directory fsync instead of five)
    _write_json(run_dir / SPEC_FILE, spec, sync_dir=False)
    warrs: dict[str, np.ndarray] = {"seed": np.array(str(req.seed))}
    sarrs: dict[str, np.ndarray] = {}
    for c, o in out.cases.items():
        for k, a in o.weights.as_dict().items():
            warrs[f"{c}/{k}"] = a
        for k, a in o.result.weights_final.items():
            warrs[f"{c}/{k}_final"] = np.asarray(a)
        sarrs[f"{c}/t"] = o.result.t
        for k, a in o.result.signals.items():
            sarrs[f"{c}/{k}"] = a
    write_npz(run_dir / WEIGHTS_FILE, cast(dict[str, Any], warrs), sync_dir=False)
    write_npz(run_dir / SIGNALS_FILE, cast(dict[str, Any], sarrs), sync_dir=False)
    doc = metrics_doc(run_id, req, out)
    _write_json(run_dir / METRICS_FILE, doc, sync_dir=False)
    env = envinfo.collect(started, None, out.status, argv)
    env["recording"] = rrd.name if record and out.cases else None  # `show`/`registry check`: missing or not made
    _write_json(run_dir / ENV_FILE, env, sync_dir=False)
    fsync_dir(run_dir)  # the renames are durable before the caller commits the registry row
    if record and out.cases:
        if submitted:
            from .recorder import RecorderGone

            try:
                recorder.wait()  # the registry row is committed only after the file is complete
                return doc
            except RecorderGone:
                pass  # record here instead
        record_to(rrd, run_id, req, out)
    return doc


def record_to(path: Path, run_id: str, req: RunRequest, out: RunOutput) -> None:
    """Write the Rerun recording of a computed run (:func:`satexp.recording.run.record_output`)."""
    from ..recording.run import record_output

    record_output(path, run_id, req, out, envinfo.git_info().get("commit") or "")


def _finish_env(run_dir: Path, finished: str, status: str, wall_s: float | None = None) -> None:
    p = run_dir / ENV_FILE
    try:
        env = read_json_file(p, missing_ok=False)
    except StorageError:
        return
    env["finished"], env["status"] = finished, status
    if wall_s is not None:
        env["wall_s"] = wall_s  # so `registry rebuild` keeps it even without the old registry
    _write_json(p, env)


def runs_dir_default() -> Path:
    """``$SATEXP_RUNS_DIR`` or ``./runs``."""
    return Path(os.environ.get(ENV_RUNS_DIR, "runs"))


def find_run(runs_dir: Path, ref: str) -> Path:
    """The directory of a run given its id, a unique id prefix, ``latest``, or a path.

    Raises
    ------
    RunNotFound
    """
    p = Path(ref)
    if (p / SPEC_FILE).is_file():
        return p
    if (runs_dir / ref / SPEC_FILE).is_file():
        return runs_dir / ref
    cands = sorted(d for d in runs_dir.glob("*") if (d / SPEC_FILE).is_file()) if runs_dir.is_dir() else []
    if ref in ("latest", "last"):
        if not cands:
            raise RunNotFound(f"no runs in {runs_dir}")
        return max(cands, key=lambda d: (d / SPEC_FILE).stat().st_mtime_ns)
    hits = [d for d in cands if d.name.startswith(ref)]
    if len(hits) == 1:
        return hits[0]
    if len(hits) > 1:
        raise RunNotFound(f"run {ref!r} is ambiguous in {runs_dir}: {', '.join(h.name for h in hits[:5])}"
                          + (", ..." if len(hits) > 5 else ""))
    raise RunNotFound(f"no run {ref!r} in {runs_dir} (see `satexp runs --runs-dir {shlex.quote(str(runs_dir))}`)")


def read_json(path: Path) -> dict[str, Any]:
    """Load a JSON file of a run (``{}`` if absent).

    Raises
    ------
    StorageError
        Unreadable or corrupt: one line naming the file and the cause.
    """
    return read_json_file(path)


def load_signals(run_dir: Path) -> dict[str, dict[str, np.ndarray]]:
    """``signals.npz`` as ``{case: {"t": ..., signal: ...}}`` (numpy only)."""
    out: dict[str, dict[str, np.ndarray]] = {}
    path = run_dir / SIGNALS_FILE
    try:
        with np.load(path, allow_pickle=False) as z:
            for k in z.files:
                c, _, s = k.partition("/")
                out.setdefault(c, {})[s] = z[k]
    except FileNotFoundError:
        raise StorageError(f"reading {path}: no such file (the run is incomplete; "
                           "see `satexp registry check`)") from None
    except OSError as e:
        raise os_error(path, e, "reading") from None
    except (ValueError, EOFError, zipfile.BadZipFile) as e:
        raise StorageError(f"reading {path}: corrupt archive ({e})") from None
    return out


RUN_FILES = (SPEC_FILE, WEIGHTS_FILE, SIGNALS_FILE, METRICS_FILE, ENV_FILE)


def verify_run(run_dir: Path) -> list[str]:
    """Check a stored run is complete and readable.

    Every file is present and parses; ``signals.npz`` holds every case that
    ``metrics.json`` lists, and every case of ``spec.json`` is either there or
    listed in ``missing_cases`` (an interrupted run); an ``ok`` run misses none.

    Returns
    -------
    list of str
        One line per problem; empty when the run is complete.
    """
    probs = [f"{f}: missing" for f in RUN_FILES if not (run_dir / f).is_file()]
    if probs:
        return probs
    try:
        spec = read_json(run_dir / SPEC_FILE)
        mets = read_json(run_dir / METRICS_FILE)
        read_json(run_dir / ENV_FILE)
        sig = load_signals(run_dir)
        RunRequest.from_spec_dict(spec, where=str(run_dir / SPEC_FILE))
    except SatexpError as e:
        return [str(e)]
    listed = set(mets.get("cases", {}))
    missing = set(mets.get("missing_cases", []))
    for c in spec.get("cases", {}):
        if c not in sig and c not in missing:
            probs.append(f"{SIGNALS_FILE}: case {c!r} of {SPEC_FILE} is absent")
        if c in missing and mets.get("status") == "ok":
            probs.append(f"{METRICS_FILE}: status ok but case {c!r} missing")
    for c in listed:
        if c not in sig:
            probs.append(f"{SIGNALS_FILE}: case {c!r} of {METRICS_FILE} is absent")
    return probs


def load_results(run_dir: Path) -> tuple[RunRequest, dict[str, tuple[Params, SimResult]]]:
    """A stored run as (request, {case: (Params, SimResult)}) -- e.g. to record it later."""
    req = RunRequest.from_spec_dict(read_json(run_dir / SPEC_FILE), where=str(run_dir / SPEC_FILE))
    mets = read_json(run_dir / METRICS_FILE).get("cases", {})
    sig = load_signals(run_dir)
    cases = {}
    for c, d in sig.items():
        t = d.pop("t")
        m = mets.get(c, {})
        cases[c] = (req.cases[c], SimResult(t=t, signals=d, status=m.get("status", "ok"),
                                            message=m.get("message", ""), engine=req.engine))
    return req, cases
