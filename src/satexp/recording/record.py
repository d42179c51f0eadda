"""Write one run (all its cases) as one Rerun recording, and open it.

Layout of the recording (rerun-sdk 0.41; details in :mod:`satexp.recording.blueprint`):

* application id ``satexp``, recording id = run id, recording name
  ``"<experiment> · <run id>"``;
* timeline ``sim_time`` (a duration timeline: simulated time, stored as
  integer nanoseconds, ``round(t * 1e9)``);
* one entity per signal, ``/<case>/<block>/<entity>`` (the address of
  :func:`satexp.core.signals.catalogue`: ``/nn/tracking/e``,
  ``/pd/actuator/tau``), holding :class:`rerun.Scalars` (float64, bit-exact)
  sent column-wise with ``rr.send_columns`` (never row by row), in chunks of
  :data:`CHUNK_ROWS` samples; a vector signal is one entity whose rows are
  batches of its components, named (with units) by a static
  :class:`rerun.SeriesLines` (``names=["nn: e1 [rad]", ...]``);
* ``/<case>/actuator/limits``: the constant saturation limits tau_max, tau_min
  (:class:`rerun.Scalars`, two samples, first and last time: a straight line);
* ``/summary``: a markdown :class:`rerun.TextDocument` (the caller's text plus
  generated tables of the run, the cases and the metrics);
* recording properties (``RecordingStream.send_property``): group
  ``satexp`` (run id, experiment, cases and every scalar property given, e.g.
  seed and git commit; non-scalar ones as JSON), one group per dict-valued
  property (e.g. ``metrics``, flattened to dotted keys) and ``case.<case>``:
  ``params`` (the case's resolved :class:`~satexp.core.params.Params` as JSON),
  ``status``, ``message``, ``engine``, ``samples`` and ``layout`` (signal ->
  address, labels, unit, as JSON);
* the default blueprint of :mod:`satexp.recording.blueprint` (one view per figure).

Nothing else in satexp imports this module (nor rerun) unless a run records.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import socket
import subprocess
import sys
import urllib.parse
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Self

import numpy as np
import pyarrow as pa  # type: ignore[import-untyped]
import rerun as rr

from ..core.params import Params
from ..core.result import SimResult
from ..core.signals import SignalInfo, catalogue
from ..experiments.figures import Figure
from . import blueprint as bp
from .graph import diagrams_tab, send_graph

APPLICATION_ID = "satexp"

_CASE_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


class RecordingError(ValueError):
    """The run cannot be recorded (bad input) or the viewer cannot be started."""


# ---------------------------------------------------------------- helpers
class _ArrowBatch:
    """An arrow array presented as a Rerun component batch."""

    def __init__(self, array: pa.Array) -> None:
        self._array = array

    def as_arrow_array(self) -> pa.Array:
        return self._array


def time_ns(t: np.ndarray) -> np.ndarray:
    """``sim_time`` values of sample times ``t`` [s]: ``round(t * 1e9)`` as int64 ns.

    (``rr.TimeColumn(duration=<float seconds>)`` truncates instead of rounding,
    so ``0.003 s`` would become 2 999 999 ns; this rounds.)
    """
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _check_case(case: str, p: Params, res: SimResult) -> list[SignalInfo]:
    """Validate one case; return the signals to record (catalogue + any extras)."""
    if not isinstance(case, str) or not _CASE_RE.match(case):
        raise RecordingError(
            f"case name {case!r} cannot be an entity path part (use letters, digits, '_', '-', '.')"
        )
    t = np.asarray(res.t)
    if t.ndim != 1:
        raise RecordingError(f"case {case!r}: t has shape {t.shape}, expected (n,)")
    n = t.shape[0]
    if n >= 2 and np.any(np.diff(time_ns(t)) <= 0):
        raise RecordingError(f"case {case!r}: sample times are not increasing at 1 ns resolution")
    infos = list(catalogue(p))
    missing = [s.name for s in infos if s.name not in res.signals]
    if missing:
        raise RecordingError(f"case {case!r}: result lacks signal(s) {', '.join(missing)}")
    known = {s.name for s in infos}
    for name in res.signals:
        if name not in known:  # record it anyway, nothing is dropped
            a = np.asarray(res.signals[name])
            w = 1 if a.ndim == 1 else int(np.prod(a.shape[1:]))
            labels = (name,) if w == 1 else tuple(f"{name}[{i}]" for i in range(w))
            field = re.sub(r"\W", "_", name)
            infos.append(SignalInfo(name, "other", field, labels, "1", "signal not in the catalogue"))
    seen: set[tuple[str, str]] = set()
    for s in infos:
        if (s.block, s.entity) in seen:
            raise RecordingError(f"case {case!r}: two signals at /{case}/{s.block}/{s.entity}")
        seen.add((s.block, s.entity))
        a = np.asarray(res.signals[s.name])
        want = (n,) if s.width == 1 else (n, s.width)
        ok = a.shape == want or (s.width == 1 and a.shape == (n, 1))
        if not ok:
            raise RecordingError(f"case {case!r}: signal {s.name!r} has shape {a.shape}, expected {want}")
    return infos


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict -> dotted keys with scalar (or JSON string) leaves."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = _scalar_or_json(v)
    return out


def _scalar_or_json(v: Any) -> Any:
    if isinstance(v, (bool, int, float, str)):
        return v
    if isinstance(v, np.generic):
        return v.item()
    if v is None:
        return "null"
    return json.dumps(_jsonable(v), sort_keys=True)


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Mapping):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (bool, int, float, str)) or v is None:
        return v
    return str(v)


def _send_group(rec: rr.RecordingStream, name: str, fields: Mapping[str, Any]) -> None:
    """One recording property group, every field typed explicitly.

    (``rr.AnyValues`` caches each field's arrow type per process and drops a
    later value of another type, e.g. a seed that is ``3`` in one run and
    ``"appendix"`` in the next; explicit arrays avoid that.)
    """
    batches = []
    for key, v in fields.items():
        v = _scalar_or_json(v)
        if isinstance(v, bool):
            arr = pa.array([v], type=pa.bool_())
        elif isinstance(v, int) and -(2**63) <= v < 2**63:
            arr = pa.array([v], type=pa.int64())
        elif isinstance(v, float):
            arr = pa.array([v], type=pa.float64())
        else:
            arr = pa.array([str(v)], type=pa.string())
        batches.append(rr.DescribedComponentBatch(_ArrowBatch(arr), rr.ComponentDescriptor(str(key))))
    if batches:
        rec.send_property(name, batches)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if math.isnan(v) or math.isinf(v):
            return str(v)
        return f"{v:.6g}"
    s = str(v)
    return s.replace("|", "\\|").replace("\n", " ")


def summary_markdown(
    run_id: str,
    experiment: str,
    cases: Mapping[str, tuple[Params, SimResult]],
    figures: Sequence[Figure],
    properties: Mapping[str, Any],
    summary_md: str,
    skipped: Sequence[Figure] = (),
) -> str:
    """The markdown of the summary panel: the caller's text plus generated tables.

    Parameters
    ----------
    run_id, experiment : str
    cases : mapping of str to (Params, SimResult)
    figures : sequence of Figure
    properties : mapping
        As given to :func:`record_run`; scalar entries go in the run table, a
        ``metrics`` mapping ``{case: {metric: value}}`` becomes a metric x case
        table (any other mapping a key/value table).
    summary_md : str
    skipped : sequence of Figure
        Figures left out because a case of theirs is missing.

    Returns
    -------
    str
    """
    if summary_md.strip():
        lines = [summary_md.strip(), ""]
    else:
        lines = [f"# {experiment}", "", f"Run `{run_id}`", ""]
    lines += ["## Run", "", "| property | value |", "|---|---|"]
    for k, v in properties.items():
        if not isinstance(v, Mapping):
            val = _scalar_or_json(v)
            if isinstance(val, str) and len(val) > 80:
                val = val[:77] + "..."
            lines.append(f"| {_fmt(k)} | {_fmt(val)} |")
    lines += ["", "## Cases", "", "| case | plant | NN | samples | t_end [s] | engine | status |", "|---|---|---|---|---|---|---|"]
    for case, (p, res) in cases.items():
        nn = "+".join(x for x, on in (("NN", p.nn.on), ("NN_F", p.nnf.on and p.nfast > 0)) if on) or "off"
        t_end = float(res.t[-1]) if res.n else float("nan")
        status = res.status + (f": {res.message}" if res.message else "")
        lines.append(f"| {case} | {p.plant} | {nn} | {res.n} | {t_end:g} | {res.engine} | {_fmt(status)} |")
    for k, v in properties.items():
        if not isinstance(v, Mapping):
            continue
        lines += ["", f"## {k}", ""]
        if v and all(isinstance(x, Mapping) for x in v.values()):
            cols = list(v)
            rows: list[str] = []
            for c in cols:
                rows += [r for r in _flatten(v[c]) if r not in rows]
            lines += ["| " + " | ".join([k] + cols) + " |", "|" + "---|" * (len(cols) + 1)]
            for r in rows:
                cells = [_fmt(_flatten(v[c]).get(r, "")) for c in cols]
                lines.append("| " + " | ".join([_fmt(r)] + cells) + " |")
        else:
            lines += ["| key | value |", "|---|---|"]
            for r, x in _flatten(v).items():
                lines.append(f"| {_fmt(r)} | {_fmt(x)} |")
    if figures:
        lines += ["", "## Figures", ""]
        for f in figures:
            lines.append(f"* **{f.title}**: {', '.join(f.signals)} of {', '.join(f.cases)}")
    if skipped:
        lines += ["", "Not drawn (a case is missing from this run):", ""]
        lines += [f"* {f.title} (cases {', '.join(f.cases)})" for f in skipped]
    lines += [
        "",
        "## Reading this recording",
        "",
        ("* One entity per signal, `/<case>/<block>/<signal>` (`/nn/tracking/e`, "
         "`/pd/actuator/tau`, `/nn/nn/weights`): Rerun `Scalars`, float64 as computed; "
         "a vector signal is one entity with one series per component."),
        "* Time axis `sim_time` = simulated time [s].",
        ("* Legend entries read `<case>: <component> [unit]`; grey lines are the "
         "actuator limits tau_max / tau_min; black/grey lines are desired trajectories."),
        "* Tabs *Signals: <case>* show every recorded signal of a case.",
    ]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- recording
def _layout(case: str, p: Params, infos: list[SignalInfo]) -> bp.CaseLayout:
    nn_blocks = tuple(b for b, on in (("nn", p.nn.on), ("fast_nn", p.nnf.on and p.nfast > 0)) if on)
    return bp.CaseLayout(case, infos, (float(p.actuator.tau_max), float(p.actuator.tau_min)), nn_blocks)


def _drawable(figures: Sequence[Figure], cases: Sequence[str]) -> tuple[list[Figure], list[Figure]]:
    """Figures whose cases are all in the run, and the others (e.g. an interrupted run)."""
    ok = [f for f in figures if all(c in cases for c in f.cases)]
    return ok, [f for f in figures if f not in ok]


class RunRecorder:
    """Incremental writer of one run's recording: open, add each case, finish.

    :func:`record_run` is ``RunRecorder`` + every case + :meth:`finish`.  Used
    directly, a caller can hand each case over as soon as it is computed:
    Rerun encodes and compresses a case on its own threads while the next one
    is computed (the C engine releases the GIL), so little of the recording
    is left for the end.

    Parameters
    ----------
    path : Path
        Output file (written as ``<path>.part``, renamed by :meth:`finish`).
    run_id, experiment : str
    figures : sequence of Figure
        The experiment's figures; those naming a case that was never added
        are left out (and listed in the summary).
    params : mapping of str to Params, optional
        The cases to come: their figures are checked against the catalogue
        now, before anything is written.

    Raises
    ------
    RecordingError
        A figure names an unknown signal, or rerun logging is disabled.

    Examples
    --------
    >>> with RunRecorder(path, run_id, "pendulum", figures) as rec:   # doctest: +SKIP
    ...     for case, p in cases.items():
    ...         rec.add_case(case, p, simulate(p, ...))
    ...     rec.finish(properties, summary_md)
    """

    def __init__(
        self,
        path: Path,
        run_id: str,
        experiment: str,
        figures: Sequence[Figure],
        params: Mapping[str, Params] | None = None,
    ) -> None:
        self.path = Path(path)
        self.run_id = run_id
        self.experiment = experiment
        self.figures = list(figures)
        self.cases: dict[str, tuple[Params, SimResult]] = {}
        self._infos: dict[str, list[SignalInfo]] = {}
        self._layouts: dict[str, bp.CaseLayout] = {}
        self._done = False
        if params:
            pre = {c: _layout(c, p, list(catalogue(p))) for c, p in params.items()}
            try:
                bp.validate_figures(_drawable(self.figures, list(pre))[0], pre)
            except bp.BlueprintError as exc:
                raise RecordingError(str(exc)) from None
        self._tmp = self.path.with_name(self.path.name + ".part")
        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=run_id)
        if not rr.is_enabled(self._rec):
            raise RecordingError("rerun logging is disabled (is RERUN=off set?); cannot write a recording")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.live_urls = list(_LIVE_URLS)
        if self.live_urls:  # the file and, as it is written, every live viewer
            self._rec.set_sinks(rr.FileSink(self._tmp), *[rr.GrpcSink(u) for u in self.live_urls])
        else:
            self._rec.save(self._tmp)

    def add_case(self, case: str, p: Params, res: SimResult) -> None:
        """Send every signal of one case (column-wise; encoding continues in the background).

        Raises
        ------
        RecordingError
            Bad case name, a signal missing or of the wrong shape, a case added twice.
        """
        if self._done:
            raise RecordingError(f"recording {self.path.name} is already finished")
        if case in self.cases:
            raise RecordingError(f"case {case!r} added twice")
        infos = _check_case(case, p, res)
        self.cases[case] = (p, res)
        self._infos[case] = infos
        self._layouts[case] = _layout(case, p, infos)
        _send_case(self._rec, case, infos, res, len(self.cases) - 1)
        _send_limits(self._rec, case, self._layouts[case].limits, time_ns(res.t))
        send_graph(self._rec, case, p)  # the loop diagram of the case's blocks (recording/graph.py)

    def finish(self, properties: Mapping[str, Any], summary_md: str) -> None:
        """Properties, summary panel and blueprint; flush, close, rename into place.

        Raises
        ------
        RecordingError
            No case was added, or a figure names an unknown signal (the
            partial file is removed).
        """
        if self._done:
            raise RecordingError(f"recording {self.path.name} is already finished")
        try:
            if not self.cases:
                raise RecordingError("nothing to record: the run has no cases")
            figures, skipped = _drawable(self.figures, list(self.cases))
            try:
                blueprint = bp.build_blueprint(self.experiment, self._layouts, figures,
                                               first=diagrams_tab(self._layouts))
            except bp.BlueprintError as exc:
                raise RecordingError(str(exc)) from None
            rec = self._rec
            rec.send_recording_name(f"{self.experiment} · {self.run_id}")
            _send_properties(rec, self.run_id, self.experiment, self.cases, properties, self._infos)
            md = summary_markdown(self.run_id, self.experiment, self.cases, figures, properties, summary_md,
                                  skipped=skipped)
            rec.log(bp.SUMMARY_PATH, rr.TextDocument(md, media_type=rr.MediaType.MARKDOWN), static=True)
            rec.send_blueprint(blueprint, make_active=True, make_default=True)
            rec.flush()
        except BaseException:
            self.abort()
            raise
        rec.disconnect()
        self._done = True
        os.replace(self._tmp, self.path)

    def abort(self) -> None:
        """Close the stream and remove the partial file."""
        if self._done:
            return
        self._done = True
        try:
            self._rec.disconnect()
        finally:
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is not None or not self._done:
            self.abort()


def record_run(
    path: Path,
    run_id: str,
    experiment: str,
    cases: dict[str, tuple[Params, SimResult]],
    figures: list[Figure],
    properties: dict[str, Any],
    summary_md: str,
) -> None:
    """Write one run, all its cases, as one ``.rrd`` recording.

    Everything is checked before the file is created; it is written as
    ``<path>.part`` and renamed when complete.

    Parameters
    ----------
    path : Path
        Output file.
    run_id : str
        Recording id.
    experiment : str
        Experiment name.
    cases : dict of str to (Params, SimResult)
        Every case of the run, in order.
    figures : list of Figure
        The experiment's figures (one blueprint view each); a figure naming a
        case that is not in ``cases`` (an interrupted run) is left out and
        listed in the summary.
    properties : dict
        Recording properties: the resolved spec, seed, git commit, metrics...
        Scalars go in property group ``satexp``; each mapping gets a group of
        its own (flattened); other values are stored as JSON.
    summary_md : str
        Markdown shown at the top of the summary panel.

    Raises
    ------
    RecordingError
        If a case or figure does not fit (unknown signal, wrong shape, bad
        case name) or rerun logging is disabled.
    """
    if not cases:
        raise RecordingError("nothing to record: the run has no cases")
    layouts = {case: _layout(case, p, _check_case(case, p, res)) for case, (p, res) in cases.items()}
    try:
        bp.validate_figures(_drawable(figures, list(cases))[0], layouts)
    except bp.BlueprintError as exc:
        raise RecordingError(str(exc)) from None
    with RunRecorder(path, run_id, experiment, figures) as rec:
        for case, (p, res) in cases.items():
            rec.add_case(case, p, res)
        rec.finish(properties, summary_md)


def comparison_label(text: str) -> str:
    """A run label usable as the first entity-path part (``seed 3`` -> ``seed_3``)."""
    out = re.sub(r"[^A-Za-z0-9_.\-]", "_", text).strip(".") or "run"
    return out if _CASE_RE.match(out) else f"r{out}"


def record_comparison(
    path: Path,
    experiment: str,
    runs: Sequence[tuple[str, Mapping[str, tuple[Params, SimResult]]]],
    figures: Sequence[Figure],
    summary_md: str = "",
    recording_id: str | None = None,
) -> None:
    """Several runs of one experiment overlaid in one recording, with the experiment's blueprint.

    Each run's signals are recorded again under its label,
    ``/<label>/<case>/<block>/<signal>``, into one recording (one file, one
    viewer window); every figure view overlays the figure's cases of every
    run, each run/case in its own colour family, legends ``"<label>/<case>: ..."``.

    Parameters
    ----------
    path : Path
        Output file (written as ``<path>.part``, then renamed).
    experiment : str
        The experiment the runs share (names the figures tab).
    runs : sequence of (label, cases)
        ``cases`` as for :func:`record_run`; labels must be distinct path parts
        (see :func:`comparison_label`).
    figures : sequence of Figure
        The experiment's figures; a figure's case missing from a run is left
        out for that run.
    summary_md : str
        Markdown at the top of the summary panel.
    recording_id : str, optional
        Default: ``compare-<label>-<label>...``.

    Raises
    ------
    RecordingError
        Fewer than one run, duplicate or bad labels, or bad cases.
    """
    if not runs:
        raise RecordingError("nothing to compare: no runs")
    labels = [lab for lab, _ in runs]
    if len(set(labels)) != len(labels):
        raise RecordingError(f"run labels must differ (got {', '.join(labels)})")
    checked: list[tuple[str, str, Params, SimResult, list[SignalInfo]]] = []
    for label, cases in runs:
        if not _CASE_RE.match(label):
            raise RecordingError(f"run label {label!r} cannot be an entity path part")
        for case, (p, res) in cases.items():
            checked.append((label, case, p, res, _check_case(case, p, res)))
    if not checked:
        raise RecordingError("nothing to compare: the runs have no cases")
    layouts = {f"{lab}/{case}": _layout(f"{lab}/{case}", p, infos) for lab, case, p, _, infos in checked}
    figs = []
    for f in figures:
        keys = [f"{lab}/{c}" for lab in labels for c in f.cases if f"{lab}/{c}" in layouts]
        if keys:
            figs.append(Figure(f.id, f"{f.title} [{' vs '.join(labels)}]", keys, list(f.signals),
                               list(f.components), f.limits))
    try:
        blueprint = bp.build_blueprint(f"{experiment}: {' vs '.join(labels)}", layouts, figs,
                                       first=diagrams_tab(layouts))
    except bp.BlueprintError as exc:
        raise RecordingError(str(exc)) from None
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    rid = recording_id or "compare-" + "-".join(labels)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=rid)
    if not rr.is_enabled(rec):
        raise RecordingError("rerun logging is disabled (is RERUN=off set?); cannot write a recording")
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.save(tmp)
    try:
        for i, (lab, case, p, res, infos) in enumerate(checked):
            key = f"{lab}/{case}"
            _send_case(rec, key, infos, res, i)
            send_graph(rec, key, p)
            _send_limits(rec, key, layouts[key].limits, time_ns(res.t))
        rec.send_recording_name(f"{experiment} · {' vs '.join(labels)}")
        _send_group(rec, "satexp", {"experiment": experiment, "comparison": ",".join(labels),
                                    "cases": ",".join(layouts)})
        lines = [summary_md.strip() or f"# {experiment}: {' vs '.join(labels)}", "",
                 "Runs overlaid: each run's signals are under `/<label>/<case>/<block>/<signal>`.", "",
                 "| label / case | samples | status |", "|---|---|---|"]
        lines += [f"| {lab}/{case} | {res.n} | {_fmt(res.status)} |" for lab, case, _, res, _ in checked]
        rec.log(bp.SUMMARY_PATH, rr.TextDocument("\n".join(lines) + "\n", media_type=rr.MediaType.MARKDOWN),
                static=True)
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
        rec.flush()
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    rec.disconnect()
    os.replace(tmp, path)


CHUNK_ROWS = 32768
"""Samples per chunk of a signal entity.  Every chunk carries its own schema
and manifest entry (a few kB), so with one entity per signal the chunks are
large: one per signal and case for every experiment of the text (<= 20 001
samples); a longer run is split."""


_SCALARS = rr.ComponentDescriptor("Scalars:scalars", archetype="rerun.archetypes.Scalars",
                                  component_type="rerun.components.Scalar")


def _scalars_column(values: np.ndarray) -> rr.ComponentColumn:
    """An ``(n, w)`` float64 array as the ``Scalars:scalars`` column, one batch of ``w`` per row.

    Built straight from the numpy buffer (no copy for C-contiguous float64
    input), as ``rr.Scalars.columns(scalars=values)`` would, without its
    per-call conversion cost.
    """
    n, w = values.shape
    flat = pa.array(np.ascontiguousarray(values, dtype=np.float64).reshape(-1))
    return rr.ComponentColumn(_SCALARS, _ArrowBatch(flat), offsets=np.arange(0, (n + 1) * w, w, dtype=np.int32))


def _send_case(rec: rr.RecordingStream, case: str, infos: Sequence[SignalInfo], res: SimResult,
               case_index: int) -> None:
    """Every signal of one case: one entity each, column-wise, :data:`CHUNK_ROWS` samples per chunk."""
    ns = time_ns(res.t)
    n = ns.size
    if n == 0:
        return
    times = ns.view("timedelta64[ns]")
    for s in infos:
        path = bp.signal_path(case, s)
        vals = np.asarray(res.signals[s.name]).reshape(n, s.width)
        rec.log(path, rr.SeriesLines(names=bp.series_names(case, s),
                                     colors=bp.rgb_array(bp.default_colors(case_index, s)),
                                     widths=[bp.SIGNAL_WIDTH] * s.width,
                                     aggregation_policy=bp.AGGREGATION), static=True)
        for a in range(0, n, CHUNK_ROWS):
            b = min(a + CHUNK_ROWS, n)
            rr.send_columns(
                path,
                indexes=[rr.TimeColumn(bp.TIMELINE, duration=times[a:b])],
                columns=[_scalars_column(vals[a:b])],
                recording=rec,
                strict=True,
            )


def layout_entry(case: str, info: SignalInfo) -> dict[str, Any]:
    """Where a signal lives in the recording (an entry of property ``case.<case>`` ``layout``)."""
    return {
        "path": bp.signal_path(case, info),
        "component": "Scalars:scalars",
        "series": bp.series_names(case, info),
        "labels": list(info.labels),
        "unit": info.unit,
        "doc": info.doc,
    }


def _send_limits(rec: rr.RecordingStream, case: str, limits: tuple[float, float], ns: np.ndarray) -> None:
    """Constant tau_max / tau_min over the case's time span (two samples)."""
    if ns.size == 0:
        return
    span = np.array([ns[0], ns[-1]] if ns.size > 1 else [ns[0]], dtype=np.int64)
    vals = np.tile(np.array(limits, dtype=np.float64), (span.size, 1))
    path = bp.limits_path(case)
    rr.send_columns(
        path,
        indexes=[rr.TimeColumn(bp.TIMELINE, duration=span.view("timedelta64[ns]"))],
        columns=rr.Scalars.columns(scalars=vals),
        recording=rec,
        strict=True,
    )
    rec.log(
        path,
        rr.SeriesLines(
            names=bp.limit_series_names(limits),
            colors=bp.rgb_array([bp.LIMIT_COLOR, bp.LIMIT_COLOR]),
            widths=[bp.LIMIT_WIDTH, bp.LIMIT_WIDTH],
        ),
        static=True,
    )


