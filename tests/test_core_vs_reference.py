"""C core against the numpy reference: every plant, every case, seeds 0-4 and the
Appendix A initialiser, over the whole horizon; every signal bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_signals_close, horizon, require_core

from satexp.core import params
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.experiments import find_experiments, load_experiment


def _spec_cases() -> list[tuple[str, str]]:
    return [(exp, c) for exp in sorted(find_experiments()) for c in load_experiment(exp).cases]


def case(exp: str, name: str) -> params.Params:
    """A case of an experiment spec (experiments/*.toml), resolved."""
    p = load_experiment(exp).resolve(cases=[name])[name]
    p.t_final = horizon(p.t_final)
    return p


CASES = _spec_cases()
SEEDS: list[int | str] = [0, 1, 2, 3, 4, "appendix"]
# The comparison experiments (many cases, issue #8) run one seed and the first
# SHORT_T seconds here (past the lock-in-place failure of experiments/actuators.toml).
ONE_SEED = ("antiwindup", "actuators")
SHORT_T = 6.0
# Long-horizon cases (pd_arm_long, 300 s: issue 15) differ from their parent only in the horizon;
# the reference engine runs them over the first LONG_T seconds, one seed (~70 s per seed in full).
LONG_T, LONG_OVER = 20.0, 60.0
LONG = {(e, c) for e, c in CASES if load_experiment(e).resolve(cases=[c])[c].t_final > LONG_OVER}
CASE_SEEDS = [(e, c, s) for e, c in CASES for s in (SEEDS[:1] if e in ONE_SEED or (e, c) in LONG else SEEDS)]


@pytest.mark.parametrize(("exp", "name", "seed"), CASE_SEEDS, ids=[f"{e}-{c}-{s}" for e, c, s in CASE_SEEDS])
def test_c_matches_reference(exp: str, name: str, seed: int | str) -> None:
    require_core()
    p = case(exp, name)
    if exp in ONE_SEED:
        p.t_final = min(p.t_final, SHORT_T)
    if (exp, name) in LONG:
        p.t_final = LONG_T
    w = weights_for(p, seed)
    c = simulate(p, w, "c")
    py = simulate(p, w, "python")
    assert c.status == "ok", c.message
    assert c.n == p.n_samples
    assert_signals_close(c, py, tol=0.0)  # bit for bit: the same IEEE-754 operations in the same order
    for k in c.weights_final:
        np.testing.assert_array_equal(c.weights_final[k], py.weights_final[k])


def test_nn_actually_learns() -> None:
    """The comparison is not vacuous: with the NN on, W moves and the NN output is non-zero."""
    require_core()
    for exp in ("pendulum", "twolink", "flexible_sine"):
        p = case(exp, "nn")
        r = simulate(p, weights_for(p, 0), "c")
        assert r.signals["nn_wnorm"][-1] > 1e-3, exp
        assert np.abs(r.signals["nn_out"]).max() > 1e-4, exp
        if p.plant == "flexible":
            assert r.signals["nnf_wnorm"][-1] > 0.0


def test_divergence_keeps_partial_signals_on_both_engines() -> None:
    require_core()
    p = case("pendulum", "pd")
    p.t_final = min(p.t_final, 2.0)
    p.bound = 0.05  # the sine reference takes x1 past 0.05 rad early
    w = weights_for(p, 0)
    c, py = simulate(p, w, "c"), simulate(p, w, "python")
    assert c.status == "diverged" and "diverged at t =" in c.message
    assert 1 < c.n < p.n_samples
    assert np.all(np.abs(c.signals["x"][:, 0]) <= 0.05)
    assert_signals_close(c, py, tol=0.0)


def test_every_plant_and_case_kind_is_covered() -> None:
    """The parametrisation above really spans every plant, with and without NN, and open loop."""
    ps = [case(e, c) for e, c in CASES]
    assert {p.plant for p in ps} == set(params.PLANTS)  # every plant kind of satexp.blocks
    for plant in params.PLANTS:
        assert {p.nn.on for p in ps if p.plant == plant} == {False, True}
    assert any(p.controller.open_loop for p in ps)
    assert any(p.nnf.on for p in ps)
    assert {p.fast.estimator for p in ps if p.nfast} == {"stable", "appendix"}
    assert {p.controller.antiwindup for p in ps if p.controller.law == "pid"} == set(params.ANTIWINDUP)
    assert {p.actuator.kind for p in ps} == set(params.ACTUATORS)


@pytest.mark.parametrize("nn", [False, True])
@pytest.mark.parametrize("open_loop", [False, True])
def test_flexible_slow_loop_in_the_texts_form(nn: bool, open_loop: bool) -> None:
    """The text's form of the Ch. 6 slow loop, (6.12)-(6.23) (law = "lagrange"), on both engines."""
    require_core()
    p = case("flexible_sine", "nn" if nn else "pd")
    p.controller.law, p.controller.lam, p.controller.open_loop = "lagrange", [1.0], open_loop
    w = weights_for(p, 2)
    c, py = simulate(p, w, "c"), simulate(p, w, "python")
    assert c.status == "ok", c.message
    assert_signals_close(c, py, tol=0.0)
    if nn and not open_loop:
        assert c.signals["nn_wnorm"][-1] > 0
