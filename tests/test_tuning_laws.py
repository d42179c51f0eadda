"""One tuning step of each NN weight law, written out by hand from the text.

(3.18)  W'   = S sigma r g - k S |r| W                     (Brunovsky: pendulum, Appendix A slow loop)
(4.15)  W'   = -S sigma r^T - k S ||r|| W                  (two-link arm)
(6.23)  W_R' = -S sigma r^T - k S ||r|| W_R                (flexible slow loop, text form: law = lagrange)
(6.35)  W_F' = Gamma sigma zeta^T B_F - h Gamma ||zeta|| W_F  in eta = t/eps, i.e. divided by eps in t
        (Appendix A weights_WF; its set tunes on zeta_tilde with P = I)

sigma = [1, logistic(V^T x_NN + v0)] (2.6), Definition 3, with x_NN = [x_d, e] (Sec. 3.3),
[q_d, q_d', e, e'] (Sec. 4.2, (6.20)), and for NN_F Appendix A's nine inputs
x_NNF = [zeta, zeta_tilde, u_F of the previous sample].

Both engines are run for a short horizon with the NN(s) on and random initial
second layers; at a few samples k the hand law (sigma and r from the recorded
signals, held over the step as the sampled-data loop does, docs/fidelity.md)
is integrated by four explicit RK4 stages and compared with nn_W[k+1].
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from _book_access import get, put, require_core, resolve_cases, simulate, weights_for, with_initial_weights

T_SHORT = 0.05  # 51 samples
SAMPLES = (0, 1, 23, 48)
RTOL_W = 1e-12  # on W[k+1] itself (the brief's ~1e-12 relative)
RTOL_DW = 1e-9  # on the one-step increment W[k+1] - W[k] (rounding of W[k+1] allowed for)
ULP = np.finfo(float).eps

# (law of NN_R, spec, case, Params changes)
SCENARIOS = [
    ("3.18", "pendulum", "nn", {}),
    ("4.15", "twolink", "nn", {}),
    ("3.18", "flexible_sine", "nn", {}),  # Appendix A slow loop, g = 0.4541; NN_F on zeta (6.35)
    ("3.18", "flexible_sine", "nn_appendix", {}),  # Appendix A set; NN_F on zeta_tilde
    ("6.23", "flexible_sine", "nn", {"law": "lagrange", "lam": [1.0]}),  # the text's slow loop (6.12)-(6.23)
    # starts at rest on the profile (r = 0): an initial error makes the e-mod term non-zero
    ("3.18", "flexible_accel", "nn", {"x0": [0.2, -0.1]}),
]
IDS = [f"{law}-{spec}-{case}" for law, spec, case, _ in SCENARIOS]


def logistic(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-z))


def hidden(V: np.ndarray, v0: np.ndarray, x: np.ndarray) -> np.ndarray:
    """sigma(V^T x + v0) with the bias entry first, (2.6) and Definition 3."""
    return np.concatenate(([1.0], logistic(V.T @ x + v0)))


def rk4_increment(f: Callable[[np.ndarray], np.ndarray], W: np.ndarray, h: float) -> np.ndarray:
    """Four explicit RK4 stages of W' = f(W) (inputs held): the increment W(t+h) - W(t)."""
    k1 = f(W)
    k2 = f(W + h / 2 * k1)
    k3 = f(W + h / 2 * k2)
    k4 = f(W + h * k3)
    return h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def law_3_18(S: float, k: float, g: float, s: np.ndarray, r: float, emod_sign: float = 1.0):
    """(3.18): W' = S sigma r g - k S |r| W  (emod_sign = -1: the e-modification sign flipped)."""
    return lambda W: S * np.outer(s, [r]) * g - emod_sign * k * S * abs(r) * W


def law_4_15(S: float, k: float, s: np.ndarray, r: np.ndarray, emod_sign: float = 1.0):
    """(4.15) / (6.23): W' = -S sigma r^T - k S ||r|| W."""
    return lambda W: -S * np.outer(s, r) - emod_sign * k * S * np.linalg.norm(r) * W


def law_6_35(Gamma: float, h: float, eps: float, s: np.ndarray, zeta: np.ndarray, BF: np.ndarray,
             emod_sign: float = 1.0):
    """(6.35) in t = eps*eta: W_F' = (Gamma sigma zeta^T B_F - h Gamma ||zeta|| W_F) / eps."""
    return lambda W: (Gamma * np.outer(s, [zeta @ BF]) - emod_sign * h * Gamma * np.linalg.norm(zeta) * W) / eps


