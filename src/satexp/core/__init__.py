"""The description of one closed loop and of its output.

* :mod:`~satexp.core.params` -- :class:`~satexp.core.params.Params`, the Python mirror of ``sx_params``;
* :mod:`~satexp.core.weights` -- the NN weights drawn from a seed;
* :mod:`~satexp.core.trajectory` -- the reference trajectory rows;
* :mod:`~satexp.core.signals` -- the signal catalogue (:class:`~satexp.core.signals.SignalInfo`);
* :mod:`~satexp.core.result` -- :class:`~satexp.core.result.SimResult`, the output of one engine run.
"""
