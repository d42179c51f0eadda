"""Metrics against independent numpy computations on synthetic signals (docs/metrics.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from satexp.experiments.metrics import at_limit, case_metrics, jsonable
from satexp.core.params import base
from satexp.core.result import SimResult
from satexp.core.signals import catalogue


def cols(a: np.ndarray) -> np.ndarray:
    return a[:, None] if a.ndim == 1 else a


def synthetic(plant: str, n: int = 1001, seed: int = 1) -> tuple[object, SimResult]:
    p = base(plant)
    rng = np.random.default_rng(seed)
    t = np.arange(n) * p.dt
    sig: dict[str, np.ndarray] = {}
    for info in catalogue(p):
        a = rng.normal(size=(n, info.width)) * 3.0
        sig[info.name] = a[:, 0] if info.width == 1 and info.name not in ("nn_W",) else a
    # actuator output: sat of a wide u, so some samples sit at each limit
    u = cols(sig["u"])
    tau = np.clip(u * p.actuator.slope, p.actuator.tau_min, p.actuator.tau_max)
    sig["tau"] = tau if tau.shape[1] > 1 else tau[:, 0]
    sig["nn_wnorm"] = np.abs(sig["nn_wnorm"])
    if plant.startswith("flexible"):
        sig["tau_F"] = np.clip(sig["u_F"], p.actuator.tau_min, p.actuator.tau_max)
        sig["nnf_wnorm"] = np.abs(sig["nnf_wnorm"])
    return p, SimResult(t=t, signals=sig)


@pytest.mark.parametrize("plant", ["pendulum", "twolink", "flexible"])
def test_metrics_match_numpy(plant: str) -> None:
    p, r = synthetic(plant)
    m = case_metrics(p, r)
    t = r.t
    e = cols(r.signals["e"])
    labels = next(s for s in catalogue(p) if s.name == "e").labels
    half = t >= t[-1] / 2
    for j, lab in enumerate(labels):
        assert m[f"{lab}_rms"] == pytest.approx(np.sqrt(np.mean(e[:, j] ** 2)), rel=1e-12)
        assert m[f"{lab}_max"] == np.max(np.abs(e[:, j]))
        assert m[f"{lab}_rms_half2"] == pytest.approx(np.sqrt(np.mean(e[half, j] ** 2)), rel=1e-12)
        assert m[f"{lab}_max_half2"] == np.max(np.abs(e[half, j]))
    tau = cols(r.signals["tau"])
    u = cols(r.signals["u"])
    lo, hi = p.actuator.tau_min, p.actuator.tau_max
    at = (tau == lo) | (tau == hi)  # exact: tau was clipped to the limits
    for j in range(tau.shape[1]):
        assert m[f"tau{j + 1}_sat_frac"] == pytest.approx(at[:, j].mean())
        assert m[f"tau{j + 1}_sq_int"] == pytest.approx(np.trapezoid(tau[:, j] ** 2, t), rel=1e-12)
        assert m[f"u{j + 1}_sq_int"] == pytest.approx(np.trapezoid(u[:, j] ** 2, t), rel=1e-12)
        col = [float(v) for v in u[:, j]]
        assert m[f"u{j + 1}_tv"] == pytest.approx(sum(abs(b - a) for a, b in zip(col, col[1:])), rel=1e-12)
    assert m["u_tv"] == pytest.approx(sum(m[f"u{j + 1}_tv"] for j in range(u.shape[1])), rel=1e-15)
    assert m["sat_frac"] == pytest.approx(at.any(axis=1).mean())
    # with a wide u (sigma 3 against limits of 2.5..10) some but not all samples saturate
    assert 0 < m["sat_frac"] < 1 or plant == "twolink"
    assert m["W_norm_final"] == r.signals["nn_wnorm"][-1]
    assert m["W_norm_max"] == r.signals["nn_wnorm"].max()
    assert m["n_samples"] == len(t) and m["t_end"] == t[-1]
    if plant == "flexible":
        qf = r.signals["qf"]
        for j in range(2):
            assert m[f"qf{j + 1}_rms"] == pytest.approx(np.sqrt(np.mean(qf[:, j] ** 2)), rel=1e-12)
            assert m[f"qf{j + 1}_max"] == np.max(np.abs(qf[:, j]))
        assert m["WF_norm_final"] == r.signals["nnf_wnorm"][-1]
        assert m["WF_norm_max"] == r.signals["nnf_wnorm"].max()
        tf = r.signals["tau_F"]
        assert m["tau_F_sat_frac"] == pytest.approx(((tf == lo) | (tf == hi)).mean())
    else:
        assert "qf1_rms" not in m and "WF_norm_final" not in m


def test_known_values() -> None:
    """A sine error: RMS = A/sqrt(2) over whole periods; constant tau at the limit."""
    p = base("pendulum")
    n = 20001
    t = np.arange(n) * 1e-3  # 0..20 s
    sig = {s.name: np.zeros((n, s.width)) if s.width > 1 else np.zeros(n) for s in catalogue(p)}
    sig["nn_W"] = np.zeros((n, 11))
    sig["e"] = np.stack([0.5 * np.sin(2 * np.pi * t), np.zeros(n)], axis=1)
    sig["tau"] = np.full(n, p.actuator.tau_max)
    sig["u"] = np.full(n, 2.0)
    m = case_metrics(p, SimResult(t=t, signals=sig))
    # 20001 samples incl. both ends of 20 periods: A/sqrt(2) up to the extra end sample
    assert m["e1_rms"] == pytest.approx(0.5 / math.sqrt(2) * math.sqrt(20000 / 20001), rel=1e-9)
    assert m["e1_max"] == pytest.approx(0.5, rel=1e-6)
    assert m["e2_rms"] == 0.0
    assert m["tau1_sat_frac"] == 1.0 and m["sat_frac"] == 1.0
    assert m["u1_sq_int"] == pytest.approx(4.0 * 20.0)
    assert m["tau1_sq_int"] == pytest.approx(25.0 * 20.0)
    assert m["u1_tv"] == 0.0  # a constant command has no variation
    # 20 periods of 2 sin(2 pi t), sampled at its peaks: total variation 4 A per period
    sig["u"] = 2.0 * np.sin(2 * np.pi * t)
    assert case_metrics(p, SimResult(t=t, signals=sig))["u_tv"] == pytest.approx(4 * 2.0 * 20, rel=1e-9)


def test_at_limit_tolerance_and_slope() -> None:
    p = base("pendulum")
    a = p.actuator
    tau = np.array([a.tau_max, a.tau_max - 1e-12, a.tau_max - 1e-3, 0.0, a.tau_min, a.tau_min + 1e-3])
    np.testing.assert_array_equal(at_limit(tau, a), [True, True, False, False, True, False])


def test_empty_and_partial_runs() -> None:
    p, r = synthetic("pendulum", n=0)
    m = case_metrics(p, r)
    assert math.isnan(m["e1_rms"]) and m["n_samples"] == 0
    j = jsonable(m)
    assert j["e1_rms"] is None and j["n_samples"] == 0
    p, r = synthetic("pendulum", n=1)
    m = case_metrics(p, r)
    assert m["u1_sq_int"] == 0.0 and m["e1_max"] == abs(r.signals["e"][0, 0])
    assert m["u1_tv"] == 0.0 and m["u_tv"] == 0.0
