"""The ``satexp`` command line: list, run, runs, show, compare, rerun, view, export, registry, sweep, sweep-report,
tune, floor, report.

Every user error (unknown experiment, case, engine or key, unparsable value,
empty seed range, a bad spec, an unknown run) is one line,
``satexp: error: <what>``, and exit status 2.  ``satexp run`` exits 1 when a
run diverged or failed and 130 when interrupted; ``satexp rerun`` exits 1
when the signals differ.

Heavy imports (rich, rerun) happen only in the commands that need them, so
``satexp run flexible_sine --no-record`` stays well under half a second.
"""

from __future__ import annotations

import sys

try:  # a Ctrl-C while the interpreter is still importing is one line too, not a traceback
    import argparse
    import dataclasses
    import functools
    import json
    import time
    from collections.abc import Callable, Sequence
    from pathlib import Path
    from typing import Any, NoReturn

    from . import __version__
    from .errors import SatexpError
except KeyboardInterrupt:  # pragma: no cover - timing-dependent
    print("satexp: interrupted", file=sys.stderr)
    raise SystemExit(130) from None

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
KEY_METRICS = ("e1_rms", "e1_max", "sat_frac", "W_norm_final")


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is a one-line :class:`SatexpError`."""

    def error(self, message: str) -> NoReturn:
        raise SatexpError(f"{message} (see `{self.prog} --help`)")


def _q(v: Any) -> str:
    """A path or id shell-quoted for a hint the user pastes (a runs dir named ``$(touch x)`` stays inert)."""
    import shlex

    return shlex.quote(str(v))


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _e(v: Any) -> str:
    """Escape rich markup in data (``[rad, rad/s]`` is not a style)."""
    from rich.markup import escape

    return escape(v if isinstance(v, str) else _fmt(v))


def _console(stderr: bool = False) -> Any:
    from rich.console import Console

    stream = sys.stderr if stderr else sys.stdout
    return Console(stderr=stderr, width=None if stream.isatty() else 200, highlight=False)


# ---------------------------------------------------------------- progress
class _Progress:
    """A rich progress bar that appears only when the work takes more than a second.

    Parameters
    ----------
    total : int
        Number of case simulations.
    eager : bool
        Show at once (known to be slow: python engine, seed ranges).
    """

    def __init__(self, total: int, eager: bool) -> None:
        self.total, self.eager = total, eager
        self.t0 = time.perf_counter()
        self.done = 0
        self.label = ""
        self.bar: Any = None
        self.task: Any = None
        self.enabled = sys.stderr.isatty()

    def _ensure(self) -> None:
        if self.bar is not None or not self.enabled:
            return
        if not self.eager and time.perf_counter() - self.t0 < 1.0:
            return
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

        self.bar = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                            MofNCompleteColumn(), TimeElapsedColumn(), console=_console(stderr=True),
                            transient=True)
        self.bar.start()
        self.task = self.bar.add_task(self.label, total=self.total, completed=self.done)

    def on_case(self, case: str, phase: str, prefix: str = "") -> None:
        """Progress callback of :func:`satexp.runs.compute.compute`."""
        if phase == "start":
            self.label = f"{prefix}case {case}"
        else:
            self.done += 1
        self._ensure()
        if self.bar is not None:
            self.bar.update(self.task, completed=self.done, description=self.label)

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


# ---------------------------------------------------------------- commands
def _case_summary(names: list[str], width: int = 60) -> str:
    """``pd, nn`` -- or, for many cases, their groups: ``36: pend_* (9), step_* (9), ...``."""
    flat = ", ".join(names)
    if len(flat) <= width:
        return flat
    import re as _re

    groups: dict[str, int] = {}
    for n in names:
        m = _re.match(r"[^_-]+[_-]", n)
        key = (m.group(0) + "*") if m else n
        groups[key] = groups.get(key, 0) + 1
    return f"{len(names)}: " + ", ".join(f"{g} ({k})" if k > 1 else g for g, k in groups.items())


def cmd_list(args: argparse.Namespace) -> int:
    """``satexp list [EXP] [-v]``: the experiments, one line each; their cases and figures with EXP or -v."""
    from .experiments import experiment_path, find_experiments
    from .experiments.spec import load_spec

    found = find_experiments()
    if not found:
        print("no experiments found (set $SATEXP_EXPERIMENTS)")
        return EXIT_OK
    from rich.table import Table

    if getattr(args, "experiment", None):
        found = {args.experiment: experiment_path(args.experiment)}
    detailed = bool(getattr(args, "experiment", None) or getattr(args, "verbose", False))
    if not detailed:
        t = Table(title="satexp experiments", caption="`satexp list EXP`: its cases and figures; `-v`: all")
        for col in ("experiment", "section", "cases", "figures"):
            t.add_column(col, overflow="fold", justify="right" if col == "figures" else "left")
        for name, path in found.items():
            try:
                s = _guard_spec(path, load_spec)
            except SatexpError as e:
                t.add_row(_e(name), "-", f"[red]invalid spec[/red]: {_e(str(e)[:60])}", "-")
                continue
            t.add_row(f"[bold]{_e(name)}[/bold]", _e(s.meta.section.split(",")[0][:24]),
                      _e(_case_summary(list(s.cases))), str(len(s.figures)))
        _console().print(t)
        return EXIT_OK
    for name, path in found.items():
        try:
            s = _guard_spec(path, load_spec)
        except SatexpError as e:
            print(f"{name}: invalid spec: {e}")
            continue
        t = Table(title=f"{name}: {s.meta.title} ({s.meta.section})", show_lines=False)
        t.add_column("case", no_wrap=True)
        t.add_column("description", overflow="fold")
        for c, cs in s.cases.items():
            t.add_row(f"[bold]{_e(c)}[/bold]", _e(cs.description))
        _console().print(t)
        for f in s.figures:
            _console().print(_e(f"  figure {f.id}: {f.title} ({', '.join(f.cases)})"))
    return EXIT_OK


def _guard_spec(path: Path, load: Any) -> Any:
    """``load(path)``, with an unreadable or non-UTF-8 file as one line naming it."""
    try:
        return load(path)
    except UnicodeDecodeError as e:
        raise SatexpError(f"{path}: not UTF-8 ({e.reason} at byte {e.start})") from None
    except OSError as e:
        from .runs.durable import os_error

        raise os_error(path, e, "reading") from None


def _load_experiment(name: str) -> Any:
    """:func:`satexp.experiments.load_experiment`, OS and encoding errors as one line."""
    from .experiments import experiment_path
    from .experiments.spec import load_spec

    return _guard_spec(experiment_path(name), load_spec)


def _case_line(case: str, m: dict[str, Any], status: str) -> str:
    vals = "  ".join(f"{k} {_fmt(m.get(k))}" for k in KEY_METRICS if k in m)
    extra = "" if status == "ok" else f"  [{status}]"
    return f"  {case:<12} {vals}{extra}"


def _live_urls(args: argparse.Namespace) -> list[str]:
    """Viewer URLs of ``--spawn`` / ``--connect`` (spawning the viewer); one-line errors."""
    urls: list[str] = []
    if not (args.spawn or args.connect):
        return urls
    if args.no_record:
        raise SatexpError("--spawn/--connect stream the recording; they cannot be used with --no-record")
    from .recording import RecordingError, check_url, spawn_viewer

    try:
        if args.spawn:
            urls.append(spawn_viewer())
        urls += [check_url(u) for u in args.connect or []]
    except RecordingError as e:
        raise SatexpError(str(e)) from None
    return urls


def cmd_run(args: argparse.Namespace) -> int:
    """``satexp run``: run every (or the chosen) case of an experiment, one run per seed."""
    import os

    recorder = None
    mode = os.environ.get("SATEXP_RECORDER", "").strip()
    if mode not in ("", "fork", "inline"):
        raise SatexpError(f"$SATEXP_RECORDER={mode!r}: expected 'fork' (a recorder process, the default) or 'inline' "
                          "(record in this process)")
    if not args.no_record and not (args.spawn or args.connect) and mode != "inline":
        # rerun is imported in a forked recorder while this process simulates (docs/recording.md)
        from .runs.recorder import start

        recorder = start()
    try:
        return _run(args, recorder)
    finally:
        if recorder is not None:
            recorder.close()


def _run(args: argparse.Namespace, recorder: Any) -> int:
    import contextlib

    from . import runs
    from .runs.plan import make_plan

    spec = _load_experiment(args.experiment)
    if getattr(args, "overrides", None):
        args.set = read_overrides_files(args.overrides) + list(args.set or [])
    if args.seeds is not None:
        seeds: Sequence[int | str] = runs.parse_seed_range(args.seeds)  # a range: nothing per seed is built
    elif args.seed is not None:
        seeds = [runs.parse_seed(args.seed)]
    else:
        seeds = [spec.meta.seed]
    plan = make_plan(spec, seeds, args.case or None, args.set or [], args.engine)
    requests = plan.requests()
    req0 = next(requests)
    runs_dir = Path(args.runs_dir)
    from .runs.limits import check_run, disk_note

    note = disk_note(check_run(req0.cases.values(), len(seeds), not args.no_record, runs_dir), runs_dir)
    if note:
        print(note, file=sys.stderr)
    urls = _live_urls(args)
    stream: contextlib.AbstractContextManager[Any] = contextlib.nullcontext()
    if urls:
        from .recording import live

        stream = live(urls)
        print(f"streaming to {', '.join(urls)}", file=sys.stderr)
    prog = _Progress(len(seeds) * len(req0.cases), eager=args.engine == "python" or len(seeds) > 1)
    worst = EXIT_OK
    try:
        with stream:
            for req in (req0, *requests):
                seed = req.seed
                prefix = f"{req.experiment} seed {seed}: " if len(seeds) > 1 else f"{req.experiment}: "
                s = runs.run(req, runs_dir, record=not args.no_record, argv=["satexp", *args.argv],
                             on_case=functools.partial(prog.on_case, prefix=prefix), recorder=recorder)
                if len(seeds) == 1:
                    prog.close()
                label = {"ok": "ok", "diverged": "DIVERGED", "interrupted": "INTERRUPTED"}.get(s.status,
                                                                                               s.status.upper())
                print(f"{req.experiment} seed {seed} (engine {req.engine}): {label} -> {s.run_dir}  ({s.wall_s:.2f} s)")
                if s.message:
                    print(f"  {s.message}")
                if len(seeds) == 1:
                    for c, d in s.metrics.get("cases", {}).items():
                        print(_case_line(c, d.get("metrics", {}), d.get("status", "ok")))
                if s.status == "interrupted":
                    return EXIT_INTERRUPTED
                if s.status != "ok":
                    worst = EXIT_FAILED
    finally:
        prog.close()
    return worst


def _registry(args: argparse.Namespace) -> Any:
    from .runs.registry import FILENAME, Registry, check_runs_dir

    runs_dir = Path(args.runs_dir)
    check_runs_dir(runs_dir)  # a symbolic link loop: one line
    if runs_dir.exists() and not runs_dir.is_dir():
        raise SatexpError(f"--runs-dir {runs_dir}: not a directory")
    reg = Registry(runs_dir)
    why = reg.diagnose()
    if why:
        raise reg._damaged(why)
    if not (runs_dir / FILENAME).is_file():
        return None
    return reg


def cmd_runs(args: argparse.Namespace) -> int:
    """``satexp runs``: table of past runs, filtered by ``--where``."""
    from .runs.registry import parse_where

    conds = [parse_where(w) for w in args.where or []]
    reg = _registry(args)
    if reg is None:
        print(f"no runs in {args.runs_dir} (no registry.sqlite)")
        return EXIT_OK
    if args.experiment:
        from .experiments import find_experiments

        known = find_experiments()
        if args.experiment not in known and not reg.query(args.experiment, limit=1):
            raise SatexpError(f"unknown experiment {args.experiment!r} (known: {', '.join(known)})")
    rows = reg.query(args.experiment, conds, limit=args.limit)
    if not rows:
        print("no runs match")
        return EXIT_OK
    from rich.table import Table

    show = list(args.show or [])
    for c in conds:  # show what was filtered on
        key = c.lhs
        if key not in ("run_id", "experiment", "seed", "engine", "status", "started", "finished", "wall_s") \
                and key not in show:
            show.append(key)
    if not show:
        show = ["e1_rms", "sat_frac"]
    t = Table(title=f"runs in {args.runs_dir}" + (f" ({args.experiment})" if args.experiment else ""))
    for col in ("run", "experiment", "seed", "engine", "status", "started", "wall s"):
        t.add_column(col, no_wrap=col == "run")
    for k in show:
        t.add_column(k)
    for r in rows:
        cells = []
        for k in show:
            first, _, rest = k.partition(".")
            per = []
            for case, m in r["metrics"].items():
                if k in m:
                    per.append(f"{case} {_fmt(m[k])}")
                elif first == case and rest in m:
                    per.append(_fmt(m[rest]))
            cells.append("\n".join(per) or "-")
        status = r["status"] + (f" ({r['note']})" if r.get("note") and r["status"] != "running" or
                                str(r.get("note", "")).startswith("on host") else "")
        style = {"ok": "green", "diverged": "red", "failed": "red", "interrupted": "yellow",
                 "crashed": "red"}.get(r["status"], "")
        t.add_row(_e(r["run_id"]), _e(r["experiment"]), _e(r["seed"]), _e(r["engine"]),
                  f"[{style}]{_e(status)}[/{style}]" if style else _e(status),
                  (r["started"] or "")[:19].replace("T", " "), _fmt(r["wall_s"]), *[_e(c) for c in cells])
    _console().print(t)
    for line in reg.bad_rows:  # a bad row is named; the rest are listed above
        print(f"satexp: warning: {line}", file=sys.stderr)
    return EXIT_OK


def _run_dir(args: argparse.Namespace, ref: str) -> Path:
    from .runs.store import find_run

    return find_run(Path(args.runs_dir), ref)


def _flat(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, key + "."))
        else:
            out[key] = v
    return out


def cmd_show(args: argparse.Namespace) -> int:
    """``satexp show``: spec, metrics, environment, files and the recording of one run."""
    from rich.table import Table

    from .core.params import defaults
    from .runs.store import ENV_FILE, METRICS_FILE, SPEC_FILE, read_json

    d = _run_dir(args, args.run)
    spec, mets, env = read_json(d / SPEC_FILE), read_json(d / METRICS_FILE), read_json(d / ENV_FILE)
    con = _console()
    meta = spec.get("meta", {})
    con.print(f"[bold]{_e(spec.get('run_id', d.name))}[/bold]  {_e(meta.get('title', ''))}")
    con.print(_e(f"experiment {spec.get('experiment')} ({meta.get('section', '')}), seed {spec.get('seed')}, "
                 f"engine {spec.get('engine')}, status ") + f"[bold]{_e(env.get('status') or mets.get('status'))}[/bold]")
    if mets.get("message"):
        con.print(f"  {_e(mets['message'])}")
    if spec.get("sets"):
        con.print(_e("overrides: " + " ".join(f"--set {s}" for s in spec["sets"])))
    con.print(_e(f"spec file {meta.get('spec_file', '?')} (sha256 {str(meta.get('spec_sha256', ''))[:12]})"))
    for a in meta.get("assumptions", []):
        con.print(f"  assumption: {_e(a)}")

    t = Table(title="cases: parameters differing from the plant defaults (full set in spec.json)")
    t.add_column("case")
    t.add_column("description", overflow="fold")
    t.add_column("parameters", overflow="fold")
    for c, cd in spec.get("cases", {}).items():
        p = cd["params"]
        base = _flat(json.loads(json.dumps(defaults(p["plant"]).to_dict())))
        diff = {k: v for k, v in _flat(p).items() if base.get(k) != v}
        t.add_row(_e(c), _e(cd.get("description", "")), _e(", ".join(f"{k}={v}" for k, v in diff.items()) or "-"))
    con.print(t)

    cases = mets.get("cases", {})
    if cases:
        t = Table(title="feasibility: the torque the reference needs (inverse dynamics along x_d) vs the limits")
        t.add_column("case")
        t.add_column("joint", justify="right")
        t.add_column("peak |tau_needed|", justify="right")
        t.add_column("limits", justify="right")
        t.add_column("time outside the limits", justify="right")
        for c, cd in cases.items():
            cm = cd.get("metrics", {})
            act = spec.get("cases", {}).get(c, {}).get("params", {}).get("actuator", {})
            j = 1
            while f"tau_needed{j}_peak" in cm:
                peak, frac = cm.get(f"tau_needed{j}_peak"), cm.get(f"tau_needed{j}_out_frac")
                t.add_row(_e(c), str(j), _e(peak), _e(f"[{act.get('tau_min')}, {act.get('tau_max')}]"),
                          _e(f"{100 * frac:.3g} %" if isinstance(frac, (int, float)) else frac))
                j += 1
        con.print(t)
        t = Table(title="metrics (docs/metrics.md)")
        t.add_column("metric")
        for c, cd in cases.items():
            t.add_column(_e(f"{c} [{cd.get('status')}]" if cd.get("status") != "ok" else c), justify="right")
        names: list[str] = []
        for cd in cases.values():
            names += [k for k in cd.get("metrics", {}) if k not in names]
        for k in names:
            t.add_row(_e(k), *[_e(cd.get("metrics", {}).get(k)) for cd in cases.values()])
        con.print(t)
    for c in mets.get("missing_cases", []):
        con.print(_e(f"case {c}: not computed"))

    t = Table(title="environment")
    t.add_column("key")
    t.add_column("value", overflow="fold")
    for k, v in _flat(env).items():
        t.add_row(_e(k), _e(v))
    con.print(t)

    t = Table(title=f"files in {d}")
    t.add_column("file")
    t.add_column("bytes", justify="right")
    for f in sorted(d.iterdir()):
        if f.is_file():
            t.add_row(_e(f.name), f"{f.stat().st_size:,}")
    con.print(t)

    rrd = d / f"{d.name}.rrd"
    if rrd.is_file():
        from .recording.read import read_rrd

        try:
            r = read_rrd(rrd)
        except ValueError as e:  # RrdReadError
            con.print(_e(f"recording {rrd.name}: unreadable ({e})"))
        else:
            con.print(_e(f"recording {rrd.name}: id {r.recording_id}, cases {', '.join(r.cases())}, "
                         f"{len(r.entities)} scalar entities, {len(r.views)} views"))
            heads = [f.get("title", "").split(" [")[0] for f in spec.get("figures", [])]
            figs = [v for v in r.view_titles if any(h and v.startswith(h) for h in heads)]
            con.print(f"  {len(figs)} figure views, {len(r.view_titles) - len(figs)} other views")
            for title in figs:
                con.print(f"  view: {_e(title)}")
    else:
        from .runs.repair import recording_state

        state, why = recording_state(d)
        if state == "missing":
            con.print(_e(f"recording missing: {why}; `satexp view` rewrites it from signals.npz"))
        else:
            con.print("no recording (run with --no-record); `satexp view` writes one from signals.npz")
    return EXIT_OK


def cmd_compare(args: argparse.Namespace) -> int:
    """``satexp compare``: metrics (and differing parameters) of runs side by side."""
    from rich.table import Table

    from .runs.store import METRICS_FILE, SPEC_FILE, read_json

    if getattr(args, "rank", False):
        return _compare_rank(args)
    if len(args.runs) < 2:
        raise SatexpError("compare needs at least two runs, or one with --rank (see `satexp compare --help`)")
    dirs = [_run_dir(args, r) for r in args.runs]
    mets = [read_json(d / METRICS_FILE).get("cases", {}) for d in dirs]
    specs = [read_json(d / SPEC_FILE) for d in dirs]
    rows: list[tuple[str, str]] = []
    for m in mets:
        for c, cd in m.items():
            for k in cd.get("metrics", {}):
                if (c, k) not in rows:
                    rows.append((c, k))
    t = Table(title="metrics")
    t.add_column("case")
    t.add_column("metric")
    for d, s in zip(dirs, specs):
        t.add_column(_e(f"{d.name}\n(seed {s.get('seed')}, {s.get('engine')})"), justify="right")
    for c, k in rows:
        t.add_row(_e(c), _e(k), *[_e(m.get(c, {}).get("metrics", {}).get(k)) for m in mets])
    con = _console()
    con.print(t)
    flats = [{c: _flat(v["params"]) for c, v in s.get("cases", {}).items()} for s in specs]
    t = Table(title="parameters that differ")
    t.add_column("case")
    t.add_column("parameter")
    for d in dirs:
        t.add_column(_e(d.name), overflow="fold")
    n = 0
    for c in dict.fromkeys(c for f in flats for c in f):
        keys = dict.fromkeys(k for f in flats for k in f.get(c, {}))
        for k in keys:
            vals = [f.get(c, {}).get(k) for f in flats]
            if any(v != vals[0] for v in vals):
                t.add_row(_e(c), _e(k), *[_e(v) for v in vals])
                n += 1
    for k in ("seed", "engine"):
        run_vals = [str(s.get(k)) for s in specs]
        if len(set(run_vals)) > 1:
            t.add_row("(run)", k, *[_e(v) for v in run_vals])
            n += 1
    if n:
        con.print(t)
    else:
        con.print("parameters: identical")
    return EXIT_OK


def _compare_rank(args: argparse.Namespace) -> int:
    """``satexp compare RUN --rank``: the cases of one run ranked within their groups."""
    from rich.table import Table

    from .experiments.metrics import RANK_KEYS, rank_cases
    from .runs.store import METRICS_FILE, read_json

    if len(args.runs) != 1:
        raise SatexpError("compare --rank takes one run")
    d = _run_dir(args, args.runs[0])
    cases = {c: cd.get("metrics", {}) for c, cd in read_json(d / METRICS_FILE).get("cases", {}).items()}
    keys = [k for k in RANK_KEYS if any(k in m for m in cases.values())]
    if args.by not in keys:
        why = {"overshoot": "overshoot is defined on a setpoint step only (e.g. `satexp run antiwindup`, its step_* "
                            "cases)",
               "u_i_max": "u_i_max is the PID integrator's peak (the PID cases of `satexp run antiwindup`)"}.get(
            args.by, f"rank keys: {', '.join(RANK_KEYS)}")
        raise SatexpError(f"--by {args.by}: not a metric of run {d.name}, which has {', '.join(keys)}; {why}")
    con = _console()
    for group, items in rank_cases(cases, args.by).items():
        t = Table(title=_e(f"{d.name}: {group}, ranked by {args.by} (smaller is better)"))
        t.add_column("#", justify="right")
        t.add_column("case")
        for k in keys:
            t.add_column(k, justify="right")
        for i, (c, m) in enumerate(items, 1):
            t.add_row(str(i), _e(c), *["-" if m.get(k) is None else f"{m[k]:.4g}" for k in keys])
        con.print(t)
    return EXIT_OK


def cmd_rerun(args: argparse.Namespace) -> int:
    """``satexp rerun``: same spec, seed and engine again; bit-for-bit check against signals.npz."""
    from .runs.rerun import rerun
    from .runs.store import SPEC_FILE, read_json

    d = _run_dir(args, args.run)
    spec = read_json(d / SPEC_FILE)
    n_cases = len(spec.get("cases", {}))
    prog = _Progress(n_cases, eager=spec.get("engine") == "python")
    try:
        rep = rerun(d, on_case=lambda c, ph: prog.on_case(c, ph, f"rerun {d.name}: "))
    finally:
        prog.close()
    head = f"rerun {d.name} (seed {spec.get('seed')}, engine {spec.get('engine')})"
    if rep.identical:
        print(f"{head}: IDENTICAL -- {rep.compared} arrays bit for bit equal")
        return EXIT_OK
    print(f"{head}: DIFFERS -- {len(rep.differences)} of {rep.compared} arrays differ")
    for line in rep.differences[:20]:
        print(f"  {line}")
    if len(rep.differences) > 20:
        print(f"  ... and {len(rep.differences) - 20} more")
    return EXIT_FAILED


def _labels(dirs: list[Path], specs: list[dict[str, Any]]) -> list[str]:
    """Short distinct labels of runs to compare: ``seed_<n>`` if the seeds differ, else the run ids."""
    from .recording.record import comparison_label

    seeds = [str(s.get("seed")) for s in specs]
    if len(set(seeds)) == len(seeds):
        labels = [comparison_label(f"seed_{x}") for x in seeds]
    else:
        labels = [comparison_label(d.name) for d in dirs]
    if len(set(labels)) != len(labels):
        labels = [f"{lab}_{i + 1}" for i, lab in enumerate(labels)]
    return labels


def _comparison(args: argparse.Namespace, dirs: list[Path]) -> Path:
    """Write the overlay recording of several runs (their stored signals, re-recorded under a label each)."""
    from .runs.store import SPEC_FILE, load_results, read_json

    specs = [read_json(d / SPEC_FILE) for d in dirs]
    exps = sorted({str(s.get("experiment")) for s in specs})
    if len(exps) > 1:
        raise SatexpError(f"view compares runs of one experiment; these are of {', '.join(exps)}")
    labels = _labels(dirs, specs)
    loaded = [load_results(d) for d in dirs]
    from .recording.record import RecordingError, record_comparison

    out = Path(args.save) if args.save else Path(args.runs_dir) / "comparisons" / f"{exps[0]}-{'-'.join(labels)}.rrd"
    rows = [f"| {lab} | `{d.name}` | {s.get('seed')} | {' '.join(s.get('sets') or []) or '-'} |"
            for lab, d, s in zip(labels, dirs, specs)]
    md = "\n".join([f"# {exps[0]}: {len(dirs)} runs overlaid", "", "| label | run | seed | overrides |",
                    "|---|---|---|---|", *rows])
    try:
        record_comparison(out, exps[0], [(lab, cases) for lab, (_, cases) in zip(labels, loaded)],
                          loaded[0][0].figures, md)
    except RecordingError as e:
        raise SatexpError(str(e)) from None
    print(f"wrote {out}: {', '.join(f'{lab} = {d.name}' for lab, d in zip(labels, dirs))}")
    return out


def cmd_view(args: argparse.Namespace) -> int:
    """``satexp view``: open a run's recording (writing it from signals.npz if absent), or several runs overlaid."""
    dirs = [_run_dir(args, r) for r in args.runs]
    if len(set(dirs)) != len(dirs):
        raise SatexpError("the same run is named twice")
    if len(dirs) > 1:
        rrd = _comparison(args, dirs)
    else:
        from .runs.store import load_results, record_to

        d = dirs[0]
        rrd = d / f"{d.name}.rrd"
        if not rrd.is_file() or args.save:
            req, cases = load_results(d)
            from .core.weights import weights_for
            from .runs.compute import CaseOutput, RunOutput

            out = RunOutput({c: CaseOutput(c, p, weights_for(p, req.seed), r, {}) for c, (p, r) in cases.items()},
                            "ok", "")
            rrd = Path(args.save) if args.save else rrd
            record_to(rrd, d.name, req, out)
            print(f"wrote {rrd} from {d / 'signals.npz'}")
    if args.save:
        return EXIT_OK
    from .recording import view

    try:
        view(rrd, web=args.web, bind=args.bind)
    except ValueError as e:  # RecordingError: no display, no viewer, the viewer failed -- not a usage error
        err = SatexpError(str(e))
        err.exit_code = EXIT_FAILED
        raise err from None
    return EXIT_OK


