"""Build the reproduction report: run (or reuse) its sweeps, aggregate, verdicts, plots, Markdown + HTML.

Reuse: the report's sweeps live in their own runs directory,
``RUNS_DIR/report/<code>/`` where ``<code>`` is a hash of the code that
computes a run (the engines, the core, the metrics, the run machinery, the
compiled C core) -- so a changed code computes afresh instead of reading
stale rows, and an unchanged one finds every run of an unchanged sweep (the
sweep id is a hash of the experiment's spec, seeds, cases, grid, overrides
and engine; :func:`satexp.runs.sweep.plan`).  The whole report is keyed on
the sweep definitions, the resolved parameters, the seeds, the engine, the
code hash, the report's own code and templates and which of issue 15's
instruments exist: when nothing changed and the files are there, nothing is
recomputed or redrawn.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SatexpError
from . import adapter
from .fmt import cell, fmt
from .plan import (ACT_MODELS, ACT_PLANTS, AW_LABELS, AW_SCHEMES, CHAPTERS, FACTORS, FEASIBLE_SAT, VERDICT_RULE,
                   MIN_GAIN, Chapter, Reading, SweepDef, gain_axes, sweeps)
from .quotes import QUOTES

FORMAT = "satexp-report/1"
NUMBERS_FILE = "report.json"
INDEX_FILE = "report-index.json"
FLOOR_CACHE = "report-floor.json"


# ------------------------------------------------------------------ identity
_CODE_PARTS = ("blocks", "core", "engines", "experiments", "runs")


def code_hash() -> str:
    """sha256 of the code that computes a run: the blocks, core, engines, experiments (metrics), runs packages,
    the shipped specs and the compiled C core (``satexp._sx``), with the package version."""
    from .._version import __version__
    from ..experiments import SPECS_DIR

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(__version__.encode())
    files: list[Path] = []
    for part in _CODE_PARTS:
        files += sorted(p for p in (root / part).rglob("*") if p.is_file() and p.suffix in (".py", ".toml"))
    files += sorted(p for p in Path(SPECS_DIR).glob("*.toml") if p not in files)
    files += sorted(root.glob("_sx*.so")) + sorted(root.glob("_sx*.pyd"))
    for f in files:
        h.update((str(f.relative_to(root)) if f.is_relative_to(root) else f"specs/{f.name}").encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _report_code_hash() -> str:
    here = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(here.rglob("*")):
        if f.is_file() and f.suffix in (".py", ".j2", ".css"):
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


# ------------------------------------------------------------------ options
@dataclass
class Options:
    """What ``satexp report`` was asked for.

    Attributes
    ----------
    experiments : list of str
        Only the claims / sections of these experiments (empty: every one).
    seeds : list of int
    gain_seeds : list of int
    sets : list of str
        ``--set`` lines applied to every sweep (e.g. ``t_final=2`` for a quick report).
    out : Path
    runs_dir : Path
    engine : str
    workers : int or None
    gain_study : bool
    plots : bool
    progress : bool
    """

    experiments: list[str] = field(default_factory=list)
    seeds: list[int] = field(default_factory=lambda: list(range(50)))
    gain_seeds: list[int] = field(default_factory=lambda: list(range(20)))
    sets: list[str] = field(default_factory=list)
    out: Path = Path("docs/report")
    runs_dir: Path = Path("runs")
    engine: str = "c"
    workers: int | None = None
    gain_study: bool = True
    plots: bool = True
    progress: bool = True
    verdicts: Path | None = None
    """Stored ``satexp verdicts`` rows (the committed docs/verdicts): the tuned gains where no study is found."""


KNOWN = ("pendulum", "twolink", "flexible_sine", "flexible_accel", "antiwindup", "actuators")


def _selected(opts: Options) -> tuple[list[Chapter], bool]:
    for e in opts.experiments:
        if e not in KNOWN:
            raise SatexpError(f"report: unknown experiment {e!r} (the report covers: {', '.join(KNOWN)})")
    sel = set(opts.experiments)
    if not sel:
        return list(CHAPTERS), True
    chs = [c for c in CHAPTERS if c.experiment in sel or ("antiwindup" in sel and c.aw_group)]
    return chs, (not sel or "actuators" in sel)


# ------------------------------------------------------------------ issue 15's instruments
def _controllers(ch: Chapter) -> list[tuple[str, str, str]]:
    """(experiment, case, label) of every controller of a claim table."""
    out = [(ch.experiment, ch.pd, "PD"), (ch.experiment, ch.nn, "NN")]
    if ch.aw_group:
        out += [("antiwindup", f"{ch.aw_group}_{s}", AW_LABELS[s]) for s in AW_SCHEMES]
    return out


def _instruments(chapters: list[Chapter], actuators: bool, runs_dir: Path, t_final: dict[str, float],
                 user: tuple[str, ...], store: Path | None = None) -> tuple[dict[str, Any], list[SweepDef]]:
    """What the adapter gives now (tuned ``--set`` lines, noise ``--set`` lines, or pending reasons), and the
    sweeps that evaluate them on the report's seeds."""
    got: dict[str, Any] = {}
    defs: list[SweepDef] = []

    def ask(kind: str, exp: str, case: str) -> list[str] | adapter.Pending:
        k = f"{kind}/{exp}/{case}"
        if k not in got:
            v = (adapter.tuned_sets(exp, case, runs_dir, store) if kind == "tuned"
                 else adapter.noise_sets(exp, case))
            got[k] = v
        return got[k]  # type: ignore[no-any-return]

    for ch in chapters:
        for exp, case, _ in _controllers(ch):
            t = ask("tuned", exp, case)
            if not isinstance(t, adapter.Pending):
                extra = (f"t_final={t_final[ch.experiment]!r}",) if exp == "antiwindup" else ()
                defs.append(SweepDef(f"tuned-{ch.claim}-{case}", exp, (case,), (), extra + tuple(t) + user,
                                     "main", "none"))
    if actuators:
        for plant, _ in ACT_PLANTS:
            for m, _, extra in ACT_MODELS:
                base = "gain" if extra else m
                for c in ("pd", "nn"):
                    case = f"{plant}-{base}_{c}"
                    for kind, src in (("tuned", f"{plant}-sat_{c}"), ("retuned", case + (f"@{m}" if extra else ""))):
                        if "@" in src:  # m = 0.3: retuned at m = 0.3 (its verdicts row), not the m = 0.5 study
                            if f"tuned/actuators/{src}" not in got:
                                got[f"tuned/actuators/{src}"] = adapter.row_sets(store, "actuators", case,
                                                                                 f"act-{plant}-{m}")
                            t = got[f"tuned/actuators/{src}"]
                        else:
                            t = ask("tuned", "actuators", src)
                            if not isinstance(t, adapter.Pending) and src != case:
                                t = adapter.moved(list(t), src, case)  # the nominal gains, on this model's case
                        if not isinstance(t, adapter.Pending):
                            defs.append(SweepDef(f"act-{kind}-{plant}-{m}-{c}", "actuators", (case,), (),
                                                 extra + tuple(t) + user, "main", "none"))
                    nz = ask("noise", "actuators", case)
                    if not isinstance(nz, adapter.Pending):
                        defs.append(SweepDef(f"act-noise-{plant}-{m}-{c}", "actuators", (case,), (),
                                             extra + tuple(nz) + user, "main", "none"))
                        t = ask("tuned", "actuators", f"{plant}-sat_{c}")
                        if not isinstance(t, adapter.Pending):  # tuned on m = 1 without noise, then noise on
                            t = adapter.moved(list(t), f"{plant}-sat_{c}", case)
                            defs.append(SweepDef(f"act-tuned_noise-{plant}-{m}-{c}", "actuators", (case,), (),
                                                 extra + tuple(t) + tuple(nz) + user, "main", "none"))
    return got, defs


