"""Validation once (issue 14): a case is checked where it is made (the spec, the stored request),
and the engines accept that validated Params without checking it again; a Params built or
changed by hand is checked on entry, with the one-line ParamError."""

from __future__ import annotations

import pytest
from conftest import require_core

from satexp.core import params as params_mod
from satexp.core.params import ParamError, Params
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.experiments import load_experiment


def _short(p: Params) -> Params:
    p.t_final = 0.05
    return p.validate()


@pytest.mark.parametrize("engine", ["c", "python"])
def test_a_validated_case_is_not_checked_again(engine: str, monkeypatch: pytest.MonkeyPatch) -> None:
    require_core()
    p = load_experiment("pendulum").resolve(cases=["nn"])["nn"]
    assert p.validated  # the spec checked it (and blamed its file and key on failure)
    p = _short(p)
    w = weights_for(p, 0)

    def boom(_: Params) -> list:
        raise AssertionError("checked again")

    monkeypatch.setattr(params_mod, "check_params", boom)
    r = simulate(p, w, engine)
    assert r.status == "ok" and r.n == 51


@pytest.mark.parametrize("engine", ["c", "python"])
def test_a_params_changed_by_hand_is_checked_on_entry(engine: str) -> None:
    require_core()
    p = _short(params_mod.defaults("pendulum"))
    w = weights_for(p, 0)
    assert p.validated
    p.dt = -1.0  # a field
    assert not p.validated
    with pytest.raises(ParamError, match=r"^Params: dt: must be > 0"):
        simulate(p, w, engine)
    p = _short(params_mod.defaults("pendulum"))
    p.controller.Kv.append(3.0)  # a list inside a nested table
    assert not p.validated
    with pytest.raises(ParamError, match=r"controller\.Kv"):
        simulate(p, w, engine)
    assert not Params().validated  # built by hand: not trusted until checked
