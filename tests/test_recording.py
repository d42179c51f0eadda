"""The Rerun recording of a run: every signal of every case, exact, at its address,
on ``sim_time``; one blueprint view per figure; properties; the summary.

Synthetic runs (shapes from the catalogue) test the recorder on its own; the
real-engine tests run when the C core is built.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from satexp.experiments import load_experiment
from satexp.experiments.figures import Figure
from satexp.core.params import Params, defaults, from_dict
from satexp.core.result import SimResult
from satexp.core.signals import catalogue

rr = pytest.importorskip("rerun")
pytestmark = pytest.mark.filterwarnings("error::rerun.error_utils.RerunWarning")

from satexp.recording import blueprint as bp
from satexp.recording import RecordingError, record_run, time_ns, view, viewer_command
from satexp.recording.read import RrdReadError, read_rrd

ROOT = Path(__file__).resolve().parents[1]


# ---------------------------------------------------------------- helpers
def synth(p: Params, seed: int, n: int | None = None, status: str = "ok") -> SimResult:
    """A SimResult of the catalogue's shapes: random float64 (all bits in use), some zeros, a NaN."""
    n = p.n_samples if n is None else n
    t = np.arange(n) * p.dt
    rng = np.random.default_rng(seed)
    sig: dict[str, np.ndarray] = {}
    for s in catalogue(p):
        a = rng.standard_normal((n, s.width)) * 10.0 ** rng.integers(-6, 3)
        if s.name == "v":
            a[:] = 0.0
        if s.name == "delta" and n > 3:
            a[1] = -0.0
            a[2] = np.nan
        sig[s.name] = a[:, 0].copy() if s.width == 1 and s.name not in ("nn_W", "nnf_W") else a
    return SimResult(t=t, signals=sig, status=status, message="" if status == "ok" else "diverged at t = 1")


def nn_case(p: Params) -> Params:
    q = p.replace()
    q.nn.on = True
    if q.plant == "flexible":
        q.nnf.on = True
    return q


def short(p: Params, t_final: float = 0.5) -> Params:
    return p.replace(t_final=t_final)


def figures_for(plant: str) -> list[Figure]:
    base = [
        Figure("a", f"Fig. A ({plant}): tracking errors e, PD", ["pd"], ["e"]),
        Figure("b", f"Fig. B ({plant}): control tau, PD vs NN [N·m]", ["pd", "nn"], ["tau"], limits=True),
        Figure("c", f"Fig. C ({plant}): x vs xd, NN", ["nn"], ["x", "xd"]),
        Figure("d", f"Fig. D ({plant}): NN output", ["nn"], ["nn_out"]),
        Figure("e", f"Fig. E ({plant}): first error component, PD vs NN", ["pd", "nn"], ["e"], components=[0]),
    ]
    if plant == "flexible":
        base.append(Figure("f", "Fig. F: flexible modes qf, PD vs NN", ["pd", "nn"], ["qf"]))
    return base


def assert_exact(rrd, case: str, p: Params, res: SimResult) -> None:
    """Every catalogue signal of a case is in the recording, bit for bit, at its address."""
    want_ns = time_ns(res.t)
    for s in catalogue(p):
        addr = f"/{case}/{s.block}/{s.entity}"
        assert addr in rrd.entities, f"{addr} missing"
        e = rrd.entities[addr]
        assert e.signal == s.name
        assert e.timelines == ["sim_time"]
        assert e.labels == list(s.labels)
        assert e.names == bp.series_names(case, s)
        np.testing.assert_array_equal(e.t_ns, want_ns)
        np.testing.assert_allclose(e.t, res.t, rtol=0, atol=1e-12)
        a = np.asarray(res.signals[s.name], dtype=np.float64).reshape(res.n, -1)
        assert e.values.dtype == np.float64
        assert e.values.shape == a.shape
        assert e.values.tobytes() == a.tobytes(), f"{addr} differs"  # exact, NaN and -0.0 included