# ------------------------------------------------------------------ planning
@dataclass
class Planned:
    """A sweep definition with its resolved plan."""

    d: SweepDef
    plan: Any  # satexp.runs.sweep.SweepPlan
    seeds: list[int]


def horizons(opts: Options, chapters: list[Chapter]) -> dict[str, float]:
    """Each chapter experiment's horizon, resolved with the user's ``--set`` (its antiwindup sweep's too)."""
    from ..experiments import load_experiment
    from ..experiments.spec import parse_override

    over = [parse_override(s) for s in opts.sets]
    return {ch.experiment: float(load_experiment(ch.experiment).resolve(over, cases=[ch.pd])[ch.pd].t_final)
            for ch in chapters}


def _plan_all(opts: Options, chapters: list[Chapter], actuators: bool,
              extra: list[SweepDef] | None = None) -> tuple[list[Planned], dict[str, float]]:
    from ..experiments import load_experiment
    from ..experiments.spec import parse_override
    from ..runs.sweep import plan

    user = tuple(opts.sets)
    over = [parse_override(s) for s in user]
    t_final: dict[str, float] = {}
    specs: dict[str, Any] = {}
    for ch in chapters:
        spec = specs.setdefault(ch.experiment, load_experiment(ch.experiment))
        p = spec.resolve(over, cases=[ch.pd])[ch.pd]
        t_final[ch.experiment] = float(p.t_final)
    keys = {f"claim-{c.claim}" for c in chapters} | {f"aw-{c.claim}" for c in chapters}
    keys |= {f"gain-{c.claim}-lam" for c in chapters} | {f"gain-{c.claim}-S" for c in chapters}
    out: list[Planned] = []
    for d in sweeps(t_final, user, opts.gain_study) + list(extra or []):
        if not (d.key in keys or d.key.startswith("tuned-") or (actuators and d.key.startswith("act"))):
            continue
        seeds = opts.seeds if d.seeds == "main" else opts.gain_seeds
        spec = specs.setdefault(d.experiment, load_experiment(d.experiment))
        out.append(Planned(d, plan(spec, seeds, list(d.cases), list(d.grid), list(d.sets), opts.engine), seeds))
    return out, t_final


