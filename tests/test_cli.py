"""The satexp command line: every command, help, and one-line errors for bad arguments."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import satexp
from satexp import cli

SRC = Path(satexp.__file__).resolve().parents[1]
COMMANDS = ("list", "run", "runs", "show", "compare", "rerun", "view", "export", "registry", "sweep", "sweep-report",
            "report")
SHORT = ["--set", "t_final=0.3"]


def rd(tmp_path: Path) -> list[str]:
    return ["--runs-dir", str(tmp_path / "runs")]


def one_line_error(capsys: pytest.CaptureFixture[str], *words: str) -> str:
    cap = capsys.readouterr()
    err = cap.err
    assert err.startswith("satexp: error: "), err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err + cap.out
    for w in words:
        assert w in err, err
    return err


def test_list_shows_experiments_cases_and_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("pendulum", "twolink", "flexible_sine", "flexible_accel", "open_loop", "pd_arm"):
        assert name in out
    # compact: a line per experiment, never the 240-line, 190-column table of every case and figure
    lines = out.splitlines()
    assert len(lines) <= 20 and max(len(x) for x in lines) <= 120, out
    assert cli.main(["list", "-v"]) == 0
    out = capsys.readouterr().out
    for fig in ("3.4", "4.7", "6.8", "6.16", "open_loop", "nn_appendix", "step_modified_tracking"):
        assert fig in out
    assert cli.main(["list", "flexible_accel"]) == 0
    out = capsys.readouterr().out
    assert "6.16" in out and "pendulum" not in out
    assert cli.main(["list", "nope"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


@pytest.mark.parametrize("command", COMMANDS)
def test_help_with_example(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert "example" in out and f"satexp {command}" in out


def test_top_level_help_and_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    assert "satexp run pendulum" in capsys.readouterr().out
    assert cli.main(["--version"]) == 0
    assert satexp.__version__ in capsys.readouterr().out
    assert cli.main([]) == 2


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "crane"], ["unknown experiment 'crane'", "pendulum"]),
        (["run", "pendulum", "--case", "pid"], ["unknown case 'pid'", "pd, nn"]),
        (["run", "pendulum", "--engine", "fortran"], ["--engine", "fortran"]),
        (["run", "pendulum", "--set", "nn.Sx=1"], ["--set nn.Sx=1", "nn.Sx", "unknown key"]),
        (["run", "pendulum", "--set", "nope=1"], ["nope", "unknown key"]),
        (["run", "pendulum", "--set", "Kv=[1,"], ["Kv", "cannot parse value"]),
        (["run", "pendulum", "--set", "nn.S=abc"], ["nn.S", "expected a finite number"]),
        (["run", "pendulum", "--set", "dt=0"], ["--set dt=0", "dt must be > 0"]),
        (["run", "pendulum", "--set", "nn.n_hidden=0"], ["nn.n_hidden", ">= 1"]),
        (["run", "pendulum", "--set", "actuator.tau_min=9"], ["actuator.tau_min", "tau_min must be <"]),
        (["run", "pendulum", "--set", "case.pid.nn.S=1"], ["unknown case 'pid'"]),
        (["run", "pendulum", "--seeds", "5:5"], ["--seeds", "empty seed range"]),
        (["run", "pendulum", "--seeds", "3:1"], ["empty seed range"]),
        (["run", "pendulum", "--seeds", "a:b"], ["--seeds", "A:B"]),
        (["run", "pendulum", "--seed", "-1"], ["--seed", "non-negative"]),
        (["run", "pendulum", "--seed", "x"], ["--seed", "appendix"]),
        (["run", "pendulum", "--seed", "1", "--seeds", "0:2"], ["not allowed with"]),
        (["run"], ["experiment"]),
        (["run", "pendulum", "--bogus"], ["unrecognized arguments", "--bogus"]),
        (["frobnicate"], ["invalid choice"]),
        (["show", "nosuchrun"], ["no run 'nosuchrun'"]),
        (["rerun", "nosuchrun"], ["no run 'nosuchrun'"]),
        (["export", "nosuchrun", "--format", "xls"], ["--format", "xls"]),
        (["compare", "x"], ["at least two runs"]),
        (["runs", "--where", "e1_rms"], ["--where"]),
    ],
)
def test_bad_arguments_one_line(tmp_path: Path, argv: list[str], words: list[str],
                                capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([*argv, *rd(tmp_path)] if argv[0] != "frobnicate" else argv) == 2
    one_line_error(capsys, *words)
    assert not (tmp_path / "runs").exists() or not any(d.is_dir() for d in (tmp_path / "runs").iterdir())


def test_bad_spec_file_via_cli(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                               capsys: pytest.CaptureFixture[str]) -> None:
    exp = tmp_path / "exps"
    exp.mkdir()
    text = (Path(__file__).resolve().parents[1] / "experiments" / "pendulum.toml").read_text()
    (exp / "broken.toml").write_text(text.replace('name = "pendulum"', 'name = "broken"')
                                     .replace("S = 5.0 ", 'S = "five" '))
    monkeypatch.setenv("SATEXP_EXPERIMENTS", str(exp))
    assert cli.main(["run", "broken", *rd(tmp_path)]) == 2
    one_line_error(capsys, "broken.toml", "params.nn.S", "expected a finite number")
    assert cli.main(["list"]) == 0  # a broken spec is listed as invalid, the rest still shows
    out = capsys.readouterr().out
    assert "invalid spec" in out and "pendulum" in out


def test_bad_argument_in_subprocess_has_no_traceback(tmp_path: Path) -> None:
    env = dict(os.environ, PYTHONPATH=str(SRC))
    r = subprocess.run([sys.executable, "-m", "satexp.cli", "run", "pendulum", "--set", "nn.S=nan", *rd(tmp_path)],
                       capture_output=True, text=True, env=env, check=False)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "Traceback" not in r.stderr
    assert r.stderr.startswith("satexp: error: --set nn.S=nan: nn.S:")


def test_show_compare_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["run", "pendulum", "--seed", "1", "--no-record", *SHORT, *rd(tmp_path)]) == 0
    assert cli.main(["run", "pendulum", "--seed", "2", "--no-record", *SHORT, "--set", "nn.S=9", *rd(tmp_path)]) == 0
    out = capsys.readouterr().out
    run_ids = [line.split("-> ")[1].split()[0].split("/")[-1] for line in out.splitlines() if "->" in line]
    assert len(run_ids) == 2
    assert cli.main(["show", run_ids[0], *rd(tmp_path)]) == 0
    out = capsys.readouterr().out
    for word in ("pendulum", "e1_rms", "sat_frac", "environment", "signals.npz", "spec.json", "compiler",
                 "no recording"):
        assert word in out, word
    assert cli.main(["show", "latest", *rd(tmp_path)]) == 0
    assert run_ids[1] in capsys.readouterr().out
    assert cli.main(["compare", run_ids[0], run_ids[1], *rd(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "e1_rms" in out and "nn.S" in out and "seed" in out
    assert cli.main(["runs", "pendulum", "--where", "nn.S>6", "--show", "W_norm_final", *rd(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert run_ids[1] in out and run_ids[0] not in out and "W_norm_final" in out
    # a unique prefix works, an ambiguous one is one line
    assert cli.main(["show", run_ids[0][:-3], *rd(tmp_path)]) == 0
    capsys.readouterr()
    assert cli.main(["show", "pendulum-s", *rd(tmp_path)]) == 2
    one_line_error(capsys, "ambiguous")


def test_view_and_export_are_thin_wrappers(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    from satexp import recording

    assert cli.main(["run", "pendulum", "--no-record", *SHORT, *rd(tmp_path)]) == 0
    calls: list[tuple[Path, bool, str]] = []
    monkeypatch.setattr(recording, "view",
                        lambda path, web=False, bind="": calls.append((Path(path), web, bind)))
    assert cli.main(["view", "latest", "--web", *rd(tmp_path)]) == 0
    assert len(calls) == 1 and calls[0][1] is True and calls[0][0].suffix == ".rrd"
    assert calls[0][2] == "127.0.0.1"  # the viewer listens on loopback unless asked
    assert calls[0][0].is_file()  # written from signals.npz, since the run had --no-record
    capsys.readouterr()
    try:
        from satexp.recording import export
    except ImportError:
        pytest.skip("satexp.recording.export not written yet")
    seen: list[tuple[Path, str]] = []
    monkeypatch.setattr(export, "export_run", lambda d, fmt: seen.append((Path(d), fmt)) or [Path(d) / "x.csv"])
    assert cli.main(["export", "latest", "--format", "csv", *rd(tmp_path)]) == 0
    assert seen and seen[0][1] == "csv" and "x.csv" in capsys.readouterr().out


def test_run_prints_where_each_run_went(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["run", "twolink", "--no-record", *SHORT, *rd(tmp_path)]) == 0
    out = capsys.readouterr().out
    d = Path(out.split("-> ")[1].split()[0])
    assert d.is_dir() and (d / "metrics.json").is_file()
    m = json.loads((d / "metrics.json").read_text())
    assert set(m["cases"]) == {"pd", "nn"}
    assert "e1_dot_rms" in m["cases"]["pd"]["metrics"]  # two-link: four error components
