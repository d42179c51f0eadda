"""The run registry: one SQLite database ``registry.sqlite`` per runs directory.

Table ``runs`` holds one row per run (experiment, seed, engine, status,
times, git, the resolved spec and metrics as JSON); table ``vals`` holds one
row per (run, case, key) for every metric and every resolved parameter, so
runs can be queried (``satexp runs --where 'nn.e1_rms<0.05'``).

Concurrency: WAL journal, a generous busy timeout and ``BEGIN IMMEDIATE``
write transactions, so many processes starting runs at once all land.  The
process that runs an experiment is the single writer of its rows (a future
process pool returns results to its parent, which writes).
"""

from __future__ import annotations

import json
import math
import re
import shlex
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import RegistryDamaged, SatexpError, StorageError
from .durable import HOST, os_error, pid_alive, proc_start, writer_lock

FILENAME = "registry.sqlite"
SQLITE_MAGIC = b"SQLite format 3\x00"
INT64_MAX = 2**63 - 1
NEW_COLUMNS = (("host", "TEXT"), ("pid", "INTEGER"), ("sweep_id", "TEXT"), ("pid_start", "INTEGER"))
SWEEP_NEW_COLUMNS = (("pid_start", "INTEGER"),)
BUSY_TIMEOUT_MS = 60_000

SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id      TEXT PRIMARY KEY,
    experiment  TEXT NOT NULL,
    seed        TEXT NOT NULL,
    seed_num    INTEGER,
    engine      TEXT NOT NULL,
    status      TEXT NOT NULL,
    message     TEXT NOT NULL DEFAULT '',
    cases       TEXT NOT NULL DEFAULT '',
    path        TEXT NOT NULL,
    started     TEXT,
    finished    TEXT,
    wall_s      REAL,
    git_commit  TEXT,
    git_dirty   INTEGER,
    sets        TEXT NOT NULL DEFAULT '[]',
    spec_json   TEXT,
    metrics_json TEXT,
    host        TEXT,
    pid         INTEGER,
    sweep_id    TEXT,
    pid_start   INTEGER
);
CREATE INDEX IF NOT EXISTS runs_experiment ON runs (experiment, started);
CREATE INDEX IF NOT EXISTS runs_sweep ON runs (sweep_id);
CREATE TABLE IF NOT EXISTS sweeps (
    sweep_id    TEXT PRIMARY KEY,
    experiment  TEXT NOT NULL,
    def_hash    TEXT NOT NULL,
    definition  TEXT NOT NULL,
    n_runs      INTEGER NOT NULL,
    status      TEXT NOT NULL,
    message     TEXT NOT NULL DEFAULT '',
    started     TEXT,
    finished    TEXT,
    host        TEXT,
    pid         INTEGER,
    pid_start   INTEGER
);
CREATE TABLE IF NOT EXISTS vals (
    run_id    TEXT NOT NULL,
    case_name TEXT NOT NULL,
    key       TEXT NOT NULL,
    kind      TEXT NOT NULL,
    num       REAL,
    txt       TEXT,
    PRIMARY KEY (run_id, case_name, key)
);
CREATE INDEX IF NOT EXISTS vals_key ON vals (key, num);
"""

RUN_COLUMNS = ("run_id", "experiment", "seed", "engine", "status", "started", "finished", "git_commit")
OPS = {"<": "<", "<=": "<=", ">": ">", ">=": ">=", "=": "=", "==": "=", "!=": "!="}
_WHERE = re.compile(r"^\s*([A-Za-z_][\w.\[\]]*)\s*(<=|>=|==|!=|=|<|>)\s*(.*?)\s*$")


@dataclass
class Condition:
    """One parsed ``--where`` condition: ``LHS OP VALUE``."""

    lhs: str
    op: str
    value: float | str
    text: str


def parse_where(text: str) -> Condition:
    """Parse ``metric<value`` (also ``<=``, ``>``, ``>=``, ``=``, ``!=``).

    The left side is a run column (``status``, ``seed``, ``engine``, ...), a
    metric or parameter key (``e1_rms``, ``nn.S``: any case matches) or
    ``<case>.<key>`` (``nn.e1_rms``: that case only).

    Parameters
    ----------
    text : str

    Returns
    -------
    Condition

    Raises
    ------
    SatexpError
        Not of that form.
    """
    m = _WHERE.match(text)
    if not m or not m.group(3):
        raise SatexpError(f"--where {text!r}: expected KEY<VALUE (ops < <= > >= = !=), e.g. 'nn.e1_rms<0.05'")
    lhs, op, raw = m.group(1), OPS[m.group(2)], m.group(3)
    value: float | str
    try:
        value = float(raw)
    except ValueError:
        value = raw.strip("'\"")
        if op not in ("=", "!="):
            raise SatexpError(f"--where {text!r}: {op} needs a number, got {raw!r}") from None
    return Condition(lhs, op, value, text)


def _flatten(prefix: str, v: Any, out: dict[str, Any]) -> None:
    if isinstance(v, dict):
        for k, x in v.items():
            _flatten(f"{prefix}.{k}" if prefix else k, x, out)
    elif isinstance(v, (list, tuple)):
        out[prefix] = json.dumps(list(v))
        for i, x in enumerate(v):
            if isinstance(x, (int, float)) and not isinstance(x, bool):
                out[f"{prefix}[{i}]"] = x
    else:
        out[prefix] = v


def flatten_params(d: dict[str, Any]) -> dict[str, Any]:
    """Params dict -> flat ``{"nn.S": 5.0, "controller.Kv": "[10.0]", "controller.Kv[0]": 10.0, ...}``."""
    out: dict[str, Any] = {}
    _flatten("", d, out)
    return out


def _num(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)):
        return float(v) if math.isfinite(v) else None
    return None


def _txt(v: Any) -> str | None:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v
    return None if _num(v) is not None else json.dumps(v)


def seed_num(seed: int | str) -> int | None:
    """The integer column of a seed (``None`` for ``appendix`` or beyond SQLite's 64-bit range)."""
    if isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed <= INT64_MAX:
        return seed
    return None


def live_status(row: dict[str, Any]) -> tuple[str, str]:
    """The status to show for a row: ``running`` rows whose process is gone are ``crashed``.

    Returns
    -------
    (str, str)
        Status and a note (``"on host X"`` for a run started on another host,
        whose PID cannot be checked from here).
    """
    st = row.get("status") or ""
    if st != "running":
        return st, ""
    host, pid, start = row.get("host"), row.get("pid"), row.get("pid_start")
    if host and host != HOST:
        return "running", f"on host {host}"
    try:
        pid_i = None if pid is None else int(pid)
        start_i = None if start is None else int(start)
    except (TypeError, ValueError):
        return "crashed", f"unreadable PID {pid!r}"
    if pid_i is None:
        return "crashed", "no PID recorded"
    if not pid_alive(pid_i, start_i):
        if start_i is not None and pid_alive(pid_i):
            return "crashed", f"its process is gone (PID {pid_i} is now another process)"
        return "crashed", "its process is gone"
    return "running", f"PID {pid_i}"


def check_runs_dir(runs_dir: Path) -> None:
    """One line for a runs directory that cannot even be looked at (a symbolic link loop, a file).

    Raises
    ------
    StorageError
    """
    import errno
    import os

    try:
        st = os.stat(runs_dir)
    except FileNotFoundError:
        return
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise StorageError(f"--runs-dir {runs_dir}: ELOOP: a symbolic link loop; point --runs-dir at a "
                               "real directory") from None
        raise os_error(runs_dir, e, "--runs-dir") from None
    import stat

    if not stat.S_ISDIR(st.st_mode):
        raise StorageError(f"--runs-dir {runs_dir}: exists and is not a directory")


class Registry:
    """The registry of one runs directory.

    Parameters
    ----------
    runs_dir : Path
        Directory holding the run directories and ``registry.sqlite``.
    """

    def __init__(self, runs_dir: Path | str) -> None:
        self.runs_dir = Path(runs_dir)
        self.path = self.runs_dir / FILENAME
        self.bad_rows: list[str] = []  # one line per row a read skipped (unparseable JSON, bad PID)
        self.bad_ids: set[str] = set()  # their run ids

    def _rebuild_hint(self) -> str:
        return f"run `satexp registry rebuild --runs-dir {shlex.quote(str(self.runs_dir))}`"

    def has_run_folders(self) -> bool:
        """Whether the runs directory holds run or sweep folders."""
        from .store import SPEC_FILE

        try:
            return any((d / SPEC_FILE).is_file() or (d / "sweep.json").is_file()
                       for d in self.runs_dir.iterdir() if d.is_dir())
        except OSError:
            return False

    def diagnose(self) -> str | None:
        """Why the registry file is unusable, or ``None`` when it looks sound.

        Checks the file, not the tables: absent beside run folders, empty
        (truncated), or not an SQLite database.

        Raises
        ------
        StorageError
            The runs directory itself is unusable (a symbolic link loop).
        """
        check_runs_dir(self.runs_dir)
        try:
            st = self.path.stat()
        except FileNotFoundError:
            return "missing, but the runs directory holds run folders" if self.has_run_folders() else None
        except OSError as e:
            return str(os_error(self.path, e))
        if st.st_size == 0:
            return "empty (0 bytes: truncated)"
        try:
            with open(self.path, "rb") as f:
                head = f.read(len(SQLITE_MAGIC))
        except OSError as e:
            raise os_error(self.path, e, "reading") from None
        if head != SQLITE_MAGIC:
            return "not an SQLite database (garbage or truncated header)"
        return None

    def _damaged(self, why: str) -> RegistryDamaged:
        return RegistryDamaged(f"registry {self.path} is damaged: {why}; nothing was changed; {self._rebuild_hint()}")

    def ensure(self) -> None:
        """Make sure a sound registry exists, creating it only in a fresh runs directory.

        The file is created atomically (built under a temporary name, then
        linked into place), so a concurrent reader never sees a 0-byte
        registry.

        Raises
        ------
        RegistryDamaged
            Truncated, garbage, or absent beside run folders.
        StorageError
            The runs directory cannot be created or written.
        """
        why = self.diagnose()
        if why:
            raise self._damaged(why)
        if self.path.exists():
            return
        try:
            self.runs_dir.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise StorageError(f"--runs-dir {self.runs_dir}: exists and is not a directory") from None
        except OSError as e:
            raise os_error(self.runs_dir, e, "creating") from None
        self._create(self.path)

    @classmethod
    def _create(cls, path: Path) -> None:
        import os

        tmp = path.with_name(f".{path.name}.{os.getpid()}.new")
        try:
            con = sqlite3.connect(tmp, isolation_level=None)
            try:
                con.execute("PRAGMA journal_mode = WAL").fetchone()
                con.executescript(SCHEMA)
            finally:
                con.close()
            try:
                os.link(tmp, path)
            except FileExistsError:
                pass  # another process created it first
        except (OSError, sqlite3.Error) as e:
            raise os_error(path, e, "creating") from None
        finally:
            for suffix in ("", "-wal", "-shm"):
                try:
                    os.unlink(f"{tmp}{suffix}")
                except OSError:
                    pass

    @contextmanager
    def connect(self, write: bool = False) -> Iterator[sqlite3.Connection]:
        """A connection (autocommit off); with ``write`` a ``BEGIN IMMEDIATE`` transaction.

        A read connection on a read-only runs directory opens the database
        immutable.  Every SQLite or OS error becomes one line naming the
        registry (:class:`~satexp.errors.StorageError`), a damaged file a
        :class:`~satexp.errors.RegistryDamaged` saying what to run.

        Yields
        ------
        sqlite3.Connection

        Notes
        -----
        A write holds the runs directory's shared writer lock
        (:func:`~satexp.runs.durable.writer_lock`), so it never lands in a
        registry that ``registry rebuild`` is about to replace.
        """
        if write:
            with writer_lock(self.runs_dir):
                with self._connect(True) as con:
                    yield con
            return
        with self._connect(False) as con:
            yield con

    @contextmanager
    def _connect(self, write: bool) -> Iterator[sqlite3.Connection]:
        import os

        if write:
            self.ensure()
        else:
            why = self.diagnose()
            if why:
                raise self._damaged(why)
            if not self.path.exists():
                raise StorageError(f"registry {self.path}: no such file")
        ro = not write and not os.access(self.runs_dir, os.W_OK)
        try:
            if ro:
                con = sqlite3.connect(f"file:{self.path}?mode=ro&immutable=1", uri=True, isolation_level=None)
            else:
                con = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None)
        except sqlite3.Error as e:
            raise os_error(self.path, e, "opening") from None
        try:
            con.row_factory = sqlite3.Row
            if not ro:
                con.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
                self._init(con)
            if write:
                self._retry(lambda: con.execute("BEGIN IMMEDIATE"))
                try:
                    yield con
                except BaseException:
                    try:
                        con.execute("ROLLBACK")
                    except sqlite3.Error:
                        pass
                    raise
                else:
                    self._retry(lambda: con.execute("COMMIT"))
            else:
                yield con
        except sqlite3.DatabaseError as e:
            low = str(e).lower()
            if "not a database" in low or "malformed" in low:
                raise self._damaged(str(e)) from None
            raise os_error(self.path, e, "writing" if write else "reading") from None
        finally:
            con.close()

    @staticmethod
    def _retry(fn: Any, tries: int = 200) -> Any:
        for i in range(tries):
            try:
                return fn()
            except sqlite3.OperationalError as e:
                if "locked" not in str(e) and "busy" not in str(e) or i == tries - 1:
                    raise
                time.sleep(0.005 * (1 + i % 10))
        return None  # pragma: no cover

    def _init(self, con: sqlite3.Connection) -> None:
        mode = self._retry(lambda: con.execute("PRAGMA journal_mode").fetchone()[0])
        if str(mode).lower() != "wal":
            self._retry(lambda: con.execute("PRAGMA journal_mode = WAL").fetchone())
        con.execute("PRAGMA synchronous = NORMAL")
        have = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not {"runs", "vals", "sweeps"} <= have:
            self._retry(lambda: con.executescript(SCHEMA))
        cols = {r[1] for r in con.execute("PRAGMA table_info(runs)")}
        scols = {r[1] for r in con.execute("PRAGMA table_info(sweeps)")}
        for table, have_cols, new in (("runs", cols, NEW_COLUMNS), ("sweeps", scols, SWEEP_NEW_COLUMNS)):
            for name, typ in new:  # registries of earlier versions
                if name in have_cols:
                    continue
                try:
                    self._retry(lambda: con.execute(f"ALTER TABLE {table} ADD COLUMN {name} {typ}"))
                except sqlite3.OperationalError as e:
                    if "duplicate column" not in str(e) and "readonly" not in str(e):
                        raise
        if "sweep_id" not in cols:
            self._retry(lambda: con.execute("CREATE INDEX IF NOT EXISTS runs_sweep ON runs (sweep_id)"))

    # ------------------------------------------------------------- writing
    def start(self, run_id: str, experiment: str, seed: int | str, engine: str, path: Path,
              started: str, cases: list[str], sets: list[str], spec: dict[str, Any],
              git: dict[str, Any], host: str | None = None, pid: int | None = None) -> None:
        """Insert the row of a run that is starting (status ``running``, this host and PID by default)."""
        import os

        with self.connect(write=True) as con:
            con.execute(
                "INSERT INTO runs (run_id, experiment, seed, seed_num, engine, status, cases, path, started, "
                "git_commit, git_dirty, sets, spec_json, host, pid, pid_start) "
                "VALUES (?, ?, ?, ?, ?, 'running', ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (run_id, experiment, str(seed), seed_num(seed), engine,
                 ",".join(cases), str(path), started, git.get("commit"),
                 None if git.get("dirty") is None else int(bool(git.get("dirty"))),
                 json.dumps(sets), json.dumps(spec), host or HOST, os.getpid() if pid is None else pid,
                 proc_start(os.getpid() if pid is None else pid)),
            )
            for case, pdict in spec.get("cases", {}).items():
                rows = [(run_id, case, k, "param", _num(v), _txt(v))
                        for k, v in flatten_params(pdict.get("params", {})).items()]
                con.executemany("INSERT OR REPLACE INTO vals VALUES (?, ?, ?, ?, ?, ?)", rows)

    def finish(self, run_id: str, status: str, message: str, finished: str, wall_s: float,
               metrics: dict[str, Any]) -> None:
        """Record the outcome of a run: status, message, times and every metric.

        Parameters
        ----------
        metrics : dict
            The ``metrics.json`` document: ``{"cases": {case: {"metrics": {...}}}}``.
        """
        with self.connect(write=True) as con:
            con.execute("UPDATE runs SET status = ?, message = ?, finished = ?, wall_s = ?, metrics_json = ? "
                        "WHERE run_id = ?", (status, message, finished, wall_s, json.dumps(metrics), run_id))
            for case, c in metrics.get("cases", {}).items():
                rows = [(run_id, case, k, "metric", v if v is None else float(v), None)
                        for k, v in c.get("metrics", {}).items()]
                con.executemany("INSERT OR REPLACE INTO vals VALUES (?, ?, ?, ?, ?, ?)", rows)

    def insert_rows(self, rows: list[dict[str, Any]]) -> None:
        """Insert (or replace) finished runs in one transaction -- the sweep's batched writes.

        Parameters
        ----------
        rows : list of dict
            Each with the ``runs`` columns (``seed_num`` derived), ``spec`` (the
            run's spec document) and ``metrics`` (its metrics document).
            A row with an existing ``run_id`` replaces it: one row per run.
        """
        if not rows:
            return
        with self.connect(write=True) as con:
            _insert(con, rows)

    def upsert_sweep(self, sweep_id: str, experiment: str, def_hash: str, definition: dict[str, Any],
                     n_runs: int, status: str, started: str, message: str = "", finished: str | None = None,
                     host: str | None = None, pid: int | None = None, pid_start: int | None = None) -> None:
        """Create or update the row of a sweep (``host``/``pid``/``pid_start`` default to this process)."""
        import os

        if pid is None:
            pid, pid_start = os.getpid(), proc_start(os.getpid())
        with self.connect(write=True) as con:
            con.execute("INSERT OR REPLACE INTO sweeps (sweep_id, experiment, def_hash, definition, n_runs, status, "
                        "message, started, finished, host, pid, pid_start) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                        (sweep_id, experiment, def_hash, json.dumps(definition), n_runs, status, message,
                         started, finished, HOST if host is None else host, pid, pid_start))

    def sweep(self, sweep_id: str) -> dict[str, Any] | None:
        """The row of a sweep (unique prefix allowed), with its live status, or ``None``."""
        with self.connect() as con:
            rows = [dict(r) for r in con.execute("SELECT * FROM sweeps WHERE sweep_id = ? OR sweep_id LIKE ?",
                                                 (sweep_id, sweep_id.replace("%", "") + "%"))]
        exact = [r for r in rows if r["sweep_id"] == sweep_id]
        rows = exact or rows
        if len(rows) != 1:
            if len(rows) > 1:
                raise SatexpError(f"sweep {sweep_id!r} is ambiguous: {', '.join(r['sweep_id'] for r in rows[:5])}")
            return None
        r = rows[0]
        r["status"], r["note"] = live_status(r)
        return r

    def sweeps(self) -> list[dict[str, Any]]:
        """Every sweep, oldest first, with live status."""
        with self.connect() as con:
            rows = [dict(r) for r in con.execute("SELECT * FROM sweeps ORDER BY started")]
        for r in rows:
            r["status"], r["note"] = live_status(r)
        return rows

    def sweep_runs(self, sweep_id: str) -> list[dict[str, Any]]:
        """The run rows of a sweep (``metrics`` parsed), in run-id order."""
        with self.connect() as con:
            rows = [dict(r) for r in con.execute("SELECT * FROM runs WHERE sweep_id = ? ORDER BY run_id",
                                                 (sweep_id,))]
        good = []
        for r in rows:
            try:
                r["metrics"] = _metrics_of(r)
            except (ValueError, TypeError, AttributeError) as e:
                self.bad_rows.append(f"registry row {r.get('run_id')!r} is unreadable ({_why(e)}); skipped")
                self.bad_ids.add(str(r.get("run_id")))
                continue
            good.append(r)
        return good

    def finished_ids(self, sweep_id: str) -> set[str]:
        """Run ids of a sweep that need no redo (status ``ok``, ``diverged`` or ``failed``)."""
        with self.connect() as con:
            return {r[0] for r in con.execute("SELECT run_id FROM runs WHERE sweep_id = ? AND status IN "
                                              "('ok', 'diverged', 'failed')", (sweep_id,))}

    # ------------------------------------------------------------- reading
    def known_keys(self) -> set[str]:
        """Every metric and parameter key in the registry."""
        with self.connect() as con:
            return {r[0] for r in con.execute("SELECT DISTINCT key FROM vals")}

    def query(self, experiment: str | None = None, where: list[Condition] | None = None,
              limit: int | None = None) -> list[dict[str, Any]]:
        """Runs matching every condition, oldest first.

        Parameters
        ----------
        experiment : str, optional
        where : list of Condition
        limit : int, optional
            Only the last ``limit`` runs.

        Returns
        -------
        list of dict
            Run rows, each with ``metrics`` ({case: {name: value}}).

        Raises
        ------
        SatexpError
            A condition names a key no run has.
        """
        sql = "SELECT * FROM runs r"
        conds: list[str] = []
        args: list[Any] = []
        if experiment:
            conds.append("r.experiment = ?")
            args.append(experiment)
        keys: set[str] | None = None
        for c in where or []:
            if c.lhs in RUN_COLUMNS or c.lhs == "wall_s":
                col = "r.seed_num" if c.lhs == "seed" and isinstance(c.value, float) else f"r.{c.lhs}"
                conds.append(f"{col} {c.op} ?")
                args.append(c.value)
                continue
            if keys is None:
                keys = self.known_keys()
            first, _, rest = c.lhs.partition(".")
            if c.lhs not in keys and rest not in keys:
                raise SatexpError(f"--where {c.text!r}: no run has a metric or parameter {c.lhs!r}"
                                  + (f" (e.g. {', '.join(sorted(k for k in keys if '.' not in k)[:8])})" if keys else
                                     " (the registry is empty)"))
            col = "v.num" if isinstance(c.value, float) else "coalesce(v.txt, v.num)"
            conds.append("EXISTS (SELECT 1 FROM vals v WHERE v.run_id = r.run_id AND "
                         f"(v.key = ? OR (v.case_name = ? AND v.key = ?)) AND {col} {c.op} ?)")
            args += [c.lhs, first, rest, c.value]
        if conds:
            sql += " WHERE " + " AND ".join(conds)
        sql += " ORDER BY r.started, r.run_id"
        with self.connect() as con:
            rows = [dict(r) for r in con.execute(sql, args)]
        if limit is not None:
            rows = rows[-limit:]
        good = []
        for r in rows:
            try:
                r["metrics"] = _metrics_of(r)
                r["status"], r["note"] = live_status(r)
            except (ValueError, TypeError, AttributeError) as e:
                self.bad_rows.append(f"registry row {r.get('run_id')!r} is unreadable ({_why(e)}); skipped; "
                                     f"{self._rebuild_hint()} to restore it from its folder")
                self.bad_ids.add(str(r.get("run_id")))
                continue
            good.append(r)
        return good

    def get(self, run_id: str) -> dict[str, Any] | None:
        """The row of one run, or ``None``."""
        with self.connect() as con:
            r = con.execute("SELECT * FROM runs WHERE run_id = ?", (run_id,)).fetchone()
        return dict(r) if r else None

    def count(self) -> int:
        """Number of runs."""
        with self.connect() as con:
            return int(con.execute("SELECT count(*) FROM runs").fetchone()[0])


