"""Metrics of one case of one run (every one defined in docs/metrics.md).

All metrics are plain floats computed from the signals of a
:class:`~satexp.core.result.SimResult` (the samples computed, so a diverged run
gets the metrics up to the divergence).  Names are flat strings, so they can
be queried in the registry (``satexp runs --where 'nn.e1_rms<0.05'``):

``<e>_rms``, ``<e>_max``
    RMS and max |e| of each tracking-error component over the whole run
    (``e1``, ``e2``; ``e1``, ``e2``, ``e1_dot``, ``e2_dot`` for the two-link arm).
``<e>_rms_half2``, ``<e>_max_half2``
    The same over the second half, t >= t_end / 2.
``<tau>_sat_frac``, ``sat_frac``
    Fraction of samples with that actuator output at a limit (u outside the
    linear range of (1.1)); ``sat_frac``: any joint at a limit.
``<u>_sq_int``, ``<tau>_sq_int``
    Integral of u^2 dt and tau^2 dt, trapezoid rule.
``tau_needed<j>_peak``, ``tau_needed<j>_out_frac``
    Feasibility: peak |torque the reference needs| (the plant's inverse
    dynamics along x_d) and the fraction of samples it lies outside the limits.
``W_norm_final``, ``W_norm_max``
    Final and max Frobenius norm of the NN second-layer weights (2.2).
``qf1_rms``, ``qf1_max``, ... (flexible link)
    RMS and max |q_f| of each flexible mode.
``tau_F_sat_frac``, ``WF_norm_final``, ``WF_norm_max`` (flexible link)
    Fast actuator output at a limit; final and max ||W_F||_F.
``e_rms``, ``e_max``
    RMS and max |e| over every position-error component pooled (the ranking
    keys of ``satexp compare RUN --rank``).
``t_sat``
    Time [s] with any actuator output at a limit (``sat_frac`` x duration).
``u_i_max`` (PID law)
    Peak |u_i| of the integrators: the windup measure (Sec. 1.2).
``overshoot`` (step reference)
    max(0, max_t s_j (q_j - y_d,j)) over the joints, s_j the sign of the step
    from x0: how far past the setpoint the response goes [rad].
``t_end``, ``n_samples``
    Time of the last sample computed, number of samples.
``e_meas_rms`` (a sensor kind other than ``none``)
    RMS of the position error the controller saw (the signal ``e``, from the measured y).

Under measurement noise (``sensor.kind`` other than ``none``, issue 15 item 4) every error
metric above is of the TRUE tracking error, from the true state ``x`` and ``xd``
(:func:`true_error`), not of the signal ``e`` the law computed from the measured state;
with ``none`` the signal ``e`` is used, as before (it equals the true error bit for bit).
"""

from __future__ import annotations

import math

import numpy as np

from ..core.params import Actuator, Params, pid_base_law
from ..core.result import SimResult
from ..core.signals import catalogue

# |tau - limit| <= AT_LIMIT_RTOL * (tau_max - tau_min) counts as "at the limit".
AT_LIMIT_RTOL = 1e-9


def rms(a: np.ndarray) -> float:
    """Root mean square of a 1-D array (NaN when empty)."""
    a = np.asarray(a, dtype=np.float64)
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


def max_abs(a: np.ndarray) -> float:
    """max |a| of a 1-D array (NaN when empty)."""
    a = np.asarray(a, dtype=np.float64)
    return float(np.max(np.abs(a))) if a.size else math.nan


