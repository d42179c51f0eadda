"""Entity layout and default Rerun blueprint of a satexp recording.

Layout (shared with :mod:`satexp.recording.record` and :mod:`satexp.recording.read`)
-----------------------------------------------------------------------------------
One entity per signal, ``/<case>/<block>/<entity>`` (the catalogue's address:
``/nn/tracking/e``, ``/pd/actuator/tau``, ``/nn/nn/weights``), holding Rerun's
own :class:`rerun.Scalars` on the ``sim_time`` timeline, sent column-wise.  A
vector signal is one entity whose rows are batches of its components; its
static :class:`rerun.SeriesLines` names them ``"<case>: <label> [<unit>]"``
and gives each a colour.  So the viewer's own heuristics, legends and "add to
new view" work without our blueprint, and any Rerun tool can read the file
knowing only the entity paths.  A comparison of several runs
(:func:`satexp.recording.record.record_comparison`) puts each run under a
label: ``/<label>/<case>/<block>/<entity>``.

Blueprint
---------
* tab **<experiment>: figures**: one time-series view per
  :class:`~satexp.experiments.figures.Figure`, titled with the figure title, overlaying
  every case it names (legend ``"<case>: <label> [unit]"``), desired
  trajectories in black/grey, the actuator limits as grey lines where asked;
  the run summary (markdown) beside them;
* one tab **Signals: <case>** per case: every signal of the case in one plot
  (toggle series in the legend) and, where the NN is on, its weights (norm
  and every weight in one plot).
"""

from __future__ import annotations

import colorsys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ..core.signals import SignalInfo
from ..experiments.figures import Figure

TIMELINE = "sim_time"
"""Name of the (duration) timeline every signal is logged on: simulated time."""

SUMMARY_PATH = "/summary"
"""Entity of the markdown run summary."""

LIMIT_NAMES = ("tau_max", "tau_min")
"""Series of the constant actuator-limit entity ``/<case>/actuator/limits``."""

AGGREGATION = rr.components.AggregationPolicy.MinMax
"""Zoomed out, draw each pixel column's min and max (the default, Average,
shaves peaks such as e2(0) = -1 and hides fast oscillations)."""

SIGNAL_WIDTH = 1.5
LIMIT_WIDTH = 1.0
LIMIT_COLOR = (150, 150, 150)
REFERENCE_COLORS = ((20, 20, 20), (120, 120, 120), (70, 70, 70), (170, 170, 170))

# One colour family per case, disjoint in hue, so that overlaid cases never
# share a colour: warm (first case, typically "pd"), blue ("nn"), green,
# purple; further cases get generated hue families.
_FAMILIES: tuple[tuple[tuple[int, int, int], ...], ...] = (
    ((214, 39, 40), (255, 127, 14), (140, 86, 75), (255, 152, 150)),
    ((31, 119, 180), (23, 190, 207), (57, 59, 121), (107, 174, 214)),
    ((44, 160, 44), (188, 189, 34), (0, 109, 44), (152, 223, 138)),
    ((148, 103, 189), (231, 41, 138), (106, 61, 154), (197, 176, 213)),
)
_FAMILY_HUES = (0.0, 0.58, 0.33, 0.78, 0.12, 0.48, 0.9, 0.2)


class BlueprintError(ValueError):
    """A figure that cannot be drawn from the run (unknown case or signal)."""


@dataclass(frozen=True)
class CaseLayout:
    """What the blueprint needs to know about one case.

    Attributes
    ----------
    name : str
        Case name (first entity-path part).
    signals : sequence of SignalInfo
        The signals recorded for the case (catalogue order).
    limits : tuple of float
        ``(tau_max, tau_min)`` of the actuator.
    nn_blocks : tuple of str
        Blocks whose NN is on (``"nn"``, ``"fast_nn"``): their weights get a view.
    """

    name: str
    signals: Sequence[SignalInfo]
    limits: tuple[float, float]
    nn_blocks: tuple[str, ...] = ()

    def signal(self, name: str) -> SignalInfo:
        """The :class:`SignalInfo` called ``name``; :class:`BlueprintError` if absent."""
        for s in self.signals:
            if s.name == name:
                return s
        known = ", ".join(s.name for s in self.signals)
        raise BlueprintError(f"case {self.name!r} has no signal {name!r} (known: {known})")


