"""Property-based: random spec tables and --set strings give a one-line error or a valid run, never a traceback."""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from satexp import cli
from satexp.core.params import defaults
from satexp.runs.registry import flatten_params

ROOT = Path(__file__).resolve().parents[1]
KEYS = sorted(k for k in flatten_params(defaults("pendulum").to_dict()) if "[" not in k)
T_KEY = next(k for k in KEYS if k.split(".")[-1] == "t_final")
SHORT = ["--set", f"{T_KEY}=0.05"]

scalars = st.one_of(st.booleans(), st.integers(-10**20, 10**20), st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=8), st.just("bangbang"), st.just("flexible"))
values = st.one_of(scalars, st.lists(st.floats(-1e3, 1e3), max_size=5))
keys = st.one_of(st.sampled_from(KEYS), st.text(alphabet="abcnS._[]=x0", min_size=0, max_size=10))


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v).replace("inf", "inf").replace("nan", "nan")
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(argv)
    return rc, out.getvalue(), err.getvalue()


def check(rc: int, out: str, err: str) -> None:
    assert "Traceback" not in out + err, err
    if rc in (0, 1) and "->" in out:  # a valid run (rc 1: it diverged, which is a result)
        assert err == "", err
    else:
        assert err.startswith("satexp: error: ") and err.count("\n") == 1, (rc, err)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(keys, st.one_of(values, st.text(max_size=12))), max_size=3))
def test_random_set_strings(pairs: list[tuple[str, Any]]) -> None:
    sets: list[str] = []
    for k, v in pairs:
        sets += ["--set", f"{k}={v if isinstance(v, str) else toml_value(v)}"]
    with tempfile.TemporaryDirectory() as td:
        check(*run_cli(["run", "pendulum", "--no-record", *sets, *SHORT, "--runs-dir", td]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(params=st.dictionaries(keys, values, max_size=4),
       case_params=st.dictionaries(keys, values, max_size=3),
       extra=st.sampled_from(["", "[figure]\n", "[[figure]]\nid = 1\n", "bogus = 3\n", "[case.pd]\nextends = 'pd'\n",
                              "\xff", "[experiment]\n"]),
       seed=st.one_of(st.integers(-5, 2**64), st.text(max_size=3)))
def test_random_spec_tables(params: dict[str, Any], case_params: dict[str, Any], extra: str, seed: Any) -> None:
    def table(d: dict[str, Any]) -> str:
        lines = []
        for k, v in d.items():
            kk = ".".join(f'"{p}"' for p in k.split(".")) if k else '""'
            lines.append(f"{kk} = {toml_value(v)}")
        return "\n".join(lines) + "\n"

    text = ('[experiment]\nname = "fuzz"\ntitle = "t"\nsection = "s"\nbase = "pendulum"\n'
            f"seed = {toml_value(seed)}\n\n[params]\n{table(params)}\n"
            f'[case.pd]\ndescription = "pd"\n[case.pd.params]\n{table(case_params)}\n'
            '[case.nn]\ndescription = "nn"\nextends = "pd"\n' + extra)
    with tempfile.TemporaryDirectory() as td:
        exp = Path(td) / "exps"
        exp.mkdir()
        (exp / "fuzz.toml").write_bytes(text.encode("utf-8", "surrogateescape") if "\xff" not in extra
                                        else text.encode("latin-1", "replace"))
        old = os.environ.get("SATEXP_EXPERIMENTS")
        os.environ["SATEXP_EXPERIMENTS"] = str(exp)
        try:
            check(*run_cli(["run", "fuzz", "--no-record", *SHORT, "--runs-dir", str(Path(td) / "runs")]))
            rc, out, err = run_cli(["list"])
            assert rc == 0 and "fuzz" in out and "Traceback" not in out + err
        finally:
            if old is None:
                del os.environ["SATEXP_EXPERIMENTS"]
            else:
                os.environ["SATEXP_EXPERIMENTS"] = old
