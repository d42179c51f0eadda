"""The sensor (measurement-noise) block, issue 15 item 4: C against the reference byte for byte,
``none`` is no operation, the noise itself against its analytic statistics, determinism across
processes and seeds, the true-error metric convention, and one-line errors.

Oracles: the other engine (bytes); the C core's own ``sx_sensor_gauss`` for the Python generator;
the standard normal (scipy's Kolmogorov-Smirnov test, normal and chi-square bounds on the sample
mean and variance); the analytic AR(1) lag-1 autocorrelation a = exp(-2 pi fc dt) for the
band-limited noise and 0 for white noise; the law's definitions of e for the true error.
"""

from __future__ import annotations

import re

import copy
import hashlib
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import assert_signals_close, require_core
from scipy import stats

from satexp.blocks import SENSORS
from satexp.blocks._sensor import gauss
from satexp.core.params import ParamError, Params
from satexp.core.weights import weights_for
from satexp.engines import simulate
from satexp.experiments import find_experiments, load_experiment
from satexp.experiments.metrics import case_metrics, true_error

ROOT = Path(__file__).resolve().parents[1]
SIGMAS = {"sigma_q": 1e-3, "sigma_qdot": 1e-2, "sigma_fast": 1e-4}


def _case(exp: str, name: str, t_final: float) -> Params:
    p = load_experiment(exp).resolve(cases=[name])[name]
    p.t_final = t_final
    return p


def _plant_cases() -> list[tuple[str, str]]:
    """One shipped case per plant kind (NN on where the spec has it), and a PID case (law states)."""
    out: dict[str, tuple[str, str]] = {}
    for exp in sorted(find_experiments()):
        spec = load_experiment(exp)
        for c in spec.cases:
            p = spec.resolve(cases=[c])[c]
            key = p.plant if p.controller.law != "pid" else "pid"
            if key not in out or (p.nn.on and not out[key][1].startswith("nn")):
                out[key] = (exp, c)
    return sorted(out.values())


PLANT_CASES = _plant_cases()


def _noisy(p: Params, kind: str, **kw: float) -> Params:
    q = copy.deepcopy(p)
    q.sensor.kind = kind
    for k, v in {**SIGMAS, **kw}.items():
        setattr(q.sensor, k, v)
    return q


def test_every_plant_kind_is_covered() -> None:
    plants = {_case(e, c, 0.01).plant for e, c in PLANT_CASES}
    assert {"pendulum", "twolink", "flexible", "flexible_arm"} <= plants
    assert any(_case(e, c, 0.01).controller.law == "pid" for e, c in PLANT_CASES)


# ------------------------------------------------------------------ the generator
def test_python_gauss_is_the_c_gauss_bit_for_bit() -> None:
    require_core()
    from satexp.engines.cbinding import lib

    rng = np.random.default_rng(11)
    seeds = [0, 1, 7, -1, 2**62 + 12345, -(2**63)] + [int(s) for s in rng.integers(0, 2**62, 20)]
    for seed in seeds:
        for k in [0, 1, 2, 999, 10**6, 2**40]:
            for i in range(8):
                c = float(lib.sx_sensor_gauss(seed, k, i))
                py = gauss(seed, k, i)
                assert np.float64(c).tobytes() == np.float64(py).tobytes(), (seed, k, i, c, py)


def test_gauss_is_standard_normal() -> None:
    """100 000 draws over (k, i): Kolmogorov-Smirnov against N(0, 1), mean and variance bounds."""
    z = np.array([gauss(3, k, i) for k in range(25000) for i in range(4)])
    n = z.size
    assert stats.kstest(z, "norm").pvalue > 1e-4
    assert abs(z.mean()) < 5.0 / math.sqrt(n)
    s2 = z.var(ddof=1)
    lo, hi = stats.chi2.ppf([1e-7, 1 - 1e-7], n - 1) / (n - 1)
    assert lo < s2 < hi
    # lag-1 along k and across components: uncorrelated
    zk = z.reshape(25000, 4)
    assert abs(np.corrcoef(zk[:-1, 0], zk[1:, 0])[0, 1]) < 5.0 / math.sqrt(25000)
    assert abs(np.corrcoef(zk[:, 0], zk[:, 1])[0, 1]) < 5.0 / math.sqrt(25000)