# ---------------------------------------------------------------- addresses
def case_path(case: str) -> str:
    """Entity path under which every signal of a case lives: ``/<case>``."""
    return f"/{case}"


def signal_path(case: str, info: SignalInfo) -> str:
    """Entity path of a signal: ``/<case>/<block>/<entity>``."""
    return f"/{case}/{info.block}/{info.entity}"


def limits_path(case: str) -> str:
    """Entity path of the constant actuator limits of a case."""
    return f"/{case}/actuator/limits"


def component_units(info: SignalInfo) -> list[str]:
    """Unit of each component of a signal.

    A unit such as ``"rad, rad/s"`` lists the units of consecutive equal groups
    of components (positions, then velocities): ``x1, x2`` -> rad, rad/s for
    one joint, ``x1, x2, x1_dot, x2_dot`` -> rad, rad, rad/s, rad/s for two.

    Parameters
    ----------
    info : SignalInfo

    Returns
    -------
    list of str
        One unit per component (``"1"`` for dimensionless).
    """
    parts = [u.strip() for u in info.unit.split(",")]
    if len(parts) == 1 or info.width % len(parts) != 0:
        return [info.unit] * info.width
    group = info.width // len(parts)
    return [parts[i // group] for i in range(info.width)]


def series_names(case: str, info: SignalInfo) -> list[str]:
    """Legend names of a signal's components: ``"<case>: <label> [<unit>]"``."""
    out = []
    for label, unit in zip(info.labels, component_units(info)):
        suffix = "" if unit in ("", "1") else f" [{unit}]"
        out.append(f"{case}: {label}{suffix}")
    return out


def limit_series_names(limits: tuple[float, float]) -> list[str]:
    """Legend names of the limit lines, e.g. ``"tau_max = +5 N·m"``."""
    return [f"{n} = {v:+g} N·m" for n, v in zip(LIMIT_NAMES, limits)]


# ---------------------------------------------------------------- colours
def rgb_array(colors: Sequence[tuple[int, int, int]]) -> np.ndarray:
    """Colours as an ``(n, 3)`` uint8 array (unambiguous for Rerun, even for n = 3)."""
    return np.asarray(colors, dtype=np.uint8).reshape(-1, 3)


def _rgb(c: tuple[float, float, float]) -> tuple[int, int, int]:
    return int(255 * c[0]), int(255 * c[1]), int(255 * c[2])


def series_colors(case_index: int, count: int, start: int = 0) -> list[tuple[int, int, int]]:
    """Colours ``start .. start+count-1`` of the colour family of a case.

    Parameters
    ----------
    case_index : int
        Position of the case in the run (0 = first case).
    count : int
        Number of colours wanted.
    start : int
        Index of the first one within the family.

    Returns
    -------
    list of (r, g, b)
    """
    total = start + count
    fam = _FAMILIES[case_index] if case_index < len(_FAMILIES) else ()
    if total <= len(fam):
        return list(fam[start:total])
    hue = _FAMILY_HUES[case_index % len(_FAMILY_HUES)]
    out = []
    for k in range(start, total):
        frac = k / max(total - 1, 1)
        h = (hue + 0.16 * (frac - 0.5)) % 1.0
        light = 0.32 + 0.3 * ((k * 0.618) % 1.0)
        out.append(_rgb(colorsys.hls_to_rgb(h, light, 0.75)))
    return out


# ---------------------------------------------------------------- views
def series_visualizer(
    case: str,
    info: SignalInfo,
    colors: Sequence[tuple[int, int, int]],
    visible: Sequence[bool] | None = None,
) -> rrb.Visualizer:
    """The line visualizer override of one signal entity in one view.

    Sets the legend names, colours and widths of the signal's components
    (and which are drawn) for the view it is used in; the data are the
    entity's own :class:`rerun.Scalars`.

    Parameters
    ----------
    case : str
    info : SignalInfo
    colors : sequence of (r, g, b)
        One per component.
    visible : sequence of bool, optional
        Which components to draw (all if omitted).

    Returns
    -------
    rerun.blueprint.Visualizer
    """
    lines = rr.SeriesLines.from_fields(
        names=series_names(case, info),
        colors=rgb_array(colors),
        widths=[SIGNAL_WIDTH] * info.width,
        visible_series=None if visible is None else list(visible),
        aggregation_policy=AGGREGATION,
    )
    return lines.visualizer()


def default_colors(case_index: int, info: SignalInfo) -> list[tuple[int, int, int]]:
    """Colours a signal is recorded with (its entity's own ``SeriesLines``).

    Desired trajectories black/grey, an NN weight norm black, the weights
    spread over the hue circle (neighbours differ), anything else the first
    colours of the case's family.  A view overrides them only where it must.
    """
    if info.block == "reference":
        return [REFERENCE_COLORS[k % len(REFERENCE_COLORS)] for k in range(info.width)]
    if info.entity == "weight_norm":
        return [(0, 0, 0)] * info.width
    if info.entity == "weights":
        return [_rgb(colorsys.hls_to_rgb(0.8 * k / max(info.width - 1, 1), 0.45, 0.8)) for k in range(info.width)]
    return series_colors(case_index, info.width)


def validate_figures(figures: Sequence[Figure], cases: Mapping[str, CaseLayout]) -> None:
    """Check that every figure can be drawn from the cases (cheap; builds nothing).

    Raises
    ------
    BlueprintError
        A figure names no case or signal, an unknown case or signal, or a
        component a signal does not have.
    """
    for fig in figures:
        if not fig.cases:
            raise BlueprintError(f"figure {fig.id} names no case")
        if not fig.signals:
            raise BlueprintError(f"figure {fig.id} names no signal")
        for case in fig.cases:
            if case not in cases:
                raise BlueprintError(f"figure {fig.id} names case {case!r}; the run has {', '.join(cases)}")
            for sname in fig.signals:
                info = cases[case].signal(sname)
                bad = [k for k in fig.components if not 0 <= k < info.width]
                if bad:
                    raise BlueprintError(
                        f"figure {fig.id}: signal {sname!r} has {info.width} components, asked for {bad}"
                    )


def figure_view(fig: Figure, cases: Mapping[str, CaseLayout], order: Sequence[str]) -> rrb.TimeSeriesView:
    """The time-series view of one figure.

    Parameters
    ----------
    fig : Figure
    cases : mapping of str to CaseLayout
        Every case of the run.
    order : sequence of str
        Case names in run order (fixes each case's colour family).

    Returns
    -------
    rerun.blueprint.TimeSeriesView

    Raises
    ------
    BlueprintError
        If the figure names a case or signal the run does not have.
    """
    if not fig.cases:
        raise BlueprintError(f"figure {fig.id} names no case")
    if not fig.signals:
        raise BlueprintError(f"figure {fig.id} names no signal")
    contents: list[str] = []
    overrides: dict[Any, list[rrb.Visualizer]] = {}
    shown_limits: list[tuple[float, float]] = []
    for case in fig.cases:
        if case not in cases:
            raise BlueprintError(f"figure {fig.id} names case {case!r}; the run has {', '.join(order)}")
        layout = cases[case]
        ci = list(order).index(case)
        next_color = 0
        n_ref = 0
        for sname in fig.signals:
            info = layout.signal(sname)
            comps = list(fig.components) if fig.components else list(range(info.width))
            bad = [k for k in comps if not 0 <= k < info.width]
            if bad:
                raise BlueprintError(
                    f"figure {fig.id}: signal {sname!r} has {info.width} components, asked for {bad}"
                )
            visible = [k in comps for k in range(info.width)]
            if info.block == "reference":
                colors = [REFERENCE_COLORS[(n_ref + k) % len(REFERENCE_COLORS)] for k in range(info.width)]
                n_ref += info.width
            else:
                colors = series_colors(ci, info.width, start=next_color)
                next_color += info.width
            path = signal_path(case, info)
            if path not in contents:
                contents.append(path)
            if not all(visible) or colors != default_colors(ci, info):  # else: the entity's own
                overrides.setdefault(path, []).append(
                    series_visualizer(case, info, colors, None if all(visible) else visible)
                )
        if fig.limits and layout.limits not in shown_limits:
            shown_limits.append(layout.limits)
            contents.append(limits_path(case))
    return rrb.TimeSeriesView(
        name=fig.title,
        origin="/",
        contents=contents,
        overrides=overrides,
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=True),
        axis_x=rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal),
    )


