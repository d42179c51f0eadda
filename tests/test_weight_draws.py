"""The random first layers: V ~ U(v_range), v0 ~ U(v0_range) (and V_F, v_F0).

Secs. 3.5, 4.4 and 6.6 say the first-layer weights are "uniformly randomly
distributed" on the stated ranges.  The seeded draw is tested against that
distribution with Kolmogorov-Smirnov, pooled over a fixed set of seeds (so the
test is deterministic and has power), for the ranges of every case of every
shipped spec.  Appendix A's own initialiser is checked against an independent
transcription of its loops and of the Microsoft C runtime's rand().
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import pytest
import scipy.stats
from _book_access import draw_appendix, get, put, resolve_cases, shipped_spec_paths, weights_for

# Significance level of every KS test here.  Each test is deterministic (fixed
# seeds), so a correct draw passes always; under a correct uniform draw a
# given test would reject with probability ALPHA.
ALPHA = 1e-3
SEEDS = range(200)  # pooled: e.g. V of the pendulum gives 200 x 4 x 10 = 8000 numbers

CASES = [(spec, case) for spec in shipped_spec_paths() for case in resolve_cases(spec)]
IDS = [f"{s}-{c}" for s, c in CASES]


def _pooled(p: Any, arrays: tuple[str, ...]) -> dict[str, np.ndarray]:
    out: dict[str, list[np.ndarray]] = {a: [] for a in arrays}
    for seed in SEEDS:
        w = weights_for(p, seed)
        for a in arrays:
            out[a].append(np.asarray(getattr(w, a)).ravel())
    return {a: np.concatenate(v) for a, v in out.items()}


def _ks(x: np.ndarray, lo: float, hi: float) -> Any:
    return scipy.stats.kstest(x, scipy.stats.uniform(loc=lo, scale=hi - lo).cdf)


def _layers(p: Any) -> list[tuple[str, str, tuple[int, ...]]]:
    """(Weights attribute, range accessor, expected shape of one draw)."""
    out = [("V", "nn_v_range", (get(p, "nn_in"), get(p, "nn_L"))), ("v0", "nn_v0_range", (get(p, "nn_L"),))]
    if get(p, "nnf_in"):
        out += [("VF", "nnf_v_range", (get(p, "nnf_in"), get(p, "nnf_L"))), ("vF0", "nnf_v0_range", (get(p, "nnf_L"),))]
    return out


@pytest.mark.parametrize(("spec", "case"), CASES, ids=IDS)
def test_first_layers_are_uniform_on_the_spec_ranges(spec: str, case: str) -> None:
    p = resolve_cases(spec)[case]
    layers = _layers(p)
    w = weights_for(p, 0)
    for attr, _rng, shape in layers:
        assert np.asarray(getattr(w, attr)).shape == shape, f"{spec}/{case}: {attr} shape"
    pooled = _pooled(p, tuple(a for a, _, _ in layers))
    for attr, rng_name, shape in layers:
        lo, hi = get(p, rng_name)
        x = pooled[attr]
        assert x.size == len(SEEDS) * int(np.prod(shape))
        assert x.min() >= lo and x.max() <= hi, f"{spec}/{case}: {attr} leaves [{lo}, {hi}]: [{x.min()}, {x.max()}]"
        res = _ks(x, lo, hi)
        assert res.pvalue > ALPHA, (f"{spec}/{case}: {attr} is not U({lo}, {hi}) over {len(SEEDS)} seeds: "
                                    f"KS D = {res.statistic:.4f}, p = {res.pvalue:.2e} < alpha = {ALPHA}")


@pytest.mark.parametrize("spec", sorted({s for s, _ in CASES}))
def test_halving_the_V_range_would_be_detected(spec: str) -> None:
    """The same KS test rejects a draw on half the range (D = 1/4 for a symmetric range)."""
    p = copy.deepcopy(next(iter(resolve_cases(spec).values())))
    lo, hi = get(p, "nn_v_range")
    put(p, "nn_v_range", (lo / 2, hi / 2))
    x = _pooled(p, ("V",))["V"]
    res = _ks(x, lo, hi)
    assert res.pvalue < ALPHA, f"{spec}: KS did not reject V on half the range (p = {res.pvalue:.3g})"
    assert res.statistic == pytest.approx(0.25, abs=0.03)


def test_seeds_give_different_draws() -> None:
    p = resolve_cases("pendulum")["pd"]
    a, b = weights_for(p, 0), weights_for(p, 1)
    assert not np.array_equal(a.V, b.V) and not np.array_equal(a.v0, b.v0)
    np.testing.assert_array_equal(weights_for(p, 7).V, weights_for(p, 7).V)  # a seed is a seed
    assert not np.any(a.W0), "W starts at zero (Sec. 3.4 'The weights W are initialized at zero')"


# ------------------------------------------------------- Appendix A's draw
def _msvc_rand(seed: int):
    """Microsoft C runtime rand(): x = x*214013 + 2531011 (mod 2^32), out = (x >> 16) & 0x7fff."""
    x = seed & 0xFFFFFFFF
    while True:
        x = (x * 214013 + 2531011) & 0xFFFFFFFF
        yield (x >> 16) & 0x7FFF


def test_msvc_rand_transcription_matches_published_output() -> None:
    g = _msvc_rand(1)
    assert [next(g) for _ in range(5)] == [41, 18467, 6334, 26500, 19169]


@pytest.mark.parametrize(("spec", "case"), CASES, ids=IDS)
def test_appendix_initialiser(spec: str, case: str) -> None:
    """Appendix A: srand(10000); V[i][j] = rand()/RAN_MAX; V[i][j] = V[i][j]*(V_max - V_min) + V_min,
    row-major, then v0, VF, vF0, each element transformed (the missing braces of the v0 loops,
    docs/fidelity.md A1, and RAN_MAX = 32676 for 32767, A2, are the documented fixes)."""
    p = resolve_cases(spec)[case]
    w = draw_appendix(p)
    g = _msvc_rand(10000)
    for attr, rng_name, shape in _layers(p):
        lo, hi = get(p, rng_name)
        got = np.asarray(getattr(w, attr))
        assert got.shape == shape
        assert got.min() >= lo and got.max() <= hi, f"{spec}/{case}: appendix {attr} leaves [{lo}, {hi}]"
        n = int(np.prod(shape))
        want = np.array([(next(g) / 32767.0) * (hi - lo) + lo for _ in range(n)]).reshape(shape)
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-14, err_msg=f"{spec}/{case}: appendix {attr}")
    if not get(p, "nnf_in"):
        assert np.asarray(w.VF).size == 0 and np.asarray(w.vF0).size == 0
