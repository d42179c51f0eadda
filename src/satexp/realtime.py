"""The 1 kHz real-time loop (``satexp rt``): build, run and record ``examples/realtime/sx_rt.c``.

Ch. 5 presents the compensator as a block "suitable for real-time
compensator implementation".  ``sx_rt`` runs one case's loop (controller +
plant model, the C core's ``sx_sim_output``/``sx_sim_advance``) at a fixed
period with ``clock_nanosleep(TIMER_ABSTIME)`` and measures every step's
compute time and every wake-up's lateness.  This module

* writes the case file the program reads (:func:`write_case`: the resolved
  ``sx_params`` bytes, the seeded first layers, the reference rows);
* compiles the program with the core on the spot (:func:`build_rt`), or uses
  the one ``make realtime`` built;
* runs it (:func:`run_rt`) and records the timing histogram to Rerun
  (:func:`record_rt`).

docs/realtime.md says what the figures mean on a shared, non-real-time kernel.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SatexpError
from .fmu.generate import Case, PKG, c_sources, case_inputs, compiler, core_flags

RT_SOURCE_NAMES = ("examples/realtime/sx_rt.c",)


def rt_source() -> Path:
    """``sx_rt.c``: the checkout's ``examples/realtime/``, else the wheel's ``satexp/_csrc/realtime/``.

    Raises
    ------
    SatexpError
        Not found.
    """
    for p in (PKG.parents[1] / "examples" / "realtime" / "sx_rt.c", PKG / "_csrc" / "realtime" / "sx_rt.c"):
        if p.is_file():
            return p
    raise SatexpError("examples/realtime/sx_rt.c is not installed; reinstall satexp from a checkout or its wheel")


def write_case(c: Case, path: Path, seconds: float) -> Path:
    """Write the case file of ``sx_rt`` (format ``SXCASE01``, native byte order).

    Parameters
    ----------
    c : Case
        From :func:`satexp.fmu.case_inputs`.
    path : Path
    seconds : float
        Duration of the loop: the reference rows cover it (the horizon is
        extended past ``t_final`` when needed, the reference formula unchanged).

    Returns
    -------
    Path
    """
    from .core.trajectory import reference_rows
    from .engines.cbinding import ffi, to_c_params

    p = c.params
    n = round(seconds / p.dt) + 1
    ref = c.ref if n <= c.ref.shape[0] else reference_rows(p.replace(t_final=(n - 1) * p.dt))
    cp = to_c_params(p)
    w = c.weights
    arrays = [w.V, w.v0, w.VF, w.vF0, w.W0, w.WF0] if p.nfast else [w.V, w.v0, np.zeros(0), np.zeros(0), w.W0,
                                                                   np.zeros(0)]
    arrays = [np.ascontiguousarray(a, dtype=np.float64).ravel() for a in arrays]
    ref = np.ascontiguousarray(ref, dtype=np.float64)
    with open(path, "wb") as f:
        f.write(b"SXCASE01")
        f.write(struct.pack("=iiq", ffi.sizeof("sx_params"), ref.shape[1], ref.shape[0]))
        f.write(struct.pack("=6i", *[a.size for a in arrays]))
        f.write(bytes(ffi.buffer(cp)))
        for a in arrays:
            f.write(a.tobytes())
        f.write(ref.tobytes())
    return path


def build_rt(out: Path) -> Path:
    """Compile ``sx_rt`` with the C core (the binding's flags, ``-ffp-contract=off``).

    Parameters
    ----------
    out : Path
        The executable to write.

    Returns
    -------
    Path

    Raises
    ------
    SatexpError
        No compiler, or the compile failed: one line.
    """
    csrc = c_sources()
    argv = [*compiler(), *core_flags(), "-I", str(csrc), str(rt_source()), *map(str, sorted(csrc.glob("sx_*.c"))),
            "-o", str(out), "-lm"]
    r = subprocess.run(argv, capture_output=True, text=True, check=False)
    if r.returncode != 0:
        first = (r.stderr.strip().splitlines() or ["(no output)"])[0]
        raise SatexpError(f"satexp rt: compiling sx_rt failed: {first}")
    return out


def run_rt(experiment: str, case: str, seconds: float = 10.0, period_us: int = 1000, seed: int | str | None = None,
           sets: list[str] | None = None, json_path: Path | None = None, fifo: bool = False,
           dump: Path | None = None, exe: Path | None = None) -> tuple[dict[str, Any], np.ndarray, str]:
    """Run one case in the real-time loop.

    Parameters
    ----------
    experiment, case : str
    seconds : float
        Duration (10 s: 10 000 steps at 1 kHz).
    period_us : int
        The period; the case's dt is the model's step whatever the period.
    seed, sets
        As for ``satexp run``.
    json_path : Path, optional
        Where ``sx_rt`` writes its JSON (default: a temporary file).
    fifo : bool
        Ask for SCHED_FIFO.
    dump : Path, optional
        Also write the samples (t, x, u, tau) there.
    exe : Path, optional
        A prebuilt ``sx_rt`` (``make realtime``); default: compiled now.

    Returns
    -------
    (dict, ndarray, str)
        The JSON figures (plus ``experiment``, ``case``, ``load``), the raw
        per-step timings [steps x 4] (lateness, output, step, step CPU; ns) and the
        program's printed summary.

    Raises
    ------
    SatexpError
    """
    if not seconds > 0:
        raise SatexpError(f"--seconds {seconds}: expected > 0")
    if period_us < 1:
        raise SatexpError(f"--period-us {period_us}: expected >= 1")
    c = case_inputs(experiment, case, seed, sets)
    with tempfile.TemporaryDirectory(prefix="satexp-rt-") as tmp:
        t = Path(tmp)
        prog = exe if exe is not None else build_rt(t / "sx_rt")
        cf = write_case(c, t / "case.bin", seconds)
        jp = json_path or t / "rt.json"
        argv = [str(prog), str(cf), "--seconds", repr(float(seconds)), "--period-us", str(int(period_us)),
                "--json", str(jp), "--raw", str(t / "raw.bin")]
        if fifo:
            argv.append("--fifo")
        if dump is not None:
            argv += ["--dump", str(dump)]
        load_before = os.getloadavg()
        r = subprocess.run(argv, capture_output=True, text=True, check=False)
        if r.returncode not in (0, 1) or not Path(jp).is_file():
            raise SatexpError(f"satexp rt: sx_rt failed ({r.returncode}): {(r.stderr.strip() or r.stdout.strip())[:300]}")
        figures = json.loads(Path(jp).read_text())
        raw = np.fromfile(t / "raw.bin", dtype=np.int64).reshape(-1, 4)
    figures.update(experiment=experiment, case=case, seed=c.seed, load_avg_1m_before=load_before[0],
                   cpus=os.cpu_count())
    if json_path is not None:
        Path(json_path).write_text(json.dumps(figures, indent=1) + "\n")
    return figures, raw, r.stdout + r.stderr


def record_rt(path: Path, figures: dict[str, Any], raw: np.ndarray) -> Path:
    """Record the timings to Rerun: per-step series, the step-time histogram, the figures.

    Parameters
    ----------
    path : Path
        The ``.rrd`` file.
    figures : dict
        From :func:`run_rt`.
    raw : ndarray [steps x 4]
        Lateness, output, step and step CPU time per step [ns].

    Returns
    -------
    Path
    """
    import rerun as rr
    import rerun.blueprint as rrb

    from .recording.blueprint import TIMELINE

    exp, case = figures["experiment"], figures["case"]
    rec = rr.RecordingStream("satexp", recording_id=f"rt-{exp}-{case}")
    path.parent.mkdir(parents=True, exist_ok=True)
    rec.save(path)
    period = figures["period_ns"]
    ns = np.arange(raw.shape[0], dtype=np.int64) * period
    us = raw.astype(np.float64) * 1e-3
    for j, name in enumerate(("lateness_us", "output_us", "step_us", "step_cpu_us")):
        rec.send_columns(f"/rt/{name}", indexes=[rr.TimeColumn(TIMELINE, duration=ns * 1e-9)],
                         columns=rr.Scalars.columns(scalars=us[:, j]))
    step = us[:, 2]
    hi = max(float(np.quantile(step, 0.999)) * 1.5, 1.0)
    width = next(w for w in (0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0) if hi / w <= 200)
    edges = np.arange(0.0, hi + width, width)
    counts, _ = np.histogram(np.clip(step, 0.0, edges[-1] - 1e-9), bins=edges)
    rec.log("/rt/step_histogram", rr.BarChart(counts.astype(np.float64), abscissa=edges[:-1] + width / 2,
                                              widths=[width] * counts.size), static=True)
    s, o, la, cp = figures["step_ns"], figures["output_ns"], figures["lateness_ns"], figures["step_cpu_ns"]
    md = "\n".join([
        f"# Real-time loop: {exp} / {case}",
        f"{figures['steps']} steps of {period / 1000:g} µs ({figures['seconds']:g} s), {figures['scheduler']}, "
        f"memory {'locked' if figures['memory_locked'] else 'not locked'}; 1-min load before: "
        f"{figures['load_avg_1m_before']:.2f} on {figures['cpus']} CPUs.",
        "", "| µs | p50 | p99 | p99.9 | max |", "|---|---|---|---|---|",
        *[f"| {n} | {d['p50'] / 1e3:.2f} | {d['p99'] / 1e3:.2f} | {d['p99_9'] / 1e3:.1f} | {d['max'] / 1e3:.1f} |"
          for n, d in (("step", s), ("step CPU", cp), ("output", o), ("lateness", la))],
        "", "step = output + advance (wall time); step CPU = the thread's CPU time over it; output = the "
            "control u ready; lateness = wake-up - release.",
        "", f"Deadline misses ({period / 1000:g} µs): **{figures['deadline_misses']}** "
            f"(compute: {figures['misses_compute']}, wake-up: {figures['misses_wakeup']}).",
        f"Histogram: bins of {width:g} µs up to {edges[-1]:g} µs (1.5 × p99.9; longer steps in the last bin).",
        "See docs/realtime.md for what these figures mean on a shared, non-real-time kernel."])
    rec.log("/rt/summary", rr.TextDocument(md, media_type=rr.MediaType.MARKDOWN), static=True)
    bp = rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.BarChartView(origin="/rt/step_histogram", name=f"step time histogram [µs], bins of {width:g} µs"),
                rrb.TimeSeriesView(origin="/rt", contents=["/rt/step_us", "/rt/step_cpu_us", "/rt/output_us"],
                                   name="step, step CPU and output time per step [µs]"),
                rrb.TimeSeriesView(origin="/rt", contents=["/rt/lateness_us"], name="wake-up lateness per step [µs]"),
            ),
            rrb.TextDocumentView(origin="/rt/summary", name="figures"),
            column_shares=[2.0, 1.3],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
        auto_views=False,
    )
    rec.send_blueprint(bp, make_active=True, make_default=True)
    rec.flush()
    rec.disconnect()
    return path
