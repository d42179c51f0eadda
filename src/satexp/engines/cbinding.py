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

from .. import blocks
from ..core.params import BASES, Params, sensor_seed, sizes
from ..core.result import SimResult, divergence_message
from ..core.signals import catalogue
from ..core.weights import Weights

try:  # the binding is built by `make`
    from .._sx import ffi, lib  # type: ignore[import-not-found]
except ImportError as exc:  # pragma: no cover - exercised only without a build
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


_KIND_ENUMS = {"sx_plant_kind": blocks.PLANTS, "sx_actuator_kind": blocks.ACTUATORS, "sx_law_kind": blocks.LAWS,
               "sx_sensor_kind": blocks.SENSORS}
"""The block enums of the C core -> the registry of :mod:`satexp.blocks` (each module names its ``C_ENUM``)."""


def _enum_value(ctype: Any, value: Any, key: str) -> int:
    """The C value of ``value``: a block kind through its module's ``C_ENUM`` (``"twolink"`` ->
    ``SX_PLANT_TWOLINK``); another enum (anti-windup scheme, ...) by the enumerator ending ``_<VALUE>``."""
    reg = _KIND_ENUMS.get(ctype.cname.removeprefix("enum ").strip())
    if reg is not None and str(value) in reg:
        return int(ctype.relements[reg[str(value)].C_ENUM])
    want = f"_{str(value).upper()}"
    hits = [v for name, v in ctype.relements.items() if name.endswith(want)]
    if len(hits) != 1:
        raise ValueError(f"{key}: {value!r} is not a {ctype.cname} of the C core "
                         f"(has {', '.join(sorted(ctype.relements))})")
    return int(hits[0])


_LAYOUTS: dict[str, list[tuple[str, str, Any]]] = {}
"""C struct name -> its fields as (name, rule, C type), read from cffi once per struct."""


def _layout(ctype: Any) -> list[tuple[str, str, Any]]:
    lay = _LAYOUTS.get(ctype.cname)
    if lay is None:
        lay = []
        for name, f in ctype.fields:
            t = f.type
            if t.kind in ("struct", "array", "enum"):
                rule = t.kind
            elif t.kind == "primitive" and t.cname in ("int", "double"):
                rule = t.cname
            elif t.kind == "primitive" and t.cname == "long long":  # the sensor's seed
                rule = "int"
            else:  # pragma: no cover - a new C field type needs a rule here
                raise TypeError(f"sx_params field {name}: no rule for C type {t.cname}")
            lay.append((name, rule, t))
        _LAYOUTS[ctype.cname] = lay
    return lay


def _fill_struct(dst: Any, src: Any, ctype: Any, key: str) -> None:
    """Fill the cffi struct ``dst`` of type ``ctype`` from the dataclass ``src``, field by field.

    Every C field must exist on the Python side under the same name (the
    Python-only fields, such as the horizon or the weight ranges, are not
    sent).  Arrays are C arrays of a fixed length; a Python list may be
    shorter only where the validated configuration uses fewer entries (the
    per-joint gains of a one-joint plant): the unused tail stays zero.
    """
    for name, rule, t in _layout(ctype):
        if not hasattr(src, name):
            full = f"{key}.{name}" if key else name
            raise TypeError(f"sx_params field {full} has no Python counterpart in {type(src).__name__}")
        val = getattr(src, name)
        if rule == "double":
            setattr(dst, name, float(val))
        elif rule == "int":
            setattr(dst, name, int(val))
        elif rule == "struct":
            _fill_struct(getattr(dst, name), val, t, f"{key}.{name}" if key else name)
        elif rule == "array":
            vals = [float(v) for v in val]
            if len(vals) > t.length:
                raise ValueError(f"{key + '.' if key else ''}{name}: {len(vals)} entries do not fit the C core's "
                                 f"{t.length}")
            if vals:
                getattr(dst, name)[0:len(vals)] = vals
        else:  # enum
            setattr(dst, name, _enum_value(t, val, f"{key}.{name}" if key else name))


def to_c_params(p: Params) -> Any:
    """Validate :class:`Params` and fill an ``sx_params`` struct (cffi), derived from the C type.

    Parameters
    ----------
    p : Params

    Returns
    -------
    cdata ``sx_params *``

    Raises
    ------
    satexp.core.params.ParamError
        One line naming the key (the same error the reference engine gives).
    """
    if lib is None:
        raise RuntimeError(f"the C core is not built; run `make` ({_IMPORT_ERROR})")
    p.ensure_valid()  # once: a validated Params (a resolved spec case) is not checked again
    c = ffi.new("sx_params *")
    _fill_struct(c[0], p, ffi.typeof("sx_params"), "")
    return c


