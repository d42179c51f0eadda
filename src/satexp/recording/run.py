"""The recording glue of a computed run: its summary text and its ``.rrd`` (the runs layer calls these).

:func:`record_output` writes ``<run-id>.rrd`` through :func:`satexp.recording.record_run`
(rerun is imported only then); :func:`run_summary` is the Markdown summary
shown in it.  Both take the runs layer's request and output objects without
importing that layer (duck-typed: ``experiment, seed, engine, meta, sets,
figures, descriptions``; ``status, message, cases``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import SatexpError
from ..experiments.metrics import jsonable


def run_summary(run_id: str, req: Any, out: Any) -> str:
    """Markdown summary shown in the recording: what, which seed, the key metrics per case."""
    lines = [f"# {req.meta.get('title', req.experiment)}", "",
             (f"**{req.meta.get('section', '')}** -- run `{run_id}`, seed `{req.seed}`, engine `{req.engine}`, "
              f"status **{out.status}**"), ""]
    if req.meta.get("description"):
        lines += [req.meta["description"], ""]
    if out.message:
        lines += [f"> {out.message}", ""]
    keys = ["e1_rms", "e1_max", "e1_rms_half2", "sat_frac", "W_norm_final", "qf1_rms", "qf2_rms"]
    present = [k for k in keys if any(k in o.metrics for o in out.cases.values())]
    lines += ["| case | " + " | ".join(present) + " |", "|---|" + "---|" * len(present)]
    for c, o in out.cases.items():
        vals = [f"{o.metrics[k]:.4g}" if k in o.metrics else "" for k in present]
        lines.append(f"| {c} | " + " | ".join(vals) + " |")
    if req.meta.get("assumptions"):
        lines += ["", "**Assumptions** (not stated in the text):", ""]
        lines += [f"- {a}" for a in req.meta["assumptions"]]
    if req.sets:
        lines += ["", "Overrides: " + ", ".join(f"`--set {s}`" for s in req.sets)]
    return "\n".join(lines) + "\n"


def record_output(path: Path, run_id: str, req: Any, out: Any, git_commit: str = "") -> None:
    """Write the Rerun recording of a computed run (imports rerun: slow, so only here).

    Parameters
    ----------
    path : Path
    run_id : str
    req : satexp.runs.request.RunRequest
    out : satexp.runs.compute.RunOutput
    git_commit : str
        Shown in the recording's properties.
    """
    try:
        from .record import record_run
    except ImportError as e:
        raise SatexpError(f"cannot record {path.name}: satexp.recording is not available ({e}); "
                          "use --no-record") from None

    props: dict[str, Any] = {"run_id": run_id, "experiment": req.experiment, "section": req.meta.get("section", ""),
             "seed": str(req.seed), "engine": req.engine, "status": out.status,
             "git_commit": git_commit, "sets": " ".join(req.sets)}
    props["metrics"] = {c: jsonable(o.metrics) for c, o in out.cases.items()}
    try:
        record_run(path, run_id, req.experiment, {c: (o.params, o.result) for c, o in out.cases.items()},
                   req.figures, props, run_summary(run_id, req, out))
    except ValueError as e:  # satexp.recording.RecordingError
        raise SatexpError(f"cannot record {path.name}: {e}") from None
