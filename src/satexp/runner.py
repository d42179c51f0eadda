"""Running experiments: spec + seed -> signals + metrics -> a run directory + a registry row.

The work is split so that the expensive part is a pure function that can be
shipped to a worker process:

* :func:`compute` -- **pure**: a :class:`RunRequest` (every case's resolved
  :class:`Params`, the seed, the engine) -> a :class:`RunOutput` (signals,
  final weights and metrics of every case).  Same request, bit-identical
  signals.
* :func:`store` -- writes the run directory ``runs/<run-id>/``:
  ``spec.json``, ``weights.npz``, ``signals.npz``, ``metrics.json``,
  ``env.json`` and (unless ``record=False``) ``<run-id>.rrd``.
* :func:`run` -- the orchestration: allocate the run, registry row
  ``running``, compute, store, registry row final status.  The calling
  process is the single writer of the registry.

Experiments are found in ``$SATEXP_EXPERIMENTS`` (an ``os.pathsep``-separated
list of directories, searched first), then in the checkout's ``experiments/``
(``src/satexp/../../experiments``), then in package data
(``satexp/experiments``).
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from . import envinfo
from .errors import RunNotFound, SatexpError
from .figures import Figure
from .metrics import case_metrics, jsonable
from .params import Params, from_dict
from .registry import Registry
from .signals import SimResult
from .spec import ExperimentSpec, Override, load_spec
from .weights import Weights, weights_for

ENV_EXPERIMENTS = "SATEXP_EXPERIMENTS"
ENV_RUNS_DIR = "SATEXP_RUNS_DIR"
ENGINES = ("c", "python")
SPEC_FILE = "spec.json"
SIGNALS_FILE = "signals.npz"
WEIGHTS_FILE = "weights.npz"
METRICS_FILE = "metrics.json"
ENV_FILE = "env.json"

# ---------------------------------------------------------------- discovery


def experiment_dirs() -> list[Path]:
    """Directories searched for ``<name>.toml``, in order.

    Returns
    -------
    list of Path
        ``$SATEXP_EXPERIMENTS`` entries, the checkout's ``experiments/``, the
        package's ``experiments/`` (those that exist).
    """
    dirs: list[Path] = []
    env = os.environ.get(ENV_EXPERIMENTS, "")
    dirs += [Path(d) for d in env.split(os.pathsep) if d]
    here = Path(__file__).resolve().parent
    dirs += [here.parents[1] / "experiments", here / "experiments"]
    seen: list[Path] = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in [s.resolve() for s in seen]:
            seen.append(d)
    return seen


def find_experiments() -> dict[str, Path]:
    """Every experiment name -> its spec file (earlier directories win)."""
    out: dict[str, Path] = {}
    for d in experiment_dirs():
        for f in sorted(d.glob("*.toml")):
            out.setdefault(f.stem, f)
    return out


def experiment_path(name: str) -> Path:
    """The spec file of an experiment.

    Raises
    ------
    SatexpError
        Unknown experiment (the message lists the known ones).
    """
    found = find_experiments()
    if name not in found:
        known = ", ".join(found) or f"none (set ${ENV_EXPERIMENTS})"
        raise SatexpError(f"unknown experiment {name!r} (known: {known})")
    return found[name]


def load_experiment(name: str) -> ExperimentSpec:
    """Load and validate an experiment spec by name."""
    return load_spec(experiment_path(name))


# ----------------------------------------------------------------- requests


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
    def from_spec_dict(cls, d: dict[str, Any]) -> RunRequest:
        """Inverse of :meth:`spec_dict`.

        Raises
        ------
        SatexpError
            The document does not fit this version's :class:`Params`.
        """
        try:
            return cls._from_spec_dict(d)
        except (KeyError, TypeError, ValueError) as e:
            raise SatexpError(f"spec.json of run {d.get('run_id', '?')} does not fit this satexp version "
                              f"({type(e).__name__}: {e})") from None

    @classmethod
    def _from_spec_dict(cls, d: dict[str, Any]) -> RunRequest:
        return cls(
            experiment=d["experiment"], seed=d["seed"], engine=d["engine"],
            cases={c: from_dict(v["params"]) for c, v in d["cases"].items()},
            descriptions={c: v.get("description", "") for c, v in d["cases"].items()},
            figures=[Figure(**f) for f in d.get("figures", [])],
            meta=dict(d.get("meta", {})), sets=list(d.get("sets", [])),
        )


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


def parse_seed_range(text: str) -> list[int]:
    """``A:B`` -> seeds A, A+1, ..., B-1 (Python range semantics).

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
    return list(range(a, b))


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
    from .spec import parse_override

    if engine not in ENGINES:
        raise SatexpError(f"--engine {engine!r}: expected one of {', '.join(ENGINES)}")
    if engine == "c":
        from . import engine as _engine

        if not _engine.available():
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


