"""One plan (seeds x cases x overrides) for the CLI, the API and sweeps; the API's overrides are objects."""

from __future__ import annotations

import pytest
from conftest import require_core

import satexp
from satexp.errors import SpecError
from satexp.experiments import load_experiment
from satexp.experiments import spec as spec_mod
from satexp.runs import plan as plan_mod
from satexp.runs.plan import make_plan


def test_mapping_overrides_are_objects_not_text(monkeypatch: pytest.MonkeyPatch) -> None:
    def no_text(_: str) -> None:
        raise AssertionError("a mapping override went through --set text")

    monkeypatch.setattr(plan_mod, "parse_override", no_text)
    monkeypatch.setattr(spec_mod, "parse_override", no_text)
    pl = make_plan(load_experiment("pendulum"), seeds=[0, 1], cases=["nn"],
                   overrides={"t_final": 0.25, "case.nn.nn.S": 7.5, "controller.Kv": (12.0,)})
    assert [o.path for o in pl.overrides] == [("t_final",), ("nn", "S"), ("controller", "Kv")]
    assert pl.overrides[1].case == "nn" and pl.overrides[2].value == [12.0]
    reqs = list(pl.requests())
    assert [r.seed for r in reqs] == [0, 1]
    p = reqs[0].cases["nn"]
    assert (p.t_final, p.nn.S, p.controller.Kv) == (0.25, 7.5, [12.0]) and p.validated
    assert reqs[0].sets == ["t_final=0.25", "case.nn.nn.S=7.5", 'controller.Kv=[12.0]']


def test_a_bad_override_object_names_its_key() -> None:
    with pytest.raises(SpecError, match=r"^--set nn.S=\"ten\": nn.S: expected a finite number"):
        make_plan(load_experiment("pendulum"), overrides={"nn.S": "ten"})
    with pytest.raises(SpecError, match=r"nope"):
        make_plan(load_experiment("pendulum"), overrides={"nn.nope": 1})


def test_text_and_objects_give_the_same_cases() -> None:
    spec = load_experiment("twolink")
    a = make_plan(spec, cases=["nn"], overrides=["nn.S=3.5", "case.nn.t_final=0.5"]).request()
    b = make_plan(spec, cases=["nn"], overrides={"nn.S": 3.5, "case.nn.t_final": 0.5}).request()
    assert a.cases["nn"] == b.cases["nn"]


def test_api_run_takes_objects() -> None:
    require_core()
    r = satexp.run("pendulum", seed=0, cases=["nn"], overrides={"t_final": 0.05, "nn.S": 4.0})
    p = r.cases["nn"].params
    assert p.t_final == 0.05 and p.nn.S == 4.0 and r.cases["nn"].t.size == 51
