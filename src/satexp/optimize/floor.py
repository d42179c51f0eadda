"""The optimal-control floor: the smallest tracking error any input inside the limits can achieve.

``satexp floor EXP --case C`` (and :func:`satexp.floor`) solves, with CasADi
and IPOPT, the direct optimal-control problem in the simulator's own
discretisation:

    minimise   J = sum_{k=0}^{n-1} sum_j w_j (q_j(t_k) - q_d,j(t_k))^2
    over       tau_0, ..., tau_{n-2}   (held over each dt: zero-order hold)
    subject to x_{k+1} = RK4_dt(x_k, tau_k, t_k)   (one step per sample, the
               disturbance (4.27) at the RK4 stage times t_k, t_k + dt/2, t_k + dt),
               x_0 = the simulator's initial state,
               tau_min <= tau_k <= tau_max (the actuator's output range),

with the same samples t_k = k dt (k = 0..n-1) and the same reference rows as a
run, so ``sqrt(J / (n nj))`` (all w_j = 1) is directly the ``e_rms`` metric of
any controller (docs/metrics.md).  The formulation is multiple shooting
(states and inputs are both decision variables, the RK4 steps equality
constraints: sparse, and well conditioned even for the coupled arm's
355 rad/s mode); the RK4 step is one CasADi function mapped over the horizon.

Warm start: the controllers of the comparison are run first (with satexp,
the seed given) and IPOPT starts from the input and state sequence of the
best one.  The solution's input is then simulated again from x_0 (RK4 as
above) and its cost taken from that trajectory; if it were above the best
controller (a failed or early-stopped solve), the best controller's own
sequence is kept: the floor never ends above a controller that was run.

Actuators: ``saturation`` and ``deadzone`` can deliver any output in
[tau_min, tau_max] (exact); ``rate_limit`` adds |tau_k - tau_{k-1}| <=
rate dt with tau_{-1} = 0 (exact); ``lock_in_place`` holds the output from
t_fail on (exact); ``backlash`` is relaxed to [tau_min, tau_max] (a valid lower
bound, ``floor_exact = 0``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.params import Params, pid_base_law
from ..core.trajectory import reference_rows, sample_times
from ..errors import SatexpError
from .models import FLOOR_PLANTS, Model, model, rk4_function, simulate_inputs

SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
EXACT_ACTUATORS = ("saturation", "deadzone", "rate_limit", "lock_in_place")


class FloorError(SatexpError):
    """The floor cannot be set up or solved (one line)."""


@dataclass
class FloorSolution:
    """The floor of one problem.

    Attributes
    ----------
    t : ndarray, shape (n,)
    X : ndarray, shape (n, nx)
        x*: the optimal state sequence (re-simulated from x_0 with U).
    U : ndarray, shape (n, nu)
        tau*: the optimal input (the last row repeats the one before: it acts beyond the horizon).
    E : ndarray, shape (n, nj)
        e*: the position error, with the sign convention of the case's law.
    J : float
        Weighted sum of squared position errors.
    e_rms : float
        RMS position error over the samples and joints (unweighted), as the metric ``e_rms``.
    status : {"ok", "failed"}
    ipopt_status : str
    iterations : int
    solve_s, build_s : float
        IPOPT's wall time, and the time to build the NLP.
    source : {"ipopt", "warm start"}
        Which sequence the floor is.
    warm_J : float
        Cost of the warm start (inf without one).
    exact : bool
        The input set is the actuator's (False: a relaxation, still a lower bound).
    message : str
    """

    t: np.ndarray
    X: np.ndarray
    U: np.ndarray
    E: np.ndarray
    J: float
    e_rms: float
    status: str
    ipopt_status: str
    iterations: int
    solve_s: float
    build_s: float
    source: str
    warm_J: float
    exact: bool
    message: str = ""
    info: dict[str, Any] = field(default_factory=dict)


def error_sign(p: Params) -> float:
    """+1 where the law's e = x - x_d (Brunovsky (3.3)), -1 where e = q_d - q (Lagrange (4.2))."""
    law = p.controller.law
    if law == "pid":
        law = pid_base_law(p.plant)
    return -1.0 if law == "lagrange" else 1.0