def cmd_export(args: argparse.Namespace) -> int:
    """``satexp export``: signals of a run as CSV or Parquet."""
    d = _run_dir(args, args.run)
    try:
        from .recording.export import export_run
    except ImportError as e:
        raise SatexpError(f"export is not available: {e}") from None
    try:
        paths = export_run(d, args.format)
    except ValueError as e:
        raise SatexpError(str(e)) from None
    for p in paths:
        print(p)
    return EXIT_OK


def cmd_registry(args: argparse.Namespace) -> int:
    """``satexp registry check|rebuild``: the registry against the run folders."""
    from .runs import repair
    from .runs.registry import check_runs_dir

    runs_dir = Path(args.runs_dir)
    check_runs_dir(runs_dir)
    if runs_dir.exists() and not runs_dir.is_dir():
        raise SatexpError(f"--runs-dir {runs_dir}: not a directory")
    if args.action == "check":
        rep = repair.check(runs_dir)
        if rep.damaged:
            print(f"registry {runs_dir / 'registry.sqlite'}: DAMAGED -- {rep.damaged}")
            print(f"  run `satexp registry rebuild --runs-dir {_q(runs_dir)}` to rebuild it from the "
                  f"{rep.n_folders} run folders")
            return EXIT_FAILED
        for line in rep.problems:
            print(f"  {line}")
        print(f"registry {runs_dir}: {rep.n_rows} rows, {rep.n_folders} run folders, "
              + ("consistent" if rep.ok else f"{len(rep.problems)} problems")
              + (f", {rep.in_flight} runs in flight (a run or sweep is writing)" if rep.in_flight else ""))
        return EXIT_OK if rep.ok else EXIT_FAILED
    reg_path = runs_dir / "registry.sqlite"
    try:
        res = repair.rebuild(runs_dir, wait_s=args.wait)
    except KeyboardInterrupt:
        print(f"satexp: registry rebuild interrupted: {reg_path} is untouched"
              f"{'' if reg_path.exists() else ' (there was none)'}; the partial new file was removed; "
              "run the rebuild again", file=sys.stderr)
        return EXIT_INTERRUPTED
    for line in res.notes:
        print(f"  {line}")
    print(f"rebuilt {reg_path}: {res.n_runs} runs, {res.n_sweeps} sweeps"
          + (f" (previous file kept as {res.backup})" if res.backup else ""))
    return EXIT_OK


