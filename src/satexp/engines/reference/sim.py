"""The sampled-data loop: the mirror of ``sx_sim.c``; it only composes the blocks.

One sample (mdlOutputs, :func:`output`): law -> NN compensator -> actuator
(one channel per joint) -> the fast loop where the plant has a fast
subsystem; every input of the next RK4 step is held (zero-order hold).
Then (mdlDerivatives, :func:`advance`) one RK4 step of [plant | controller],
the closed-form RK4 of the weights, and the actuator's state is committed.
The state layout is :func:`satexp.core.params.sizes` (the rule of
``sx_sim_sizes``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...blocks import ACTUATORS, LAWS, PLANTS, SENSORS
from ...core.params import Params, Sizes, sensor_seed, sizes
from ...core.result import SimResult, divergence_message
from ...core.signals import catalogue
from ...core.weights import Weights
from . import fast
from ...blocks.linalg import Vec, norm
from .nn import comp_output, tuning_rk4
from .rk4 import RhsError, rk4_step


@dataclass
class Held:
    """Inputs held over one RK4 step (zero-order hold), set by :func:`output`."""

    u: Vec = field(default_factory=list)  # actuator outputs = plant inputs
    cmd: Vec = field(default_factory=list)  # commands into the actuator
    uest: float = 0.0
    a: Vec = field(default_factory=list)
    c: float = 0.0
    aF: float = 0.0
    cF: float = 0.0
    sigma: Vec = field(default_factory=list)
    sigmaF: Vec = field(default_factory=list)
    uF: float = 0.0
    t: float = 0.0
    law: Vec = field(default_factory=list)  # the law's held inputs (sim->h_law)


@dataclass
class Instance:
    """Everything one run holds: params, layout, blocks, first layers, state."""

    p: Params
    z: Sizes
    plant: object
    law: object
    act: object
    V: Vec
    v0: Vec
    VF: Vec
    vF0: Vec
    AS: Vec
    KH: Vec
    s: Vec
    act_state: list[Vec]
    uF_prev: float
    wnorm0: float
    wfnorm0: float
    sens: object = None  # the sensor kind's module (blocks.SENSORS)
    sens_state: Vec = field(default_factory=list)
    noise_seed: int = 0  # the sensor's stream (sensor.seed, or the run's seed)


def init(p: Params, w: Weights) -> Instance:
    """mdlInitializeSizes + mdlInitializeConditions (``sx_sim_init`` + ``sx_sim_reset``)."""
    z = sizes(p)
    plant = PLANTS[p.plant]
    act = ACTUATORS[p.actuator.kind]
    s = [0.0] * z.nstate
    s[0:z.nx] = plant.init(p)
    if z.nfast:
        s[z.off_c:z.off_c + 4] = [float(v) for v in p.fast.zeta_hat0]
        s[z.off_WF:z.off_WF + z.nwf] = w.WF0.ravel().tolist()
    s[z.off_W:z.off_W + z.nw] = w.W0.ravel().tolist()
    law = LAWS[p.controller.law]
    if z.nlaw:
        s[z.off_law:z.off_law + z.nlaw] = law.init(p)
    inst = Instance(p=p, z=z, plant=plant, law=LAWS[p.controller.law], act=act,
                    V=w.V.ravel().tolist(), v0=w.v0.tolist(), VF=w.VF.ravel().tolist(), vF0=w.vF0.tolist(),
                    AS=fast.A_S(p) if z.nfast else [], KH=fast.KH(p) if z.nfast else [], s=s,
                    act_state=[act.reset(p.actuator) for _ in range(z.nu)], uF_prev=float(p.fast.uF0),
                    wnorm0=norm(s[z.off_W:z.off_WF]), wfnorm0=norm(s[z.off_WF:z.nstate]) if z.nfast else 0.0)
    inst.sens = SENSORS[p.sensor.kind]
    inst.noise_seed = sensor_seed(p, getattr(w, "noise_seed", 0))
    if inst.sens.NOISY:  # type: ignore[attr-defined]
        inst.sens_state = inst.sens.reset(p.sensor, inst.noise_seed, z.nj, z.nx)  # type: ignore[attr-defined]
    return inst


Signals = dict[str, "Vec | float"]


def output(inst: Instance, ref: Vec, k: int, held: Held) -> Signals:
    """mdlOutputs: every control of one sample from the state and the reference row.

    Fills ``held`` (the zero-order-hold inputs of the next step) and returns
    the sample's signals.  Changes no state.
    """
    p, z, s = inst.p, inst.z, inst.s
    t = k * p.dt
    x = s[0:z.nx]
    tau_needed = inst.plant.inverse(p, t, ref)  # type: ignore[attr-defined]  # feasibility
    xm = x  # what the controller side reads: the sensor's y = x + n_k (none: x itself)
    if inst.sens.NOISY:  # type: ignore[attr-defined]
        n = inst.sens.output(p.sensor, inst.noise_seed, z.nj, z.nx, inst.sens_state, k)  # type: ignore[attr-defined]
        xm = [x[i] + n[i] for i in range(z.nx)]
    if z.nlaw:  # a law with states reads them from the controller part (sx_law_ops)
        lo = inst.law.output(p, inst.plant, xm, ref, s[z.off_law:z.off_law + z.nlaw])  # type: ignore[attr-defined]
        held.law = lo["held"]  # type: ignore[assignment]
    else:
        lo = inst.law.output(p, inst.plant, xm, ref)  # type: ignore[attr-defined]
    W = s[z.off_W:z.off_WF]
    held.sigma, nn = comp_output(p.nn.on, inst.V, inst.v0, z.nn_in, p.nn.n_hidden, z.nj, W, lo["xnn"])  # type: ignore[arg-type]
    w = lo["w"]
    assert isinstance(w, list)
    u = list(tau_needed) if p.controller.open_loop else [w[j] - nn[j] for j in range(z.nj)]
    tau = [inst.act.output(p.actuator, inst.act_state[j], t, u[j]) for j in range(z.nj)]  # type: ignore[attr-defined]
    held.u, held.cmd, held.t = list(tau), list(u), t
    held.a, held.c = lo["a"], lo["c"]  # type: ignore[assignment]
    out: Signals = {"t": t, "x": x[0:z.ny], "xd": lo["xd"], "e": lo["e"], "r": lo["r"], "w": w, "v": lo["v"],  # type: ignore[dict-item]
                    "u": u, "tau": tau, "delta": [tau[j] - u[j] for j in range(z.nj)], "nn_out": nn,
                    "tau_needed": tau_needed,
                    "nn_wnorm": norm(W) if p.nn.on else inst.wnorm0, "nn_W": list(W)}
    if z.nfast:
        WF = s[z.off_WF:z.nstate]
        ch = inst.plant.fast_in  # type: ignore[attr-defined]  # the plant's input channel of the fast torque
        shared = ch < z.nj
        fo = fast.output(p, inst.plant, inst.KH, inst.VF, inst.vF0, xm, s[z.off_c:z.off_c + 4], WF,
                         tau[ch] if shared else tau[0], u[ch] if shared else 0.0, inst.uF_prev,
                         inst.act, inst.act_state[ch], t, x_true=x if xm is not x else None)
        if shared:
            held.u[ch], held.cmd[ch] = fo["u_in"], fo["cmd_in"]  # type: ignore[assignment, call-overload]
        else:
            held.u.append(fo["u_in"])  # type: ignore[arg-type]
            held.cmd.append(fo["cmd_in"])  # type: ignore[arg-type]
        held.uest, held.aF, held.cF, held.uF = fo["uest"], fo["aF"], fo["cF"], fo["u_F"]  # type: ignore[assignment]
        held.sigmaF = fo["sigmaF"]  # type: ignore[assignment]
        for key in ("zeta", "zeta_hat", "zeta_tilde", "xi_bar", "qf", "qf_dot", "w_F", "v_F", "u_F", "tau_F",
                    "delta_F", "nnf_out", "tip"):
            out[key] = fo[key]  # type: ignore[assignment]
        out["nnf_wnorm"] = norm(WF) if p.nnf.on else inst.wfnorm0
        out["nnf_W"] = list(WF)
    for sig in inst.law.SIGNALS:  # type: ignore[attr-defined]  # signals the law adds (the PID's u_i)
        out[sig.name] = lo[sig.name]  # type: ignore[assignment]
    for sig in inst.plant.SIGNALS:  # type: ignore[attr-defined]  # states the plant shows (sx_signal_desc, SX_SRC_PLANT)
        out[sig.name] = x[sig.state:sig.state + len(sig.component_labels(z.nj))]
    if xm is not x:  # the sensor's signal: the measured state
        out["y"] = xm
    return out


def derivative(inst: Instance, held: Held, t: float, y: Vec) -> Vec:
    """mdlDerivatives: d/dt of [plant | controller] with the held inputs."""
    p, z = inst.p, inst.z
    ds = inst.plant.rhs(p, t, y[0:z.nx], held.u)  # type: ignore[attr-defined]
    if z.nfast:
        ds = ds + fast.rhs(p, inst.AS, y[z.off_c:z.off_c + 4], held.uest)
    if z.nlaw:
        ds = ds + inst.law.rhs(p, held.law, y[z.off_law:z.off_law + z.nlaw])  # type: ignore[attr-defined]
    return ds


def advance(inst: Instance, held: Held, k: int) -> None:
    """One RK4 step of dt of every continuous state, then commit the actuator's state."""
    p, z, s = inst.p, inst.z, inst.s
    if z.nlaw and hasattr(inst.law, "commit"):  # the law's discrete update, before the step
        s[z.off_law:z.off_law + z.nlaw] = inst.law.commit(p, held.law, s[z.off_law:z.off_law + z.nlaw])  # type: ignore[attr-defined]
    dyn = rk4_step(lambda tt, y: derivative(inst, held, tt, y), k * p.dt, p.dt, s[0:z.nrk])
    W = s[z.off_W:z.off_WF]
    if p.nn.on:
        W = tuning_rk4(W, p.nn.n_hidden, z.nj, held.sigma, held.a, held.c, p.dt)
    WF = s[z.off_WF:z.nstate]
    if z.nfast and p.nnf.on:
        WF = tuning_rk4(WF, p.nnf.n_hidden, 1, held.sigmaF, [held.aF], held.cF, p.dt)
    inst.s = dyn + W + WF
    inst.act_state = [inst.act.commit(p.actuator, inst.act_state[i], held.t, held.cmd[i], held.u[i])  # type: ignore[attr-defined]
                      for i in range(z.nu)]
    inst.uF_prev = held.uF
    if inst.sens.NOISY:  # type: ignore[attr-defined]  # the sensor's state, to sample k + 1
        inst.sens_state = inst.sens.commit(p.sensor, inst.noise_seed, z.nj, z.nx, p.dt, inst.sens_state, k + 1)  # type: ignore[attr-defined]


