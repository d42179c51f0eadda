"""``satexp tune``: every controller tuned on the same budget, with Optuna.

One *study* per (experiment, case): its search space comes from the spec's
``[tune.space.<case>]`` (:mod:`satexp.experiments.space`), its objective is a
metric averaged over the training seeds (``e_rms`` by default), and it runs
``trials`` trials (the same number for every case).  The study id is
``tu-<experiment>-<case>-<12 hex>`` of its definition (spec hash, case, space,
objective, seeds, sampler seed, batch, ``--set`` overrides, engine), so the
same command again finds the study and resumes it.

Storage, under the runs directory::

    <study-id>/sweep.json        the definition (the registry's sweeps row)
    <study-id>/optuna.journal    Optuna's JournalStorage: every trial, resumable
    <study-id>/batches/*.json    each finished trial's registry row (``satexp registry rebuild``)
    <study-id>/result.json       best parameters, hold-out statistics
    <study-id>/best.overrides    the tuned values as ``--set`` lines (``satexp run --overrides FILE``)

Trials: asked in batches of ``batch`` (4) from a TPE sampler re-seeded per
batch from (sampler seed, batch index), with two batches in flight (the
workers simulate batch b+1 while this process records batch b and samples
b+2), always finished oldest first; so a study is the same trial for trial
given its sampler seed -- whatever the number of workers, and across an
interrupt and resume.  Each (trial, training seed) simulation is one task on
the executors of ``satexp sweep`` (:func:`satexp.runs.sweep.open_executor`:
a process pool, a LocalCluster, ``dask://`` or ``tls://``), run by the
sweep's own worker function.  A trial with a diverged or failed seed (or
parameters the spec check rejects) gets the worst value, +inf, and is
recorded with status ``diverged``/``failed``.  Trial 0 is the case's own
(spec) values where they lie inside the space, so a tuned controller is never
worse than the text's on the training seeds.

An interrupted study keeps every finished trial (Optuna's journal and the
registry); a trial left running is evaluated again with its stored parameters
on resume, and no finished trial is repeated.

The best trial is then re-evaluated on the hold-out seeds, beside the case's
own (untuned) parameters: mean and 95 % Student-t interval.
"""

from __future__ import annotations

import collections
import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.params import Params
from ..errors import SatexpError
from ..experiments.spec import ExperimentSpec, Override, parse_override
from ..experiments.space import Dim, apply, current_value

JOURNAL = "optuna.journal"
DEPTH = 2
"""Batches in flight at once."""
RESULT = "result.json"
OVERRIDES = "best.overrides"
BATCH = 4


@dataclass
class TunePlan:
    """A resolved study: what to tune, on which seeds, and its identity."""

    study_id: str
    def_hash: str
    definition: dict[str, Any]
    spec: ExperimentSpec
    case: str
    dims: list[Dim]
    sets: list[str]
    base: Params
    trials: int
    train_seeds: list[int]
    holdout_seeds: list[int]
    objective: str
    sampler_seed: int
    batch: int
    engine: str


HOLDOUT_MEANS = ("e_rms", "u_tv", "sat_frac")
"""Metrics whose hold-out means a :class:`HoldOut` keeps beside its objective."""


@dataclass
class HoldOut:
    """A parameter set on the hold-out seeds: the objective metric's mean and 95 % interval."""

    label: str
    values: list[float]
    n_bad: int
    mean: float
    ci95_lo: float
    ci95_hi: float
    means: dict[str, float | None] = field(default_factory=dict)
    """Other metrics' means over the hold-out seeds (:data:`HOLDOUT_MEANS`: the control effort's
    total variation ``u_tv`` beside the error, issue 15 item 4)."""

    def to_dict(self) -> dict[str, Any]:
        """JSON form (non-finite as None)."""
        f = lambda v: v if math.isfinite(v) else None  # noqa: E731
        return {"label": self.label, "values": [f(v) for v in self.values], "n_bad": self.n_bad,
                "mean": f(self.mean), "ci95_lo": f(self.ci95_lo), "ci95_hi": f(self.ci95_hi),
                "means": {k: (None if v is None else f(float(v))) for k, v in self.means.items()}}


