"""Limits of a whole request, checked before anything is allocated.

Every estimate here is arithmetic on the parameters -- sample counts, layer
sizes, the numbers of cases, seeds and grid points -- and never builds a
per-element structure (a label per weight, a list of seeds, the grid's
product), so a request of 10⁹ hidden neurons or 10⁸ grid points is refused in
microseconds with a few MB of memory.

Two budgets:

* **memory**: what one process holds at its peak (``run``: the signal columns of
  every case of one run, which :func:`satexp.runs.compute.compute` keeps
  together; ``sweep``: the plan and run list in the parent plus one case per
  worker), against :func:`satexp.core.params.max_bytes`
  (``$SATEXP_MAX_BYTES``, default 4 GiB);
* **disk**: what the request writes in all (every seed's run folder and
  recording, or a sweep's registry rows, batch files and traces), against the
  free space of the runs directory's file system (or ``$SATEXP_MAX_DISK``).

:func:`check_run` and :func:`check_sweep` raise one :class:`SatexpError` line
with the estimate and the override; :func:`disk_note` is the line a large
``run --seeds`` or ``sweep`` prints before it starts.
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from ..core.params import ENV_MAX_BYTES, Params, max_bytes, signal_width, sizes
from ..errors import SatexpError

# Bytes per item of the bookkeeping a sweep's parent holds, measured on CPython 3.11 (tracemalloc) and rounded up:
# a resolved Params of one (grid point, case) with its dict form; one (run id, grid, seed, case) entry of the run
# list and of the id -> place map; one registry row plus its batch-file JSON (record none).
PARAMS_BYTES = 24_000
RUN_ITEM_BYTES = 600
ROW_DISK_BYTES = 12_000
CASE_FILES_BYTES = 40_000  # per case: ~45 npy+zip headers (~250 B each), its spec.json and metrics.json share
RUN_FILES_BYTES = 24_000  # per run folder: env.json, the spec's TOML source in spec.json, weights.npz headers
SUMMARY_POINTS = 400  # e1 samples per run with --record summary (satexp.runs.sweep.SUMMARY_POINTS)
RRD_FACTOR = 1.5  # a .rrd holds every signal column again, plus chunk headers (docs/recording.md)
ENV_MAX_DISK = "SATEXP_MAX_DISK"
DISK_NOTE_RUNS = 10  # a request of this many runs or more prints its disk estimate first
DISK_NOTE_BYTES = 1 << 30


def human(b: float) -> str:
    """``1536`` -> ``"1.5 KiB"`` (binary units, three significant digits)."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(b) < 1024 or unit == "PiB":
            return f"{b:.3g} {unit}"
        b /= 1024
    return f"{b:.3g} PiB"  # pragma: no cover


def _env_size(b: float) -> str:
    """A value for ``$SATEXP_MAX_BYTES`` a little above ``b`` (``8.8G``)."""
    return human(b * 1.1).replace(" ", "").replace("iB", "")


def case_bytes(p: Params) -> int:
    """Memory of one case at its peak: signal columns, reference rows, work buffer and weights."""
    n = p.n_samples
    z = sizes(p)
    weights = (p.nn.n_hidden * (p.nn_in + 1) + 2 * z.nw) + (
        (p.nnf.n_hidden * (p.nnf_in + 1) + 2 * z.nwf) if p.nfast else 0)
    return 8 * n * (signal_width(p) + z.nref) + 8 * (z.work_len + weights)


def case_disk(p: Params, record: bool) -> int:
    """Bytes one case writes into a run folder: its columns in ``signals.npz`` (with the zip and npy headers of
    each signal), its weights and its share of spec.json / metrics.json, and the ``.rrd`` when recorded."""
    cols = 8 * p.n_samples * signal_width(p)
    weights = 8 * (p.nn.n_hidden * (p.nn_in + 1) + (p.nnf.n_hidden * (p.nnf_in + 1) if p.nfast else 0))
    return int(cols * (1 + (RRD_FACTOR if record else 0))) + CASE_FILES_BYTES + 2 * weights


@dataclass(frozen=True)
class Estimate:
    """Memory at the peak and disk in all of a request (bytes), and what they count."""

    memory: int
    disk: int
    runs: int
    what: str


def _free(runs_dir: Path | None) -> int | None:
    """Free bytes on the file system of ``runs_dir`` (or of its nearest existing parent); None if unknown."""
    if runs_dir is None:
        return None
    d = Path(runs_dir).absolute()
    while not d.exists() and d != d.parent:
        d = d.parent
    try:
        return shutil.disk_usage(d).free
    except OSError:
        return None


def _check(est: Estimate, runs_dir: Path | None, origin: str) -> None:
    lim = max_bytes()
    if est.memory > lim:
        raise SatexpError(
            f"{origin}: {est.what} needs about {human(est.memory)} of memory, above the limit of {human(lim)}; "
            f"make it smaller, or raise the limit with {ENV_MAX_BYTES}={_env_size(est.memory)}")
    if runs_dir is None:
        return
    free, what = disk_limit(runs_dir)
    if free is not None and est.disk > free:
        raise SatexpError(
            f"{origin}: {est.what} would write about {human(est.disk)}, but {what} {human(free)}; make it smaller, "
            f"choose another --runs-dir, or set {ENV_MAX_DISK}={_env_size(est.disk)} (or off) if the file system "
            "reports its free space wrongly")


