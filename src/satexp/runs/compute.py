"""Computing a run: a pure function of its :class:`~satexp.runs.request.RunRequest`.

:func:`compute` -- **pure**: a request (every case's resolved
:class:`~satexp.core.params.Params`, the seed, the engine) -> a
:class:`RunOutput` (signals, final weights and metrics of every case).  Same
request, bit-identical signals.  No file I/O: it can be shipped to a worker
process.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..core.params import Params
from ..core.result import SimResult
from ..core.weights import Weights, weights_for
from ..errors import SatexpError
from ..experiments.metrics import case_metrics
from .request import RunRequest


@dataclass
class CaseOutput:
    """One case of a computed run."""

    name: str
    params: Params
    weights: Weights
    result: SimResult
    metrics: dict[str, float]


@dataclass
class RunOutput:
    """Everything :func:`compute` produced.

    Attributes
    ----------
    cases : dict of str to CaseOutput
        The cases computed (fewer than requested when interrupted).
    status : {"ok", "diverged", "interrupted"}
    message : str
        One line per problem, ``"; "``-separated.
    """

    cases: dict[str, CaseOutput]
    status: str
    message: str


def simulate_case(p: Params, seed: int | str, engine: str) -> tuple[Weights, SimResult]:
    """Weights from the seed, then one engine run (the only place the engine is called)."""
    from .. import engines as _engine

    w = weights_for(p, seed)
    try:
        res = _engine.simulate(p, w, engine=engine)
    except getattr(_engine, "CoreError", ()) as e:  # out-of-domain params the spec check let through
        raise SatexpError(f"engine {engine!r} rejected the parameters: {e}") from None
    return w, res


def compute(req: RunRequest, on_case: Callable[[str, str], None] | None = None) -> RunOutput:
    """Run every case of a request: a pure function of the request.

    Parameters
    ----------
    req : RunRequest
    on_case : callable, optional
        ``on_case(case, "start" | "done")`` (progress).

    Returns
    -------
    RunOutput
        A diverged case keeps its partial signals and the metrics up to the
        divergence, and the remaining cases still run.  A KeyboardInterrupt
        stops the run between cases: status ``interrupted`` with what was
        computed.
    """
    out: dict[str, CaseOutput] = {}
    status, msgs = "ok", []
    for name, p in req.cases.items():
        try:
            if on_case:
                on_case(name, "start")
            w, res = simulate_case(p, req.seed, req.engine)
            out[name] = CaseOutput(name, p, w, res, case_metrics(p, res))
            if on_case:
                on_case(name, "done")
        except KeyboardInterrupt:
            status = "interrupted"
            msgs.append(f"interrupted during case {name!r} ({len(out)} of {len(req.cases)} cases done)")
            break
        if res.status == "interrupted":  # python engine: partial signals of this case kept
            status = "interrupted"
            msgs.append(f"interrupted during case {name!r}: {res.message}")
            break
        if res.status != "ok":
            status = "diverged"
            msgs.append(f"case {name!r}: {res.message or res.status}")
    return RunOutput(out, status, "; ".join(msgs))