def props(seed: int = 3) -> dict:
    return {"seed": seed, "git_commit": "0123abcd", "engine": "c", "section": "Sec. 3.5",
            "metrics": {"pd": {"e1_rms": 0.25, "sat_frac": 0.5}, "nn": {"e1_rms": 0.125, "sat_frac": 0.25}}}


@pytest.fixture(scope="module")
def pendulum_run(tmp_path_factory):
    p = short(defaults("pendulum"), 2.0)
    cases = {"pd": (p, synth(p, 1)), "nn": (nn_case(p), synth(nn_case(p), 2))}
    path = tmp_path_factory.mktemp("rec") / "run.rrd"
    figs = figures_for("pendulum")
    record_run(path, "pendulum-s3-test", "pendulum", cases, figs, props(), "Generalized pendulum, *test*.")
    return path, cases, figs


# ---------------------------------------------------------------- round trip
@pytest.mark.parametrize("plant", ["pendulum", "twolink", "flexible"])
def test_every_signal_exact_at_its_address(tmp_path, plant):
    p = short(defaults(plant))
    cases = {"pd": (p, synth(p, 1)), "nn": (nn_case(p), synth(nn_case(p), 2))}
    if plant == "flexible":
        cases["pd_appendix"] = (p, synth(p, 3))
        cases["nn_appendix"] = (nn_case(p), synth(nn_case(p), 4))
    path = tmp_path / "run.rrd"
    record_run(path, f"{plant}-run", plant, cases, figures_for(plant), props(), "")
    rrd = read_rrd(path)
    assert rrd.application_id == "satexp"
    assert rrd.recording_id == f"{plant}-run"
    assert rrd.cases() == list(cases)
    for case, (cp, res) in cases.items():
        assert_exact(rrd, case, cp, res)
        assert set(rrd.signals(case)) == {s.name for s in catalogue(cp)}
        lim = rrd.entities[f"/{case}/actuator/limits"]
        assert lim.timelines == ["sim_time"]
        np.testing.assert_array_equal(lim.values, [[cp.actuator.tau_max, cp.actuator.tau_min]] * 2)
        np.testing.assert_array_equal(lim.t_ns, time_ns(res.t)[[0, -1]])
        assert [n.split(" =")[0] for n in lim.names] == ["tau_max", "tau_min"]
    assert not path.with_name(path.name + ".part").exists()


def test_every_signal_read_back_through_rerun_public_api(tmp_path, monkeypatch):
    """Rerun's own reader, knowing only the entity paths, gets every signal back bit for bit."""
    from rerun.chunk import RrdReader

    import satexp.recording.record as record_mod

    monkeypatch.setattr(record_mod, "CHUNK_ROWS", 1000)
    p = short(defaults("flexible"), 2.5)  # 3 chunks per signal
    cases = {"pd": (p, synth(p, 1)), "nn": (nn_case(p), synth(nn_case(p), 2))}
    path = tmp_path / "run.rrd"
    record_run(path, "r", "flexible", cases, figures_for("flexible"), {}, "")
    got: dict[str, list] = {}
    names: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        b = chunk.to_record_batch()
        if chunk.is_static:
            if "SeriesLines:names" in b.schema.names:
                names[chunk.entity_path] = b.column("SeriesLines:names")[0].as_py()
        elif "Scalars:scalars" in b.schema.names:
            col = b.column("Scalars:scalars")
            got.setdefault(chunk.entity_path, []).append(
                (b.column("sim_time").cast("int64").to_numpy(), col.to_pylist()))
    n_signals = 0
    for case, (cp, res) in cases.items():
        for s in catalogue(cp):
            addr = f"/{case}/{s.block}/{s.entity}"
            parts = sorted(got[addr], key=lambda x: x[0][0])
            assert len(parts) >= 3
            t_ns = np.concatenate([x[0] for x in parts])
            vals = np.array([row for x in parts for row in x[1]], dtype=np.float64)
            np.testing.assert_array_equal(t_ns, time_ns(res.t))
            want = np.asarray(res.signals[s.name], dtype=np.float64).reshape(res.n, s.width)
            assert vals.shape == want.shape and vals.tobytes() == want.tobytes(), addr
            assert len(names[addr]) == s.width and all(f"{case}: " in x for x in names[addr])
            n_signals += 1
    assert n_signals == 2 * len(catalogue(p))