def case_view(case: str) -> rrb.TimeSeriesView:
    """Every signal of a case in one plot (the entities' own names and colours)."""
    return rrb.TimeSeriesView(
        name=f"{case}: every signal (click a legend entry to show/hide it)",
        origin=case_path(case),
        contents="$origin/**",
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=True),
        axis_x=rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal),
    )


def weights_view(case: str, case_index: int, layout: CaseLayout, block: str) -> rrb.TimeSeriesView | None:
    """The NN weights of one NN block: the norm and every second-layer weight, one plot."""
    infos = [s for s in layout.signals if s.block == block and s.entity in ("weight_norm", "weights")]
    if not infos:
        return None
    contents = [signal_path(case, info) for info in infos]  # drawn in their own colours
    width = sum(i.width for i in infos)
    label = "NN_F" if block == "fast_nn" else "NN"
    return rrb.TimeSeriesView(
        name=f"{case}: {label} weights, norm ||W||_F and each weight W",
        origin="/",
        contents=contents,
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop, visible=width <= 24),
        axis_x=rrb.TimeAxis(link=rrb.components.LinkAxis.LinkToGlobal),
    )


def _grid_columns(n: int) -> int:
    """At most three figures side by side, so titles of ~90 characters stay readable."""
    if n <= 3:
        return max(n, 1)
    if n == 4:
        return 2
    return 3


