"""Search spaces of ``satexp tune``: the ``[tune]`` table of a spec.

::

    [tune]
    trials = 100                 # the same budget for every controller (case)
    train_seeds = "0:5"          # the objective's seeds (A:B = A..B-1)
    holdout_seeds = "5:25"       # the best parameters are re-evaluated here
    objective = "e_rms"          # a metric (docs/metrics.md), mean over the training seeds

    [tune.space.pd]              # one table per case; a case that extends another adds to its space
    "controller.Kv" = { low = 1.0, high = 1000.0, log = true }      # (3.9)
    "controller.lam[0]" = { low = 0.1, high = 100.0, log = true }   # (3.4)

    [tune.space.nn]              # nn extends pd: Kv, lam[0] and these
    "nn.S" = { low = 0.01, high = 100.0, log = true }               # (3.18)

A key is a dotted Params path; ``[i]`` picks one element of a list, a list
without an index is set whole (every element the same value: tied gains).
A dimension is ``{ low, high }`` with ``log = true`` (log-uniform) and
``int = true`` (integers) as options.  Only controller gains and compensator
rates are searched (the tables ``controller``, ``nn``, ``nnf``, ``fast``,
numeric keys, not the switches or the controller's model of the limits):
the plant, the reference, the actuator and its limits, the horizon, the
step and the initial state never are.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import typing
from dataclasses import dataclass
from typing import Any

from ..core.params import Params
from ..errors import SpecError

SEARCH_TABLES = ("controller", "nn", "nnf", "fast")
"""The Params tables whose numeric keys may be searched."""
NOT_SEARCHED = {
    "controller": ("law", "fhat", "robust", "open_loop", "antiwindup", "u_min", "u_max"),
    "nn": ("on", "emod", "n_hidden", "v_range", "v0_range"),
    "nnf": ("on", "emod", "n_hidden", "v_range", "v0_range"),
    "fast": ("on", "robust", "err", "estimator", "zeta_hat0", "uF0"),
}
"""Keys of those tables that are structure, switches or limits, not gains or rates."""
TUNE_KEYS = ("trials", "train_seeds", "holdout_seeds", "objective", "space")
DIM_KEYS = ("low", "high", "log", "int")
DEFAULTS = {"trials": 100, "train_seeds": "0:5", "holdout_seeds": "5:25", "objective": "e_rms"}

_KEY = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*)(?:\[(\d+)\])?$")


@dataclass(frozen=True)
class Dim:
    """One searched parameter.

    Attributes
    ----------
    key : str
        As written (``controller.lam[0]``); also the Optuna parameter name.
    path : tuple of str
        Params path (``("controller", "lam")``).
    index : int or None
        Element of a list; None: the value itself, or every element of a list.
    low, high : float
    log, integer : bool
    """

    key: str
    path: tuple[str, ...]
    index: int | None
    low: float
    high: float
    log: bool = False
    integer: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the study definition)."""
        return {"key": self.key, "low": self.low, "high": self.high, "log": self.log, "int": self.integer}


@functools.lru_cache(maxsize=None)
def _field_type(path: tuple[str, ...]) -> Any:
    cls: Any = Params
    tp: Any = None
    for part in path:
        hints = typing.get_type_hints(cls)
        names = {f.name for f in dataclasses.fields(cls)}
        if part not in names:
            return None
        tp = hints[part]
        cls = tp
    return tp