def test_one_chunk_boundary_and_diverged_short_case(tmp_path):
    from satexp.recording import CHUNK_ROWS

    p = defaults("pendulum").replace(t_final=min(2 * CHUNK_ROWS + 10, 70000) * 1e-3)
    cases = {"pd": (p, synth(p, 5)), "nn": (nn_case(p), synth(nn_case(p), 6, n=CHUNK_ROWS + 1, status="diverged")),
             "x0": (p, synth(p, 7, n=1))}
    path = tmp_path / "run.rrd"
    record_run(path, "r", "pendulum", cases, [], {}, "")
    rrd = read_rrd(path)
    for case, (cp, res) in cases.items():
        assert_exact(rrd, case, cp, res)
    assert "diverged at t = 1" in rrd.summary


def test_empty_case_is_recorded_as_layout_only(tmp_path):
    p = defaults("pendulum")
    cases = {"pd": (p, synth(p, 1, n=50)), "nn": (p, synth(p, 1, n=0, status="diverged"))}
    path = tmp_path / "run.rrd"
    record_run(path, "r", "pendulum", cases, [], {}, "")
    rrd = read_rrd(path)
    assert_exact(rrd, "pd", p, cases["pd"][1])
    assert not [a for a in rrd.entities if a.startswith("/nn/")]
    assert "nn" in rrd.layout("nn") or rrd.layout("nn")  # layout still describes the signals


def test_extra_signal_not_in_catalogue_is_kept(tmp_path):
    p = short(defaults("pendulum"))
    res = synth(p, 1)
    res.signals["my diag"] = np.linspace(0, 1, res.n)
    path = tmp_path / "run.rrd"
    record_run(path, "r", "pendulum", {"pd": (p, res)}, [], {}, "")
    e = read_rrd(path).signals("pd")["my diag"]
    assert e.path == "/pd/other/my_diag"
    assert e.values[:, 0].tobytes() == res.signals["my diag"].tobytes()


# ---------------------------------------------------------------- blueprint
def test_one_view_per_figure_titled(pendulum_run):
    path, cases, figs = pendulum_run
    rrd = read_rrd(path)
    titles = rrd.view_titles
    for f in figs:
        assert titles.count(f.title) == 1, f.title
    n_loops = len(cases)  # the loop diagrams come first (recording/graph.py), then the figures
    assert titles[:n_loops] == [f"Loop: {c}" for c in cases]
    assert titles[n_loops : n_loops + len(figs)] == [f.title for f in figs]  # layout order
    views = {v.name: v for v in rrd.views}
    assert views["Run summary"].kind == "TextDocument"
    assert views["Run summary"].origin == bp.SUMMARY_PATH
    for f in figs:
        v = views[f.title]
        assert v.kind == "TimeSeries"
        for c in f.cases:
            for sname in f.signals:
                info = next(x for x in catalogue(cases[c][0]) if x.name == sname)
                assert bp.signal_path(c, info) in v.contents
        assert (f"/{f.cases[0]}/actuator/limits" in v.contents) == f.limits
    # every case gets an overview view of all its signals
    for c in cases:
        assert any(v.origin == f"/{c}" for v in rrd.views)


def test_figure_naming_unknown_case_or_signal_is_a_one_line_error(tmp_path):
    p = short(defaults("pendulum"))
    cases = {"pd": (p, synth(p, 1))}
    for fig, needle in [(Figure("9", "Fig. 9", ["pd"], ["zeta"]), "no signal 'zeta'"),
                        (Figure("9", "Fig. 9", ["pd"], ["e"], components=[5]), "asked for [5]")]:
        with pytest.raises(RecordingError) as ei:
            record_run(tmp_path / "x.rrd", "r", "pendulum", cases, [fig], {}, "")
        assert needle in str(ei.value) and "\n" not in str(ei.value)
    assert not (tmp_path / "x.rrd").exists()


