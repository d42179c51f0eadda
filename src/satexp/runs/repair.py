"""``satexp registry check`` and ``satexp registry rebuild``: the registry against the run folders.

The run folders are the source of truth: each ``RUNS_DIR/<run-id>/`` holds
``spec.json``, ``metrics.json`` and ``env.json`` (written durably, the
registry row committed last), and each sweep folder ``RUNS_DIR/<sweep-id>/``
holds ``sweep.json`` and one ``batches/*.json`` file per finished batch.
:func:`rebuild` recreates the registry from them and from every readable row
of the old registry, beside the old file, and swaps it in atomically only
once it is complete and checked (the old file is kept under a new
``registry.sqlite.old-<stamp>-<pid>`` name, never deleted or overwritten).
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
    in_flight : int
        Runs being written by a live run or sweep (not problems).
    """

    damaged: str | None = None
    problems: list[str] = field(default_factory=list)
    n_rows: int = 0
    n_folders: int = 0
    in_flight: int = 0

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
        "finished": env.get("finished"), "wall_s": env.get("wall_s"), "git_commit": git.get("commit"),
        "git_dirty": git.get("dirty"), "sets": spec.get("sets", []), "spec": spec, "metrics": mets,
        "host": env.get("host"), "pid": env.get("pid"), "pid_start": env.get("pid_start"),
        "sweep_id": spec.get("sweep_id"),
    }


def sweep_rows(d: Path, tolerant: bool = False) -> Any:
    """A sweep folder: its ``sweep.json`` and every run row of its batch files (last write wins).

    Parameters
    ----------
    d : Path
    tolerant : bool
        Skip unreadable batch files (and rows) instead of raising; then a
        third item lists them, one line each.

    Returns
    -------
    (dict, list of dict) or (dict, list of dict, list of str)
    """
    sw = read_json_file(d / SWEEP_FILE, missing_ok=False)
    rows: dict[str, dict[str, Any]] = {}
    bad: list[str] = []
    bd = d / BATCH_DIR
    files = sorted(bd.glob("*.json"), key=lambda f: (f.stat().st_mtime_ns, f.name)) if bd.is_dir() else []
    for f in files:
        try:
            doc = read_json_file(f, missing_ok=False)
            batch = doc.get("rows", [])
            if not isinstance(batch, list):
                raise StorageError(f"reading {f}: 'rows' is not a list")
            for r in batch:
                if not isinstance(r, dict) or not isinstance(r.get("run_id"), str):
                    raise StorageError(f"reading {f}: a row without a run_id")
                if "spec" not in r and isinstance(r.get("spec_json"), str):
                    try:
                        r["spec"] = json.loads(r["spec_json"])
                    except ValueError as e:
                        raise StorageError(f"reading {f}: row {r['run_id']}: corrupt spec_json ({e})") from None
                rows[r["run_id"]] = r
        except StorageError as e:
            if not tolerant:
                raise
            bad.append(str(e))
    return (sw, list(rows.values()), bad) if tolerant else (sw, list(rows.values()))


def rrd_problem(path: Path) -> str | None:
    """Why a ``.rrd`` file is not a complete Rerun recording, or ``None``.

    A structural walk of the file (no rerun import): the ``RRF2`` header,
    then message headers (kind, length) up to the end message and the
    ``RRF2FOOT`` footer.  Catches empty, truncated and garbage files.
    """
    import struct

    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(12)
            if len(head) < 12 or head[:4] != b"RRF2":
                return "not a Rerun recording (bad header)"
            off = 12
            while True:
                if off + 16 > size:
                    return f"truncated at byte {off} of {size} (no end message)"
                f.seek(off)
                kind, n = struct.unpack("<QQ", f.read(16))
                if kind == 0:  # the end message; a footer follows
                    f.seek(max(0, size - 12))
                    if f.read(8) != b"RRF2FOOT":
                        return "truncated footer"
                    return None
                if kind not in (1, 2, 3):
                    return f"corrupt message header at byte {off}"
                off += 16 + n
                if off > size:
                    return f"truncated at byte {size} (a message runs to byte {off})"
    except OSError as e:
        return str(os_error(path, e, "reading"))


