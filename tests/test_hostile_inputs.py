"""Hostile inputs (issue 18, item 6): each is one line naming what is wrong -- or correct behaviour -- never a
traceback.  CLI cases run as real subprocesses (what a user sees); API cases in-process."""

from __future__ import annotations

import copy
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import require_core

import satexp
from satexp.core.params import ParamError
from satexp.errors import SatexpError

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra: str) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), SATEXP_RECORDER="inline")
    for k in ("SATEXP_EXPERIMENTS", "SATEXP_MAX_BYTES", "DISPLAY", "WAYLAND_DISPLAY"):
        env.pop(k, None)
    env.update(extra)
    return env


def _cli(*args: str, env: dict[str, str] | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "satexp.cli", *args], capture_output=True, text=True,
                          env=env or _env(), timeout=timeout)


def _one_line(r: subprocess.CompletedProcess[str], *words: str, rc: int | None = None) -> str:
    err = r.stderr
    assert "Traceback" not in err and "File \"" not in err, err
    assert err.startswith("satexp: error: ") and err.count("\n") == 1, err
    for w in words:
        assert w in err, (w, err)
    if rc is not None:
        assert r.returncode == rc, (r.returncode, err)
    return err


# ---------------------------------------------------------------- deep arrays
def test_500_deep_set_array_and_2000_deep_toml_array(tmp_path: Path) -> None:
    deep = "[" * 500 + "]" * 500
    _one_line(_cli("run", "pendulum", "--no-record", "--set", f"nn.v_range={deep}", "--runs-dir", str(tmp_path)),
              "--set nn.v_range", "nested too deeply", rc=2)
    _one_line(_cli("sweep", "pendulum", "--seeds", "0:2", "--grid", f"nn.v_range={deep},[1,2]", "--runs-dir",
                   str(tmp_path)), "nested too deeply", rc=2)
    exp = tmp_path / "exp"
    exp.mkdir()
    (exp / "deep.toml").write_text('[experiment]\nname="deep"\ntitle="t"\nsection="s"\nbase="pendulum"\n'
                                   'description="d"\nseed=0\n[params]\nx0=' + "[" * 2000 + "]" * 2000
                                   + '\n[case.a]\ndescription="x"\n')
    _one_line(_cli("run", "deep", "--no-record", "--runs-dir", str(tmp_path), env=_env(SATEXP_EXPERIMENTS=str(exp))),
              "deep.toml", "nested too deeply", rc=2)


# ---------------------------------------------------------------- export of damaged runs
@pytest.fixture(scope="module")
def stored_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    require_core()
    runs = tmp_path_factory.mktemp("runs")
    satexp.run("pendulum", seed=0, overrides={"t_final": 0.5}, runs_dir=runs)
    (d,) = [x for x in runs.iterdir() if x.is_dir()]
    return d


@pytest.mark.parametrize("damage", ["empty", "truncated", "spec_list"])
@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_export_of_a_damaged_run(tmp_path: Path, stored_run: Path, damage: str, fmt: str) -> None:
    import shutil

    d = tmp_path / stored_run.name
    shutil.copytree(stored_run, d)
    if damage == "empty":
        (d / "signals.npz").write_bytes(b"")
    elif damage == "truncated":
        (d / "signals.npz").write_bytes((stored_run / "signals.npz").read_bytes()[:3000])
    else:
        (d / "spec.json").write_text("[1, 2]")
    want = "spec.json" if damage == "spec_list" else "signals.npz"
    _one_line(_cli("export", str(d), "--format", fmt, "--runs-dir", str(tmp_path)), want)
    assert not list(d.glob("*.csv")) and not list(d.glob("*.parquet"))


# ---------------------------------------------------------------- API inputs
def test_numpy_overrides_are_accepted_as_their_values() -> None:
    require_core()
    over = {"nn.S": np.float32(10.0), "t_final": np.int64(1), "controller.Kv": np.array([12.0]),
            "nn.n_hidden": np.int32(7)}
    res = satexp.run("pendulum", overrides=over)
    p = res["nn"].params
    assert (p.nn.S, p.t_final, p.controller.Kv, p.nn.n_hidden) == (10.0, 1.0, [12.0], 7)
    assert type(p.nn.S) is float and type(p.nn.n_hidden) is int
    ref = satexp.run("pendulum", overrides={"nn.S": 10.0, "t_final": 1.0, "controller.Kv": [12.0], "nn.n_hidden": 7})
    assert res["nn"].signals["e"].tobytes() == ref["nn"].signals["e"].tobytes()  # the same run, bit for bit
    with pytest.raises(SatexpError, match="nn.S.*finite"):
        satexp.run("pendulum", overrides={"nn.S": np.float64("inf")})
    with pytest.raises(SatexpError, match="overrides"):
        satexp.run("pendulum", overrides={"nn.S": object()})


