"""satexp: reproduce, check and extend Gao (2005), NN compensation of actuator saturation.

Data path: spec (:mod:`satexp.experiments.spec`) -> :class:`~satexp.core.params.Params` ->
weights from the seed (:mod:`satexp.core.weights`) -> engine (:mod:`satexp.engines`:
C core through :mod:`satexp.engines.cbinding`, or :mod:`satexp.engines.reference`: numpy)
-> signals (:mod:`satexp.core.signals`, :class:`~satexp.core.result.SimResult`)
-> metrics (:mod:`satexp.experiments.metrics`), runs and registry (:mod:`satexp.runs`)
and recording (:mod:`satexp.recording`).
"""

__version__ = "0.1.0"