def disk_limit(runs_dir: Path) -> tuple[int | None, str]:
    """The disk budget: ``$SATEXP_MAX_DISK`` (a size; ``off``: none), else the free space of ``runs_dir``.

    Returns
    -------
    (bytes or None, what it is, for the message)
    """
    from ..core.params import parse_bytes

    text = os.environ.get(ENV_MAX_DISK, "").strip()
    if text.lower() in ("off", "none", "inf"):
        return None, ""
    if text:
        try:
            return parse_bytes(text), f"${ENV_MAX_DISK} is"
        except ValueError:
            raise SatexpError(f"${ENV_MAX_DISK}={text!r}: expected a size such as 50G, or off") from None
    return _free(runs_dir), f"{runs_dir} has free"


def estimate_run(cases: Iterable[Params], n_seeds: int, record: bool, stored: bool = True) -> Estimate:
    """``satexp run`` / :func:`satexp.run`: every case of one run in memory at once, one run folder per seed.

    Parameters
    ----------
    cases : iterable of Params
        The resolved cases of one run.
    n_seeds : int
        Runs (one per seed), computed one after the other.
    record : bool
        A ``.rrd`` per run too.
    stored : bool
        Written into a runs directory (False: in memory only, no disk).
    """
    cases = list(cases)
    mem = sum(case_bytes(p) for p in cases)
    if record:
        mem *= 2  # the recorder process receives every case of the run (satexp.runs.recorder)
    disk = n_seeds * (RUN_FILES_BYTES + sum(case_disk(p, record) for p in cases)) if stored else 0
    return Estimate(mem, disk, n_seeds, f"{n_seeds} run(s) x {len(cases)} case(s)")


def check_run(cases: Iterable[Params], n_seeds: int, record: bool, runs_dir: Path | None,
              origin: str = "run") -> Estimate:
    """Refuse a run request whose memory or disk estimate passes the limits (see the module doc).

    Returns
    -------
    Estimate

    Raises
    ------
    SatexpError
        One line with the estimate and the override.
    """
    est = estimate_run(cases, n_seeds, record, stored=runs_dir is not None)
    _check(est, runs_dir, origin)
    return est


def estimate_sweep(n_points: int, n_seeds: int, cases: Sequence[Params], record: str, workers: int,
                   n_cases: int | None = None) -> Estimate:
    """A sweep of ``n_points`` grid points x ``n_seeds`` seeds x the cases (given for one grid point).

    The parent holds one resolved Params per (grid point, case) and one entry per run;
    each worker holds one case at a time (``record all``: the parent also receives a batch's signals).
    ``n_cases`` counts the cases when they are not resolved yet (``cases`` empty: the bookkeeping alone,
    the check :func:`satexp.runs.sweep.plan` makes before it parses a single grid value).
    """
    nc = max(1, n_cases if n_cases is not None else len(cases))
    n_runs = n_points * n_seeds * nc
    big = max((case_bytes(p) for p in cases), default=0)
    mem = n_points * nc * PARAMS_BYTES + n_runs * RUN_ITEM_BYTES + max(1, workers) * big
    per_run = ROW_DISK_BYTES
    if record == "summary":
        per_run += 16 * SUMMARY_POINTS
    elif record == "all":
        per_run += max((case_disk(p, False) for p in cases), default=0)
        mem += 2 * big
    return Estimate(mem, n_runs * per_run, n_runs,
                    f"the sweep of {n_points} grid point(s) x {n_seeds} seed(s) x {nc} case(s) = {n_runs} runs")


def check_sweep(n_points: int, n_seeds: int, cases: Sequence[Params], record: str, workers: int | None,
                runs_dir: Path | None, origin: str = "sweep", n_cases: int | None = None) -> Estimate:
    """Refuse a sweep whose memory or disk estimate passes the limits, before its grid is expanded.

    Raises
    ------
    SatexpError
    """
    est = estimate_sweep(n_points, n_seeds, cases, record, workers or os.cpu_count() or 1, n_cases)
    _check(est, runs_dir, origin)
    return est


def grid_points(axes: Sequence[tuple[str, Sequence[str]]]) -> int:
    """Points of the ``--grid`` product, without building it."""
    return math.prod(len(v) for _, v in axes) if axes else 1


def disk_note(est: Estimate, runs_dir: Path | None) -> str | None:
    """The line a large request prints before it starts (None for a small one)."""
    if est.runs < DISK_NOTE_RUNS and est.disk < DISK_NOTE_BYTES:
        return None
    free = _free(runs_dir) if runs_dir is not None else None
    return (f"{est.what}: about {human(est.disk)} on disk"
            + (f" ({human(free)} free in {runs_dir})" if free is not None else "")
            + f", {human(est.memory)} of memory at the peak")