def parse_key(where: str, full: str, key: str) -> tuple[tuple[str, ...], int | None, Any]:
    """``controller.lam[0]`` -> (path, index, field type), or one line why it cannot be searched.

    Raises
    ------
    SpecError
    """
    m = _KEY.match(key)
    if not m:
        raise SpecError(where, full, f"bad key {key!r}: expected a dotted Params path, e.g. controller.Kv "
                                     "or controller.lam[0]")
    path = tuple(m.group(1).split("."))
    index = int(m.group(2)) if m.group(2) is not None else None
    if len(path) != 2 or path[0] not in SEARCH_TABLES:
        raise SpecError(where, full, f"{key!r} cannot be searched: only controller gains and compensator rates "
                                     f"({', '.join(t + '.*' for t in SEARCH_TABLES)}) are tuned, never the plant, "
                                     "the reference, the actuator or its limits, the horizon or the initial state")
    tp = _field_type(path)
    if tp is None:
        raise SpecError(where, full, f"unknown key {key!r} in Params.{path[0]}")
    if path[1] in NOT_SEARCHED.get(path[0], ()):
        raise SpecError(where, full, f"{key!r} cannot be searched: it is a switch, a structure or the "
                                     "controller's model of the limits, not a gain or a rate")
    origin = typing.get_origin(tp)
    if tp in (float, int):
        if index is not None:
            raise SpecError(where, full, f"{key!r}: {'.'.join(path)} is a number, not a list")
    elif origin is list and typing.get_args(tp)[0] in (float, int):
        pass
    else:
        raise SpecError(where, full, f"{key!r} cannot be searched: not a number or a list of numbers")
    return path, index, tp


def _dim(where: str, full: str, key: str, v: Any) -> Dim:
    path, index, _ = parse_key(where, full, key)
    if not isinstance(v, dict):
        raise SpecError(where, full, "expected a table { low = ..., high = ... } (log, int optional)")
    for k in v:
        if k not in DIM_KEYS:
            raise SpecError(where, f"{full}.{k}", f"unknown key {k!r} (expected one of: {', '.join(DIM_KEYS)})")
    for k in ("low", "high"):
        x = v.get(k)
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise SpecError(where, f"{full}.{k}", f"expected a finite number, got {x!r}")
    for k in ("log", "int"):
        if k in v and not isinstance(v[k], bool):
            raise SpecError(where, f"{full}.{k}", f"expected true or false, got {v[k]!r}")
    lo, hi = float(v["low"]), float(v["high"])
    if not lo < hi:
        raise SpecError(where, full, f"expected low < high, got low = {lo}, high = {hi}")
    if v.get("log") and lo <= 0:
        raise SpecError(where, f"{full}.low", f"a log range needs low > 0, got {lo}")
    return Dim(key, path, index, lo, hi, bool(v.get("log", False)), bool(v.get("int", False)))


def _seeds(where: str, key: str, v: Any) -> list[int]:
    from .seeds import parse_seed_range

    if not isinstance(v, str):
        raise SpecError(where, key, f"expected a seed range \"A:B\" (seeds A..B-1), got {v!r}")
    try:
        return list(parse_seed_range(v))
    except Exception as e:  # SatexpError: one line
        raise SpecError(where, key, str(e).replace("--seeds ", "")) from None