def problem_key(p: Params) -> dict[str, Any]:
    """What the floor depends on: plant, its table, initial state, reference, actuator, dt, horizon."""
    d = p.to_dict()
    keys = ["plant", "dt", "t_final", "x0", "reference", "actuator", p.plant]
    if p.plant == "flexible_arm":
        keys.append("flexible")
    return {k: d[k] for k in keys if k in d}


def check_supported(p: Params, where: str = "") -> None:
    """One line when the floor cannot handle ``p``."""
    if p.plant not in FLOOR_PLANTS:
        raise FloorError(f"{where}plant {p.plant!r}: no floor model (floor plants: {', '.join(FLOOR_PLANTS)})")
    if p.actuator.kind not in EXACT_ACTUATORS + ("backlash",):
        raise FloorError(f"{where}actuator.kind {p.actuator.kind!r}: the floor supports "
                         f"{', '.join(EXACT_ACTUATORS)} and backlash (relaxed)")


def position_cost(E: np.ndarray, weights: np.ndarray) -> float:
    """J = sum_k sum_j w_j E[k, j]^2 (NaN rows: inf)."""
    E = np.asarray(E, dtype=np.float64).reshape(E.shape[0], -1)
    with np.errstate(over="ignore", invalid="ignore"):
        v = float(np.sum(weights.reshape(1, -1) * E * E))
    return v if math.isfinite(v) else math.inf


