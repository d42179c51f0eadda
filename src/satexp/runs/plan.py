"""What to run: one experiment's seeds x cases x overrides, the one plan the CLI, the API and sweeps share.

:func:`make_plan` checks every override against :class:`~satexp.core.params.Params`
once (``--set`` text or objects from the API, never turned into text and
parsed back); :meth:`Plan.requests` resolves and validates the cases once
and gives one :class:`~satexp.runs.request.RunRequest` per seed.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from ..experiments.spec import ExperimentSpec, Override, make_override, parse_override
from .request import RunRequest, make_request


@dataclass(frozen=True)
class Plan:
    """Seeds x cases x overrides of one experiment.

    Attributes
    ----------
    spec : ExperimentSpec
    seeds : tuple of int or "appendix", or range
        A ``--seeds A:B`` range stays a :class:`range` (nothing is built per seed).
    cases : tuple of str or None
        None: every case of the spec.
    overrides : tuple of Override
        Checked against the schema (:func:`make_plan`).
    sets : tuple of str
        Their text, for the record (``spec.json``, the registry, the summary).
    engine : {"c", "python"}
    """

    spec: ExperimentSpec
    seeds: tuple[int | str, ...] | range
    cases: tuple[str, ...] | None
    overrides: tuple[Override, ...]
    sets: tuple[str, ...]
    engine: str = "c"

    def request(self, seed: int | str | None = None) -> RunRequest:
        """The resolved, validated request of one seed (default: the first)."""
        return make_request(self.spec, self.seeds[0] if seed is None else seed, self.engine,
                            list(self.cases) if self.cases is not None else None, list(self.sets),
                            list(self.overrides))

    def requests(self) -> Iterator[RunRequest]:
        """One request per seed; the cases are resolved and validated once, for the first."""
        req0 = self.request()
        yield req0
        for seed in self.seeds[1:]:
            yield dataclasses.replace(req0, seed=seed)


def make_plan(spec: ExperimentSpec, seeds: Iterable[int | str] | None = None, cases: Iterable[str] | None = None,
              overrides: Iterable[str | Override] | Mapping[str, Any] | str = (), engine: str = "c") -> Plan:
    """Build a :class:`Plan`, checking every override against the schema.

    Parameters
    ----------
    spec : ExperimentSpec
    seeds : iterable, optional
        Default: the spec's ``experiment.seed``.
    cases : iterable of str, optional
        Default: every case.
    overrides : ``--set`` strings, Override objects, or a mapping key -> value
        ``["nn.S=10"]``, or ``{"nn.S": 10, "case.nn.controller.Kv": [12.0]}`` (objects, no text round trip).
    engine : {"c", "python"}

    Returns
    -------
    Plan

    Raises
    ------
    SpecError
        A bad key or value, naming it.
    """
    over: list[Override] = []
    sets: list[str] = []
    if isinstance(overrides, str):
        overrides = [overrides]
    if isinstance(overrides, Mapping):
        for k, v in overrides.items():
            over.append(make_override(str(k), v))
            sets.append(f"{k}={json.dumps(v)}")
    else:
        for o in overrides:
            if isinstance(o, Override):
                over.append(o)
                sets.append(f"{'case.' + o.case + '.' if o.case else ''}{'.'.join(o.path)}={json.dumps(o.value)}")
            else:
                over.append(parse_override(str(o)))
                sets.append(str(o))
    # a range stays a range: `--seeds 0:100000000` builds nothing per seed before the limits refuse it
    seeds_t = seeds if isinstance(seeds, range) else tuple(seeds) if seeds is not None else (spec.meta.seed,)
    return Plan(spec=spec, seeds=seeds_t, cases=tuple(cases) if cases else None, overrides=tuple(over),
                sets=tuple(sets), engine=engine)
