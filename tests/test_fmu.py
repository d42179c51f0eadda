"""FMUs of the C core (``satexp fmu``), checked with FMPy, a kept package.

Oracles: FMPy's validation of every FMU built; ``satexp run`` (the C engine,
itself bit-identical to the numpy reference) for the signals, byte for
byte; satexp's own plant block (the numpy reference's plant, RK4 of
``sx_rk4_step``) closing the loop around the controller FMU.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy", reason="FMPy is a test dependency (make test installs it)")
from fmpy.fmi2 import (  # noqa: E402
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.validation import validate_fmu  # noqa: E402

import satexp  # noqa: E402
from satexp.core.trajectory import reference_rows  # noqa: E402
from satexp.fmu import build_fmu, case_inputs  # noqa: E402

STRICT = ["-Wall", "-Wextra", "-Wpedantic", "-Werror"]
CLOSED = [("pendulum", "pd"), ("pendulum", "nn"), ("twolink", "nn"),
          # beyond the three: the PID law's states, a stateful actuator, the fast loop with both NNs
          ("antiwindup", "pend_vlpi"), ("actuators", "pend-backlash_nn"), ("flexible_sine", "nn")]
CONTROLLER = [("pendulum", "nn"), ("twolink", "nn")]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Every FMU of the tests, built once (warning-free under -Wall -Wextra -Wpedantic -Werror)."""
    d = tmp_path_factory.mktemp("fmu")
    out = {}
    for exp, case in CLOSED:
        out[(exp, case, "closed-loop")] = build_fmu(exp, case, "closed-loop", d / f"{exp}_{case}.fmu",
                                                     extra_cflags=STRICT)
    for exp, case in CONTROLLER:
        out[(exp, case, "controller")] = build_fmu(exp, case, "controller", d / f"{exp}_{case}_ctrl.fmu",
                                                    extra_cflags=STRICT)
    return out


def _columns(outs: list[str], name: str) -> list[str]:
    return [n for n in outs if n == name or n.startswith(name + "[")]


def test_fmpy_validation_accepts_every_fmu(fmus):
    for key, f in fmus.items():
        assert validate_fmu(str(f)) == [], key
        names = zipfile.ZipFile(f).namelist()
        md = fmpy.read_model_description(str(f))
        ident = md.coSimulation.modelIdentifier
        assert f"binaries/linux64/{ident}.so" in names
        assert "sources/buildDescription.xml" in names and "sources/sx_fmi2.c" in names
        assert "sources/satexp.h" in names and "resources/spec.json" in names
        # the build description validates against FMPy's FMI 3.0 schema, and names files that are there
        (cfg,) = fmpy.model_description.read_build_description(str(f), validate=True)
        assert cfg.modelIdentifier == ident
        assert {f"sources/{s}" for s in cfg.sourceFileSets[0].sourceFiles} <= set(names)
        spec = json.loads(zipfile.ZipFile(f).read("resources/spec.json"))
        assert spec["experiment"] == key[0] and list(spec["cases"]) == [key[1]]


@pytest.mark.parametrize("exp,case", CLOSED)
def test_closed_loop_fmu_through_fmpy_is_byte_identical_to_satexp_run(fmus, exp, case):
    f = str(fmus[(exp, case, "closed-loop")])
    md = fmpy.read_model_description(f)
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    dt = float(md.defaultExperiment.stepSize)
    r = fmpy.simulate_fmu(f, output_interval=dt, output=outs)  # over the case's horizon (DefaultExperiment)
    res = satexp.run(exp, cases=[case])[case]
    assert len(r) == len(res.t) == res.params.n_samples
    assert r["time"].tobytes() == res.t.tobytes()
    covered = set()
    for name, a in res.signals.items():
        cols = _columns(outs, name)
        a2 = a.reshape(len(a), -1)
        b = np.stack([r[c] for c in cols], axis=1)
        assert b.shape == a2.shape, name
        assert b.tobytes() == a2.tobytes(), f"{name}: max |diff| {np.max(np.abs(b - a2))}"
        covered.update(cols)
    assert covered == set(outs)  # every output is a signal of the case, every signal an output


def _plant():
    """satexp's own plant blocks (the numpy reference engine) and its RK4."""
    from satexp.blocks import PLANTS
    from satexp.engines.reference.rk4 import rk4_step

    return PLANTS, rk4_step


