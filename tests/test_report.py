"""`satexp report`: regenerated from a small sweep, every number checked against the registry and the sweep
aggregate, every image it links present, the figures equal to what `satexp show` / `satexp sweep-report` print.

The report runs on 3 seeds (gain study: 2) over a 1 s horizon (``--set t_final=1``), so the whole module
regenerates it once (module fixture) and reads it in each test.
"""

from __future__ import annotations

import base64
import json
import math
import re
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from satexp import cli
from satexp.report import adapter, build
from satexp.report.quotes import QUOTES
from satexp.runs.registry import Registry
from satexp.runs.report import aggregate

ROOT = Path(__file__).resolve().parents[1]
TEXT_CANDIDATES = [ROOT.parent / "shared" / "seed" / "000_a546ff778e8d7929.txt",
                   Path("/work/shared/seed/000_a546ff778e8d7929.txt")]
ARGS = ["--seeds", "0:3", "--gain-seeds", "0:2", "--set", "t_final=1", "--no-progress"]


def g4(v: float) -> str:
    """Independent of the report's own formatter: 4 significant digits, as the CLI tables print."""
    return f"{v:.4g}"


def cell(st: dict[str, Any]) -> str:
    return f"{g4(st['mean'])} [{g4(st['lo'])}, {g4(st['hi'])}]"


@pytest.fixture(scope="module")
def rep(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    base = tmp_path_factory.mktemp("report")
    out, runs = base / "out", base / "runs"
    mp = pytest.MonkeyPatch()
    mp.setattr(adapter, "MODULE", "satexp._no_issue15_here")  # issue 15's instruments absent: pending columns
    try:
        assert cli.main(["report", *ARGS, "--out", str(out), "--runs-dir", str(runs)]) == 0
    finally:
        mp.undo()
    numbers = build.load_numbers(out)
    return {"out": out, "runs": runs, "root": Path(numbers["meta"]["runs_dir"]), "n": numbers,
            "md": (out / "report.md").read_text(encoding="utf-8"),
            "html": (out / "report.html").read_text(encoding="utf-8")}


def _registry_values(root: Path, sweep_id: str, g: int, case: str, metric: str) -> np.ndarray:
    vals = []
    for r in Registry(root).sweep_runs(sweep_id):
        spec = json.loads(r["spec_json"])
        if int(spec.get("grid_point", 0)) == g and r["cases"] == case and r["status"] == "ok":
            v = r["metrics"][case].get(metric)
            if v is not None:
                vals.append(float(v))
    return np.array(vals)


def _section(md: str, anchor: str) -> str:
    """The part of report.md from ``<a id="ANCHOR">`` to the next anchor."""
    part = md.split(f'<a id="{anchor}"></a>', 1)[1]
    return part.split('<a id="', 1)[0]


def _md_line(md: str, *needles: str) -> str:
    lines = [ln for ln in md.splitlines() if ln.startswith("|") and all(n in ln for n in needles)]
    assert lines, f"no table line of report.md contains {needles}"
    return lines[0]


def test_quotes_are_the_dissertations_words() -> None:
    text = next((p.read_text(encoding="utf-8") for p in TEXT_CANDIDATES if p.is_file()), None)
    if text is None:
        pytest.skip("the dissertation text (../shared) is not available on this machine")
    flat = " ".join(text.split())
    for claim, quotes in QUOTES.items():
        for q in quotes:
            assert " ".join(q.text.split()) in flat, f"claim {claim}: quote not verbatim in the text: {q.text!r}"


def test_claim_tables_match_the_registry_and_the_sweep_aggregate(rep: dict[str, Any]) -> None:
    from scipy import stats as sst

    n, md, root = rep["n"], rep["md"], rep["root"]
    aggs: dict[str, dict[tuple[int, str, str], Any]] = {}
    checked = 0
    for c in n["claims"]:
        sec = _section(md, "sec-" + c["claim"].replace(".", "-"))
        for r in c["rows"]:
            if not r["stats"]:
                continue
            sid = r["sweep_id"]
            if sid not in aggs:
                aggs[sid] = {(s.grid_point, s.case, s.metric): s for s in aggregate(root, sid)[1]}
            line = _md_line(sec, f"| {r['label']}", f"`{r['case']}`")
            for m in c["metrics"]:
                st = r["stats"][m]
                a = aggs[sid][(r["grid_point"], r["case"], m)]
                assert (st["mean"], st["lo"], st["hi"], st["n"]) == (a.mean, a.ci95_lo, a.ci95_hi, a.n)
                v = _registry_values(root, sid, r["grid_point"], r["case"], m)  # independent of aggregate()
                assert v.size == st["n"] == 3
                assert st["mean"] == pytest.approx(v.mean(), rel=1e-12, abs=1e-15)
                half = sst.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size)
                assert st["hi"] - st["mean"] == pytest.approx(half, rel=1e-9, abs=1e-12)
                assert cell(st) in line, f"{c['claim']} {r['label']} {m}: {cell(st)} not in {line}"
                checked += 1
        for t in c["tests"]:
            if t["pd"] and t["nn"]:
                line = _md_line(sec, f"| {t['label']} |")
                assert cell(t["pd"]) in line and cell(t["nn"]) in line
                if t["ratio"] is not None:
                    assert g4(t["nn"]["mean"] / t["pd"]["mean"]) in line
        for f in c["feasibility"]:
            peak = aggs[c["sweeps"][f"claim-{c['claim']}"]][(0, c["rows"][0]["case"], f"tau_needed{f['joint']}_peak")]
            assert f["peak"]["mean"] == peak.mean
            assert _md_line(sec, f"| {f['joint']} | {g4(peak.mean)} |")
    assert checked >= 4 * 2 * 5