# ------------------------------------------------------------ C against reference
@pytest.mark.parametrize("kind", ["white", "bandlimited"])
@pytest.mark.parametrize(("exp", "name"), PLANT_CASES, ids=[f"{e}-{c}" for e, c in PLANT_CASES])
def test_c_matches_reference_with_noise(exp: str, name: str, kind: str) -> None:
    require_core()
    p = _noisy(_case(exp, name, 0.4), kind, fc=30.0)
    w = weights_for(p, 2)
    c, py = simulate(p, w, "c"), simulate(p, w, "python")
    assert c.status == "ok", c.message
    assert "y" in c.signals and c.signals["y"].shape == (p.n_samples, p.nx)
    assert_signals_close(c, py, tol=0.0)  # bit for bit
    for k in c.weights_final:
        assert c.weights_final[k].tobytes() == py.weights_final[k].tobytes()
    # the noise reaches the controller: the command differs from the noise-free loop's
    clean = simulate(_case(exp, name, 0.4), w, "c")
    if not p.controller.open_loop:
        assert not np.array_equal(c.signals["u"], clean.signals["u"])


@pytest.mark.parametrize(("exp", "name"), PLANT_CASES, ids=[f"{e}-{c}" for e, c in PLANT_CASES])
def test_kind_none_is_no_operation(exp: str, name: str) -> None:
    """kind none with non-zero sigmas and a seed: byte-identical to the default (no sensor) run, no y."""
    require_core()
    p = _case(exp, name, 0.3)
    q = _noisy(p, "none", seed=99, fc=10.0)
    w = weights_for(p, 1)
    for eng in ("c", "python"):
        a, b = simulate(p, w, eng), simulate(q, w, eng)
        assert "y" not in a.signals and "y" not in b.signals
        assert_signals_close(a, b, tol=0.0)


# ------------------------------------------------------------ the noise itself
def _noise(p: Params, seed: int = 0) -> tuple[np.ndarray, object]:
    r = simulate(p, weights_for(p, seed), "c")
    assert r.status == "ok", r.message
    n = r.signals["y"][:, : p.ny] - r.signals["x"]
    return n, r


def test_white_noise_statistics() -> None:
    """sigma per component within chi-square bounds, zero mean, lag-1 autocorrelation 0, components independent."""
    require_core()
    p = _noisy(_case("pendulum", "pd", 20.0), "white")
    n, _ = _noise(p)
    N = n.shape[0]
    for j, sig in enumerate((SIGMAS["sigma_q"], SIGMAS["sigma_qdot"])):
        col = n[:, j]
        assert abs(col.mean()) < 5.0 * sig / math.sqrt(N)
        lo, hi = stats.chi2.ppf([1e-7, 1 - 1e-7], N - 1) / (N - 1)
        assert lo < col.var(ddof=1) / sig**2 < hi, (j, col.std(), sig)
        assert abs(np.corrcoef(col[:-1], col[1:])[0, 1]) < 5.0 / math.sqrt(N)
    assert abs(np.corrcoef(n[:, 0], n[:, 1])[0, 1]) < 5.0 / math.sqrt(N)