def diverged(inst: Instance) -> bool:
    """Non-finite state, or |plant state| beyond ``p.bound`` (> 0) (``sx_sim_advance``)."""
    p, z, s = inst.p, inst.z, inst.s
    if not all(math.isfinite(v) for v in s[0:z.nrk]):
        return True
    if p.nn.on and not all(math.isfinite(v) for v in s[z.off_W:z.off_WF]):
        return True
    if z.nfast and p.nnf.on and not all(math.isfinite(v) for v in s[z.off_WF:z.nstate]):
        return True
    return p.bound > 0.0 and any(abs(v) > p.bound for v in s[0:z.nx])


def simulate_reference(p: Params, w: Weights, ref: np.ndarray) -> SimResult:
    """Run the whole horizon with the reference engine.

    Parameters
    ----------
    p : Params
        Checked here unless already validated (:meth:`~satexp.core.params.Params.ensure_valid`).
    w : Weights
        The same arrays the C engine gets.
    ref : ndarray, shape (n, 3*nj)
        Reference rows (:func:`satexp.core.trajectory.reference_rows`).

    Returns
    -------
    SimResult
        On a numerical overflow or a non-finite state, ``status="diverged"``
        with the samples computed so far, as the C engine.
    """
    p.ensure_valid()
    inst = init(p, w)
    z = inst.z
    held = Held()
    n = ref.shape[0]
    rows: list[Signals] = []
    status, message = "ok", ""
    ref_rows = ref.tolist()
    try:
        for k in range(n):
            try:
                out = output(inst, ref_rows[k], k, held)
            except (OverflowError, ZeroDivisionError, RhsError):
                status, message = "diverged", divergence_message(p, k, np.array(inst.s))
                break
            rows.append(out)
            u_all = out["u"]
            assert isinstance(u_all, list)
            if not all(math.isfinite(v) for v in u_all) or not math.isfinite(float(out.get("u_F", 0.0))):  # type: ignore[arg-type]
                status, message = "diverged", divergence_message(p, k + 1, np.array(inst.s))
                break
            if k + 1 == n:
                break
            try:
                advance(inst, held, k)
            except (OverflowError, ZeroDivisionError, RhsError):
                status, message = "diverged", divergence_message(p, k + 1, np.array(inst.s))
                break
            if diverged(inst):
                status, message = "diverged", divergence_message(p, k + 1, np.array(inst.s))
                break
    except KeyboardInterrupt:  # keep what was computed (the C engine's run is a single call)
        status, message = "interrupted", f"interrupted at t = {len(rows) * p.dt:.3f} s"
    m = len(rows)
    signals: dict[str, np.ndarray] = {}
    for info in catalogue(p):
        col = np.array([rows[i][info.name] for i in range(m)], dtype=np.float64).reshape(m, -1)
        signals[info.name] = col if (info.width > 1 or info.name in ("nn_W", "nnf_W")) else col[:, 0].copy()
    s = inst.s
    wf = {"W": np.array(s[z.off_W:z.off_WF]).reshape(p.nn.n_hidden + 1, z.nj)}
    if z.nfast:
        wf["WF"] = np.array(s[z.off_WF:z.nstate]).reshape(p.nnf.n_hidden + 1, 1)
    t = np.array([rows[i]["t"] for i in range(m)], dtype=np.float64)
    return SimResult(t=t, signals=signals, status=status, message=message, engine="python", weights_final=wf)