# ------------------------------------------------------------------ compute


@dataclass
class CaseOutput:
    """One case of a computed run."""

    name: str
    params: Params
    weights: Weights
    result: SimResult
    metrics: dict[str, float]


@dataclass
class RunOutput:
    """Everything :func:`compute` produced.

    Attributes
    ----------
    cases : dict of str to CaseOutput
        The cases computed (fewer than requested when interrupted).
    status : {"ok", "diverged", "interrupted"}
    message : str
        One line per problem, ``"; "``-separated.
    """

    cases: dict[str, CaseOutput]
    status: str
    message: str


def simulate_case(p: Params, seed: int | str, engine: str) -> tuple[Weights, SimResult]:
    """Weights from the seed, then one engine run (the only place the engine is called)."""
    from . import engine as _engine

    w = weights_for(p, seed)
    try:
        res = _engine.simulate(p, w, engine=engine)
    except getattr(_engine, "CoreError", ()) as e:  # out-of-domain params the spec check let through
        raise SatexpError(f"engine {engine!r} rejected the parameters: {e}") from None
    return w, res


def compute(req: RunRequest, on_case: Callable[[str, str], None] | None = None) -> RunOutput:
    """Run every case of a request: a pure function of the request.

    Parameters
    ----------
    req : RunRequest
    on_case : callable, optional
        ``on_case(case, "start" | "done")`` (progress).

    Returns
    -------
    RunOutput
        A diverged case keeps its partial signals and the metrics up to the
        divergence, and the remaining cases still run.  A KeyboardInterrupt
        stops the run between cases: status ``interrupted`` with what was
        computed.
    """
    out: dict[str, CaseOutput] = {}
    status, msgs = "ok", []
    for name, p in req.cases.items():
        try:
            if on_case:
                on_case(name, "start")
            w, res = simulate_case(p, req.seed, req.engine)
            out[name] = CaseOutput(name, p, w, res, case_metrics(p, res))
            if on_case:
                on_case(name, "done")
        except KeyboardInterrupt:
            status = "interrupted"
            msgs.append(f"interrupted during case {name!r} ({len(out)} of {len(req.cases)} cases done)")
            break
        if res.status == "interrupted":  # python engine: partial signals of this case kept
            status = "interrupted"
            msgs.append(f"interrupted during case {name!r}: {res.message}")
            break
        if res.status != "ok":
            status = "diverged"
            msgs.append(f"case {name!r}: {res.message or res.status}")
    return RunOutput(out, status, "; ".join(msgs))


# -------------------------------------------------------------------- store


def new_run_id(experiment: str, seed: int | str) -> str:
    """``<experiment>-s<seed>-<YYYYmmdd-HHMMSS>-<6 hex>`` (unique across processes)."""
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return f"{experiment}-s{seed}-{stamp}-{os.urandom(3).hex()}"


def allocate(runs_dir: Path, experiment: str, seed: int | str) -> tuple[str, Path]:
    """Create a fresh run directory; returns (run_id, path)."""
    runs_dir.mkdir(parents=True, exist_ok=True)
    while True:
        rid = new_run_id(experiment, seed)
        d = runs_dir / rid
        try:
            d.mkdir()
        except FileExistsError:  # pragma: no cover - 1 in 16M within one second
            continue
        return rid, d


