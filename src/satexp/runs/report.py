"""Sweep aggregates: per grid point and case, each metric's distribution over the seeds.

:func:`aggregate` gives n, mean, std, min, max and a 95 % Student-t
interval of the mean (``scipy.stats.t``) of every metric over the ``ok``
runs; :func:`write_csv` writes the same table; :func:`write_summary_rrd`
gathers the metric distributions and the tracking-error envelope over the
seeds that :mod:`satexp.recording.sweep` writes as ``<sweep-id>/<sweep-id>.rrd``.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SatexpError
from .durable import atomic_write, read_json_file
from .registry import Registry
from .repair import SWEEP_FILE

_RUN_ID = re.compile(r"-g(\d+)-s(\d+)-(.+)$")
CSV_COLUMNS = ("grid_point", "grid", "case", "metric", "n", "n_runs", "n_diverged", "n_failed",
               "mean", "std", "min", "max", "ci95_lo", "ci95_hi")


@dataclass
class Stat:
    """One metric of one (grid point, case) over the seeds."""

    grid_point: int
    grid: str
    case: str
    metric: str
    n: int
    n_runs: int
    n_diverged: int
    n_failed: int
    mean: float
    std: float
    min: float
    max: float
    ci95_lo: float
    ci95_hi: float


def _write_all(f: Any, data: bytes) -> None:
    f.write(data)


def _labels(runs_dir: Path, sweep_id: str, sw: dict[str, Any]) -> dict[int, str]:
    pts = sw.get("points") or read_json_file(runs_dir / sweep_id / SWEEP_FILE).get("points", [])
    return {int(p["index"]): p["label"] for p in pts}


def aggregate(runs_dir: Path, sweep_id: str) -> tuple[dict[str, Any], list[Stat]]:
    """Statistics of every metric over the seeds, per grid point and case.

    Parameters
    ----------
    runs_dir : Path
    sweep_id : str
        A sweep id or unique prefix.

    Returns
    -------
    (dict, list of Stat)
        The sweep row (its ``definition`` parsed) and the statistics, ordered
        by grid point, case, metric.

    Raises
    ------
    SatexpError
        Unknown sweep.
    """
    from scipy import stats

    reg = Registry(runs_dir)
    sw = reg.sweep(sweep_id)
    if sw is None:
        raise SatexpError(f"no sweep {sweep_id!r} in {runs_dir} (see `satexp sweep-report --list`)")
    import json

    sw["definition"] = json.loads(sw["definition"])
    labels = _labels(runs_dir, sw["sweep_id"], sw["definition"])
    groups: dict[tuple[int, str], list[dict[str, Any]]] = {}
    for r in reg.sweep_runs(sw["sweep_id"]):
        spec = json.loads(r["spec_json"]) if r.get("spec_json") else {}
        g = int(spec.get("grid_point", 0))
        groups.setdefault((g, r["cases"]), []).append(r)
    out: list[Stat] = []
    for (g, case), rows in sorted(groups.items()):
        ok = [r for r in rows if r["status"] == "ok"]
        ndiv = sum(r["status"] == "diverged" for r in rows)
        nfail = sum(r["status"] == "failed" for r in rows)
        names: list[str] = []
        for r in ok:
            names += [k for k in r["metrics"].get(case, {}) if k not in names]
        for k in names:
            v = np.array([r["metrics"][case].get(k) for r in ok if r["metrics"][case].get(k) is not None],
                         dtype=np.float64)
            n = int(v.size)
            if n == 0:
                continue
            mean = float(v.mean())
            std = float(v.std(ddof=1)) if n > 1 else float("nan")
            if n > 1:
                half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
            else:
                half = float("nan")
            out.append(Stat(g, labels.get(g, str(g)), case, k, n, len(rows), ndiv, nfail, mean, std,
                            float(v.min()), float(v.max()), mean - half, mean + half))
    return sw, out


def write_csv(path: Path, rows: list[Stat]) -> None:
    """The statistics as CSV (durably written)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for s in rows:
        w.writerow([getattr(s, c) if not isinstance(getattr(s, c), float) else repr(getattr(s, c))
                    for c in CSV_COLUMNS])
    data = buf.getvalue().encode("utf-8")
    atomic_write(path, lambda f: _write_all(f, data))