@pytest.mark.parametrize("fc", [5.0, 50.0])
def test_bandlimited_noise_is_the_analytic_ar1(fc: float) -> None:
    """Stationary sigma, lag-1 autocorrelation a = exp(-2 pi fc dt) (the AR(1) of a first-order low-pass)."""
    require_core()
    p = _noisy(_case("pendulum", "pd", 20.0), "bandlimited", fc=fc)
    n, _ = _noise(p)
    N = n.shape[0]
    a = math.exp(-2.0 * math.pi * fc * p.dt)
    n_eff = N * (1 - a) / (1 + a)  # effective sample size of an AR(1) mean / variance
    for j, sig in enumerate((SIGMAS["sigma_q"], SIGMAS["sigma_qdot"])):
        col = n[:, j]
        assert abs(col.mean()) < 5.0 * sig / math.sqrt(n_eff)
        assert abs(col.std() / sig - 1.0) < 5.0 * math.sqrt((1 + a * a) / (2 * N * (1 - a * a)))
        r1 = np.corrcoef(col[:-1], col[1:])[0, 1]
        assert abs(r1 - a) < 5.0 * math.sqrt((1 - a * a) / N), (r1, a)
        # and lag 5: a^5
        r5 = np.corrcoef(col[:-5], col[5:])[0, 1]
        assert abs(r5 - a**5) < 5.0 * math.sqrt((1 + a**2) * (1 - a**10) / ((1 - a**2) * N)) + 0.0, (r5, a**5)
    assert abs(np.corrcoef(n[:, 0], n[:, 1])[0, 1]) < 5.0 / math.sqrt(n_eff)


def test_fast_states_get_sigma_fast() -> None:
    require_core()
    exp, name = next((e, c) for e, c in PLANT_CASES if _case(e, c, 0.01).plant == "flexible_arm")
    p = _noisy(_case(exp, name, 4.0), "white", sigma_fast=1e-3)
    r = simulate(p, weights_for(p, 0), "c")
    x_fast = np.concatenate([r.signals["qf"], r.signals["qf_dot"]], axis=1)  # the true modes (flexible_arm)
    nf = r.signals["y"][:, p.ny:] - x_fast
    N = nf.shape[0]
    lo, hi = stats.chi2.ppf([1e-7, 1 - 1e-7], N - 1) / (N - 1)
    for j in range(nf.shape[1]):
        assert lo < nf[:, j].var(ddof=1) / 1e-6 < hi


# ------------------------------------------------------------ seeds and processes
def _y_hash(exp: str, case: str, kind: str, seed: int) -> str:
    p = _noisy(_case(exp, case, 1.0), kind)
    r = simulate(p, weights_for(p, seed), "c")
    return hashlib.sha256(r.signals["y"].tobytes() + r.signals["x"].tobytes()).hexdigest()


@pytest.mark.parametrize("kind", ["white", "bandlimited"])
def test_same_seed_same_noise_in_a_fresh_process(kind: str) -> None:
    require_core()
    here = _y_hash("pendulum", "nn", kind, 4)
    code = ("import sys; sys.path.insert(0, 'tests'); from test_sensor import _y_hash; "
            f"print(_y_hash('pendulum', 'nn', {kind!r}, 4))")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""),
           "PYTHONHASHSEED": "123"}
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == here


def test_noise_follows_the_run_seed_unless_the_spec_sets_one() -> None:
    require_core()
    p = _noisy(_case("pendulum", "pd", 2.0), "white")  # PD only: x depends on the weights only through the noise
    n0 = _noise(p, 0)[0]
    n1 = _noise(p, 1)[0]
    assert not np.array_equal(n0, n1)
    assert abs(np.corrcoef(n0[:, 0], n1[:, 0])[0, 1]) < 5.0 / math.sqrt(n0.shape[0])  # independent streams
    q = copy.deepcopy(p)
    q.sensor.seed = 5
    r0 = simulate(q, weights_for(q, 0), "c")
    r1 = simulate(q, weights_for(q, 1), "c")
    assert r0.signals["y"].tobytes() == r1.signals["y"].tobytes()  # a fixed stream: the same noise
    assert weights_for(q, "appendix").noise_seed == 10000


# ------------------------------------------------------------ the metric convention
@pytest.mark.parametrize(("exp", "name"), PLANT_CASES, ids=[f"{e}-{c}" for e, c in PLANT_CASES])
def test_true_error_is_the_laws_error_without_noise(exp: str, name: str) -> None:
    """true_error (from x and x_d) is bit for bit the law's e when no sensor is on: the convention is right."""
    require_core()
    p = _case(exp, name, 0.5)
    r = simulate(p, weights_for(p, 0), "c")
    assert true_error(p, r.signals).tobytes() == r.signals["e"].tobytes()


