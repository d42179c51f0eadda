"""Composable blocks: one validation at every engine entry, size limits, the layout shared by
both engines, feasibility from the plant's inverse dynamics, and the Python API."""

from __future__ import annotations

import math
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from conftest import require_core

import satexp
from satexp.core import params
from satexp.core.params import ParamError, Params, sizes
from satexp.core.trajectory import reference_rows
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.engines.cbinding import CoreSim, ffi, lib, to_c_params
from satexp.blocks import plant_flexible, plant_pendulum, plant_twolink
from satexp.experiments import load_experiment
from satexp.experiments.metrics import case_metrics

SHIPPED = ("pendulum", "twolink", "flexible_sine", "flexible_accel")


# ------------------------------------------------- one validation, both engines
@pytest.mark.parametrize("engine", ["c", "python"])
def test_wrong_length_gain_is_one_line_on_both_engines(engine: str) -> None:
    """defaults('twolink') with a one-entry Kv once ran on the C engine as Kv = [500, 0]."""
    p = params.defaults("twolink").replace(controller={"Kv": [500.0]})
    with pytest.raises(ParamError) as ei:
        simulate(p, weights_for(p, 0), engine)
    msg = str(ei.value)
    assert msg == ("Params: controller.Kv: must have 2 entries (one per joint of plant 'twolink'), got 1")
    assert "\n" not in msg


def test_core_sim_and_reference_entry_validate_too() -> None:
    require_core()
    from satexp.engines.reference import simulate_reference

    p = params.defaults("twolink").replace(controller={"Kv": [500.0]})
    w = weights_for(params.defaults("twolink"), 0)
    errs = []
    for call in (lambda: CoreSim(p, w), lambda: to_c_params(p),
                 lambda: simulate_reference(p, w, reference_rows(params.defaults("twolink")))):
        with pytest.raises(ParamError) as ei:
            call()
        errs.append(str(ei.value))
    assert len(set(errs)) == 1  # the very same line from every entry


@pytest.mark.parametrize(("change", "key"), [
    ({"x0": [0.0]}, "x0"),
    ({"twolink": {"td_amp": [2.0]}}, "twolink.td_amp"),
    ({"reference": {"amp": [1.0]}}, "reference.amp"),
    ({"actuator": {"kind": "magic"}}, "actuator.kind"),
    ({"controller": {"law": "brunovsky"}}, "controller.law"),
])
def test_every_block_validates_in_code(change: dict, key: str) -> None:
    p = params.defaults("twolink").replace(**change)
    with pytest.raises(ParamError, match=rf"^Params: {key}: "):
        simulate(p, weights_for(params.defaults("twolink"), 0), "python")


def test_output_stage_is_idempotent_and_advance_commits() -> None:
    """mdlOutputs twice gives the same sample; only the advance stage changes any state."""
    require_core()
    p = load_experiment("flexible_sine").resolve()["nn"]
    sim = CoreSim(p, weights_for(p, 0))
    ref = reference_rows(p)
    for k in range(50):
        sim.step(np.ascontiguousarray(ref[k]))
    before = sim.state()
    a, b = ffi.new("sx_sample *"), ffi.new("sx_sample *")
    row = np.ascontiguousarray(ref[50])
    assert lib.sx_sim_output(sim.sim, ffi.cast("double *", ffi.from_buffer(row)), a) == 0
    assert lib.sx_sim_output(sim.sim, ffi.cast("double *", ffi.from_buffer(row)), b) == 0
    assert bytes(ffi.buffer(a)) == bytes(ffi.buffer(b))
    np.testing.assert_array_equal(sim.state(), before)
    assert lib.sx_sim_advance(sim.sim) == 0
    assert not np.array_equal(sim.state(), before)


def test_python_sizes_equal_the_core_sizes() -> None:
    """The reference derives its state layout from the rule of sx_sim_sizes: the same numbers."""
    require_core()
    for name in SHIPPED:
        for case, p in load_experiment(name).resolve().items():
            z = ffi.new("sx_sizes *")
            assert lib.sx_sim_sizes(to_c_params(p), z) == 0
            mine = sizes(p)
            for f in ffi.typeof("sx_sizes").fields:
                assert getattr(z, f[0]) == getattr(mine, f[0]), (name, case, f[0])
            # the plant's state labels come from its ops table, one per state
            labels = [ffi.string(lib.sx_state_label(to_c_params(p), i)).decode() for i in range(mine.nx)]
            assert len(set(labels)) == mine.nx and lib.sx_state_label(to_c_params(p), mine.nx) == ffi.NULL