def check_tune(spec: Any, raw: Any, resolved: dict[str, Params] | None = None) -> dict[str, Any]:
    """Check a spec's ``[tune]`` table and resolve each case's space through ``extends``.

    Parameters
    ----------
    spec : ExperimentSpec
    raw : dict
        The ``[tune]`` table as parsed.
    resolved : dict, optional
        Every case's resolved Params (``spec.resolve()``), when the caller has them.

    Returns
    -------
    dict
        ``trials``, ``train_seeds`` and ``holdout_seeds`` (lists), ``objective``,
        ``space`` (case -> list of :class:`Dim`, inherited dimensions first).

    Raises
    ------
    SpecError
        One line naming the file and the key.
    """
    where = spec.where
    if not isinstance(raw, dict):
        raise SpecError(where, "tune", "expected a table [tune]")
    for k in raw:
        if k not in TUNE_KEYS:
            raise SpecError(where, f"tune.{k}", f"unknown key {k!r} in [tune] (expected one of: {', '.join(TUNE_KEYS)})")
    out: dict[str, Any] = {}
    trials = raw.get("trials", DEFAULTS["trials"])
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise SpecError(where, "tune.trials", f"expected an integer >= 1, got {trials!r}")
    out["trials"] = trials
    out["train_seeds"] = _seeds(where, "tune.train_seeds", raw.get("train_seeds", DEFAULTS["train_seeds"]))
    out["holdout_seeds"] = _seeds(where, "tune.holdout_seeds", raw.get("holdout_seeds", DEFAULTS["holdout_seeds"]))
    obj = raw.get("objective", DEFAULTS["objective"])
    if not isinstance(obj, str) or not obj:
        raise SpecError(where, "tune.objective", f"expected a metric name, got {obj!r}")
    out["objective"] = obj
    rspace = raw.get("space", {})
    if not isinstance(rspace, dict):
        raise SpecError(where, "tune.space", "expected tables [tune.space.<case>]")
    own: dict[str, list[Dim]] = {}
    for case, table in rspace.items():
        if case not in spec.cases:
            raise SpecError(where, f"tune.space.{case}", f"unknown case {case!r} (cases: {', '.join(spec.cases)})")
        if not isinstance(table, dict):
            raise SpecError(where, f"tune.space.{case}", "expected a table of KEY = { low, high }")
        own[case] = [_dim(where, f"tune.space.{case}.{k}", k, v) for k, v in table.items()]
    space: dict[str, list[Dim]] = {}
    for case in spec.cases:
        dims: dict[str, Dim] = {}
        for c in spec._chain(case):  # root first: a case adds to (or narrows) what it extends
            for d in own.get(c.name, []):
                dims[d.key] = d
        if dims:
            space[case] = list(dims.values())
    if resolved is None:
        resolved = spec.resolve(cases=list(space)) if space else {}
    for case, dims in space.items():  # every range end is a valid value (an index in range, in the domain)
        base = resolved[case]
        for d in dims:
            _check_index(spec, case, base, d)
        for end in ("low", "high"):  # all dimensions at once; one at a time only to name a culprit
            if _errors(base, [(d, getattr(d, end)) for d in dims]):
                for d in dims:
                    errs = _errors(base, [(d, getattr(d, end))])
                    if errs:
                        raise SpecError(where, f"tune.space.{case}.{d.key}",
                                        f"the range end {getattr(d, end)} is not a valid value: {errs[0][1]} "
                                        f"(case {case!r})")
    out["space"] = space
    return out


def current_value(p: Params, d: Dim) -> float | None:
    """The case's own value of a dimension (a tied list: its first element), or None."""
    v: Any = p
    for part in d.path:
        v = getattr(v, part)
    if isinstance(v, (list, tuple)):
        if d.index is not None:
            return float(v[d.index]) if d.index < len(v) else None
        return float(v[0]) if v and all(x == v[0] for x in v) else None
    return float(v)


def apply(p_dict: dict[str, Any], d: Dim, value: float) -> tuple[tuple[str, ...], Any]:
    """The (path, value) override that sets ``d`` to ``value`` on a case whose Params dict is ``p_dict``."""
    cur: Any = p_dict
    for part in d.path:
        cur = cur[part]
    v: Any = int(round(value)) if d.integer else float(value)
    if isinstance(cur, list):
        new = list(cur)
        if d.index is None:
            new = [v] * len(cur)
        else:
            new[d.index] = v
        return d.path, new
    return d.path, v


def _check_index(spec: Any, case: str, base: Params, d: Dim) -> None:
    cur: Any = base
    for part in d.path:
        cur = getattr(cur, part)
    if d.index is not None and (not isinstance(cur, list) or d.index >= len(cur)):
        raise SpecError(spec.where, f"tune.space.{case}.{d.key}",
                        f"index {d.index} out of range for {'.'.join(d.path)} of length "
                        f"{len(cur) if isinstance(cur, list) else 0} (case {case!r})")


def _errors(base: Params, values: list[tuple[Dim, float]]) -> list[tuple[list[str], str]]:
    """The parameter check's complaints about ``base`` with these values set."""
    from ..core.params import check_params

    p = base
    for d, v in values:
        table, key = d.path
        sub = getattr(p, table)
        cur = getattr(sub, key)
        val: Any = int(round(v)) if d.integer else float(v)
        if isinstance(cur, list):
            new = [val] * len(cur) if d.index is None else [*cur[:d.index], val, *cur[d.index + 1:]]
        else:
            new = val
        p = dataclasses.replace(p, **{table: dataclasses.replace(sub, **{key: new})})
    try:
        return list(check_params(p))
    except (TypeError, ValueError) as e:
        return [([], f"{type(e).__name__}: {e}")]


