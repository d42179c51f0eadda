"""What every block module shares: the error list, the length check, the plant table base, fields and signals.

Nothing here imports anything of satexp above :mod:`satexp.blocks`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

Errors = list[tuple[list[str], str]]
"""Violations: (the Params keys involved, most specific first; the message)."""


def length(v: Any, n: int, key: str, why: str, also: str = "") -> Errors:
    """A list of exactly ``n`` numbers, else one violation naming ``key`` (and ``also``)."""
    paths = [key, also] if also else [key]
    if not isinstance(v, (list, tuple)):
        return [(paths, f"{key} must be a list of {n} numbers ({why})")]
    return [] if len(v) == n else [(paths, f"{key} must have {n} entries ({why}), got {len(v)}")]


class PlantParams:
    """What every plant's parameter table declares: its sizes and the models it offers the laws.

    ``NJ`` joints (tracked outputs), ``NX`` states, ``NU`` inputs (actuator
    channels), ``NFAST`` fast states; ``MODELS`` the law hooks of its C ops
    table (``"affine"`` for (3.9), ``"lagrange"`` for (4.5)); ``USES`` other
    plant tables its controller model reads.  All are checked against the C
    ops table at import of :mod:`satexp.engines.cbinding`.
    """

    NJ: ClassVar[int]
    NX: ClassVar[int]
    NU: ClassVar[int]
    NFAST: ClassVar[int]
    MODELS: ClassVar[tuple[str, ...]]
    USES: ClassVar[tuple[str, ...]] = ()

    def validate(self, key: str) -> Errors:
        """Domain checks of the plant's parameters."""
        raise NotImplementedError


@dataclass(frozen=True)
class Field:
    """One field a block kind adds to a shared table (``actuator``, ``controller``).

    Attributes
    ----------
    name : str
        The field, the same name as in the C struct.
    default : Any
        Its default (a list is copied per instance).
    doc : str
        What it is, with its citation.
    """

    name: str
    default: Any
    doc: str = ""
    infinite_ok: bool = False
    """True where the C check accepts +-inf (a failure time "never": ``t_fail``); else every number
    of the field must be finite, as the C checks require (:func:`finite_errors`)."""


def per_joint(prefix: str) -> Callable[[int], tuple[str, ...]]:
    """Component labels ``prefix1 .. prefix<nj>``."""
    return lambda nj: tuple(f"{prefix}{i + 1}" for i in range(nj))


@dataclass(frozen=True)
class Signal:
    """A signal a block adds to the run (the Python half of a C ``sx_signal_desc``).

    Attributes
    ----------
    name : str
        Key in the signals (and the C descriptor's name).
    block : str
        Block of the diagram (Rerun entity ``/<case>/<block>/<name>``).
    labels : tuple of str or callable
        Component names, or ``nj -> names``.
    unit : str
    doc : str
    state : int or None
        For a plant: the index of its first component in the plant state
        (``SX_SRC_PLANT``); the reference engine reads it from the state.
    """

    name: str
    block: str
    labels: tuple[str, ...] | Callable[[int], tuple[str, ...]]
    unit: str
    doc: str
    state: int | None = None

    def component_labels(self, nj: int) -> tuple[str, ...]:
        """The labels for a plant with ``nj`` joints."""
        return self.labels(nj) if callable(self.labels) else tuple(self.labels)


def finite_errors(table: Any, key: str, names: Any = None, infinite_ok: Any = ()) -> Errors:
    """Every float (and every float of a list) of ``table``'s fields ``names`` (default: all) must be
    finite -- the rule of every C ``check`` (``isfinite``), derived here once instead of typed per
    field; ``infinite_ok`` fields may be +-inf, never NaN."""
    import dataclasses
    import math

    errs: Errors = []
    for name in names if names is not None else [f.name for f in dataclasses.fields(table)]:
        v = getattr(table, name)
        vals = v if isinstance(v, (list, tuple)) else [v]
        for x in vals:
            if isinstance(x, float) and not (math.isfinite(x) or (name in infinite_ok and not math.isnan(x))):
                what = "a number" if name in infinite_ok else "a finite number"
                errs.append(([f"{key}.{name}"], f"{key}.{name} must be {what}, got {v!r}"))
                break
    return errs
