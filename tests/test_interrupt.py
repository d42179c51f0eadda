"""Ctrl-C during a python-engine case keeps that case's partial signals and a registry row."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from satexp import experiments, runs
from satexp.engines.reference import sim as reference


def test_interrupt_mid_case_keeps_partial_signals(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    calls = {"n": 0}
    real = reference.advance

    def advance(*a: object, **k: object) -> None:
        calls["n"] += 1
        if calls["n"] == 150:
            raise KeyboardInterrupt
        return real(*a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(reference, "advance", advance)
    spec = experiments.load_experiment("pendulum")
    req = runs.make_request(spec, seed=0, engine="python", overrides=[])
    summary = runs.run(req, tmp_path, record=False)
    assert summary.status == "interrupted"
    sig = np.load(summary.run_dir / "signals.npz")
    first = list(req.cases)[0]
    assert sig[f"{first}/t"].shape[0] == 150  # samples 0..149 were computed and kept
    assert np.all(np.isfinite(sig[f"{first}/x"]))
    with sqlite3.connect(tmp_path / "registry.sqlite") as db:
        (status,) = db.execute("SELECT status FROM runs WHERE run_id = ?", (summary.run_id,)).fetchone()
    assert status == "interrupted"
