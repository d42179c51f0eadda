"""Rerunning a stored run from its ``spec.json`` and comparing the signals bit for bit."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import SatexpError
from .compute import RunOutput, compute
from .request import RunRequest
from .store import SPEC_FILE, load_signals, read_json


@dataclass
class RerunReport:
    """Verdict of :func:`rerun`."""

    identical: bool
    compared: int
    differences: list[str]
    status: str


def compare_signals(stored: dict[str, dict[str, np.ndarray]], out: RunOutput) -> tuple[int, list[str]]:
    """Bit-for-bit comparison of every signal (and ``t``) of every case.

    Returns
    -------
    (int, list of str)
        Number of arrays compared, one line per difference.
    """
    diffs: list[str] = []
    n = 0
    for c, arrs in stored.items():
        if c not in out.cases:
            diffs.append(f"case {c!r}: not recomputed")
            continue
        r = out.cases[c].result
        new = dict(r.signals, t=r.t)
        for k, a in arrs.items():
            n += 1
            if k not in new:
                diffs.append(f"{c}/{k}: missing in the rerun")
                continue
            b = np.asarray(new[k])
            if a.shape != b.shape or a.dtype != b.dtype:
                diffs.append(f"{c}/{k}: shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}")
            elif a.tobytes() != b.tobytes():
                bad = np.flatnonzero((a != b).reshape(a.shape[0], -1).any(axis=1)) if a.ndim else np.array([0])
                i = int(bad[0]) if bad.size else 0
                with np.errstate(invalid="ignore"):
                    md = float(np.nanmax(np.abs(a.astype(np.float64) - b.astype(np.float64))))
                diffs.append(f"{c}/{k}: differs from sample {i} on (max |diff| {md:.3g})")
        for k in new:
            if k not in arrs:
                diffs.append(f"{c}/{k}: not in the stored run")
    for c in out.cases:
        if c not in stored:
            diffs.append(f"case {c!r}: not in the stored run")
    return n, diffs


def rerun(run_dir: Path, on_case: Callable[[str, str], None] | None = None) -> RerunReport:
    """Recompute a stored run from its ``spec.json`` (same params, seed, engine) and compare.

    Parameters
    ----------
    run_dir : Path

    Returns
    -------
    RerunReport
    """
    spec = read_json(run_dir / SPEC_FILE)
    if not spec:
        raise SatexpError(f"{run_dir}: no {SPEC_FILE}")
    req = RunRequest.from_spec_dict(spec)
    stored = load_signals(run_dir)
    req.cases = {c: p for c, p in req.cases.items() if c in stored}
    out = compute(req, on_case)
    n, diffs = compare_signals(stored, out)
    return RerunReport(not diffs, n, diffs, out.status)
