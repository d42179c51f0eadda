"""Actuator models: dead zone, backlash, rate limit, lock-in-place (and (1.1)), on both engines.

Oracles are the models' definitions evaluated by hand here: values at and
around each breakpoint, the closed-form backlash hysteresis loop under a slow
sine, the slew bound of the rate limit, and the exact hold of a locked
actuator; the C block on its own (``sx_actuator_*``) and the reference block
must give the same numbers (every case of experiments/actuators.toml runs bit
for bit on both engines in tests/test_core_vs_reference.py).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import require_core

from satexp.core import params
from satexp.core.params import Actuator, ParamError
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.engines.cbinding import _check, _fill_struct, ffi, lib
from satexp.blocks import ACTUATORS
from satexp.experiments import load_experiment


class CBlock:
    """The C actuator block on its own, one channel (sx_actuator_reset/output/commit)."""

    def __init__(self, a: Actuator) -> None:
        self.a = ffi.new("sx_actuator_params *")
        _fill_struct(self.a[0], a, ffi.typeof("sx_actuator_params"), "actuator")
        n = lib.sx_actuator_nstate(self.a)
        assert n == params.ACTUATOR_NSTATE[a.kind]
        self.state = ffi.new("double[]", max(n, 1))
        _check(lib.sx_actuator_reset(self.a, self.state), "reset")

    def step(self, t: float, u: float) -> float:
        tau = ffi.new("double *")
        _check(lib.sx_actuator_output(self.a, self.state, t, u, tau), "output")
        _check(lib.sx_actuator_commit(self.a, self.state, t, u, tau[0]), "commit")
        return float(tau[0])


class PyBlock:
    """The reference block, same protocol."""

    def __init__(self, a: Actuator) -> None:
        self.a, self.cls = a, ACTUATORS[a.kind]
        self.state = self.cls.reset(a)

    def step(self, t: float, u: float) -> float:
        tau = self.cls.output(self.a, self.state, t, u)
        self.state = self.cls.commit(self.a, self.state, t, u, tau)
        return float(tau)


def both(a: Actuator, ts: np.ndarray, us: np.ndarray) -> np.ndarray:
    """Drive both blocks with the same (t, u) sequence; they must agree exactly."""
    require_core()
    c, p = CBlock(a), PyBlock(a)
    out_c = np.array([c.step(float(t), float(u)) for t, u in zip(ts, us)])
    out_p = np.array([p.step(float(t), float(u)) for t, u in zip(ts, us)])
    np.testing.assert_array_equal(out_c, out_p)
    return out_c


def stateless(a: Actuator, us: list[float]) -> list[float]:
    return list(both(a, np.zeros(len(us)), np.array(us)))


def test_saturation_breakpoints_with_slope() -> None:
    a = Actuator(kind="saturation", tau_max=4.0, tau_min=-2.0, slope=0.5)
    # (1.1): tau_max for u >= tau_max/m = 8, tau_min for u <= tau_min/m = -4, m u between
    assert stateless(a, [8.0, 7.0, 100.0, -4.0, -3.0, -50.0, 0.0]) == [4.0, 3.5, 4.0, -2.0, -1.5, -2.0, 0.0]


def test_deadzone_breakpoints() -> None:
    a = Actuator(kind="deadzone", tau_max=3.0, tau_min=-3.0, dz_right=0.5, dz_left=-1.0,
                 dz_slope_right=2.0, dz_slope_left=0.5)
    us = [0.5, 0.4999, 0.0, -1.0, -0.999, 0.75, -3.0, 2.0, 100.0, -9.0, -100.0]
    want = [0.0, 0.0, 0.0, 0.0, 0.0, 2.0 * 0.25, 0.5 * -2.0, 3.0, 3.0, -3.0, -3.0]
    # right line m_r (u - b_r) reaches tau_max = 3 at u = 2; left line m_l (u - b_l) reaches -3 at u = -7
    assert stateless(a, us) == want


def test_backlash_hysteresis_loop_matches_its_closed_form() -> None:
    """Slow sine u = A sin(w t), A < tau_max: after the first quarter period the output runs on the
    loop  tau = max(u - c, -A + c) while u rises and tau = min(u + c, A - c) while u falls."""
    A, w, width, dt = 2.0, 0.5, 0.6, 1e-3
    c = width / 2
    a = Actuator(kind="backlash", tau_max=5.0, tau_min=-5.0, backlash=width)
    t = np.arange(0, 4 * math.pi / w, dt)  # two periods
    u = A * np.sin(w * t)
    tau = both(a, t, u)
    rising = np.cos(w * t) > 0
    loop = np.where(rising, np.maximum(u - c, -A + c), np.minimum(u + c, A - c))
    k = t >= (math.pi / 2) / w  # after the first maximum the loop is closed
    # sampling can only miss the extreme of u by A (1 - cos(w dt)) ~ 2.5e-7
    np.testing.assert_allclose(tau[k], loop[k], rtol=0, atol=1e-6)
    # the loop's width: at u = 0 the output is -c rising and +c falling
    assert abs(np.interp(0.0, u[k & rising & (np.abs(u) < 0.1)], tau[k & rising & (np.abs(u) < 0.1)]) + c) < 1e-3
    # the first quarter: from tau = 0 the play is taken up at u = c
    first = t < (math.pi / 2) / w
    np.testing.assert_array_equal(tau[first & (u <= c)], 0.0)


def test_rate_limit_never_exceeds_its_slope() -> None:
    R, dt = 6.0, 1e-3  # 2 -> -2 takes 2/3 s, inside the 1 s window
    a = Actuator(kind="rate_limit", tau_max=2.0, tau_min=-2.0, rate=R)
    t = np.arange(0, 3.0, dt)
    u = np.where(t < 1.0, 10.0, np.where(t < 2.0, -10.0, 0.5))  # steps beyond the limits
    tau = both(a, t, u)
    assert tau[0] == 0.0  # at rest at t = 0
    slew = np.abs(np.diff(tau)) / np.diff(t)
    assert np.max(slew) <= R * (1 + 1e-9)
    assert np.max(slew) >= R * (1 - 1e-9)  # the limit is actually reached
    assert tau.max() == 2.0 and tau.min() == -2.0  # and the saturation (1.1) still applies
    assert tau[-1] == 0.5


def test_rate_limit_in_closed_loop_never_exceeds_its_slope() -> None:
    require_core()
    p = load_experiment("actuators").resolve(cases=["pend-rate_nn"])["pend-rate_nn"]
    r = simulate(p, weights_for(p, 0), "c")
    slew = np.abs(np.diff(r.signals["tau"])) / p.dt
    assert np.max(slew) <= p.actuator.rate * (1 + 1e-9)
    assert np.max(slew) >= 0.99 * p.actuator.rate


def test_lock_in_place_holds_its_value_exactly() -> None:
    require_core()
    for case in ("pend-lock_pd", "flex-lock_nn"):
        p = load_experiment("actuators").resolve(cases=[case])[case]
        r = simulate(p, weights_for(p, 0), "c")
        tau = r.signals["tau"]
        k_f = int(np.argmax(r.t >= p.actuator.t_fail))
        assert r.t[k_f - 1] < p.actuator.t_fail <= r.t[k_f]
        assert np.all(tau[k_f:] == tau[k_f - 1])  # exactly the last value delivered before t_f
        assert len(np.unique(tau[:k_f])) > 100  # it was working before
        if p.plant == "flexible":
            tf = r.signals["tau_F"]
            assert np.all(tf[k_f:] == tf[k_f - 1])


def test_lock_in_place_standalone() -> None:
    a = Actuator(kind="lock_in_place", tau_max=5.0, tau_min=-5.0, t_fail=0.0105)
    t = np.arange(0, 0.03, 1e-3)
    tau = both(a, t, np.sin(100 * t) * 8)
    k = t >= 0.0105
    assert np.all(tau[k] == tau[~k][-1])
    np.testing.assert_array_equal(tau[~k], np.clip(np.sin(100 * t[~k]) * 8, -5, 5))


@pytest.mark.parametrize(("kind", "field", "val"), [("deadzone", "dz_left", 1.0), ("deadzone", "dz_slope_right", 0.0),
                                                    ("backlash", "backlash", -0.1), ("rate_limit", "rate", 0.0),
                                                    ("lock_in_place", "t_fail", math.nan)])
def test_actuator_parameters_are_validated_on_both_sides(kind: str, field: str, val: float) -> None:
    require_core()
    a = Actuator(kind=kind, **{field: val})
    p = params.defaults("pendulum").replace(actuator=a)
    with pytest.raises(ParamError, match=re.escape(f"actuator.{field}")):
        p.validate()
    c = ffi.new("sx_actuator_params *")
    _fill_struct(c[0], a, ffi.typeof("sx_actuator_params"), "actuator")
    assert lib.sx_actuator_reset(c, ffi.new("double[2]")) == lib.SX_E_PARAM