def controller_sequences(p: Params, signals: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """A run's plant input (n, nu) and optimised state (n, nx), as the floor's model sees them.

    The coupled arm has one shared actuator: its joint gets sat(u + u_F) = tau + tau_F,
    and its state is [x, q_f, q_f']; the reduced flexible model's slow loop gets tau.
    """
    m = model(p)
    n = np.asarray(signals["x"]).shape[0]
    U = np.asarray(signals["tau"], dtype=np.float64).reshape(n, -1)[:, : m.nu].copy()
    if p.plant == "flexible_arm":
        U = U + np.asarray(signals["tau_F"], dtype=np.float64).reshape(n, 1)
        X = np.hstack([signals["x"], signals["qf"], signals["qf_dot"]]).astype(np.float64)
    else:
        X = np.asarray(signals["x"], dtype=np.float64)[:, : m.nx].copy()
    return U, X


def _bounds(p: Params, N: int, nu: int) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full((nu, N), float(p.actuator.tau_min))
    hi = np.full((nu, N), float(p.actuator.tau_max))
    return lo, hi


def solve(p: Params, warm: tuple[np.ndarray, np.ndarray] | None = None, weights: list[float] | None = None,
          tol: float = 1e-9, max_iter: int = 1000, verbose: bool = False, jit: bool | None = None) -> FloorSolution:
    """Solve the floor of ``p`` with IPOPT (multiple shooting).

    Parameters
    ----------
    p : Params
        The plant, initial state, reference, actuator, dt and horizon (the controller is ignored).
    warm : (U, X), optional
        Warm start: input (n or n-1, nu) and state (n, nx) sequences, e.g.
        :func:`controller_sequences` of the best controller.  Default: zero input.
    weights : list of float, optional
        w_j per joint (default 1).
    tol, max_iter : IPOPT's ``tol`` and ``max_iter``.
    verbose : bool
        IPOPT's iteration log.
    jit : bool, optional
        Compile the NLP's functions: CasADi generates their C, ``cc -O1``
        builds it once per problem structure, cached in :func:`cache_dir`
        (about 30x faster derivatives than CasADi's virtual machine).
        Default: when a C compiler (``cc``) is on PATH and the problem is large
        (nx N >= 50 000: the two-link arm and the coupled arm over their horizons).

    Returns
    -------
    FloorSolution
        ``status="failed"`` (with IPOPT's status in ``message``) when IPOPT does
        not converge; the best feasible sequence found is still returned.

    Raises
    ------
    FloorError
        An unsupported plant or actuator, or bad weights.
    """
    import casadi as ca

    check_supported(p)
    t0 = time.perf_counter()
    m: Model = model(p)
    n = p.n_samples
    N = n - 1
    if N < 1:
        raise FloorError(f"t_final {p.t_final}: the horizon has no step")
    w = np.ones(m.nj) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (m.nj,) or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise FloorError(f"--weights {weights}: expected {m.nj} non-negative numbers, not all zero")
    t = sample_times(p)
    ref = reference_rows(p, t)
    YD = ref[:, : m.nj]
    F = rk4_function(m, p.dt)
    Xv = ca.MX.sym("X", m.nx, N)
    Uv = ca.MX.sym("U", m.nu, N)
    x0 = ca.DM(m.x0)
    Xprev = ca.horzcat(x0, Xv[:, : N - 1]) if N > 1 else x0
    Fm = F.map(N)
    # the sample times and the reference are parameters of the NLP, not constants in its graph
    # (so the JIT-compiled code does not embed O(N) literal arrays)
    pvar = ca.MX.sym("p", (1 + m.nj) * N)
    Pm = ca.reshape(pvar, 1 + m.nj, N)
    Pt, Pyd = Pm[0, :], Pm[1:, :]
    pval = np.concatenate([t[:N].reshape(1, -1), YD[1:].T], axis=0).T.ravel()  # column-major of [t; yd]
    defect = Fm(Xprev, Uv, Pt) - Xv
    E = Xv[: m.nj, :] - Pyd
    e0 = m.x0[: m.nj] - YD[0]
    J = ca.sum2(ca.mtimes(ca.DM(w.reshape(1, -1)), E * E)) + float(np.sum(w * e0 * e0))
    g = [ca.vec(defect)]
    lbg = [np.zeros(m.nx * N)]
    ubg = [np.zeros(m.nx * N)]
    a = p.actuator
    if a.kind == "rate_limit":  # |tau_k - tau_{k-1}| <= rate dt, tau_{-1} = 0 at t = 0 (sx_actuator.c)
        prev = ca.horzcat(ca.DM.zeros(m.nu, 1), Uv[:, : N - 1])
        g.append(ca.vec(Uv - prev))
        step = np.full(m.nu * N, a.rate * p.dt)
        step[: m.nu] = 0.0  # the first output is tau_prev = 0 (step rate * (0 - 0))
        lbg.append(-step)
        ubg.append(step)
    elif a.kind == "lock_in_place":  # the output before t_fail is held from t_fail on
        kf = int(np.searchsorted(t, a.t_fail, side="left"))
        if kf < N:
            held = Uv[:, kf - 1] if kf >= 1 else ca.DM.zeros(m.nu, 1)
            g.append(ca.vec(Uv[:, kf:] - ca.repmat(held, 1, N - kf)))
            lbg.append(np.zeros(m.nu * (N - kf)))
            ubg.append(np.zeros(m.nu * (N - kf)))
    wvar = ca.vertcat(ca.vec(Xv), ca.vec(Uv))
    lo_u, hi_u = _bounds(p, N, m.nu)
    lbx = np.concatenate([np.full(m.nx * N, -np.inf), lo_u.T.ravel()])
    ubx = np.concatenate([np.full(m.nx * N, np.inf), hi_u.T.ravel()])
    # initial guess: the warm start, else zero input simulated
    if warm is not None:
        U0 = np.asarray(warm[0], dtype=np.float64).reshape(-1, m.nu)[:N]
        X0 = np.asarray(warm[1], dtype=np.float64).reshape(-1, m.nx)
        if U0.shape[0] != N or X0.shape[0] != n:
            raise FloorError(f"warm start of {U0.shape[0]} inputs / {X0.shape[0]} states; expected {N} / {n}")
    else:
        U0 = np.clip(np.zeros((N, m.nu)), lo_u.T, hi_u.T)
        X0 = simulate_inputs(m, p.dt, U0)
    U0 = np.clip(U0, lo_u.T, hi_u.T)
    warm_J = position_cost(X0[:, : m.nj] - YD, w) if warm is not None else math.inf
    if not np.all(np.isfinite(X0)):
        X0 = np.nan_to_num(X0, nan=0.0, posinf=1e6, neginf=-1e6)
    winit = np.concatenate([X0[1:].T.ravel(order="F"), U0.T.ravel(order="F")])
    opts = {"print_time": False, "ipopt.print_level": 5 if verbose else 0, "ipopt.sb": "yes",
            "ipopt.tol": tol, "ipopt.max_iter": max_iter, "ipopt.mu_strategy": "adaptive"}
    if warm is not None:
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-6,
                     "ipopt.warm_start_bound_frac": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                     "ipopt.mu_init": 1e-3})
    import shutil

    if jit is None:  # compiling pays off on long horizons of the larger plants
        jit = shutil.which("cc") is not None and m.nx * N >= 50_000
    nlp = {"x": wvar, "p": pvar, "f": J, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("floor", "ipopt", nlp, opts)
    compiled = ""
    if jit:  # the NLP's functions as C, compiled once per problem structure and cached (docs/tuning.md)
        lib, compiled = _compiled(solver)
        solver = ca.nlpsol("floor", "ipopt", lib, opts)
    build_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver(x0=winit, p=pval, lbx=lbx, ubx=ubx, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    solve_s = time.perf_counter() - t1
    stats = solver.stats()
    ipopt_status = str(stats.get("return_status", "?"))
    iters = int(stats.get("iter_count", -1))
    wopt = np.asarray(sol["x"]).ravel()
    Uopt = wopt[m.nx * N:].reshape(N, m.nu)
    Uopt = np.clip(Uopt, lo_u.T, hi_u.T)  # IPOPT keeps bounds to within its tolerance
    if a.kind == "rate_limit" or a.kind == "lock_in_place":
        Uopt = _project(p, Uopt, t)
    Xs = simulate_inputs(m, p.dt, Uopt)
    Js = position_cost(Xs[:, : m.nj] - YD, w)
    ok = ipopt_status in SUCCESS
    source = "ipopt"
    if not (Js <= warm_J):
        if warm is not None:
            Uopt, Xs, Js, source = U0, X0, warm_J, "warm start"
    Ufull = np.vstack([Uopt, Uopt[-1:]])
    Epos = error_sign(p) * (Xs[:, : m.nj] - YD)
    nj_err = np.sqrt(np.mean(Epos * Epos)) if Epos.size else math.nan
    msg = "" if ok else (f"IPOPT: {ipopt_status} after {iters} iterations ({solve_s:.1f} s); "
                         f"the floor is the best sequence found ({source})")
    return FloorSolution(t=t, X=Xs, U=Ufull, E=Epos, J=Js, e_rms=float(nj_err), status="ok" if ok else "failed",
                         ipopt_status=ipopt_status, iterations=iters, solve_s=solve_s, build_s=build_s,
                         source=source, warm_J=warm_J, exact=p.actuator.kind in EXACT_ACTUATORS, message=msg,
                         info={"ipopt_J": float(sol["f"]), "n_vars": int(wvar.numel()),
                               "weights": w.tolist(), "jit": bool(jit), "compiled": compiled})


def cache_dir() -> Path:
    """Where compiled floor NLPs are kept: ``$SATEXP_CACHE`` or ``~/.cache/satexp``, then ``floor/``."""
    import os

    base = os.environ.get("SATEXP_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "satexp")
    return Path(base) / "floor"


def _compiled(solver: Any) -> tuple[str, str]:
    """The NLP's functions (f, g, their derivatives, the Lagrangian's Hessian) compiled to a shared library.

    The C that CasADi generates for them is hashed; a library of that hash in
    :func:`cache_dir` is reused, else ``cc -O1`` builds it (written under a
    temporary name, then renamed: concurrent processes are safe).

    Returns
    -------
    (str, str)
        The library's path, and ``"cached"`` or ``"compiled in X s"``.
    """
    import hashlib
    import os
    import shutil
    import subprocess
    import tempfile

    d = cache_dir()
    d.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="satexp-floor-") as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # generate_dependencies writes into the working directory
        try:
            solver.generate_dependencies("floor_nlp.c")
        finally:
            os.chdir(cwd)
        src = Path(tmp) / "floor_nlp.c"
        h = hashlib.sha256(src.read_bytes()).hexdigest()[:20]
        lib = d / f"nlp-{h}.so"
        if lib.is_file():
            return str(lib), "cached"
        t0 = time.perf_counter()
        part = Path(tmp) / "nlp.so"
        cc = shutil.which("cc") or "cc"
        r = subprocess.run([cc, "-O1", "-fPIC", "-shared", str(src), "-o", str(part), "-lm"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            raise FloorError(f"compiling the floor's NLP failed ({cc}): {r.stderr.strip().splitlines()[-1:]}")
        fd, staged = tempfile.mkstemp(prefix="nlp-", suffix=".so.part", dir=d)
        os.close(fd)
        shutil.copyfile(part, staged)
        os.replace(staged, lib)
        return str(lib), f"compiled in {time.perf_counter() - t0:.1f} s"


def _project(p: Params, U: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Make a rate-limited or locked input satisfy its constraint exactly (IPOPT meets it to tolerance)."""
    a = p.actuator
    U = U.copy()
    if a.kind == "rate_limit":
        prev = np.zeros(U.shape[1])
        for k in range(U.shape[0]):
            step = 0.0 if k == 0 else a.rate * p.dt
            U[k] = np.clip(U[k], prev - step, prev + step)
            prev = U[k]
    else:
        kf = int(np.searchsorted(t, a.t_fail, side="left"))
        if kf < U.shape[0]:
            U[kf:] = U[kf - 1] if kf >= 1 else 0.0
    return U


# ------------------------------------------------------------ the floor as a run
@dataclass
class FloorRun:
    """What :func:`floor` returns.

    Attributes
    ----------
    experiment : str
    cases : list of str
        The controllers run (the warm-start candidates).
    seed : int or "appendix"
    solution : FloorSolution
    controllers : dict of str to dict
        Per controller: ``J``, ``e_rms``, ``status`` and ``ratio`` (its e_rms over the floor's).
    best : str or None
        The controller the floor was warm-started from.
    run_id, run_dir : the stored run (``runs_dir`` given), else None.
    """

    experiment: str
    cases: list[str]
    seed: int | str
    solution: FloorSolution
    controllers: dict[str, dict[str, Any]]
    best: str | None
    run_id: str | None = None
    run_dir: Any = None

    @property
    def status(self) -> str:
        """``ok`` or ``failed`` (IPOPT did not converge)."""
        return self.solution.status


def _group(spec: Any, resolved: dict[str, Params], cases: list[str] | None) -> list[str]:
    """The cases of the comparison: those given (they must share the problem), else every case sharing the first's."""
    names = list(resolved)
    first = names[0]
    key = problem_key(resolved[first])
    if cases:
        for c in names[1:]:
            if problem_key(resolved[c]) != key:
                diff = sorted(k for k in key if problem_key(resolved[c]).get(k) != key[k])
                raise FloorError(f"--case {c}: not the same problem as --case {first} (differs in "
                                 f"{', '.join(diff)}); the floor compares controllers of one plant, reference, "
                                 f"actuator and horizon")
        return names
    return [c for c in names if problem_key(resolved[c]) == key]


def floor(experiment: str, cases: list[str] | None = None, seed: int | str | None = None,
          overrides: Any = (), engine: str = "c", weights: list[float] | None = None,
          runs_dir: Any = None, record: bool = False, warm: bool = True, tol: float = 1e-9,
          max_iter: int = 1000, verbose: bool = False, argv: list[str] | None = None,
          jit: bool | None = None, warm_sets: Any = ()) -> FloorRun:
    """The optimal-control floor of an experiment's comparison, beside its controllers.

    Parameters
    ----------
    experiment : str
    cases : list of str, optional
        The controllers compared (they must share plant, initial state,
        reference, actuator, dt and horizon).  Default: every case sharing the
        first case's problem.
    seed : int or "appendix", optional
        Seed of the controllers' runs (default: the spec's).
    overrides : iterable of str, or mapping
        ``--set`` overrides, as :func:`satexp.run`.
    engine : {"c", "python"}
        Engine of the controllers' runs.
    weights : list of float, optional
        Weight w_j of each joint's squared error (default 1).
    runs_dir : path, optional
        Store the run there (a run folder with the controllers and the case
        ``floor``, and its registry row).
    record : bool
        Also write the Rerun recording (needs ``runs_dir``).
    warm : bool
        Warm-start IPOPT from the best controller (default); False: zero input.
    warm_sets : iterable of iterables of str, optional
        More warm-start candidates: the same cases run again with each of these ``--set`` lists
        added (e.g. their tuned gains), so that the floor never ends above any of them either.
    tol, max_iter, verbose : IPOPT's options.
    argv : list of str, optional
        The command line (for ``env.json``).
    jit : bool, optional
        Compile the NLP (see :func:`solve`).

    Returns
    -------
    FloorRun

    Raises
    ------
    SatexpError
        Bad experiment, case, override, unsupported plant (one line).
    """
    from .. import runs
    from . import set_texts as _overrides
    from ..experiments import load_experiment
    from ..experiments.metrics import case_metrics

    spec = load_experiment(experiment)
    sets = _overrides(overrides)
    req0 = runs.make_request(spec, seed=seed, engine=engine, cases=cases, sets=sets)
    names = _group(spec, req0.cases, cases)
    for c in names:
        check_supported(req0.cases[c], f"case {c!r}: ")
    req = runs.RunRequest(req0.experiment, req0.seed, req0.engine, {c: req0.cases[c] for c in names},
                          {c: req0.descriptions.get(c, "") for c in names}, [], dict(req0.meta), list(sets))
    out = runs.compute(req)
    p = req.cases[names[0]]
    m = model(p)
    w = np.ones(m.nj) if weights is None else np.asarray(weights, dtype=np.float64)
    yd = reference_rows(p)[:, : m.nj]
    ctrl: dict[str, dict[str, Any]] = {}
    best, best_J, best_out = None, math.inf, None

    def cost(o: Any) -> float:
        """The floor's cost of a controller's run (inf where it did not finish the horizon)."""
        if o.result.status != "ok" or o.result.n != p.n_samples:
            return math.inf
        Xc = controller_sequences(o.params, o.result.signals)[1]
        return position_cost(Xc[:, : m.nj] - yd[: Xc.shape[0]], w)

    for c, o in out.cases.items():
        J = cost(o)
        ctrl[c] = {"J": J, "e_rms": float(o.metrics.get("e_rms", math.nan)), "status": o.result.status}
        if J < best_J:
            best, best_J, best_out = c, J, o
    for i, alt in enumerate(warm_sets or ()):  # more candidates: the same cases with these sets added
        alt_sets = sets + _overrides(alt)
        reqa = runs.make_request(spec, seed=seed, engine=engine, cases=names, sets=alt_sets)
        outa = runs.compute(runs.RunRequest(reqa.experiment, reqa.seed, reqa.engine,
                                            {c: reqa.cases[c] for c in names}, {c: "" for c in names}, [],
                                            dict(reqa.meta), list(alt_sets)))
        for c, o in outa.cases.items():
            J = cost(o)
            if J < best_J:
                best, best_J, best_out = f"{c} (warm set {i})", J, o
    wst = None
    if warm and best_out is not None:
        wst = controller_sequences(best_out.params, best_out.result.signals)
    sol = solve(p, wst, weights=weights, tol=tol, max_iter=max_iter, verbose=verbose, jit=jit)
    for c, d in ctrl.items():
        d["ratio"] = d["e_rms"] / sol.e_rms if sol.e_rms > 0 else math.inf
    fr = FloorRun(req.experiment, names, req.seed, sol, ctrl, best)
    if runs_dir is None:
        return fr
    from pathlib import Path

    fr.run_id, fr.run_dir = _store(Path(runs_dir), req, out, p, sol, fr, record, argv, case_metrics)
    return fr


def floor_signals(p: Params, sol: FloorSolution) -> dict[str, np.ndarray]:
    """Every signal of the catalogue for the floor: x*, tau*, e*, x_d, tau_needed; NaN for controller signals."""
    from ..core.signals import catalogue
    from ..blocks import PLANTS

    n = sol.t.shape[0]
    ref = reference_rows(p, sol.t)
    cat = catalogue(p)
    sig: dict[str, np.ndarray] = {s.name: np.full((n, s.width), np.nan) for s in cat}
    ny, nj = p.ny, p.nj
    xd = np.hstack([ref[:, :nj], ref[:, nj:2 * nj]])
    x = sol.X[:, :ny] if p.plant != "flexible" else sol.X[:, :2]
    sig["xd"], sig["x"] = xd, x
    sig["e"] = error_sign(p) * (x - xd)
    tau = sol.U[:, :nj]
    sig["tau"], sig["u"], sig["delta"] = tau, tau, np.zeros_like(tau)
    inv = PLANTS[p.plant].inverse
    sig["tau_needed"] = np.array([inv(p, float(tk), list(row)) for tk, row in zip(sol.t, ref)]).reshape(n, nj)
    if p.plant == "flexible_arm":
        sig["qf"], sig["qf_dot"], sig["tip"] = sol.X[:, 2:4], sol.X[:, 4:6], sol.X[:, :1]
        sig["tau_F"] = np.zeros((n, 1))
    elif p.plant == "flexible":
        sig["tip"] = sol.X[:, :1]
    widths = {s.name: s.width for s in cat}
    return {k: (v[:, 0].copy() if widths[k] == 1 and k not in ("nn_W", "nnf_W") else v) for k, v in sig.items()}


def floor_metrics(sol: FloorSolution, fr: FloorRun | None = None) -> dict[str, float]:
    """The floor's own metrics (solve time, iterations, IPOPT status as a number and a flag)."""
    m = {"floor_J": sol.J, "floor_e_rms": sol.e_rms, "solve_s": sol.solve_s, "build_s": sol.build_s,
         "iterations": float(sol.iterations), "ipopt_success": float(sol.ipopt_status in SUCCESS),
         "floor_exact": float(sol.exact), "warm_J": sol.warm_J,
         "from_warm_start": float(sol.source == "warm start")}
    if fr is not None:
        for c, d in fr.controllers.items():
            m[f"ratio_{c}"] = float(d["ratio"])
    return m


def _store(runs_dir: Any, req: Any, out: Any, p: Params, sol: FloorSolution, fr: FloorRun, record: bool,
           argv: list[str] | None, case_metrics: Any) -> tuple[str, Any]:
    """Store the controllers and the case ``floor`` as one run (folder, registry row, recording)."""
    import dataclasses
    import os

    from ..core.result import SimResult
    from ..core.weights import weights_for
    from ..runs import envinfo
    from ..runs.compute import CaseOutput, RunOutput
    from ..runs.durable import deferred_interrupts
    from ..runs.registry import Registry
    from ..runs.store import _finish_env, allocate_named, metrics_doc, store

    t0 = time.perf_counter()
    reg = Registry(runs_dir)
    reg.ensure()
    started = envinfo.now_iso()
    res = SimResult(t=sol.t, signals=floor_signals(p, sol), status="ok" if sol.status == "ok" else "failed",
                    message=sol.message, engine="casadi-ipopt")
    mets = case_metrics(p, res)
    mets.update(floor_metrics(sol, fr))
    cases = dict(out.cases)
    cases["floor"] = CaseOutput("floor", p, weights_for(p, 0), res, mets)
    descs = dict(req.descriptions)
    descs["floor"] = (f"optimal-control floor (CasADi + IPOPT, {sol.ipopt_status}, {sol.iterations} iterations, "
                      f"{sol.solve_s:.1f} s): min sum of squared position error inside the actuator limits; "
                      f"warm start {fr.best or 'none'}")
    req2 = dataclasses.replace(req, cases={**req.cases, "floor": p}, descriptions=descs)
    status = "ok" if sol.status == "ok" and out.status == "ok" else ("failed" if sol.status != "ok" else out.status)
    message = "; ".join(x for x in (out.message, sol.message) if x)
    ro = RunOutput(cases, status, message)
    rid = f"fl-{req.experiment}-{fr.cases[0]}-{time.strftime('%Y%m%d-%H%M%S')}-{os.urandom(3).hex()}"
    with deferred_interrupts():
        d = allocate_named(runs_dir, rid)
        reg.start(rid, req.experiment, req.seed, req.engine, d, started, list(req2.cases), req.sets,
                  req2.spec_dict(), envinfo.git_info())
        doc: dict[str, Any] = {}
        try:
            doc = metrics_doc(rid, req2, ro)
            store(d, rid, req2, ro, started, record=record, argv=argv,
                  extra_spec={"kind": "floor", "floor_of": fr.cases, "warm_start": fr.best})
        finally:
            fin = envinfo.now_iso()
            _finish_env(d, fin, status)
            reg.finish(rid, status, message, fin, time.perf_counter() - t0, doc)
    return rid, d