# ------------------------------------------------------------- size limits
def test_run_above_the_size_limit_is_refused_before_any_allocation(monkeypatch: pytest.MonkeyPatch) -> None:
    p = params.defaults("pendulum").replace(t_final=1e6)  # 1e9 samples x 20 columns: ~170 GB
    tracemalloc.start()
    with pytest.raises(ParamError) as ei:
        simulate(p, weights_for(p, 0), "c")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    msg = str(ei.value)
    assert "\n" not in msg and "needs about" in msg and "SATEXP_MAX_BYTES=" in msg
    assert peak < 10 << 20  # refused before the reference rows or any column was allocated
    # the override in the message is enough
    need = params.estimate_bytes(p)
    assert need > 100e9
    monkeypatch.setenv("SATEXP_MAX_BYTES", str(2 * need))
    assert p.errors() == []


def test_size_limit_names_the_file_in_a_spec(monkeypatch: pytest.MonkeyPatch) -> None:
    from satexp.errors import SpecError
    from satexp.experiments.spec import parse_override

    monkeypatch.setenv("SATEXP_MAX_BYTES", "10M")  # the shipped 20 s need 4.6 MiB
    spec = load_experiment("pendulum")
    with pytest.raises(SpecError, match=r"^--set t_final=100: t_final: this case needs about 22.\d MiB .* "
                                        r"above the limit of 10 MiB; .* SATEXP_MAX_BYTES="):
        spec.resolve([parse_override("t_final=100")])


def test_estimate_counts_every_signal_column() -> None:
    require_core()
    for name in SHIPPED:
        p = next(iter(load_experiment(name).resolve().values())).replace(t_final=0.01)
        r = simulate(p, weights_for(p, 0), "c")
        written = 1 + sum(int(np.prod(a.shape[1:])) for a in r.signals.values())
        assert written == params.signal_width(p), name


# ---------------------------------------------------------------- feasibility
def _fd(y: np.ndarray, dt: float) -> np.ndarray:
    """Central differences (one-sided at the ends)."""
    return np.gradient(y, dt, axis=0, edge_order=2)


def test_tau_needed_pendulum_closed_form() -> None:
    """(3.30) along y_d = sin t: tau = -sin t + 5 sin^3 t + 2 cos t (g = 1)."""
    require_core()
    p = load_experiment("pendulum").resolve()["pd"]
    r = simulate(p, weights_for(p, 0), "c")
    t = r.t
    closed = -np.sin(t) + 5.0 * np.sin(t) ** 3 + 2.0 * np.cos(t)
    np.testing.assert_allclose(r.signals["tau_needed"], closed, rtol=0, atol=1e-12)
    m = case_metrics(p, r)
    assert m["tau_needed1_peak"] == pytest.approx(np.max(np.abs(closed)), abs=1e-12)
    assert m["tau_needed1_out_frac"] == float(np.mean(np.abs(closed) > 5.0)) == 0.0


