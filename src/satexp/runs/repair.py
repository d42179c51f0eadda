"""``satexp registry check`` and ``satexp registry rebuild``: the registry against the run folders.

The run folders are the source of truth: each ``RUNS_DIR/<run-id>/`` holds
``spec.json``, ``metrics.json`` and ``env.json`` (written durably, the
registry row committed last), and each sweep folder ``RUNS_DIR/<sweep-id>/``
holds ``sweep.json`` and one ``batches/*.json`` file per finished batch.
:func:`rebuild` recreates the registry from them (the old file is kept
aside as ``registry.sqlite.damaged-<stamp>``, never deleted).
"""

from __future__ import annotations

import json

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import SatexpError, StorageError
from .durable import fsync_dir, os_error, read_json_file
from .registry import FILENAME, Registry, live_status
from .store import ENV_FILE, METRICS_FILE, SPEC_FILE, verify_run

SWEEP_FILE = "sweep.json"
BATCH_DIR = "batches"


@dataclass
class CheckReport:
    """What :func:`check` found.

    Attributes
    ----------
    damaged : str or None
        Why the registry file is unusable (then nothing else was compared).
    problems : list of str
        One line per disagreement between registry and folders.
    n_rows, n_folders : int
    """

    damaged: str | None = None
    problems: list[str] = field(default_factory=list)
    n_rows: int = 0
    n_folders: int = 0

    @property
    def ok(self) -> bool:
        """No damage and no problem."""
        return self.damaged is None and not self.problems


def _folders(runs_dir: Path) -> tuple[list[Path], list[Path]]:
    try:
        dirs = sorted(d for d in runs_dir.iterdir() if d.is_dir())
    except FileNotFoundError:
        return [], []
    except OSError as e:
        raise os_error(runs_dir, e, "listing") from None
    runs = [d for d in dirs if (d / SPEC_FILE).is_file() or (d / ENV_FILE).is_file()]
    sweeps = [d for d in dirs if (d / SWEEP_FILE).is_file()]
    return runs, sweeps


def row_from_folder(d: Path) -> dict[str, Any]:
    """A registry row rebuilt from a run folder (status ``crashed`` when the folder is incomplete)."""
    spec = read_json_file(d / SPEC_FILE)
    mets = read_json_file(d / METRICS_FILE)
    env = read_json_file(d / ENV_FILE)
    probs = verify_run(d)
    status = env.get("status") or mets.get("status") or "crashed"
    message = mets.get("message", "")
    if probs and status in ("ok", "diverged", "running"):
        status, message = "crashed", "incomplete run folder: " + "; ".join(probs)
    elif status == "running":
        status = "crashed"
    git = env.get("git") or {}
    return {
        "run_id": d.name, "experiment": spec.get("experiment", "?"), "seed": spec.get("seed", "?"),
        "engine": spec.get("engine", "?"), "status": status, "message": message,
        "cases": ",".join(spec.get("cases", {})), "path": str(d), "started": env.get("started"),
        "finished": env.get("finished"), "wall_s": None, "git_commit": git.get("commit"),
        "git_dirty": git.get("dirty"), "sets": spec.get("sets", []), "spec": spec, "metrics": mets,
        "host": env.get("host"), "pid": env.get("pid"), "sweep_id": spec.get("sweep_id"),
    }


