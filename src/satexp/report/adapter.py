"""The one place where the report reaches issue 15's instruments: tuned gains, the floor, sensor noise.

Issue 15 builds ``satexp tune`` / ``satexp.tune`` (Optuna, every controller on the same budget),
``satexp floor`` / ``satexp.floor`` (direct optimal control with CasADi + IPOPT) and a measurement-noise
block.  Until they exist, every column that needs them says :data:`PENDING` -- never a number.

The adapter looks for the API in :mod:`satexp.optimize` (the package issue 15 adds) and uses only:

* ``tuned_overrides(experiment, case, runs_dir=...) -> list[str] | None``: the ``--set`` lines of the best
  parameters of a finished study (the form ``satexp run`` accepts back), None when no study exists; or,
  where only ``tune(experiment, cases=[case], runs_dir=..., holdout=False)`` exists (its ``TuneResult``
  carries ``overrides``), that -- asked only with ``satexp report --tune``, since it runs a missing study;
* ``floor(experiment, cases=[case], overrides=[...])``: a ``FloorRun`` (``solution.e_rms``, the floor's
  RMS position error) or a dict with ``metrics`` holding ``e_rms``;
* ``noise_overrides(experiment, case) -> list[str] | None``: the ``--set`` lines that put the stated,
  realistic sensor noise on that case.

Anything missing, or any error from it, leaves the column pending with the reason; the report never invents
a figure.
"""

from __future__ import annotations

import importlib
import types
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
    """``MODULE.name`` when it is a function; else the function ``name`` of the submodule ``MODULE.name``
    (issue 15 writes ``satexp.optimize.floor.floor`` and ``satexp.optimize.tune.tune``)."""
    try:
        mod = importlib.import_module(MODULE)
    except ImportError:
        return None
    fn = getattr(mod, name, None)
    if fn is None or isinstance(fn, types.ModuleType):
        try:
            sub = importlib.import_module(f"{MODULE}.{name}")
        except ImportError:
            return None
        fn = getattr(sub, name, None)
    return fn if callable(fn) and not isinstance(fn, types.ModuleType) else None


RUN_TUNE = False
"""``satexp report --tune``: ask issue 15's ``tune()`` for the tuned gains (it resumes a finished study at no
cost, and runs the spec's budget for one that does not exist yet)."""


def available() -> dict[str, bool]:
    """Which of issue 15's functions are importable now (part of the report's cache key)."""
    return {n: _api(n) is not None for n in ("tuned_overrides", "tune", "floor", "noise_overrides")} | \
        {"run_tune": RUN_TUNE}


def tuned_sets(experiment: str, case: str, runs_dir: Path, store: Path | None = None) -> list[str] | Pending:
    """The tuned ``--set`` lines of one case, or :class:`Pending`.

    Parameters
    ----------
    experiment, case : str
    runs_dir : Path
        Where the studies live.
    store : Path, optional
        Stored ``satexp verdicts`` rows (the committed ``docs/verdicts``), asked where no study is found.
    """
    fn = _api("tuned_overrides")
    tune = _api("tune")
    if fn is None and tune is None:
        return Pending()
    try:
        if fn is not None:
            sets = fn(experiment, case, runs_dir=runs_dir, **({"store": store} if store is not None else {}))
        elif RUN_TUNE:
            res = tune(experiment, cases=[case], runs_dir=runs_dir, holdout=False)[case]
            sets = list(getattr(res, "overrides", None) or [])
        else:
            return Pending(f"not tuned here (`satexp tune {experiment} --case {case}`, then "
                           "`satexp report --tune`)")
    except Exception as e:  # an instrument's failure is a pending cell with its reason, never a crash
        return Pending(f"not measured (tuning: {' '.join(str(e).split())})")
    if not sets:
        return Pending(f"not tuned yet (`satexp tune {experiment} --case {case}`)")
    return [str(s) for s in sets]


