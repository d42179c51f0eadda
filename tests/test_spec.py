"""Experiment specs: the shipped files, the schema derived from Params, and every bad input."""

from __future__ import annotations

import dataclasses
import re
import textwrap
from pathlib import Path

import pytest

from satexp.errors import SpecError
from satexp.core.params import Params, base
from satexp.experiments import find_experiments
from satexp.experiments.spec import check_params, load_spec, parse_override, parse_value

REPO = Path(__file__).resolve().parents[1]
EXPERIMENTS = REPO / "experiments"  # the shipped specs, top level (package data in a wheel)
SHIPPED = ("pendulum", "twolink", "flexible_sine", "flexible_accel")

TEXT_FIGURES = {
    "pendulum": [f"3.{i}" for i in range(2, 7)],
    "twolink": [f"4.{i}" for i in range(3, 8)],
    "flexible_sine": [f"6.{i}" for i in range(3, 9)],
    "flexible_accel": [f"6.{i}" for i in range(9, 17)],
}

MINIMAL = """\
[experiment]
name = "{name}"
title = "t"
section = "Sec. 3.5"
base = "pendulum"

[params]
t_final = 0.1

[case.pd]
description = "pd"
params = {{ nn = {{ on = false }} }}

[case.nn]
description = "nn"
extends = "pd"
params.nn.on = true

[[figure]]
id = "3.2"
title = "Fig. 3.2"
cases = ["pd", "nn"]
signals = ["e"]
"""


def write_spec(tmp_path: Path, body: str, name: str = "bad") -> Path:
    p = tmp_path / f"{name}.toml"
    p.write_text(body.replace("{name}", name) if "{name}" in body else body, encoding="utf-8")
    return p


def minimal(name: str = "bad") -> str:
    return MINIMAL.replace("{{", "{").replace("}}", "}").replace("{name}", name)


def expect_error(path: Path, key: str, *words: str) -> str:
    with pytest.raises(SpecError) as ei:
        load_spec(path)
    msg = str(ei.value)
    assert "\n" not in msg
    assert path.name in msg, msg
    assert key in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


# ------------------------------------------------------------ shipped specs
@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_spec_loads_with_pd_and_nn(name: str) -> None:
    s = load_spec(EXPERIMENTS / f"{name}.toml")
    assert s.name == name
    assert {"pd", "nn"} <= set(s.cases)
    res = s.resolve()
    assert res["pd"].nn.on is False and res["nn"].nn.on is True
    ids = [f.id for f in s.figures]
    for fid in TEXT_FIGURES[name]:
        assert fid in ids, f"{name}: figure {fid} missing"
    # the text compares PD and NN: at least one figure overlays both
    assert any({"pd", "nn"} <= set(f.cases) for f in s.figures)
    for f in s.figures:
        if "tau" in f.signals:
            assert f.limits


def test_every_parameter_cites_its_source() -> None:
    """Each parameter line in [params*] / case params of every shipped spec carries a citation comment."""
    cite = re.compile(r"#.*(\(\d\.\d+\)|Sec\.|Appendix|ASSUMPTION|PD only|on only|open loop|\.\.\.)")
    names = sorted(f.stem for f in EXPERIMENTS.glob("*.toml"))
    assert set(SHIPPED) | {"antiwindup", "actuators"} <= set(names)
    for name in names:
        section = ""
        for i, line in enumerate((EXPERIMENTS / f"{name}.toml").read_text().splitlines(), 1):
            s = line.strip()
            if s.startswith("["):
                section = s
                continue
            if not s or s.startswith("#") or "=" not in s:
                continue
            key = s.split("=", 1)[0].strip()
            is_param = section.startswith("[params") or (section.startswith("[case.") and key.startswith("params"))
            if is_param:
                assert cite.search(line), f"{name}.toml:{i}: no citation: {line}"


