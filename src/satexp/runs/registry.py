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
import sqlite3
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import SatexpError

FILENAME = "registry.sqlite"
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
    metrics_json TEXT
);
CREATE INDEX IF NOT EXISTS runs_experiment ON runs (experiment, started);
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
    """Params dict -> flat ``{"nn.S": 5.0, "Kv": "[10.0]", "Kv[0]": 10.0, ...}``."""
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

    @contextmanager
    def connect(self, write: bool = False) -> Iterator[sqlite3.Connection]:
        """A connection (autocommit off); with ``write`` a ``BEGIN IMMEDIATE`` transaction.

        Yields
        ------
        sqlite3.Connection
        """
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        con = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_MS / 1000, isolation_level=None)
        try:
            con.row_factory = sqlite3.Row
            con.execute(f"PRAGMA busy_timeout = {BUSY_TIMEOUT_MS}")
            self._init(con)
            if write:
                self._retry(lambda: con.execute("BEGIN IMMEDIATE"))
                try:
                    yield con
                except BaseException:
                    con.execute("ROLLBACK")
                    raise
                else:
                    self._retry(lambda: con.execute("COMMIT"))
            else:
                yield con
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
        have = con.execute("SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name IN ('runs', 'vals')").fetchone()[0]
        if have < 2:
            self._retry(lambda: con.executescript(SCHEMA))

    # ------------------------------------------------------------- writing
    def start(self, run_id: str, experiment: str, seed: int | str, engine: str, path: Path,
              started: str, cases: list[str], sets: list[str], spec: dict[str, Any],
              git: dict[str, Any]) -> None:
        """Insert the row of a run that is starting (status ``running``)."""
        with self.connect(write=True) as con:
            con.execute(
                "INSERT INTO runs (run_id, experiment, seed, seed_num, engine, status, cases, path, started, "
                "git_commit, git_dirty, sets, spec_json) VALUES (?, ?, ?, ?, ?, 'running', ?, ?, ?, ?, ?, ?, ?)",
                (run_id, experiment, str(seed), seed if isinstance(seed, int) else None, engine,
                 ",".join(cases), str(path), started, git.get("commit"),
                 None if git.get("dirty") is None else int(bool(git.get("dirty"))),
                 json.dumps(sets), json.dumps(spec)),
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
        for r in rows:
            m = json.loads(r["metrics_json"]) if r.get("metrics_json") else {}
            r["metrics"] = {c: v.get("metrics", {}) for c, v in m.get("cases", {}).items()}
        return rows

    def get(self, run_id: str) -> dict[str, Any] | None:
        """The row of one run, or ``None``."""
        with self.connect() as con:
            r = con.execute("SELECT * FROM runs WHERE run_id = ?", (run_id,)).fetchone()
        return dict(r) if r else None

    def count(self) -> int:
        """Number of runs."""
        with self.connect() as con:
            return int(con.execute("SELECT count(*) FROM runs").fetchone()[0])