def _send_properties(
    rec: rr.RecordingStream,
    run_id: str,
    experiment: str,
    cases: Mapping[str, tuple[Params, SimResult]],
    properties: Mapping[str, Any],
    infos_of: Mapping[str, Sequence[SignalInfo]],
) -> None:
    main: dict[str, Any] = {"run_id": run_id, "experiment": experiment, "cases": ",".join(cases)}
    for k, v in properties.items():
        if isinstance(v, Mapping):
            _send_group(rec, str(k), _flatten(v))
        else:
            main[str(k)] = _scalar_or_json(v)
    _send_group(rec, "satexp", main)
    for case, (p, res) in cases.items():
        _send_group(rec, f"case.{case}", {
            "params": json.dumps(_jsonable(p.to_dict()), sort_keys=True),
            "status": res.status, "message": res.message, "engine": res.engine, "samples": res.n,
            "layout": json.dumps({s.name: layout_entry(case, s) for s in infos_of[case]}),
        })


# ---------------------------------------------------------------- live viewers
VIEWER_PORT = 9876
"""gRPC port of the viewer ``--spawn`` starts (or reuses): Rerun's default."""

_LIVE_URLS: list[str] = []


def grpc_url(port: int, host: str = "127.0.0.1") -> str:
    """The gRPC proxy URL of a viewer: ``rerun+http://<host>:<port>/proxy``."""
    return f"rerun+http://{host}:{port}/proxy"


