"""Benchmark of the simulation core (issue 2): C engine vs numpy reference vs python-control.

Run: ``python benchmarks/bench_core.py`` (after ``make``); ``--blocks`` runs only
the section of issue 8 (each PID anti-windup scheme and actuator model against
the PD loop on the same plant).  Everything is timed
side by side in one process; ratios are what to read, not absolute times.

Goals:
  * C >= 200x faster than the numpy reference, flexible link with both NNs;
  * C >= 1000x faster than python-control's input_output_response, pendulum PD loop;
  * < 0.5 us per sample step, flexible link with both NNs (time of sx_sim_run alone);
  * callgrind's instructions per step of that loop at most 5 % above the count before
    the composable-blocks refactor (7245, measured at commit 27b46ce with the same
    program written against the old header).
"""

from __future__ import annotations

import shutil
import statistics
import sys
import time
from typing import Callable

import numpy as np

import _timing
from _timing import ROOT

sys.path.insert(0, str(ROOT / "src"))

from satexp.core import params  # noqa: E402
from satexp.engines import simulate  # noqa: E402
from satexp.engines.cbinding import CoreSim, ffi, lib  # noqa: E402
from satexp.core.trajectory import reference_rows, sample_times  # noqa: E402
from satexp.core.weights import weights_for  # noqa: E402


def median_time(fn: Callable[[], object], repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def flexible_nn() -> params.Params:
    p = params.defaults("flexible")
    p.nn.on = p.nnf.on = p.fast.robust = True
    return p


def bare_run_time(p: params.Params, repeat: int = 50) -> float:
    """Median time of the sx_sim_run call alone, every signal written into the
    engine's own column layout (allocated once, so page faults are not counted)."""
    w = weights_for(p, 0)
    sim = CoreSim(p, w)
    ref = reference_rows(p)
    n = ref.shape[0]
    _cols, _t, sig = sim.columns(n)
    done = ffi.new("long *")
    rp = ffi.cast("double *", ffi.from_buffer(ref))

    def once() -> None:
        sim.reset()
        lib.sx_sim_run(sim.sim, n, rp, sig, done)

    return median_time(once, repeat)


def _pd_tau(t: float, x: np.ndarray) -> float:
    """PD law (3.9) of Sec. 3.5 through the actuator (3.31): fhat = f, g = 1, Kv = 10, K = [2, 1]."""
    e0, e1 = x[0] - np.sin(t), x[1] - np.cos(t)
    r = 2.0 * e0 + e1
    f = -5.0 * x[0] ** 3 - 2.0 * x[1]
    w = -f - (np.sin(t) + 2.0 * e1) - 10.0 * r
    return min(max(w, -5.0), 5.0)


def control_pendulum_pd_sampled(p: params.Params) -> Callable[[], object]:
    """The same sampled-data loop as the core, as a python-control discrete-time
    nonlinear system: each update holds the PD torque and takes one RK4 step of (3.30)."""
    import control as ct

    dt = p.dt

    def plant(x: np.ndarray, tau: float) -> np.ndarray:
        return np.array([x[1], -5.0 * x[0] ** 3 - 2.0 * x[1] + tau])

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, prm: dict) -> np.ndarray:
        tau = _pd_tau(t, x)
        k1 = plant(x, tau)
        k2 = plant(x + dt / 2 * k1, tau)
        k3 = plant(x + dt / 2 * k2, tau)
        k4 = plant(x + dt * k3, tau)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    sys_ = ct.nlsys(updfcn, None, inputs=0, outputs=2, states=2, dt=dt, name="pendulum_pd_zoh")
    T = sample_times(p)
    return lambda: ct.input_output_response(sys_, T, 0, X0=[0.0, 0.0])


def control_pendulum_pd_continuous(p: params.Params) -> Callable[[], object]:
    """The continuous-time version of the loop (no hold), python-control's default RK45."""
    import control as ct

    def updfcn(t: float, x: np.ndarray, u: np.ndarray, prm: dict) -> np.ndarray:
        return np.array([x[1], -5.0 * x[0] ** 3 - 2.0 * x[1] + _pd_tau(t, x)])

    sys_ = ct.nlsys(updfcn, None, inputs=0, outputs=2, states=2, name="pendulum_pd")
    T = sample_times(p)
    return lambda: ct.input_output_response(sys_, T, 0, X0=[0.0, 0.0])


