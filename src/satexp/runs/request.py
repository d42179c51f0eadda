"""Run requests: a spec + seed + engine resolved into everything one run depends on.

:func:`make_request` turns an :class:`~satexp.experiments.spec.ExperimentSpec`
into a :class:`RunRequest` (every case's resolved
:class:`~satexp.core.params.Params`, the seed, the engine), which
:func:`satexp.runs.compute.compute` runs.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import asdict, dataclass, field
from typing import Any

from ..core.params import Params, from_dict
from ..errors import SatexpError, SpecError
from ..experiments.figures import Figure
from ..experiments.spec import ExperimentSpec, Override


@dataclass
class RunRequest:
    """Everything one run depends on; picklable, so it can go to a worker.

    Attributes
    ----------
    experiment : str
    seed : int or "appendix"
    engine : {"c", "python"}
    cases : dict of str to Params
        Resolved parameters, in run order.
    descriptions : dict of str to str
    figures : list of Figure
    meta : dict
        title, section, description, assumptions, spec_file, spec_sha256, source_toml.
    sets : list of str
        The ``--set`` arguments, as given.
    """

    experiment: str
    seed: int | str
    engine: str
    cases: dict[str, Params]
    descriptions: dict[str, str] = field(default_factory=dict)
    figures: list[Figure] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    sets: list[str] = field(default_factory=list)

    def spec_dict(self) -> dict[str, Any]:
        """The resolved spec (``spec.json``): every case's full Params dict, seed, engine."""
        return {
            "format": "satexp-run-spec/1",
            "experiment": self.experiment,
            "seed": self.seed,
            "engine": self.engine,
            "sets": list(self.sets),
            "meta": dict(self.meta),
            "cases": {c: {"description": self.descriptions.get(c, ""), "params": p.to_dict()}
                      for c, p in self.cases.items()},
            "figures": [asdict(f) for f in self.figures],
        }

    @classmethod
    def from_spec_dict(cls, d: dict[str, Any], where: str | None = None) -> RunRequest:
        """Inverse of :meth:`spec_dict`, re-validated like a spec.

        Each stored case's params go through the same schema as a TOML spec
        (:func:`satexp.experiments.spec.coerce` against :class:`Params`, then
        :func:`~satexp.core.params.from_dict`, then
        :func:`~satexp.experiments.spec.check_params`), so an edited
        ``spec.json`` is an error naming the file and the key.

        Parameters
        ----------
        d : dict
            A ``spec.json`` document.
        where : str, optional
            The file, for messages (default ``spec.json of run <id>``).

        Returns
        -------
        RunRequest

        Raises
        ------
        SpecError
            One line naming the file and key.
        """
        from .. import engines as _engines
        from ..experiments.spec import check_params, coerce

        where = where or f"spec.json of run {d.get('run_id', '?') if isinstance(d, dict) else '?'}"
        if not isinstance(d, dict):
            raise SpecError(where, "", f"expected a JSON object, got {type(d).__name__}")
        for k, tp in (("experiment", str), ("engine", str)):
            if not isinstance(d.get(k), tp):
                raise SpecError(where, k, f"expected a string, got {d.get(k)!r}")
        if d["engine"] not in _engines.ENGINES:
            raise SpecError(where, "engine", f"expected one of {', '.join(_engines.ENGINES)}, got {d['engine']!r}")
        seed = d.get("seed")
        if not (seed == "appendix" or (isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0)):
            raise SpecError(where, "seed", f"expected a non-negative integer or 'appendix', got {seed!r}")
        rcases = d.get("cases")
        if not isinstance(rcases, dict) or not rcases:
            raise SpecError(where, "cases", "expected a non-empty object of cases")
        cases: dict[str, Params] = {}
        descs: dict[str, str] = {}
        for c, v in rcases.items():
            key = f"cases.{c}.params"
            if not isinstance(v, dict) or not isinstance(v.get("params"), dict):
                raise SpecError(where, key, "expected an object")
            try:
                p = from_dict(coerce(v["params"], Params, where, key))
            except (TypeError, ValueError) as e:
                raise SpecError(where, key, f"{type(e).__name__}: {e}") from None
            for paths, msg in check_params(p):
                raise SpecError(where, f"{key}.{paths[0]}", msg)
            cases[c] = p
            descs[c] = str(v.get("description", ""))
        try:
            figures = [Figure(**f) for f in d.get("figures", [])]
        except TypeError as e:
            raise SpecError(where, "figures", str(e)) from None
        meta, sets = d.get("meta", {}), d.get("sets", [])
        if not isinstance(meta, dict):
            raise SpecError(where, "meta", "expected an object")
        if not isinstance(sets, list) or not all(isinstance(x, str) for x in sets):
            raise SpecError(where, "sets", "expected a list of strings")
        return cls(experiment=d["experiment"], seed=seed, engine=d["engine"], cases=cases,
                   descriptions=descs, figures=figures, meta=dict(meta), sets=list(sets))