@dataclass
class TuneResult:
    """What :func:`tune` did (one study)."""

    study_id: str
    experiment: str
    case: str
    objective: str
    n_trials: int
    done: int
    skipped: int
    best_value: float
    best_params: dict[str, float]
    best_trial: int | None
    overrides: list[str]
    holdout: HoldOut | None
    baseline: HoldOut | None
    statuses: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    status: str = "complete"
    study_dir: Path | None = None
    trials: list[dict[str, Any]] = field(default_factory=list)


def _sha(d: Any) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


def plan(spec: ExperimentSpec, case: str, sets: list[str] | None = None, trials: int | None = None,
         train_seeds: list[int] | None = None, holdout_seeds: list[int] | None = None,
         objective: str | None = None, sampler_seed: int = 0, batch: int = BATCH, engine: str = "c") -> TunePlan:
    """Resolve a study of one case.

    Raises
    ------
    SatexpError
        No search space for the case, a bad override (one line).
    """
    from ..runs.request import make_request

    if case not in spec.cases:
        raise SatexpError(f"--case {case!r}: unknown case of {spec.name!r} (cases: {', '.join(spec.cases)})")
    tt = spec.tune or {}
    space = tt.get("space", {})
    if case not in space:
        have = ", ".join(space) or "none"
        raise SatexpError(f"{spec.where}: no search space for case {case!r} (add [tune.space.{case}]; "
                          f"cases with one: {have})")
    if batch < 1:
        raise SatexpError(f"--batch {batch}: expected >= 1")
    sets = list(sets or [])
    req = make_request(spec, 0, engine, [case], sets)
    base = req.cases[case]
    dims: list[Dim] = space[case]
    n = int(trials if trials is not None else tt.get("trials", 100))
    if n < 1:
        raise SatexpError(f"--trials {n}: expected >= 1")
    tr = list(train_seeds if train_seeds is not None else tt.get("train_seeds", list(range(5))))
    ho = list(holdout_seeds if holdout_seeds is not None else tt.get("holdout_seeds", list(range(5, 25))))
    obj = objective or tt.get("objective", "e_rms")
    definition = {"format": "satexp-tune/1", "experiment": spec.name, "spec_sha256": req.meta["spec_sha256"],
                  "case": case, "space": [d.to_dict() for d in dims], "objective": obj, "train_seeds": tr,
                  "holdout_seeds": ho, "sampler": "tpe", "sampler_seed": sampler_seed, "batch": batch,
                  "sets": sets, "engine": engine}
    h = _sha(definition)
    return TunePlan(f"tu-{spec.name}-{case}-{h[:12]}", h, definition, spec, case, dims, sets, base, n, tr, ho, obj,
                    sampler_seed, batch, engine)


def _base_dict(pl: TunePlan) -> dict[str, Any]:
    """The case's Params dict, computed once per plan (never modified: callers copy what they change)."""
    if "_base_dict" not in pl.__dict__:
        pl.__dict__["_base_dict"] = pl.base.to_dict()
    return pl.__dict__["_base_dict"]  # type: ignore[no-any-return]


def trial_overrides(pl: TunePlan, values: dict[str, float]) -> list[Override]:
    """The overrides that set a trial's values on the study's case."""
    pd = dict(_base_dict(pl))  # copied per table touched, below
    out = []
    for d in pl.dims:
        if d.key in values:
            path, v = apply(pd, d, values[d.key])
            pd[path[0]] = dict(pd[path[0]])
            pd[path[0]][path[1]] = v  # two keys on one list (lam[0], lam[1]) compose
            out.append(Override(path, v, pl.case, f"tune {d.key}={values[d.key]!r}"))
    return out


def set_lines(pl: TunePlan, values: dict[str, float]) -> list[str]:
    """``case.<case>.KEY=VALUE`` lines of a trial's values (what ``satexp run --set`` accepts)."""
    lines: dict[tuple[str, ...], Any] = {}
    for o in trial_overrides(pl, values):
        lines[o.path] = o.value
    return [f"case.{pl.case}.{'.'.join(p)}={json.dumps(v)}" for p, v in lines.items()]