def check_url(url: str, timeout: float = 2.0) -> str:
    """Check that a viewer URL is well formed and something listens there.

    Parameters
    ----------
    url : str
        ``rerun+http://host:port/proxy`` (also ``rerun://``, ``rerun+https://``),
        or a bare port number (``9876`` -> the viewer on 127.0.0.1).
    timeout : float
        Seconds to wait for the TCP connection.

    Returns
    -------
    str
        The URL, normalised.

    Raises
    ------
    RecordingError
        Malformed URL, or nothing accepts connections there (Rerun would
        otherwise retry for several seconds and drop the data).
    """
    if url.isdigit():
        url = grpc_url(int(url))
    u = urllib.parse.urlparse(url)
    if u.scheme not in ("rerun", "rerun+http", "rerun+https") or not u.hostname or u.path != "/proxy":
        raise RecordingError(f"bad viewer URL {url!r}: expected rerun+http://HOST:PORT/proxy (or a port number)")
    try:
        port = u.port or (443 if u.scheme == "rerun+https" else VIEWER_PORT)
    except ValueError:
        raise RecordingError(f"bad viewer URL {url!r}: the port is not a number") from None
    try:
        with socket.create_connection((u.hostname, port), timeout=timeout):
            pass
    except OSError as exc:
        raise RecordingError(f"no Rerun viewer at {url} ({exc.strerror or exc}); start one with `rerun` "
                             "or use --spawn") from None
    return url