def main() -> None:
    rows = []
    pf = flexible_nn()
    wf = weights_for(pf, 0)
    t_bare = bare_run_time(pf)
    t_c = median_time(lambda: simulate(pf, wf, "c"), 30)
    t_py = median_time(lambda: simulate(pf, wf, "python"), 3)
    n = pf.n_samples
    rows.append(("flexible, both NNs", "C engine (simulate)", t_c, t_c / n))
    rows.append(("flexible, both NNs", "C sx_sim_run alone", t_bare, t_bare / n))
    rows.append(("flexible, both NNs", "numpy reference", t_py, t_py / n))

    pp = params.defaults("pendulum")
    wp = weights_for(pp, 0)
    tp_bare = bare_run_time(pp)
    tp_c = median_time(lambda: simulate(pp, wp, "c"), 30)
    tp_py = median_time(lambda: simulate(pp, wp, "python"), 3)
    tp_ct = median_time(control_pendulum_pd_sampled(pp), 3)
    tp_cc = median_time(control_pendulum_pd_continuous(pp), 3)
    npn = pp.n_samples
    rows.append(("pendulum PD", "C engine (simulate)", tp_c, tp_c / npn))
    rows.append(("pendulum PD", "numpy reference", tp_py, tp_py / npn))
    rows.append(("pendulum PD", "C sx_sim_run alone", tp_bare, tp_bare / npn))
    rows.append(("pendulum PD", "python-control, same sampled loop", tp_ct, tp_ct / npn))
    rows.append(("pendulum PD", "python-control, continuous RK45", tp_cc, tp_cc / npn))

    print(f"{'case':22s} {'engine':40s} {'per run':>12s} {'per step':>12s}")
    for case, eng, t, ts in rows:
        print(f"{case:22s} {eng:40s} {t * 1e3:10.3f}ms {ts * 1e6:10.3f}us")
    r1 = t_py / t_c
    r2 = tp_ct / tp_c
    r3 = tp_cc / tp_c
    per_step = t_bare / n * 1e6
    print()
    print(f"C vs numpy reference, flexible both NNs: {r1:8.0f}x   (goal >= 200x: {'met' if r1 >= 200 else 'NOT met'})")
    print(f"C vs python-control, pendulum PD:        {r2:8.0f}x   (goal >= 1000x: {'met' if r2 >= 1000 else 'NOT met'}; same sampled-data loop)")
    print(f"C vs python-control continuous RK45:     {r3:8.0f}x   (informative: a different, adaptive integration of the loop)")
    print(f"C per sample step, flexible both NNs:    {per_step:8.3f}us (goal < 0.5 us: {'met' if per_step < 0.5 else 'NOT met'})")
    print(f"(C end-to-end per step incl. Python setup: {t_c / n * 1e6:.3f} us)")


INSTR_BEFORE = 7245  # callgrind Ir per step of sx_sim_run before the refactor (same program, old API)


def callgrind_per_step() -> float | None:
    """Instructions per sample step of ``sx_sim_run`` (callgrind; None without valgrind)."""
    if not shutil.which("valgrind") or not shutil.which("cc"):
        return None
    if not (ROOT / "build" / "libsatexp.a").is_file():
        return None
    return _timing.callgrind_per_step(ROOT)


def main_callgrind() -> None:
    ir = callgrind_per_step()
    if ir is None:
        print("callgrind: valgrind or build/libsatexp.a missing (run `make`)")
        return
    ratio = ir / INSTR_BEFORE
    print(f"callgrind instructions per step, flexible both NNs: {ir:.0f} (before the refactor {INSTR_BEFORE}; "
          f"{100 * (ratio - 1):+.1f} %, goal <= +5 %: {'met' if ratio <= 1.05 else 'NOT met'})")


def blocks() -> None:
    """Issue 8: cost per step of each PID anti-windup scheme and each actuator model, against the
    PD loop on the same plant (sx_sim_run alone, the experiments' cases, 20 s at dt = 1e-3)."""
    from satexp.experiments import load_experiment

    aw = load_experiment("antiwindup")
    act = load_experiment("actuators")
    print(f"{'plant':10s} {'block':28s} {'per step':>10s} {'vs PD':>8s}")
    for plant, spec, names in (
        ("pendulum", aw, ["pend_pd"] + [f"pend_{s}" for s in params.ANTIWINDUP]),
        ("twolink", aw, ["arm_pd"] + [f"arm_{s}" for s in params.ANTIWINDUP]),
        ("flexible", aw, ["flex_pd"] + [f"flex_{s}" for s in params.ANTIWINDUP]),
        ("pendulum", act, [f"pend-{a}_pd" for a in ("sat", "deadzone", "backlash", "rate", "lock")]),
    ):
        cases = spec.resolve(cases=names)
        t_pd = 0.0
        for i, name in enumerate(names):
            p = cases[name]
            p.t_final = 20.0
            t = bare_run_time(p, repeat=30) / p.n_samples
            if i == 0:
                t_pd = t
            label = (f"PID {p.controller.antiwindup}" if p.controller.law == "pid"
                     else f"PD, actuator {p.actuator.kind}")
            print(f"{plant:10s} {label:28s} {t * 1e9:8.1f}ns {t / t_pd:7.2f}x")


if __name__ == "__main__":
    if "--blocks" not in sys.argv:
        main()
        main_callgrind()
        print()
    blocks()