def test_flexible_specs_follow_the_text() -> None:
    s = load_spec(EXPERIMENTS / "flexible_sine.toml").resolve()
    nn = s["nn"]
    assert (nn.nn.on, nn.nnf.on, nn.fast.robust, nn.fast.epsM, nn.controller.fM) == (True, True, True, 0.01, 0.0)
    assert (nn.nn.k, nn.nn.S, nn.nnf.k, nn.nnf.S) == (0.6, 35.0, 1e-6, 0.001)  # (6.48), (6.49)
    assert s["pd"].nn.on is False and s["pd"].nnf.on is False and s["pd"].fast.on is True
    assert {"pd_appendix", "nn_appendix"} <= set(s)
    app = base("flexible_appendix")
    assert s["pd_appendix"].fast.KF == app.fast.KF and s["pd_appendix"].controller.Kv == app.controller.Kv
    assert s["nn_appendix"].nn.on and s["nn_appendix"].nnf.on
    assert all(p.t_final == 18.0 for n, p in s.items() if n != "pd_arm_long")
    assert s["pd_arm_long"].t_final >= 300.0  # issue 15: the limit cycle's envelope levels off after ~250 s

    spec = load_spec(EXPERIMENTS / "flexible_accel.toml")
    a = spec.resolve()
    assert a["open_loop"].controller.open_loop and not a["open_loop"].fast.on and not a["open_loop"].nn.on
    nn = a["nn"]
    assert (nn.controller.Kv, nn.controller.lam, nn.nn.k, nn.nn.S, nn.controller.fM, nn.controller.robust) == (
        [15.0], [2.0, 1.0], 0.08, 20.0, 1.5, True)
    assert (nn.nnf.k, nn.nnf.S, nn.fast.epsM) == (1e-4, 0.001, 1.0)
    assert nn.reference.kind == "bangbang" and (nn.reference.theta_f, nn.reference.T) == (1.0, 2.0)
    assert any("ASSUMPTION" in x for x in spec.meta.assumptions)


def test_discovery_finds_shipped_and_env_dirs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert set(SHIPPED) <= set(find_experiments())
    write_spec(tmp_path, minimal("extra"), "extra")
    monkeypatch.setenv("SATEXP_EXPERIMENTS", str(tmp_path))
    found = find_experiments()
    assert found["extra"] == tmp_path / "extra.toml"
    assert set(SHIPPED) <= set(found)


def test_schema_accepts_every_params_field(tmp_path: Path) -> None:
    """Keys come from the dataclass: the full defaults dict is a valid override table."""
    import tomllib  # noqa: F401  (the file is written by hand below)

    d = base("pendulum").to_dict()

    def toml_value(v: object) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return f'"{v}"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(toml_value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    lines = []
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"{k} = {{ " + ", ".join(f"{a} = {toml_value(b)}" for a, b in v.items()) + " }")
        else:
            lines.append(f"{k} = {toml_value(v)}")
    body = minimal().replace("[params]\nt_final = 0.1", "[params]\n" + "\n".join(lines))
    p = write_spec(tmp_path, body)
    r = load_spec(p).resolve()
    assert dataclasses.asdict(r["pd"]) == dataclasses.asdict(base("pendulum"))


# ------------------------------------------------------------- bad inputs
def test_unknown_key_top_level(tmp_path: Path) -> None:
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", "t_finale = 0.1"))
    msg = expect_error(p, "params.t_finale", "unknown key")
    assert "t_final" in msg  # suggestion


def test_unknown_key_nested_and_in_case(tmp_path: Path) -> None:
    p = write_spec(tmp_path, minimal().replace("params.nn.on = true", "params.nn.Sx = 1.0"))
    expect_error(p, "case.nn.params.nn.Sx", "unknown key")
    p = write_spec(tmp_path, minimal().replace('description = "pd"', 'description = "pd"\ncolour = "red"'))
    expect_error(p, "case.pd.colour", "unknown key")
    p = write_spec(tmp_path, minimal() + "\n[extra]\na = 1\n")
    expect_error(p, "extra", "unknown key")


def test_wrong_type(tmp_path: Path) -> None:
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", 't_final = "long"'))
    expect_error(p, "params.t_final", "expected a finite number", "string 'long'")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", "controller.Kv = 10.0"))
    expect_error(p, "params.controller.Kv", "expected a list")
    p = write_spec(tmp_path, minimal().replace("params.nn.on = true", "params.nn.on = 1"))
    expect_error(p, "case.nn.params.nn.on", "expected true or false")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", "nn = { n_hidden = 2.5 }"))
    expect_error(p, "params.nn.n_hidden", "expected an integer")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", "controller.Kv = [1.0, true]"))
    expect_error(p, "params.controller.Kv[1]", "expected a finite number")


def test_missing_field(tmp_path: Path) -> None:
    p = write_spec(tmp_path, minimal().replace('title = "t"\n', ""))
    expect_error(p, "experiment.title", "missing required field")
    p = write_spec(tmp_path, minimal().replace('description = "pd"\n', ""))
    expect_error(p, "case.pd.description", "missing required field")
    p = write_spec(tmp_path, minimal().replace('signals = ["e"]\n', ""))
    expect_error(p, "figure[0].signals", "missing required field")