@contextlib.contextmanager
def live(urls: Sequence[str]) -> Iterator[list[str]]:
    """Inside the block, every recording written is also streamed to these viewers.

    Each :class:`RunRecorder` opened in the block sends to its ``.rrd`` file
    and to a :class:`rerun.GrpcSink` per URL, so a viewer shows the cases as
    they are written.

    Parameters
    ----------
    urls : sequence of str
        gRPC URLs (``rerun+http://127.0.0.1:9876/proxy``), checked by :func:`check_url`.

    Yields
    ------
    list of str
        The checked URLs.

    Raises
    ------
    RecordingError
        A URL is malformed or unreachable.
    """
    checked = [check_url(u) for u in urls]
    saved = list(_LIVE_URLS)
    _LIVE_URLS[:] = list(dict.fromkeys(saved + checked))
    try:
        yield checked
    finally:
        _LIVE_URLS[:] = saved


def viewer_binary() -> str:
    """The viewer executable rerun-sdk ships (``rerun_cli/rerun``), else ``rerun`` on the PATH.

    The binary itself, not the Python wrapper script: the process started is the viewer (its PID is the one that
    listens, and the one to stop).
    """
    try:
        import rerun_cli  # type: ignore[import-untyped]

        exe = Path(rerun_cli.__file__).with_name("rerun")
        if exe.is_file() and os.access(exe, os.X_OK):
            return str(exe)
    except ImportError:  # pragma: no cover - rerun-sdk without its CLI wheel
        pass
    found = shutil.which("rerun")
    if not found:
        raise RecordingError("the rerun viewer is not installed (pip install rerun-sdk==0.41.0)")
    return found