def check_step(what: str, W_k: np.ndarray, W_k1: np.ndarray, make_law: Callable[[float], Any], dt: float) -> None:
    """W[k+1] against the hand RK4 step of the law; and the flipped e-mod law must miss it."""
    dW = rk4_increment(make_law(1.0), W_k, dt)
    want = W_k + dW
    err_w = np.max(np.abs(W_k1 - want))
    tol_w = RTOL_W * np.max(np.abs(want))
    assert err_w <= tol_w, f"{what}: |W[k+1] - hand RK4| = {err_w:.3e} > {tol_w:.3e}"
    tol_dw = RTOL_DW * np.max(np.abs(dW)) + 4 * ULP * np.max(np.abs(W_k1))
    err_dw = np.max(np.abs((W_k1 - W_k) - dW))
    assert err_dw <= tol_dw, f"{what}: one-step increment off by {err_dw:.3e} > {tol_dw:.3e}"
    # the same step with the sign of the e-modification term flipped is a different answer,
    # by far more than the tolerance: a flipped engine fails the check above.
    dW_flip = rk4_increment(make_law(-1.0), W_k, dt)
    gap = np.max(np.abs(dW_flip - dW))
    assert gap > 10 * tol_dw, f"{what}: flipped e-mod only {gap:.3e} away (tolerance {tol_dw:.3e}): test has no power"


def _run(spec: str, case: str, mods: dict[str, Any], engine: str) -> tuple[Any, Any, Any]:
    p = copy.deepcopy(resolve_cases(spec)[case])
    for name, value in mods.items():
        put(p, name, value)
    put(p, "t_final", T_SHORT)
    assert get(p, "nn_on"), f"{spec}/{case}: the NN is off"
    rng = np.random.default_rng(2005)
    w = weights_for(p, 0)
    W0 = rng.uniform(-1.0, 1.0, (get(p, "nn_L") + 1, get(p, "nj")))
    WF0 = rng.uniform(-1.0, 1.0, (get(p, "nnf_L") + 1, 1)) if get(p, "nnf_in") else None
    w = with_initial_weights(w, W0, WF0)
    res = simulate(p, w, engine=engine)
    assert res.status == "ok", res.message
    assert res.n == round(T_SHORT / get(p, "dt")) + 1
    np.testing.assert_array_equal(res.signals["nn_W"][0], W0.ravel())  # nn_W[k] is W at sample k
    return p, w, res


@pytest.mark.parametrize("engine", ["c", "python"])
@pytest.mark.parametrize(("law", "spec", "case", "mods"), SCENARIOS, ids=IDS)
def test_nn_tuning_step_by_hand(law: str, spec: str, case: str, mods: dict[str, Any], engine: str) -> None:
    if engine == "c":
        require_core()
    p, w, res = _run(spec, case, mods, engine)
    sig = res.signals
    L, nj, dt = get(p, "nn_L"), get(p, "nj"), get(p, "dt")
    S, k_e = get(p, "nn_S"), get(p, "nn_k")
    lam = np.array(get(p, "lam"), dtype=float)
    V, v0 = np.asarray(w.V), np.asarray(w.v0)
    assert V.shape == (get(p, "nn_in"), L)
    checked_r = []
    for k in SAMPLES:
        x, xd = np.atleast_1d(sig["x"][k]), np.atleast_1d(sig["xd"][k])
        e_rec, r_rec = np.atleast_1d(sig["e"][k]), np.atleast_1d(sig["r"][k])
        if law == "3.18":
            e = x - xd  # (3.3)
            r = lam[0] * e[0] + e[1]  # (3.4), K = [k1, 1]
            x_nn = np.concatenate((xd, e))  # [x_d, e], Sec. 3.3
            g = get(p, "pend_g") if get(p, "plant") == "pendulum" else get(p, "flex_g")
            s = hidden(V, v0, x_nn)

            def make(sign: float, s: np.ndarray = s, r: float = r, g: float = g) -> Any:
                return law_3_18(S, k_e, g, s, r, sign)
            r_vec = np.array([r])
        else:
            e = np.concatenate((xd[:nj] - x[:nj], xd[nj:] - x[nj:]))  # e = q_d - q (4.2)/(6.12), and e'
            r_vec = e[nj:] + lam * e[:nj]  # (4.3)/(6.13)
            x_nn = np.concatenate((xd, e))  # [q_d, q_d', e, e'], Sec. 4.2 / (6.20)
            s = hidden(V, v0, x_nn)

            def make(sign: float, s: np.ndarray = s, r: np.ndarray = r_vec) -> Any:
                return law_4_15(S, k_e, s, r, sign)
        np.testing.assert_allclose(e_rec, e, rtol=1e-14, atol=1e-15, err_msg=f"e at k={k}")
        np.testing.assert_allclose(r_rec, r_vec, rtol=1e-13, atol=1e-15, err_msg=f"r at k={k}")
        checked_r.append(np.linalg.norm(r_vec))
        W_k = sig["nn_W"][k].reshape(L + 1, nj)
        W_k1 = sig["nn_W"][k + 1].reshape(L + 1, nj)
        np.testing.assert_allclose(np.atleast_1d(sig["nn_out"][k]), W_k.T @ s, rtol=1e-12, atol=1e-12,
                                   err_msg=f"NN output W^T sigma at k={k}")
        check_step(f"{engine} {spec}/{case} ({law}) k={k}", W_k, W_k1, make, dt)
    assert min(checked_r) > 1e-3, "r too small at a checked sample: the e-mod term would be untested"