class _SweepProgress:
    """A rich progress bar of a sweep: runs done, runs per second, ETA (only on a terminal)."""

    def __init__(self, label: str, enabled: bool) -> None:
        self.label, self.enabled = label, enabled and sys.stderr.isatty()
        self.bar: Any = None
        self.task: Any = None
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[rate]} runs/s"), TimeElapsedColumn(),
                                TextColumn("ETA"), TimeRemainingColumn(), console=_console(stderr=True),
                                transient=True)
            self.bar.start()
            self.task = self.bar.add_task(self.label, total=total, rate="-")
            self.t0 = time.perf_counter()
        dt = time.perf_counter() - self.t0
        self.bar.update(self.task, completed=done, rate=f"{done / dt:.1f}" if dt > 0 and done else "-")

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def cmd_sweep(args: argparse.Namespace) -> int:
    """``satexp sweep``: every (seed, grid point, case) as one run, on a process pool or Dask."""
    import json as _json
    import os

    from .runs import parse_seed_range
    from .runs.registry import Registry
    from .runs.sweep import plan, run_sweep

    runs_dir = Path(args.runs_dir)
    experiment, seeds_arg = args.experiment, args.seeds
    cases, grid, sets, engine = args.case or None, args.grid or [], args.set or [], args.engine
    if args.resume:
        if runs_dir.exists() and not runs_dir.is_dir():
            raise SatexpError(f"--runs-dir {runs_dir}: not a directory")
        sw = Registry(runs_dir).sweep(args.resume) if (runs_dir / "registry.sqlite").exists() else None
        if sw is None:
            raise SatexpError(f"--resume {args.resume}: no such sweep in {runs_dir}")
        d = _json.loads(sw["definition"])
        if d.get("format") == "satexp-tune/1":
            raise SatexpError(f"--resume {args.resume}: that is a tuning study; resume it with `satexp tune "
                              f"{d['experiment']} --case {d['case']}` and the same options")
        if experiment and experiment != d["experiment"]:
            raise SatexpError(f"--resume {args.resume}: the sweep is of {d['experiment']!r}, not {experiment!r}")
        experiment = d["experiment"]
        s = d["seeds"]
        seeds = list(range(s[0], s[1])) if len(s) == 2 and s[1] > s[0] + 1 and d.get("seeds_range", True) else s
        cases, grid, sets, engine = d["cases"], [f"{k}={','.join(v)}" for k, v in d["grid"]], d["sets"], d["engine"]
    else:
        if not experiment or not seeds_arg:
            raise SatexpError("sweep needs EXPERIMENT and --seeds A:B (or --resume SWEEP_ID)")
        seeds = parse_seed_range(seeds_arg)
    spec = _load_experiment(experiment)
    pl = plan(spec, seeds, cases, grid, sets, engine, record=args.record, workers=args.workers, runs_dir=runs_dir)
    if args.resume and not pl.sweep_id.startswith(args.resume):
        raise SatexpError(f"--resume {args.resume}: the spec of {experiment!r} changed since the sweep "
                          f"(now {pl.sweep_id}); restore it or start a new sweep")
    tls = None
    if args.tls_ca or args.tls_cert or args.tls_key:
        if not (args.tls_ca and args.tls_cert and args.tls_key):
            raise SatexpError("--tls-ca, --tls-cert and --tls-key go together")
        tls = (args.tls_ca, args.tls_cert, args.tls_key)
    if args.workers is not None and args.workers < 1:
        raise SatexpError(f"--workers {args.workers}: expected >= 1")
    ct = args.connect_timeout
    if ct is not None and not (0 < ct < 1e6):
        raise SatexpError(f"--connect-timeout {ct}: expected seconds > 0")
    bar = _SweepProgress(f"sweep {pl.sweep_id}", not args.no_progress)
    from .runs.limits import disk_note, estimate_sweep

    note = disk_note(estimate_sweep(len(pl.points), len(seeds), [pl.params[(0, c)] for c in pl.cases], args.record,
                                    args.workers or os.cpu_count() or 1), runs_dir)
    if note:
        print(note, file=sys.stderr)
    print(f"sweep {pl.sweep_id}: {pl.n_runs} runs ({len(pl.points)} grid points x {len(seeds)} seeds x "
          f"{len(pl.cases)} cases), executor {args.executor}")
    try:
        res = run_sweep(pl, runs_dir, args.executor, args.workers, args.record, args.listen, tls,
                        argv=["satexp", *args.argv], progress=bar, connect_timeout=args.connect_timeout)
    except KeyboardInterrupt:
        bar.close()
        print(f"sweep {pl.sweep_id}: INTERRUPTED; resume with `satexp sweep --resume {_q(pl.sweep_id)} "
              f"--runs-dir {_q(runs_dir)}`")
        return EXIT_INTERRUPTED
    finally:
        bar.close()
    for note in res.notes:  # a killed pool worker, its runs resubmitted
        print(f"  {note}")
    counts = ", ".join(f"{v} {k}" for k, v in sorted(res.statuses.items())) or "nothing to do"
    rate = res.done / res.wall_s if res.wall_s > 0 else 0.0
    print(f"sweep {pl.sweep_id}: {res.done} runs done ({counts}), {res.skipped} already finished, "
          f"{res.wall_s:.2f} s ({rate:.1f} runs/s)")
    if res.rrd:
        print(f"  summary recording {res.rrd}")
    print(f"  report: satexp sweep-report {_q(pl.sweep_id)} --runs-dir {_q(runs_dir)}")
    return EXIT_OK if not res.statuses.get("failed") and not res.statuses.get("diverged") else EXIT_FAILED