def test_metrics_under_noise_are_of_the_true_error() -> None:
    require_core()
    from satexp.core.trajectory import reference_rows

    for exp, name in (("pendulum", "nn"), ("twolink", "nn")):
        p = _noisy(_case(exp, name, 3.0), "white", sigma_q=2e-2, sigma_qdot=2e-1)
        r = simulate(p, weights_for(p, 0), "c")
        m = case_metrics(p, r)
        qd = reference_rows(p)[:, : p.nj]  # the reference itself, not a recorded signal
        true = r.signals["x"][:, : p.nj] - qd
        assert m["e_rms"] == pytest.approx(float(np.sqrt(np.mean(true**2))), rel=1e-12)
        seen = r.signals["e"][:, : p.nj]
        assert m["e_meas_rms"] == pytest.approx(float(np.sqrt(np.mean(seen**2))), rel=1e-12)
        d = (seen - true_error(p, r.signals)[:, : p.nj]).reshape(-1)  # what the law saw minus the truth: +-n_q
        N = d.size
        lo, hi = stats.chi2.ppf([1e-7, 1 - 1e-7], N) / N
        assert lo < float(np.mean(d * d)) / 2e-2**2 < hi
        clean = case_metrics(_case(exp, name, 3.0), simulate(_case(exp, name, 3.0), weights_for(p, 0), "c"))
        assert "e_meas_rms" not in clean


# ------------------------------------------------------------ bad values
@pytest.mark.parametrize(("key", "value", "want"), [
    ("sigma_q", -1e-3, "sensor.sigma_q"),
    ("sigma_qdot", float("nan"), "sensor.sigma_qdot"),
    ("sigma_fast", float("inf"), "sensor.sigma_fast"),
    ("fc", 500.0, "sensor.fc"),
    ("fc", 0.0, "sensor.fc"),
    ("seed", -2, "sensor.seed"),
    ("kind", "pink", "sensor.kind"),
])
def test_bad_values_are_one_line_param_errors(key: str, value: object, want: str) -> None:
    p = _case("pendulum", "pd", 0.1)
    p.sensor.kind = "bandlimited"
    setattr(p.sensor, key, value)
    with pytest.raises(ParamError) as ei:
        p.validate()
    msg = str(ei.value)
    assert "\n" not in msg and want in msg


def test_c_check_agrees_on_the_nyquist_edge() -> None:
    require_core()
    from satexp.engines.cbinding import ffi, lib, to_c_params

    p = _case("pendulum", "pd", 0.1)
    p.sensor.kind = "bandlimited"
    p.sensor.fc = 499.999
    cp = to_c_params(p)
    assert lib.sx_params_check(cp) == 0
    cp.sensor.fc = 500.0
    assert lib.sx_params_check(cp) == lib.SX_E_PARAM
    cp.sensor.fc = 10.0
    cp.sensor.sigma_q = -1.0
    assert lib.sx_params_check(cp) == lib.SX_E_PARAM
    cp.sensor.sigma_q = 0.0
    cp.sensor.kind = 7
    assert lib.sx_params_check(cp) == lib.SX_E_SENSOR
    assert "sensor" in ffi.string(lib.sx_strerror(lib.SX_E_SENSOR)).decode()


def _cli(*args: str, env: dict[str, str] | None = None, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    e = {**os.environ, **(env or {}), "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run([sys.executable, "-m", "satexp.cli", *args], cwd=cwd, env=e, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize(("sets", "want"), [
    (["sensor.kind=white", "sensor.sigma_q=-1"], "sensor.sigma_q"),
    (["sensor.kind=bandlimited", "sensor.fc=600"], "sensor.fc"),
    (["sensor.kind=pink"], "sensor.kind"),
    (["sensor.sigma_qdot=nan"], "sensor.sigma_qdot"),
])
def test_cli_bad_sensor_values_one_line(tmp_path: Path, sets: list[str], want: str) -> None:
    args = ["run", "pendulum", "--case", "pd", "--runs-dir", str(tmp_path)]
    for s in sets:
        args += ["--set", s]
    out = _cli(*args)
    assert out.returncode != 0
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and want in lines[0] and "Traceback" not in out.stderr, out.stderr


