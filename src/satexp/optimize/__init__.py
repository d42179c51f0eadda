"""Tuning and the optimal-control floor: ``satexp tune`` and ``satexp floor`` (docs/tuning.md).

* :mod:`~satexp.experiments.space` -- the ``[tune]`` table of a spec: search spaces per case;
* :mod:`~satexp.optimize.tune` -- :func:`~satexp.optimize.tune.tune`: an Optuna study per
  controller, its trials on the executors of ``satexp sweep``, each trial a registry row;
* :mod:`~satexp.optimize.floor` -- :func:`~satexp.optimize.floor.floor`: direct optimal
  control (CasADi + IPOPT) in the simulator's own discretisation, warm-started from the
  best controller;
* :mod:`~satexp.optimize.models` -- the CasADi plant models.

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