def has_display() -> bool:
    """Whether a native viewer window can open (on Linux: ``$DISPLAY`` or a Wayland display is set)."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(k) for k in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


SPAWNED: list[subprocess.Popen[bytes]] = []
"""The viewer processes :func:`spawn_viewer` started (they outlive satexp, as ``rr.spawn``'s do)."""

_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def _last_line(log: Any) -> str:
    """The last meaningful line of a viewer's captured output, without colour codes."""
    log.seek(0)
    lines = [_ANSI.sub("", x).strip() for x in log.read().decode("utf-8", "replace").splitlines()]
    lines = [x for x in lines if x and not x.startswith(("Troubleshooting", "Report bugs", "stack backtrace"))]
    return lines[-1][:300] if lines else "no output"


def _free_local_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def spawn_viewer(port: int | None = None, bind: str = "127.0.0.1") -> str:
    """Start a Rerun viewer listening on ``bind:port`` (or reuse the one already there).

    The viewer binary of rerun-sdk is started as its own process (detached: it outlives this one), bound to
    ``bind`` (loopback unless asked: ``rr.spawn`` has no bind address, and its gRPC server would listen on
    0.0.0.0), with its output captured (no Rust logs on the terminal).  With a display it is the native
    viewer; on a machine without one (no ``$DISPLAY``/Wayland) it is Rerun's gRPC server with the web viewer
    (``--serve-web``), also on 127.0.0.1, and its address is printed.

    Parameters
    ----------
    port : int, optional
        Default ``$SATEXP_VIEWER_PORT``, else :data:`VIEWER_PORT`.
    bind : str
        Address its gRPC server (and the web viewer) listen on (default loopback only).

    Returns
    -------
    str
        Its gRPC URL, for :func:`live`.

    Raises
    ------
    RecordingError
        The viewer cannot be started (one line: its last message).
    """
    import tempfile
    import time

    if port is None:
        env_port = os.environ.get("SATEXP_VIEWER_PORT", "").strip()
        if env_port and not (env_port.isdigit() and 0 < int(env_port) < 65536):
            raise RecordingError(f"$SATEXP_VIEWER_PORT={env_port!r}: expected a port number 1..65535")
        port = int(env_port) if env_port else VIEWER_PORT
    url = grpc_url(port)
    try:
        return check_url(url, timeout=0.2)  # one is there already: reuse it
    except RecordingError:
        pass
    cmd = [viewer_binary(), "--port", str(port), "--bind", bind, "--hide-welcome-screen"]
    web = None
    if not has_display():
        web = _free_local_port()
        cmd += ["--serve-web", "--web-viewer-port", str(web)]
    env = dict(os.environ, RERUN_ANALYTICS="off")
    log = tempfile.TemporaryFile()
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=log, env=env,
                                start_new_session=True)
    except OSError as exc:
        raise RecordingError(f"cannot start the Rerun viewer ({' '.join(cmd[:1])}): {exc.strerror or exc}") from None
    SPAWNED.append(proc)
    for _ in range(100):  # it takes a moment to listen
        if proc.poll() is not None:
            raise RecordingError(f"the Rerun viewer exited at start (status {proc.returncode}: {_last_line(log)}); "
                                 "use --connect URL, or `satexp view RUN --web` afterwards")
        try:
            check_url(url, timeout=0.2)
            break
        except RecordingError:
            time.sleep(0.1)
    else:
        raise RecordingError(f"the Rerun viewer did not start listening on port {port} ({_last_line(log)})")
    if web is not None:
        q = urllib.parse.quote(url, safe="")
        print(f"no display: the Rerun web viewer is at http://127.0.0.1:{web}/?url={q} (pid {proc.pid})",
              file=sys.stderr)
    return url