def test_verdicts_follow_the_stated_rule(rep: dict[str, Any]) -> None:
    for c in rep["n"]["claims"]:
        passed = []
        for t in c["tests"]:
            pd, nn = t["pd"], t["nn"]
            if t["key"].endswith("pd10"):
                ok = pd["hi"] <= 0.1
            elif "five" in t["label"]:
                ok = nn["hi"] < pd["lo"] and pd["mean"] >= 5 * nn["mean"]
            else:
                ok = nn["hi"] < pd["lo"] and nn["mean"] <= 0.95 * pd["mean"]
            assert t["passed"] == ok, (c["claim"], t["label"])
            if t["plant"] == "text":
                passed.append(ok)
        want = "reproduced" if all(passed) else "partly reproduced" if any(passed) else "not reproduced"
        assert c["verdict"] == want
        assert f"**Verdict: {want}.**" in _section(rep["md"], "sec-" + c["claim"].replace(".", "-"))
    assert "## How a verdict is reached" in rep["md"] and "wholly below" in rep["md"]


def test_actuator_and_gain_tables_match_the_aggregates(rep: dict[str, Any]) -> None:
    n, md, root = rep["n"], rep["md"], rep["root"]
    act = n["actuators"]
    labels = [r["label"] for r in act["tables"][0]["rows"]]
    assert labels == ["saturation, m = 1 (nominal)", "saturation, m = 0.5", "saturation, m = 0.3", "dead zone",
                      "backlash", "rate limit", "lock-in-place at 5 s"]
    for tab in act["tables"]:
        for r in tab["rows"]:
            for who in ("pd", "nn"):
                st = r[who]["stats"]["e_rms"]
                v = _registry_values(root, r[who]["sweep_id"], 0, r[who]["case"], "e_rms")
                assert st["mean"] == pytest.approx(v.mean(), rel=1e-12)
            assert cell(r["pd"]["stats"]["e_rms"]) in _md_line(md, f"| {r['label']} | {cell(r['pd']['stats']['e_rms'])}")
    # m = 0.3 is the m = 0.5 case with the slope set: its parameters say so
    spec = json.loads(Registry(root).sweep_runs(act["sweeps"]["act-gain03"])[0]["spec_json"])
    assert next(iter(spec["cases"].values()))["params"]["actuator"]["slope"] == 0.3
    assert len(n["gain_study"]) == 3
    for g in n["gain_study"]:
        a = {(s.grid_point, s.case, s.metric): s for s in aggregate(root, g["sweeps"]["lam"])[1]}
        k = len(g["factors"])
        i1 = g["factors"].index(1.0)  # the text's gains
        s_agg = {(s.grid_point, s.case, s.metric): s for s in aggregate(root, g["sweeps"]["S"])[1]}
        for i in range(k):
            for j in range(k):
                pd = a[(i * k + j, "pd", "e_rms")].mean
                nn = a[(i * k + j, "nn", "e_rms")].mean
                assert g["ratio_lam"][i, j] == pytest.approx(nn / pd, rel=1e-12)
                pd_text = a[(i * k + i1, "pd", "e_rms")].mean  # the S grid's PD: the text's Lambda
                assert g["ratio_S"][i, j] == pytest.approx(s_agg[(i * k + j, "nn", "e_rms")].mean / pd_text,
                                                           rel=1e-12)
        row = _md_line(_section(md, "gain").split(f"`{g['experiment']}`", 1)[1], f"| {g['Kv'][i1]} | ")
        assert g4(g["ratio_lam"][i1, i1]) in row
        assert isinstance(g["ratio_S"], np.ndarray) and g["ratio_S"].shape == (k, k)
        assert g["feasible_lam"].dtype == bool


