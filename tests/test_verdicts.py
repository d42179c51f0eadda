"""satexp verdicts (issue 15 item 5): a tiny row end to end -- studies, hold-out, floor, table, --check.

The floor is the least squared position error of any input inside the limits for the same problem,
so no controller's held-out e_rms may lie below it (an independent bound: the controllers run on the
simulator, the floor is IPOPT's solution of the discretised problem)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

pytest.importorskip("optuna")
pytest.importorskip("casadi")
from conftest import needs_ipopt  # noqa: E402

pytestmark = needs_ipopt  # the row's floor loads IPOPT, refused under the ASan runtime: see tests/conftest.py

from satexp.cli import main  # noqa: E402
from satexp.optimize import verdicts as vd  # noqa: E402


def test_a_tiny_row_is_generated_checked_and_bounded_by_the_floor(tmp_path: Path) -> None:
    doc = tmp_path / "fidelity.md"
    doc.write_text("# doc\n\n" + vd.BEGIN + "\nold\n" + vd.END + "\n", encoding="utf-8")
    runs = tmp_path / "runs"
    args = ["verdicts", "--runs-dir", str(runs), "--doc", str(doc)]
    assert main(args + ["--check"]) == 1  # stale: the old text
    assert main(args + ["--rows", "pendulum", "--trials", "3", "--set", "t_final=1", "--workers", "1"]) == 0
    assert main(args + ["--check"]) == 0
    row = json.loads((tmp_path / "verdicts" / "pendulum.json").read_text())  # stored beside the doc
    fl = row["floor"]["e_rms"]
    assert fl > 0
    for c in ("pd", "nn"):
        d = row["controllers"][c]
        assert d["trials"] == 3
        for k in ("text", "tuned"):
            assert d[k]["mean"] >= fl * (1 - 1e-6), (c, k, d[k]["mean"], fl)
            assert d[k]["ci95_lo"] <= d[k]["mean"] <= d[k]["ci95_hi"]
    # PD has no random weights (held-out = training value): trial 0 is the text's gains, so tuned <= text
    pd = row["controllers"]["pd"]
    assert pd["tuned"]["mean"] <= pd["text"]["mean"] * (1 + 1e-12)
    text = doc.read_text()
    assert "| pendulum | pd |" in text and "Not generated yet: twolink" in text
    # the table is a pure function of the stored rows: edit a cell and --check fails
    doc.write_text(text.replace("| pendulum | pd |", "| pendulum | PD |"), encoding="utf-8")
    assert main(args + ["--check"]) == 1


def test_unknown_row_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = tmp_path / "f.md"
    doc.write_text("x\n", encoding="utf-8")
    rc = main(["verdicts", "--rows", "nope", "--runs-dir", str(tmp_path), "--doc", str(doc)])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and "nope" in err and "\n" not in err


def test_the_nominal_gains_are_evaluated_unchanged_on_another_actuator(tmp_path: Path) -> None:
    """act-pend-gain's 'nominal gains' are act-pend-sat's tuned gains moved onto the m = 0.5 cases: the
    hold-out figures equal direct `satexp.run` calls with those gains (an independent path: no study)."""
    import numpy as np

    import satexp

    store, runs = tmp_path / "store", tmp_path / "runs"
    kw = dict(workers=1, trials=3, overrides=["t_final=1"], store=store)
    from satexp.errors import SatexpError

    with pytest.raises(SatexpError, match="compute its source row first"):
        vd.compute_row(vd.ROWS["act-pend-gain"], runs, **kw)
    src = vd.compute_row(vd.ROWS["act-pend-sat"], runs, **kw)
    row = vd.compute_row(vd.ROWS["act-pend-gain"], runs, **kw)
    for c, s in vd.ROWS["act-pend-gain"].pairs:
        un = row["controllers"][c]["unchanged"]
        assert un["from"] == f"act-pend-sat/{s}"
        moved = [x.replace(f"case.{s}.", f"case.{c}.") for x in src["controllers"][s]["overrides"]]
        assert moved and all(x.startswith(f"case.{c}.") for x in moved)
        direct = [satexp.run("actuators", seed=k, cases=[c], overrides=["t_final=1"] + moved).cases[c].metrics["e_rms"]
                  for k in range(5, 25)]
        np.testing.assert_allclose(un["holdout"]["values"], direct, rtol=0, atol=0)
        assert un["holdout"]["mean"] >= row["floor"]["e_rms"] * (1 - 1e-6)
    table = vd.render(store)
    assert "| act-pend-gain | pend-gain_pd |" in table and "nominal gains" in table


def test_the_report_finds_tuned_gains_in_stored_rows_where_no_study_is(tmp_path: Path) -> None:
    """The real optimize package behind the report's adapter (no stand-in module): a fresh runs directory
    holds no study, so the gains come from the stored row; without the store the cell stays pending."""
    from satexp.report import adapter

    store = tmp_path / "store"
    row = vd.compute_row(vd.ROWS["pendulum"], tmp_path / "runs", workers=1, trials=2, overrides=["t_final=1"],
                         store=store)
    empty = tmp_path / "fresh-runs"
    for c in ("pd", "nn"):
        assert adapter.tuned_sets("pendulum", c, empty, store) == row["controllers"][c]["overrides"]
        assert isinstance(adapter.tuned_sets("pendulum", c, empty), adapter.Pending)
    assert vd.tuned_from_rows(store, "pendulum", "pd", noise=True) is None  # no noise columns stored


def test_noise_columns_evaluate_the_noise_free_gains_under_the_stated_noise(tmp_path: Path) -> None:
    """--noise: the 'tuned at sigma = 0' cell is the stored gains under the spec's [noise] sets, equal to direct
    `satexp.run` calls with both (an independent path), and the noise does move the figures."""
    import numpy as np

    import satexp
    from satexp.optimize import noise_overrides

    store, runs = tmp_path / "store", tmp_path / "runs"
    row = vd.compute_row(vd.ROWS["pendulum"], runs, workers=1, trials=2, overrides=["t_final=1"], store=store,
                         noise=True)
    for c in ("pd", "nn"):
        d = row["noise"][c]
        ns = noise_overrides("pendulum", c)
        assert d["noise_sets"] == ns and any("sigma_q" in x for x in ns)
        sets = ["t_final=1"] + ns + row["controllers"][c]["overrides"]
        direct = [satexp.run("pendulum", seed=k, cases=[c], overrides=sets).cases[c].metrics["e_rms"]
                  for k in range(5, 25)]
        np.testing.assert_allclose(d["zero_tuned"]["holdout"]["values"], direct, rtol=0, atol=0)
        clean = row["controllers"][c]["tuned"]["values"]
        assert not np.array_equal(direct, clean)  # the noise reaches the loop
        assert d["tuned"]["mean"] >= row["floor"]["e_rms"] * (1 - 1e-6)  # the noise-free floor bounds it
        assert d["text"]["means"]["u_tv"] > row["controllers"][c]["text"]["means"]["u_tv"]  # noise costs effort
    assert "With the stated sensor noise" in vd.render(store) and "| pendulum | pd | kind=white" in vd.render(store)
