"""Tuning and the optimal-control floor: ``satexp tune`` and ``satexp floor`` (docs/tuning.md).

* :mod:`~satexp.experiments.space` -- the ``[tune]`` table of a spec: search spaces per case;
* :mod:`~satexp.optimize.tune` -- :func:`~satexp.optimize.tune.tune`: an Optuna study per
  controller, its trials on the executors of ``satexp sweep``, each trial a registry row;
* :mod:`~satexp.optimize.floor` -- :func:`~satexp.optimize.floor.floor`: direct optimal
  control (CasADi + IPOPT) in the simulator's own discretisation, warm-started from the
  best controller;
* :mod:`~satexp.optimize.models` -- the CasADi plant models: each plant block's ``casadi_model``,
  found through the block registry, and the simulator's RK4 step on it.

Optuna and CasADi are imported only inside the functions that need them.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any


def set_texts(overrides: Iterable[str] | Mapping[str, Any]) -> list[str]:
    """The ``--set`` text of API overrides, as a study or floor run stores them in its definition.

    Parameters
    ----------
    overrides : iterable of str, or mapping
        ``["nn.S=10"]`` or ``{"nn.S": 10, "controller.Kv": [12.0]}`` (numpy scalars and arrays
        are written as the numbers they hold).

    Returns
    -------
    list of str
        One ``key=value`` line per override; values as JSON, which ``satexp run --set`` reads back.
    """
    import json

    def plain(v: Any) -> Any:
        return v.tolist() if hasattr(v, "tolist") else v

    if isinstance(overrides, Mapping):
        return [f"{k}={json.dumps(plain(v))}" for k, v in overrides.items()]
    if isinstance(overrides, str):
        return [overrides]
    return [str(o) for o in overrides]


def tuned_overrides(experiment: str, case: str, runs_dir: Any = None, overrides: Any = (),
                    sampler_seed: int = 0, engine: str = "c", train_seeds: list[int] | None = None,
                    holdout_seeds: list[int] | None = None, objective: str | None = None,
                    batch: int | None = None, store: Any = None) -> list[str] | None:
    """The ``--set`` lines of a finished study's best parameters, without running anything.

    The study is the one ``satexp tune EXP --case CASE`` (with these overrides, sampler seed and
    engine, the spec's objective and seeds) creates; its ``result.json`` is written when the study
    finishes.  Used by the report (:mod:`satexp.report.adapter`).

    Parameters
    ----------
    experiment, case : str
    runs_dir : path, optional
        Default ``$SATEXP_RUNS_DIR`` or ``./runs``.
    overrides : iterable of str, or mapping
        The ``--set`` overrides the study was run with.
    sampler_seed : int
    engine : {"c", "python"}
    train_seeds, holdout_seeds, objective, batch : optional
        As :func:`satexp.tune` (default: the spec's); they are part of the study's identity.
    store : path, optional
        Stored ``satexp verdicts`` rows (e.g. the committed ``docs/verdicts``): where no finished
        study is found (none run here, or the spec's text changed since), the row's tuned gains
        for ``case`` (without ``overrides``: the rows are tuned on the spec as it is).

    Returns
    -------
    list of str or None
        None when no finished study exists.

    Raises
    ------
    SatexpError
        Unknown experiment or case, no search space (one line).
    """
    import json
    from pathlib import Path

    from .. import runs
    from ..experiments import load_experiment
    from .tune import BATCH, RESULT, plan

    spec = load_experiment(experiment)
    pl = plan(spec, case, set_texts(overrides), train_seeds=train_seeds, holdout_seeds=holdout_seeds,
              objective=objective, sampler_seed=sampler_seed, batch=BATCH if batch is None else batch,
              engine=engine)
    rd = Path(runs_dir) if runs_dir is not None else runs.runs_dir_default()
    f = rd / pl.study_id / RESULT
    if not f.is_file():
        if store is None or set_texts(overrides):
            return None
        from .verdicts import tuned_from_rows

        return tuned_from_rows(Path(store), experiment, case)
    sets = json.loads(f.read_text(encoding="utf-8")).get("overrides") or []
    return [str(s) for s in sets] or None


def noise_overrides(experiment: str, case: str) -> list[str] | None:
    """The ``--set`` lines of the stated, realistic sensor noise of ``experiment``'s plant for ``case``.

    Read from the spec's ``[noise]`` table (:func:`satexp.experiments.space.check_noise`: a sensor kind
    other than ``none``, its sigmas, and the ``reason`` for that level; per-case fields in
    ``[noise.case.<case>]``).  Used by the report (:mod:`satexp.report.adapter`).

    Parameters
    ----------
    experiment, case : str

    Returns
    -------
    list of str or None
        ``["sensor.kind=\\"white\\"", "sensor.sigma_q=0.001", ...]`` (the form ``satexp run --set``
        accepts), or None when the spec states no noise level.

    Raises
    ------
    SatexpError
        Unknown experiment or case (one line).
    """
    from ..errors import SatexpError
    from ..experiments import load_experiment
    from ..experiments.space import noise_fields

    spec = load_experiment(experiment)
    if case not in spec.cases:
        raise SatexpError(f"{experiment}: unknown case {case!r} (cases: {', '.join(spec.cases)})")
    fields = noise_fields(spec, case)
    if not fields:
        return None
    return set_texts({f"sensor.{k}": v for k, v in fields.items()})