# ---------------------------------------------------------------- viewer
def viewer_command(path: Path | None, web: bool = False, bind: str = "127.0.0.1") -> list[str]:
    """The command line that opens ``path`` in the Rerun viewer.

    Parameters
    ----------
    path : Path or None
        A ``.rrd`` file (``None``: an empty viewer, for live streams).
    web : bool
        Serve the web viewer (and open a browser) instead of the native viewer.
    bind : str
        Address the viewer's servers listen on: loopback unless asked
        (the native viewer's gRPC server defaults to 0.0.0.0 otherwise).

    Returns
    -------
    list of str
    """
    exe = shutil.which("rerun")
    cmd = [exe] if exe else [sys.executable, "-m", "rerun"]
    if web:
        cmd += ["--web-viewer"]
    cmd += ["--bind", bind]
    return cmd + ([] if path is None else [str(path)])


def view(path: Path, web: bool = False, bind: str = "127.0.0.1") -> None:
    """Open a recording in the native Rerun viewer, or with ``web=True`` in a browser.

    Blocks until the viewer exits (for the web viewer: until interrupted).

    Parameters
    ----------
    path : Path
        A ``.rrd`` file.
    web : bool
        Serve the web viewer instead of opening the native one.
    bind : str
        Address the viewer listens on (default 127.0.0.1).

    Raises
    ------
    RecordingError
        If the file does not exist or the viewer cannot be started.
    """
    import tempfile

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"no recording at {path}")
    if not web and not has_display():
        raise RecordingError(f"no display for the native viewer ($DISPLAY and $WAYLAND_DISPLAY are unset): "
                             f"use --web (serves the web viewer on {bind}), or --save FILE and open {path.name} "
                             "where there is a display")
    cmd = viewer_command(path, web=web, bind=bind)
    env = dict(os.environ)
    env.setdefault("RERUN_ANALYTICS", "off")
    with tempfile.TemporaryFile() as log:
        try:  # the native viewer's Rust logs go to a file; its last line is the message if it fails
            subprocess.run(cmd, check=True, env=env, stdout=None if web else log, stderr=None if web else log)
        except FileNotFoundError:
            raise RecordingError("the rerun viewer is not installed (pip install rerun-sdk==0.41.0)") from None
        except subprocess.CalledProcessError as exc:
            raise RecordingError(f"the rerun viewer exited with status {exc.returncode}"
                                 + ("" if web else f" ({_last_line(log)}); try --web or --save FILE")) from None
        except KeyboardInterrupt:
            pass
