"""The reproduction report: every claim of the dissertation measured over seeds (``satexp report``).

* :mod:`~satexp.report.quotes` -- the claims in the text's words, with their sections;
* :mod:`~satexp.report.plan` -- the readings, the verdict rule, the sweeps behind every table;
* :mod:`~satexp.report.adapter` -- the one door to issue 15's tuned gains, floor and noise (pending until
  they exist);
* :mod:`~satexp.report.build` -- run or reuse the sweeps, aggregate, decide the verdicts;
* :mod:`~satexp.report.plots`, :mod:`~satexp.report.render` -- matplotlib figures, Markdown and one
  self-contained HTML page (Jinja2 templates in ``templates/``).

``satexp.report`` is this package *and* the function: the package module is callable, so
``satexp.report(seeds="0:10")`` calls :func:`report` whether or not a submodule was imported first.
"""

from __future__ import annotations

import sys
import types
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = ["report"]


def report(experiments: Iterable[str] = (), seeds: str | Iterable[int] = "0:50", out: str | Path = "docs/report",
           runs_dir: str | Path | None = None, sets: Iterable[str] = (), gain_seeds: str | Iterable[int] = "0:20",
           engine: str = "c", workers: int | None = None, gain_study: bool = True, plots: bool = True,
           progress: bool = False, tune: bool = False, verdicts: str | Path | None = None) -> dict[str, Any]:
    """Generate the reproduction report (or find it current) and return the numbers behind every table.

    Parameters
    ----------
    experiments : iterable of str
        Only the sections of these experiments (``pendulum``, ``twolink``, ``flexible_sine``,
        ``flexible_accel``, ``antiwindup``, ``actuators``); default every one.
    seeds : "A:B" or iterable of int
        Seeds of the claim and actuator tables (default 0..49).
    out : str or Path
        Where ``report.md``, ``report.html``, ``report.json`` and ``img/`` go.
    runs_dir : str or Path, optional
        Default ``$SATEXP_RUNS_DIR`` or ``./runs``; the report's sweeps live in ``RUNS_DIR/report/<code>/``.
    sets : iterable of str
        ``--set`` overrides for every sweep (``["t_final=2"]`` for a quick look).
    gain_seeds : "A:B" or iterable of int
        Seeds of the gain study (default 0..19).
    engine : {"c", "python"}
    workers : int, optional
        Processes of the sweeps' pool (default: the cores).
    gain_study, plots, progress : bool
    tune : bool
        Ask issue 15's ``tune()`` for the tuned gains of every controller (resumes finished studies; runs
        the spec's budget for missing ones).
    verdicts : str or Path, optional
        Stored ``satexp verdicts`` rows (the committed ``docs/verdicts``): the tuned gains of a
        controller where no study is found in ``runs_dir`` (``satexp report`` passes the checkout's).

    Returns
    -------
    dict
        Pandas-free: ``meta``, ``rule``, ``claims`` (per section: ``rows`` with ``stats`` per metric --
        ``n``, ``mean``, ``lo``, ``hi``, ``min``, ``max``, ``std`` --, ``tests``, ``verdict``, ``reason``,
        ``feasibility``), ``actuators``, ``gain_study`` (numpy arrays ``ratio_lam``, ``feasible_lam``,
        ``ratio_S``, ``feasible_S`` ...), ``plots``.

    Raises
    ------
    satexp.errors.SatexpError
        A bad experiment, seed range or override (one line).
    """
    from ..runs import parse_seed_range, runs_dir_default
    from . import adapter
    from .build import Options, build

    def seeds_of(s: str | Iterable[int]) -> list[int]:
        return list(parse_seed_range(s)) if isinstance(s, str) else [int(x) for x in s]

    opts = Options(experiments=list(experiments), seeds=seeds_of(seeds), gain_seeds=seeds_of(gain_seeds),
                   sets=list(sets), out=Path(out), runs_dir=Path(runs_dir) if runs_dir else runs_dir_default(),
                   engine=engine, workers=workers, gain_study=gain_study, plots=plots, progress=progress,
                   verdicts=Path(verdicts) if verdicts is not None else None)
    adapter.RUN_TUNE = tune
    return build(opts)


class _CallableModule(types.ModuleType):
    """The package, callable as :func:`report` (so ``satexp.report(...)`` works once the package is imported)."""

    def __call__(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        return report(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