class CoreMismatch(RuntimeError):
    """The Python blocks (:mod:`satexp.blocks`) and the C core disagree: a kind, a size, a label or a signal."""


def signal_table(cp: Any) -> list[tuple[str, int, int]]:
    """``sx_signal_table`` of a filled ``sx_params``: (name, width, column offset in ``sx_signals``) per signal."""
    out = ffi.new("sx_signal_info[]", lib.SX_MAX_SIGNALS)
    n = ffi.new("int *")
    _check(lib.sx_signal_table(cp, out, lib.SX_MAX_SIGNALS, n), "sx_signal_table")
    return [(ffi.string(out[i].name).decode(), int(out[i].width), int(out[i].column)) for i in range(n[0])]


def _example(plant: str) -> Params:
    """A valid configuration of ``plant``: its own base, else the first base it runs on.

    Ten samples long: only its sizes and signals are compared with C, so the user's memory limit
    (``SATEXP_MAX_BYTES``) never refuses the import."""
    if plant in BASES:
        p = BASES[plant]()
        p.t_final = 10 * p.dt
        return p
    for make in BASES.values():
        p = make()
        p.plant = plant
        p.t_final = 10 * p.dt
        if not p.errors():
            return p
    raise CoreMismatch(f"plant {plant!r}: no base parameter set validates for it")  # pragma: no cover