def trapezoid(y: np.ndarray, t: np.ndarray) -> float:
    """Trapezoid-rule integral of ``y`` over ``t`` (0 for fewer than two samples)."""
    y = np.asarray(y, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if y.size < 2:
        return 0.0
    with np.errstate(over="ignore", invalid="ignore"):  # a diverged run's integral is inf (JSON null)
        return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def at_limit(tau: np.ndarray, act: Actuator) -> np.ndarray:
    """Boolean mask: the actuator output sits at tau_max or tau_min.

    ``tau = sat(u)`` (1.1) equals a limit exactly when ``u`` is outside the
    linear range ``(tau_min/m, tau_max/m)``; a tolerance of
    :data:`AT_LIMIT_RTOL` times the range absorbs rounding.

    Parameters
    ----------
    tau : ndarray
        Actuator output.
    act : Actuator
        Its limits.

    Returns
    -------
    ndarray of bool
    """
    tol = AT_LIMIT_RTOL * (act.tau_max - act.tau_min)
    tau = np.asarray(tau, dtype=np.float64)
    return (np.abs(tau - act.tau_max) <= tol) | (np.abs(tau - act.tau_min) <= tol)


def _cols(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    return a.reshape(-1, 1) if a.ndim == 1 else a


def feasibility(p: Params, tau_needed: np.ndarray) -> dict[str, float]:
    """Feasibility of the reference: the torque it needs against the actuator's limits.

    ``tau_needed`` is the plant's inverse dynamics along x_d (with the known
    disturbance), the signal of the same name.  Per joint j:
    ``tau_needed<j>_peak`` = max_k |tau_needed_j|, and
    ``tau_needed<j>_out_frac`` = the fraction of samples where it lies outside
    [tau_min, tau_max]: no actuator inside the limits can follow x_d there.

    Parameters
    ----------
    p : Params
    tau_needed : ndarray, shape (n,) or (n, nj)

    Returns
    -------
    dict of str to float
    """
    tn = _cols(tau_needed)
    n = tn.shape[0]
    out: dict[str, float] = {}
    for j in range(p.nj):
        col = tn[:, j] if n else np.zeros(0)
        out[f"tau_needed{j + 1}_peak"] = max_abs(col)
        outside = (col > p.actuator.tau_max) | (col < p.actuator.tau_min)
        out[f"tau_needed{j + 1}_out_frac"] = float(np.mean(outside)) if n else math.nan
    return out


def metric_labels(p: Params) -> dict[str, tuple[str, ...]]:
    """The column labels :func:`case_metrics` names its metrics by (one catalogue per Params; a sweep builds it once)."""
    return {s.name: s.labels for s in catalogue(p) if s.name in ("e", "tau", "u", "qf")}


def _col_rms_max(cols: np.ndarray) -> tuple[list[float], list[float]]:
    """Per column: RMS and max |.| (NaN when empty), all columns in one pass.

    Each column is reduced as a contiguous row of the transposed copy, which numpy sums pairwise exactly as
    it sums the 1-D column (:func:`rms`, :func:`max_abs`): the same bits, with a few calls instead of a few per
    column.
    """
    k = cols.shape[1]
    if cols.shape[0] == 0:
        return [math.nan] * k, [math.nan] * k
    rows = np.ascontiguousarray(cols.T, dtype=np.float64)
    r = np.sqrt(np.mean(rows * rows, axis=1))
    mx = np.max(np.abs(rows), axis=1)
    return [float(x) for x in r], [float(x) for x in mx]


def true_error(p: Params, sig: dict[str, np.ndarray]) -> np.ndarray:
    """The true tracking error from the true state: the law's convention, e = x - x_d (3.3) for the
    Brunovsky law, e = x_d - x (4.2)/(6.12) for the filtered-error law (the PID law: its base law).

    Parameters
    ----------
    p : Params
    sig : dict
        The signals ``x`` and ``xd`` of a run.

    Returns
    -------
    ndarray, shape (n, 2 nj)
        The same operation as the laws' own ``e`` (bit for bit where no sensor is on).
    """
    law = pid_base_law(p.plant) if p.controller.law == "pid" else p.controller.law
    x, xd = _cols(sig["x"]), _cols(sig["xd"])
    return x - xd if law == "brunovsky" else xd - x


def case_metrics(p: Params, res: SimResult, labels: dict[str, tuple[str, ...]] | None = None) -> dict[str, float]:
    """Every metric of one case.

    Parameters
    ----------
    p : Params
        The case (limits, plant).
    res : SimResult
        Its signals (possibly partial, on divergence).
    labels : dict, optional
        :func:`metric_labels` of ``p``, when the caller computes many runs of one Params (a sweep).

    Returns
    -------
    dict of str to float
        NaN where a metric is undefined (no samples).
    """
    if labels is None:
        labels = metric_labels(p)
    sig = res.signals
    t = np.asarray(res.t, dtype=np.float64)
    n = t.shape[0]
    m: dict[str, float] = {"n_samples": float(n), "t_end": float(t[-1]) if n else math.nan}
    late = t >= (t[-1] / 2.0) if n else np.zeros(0, dtype=bool)

    noisy = getattr(getattr(p, "sensor", None), "kind", "none") != "none"
    e = true_error(p, sig) if noisy else _cols(sig["e"])  # under noise: the TRUE error, not what the law saw
    if noisy:
        m["e_meas_rms"] = rms(_cols(sig["e"])[:, : p.nj].reshape(-1))
    e_rms, e_max = _col_rms_max(e)
    l_rms, l_max = _col_rms_max(e[late])
    for j, lab in enumerate(labels["e"]):
        m[f"{lab}_rms"] = e_rms[j]
        m[f"{lab}_max"] = e_max[j]
        m[f"{lab}_rms_half2"] = l_rms[j]
        m[f"{lab}_max_half2"] = l_max[j]

    tau = _cols(sig["tau"])
    u = _cols(sig["u"])
    any_lim = np.zeros(n, dtype=bool)
    for j, lab in enumerate(labels["tau"]):
        lim = at_limit(tau[:, j], p.actuator)
        any_lim |= lim
        m[f"{lab}_sat_frac"] = float(np.mean(lim)) if n else math.nan
        with np.errstate(over="ignore"):
            m[f"{lab}_sq_int"] = trapezoid(tau[:, j] ** 2, t)
    m["sat_frac"] = float(np.mean(any_lim)) if n else math.nan
    m["t_sat"] = float(np.sum(any_lim)) * p.dt
    pos = e[:, : p.nj]
    m["e_rms"] = rms(pos.reshape(-1))
    m["e_max"] = max_abs(pos.reshape(-1))
    if "u_i" in sig:
        m["u_i_max"] = max_abs(np.asarray(sig["u_i"]).reshape(-1))
    if p.reference.kind == "step":
        x = _cols(sig["x"])
        ov = [0.0]
        for j in range(p.nj):
            s_j = math.copysign(1.0, p.reference.amp[j] - p.x0[j])
            ov.append(float(np.max(s_j * (x[:, j] - p.reference.amp[j]))) if n else math.nan)
        m["overshoot"] = max(ov)
    u_tv = 0.0
    for j, lab in enumerate(labels["u"]):
        with np.errstate(over="ignore"):
            m[f"{lab}_sq_int"] = trapezoid(u[:, j] ** 2, t)
            tv = float(np.sum(np.abs(np.diff(u[:, j])))) if n > 1 else 0.0
        m[f"{lab}_tv"] = tv
        u_tv += tv
    m["u_tv"] = u_tv  # issue 15 item 4: the control effort's total variation sum_k |u_k - u_{k-1}|

    m.update(feasibility(p, sig.get("tau_needed", np.zeros((0, p.nj)))))

    wn = np.asarray(sig["nn_wnorm"], dtype=np.float64).reshape(-1)
    m["W_norm_final"] = float(wn[-1]) if n else math.nan
    m["W_norm_max"] = float(np.max(wn)) if n else math.nan

    if p.nfast:  # the flexible link, reduced model or coupled arm
        q_rms, q_max = _col_rms_max(_cols(sig["qf"]))
        for j, lab in enumerate(labels["qf"]):
            m[f"{lab}_rms"] = q_rms[j]
            m[f"{lab}_max"] = q_max[j]
        tf = np.asarray(sig["tau_F"], dtype=np.float64).reshape(-1)
        m["tau_F_sat_frac"] = float(np.mean(at_limit(tf, p.actuator))) if n else math.nan
        wf = np.asarray(sig["nnf_wnorm"], dtype=np.float64).reshape(-1)
        m["WF_norm_final"] = float(wf[-1]) if n else math.nan
        m["WF_norm_max"] = float(np.max(wf)) if n else math.nan
    return m


RANK_KEYS = ("e_rms", "e_max", "t_sat", "u_i_max", "overshoot")
"""The columns of a ranking (``satexp compare RUN --rank``)."""


def case_group(name: str) -> str:
    """The group a case is ranked in: its name up to the first ``_`` (``pend_vlpi`` -> ``pend``).

    The comparison experiments (antiwindup, actuators) name their cases
    ``<group>_<variant>`` so that only cases on the same plant, reference and
    actuator are ranked against each other.
    """
    return name.split("_", 1)[0]


def rank_cases(cases: dict[str, dict[str, float | None]], by: str = "e_rms") -> dict[str, list[tuple[str, dict[str, float | None]]]]:
    """Rank the cases of one run within their groups, best (smallest ``by``) first.

    Parameters
    ----------
    cases : dict of str to dict
        Case name -> its metrics (as in metrics.json; None for undefined).
    by : str
        The metric to sort on (smaller is better); cases without it go last.

    Returns
    -------
    dict of str to list of (case, metrics)
        Group -> its cases in rank order, groups in first-appearance order.
    """
    groups: dict[str, list[tuple[str, dict[str, float | None]]]] = {}
    for name, m in cases.items():
        groups.setdefault(case_group(name), []).append((name, m))

    def key(item: tuple[str, dict[str, float | None]]) -> tuple[int, float]:
        v = item[1].get(by)
        return (1, 0.0) if v is None or not math.isfinite(v) else (0, float(v))

    return {g: sorted(items, key=key) for g, items in groups.items()}


def jsonable(m: dict[str, float]) -> dict[str, float | None]:
    """Metrics with non-finite values replaced by ``None`` (strict JSON)."""
    return {k: (v if math.isfinite(v) else None) for k, v in m.items()}
