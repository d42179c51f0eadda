"""Read a satexp ``.rrd`` back: signals, series names, properties, blueprint views.

Uses Rerun's public chunk reader, :class:`rerun.chunk.RrdReader` of
rerun-sdk 0.41, and knows nothing of the layout beyond the entity paths:
every entity with :class:`rerun.Scalars` (``Scalars:scalars``) on the
``sim_time`` timeline is one :class:`EntityData`, keyed by its path
``/<case>/<block>/<entity>`` (or ``/<label>/<case>/...`` in a comparison),
with the series names of its static :class:`rerun.SeriesLines`.  The catalogue
name of each signal comes from the ``layout`` recording property.  Used by the
tests and by ``satexp show``.

Example
-------
>>> rrd = read_rrd(Path("runs/<run>/<run>.rrd"))       # doctest: +SKIP
>>> e = rrd.entities["/nn/tracking/e"]                 # doctest: +SKIP
>>> e.t, e.values.shape, e.names                       # doctest: +SKIP
>>> rrd.signals("nn")["tau"].values                    # doctest: +SKIP
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa  # type: ignore[import-untyped]
from rerun.chunk import RrdReader

from .blueprint import SUMMARY_PATH, TIMELINE

_SCALARS = "Scalars:scalars"
_NAMES = "SeriesLines:names"
_TEXT = "TextDocument:text"
_PROPS = "/__properties"


class RrdReadError(ValueError):
    """The file is missing, not an ``.rrd``, or not laid out as satexp writes it."""


@dataclass
class EntityData:
    """One scalar entity read back.

    Attributes
    ----------
    path : str
        Entity path, e.g. ``"/nn/tracking/e"`` or ``"/nn/actuator/limits"``.
    t_ns : ndarray of int64, shape (n,)
        ``sim_time`` values [ns].
    values : ndarray of float64, shape (n, width)
        The scalars, one row per sample.
    names : list of str
        Series names of the entity's ``SeriesLines`` (``"nn: e1 [rad]"``); empty if none.
    timelines : list of str
        Timelines the data is on.
    signal : str
        Catalogue name of the signal (``"nn_out"`` for ``/nn/nn/output``); empty if unknown.
    labels : list of str
        Component labels of the catalogue (``["e1", "e2"]``); empty if unknown.
    """

    path: str
    t_ns: np.ndarray
    values: np.ndarray
    names: list[str] = field(default_factory=list)
    timelines: list[str] = field(default_factory=list)
    signal: str = ""
    labels: list[str] = field(default_factory=list)

    @property
    def t(self) -> np.ndarray:
        """Sample times [s] (``t_ns * 1e-9``)."""
        return self.t_ns.astype(np.float64) * 1e-9

    @property
    def width(self) -> int:
        """Number of series."""
        return int(self.values.shape[1])

    def column(self, k: int) -> np.ndarray:
        """Series ``k`` as a 1-D array."""
        return self.values[:, k]


@dataclass
class ViewInfo:
    """One view of the blueprint."""

    name: str
    kind: str
    origin: str
    contents: list[str]


@dataclass
class RrdContents:
    """Everything :func:`read_rrd` returns.

    Attributes
    ----------
    application_id, recording_id : str
    recording_name : str
    entities : dict of str to EntityData
        Every entity with scalars, by path.
    properties : dict of str to dict
        Recording properties: group name -> field -> value.
    texts : dict of str to str
        Text documents by path (``"/summary"``).
    views : list of ViewInfo
        Views of the (first) blueprint in the file.
    """

    application_id: str
    recording_id: str
    recording_name: str = ""
    entities: dict[str, EntityData] = field(default_factory=dict)
    properties: dict[str, dict[str, Any]] = field(default_factory=dict)
    texts: dict[str, str] = field(default_factory=dict)
    views: list[ViewInfo] = field(default_factory=list)

    @property
    def view_titles(self) -> list[str]:
        """Names of the blueprint's views."""
        return [v.name for v in self.views]

    @property
    def summary(self) -> str:
        """The markdown summary panel (empty if absent)."""
        return self.texts.get(SUMMARY_PATH, "")

    def cases(self) -> list[str]:
        """Case names (every path part before ``<block>/<entity>``), in path order."""
        seen: list[str] = []
        for p in self.entities:
            c = "/".join(p.strip("/").split("/")[:-2])
            if c and c not in seen:
                seen.append(c)
        return seen

    def layout(self, case: str) -> dict[str, dict[str, Any]]:
        """Signal name -> address, labels, unit of a case (property ``case.<case>``, ``layout``)."""
        return _layout(self.properties.get(f"case.{case}", {}))

    def params(self, case: str) -> dict[str, Any]:
        """The resolved parameters of a case (property ``case.<case>``, ``params``), as a dict."""
        v = self.properties.get(f"case.{case}", {}).get("params")
        try:
            return dict(json.loads(v)) if isinstance(v, str) else {}
        except (ValueError, TypeError):
            return {}

    def signals(self, case: str) -> dict[str, EntityData]:
        """Every signal of a case by catalogue name (``"e"``, ``"nn_out"``, ...)."""
        return {e.signal: e for e in self.entities.values()
                if e.signal and e.path.startswith(f"/{case}/")}

    def signal(self, case: str, block: str, entity: str) -> EntityData:
        """Entity ``/<case>/<block>/<entity>``; :class:`RrdReadError` if absent."""
        path = f"/{case}/{block}/{entity}"
        try:
            return self.entities[path]
        except KeyError:
            raise RrdReadError(f"recording has no entity {path}") from None


