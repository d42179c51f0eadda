"""Figure descriptions: which signals of which cases make one figure of the text.

An experiment spec lists its figures (``[[figure]]`` tables); the Rerun
blueprint turns each into one titled view, overlaying the cases it names.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Figure:
    """One figure of the dissertation.

    Attributes
    ----------
    id : str
        Figure number, e.g. ``"3.4"``.
    title : str
        Panel title, e.g. ``"Fig. 3.4: tracking errors e1, e2 with NN compensator"``.
    cases : list of str
        Cases drawn (overlaid) in the panel, e.g. ``["pd", "nn"]``.
    signals : list of str
        Signal names (keys of :func:`satexp.core.signals.catalogue`), e.g. ``["e"]``.
    components : list of int, optional
        Columns of each signal to show; empty = all.
    limits : bool
        Draw the actuator limits tau_max / tau_min as lines.
    """

    id: str
    title: str
    cases: list[str]
    signals: list[str]
    components: list[int] = field(default_factory=list)
    limits: bool = False