def test_figure_of_a_case_not_in_the_run_is_left_out_and_listed(tmp_path):
    p = short(defaults("pendulum"))
    figs = [Figure("1", "Fig. 1: e of pd", ["pd"], ["e"]), Figure("2", "Fig. 2: e of pd and nn", ["pd", "nn"], ["e"])]
    path = tmp_path / "x.rrd"
    record_run(path, "r", "pendulum", {"pd": (p, synth(p, 1))}, figs, {}, "")  # e.g. interrupted before nn
    rrd = read_rrd(path)
    assert "Fig. 1: e of pd" in rrd.view_titles and "Fig. 2: e of pd and nn" not in rrd.view_titles
    assert "Not drawn" in rrd.summary and "Fig. 2: e of pd and nn (cases pd, nn)" in rrd.summary


def test_run_recorder_case_by_case(tmp_path):
    from satexp.recording import RunRecorder

    p = short(defaults("flexible"))
    figs = figures_for("flexible")
    with pytest.raises(RecordingError, match="no signal 'nope'"):  # checked before any file exists
        RunRecorder(tmp_path / "bad.rrd", "r", "flexible", [Figure("1", "x", ["pd"], ["nope"])], params={"pd": p})
    assert not list(tmp_path.iterdir())
    path = tmp_path / "inc.rrd"
    with RunRecorder(path, "inc", "flexible", figs, params={"pd": p, "nn": nn_case(p)}) as rec:
        for case, cp, seed in (("pd", p, 1), ("nn", nn_case(p), 2)):
            res = synth(cp, seed)
            rec.add_case(case, cp, res)
            assert not path.exists() and path.with_name("inc.rrd.part").exists()
        with pytest.raises(RecordingError, match="added twice"):
            rec.add_case("pd", p, res)
        rec.finish({"seed": 1}, "incremental")
    rrd = read_rrd(path)
    assert_exact(rrd, "nn", nn_case(p), res)
    assert [t for t in rrd.view_titles if t.startswith("Fig.")] == [f.title for f in figs]
    # leaving the block without finish() leaves nothing behind
    with RunRecorder(tmp_path / "gone.rrd", "g", "flexible", figs) as rec:
        rec.add_case("pd", p, synth(p, 1))
    assert not (tmp_path / "gone.rrd").exists() and not (tmp_path / "gone.rrd.part").exists()


def test_series_names_carry_case_and_unit():
    p = defaults("twolink")
    e = next(s for s in catalogue(p) if s.name == "e")
    assert bp.series_names("nn", e) == ["nn: e1 [rad]", "nn: e2 [rad]", "nn: e1_dot [rad/s]", "nn: e2_dot [rad/s]"]
    w = next(s for s in catalogue(p) if s.name == "nn_wnorm")
    assert bp.series_names("pd", w) == ["pd: ||W||_F"]
    assert bp.signal_path("nn", e) == "/nn/tracking/e"


# ---------------------------------------------------------------- properties, summary
def test_properties(pendulum_run):
    path, cases, _ = pendulum_run
    rrd = read_rrd(path)
    main = rrd.properties["satexp"]
    assert main["run_id"] == "pendulum-s3-test"
    assert main["experiment"] == "pendulum"
    assert main["seed"] == 3
    assert main["git_commit"] == "0123abcd"
    assert main["cases"] == "pd,nn"
    assert rrd.properties["metrics"]["pd.e1_rms"] == 0.25
    assert rrd.properties["metrics"]["nn.sat_frac"] == 0.25
    assert rrd.recording_name == "pendulum · pendulum-s3-test"
    for case, (p, res) in cases.items():
        assert from_dict(rrd.params(case)) == p
        g = rrd.properties[f"case.{case}"]
        assert g["samples"] == res.n and g["status"] == res.status and g["engine"] == res.engine
        lay = rrd.layout(case)
        assert lay["tau"]["path"] == f"/{case}/actuator/tau"
        assert lay["tau"]["component"] == "Scalars:scalars"


