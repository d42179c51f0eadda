"""``export_run``: a run's signals.npz as CSV or Parquet, one file per case, exact values."""

from __future__ import annotations

import builtins
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from satexp.recording.export import ExportError, export_run
from satexp.core.params import defaults
from satexp.core.signals import catalogue

ROOT = Path(__file__).resolve().parents[1]


def make_run(tmp_path: Path, with_spec: bool = True, n: int = 257) -> tuple[Path, dict]:
    """A run directory with signals.npz (+ spec.json) of two flexible-link cases."""
    d = tmp_path / "run"
    d.mkdir()
    p = defaults("flexible")
    rng = np.random.default_rng(0)
    arrs, data = {}, {}
    for case in ("pd", "nn"):
        t = np.arange(n) * p.dt
        arrs[f"{case}/t"] = t
        data[case] = {"t": t}
        for s in catalogue(p):
            a = rng.standard_normal((n, s.width)) * 10.0 ** rng.integers(-9, 4)
            a = a[:, 0].copy() if s.width == 1 else a
            arrs[f"{case}/{s.name}"] = a
            data[case][s.name] = a
    if n > 4:
        arrs["nn/tau"][3] = np.nan
        arrs["nn/tau"][4] = -0.0
    np.savez(d / "signals.npz", **arrs)
    if with_spec:
        spec = {"cases": {c: {"params": p.to_dict()} for c in ("pd", "nn")}}
        (d / "spec.json").write_text(json.dumps(spec))
    return d, data


def expected_columns() -> list[str]:
    cols = ["t"]
    for s in catalogue(defaults("flexible")):
        cols += [f"{s.name}.{lab}" for lab in s.labels]
    return cols


def test_csv_exact(tmp_path):
    d, data = make_run(tmp_path)
    paths = export_run(d, "csv")
    assert paths == [d / "export" / "pd.csv", d / "export" / "nn.csv"]
    for case, path in zip(("pd", "nn"), paths):
        with open(path, newline="") as f:
            header = next(csv.reader(f))
        assert header == expected_columns()
        assert "nn_W.W[0,0]" in header  # a label with a comma survives (quoted)
        vals = np.loadtxt(path, delimiter=",", skiprows=1)
        k = 1
        np.testing.assert_array_equal(vals[:, 0], data[case]["t"])
        for s in catalogue(defaults("flexible")):
            a = data[case][s.name].reshape(len(data[case]["t"]), -1)
            got = vals[:, k:k + s.width]
            k += s.width
            assert got.tobytes() == a.tobytes(), s.name  # 17 significant digits: exact float64
    assert not list((d / "export").glob("*.part"))


def test_parquet_exact_with_units(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    d, data = make_run(tmp_path)
    paths = export_run(d, "parquet")
    t = pq.read_table(paths[1])
    assert t.column_names == expected_columns()
    assert t.schema.field("tau.tau1").metadata[b"unit"] == "N·m".encode()
    assert t.schema.field("t").metadata[b"unit"] == b"s"
    assert json.loads(t.schema.metadata[b"case"]) == "nn"
    tau = t.column("tau.tau1").to_numpy()
    assert tau.tobytes() == data["nn"]["tau"].tobytes()
    w = np.column_stack([t.column(f"nn_W.W[{i},0]").to_numpy() for i in range(11)])
    assert w.tobytes() == data["nn"]["nn_W"].tobytes()


def test_without_spec_columns_are_numbered(tmp_path):
    d, _ = make_run(tmp_path, with_spec=False, n=5)
    (path,) = [p for p in export_run(d, "csv") if p.stem == "pd"]
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    assert header[:4] == ["t", "xd.0", "xd.1", "x.0"]
    assert "nn_W.20" not in header and "nnf_W.20" in header


def test_errors_are_one_line(tmp_path, monkeypatch):
    d, _ = make_run(tmp_path)
    with pytest.raises(ExportError, match="unknown export format 'xls'; expected one of csv, parquet"):
        export_run(d, "xls")
    with pytest.raises(ExportError, match="no signals.npz"):
        export_run(tmp_path, "csv")
    real_import = builtins.__import__

    def no_pyarrow(name, *a, **k):
        if name.startswith("pyarrow"):
            raise ImportError("no pyarrow")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    with pytest.raises(ExportError, match="Parquet export needs pyarrow") as ei:
        export_run(d, "parquet")
    assert "\n" not in str(ei.value)
    assert not (d / "export" / "pd.parquet").exists()


def test_export_does_not_import_rerun(tmp_path):
    d, _ = make_run(tmp_path, n=3)
    code = (f"import sys; from satexp.recording.export import export_run; export_run({str(d)!r}, 'csv'); "
            "assert 'rerun' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, env={**os.environ, "PYTHONPATH": str(ROOT / "src")})
