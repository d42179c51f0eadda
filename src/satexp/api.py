"""The Python API for notebooks and scripts: :func:`run` and :func:`simulate`.

Both go through the same code as the CLI (``satexp run``): the experiment's
spec is resolved by :mod:`satexp.experiments.spec` (with the same one-line
errors), the request is built by :func:`satexp.runs.make_request`, and the
cases are computed by :func:`satexp.runs.compute` -- or, when a runs
directory or a recording is asked for, stored and registered by
:func:`satexp.runs.run` exactly as the CLI does.

Examples
--------
>>> import satexp
>>> res = satexp.run("pendulum", seed=0, overrides={"t_final": 5.0})   # doctest: +SKIP
>>> res["nn"].metrics["e1_rms"], res["nn"].signals["e"].shape           # doctest: +SKIP
>>> p = res["nn"].params.replace(controller={"Kv": [20.0]})              # doctest: +SKIP
>>> r = satexp.simulate(p, seed=0)                                       # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .core.params import Params
from .core.result import SimResult
from .core.weights import Weights, weights_for

__all__ = ["CaseResult", "RunResult", "run", "simulate"]


@dataclass
class CaseResult:
    """One case of a run.

    Attributes
    ----------
    name : str
    params : Params
        The resolved parameters.
    t : ndarray, shape (n,)
        Sample times.
    signals : dict of str to ndarray
        Every signal of :func:`satexp.core.signals.catalogue` (shape (n,) or (n, width)).
    metrics : dict of str to float
        :func:`satexp.experiments.metrics.case_metrics` (docs/metrics.md).
    status : str
        ``"ok"``, ``"diverged"`` or ``"interrupted"``.
    message : str
    """

    name: str
    params: Params
    t: np.ndarray
    signals: dict[str, np.ndarray]
    metrics: dict[str, float]
    status: str = "ok"
    message: str = ""


@dataclass
class RunResult:
    """What :func:`run` returns: every case, indexable by name.

    Attributes
    ----------
    experiment : str
    seed : int or "appendix"
    engine : str
    status : str
        ``"ok"``, ``"diverged"`` or ``"interrupted"``.
    message : str
    cases : dict of str to CaseResult
    run_id : str or None
        The registry id when the run was stored (``runs_dir`` or ``record``).
    run_dir : Path or None
    """

    experiment: str
    seed: int | str
    engine: str
    status: str
    message: str
    cases: dict[str, CaseResult] = field(default_factory=dict)
    run_id: str | None = None
    run_dir: Path | None = None

    def __getitem__(self, case: str) -> CaseResult:
        return self.cases[case]

    def __iter__(self) -> Any:
        return iter(self.cases)


def _plain(v: Any, key: str) -> Any:
    """An override value as plain Python: numpy scalars and arrays (np.float32, np.int64, np.ndarray) too.

    Raises
    ------
    SatexpError
        A value that is not a number, bool, string, or a (nested) list of them.
    """
    from .errors import SatexpError

    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    if isinstance(v, np.ndarray):
        if v.dtype.kind not in "biuf":
            raise SatexpError(f"overrides[{key!r}]: expected a numeric array, got dtype {v.dtype}")
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [_plain(x, key) for x in v]
    if isinstance(v, (int, float, str)):
        return v
    if isinstance(v, Mapping):
        return {str(k): _plain(x, f"{key}.{k}") for k, x in v.items()}
    raise SatexpError(f"overrides[{key!r}]: expected a number, bool, string or list, got {type(v).__name__}")


def _plain_overrides(overrides: Iterable[str] | Mapping[str, Any]) -> Iterable[str] | Mapping[str, Any]:
    """The API's overrides with numpy values made plain (:func:`_plain`); ``--set`` strings unchanged.

    Raises
    ------
    SatexpError
        Neither a mapping nor an iterable of ``"KEY=VALUE"`` strings.
    """
    from .errors import SatexpError

    if isinstance(overrides, Mapping):
        return {k: _plain(v, str(k)) for k, v in overrides.items()}
    if isinstance(overrides, str):
        return [overrides]
    if not isinstance(overrides, Iterable):
        raise SatexpError(f"overrides: expected a mapping or a list of 'KEY=VALUE' strings, "
                          f"got {type(overrides).__name__}")
    return [str(o) for o in overrides]


def _seed(seed: Any) -> int | str:
    """A seed as the CLI's ``--seed`` takes it: a non-negative integer (numpy too) or ``"appendix"``.

    Raises
    ------
    SatexpError
        ``-1``, ``"abc"``, ``1.5``, ``True``: one line.
    """
    from .errors import SatexpError

    if isinstance(seed, str) and seed == "appendix":
        return seed
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)) and seed >= 0:
        return int(seed)
    raise SatexpError(f"seed={seed!r}: expected a non-negative integer or 'appendix'")


def run(experiment: str, seed: int | str = 0, cases: list[str] | None = None,
        overrides: Iterable[str] | Mapping[str, Any] = (), engine: str = "c", record: bool = False,
        runs_dir: str | Path | None = None) -> RunResult:
    """Run an experiment, as ``satexp run`` does, and return its signals, metrics and parameters.

    Parameters
    ----------
    experiment : str
        A name from ``satexp list`` (a spec file ``<name>.toml``).
    seed : int or "appendix" or None
        Seed of the first-layer weights (``"appendix"``: Appendix A's ``srand(10000)``; None: the spec's).
    cases : list of str, optional
        Only these cases; default every case of the spec.
    overrides : iterable of str, or mapping
        ``--set`` overrides: ``["nn.S=10", "case.nn.controller.Kv=[12]"]`` or
        ``{"nn.S": 10, "t_final": 5.0}``.
    engine : {"c", "python"}
        The C core or the numpy reference.
    record : bool
        Also write the Rerun recording (needs a runs directory: ``runs_dir``,
        else ``$SATEXP_RUNS_DIR`` or ``./runs``).
    runs_dir : str or Path, optional
        Store the run there (run folder and registry row), as the CLI does.
        Default with ``record=False``: compute in memory, store nothing.

    Returns
    -------
    RunResult

    Raises
    ------
    satexp.errors.SatexpError
        A bad experiment name, case, override or parameter: one line naming it.
    """
    from . import runs
    from .experiments import load_experiment

    from .runs.plan import make_plan

    req = make_plan(load_experiment(experiment), seeds=None if seed is None else [_seed(seed)], cases=cases,
                    overrides=_plain_overrides(overrides), engine=engine).request()
    if runs_dir is None and not record:
        from .runs.limits import check_run

        check_run(req.cases.values(), 1, False, None, origin=f"satexp.run({experiment!r})")
        out = runs.compute(req)
        res = RunResult(req.experiment, req.seed, req.engine, out.status, out.message)
        for name, o in out.cases.items():
            res.cases[name] = CaseResult(name, o.params, o.result.t, o.result.signals, o.metrics,
                                         o.result.status, o.result.message)
        return res
    summary = runs.run(req, Path(runs_dir) if runs_dir is not None else runs.runs_dir_default(), record=record)
    _, stored = runs.load_results(summary.run_dir)
    mets = summary.metrics.get("cases", {})
    res = RunResult(req.experiment, req.seed, req.engine, summary.status, summary.message,
                    run_id=summary.run_id, run_dir=summary.run_dir)
    for name, (p, r) in stored.items():
        m = {k: (float("nan") if v is None else float(v)) for k, v in mets.get(name, {}).get("metrics", {}).items()}
        res.cases[name] = CaseResult(name, p, r.t, r.signals, m, r.status, r.message)
    return res


def simulate(params: Params, weights: Weights | int | str = 0, engine: str = "c", *,
             seed: int | str | None = None) -> SimResult:
    """Simulate one closed loop over its horizon (the engine call of every run).

    Parameters
    ----------
    params : Params
        Built in code or taken from :func:`run`'s result; validated here with
        the same one-line errors as a spec (:class:`satexp.core.params.ParamError`).
    weights : Weights, int or "appendix"
        The first-layer weights, or the seed to draw them from
        (:func:`satexp.core.weights.weights_for`).
    engine : {"c", "python"}
    seed : int or "appendix", optional
        The seed, by name (``simulate(p, seed=0)``, as in the README); not together with ``weights``.

    Returns
    -------
    SimResult
        Every signal; on divergence the samples computed so far and
        ``status="diverged"``.
    """
    from .engines import simulate as _simulate

    from .errors import SatexpError

    if not isinstance(params, Params):
        raise SatexpError(f"simulate: expected a satexp Params, got {type(params).__name__}")
    if seed is not None:
        if isinstance(weights, Weights) or weights != 0:
            raise SatexpError("simulate: give the weights or a seed, not both")
        weights = seed
    if engine not in ("c", "python"):
        raise SatexpError(f"engine={engine!r}: expected 'c' or 'python'")
    params.ensure_valid()  # a Params from a spec or run() is validated already; one built or edited in code is checked
    w = weights if isinstance(weights, Weights) else weights_for(params, _seed(weights))
    return _simulate(params, w, engine=engine)