def _recording_expected(env: dict[str, Any]) -> bool | None:
    """Whether the run wrote a recording: ``env.json``'s ``recording``, else its command line; None if unknown."""
    if "recording" in env:
        return bool(env["recording"])
    argv = env.get("argv")
    if isinstance(argv, list) and argv:
        return "--no-record" not in argv and "run" in argv
    return None


def recording_state(d: Path) -> tuple[str, str]:
    """(``ok`` | ``none`` | ``missing`` | ``corrupt``, detail) of a run folder's ``.rrd``."""
    rrd = d / f"{d.name}.rrd"
    if rrd.is_file():
        why = rrd_problem(rrd)
        return ("corrupt", why) if why else ("ok", "")
    try:
        env = read_json_file(d / ENV_FILE)
    except StorageError:
        env = {}
    if _recording_expected(env):
        return "missing", f"{rrd.name} was written but is gone (deleted?)"
    return "none", ""


def writers_active(runs_dir: Path) -> bool:
    """Whether a run, sweep or rebuild holds the runs directory's lock (see :func:`satexp.runs.durable.writer_lock`)."""
    import fcntl

    from .durable import LOCK_FILE

    try:
        fd = os.open(runs_dir / LOCK_FILE, os.O_RDONLY)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:  # pragma: no cover
        return False
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return False
    finally:
        os.close(fd)


IN_FLIGHT_S = 120.0  # a folder without its row, younger than this while a writer is active, is in flight


def check(runs_dir: Path) -> CheckReport:
    """Compare the registry with the run folders.

    Runs and sweeps still being written (a live ``running`` sweep, a run
    whose folder is younger than :data:`IN_FLIGHT_S` while a writer holds
    the lock) are counted in :attr:`CheckReport.in_flight`, not reported as
    problems.  A recording that is corrupt, or was written and is gone, is a
    problem.

    Returns
    -------
    CheckReport
    """
    from .registry import check_runs_dir

    check_runs_dir(runs_dir)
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
            live_sweeps = {s["sweep_id"] for s in reg.sweeps() if s["status"] == "running"}
        except SatexpError as e:
            rep.damaged = str(e)
            return rep
    else:
        return rep
    rep.problems += reg.bad_rows
    bad_ids = set(reg.bad_ids)
    rep.n_rows = len(rows) + len(bad_ids)
    active = writers_active(runs_dir)
    now = time.time()
    in_flight: set[str] = set()

    def flying(name: str, d: Path | None = None) -> bool:
        if any(name.startswith(sid + "-") or name == sid for sid in live_sweeps):
            return True
        if active and d is not None:
            try:
                return now - d.stat().st_mtime < IN_FLIGHT_S
            except OSError:
                return False
        return False

    for d in run_dirs:
        r = rows.get(d.name)
        if r is None:
            if d.name in bad_ids:
                continue
            if flying(d.name, d):
                in_flight.add(d.name)
                continue
            rep.problems.append(f"{d.name}: folder without a registry row")
            continue
        status = r["status"]
        if status == "running":  # live: still being written
            in_flight.add(d.name)
            continue
        probs = verify_run(d)
        if probs and status in ("ok", "diverged"):
            rep.problems.append(f"{d.name}: registry says {status} but the folder is incomplete: {'; '.join(probs)}")
        try:
            env_status = read_json_file(d / ENV_FILE).get("status")
        except StorageError as e:
            rep.problems.append(f"{d.name}: {e}")
            continue
        if env_status and env_status != status and status != "crashed":
            rep.problems.append(f"{d.name}: registry says {status}, env.json says {env_status}")
        if status in ("ok", "diverged", "interrupted"):
            state, why = recording_state(d)
            if state == "corrupt":
                rep.problems.append(f"{d.name}: recording {d.name}.rrd is corrupt ({why}); "
                                    f"`satexp view {d.name} --save {d / (d.name + '.rrd')}` rewrites it")
            elif state == "missing":
                rep.problems.append(f"{d.name}: recording missing: {why}; `satexp view {d.name}` rewrites it "
                                    "from signals.npz")
    for d in sweep_dirs:
        try:
            sw, srows, bad = sweep_rows(d, tolerant=True)
        except (StorageError, KeyError) as e:
            rep.problems.append(f"{d.name}: unreadable sweep folder ({e})")
            continue
        rep.problems += bad
        live = d.name in live_sweeps
        for sr in srows:
            if sr["run_id"] not in rows and sr["run_id"] not in bad_ids:
                if live:
                    in_flight.add(sr["run_id"])
                else:
                    rep.problems.append(f"{sr['run_id']}: in {d.name}/{BATCH_DIR} but not in the registry")
    folder_ids = {d.name for d in run_dirs}
    for rid, r in rows.items():
        if r.get("path") and rid not in folder_ids and not r.get("sweep_id"):
            rep.problems.append(f"{rid}: registry row without its folder {r['path']}")
        if r["status"] == "crashed":
            rep.problems.append(f"{rid}: crashed (status running, {r.get('note') or 'process gone'})")
    for s_ in reg.sweeps():
        if s_["status"] == "crashed":
            rep.problems.append(f"sweep {s_['sweep_id']}: crashed (resume it: "
                                f"`satexp sweep --resume {s_['sweep_id']}`)")
    rep.in_flight = len(in_flight)
    return rep