@pytest.mark.parametrize("seed", [-1, "abc", 1.5, True, [0], np.float64(2.0)])
def test_bad_seeds_are_one_line(seed: object) -> None:
    with pytest.raises(SatexpError, match=r"^seed=.*expected a non-negative integer or 'appendix'$"):
        satexp.run("pendulum", seed=seed, overrides={"t_final": 0.01})  # type: ignore[arg-type]
    p = satexp.run("pendulum", overrides={"t_final": 0.01})["nn"].params
    with pytest.raises(SatexpError, match=r"^seed="):
        satexp.simulate(p, seed=seed)  # type: ignore[arg-type]


def test_good_seeds() -> None:
    require_core()
    a = satexp.run("pendulum", seed=np.int64(3), overrides={"t_final": 0.2})
    b = satexp.run("pendulum", seed=3, overrides={"t_final": 0.2})
    assert a.seed == 3 and a["nn"].signals["nn_W"].tobytes() == b["nn"].signals["nn_W"].tobytes()


def test_simulate_with_a_seed_as_the_readme_shows() -> None:
    require_core()
    res = satexp.run("pendulum", seed=0, overrides={"t_final": 1.0})
    p = res["nn"].params
    r = satexp.simulate(p, seed=0)
    assert r.signals["e"].tobytes() == res["nn"].signals["e"].tobytes()
    assert satexp.simulate(p, 0).signals["e"].tobytes() == r.signals["e"].tobytes()
    with pytest.raises(SatexpError, match="not both"):
        satexp.simulate(p, 1, seed=0)


@pytest.mark.parametrize("engine", ["c", "python"])
@pytest.mark.parametrize(("key", "value", "want"), [
    ("nn.S", "5", "nn.S: must be a number"),
    ("dt", None, "dt: must be a number"),
    ("nn.n_hidden", True, "nn.n_hidden: must be an integer"),
    ("controller.Kv", ["20"], "controller.Kv[0]: must be a number"),
    ("nn.S", float("inf"), "nn.S: must be a finite number"),
    ("nn.S", float("nan"), "nn.S: must be a finite number"),
])
def test_params_built_in_code_with_wrong_types(engine: str, key: str, value: object, want: str) -> None:
    """The same one line on both engines, from validate() itself, before either engine is called."""
    p = copy.deepcopy(satexp.run("pendulum", overrides={"t_final": 0.01}, engine="python")["nn"].params)
    obj: object = p
    *head, last = key.split(".")
    for h in head:
        obj = getattr(obj, h)
    setattr(obj, last, value)
    with pytest.raises(ParamError) as ei:
        p.validate()
    assert str(ei.value) == f"Params: {want}" + str(ei.value)[len(f"Params: {want}"):]
    assert want in str(ei.value) and "\n" not in str(ei.value)
    with pytest.raises(ParamError) as e2:
        satexp.simulate(p, seed=0, engine=engine)
    assert str(e2.value) == str(ei.value)


# ---------------------------------------------------------------- summary sweep traces
@pytest.mark.parametrize("damage", ["empty", "garbage"])
def test_corrupt_summary_traces_are_one_line(tmp_path: Path, damage: str) -> None:
    require_core()
    args = ("sweep", "pendulum", "--seeds", "0:3", "--case", "nn", "--set", "t_final=0.3", "--record", "summary",
            "--workers", "1", "--no-progress", "--runs-dir", str(tmp_path))
    r = _cli(*args)
    assert r.returncode == 0, r.stderr
    trace = sorted(tmp_path.glob("sw-*/traces/*.npz"))[0]
    trace.write_bytes(b"" if damage == "empty" else os.urandom(3000))
    r = _cli(*args)  # the sweep is complete: the summary recording is written again from the traces
    assert r.returncode == 0, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("satexp: warning: ") and trace.name in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    assert list(tmp_path.glob("sw-*/sw-*.rrd"))


# ---------------------------------------------------------------- hints, env vars, names
def test_printed_hints_are_shell_quoted(tmp_path: Path) -> None:
    """A runs dir named ``$(touch x)``: the printed hint, pasted into a shell, names the directory, runs nothing."""
    require_core()
    evil = tmp_path / "$(touch PWNED)"
    r = _cli("sweep", "pendulum", "--seeds", "0:2", "--case", "pd", "--set", "t_final=0.1", "--workers", "1",
             "--no-progress", "--runs-dir", str(evil))
    assert r.returncode == 0, r.stderr
    hint = next(x for x in r.stdout.splitlines() if "report: " in x).split("report: ", 1)[1]
    argv = shlex.split(hint)
    assert argv[argv.index("--runs-dir") + 1] == str(evil)
    sh = subprocess.run(["bash", "-c", f"cd {shlex.quote(str(tmp_path))} && echo {hint}"], capture_output=True,
                        text=True, timeout=30)
    assert sh.returncode == 0 and not (tmp_path / "PWNED").exists()