def test_cli_runs_with_noise_on_every_experiment(tmp_path: Path) -> None:
    """`--set sensor.kind=white --set sensor.sigma_q=... --set sensor.sigma_qdot=...` resolves on every
    shipped experiment (every case), and one run goes through the CLI end to end."""
    from satexp.experiments.spec import parse_override

    ov = [parse_override(s) for s in ("sensor.kind=white", "sensor.sigma_q=1e-3", "sensor.sigma_qdot=1e-2")]
    for exp in find_experiments():
        for name, p in load_experiment(exp).resolve(ov).items():
            assert p.sensor.kind == "white" and p.sensor.sigma_qdot == 1e-2, (exp, name)
    out = _cli("run", "pendulum", "--case", "pd", "--runs-dir", str(tmp_path), "--set", "t_final=1",
               "--set", "sensor.kind=white", "--set", "sensor.sigma_q=1e-3", "--set", "sensor.sigma_qdot=1e-2")
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout


# ------------------------------------------------------------ specs: [params.sensor], [noise]
def _scratch(tmp_path: Path, extra: str) -> Path:
    src = (ROOT / "experiments" / "pendulum.toml").read_text(encoding="utf-8")
    src = src.replace('name = "pendulum"', 'name = "scratchnoise"', 1)
    src = re.sub(r"\n\[noise\]\n.*?\nreason = [^\n]*\n", "\n", src, count=1, flags=re.S)  # the shipped level
    assert "[noise]" not in src
    d = tmp_path / "specs"
    d.mkdir(exist_ok=True)
    (d / "scratchnoise.toml").write_text(src + "\n" + extra, encoding="utf-8")
    return d


