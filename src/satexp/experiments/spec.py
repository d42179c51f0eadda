"""Experiment specs: ``experiments/*.toml`` -> validated, resolved :class:`Params` per case.

A spec file has four kinds of table::

    [experiment]            # name, title, section, base, description, assumptions, seed
    [params]                # overrides common to every case (Params field names)
    [case.<name>]           # description, optional base or extends
    [case.<name>.params]    # the case's own overrides
    [[figure]]              # id, title, cases, signals, components, limits

Resolution of one case, later layers win::

    base(case.base or experiment.base)  ->  [params]  ->  the cases it extends
    (root first)  ->  [case.<name>.params]  ->  --set KEY=VALUE  ->  --set case.<name>.KEY=VALUE

The allowed keys and their types are *derived from the dataclasses*
(:class:`~satexp.core.params.Params` and its nested tables for the parameters,
:class:`ExperimentMeta`, :class:`CaseTable` and :class:`~satexp.experiments.figures.Figure`
for the rest), so nothing is listed twice.  Every mistake raises a
:class:`~satexp.errors.SpecError` whose message is one line naming the file (or
``--set``), the key and what was expected.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..core.params import BASES, Params, base, check_params, from_dict
from ..core.signals import catalogue
from ..errors import SpecError
from .figures import Figure

# ---------------------------------------------------------------- schema tables
@dataclass
class ExperimentMeta:
    """The ``[experiment]`` table.

    Attributes
    ----------
    name : str
        Must equal the file stem (``pendulum`` for ``pendulum.toml``).
    title : str
        One-line title.
    section : str
        Where in the dissertation, e.g. ``"Sec. 3.5"``.
    base : str
        Default base parameter set of the cases (:data:`satexp.core.params.BASES`).
    description : str
        What the experiment shows.
    assumptions : list of str
        Choices not stated in the text (also in docs/fidelity.md).
    seed : int
        Default seed of ``satexp run`` when none is given.
    """

    name: str
    title: str
    section: str
    base: str
    description: str = ""
    assumptions: list[str] = field(default_factory=list)
    seed: int = 0


@dataclass
class CaseTable:
    """A ``[case.<name>]`` table.

    Attributes
    ----------
    description : str
        What the case is (e.g. "PD only, Figs. 3.2-3.3").
    base : str
        Base parameter set for this case (default: the experiment's); only on
        cases that do not extend another.
    extends : str
        Name of a case whose overrides are applied first (e.g. ``nn`` extends
        ``pd``: the NN case is the PD case plus the compensator).
    params : dict
        Overrides (Params field names; nested tables for actuator, reference,
        nn, nnf).
    """

    description: str
    base: str = ""
    extends: str = ""
    params: dict[str, Any] = field(default_factory=dict)


@dataclass
class Override:
    """One ``--set`` (or programmatic) override.

    Attributes
    ----------
    path : tuple of str
        Params key path, e.g. ``("nn", "S")``.
    value : Any
        Already-parsed TOML value.
    case : str or None
        Only this case; ``None`` = every case.
    origin : str
        How it was given, for messages (``"--set nn.S=10"``).
    """

    path: tuple[str, ...]
    value: Any
    case: str | None = None
    origin: str = ""


@dataclass
class CaseSpec:
    """One case after loading (overrides validated, not yet resolved)."""

    name: str
    description: str
    base: str
    extends: str
    params: dict[str, Any]


@dataclass
class ExperimentSpec:
    """A loaded, validated experiment spec.

    Attributes
    ----------
    path : Path
        The TOML file.
    meta : ExperimentMeta
    params : dict
        Common overrides.
    cases : dict of str to CaseSpec
        In file order.
    figures : list of Figure
    """

    path: Path
    meta: ExperimentMeta
    params: dict[str, Any]
    cases: dict[str, CaseSpec]
    figures: list[Figure]
    tune: dict[str, Any] = field(default_factory=dict)
    """The ``[tune]`` table (search spaces of ``satexp tune``), checked by :mod:`satexp.experiments.space`."""
    noise: dict[str, Any] = field(default_factory=dict)
    """The ``[noise]`` table (the stated sensor noise), checked by :mod:`satexp.experiments.space`."""
    _plain: dict[str, Params] = dataclasses.field(default_factory=dict, repr=False, compare=False)
    """Each case resolved without overrides (by :func:`load_spec`'s check): resolved once, copied out."""

    @property
    def name(self) -> str:
        """Experiment name."""
        return self.meta.name

    @property
    def where(self) -> str:
        """The file as shown in messages."""
        return display_path(self.path)

    def resolve(self, overrides: list[Override] | tuple[Override, ...] = (),
                cases: list[str] | None = None) -> dict[str, Params]:
        """Resolved :class:`Params` of each case (validated).

        Parameters
        ----------
        overrides : list of Override
            ``--set`` overrides, applied last, in order.
        cases : list of str, optional
            Only these cases (in this order); default all, in file order.

        Returns
        -------
        dict of str to Params

        Raises
        ------
        SpecError
            One line naming the file (or ``--set``) and key.
        """
        names = list(self.cases) if not cases else list(cases)
        for c in names:
            if c not in self.cases:
                raise SpecError(self.where, "case", f"unknown case {c!r} of experiment {self.name!r} "
                                f"(cases: {', '.join(self.cases)})")
        for o in overrides:
            if o.case is not None and o.case not in self.cases:
                raise SpecError(o.origin or "--set", f"case.{o.case}",
                                f"unknown case {o.case!r} of experiment {self.name!r} "
                                f"(cases: {', '.join(self.cases)})")
        if not overrides and all(c in self._plain for c in names):  # done once already: copies of it
            return {c: copy.deepcopy(self._plain[c]) for c in names}
        out = {c: self._resolve_case(c, overrides) for c in names}
        self._check_figures(out)
        if not overrides:
            self._plain.update((c, copy.deepcopy(p)) for c, p in out.items())
        return out

    # ------------------------------------------------------------ internals
    def _chain(self, name: str) -> list[CaseSpec]:
        chain: list[CaseSpec] = []
        seen: set[str] = set()
        c: str = name
        while c:
            if c in seen:
                raise SpecError(self.where, f"case.{name}.extends",
                                f"cycle in 'extends': {' -> '.join([x.name for x in chain] + [c])}")
            seen.add(c)
            spec = self.cases[c]
            chain.append(spec)
            c = spec.extends
        return chain[::-1]

    def _resolve_case(self, name: str, overrides: list[Override] | tuple[Override, ...]) -> Params:
        chain = self._chain(name)
        root = chain[0]
        bname = root.base or self.meta.base
        bkey = f"case.{root.name}.base" if root.base else "experiment.base"
        d = base(bname).to_dict()
        prov: dict[str, tuple[int, str, str]] = {}
        layer = 0
        _apply(d, self.params, prov, (layer, self.where, "params"))
        for c in chain:
            layer += 1
            _apply(d, c.params, prov, (layer, self.where, f"case.{c.name}.params"))
        for o in overrides:
            if o.case is None or o.case == name:
                layer += 1
                _apply(d, _nest(o.path, o.value), prov, (layer, o.origin or "--set", ""))
        p = from_dict(d)
        for paths, msg in check_params(p):
            where, key = _blame(paths, prov, self.where, bkey, bname)
            raise SpecError(where, key, f"{msg} (case {name!r})")
        return p.mark_validated()  # validated once, here: the engines do not check it again

    def _check_figures(self, resolved: dict[str, Params]) -> None:
        cats: dict[str, dict[str, Any]] = {}
        for i, fig in enumerate(self.figures):
            key = f"figure[{i}]"
            for c in fig.cases:
                if c not in self.cases:
                    raise SpecError(self.where, f"{key}.cases",
                                    f"figure {fig.id}: unknown case {c!r} (cases: {', '.join(self.cases)})")
            for c in fig.cases:
                if c not in resolved:
                    continue
                if c not in cats:  # one catalogue per case, not per figure
                    cats[c] = {s.name: s for s in catalogue(resolved[c])}
                cat = cats[c]
                for s in fig.signals:
                    if s not in cat:
                        raise SpecError(self.where, f"{key}.signals",
                                        f"figure {fig.id}: no signal {s!r} for case {c!r} "
                                        f"(plant {resolved[c].plant!r} has: {', '.join(cat)})")
                    for k in fig.components:
                        if not 0 <= k < cat[s].width:
                            raise SpecError(self.where, f"{key}.components",
                                            f"figure {fig.id}: component {k} out of range for signal "
                                            f"{s!r} of width {cat[s].width}")


# ------------------------------------------------------------------ type checks
def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if tp is float:
        return "a finite number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if origin is list:
        return f"a list of {_type_name(typing.get_args(tp)[0]).removeprefix('a ').removeprefix('an ')}s"
    if origin is tuple:
        args = typing.get_args(tp)
        return f"a list of {len(args)} numbers"
    if dataclasses.is_dataclass(tp) or origin is dict:
        return "a table"
    return str(tp)


def _describe(v: Any) -> str:
    if isinstance(v, bool):
        return f"boolean {str(v).lower()}"
    if isinstance(v, str):
        return f"string {v!r}"
    if isinstance(v, (int, float)):
        return f"{type(v).__name__} {v!r}"
    if isinstance(v, list):
        return f"list {v!r}" if len(repr(v)) < 60 else f"a list of {len(v)} items"
    if isinstance(v, dict):
        return "a table"
    return f"{type(v).__name__} {v!r}"


def _unwrap_optional(tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0]
    return tp


def coerce(value: Any, tp: Any, where: str, key: str) -> Any:
    """Check ``value`` against the type ``tp`` and return it in canonical form.

    Floats must be finite (ints are accepted and converted); ints must be
    ints; lists and fixed-length tuples are checked element-wise (returned as
    lists); dataclass types must be tables with known keys (partial tables
    allowed: this checks overrides).

    Parameters
    ----------
    value : Any
        A value parsed from TOML.
    tp : type
        The annotation of the field.
    where, key : str
        File (or ``--set ...``) and dotted key, for the message.

    Returns
    -------
    Any

    Raises
    ------
    SpecError
    """
    tp = _unwrap_optional(tp)
    origin = typing.get_origin(tp)
    bad = SpecError(where, key, f"expected {_type_name(tp)}, got {_describe(value)}")
    if tp is Any:
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if not math.isfinite(value):
            raise SpecError(where, key, f"expected a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if origin is list:
        if not isinstance(value, list):
            raise bad
        (et,) = typing.get_args(tp)
        return [coerce(v, et, where, f"{key}[{i}]") for i, v in enumerate(value)]
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, list) or len(value) != len(args):
            raise bad
        return [coerce(v, t, where, f"{key}[{i}]") for i, (v, t) in enumerate(zip(value, args))]
    if origin is dict:
        if not isinstance(value, dict):
            raise bad
        return value
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise bad
        return check_table(value, tp, where, key, partial=True)
    raise SpecError(where, key, f"unsupported type {tp!r}")  # pragma: no cover


def _hints(cls: type) -> dict[str, Any]:
    names = {f.name for f in dataclasses.fields(cls)} if dataclasses.is_dataclass(cls) else None
    return {k: v for k, v in typing.get_type_hints(cls).items() if names is None or k in names}


def _nested_homes(k: str, cls: type = Params) -> list[str]:
    """Where a field named ``k`` lives one level down (``Kv`` -> ``controller.Kv``), for the flat names of old specs."""
    out = []
    for f in dataclasses.fields(cls):
        sub = _hints(cls).get(f.name)
        if isinstance(sub, type) and dataclasses.is_dataclass(sub) and k in {g.name for g in dataclasses.fields(sub)}:
            out.append(f"{f.name}.{k}")
    return out


def _unknown(where: str, key: str, k: str, allowed: list[str], what: str) -> SpecError:
    full = f"{key}.{k}" if key else k
    import difflib

    homes = _nested_homes(k) if what in ("Params", "[params]") or what.endswith(".params]") else []
    close = difflib.get_close_matches(k, allowed, n=1)
    hint = (f"; the parameters are nested per block: did you mean {' or '.join(repr(h) for h in homes)}?" if homes
            else f"; did you mean {close[0]!r}?" if close else "")
    shown = ", ".join(allowed) if len(allowed) <= 12 else ", ".join(allowed[:12]) + ", ..."
    return SpecError(where, full, f"unknown key {k!r} in {what} (expected one of: {shown}){hint}")


def check_table(table: dict[str, Any], cls: type, where: str, key: str, partial: bool = False,
                skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """Check a TOML table against a dataclass: known keys, types, required fields.

    Parameters
    ----------
    table : dict
    cls : dataclass type
    where, key : str
        File and dotted key of the table.
    partial : bool
        Overrides: no field is required.
    skip : tuple of str
        Keys checked by the caller (left as they are).

    Returns
    -------
    dict
        Canonical values.
    """
    hints = _hints(cls)
    flds = {f.name: f for f in dataclasses.fields(cls)}
    what = f"[{key}]" if key else "the file"
    out: dict[str, Any] = {}
    for k, v in table.items():
        if k not in flds:
            raise _unknown(where, key, k, list(flds), what)
        full = f"{key}.{k}" if key else k
        out[k] = v if k in skip else coerce(v, hints[k], where, full)
    if not partial:
        for name, f in flds.items():
            if (f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
                    and name not in table):
                full = f"{key}.{name}" if key else name
                raise SpecError(where, full, f"missing required field ({_type_name(hints[name])})")
    return out


# ---------------------------------------------------------------- resolution
def _nest(path: tuple[str, ...], value: Any) -> dict[str, Any]:
    d: Any = value
    for k in reversed(path):
        d = {k: d}
    return d


def _apply(d: dict[str, Any], over: dict[str, Any], prov: dict[str, tuple[int, str, str]],
           origin: tuple[int, str, str], _path: str = "") -> None:
    """Deep-merge validated overrides into a Params dict, recording where each leaf came from.

    ``origin`` is (layer, where, key prefix); an empty prefix means the key is
    shown as the Params path itself (``--set``).
    """
    layer, where, prefix = origin
    for k, v in over.items():
        path = f"{_path}.{k}" if _path else k
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            _apply(d[k], v, prov, origin, path)
        else:
            d[k] = v
            prov[path] = (layer, where, f"{prefix}.{path}" if prefix else path)


def _blame(paths: list[str], prov: dict[str, tuple[int, str, str]], file: str, bkey: str,
           bname: str) -> tuple[str, str]:
    """Where to point for a violation involving ``paths``: the latest override among them."""
    hits = [(prov[p][0], -i, prov[p]) for i, p in enumerate(paths) if p in prov]
    if hits:
        _, _, (_, where, key) = max(hits)
        return where, key
    return file, f"{bkey} ({bname!r}: {paths[0]})"


def _get(p: Any, path: str) -> Any:
    for k in path.split("."):
        p = getattr(p, k)
    return p


# ------------------------------------------------------------------- loading
def display_path(path: Path) -> str:
    """``path`` relative to the working directory when inside it, else absolute."""
    try:
        rel = os.path.relpath(path)
    except ValueError:  # pragma: no cover - other drive on Windows
        return str(path)
    return rel if not rel.startswith("..") else str(path)


CASE_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,63}")
"""A case name: an identifier (``-`` allowed, as in ``pend-sat_nn``); no path separators, dots or spaces."""


def load_spec(path: Path | str) -> ExperimentSpec:
    """Parse and validate one experiment spec.

    Parameters
    ----------
    path : Path or str
        The TOML file.

    Returns
    -------
    ExperimentSpec
        Every case resolves (checked here once, without overrides).

    Raises
    ------
    SpecError
        Unknown key, wrong type, missing field, out-of-domain value, unknown
        case/signal in a figure; one line naming the file and key.
    """
    path = Path(path)
    where = display_path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SpecError(where, "", "no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(where, "", f"invalid TOML: {e}") from None
    except RecursionError:
        raise SpecError(where, "", "invalid TOML: arrays or tables nested too deeply "
                        "(a parameter is a number, a list of numbers, or a table)") from None
    allowed = ["experiment", "params", "case", "figure", "tune", "noise"]
    for k in raw:
        if k not in allowed:
            raise _unknown(where, "", k, allowed, "the file")
    if "experiment" not in raw:
        raise SpecError(where, "experiment", "missing required table [experiment]")
    if not isinstance(raw["experiment"], dict):
        raise SpecError(where, "experiment", "expected a table [experiment]")
    meta = ExperimentMeta(**check_table(raw["experiment"], ExperimentMeta, where, "experiment"))
    if meta.name != path.stem:
        raise SpecError(where, "experiment.name", f"must equal the file name {path.stem!r}, got {meta.name!r}")
    if meta.seed < 0:
        raise SpecError(where, "experiment.seed", f"must be >= 0, got {meta.seed}")
    if meta.base not in BASES:
        raise SpecError(where, "experiment.base", f"unknown base {meta.base!r} (expected one of: {', '.join(BASES)})")
    params = coerce(raw.get("params", {}), Params, where, "params")

    rcases = raw.get("case")
    if not isinstance(rcases, dict) or not rcases:
        raise SpecError(where, "case", "at least one [case.<name>] table is required")
    cases: dict[str, CaseSpec] = {}
    for cname, ct in rcases.items():
        key = f"case.{cname}"
        if not CASE_NAME.fullmatch(cname):
            raise SpecError(where, key, f"bad case name {cname!r}: expected a letter, then letters, digits, '_' "
                            "or '-' (at most 64; the name goes into run ids, file names and signal keys)")
        if not isinstance(ct, dict):
            raise SpecError(where, key, f"expected a table [case.{cname}], got {_describe(ct)}")
        t = check_table(ct, CaseTable, where, key, skip=("params",))
        t["params"] = coerce(ct.get("params", {}), Params, where, f"{key}.params")
        cs = CaseSpec(name=cname, description=t["description"], base=t.get("base", ""),
                      extends=t.get("extends", ""), params=t["params"])
        if cs.base and cs.base not in BASES:
            raise SpecError(where, f"{key}.base", f"unknown base {cs.base!r} (expected one of: {', '.join(BASES)})")
        if cs.base and cs.extends:
            raise SpecError(where, f"{key}.base", "give either base or extends, not both (the extended case sets the base)")
        cases[cname] = cs
    for cs in cases.values():
        if cs.extends and cs.extends not in cases:
            raise SpecError(where, f"case.{cs.name}.extends",
                            f"unknown case {cs.extends!r} (cases: {', '.join(cases)})")

    rfigs = raw.get("figure", [])
    if not isinstance(rfigs, list):
        raise SpecError(where, "figure", "expected an array of tables [[figure]]")
    figures: list[Figure] = []
    ids: set[str] = set()
    for i, ft in enumerate(rfigs):
        key = f"figure[{i}]"
        if not isinstance(ft, dict):
            raise SpecError(where, key, "expected a table [[figure]]")
        fig = Figure(**check_table(ft, Figure, where, key))
        if fig.id in ids:
            raise SpecError(where, f"{key}.id", f"duplicate figure id {fig.id!r}")
        if not fig.cases or not fig.signals:
            raise SpecError(where, f"{key}.cases" if not fig.cases else f"{key}.signals",
                            "must name at least one entry")
        ids.add(fig.id)
        figures.append(fig)
    spec = ExperimentSpec(path=path, meta=meta, params=params, cases=cases, figures=figures)
    resolved = spec.resolve()
    if "tune" in raw:  # search spaces of `satexp tune` (checked where they are defined)
        from .space import check_tune

        spec.tune = check_tune(spec, raw["tune"], resolved)
    if "noise" in raw:  # the stated sensor noise (issue 15 item 4; satexp.optimize.noise_overrides)
        from .space import check_noise

        spec.noise = check_noise(spec, raw["noise"], resolved)
    return spec


# ---------------------------------------------------------------- overrides
def parse_value(text: str) -> Any:
    """Parse the value of ``--set KEY=VALUE`` as a TOML value.

    A bare word that is not TOML (``bangbang``) is taken as a string, so
    ``--set reference.kind=bangbang`` works without quotes.

    Parameters
    ----------
    text : str

    Returns
    -------
    Any

    Raises
    ------
    ValueError
        Not a TOML value.
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except RecursionError:
        raise ValueError("arrays nested too deeply (a value is a number, a list of numbers, or a word)") from None
    except tomllib.TOMLDecodeError as e:
        word = text.strip()
        if word and all(ch.isalnum() or ch in "_-" for ch in word):
            return word
        raise ValueError(str(e)) from None


def parse_override(arg: str) -> Override:
    """Parse one ``--set`` argument (``nn.S=10``, ``Kv=[12]``, ``case.nn.nn.S=10``).

    The key is checked against :class:`Params` here (unknown key, wrong type,
    NaN/inf); the case name is checked when the spec is resolved.

    Parameters
    ----------
    arg : str
        ``KEY=VALUE``; ``case.<name>.KEY=VALUE`` for one case only.

    Returns
    -------
    Override

    Raises
    ------
    SpecError
    """
    where = f"--set {arg}"
    if "=" not in arg:
        raise SpecError(where, "", "expected KEY=VALUE, e.g. --set nn.S=10")
    k, _, v = arg.partition("=")
    k = k.strip()
    parts = tuple(k.split("."))
    if not k or any(not s for s in parts):
        raise SpecError(where, "", f"bad key {k!r}: expected dotted Params field names, e.g. nn.S")
    case = None
    if parts[0] == "case":
        if len(parts) < 3:
            raise SpecError(where, k, "expected case.<name>.<key>=VALUE, e.g. case.nn.nn.S=10")
        case, parts = parts[1], parts[2:]
    try:
        value = parse_value(v)
    except ValueError as e:
        raise SpecError(where, k, f"cannot parse value {v!r} as a TOML value ({e})") from None
    return _checked_override(where, parts, value, case)


def make_override(key: str, value: Any, case: str | None = None, origin: str = "") -> Override:
    """An override from a key and a Python value (the API's ``overrides={"nn.S": 10}``), checked
    against :class:`Params` like a ``--set``, with no round trip through text.

    Parameters
    ----------
    key : str
        Dotted Params key (``"nn.S"``); ``"case.<name>.<key>"`` for one case only.
    value : Any
        A TOML-like value (number, bool, string, list).
    case : str, optional
        Only this case.
    origin : str
        For messages; default ``--set <key>=<value as JSON>`` (what the same override reads as on the
        command line: the text is only shown, never parsed back).

    Returns
    -------
    Override

    Raises
    ------
    SpecError
    """
    where = origin or f"--set {key}={_json_text(value)}"
    parts = tuple(str(key).split("."))
    if not key or any(not s for s in parts):
        raise SpecError(where, "", f"bad key {key!r}: expected dotted Params field names, e.g. nn.S")
    if parts[0] == "case" and case is None:
        if len(parts) < 3:
            raise SpecError(where, str(key), "expected case.<name>.<key>, e.g. case.nn.nn.S")
        case, parts = parts[1], parts[2:]
    if isinstance(value, tuple):
        value = list(value)
    return _checked_override(where, parts, value, case)


def _json_text(value: Any) -> str:
    import json

    try:
        return json.dumps(value)
    except (TypeError, ValueError):
        return repr(value)


def _checked_override(where: str, parts: tuple[str, ...], value: Any, case: str | None) -> Override:
    """Walk the schema along ``parts`` and coerce ``value`` to the field's type."""
    key = ".".join(parts)
    # walk the schema to give the full path in messages
    cls: Any = Params
    for i, part in enumerate(parts[:-1]):
        hints = _hints(cls)
        if part not in hints:
            raise _unknown(where, ".".join(parts[:i]), part, list(hints), "Params" if i == 0 else ".".join(parts[:i]))
        cls = hints[part]
        if not dataclasses.is_dataclass(cls):
            raise SpecError(where, key, f"{'.'.join(parts[:i + 1])} is not a table")
    hints = _hints(cls)
    last = parts[-1]
    if last not in hints:
        pre = ".".join(parts[:-1])
        raise _unknown(where, pre, last, list(hints), pre or "Params")
    value = coerce(value, hints[last], where, key)
    return Override(path=parts, value=value, case=case, origin=where)