def sweep_rows(d: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """A sweep folder: its ``sweep.json`` and every run row of its batch files (last write wins)."""
    sw = read_json_file(d / SWEEP_FILE, missing_ok=False)
    rows: dict[str, dict[str, Any]] = {}
    bd = d / BATCH_DIR
    files = sorted(bd.glob("*.json"), key=lambda f: f.stat().st_mtime_ns) if bd.is_dir() else []
    for f in files:
        for r in read_json_file(f, missing_ok=False).get("rows", []):
            if "spec" not in r and isinstance(r.get("spec_json"), str):
                r["spec"] = json.loads(r["spec_json"])
            rows[r["run_id"]] = r
    return sw, list(rows.values())


def check(runs_dir: Path) -> CheckReport:
    """Compare the registry with the run folders.

    Returns
    -------
    CheckReport
    """
    reg = Registry(runs_dir)
    rep = CheckReport()
    run_dirs, sweep_dirs = _folders(runs_dir)
    rep.n_folders = len(run_dirs)
    rep.damaged = reg.diagnose()
    if rep.damaged is None and not reg.path.exists():
        return rep
    if rep.damaged is None:
        try:
            rows = {r["run_id"]: r for r in reg.query()}
        except SatexpError as e:
            rep.damaged = str(e)
            return rep
    else:
        return rep
    rep.n_rows = len(rows)
    for d in run_dirs:
        r = rows.get(d.name)
        if r is None:
            rep.problems.append(f"{d.name}: folder without a registry row")
            continue
        probs = verify_run(d)
        status = r["status"]
        if probs and status in ("ok", "diverged"):
            rep.problems.append(f"{d.name}: registry says {status} but the folder is incomplete: {'; '.join(probs)}")
        try:
            env_status = read_json_file(d / ENV_FILE).get("status")
        except StorageError as e:
            rep.problems.append(f"{d.name}: {e}")
            continue
        if env_status and env_status != status and r["status"] not in ("running",):
            rep.problems.append(f"{d.name}: registry says {status}, env.json says {env_status}")
    for d in sweep_dirs:
        try:
            sw, srows = sweep_rows(d)
        except (StorageError, KeyError) as e:
            rep.problems.append(f"{d.name}: unreadable sweep folder ({e})")
            continue
        for sr in srows:
            if sr["run_id"] not in rows:
                rep.problems.append(f"{sr['run_id']}: in {d.name}/{BATCH_DIR} but not in the registry")
    folder_ids = {d.name for d in run_dirs}
    for rid, r in rows.items():
        if r.get("path") and rid not in folder_ids and not r.get("sweep_id"):
            rep.problems.append(f"{rid}: registry row without its folder {r['path']}")
        if r["status"] == "crashed":
            rep.problems.append(f"{rid}: crashed (status running, {r.get('note') or 'process gone'})")
    for s in reg.sweeps():
        if s["status"] == "crashed":
            rep.problems.append(f"sweep {s['sweep_id']}: crashed (resume it: `satexp sweep --resume {s['sweep_id']}`)")
    return rep


def rebuild(runs_dir: Path) -> tuple[int, int, Path | None]:
    """Recreate the registry from the run and sweep folders.

    The previous file (damaged or not) is renamed ``registry.sqlite.old-<stamp>``.

    Returns
    -------
    (int, int, Path or None)
        Runs registered, sweeps registered, where the old file went.

    Raises
    ------
    StorageError
    """
    if not runs_dir.is_dir():
        raise StorageError(f"--runs-dir {runs_dir}: no such directory")
    path = runs_dir / FILENAME
    old: Path | None = None
    stamp = time.strftime("%Y%m%d-%H%M%S")
    try:
        if path.exists():
            old = path.with_name(f"{FILENAME}.old-{stamp}")
            os.replace(path, old)
        for suffix in ("-wal", "-shm"):
            side = Path(f"{path}{suffix}")
            if side.exists():
                os.replace(side, Path(f"{old or path}{suffix}.old-{stamp}" if old is None else f"{old}{suffix}"))
        fsync_dir(runs_dir)
    except OSError as e:
        raise os_error(path, e, "moving aside") from None
    run_dirs, sweep_dirs = _folders(runs_dir)
    reg = Registry(runs_dir)
    Registry._create(path)
    rows = [row_from_folder(d) for d in run_dirs]
    n_sweeps = 0
    have = {r["run_id"] for r in rows}
    for d in sweep_dirs:
        sw, srows = sweep_rows(d)
        rows += [r for r in srows if r["run_id"] not in have]
        done = sum(1 for r in srows if r["status"] in ("ok", "diverged", "failed"))
        status = "complete" if done >= sw.get("n_runs", 0) else "interrupted"
        reg.upsert_sweep(sw["sweep_id"], sw["experiment"], sw["def_hash"], sw, sw.get("n_runs", 0), status,
                         sw.get("created", ""), message="rebuilt from its folder", host="", pid=0)
        n_sweeps += 1
    reg.insert_rows(rows)
    return len(rows), n_sweeps, old


__all__ = ["BATCH_DIR", "SWEEP_FILE", "CheckReport", "check", "live_status", "rebuild", "row_from_folder",
           "sweep_rows"]
