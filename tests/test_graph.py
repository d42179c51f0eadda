"""The loop diagrams (Figs. 3.1, 4.1, 6.2) in every recording, as a Rerun graph.

For every shipped experiment and every case: the recording holds the graph
entities ``/diagram/<case>`` (GraphNodes + GraphEdges) built from the case's
blocks; every signal node is labelled with an entity path that the
recording really holds; the blueprint's first view is that graph.
"""

from __future__ import annotations

import pytest

from satexp.experiments import find_experiments
from satexp.recording.graph import loop_graph, read_graphs
from satexp.recording.read import read_rrd


def _experiments() -> list[str]:
    return sorted(find_experiments())


@pytest.mark.parametrize("experiment", _experiments())
def test_every_recording_holds_the_loop_graph_of_every_case(experiment, tmp_path):
    import satexp

    res = satexp.run(experiment, overrides={"t_final": 0.05}, record=True, runs_dir=tmp_path)
    (rrd,) = res.run_dir.glob("*.rrd")
    graphs = read_graphs(rrd)
    contents = read_rrd(rrd)
    assert set(graphs) == {f"/diagram/{c}" for c in res.cases}
    for case, cr in res.cases.items():
        g = graphs[f"/diagram/{case}"]
        want = loop_graph(case, cr.params)
        assert g["node_ids"] == want.ids and g["labels"] == want.labels
        assert g["edges"] == want.edges
        ids = set(g["node_ids"])
        assert all(a in ids and b in ids for a, b in g["edges"])  # no dangling edge
        # the blocks follow the case: NN on/off, fast loop where the plant has one
        assert ("nn" in want.blocks) == bool(cr.params.nn.on)
        assert ("fast" in want.blocks) == bool(cr.params.nfast)
        assert ("fast_nn" in want.blocks) == bool(cr.params.nfast and cr.params.nnf.on)
        for b in ("reference", "law", "actuator", "plant"):
            assert f"block:{b}" in ids
        # every signal node is labelled with the entity path it is recorded at, and that entity exists
        for nid, path in want.signals.items():
            label = g["labels"][g["node_ids"].index(nid)]
            assert label.endswith("\n" + path)
            assert path in contents.entities, f"{case}: {path} is not in the recording"
    # the blueprint shows the diagrams first, one graph view per case
    first = contents.views[: len(res.cases)]
    assert [v.kind for v in first] == ["Graph"] * len(res.cases)
    assert [v.origin for v in first] == [f"/diagram/{c}" for c in res.cases]


def test_the_actuator_kind_and_law_name_the_blocks():
    from satexp.experiments import load_experiment
    from satexp.runs import make_request

    req = make_request(load_experiment("actuators"))
    labels = {c: dict(zip(loop_graph(c, p).ids, loop_graph(c, p).labels))["block:actuator"]
              for c, p in req.cases.items()}
    assert "dead zone" in labels["pend-deadzone_nn"] and "backlash" in labels["pend-backlash_pd"]
    assert "rate limit" in labels["pend-rate_nn"] and "lock-in-place" in labels["pend-lock_pd"]
    req = make_request(load_experiment("antiwindup"))
    laws = {dict(zip(loop_graph(c, p).ids, loop_graph(c, p).labels))["block:law"] for c, p in req.cases.items()}
    assert any("PID law" in x for x in laws)


def test_a_noisy_case_shows_its_sensor_between_the_plant_and_the_law():
    """With sensor noise on, the law reads y (the sensor block's output), not the plant's x."""
    import satexp

    res = satexp.run("pendulum", cases=["nn"], overrides=["t_final=0.01", "sensor.kind=\"white\"",
                                                          "sensor.sigma_q=0.001"])
    g = loop_graph("nn", res.cases["nn"].params)
    assert "sensor" in g.blocks
    assert ("block:plant", "signal:x:plant-sensor") in g.edges and ("signal:y:sensor-law", "block:law") in g.edges
    assert not any(e[0] == "signal:x:plant-law" for e in g.edges)
    clean = loop_graph("nn", satexp.run("pendulum", cases=["nn"], overrides=["t_final=0.01"]).cases["nn"].params)
    assert "sensor" not in clean.blocks and ("signal:x:plant-law", "block:law") in clean.edges