def _complete(reg: Any, pl: Any) -> bool:
    sw = reg.sweep(pl.sweep_id)
    return bool(sw) and sw.get("sweep_id") == pl.sweep_id and len(reg.finished_ids(pl.sweep_id)) >= pl.n_runs


# ------------------------------------------------------------------ progress
class _Bar:
    """A rich progress bar over every run of the report (only on a terminal)."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.done = total, 0
        self.bar: Any = None
        self.task: Any = None
        if enabled and total and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                                console=Console(stderr=True), transient=True)
            self.bar.start()
            self.task = self.bar.add_task("report", total=total)

    def sweep(self, label: str) -> Callable[[int, int], None]:
        base = self.done

        def cb(done: int, _total: int) -> None:
            self.done = base + done
            if self.bar is not None:
                self.bar.update(self.task, completed=self.done, description=label)
        return cb

    def phase(self, label: str) -> None:
        if self.bar is not None:
            self.bar.update(self.task, description=label)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


# ------------------------------------------------------------------ stored seed runs (`satexp show`)
def _seed_run(runs_root: Path, experiment: str, cases: list[str], sets: list[str], engine: str) -> dict[str, Any]:
    """The run of ``experiment`` at its spec's seed (stored, so ``satexp show ID`` prints its metrics), reused
    when one with the same definition is registered."""
    from ..experiments import load_experiment
    from ..runs import make_request, run
    from ..runs.registry import Registry
    from ..runs.store import METRICS_FILE, read_json

    req = make_request(load_experiment(experiment), None, engine, cases, sets)
    key = hashlib.sha256(json.dumps([experiment, cases, sets, engine, str(req.seed), req.meta["spec_sha256"]])
                         .encode()).hexdigest()
    idx_path = runs_root / INDEX_FILE
    idx = json.loads(idx_path.read_text()) if idx_path.is_file() else {}
    rid = idx.get(key)
    if rid:
        row = Registry(runs_root).get(rid)
        d = runs_root / rid
        if row and row.get("status") == "ok" and (d / METRICS_FILE).is_file():
            return {"run_id": rid, "seed": req.seed, "metrics": read_json(d / METRICS_FILE)}
    s = run(req, runs_root, record=False, argv=["satexp", "report"])
    if s.status != "ok":
        raise SatexpError(f"report: the seed run of {experiment} ended {s.status}: {s.message}")
    idx[key] = s.run_id
    tmp = idx_path.with_name(idx_path.name + ".tmp")
    tmp.write_text(json.dumps(idx, indent=1))
    os.replace(tmp, idx_path)
    return {"run_id": s.run_id, "seed": req.seed, "metrics": read_json(s.run_dir / METRICS_FILE)}


# ------------------------------------------------------------------ numbers
def _stat(st: Any) -> dict[str, Any]:
    return {"n": st.n, "n_runs": st.n_runs, "n_diverged": st.n_diverged, "n_failed": st.n_failed,
            "mean": st.mean, "std": st.std, "min": st.min, "max": st.max, "lo": st.ci95_lo, "hi": st.ci95_hi}


class _Agg:
    """The aggregates of every sweep: ``(sweep key, grid point, case) -> {metric: stat dict}``."""

    def __init__(self, runs_root: Path, planned: list[Planned]) -> None:
        from ..runs.report import aggregate

        self.by: dict[tuple[str, int, str], dict[str, dict[str, Any]]] = {}
        self.ids: dict[str, str] = {}
        self.plans: dict[str, Any] = {}
        for p in planned:
            self.ids[p.d.key] = p.plan.sweep_id
            self.plans[p.d.key] = p.plan
            _, stats = aggregate(runs_root, p.plan.sweep_id)
            for st in stats:
                self.by.setdefault((p.d.key, st.grid_point, st.case), {})[st.metric] = _stat(st)

    def row(self, label: str, kind: str, sweep: str, case: str, g: int = 0) -> dict[str, Any]:
        return {"label": label, "kind": kind, "sweep": sweep, "sweep_id": self.ids.get(sweep), "case": case,
                "grid_point": g, "stats": self.by.get((sweep, g, case), {})}


def _pending_row(label: str, kind: str, why: str) -> dict[str, Any]:
    return {"label": label, "kind": kind, "sweep": None, "sweep_id": None, "case": None, "grid_point": None,
            "stats": {}, "pending": why}


def _cell(st: dict[str, Any] | None) -> str:
    return cell(st)


def _test(r: Reading, pd: dict[str, Any] | None, nn: dict[str, Any] | None) -> dict[str, Any]:
    out: dict[str, Any] = {"key": r.key, "label": r.label, "group": r.group, "metric": r.metric,
                           "plant": r.plant, "counted": r.plant == "text", "pd": pd, "nn": nn,
                           "passed": False, "ratio": None}
    if r.test == "pd_within":
        if pd and math.isfinite(pd["hi"]):
            out["passed"] = bool(pd["hi"] <= r.bound)
            out["detail"] = f"PD upper bound {fmt(pd['hi'])} vs {fmt(r.bound)}"
        else:
            out["detail"] = "no PD interval"
        return out
    if not pd or not nn or not all(math.isfinite(x) for x in (pd["lo"], pd["hi"], nn["lo"], nn["hi"])):
        out["detail"] = "no interval (diverged runs, or fewer than 2 seeds)"
        return out
    ratio = nn["mean"] / pd["mean"] if pd["mean"] else math.inf
    out["ratio"] = ratio
    disjoint = nn["hi"] < pd["lo"]
    if r.test == "better":
        out["passed"] = bool(disjoint and ratio <= MIN_GAIN)
    else:  # five
        out["passed"] = bool(disjoint and pd["mean"] >= 5.0 * nn["mean"])
    out["detail"] = f"NN/PD {fmt(ratio)}" + ("" if disjoint else ", intervals overlap" if nn["lo"] < pd["hi"]
                                           and nn["hi"] > pd["lo"] else ", NN worse")
    if r.test == "better" and disjoint and ratio > MIN_GAIN:
        out["detail"] += f", less than {100 * (1 - MIN_GAIN):.0f} % better"
    return out


def _verdict(tests: list[dict[str, Any]]) -> tuple[str, str]:
    counted = [t for t in tests if t["counted"]]
    ok = [t for t in counted if t["passed"]]
    bad = [t for t in counted if not t["passed"]]
    verdict = ("reproduced" if counted and len(ok) == len(counted) else
               "partly reproduced" if ok else "not reproduced")

    def names(ts: list[dict[str, Any]]) -> str:
        return "; ".join(f"{t['label'].split(':')[0]} ({t.get('detail', '')})" for t in ts)
    reason = f"{len(ok)} of {len(counted)} readings on the text's model pass"
    if ok:
        reason += f" -- {names(ok)}"
    if bad:
        reason += f"; failing: {names(bad)}"
    return verdict, reason + "."


def _claim(ch: Chapter, agg: _Agg, runs_root: Path, seed_run: dict[str, Any] | None, sets: list[str],
           floor_cache: dict[str, Any], instruments: dict[str, Any]) -> dict[str, Any]:
    key = f"claim-{ch.claim}"
    rows = [agg.row("PD (the text's gains)", "pd", key, ch.pd), agg.row("NN (the text's gains)", "nn", key, ch.nn)]
    best = None
    if ch.aw_group:
        aw = f"aw-{ch.claim}"
        rows.append(agg.row(f"antiwindup {ch.aw_group}_pd: PD", "aw_pd", aw, f"{ch.aw_group}_pd"))
        rows.append(agg.row(f"antiwindup {ch.aw_group}_nn: NN", "aw_nn", aw, f"{ch.aw_group}_nn"))
        scheme_rows = [agg.row(f"antiwindup {ch.aw_group}_{s}: {AW_LABELS[s]}", "aw", aw, f"{ch.aw_group}_{s}")
                       for s in AW_SCHEMES]
        rows += scheme_rows
        fin = [r for r in scheme_rows if r["stats"].get("e_rms") and math.isfinite(r["stats"]["e_rms"]["mean"])
               and r["stats"]["e_rms"]["n"] == r["stats"]["e_rms"]["n_runs"]]
        if fin:
            best = min(fin, key=lambda r: r["stats"]["e_rms"]["mean"])
            best["best"] = True
    else:
        rows.append(_pending_row("anti-windup schemes", "aw",
                                 "not in the antiwindup experiment (its flexible-link cases track sin t, "
                                 "not this profile)"))
    if ch.arm:
        rows.append(agg.row("PD on the coupled arm (6.45)", "pd_arm", key, ch.arm[0]))
        rows.append(agg.row("NN on the coupled arm (6.45)", "nn_arm", key, ch.arm[1]))
    for lab, a, b in ch.extra:
        rows.append(agg.row(f"PD, {lab}", "pd_extra", key, a))
        rows.append(agg.row(f"NN, {lab}", "nn_extra", key, b))
    # tuned gains and the floor, through the adapter
    tuned = []
    for exp, case, lab in _controllers(ch):
        t = instruments.get(f"tuned/{exp}/{case}", adapter.Pending())
        k = f"tuned-{ch.claim}-{case}"
        if isinstance(t, adapter.Pending) or k not in agg.ids:
            tuned.append(dict(_pending_row(f"{lab} (tuned gains)", "tuned", str(t)), experiment=exp, case=case,
                              sets=None))
        else:
            tuned.append(dict(agg.row(f"{lab} (tuned gains)", "tuned", k, case), experiment=exp, pending=None,
                              sets=list(t)))
    fl = adapter.floor_metrics(ch.experiment, ch.pd, runs_root, sets, floor_cache)
    floor = None if isinstance(fl, adapter.Pending) else fl
    rows.append(_pending_row("floor (optimal control, CasADi + IPOPT)", "floor", str(fl)) if floor is None else
                dict(_pending_row("floor (optimal control, CasADi + IPOPT)", "floor", ""), pending=None, floor=floor))
    for r in rows + tuned:
        e = r["stats"].get("e_rms")
        r["ratio_to_floor"] = (e["mean"] / floor["e_rms"] if floor and e and floor["e_rms"] > 0 else
                               None if floor else adapter.PENDING)
    pd, nn = rows[0]["stats"], rows[1]["stats"]
    pda, nna = (agg.by.get((key, 0, ch.arm[0]), {}), agg.by.get((key, 0, ch.arm[1]), {})) if ch.arm else ({}, {})
    tests = [_test(r, (pd if r.plant == "text" else pda).get(r.metric), (nn if r.plant == "text" else nna)
                   .get(r.metric)) for r in ch.readings]
    verdict, reason = _verdict(tests)
    # feasibility: the torque the reference needs (inverse dynamics along x_d), per joint, against the limit
    p = agg.plans[key].params[(0, ch.pd)]
    feas = []
    j = 1
    while f"tau_needed{j}_peak" in pd:
        feas.append({"joint": j, "peak": pd[f"tau_needed{j}_peak"], "out_frac": pd[f"tau_needed{j}_out_frac"],
                     "tau_max": float(p.actuator.tau_max), "tau_min": float(p.actuator.tau_min)})
        j += 1
    metrics = []
    for r in ch.readings:
        if r.metric not in metrics:
            metrics.append(r.metric)
    for m in ("e_rms", "sat_frac"):
        if m not in metrics:
            metrics.append(m)
    return {"claim": ch.claim, "title": ch.title, "experiment": ch.experiment, "figures": ch.figures,
            "quotes": [{"section": q.section, "text": q.text} for q in QUOTES[ch.claim]],
            "t_final": float(p.t_final), "metrics": metrics, "rows": rows, "tuned": tuned, "tests": tests,
            "verdict": verdict, "reason": reason, "feasibility": feas,
            "best_classical": best["case"] if best else None, "seed_run": seed_run,
            "sweeps": {k: agg.ids[k] for k in (key, f"aw-{ch.claim}") if k in agg.ids}}


def _actuators(agg: _Agg, runs_root: Path, sets: list[str], floor_cache: dict[str, Any],
               instruments: dict[str, Any]) -> dict[str, Any]:
    tables = []
    for plant, plabel in ACT_PLANTS:
        rows = []
        for m, mlabel, extra in ACT_MODELS:
            sweep = f"act-{m}" if extra else "act"
            base = "gain" if extra else m
            pd = agg.row("PD", "pd", sweep, f"{plant}-{base}_pd")
            nn = agg.row("NN", "nn", sweep, f"{plant}-{base}_nn")
            test = _test(Reading("e_rms", "RMS e: NN better", "whole horizon", "e_rms", "better"),
                         pd["stats"].get("e_rms"), nn["stats"].get("e_rms"))
            cols: dict[str, str] = {}
            col_stats: dict[str, Any] = {}
            for c in ("pd", "nn"):
                case = f"{plant}-{base}_{c}"
                retuned = case + (f"@{m}" if extra else "")
                for kind, src, ask in (("tuned", f"{plant}-sat_{c}", "tuned"), ("retuned", retuned, "tuned"),
                                       ("noise", case, "noise"), ("tuned_noise", case, "noise")):
                    v = instruments.get(f"{ask}/actuators/{src}", adapter.Pending())
                    if kind == "tuned" and not isinstance(v, adapter.Pending) and src != case:
                        v = adapter.moved(list(v), src, case)
                    if kind == "tuned_noise" and not isinstance(v, adapter.Pending):
                        t = instruments.get(f"tuned/actuators/{plant}-sat_{c}", adapter.Pending())
                        v = t if isinstance(t, adapter.Pending) else adapter.moved(list(t), f"{plant}-sat_{c}",
                                                                                   case) + list(v)
                    k = f"act-{kind}-{plant}-{m}-{c}"
                    if isinstance(v, adapter.Pending) or k not in agg.ids:
                        cols[f"{c}_{kind}"], col_stats[f"{c}_{kind}"] = str(v), None
                    else:
                        st = agg.row("", kind, k, case)
                        col_stats[f"{c}_{kind}"] = dict(st, sets=list(v))
                        cols[f"{c}_{kind}"] = _cell(st["stats"].get("e_rms"))
            fl = adapter.floor_metrics("actuators", f"{plant}-{base}_pd", runs_root, list(extra) + sets, floor_cache)
            cols["floor"] = str(fl) if isinstance(fl, adapter.Pending) else fmt(fl["e_rms"])
            rows.append({"model": m, "label": mlabel, "pd": pd, "nn": nn, "test": test, "cols": cols,
                         "col_stats": col_stats})
        tables.append({"plant": plant, "label": plabel, "rows": rows})
    helps = [f"{t['label']}: {r['label']}" for t in tables for r in t["rows"] if r["test"]["passed"]]
    return {"tables": tables, "nn_better": helps,
            "sweeps": {k: v for k, v in agg.ids.items() if k.startswith("act")},
            "quotes": [{"section": q.section, "text": q.text} for q in QUOTES["actuators"]],
            "noise_statement": _noise_statement(tables, instruments)}


def _noise_statement(tables: list[dict[str, Any]], instruments: dict[str, Any]) -> str:
    """Which of the two readings holds under the stated noise at m = 0.5, from the pendulum's numbers:
    "the NN (text gains) halves the PD's error" or "a high-gain PD tuned for m = 1 is unaffected"."""
    noise = instruments.get("noise/actuators/pend-gain_pd", adapter.Pending())
    if isinstance(noise, adapter.Pending):
        return f"{noise}. So which of the two readings holds under noise is not answered by this report yet"
    pend = next((t for t in tables if t["plant"] == "pend"), None)
    rows = {r["model"]: r for r in pend["rows"]} if pend else {}

    def mean(model: str, col: str) -> float:
        st = (rows.get(model, {}).get("col_stats") or {}).get(col)
        e = (st or {}).get("stats", {}).get("e_rms") if st else None
        return float(e["mean"]) if e else math.nan

    nn_text, pd_text = mean("gain", "nn_noise"), mean("gain", "pd_noise")
    pd_hi, nn_hi = mean("gain", "pd_tuned_noise"), mean("gain", "nn_tuned_noise")
    pd_hi0 = mean("sat", "pd_tuned_noise")
    if not all(math.isfinite(v) for v in (nn_text, pd_text, pd_hi, pd_hi0)):
        return ("with the noise block's stated level (" + " ".join(noise) + "): some noise runs are missing, "
                "so the question is not answered here")
    a_holds = nn_text <= 0.6 * pd_text
    b_holds = pd_hi <= 1.1 * pd_hi0
    verdict = {(True, True): "both readings hold", (True, False): "only the first reading holds",
               (False, True): "only the second reading holds", (False, False): "neither reading holds"}
    lead = (f"the high-gain PD tuned for m = 1 is {nn_text / pd_hi:.3g}x below the NN at the text's gains, so "
            "at this noise level the NN earns its keep only against a PD at the text's modest gains"
            if pd_hi < nn_text else
            f"the NN at the text's gains is {pd_hi / nn_text:.3g}x below the high-gain PD tuned for m = 1, so "
            "under this noise the NN earns its keep")
    return (f"with the stated noise ({' '.join(noise)}), pendulum at m = 0.5: (1) \"the NN halves the PD's error\" "
            f"(text gains: PD {pd_text:.4g}, NN {nn_text:.4g}, NN/PD {nn_text / pd_text:.3g}) and (2) \"a high-gain "
            f"PD tuned for m = 1 is unaffected by m = 0.5\" (tuned without noise: {pd_hi:.4g} at m = 0.5 against "
            f"{pd_hi0:.4g} at m = 1, both with the noise; the NN tuned for m = 1: {nn_hi:.4g}): {verdict[(a_holds, b_holds)]}; "
            f"{lead} (docs/fidelity.md section 8 varies the noise level: 1x, 10x, 30x)")


def _gain(ch: Chapter, agg: _Agg) -> dict[str, Any] | None:
    kl, ks = f"gain-{ch.claim}-lam", f"gain-{ch.claim}-S"
    if kl not in agg.ids:
        return None
    n = len(FACTORS)
    ax = gain_axes(ch)

    def mean(sweep: str, g: int, case: str, metric: str) -> float:
        st = agg.by.get((sweep, g, case), {}).get(metric)
        return float(st["mean"]) if st else math.nan

    def all_ok(sweep: str, g: int, case: str) -> bool:
        st = agg.by.get((sweep, g, case), {}).get("e_rms")
        return bool(st) and st["n"] == st["n_runs"]

    pd = np.full((n, n), np.nan)
    nn_l = np.full((n, n), np.nan)
    feas_l = np.zeros((n, n), dtype=bool)
    nn_s = np.full((n, n), np.nan)
    feas_s = np.zeros((n, n), dtype=bool)
    i_text = FACTORS.index(1.0)
    for i in range(n):
        for j in range(n):
            g = i * n + j
            pd[i, j] = mean(kl, g, ch.pd, "e_rms")
            nn_l[i, j] = mean(kl, g, ch.nn, "e_rms")
            feas_l[i, j] = all_ok(kl, g, ch.pd) and all_ok(kl, g, ch.nn) and \
                mean(kl, g, ch.pd, "sat_frac") <= FEASIBLE_SAT
            nn_s[i, j] = mean(ks, g, ch.nn, "e_rms")
            gt = i * n + i_text
            feas_s[i, j] = all_ok(ks, g, ch.nn) and all_ok(kl, gt, ch.pd) and \
                mean(kl, gt, ch.pd, "sat_frac") <= FEASIBLE_SAT
    pd_text = pd[:, i_text]
    with np.errstate(all="ignore"):
        ratio_l = nn_l / pd
        ratio_s = nn_s / pd_text[:, None]
    return {"claim": ch.claim, "experiment": ch.experiment, "factors": list(FACTORS),
            "Kv": [v for _, v in ax["Kv"]], "lam": [v for _, v in ax["lam"]], "S": [v for _, v in ax["S"]],
            "pd_e_rms": pd, "nn_e_rms_lam": nn_l, "ratio_lam": ratio_l, "feasible_lam": feas_l,
            "nn_e_rms_S": nn_s, "ratio_S": ratio_s, "feasible_S": feas_s,
            "sweeps": {"lam": agg.ids[kl], "S": agg.ids.get(ks)}}


# ------------------------------------------------------------------ JSON
def _jsonable(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return {"__ndarray__": o.tolist(), "dtype": str(o.dtype)}
    if isinstance(o, float) and not math.isfinite(o):
        return {"__float__": repr(o)}
    if isinstance(o, dict):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_jsonable(v) for v in o]
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    return o


def _unjson(o: Any) -> Any:
    if isinstance(o, dict):
        if "__ndarray__" in o:
            a = o["__ndarray__"]
            return np.array([[_unjson(x) for x in row] if isinstance(row, list) else _unjson(row) for row in a],
                            dtype=o["dtype"])
        if "__float__" in o:
            return float(o["__float__"])
        return {k: _unjson(v) for k, v in o.items()}
    if isinstance(o, list):
        return [_unjson(v) for v in o]
    return o


def load_numbers(out: Path) -> dict[str, Any]:
    """The numbers of a generated report (``OUT/report.json``), arrays as numpy."""
    return dict(_unjson(json.loads((out / NUMBERS_FILE).read_text(encoding="utf-8"))))


# ------------------------------------------------------------------ the build
def build(opts: Options) -> dict[str, Any]:
    """Generate the report (or find it current) and return its numbers.

    Returns
    -------
    dict
        ``meta`` (seeds, engine, code hash, runs directory, sweep ids, wall time, ``reused``), ``rule``,
        ``claims`` (one per section), ``actuators``, ``gain_study`` (numpy arrays), ``plots``.

    Raises
    ------
    SatexpError
        A bad experiment, ``--set`` or seed range (one line).
    """
    t0 = time.perf_counter()
    from ..runs.registry import Registry

    chapters, actuators = _selected(opts)
    code = code_hash()
    runs_root = opts.runs_dir / "report" / code[:12]
    from ..experiments import experiment_path

    # The key: everything a table depends on.  The resolved parameters are a function of the spec files and
    # the code (both hashed), so the key is found without resolving anything -- the reuse path stays fast.
    used = sorted({c.experiment for c in chapters} | ({"antiwindup"} if any(c.aw_group for c in chapters) else
                                                      set()) | ({"actuators"} if actuators else set()))
    t_final = horizons(opts, chapters)
    instruments, extra_defs = _instruments(chapters, actuators, opts.runs_dir, t_final, tuple(opts.sets),
                                           opts.verdicts)
    key_doc = {"format": FORMAT, "code": code, "report_code": _report_code_hash(), "engine": opts.engine,
               "instruments": {k: (v if isinstance(v, list) else str(v)) for k, v in instruments.items()},
               "specs": {e: hashlib.sha256(experiment_path(e).read_bytes()).hexdigest() for e in used},
               "seeds": opts.seeds, "gain_seeds": opts.gain_seeds, "sets": opts.sets,
               "experiments": sorted(opts.experiments), "gain_study": opts.gain_study, "plots": opts.plots,
               "adapter": adapter.available()}
    key = hashlib.sha256(json.dumps(key_doc, sort_keys=True).encode()).hexdigest()
    reg = Registry(runs_root)
    out = opts.out
    if (out / NUMBERS_FILE).is_file() and (runs_root / "registry.sqlite").is_file():
        try:
            old = load_numbers(out)
        except (OSError, ValueError):
            old = {}
        meta = old.get("meta", {})
        if meta.get("key") == key and all((out / f).is_file() for f in old.get("files", [])) and \
                all(len(reg.finished_ids(sid)) >= n for sid, n in meta.get("sweep_runs", {}).items()):
            meta["reused"] = True
            meta["wall_s"] = time.perf_counter() - t0
            return old
    planned, _t = _plan_all(opts, chapters, actuators, extra_defs)
    reg.ensure()
    todo = [p for p in planned if not _complete(reg, p.plan)]
    total = sum(p.plan.n_runs - len(reg.finished_ids(p.plan.sweep_id)) if reg.sweep(p.plan.sweep_id) else
                p.plan.n_runs for p in todo)
    bar = _Bar(total, opts.progress)
    try:
        from ..runs.sweep import run_sweep

        timings: dict[str, float] = {"plan": time.perf_counter() - t0}
        t1 = time.perf_counter()
        for p in todo:
            res = run_sweep(p.plan, runs_root, "local", opts.workers, p.d.record, argv=["satexp", "report"],
                            progress=bar.sweep(f"{p.d.key}: {p.plan.sweep_id}"))
            if res.status != "complete":
                raise SatexpError(f"report: sweep {p.plan.sweep_id} ended {res.status}")
        timings["sweeps"] = time.perf_counter() - t1
        t1 = time.perf_counter()
        bar.phase("aggregating")
        seed_runs: dict[str, dict[str, Any]] = {}
        for ch in chapters:
            cases = [ch.pd, ch.nn] + (list(ch.arm) if ch.arm else [])
            seed_runs[ch.claim] = _seed_run(runs_root, ch.experiment, cases, list(opts.sets), opts.engine)
        agg = _Agg(runs_root, planned)
        fc_path = runs_root / FLOOR_CACHE
        floor_cache: dict[str, Any] = json.loads(fc_path.read_text()) if fc_path.is_file() else {}
        numbers: dict[str, Any] = {
            "format": FORMAT, "rule": VERDICT_RULE,
            "claims": [_claim(ch, agg, runs_root, seed_runs.get(ch.claim), list(opts.sets), floor_cache,
                              instruments) for ch in chapters],
            "actuators": _actuators(agg, runs_root, list(opts.sets), floor_cache, instruments) if actuators
            else None,
            "gain_study": [g for g in (_gain(ch, agg) for ch in chapters) if g is not None],
        }
        if floor_cache:
            tmp = fc_path.with_name(fc_path.name + ".tmp")
            tmp.write_text(json.dumps(floor_cache, indent=1))
            os.replace(tmp, fc_path)
        numbers["meta"] = {"key": key, "code": code, "runs_dir": str(runs_root), "engine": opts.engine,
                           "seeds": [opts.seeds[0], opts.seeds[-1] + 1], "n_seeds": len(opts.seeds),
                           "gain_seeds": [opts.gain_seeds[0], opts.gain_seeds[-1] + 1],
                           "sets": list(opts.sets), "sweeps": dict(agg.ids), "reused": False,
                           "adapter": adapter.available(), "feasible_sat": FEASIBLE_SAT,
                           "n_runs": sum(p.plan.n_runs for p in planned),
                           "sweep_runs": {p.plan.sweep_id: p.plan.n_runs for p in planned}}
        timings["aggregate"] = time.perf_counter() - t1
        t1 = time.perf_counter()
        out.mkdir(parents=True, exist_ok=True)
        files: list[str] = []
        if opts.plots:
            bar.phase("plotting")
            from .plots import draw_all

            numbers["plots"] = draw_all(numbers, agg, runs_root, out)
            files += [pl["png"] for pl in numbers["plots"]] + [pl["svg"] for pl in numbers["plots"]]
            for f in list((out / "img").glob("*.png")) + list((out / "img").glob("*.svg")):
                if f"img/{f.name}" not in files:  # a figure of an earlier report that this one no longer has
                    f.unlink()
        else:
            numbers["plots"] = []
        timings["plots"] = time.perf_counter() - t1
        t1 = time.perf_counter()
        bar.phase("writing")
        from .render import render

        files += render(numbers, out)
        numbers["files"] = files
        timings["render"] = time.perf_counter() - t1
        numbers["meta"]["timings"] = timings
        numbers["meta"]["wall_s"] = time.perf_counter() - t0
        tmp = out / (NUMBERS_FILE + ".tmp")
        tmp.write_text(json.dumps(_jsonable(numbers), indent=1), encoding="utf-8")
        os.replace(tmp, out / NUMBERS_FILE)
    finally:
        bar.close()
    return numbers