def test_summary_panel(pendulum_run):
    path, _, figs = pendulum_run
    md = read_rrd(path).summary
    assert md.startswith("Generalized pendulum, *test*.")  # the caller's text comes first
    assert "| pd | pendulum | off |" in md and "| nn | pendulum | NN |" in md
    assert "| e1_rms | 0.25 | 0.125 |" in md
    assert "| git_commit | 0123abcd |" in md
    for f in figs:
        assert f.title in md


# ---------------------------------------------------------------- errors
def test_bad_input_is_a_one_line_error(tmp_path):
    p = short(defaults("pendulum"))
    good = synth(p, 1)
    bad_shape = synth(p, 1)
    bad_shape.signals["e"] = bad_shape.signals["e"][:, :1]
    missing = synth(p, 1)
    del missing.signals["tau"]
    for case, res, needle in [("pd", bad_shape, "signal 'e' has shape"), ("pd", missing, "lacks signal(s) tau"),
                              ("p d/x", good, "cannot be an entity path part")]:
        with pytest.raises(RecordingError) as ei:
            record_run(tmp_path / "x.rrd", "r", "pendulum", {case: (p, res)}, [], {}, "")
        assert needle in str(ei.value) and "\n" not in str(ei.value)
    with pytest.raises(RecordingError, match="no cases"):
        record_run(tmp_path / "x.rrd", "r", "pendulum", {}, [], {}, "")
    assert not (tmp_path / "x.rrd").exists()


def test_reader_errors(tmp_path):
    with pytest.raises(RrdReadError, match="no recording at"):
        read_rrd(tmp_path / "nope.rrd")
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"not an rrd at all")
    with pytest.raises(RrdReadError):
        read_rrd(junk)


def test_viewer_command_and_missing_file(tmp_path):
    f = tmp_path / "r.rrd"
    cmd = viewer_command(f, web=True)
    assert cmd[-1] == str(f)
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1" and "--web-viewer" in cmd
    assert "--web-viewer" not in viewer_command(f)
    native = viewer_command(f)  # the native viewer's gRPC server too: loopback unless asked
    assert native[native.index("--bind") + 1] == "127.0.0.1"
    asked = viewer_command(f, bind="0.0.0.0")
    assert asked[asked.index("--bind") + 1] == "0.0.0.0"
    with pytest.raises(RecordingError, match="no recording at"):
        view(f)


def test_no_record_paths_do_not_import_rerun():
    code = ("import sys; import satexp.runs, satexp.cli, satexp.recording.export, satexp.engines; "
            "assert 'rerun' not in sys.modules, sorted(m for m in sys.modules if m.startswith('rerun'))")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT,
                   env={**os.environ, "PYTHONPATH": str(ROOT / "src")})


# ---------------------------------------------------------------- real engine
def _engine_or_skip():
    try:
        from satexp import (
            engines,  # noqa: F401
            runs,
        )
    except (ImportError, OSError) as exc:  # pragma: no cover - engine not built
        pytest.skip(f"engine not available: {exc}")
    return runs