# ----------------------------------------------------------------- [noise]
NOISE_KEYS = ("reason", "case")
"""Keys of ``[noise]`` besides the sensor fields (``kind``, ``sigma_q``, ... of :class:`Params` ``sensor``)."""


def check_noise(spec: Any, raw: Any, resolved: dict[str, Params] | None = None) -> dict[str, Any]:
    """Check a spec's ``[noise]`` table: the stated, realistic sensor noise of the experiment's plant.

    ::

        [noise]
        kind = "white"            # a sensor kind other than "none" (issue 15 item 4)
        sigma_q = 1e-3            # any field of the sensor table (Params.sensor)
        sigma_qdot = 1e-2
        reason = "why this sigma" # required: where the level comes from
        [noise.case.arm]          # optional: per-case fields over the top level
        sigma_fast = 1e-4

    Parameters
    ----------
    spec : ExperimentSpec
    raw : dict
        The ``[noise]`` table as parsed.
    resolved : dict, optional
        Every case's resolved Params.

    Returns
    -------
    dict
        ``reason``, ``fields`` (the top-level sensor fields) and ``case`` (case -> its own fields).

    Raises
    ------
    SpecError
        One line naming the file and the key.
    """
    where = spec.where
    if not isinstance(raw, dict):
        raise SpecError(where, "noise", "expected a table [noise]")
    sensor_fields = [f.name for f in dataclasses.fields(Params().sensor)]  # type: ignore[arg-type]
    allowed = sensor_fields + list(NOISE_KEYS)

    def fields_of(table: dict[str, Any], key: str, top: bool) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in table.items():
            if k not in (allowed if top else sensor_fields):
                raise SpecError(where, f"{key}.{k}", f"unknown key {k!r} in [{key}] (expected one of: "
                                f"{', '.join(allowed if top else sensor_fields)})")
            if k in NOISE_KEYS:
                continue
            out[k] = v
        return out

    reason = raw.get("reason")
    if not isinstance(reason, str) or not reason.strip():
        raise SpecError(where, "noise.reason", "expected a non-empty string: why this noise level")
    top = fields_of(raw, "noise", True)
    per: dict[str, dict[str, Any]] = {}
    cases_t = raw.get("case", {})
    if not isinstance(cases_t, dict):
        raise SpecError(where, "noise.case", "expected tables [noise.case.<case>]")
    for cname, t in cases_t.items():
        if cname not in spec.cases:
            raise SpecError(where, f"noise.case.{cname}", f"unknown case {cname!r} (cases: {', '.join(spec.cases)})")
        if not isinstance(t, dict):
            raise SpecError(where, f"noise.case.{cname}", "expected a table of sensor fields")
        per[cname] = fields_of(t, f"noise.case.{cname}", False)
    resolved = resolved if resolved is not None else spec.resolve()
    seen: set[str] = set()
    for cname, p in resolved.items():
        merged = {**top, **per.get(cname, {})}
        key_of = {k: (f"noise.case.{cname}.{k}" if k in per.get(cname, {}) else f"noise.{k}") for k in merged}
        if merged.get("kind", p.sensor.kind) == "none":
            raise SpecError(where, "noise.kind", "expected a sensor kind other than 'none' (white, bandlimited)")
        sensor = {**dataclasses.asdict(p.sensor), **merged}
        # the sensor's domain depends on its own fields and dt only: each distinct pair is checked once
        # (a whole-Params check per case made every spec load of a 30-case spec ~3x slower)
        sig = repr((sorted(sensor.items()), p.dt, p.plant))
        if sig in seen:
            continue
        seen.add(sig)
        q = p.replace(sensor=sensor)
        errs = q.errors()
        if errs:
            paths, msg = errs[0]
            k = paths[0].removeprefix("sensor.")
            raise SpecError(where, key_of.get(k, f"noise.{k}"), f"{msg} (case {cname!r})")
    return {"reason": reason, "fields": top, "case": per}


def noise_fields(spec: Any, case: str) -> dict[str, Any] | None:
    """The sensor fields the ``[noise]`` table states for ``case`` (top level, then the case's own), or None."""
    noise = getattr(spec, "noise", None) or {}
    if not noise:
        return None
    return {**noise["fields"], **noise["case"].get(case, {})}