def cmd_sweep_report(args: argparse.Namespace) -> int:
    """``satexp sweep-report``: mean, std, min, max and 95 % interval of each metric over the seeds."""
    from rich.table import Table

    from .runs.report import aggregate, write_csv

    runs_dir = Path(args.runs_dir)
    reg = _registry(args)  # a damaged registry is reported; None when there is none yet
    if reg is None:
        raise SatexpError(f"no sweeps in {runs_dir} (no registry.sqlite)")
    if args.sweep is None:
        rows = reg.sweeps()
        if not rows:
            print(f"no sweeps in {runs_dir}")
        for r in rows:
            print(f"{r['sweep_id']}  {r['experiment']}  {r['n_runs']} runs  {r['status']}  {r['started']}")
        return EXIT_OK
    sw, stats = aggregate(runs_dir, args.sweep)
    csv_path = Path(args.csv) if args.csv else runs_dir / sw["sweep_id"] / "report.csv"
    write_csv(csv_path, stats)
    keys = args.metric or ["e1_rms", "e1_max", "sat_frac", "W_norm_final"]
    t = Table(title=f"sweep {sw['sweep_id']} ({sw['experiment']}, {sw['status']}): over the seeds, ok runs")
    for col in ("grid", "case", "metric", "n", "mean", "std", "min", "max", "95% CI"):
        t.add_column(col, justify="right" if col not in ("grid", "case", "metric") else "left")
    for st in stats:
        if st.metric in keys:
            t.add_row(_e(st.grid), _e(st.case), _e(st.metric), f"{st.n}/{st.n_runs}", _fmt(st.mean), _fmt(st.std),
                      _fmt(st.min), _fmt(st.max), f"[{_fmt(st.ci95_lo)}, {_fmt(st.ci95_hi)}]")
    _console().print(t)
    print(f"all metrics: {csv_path}")
    return EXIT_OK


def cmd_report(args: argparse.Namespace) -> int:
    """``satexp report``: every claim of the text over seeds, with verdicts and plots (Markdown + HTML)."""
    from .report import report
    from .runs import parse_seed_range

    if args.workers is not None and args.workers < 1:
        raise SatexpError(f"--workers {args.workers}: expected >= 1")
    parse_seed_range(args.seeds)
    parse_seed_range(args.gain_seeds)
    n = report(args.experiments, seeds=args.seeds, out=args.out, runs_dir=args.runs_dir, sets=args.set or [],
               gain_seeds=args.gain_seeds, engine=args.engine, workers=args.workers,
               gain_study=not args.no_gain_study, progress=not args.no_progress, tune=args.tune,
               verdicts=_verdict_rows(args.verdicts))
    meta = n["meta"]
    for c in n["claims"]:
        print(f"Sec. {c['claim']:<6} {c['verdict']:<18} {c['title']}")
    print(f"report {Path(args.out) / 'report.md'}, {Path(args.out) / 'report.html'}: {len(n['plots'])} plots, "
          f"{meta['n_runs']} runs in {meta['runs_dir']}, "
          + ("nothing changed, reused" if meta.get("reused") else "generated") + f" in {meta['wall_s']:.1f} s")
    return EXIT_OK


def _report_parser(sub: Any, fmt: Any) -> None:
    p = sub.add_parser("report", help="the reproduction report: every claim over seeds, verdicts, plots",
                       formatter_class=fmt,
                       description="Run (or reuse) the sweeps behind every claim of the text (Secs. 3.5, 4.4, "
                                   "6.6.1, 6.6.2), the anti-windup schemes, the actuator models and a gain "
                                   "study, and write OUT/report.md and one self-contained OUT/report.html. "
                                   "Nothing changed: the report is found current in seconds.",
                       epilog="examples:\n  satexp report                        # every section, seeds 0..49\n"
                              "  satexp report pendulum twolink --seeds 0:10\n"
                              "  satexp report --seeds 0:3 --gain-seeds 0:2 --set t_final=2 --out /tmp/quick")
    p.add_argument("experiments", nargs="*", metavar="EXP",
                   help="only these: pendulum, twolink, flexible_sine, flexible_accel, antiwindup, actuators")
    p.add_argument("--seeds", default="0:50", metavar="A:B", help="seeds of the tables (default 0:50)")
    p.add_argument("--gain-seeds", default="0:20", metavar="A:B", help="seeds of the gain study (default 0:20)")
    p.add_argument("--out", default="docs/report", metavar="DIR", help="output directory (default docs/report)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override for every sweep (e.g. t_final=5)")
    p.add_argument("--engine", default="c", choices=("c", "python"))
    _executor_args(p, executor=None)
    p.add_argument("--no-gain-study", action="store_true", help="skip the gain study")
    p.add_argument("--verdicts", metavar="DIR", default=None,
                   help="stored `satexp verdicts` rows: the tuned gains where no study is found here "
                        "(default: the checkout's docs/verdicts)")
    p.add_argument("--tune", action="store_true",
                   help="tuned gains from `satexp tune` (issue 15): resumes finished studies, runs missing ones")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_report)