@pytest.mark.parametrize("experiment", ["pendulum", "flexible_sine"])
def test_real_run_recording(tmp_path, experiment):
    runs = _engine_or_skip()
    req = runs.make_request(load_experiment(experiment))
    if experiment == "flexible_sine":
        req.cases = {c: p.replace(t_final=3.0) for c, p in req.cases.items()}
    out = runs.compute(req)
    path = tmp_path / "run.rrd"
    runs.record_to(path, "real-run", req, out)
    rrd = read_rrd(path)
    raw = entity_rows = 0
    for c, o in out.cases.items():
        assert_exact(rrd, c, o.params, o.result)
        raw += o.result.t.nbytes + sum(np.asarray(a).nbytes for a in o.result.signals.values())
        entity_rows += o.result.n * len(o.result.signals)
    for f in req.figures:
        assert rrd.view_titles.count(f.title) == 1
    assert rrd.properties["satexp"]["experiment"] == experiment
    assert "e1_rms" in json.dumps(rrd.properties["metrics"])
    # What one entity per signal may cost: the data, about 14 B per entity row (row id and time,
    # LZ4-compressed; measured with rerun-sdk 0.41) and a few KiB of Arrow metadata per chunk.
    # The size *goal* (<= 1.5x raw) is a benchmark figure (benchmarks/bench_recording.py): met by
    # flexible_sine (1.34x), not by the pendulum (1.54x, its signals are one or two columns wide).
    bound = raw + 16 * entity_rows + 4096 * (4 * len(rrd.view_titles) + 3 * sum(len(o.result.signals) for o in out.cases.values()))
    assert path.stat().st_size <= bound, f"rrd {path.stat().st_size} B > layout bound {bound} B (raw {raw} B)"
    if experiment == "flexible_sine":
        # the loop diagram of each case (recording/graph.py: one GraphNodes+GraphEdges chunk and one
        # GraphView) is a fixed cost, measured 15.6 KiB per case with rerun-sdk 0.41: outside the 1.5x goal
        diagrams = 16 * 1024 * len(out.cases)
        size = path.stat().st_size - diagrams
        assert size <= 1.5 * raw, f"rrd {size} B (without the diagrams) > 1.5 x raw float64 {raw} B"


def test_property_types_may_change_between_runs_of_one_process(tmp_path):
    p = short(defaults("pendulum"), 0.1)
    cases = {"pd": (p, synth(p, 1))}
    for i, seed in enumerate([3, "appendix", 2.5, True]):
        path = tmp_path / f"r{i}.rrd"
        record_run(path, f"r{i}", "pendulum", cases, [], {"seed": seed, "metrics": {"pd": {"x": seed}}}, "")
        rrd = read_rrd(path)
        assert rrd.properties["satexp"]["seed"] == seed
        assert rrd.properties["metrics"]["pd.x"] == seed


def test_case_colour_families_are_disjoint():
    fams = [set(bp.series_colors(ci, 4)) for ci in range(6)]
    for i in range(len(fams)):
        for j in range(i):
            assert not fams[i] & fams[j], (i, j)
    assert len(set(bp.series_colors(1, 84))) == 84  # 82 two-link weights + norm still distinct


# ---------------------------------------------------------------- live viewing
def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _FakeViewer:
    """A headless Rerun gRPC endpoint on 127.0.0.1 that saves what it receives (no viewer window)."""

    def __init__(self, port: int, out: Path) -> None:
        import shutil
        import socket
        import time

        exe = shutil.which("rerun") or pytest.fail("the rerun binary of rerun-sdk is not on PATH")
        self.out = out
        self.proc = subprocess.Popen([exe, "--port", str(port), "--bind", "127.0.0.1", "--save", str(out)],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                     env={**os.environ, "RERUN_ANALYTICS": "off"})
        for _ in range(200):
            try:
                socket.create_connection(("127.0.0.1", port), timeout=0.1).close()
                return
            except OSError:
                time.sleep(0.05)
        self.stop()
        pytest.fail(f"fake viewer did not listen on {port}")

    def stop(self) -> None:
        import signal

        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def _received(path: Path) -> dict[str, np.ndarray]:
    """Scalars per entity in a received stream (Rerun's public chunk reader)."""
    import warnings

    from rerun.chunk import RrdReader

    out: dict[str, list] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a streamed .rrd has no footer
        for chunk in RrdReader(path).stream():
            b = chunk.to_record_batch()
            if not chunk.is_static and "Scalars:scalars" in b.schema.names:
                out.setdefault(chunk.entity_path, []).extend(b.column("Scalars:scalars").to_pylist())
    return {k: np.array(v, dtype=np.float64) for k, v in out.items()}