@dataclass
class RebuildResult:
    """What :func:`rebuild` did.

    Attributes
    ----------
    n_runs, n_sweeps : int
        Rows of the new registry.
    backup : Path or None
        Where the previous file is kept (a new, never reused name).
    notes : list of str
        One line per thing the user should know (a corrupt batch file, an
        unreadable folder, rows kept from the old registry).
    """

    n_runs: int
    n_sweeps: int
    backup: Path | None
    notes: list[str] = field(default_factory=list)


REBUILD_WAIT_S = 10.0
_KEEP = ("started", "finished", "wall_s", "git_commit", "git_dirty", "host", "pid", "pid_start", "message")


def _old_rows(path: Path, notes: list[str]) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]]]:
    """Every row of the old registry that can be read (runs, sweeps), each as its columns."""
    runs: dict[str, dict[str, Any]] = {}
    sweeps: dict[str, dict[str, Any]] = {}
    if not path.is_file() or Registry(path.parent).diagnose() is not None:
        return runs, sweeps
    import sqlite3

    try:
        con = sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=30)
    except sqlite3.Error as e:
        notes.append(f"the old registry could not be opened ({e}): rows rebuilt from the folders only")
        return runs, sweeps
    try:
        con.row_factory = sqlite3.Row
        for table, out, key in (("runs", runs, "run_id"), ("sweeps", sweeps, "sweep_id")):
            try:
                for r in con.execute(f"SELECT * FROM {table}"):
                    d = dict(r)
                    if isinstance(d.get(key), str):
                        out[d[key]] = d
            except sqlite3.Error as e:
                notes.append(f"the old registry's {table} table could not be read completely ({e}); "
                             f"{len(out)} of its rows read")
    finally:
        con.close()
    return runs, sweeps


def _json_or(text: Any, default: Any) -> Any:
    try:
        v = json.loads(text) if isinstance(text, str) else default
    except ValueError:
        return default
    return v if isinstance(v, type(default)) else default


def _from_old(r: dict[str, Any]) -> dict[str, Any]:
    """A row of the old registry, verbatim, in the form :func:`_insert` takes (vals from its JSON)."""
    d = dict(r)
    d["spec"] = _json_or(r.get("spec_json"), {})
    d["metrics"] = _json_or(r.get("metrics_json"), {})
    return d