def _why(e: BaseException) -> str:
    return f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"


def _metrics_of(r: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{case: {metric: value}}`` of a row's ``metrics_json``; ValueError/TypeError when it is malformed."""
    m = json.loads(r["metrics_json"]) if r.get("metrics_json") else {}
    if not isinstance(m, dict):
        raise TypeError(f"metrics_json is a {type(m).__name__}, not an object")
    out = {}
    for c, v in m.get("cases", {}).items():
        mets = v.get("metrics", {})
        if not isinstance(mets, dict):
            raise TypeError(f"metrics of case {c!r} are a {type(mets).__name__}")
        out[c] = mets
    return out


def _insert(con: sqlite3.Connection, rows: list[dict[str, Any]]) -> None:
    run_rows, val_rows = [], []
    flat: dict[int, list[tuple[str, float | None, str | None]]] = {}  # a sweep's runs share their params dicts
    ids = [(r["run_id"],) for r in rows]
    con.executemany("DELETE FROM vals WHERE run_id = ?", ids)
    for r in rows:
        spec, mets = r.get("spec") or {}, r.get("metrics") or {}
        dirty = r.get("git_dirty")
        sets = r.get("sets", [])
        run_rows.append((r["run_id"], r["experiment"], str(r["seed"]),
                         r["seed_num"] if "seed_num" in r else seed_num(r["seed"]), r["engine"],
                         r["status"], r.get("message") or "", r.get("cases") or "", str(r.get("path") or ""),
                         r.get("started"), r.get("finished"), r.get("wall_s"), r.get("git_commit"),
                         None if dirty is None else int(bool(dirty)), sets if isinstance(sets, str) else json.dumps(sets),
                         r.get("spec_json") or json.dumps(spec), r.get("metrics_json") or json.dumps(mets),
                         r.get("host"), r.get("pid"), r.get("sweep_id"), r.get("pid_start")))
        try:
            these = []
            for case, pd in spec.get("cases", {}).items():
                params = pd.get("params", {})
                if id(params) not in flat:
                    flat[id(params)] = [(k, _num(v), _txt(v)) for k, v in flatten_params(params).items()]
                these += [(r["run_id"], case, k, "param", num, txt) for k, num, txt in flat[id(params)]]
            for case, c in mets.get("cases", {}).items():
                these += [(r["run_id"], case, k, "metric", v if v is None else float(v), None)
                          for k, v in c.get("metrics", {}).items()]
        except (AttributeError, TypeError, ValueError):  # a malformed document (a rebuilt row): no vals
            these = []
        val_rows += these
    con.executemany("INSERT OR REPLACE INTO runs (run_id, experiment, seed, seed_num, engine, status, message, "
                    "cases, path, started, finished, wall_s, git_commit, git_dirty, sets, spec_json, metrics_json, "
                    "host, pid, sweep_id, pid_start) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    run_rows)
    con.executemany("INSERT OR REPLACE INTO vals VALUES (?, ?, ?, ?, ?, ?)", val_rows)