def _assert_stream_matches_file(received: Path, rrd_file: Path) -> None:
    got = _received(received)
    want = read_rrd(rrd_file)
    assert want.entities and set(want.entities) <= set(got)
    for path, e in want.entities.items():
        assert got[path].tobytes() == e.values.tobytes(), path


def test_run_connect_streams_to_a_viewer_and_writes_the_file(tmp_path):
    from satexp import cli

    _engine_or_skip()
    port = _free_port()
    fake = _FakeViewer(port, tmp_path / "received.rrd")
    try:
        rc = cli.main(["run", "pendulum", "--set", "t_final=1", "--connect", f"rerun+http://127.0.0.1:{port}/proxy",
                       "--runs-dir", str(tmp_path / "runs")])
    finally:
        fake.stop()
    assert rc == 0
    (rrd_file,) = (tmp_path / "runs").glob("*/*.rrd")
    _assert_stream_matches_file(tmp_path / "received.rrd", rrd_file)


def _listeners(port: int) -> list[str]:
    """Local addresses listening on ``port`` (from /proc/net/tcp and tcp6: no psutil, no ss)."""
    out = []
    for f, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = Path(f).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            cols = line.split()
            addr, p = cols[1].split(":")
            if int(p, 16) == port and cols[3] == "0A":  # LISTEN
                out.append(addr)
    return out


def test_run_spawn_starts_a_real_viewer_on_loopback_and_streams(tmp_path, monkeypatch):
    """``--spawn`` starts the viewer binary of rerun-sdk itself (no monkeypatched rr.spawn can hide a viewer that
    never starts): a process listening on 127.0.0.1 only, which received every scalar of the run's .rrd (read
    back from it with ``rerun URL --save``), and which a second ``--spawn`` reuses.  Without a display (this
    machine, CI) it is Rerun's gRPC server with the web viewer, also on 127.0.0.1."""
    import time

    import satexp.recording.record as record_mod
    from satexp import cli

    _engine_or_skip()
    port = _free_port()
    monkeypatch.setenv("SATEXP_VIEWER_PORT", str(port))
    n0 = len(record_mod.SPAWNED)
    try:
        rc = cli.main(["run", "pendulum", "--set", "t_final=1", "--spawn", "--runs-dir", str(tmp_path / "runs")])
        assert rc == 0
        assert len(record_mod.SPAWNED) == n0 + 1
        viewer = record_mod.SPAWNED[-1]
        assert viewer.poll() is None, "the viewer is not running"
        assert Path(f"/proc/{viewer.pid}/exe").resolve().name == "rerun"
        addrs = _listeners(port)
        assert addrs and set(addrs) == {"0100007F"}, addrs  # 127.0.0.1, and nothing else
        # what the viewer holds: ask it with a second rerun process (on loopback, a free port)
        got = tmp_path / "received.rrd"
        saver = subprocess.Popen([record_mod.viewer_binary(), record_mod.grpc_url(port), "--save", str(got),
                                  "--bind", "127.0.0.1", "--port", str(_free_port())],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                 env={**os.environ, "RERUN_ANALYTICS": "off"})
        (rrd_file,) = (tmp_path / "runs").glob("*/*.rrd")
        try:
            t0 = time.monotonic()
            while time.monotonic() - t0 < 30:
                time.sleep(0.5)
                try:
                    if got.is_file() and set(read_rrd(rrd_file).entities) <= set(_received(got)):
                        break
                except Exception:  # noqa: BLE001 - a partial stream mid-write
                    pass
        finally:
            saver.terminate()
            saver.wait(10)
        _assert_stream_matches_file(got, rrd_file)
        # a second --spawn finds the viewer listening and reuses it
        assert cli.main(["run", "pendulum", "--set", "t_final=0.5", "--spawn", "--runs-dir",
                         str(tmp_path / "runs2")]) == 0
        assert len(record_mod.SPAWNED) == n0 + 1 and viewer.poll() is None
    finally:
        for v in record_mod.SPAWNED[n0:]:
            v.terminate()
            v.wait(10)
        del record_mod.SPAWNED[n0:]


