"""The cffi binding: array checks before C, status codes as exceptions, step API = run."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_core

from satexp.core import params
from satexp.core.params import ParamError
from satexp.engines import simulate
from satexp.engines.cbinding import CoreError, CoreSim, _check, ffi, lib, to_c_params
from satexp.core.trajectory import reference_rows
from satexp.core.weights import weights_for


def test_every_status_has_a_message() -> None:
    require_core()
    msgs = {ffi.string(lib.sx_strerror(c)).decode() for c in range(9)}
    assert len(msgs) == 9
    assert ffi.string(lib.sx_strerror(99)).decode() == "unknown status code"


def test_bad_param_raises_core_error_with_message() -> None:
    require_core()
    p = params.defaults("pendulum")
    c = to_c_params(p)
    c.dt = 0.0  # past the Python validation: the core's own check, its status and message
    with pytest.raises(CoreError, match=r"sx_sim_sizes: a parameter is out of its domain \(sx_status 2\)"):
        _check(lib.sx_sim_sizes(c, ffi.new("sx_sizes *")), "sx_sim_sizes")
    p.dt = 0.0  # through the engine entry: refused by the validation, one line naming the key
    with pytest.raises(ParamError, match=r"^Params: dt: must be > 0, got 0.0$"):
        CoreSim(p, weights_for(params.defaults("pendulum"), 0))
    p = params.defaults("pendulum")
    p.controller.law = "lagrange"  # the pendulum has no Lagrangian model: refused before C
    with pytest.raises(ParamError, match="controller.law: 'lagrange' is not available for plant 'pendulum'"):
        CoreSim(p, weights_for(p, 0))


@pytest.mark.parametrize("bad", ["dtype", "shape", "noncontig"])
def test_arrays_are_checked_before_c(bad: str) -> None:
    require_core()
    p = params.defaults("pendulum")
    w = weights_for(p, 0)
    if bad == "dtype":
        w.V = w.V.astype(np.float32)
        err: type[Exception] = TypeError
    elif bad == "shape":
        w.V = np.zeros((3, 10))
        err = ValueError
    else:
        w.V = np.asfortranarray(np.zeros((4, 10)))  # F-ordered, not C-contiguous
        err = ValueError
    with pytest.raises(err, match="V"):
        CoreSim(p, w)


def test_zero_copy_weights_are_borrowed() -> None:
    require_core()
    p = params.defaults("pendulum")
    w = weights_for(p, 0)
    sim = CoreSim(p, w)
    assert sim.V is w.V  # no copy was made


@pytest.mark.parametrize("base", ["pendulum", "twolink", "flexible"])
def test_step_api_equals_run(base: str) -> None:
    """A real-time loop calling sx_sim_step sample by sample reproduces sx_sim_run exactly."""
    require_core()
    p = params.base(base)
    p.t_final = 0.3
    p.nn.on = True
    p.nnf.on = p.plant == "flexible"
    w = weights_for(p, 1)
    whole = simulate(p, w, "c")
    sim = CoreSim(p, w)
    ref = reference_rows(p)
    taus = []
    for k in range(ref.shape[0]):
        s = sim.step(np.ascontiguousarray(ref[k]))
        taus.append(list(s.tau)[: p.nj])
    np.testing.assert_array_equal(np.array(taus).reshape(whole.signals["tau"].shape), whole.signals["tau"])


def test_output_twice_is_idempotent_and_advance_needs_output() -> None:
    require_core()
    p = params.defaults("flexible")
    p.nn.on = p.nnf.on = True
    sim = CoreSim(p, weights_for(p, 0))
    ref = np.ascontiguousarray(reference_rows(p)[0])
    a, b = ffi.new("sx_sample *"), ffi.new("sx_sample *")
    rp = ffi.cast("double *", ffi.from_buffer(ref))
    assert lib.sx_sim_output(sim.sim, rp, a) == 0
    assert lib.sx_sim_output(sim.sim, rp, b) == 0
    assert ffi.buffer(a)[:] == ffi.buffer(b)[:]
    assert lib.sx_sim_advance(sim.sim) == 0
    assert lib.sx_sim_advance(sim.sim) == lib.SX_E_STATE


def test_work_buffer_too_small_is_rejected() -> None:
    require_core()
    p = params.defaults("pendulum")
    sim = CoreSim(p, weights_for(p, 0))
    small = np.zeros(sim.sizes.work_len - 1)
    s = ffi.new("sx_sim *")
    code = lib.sx_sim_init(s, sim._cp, ffi.cast("double *", ffi.from_buffer(small)), small.size,
                           ffi.cast("double *", ffi.from_buffer(sim.V)), ffi.cast("double *", ffi.from_buffer(sim.v0)),
                           ffi.NULL, ffi.NULL)
    assert code == lib.SX_E_SIZE