def _layout(group: dict[str, Any]) -> dict[str, dict[str, Any]]:
    v = group.get("layout")
    try:
        d = json.loads(v) if isinstance(v, str) else {}
    except (ValueError, TypeError):
        return {}
    return {str(k): dict(x) for k, x in d.items() if isinstance(x, dict)}


def _unwrap(v: Any) -> Any:
    if isinstance(v, list) and len(v) == 1:
        return v[0]
    return v


def _last_list(col: pa.Array) -> list[Any] | None:
    """Last non-null list of a list column (static data: last write wins)."""
    for i in range(len(col) - 1, -1, -1):
        if col[i].is_valid:
            return col[i].as_py()
    return None


def _list_values(col: pa.Array, path: str) -> np.ndarray:
    """A ``list<double>`` column with equal-length rows as an (n, w) array."""
    if isinstance(col, pa.ChunkedArray):
        col = col.combine_chunks()
    n = len(col)
    if col.null_count:
        raise RrdReadError(f"{path}: {col.null_count} empty scalar rows")
    flat = col.flatten().to_numpy(zero_copy_only=False)
    offsets = col.offsets.to_numpy()
    lens = np.diff(offsets)
    if n and not np.all(lens == lens[0]):
        raise RrdReadError(f"{path}: rows of different widths")
    w = int(lens[0]) if n else 0
    return np.asarray(flat, dtype=np.float64).reshape(n, w)


def _read_static(out: RrdContents, ep: str, batch: pa.RecordBatch, names: dict[str, list[str]]) -> None:
    """Properties, recording name, series names and text documents (static chunks)."""
    cols = batch.schema.names
    if ep == _PROPS:
        if "RecordingInfo:name" in cols:
            v = _last_list(batch.column("RecordingInfo:name"))
            if v:
                out.recording_name = str(v[0])
        return
    if ep.startswith(_PROPS + "/"):
        dest = out.properties.setdefault(ep[len(_PROPS) + 1:], {})
        for f in batch.schema:
            if (f.metadata or {}).get(b"rerun:kind") == b"control":
                continue
            v = _last_list(batch.column(f.name))
            if v is not None:
                dest[f.name] = _unwrap(v)
        return
    if _NAMES in cols:
        v = _last_list(batch.column(_NAMES))
        if v is not None:
            names[ep] = [str(x) for x in v]
    if _TEXT in cols:
        v = _last_list(batch.column(_TEXT))
        if v:
            out.texts[ep] = str(v[0])


