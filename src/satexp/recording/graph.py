"""The loop diagram of a case (Figs. 3.1, 4.1, 6.2; the block models of Ch. 5) as a Rerun graph.

Built from the case's blocks -- the tracking law, the actuator kind, the NN
on or off, the fast loop and its estimator where the plant has a fast
subsystem -- never drawn by hand per experiment.  Each block is a node named
as in the text (reference command, PD / tracking law, NN compensator,
actuator (1.1), plant, fast loop, estimator); each signal between two blocks
is a small node on the edge, labelled with the entity path it is recorded at
(``/<case>/<block>/<entity>``, :func:`satexp.recording.blueprint.signal_path`),
because ``rr.GraphEdges`` carries no labels.

The nodes have fixed positions (a left-to-right loop, feedback above, the
NN below, the fast loop underneath): nodes with explicit positions stay
where they are put, the view's force layout does not move them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rerun as rr
import rerun.blueprint as rrb

from ..core.params import Params
from ..core.signals import SignalInfo, catalogue
from . import blueprint as bp

GRAPH_ROOT = "/diagram"
"""Entity root of the loop diagrams: ``/diagram/<case>`` (nodes and edges)."""

BLOCK_COLOR = {
    "reference": (120, 120, 120), "law": (31, 119, 180), "sum": (90, 90, 90), "nn": (214, 39, 40),
    "actuator": (255, 127, 14), "plant": (44, 160, 44), "fast": (148, 103, 189), "estimator": (23, 190, 207),
    "fast_nn": (231, 41, 138), "sensor": (188, 189, 34),
}
SIGNAL_COLOR = (60, 60, 60)
BLOCK_RADIUS, SIGNAL_RADIUS = 14.0, 4.0

# equation numbers of the NN compensator and its tuning law, by chapter (plant)
_NN_EQ = {"pendulum": ("(3.11)", "(3.18)"), "twolink": ("(4.10)", "(4.15)"),
          "flexible": ("(6.19)", "(6.23)"), "flexible_arm": ("(6.19)", "(6.23)")}
_PLANT = {"pendulum": "plant\ngeneralized pendulum (3.30)",
          "twolink": "plant\ntwo-link arm (4.1), disturbance (4.27)",
          "flexible": "plant: flexible link\nslow (6.6) + fast (6.7)",
          "flexible_arm": "plant: flexible link\ncoupled arm (6.45)"}
_ACT = {"saturation": "saturation", "deadzone": "dead zone (Sec. 3.4)", "backlash": "backlash (Sec. 3.4)",
        "rate_limit": "rate limit (Sec. 1.1)", "lock_in_place": "lock-in-place (Sec. 7.2)"}


@dataclass
class LoopGraph:
    """Nodes and edges of one case's diagram.

    Attributes
    ----------
    case : str
    ids, labels : list of str
        Node ids (``block:<name>`` or ``signal:<name>:<from>-<to>``) and their labels.
    positions : list of (float, float)
    colors : list of (int, int, int)
    radii : list of float
    edges : list of (str, str)
        Directed: block -> signal node -> block.
    blocks : list of str
        The block names present (reference, law, sum, nn, actuator, plant, fast, estimator, fast_nn,
        sensor).
    signals : dict of str to str
        Signal node id -> the entity path it is labelled with.
    """

    case: str
    ids: list[str] = field(default_factory=list)
    labels: list[str] = field(default_factory=list)
    positions: list[tuple[float, float]] = field(default_factory=list)
    colors: list[tuple[int, int, int]] = field(default_factory=list)
    radii: list[float] = field(default_factory=list)
    edges: list[tuple[str, str]] = field(default_factory=list)
    blocks: list[str] = field(default_factory=list)
    signals: dict[str, str] = field(default_factory=dict)

    def _node(self, nid: str, label: str, pos: tuple[float, float], color: tuple[int, int, int],
              radius: float) -> None:
        self.ids.append(nid)
        self.labels.append(label)
        self.positions.append(pos)
        self.colors.append(color)
        self.radii.append(radius)

    def block(self, name: str, label: str, pos: tuple[float, float]) -> None:
        """Add a block node."""
        self.blocks.append(name)
        self._node(f"block:{name}", label, pos, BLOCK_COLOR[name], BLOCK_RADIUS)

    def wire(self, src: str, dst: str, info: SignalInfo, offset: tuple[float, float] = (0.0, 0.0)) -> None:
        """A signal from block ``src`` to block ``dst``: a labelled node half-way (plus ``offset``)."""
        a = self.positions[self.ids.index(f"block:{src}")]
        b = self.positions[self.ids.index(f"block:{dst}")]
        pos = ((a[0] + b[0]) / 2 + offset[0], (a[1] + b[1]) / 2 + offset[1])
        nid = f"signal:{info.name}:{src}-{dst}"
        path = bp.signal_path(self.case, info)
        self._node(nid, f"{info.name}\n{path}", pos, SIGNAL_COLOR, SIGNAL_RADIUS)
        self.signals[nid] = path
        self.edges += [(f"block:{src}", nid), (nid, f"block:{dst}")]


_LAW_EQ = {"pendulum": ("(3.9)", "(3.4)"), "twolink": ("(4.7)", "(4.3)"),
           "flexible": ("(6.16)", "(6.13)"), "flexible_arm": ("(6.16)", "(6.13)")}


def _law_label(p: Params) -> str:
    c = p.controller
    w_eq, r_eq = _LAW_EQ.get(p.plant, ("", ""))
    if c.open_loop:
        return "open loop\nu = inverse dynamics along x_d"
    if c.law == "brunovsky":
        return f"PD tracking law {w_eq}\nr = K^T e {r_eq}"
    if c.law == "lagrange":
        return f"tracking law {w_eq}\nr = e' + Lambda e {r_eq}"
    return f"PID law (Sec. 1.2)\nanti-windup: {c.antiwindup}"


def loop_graph(case: str, p: Params) -> LoopGraph:
    """The diagram of one case, from its blocks.

    Parameters
    ----------
    case : str
    p : Params
        The resolved parameters of the case.

    Returns
    -------
    LoopGraph
    """
    sig = {s.name: s for s in catalogue(p)}
    g = LoopGraph(case)
    nn_eq, tune_eq = _NN_EQ.get(p.plant, ("", ""))
    a = p.actuator
    X = 430.0  # spacing of the main chain
    g.block("reference", f"reference command\nx_d: {p.reference.kind} (3.2)", (0.0, 0.0))
    g.block("law", _law_label(p), (X, 0.0))
    if p.nn.on:
        g.block("sum", "sum\nu = w - NN " + nn_eq, (2 * X, 0.0))
        g.block("nn", f"NN compensator {nn_eq}\nL = {p.nn.n_hidden}, tuned by {tune_eq}", (1.5 * X, 240.0))
    g.block("actuator", f"actuator (1.1)\n{_ACT.get(a.kind, a.kind)} [{a.tau_min:g}, {a.tau_max:g}]",
            (3 * X, 0.0))
    g.block("plant", _PLANT.get(p.plant, f"plant\n{p.plant}"), (4 * X, 0.0))
    g.wire("reference", "law", sig["xd"], offset=(0.0, -60.0))
    if p.sensor.kind != "none":  # issue 15 item 4: the controller side reads y = x + n (docs/fidelity.md 9)
        sn = p.sensor
        what = f"sigma_q {sn.sigma_q:g}, sigma_qdot {sn.sigma_qdot:g}" + (
            f", sigma_fast {sn.sigma_fast:g}" if p.nfast or p.plant == "flexible_arm" else "") + (
            f", f_c {sn.fc:g} Hz" if sn.kind == "bandlimited" else "")
        g.block("sensor", f"sensor: y = x + n\n{sn.kind} noise ({what})", (2.5 * X, -420.0))
        g.wire("plant", "sensor", sig["x"], offset=(0.0, -40.0))
        g.wire("sensor", "law", sig["y"], offset=(0.0, -40.0))
    else:
        g.wire("plant", "law", sig["x"], offset=(0.0, -200.0))
    if p.nn.on:
        g.wire("law", "sum", sig["w"], offset=(0.0, -60.0))
        g.wire("law", "nn", sig["e"], offset=(-110.0, 0.0))
        g.wire("law", "nn", sig["r"], offset=(60.0, 30.0))
        g.wire("nn", "sum", sig["nn_out"], offset=(60.0, 0.0))
        g.wire("sum", "actuator", sig["u"], offset=(0.0, -60.0))
    else:
        g.wire("law", "actuator", sig["u"], offset=(0.0, -60.0))
    g.wire("actuator", "plant", sig["tau"], offset=(0.0, -60.0))
    if p.nfast:
        f = p.fast
        est = "estimator zeta_hat\n" + ("(6.31)-(6.32)" if f.estimator == "stable" else "(Appendix A)")
        g.block("fast", "fast loop (6.30)\nu_F = -K_F zeta - NN_F - v_F" + ("" if f.on else "\n(off: u_F = 0)"),
                (4 * X, 480.0))
        g.block("estimator", est, (2.6 * X, 480.0))
        g.wire("plant", "fast", sig["zeta"], offset=(90.0, 0.0))
        g.wire("estimator", "fast", sig["zeta_hat"], offset=(0.0, -70.0))
        g.wire("fast", "estimator", sig["u_F"], offset=(0.0, 70.0))
        g.wire("fast", "actuator", sig["u_F"], offset=(-90.0, 40.0))
        g.wire("actuator", "plant", sig["tau_F"], offset=(0.0, 90.0))
        if p.nnf.on:
            g.block("fast_nn", f"NN_F (6.30)\nL = {p.nnf.n_hidden}, tuned by (6.35)", (3.3 * X, 700.0))
            g.wire("estimator", "fast_nn", sig["zeta_tilde"], offset=(-60.0, 0.0))
            g.wire("fast_nn", "fast", sig["nnf_out"], offset=(60.0, 0.0))
    return g


def graph_path(case: str) -> str:
    """Entity path of a case's diagram: ``/diagram/<case>``."""
    return f"{GRAPH_ROOT}/{case}"