def trial_params(pl: TunePlan, values: dict[str, float]) -> Params:
    """The case's Params with a trial's values, checked as a spec is (:func:`satexp.core.params.check_params`).

    Only the searched sub-tables are replaced (no round trip through dicts: this runs once per trial
    in the process that samples).

    Raises
    ------
    SpecError
        The check's complaint, naming the trial's key.
    """
    import dataclasses

    from ..core.params import check_params
    from ..errors import SpecError

    p = pl.base
    for o in trial_overrides(pl, values):
        table, key = o.path
        p = dataclasses.replace(p, **{table: dataclasses.replace(getattr(p, table), **{key: o.value})})
    for paths, msg in check_params(p):
        raise SpecError(f"tune {pl.case}", ".".join(o.path) if not paths else paths[0], f"{msg} (case {pl.case!r})")
    return p


def _params_dict(pl: TunePlan, values: dict[str, float]) -> dict[str, Any]:
    """``trial_params(...).to_dict()`` from the base case's dict, copying only the tables a trial changes."""
    d = dict(_base_dict(pl))
    for o in trial_overrides(pl, values):
        table, key = o.path
        d[table] = dict(d[table])
        d[table][key] = o.value
    return d


def _suggest(trial: Any, d: Dim) -> float:
    if d.integer:
        return float(trial.suggest_int(d.key, int(math.ceil(d.low)), int(math.floor(d.high)), log=d.log))
    return float(trial.suggest_float(d.key, d.low, d.high, log=d.log))


def _distributions(dims: list[Dim]) -> dict[str, Any]:
    import optuna

    out: dict[str, Any] = {}
    for d in dims:
        if d.integer:
            out[d.key] = optuna.distributions.IntDistribution(int(math.ceil(d.low)), int(math.floor(d.high)), log=d.log)
        else:
            out[d.key] = optuna.distributions.FloatDistribution(d.low, d.high, log=d.log)
    return out


def _batch_seed(sampler_seed: int, b: int) -> int:
    return int.from_bytes(hashlib.sha256(f"{sampler_seed}:{b}".encode()).digest()[:4], "little")


def _objective(pl: TunePlan, seeds: list[int], results: dict[int, dict[str, Any]]) -> tuple[float, str, str,
                                                                                           dict[str, float | None]]:
    """A trial's value (mean of the objective metric over its seeds; +inf when any is bad), status, message, metrics."""
    bad = [s for s in seeds if results[s]["status"] != "ok"]
    vals = []
    for s in seeds:
        v = results[s].get("metrics", {}).get(pl.objective) if results[s]["status"] == "ok" else None
        vals.append(math.inf if v is None else float(v))
    names: list[str] = []
    for s in seeds:
        names += [k for k in results[s].get("metrics", {}) if k not in names]
    mets: dict[str, float | None] = {}
    ok = [results[s] for s in seeds if results[s]["status"] == "ok"]
    for k in names:
        xs = [r["metrics"].get(k) for r in ok if r["metrics"].get(k) is not None]
        mets[k] = float(np.mean(xs)) if xs else None
    for s, v in zip(seeds, vals):
        mets[f"{pl.objective}_s{s}"] = v if math.isfinite(v) else None
    if bad:
        st = "failed" if any(results[s]["status"] == "failed" for s in bad) else "diverged"
        msg = "; ".join(f"seed {s}: {results[s]['status']} {results[s].get('message', '')}".strip() for s in bad)
        value = math.inf
    else:
        st, msg = "ok", ""
        value = float(np.mean(vals))
        if not math.isfinite(value):
            st, msg, value = "failed", f"objective {pl.objective!r} is not finite", math.inf
    mets["objective"] = value if math.isfinite(value) else None
    mets["n_seeds"] = float(len(seeds))
    mets["n_bad"] = float(len(bad))
    return value, st, msg, mets