def _merge(new: dict[str, Any], old: dict[str, Any] | None) -> dict[str, Any]:
    """A row rebuilt from its folder, keeping every field of the old row (``wall_s``, PID, spec text, ...).

    The folder decides the status (and then the message, when they differ);
    every other column the old row holds is kept as it was, its JSON texts
    only when they parse.
    """
    if not old:
        return new
    for k, v in old.items():
        if v is None or k in ("status", "message"):
            continue
        if k in ("spec_json", "metrics_json", "sets"):
            try:
                json.loads(v)
            except (TypeError, ValueError):
                continue
        new[k] = v
    if old.get("status") == new.get("status") and old.get("message") is not None:
        new["message"] = old["message"]
    return new


def _unique_backup(path: Path, stamp: str) -> Path:
    base = f"{path.name}.old-{stamp}-{os.getpid()}"
    for i in range(1000):
        cand = path.with_name(base if i == 0 else f"{base}-{i}")
        if not cand.exists() and not Path(f"{cand}-wal").exists():
            return cand
    raise StorageError(f"{path}: no free backup name {base}-N")  # pragma: no cover


def _link_or_copy(src: Path, dst: Path) -> None:
    """``dst`` as a new name of ``src`` (a hard link; a copy where links are not supported); never overwrites."""
    try:
        os.link(src, dst)
    except FileExistsError:
        raise
    except OSError:
        import shutil

        with open(src, "rb") as fi, open(dst, "xb") as fo:
            shutil.copyfileobj(fi, fo)
            fo.flush()
            os.fsync(fo.fileno())


def _build(tmp: Path, rows: list[dict[str, Any]], sweeps: list[dict[str, Any]]) -> None:
    import sqlite3

    from .registry import SCHEMA, _insert

    con = sqlite3.connect(tmp, isolation_level=None)
    try:
        con.execute("PRAGMA journal_mode = DELETE").fetchone()
        con.execute("PRAGMA synchronous = FULL")
        con.executescript(SCHEMA)
        con.execute("BEGIN IMMEDIATE")
        _insert(con, rows)
        cols = ("sweep_id", "experiment", "def_hash", "definition", "n_runs", "status", "message", "started",
                "finished", "host", "pid", "pid_start")
        con.executemany(f"INSERT OR REPLACE INTO sweeps ({', '.join(cols)}) VALUES ({', '.join('?' * len(cols))})",
                        [tuple(sw.get(c) for c in cols) for sw in sweeps])
        con.execute("COMMIT")
        con.execute("PRAGMA journal_mode = WAL").fetchone()  # what every writer expects (persistent)
    finally:
        con.close()
    for side in ("-wal", "-shm"):
        Path(f"{tmp}{side}").unlink(missing_ok=True)
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())


def _verify(tmp: Path, want_runs: set[str], want_sweeps: set[str]) -> None:
    """The new file is a sound registry holding exactly the rows it should."""
    import sqlite3

    con = sqlite3.connect(f"file:{tmp}?mode=ro&immutable=1", uri=True)  # no -shm beside it
    try:
        ok = con.execute("PRAGMA integrity_check").fetchone()[0]
        runs = {r[0] for r in con.execute("SELECT run_id FROM runs")}
        sws = {r[0] for r in con.execute("SELECT sweep_id FROM sweeps")}
    finally:
        con.close()
    if ok != "ok":
        raise StorageError(f"the new registry {tmp} failed its integrity check ({ok})")
    if runs != want_runs or sws != want_sweeps:
        raise StorageError(f"the new registry {tmp} holds {len(runs)} runs and {len(sws)} sweeps, expected "
                           f"{len(want_runs)} and {len(want_sweeps)}")


def _checkpoint(path: Path) -> bool:
    """Fold the old registry's WAL into its main file, so the main file alone holds every row."""
    import sqlite3

    try:
        con = sqlite3.connect(path, timeout=10, isolation_level=None)
        try:
            for _ in range(50):
                busy = con.execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchone()[0]
                if not busy:
                    return True
                time.sleep(0.1)
        finally:
            con.close()
    except sqlite3.Error:
        pass
    return False


