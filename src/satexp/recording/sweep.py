"""The sweep's summary recording, ``<sweep-id>/<sweep-id>.rrd`` (rerun-sdk, imported here only).

Entities, with the address helpers of :mod:`satexp.recording.blueprint`
(one "case" per grid point and case, ``/g<grid>-<case>``):

* ``/g<grid>-<case>/metrics/<metric>``: one scalar per seed, on the ``seed`` timeline;
* ``/g<grid>-<case>/tracking/e1_envelope/{min,median,max}``: the tracking error's
  envelope over the seeds, on the ``time`` timeline.

The data come from :mod:`satexp.runs.report` (the registry and the traces);
this module only writes them, with a blueprint: one tab of metric
distributions and one of envelopes, one view per grid point and case.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from .blueprint import case_path

ENVELOPE = ("min", "median", "max")


def point_case(grid_point: int, case: str) -> str:
    """The recording's name of one grid point and case: ``g<grid>-<case>`` (the traces' key)."""
    return f"g{grid_point:03d}-{case}"


def metric_path(grid_point: int, case: str, metric: str) -> str:
    """Entity of a metric's values over the seeds."""
    return f"{case_path(point_case(grid_point, case))}/metrics/{metric}"


def envelope_path(key: str, which: str) -> str:
    """Entity of one envelope line (``which`` in :data:`ENVELOPE`) of ``key = g<grid>-<case>``."""
    return f"{case_path(key)}/tracking/e1_envelope/{which}"


def sweep_blueprint(keys: Sequence[str], with_envelope: Sequence[str]) -> object:
    """Two tabs: the metric distributions over the seeds, and the e1 envelopes over time."""
    import rerun.blueprint as rrb

    metrics = [rrb.TimeSeriesView(origin=f"{case_path(k)}/metrics", name=f"{k}: metrics over seeds") for k in keys]
    envs = [rrb.TimeSeriesView(origin=f"{case_path(k)}/tracking/e1_envelope", name=f"{k}: e1 envelope")
            for k in with_envelope]
    tabs = [rrb.Grid(*metrics, name="Metrics over the seeds")] if metrics else []
    if envs:
        tabs.append(rrb.Grid(*envs, name="e1 envelope"))
    return rrb.Blueprint(rrb.Tabs(*tabs) if tabs else rrb.Grid(), auto_views=False)


def write_sweep_rrd(path: Path, sweep_id: str, metrics: Mapping[tuple[int, str, str], tuple[list[int], list[float]]],
                    envelopes: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> Path:
    """Write the summary recording atomically (temporary name, then rename).

    Parameters
    ----------
    path : Path
        ``<runs>/<sweep-id>/<sweep-id>.rrd``.
    sweep_id : str
        The recording id.
    metrics : mapping of (grid point, case, metric) to (seeds, values)
    envelopes : mapping of ``g<grid>-<case>`` to (t, array (3, n): min, median, max)

    Returns
    -------
    Path
    """
    import rerun as rr

    tmp = path.with_name(f".{path.name}.tmp")
    rec = rr.RecordingStream("satexp-sweep", recording_id=sweep_id)
    rec.save(str(tmp))
    keys = sorted({point_case(g, c) for g, c, _ in metrics})
    rec.send_blueprint(sweep_blueprint(keys, sorted(envelopes)))  # type: ignore[arg-type]
    for (g, case, metric), (s, vals) in sorted(metrics.items()):
        order = np.argsort(s)
        rr.send_columns(metric_path(g, case, metric), indexes=[rr.TimeColumn("seed", sequence=np.asarray(s)[order])],
                        columns=rr.Scalars.columns(scalars=np.asarray(vals)[order]), recording=rec)
    for key, (t, env) in sorted(envelopes.items()):
        for i, name in enumerate(ENVELOPE):
            rr.send_columns(envelope_path(key, name), indexes=[rr.TimeColumn("time", duration=t)],
                            columns=rr.Scalars.columns(scalars=env[i]), recording=rec)
    rec.flush()
    rec.disconnect()
    os.replace(tmp, path)
    return path
