"""The C engine: a small Pythonic API over the cffi binding ``satexp._sx``.

Layer 3 of 3 (argon2-cffi style).  It checks shape, dtype and contiguity of
every array before a pointer reaches C (python-soundfile style), passes numpy
buffers zero-copy with ``ffi.from_buffer``, and turns a C status code into a
:class:`CoreError` carrying ``sx_strerror``'s message.

The entry point both engines share is :func:`satexp.engines.simulate`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..core.params import LAW_CODE, PLANT_CODE, Params
from ..core.result import SimResult, divergence_message
from ..core.signals import SIGNAL_NAMES_BASE, SIGNAL_NAMES_FAST, catalogue
from ..core.weights import Weights

try:  # the binding is built by `make`
    from .. import _sx  # type: ignore[attr-defined]

    ffi = _sx.ffi
    lib = _sx.lib
except ImportError as exc:  # pragma: no cover - exercised only without a build
    _sx = None
    ffi = lib = None
    _IMPORT_ERROR: Exception | None = exc
else:
    _IMPORT_ERROR = None


class CoreError(RuntimeError):
    """A status code from the C core, with its message.

    Attributes
    ----------
    code : int
        The ``sx_status`` value.
    """

    def __init__(self, code: int, where: str) -> None:
        self.code = code
        msg = ffi.string(lib.sx_strerror(code)).decode() if lib is not None else f"status {code}"
        super().__init__(f"{where}: {msg} (sx_status {code})")


def available() -> bool:
    """True when the C binding is built (``make``)."""
    return lib is not None


def _check(code: int, where: str) -> None:
    if code != 0:
        raise CoreError(code, where)


def _as_c_array(a: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    """Check that ``a`` is a C-contiguous float64 array of ``shape`` (no silent copies)."""
    if not isinstance(a, np.ndarray):
        raise TypeError(f"{name}: expected a numpy array, got {type(a).__name__}")
    if a.dtype != np.float64:
        raise TypeError(f"{name}: expected dtype float64, got {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not a.flags.c_contiguous:
        raise ValueError(f"{name}: expected a C-contiguous array")
    return a


def _ptr(a: np.ndarray) -> Any:
    return ffi.cast("double *", ffi.from_buffer(a, require_writable=False)) if a.size else ffi.NULL


def _wptr(a: np.ndarray) -> Any:
    return ffi.cast("double *", ffi.from_buffer(a, require_writable=True))


def _fill(dst: Any, values: list[float] | tuple[float, ...], n: int) -> None:
    for i in range(min(n, len(values))):
        dst[i] = float(values[i])


def to_c_params(p: Params) -> Any:
    """Fill an ``sx_params`` struct (cffi) from :class:`Params`.

    Parameters
    ----------
    p : Params

    Returns
    -------
    cdata ``sx_params *``
    """
    if lib is None:
        raise RuntimeError(f"the C core is not built; run `make` ({_IMPORT_ERROR})")
    c = ffi.new("sx_params *")
    c.plant = PLANT_CODE[p.plant]
    c.law = LAW_CODE[p.law]
    c.dt = p.dt
    c.act.tau_max, c.act.tau_min, c.act.slope = p.actuator.tau_max, p.actuator.tau_min, p.actuator.slope
    c.pend_a, c.pend_b, c.pend_g = p.pend_a, p.pend_b, p.pend_g
    c.m1, c.m2, c.l1, c.l2 = p.m1, p.m2, p.l1, p.l2
    _fill(c.td_amp, p.td_amp, 2)
    c.td_omega = p.td_omega
    c.flex_d, c.flex_g, c.eps = p.flex_d, p.flex_g, p.eps
    _fill(c.AF, p.AF, 16)
    _fill(c.BF, p.BF, 4)
    _fill(c.KffT_inv, p.KffT_inv, 4)
    _fill(c.Hff_inv, p.Hff_inv, 4)
    _fill(c.Vfr, p.Vfr, 2)
    _fill(c.Bf, p.Bf, 2)
    _fill(c.x0, p.x0, 4)
    _fill(c.zeta0, p.zeta0, 4)
    _fill(c.zeta_hat0, p.zeta_hat0, 4)
    c.uF0 = p.uF0
    _fill(c.Kv, p.Kv, 2)
    _fill(c.lam, p.lam, 2)
    c.fhat, c.robust, c.fM, c.tauM = int(p.fhat), int(p.robust), p.fM, p.tauM
    for dst, src in ((c.nn, p.nn), (c.nnf, p.nnf)):
        dst.on, dst.emod, dst.n_hidden, dst.S, dst.k = int(src.on), int(src.emod), src.n_hidden, src.S, src.k
    c.nn.n_in = p.nn_in
    c.nnf.n_in = p.nnf_in
    c.fast_on, c.robust_F, c.epsM = int(p.fast_on), int(p.robust_F), p.epsM
    _fill(c.KF, p.KF, 4)
    c.fast_err = 1 if p.fast_err == "zeta_tilde" else 0
    c.open_loop = int(p.open_loop)
    c.bound = p.bound
    return c


class CoreSim:
    """One instance of the C loop, stepped sample by sample (real-time use).

    Parameters
    ----------
    p : Params
    w : Weights
        First layers and initial second layers; the arrays are kept alive by
        this object for as long as it lives (the C core borrows them).

    Examples
    --------
    >>> sim = CoreSim(p, w)                 # doctest: +SKIP
    >>> s = sim.step(ref_row)               # outputs of this sample, then one RK4 step
    """

    def __init__(self, p: Params, w: Weights) -> None:
        self.p = p
        self._cp = to_c_params(p)
        self._sz = ffi.new("sx_sizes *")
        _check(lib.sx_sim_sizes(self._cp, self._sz), "sx_sim_sizes")
        z = self._sz
        L, LF = p.nn.n_hidden, p.nnf.n_hidden
        self.V = _as_c_array(w.V, (z.nn_in, L), "V")
        self.v0 = _as_c_array(w.v0, (L,), "v0")
        if z.nnf_in:
            self.VF = _as_c_array(w.VF, (z.nnf_in, LF), "VF")
            self.vF0 = _as_c_array(w.vF0, (LF,), "vF0")
        else:
            self.VF = self.vF0 = np.zeros(0)
        self.W0 = _as_c_array(w.W0, (L + 1, z.nj), "W0")
        self.WF0 = _as_c_array(w.WF0, (z.nwf, 1) if z.nnf_in else (0, 1), "WF0")
        self.work = np.zeros(z.work_len)
        self.sim = ffi.new("sx_sim *")
        _check(
            lib.sx_sim_init(self.sim, self._cp, _wptr(self.work), z.work_len,
                            _ptr(self.V), _ptr(self.v0), _ptr(self.VF), _ptr(self.vF0)),
            "sx_sim_init",
        )
        self.reset()

    @property
    def sizes(self) -> Any:
        """The ``sx_sizes`` of this configuration."""
        return self._sz

    def reset(self) -> None:
        """Back to t = 0 with the initial conditions and the initial weights."""
        _check(lib.sx_sim_reset(self.sim, _ptr(self.W0), _ptr(self.WF0) if self._sz.nnf_in else ffi.NULL),
               "sx_sim_reset")

    def step(self, ref_row: np.ndarray) -> Any:
        """Compute the outputs of this sample from ``ref_row`` [3*nj], then advance one step.

        Returns
        -------
        cdata ``sx_sample``
            Copy of every signal of the sample.
        """
        ref_row = _as_c_array(ref_row, (self._sz.nref,), "ref_row")
        out = ffi.new("sx_sample *")
        _check(lib.sx_sim_step(self.sim, _ptr(ref_row), out), "sx_sim_step")
        return out

    def state(self) -> np.ndarray:
        """Copy of the continuous state."""
        return np.frombuffer(ffi.buffer(lib.sx_sim_state(self.sim), 8 * self._sz.nstate), dtype=np.float64).copy()

    def columns(self, n: int) -> tuple[dict[str, np.ndarray], np.ndarray, Any]:
        """Fresh signal columns for ``n`` samples and the ``sx_signals`` pointing at them.

        All columns are views of one buffer, each starting 64 bytes further into
        the 4 KiB page than the last: separately allocated columns all start at
        the same page offset, and the ~30 streams the core writes per sample then
        fight over the same L1 cache sets (measured: about 2x slower).
        """
        z, p = self._sz, self.p
        cols: dict[str, np.ndarray] = {}
        sig = ffi.new("sx_signals *")
        infos = catalogue(p)
        shapes = [(n, i.width) if (i.width > 1 or i.name in ("nn_W", "nnf_W")) else (n,) for i in infos]
        sizes = [int(np.prod(sh)) for sh in shapes]
        offsets, off = [], 0
        for k, sz in enumerate(sizes + [n]):
            off += (-off - 8 * k) % 512  # column k starts at byte -64*k mod 4096
            offsets.append(off)
            off += sz
        buf = np.empty(off)
        for info, sh, o, sz in zip(infos, shapes, offsets, sizes):
            arr = buf[o : o + sz].reshape(sh)
            cols[info.name] = arr
            setattr(sig, info.name, _wptr(arr))
        names = SIGNAL_NAMES_BASE + (SIGNAL_NAMES_FAST if z.nnf_in else ())
        assert set(cols) == set(names)
        tcol = buf[offsets[-1] : offsets[-1] + n]
        sig.t = _wptr(tcol)
        return cols, tcol, sig

    def run(self, ref: np.ndarray) -> SimResult:
        """Run every sample of ``ref`` [n, 3*nj] through ``sx_sim_run`` into fresh columns."""
        z, p = self._sz, self.p
        n = ref.shape[0]
        ref = _as_c_array(ref, (n, z.nref), "ref")
        cols, tcol, sig = self.columns(n)
        n_done = ffi.new("long *")
        code = lib.sx_sim_run(self.sim, n, _ptr(ref), sig, n_done)
        k = int(n_done[0])
        status, message = "ok", ""
        if code == lib.SX_E_DIVERGED:
            status = "diverged"
            message = divergence_message(p, k, self.state())
        elif code != 0:
            raise CoreError(code, "sx_sim_run")
        signals = {name: a[:k] for name, a in cols.items()}
        wf = {"W": np.frombuffer(ffi.buffer(lib.sx_sim_weights(self.sim), 8 * z.nw)).reshape(-1, z.nj).copy()}
        if z.nnf_in:
            wf["WF"] = np.frombuffer(ffi.buffer(lib.sx_sim_weights_F(self.sim), 8 * z.nwf)).reshape(-1, 1).copy()
        return SimResult(t=tcol[:k], signals=signals, status=status, message=message, engine="c",
                         weights_final=wf)