@pytest.mark.parametrize("exp,case", CONTROLLER)
def test_controller_fmu_in_a_loop_with_satexps_plant_is_byte_identical(fmus, exp, case):
    f = str(fmus[(exp, case, "controller")])
    md = fmpy.read_model_description(f)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    c = case_inputs(exp, case)
    p = c.params
    nj, dt, n = p.nj, p.dt, p.n_samples
    ref = reference_rows(p)
    x_names = [v.name for v in md.modelVariables if v.causality == "input" and v.name.startswith("x[")]
    r_names = [v.name for v in md.modelVariables if v.causality == "input" and not v.name.startswith("x[")]
    assert len(r_names) == 3 * nj
    sig = ["u", "nn_out", "tau", "nn_wnorm"]
    out_names = [n_ for s in sig for n_ in _columns(list(vr), s)]
    d = fmpy.extract(f)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="ctrl")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    plants, rk4 = _plant()
    plant = plants[p.plant]
    x = [float(v) for v in plant.init(p)]
    assert len(x) == len(x_names)
    in_vrs = [vr[n_] for n_ in x_names + r_names]
    out_vrs = [vr[n_] for n_ in out_names]
    got = np.empty((n, len(out_vrs)))
    xs = np.empty((n, len(x)))
    for k in range(n):
        fmu.setReal(in_vrs, x + [float(v) for v in ref[k]])
        vals = fmu.getReal(out_vrs)
        got[k] = vals
        xs[k] = x
        tau = vals[out_names.index("tau[1]" if nj > 1 else "tau"): out_names.index("tau[1]" if nj > 1 else "tau") + nj]
        if k + 1 < n:
            x = rk4(lambda t, y, tau=tau: plant.rhs(p, t, y, tau), k * dt, dt, x)
            fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
    fmu.terminate()
    fmu.freeInstance()
    res = satexp.run(exp, cases=[case])[case]
    col = 0
    for s in sig:
        a = res.signals[s].reshape(n, -1)
        b = got[:, col:col + a.shape[1]]
        assert b.tobytes() == a.tobytes(), f"{s}: max |diff| {np.max(np.abs(b - a))}"
        col += a.shape[1]
    assert xs.tobytes() == res.signals["x"].reshape(n, -1)[:, : len(x)].tobytes()


def _slave_with_log(f: str):
    md = fmpy.read_model_description(f)
    msgs: list[tuple[int, str]] = []

    def logger(env, name, status, category, message):
        msgs.append((status, message.decode()))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(f), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="bad")
    fmu.instantiate(callbacks=cb)
    return md, fmu, msgs, cb


@pytest.mark.parametrize("name,value,expect", [
    ("nn.S", -1.0, "parameter nn.S = -1 refused: it must be >= 0"),
    ("actuator.tau_min", 10.0, "refused by the core (sx_params_check: a parameter is out of its domain, "
                                 "sx_status 2): actuator.tau_min = 10"),
    ("controller.Kv[1]", float("nan"), "parameter controller.Kv[1] = nan refused: it must be finite"),
])
def test_bad_parameter_is_refused_at_exit_initialization_with_a_logged_message(fmus, name, value, expect, capfd):
    f = str(fmus[("pendulum", "nn", "closed-loop")])
    md, fmu, msgs, _cb = _slave_with_log(f)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr[name]], [value])  # accepted here: parameters are checked as a set
    assert msgs == []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        fmu.exitInitializationMode()
    errors = [m for s, m in msgs if s == 3]  # fmi2Error
    assert any(m.startswith("fmi2ExitInitializationMode:") and expect in m for m in errors), msgs
    with pytest.raises(Exception):  # no stepping after the refusal
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.001)
    fmu.freeInstance()
    out, err = capfd.readouterr()
    assert "refused" not in out  # the FMU itself prints nothing: every message went to the logger


def test_a_good_parameter_changes_the_run_like_a_set(fmus, tmp_path):
    """nn.S set through FMI == the same --set in satexp run (the parameter is wired to the core)."""
    f = str(fmus[("pendulum", "nn", "closed-loop")])
    md = fmpy.read_model_description(f)
    r = fmpy.simulate_fmu(f, output_interval=0.001, stop_time=2.0, output=["u", "nn_out"],
                          start_values={"nn.S": 10.0, "controller.Kv[1]": 12.0})
    res = satexp.run("pendulum", cases=["nn"], overrides={"nn.S": 10.0, "controller.Kv": [12.0], "t_final": 2.0})["nn"]
    assert r["u"].tobytes() == res.signals["u"].tobytes()
    assert r["nn_out"].tobytes() == res.signals["nn_out"].tobytes()
    base = fmpy.simulate_fmu(f, output_interval=0.001, stop_time=2.0, output=["u"])
    assert not np.array_equal(base["u"], r["u"])
    assert md.defaultExperiment.stopTime == "20.0"