def check_blocks() -> None:
    """Check :mod:`satexp.blocks` against the C core, once (at import).

    The enumerators (``relements``) of every block enum; every plant's sizes
    (``sx_sim_sizes`` against :func:`satexp.core.params.sizes`), state labels
    (``sx_state_label``) and signals (``sx_signal_table`` against the
    catalogue); every actuator's ``NSTATE`` (``sx_actuator_nstate``); every
    law's states and signals on a plant it runs on; every sensor kind's state count and
    signals on every plant.

    Raises
    ------
    CoreMismatch
        Naming the kind and what differs.
    """
    for cname, reg in _KIND_ENUMS.items():
        have = dict(ffi.typeof(cname).relements)
        want = {m.C_ENUM: int(m.C_VALUE) for m in reg.values()}
        if have != want:
            raise CoreMismatch(f"{cname}: the C core has {sorted(have.items())}, satexp.blocks {sorted(want.items())}")
    import copy

    fields = [f for f, _ in ffi.typeof("sx_sizes").fields]
    configs: list[tuple[Params, Any]] = []
    examples = {name: _example(name) for name in blocks.PLANTS}
    for name, mod in blocks.PLANTS.items():
        p = examples[name]
        cp = to_c_params(p)
        configs.append((p, cp))
        labels = [ffi.string(lib.sx_state_label(cp, i)).decode() for i in range(p.nx)]
        if labels != list(mod.labels):
            raise CoreMismatch(f"plant {name!r}: state labels {list(mod.labels)} vs C {labels}")
    for lname, law in blocks.LAWS.items():
        if any(p.controller.law == lname for p, _ in configs):
            continue
        for p0 in examples.values():
            if law.available(p0.plant_type):
                q = copy.copy(p0)
                q.controller = copy.copy(p0.controller)
                q.controller.law = lname
                if not q.errors():
                    configs.append((q, to_c_params(q)))
                    break
    for p, cp in configs:
        z = ffi.new("sx_sizes *")
        _check(lib.sx_sim_sizes(cp, z), "sx_sim_sizes")
        py = sizes(p)
        bad = [f for f in fields if getattr(z, f) != getattr(py, f)]
        if bad:
            raise CoreMismatch(f"plant {p.plant!r}, law {p.controller.law!r}: sizes {bad} differ "
                               f"(C {[getattr(z, f) for f in bad]}, Python {[getattr(py, f) for f in bad]})")
        c_sig = [(nm, w) for nm, w, _ in signal_table(cp)]
        py_sig = [(i.name, i.width) for i in catalogue(p)]
        if c_sig != py_sig:
            raise CoreMismatch(f"plant {p.plant!r}, law {p.controller.law!r}: signals {py_sig} vs C {c_sig}")
    for sname, smod in blocks.SENSORS.items():  # each sensor kind on each plant: its state count and its signal
        for ex in examples.values():
            p = copy.deepcopy(ex)
            p.sensor.kind = sname
            cp = to_c_params(p)
            z = ffi.new("sx_sizes *")
            _check(lib.sx_sim_sizes(cp, z), "sx_sim_sizes")
            if z.nsens != sizes(p).nsens or z.nsens != smod.NSTATE * p.nx:
                raise CoreMismatch(f"sensor {sname!r} on plant {p.plant!r}: state doubles {sizes(p).nsens} "
                                   f"vs C {z.nsens}")
            c_sig = [(nm, w) for nm, w, _ in signal_table(cp)]
            py_sig = [(i.name, i.width) for i in catalogue(p)]
            if c_sig != py_sig:
                raise CoreMismatch(f"sensor {sname!r} on plant {p.plant!r}: signals {py_sig} vs C {c_sig}")
    a = ffi.new("sx_actuator_params *")
    for name, mod in blocks.ACTUATORS.items():
        a.kind = int(mod.C_VALUE)
        if lib.sx_actuator_nstate(a) != mod.NSTATE:
            raise CoreMismatch(f"actuator {name!r}: NSTATE {mod.NSTATE} vs C {lib.sx_actuator_nstate(a)}")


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
        self._cp.sensor.seed = sensor_seed(p, getattr(w, "noise_seed", 0))  # -1: the run's seed
        z = sizes(p)  # = sx_sim_sizes (checked at import); the C core checks the params once, in sx_sim_init
        L, LF = p.nn.n_hidden, p.nnf.n_hidden
        self.V = _as_c_array(w.V, (z.nn_in, L), "V")
        self.v0 = _as_c_array(w.v0, (L,), "v0")
        if z.nfast:
            self.VF = _as_c_array(w.VF, (z.nnf_in, LF), "VF")
            self.vF0 = _as_c_array(w.vF0, (LF,), "vF0")
        else:
            self.VF = self.vF0 = np.zeros(0)
        self.W0 = _as_c_array(w.W0, (L + 1, z.nj), "W0")
        self.WF0 = _as_c_array(w.WF0, (z.nwf, 1) if z.nfast else (0, 1), "WF0")
        self.work = np.zeros(z.work_len)
        self.sim = ffi.new("sx_sim *")
        _check(
            lib.sx_sim_init(self.sim, self._cp, _wptr(self.work), z.work_len,
                            _ptr(self.V), _ptr(self.v0), _ptr(self.VF), _ptr(self.vF0)),
            "sx_sim_init",
        )
        self._sz = self.sim.z  # the sx_sizes the core computed in sx_sim_init
        self.reset()

    @property
    def sizes(self) -> Any:
        """The ``sx_sizes`` of this configuration."""
        return self._sz

    def reset(self) -> None:
        """Back to t = 0 with the initial conditions and the initial weights."""
        _check(lib.sx_sim_reset(self.sim, _ptr(self.W0), _ptr(self.WF0) if self._sz.nfast else ffi.NULL),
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
        p = self.p
        cols: dict[str, np.ndarray] = {}
        sig = ffi.new("sx_signals *")
        infos = catalogue(p)
        table = signal_table(self._cp)
        if [(i.name, i.width) for i in infos] != [(nm, w) for nm, w, _ in table]:  # pragma: no cover - import check
            raise CoreMismatch(f"signals of {p.plant!r}: catalogue {[i.name for i in infos]} vs C {[t[0] for t in table]}")
        shapes = [(n, i.width) if (i.width > 1 or i.name in ("nn_W", "nnf_W")) else (n,) for i in infos]
        sizes_ = [int(np.prod(sh)) for sh in shapes]
        offsets, off = [], 0
        for k, sz in enumerate(sizes_ + [n]):
            off += (-off - 8 * k) % 512  # column k starts at byte -64*k mod 4096
            offsets.append(off)
            off += sz
        buf = np.empty(off)
        base = ffi.cast("char *", sig)
        for info, (_, _, column), sh, o, sz in zip(infos, table, shapes, offsets, sizes_):
            arr = buf[o : o + sz].reshape(sh)
            cols[info.name] = arr
            ffi.cast("double **", base + column)[0] = _wptr(arr)  # the pointer of sx_signals at that offset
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
        if z.nfast:
            wf["WF"] = np.frombuffer(ffi.buffer(lib.sx_sim_weights_F(self.sim), 8 * z.nwf)).reshape(-1, 1).copy()
        return SimResult(t=tcol[:k], signals=signals, status=status, message=message, engine="c",
                         weights_final=wf)


if lib is not None:
    check_blocks()
