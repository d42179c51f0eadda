"""Export the signals of a stored run as CSV or Parquet, one file per case.

The source is the run's ``signals.npz`` (keys ``<case>/<signal>`` and
``<case>/t``); the component labels come from the catalogue of each case's
resolved parameters in ``spec.json`` (``e.e1``, ``e.e2``, ``tau.tau1``,
``nn_W.W[0,0]`` ...).  Without a ``spec.json`` the columns are named
``<signal>.<k>``.  Columns: ``t`` [s], then one column per component,
``<signal>.<label>``, in catalogue order.

CSV values are written with 17 significant digits, so they read back as the
identical float64; Parquet keeps the float64 columns as they are and puts each
column's unit and description in the field metadata.  Parquet needs pyarrow
(optional; a clear error says so when it is missing).  Neither format needs
rerun.
"""

from __future__ import annotations

import csv
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from ..core.params import from_dict
from ..core.signals import SignalInfo, catalogue

SIGNALS_FILE = "signals.npz"
SPEC_FILE = "spec.json"
FORMATS = ("csv", "parquet")


class ExportError(ValueError):
    """The run cannot be exported (no signals file, unknown format, no pyarrow)."""


def _load(run_dir: Path) -> dict[str, dict[str, np.ndarray]]:
    path = run_dir / SIGNALS_FILE
    if not path.is_file():
        raise ExportError(f"{run_dir}: no {SIGNALS_FILE} (not a run directory, or the run failed before storing)")
    out: dict[str, dict[str, np.ndarray]] = {}
    try:
        with np.load(path, allow_pickle=False) as z:
            for k in z.files:
                case, _, name = k.partition("/")
                if not name:
                    raise ExportError(f"{path}: key {k!r} is not <case>/<signal>")
                out.setdefault(case, {})[name] = z[k]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:  # empty, truncated, not a zip
        if isinstance(exc, ExportError):
            raise
        raise ExportError(f"{path}: unreadable ({type(exc).__name__}: {exc or 'empty file'})") from None
    for case, d in out.items():
        if "t" not in d:
            raise ExportError(f"{path}: case {case!r} has no time column {case}/t")
    return out


def _catalogues(run_dir: Path) -> dict[str, list[SignalInfo]]:
    """Each case's catalogue from ``spec.json`` (empty if absent).

    Raises
    ------
    ExportError
        A ``spec.json`` that is there but not a run spec (not JSON, a list, cases without params).
    """
    path = run_dir / SPEC_FILE
    if not path.is_file():
        return {}
    try:
        spec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise ExportError(f"{path}: unreadable ({type(e).__name__}: {e})") from None
    cases = spec.get("cases") if isinstance(spec, dict) else None
    if not isinstance(cases, dict):
        raise ExportError(f"{path}: expected a JSON object with a 'cases' object, got "
                          f"{type(spec).__name__ if not isinstance(spec, dict) else 'no cases'}")
    try:
        return {c: catalogue(from_dict(v["params"])) for c, v in cases.items()}
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise ExportError(f"{path}: cases: expected {{case: {{params: {{...}}}}}} ({type(e).__name__}: {e})") from None


def columns_of(case_signals: dict[str, np.ndarray], infos: list[SignalInfo] | None = None) -> list[tuple[str, np.ndarray, dict[str, str]]]:
    """The export columns of one case: ``(name, 1-D float64 array, metadata)``.

    Parameters
    ----------
    case_signals : dict of str to ndarray
        ``{"t": ..., signal: ...}`` of one case.
    infos : list of SignalInfo, optional
        The case's catalogue (for labels, units and order).

    Returns
    -------
    list of (str, ndarray, dict)
    """
    t = np.asarray(case_signals["t"], dtype=np.float64)
    n = t.shape[0]
    cols: list[tuple[str, np.ndarray, dict[str, str]]] = [("t", t, {"unit": "s", "doc": "simulated time"})]
    by_name = {s.name: s for s in infos or []}
    order = [s.name for s in infos or [] if s.name in case_signals]
    order += [k for k in case_signals if k != "t" and k not in order]
    for name in order:
        a = np.asarray(case_signals[name], dtype=np.float64).reshape(n, -1)
        info = by_name.get(name)
        if info is not None and info.width == a.shape[1]:
            labels = list(info.labels)
            meta = {"unit": info.unit, "doc": info.doc}
        else:
            labels = [str(k) for k in range(a.shape[1])]
            meta = {"unit": "", "doc": ""}
        for k, lab in enumerate(labels):
            cols.append((f"{name}.{lab}", a[:, k], meta))
    return cols


def _write_csv(path: Path, cols: list[tuple[str, np.ndarray, dict[str, str]]]) -> None:
    header = io.StringIO()
    csv.writer(header, lineterminator="\n").writerow([c[0] for c in cols])
    data = np.column_stack([c[1] for c in cols]) if cols else np.zeros((0, 0))
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(header.getvalue())
        np.savetxt(f, data, fmt="%.17g", delimiter=",")


def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa  # type: ignore[import-untyped]
        import pyarrow.parquet as pq  # type: ignore[import-untyped]
    except ImportError:
        raise ExportError("Parquet export needs pyarrow: pip install pyarrow (or use --format csv)") from None
    return pa, pq


def _write_parquet(path: Path, cols: list[tuple[str, np.ndarray, dict[str, str]]], meta: dict[str, Any]) -> None:
    pa, pq = _pyarrow()
    fields = [pa.field(name, pa.float64(), metadata={k: v for k, v in m.items() if v}) for name, _, m in cols]
    table = pa.Table.from_arrays([pa.array(a) for _, a, _ in cols],
                                 schema=pa.schema(fields, metadata={k: json.dumps(v) for k, v in meta.items()}))
    pq.write_table(table, path)


def export_run(run_dir: Path, fmt: str, out_dir: Path | None = None) -> list[Path]:
    """Write a run's signals as one CSV or Parquet file per case.

    Parameters
    ----------
    run_dir : Path
        The run directory (with ``signals.npz`` and, for labels, ``spec.json``).
    fmt : {"csv", "parquet"}
    out_dir : Path, optional
        Where to write; default ``<run_dir>/export``.

    Returns
    -------
    list of Path
        ``<out_dir>/<case>.<fmt>``, in case order.

    Raises
    ------
    ExportError
        Unknown format, no ``signals.npz``, or Parquet without pyarrow.
    """
    fmt = fmt.lower()
    if fmt not in FORMATS:
        raise ExportError(f"unknown export format {fmt!r}; expected one of {', '.join(FORMATS)}")
    if fmt == "parquet":
        _pyarrow()
    run_dir = Path(run_dir)
    data = _load(run_dir)
    cats = _catalogues(run_dir)
    out_dir = Path(out_dir) if out_dir is not None else run_dir / "export"
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for case, sig in data.items():
        cols = columns_of(sig, cats.get(case))
        path = out_dir / f"{case}.{fmt}"
        tmp = path.with_name(path.name + ".part")
        if fmt == "csv":
            _write_csv(tmp, cols)
        else:
            _write_parquet(tmp, cols, {"run": run_dir.name, "case": case})
        tmp.replace(path)
        paths.append(path)
    return paths
