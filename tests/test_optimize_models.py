"""The floor's CasADi plant models equal the reference engine's plant rhs (the second copy kept honest)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("casadi")

from satexp.blocks import PLANTS  # noqa: E402
from satexp.experiments import load_experiment  # noqa: E402
from satexp.optimize.models import model, rk4_function, simulate_inputs  # noqa: E402


def _case(exp: str, case: str):  # the shipped spec's params of one case
    return load_experiment(exp).resolve(cases=[case])[case]


CASES = [("pendulum", "pd"), ("twolink", "pd"), ("flexible_sine", "pd"), ("flexible_sine", "pd_arm")]


@pytest.mark.parametrize("exp,case", CASES)
def test_model_rhs_equals_reference(exp: str, case: str) -> None:
    import casadi as ca

    p = _case(exp, case)
    m = model(p)
    ref = PLANTS[p.plant]
    rng = np.random.default_rng(7)
    full = len(ref.init(p))
    for _ in range(50):
        x = rng.uniform(-2.0, 2.0, full)
        u = rng.uniform(-10.0, 10.0, 2)
        t = float(rng.uniform(0.0, 20.0))
        want = np.array(ref.rhs(p, t, x.tolist(), u.tolist()))[: m.nx]
        got = np.array(ca.DM(m.rhs(t, ca.DM(x[: m.nx]), ca.DM(u[: m.nu])))).ravel()
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * (1.0 + np.abs(want).max())), (got, want)


@pytest.mark.parametrize("exp,case", CASES)
def test_rk4_steps_equal_the_simulator(exp: str, case: str) -> None:
    """Feeding a controller's own plant input back through the model's RK4 reproduces its state sequence."""
    import satexp

    p = _case(exp, case).replace(t_final=2.0)
    r = satexp.simulate(p, 0)
    m = model(p)
    s = r.signals
    U = np.asarray(s["tau"]).reshape(len(r.t), -1)[:, : m.nu]
    if p.plant == "flexible_arm":  # one shared actuator: the joint gets sat(u + u_F) = tau + tau_F
        U = U + np.asarray(s["tau_F"]).reshape(-1, 1)
        X = np.hstack([s["x"], s["qf"], s["qf_dot"]])
    else:
        X = np.asarray(s["x"])[:, : m.nx]
    Xs = simulate_inputs(m, p.dt, U[:-1])
    assert np.allclose(Xs, X, rtol=0, atol=1e-10 * (1.0 + np.abs(X).max()))
    F = rk4_function(m, p.dt)
    k = 17
    assert np.allclose(np.array(F(X[k], U[k], k * p.dt)).ravel(), X[k + 1], atol=1e-12)