# ------------------------------------------------------------------ parser
def _runs_dir_arg(p: argparse.ArgumentParser) -> None:
    from .runs.store import runs_dir_default

    p.add_argument("--runs-dir", default=str(runs_dir_default()), metavar="DIR",
                   help="directory of runs and registry.sqlite (default: $SATEXP_RUNS_DIR or ./runs)")


def _executor_args(p: argparse.ArgumentParser, *,
                   executor: str | None = "as satexp sweep: a process pool (default), a LocalCluster, or a "
                                          "running scheduler",
                   workers: str = "worker processes (default: the cores)",
                   workers_type: Callable[[str], int] = int,
                   connect_timeout: bool = False,
                   listen: str = "interface of a LocalCluster") -> None:
    """Add the executor options shared by ``sweep``, ``tune``, ``report`` and ``verdicts``.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The sub-command's parser.
    executor : str or None
        Help text of ``--executor``; ``None``: the verb runs on a local process pool only and gets
        ``--workers`` alone (no ``--executor``, ``--listen`` or ``--tls-*``).
    workers : str
        Help text of ``--workers``.
    workers_type : callable
        Parser of the ``--workers`` value.
    connect_timeout : bool
        Also add ``--connect-timeout`` (deadline of the Dask handshake).
    listen : str
        Help text of ``--listen``.
    """
    if executor is not None:
        p.add_argument("--executor", default="local", metavar="local|dask|dask://HOST:PORT", help=executor)
    p.add_argument("--workers", type=workers_type, metavar="N", help=workers)
    if executor is None:
        return
    if connect_timeout:
        p.add_argument("--connect-timeout", type=float, default=None, metavar="SECONDS",
                       help="deadline to connect to a Dask scheduler and complete its handshake (default 10)")
    p.add_argument("--listen", default="127.0.0.1", metavar="ADDR", help=listen)
    p.add_argument("--tls-ca", metavar="FILE", help="CA certificate (tls:// clusters)")
    p.add_argument("--tls-cert", metavar="FILE", help="client certificate")
    p.add_argument("--tls-key", metavar="FILE", help="client private key")


def cmd_claims(args: argparse.Namespace) -> int:
    """``satexp claims flexible``: weigh Sec. 6.6's "more than five times" over seeds into docs/fidelity.md."""
    from pathlib import Path

    from .experiments import claims

    if args.doc is None:
        doc = _checkout_fidelity()
        if doc is None:  # an installed satexp, away from its checkout: the table only
            if args.check:
                raise SatexpError("--check: no docs/fidelity.md next to this satexp (an installed package); "
                                  "give the file with --doc FILE")
            print(claims.render(args.seeds))
            print("(no docs/fidelity.md next to this satexp: the table is printed; write it into a file with "
                  "--doc FILE)", file=sys.stderr)
            return EXIT_OK
    else:
        doc = Path(args.doc)
    if args.check:
        want = claims.render(args.seeds)
        if claims.current(doc) != want:
            print(f"{doc}: the claims table is out of date; run `satexp claims flexible`", file=sys.stderr)
            return EXIT_FAILED
        print(f"{doc}: the claims table is up to date")
        return EXIT_OK
    print(claims.write(doc, args.seeds))
    print(f"written into {doc}")
    return EXIT_OK


def cmd_verdicts(args: argparse.Namespace) -> int:
    """``satexp verdicts``: the tuned comparison table of issue 15 between markers in docs/fidelity.md."""
    from pathlib import Path

    from .optimize import verdicts as vd

    doc = Path(args.doc) if args.doc is not None else _checkout_fidelity()
    if doc is None:
        raise SatexpError("no docs/fidelity.md next to this satexp (an installed package); give --doc FILE")
    rd = Path(args.runs_dir)
    store = Path(args.store) if args.store else doc.parent / "verdicts"
    if args.check:
        if vd.current(doc) != vd.render(store):
            print(f"{doc}: the verdicts table is out of date; run `satexp verdicts`", file=sys.stderr)
            return EXIT_FAILED
        print(f"{doc}: the verdicts table is up to date")
        return EXIT_OK
    vd.verdicts(args.rows, rd, doc, workers=args.workers, trials=args.trials, overrides=args.set or [],
                store=store, noise=args.noise, scan=args.scan)
    print(f"written into {doc}")
    return EXIT_OK


# ---------------------------------------------------------------- Ch. 5 today: FMU and real-time loop
def cmd_fmu(args: argparse.Namespace) -> int:
    """``satexp fmu pendulum --case nn``: an FMI 2.0 co-simulation FMU of one case, compiled now."""
    from .fmu import build_fmu
    from .runs import parse_seed

    seed = parse_seed(args.seed) if args.seed is not None else None
    out = build_fmu(args.experiment, args.case, part=args.part, out=args.output, seed=seed, sets=args.set)
    print(f"{out}: FMI 2.0 co-simulation FMU of {args.experiment}/{args.case} ({args.part}); "
          f"try: python -m fmpy simulate {out}")
    return EXIT_OK


def cmd_rt(args: argparse.Namespace) -> int:
    """``satexp rt pendulum --case nn --seconds 10``: the case in the 1 kHz loop, timed, recorded to Rerun."""
    from . import realtime
    from .runs import parse_seed

    seed = parse_seed(args.seed) if args.seed is not None else None
    if args.write_case:
        from .fmu import case_inputs

        path = realtime.write_case(case_inputs(args.experiment, args.case, seed, args.set),
                                   Path(args.write_case), args.seconds)
        print(f"{path}: case file for sx_rt (make realtime): build/sx_rt {path} --seconds {args.seconds:g}")
        return EXIT_OK
    stem = f"rt_{args.experiment}_{args.case}"
    jp = Path(args.json or f"{stem}.json")
    figures, raw, text = realtime.run_rt(args.experiment, args.case, seconds=args.seconds, period_us=args.period_us,
                                         seed=seed, sets=args.set, json_path=jp, fifo=args.fifo,
                                         exe=Path(args.exe) if args.exe else None)
    print(text.rstrip())
    print(f"  1-min load average before the run: {figures['load_avg_1m_before']:.2f} on {figures['cpus']} CPUs")
    print(f"figures: {jp}")
    if not args.no_record:
        rrd = realtime.record_rt(Path(args.rrd or f"{stem}.rrd"), figures, raw)
        print(f"recording: {rrd}  (satexp view does runs; open this one with: rerun {rrd})")
    return EXIT_OK if figures["status"] == "ok" else EXIT_FAILED


def _add_chapter5_parsers(sub: Any, fmt: Any) -> None:
    """The ``fmu`` and ``rt`` sub-commands."""
    p = sub.add_parser("fmu", help="build an FMI 2.0 co-simulation FMU of one case (compiled now)", formatter_class=fmt,
                       description="Build an FMI 2.0 co-simulation FMU from the C core: closed-loop (plant + "
                                   "controller + actuator, reference inside, every signal an output) or controller "
                                   "(inputs: measured plant state and reference row; outputs u, NN output, tau). "
                                   "The first layer is drawn from the seed now and fixed in the FMU. docs/fmu.md.",
                       epilog="examples:\n"
                              "  satexp fmu pendulum --case nn                  # pendulum_nn_closed-loop.fmu\n"
                              "  satexp fmu twolink --case nn --part controller -o ctrl.fmu\n"
                              "  python -m fmpy simulate pendulum_nn_closed-loop.fmu --show-plot\n\n"
                              "needs a C compiler (cc, or $CC) and FMPy (its FMI headers).")
    p.add_argument("experiment", help="experiment name (see `satexp list`)")
    p.add_argument("--case", required=True, metavar="C", help="the case to wrap")
    p.add_argument("--part", default="closed-loop", choices=("closed-loop", "controller"),
                   help="closed-loop (default) or controller")
    p.add_argument("-o", "--output", metavar="FILE.fmu", help="output file (default <experiment>_<case>_<part>.fmu)")
    p.add_argument("--seed", metavar="N", help="seed of the first-layer draw (default: the spec's; 'appendix')")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter, as for `satexp run`")
    p.set_defaults(func=cmd_fmu)

    p = sub.add_parser("rt", help="run one case in the 1 kHz real-time loop and time it", formatter_class=fmt,
                       description="Compile examples/realtime/sx_rt.c with the C core, run the case's loop at a "
                                   "fixed period with clock_nanosleep(TIMER_ABSTIME), and report p50/p99/p99.9/max "
                                   "step time, worst wake-up lateness and deadline misses (printed, JSON, and a "
                                   "Rerun recording with the histogram). docs/realtime.md.",
                       epilog="examples:\n"
                              "  satexp rt pendulum --case nn --seconds 10\n"
                              "  satexp rt flexible_sine --case nn --seconds 10 --json fl.json --rrd fl.rrd\n"
                              "  satexp rt pendulum --case nn --write-case case.bin && build/sx_rt case.bin")
    p.add_argument("experiment", help="experiment name (see `satexp list`)")
    p.add_argument("--case", required=True, metavar="C", help="the case to run")
    p.add_argument("--seconds", type=float, default=10.0, help="duration of the loop (default 10)")
    p.add_argument("--period-us", type=int, default=1000, help="period in microseconds (default 1000: 1 kHz)")
    p.add_argument("--json", metavar="FILE", help="figures as JSON (default rt_<experiment>_<case>.json)")
    p.add_argument("--rrd", metavar="FILE", help="recording (default rt_<experiment>_<case>.rrd)")
    p.add_argument("--no-record", action="store_true", help="do not write the recording")
    p.add_argument("--fifo", action="store_true", help="ask for SCHED_FIFO (needs the privilege)")
    p.add_argument("--exe", metavar="PATH", help="a prebuilt sx_rt (make realtime: build/sx_rt)")
    p.add_argument("--write-case", metavar="FILE", help="only write the case file for sx_rt, then exit")
    p.add_argument("--seed", metavar="N", help="seed of the first-layer draw (default: the spec's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a parameter, as for `satexp run`")
    p.set_defaults(func=cmd_rt)