def _rows(views: Sequence[rrb.View], name: str) -> rrb.Container:
    """Views in balanced rows (3 + 2 rather than a grid with a hole)."""
    n = len(views)
    cols = _grid_columns(n)
    nrows = -(-n // cols)
    sizes = [n // nrows + (1 if i < n % nrows else 0) for i in range(nrows)]
    rows: list[rrb.Container | rrb.View] = []
    k = 0
    for size in sizes:
        part = list(views[k:k + size])
        k += size
        rows.append(part[0] if len(part) == 1 else rrb.Horizontal(*part))
    return rrb.Vertical(*rows, name=name)


def build_blueprint(
    experiment: str,
    cases: Mapping[str, CaseLayout],
    figures: Sequence[Figure],
    active_tab: int = 0,
    first: rrb.Container | None = None,
) -> rrb.Blueprint:
    """The default blueprint of a run of ``experiment``.

    Parameters
    ----------
    experiment : str
        Experiment name (names the figures tab).
    cases : mapping of str to CaseLayout
        Every case of the run, in run order.
    figures : sequence of Figure
        The experiment's figures; one view each.
    active_tab : int
        Tab shown first (0: the loop diagrams; 1: the figures; 2 + i: the signals of case i).
    first : rerun.blueprint.Container, optional
        The tab placed before the figures: the loop diagrams of :func:`satexp.recording.graph.diagrams_tab`
        (built by the caller, so this module does not depend on the graph's).

    Returns
    -------
    rerun.blueprint.Blueprint

    Raises
    ------
    BlueprintError
        If a figure names a case or signal the run does not have.
    """
    order = list(cases)
    validate_figures(figures, cases)
    fig_views = [figure_view(f, cases, order) for f in figures]
    summary = rrb.TextDocumentView(origin=SUMMARY_PATH, contents="$origin", name="Run summary")
    if fig_views:
        main: rrb.Container = rrb.Horizontal(
            _rows(fig_views, "Figures"), summary, column_shares=[5.0, 1.1], name=f"{experiment}: figures"
        )
    else:
        main = rrb.Horizontal(summary, name=f"{experiment}: summary")
    tabs: list[rrb.Container | rrb.View] = ([first] if first is not None else []) + [main]
    for ci, (case, layout) in enumerate(cases.items()):
        views: list[rrb.View] = [case_view(case)]
        for block in layout.nn_blocks:
            v = weights_view(case, ci, layout, block)
            if v is not None:
                views.append(v)
        tabs.append(rrb.Vertical(*views, name=f"Signals: {case}"))
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=active_tab),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
        auto_views=False,
        auto_layout=False,
    )