def send_graph(rec: rr.RecordingStream, case: str, p: Params) -> LoopGraph:
    """Log the diagram of one case (static ``GraphNodes`` + ``GraphEdges`` at :func:`graph_path`)."""
    g = loop_graph(case, p)
    path = graph_path(case)
    rec.log(path, rr.GraphNodes(g.ids, labels=g.labels, positions=g.positions, colors=g.colors, radii=g.radii,
                                show_labels=True), rr.GraphEdges(g.edges, graph_type="directed"), static=True)
    return g


def graph_bounds(fast: bool) -> tuple[tuple[float, float], tuple[float, float]]:
    """The (x, y) ranges the nodes of :func:`loop_graph` occupy, labels included, for the view's bounds."""
    return (-170.0, 1890.0), (-250.0, 780.0 if fast else 330.0)


def graph_view(case: str, fast: bool = False) -> rrb.GraphView:
    """A GraphView of one case's diagram, framed on its nodes.

    Nodes with explicit positions are not moved by the view's force layout,
    so the view needs no force settings (each would cost a blueprint chunk).
    """
    (x0, x1), (y0, y1) = graph_bounds(fast)
    return rrb.GraphView(origin=graph_path(case), name=f"Loop: {case}",
                         visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1]))


def diagrams_tab(cases: Mapping[str, bp.CaseLayout]) -> rrb.Container:
    """The tab of every case's loop diagram, first in the blueprint: stacked up to three cases, else a grid."""
    views = [graph_view(c, any(s.name == "zeta" for s in lay.signals)) for c, lay in cases.items()]
    if len(views) <= 3:
        return rrb.Vertical(*views, name="Loop diagrams")
    return rrb.Grid(*views, grid_columns=2 if len(views) <= 8 else 3, name="Loop diagrams")


def read_graphs(path: str | Path) -> dict[str, dict[str, list[Any]]]:
    """The loop diagrams of a ``.rrd``: entity path -> ``node_ids``, ``labels``, ``edges`` (pairs).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
    """
    from rerun.chunk import RrdReader

    reader = RrdReader(Path(path))
    out: dict[str, dict[str, list[Any]]] = {}
    for chunk in reader.stream(store=reader.recordings()[0]):
        ep = chunk.entity_path
        if not ep.startswith(GRAPH_ROOT + "/"):
            continue
        batch = chunk.to_record_batch()
        d = out.setdefault(ep, {"node_ids": [], "labels": [], "edges": []})
        for col, key in (("GraphNodes:node_ids", "node_ids"), ("GraphNodes:labels", "labels")):
            if col in batch.schema.names:
                d[key] = list(batch.column(col)[batch.num_rows - 1].as_py())
        if "GraphEdges:edges" in batch.schema.names:
            d["edges"] = [(e["first"], e["second"]) for e in batch.column("GraphEdges:edges")[batch.num_rows - 1].as_py()]
    return out