def read_rrd(path: Path) -> RrdContents:
    """Read a ``.rrd`` written by :func:`satexp.recording.record_run`.

    Parameters
    ----------
    path : Path

    Returns
    -------
    RrdContents

    Raises
    ------
    RrdReadError
        If the file does not exist or holds no recording.
    """
    path = Path(path)
    if not path.is_file():
        raise RrdReadError(f"no recording at {path}")
    try:
        reader = RrdReader(path)
        recs = reader.recordings()
    except (RuntimeError, OSError, ValueError) as exc:  # rerun: RuntimeError on a bad file
        raise RrdReadError(f"{path} is not a readable .rrd file ({exc})") from None
    if not recs:
        raise RrdReadError(f"{path} holds no recording")
    store = recs[0]
    out = RrdContents(application_id=store.application_id, recording_id=store.recording_id)

    pieces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    timelines: dict[str, set[str]] = {}
    names: dict[str, list[str]] = {}
    for chunk in reader.stream(store=store):
        ep = chunk.entity_path
        batch = chunk.to_record_batch()
        cols = batch.schema.names
        if chunk.is_static:
            _read_static(out, ep, batch, names)
            continue
        if _SCALARS not in cols:
            continue
        tls = list(chunk.timeline_names)
        if TIMELINE not in cols:
            raise RrdReadError(f"{ep}: data not on the {TIMELINE!r} timeline (found {tls})")
        timelines.setdefault(ep, set()).update(tls)
        t_ns = batch.column(TIMELINE).cast(pa.int64()).to_numpy()
        pieces.setdefault(ep, []).append((t_ns, _list_values(batch.column(_SCALARS), ep)))

    where: dict[str, tuple[str, list[str]]] = {}
    for group, fields in out.properties.items():
        if not group.startswith("case."):
            continue
        for sname, d in _layout(fields).items():
            try:
                where[str(d["path"])] = (sname, [str(x) for x in d.get("labels", [])])
            except (TypeError, KeyError):
                continue

    for ep, parts in pieces.items():
        t_ns = np.concatenate([p[0] for p in parts])
        vals = np.concatenate([p[1] for p in parts], axis=0)
        if len(parts) > 1:
            order = np.argsort(t_ns, kind="stable")
            t_ns, vals = t_ns[order], vals[order]
        sname, labels = where.get(ep, ("", []))
        out.entities[ep] = EntityData(ep, t_ns, vals, names.get(ep, []), sorted(timelines.get(ep, ())),
                                      signal=sname, labels=labels)

    bps = reader.blueprints()
    if bps:
        out.views = _read_views(reader, bps[0])
    return out


def _read_views(reader: RrdReader, store: Any) -> list[ViewInfo]:
    """Views (name, class, origin, contents) of a blueprint store, in layout order.

    The order is a depth-first walk of the container tree from the viewport's
    root container (tabs, rows, then views); views not reached come last.
    """
    import uuid

    views: dict[str, dict[str, Any]] = {}
    containers: dict[str, list[str]] = {}
    root: str | None = None
    for chunk in reader.stream(store=store):
        ep = chunk.entity_path
        batch = chunk.to_record_batch()
        cols = batch.schema.names
        parts = ep.strip("/").split("/")
        if parts[0] == "viewport" and "ViewportBlueprint:root_container" in cols:
            v = _last_list(batch.column("ViewportBlueprint:root_container"))
            if v:
                root = str(uuid.UUID(bytes=bytes(v[0])))
        elif parts[0] == "container" and len(parts) == 2 and "ContainerBlueprint:contents" in cols:
            containers[parts[1]] = [str(x) for x in (_last_list(batch.column("ContainerBlueprint:contents")) or [])]
        elif parts[0] == "view" and len(parts) >= 2:
            d = views.setdefault(parts[1], {})
            if len(parts) == 3 and parts[2] == "ViewContents" and "ViewContents:query" in cols:
                d["contents"] = [str(x) for x in (_last_list(batch.column("ViewContents:query")) or [])]
            if len(parts) == 2:
                for key, col in (("name", "ViewBlueprint:display_name"), ("kind", "ViewBlueprint:class_identifier"),
                                 ("origin", "ViewBlueprint:space_origin")):
                    if col in cols:
                        v = _last_list(batch.column(col))
                        if v:
                            d[key] = str(v[0])
    order: list[str] = []

    def walk(cid: str, depth: int = 0) -> None:
        if depth > 64:
            return
        for item in containers.get(cid, []):
            kind, _, ident = item.partition("/")
            if kind == "view" and ident not in order:
                order.append(ident)
            elif kind == "container":
                walk(ident, depth + 1)

    if root is not None:
        walk(root)
    order += [v for v in views if v not in order]
    return [
        ViewInfo(views[v].get("name", ""), views[v].get("kind", ""), views[v].get("origin", ""),
                 views[v].get("contents", []))
        for v in order
        if v in views and "kind" in views[v]
    ]