MAX_WORKERS = 1024


def _workers_arg(text: str) -> int:
    """``--workers N``: an integer 1..:data:`MAX_WORKERS` (``1e20`` or ``10**20`` is one line, not an OverflowError)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer 1..{MAX_WORKERS}, got {text!r}") from None
    if not 1 <= n <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"expected an integer 1..{MAX_WORKERS}, got {text!r}")
    return n


def _verdict_rows(given: str | None) -> Path | None:
    """``--verdicts DIR``, else the checkout's docs/verdicts (the committed rows), else None (installed)."""
    if given:
        return Path(given)
    doc = _checkout_fidelity()
    return doc.parent / "verdicts" if doc is not None and (doc.parent / "verdicts").is_dir() else None


def _checkout_fidelity() -> Path | None:
    """docs/fidelity.md of the checkout this satexp runs from (src/satexp/ -> ../../docs), or None (installed)."""
    here = Path(__file__).resolve().parent
    doc = here.parents[1] / "docs" / "fidelity.md"
    return doc if (here.parent.name == "src" and doc.is_file()) else None


def _seeds_count(text: str) -> int:
    """``claims --seeds N``: N >= 1 (no seeds would be a table of NaNs)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seeds >= 1, got {text!r}") from None
    if not 1 <= n <= 100_000:
        raise argparse.ArgumentTypeError(f"expected a number of seeds 1..100000, got {text!r}")
    return n


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of ``satexp`` (one sub-parser per command, each with an example)."""
    fmt = argparse.RawDescriptionHelpFormatter
    top = _Parser(prog="satexp", formatter_class=fmt,
                  description="Reproduce and extend Gao (2005): NN compensation of actuator saturation.",
                  epilog="examples:\n  satexp list\n  satexp run pendulum\n  satexp runs pendulum --where 'nn.e1_rms<0.05'\n"
                         "  satexp show latest\n\n`satexp COMMAND --help` for each command.")
    top.add_argument("--version", action="version", version=f"satexp {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("list", help="experiments, their cases and the figures they reproduce", formatter_class=fmt,
                       epilog="examples:\n  satexp list              # one line per experiment\n"
                              "  satexp list antiwindup   # its cases and figures\n  satexp list -v           # all of them")
    p.add_argument("experiment", nargs="?", help="show this experiment's cases and figures")
    p.add_argument("-v", "--verbose", action="store_true", help="every experiment's cases and figures")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser("run", help="run an experiment (every case; one run per seed)", formatter_class=fmt,
                       description="Run the cases of an experiment. One run = one (experiment, seed) holding "
                                   "all its cases, stored in RUNS_DIR/<run-id>/ and registered in "
                                   "RUNS_DIR/registry.sqlite.",
                       epilog="examples:\n"
                              "  satexp run pendulum                       # every case, the spec's seed\n"
                              "  satexp run flexible_sine --case nn --seed appendix\n"
                              "  satexp run twolink --seeds 0:10 --no-record   # seeds 0..9, ten runs\n"
                              "  satexp run pendulum --set nn.S=10 --set t_final=5\n"
                              "  satexp run pendulum --set case.nn.nn.S=10     # one case only\n"
                              "  satexp run pendulum --set 'controller.Kv=[12]' --engine python\n"
                              "  satexp run flexible_sine --spawn             # watch it in a viewer too\n"
                              "  satexp run twolink --connect rerun+http://10.0.0.5:9876/proxy\n\n"
                              "--set values are TOML values (numbers, true/false, [lists], \"strings\"; "
                              "a bare word is a string).\nexit status: 0 ok, 1 diverged or failed, "
                              "2 bad arguments, 130 interrupted.")
    p.add_argument("experiment", help="experiment name (see `satexp list`)")
    p.add_argument("--case", action="append", metavar="C", help="run only this case (repeatable)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--seed", metavar="N", help="seed of the random first layers, or 'appendix' for "
                                               "Appendix A's srand(10000) initialiser (default: the spec's)")
    g.add_argument("--seeds", metavar="A:B", help="one run per seed A..B-1")
    p.add_argument("--engine", default="c", choices=("c", "python"),
                   help="c: the C core (default); python: the numpy reference (slow)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a parameter of every case (nn.S=10), or of one (case.nn.nn.S=10)")
    p.add_argument("--overrides", action="append", metavar="FILE",
                   help="--set lines from FILE, one KEY=VALUE a line, '#' comments (e.g. satexp tune's "
                        "best.overrides); applied before --set")
    p.add_argument("--no-record", action="store_true", help="do not write the .rrd recording")
    p.add_argument("--spawn", action="store_true",
                   help="also stream the recording to a native Rerun viewer (started, or reused, on port 9876)")
    p.add_argument("--connect", action="append", metavar="URL",
                   help="also stream the recording to the viewer at URL (rerun+http://HOST:PORT/proxy, or a port)")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("runs", help="table of past runs", formatter_class=fmt,
                       epilog="examples:\n  satexp runs\n  satexp runs pendulum --where 'nn.e1_rms<0.05' --where status=ok\n"
                              "  satexp runs --where 'sat_frac>0.1' --show W_norm_final\n\n"
                              "--where KEY OP VALUE, OP one of < <= > >= = !=; KEY a run column (status, seed, "
                              "engine, experiment), a metric or parameter of any case (e1_rms, nn.S) or of one "
                              "case (nn.e1_rms, pd.controller.Kv[0]).")
    p.add_argument("experiment", nargs="?", help="only this experiment")
    p.add_argument("--where", action="append", metavar="COND", help="filter, e.g. 'nn.e1_rms<0.05' (repeatable)")
    p.add_argument("--show", action="append", metavar="KEY", help="also show this metric (repeatable)")
    p.add_argument("--limit", type=int, metavar="N", help="only the last N runs")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_runs)

    p = sub.add_parser("show", help="spec, metrics, environment and files of one run", formatter_class=fmt,
                       epilog="examples:\n  satexp show pendulum-s0-20250101-120000-a1b2c3\n  satexp show pendulum-s0   "
                              "# a unique prefix\n  satexp show latest")
    p.add_argument("run", help="run id, unique prefix, 'latest', or a run directory")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_show)

    p = sub.add_parser("compare", help="metrics of runs side by side", formatter_class=fmt,
                       epilog="example:\n  satexp compare pendulum-s0-2025 pendulum-s1-2025\n"
                              "  satexp compare antiwindup-s0-2025 --rank --by overshoot")
    p.add_argument("runs", nargs="+", metavar="RUN", help="two or more runs (one with --rank)")
    p.add_argument("--rank", action="store_true",
                   help="rank the cases of one run within their groups (case name up to the first '_') "
                        "by RMS error, peak error, time saturated and windup (peak |u_i|, overshoot)")
    p.add_argument("--by", default="e_rms", help="ranking metric with --rank (default e_rms)")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("rerun", help="recompute a run and check it bit for bit", formatter_class=fmt,
                       epilog="example:\n  satexp rerun latest\n\nexit status 1 when any signal differs.")
    p.add_argument("run", help="run id, unique prefix, 'latest', or a run directory")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_rerun)

    p = sub.add_parser("view", help="open a run's recording in the Rerun viewer (several runs: overlaid)",
                       formatter_class=fmt,
                       description="Open a run's recording. Given several runs of one experiment (two seeds, two "
                                   "gains...), their stored signals are recorded again into one recording, each "
                                   "run under /<label>/<case>/..., and opened with the experiment's figures "
                                   "overlaying every run (RUNS_DIR/comparisons/<experiment>-<labels>.rrd).",
                       epilog="examples:\n  satexp view latest\n  satexp view latest --web\n"
                              "  satexp view pendulum-s0 pendulum-s1      # two seeds, overlaid\n"
                              "  satexp view RUN_A RUN_B --save cmp.rrd   # write only")
    p.add_argument("runs", nargs="+", metavar="RUN", help="run id, unique prefix, 'latest', or a run directory")
    p.add_argument("--web", action="store_true", help="web viewer in the browser instead of the native one")
    p.add_argument("--save", metavar="FILE", help="write the recording to FILE and do not open a viewer")
    p.add_argument("--bind", default="127.0.0.1", metavar="ADDR",
                   help="address the viewer's servers listen on (default 127.0.0.1: this machine only)")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("claims", help="weigh a claim of the text over seeds into docs/fidelity.md",
                       formatter_class=fmt,
                       epilog="examples:\n  satexp claims flexible            # Sec. 6.6 'more than five times', "
                              "20 seeds\n  satexp claims flexible --check    # exit 1 if the table in the doc is stale")
    p.add_argument("claim", choices=("flexible",), help="flexible: Sec. 6.6, PD vs NN on both flexible plants")
    p.add_argument("--seeds", type=_seeds_count, default=20, metavar="N", help="seeds 0..N-1 (default 20)")
    p.add_argument("--doc", default=None, metavar="FILE",
                   help="Markdown file to write the table into, between its markers (default: docs/fidelity.md "
                        "of the checkout satexp runs from; an installed satexp prints the table)")
    p.add_argument("--check", action="store_true", help="only check that the table in FILE is current")
    p.set_defaults(func=cmd_claims)

    p = sub.add_parser("verdicts", help="the tuned comparison table (issue 15): tune, hold-out, floor, ratios",
                       formatter_class=fmt,
                       epilog="examples:\n  satexp verdicts --rows pendulum   # tune (resumable) + floor, write the table\n"
                              "  satexp verdicts                  # rewrite the table from the stored rows\n"
                              "  satexp verdicts --check          # exit 1 if the table in the doc is stale")
    p.add_argument("--rows", action="append", metavar="ROW",
                   help="compute (or resume) this comparison; repeatable; 'all', 'main', 'actuators' name groups "
                        "(see satexp.optimize.verdicts.COMPARISONS)")
    p.add_argument("--doc", default=None, metavar="FILE", help="Markdown file (default: docs/fidelity.md of the checkout)")
    p.add_argument("--check", action="store_true", help="only check the table in FILE against the stored rows")
    p.add_argument("--noise", action="store_true",
                   help="also the stated sensor noise's columns (each plant's [noise] table): retuned with the noise on")
    p.add_argument("--scan", action="store_true",
                   help="also run the rows' controllers at 1, 10 and 30 times the stated noise (pendulum, act-pend-gain)")
    p.add_argument("--store", metavar="DIR", default=None,
                   help="where the rows are stored (default: verdicts/ beside FILE, i.e. docs/verdicts)")
    _executor_args(p, executor=None, workers="worker processes of the trials")
    p.add_argument("--trials", type=int, metavar="N", help=argparse.SUPPRESS)
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help=argparse.SUPPRESS)
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_verdicts)

    p = sub.add_parser("export", help="export a run's signals as CSV or Parquet", formatter_class=fmt,
                       epilog="example:\n  satexp export latest --format parquet")
    p.add_argument("run", help="run id, unique prefix, 'latest', or a run directory")
    p.add_argument("--format", required=True, choices=("csv", "parquet"), help="output format")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("registry", help="check the registry against the run folders, or rebuild it",
                       formatter_class=fmt,
                       epilog="examples:\n  satexp registry check\n  satexp registry rebuild --runs-dir runs\n\n"
                              "rebuild recreates registry.sqlite from the run and sweep folders and the old "
                              "registry's readable rows, beside it, and swaps it in atomically once checked; the "
                              "old file is kept as registry.sqlite.old-<stamp>-<pid> (docs/runs.md).")
    p.add_argument("action", choices=("check", "rebuild"))
    p.add_argument("--wait", type=float, default=10.0, metavar="SECONDS",
                   help="rebuild: how long to wait for runs and sweeps writing the directory (default 10)")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_registry)

    p = sub.add_parser("sweep", help="many seeds x a grid of parameters, on a process pool or Dask",
                       formatter_class=fmt,
                       description="Every (seed, grid point, case) is one run in the registry, grouped by a "
                                   "sweep id derived from the sweep's definition: the same command again "
                                   "resumes it (finished runs are skipped).",
                       epilog="examples:\n"
                              "  satexp sweep flexible_sine --seeds 0:1000 --case nn --record none\n"
                              "  satexp sweep pendulum --seeds 0:4 --grid nn.S=5,10 --grid 'controller.Kv=[5],[10],[20]'\n"
                              "  satexp sweep pendulum --seeds 0:50 --executor dask --workers 4\n"
                              "  satexp sweep pendulum --seeds 0:50 --executor dask://10.0.0.5:8786\n"
                              "  satexp sweep pendulum --seeds 0:50 --executor tls://10.0.0.5:8786 "
                              "--tls-ca ca.pem --tls-cert me.pem --tls-key me.key\n"
                              "  satexp sweep --resume sw-pendulum-0123456789ab\n\n"
                              "exit status: 0 ok, 1 a run diverged or failed, 2 bad arguments, 130 interrupted.")
    p.add_argument("experiment", nargs="?", help="experiment name (see `satexp list`)")
    p.add_argument("--seeds", metavar="A:B", help="seeds A..B-1")
    p.add_argument("--case", action="append", metavar="C", help="only this case (repeatable)")
    p.add_argument("--grid", action="append", metavar="KEY=V1,V2",
                   help="a grid axis (repeatable; the grid is their product); values are --set values")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override for every run")
    p.add_argument("--engine", default="c", choices=("c", "python"))
    p.add_argument("--record", default="none", choices=("none", "summary", "all"),
                   help="none: metrics only (default); summary: also a .rrd of the distributions and the e1 "
                        "envelope; all: a full run folder per run")
    p.add_argument("--resume", metavar="SWEEP_ID", help="resume this sweep (its definition is stored)")
    _executor_args(p, executor="local: a process pool (default); dask: a LocalCluster; dask://HOST:PORT or "
                               "tls://HOST:PORT: a running scheduler",
                   workers_type=_workers_arg, connect_timeout=True,
                   listen="interface of a LocalCluster and its dashboard (default 127.0.0.1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("sweep-report", help="statistics of a sweep's metrics over the seeds", formatter_class=fmt,
                       epilog="examples:\n  satexp sweep-report            # list the sweeps\n"
                              "  satexp sweep-report sw-pendulum-0123 --metric e1_rms --csv out.csv")
    p.add_argument("sweep", nargs="?", help="sweep id or unique prefix (omit to list the sweeps)")
    p.add_argument("--metric", action="append", metavar="M", help="show this metric (repeatable; CSV has all)")
    p.add_argument("--csv", metavar="FILE", help="CSV path (default RUNS_DIR/<sweep-id>/report.csv)")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_sweep_report)
    _optimize_parsers(sub, fmt)
    _report_parser(sub, fmt)
    _add_chapter5_parsers(sub, fmt)
    return top