def _row(pl: TunePlan, rid: str, label: str, values: dict[str, float], p: Params | None, status: str, message: str,
         mets: dict[str, float | None], wall: float, trial: int | None, git: dict[str, Any],
         started: str) -> dict[str, Any]:
    from ..runs import envinfo
    from ..runs.durable import HOST

    sets = list(pl.sets) + set_lines(pl, values)
    spec = {"format": "satexp-tune-trial/1", "experiment": pl.spec.name, "seed": label, "engine": pl.engine,
            "sets": sets, "meta": {"spec_sha256": pl.definition["spec_sha256"]}, "sweep_id": pl.study_id,
            "study_id": pl.study_id, "trial": trial, "trial_params": values, "run_id": rid,
            "cases": {pl.case: {"description": f"tune trial {trial}" if trial is not None else label,
                                "params": _params_dict(pl, values) if p is not None else {}}}}
    mdoc = {"run_id": rid, "experiment": pl.spec.name, "seed": label, "engine": pl.engine, "status": status,
            "message": message, "cases": {pl.case: {"status": status, "message": message, "metrics": mets}},
            "missing_cases": []}
    return {"run_id": rid, "experiment": pl.spec.name, "seed": label, "engine": pl.engine, "status": status,
            "message": message, "cases": pl.case, "path": "", "started": started, "finished": envinfo.now_iso(),
            "wall_s": wall, "git_commit": git.get("commit"), "git_dirty": git.get("dirty"), "sets": sets,
            "spec": spec, "spec_json": json.dumps(spec), "metrics": mdoc, "host": HOST, "pid": os.getpid(),
            "sweep_id": pl.study_id}


class _Evaluator:
    """Runs (parameter set, seed) simulations on an executor; opened on first use."""

    def __init__(self, executor: str, workers: int | None, listen: str, tls: tuple[str, str, str] | None) -> None:
        self.args = (executor, workers, listen, tls)
        self.ex: Any = None
        self.futs: list[Any] = []

    def submit(self, jobs: list[tuple[str, int, Params, str]], case: str) -> list[tuple[Any, str]]:
        """Start ``jobs`` (run_id, seed, params, engine); returns a handle for :meth:`collect`."""
        from ..runs.sweep import open_executor, run_batch

        if not jobs:
            return []
        if self.ex is None:
            self.ex = open_executor(*self.args)
        handle = [(self.ex.submit(run_batch, [(rid, s, case, p, eng)], "none"), rid) for rid, s, p, eng in jobs]
        self.futs += [f for f, _ in handle]
        return handle

    def collect(self, handle: list[tuple[Any, str]]) -> dict[str, dict[str, Any]]:
        """Wait for the jobs of ``handle``: {run_id: result of :func:`satexp.runs.sweep.run_batch`}."""
        out: dict[str, dict[str, Any]] = {}
        if not handle:
            return out
        ids = {id(f): rid for f, rid in handle}
        for f in self.ex.as_completed([f for f, _ in handle]):
            try:
                for r in f.result():
                    out[r["run_id"]] = r
            except Exception as e:  # a worker died: that simulation failed, the trial gets the worst value
                out[ids[id(f)]] = {"run_id": ids[id(f)], "status": "failed", "message": f"{type(e).__name__}: {e}",
                                   "metrics": {}, "wall_s": 0.0}
        done = set(ids)
        self.futs = [f for f in self.futs if id(f) not in done]
        return out

    def run(self, jobs: list[tuple[str, int, Params, str]], case: str) -> dict[str, dict[str, Any]]:
        """:meth:`submit` then :meth:`collect`."""
        return self.collect(self.submit(jobs, case))

    def close(self) -> None:
        """Cancel what is pending and close the executor."""
        if self.ex is not None:
            self.ex.cancel(self.futs)
            self.ex.close()
            self.ex = None


def _jobs(pl: TunePlan, items: list[tuple[str, dict[str, float], Params | None]],
          seeds: list[int]) -> list[tuple[str, int, Params, str]]:
    return [(f"{k}-s{s}", s, p, pl.engine) for k, _, p in items if p is not None for s in seeds]