def test_bad_environment_values_are_one_line(tmp_path: Path) -> None:
    _one_line(_cli("run", "pendulum", "--runs-dir", str(tmp_path), env=_env(SATEXP_RECORDER="sideways")),
              "$SATEXP_RECORDER", "inline", rc=2)
    _one_line(_cli("list", env=_env(SATEXP_EXPERIMENTS=str(tmp_path / "nowhere"))),
              "$SATEXP_EXPERIMENTS", "no such directory", rc=2)
    f = tmp_path / "a-file"
    f.write_text("x")
    _one_line(_cli("run", "pendulum", "--runs-dir", str(tmp_path), env=_env(SATEXP_EXPERIMENTS=str(f))),
              "$SATEXP_EXPERIMENTS", "is a file", rc=2)
    _one_line(_cli("run", "pendulum", "--spawn", "--set", "t_final=0.1", "--runs-dir", str(tmp_path),
                   env=_env(SATEXP_VIEWER_PORT="nine")), "$SATEXP_VIEWER_PORT", rc=2)


@pytest.mark.parametrize("name", ["../evil", "a/b", "a.b", "with space", "1st", ""])
def test_case_names_must_be_identifiers(tmp_path: Path, name: str) -> None:
    exp = tmp_path / "exp"
    exp.mkdir()
    (exp / "names.toml").write_text('[experiment]\nname="names"\ntitle="t"\nsection="s"\nbase="pendulum"\n'
                                    f'description="d"\nseed=0\n[case."{name}"]\ndescription="x"\n')
    _one_line(_cli("run", "names", "--no-record", "--runs-dir", str(tmp_path / "runs"),
                   env=_env(SATEXP_EXPERIMENTS=str(exp))), "names.toml", "bad case name", rc=2)
    assert not (tmp_path / "runs").exists() or not list((tmp_path / "runs").glob("names-*"))


def test_workers_1e20_is_one_line(tmp_path: Path) -> None:
    for w in ("1e20", "100000000000000000000"):
        _one_line(_cli("sweep", "pendulum", "--seeds", "0:2", "--workers", w, "--runs-dir", str(tmp_path)),
                  "--workers", rc=2)


# ---------------------------------------------------------------- README items
def test_compare_rank_by_overshoot_after_run_pendulum_is_one_clear_line(tmp_path: Path) -> None:
    require_core()
    r = _cli("run", "pendulum", "--no-record", "--set", "t_final=0.5", "--runs-dir", str(tmp_path))
    assert r.returncode == 0, r.stderr
    _one_line(_cli("compare", "latest", "--rank", "--by", "overshoot", "--runs-dir", str(tmp_path)),
              "overshoot", "setpoint step", "antiwindup", rc=2)
    r = _cli("compare", "latest", "--rank", "--by", "e_max", "--runs-dir", str(tmp_path))
    assert r.returncode == 0 and "ranked by e_max" in r.stdout, r.stderr


def test_view_without_a_display(tmp_path: Path) -> None:
    """No display: exit 1 (not 2, the code of bad arguments), one line with --web / --save, no Rust log lines."""
    require_core()
    assert _cli("run", "pendulum", "--set", "t_final=0.3", "--runs-dir", str(tmp_path)).returncode == 0
    r = _cli("view", "latest", "--runs-dir", str(tmp_path))
    _one_line(r, "no display", "--web", "--save", rc=1)
    assert "INFO" not in r.stderr and "WARN" not in r.stderr and "winit" not in r.stderr
    r = _cli("view", "latest", "--save", str(tmp_path / "copy.rrd"), "--runs-dir", str(tmp_path))
    assert r.returncode == 0 and (tmp_path / "copy.rrd").stat().st_size > 0, r.stderr


def test_claims_outside_the_checkout_and_zero_seeds(tmp_path: Path) -> None:
    """From another directory the default doc is the checkout's (never ./docs/fidelity.md); --seeds 0 is refused
    (a table of NaNs would be written otherwise)."""
    before = (ROOT / "docs" / "fidelity.md").read_bytes()
    r = subprocess.run([sys.executable, "-m", "satexp.cli", "claims", "flexible", "--seeds", "0"],
                       capture_output=True, text=True, env=_env(), cwd=tmp_path, timeout=60)
    _one_line(r, "--seeds", rc=2)
    assert (ROOT / "docs" / "fidelity.md").read_bytes() == before
    assert not (tmp_path / "docs").exists()
    from satexp import cli

    assert cli._checkout_fidelity() == (ROOT / "docs" / "fidelity.md").resolve()