def metrics_doc(run_id: str, req: RunRequest, out: RunOutput) -> dict[str, Any]:
    """The ``metrics.json`` document."""
    return {
        "run_id": run_id, "experiment": req.experiment, "seed": req.seed, "engine": req.engine,
        "status": out.status, "message": out.message,
        "cases": {c: {"status": o.result.status, "message": o.result.message,
                      "description": req.descriptions.get(c, ""), "metrics": jsonable(o.metrics)}
                  for c, o in out.cases.items()},
        "missing_cases": [c for c in req.cases if c not in out.cases],
    }


def _write_json(path: Path, doc: Any) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    tmp.replace(path)


def summary_markdown(run_id: str, req: RunRequest, out: RunOutput) -> str:
    """Markdown summary shown in the recording: what, which seed, the key metrics per case."""
    lines = [f"# {req.meta.get('title', req.experiment)}", "",
             (f"**{req.meta.get('section', '')}** -- run `{run_id}`, seed `{req.seed}`, engine `{req.engine}`, "
              f"status **{out.status}**"), ""]
    if req.meta.get("description"):
        lines += [req.meta["description"], ""]
    if out.message:
        lines += [f"> {out.message}", ""]
    keys = ["e1_rms", "e1_max", "e1_rms_half2", "sat_frac", "W_norm_final", "qf1_rms", "qf2_rms"]
    present = [k for k in keys if any(k in o.metrics for o in out.cases.values())]
    lines += ["| case | " + " | ".join(present) + " |", "|---|" + "---|" * len(present)]
    for c, o in out.cases.items():
        vals = [f"{o.metrics[k]:.4g}" if k in o.metrics else "" for k in present]
        lines.append(f"| {c} | " + " | ".join(vals) + " |")
    if req.meta.get("assumptions"):
        lines += ["", "**Assumptions** (not stated in the text):", ""]
        lines += [f"- {a}" for a in req.meta["assumptions"]]
    if req.sets:
        lines += ["", "Overrides: " + ", ".join(f"`--set {s}`" for s in req.sets)]
    return "\n".join(lines) + "\n"


def store(run_dir: Path, run_id: str, req: RunRequest, out: RunOutput, started: str,
          record: bool = True, argv: list[str] | None = None) -> dict[str, Any]:
    """Write the run directory.

    Parameters
    ----------
    run_dir : Path
    run_id : str
    req : RunRequest
    out : RunOutput
    started : str
        ISO start time.
    record : bool
        Also write ``<run-id>.rrd`` through :func:`satexp.recording.record_run`.
    argv : list of str, optional

    Returns
    -------
    dict
        The metrics document.
    """
    spec = req.spec_dict()
    spec["run_id"] = run_id
    _write_json(run_dir / SPEC_FILE, spec)
    warrs: dict[str, np.ndarray] = {"seed": np.array(str(req.seed))}
    sarrs: dict[str, np.ndarray] = {}
    for c, o in out.cases.items():
        for k, a in o.weights.as_dict().items():
            warrs[f"{c}/{k}"] = a
        for k, a in o.result.weights_final.items():
            warrs[f"{c}/{k}_final"] = np.asarray(a)
        sarrs[f"{c}/t"] = o.result.t
        for k, a in o.result.signals.items():
            sarrs[f"{c}/{k}"] = a
    np.savez(run_dir / WEIGHTS_FILE, **cast(dict[str, Any], warrs))
    np.savez(run_dir / SIGNALS_FILE, **cast(dict[str, Any], sarrs))
    doc = metrics_doc(run_id, req, out)
    _write_json(run_dir / METRICS_FILE, doc)
    _write_json(run_dir / ENV_FILE, envinfo.collect(started, None, out.status, argv))
    if record and out.cases:
        record_to(run_dir / f"{run_id}.rrd", run_id, req, out)
    return doc


def record_to(path: Path, run_id: str, req: RunRequest, out: RunOutput) -> None:
    """Write the Rerun recording of a computed run (imports rerun: slow, so only here)."""
    try:
        from .recording import record_run
    except ImportError as e:
        raise SatexpError(f"cannot record {path.name}: satexp.recording is not available ({e}); "
                          "use --no-record") from None

    props: dict[str, Any] = {"run_id": run_id, "experiment": req.experiment, "section": req.meta.get("section", ""),
             "seed": str(req.seed), "engine": req.engine, "status": out.status,
             "git_commit": envinfo.git_info().get("commit") or "", "sets": " ".join(req.sets)}
    props["metrics"] = {c: jsonable(o.metrics) for c, o in out.cases.items()}
    try:
        record_run(path, run_id, req.experiment, {c: (o.params, o.result) for c, o in out.cases.items()},
                   req.figures, props, summary_markdown(run_id, req, out))
    except ValueError as e:  # satexp.recording.RecordingError
        raise SatexpError(f"cannot record {path.name}: {e}") from None