def rebuild(runs_dir: Path, wait_s: float = REBUILD_WAIT_S) -> RebuildResult:
    """Recreate the registry from the run and sweep folders, without ever losing a row.

    The new registry is built beside the old one
    (``registry.sqlite.rebuild-<stamp>-<pid>``) from the run folders, the
    sweeps' batch files and every readable row of the old registry (which
    supplies what the folders do not hold, such as ``wall_s``, and keeps
    rows whose folder is gone).  It is checked (integrity, the exact set of
    rows), then swapped in with one atomic rename.  The previous file keeps a
    new name ``registry.sqlite.old-<stamp>-<pid>[-N]`` (never an existing
    one).  One rebuild at a time (``.registry.rebuild.lock``); runs and
    sweeps writing the directory are waited for up to ``wait_s`` seconds,
    then the rebuild is refused.  Interrupted (Ctrl-C, SIGTERM, SIGKILL) or
    failed at any point before the rename, the old registry is untouched.

    Parameters
    ----------
    runs_dir : Path
    wait_s : float
        How long to wait for runs and sweeps writing the directory.

    Returns
    -------
    RebuildResult

    Raises
    ------
    StorageError
        Not a directory, another rebuild or a writer active, or the rebuild
        failed (the message says the old registry is untouched).
    """
    from .durable import deferred_interrupts, exclusive_lock
    from .registry import check_runs_dir

    check_runs_dir(runs_dir)
    if not runs_dir.is_dir():
        raise StorageError(f"--runs-dir {runs_dir}: no such directory")
    path = runs_dir / FILENAME
    with exclusive_lock(runs_dir, wait_s):
        stamp = time.strftime("%Y%m%d-%H%M%S")
        notes: list[str] = []
        for stale in runs_dir.glob(f"{FILENAME}.rebuild-*"):  # left by a killed rebuild (we hold the lock)
            stale.unlink(missing_ok=True)
            if not stale.name.endswith(("-wal", "-shm", "-journal")):
                notes.append(f"removed {stale.name}, left by an interrupted rebuild")
        tmp = path.with_name(f"{FILENAME}.rebuild-{stamp}-{os.getpid()}")
        backup: Path | None = None
        swapped = False
        rows: list[dict[str, Any]] = []
        sweeps: list[dict[str, Any]] = []
        try:
            old_runs, old_sweeps = _old_rows(path, notes)
            rows, sweeps = _collect(runs_dir, old_runs, old_sweeps, notes)
            _build(tmp, rows, sweeps)
            _verify(tmp, {r["run_id"] for r in rows}, {s["sweep_id"] for s in sweeps})
            with deferred_interrupts():  # the swap: backup name, then one rename
                backup = _swap(path, tmp, stamp)
                swapped = True
        except KeyboardInterrupt:
            if swapped:  # held during the swap and delivered after it: the rebuild is complete
                notes.append("interrupted just after the swap: the new registry is in place")
                return RebuildResult(len(rows), len(sweeps), backup, notes)
            _drop(tmp)
            raise
        except (OSError, ValueError, KeyError, TypeError) as e:
            _drop(tmp)
            raise StorageError(f"registry rebuild failed ({os_error(tmp, e)}); {path} is untouched") from None
        except StorageError as e:
            _drop(tmp)
            raise StorageError(f"registry rebuild failed ({e}); {path} is untouched") from None
        return RebuildResult(len(rows), len(sweeps), backup, notes)


