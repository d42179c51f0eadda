"""The one place where the report reaches issue 15's instruments: tuned gains, the floor, sensor noise.

Issue 15 builds ``satexp tune`` / ``satexp.tune`` (Optuna, every controller on the same budget),
``satexp floor`` / ``satexp.floor`` (direct optimal control with CasADi + IPOPT) and a measurement-noise
block.  Until they exist, every column that needs them says :data:`PENDING` -- never a number.

The adapter looks for the API in :mod:`satexp.optimize` (the package issue 15 adds) and uses only:

* ``tuned_overrides(experiment, case, runs_dir=...) -> list[str] | None``: the ``--set`` lines of the best
  parameters of a finished study (the form ``satexp run`` accepts back), None when no study exists;
* ``floor(experiment, case=..., runs_dir=...)``: an object or dict with ``metrics`` (the floor run's metrics,
  ``e_rms`` among them);
* ``noise_overrides(experiment, case) -> list[str] | None``: the ``--set`` lines that put the stated,
  realistic sensor noise on that case.

Anything missing, or any error from it, leaves the column pending with the reason; the report never invents
a figure.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PENDING = "not measured yet (issue 15)"
"""What a cell shows while its instrument does not exist."""

MODULE = "satexp.optimize"


@dataclass
class Pending:
    """A value that is not measured; ``why`` says what is missing."""

    why: str = PENDING

    def __str__(self) -> str:
        return self.why


def _api(name: str) -> Any:
    try:
        mod = importlib.import_module(MODULE)
    except ImportError:
        return None
    return getattr(mod, name, None)


def available() -> dict[str, bool]:
    """Which of issue 15's functions are importable now (part of the report's cache key)."""
    return {n: _api(n) is not None for n in ("tuned_overrides", "floor", "noise_overrides")}


def tuned_sets(experiment: str, case: str, runs_dir: Path) -> list[str] | Pending:
    """The tuned ``--set`` lines of one case, or :class:`Pending`.

    Parameters
    ----------
    experiment, case : str
    runs_dir : Path
        Where the studies live.
    """
    fn = _api("tuned_overrides")
    if fn is None:
        return Pending()
    try:
        sets = fn(experiment, case, runs_dir=runs_dir)
    except Exception as e:  # an instrument's failure is a pending cell with its reason, never a crash
        return Pending(f"not measured (tuning: {type(e).__name__}: {e})")
    if not sets:
        return Pending(f"not tuned yet (`satexp tune {experiment} --case {case}`)")
    return [str(s) for s in sets]


def floor_metrics(experiment: str, case: str, runs_dir: Path) -> dict[str, float] | Pending:
    """The optimal-control floor's metrics for the plant, reference and limits of ``case``, or :class:`Pending`."""
    fn = _api("floor")
    if fn is None:
        return Pending()
    try:
        res = fn(experiment, case=case, runs_dir=runs_dir)
    except Exception as e:
        return Pending(f"not measured (floor: {type(e).__name__}: {e})")
    m = res.get("metrics") if isinstance(res, dict) else getattr(res, "metrics", None)
    if not isinstance(m, dict) or "e_rms" not in m:
        return Pending("not measured (floor returned no e_rms)")
    return {k: float(v) for k, v in m.items() if isinstance(v, (int, float))}


def noise_sets(experiment: str, case: str) -> list[str] | Pending:
    """The ``--set`` lines that add the stated sensor noise to ``case``, or :class:`Pending`."""
    fn = _api("noise_overrides")
    if fn is None:
        return Pending("not measured yet (issue 15: no sensor-noise block)")
    try:
        sets = fn(experiment, case)
    except Exception as e:
        return Pending(f"not measured (noise: {type(e).__name__}: {e})")
    return [str(s) for s in sets] if sets else Pending("not measured (no noise level stated for this plant)")
