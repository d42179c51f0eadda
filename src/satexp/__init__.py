"""satexp: reproduce, check and extend Gao (2005), NN compensation of actuator saturation.

Data path: spec (:mod:`satexp.spec`) -> :class:`~satexp.params.Params` ->
weights from the seed (:mod:`satexp.weights`) -> engine (:mod:`satexp.engine`:
C core, or :mod:`satexp.reference`: numpy) -> signals (:mod:`satexp.signals`)
-> metrics, recording and registry.
"""

__version__ = "0.1.0"