FAST = [sc for sc in SCENARIOS if sc[1].startswith("flexible")]
FAST_IDS = [f"6.35-{spec}-{case}" + ("-slow-loop-6.23" if law == "6.23" else "") for law, spec, case, _ in FAST]


@pytest.mark.parametrize("engine", ["c", "python"])
@pytest.mark.parametrize(("law", "spec", "case", "mods"), FAST, ids=FAST_IDS)
def test_nnf_tuning_step_by_hand(law: str, spec: str, case: str, mods: dict[str, Any], engine: str) -> None:
    if engine == "c":
        require_core()
    p, w, res = _run(spec, case, mods, engine)
    assert get(p, "nnf_on")
    sig = res.signals
    LF, dt, eps = get(p, "nnf_L"), get(p, "dt"), get(p, "eps")
    Gamma, h = get(p, "nnf_Gamma"), get(p, "nnf_h")
    BF = np.array(get(p, "BF"), dtype=float)
    VF, vF0 = np.asarray(w.VF), np.asarray(w.vF0)
    assert VF.shape == (9, LF)
    for k in SAMPLES:
        zeta, zeta_hat = sig["zeta"][k], sig["zeta_hat"][k]
        zt = zeta - zeta_hat  # Appendix A: zeta_tilda = xF - xFE
        np.testing.assert_allclose(sig["zeta_tilde"][k], zt, rtol=1e-14, atol=1e-15)
        uF_prev = sig["u_F"][k - 1] if k > 0 else get(p, "uF0")  # Appendix A x_NNF[8] = uF (previous sample)
        s = hidden(VF, vF0, np.concatenate((zeta, zt, [uF_prev])))
        err = zt if get(p, "fast_err") == "zeta_tilde" else zeta  # (6.35) zeta; Appendix A zeta_tilda, P = I
        assert np.linalg.norm(err) > 1e-3

        def make(sign: float, s: np.ndarray = s, err: np.ndarray = err) -> Any:
            return law_6_35(Gamma, h, eps, s, err, BF, sign)
        WF_k = sig["nnf_W"][k].reshape(LF + 1, 1)
        WF_k1 = sig["nnf_W"][k + 1].reshape(LF + 1, 1)
        np.testing.assert_allclose(sig["nnf_out"][k], (WF_k.T @ s)[0], rtol=1e-12, atol=1e-12,
                                   err_msg=f"NN_F output at k={k}")
        check_step(f"{engine} {spec}/{case} (6.35) k={k}", WF_k, WF_k1, make, dt)


def test_hand_rk4_is_fourth_order_exact_for_a_linear_law() -> None:
    """Sanity of the oracle itself: for W' = a - cW the RK4 increment is the Taylor polynomial
    of the exact solution to h^4 (error O(h^5))."""
    a, c, W, h = np.array([[0.7]]), 3.0, np.array([[0.2]]), 1e-2
    dW = rk4_increment(lambda X: a - c * X, W, h)
    exact = (a / c - W) * (1 - np.exp(-c * h))
    assert abs(dW - exact).max() < (c * h) ** 5 * abs(a - c * W).max() * h
