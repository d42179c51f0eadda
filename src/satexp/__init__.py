"""satexp: reproduce, check and extend Gao (2005), NN compensation of actuator saturation.

Data path: spec (:mod:`satexp.experiments.spec`) -> :class:`~satexp.core.params.Params` ->
weights from the seed (:mod:`satexp.core.weights`) -> engine (:mod:`satexp.engines`:
C core through :mod:`satexp.engines.cbinding`, or :mod:`satexp.engines.reference`: numpy)
-> signals (:mod:`satexp.core.signals`, :class:`~satexp.core.result.SimResult`)
-> metrics (:mod:`satexp.experiments.metrics`), runs and registry (:mod:`satexp.runs`)
and recording (:mod:`satexp.recording`).

The Python API (:mod:`satexp.api`): :func:`satexp.run` runs an experiment as
``satexp run`` does and returns its signals, metrics and parameters;
:func:`satexp.simulate` runs one closed loop; :func:`satexp.tune` tunes the
controllers of an experiment on the same budget (Optuna), :func:`satexp.floor`
solves its optimal-control floor (CasADi + IPOPT) -- docs/tuning.md -- and
:func:`satexp.report` generates the reproduction report and returns the numbers behind its tables.
"""

from typing import Any

from ._version import __version__
__all__ = ["__version__", "floor", "report", "run", "simulate", "tune"]


def __getattr__(name: str) -> Any:  # lazy, so `import satexp` (and the CLI) stays light
    if name in ("run", "simulate", "RunResult", "CaseResult"):
        from . import api

        return getattr(api, name)
    if name == "tune":
        from .optimize.tune import tune

        return tune
    if name == "floor":
        from .optimize.floor import floor

        return floor
    if name == "report":  # satexp.report(...): the package satexp.report, callable as its report() function
        import importlib

        return importlib.import_module(".report", __name__)
    raise AttributeError(f"module 'satexp' has no attribute {name!r}")
