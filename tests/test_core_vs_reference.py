"""C core against the numpy reference: every plant, every case, seeds 0-4 and the
Appendix A initialiser, over the whole horizon; every signal within 1e-9."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_signals_close, horizon, require_core

from satexp import params
from satexp.engine import simulate
from satexp.weights import weights_for


def case(base: str, name: str) -> params.Params:
    """The cases of the experiments: PD only, with NN(s), and open loop."""
    p = params.base(base)
    p.t_final = horizon(p.t_final)
    if name == "nn":
        p.nn.on = True
        if p.plant == "flexible":
            p.nnf.on = True
            p.robust_F = True
    elif name == "open_loop":
        p.open_loop = True
        p.fast_on = False
        p.reference.kind = "bangbang"
        p.reference.theta_f, p.reference.T = 1.0, 3.0
    return p


CASES = [(b, c) for b in ("pendulum", "twolink", "flexible", "flexible_appendix") for c in ("pd", "nn")]
CASES += [("flexible", "open_loop")]
SEEDS: list[int | str] = [0, 1, 2, 3, 4, "appendix"]


@pytest.mark.parametrize("seed", SEEDS, ids=[str(s) for s in SEEDS])
@pytest.mark.parametrize(("base", "name"), CASES, ids=[f"{b}-{c}" for b, c in CASES])
def test_c_matches_reference(base: str, name: str, seed: int | str) -> None:
    require_core()
    p = case(base, name)
    w = weights_for(p, seed)
    c = simulate(p, w, "c")
    py = simulate(p, w, "python")
    assert c.status == "ok", c.message
    assert c.n == p.n_samples
    assert_signals_close(c, py, tol=1e-9)
    for k in c.weights_final:
        np.testing.assert_allclose(c.weights_final[k], py.weights_final[k], rtol=0, atol=1e-9)


def test_nn_actually_learns() -> None:
    """The comparison is not vacuous: with the NN on, W moves and the NN output is non-zero."""
    require_core()
    for base in ("pendulum", "twolink", "flexible"):
        p = case(base, "nn")
        r = simulate(p, weights_for(p, 0), "c")
        assert r.signals["nn_wnorm"][-1] > 1e-3, base
        assert np.abs(r.signals["nn_out"]).max() > 1e-4, base
        if p.plant == "flexible":
            assert r.signals["nnf_wnorm"][-1] > 0.0


def test_divergence_keeps_partial_signals_on_both_engines() -> None:
    require_core()
    p = case("pendulum", "pd")
    p.t_final = 2.0
    p.bound = 0.05  # the sine reference takes x1 past 0.05 rad early
    w = weights_for(p, 0)
    c, py = simulate(p, w, "c"), simulate(p, w, "python")
    assert c.status == "diverged" and "diverged at t =" in c.message
    assert 1 < c.n < p.n_samples
    assert np.all(np.abs(c.signals["x"][:, 0]) <= 0.05)
    assert_signals_close(c, py, tol=0.0)