def test_params_sensor_in_toml_and_per_case(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from satexp.experiments.spec import load_spec

    d = _scratch(tmp_path, "")
    text = (d / "scratchnoise.toml").read_text(encoding="utf-8")
    text = text.replace("params = { nn = { on = true } }",
                        'params = { nn = { on = true }, sensor = { kind = "bandlimited", fc = 40.0 } }', 1)
    text = text.replace("[case.pd]", '[params.sensor]\nkind = "white"\nsigma_q = 1e-3\n\n[case.pd]', 1)
    (d / "scratchnoise.toml").write_text(text, encoding="utf-8")
    spec = load_spec(d / "scratchnoise.toml")
    r = spec.resolve()
    assert r["pd"].sensor.kind == "white" and r["pd"].sensor.sigma_q == 1e-3
    assert r["nn"].sensor.kind == "bandlimited" and r["nn"].sensor.fc == 40.0 and r["nn"].sensor.sigma_q == 1e-3
    (d / "scratchnoise.toml").write_text(text.replace("fc = 40.0", "fc = 4000.0"), encoding="utf-8")
    monkeypatch.setenv("SATEXP_EXPERIMENTS", str(d))
    out = _cli("run", "scratchnoise", "--case", "nn", "--runs-dir", str(tmp_path / "runs"),
               env={"SATEXP_EXPERIMENTS": str(d)})
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert out.returncode != 0 and len(lines) == 1 and "sensor.fc" in lines[0] and "scratchnoise.toml" in lines[0], \
        out.stderr


NOISE_OK = '[noise]\nkind = "white"\nsigma_q = 1e-3\nsigma_qdot = 1e-2\nreason = "scratch"\n' \
           '[noise.case.nn]\nsigma_q = 2e-3\n'


def test_noise_overrides_reads_the_noise_table(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from satexp.errors import SatexpError
    from satexp.experiments.spec import parse_override
    from satexp.optimize import noise_overrides

    monkeypatch.setenv("SATEXP_EXPERIMENTS", str(_scratch(tmp_path, NOISE_OK)))
    pd = noise_overrides("scratchnoise", "pd")
    nn = noise_overrides("scratchnoise", "nn")
    assert pd is not None and nn is not None
    p = load_experiment("scratchnoise").resolve([parse_override(s) for s in pd], cases=["pd"])["pd"]
    assert (p.sensor.kind, p.sensor.sigma_q, p.sensor.sigma_qdot) == ("white", 1e-3, 1e-2)
    q = load_experiment("scratchnoise").resolve([parse_override(s) for s in nn], cases=["nn"])["nn"]
    assert q.sensor.sigma_q == 2e-3
    monkeypatch.delenv("SATEXP_EXPERIMENTS")
    for exp in find_experiments():  # every shipped spec states its realistic level, with its reason
        spec = load_experiment(exp)
        assert spec.noise and spec.noise["reason"], exp
        for c in spec.cases:
            got = noise_overrides(exp, c)
            assert got and 'sensor.kind="white"' in got and "sensor.sigma_q=0.001" in got, (exp, c, got)
    monkeypatch.setenv("SATEXP_EXPERIMENTS", str(_scratch(tmp_path, NOISE_OK)))
    with pytest.raises(SatexpError, match="unknown case"):
        noise_overrides("scratchnoise", "nope")


@pytest.mark.parametrize(("table", "key"), [
    ('[noise]\nkind = "white"\nsigma_q = 1e-3\n', "noise.reason"),
    ('[noise]\nkind = "white"\nsigma_q = -1e-3\nreason = "r"\n', "noise.sigma_q"),
    ('[noise]\nkind = "none"\nreason = "r"\n', "noise.kind"),
    ('[noise]\nkind = "white"\nsgima_q = 1e-3\nreason = "r"\n', "noise.sgima_q"),
    ('[noise]\nkind = "bandlimited"\nfc = 900.0\nreason = "r"\n', "noise.fc"),
    ('[noise]\nkind = "white"\nreason = "r"\n[noise.case.zz]\nsigma_q = 1.0\n', "noise.case.zz"),
    ('[noise]\nkind = "white"\nreason = "r"\n[noise.case.nn]\nsigma_q = -1.0\n', "noise.case.nn.sigma_q"),
])
def test_bad_noise_table_is_one_line(tmp_path: Path, table: str, key: str) -> None:
    from satexp.errors import SpecError
    from satexp.experiments.spec import load_spec

    d = _scratch(tmp_path, table)
    with pytest.raises(SpecError) as ei:
        load_spec(d / "scratchnoise.toml")
    msg = str(ei.value)
    assert "\n" not in msg and key in msg and "scratchnoise.toml" in msg, msg


def test_registry_of_sensor_kinds() -> None:
    assert list(SENSORS) == ["none", "white", "bandlimited"]
    assert [SENSORS[k].C_VALUE for k in SENSORS] == [0, 1, 2]


def test_python_validate_agrees_with_the_c_check_on_every_sensor_field() -> None:
    """Each sensor field set to 0, -1, NaN or inf under each kind: Python refuses exactly when C does."""
    require_core()
    from satexp.engines.cbinding import _fill_struct, ffi, lib

    disagree = []
    for kind in SENSORS:
        for name in ("sigma_q", "sigma_qdot", "sigma_fast", "fc"):
            for v in (0.0, -1.0, math.nan, math.inf, 1.0, 499.0, 500.0):
                p = _case("pendulum", "pd", 0.1)
                p.sensor.kind = kind
                setattr(p.sensor, name, v)
                c = ffi.new("sx_params *")
                _fill_struct(c[0], p, ffi.typeof("sx_params"), "")
                py_ok, c_ok = not p.errors(), lib.sx_params_check(c) == 0
                if py_ok != c_ok:
                    disagree.append(f"{kind}: sensor.{name} = {v}: Python {py_ok}, C {c_ok}")
    assert not disagree, "\n".join(disagree)


def test_every_shipped_case_measures_exactly() -> None:
    """The text has no measurement noise: every shipped case runs sensor kind none (the NA of the book table)."""
    for exp in find_experiments():
        for name, p in load_experiment(exp).resolve().items():
            assert p.sensor.kind == "none", (exp, name)