def floor_metrics(experiment: str, case: str, runs_dir: Path, sets: list[str] | None = None,
                  cache: dict[str, Any] | None = None) -> dict[str, float] | Pending:
    """The optimal-control floor for the plant, reference, limits and horizon of ``case``, or :class:`Pending`.

    Calls ``satexp.optimize.floor(experiment, cases=[case], overrides=sets)`` as issue 15's ``floor`` is
    written (it returns a ``FloorRun`` whose ``solution.e_rms`` is the floor's RMS position error, the
    metric ``e_rms`` of the controllers).  A solve is slow (IPOPT over the whole horizon), so the result is
    kept in ``cache`` (the report keeps it in its runs directory, keyed by the code hash) and asked only once.

    Returns
    -------
    dict of str to float or Pending
        ``e_rms`` (and ``J``, ``solve_s``, ``iterations`` when given), and ``trace``: ``{"t", "e1"}``, the
        floor's e1*(t) (every k-th sample, at most about 2000 points) for the figures.
    """
    fn = _api("floor")
    if fn is None:
        return Pending()
    key = f"{MODULE}/v2/{experiment}/{case}/{' '.join(sets or [])}"  # v2: with the e1*(t) trace
    if cache is not None and key in cache:
        hit = cache[key]
        return Pending(hit["pending"]) if "pending" in hit else dict(hit)
    try:
        res = fn(experiment, cases=[case], overrides=list(sets or []))
    except Exception as e:
        out: dict[str, float] | Pending = Pending(f"not measured (floor: {' '.join(str(e).split())})")
    else:
        if isinstance(res, dict):
            m = res.get("metrics") or {}
        else:
            sol = getattr(res, "solution", None)
            m = {"e_rms": getattr(sol, "e_rms", None), "J": getattr(sol, "J", None),
                 "solve_s": getattr(sol, "solve_s", None), "iterations": getattr(sol, "iterations", None)}
            if getattr(sol, "status", "ok") != "ok":
                m = {"pending": f"not measured (IPOPT: {getattr(sol, 'ipopt_status', 'failed')})"}
        if "pending" in m:
            out = Pending(str(m["pending"]))
        elif not isinstance(m.get("e_rms"), (int, float)):
            out = Pending("not measured (the floor returned no e_rms)")
        else:
            out = {k: float(v) for k, v in m.items() if isinstance(v, (int, float))}
            sol = None if isinstance(res, dict) else getattr(res, "solution", None)
            E, t = getattr(sol, "E", None), getattr(sol, "t", None)
            if E is not None and t is not None and len(t):  # e1*(t) for the figures, at most ~2000 points
                step = max(1, len(t) // 2000)
                out["trace"] = {"t": [float(x) for x in t[::step]], "e1": [float(x) for x in E[::step, 0]]}
    if cache is not None:
        cache[key] = {"pending": out.why} if isinstance(out, Pending) else dict(out)
    return out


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


def row_sets(store: Path | None, experiment: str, case: str, row: str) -> list[str] | Pending:
    """The tuned ``--set`` lines of ``case`` in the stored ``satexp verdicts`` row ``row`` (e.g. the m = 0.3
    retuning ``act-pend-gain03``, whose cases are the m = 0.5 ones with ``actuator.slope=0.3``), or Pending."""
    if _api("tuned_overrides") is None:
        return Pending()
    if store is None:
        return Pending(f"not tuned here (`satexp verdicts --rows {row}`)")
    try:
        from ..optimize.verdicts import tuned_from_rows

        sets = tuned_from_rows(Path(store), experiment, case, row=row)
    except Exception as e:
        return Pending(f"not measured (tuning: {' '.join(str(e).split())})")
    return [str(x) for x in sets] if sets else Pending(f"not tuned yet (`satexp verdicts --rows {row}`)")


def moved(sets: list[str], src: str, dst: str) -> list[str]:
    """Tuned ``case.<src>.KEY=V`` lines moved onto case ``dst`` (:func:`satexp.optimize.verdicts.move_sets`):
    a case's tuned gains evaluated unchanged on another case (the nominal actuator's on each model)."""
    from ..optimize.verdicts import move_sets

    return move_sets(sets, src, dst)