def _warn_trace(f: Path, why: str) -> None:
    """One line for a corrupt trace file: its runs are left out of the envelope (their metrics are kept)."""
    import sys

    print(f"satexp: warning: {f}: unreadable e1 trace ({why}); those runs are left out of the e1 envelope "
          f"(delete the file to silence this)", file=sys.stderr)


def envelope(runs_dir: Path, sweep_id: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Min, median and max of e1 against time over the seeds, per ``g<grid>-<case>``.

    Returns
    -------
    dict of str to (t, array of shape (3, n))
        NaN-padded where a run diverged early.
    """
    import zipfile

    traces: dict[str, dict[int, tuple[np.ndarray, np.ndarray]]] = {}
    tdir = runs_dir / sweep_id / "traces"
    for f in sorted(tdir.glob("*.npz")) if tdir.is_dir() else []:
        try:
            with np.load(f, allow_pickle=False) as z:
                arrs = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:  # empty, truncated, garbage
            _warn_trace(f, f"{type(e).__name__}: {e or 'empty file'}")
            continue
        for k in arrs:
            rid, _, what = k.rpartition("/")
            mm = _RUN_ID.search(rid)
            if what != "e1" or mm is None:
                continue
            t = arrs.get(f"{rid}/t")
            if t is None or t.ndim != 1 or arrs[k].shape != t.shape or t.dtype.kind != "f":
                _warn_trace(f, f"{k}: not an e1 trace with its times")
                continue
            g, seed, case = mm.group(1), int(mm.group(2)), mm.group(3)
            traces.setdefault(f"g{g}-{case}", {})[seed] = (t, arrs[k])
    out = {}
    for key, by_seed in traces.items():
        longest = max(by_seed.values(), key=lambda te: te[0].size)[0]
        m = np.full((len(by_seed), longest.size), np.nan)
        for i, (_, e1) in enumerate(by_seed.values()):
            m[i, : e1.size] = e1
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                env = np.vstack([np.nanmin(m, 0), np.nanmedian(m, 0), np.nanmax(m, 0)])
        out[key] = (longest, env)
    return out


def write_summary_rrd(runs_dir: Path, sweep_id: str) -> Path:
    """``<sweep-id>/<sweep-id>.rrd``: metric distributions over the seeds and the e1 envelope.

    The data of the registry and the traces, written by
    :func:`satexp.recording.sweep.write_sweep_rrd` (its entities and blueprint).

    Returns
    -------
    Path
    """
    import json

    try:
        from ..recording.sweep import write_sweep_rrd
    except ImportError as e:  # pragma: no cover - rerun-sdk is a dependency
        raise SatexpError(f"--record summary needs rerun-sdk ({e}); use --record none") from None
    reg = Registry(runs_dir)
    per: dict[tuple[int, str, str], tuple[list[int], list[float]]] = {}
    for r in reg.sweep_runs(sweep_id):
        if r["status"] != "ok":
            continue
        spec = json.loads(r["spec_json"])
        g, case = int(spec.get("grid_point", 0)), r["cases"]
        for k, v in r["metrics"].get(case, {}).items():
            if v is None:
                continue
            s, vals = per.setdefault((g, case, k), ([], []))
            s.append(int(r["seed"]))
            vals.append(float(v))
    try:
        return write_sweep_rrd(runs_dir / sweep_id / f"{sweep_id}.rrd", sweep_id, per, envelope(runs_dir, sweep_id))
    except ImportError as e:
        raise SatexpError(f"--record summary needs rerun-sdk ({e}); use --record none") from None
