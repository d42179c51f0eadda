"""Weights from a seed: the fixed random first layers V, v0 (and V_F, v_F0).

Two initialisers hand the *same arrays* to both engines:

* :func:`draw` -- numpy ``Generator`` (PCG64) seeded with ``seed``: V ~ U(v_range),
  v0 ~ U(v0_range) over the ranges of Secs. 3.5, 4.4 and 6.6.
* :func:`draw_appendix` -- Appendix A's own stream: ``srand(10000)`` and
  ``rand()/RAND_MAX`` of Microsoft's C runtime, so a run starts from the
  dissertation's own weights (with the Appendix A defects fixed, see
  docs/fidelity.md: braces on the v0 loops, RAND_MAX = 32767 not 32676).

The second layer W starts at zero (Sec. 3.4 "NN Weights Initialization").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import Params

APPENDIX_SEED = 10000  # Appendix A: srand(10000)
MSVC_RAND_MAX = 32767  # Appendix A writes RAN_MAX = 32676 (a typo, docs/fidelity.md)


class MsvcRand:
    """Microsoft C runtime ``rand()``: state = state*214013 + 2531011 mod 2^32,
    output (state >> 16) & 0x7fff.

    Parameters
    ----------
    seed : int
        The argument of ``srand``.
    """

    def __init__(self, seed: int = 1) -> None:
        self.state = seed & 0xFFFFFFFF

    def rand(self) -> int:
        """Next value in [0, 32767]."""
        self.state = (self.state * 214013 + 2531011) & 0xFFFFFFFF
        return (self.state >> 16) & 0x7FFF

    def uniform(self, lo: float, hi: float, shape: tuple[int, ...]) -> np.ndarray:
        """Appendix A transform ``(rand()/RAND_MAX)*(hi - lo) + lo``, row-major fill."""
        n = int(np.prod(shape))
        raw = np.array([self.rand() for _ in range(n)], dtype=np.float64)
        return ((raw / MSVC_RAND_MAX) * (hi - lo) + lo).reshape(shape)


@dataclass
class Weights:
    """First layers (fixed) and initial second layers of the NN(s).

    Attributes
    ----------
    V : ndarray, shape (n_in, L)
    v0 : ndarray, shape (L,)
    VF : ndarray, shape (9, LF) or (0, 0) when there is no NN_F
    vF0 : ndarray, shape (LF,) or (0,)
    W0 : ndarray, shape (L+1, nj)
    WF0 : ndarray, shape (LF+1, 1) or (0, 1)
    source : str
        ``"seed:<n>"`` or ``"appendix"``.
    noise_seed : int
        The run's seed for the sensor's noise stream (issue 15 item 4): ``n`` for ``"seed:<n>"``,
        :data:`APPENDIX_SEED` for ``"appendix"``; used where the spec leaves ``sensor.seed = -1``
        (:func:`satexp.core.params.sensor_seed`), so different seeds give different noise and the same
        seed the same noise in any process, on either engine.
    """

    V: np.ndarray
    v0: np.ndarray
    VF: np.ndarray
    vF0: np.ndarray
    W0: np.ndarray
    WF0: np.ndarray
    source: str
    noise_seed: int = 0

    def as_dict(self) -> dict[str, np.ndarray]:
        """Arrays by name (for ``np.savez``)."""
        return {"V": self.V, "v0": self.v0, "VF": self.VF, "vF0": self.vF0, "W0": self.W0, "WF0": self.WF0}


def _finish(p: Params, V: np.ndarray, v0: np.ndarray, VF: np.ndarray, vF0: np.ndarray, source: str,
            noise_seed: int = 0) -> Weights:
    W0 = np.zeros((p.nn.n_hidden + 1, p.nj))
    WF0 = np.zeros((p.nnf.n_hidden + 1, 1)) if p.nnf_in else np.zeros((0, 1))
    def c(a: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=np.float64)

    return Weights(V=c(V), v0=c(v0), VF=c(VF), vF0=c(vF0), W0=c(W0), WF0=c(WF0), source=source,
                   noise_seed=int(noise_seed))


def draw(p: Params, seed: int) -> Weights:
    """Draw the first layers with ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    p : Params
        Sizes and ranges (``p.nn``, ``p.nnf``).
    seed : int
        Non-negative seed.

    Returns
    -------
    Weights
        Order of the draws: V, v0, then VF, vF0 (flexible link only).
    """
    rng = np.random.default_rng(seed)
    L = p.nn.n_hidden
    V = rng.uniform(*p.nn.v_range, size=(p.nn_in, L))
    v0 = rng.uniform(*p.nn.v0_range, size=L)
    if p.nnf_in:
        LF = p.nnf.n_hidden
        VF = rng.uniform(*p.nnf.v_range, size=(p.nnf_in, LF))
        vF0 = rng.uniform(*p.nnf.v0_range, size=LF)
    else:
        VF, vF0 = np.zeros((0, 0)), np.zeros(0)
    return _finish(p, V, v0, VF, vF0, f"seed:{seed}", seed)


def draw_appendix(p: Params) -> Weights:
    """Appendix A's initialiser: ``srand(10000)``, then V, v0, VF, vF0 in that order.

    Parameters
    ----------
    p : Params
        Sizes and ranges.

    Returns
    -------
    Weights
    """
    g = MsvcRand(APPENDIX_SEED)
    L = p.nn.n_hidden
    V = g.uniform(*p.nn.v_range, (p.nn_in, L))
    v0 = g.uniform(*p.nn.v0_range, (L,))
    if p.nnf_in:
        LF = p.nnf.n_hidden
        VF = g.uniform(*p.nnf.v_range, (p.nnf_in, LF))
        vF0 = g.uniform(*p.nnf.v0_range, (LF,))
    else:
        VF, vF0 = np.zeros((0, 0)), np.zeros(0)
    return _finish(p, V, v0, VF, vF0, "appendix", APPENDIX_SEED)


def weights_for(p: Params, seed: int | str) -> Weights:
    """``seed`` an int -> :func:`draw`; ``"appendix"`` -> :func:`draw_appendix`."""
    if isinstance(seed, str):
        if seed != "appendix":
            raise ValueError(f"seed must be an integer or 'appendix', got {seed!r}")
        return draw_appendix(p)
    return draw(p, int(seed))