def test_every_linked_image_exists_and_html_is_self_contained(rep: dict[str, Any]) -> None:
    out, md, html = rep["out"], rep["md"], rep["html"]
    pngs = re.findall(r"!\[[^\]]*\]\((img/[^)]+\.png)\)", md)
    svgs = re.findall(r"\[SVG\]\((img/[^)]+\.svg)\)", md)
    assert len(pngs) >= 20 and len(svgs) == len(pngs)
    for f in pngs:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f
    for f in svgs:
        assert b"<svg" in (out / f).read_bytes()[:2000], f
    assert 'src="img/' not in html and "<img" in html
    uris = re.findall(r'src="data:image/png;base64,([^"]+)"', html)
    assert len(uris) == len(pngs)
    assert base64.b64decode(uris[0])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<table>" in html and "Verdict:" in html


def test_figures_equal_sweep_report_and_show(rep: dict[str, Any], capsys: pytest.CaptureFixture[str]) -> None:
    n, root = rep["n"], rep["root"]
    c = n["claims"][0]
    pd, nn = c["rows"][0], c["rows"][1]
    capsys.readouterr()
    assert cli.main(["sweep-report", pd["sweep_id"], "--metric", "e1_rms", "--runs-dir", str(root)]) == 0
    out = capsys.readouterr().out
    for r in (pd, nn):
        st = r["stats"]["e1_rms"]
        line = next(ln for ln in out.splitlines() if f" {r['case']} " in ln and "e1_rms" in ln)
        assert g4(st["mean"]) in line and f"[{g4(st['lo'])}, {g4(st['hi'])}]" in line, line
    run = c["seed_run"]
    assert cli.main(["show", run["run_id"], "--runs-dir", str(root)]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.strip("│|┃ ").startswith("e1_rms "))
    quoted = re.search(r"pd e1_rms = (\S+), nn e1_rms = (\S+)\.", rep["md"])
    assert quoted and quoted.group(1) in line.split() and quoted.group(2) in line.split(), line


def test_pending_columns_say_so_and_never_show_a_number(rep: dict[str, Any]) -> None:
    md = rep["md"]
    for c in rep["n"]["claims"]:
        assert all(t["pending"] == adapter.PENDING and t["sets"] is None for t in c["tuned"])
        floor = [r for r in c["rows"] if r["kind"] == "floor"][0]
        assert floor["pending"] == adapter.PENDING
        assert all(r["ratio_to_floor"] == adapter.PENDING for r in c["rows"])
    line = _md_line(md, "| floor (optimal control")
    assert re.search(r"\d", line.replace("issue 15", "")) is None, line
    noise = _md_line(md, "| saturation, m = 0.5 |")
    assert "no sensor-noise block" in noise