def test_fmu_state_get_set_rewinds_exactly(fmus):
    f = str(fmus[("pendulum", "nn", "closed-loop")])
    md = fmpy.read_model_description(f)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(f), modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="st")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    for k in range(500):
        fmu.doStep(k * 0.001, 0.001)
    s = fmu.getFMUstate()
    a = [fmu.getReal([vr["u"], vr["nn_W[3]"]])]
    for k in range(500, 800):
        fmu.doStep(k * 0.001, 0.001)
    a.append(fmu.getReal([vr["u"], vr["nn_W[3]"]]))
    fmu.setFMUstate(s)
    b = [fmu.getReal([vr["u"], vr["nn_W[3]"]])]
    for k in range(500, 800):
        fmu.doStep(k * 0.001, 0.001)
    b.append(fmu.getReal([vr["u"], vr["nn_W[3]"]]))
    assert a == b and a[0] != a[1]
    fmu.freeFMUstate(s)
    fmu.terminate()
    fmu.freeInstance()


def test_python_m_fmpy_simulates_the_fmu(fmus, tmp_path):
    f = fmus[("pendulum", "nn", "closed-loop")]
    out = tmp_path / "out.csv"
    r = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(f), "--output-file", str(out)],
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr
    rows = out.read_text().splitlines()
    assert rows[0].startswith('"time","xd[1]"') and len(rows) > 100
    t_last = float(rows[-1].split(",")[0])
    assert t_last == pytest.approx(20.0)


def test_sources_build_the_same_binary_elsewhere(fmus, tmp_path):
    """sources/ + buildDescription.xml alone (what another platform gets) give an FMU that runs identically."""
    f = fmus[("pendulum", "nn", "closed-loop")]
    d = tmp_path / "x"
    zipfile.ZipFile(f).extractall(d)
    (cfg,) = fmpy.model_description.read_build_description(str(d))
    srcs = [str(d / "sources" / s) for s in cfg.sourceFileSets[0].sourceFiles]
    so = tmp_path / "rebuilt.so"
    hdr = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["cc", "-std=c99", "-O2", "-ffp-contract=off", "-fPIC", "-shared", "-I", str(d / "sources"),
                    "-I", str(hdr), *srcs, "-o", str(so), "-lm"], check=True, capture_output=True)
    md = fmpy.read_model_description(str(f))
    target = d / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
    target.unlink()
    so.rename(target)
    r1 = fmpy.simulate_fmu(str(d), output_interval=0.001, stop_time=1.0, output=["tau", "nn_wnorm"])
    r2 = fmpy.simulate_fmu(str(f), output_interval=0.001, stop_time=1.0, output=["tau", "nn_wnorm"])
    assert r1.tobytes() == r2.tobytes()


def test_cli_fmu_one_line_errors(tmp_path):
    from satexp.cli import main

    assert main(["fmu", "pendulum", "--case", "nope", "-o", str(tmp_path / "x.fmu")]) == 2
    assert main(["fmu", "pendulum", "--case", "nn", "--part", "plant", "-o", str(tmp_path / "x.fmu")]) == 2
    assert not (tmp_path / "x.fmu").exists()
    assert main(["fmu", "pendulum", "--case", "nn", "-o", str(tmp_path / "ok.fmu")]) == 0
    assert validate_fmu(str(tmp_path / "ok.fmu")) == []



def test_a_divergence_is_an_error_of_do_step_through_the_logger(tmp_path, capfd):
    """--set bound=0.05: the state leaves the bound early; fmi2DoStep fails, the logger says when and why."""
    f = str(build_fmu("pendulum", "pd", "closed-loop", tmp_path / "div.fmu", sets=["bound=0.05"]))
    md, fmu, msgs, _cb = _slave_with_log(f)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    res = satexp.run("pendulum", cases=["pd"], overrides={"bound": 0.05})["pd"]
    assert res.status == "diverged"
    k_fail = len(res.t) - 1  # satexp run keeps the samples up to the divergence
    with pytest.raises(Exception):
        for k in range(len(res.t) + 5):
            fmu.doStep(currentCommunicationPoint=k * 0.001, communicationStepSize=0.001)
    assert k == k_fail, (k, k_fail)
    errors = [m for s, m in msgs if s == 3]
    assert len(errors) == 1 and errors[0].startswith("fmi2DoStep: step to t = ") and "diverged" in errors[0].lower()
    fmu.freeInstance()
    assert capfd.readouterr().out == ""