@pytest.mark.parametrize("dt", ["0.0", "-0.001"])
def test_dt_not_positive(tmp_path: Path, dt: str) -> None:
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", f"t_final = 0.1\ndt = {dt}"))
    expect_error(p, "params.dt", "dt must be > 0")


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_nan_or_infinite_gain(tmp_path: Path, value: str) -> None:
    p = write_spec(tmp_path, minimal().replace("params.nn.on = true", f"params.nn.on = true\nparams.nn.S = {value}"))
    expect_error(p, "case.nn.params.nn.S", "finite")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", f"controller.Kv = [{value}]"))
    expect_error(p, "params.controller.Kv[0]", "finite")


def test_hidden_layer_size_zero(tmp_path: Path) -> None:
    p = write_spec(tmp_path, minimal().replace("params.nn.on = true", "params.nn.on = true\nparams.nn.n_hidden = 0"))
    expect_error(p, "case.nn.params.nn.n_hidden", ">= 1")


@pytest.mark.parametrize("lims", ["tau_min = 5.0", "tau_min = 6.0, tau_max = 5.0"])
def test_tau_min_not_below_tau_max(tmp_path: Path, lims: str) -> None:
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", f"actuator = {{ {lims} }}"))
    expect_error(p, "params.actuator.tau_m", "tau_min must be < actuator.tau_max")


def test_sizes_and_choices(tmp_path: Path) -> None:
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", "controller.Kv = [10.0, 10.0]"))
    expect_error(p, "params.controller.Kv", "1 entries", "one per joint")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", "controller.lam = [2.0, 2.0]"))
    expect_error(p, "params.controller.lam", "lam[1] must be 1")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", "x0 = [0.0]"))
    expect_error(p, "params.x0", "2 entries")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", 'reference = { kind = "square" }'))
    expect_error(p, "params.reference.kind", "sine, bangbang")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", 'fast.err = "zeta_hat"'))
    expect_error(p, "params.fast.err", "zeta, zeta_tilde")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", 'plant = "crane"'))
    expect_error(p, "params.plant", "pendulum, twolink, flexible")
    p = write_spec(tmp_path, minimal().replace("t_final = 0.1", 'plant = "twolink"'))
    expect_error(p, "params.plant", "law 'brunovsky' is not available")


def test_figures_and_cases_checked(tmp_path: Path) -> None:
    p = write_spec(tmp_path, minimal().replace('cases = ["pd", "nn"]', 'cases = ["pd", "pid"]'))
    expect_error(p, "figure[0].cases", "unknown case 'pid'")
    p = write_spec(tmp_path, minimal().replace('signals = ["e"]', 'signals = ["qf"]'))
    expect_error(p, "figure[0].signals", "no signal 'qf'")
    p = write_spec(tmp_path, minimal().replace('signals = ["e"]', 'signals = ["e"]\ncomponents = [5]'))
    expect_error(p, "figure[0].components", "out of range")
    p = write_spec(tmp_path, minimal().replace('extends = "pd"', 'extends = "pdx"'))
    expect_error(p, "case.nn.extends", "unknown case 'pdx'")
    body = minimal().replace('description = "pd"', 'description = "pd"\nextends = "nn"')
    expect_error(write_spec(tmp_path, body), "case.", "cycle")
    p = write_spec(tmp_path, minimal().replace('base = "pendulum"', 'base = "crane"'))
    expect_error(p, "experiment.base", "unknown base")
    p = write_spec(tmp_path, minimal("other"), "bad")
    expect_error(p, "experiment.name", "must equal the file name")
    p = write_spec(tmp_path, minimal() + "\n[case.pd\n")
    expect_error(p, "", "invalid TOML")


# ------------------------------------------------------------- resolution
def test_layers_and_overrides(tmp_path: Path) -> None:
    body = minimal().replace("params.nn.on = true", "params.nn.on = true\nparams.nn.S = 7.0")
    s = load_spec(write_spec(tmp_path, body))
    r = s.resolve()
    assert r["pd"].t_final == 0.1 and r["nn"].t_final == 0.1  # common [params]
    assert r["pd"].nn.S == base("pendulum").nn.S and r["nn"].nn.S == 7.0  # case layer
    ov = [parse_override("nn.S=9"), parse_override("case.pd.nn.k=0.5"), parse_override("controller.Kv=[12]")]
    r = s.resolve(ov)
    assert r["pd"].nn.S == 9.0 and r["nn"].nn.S == 9.0  # --set beats the case
    assert r["pd"].nn.k == 0.5 and r["nn"].nn.k == base("pendulum").nn.k
    assert r["pd"].controller.Kv == [12.0]
    assert list(s.resolve(cases=["nn"])) == ["nn"]