def test_connect_to_nothing_is_a_one_line_error(tmp_path, capsys):
    from satexp import cli

    port = _free_port()
    assert cli.main(["run", "pendulum", "--connect", f"rerun+http://127.0.0.1:{port}/proxy",
                     "--runs-dir", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("satexp: error: no Rerun viewer at") and err.count("\n") == 1
    assert cli.main(["run", "pendulum", "--connect", "http://x", "--runs-dir", str(tmp_path)]) == 2
    assert "bad viewer URL" in capsys.readouterr().err
    assert cli.main(["run", "pendulum", "--spawn", "--no-record", "--runs-dir", str(tmp_path)]) == 2
    assert "cannot be used with --no-record" in capsys.readouterr().err
    assert not list(tmp_path.glob("*/spec.json"))  # nothing was run


# ---------------------------------------------------------------- comparison
def test_view_two_seeds_overlaid_in_one_recording(tmp_path, capsys):
    from satexp import cli
    from satexp.runs.store import load_results

    _engine_or_skip()
    rd = ["--runs-dir", str(tmp_path / "runs")]
    for seed in ("1", "2"):
        assert cli.main(["run", "pendulum", "--seed", seed, "--set", "t_final=1", "--no-record", *rd]) == 0
    dirs = sorted((tmp_path / "runs").glob("pendulum-s*"))
    out = tmp_path / "cmp.rrd"
    capsys.readouterr()
    assert cli.main(["view", str(dirs[0]), str(dirs[1]), "--save", str(out), *rd]) == 0
    assert "seed_1 = " in capsys.readouterr().out
    rrd = read_rrd(out)
    assert rrd.application_id == "satexp"
    spec = load_experiment("pendulum")
    for label, d in zip(("seed_1", "seed_2"), dirs):
        for case, (p, res) in load_results(d)[1].items():
            for s in catalogue(p):
                e = rrd.entities[f"/{label}/{case}/{s.block}/{s.entity}"]
                a = np.asarray(res.signals[s.name], dtype=np.float64).reshape(e.values.shape)
                assert e.values.tobytes() == a.tobytes()
                np.testing.assert_array_equal(e.t_ns, time_ns(res.t))
                assert e.names[0].startswith(f"{label}/{case}: ")
    # one view per figure, each overlaying the figure's cases of both runs
    figs = [v for v in rrd.views if v.kind == "TimeSeries" and v.name.endswith("[seed_1 vs seed_2]")]
    assert len(figs) == len(spec.figures)
    for f, v in zip(spec.figures, figs):
        assert v.name.startswith(f.title)
        for label in ("seed_1", "seed_2"):
            for c in f.cases:
                assert any(x.startswith(f"/{label}/{c}/") for x in v.contents), (v.name, v.contents)
    assert cli.main(["view", str(dirs[0]), str(dirs[0]), *rd]) == 2


@pytest.mark.parametrize("mode", ["process", "inline"])
def test_cli_recording_through_the_recorder_process(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                     mode: str) -> None:
    """`satexp run` records in a forked process (rerun imported there while the engine computes) or,
    with SATEXP_RECORDER=inline, in-process: the same signals, bit for bit, either way."""
    from satexp import cli
    from satexp.runs import load_results

    if mode == "inline":
        monkeypatch.setenv("SATEXP_RECORDER", "inline")
    rd = tmp_path / "runs"
    assert cli.main(["run", "pendulum", "--seed", "4", "--set", "t_final=1", "--runs-dir", str(rd)]) == 0
    (run_dir,) = [d for d in rd.iterdir() if d.is_dir()]
    (rrd_path,) = list(run_dir.glob("*.rrd"))
    rrd = read_rrd(rrd_path)
    _, cases = load_results(run_dir)
    assert set(cases) == {"pd", "nn"}
    for c, (p, res) in cases.items():
        assert_exact(rrd, c, p, res)
    assert not list(run_dir.glob("*.part"))