# ------------------------------------------------- tune and floor (satexp.optimize, docs/tuning.md)
def read_overrides_files(paths: list[str]) -> list[str]:
    """``--set`` strings from override files: one ``KEY=VALUE`` a line, blank lines and ``#`` comments skipped.

    Raises
    ------
    SatexpError
        An unreadable file, or a line that is not KEY=VALUE (naming the file and line).
    """
    out: list[str] = []
    for f in paths:
        try:
            text = Path(f).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise SatexpError(f"--overrides {f}: cannot read ({type(e).__name__}: {e})") from None
        for i, line in enumerate(text.splitlines(), 1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            if line.startswith("--set "):
                line = line[len("--set "):].strip()
            if "=" not in line:
                raise SatexpError(f"{f}:{i}: expected KEY=VALUE, got {line!r}")
            out.append(line)
    return out


def _seed_list(text: str | None, what: str) -> list[int] | None:
    from .runs import parse_seed_range

    if text is None:
        return None
    try:
        return parse_seed_range(text)
    except SatexpError as e:
        raise SatexpError(str(e).replace("--seeds", what)) from None


class _TuneProgress:
    """A rich progress bar of a study: trials done, best value so far (only on a terminal)."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty()
        self.bar: Any = None
        self.tasks: dict[str, Any] = {}

    def __call__(self, case: str, done: int, total: int, best: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("best {task.fields[best]}"), TimeElapsedColumn(),
                                console=_console(stderr=True), transient=True)
            self.bar.start()
        if case not in self.tasks:
            self.tasks[case] = self.bar.add_task(f"tune {case}", total=total, best="-")
        self.bar.update(self.tasks[case], completed=done, best=_fmt(best) if best < float("inf") else "-")

    def close(self) -> None:
        """Remove the bar."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def cmd_tune(args: argparse.Namespace) -> int:
    """``satexp tune``: tune the controller gains and compensator rates of the cases, the same budget each."""
    from .optimize.tune import OVERRIDES, tune

    tls = None
    if args.tls_ca or args.tls_cert or args.tls_key:
        if not (args.tls_ca and args.tls_cert and args.tls_key):
            raise SatexpError("--tls-ca, --tls-cert and --tls-key go together")
        tls = (args.tls_ca, args.tls_cert, args.tls_key)
    if args.workers is not None and args.workers < 1:
        raise SatexpError(f"--workers {args.workers}: expected >= 1")
    if args.trials is not None and args.trials < 1:
        raise SatexpError(f"--trials {args.trials}: expected >= 1")
    _load_experiment(args.experiment)  # OS and encoding errors as one line
    bar = _TuneProgress(not args.no_progress)
    sets = read_overrides_files(args.overrides or []) + list(args.set or [])
    try:
        res = tune(args.experiment, args.case or None, args.trials, args.objective,
                   _seed_list(args.train_seeds, "--train-seeds"), _seed_list(args.holdout_seeds, "--holdout-seeds"),
                   sets, args.sampler_seed, args.batch, args.engine, Path(args.runs_dir), args.executor,
                   args.workers, args.listen, tls, bar, holdout=not args.no_holdout)
    except KeyboardInterrupt:
        bar.close()
        print(f"tune {args.experiment}: INTERRUPTED; the same command resumes the study (finished trials are kept)")
        return EXIT_INTERRUPTED
    finally:
        bar.close()
    worst = EXIT_OK
    lines: list[str] = []
    for case, r in res.items():
        counts = ", ".join(f"{v} {k}" for k, v in sorted(r.statuses.items())) or "none new"
        print(f"tune {r.experiment} --case {case}: study {r.study_id}: {r.n_trials} trials ({r.done} run now: "
              f"{counts}; {r.skipped} already finished), {r.wall_s:.1f} s")
        if r.best_trial is None:
            print(f"  FAILED: every trial diverged or failed")
            worst = EXIT_FAILED
            continue
        print(f"  best trial {r.best_trial}: mean {r.objective} {_fmt(r.best_value)} on the training seeds; "
              + ", ".join(f"{k} = {_fmt(v)}" for k, v in r.best_params.items()))
        for ho in (r.holdout, r.baseline):
            if ho is not None:
                what = "tuned" if ho.label == "best" else "spec's own values"
                print(f"  hold-out ({what}): {r.objective} {_fmt(ho.mean)} [95% CI {_fmt(ho.ci95_lo)}, "
                      f"{_fmt(ho.ci95_hi)}]" + (f", {ho.n_bad} seeds diverged or failed" if ho.n_bad else ""))
        print(f"  overrides: {r.study_dir / OVERRIDES}")
        lines += r.overrides
    if lines:
        print("satexp run " + args.experiment + " " + " ".join(f"--set '{x}'" for x in lines))
    return worst


def cmd_floor(args: argparse.Namespace) -> int:
    """``satexp floor``: the optimal-control floor (CasADi + IPOPT) beside the controllers of a comparison."""
    from .optimize.floor import floor
    from .runs import parse_seed

    weights = None
    if args.weights:
        try:
            weights = [float(v) for v in args.weights.split(",")]
        except ValueError:
            raise SatexpError(f"--weights {args.weights!r}: expected comma-separated numbers, e.g. 1,1") from None
    _load_experiment(args.experiment)
    sets = read_overrides_files(args.overrides or []) + list(args.set or [])
    seed = parse_seed(args.seed) if args.seed is not None else None
    print(f"floor {args.experiment}: running the controllers, then IPOPT ...", file=sys.stderr)
    fr = floor(args.experiment, args.case or None, seed, sets, args.engine, weights, Path(args.runs_dir),
               record=not args.no_record, warm=not args.cold, tol=args.tol, max_iter=args.max_iter,
               verbose=args.verbose, argv=["satexp", *args.argv])
    s = fr.solution
    print(f"floor {fr.experiment} ({', '.join(fr.cases)}, seed {fr.seed}): {s.ipopt_status}, {s.iterations} "
          f"iterations, solve {s.solve_s:.1f} s (+ {s.build_s:.1f} s building) -> {fr.run_dir}")
    print(f"  floor e_rms {_fmt(s.e_rms)}  (J {_fmt(s.J)}; {'from IPOPT' if s.source == 'ipopt' else 'the warm start'}"
          f"{'' if s.exact else '; relaxed actuator: a lower bound'})")
    for c, d in fr.controllers.items():
        mark = "  <- warm start" if c == fr.best else ""
        print(f"  {c:<14} e_rms {_fmt(d['e_rms'])}  x{_fmt(d['ratio'])} the floor  [{d['status']}]{mark}")
    if s.status != "ok":
        print(f"satexp: error: floor {fr.experiment}: {s.message}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


def _optimize_parsers(sub: Any, fmt: Any) -> None:
    """The ``tune`` and ``floor`` sub-commands."""
    p = sub.add_parser("tune", help="tune each controller's gains on the same budget (Optuna)", formatter_class=fmt,
                       description="One Optuna study per case, over the search space of the spec's "
                                   "[tune.space.<case>]: the objective is a metric averaged over the training "
                                   "seeds, each trial a registry row under its study (RUNS_DIR/<study-id>/); "
                                   "the same command again resumes it. The best trial is re-evaluated on the "
                                   "hold-out seeds beside the spec's own values. docs/tuning.md.",
                       epilog="examples:\n"
                              "  satexp tune pendulum --case pd --trials 100\n"
                              "  satexp tune twolink --trials 50 --workers 2        # every case with a space\n"
                              "  satexp tune pendulum --case nn --objective e1_max --train-seeds 0:10\n"
                              "  satexp tune pendulum --case pd --executor dask://10.0.0.5:8786\n"
                              "  satexp run pendulum --case pd --overrides runs/tu-pendulum-pd-*/best.overrides\n\n"
                              "exit status: 0 ok, 1 every trial failed, 2 bad arguments, 130 interrupted.")
    p.add_argument("experiment", help="experiment name (see `satexp list`)")
    p.add_argument("--case", action="append", metavar="C", help="tune this case (repeatable; default: every "
                                                                   "case with a search space)")
    p.add_argument("--trials", type=int, metavar="N", help="trials per case (default: the spec's tune.trials)")
    p.add_argument("--objective", metavar="METRIC", help="metric to minimise, mean over the training seeds "
                                                         "(default: the spec's, else e_rms)")
    p.add_argument("--train-seeds", metavar="A:B", help="training seeds (default: the spec's, else 0:5)")
    p.add_argument("--holdout-seeds", metavar="A:B", help="hold-out seeds (default: the spec's, else 5:25)")
    p.add_argument("--no-holdout", action="store_true", help="skip the hold-out evaluation")
    p.add_argument("--sampler-seed", type=int, default=0, metavar="N", help="seed of the TPE sampler (default 0)")
    p.add_argument("--batch", type=int, default=4, metavar="N",
                   help="trials asked at once (default 4; part of the study's identity, not the worker count)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override before tuning (not searched)")
    p.add_argument("--overrides", action="append", metavar="FILE", help="--set lines from FILE")
    p.add_argument("--engine", default="c", choices=("c", "python"))
    _executor_args(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_tune)

    p = sub.add_parser("floor", help="the optimal-control floor of a comparison (CasADi + IPOPT)",
                       formatter_class=fmt,
                       description="The smallest sum of squared position errors any input inside the actuator "
                                   "limits achieves, in the simulator's own discretisation (zero-order hold, one "
                                   "RK4 step per sample), warm-started from the best controller. Stored as a run "
                                   "with the controllers and the case 'floor'. docs/tuning.md.",
                       epilog="examples:\n"
                              "  satexp floor pendulum                      # every case sharing the first's plant\n"
                              "  satexp floor twolink --case pd --case nn\n"
                              "  satexp floor flexible_sine --case pd_arm --case nn_arm\n"
                              "  satexp floor pendulum --overrides best.overrides --no-record\n\n"
                              "exit status: 0 ok, 1 IPOPT did not converge, 2 bad arguments.")
    p.add_argument("experiment", help="experiment name (see `satexp list`)")
    p.add_argument("--case", action="append", metavar="C", help="a controller compared (repeatable)")
    p.add_argument("--seed", metavar="N", help="seed of the controllers' runs (default: the spec's)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override (as satexp run)")
    p.add_argument("--overrides", action="append", metavar="FILE", help="--set lines from FILE")
    p.add_argument("--engine", default="c", choices=("c", "python"), help="engine of the controllers' runs")
    p.add_argument("--weights", metavar="W1,W2", help="weight of each joint's squared error (default 1)")
    p.add_argument("--cold", action="store_true", help="start IPOPT from zero input, not the best controller")
    p.add_argument("--tol", type=float, default=1e-9, help="IPOPT tol (default 1e-9)")
    p.add_argument("--max-iter", type=int, default=1000, help="IPOPT max_iter (default 1000)")
    p.add_argument("--verbose", action="store_true", help="IPOPT's iteration log")
    p.add_argument("--no-record", action="store_true", help="do not write the .rrd recording")
    _runs_dir_arg(p)
    p.set_defaults(func=cmd_floor)
ENV_READY_FILE = "SATEXP_READY_FILE"


def _signal_ready() -> None:
    """Create ``$SATEXP_READY_FILE`` (if set) once Ctrl-C and SIGTERM are satexp's to handle.

    For supervisors and tests that signal a run: before this point the interpreter is still starting
    (a SIGINT during Python's own site import is Python's "Fatal Python error", not satexp's).
    """
    import os

    path = os.environ.get(ENV_READY_FILE)
    if path:
        try:
            Path(path).write_text(f"{os.getpid()}\n", encoding="utf-8")
        except OSError as e:
            print(f"satexp: warning: ${ENV_READY_FILE}={path}: {e.strerror}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``satexp`` console script.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    try:
        import sqlite3

        from .runs.durable import os_error, terminate_as_interrupt
    except KeyboardInterrupt:  # pragma: no cover - timing-dependent: Ctrl-C during start-up
        print("satexp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    argv = list(sys.argv[1:] if argv is None else argv)
    terminate_as_interrupt()  # SIGTERM (timeout, job schedulers) takes Ctrl-C's path
    _signal_ready()
    args: Any = None
    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "command", None):
            build_parser().print_help()
            return EXIT_USAGE
        args.argv = argv
        return int(args.func(args))
    except SatexpError as e:
        print(f"satexp: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print("satexp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # pragma: no cover - `satexp runs | head`
        return EXIT_OK
    except (OSError, sqlite3.Error) as e:  # anything not caught closer to its path
        path = getattr(e, "filename", None) or getattr(args, "runs_dir", None) or "?"
        print(f"satexp: error: {os_error(path, e)}", file=sys.stderr)
        return EXIT_FAILED
    except (UnicodeDecodeError, ValueError, MemoryError, OverflowError) as e:
        print(f"satexp: error: {type(e).__name__}: {' '.join(str(e).split())}", file=sys.stderr)
        return EXIT_FAILED
    except SystemExit as e:  # --help, --version
        return e.code if isinstance(e.code, int) else EXIT_OK


def _script() -> int:  # pragma: no cover - the console script and `python -m satexp.cli`
    """Run :func:`main`, then ignore SIGINT/SIGTERM while the interpreter exits (no late traceback)."""
    import signal

    rc = main()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if rc == EXIT_INTERRUPTED:
        _exit_watchdog(rc)
    return rc


EXIT_GRACE_S = 10.0
"""How long an interrupted process may take to exit before :func:`_exit_watchdog` ends it."""


def _exit_watchdog(rc: int, grace_s: float = EXIT_GRACE_S) -> None:  # pragma: no cover - a last resort
    """The last resort of an interrupted process: ``os._exit(rc)`` if the interpreter has not exited ``grace_s`` later.

    Everything is recorded by then (rows, files, the message).  The interpreter's exit joins the
    threads of concurrent.futures, which an interrupted sweep leaves ended
    (:meth:`satexp.runs.sweep.LocalPool.abort`: a pool worker stopped in the middle of sending a result
    no longer leaves its manager thread waiting for the rest for ever); should an exit hook still
    wait on a stopped process, this daemon timer ends the process with the same status.
    """
    import os
    import threading

    def end() -> None:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)

    t = threading.Timer(grace_s, end)
    t.daemon = True
    t.start()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_script())
