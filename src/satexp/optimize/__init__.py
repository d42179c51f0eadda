"""Tuning and the optimal-control floor: ``satexp tune`` and ``satexp floor`` (docs/tuning.md).

* :mod:`~satexp.optimize.space` -- the ``[tune]`` table of a spec: search spaces per case;
* :mod:`~satexp.optimize.tune` -- :func:`~satexp.optimize.tune.tune`: an Optuna study per
  controller, its trials on the executors of ``satexp sweep``, each trial a registry row;
* :mod:`~satexp.optimize.floor` -- :func:`~satexp.optimize.floor.floor`: direct optimal
  control (CasADi + IPOPT) in the simulator's own discretisation, warm-started from the
  best controller;
* :mod:`~satexp.optimize.models` -- the CasADi plant models.

Optuna and CasADi are imported only inside the functions that need them.
"""

from __future__ import annotations