def _results(pl: TunePlan, items: list[tuple[str, dict[str, float], Params | None]], seeds: list[int],
             res: dict[str, dict[str, Any]]) -> dict[str, tuple[float, str, str, dict[str, float | None], float]]:
    """Per parameter set (key, values, params): (value, status, message, metrics, CPU-side wall of its runs)."""
    out = {}
    for k, _, p in items:
        if p is None:
            continue
        per = {s: res[f"{k}-s{s}"] for s in seeds}
        value, st, msg, mets = _objective(pl, seeds, per)
        if pl.objective not in mets and st == "ok":
            raise SatexpError(f"--objective {pl.objective!r}: no such metric for case {pl.case!r} "
                              f"(e.g. {', '.join(list(per[seeds[0]]['metrics'])[:8])}; docs/metrics.md)")
        out[k] = (value, st, msg, mets, sum(per[s].get("wall_s", 0.0) for s in seeds))
    return out


def _ci(vals: list[float]) -> tuple[float, float, float]:
    from scipy import stats

    v = np.asarray(vals, dtype=np.float64)
    mean = float(v.mean())
    if v.size < 2:
        return mean, math.nan, math.nan
    half = float(stats.t.ppf(0.975, v.size - 1)) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return mean, mean - half, mean + half


def tune_study(pl: TunePlan, runs_dir: Path, executor: str = "local", workers: int | None = None,
               listen: str = "127.0.0.1", tls: tuple[str, str, str] | None = None,
               progress: Callable[[int, int, float], None] | None = None,
               enqueue: list[dict[str, float]] | None = None, start_from_spec: bool = True,
               holdout: bool = True) -> TuneResult:
    """Run (or resume) one study; see the module docstring.

    Parameters
    ----------
    pl : TunePlan
    runs_dir : Path
    executor, workers, listen, tls
        As ``satexp sweep`` (:func:`satexp.runs.sweep.open_executor`).
    progress : callable, optional
        ``progress(done, total, best)`` after every trial.
    enqueue : list of dict, optional
        Parameter sets to try first (key -> value), after the spec's own.
    start_from_spec : bool
        Trial 0 is the case's own values (where inside the space).
    holdout : bool
        Re-evaluate the best trial (and the case's own values) on the hold-out seeds.

    Returns
    -------
    TuneResult

    Raises
    ------
    KeyboardInterrupt
        After recording the study as interrupted (finished trials kept).
    """
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend
    from optuna.trial import TrialState

    from ..runs import envinfo
    from ..runs.durable import deferred_interrupts, write_json
    from ..runs.registry import Registry
    from ..runs.repair import BATCH_DIR, SWEEP_FILE

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    t_start = time.perf_counter()
    reg = Registry(runs_dir)
    reg.ensure()
    sdir = runs_dir / pl.study_id
    (sdir / BATCH_DIR).mkdir(parents=True, exist_ok=True)
    old = reg.sweep(pl.study_id)
    if old and old.get("sweep_id") == pl.study_id and old["status"] == "running":
        raise SatexpError(f"study {pl.study_id} is running ({old.get('note')}); wait for it or stop it first")
    n_rows = pl.trials + (2 * len(pl.holdout_seeds) if holdout else 0)
    created = (old or {}).get("started") or envinfo.now_iso()
    doc = dict(pl.definition, sweep_id=pl.study_id, def_hash=pl.def_hash, n_runs=n_rows, trials=pl.trials,
               created=created, kind="tune")
    write_json(sdir / SWEEP_FILE, doc)
    reg.upsert_sweep(pl.study_id, pl.spec.name, pl.def_hash, doc, n_rows, "running", created)
    storage = JournalStorage(JournalFileBackend(str(sdir / JOURNAL)))
    study = optuna.create_study(study_name=pl.study_id, storage=storage, direction="minimize", load_if_exists=True)
    dists = _distributions(pl.dims)
    git = envinfo.git_info()
    n_files = len(list((sdir / BATCH_DIR).glob("*.json")))
    res = TuneResult(pl.study_id, pl.spec.name, pl.case, pl.objective, pl.trials, 0, 0, math.inf, {}, None, [],
                     None, None, study_dir=sdir)
    ev = _Evaluator(executor, workers, listen, tls)
    status, message = "complete", ""

    def write_rows(rows: list[dict[str, Any]]) -> None:
        nonlocal n_files
        with deferred_interrupts():
            n_files += 1
            write_json(sdir / BATCH_DIR / f"{n_files:05d}-{os.getpid()}.json",  # the spec once, as its JSON text
                       {"format": "satexp-sweep-batch/1", "sweep_id": pl.study_id,
                        "rows": [{k: v for k, v in r.items() if k != "spec"} for r in rows]})
            reg.insert_rows(rows)

    def best_now() -> float:
        vals = [t.value for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
                if t.value is not None]
        return min(vals) if vals else math.inf

    try:
        existing = study.get_trials(deepcopy=False)
        finished = [t for t in existing if t.state == TrialState.COMPLETE]
        res.skipped = len(finished)
        if not existing:  # trial 0: the case's own values; then what the caller enqueues
            first = []
            if start_from_spec:
                own = {d.key: current_value(pl.base, d) for d in pl.dims}
                if all(v is not None and d.low <= v <= d.high for d, v in zip(pl.dims, own.values())):
                    first.append({k: float(v) for k, v in own.items() if v is not None})
            for e in first + list(enqueue or []):
                study.enqueue_trial(e, skip_if_exists=False)
        done = len(finished)
        if progress:
            progress(done, pl.trials, best_now())
        inflight: collections.deque[tuple[list[tuple[int, dict[str, float]]], list[Any], dict[str, str], Any,
                                          str]] = collections.deque()

        def launch() -> bool:
            """Start the next batch: trials left running by an interrupt (one original batch), else new ones."""
            all_t = study.get_trials(deepcopy=False)
            flying = {num for b in inflight for num, _ in b[0]}
            running = sorted((t for t in all_t if t.state == TrialState.RUNNING and t.number not in flying),
                             key=lambda t: t.number)
            todo: list[tuple[int, dict[str, float]]] = []
            if running:  # redo them in their own batches, so the study goes on as if never interrupted
                b0 = running[0].number // pl.batch
                todo = [(t.number, {k: float(v) for k, v in t.params.items()}) for t in running
                        if t.number // pl.batch == b0]
            else:
                n_asked = len([t for t in all_t if t.state in (TrialState.COMPLETE, TrialState.FAIL,
                                                               TrialState.RUNNING)])
                n_new = min(pl.batch, pl.trials - n_asked)
                if n_new <= 0:
                    return False
                study.sampler = optuna.samplers.TPESampler(seed=_batch_seed(pl.sampler_seed, len(all_t) // pl.batch))
                for _ in range(n_new):
                    tr = study.ask(dists)
                    todo.append((tr.number, {k: float(v) for k, v in tr.params.items()}))
            items: list[Any] = []
            invalid: dict[str, str] = {}
            for num, vals in todo:
                key = f"{pl.study_id}-t{num:05d}"
                try:
                    items.append((key, vals, trial_params(pl, vals)))
                except SatexpError as e:  # the spec check rejects this point: the worst value
                    items.append((key, vals, None))
                    invalid[key] = str(e)
            inflight.append((todo, items, invalid, ev.submit(_jobs(pl, items, pl.train_seeds), pl.case),
                             envinfo.now_iso()))
            return True

        while True:
            # two batches in flight: the workers simulate batch b+1 while this process records batch b
            # and samples b+2 (TPE then sees each batch's results one batch later)
            while len(inflight) < DEPTH and launch():
                pass
            if not inflight:
                break
            todo, items, invalid, handle, started = inflight.popleft()
            out = _results(pl, items, pl.train_seeds, ev.collect(handle))
            rows = []
            told: list[tuple[int, float]] = []
            for (num, vals), (key, _, p) in zip(todo, items):
                if p is None:
                    value, st, msg, mets, wall = math.inf, "failed", invalid[key], {"objective": None}, 0.0
                else:
                    value, st, msg, mets, wall = out[key]
                rows.append(_row(pl, key, _seed_label(pl.train_seeds), vals, p, st, msg, mets, wall, num, git,
                                 started))
                res.statuses[st] = res.statuses.get(st, 0) + 1
                res.trials.append({"trial": num, "params": vals, "value": value, "status": st})
                told.append((num, value))
            with deferred_interrupts():  # the rows, then Optuna's record: a told trial is in the registry
                write_rows(rows)
                for num, v in told:
                    study.tell(num, v)
            done += len(todo)
            res.done += len(todo)
            if progress:
                progress(done, pl.trials, best_now())
        complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
        finite = [t for t in complete if t.value is not None and math.isfinite(t.value)]
        if finite:
            bt = min(finite, key=lambda t: (t.value, t.number))
            res.best_value, res.best_trial = float(bt.value), bt.number
            res.best_params = {k: float(v) for k, v in bt.params.items()}
            res.overrides = set_lines(pl, res.best_params)
        else:
            status, message = "failed", f"every one of {len(complete)} trials diverged or failed"
        if holdout and finite:
            own = {d.key: current_value(pl.base, d) for d in pl.dims}
            own_f = {k: float(v) for k, v in own.items() if v is not None}
            items = [(f"{pl.study_id}-best", res.best_params, trial_params(pl, res.best_params)),
                     (f"{pl.study_id}-base", own_f, pl.base)]
            started = envinfo.now_iso()
            hres = _holdout(ev, pl, items)
            rows = []
            for (key, vals, p), lab in zip(items, ("best", "base")):
                per, mets_h = hres[key]
                vals_h = [per[s] for s in pl.holdout_seeds]
                n_bad = sum(1 for v in vals_h if not math.isfinite(v))
                good = [v for v in vals_h if math.isfinite(v)]
                mean, lo, hi = _ci(good) if good else (math.inf, math.nan, math.nan)
                if n_bad:
                    mean = math.inf
                ho = HoldOut(lab, vals_h, n_bad, mean, lo, hi,
                             {k: mets_h.get(k) for k in HOLDOUT_MEANS if k in mets_h})
                if lab == "best":
                    res.holdout = ho
                else:
                    res.baseline = ho
                mets_h.update({"holdout_mean": mean if math.isfinite(mean) else None,
                               "holdout_ci95_lo": lo if math.isfinite(lo) else None,
                               "holdout_ci95_hi": hi if math.isfinite(hi) else None})
                rows.append(_row(pl, key, _seed_label(pl.holdout_seeds), vals, p, "ok" if not n_bad else "diverged",
                                 "" if not n_bad else f"{n_bad} hold-out seeds diverged or failed", mets_h, 0.0,
                                 res.best_trial if lab == "best" else None, git, started))
            write_rows(rows)
        _write_result(sdir, pl, res)
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted after {res.done} trials this session"
        raise
    except BaseException as e:
        status, message = "failed", f"{type(e).__name__}: {e}"
        raise
    finally:
        with deferred_interrupts():
            ev.close()
            res.status = status
            res.wall_s = time.perf_counter() - t_start
            reg.upsert_sweep(pl.study_id, pl.spec.name, pl.def_hash, doc, n_rows, status, created, message,
                             envinfo.now_iso())
    return res


def _seed_label(seeds: list[int]) -> str:
    return f"{seeds[0]}:{seeds[-1] + 1}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else ",".join(map(str, seeds))


def _holdout(ev: _Evaluator, pl: TunePlan, items: list[tuple[str, dict[str, float], Params]]) -> dict[
        str, tuple[dict[int, float], dict[str, float | None]]]:
    """Objective metric per hold-out seed (inf where bad) and the mean metrics, per parameter set."""
    jobs = [(f"{k}-s{s}", s, p, pl.engine) for k, _, p in items for s in pl.holdout_seeds]
    res = ev.run(jobs, pl.case)
    out = {}
    for k, _, _ in items:
        per_r = {s: res[f"{k}-s{s}"] for s in pl.holdout_seeds}
        _, _, _, mets = _objective(pl, pl.holdout_seeds, per_r)
        per = {}
        for s, r in per_r.items():
            v = r.get("metrics", {}).get(pl.objective) if r["status"] == "ok" else None
            per[s] = math.inf if v is None else float(v)
        out[k] = (per, mets)
    return out


def _write_result(sdir: Path, pl: TunePlan, res: TuneResult) -> None:
    from ..runs.durable import write_json

    f = lambda v: v if isinstance(v, float) and math.isfinite(v) else None  # noqa: E731
    write_json(sdir / RESULT, {
        "format": "satexp-tune-result/1", "study_id": pl.study_id, "experiment": pl.spec.name, "case": pl.case,
        "objective": pl.objective, "trials": pl.trials, "train_seeds": pl.train_seeds,
        "holdout_seeds": pl.holdout_seeds, "best_trial": res.best_trial, "best_value": f(res.best_value),
        "best_params": res.best_params, "overrides": res.overrides,
        "holdout": res.holdout.to_dict() if res.holdout else None,
        "baseline": res.baseline.to_dict() if res.baseline else None})
    text = (f"# satexp tune {pl.spec.name} --case {pl.case}: study {pl.study_id}\n"
            f"# best trial {res.best_trial}: mean {pl.objective} {res.best_value:.6g} over seeds "
            f"{_seed_label(pl.train_seeds)}\n"
            f"# use: satexp run {pl.spec.name} --case {pl.case} --overrides {sdir / OVERRIDES}\n"
            + "".join(line + "\n" for line in res.overrides))
    tmp = sdir / (OVERRIDES + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, sdir / OVERRIDES)


def tune(experiment: str, cases: list[str] | str | None = None, trials: int | None = None,
         objective: str | None = None, train_seeds: list[int] | None = None, holdout_seeds: list[int] | None = None,
         overrides: Any = (), sampler_seed: int = 0, batch: int = BATCH, engine: str = "c",
         runs_dir: str | Path | None = None, executor: str = "local", workers: int | None = None,
         listen: str = "127.0.0.1", tls: tuple[str, str, str] | None = None,
         progress: Callable[[str, int, int, float], None] | None = None,
         enqueue: list[dict[str, float]] | None = None, start_from_spec: bool = True,
         holdout: bool = True) -> dict[str, TuneResult]:
    """Tune the cases of an experiment, each with the same budget (``satexp tune``).

    Parameters
    ----------
    experiment : str
    cases : str or list of str, optional
        Default: every case with a search space.
    trials : int, optional
        Trials per case (default: the spec's ``tune.trials``).
    objective : str, optional
        A metric, averaged over the training seeds (default ``tune.objective``, else ``e_rms``).
    train_seeds, holdout_seeds : list of int, optional
        Default: the spec's (``0:5`` and ``5:25``).
    overrides : iterable of str, or mapping
        ``--set`` overrides applied before tuning (as :func:`satexp.run`).
    sampler_seed : int
        Seed of the TPE sampler: the same seed, the same study.
    batch : int
        Trials asked at once (part of the study's identity, not the worker count).
    engine : {"c", "python"}
    runs_dir : path, optional
        Default ``$SATEXP_RUNS_DIR`` or ``./runs``.
    executor, workers, listen, tls
        As ``satexp sweep``.
    progress : callable, optional
        ``progress(case, done, total, best)``.
    enqueue : list of dict, optional
        Parameter sets to try first (after the case's own).
    start_from_spec : bool
        Trial 0 is the case's own values.
    holdout : bool
        Re-evaluate the best on the hold-out seeds.

    Returns
    -------
    dict of str to TuneResult
        Per case.

    Raises
    ------
    SatexpError
        A bad experiment, case, key or space (one line).
    """
    from .. import runs
    from . import set_texts as _overrides
    from ..experiments import load_experiment

    spec = load_experiment(experiment)
    space = (spec.tune or {}).get("space", {})
    if cases is None:
        names = list(space)
        if not names:
            raise SatexpError(f"{spec.where}: no [tune.space.<case>] tables; nothing to tune")
    else:
        names = [cases] if isinstance(cases, str) else list(cases)
    rd = Path(runs_dir) if runs_dir is not None else runs.runs_dir_default()
    sets = _overrides(overrides)
    plans = [plan(spec, c, sets, trials, train_seeds, holdout_seeds, objective, sampler_seed, batch, engine)
             for c in names]
    out: dict[str, TuneResult] = {}
    for pl in plans:
        cb = (lambda d, t, b, c=pl.case: progress(c, d, t, b)) if progress else None
        out[pl.case] = tune_study(pl, rd, executor, workers, listen, tls, cb, enqueue, start_from_spec, holdout)
    return out