def _twolink_model(tl: params.TwoLink, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(q) and the velocity terms from the Lagrangian of two point masses (Fig. 4.2), written here."""
    m1, m2, l1, l2 = tl.m1, tl.m2, tl.l1, tl.l2
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    M = np.array([[(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2, m2 * l2**2 + m2 * l1 * l2 * c2],
                  [m2 * l2**2 + m2 * l1 * l2 * c2, m2 * l2**2]])
    h = m2 * l1 * l2 * s2
    cor = np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2), h * qd[0] ** 2])
    return M, cor


@pytest.mark.parametrize("name", SHIPPED)
def test_tau_needed_against_finite_differences_of_the_plant(name: str) -> None:
    """Applied along x_d, tau_needed makes the plant's acceleration equal the reference's, where the
    reference's acceleration is taken by finite differences of its recorded velocity."""
    require_core()
    for case, p in load_experiment(name).resolve().items():
        p = p.replace(t_final=min(p.t_final, 6.0))
        r = simulate(p, weights_for(p, 0), "c")
        nj, dt = p.nj, p.dt
        xd = r.signals["xd"]
        q, qd = xd[:, :nj], xd[:, nj:]
        qdd_fd = _fd(qd, dt)
        tn = r.signals["tau_needed"].reshape(-1, nj)
        if p.plant == "pendulum":
            a, b, g = p.pendulum.a, p.pendulum.b, p.pendulum.g
            acc = (-a * q[:, 0] ** 3 - b * qd[:, 0] + g * tn[:, 0]).reshape(-1, 1)
        elif p.plant == "flexible":
            acc = (-p.flexible.d * qd[:, 0] + p.flexible.g * tn[:, 0]).reshape(-1, 1)
        elif p.plant == "flexible_arm":  # the rigid-body row of (6.45) with q_f = 0: M_rr q'' + D_rr q' = tau
            acc = ((tn[:, 0] - p.flexible_arm.D[0] * qd[:, 0]) / p.flexible_arm.M[0]).reshape(-1, 1)
        else:
            acc = np.empty_like(q)
            for k in range(q.shape[0]):
                t = k * dt
                td = np.array([p.twolink.td_amp[0] * math.sin(p.twolink.td_omega * t),
                               p.twolink.td_amp[1] * math.cos(p.twolink.td_omega * t)])
                M, cor = _twolink_model(p.twolink, q[k], qd[k])
                acc[k] = np.linalg.solve(M, tn[k] - cor - td)
        inner = slice(2, -2)
        if p.reference.kind == "bangbang":  # the acceleration jumps at each switch: compare away from them
            jump = np.abs(np.diff(qdd_fd, axis=0, prepend=qdd_fd[:1])) > 1e-3
            smooth = ~np.convolve(jump.any(axis=1), np.ones(5), mode="same").astype(bool)
            err = np.abs(acc - qdd_fd)[smooth]
        else:
            err = np.abs(acc - qdd_fd)[inner]
        assert err.max() < 5e-6, (name, case, err.max())  # O(dt^2) of the finite differences


def test_feasibility_figures_of_the_shipped_experiments() -> None:
    """Peak torque each reference needs, from closed forms written here (not from our output)."""
    require_core()
    t = np.arange(0, 20.0 + 5e-4, 1e-3)
    expect = {"pendulum": [np.max(np.abs(-np.sin(t) + 5 * np.sin(t) ** 3 + 2 * np.cos(t)))]}
    tl = params.defaults("twolink").twolink
    peaks = np.zeros(2)
    for tk in t:
        q = np.array([np.sin(tk), np.cos(tk)])
        qd = np.array([np.cos(tk), -np.sin(tk)])
        M, cor = _twolink_model(tl, q, qd)
        tau = M @ (-q) + cor + np.array([2 * np.sin(tk), 2 * np.cos(tk)])
        peaks = np.maximum(peaks, np.abs(tau))
    expect["twolink"] = list(peaks)
    t18 = np.arange(0, 18.0 + 5e-4, 1e-3)
    expect["flexible_sine"] = [np.max(np.abs((-np.sin(t18) + 0.0091 * np.cos(t18)) / 0.4541))]
    expect["flexible_accel"] = [(4 * 1.0 / 2.0**2 + 0.0091 * 2 * 1.0 / 2.0) / 0.4541]  # a + d*v_max at the switch
    for name, peaks_expected in expect.items():
        for case, p in load_experiment(name).resolve().items():
            r = simulate(p, weights_for(p, 0), "c")
            m = case_metrics(p, r)
            for j, pk in enumerate(peaks_expected):
                assert m[f"tau_needed{j + 1}_peak"] == pytest.approx(pk, rel=2e-4), (name, case, j)
                assert m[f"tau_needed{j + 1}_out_frac"] == 0.0
    # below the limits everywhere, but close: 4.14/5, 8.65/10, 2.20/2.5, 2.22/2.5
    assert 4.1 < expect["pendulum"][0] < 4.2 and 8.6 < expect["twolink"][0] < 8.7


def test_infeasible_profile_is_reported() -> None:
    """A faster bang-bang profile needs more than tau_max: out_frac > 0, as the closed form says."""
    require_core()
    p = load_experiment("flexible_accel").resolve()["pd"].replace(reference={"T": 1.8}, t_final=4.0)
    m = case_metrics(p, simulate(p, weights_for(p, 0), "c"))
    a = 4 * 1.0 / 1.8**2
    assert m["tau_needed1_peak"] == pytest.approx((a + 0.0091 * a * 0.9) / 0.4541, rel=1e-3)
    assert m["tau_needed1_peak"] > 2.5 and m["tau_needed1_out_frac"] > 0.0


def test_open_loop_uses_the_same_hook() -> None:
    require_core()
    p = load_experiment("flexible_accel").resolve()["open_loop"]
    r = simulate(p, weights_for(p, 0), "c")
    np.testing.assert_array_equal(r.signals["u"], r.signals["tau_needed"])


def test_reference_plant_modules_agree_with_the_core_inverse() -> None:
    require_core()
    out = ffi.new("double[2]")
    for mod, base in ((plant_pendulum, "pendulum"), (plant_twolink, "twolink"), (plant_flexible, "flexible")):
        p = params.base(base)
        ref = reference_rows(p)[::997]
        for k, row in enumerate(ref):
            t = 997 * k * p.dt
            assert lib.sx_inverse_dynamics(to_c_params(p), t, ffi.new("double[]", list(row)), out) == 0
            assert list(out)[: p.nj] == mod.inverse(p, t, list(row))


# -------------------------------------------------------------- Python API
def test_api_run_in_memory_matches_the_cli_engine(tmp_path: Path) -> None:
    require_core()
    res = satexp.run("pendulum", seed=3, overrides={"t_final": 2.0})
    assert res.status == "ok" and res.run_id is None and list(res) == ["pd", "nn"]
    nn = res["nn"]
    assert isinstance(nn.params, Params) and nn.params.t_final == 2.0
    direct = simulate(nn.params, weights_for(nn.params, 3), "c")
    np.testing.assert_array_equal(nn.signals["e"], direct.signals["e"])
    assert nn.metrics["e1_rms"] == pytest.approx(float(np.sqrt(np.mean(direct.signals["e"][:, 0] ** 2))), rel=1e-15)
    stored = satexp.run("pendulum", seed=3, overrides=["t_final=2"], runs_dir=tmp_path)
    assert stored.run_id and (tmp_path / "registry.sqlite").is_file()
    np.testing.assert_array_equal(stored["nn"].signals["e"], nn.signals["e"])
    assert stored["nn"].metrics["e1_rms"] == nn.metrics["e1_rms"]


def test_api_errors_are_one_line() -> None:
    from satexp.errors import SatexpError

    with pytest.raises(SatexpError, match=r"^--set controller.Kv=\[1, 2\]: controller.Kv: "):
        satexp.run("pendulum", overrides={"controller.Kv": [1, 2]})
    with pytest.raises(SatexpError, match="unknown experiment 'nope'"):
        satexp.run("nope")
    p = params.defaults("pendulum").replace(dt=-1.0)
    with pytest.raises(ParamError, match=r"^Params: dt: must be > 0"):
        satexp.simulate(p)


def test_api_simulate_takes_a_seed_or_weights() -> None:
    require_core()
    p = params.defaults("pendulum").replace(t_final=1.0, nn={"on": True})
    a = satexp.simulate(p, 5)
    b = satexp.simulate(p, weights_for(p, 5), engine="python")
    np.testing.assert_array_equal(a.signals["u"], b.signals["u"])


def test_every_kinds_validate_agrees_with_its_c_check() -> None:
    """For every field a kind owns (satexp.blocks.field_owners), set to 0, -1, NaN or inf in turn:
    Python's validate() refuses it exactly when the C core's check does (so a Params built in code
    gets the one-line ParamError, never a CoreError from sx_sim_init)."""
    import copy

    from satexp import blocks
    from satexp.engines.cbinding import _example, _fill_struct

    require_core()
    disagree = []
    for path, (blk, kind) in blocks.field_owners().items():
        if blk == "plant":
            p0 = _example(kind)
        else:
            p0 = params.defaults("pendulum")
            if blk == "actuator":
                p0.actuator.kind = kind
            elif blk == "sensor":
                p0.sensor.kind = kind
            else:
                p0.controller.law = kind
        table, name = path.split(".")
        for v in (0.0, -1.0, math.nan, math.inf):
            p = copy.deepcopy(p0)
            cur = getattr(getattr(p, table), name)
            if isinstance(cur, str):
                continue
            setattr(getattr(p, table), name, [v] * len(cur) if isinstance(cur, list) else v)
            c = ffi.new("sx_params *")
            _fill_struct(c[0], p, ffi.typeof("sx_params"), "")
            py_ok, c_ok = not p.errors(), lib.sx_params_check(c) == 0
            if py_ok != c_ok:
                disagree.append(f"{path} = {v}: Python {'accepts' if py_ok else 'refuses'}, C {'accepts' if c_ok else 'refuses'}")
    assert not disagree, "\n".join(disagree)