def test_set_errors_name_the_key() -> None:
    with pytest.raises(SpecError, match=r"--set nn\.Sx=1: nn\.Sx: unknown key 'Sx'"):
        parse_override("nn.Sx=1")
    with pytest.raises(SpecError, match=r"--set bogus=1: bogus: unknown key"):
        parse_override("bogus=1")
    with pytest.raises(SpecError, match=r"nn\.S: expected a finite number, got string 'abc'"):
        parse_override("nn.S=abc")
    with pytest.raises(SpecError, match=r"controller\.Kv: cannot parse value"):
        parse_override("controller.Kv=[1,")
    with pytest.raises(SpecError, match=r"nn\.S: expected a finite number, got nan"):
        parse_override("nn.S=nan")
    with pytest.raises(SpecError, match=r"expected KEY=VALUE"):
        parse_override("nn.S")
    with pytest.raises(SpecError, match=r"controller\.Kv\.x.*controller\.Kv is not a table"):
        parse_override("controller.Kv.x=1")


def test_set_domain_error_blames_the_set(tmp_path: Path) -> None:
    s = load_spec(write_spec(tmp_path, minimal()))
    with pytest.raises(SpecError, match=r"^--set dt=-1: dt: dt must be > 0"):
        s.resolve([parse_override("dt=-1")])
    with pytest.raises(SpecError, match=r"--set case\.zz\.dt=1.*unknown case 'zz'"):
        s.resolve([parse_override("case.zz.dt=1")])
    with pytest.raises(SpecError, match=r"--set controller\.Kv=\[1, 2\]: controller\.Kv: controller\.Kv must have 1 entries"):
        s.resolve([parse_override("controller.Kv=[1, 2]")])
    # the latest layer among the keys involved is blamed: here the --set, not the file's Kv
    with pytest.raises(SpecError, match=r"^--set plant=twolink: plant: controller.law 'brunovsky' is not available"):
        s.resolve([parse_override("plant=twolink")])
    body = minimal("other").replace("t_final = 0.1", "t_final = 0.1\ncontroller.Kv = [10.0]")
    s2 = load_spec(write_spec(tmp_path, body, "other"))
    with pytest.raises(SpecError, match=r"^--set plant=twolink: plant: controller\.Kv must have 2 entries"):
        s2.resolve([parse_override("plant=twolink"), parse_override("controller.law=lagrange")])


def test_parse_value() -> None:
    assert parse_value("10") == 10 and parse_value("1e-3") == 1e-3
    assert parse_value("[1, 2.5]") == [1, 2.5] and parse_value("true") is True
    assert parse_value('"sine"') == "sine" and parse_value("bangbang") == "bangbang"
    with pytest.raises(ValueError):
        parse_value("[1,")


def test_check_params_on_defaults_is_clean() -> None:
    for name in ("pendulum", "twolink", "flexible", "flexible_appendix"):
        assert check_params(base(name)) == []
    bad = Params(dt=0.0)
    assert any("dt" in paths for paths, _ in check_params(bad))


def test_message_is_single_line_for_multiline_toml_error(tmp_path: Path) -> None:
    p = write_spec(tmp_path, textwrap.dedent("""\
        [experiment
        name = 1
        """))
    msg = expect_error(p, "", "invalid TOML")
    assert msg.count(p.name) == 1


PERTURBATIONS = [
    ("dt", 0.0), ("dt", -1e-3), ("actuator.tau_min", 100.0), ("actuator.slope", 0.0), ("nn.n_hidden", 0),
    ("nnf.n_hidden", 0), ("pendulum.g", 0.0), ("flexible.g", 0.0), ("flexible.eps", 0.0), ("twolink.m2", 0.0),
    ("twolink.l1", -1.0), ("twolink.m1", -1.0), ("controller.law", "lagrange"), ("controller.law", "brunovsky"),
    ("controller.Kv", [1.0, 2.0, 3.0]), ("nn.S", 1.0), ("fast.KF", [0.0, 0.0, 0.0, 0.0]), ("actuator.kind", "magic"),
]


@pytest.mark.parametrize("name", ["pendulum", "twolink", "flexible", "flexible_appendix"])
def test_spec_checks_at_least_as_strict_as_the_core(name: str) -> None:
    """Whatever sx_params_check rejects, the spec check rejects first (with a one-line message)."""
    from satexp.engines import cbinding

    if not cbinding.available():
        pytest.skip("C core not built")
    for path, value in PERTURBATIONS:
        d = base(name).to_dict()
        sub = d
        *parents, leaf = path.split(".")
        for k in parents:
            sub = sub[k]
        sub[leaf] = value
        from satexp.core.params import from_dict

        p = from_dict(d)
        spec_errs = check_params(p)
        if spec_errs:
            continue  # rejected before the core sees it
        code = cbinding.lib.sx_params_check(cbinding.to_c_params(p))
        assert code == 0, f"{name}: {path}={value!r} passes the spec check but the core says {code}"