def _finish_env(run_dir: Path, finished: str, status: str) -> None:
    p = run_dir / ENV_FILE
    try:
        env = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return
    env["finished"], env["status"] = finished, status
    _write_json(p, env)


# ---------------------------------------------------------------------- run


@dataclass
class RunSummary:
    """What :func:`run` returns (and the CLI prints)."""

    run_id: str
    run_dir: Path
    status: str
    message: str
    metrics: dict[str, Any]
    wall_s: float


def run(req: RunRequest, runs_dir: Path, record: bool = True, argv: list[str] | None = None,
        on_case: Callable[[str, str], None] | None = None) -> RunSummary:
    """One run: allocate, register, compute, store, register the outcome.

    Parameters
    ----------
    req : RunRequest
    runs_dir : Path
    record : bool
        Write the ``.rrd`` recording.
    argv : list of str, optional
    on_case : callable, optional
        Progress callback of :func:`compute`.

    Returns
    -------
    RunSummary
        Status ``ok``, ``diverged`` or ``interrupted``; a KeyboardInterrupt
        while storing is re-raised after the registry row says
        ``interrupted``.
    """
    t0 = time.perf_counter()
    reg = Registry(runs_dir)
    started = envinfo.now_iso()
    run_id, run_dir = allocate(runs_dir, req.experiment, req.seed)
    reg.start(run_id, req.experiment, req.seed, req.engine, run_dir, started, list(req.cases),
              req.sets, req.spec_dict(), envinfo.git_info())
    status, message, doc = "failed", "", {}
    try:
        try:
            out = compute(req, on_case)
        except SatexpError as e:
            message = str(e)
            store(run_dir, run_id, req, RunOutput({}, "failed", message), started, record=False, argv=argv)
            raise
        except KeyboardInterrupt:
            status, message = "interrupted", "interrupted"
            raise
        except Exception as e:
            message = f"{type(e).__name__}: {e}"
            raise
        status, message = out.status, out.message
        doc = metrics_doc(run_id, req, out)
        try:
            store(run_dir, run_id, req, out, started, record=record, argv=argv)
        except KeyboardInterrupt:
            status = "interrupted"
            message = (message + "; " if message else "") + "interrupted while writing the run"
            raise
        except Exception as e:
            status = "failed"
            message = (message + "; " if message else "") + f"writing the run failed: {e}"
            raise
    finally:
        finished = envinfo.now_iso()
        wall = time.perf_counter() - t0
        _finish_env(run_dir, finished, status)
        reg.finish(run_id, status, message, finished, wall, doc)
    return RunSummary(run_id, run_dir, status, message, doc, wall)


# ---------------------------------------------------------------- past runs


def runs_dir_default() -> Path:
    """``$SATEXP_RUNS_DIR`` or ``./runs``."""
    return Path(os.environ.get(ENV_RUNS_DIR, "runs"))


def find_run(runs_dir: Path, ref: str) -> Path:
    """The directory of a run given its id, a unique id prefix, ``latest``, or a path.

    Raises
    ------
    RunNotFound
    """
    p = Path(ref)
    if (p / SPEC_FILE).is_file():
        return p
    if (runs_dir / ref / SPEC_FILE).is_file():
        return runs_dir / ref
    cands = sorted(d for d in runs_dir.glob("*") if (d / SPEC_FILE).is_file()) if runs_dir.is_dir() else []
    if ref in ("latest", "last"):
        if not cands:
            raise RunNotFound(f"no runs in {runs_dir}")
        return max(cands, key=lambda d: (d / SPEC_FILE).stat().st_mtime_ns)
    hits = [d for d in cands if d.name.startswith(ref)]
    if len(hits) == 1:
        return hits[0]
    if len(hits) > 1:
        raise RunNotFound(f"run {ref!r} is ambiguous in {runs_dir}: {', '.join(h.name for h in hits[:5])}"
                          + (", ..." if len(hits) > 5 else ""))
    raise RunNotFound(f"no run {ref!r} in {runs_dir} (see `satexp runs --runs-dir {runs_dir}`)")