def parse_seed(text: str) -> int | str:
    """``"appendix"`` or a non-negative integer.

    Raises
    ------
    SatexpError
    """
    if text == "appendix":
        return "appendix"
    try:
        s = int(text)
    except ValueError:
        raise SatexpError(f"--seed {text!r}: expected a non-negative integer or 'appendix'") from None
    if s < 0:
        raise SatexpError(f"--seed {text!r}: expected a non-negative integer or 'appendix'")
    return s


def parse_seed_range(text: str) -> range:
    """``A:B`` -> seeds A, A+1, ..., B-1 (a :class:`range`: nothing per seed is built, whatever B is).

    Raises
    ------
    SatexpError
        Malformed or empty range.
    """
    m = re.fullmatch(r"\s*(\d+)\s*:\s*(\d+)\s*", text)
    if not m:
        raise SatexpError(f"--seeds {text!r}: expected A:B with integers 0 <= A < B (seeds A..B-1)")
    a, b = int(m.group(1)), int(m.group(2))
    if b <= a:
        raise SatexpError(f"--seeds {text!r}: empty seed range (A:B runs seeds A..B-1, so B must be > A)")
    return range(a, b)


def make_request(spec: ExperimentSpec, seed: int | str | None = None, engine: str = "c",
                 cases: list[str] | None = None, sets: list[str] | None = None,
                 overrides: list[Override] | None = None) -> RunRequest:
    """Resolve a spec into a :class:`RunRequest`.

    Parameters
    ----------
    spec : ExperimentSpec
    seed : int or "appendix", optional
        Default: the spec's ``experiment.seed``.
    engine : {"c", "python"}
    cases : list of str, optional
        Default: every case.
    sets : list of str
        ``--set`` arguments (parsed here unless ``overrides`` is given).
    overrides : list of Override, optional

    Returns
    -------
    RunRequest

    Raises
    ------
    SatexpError
    """
    from .. import engines as _engines
    from ..experiments.spec import parse_override

    if engine not in _engines.ENGINES:
        raise SatexpError(f"--engine {engine!r}: expected one of {', '.join(_engines.ENGINES)}")
    if engine == "c":
        if not _engines.available():
            raise SatexpError("the C core is not built (run `make`); or use --engine python")
    sets = list(sets or [])
    if overrides is None:
        overrides = [parse_override(s) for s in sets]
    resolved = spec.resolve(overrides, cases=cases)
    text = spec.path.read_text(encoding="utf-8")
    meta = {
        "title": spec.meta.title, "section": spec.meta.section, "description": spec.meta.description,
        "assumptions": list(spec.meta.assumptions), "spec_file": str(spec.path.resolve()),
        "spec_sha256": hashlib.sha256(text.encode()).hexdigest(), "source_toml": text,
    }
    names = set(resolved)
    figs = [f for f in spec.figures if set(f.cases) <= names]
    return RunRequest(experiment=spec.name, seed=spec.meta.seed if seed is None else seed, engine=engine,
                      cases=resolved, descriptions={c: spec.cases[c].description for c in resolved},
                      figures=figs, meta=meta, sets=sets)