def test_unchanged_report_is_reused_and_the_floor_plugs_in(rep: dict[str, Any], monkeypatch: pytest.MonkeyPatch,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    out, runs, root = rep["out"], rep["runs"], rep["root"]
    monkeypatch.setattr(adapter, "MODULE", "satexp._no_issue15_here")
    before = (out / "report.json").read_bytes()
    nrows = Registry(root).count()
    capsys.readouterr()
    assert cli.main(["report", *ARGS, "--out", str(out), "--runs-dir", str(runs)]) == 0
    assert "nothing changed, reused" in capsys.readouterr().out
    assert (out / "report.json").read_bytes() == before and Registry(root).count() == nrows
    # a stand-in for issue 15's API: the floor and one tuned controller fill in, nothing else is recomputed
    fake = types.ModuleType("satexp._fake_optimize")
    fake.floor = lambda experiment, cases, overrides: {"metrics": {"e_rms": 0.01}}  # type: ignore[attr-defined]
    fake.tuned_overrides = (lambda experiment, case, runs_dir:  # type: ignore[attr-defined]
                            ["controller.Kv=[20.0]"] if (experiment, case) == ("pendulum", "pd") else None)
    monkeypatch.setitem(sys.modules, "satexp._fake_optimize", fake)
    monkeypatch.setattr(adapter, "MODULE", "satexp._fake_optimize")
    import satexp

    n2 = satexp.report(seeds="0:3", gain_seeds="0:2", sets=["t_final=1"], out=out.parent / "out2", runs_dir=runs,
                       plots=False)
    assert n2["meta"]["reused"] is False
    assert Registry(root).count() == nrows + 3  # the tuned PD on the 3 seeds, nothing else
    pd = n2["claims"][0]["rows"][0]
    assert pd["ratio_to_floor"] == pytest.approx(pd["stats"]["e_rms"]["mean"] / 0.01, rel=1e-12)
    tuned = n2["claims"][0]["tuned"]
    assert tuned[0]["sets"] == ["controller.Kv=[20.0]"] and "not tuned yet" in tuned[1]["pending"]
    rows = Registry(root).sweep_runs(tuned[0]["sweep_id"])
    assert [json.loads(r["spec_json"])["cases"]["pd"]["params"]["controller"]["Kv"] for r in rows] == [[20.0]] * 3
    v = np.array([r["metrics"]["pd"]["e_rms"] for r in rows])
    assert tuned[0]["stats"]["e_rms"]["mean"] == pytest.approx(v.mean(), rel=1e-12)
    md2 = (out.parent / "out2" / "report.md").read_text(encoding="utf-8")
    assert cell(tuned[0]["stats"]["e_rms"]) in _md_line(md2, "| PD (tuned gains) |")


def test_adapter_finds_issue15_functions_in_submodules(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """issue 15 writes satexp.optimize.floor.floor and satexp.optimize.tune.tune; the adapter finds both, and
    asks tune() only under `--tune` (it would run a missing study)."""
    pkg = types.ModuleType("satexp._fake_pkg")
    pkg.__path__ = []  # type: ignore[attr-defined]
    sub_t = types.ModuleType("satexp._fake_pkg.tune")
    sub_f = types.ModuleType("satexp._fake_pkg.floor")
    calls: list[tuple[str, str]] = []

    class Res:
        overrides = ["controller.Kv=[12.0]"]

    def tune(experiment: str, cases: list[str], runs_dir: Path, holdout: bool) -> dict[str, Any]:
        calls.append((experiment, cases[0]))
        assert holdout is False
        return {cases[0]: Res()}

    class Sol:
        e_rms, J, solve_s, iterations, status = 0.02, 1.0, 3.0, 42, "ok"

    class FloorRun:
        solution = Sol()

    sub_t.tune = tune  # type: ignore[attr-defined]
    sub_f.floor = lambda experiment, cases, overrides: FloorRun()  # type: ignore[attr-defined]
    pkg.tune, pkg.floor = sub_t, sub_f  # type: ignore[attr-defined]  # as after `import pkg.tune, pkg.floor`
    for name, mod in (("satexp._fake_pkg", pkg), ("satexp._fake_pkg.tune", sub_t), ("satexp._fake_pkg.floor", sub_f)):
        monkeypatch.setitem(sys.modules, name, mod)
    monkeypatch.setattr(adapter, "MODULE", "satexp._fake_pkg")
    monkeypatch.setattr(adapter, "RUN_TUNE", False)
    t = adapter.tuned_sets("pendulum", "pd", tmp_path)
    assert isinstance(t, adapter.Pending) and "satexp tune pendulum --case pd" in str(t) and not calls
    monkeypatch.setattr(adapter, "RUN_TUNE", True)
    assert adapter.tuned_sets("pendulum", "pd", tmp_path) == ["controller.Kv=[12.0]"] and calls == [("pendulum", "pd")]
    cache: dict[str, Any] = {}
    assert adapter.floor_metrics("pendulum", "pd", tmp_path, ["t_final=1"], cache)["e_rms"] == 0.02
    assert adapter.floor_metrics("pendulum", "pd", tmp_path, ["t_final=1"], cache)["iterations"] == 42.0
    Sol.status = "failed"
    bad = adapter.floor_metrics("pendulum", "pd", tmp_path, ["t_final=2"], cache)
    assert isinstance(bad, adapter.Pending) and "IPOPT" in str(bad)


def test_python_api_returns_plain_structures(rep: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> None:
    import satexp

    monkeypatch.setattr(adapter, "MODULE", "satexp._no_issue15_here")  # as the fixture made it: the same key
    n = satexp.report(seeds="0:3", gain_seeds="0:2", sets=["t_final=1"], out=rep["out"], runs_dir=rep["runs"])
    assert n["meta"]["reused"] is True
    assert isinstance(n["claims"], list) and isinstance(n["claims"][0]["rows"][0]["stats"]["e_rms"]["mean"], float)
    assert isinstance(n["gain_study"][0]["ratio_lam"], np.ndarray)


@pytest.mark.parametrize("argv, words", [
    (["report", "nosuch"], ["unknown experiment", "nosuch"]),
    (["report", "--seeds", "5:2"], ["--seeds", "empty"]),
    (["report", "pendulum", "--set", "nn.nosuch=1"], ["nosuch"]),
])
def test_bad_report_arguments_one_line(tmp_path: Path, argv: list[str], words: list[str],
                                       capsys: pytest.CaptureFixture[str]) -> None:
    rc = cli.main([*argv, "--out", str(tmp_path / "o"), "--runs-dir", str(tmp_path / "r"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and all(w in err for w in words), err


def test_the_nominal_tuned_gains_are_moved_onto_each_actuator_models_case(tmp_path: Path) -> None:
    """A tuned line is scoped to its case (`case.pend-sat_pd.controller.Kv=...`); run on the m = 0.5 case as it
    is, it would be ignored and the column would repeat the text's gains.  The sweeps of 'tuned on m = 1'
    carry the lines moved onto the model's own case."""
    import json as _json

    from satexp.report import build as b

    store = tmp_path / "verdicts"
    store.mkdir()
    rows = {"act-pend-sat": {"pend-sat_pd": ["case.pend-sat_pd.controller.Kv=[500.0]"],
                             "pend-sat_nn": ["case.pend-sat_nn.controller.Kv=[400.0]"]}}
    for name, ctrl in rows.items():
        (store / f"{name}.json").write_text(_json.dumps({"row": name, "controllers": {
            c: {"overrides": o} for c, o in ctrl.items()}}))
    assert adapter.moved(["case.a.x=1", "t_final=2"], "a", "b") == ["case.b.x=1", "t_final=2"]
    _, defs = b._instruments([], True, tmp_path / "runs", {}, (), store)
    d = {x.key: x for x in defs}["act-tuned-pend-gain-pd"]
    assert "case.pend-gain_pd.controller.Kv=[500.0]" in d.sets and not any("pend-sat_pd" in x for x in d.sets)