def read_json(path: Path) -> dict[str, Any]:
    """Load a JSON file of a run (``{}`` if absent)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return {}


def load_signals(run_dir: Path) -> dict[str, dict[str, np.ndarray]]:
    """``signals.npz`` as ``{case: {"t": ..., signal: ...}}`` (numpy only)."""
    out: dict[str, dict[str, np.ndarray]] = {}
    with np.load(run_dir / SIGNALS_FILE, allow_pickle=False) as z:
        for k in z.files:
            c, _, s = k.partition("/")
            out.setdefault(c, {})[s] = z[k]
    return out


def load_results(run_dir: Path) -> tuple[RunRequest, dict[str, tuple[Params, SimResult]]]:
    """A stored run as (request, {case: (Params, SimResult)}) -- e.g. to record it later."""
    req = RunRequest.from_spec_dict(read_json(run_dir / SPEC_FILE))
    mets = read_json(run_dir / METRICS_FILE).get("cases", {})
    sig = load_signals(run_dir)
    cases = {}
    for c, d in sig.items():
        t = d.pop("t")
        m = mets.get(c, {})
        cases[c] = (req.cases[c], SimResult(t=t, signals=d, status=m.get("status", "ok"),
                                            message=m.get("message", ""), engine=req.engine))
    return req, cases


@dataclass
class RerunReport:
    """Verdict of :func:`rerun`."""

    identical: bool
    compared: int
    differences: list[str]
    status: str


def compare_signals(stored: dict[str, dict[str, np.ndarray]], out: RunOutput) -> tuple[int, list[str]]:
    """Bit-for-bit comparison of every signal (and ``t``) of every case.

    Returns
    -------
    (int, list of str)
        Number of arrays compared, one line per difference.
    """
    diffs: list[str] = []
    n = 0
    for c, arrs in stored.items():
        if c not in out.cases:
            diffs.append(f"case {c!r}: not recomputed")
            continue
        r = out.cases[c].result
        new = dict(r.signals, t=r.t)
        for k, a in arrs.items():
            n += 1
            if k not in new:
                diffs.append(f"{c}/{k}: missing in the rerun")
                continue
            b = np.asarray(new[k])
            if a.shape != b.shape or a.dtype != b.dtype:
                diffs.append(f"{c}/{k}: shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}")
            elif a.tobytes() != b.tobytes():
                bad = np.flatnonzero((a != b).reshape(a.shape[0], -1).any(axis=1)) if a.ndim else np.array([0])
                i = int(bad[0]) if bad.size else 0
                with np.errstate(invalid="ignore"):
                    md = float(np.nanmax(np.abs(a.astype(np.float64) - b.astype(np.float64))))
                diffs.append(f"{c}/{k}: differs from sample {i} on (max |diff| {md:.3g})")
        for k in new:
            if k not in arrs:
                diffs.append(f"{c}/{k}: not in the stored run")
    for c in out.cases:
        if c not in stored:
            diffs.append(f"case {c!r}: not in the stored run")
    return n, diffs


def rerun(run_dir: Path, on_case: Callable[[str, str], None] | None = None) -> RerunReport:
    """Recompute a stored run from its ``spec.json`` (same params, seed, engine) and compare.

    Parameters
    ----------
    run_dir : Path

    Returns
    -------
    RerunReport
    """
    spec = read_json(run_dir / SPEC_FILE)
    if not spec:
        raise SatexpError(f"{run_dir}: no {SPEC_FILE}")
    req = RunRequest.from_spec_dict(spec)
    stored = load_signals(run_dir)
    req.cases = {c: p for c, p in req.cases.items() if c in stored}
    out = compute(req, on_case)
    n, diffs = compare_signals(stored, out)
    return RerunReport(not diffs, n, diffs, out.status)