def _collect(runs_dir: Path, old_runs: dict[str, dict[str, Any]], old_sweeps: dict[str, dict[str, Any]],
             notes: list[str]) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Every row of the new registry: folders, batch files, then the old rows nothing else holds."""
    run_dirs, sweep_dirs = _folders(runs_dir)
    rows: dict[str, dict[str, Any]] = {}
    for d in run_dirs:
        try:
            rows[d.name] = _merge(row_from_folder(d), old_runs.get(d.name))
        except (StorageError, AttributeError, TypeError) as e:
            if d.name in old_runs:
                rows[d.name] = _from_old(old_runs[d.name])
                notes.append(f"{d.name}: folder unreadable ({e}); its registry row was kept")
            else:
                rows[d.name] = {"run_id": d.name, "experiment": "?", "seed": "?", "engine": "?",
                                "status": "crashed", "message": f"unreadable run folder: {e}", "path": str(d)}
                notes.append(f"{d.name}: folder unreadable ({e}); registered as crashed")
    sweeps: dict[str, dict[str, Any]] = {}
    for d in sweep_dirs:
        try:
            sw, srows, bad = sweep_rows(d, tolerant=True)
        except (StorageError, AttributeError, TypeError) as e:
            notes.append(f"{d.name}: unreadable {SWEEP_FILE} ({e}); its registry rows were kept")
            continue
        for b in bad:
            notes.append(f"{b}; its runs were kept from the old registry where it had them")
        for r in srows:
            if r.get("run_id") and r["run_id"] not in rows:
                rows[r["run_id"]] = _merge(r, old_runs.get(r["run_id"]))
        sid = sw.get("sweep_id", d.name)
        if sid in old_sweeps:
            sweeps[sid] = old_sweeps[sid]
        else:
            done = sum(1 for r in srows if r.get("status") in ("ok", "diverged", "failed"))
            sweeps[sid] = {"sweep_id": sid, "experiment": sw.get("experiment", "?"),
                           "def_hash": sw.get("def_hash", ""), "definition": json.dumps(sw),
                           "n_runs": sw.get("n_runs", 0), "started": sw.get("created", ""),
                           "status": "complete" if done >= sw.get("n_runs", 0) else "interrupted",
                           "message": "rebuilt from its folder", "host": "", "pid": 0}
    kept = 0
    for rid, r in old_runs.items():
        if rid not in rows:
            rows[rid] = _from_old(r)
            kept += 1
    for sid, sw in old_sweeps.items():
        sweeps.setdefault(sid, sw)
    if kept:
        notes.append(f"{kept} rows without a folder or batch file kept from the old registry")
    return list(rows.values()), list(sweeps.values())


def _drop(tmp: Path) -> None:
    for side in ("", "-wal", "-shm", "-journal"):
        Path(f"{tmp}{side}").unlink(missing_ok=True)


def _swap(path: Path, tmp: Path, stamp: str) -> Path | None:
    """Keep the old file under a new name, then rename the new one over it (atomic)."""
    backup: Path | None = None
    wal, shm = Path(f"{path}-wal"), Path(f"{path}-shm")
    if path.exists() or wal.exists():
        if path.is_file() and Registry(path.parent).diagnose() is None:
            _checkpoint(path)
        backup = _unique_backup(path, stamp)
        if path.exists():
            _link_or_copy(path, backup)
        if wal.exists() and wal.stat().st_size > 0:  # not folded in: keep it with the backup
            _link_or_copy(wal, Path(f"{backup}-wal"))
        fsync_dir(path.parent)
        wal.unlink(missing_ok=True)  # it belongs to the old file (kept above)
        shm.unlink(missing_ok=True)
    try:
        os.replace(tmp, path)
    except OSError as e:
        kept = f"; a copy of it is also at {backup}" if backup else ""
        raise StorageError(f"renaming {tmp.name} over {path.name}: {os_error(path, e)}{kept}") from None
    fsync_dir(path.parent)
    for side in ("-wal", "-shm"):
        Path(f"{tmp}{side}").unlink(missing_ok=True)
    return backup


__all__ = ["BATCH_DIR", "SWEEP_FILE", "CheckReport", "RebuildResult", "check", "live_status", "rebuild",
           "row_from_folder", "sweep_rows"]
