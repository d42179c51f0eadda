"""Sweeps: every (seed, grid point, case) of an experiment as one run, on a process pool or Dask.

A sweep is defined by the experiment (and its spec file's hash), the seeds,
the cases, the ``--grid`` axes, the ``--set`` overrides and the engine.  Its
id is ``sw-<experiment>-<12 hex of the definition's sha256>``, so the same
command again finds the same sweep and resumes it (``--resume ID`` names it
explicitly).  The run id of each (grid point, seed, case) is
``<sweep-id>-g<grid>-s<seed>-<case>``: re-running a run replaces its row, so a
resumed sweep holds exactly one row per run.

Execution: the runs are cut into batches (many runs per task, so the
per-task overhead is amortised), submitted through the futures interface
(``executor.submit`` / ``client.submit`` and ``as_completed``) to a
:class:`concurrent.futures.ProcessPoolExecutor`, a
:class:`distributed.LocalCluster` or a running Dask scheduler.  Workers
return metrics and, per ``record``, a compact e1 trace (``summary``) or the
full signals (``all``).  The parent alone writes: each finished batch goes to
``<sweep-id>/batches/<n>.json`` (durably), then to the registry in one
transaction.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..core.params import Params
from ..errors import SatexpError
from ..experiments.spec import ExperimentSpec, Override, parse_override
from . import envinfo
from .durable import HOST, deferred_interrupts, write_json
from .registry import Registry
from .repair import BATCH_DIR, SWEEP_FILE
from .request import RunRequest

RECORD_MODES = ("none", "summary", "all")
SUMMARY_POINTS = 400  # samples of the e1 trace a worker returns for --record summary


@dataclass
class GridPoint:
    """One point of the ``--grid`` product: its index, the override strings and a label."""

    index: int
    sets: list[str]
    label: str


@dataclass
class SweepPlan:
    """A resolved sweep: what to run, and its identity.

    Attributes
    ----------
    sweep_id : str
    def_hash : str
        sha256 of :attr:`definition`.
    definition : dict
        JSON: experiment, spec_sha256, seeds, cases, grid, sets, engine.
    points : list of GridPoint
    params : dict
        ``{(grid index, case): Params}``.
    seeds : list of int
    cases : list of str
    """

    sweep_id: str
    def_hash: str
    definition: dict[str, Any]
    points: list[GridPoint]
    params: dict[tuple[int, str], Params]
    seeds: list[int]
    cases: list[str]
    engine: str

    @property
    def n_runs(self) -> int:
        """Number of runs: grid points x seeds x cases."""
        return len(self.points) * len(self.seeds) * len(self.cases)

    def run_id(self, g: int, seed: int, case: str) -> str:
        """Deterministic id of one run of the sweep."""
        return f"{self.sweep_id}-g{g:03d}-s{seed}-{case}"

    def items(self) -> Iterator[tuple[str, int, int, str]]:
        """Every run as (run_id, grid index, seed, case), grid-major."""
        for gp in self.points:
            for seed in self.seeds:
                for case in self.cases:
                    yield self.run_id(gp.index, seed, case), gp.index, seed, case


def split_values(text: str) -> list[str]:
    """``"1,2,[3,4]"`` -> ``["1", "2", "[3,4]"]``: commas outside brackets, braces and quotes."""
    out, depth, cur, quote = [], 0, "", ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return out


def parse_grid(args: list[str]) -> list[tuple[str, list[str]]]:
    """``--grid key=v1,v2`` arguments -> [(key, [v1, v2])] (each value checked as ``--set key=v``).

    Raises
    ------
    SatexpError
    """
    axes: list[tuple[str, list[str]]] = []
    for a in args:
        key, eq, vals = a.partition("=")
        key = key.strip()
        if not eq or not key:
            raise SatexpError(f"--grid {a!r}: expected KEY=V1,V2,..., e.g. --grid nn.S=5,10,20")
        values = split_values(vals)
        if not values or any(v == "" for v in values):
            raise SatexpError(f"--grid {a!r}: empty value in the list")
        if key in [k for k, _ in axes]:
            raise SatexpError(f"--grid {a!r}: key {key!r} given twice")
        for v in values:
            parse_override(f"{key}={v}")
        axes.append((key, values))
    return axes


def plan(spec: ExperimentSpec, seeds: list[int] | range, cases: list[str] | None, grid: list[str],
         sets: list[str], engine: str, record: str = "none", workers: int | None = None,
         runs_dir: Path | None = None) -> SweepPlan:
    """Resolve a sweep: every grid point's Params for every case, through the spec's override machinery.

    The whole sweep (grid points x seeds x cases) is checked against the memory and disk limits
    (:func:`satexp.runs.limits.check_sweep`) before the grid's product is built.

    Raises
    ------
    SatexpError
        A bad key or value (one line naming the ``--set``/``--grid`` argument), or a sweep past the limits.
    """
    from .limits import check_sweep, grid_points
    from .plan import make_plan

    # the bookkeeping of the whole grid first, from the value counts alone (no value parsed, no case resolved)
    counts = [(a, split_values(a.partition("=")[2])) for a in grid]
    check_sweep(grid_points(counts), len(seeds), [], record, workers, runs_dir,
                n_cases=len(cases) if cases else len(spec.cases))
    axes = parse_grid(grid)
    base = make_plan(spec, seeds, cases, sets, engine)  # the plan of the CLI and the API, plus the grid
    base_over = list(base.overrides)
    req0 = base.request()
    case_names = list(req0.cases)
    check_sweep(grid_points(axes), len(seeds), list(req0.cases.values()), record, workers, runs_dir)
    points: list[GridPoint] = []
    params: dict[tuple[int, str], Params] = {}
    combos = list(itertools.product(*[[f"{k}={v}" for v in vs] for k, vs in axes])) if axes else [()]
    for i, combo in enumerate(combos):
        over: list[Override] = list(base_over)
        for s in combo:
            over.append(dataclasses.replace(parse_override(s), origin=f"--grid {s}"))
        resolved = spec.resolve(over, cases=case_names)
        for c, p in resolved.items():
            params[(i, c)] = p
        points.append(GridPoint(i, list(combo), ", ".join(combo) or "(base)"))
    definition = {"format": "satexp-sweep/1", "experiment": spec.name, "spec_sha256": req0.meta["spec_sha256"],
                  "seeds": [seeds[0], seeds[-1] + 1] if _contiguous(seeds) else list(seeds),
                  "cases": case_names, "grid": [[k, vs] for k, vs in axes], "sets": list(sets), "engine": engine}
    h = hashlib.sha256(json.dumps(definition, sort_keys=True).encode()).hexdigest()
    return SweepPlan(f"sw-{spec.name}-{h[:12]}", h, definition, points, params, list(seeds), case_names, engine)


def _contiguous(seeds: list[int] | range) -> bool:
    """Seeds A, A+1, ..., B-1 (stored as [A, B])."""
    if isinstance(seeds, range):
        return seeds.step == 1
    return list(seeds) == list(range(seeds[0], seeds[-1] + 1))


# ------------------------------------------------------------------ workers
def _worker_init() -> None:
    """Pool workers leave SIGINT to the parent (which cancels and records), and exit when it dies.

    A forked worker holds the pool's pipes itself, so it would never see
    them close after a SIGKILL of the parent: ``PR_SET_PDEATHSIG`` and a
    watchdog thread (:func:`satexp.runs.recorder.die_with_parent`) end it.
    """
    import signal

    from .recorder import die_with_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # not the parent's "raise Terminated" handler
    die_with_parent(os.getppid())


def run_batch(items: list[tuple[str, int, str, Params, str]], record: str) -> list[dict[str, Any]]:
    """Run a batch of single-case runs (in a worker).

    Parameters
    ----------
    items : list of (run_id, seed, case, Params, engine)
    record : {"none", "summary", "all"}

    Returns
    -------
    list of dict
        Per run: run_id, status, message, metrics, wall_s, host, pid; with
        ``summary`` an ``e1`` trace of at most :data:`SUMMARY_POINTS`
        samples (and its times); with ``all`` the full ``signals``,
        ``weights`` and final weights.
    """
    from ..experiments.metrics import case_metrics, jsonable

    out = []
    # Per distinct Params of the batch (one per grid point and case; pickling keeps them shared): validation,
    # reference rows and metric labels are computed once, not once per seed.
    invariants: dict[int, tuple[Params, Any, dict[str, tuple[str, ...]]] | SatexpError] = {}
    for run_id, seed, case, p, engine in items:
        t0 = time.perf_counter()
        r: dict[str, Any] = {"run_id": run_id, "host": HOST, "pid": os.getpid(), "started": envinfo.now_iso()}
        inv = invariants.get(id(p))
        if inv is None:
            try:
                inv = invariants[id(p)] = _invariants(p)
            except SatexpError as e:
                inv = invariants[id(p)] = e
        try:
            if isinstance(inv, SatexpError):
                raise inv
            w, res = _simulate_with(p, seed, engine, inv[1])
        except SatexpError as e:
            r.update(status="failed", message=str(e), metrics={}, wall_s=time.perf_counter() - t0)
            out.append(r)
            continue
        m = jsonable(case_metrics(p, res, labels=inv[2]))
        r.update(status="ok" if res.status == "ok" else "diverged", message=res.message, metrics=m,
                 wall_s=time.perf_counter() - t0)
        if record == "summary":
            err = np.asarray(res.signals["e"])
            e1 = err[:, 0] if err.ndim == 2 else err
            step = max(1, math.ceil(p.n_samples / SUMMARY_POINTS))
            r["e1"] = e1[::step].astype(np.float64)
            r["e1_t"] = res.t[::step].astype(np.float64)
        elif record == "all":
            r["result"] = res
            r["weights"] = w
        out.append(r)
    return out


def _invariants(p: Params) -> tuple[Params, Any, dict[str, tuple[str, ...]]]:
    """What every seed of one Params shares: validated once, its reference rows, its metric labels."""
    from ..core.trajectory import reference_rows
    from ..experiments.metrics import metric_labels

    p.ensure_valid()  # validated by the plan: only a changed Params is checked again
    return p, reference_rows(p), metric_labels(p)


def _simulate_with(p: Params, seed: int, engine: str, ref: Any) -> tuple[Any, Any]:
    """:func:`satexp.runs.compute.simulate_case` with the reference rows given (``p`` already validated).

    The same weights and the same engine call (``CoreSim(p, w).run(ref)``) as
    :func:`satexp.engines.simulate`, so the same bits.
    """
    from ..core.weights import weights_for
    from .compute import simulate_case

    if engine != "c":
        return simulate_case(p, seed, engine)
    from ..engines import CoreError, CoreSim

    w = weights_for(p, seed)
    try:
        return w, CoreSim(p, w).run(ref)
    except CoreError as e:
        raise SatexpError(f"engine 'c' rejected the parameters: {e}") from None


# ---------------------------------------------------------------- executors
@dataclass
class Executor:
    """A futures interface over a process pool or a Dask client."""

    kind: str
    submit: Callable[..., Any]
    as_completed: Callable[[list[Any]], Iterator[Any]]
    cancel: Callable[[list[Any]], None]
    close: Callable[..., None]
    workers: int
    address: str = ""
    pool: Any = None  # the LocalPool of ``local``


class LocalPool:
    """A :class:`concurrent.futures.ProcessPoolExecutor` that can be torn down without blocking.

    A pool whose worker was killed (the out-of-memory killer, a SIGKILL) is
    *broken*: its futures fail with ``BrokenProcessPool``.  Its manager
    thread may then wait for ever on the call-queue feeder, blocked writing
    to a pipe no worker reads.  :meth:`abort` kills the workers, drains that
    pipe so the threads can finish, and returns at once; :meth:`restart`
    does that and opens a fresh pool.
    """

    def __init__(self, n: int) -> None:
        self.n = n
        self.pool: Any = None
        self.procs: dict[int, Any] = {}
        self.restarts = 0
        self._open()

    def _open(self) -> None:
        import concurrent.futures as cf
        import multiprocessing as mp

        self.pool = cf.ProcessPoolExecutor(max_workers=self.n, mp_context=mp.get_context("fork"),
                                           initializer=_worker_init)
        self.procs = {}

    def submit(self, fn: Callable[..., Any], *a: Any) -> Any:
        """Submit to the current pool (and note its worker processes, to name a dead one later)."""
        f = self.pool.submit(fn, *a)
        self.procs.update(getattr(self.pool, "_processes", None) or {})
        return f

    def dead(self) -> str:
        """The workers that died, as one phrase (``worker PID 12 killed by SIGKILL``)."""
        import signal as _signal

        out = []
        for pid, p in list(self.procs.items()):
            code = p.exitcode
            if code is None or code == 0:
                continue
            if code < 0:
                try:
                    name = _signal.Signals(-code).name
                except ValueError:
                    name = f"signal {-code}"
                hint = " (the out-of-memory killer?)" if -code == _signal.SIGKILL else ""
                out.append(f"worker PID {pid} killed by {name}{hint}")
            else:
                out.append(f"worker PID {pid} exited with status {code}")
        return "; ".join(out) or "a worker process died"

    def abort(self) -> None:
        """Kill the workers and drop the pool without waiting on it (safe on a broken pool).

        In this order: shut the executor down without joining (its futures cancelled, its manager
        thread woken), kill the workers, unblock the call-queue feeder, then make sure the manager
        thread ends -- :func:`_end_manager` -- since the interpreter's exit hook joins it.
        """
        pool, self.pool = self.pool, None
        if pool is None:
            return
        import threading

        procs = dict(self.procs)
        procs.update(getattr(pool, "_processes", None) or {})
        # what shutdown() drops: the manager thread, the work items it owns, the queues
        manager = getattr(pool, "_executor_manager_thread", None)
        items = getattr(pool, "_pending_work_items", None)
        results = getattr(pool, "_result_queue", None)
        q = getattr(pool, "_call_queue", None)
        try:  # first, so the manager sees the shutdown (and drops the cancelled futures) before a dead worker
            pool.shutdown(wait=False, cancel_futures=True)
        except Exception:  # noqa: BLE001 - a broken pool may fail in its own bookkeeping
            pass
        for p in procs.values():
            try:
                p.kill()
            except (OSError, ValueError, AttributeError):
                pass
        reader = getattr(q, "_reader", None)
        if reader is not None:  # unblock the feeder thread, which writes to a pipe no worker reads any more

            def drain() -> None:
                try:
                    while reader.poll(5.0):
                        reader.recv_bytes()
                except (OSError, EOFError, ValueError):
                    pass

            threading.Thread(target=drain, daemon=True, name="satexp-pool-drain").start()
        for p in procs.values():
            try:
                p.join(timeout=2.0)
            except (OSError, ValueError, AttributeError, AssertionError):
                pass
        _end_manager(manager, items, results)

    def restart(self) -> None:
        """Abort this pool and open a fresh one."""
        self.abort()
        self.restarts += 1
        self._open()

    def close(self, abort: bool = False) -> None:
        """Shut the pool down: at once (``abort``: killing the workers), else waiting for idle workers."""
        if abort:
            self.abort()
            return
        if self.pool is not None:  # kept until done: an interrupt here can still abort it
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


def _end_manager(manager: Any, items: Any, results: Any, wait_s: float = 1.0) -> None:
    """End a killed pool's manager thread, which the interpreter's exit hook joins.

    A worker stopped in the middle of sending a result leaves part of a message in the result
    pipe: the manager then waits in ``recv()`` for the rest of it for ever, since this process
    holds a write end of that pipe too (a ``--record all`` sweep hit by SIGTERM: most times, its
    results being large; first seen under ASan).
    When the manager has not ended ``wait_s`` after its workers died, it is blocked there: the work
    items already cancelled are dropped (the pool would otherwise fail setting their exception,
    ``InvalidStateError``, in its own thread) and our write end is closed, so the ``recv()`` meets
    end-of-file and the manager marks the pool broken and returns.

    Parameters
    ----------
    manager : threading.Thread or None
        The pool's ``_executor_manager_thread``.
    items : dict or None
        The pool's ``_pending_work_items`` (work id -> item with its ``future``).
    results : multiprocessing.SimpleQueue or None
        The pool's ``_result_queue``.
    wait_s : float
        How long the manager may take to end by itself.
    """
    if manager is None or not manager.is_alive():
        return
    manager.join(wait_s)
    if not manager.is_alive():
        return
    if items is not None:
        for wid in [w for w, it in list(items.items()) if it.future.cancelled()]:
            items.pop(wid, None)
    writer = getattr(results, "_writer", None)
    if writer is not None:
        try:
            writer.close()
        except OSError:  # pragma: no cover
            pass
    manager.join(wait_s)


MAX_POOL_RESTARTS = 2  # a sweep whose workers keep dying stops as failed, keeping what completed


def open_executor(spec: str, workers: int | None, listen: str = "127.0.0.1",
                  tls: tuple[str, str, str] | None = None, connect_timeout: float | None = None) -> Executor:
    """``local`` (a process pool), ``dask`` (a LocalCluster) or ``dask://HOST:PORT`` / ``tls://HOST:PORT``.

    Parameters
    ----------
    spec : str
    workers : int, optional
        Default: the cores (``os.cpu_count()``).
    listen : str
        Interface a LocalCluster (and its dashboard) listens on.
    tls : (ca, cert, key), optional
        Files for :class:`distributed.security.Security` (``tls://`` addresses, or a TLS LocalCluster).
    connect_timeout : float, optional
        Deadline of connect-and-handshake with a scheduler (default
        :data:`CONNECT_TIMEOUT_S`), whatever the peer does (:func:`probe_scheduler`).

    Raises
    ------
    SatexpError
    """
    n = workers or os.cpu_count() or 1
    if n < 1:
        raise SatexpError(f"--workers {workers}: expected >= 1")
    if spec == "local":
        import concurrent.futures as cf

        lp = LocalPool(n)

        def cancel(fs: list[Any]) -> None:
            for f in fs:
                f.cancel()

        return Executor("local", lp.submit, cf.as_completed, cancel, lp.close, n, pool=lp)
    if spec == "dask" or spec.startswith(("dask://", "tcp://", "tls://")):
        try:
            import distributed
            from distributed.security import Security
        except ImportError as e:
            raise SatexpError(f"--executor {spec}: dask.distributed is not installed ({e})") from None
        security = None
        if tls:
            ca, cert, key = tls
            for f in tls:
                if not Path(f).is_file():
                    raise SatexpError(f"--tls: no such file {f}")
            security = Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key,
                                tls_scheduler_cert=cert, tls_scheduler_key=key,
                                tls_worker_cert=cert, tls_worker_key=key, require_encryption=True)
        elif spec.startswith("tls://"):
            raise SatexpError(f"--executor {spec}: a tls:// scheduler needs --tls-ca, --tls-cert and --tls-key")
        cluster = None
        host, dashboard = listen_address(listen) if spec == "dask" else ("", None)
        try:
            if spec == "dask":
                proto = "tls://" if security else "tcp://"
                # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers, which turns off glibc's dynamic
                # mmap threshold: every run's signal columns (10 MB for flexible_sine) are then mmapped and
                # page-faulted afresh, about 1.6x the CPU of the local pool.  Our workers keep glibc's default.
                import dask

                env = {k: v for k, v in dict(dask.config.get("distributed.nanny.pre-spawn-environ", {})).items()
                       if k != "MALLOC_TRIM_THRESHOLD_"}
                dask.config.set({"distributed.nanny.pre-spawn-environ": env})
                cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                                   host=host, protocol=proto, security=security,
                                                   dashboard_address=dashboard, silence_logs=50)
                client = distributed.Client(cluster, security=security, timeout=f"{CONNECT_TIMEOUT_S}s")
            else:
                addr = "tcp://" + spec[len("dask://"):] if spec.startswith("dask://") else spec
                deadline = CONNECT_TIMEOUT_S if connect_timeout is None else connect_timeout
                probe_scheduler(addr, deadline, security, what=f"--executor {spec}")
                client = _client_with_deadline(distributed, addr, security, deadline, spec)
        except SatexpError:
            if cluster is not None:
                cluster.close()
            raise
        except Exception as e:  # noqa: BLE001 - distributed raises many kinds; the user gets one line
            if cluster is not None:
                try:
                    cluster.close(timeout=5)
                except Exception:  # noqa: BLE001
                    pass
            raise SatexpError(f"--executor {spec}: cannot start or reach the Dask cluster ({_one_line(e)})") from None
        nw = len(client.scheduler_info().get("workers", {})) or n

        def close(abort: bool = False) -> None:
            client.close(timeout=5 if abort else 30)
            if cluster is not None:
                cluster.close(timeout=5 if abort else 30)

        return Executor("dask", lambda fn, *a: client.submit(fn, *a, pure=False), distributed.as_completed,
                        client.cancel, close, nw, client.scheduler.address)
    raise SatexpError(f"--executor {spec!r}: expected local, dask, dask://HOST:PORT or tls://HOST:PORT")


CONNECT_TIMEOUT_S = 10.0  # connect and handshake with a Dask scheduler, whatever the peer does


def _one_line(e: BaseException) -> str:
    """The innermost cause of an exception, as ``Type: first line``."""
    while e.__cause__ is not None and e.__cause__ is not e:
        e = e.__cause__
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0]}" if text else type(e).__name__


def listen_address(listen: str) -> tuple[str, str | None]:
    """The host for a LocalCluster (``[::1]`` for IPv6) and its dashboard address, from ``--listen``.

    IPv4 and ``localhost``: the dashboard listens on the same address (port
    chosen by the system).  IPv6: distributed cannot parse a bracketed
    dashboard address, so it takes its default port on the same host.

    Raises
    ------
    SatexpError
        Not an IP address or ``localhost``, or not an address of this machine.
    """
    import ipaddress
    import socket

    h = listen.strip()
    bare = h[1:-1] if h.startswith("[") and h.endswith("]") else h
    if bare == "localhost":
        bare = "127.0.0.1"
    try:
        ip = ipaddress.ip_address(bare)
    except ValueError:
        raise SatexpError(f"--listen {listen!r}: expected an IP address of this machine, e.g. 127.0.0.1 or ::1 "
                          "(no port, no scheme)") from None
    fam = socket.AF_INET6 if ip.version == 6 else socket.AF_INET
    try:
        with socket.socket(fam, socket.SOCK_STREAM) as sk:
            sk.bind((str(ip), 0))
    except OSError as e:
        raise SatexpError(f"--listen {listen!r}: cannot listen there ({e.strerror or e}); use an address of "
                          "this machine, e.g. 127.0.0.1") from None
    if ip.version == 6:
        return f"[{ip}]", None
    return str(ip), f"{ip}:0"


def probe_scheduler(address: str, timeout_s: float, security: Any = None, what: str = "") -> None:
    """Check that ``address`` is a Dask scheduler, within ``timeout_s`` whatever the peer does.

    A scheduler speaks first: on accepting a connection it sends its
    handshake, one message framed as distributed's TCP comm frames it
    (``<Q total><Q nframes><Q lengths...><frames>``).  This connects (TLS
    for ``tls://``, with ``security``'s client context), reads that message
    under one deadline and checks its frame structure and content, before
    :class:`distributed.Client` sees the peer.  An HTTP server (the
    dashboard port), a silent listener or a peer sending garbage is refused
    in one line.

    Raises
    ------
    SatexpError
    """
    import socket
    import struct

    what = what or address
    proto, _, loc = address.partition("://")
    if proto not in ("tcp", "tls") or not loc:
        raise SatexpError(f"{what}: expected tcp://HOST:PORT or tls://HOST:PORT")
    if loc.startswith("["):
        host, _, rest = loc[1:].partition("]")
        port_s = rest[1:] if rest.startswith(":") else ""
    else:
        host, _, port_s = loc.rpartition(":")
    try:
        port = int(port_s)
        if not 0 < port < 65536 or not host:
            raise ValueError
    except ValueError:
        raise SatexpError(f"{what}: expected HOST:PORT with a port 1-65535, got {loc!r}") from None
    deadline = time.monotonic() + timeout_s

    def left() -> float:
        t = deadline - time.monotonic()
        if t <= 0:
            raise TimeoutError
        return t

    sock = None
    try:
        sock = socket.create_connection((host, port), timeout=left())
        if proto == "tls":
            if security is None:
                raise SatexpError(f"{what}: a tls:// scheduler needs --tls-ca, --tls-cert and --tls-key")
            ctx = security.get_connection_args("client").get("ssl_context")
            sock.settimeout(left())
            sock = ctx.wrap_socket(sock, server_hostname=host)
        buf = b""

        def need(n: int) -> None:
            nonlocal buf
            while len(buf) < n:
                sock.settimeout(left())
                chunk = sock.recv(min(65536, n - len(buf)))
                if not chunk:
                    raise ConnectionResetError("the peer closed the connection")
                buf += chunk

        need(16)
        total, nframes = struct.unpack_from("<QQ", buf)
        if not (1 <= nframes <= 16 and 8 * (1 + nframes) <= total <= 1 << 20):
            raise _NotScheduler(f"it sent {buf[:16]!r}..., not a Dask handshake frame")
        need(8 + total)
        lens = struct.unpack_from(f"<{nframes}Q", buf, 16)
        if 8 * (1 + nframes) + sum(lens) != total:
            raise _NotScheduler("it sent a bad frame (lengths do not add up)")
        from distributed.protocol.core import loads

        off, frames = 16 + 8 * nframes, []
        for n_ in lens:
            frames.append(buf[off:off + n_])
            off += n_
        try:
            msg = loads(frames, deserialize=False)
        except Exception as e:  # noqa: BLE001 - any decoding failure is a bad frame
            raise _NotScheduler(f"it sent a bad frame ({_one_line(e)})") from None
        if not isinstance(msg, dict) or "pickle-protocol" not in msg:
            raise _NotScheduler("its first message is not a Dask handshake")
    except TimeoutError:
        raise SatexpError(f"{what}: no Dask handshake within {timeout_s:g} s (a silent peer, or not a Dask "
                          "scheduler: an HTTP server such as the dashboard port?)") from None
    except _NotScheduler as e:
        raise SatexpError(f"{what}: not a Dask scheduler: {e}") from None
    except SatexpError:
        raise
    except OSError as e:
        raise SatexpError(f"{what}: cannot connect ({_one_line(e)})") from None
    finally:
        if sock is not None:
            try:
                sock.close()
            except OSError:  # pragma: no cover
                pass


class _NotScheduler(Exception):
    pass


def _client_with_deadline(distributed: Any, addr: str, security: Any, timeout_s: float, spec: str) -> Any:
    """``distributed.Client(addr)``, given up on after ``timeout_s`` (+2 s) whatever the peer does."""
    import threading

    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box["client"] = distributed.Client(addr, security=security, timeout=f"{timeout_s}s")
        except BaseException as e:  # noqa: BLE001 - handed to the caller
            box["error"] = e

    th = threading.Thread(target=connect, daemon=True, name="satexp-dask-connect")
    th.start()
    th.join(timeout_s + 2.0)
    if th.is_alive():
        raise SatexpError(f"--executor {spec}: the Dask scheduler did not complete its handshake within "
                          f"{timeout_s:g} s")
    if "error" in box:
        raise SatexpError(f"--executor {spec}: cannot reach the Dask scheduler ({_one_line(box['error'])})")
    return box["client"]


# ------------------------------------------------------------------ the sweep
@dataclass
class SweepResult:
    """What :func:`run_sweep` did."""

    sweep_id: str
    n_runs: int
    skipped: int
    done: int
    statuses: dict[str, int] = field(default_factory=dict)
    wall_s: float = 0.0
    status: str = "complete"
    rrd: Path | None = None
    notes: list[str] = field(default_factory=list)  # e.g. a worker killed and its runs resubmitted


def batch_size(n_todo: int, workers: int) -> int:
    """Runs per task: about 8 tasks per worker, at most 64 runs each."""
    return max(1, min(64, math.ceil(n_todo / max(1, workers * 8))))


def _rows_of(plan_: SweepPlan, runs_dir: Path, results: list[dict[str, Any]], where: dict[str, tuple[int, int, str]],
             record: str, argv: list[str] | None, git: dict[str, Any]) -> list[dict[str, Any]]:
    from ..core.result import SimResult
    from .compute import CaseOutput, RunOutput
    from .store import allocate_named, store

    rows = []
    pdicts: dict[tuple[int, str], tuple[dict[str, Any], str]] = {}  # one params dict (and its JSON) per grid point
    for r in results:
        g, seed, case = where[r["run_id"]]
        p = plan_.params[(g, case)]
        gp = plan_.points[g]
        if (g, case) not in pdicts:
            params_dict = p.to_dict()
            pdicts[(g, case)] = (params_dict, json.dumps(params_dict))
        pdict, pjson = pdicts[(g, case)]
        spec = {"format": "satexp-run-spec/1", "experiment": plan_.definition["experiment"], "seed": seed,
                "engine": plan_.engine, "sets": list(plan_.definition["sets"]) + gp.sets,
                "meta": {"spec_sha256": plan_.definition["spec_sha256"]}, "sweep_id": plan_.sweep_id,
                "grid_point": g, "run_id": r["run_id"],
                "cases": {case: {"description": "", "params": pdict}}}
        spec_json = json.dumps({**spec, "cases": {case: {"description": "", "params": "\0P"}}}).replace(
            '"\\u0000P"', pjson)
        mdoc = {"run_id": r["run_id"], "experiment": spec["experiment"], "seed": seed, "engine": plan_.engine,
                "status": r["status"], "message": r["message"],
                "cases": {case: {"status": r["status"], "message": r["message"], "metrics": r["metrics"]}}
                if r["status"] != "failed" else {},
                "missing_cases": [case] if r["status"] == "failed" else []}
        path = ""
        if record == "all" and "result" in r:
            d = allocate_named(runs_dir, r["run_id"])
            req = RunRequest(experiment=spec["experiment"], seed=seed, engine=plan_.engine, cases={case: p},
                             meta=dict(spec["meta"]), sets=spec["sets"])
            res: SimResult = r.pop("result")
            out = RunOutput({case: CaseOutput(case, p, r.pop("weights"), res, r["metrics"])},
                            r["status"], r["message"])
            store(d, r["run_id"], req, out, envinfo.now_iso(), record=False, argv=argv,
                  extra_spec={"sweep_id": plan_.sweep_id, "grid_point": g})
            path = str(d)
        rows.append({"run_id": r["run_id"], "experiment": spec["experiment"], "seed": seed, "engine": plan_.engine,
                     "status": r["status"], "message": r["message"], "cases": case, "path": path,
                     "started": r.get("started"), "finished": envinfo.now_iso(), "wall_s": r["wall_s"],
                     "git_commit": git.get("commit"), "git_dirty": git.get("dirty"), "sets": spec["sets"],
                     "spec": spec, "spec_json": spec_json, "metrics": mdoc, "host": r["host"], "pid": r["pid"],
                     "sweep_id": plan_.sweep_id})
    return rows


def run_sweep(plan_: SweepPlan, runs_dir: Path, executor: str = "local", workers: int | None = None,
              record: str = "none", listen: str = "127.0.0.1", tls: tuple[str, str, str] | None = None,
              argv: list[str] | None = None, progress: Callable[[int, int], None] | None = None,
              connect_timeout: float | None = None) -> SweepResult:
    """Run (or resume) a sweep; finished runs are skipped.

    Parameters
    ----------
    plan_ : SweepPlan
    runs_dir : Path
    executor : str
        ``local``, ``dask``, ``dask://HOST:PORT`` or ``tls://HOST:PORT``.
    workers : int, optional
    record : {"none", "summary", "all"}
    listen : str
    tls : (ca, cert, key), optional
    argv : list of str, optional
    progress : callable, optional
        ``progress(done, total)`` after each batch (``total`` counts the runs still to do).
    connect_timeout : float, optional
        Deadline to connect to a Dask scheduler (see :func:`open_executor`).

    Returns
    -------
    SweepResult
        ``status`` ``complete`` or ``interrupted`` (Ctrl-C, SIGTERM: the
        finished batches are kept; the sweep can be resumed).  A killed
        pool worker (the out-of-memory killer) is detected: the lost runs
        are resubmitted on a new pool, at most :data:`MAX_POOL_RESTARTS`
        times, then the sweep stops as ``failed`` (:class:`SweepFailed`),
        keeping what completed.
    """
    if record not in RECORD_MODES:
        raise SatexpError(f"--record {record!r}: expected one of {', '.join(RECORD_MODES)}")
    from .durable import writer_lock

    Registry(runs_dir).ensure()
    with writer_lock(runs_dir):  # a `registry rebuild` waits for (or refuses) a sweep that is writing
        return _run_sweep(plan_, runs_dir, executor, workers, record, listen, tls, argv, progress, connect_timeout)


def _run_sweep(plan_: SweepPlan, runs_dir: Path, executor: str, workers: int | None, record: str, listen: str,
               tls: tuple[str, str, str] | None, argv: list[str] | None,
               progress: Callable[[int, int], None] | None, connect_timeout: float | None) -> SweepResult:
    t0 = time.perf_counter()
    reg = Registry(runs_dir)
    reg.ensure()
    sdir = runs_dir / plan_.sweep_id
    (sdir / BATCH_DIR).mkdir(parents=True, exist_ok=True)
    created = envinfo.now_iso()
    old = reg.sweep(plan_.sweep_id)
    if old and old.get("sweep_id") == plan_.sweep_id and old["status"] == "running":
        raise SatexpError(f"sweep {plan_.sweep_id} is running ({old.get('note')}); wait for it or stop it first")
    sweep_doc = dict(plan_.definition, sweep_id=plan_.sweep_id, def_hash=plan_.def_hash, n_runs=plan_.n_runs,
                     created=(old or {}).get("started") or created,
                     points=[{"index": p.index, "sets": p.sets, "label": p.label} for p in plan_.points])
    if not (sdir / SWEEP_FILE).is_file():
        write_json(sdir / SWEEP_FILE, sweep_doc)
    reg.upsert_sweep(plan_.sweep_id, plan_.definition["experiment"], plan_.def_hash, sweep_doc, plan_.n_runs,
                     "running", sweep_doc["created"])
    finished = reg.finished_ids(plan_.sweep_id)
    todo = [it for it in plan_.items() if it[0] not in finished]
    where = {rid: (g, s, c) for rid, g, s, c in todo}
    res = SweepResult(plan_.sweep_id, plan_.n_runs, plan_.n_runs - len(todo), 0)
    git = envinfo.git_info()
    n_batch_files = len(list((sdir / BATCH_DIR).glob("*.json")))
    status, message = "complete", ""
    ex: Executor | None = None
    futs: list[Any] = []
    pending = {it[0]: it for it in todo}  # runs not yet written
    aborting = True
    try:
        if todo:
            ex = open_executor(executor, workers, listen, tls, connect_timeout)
            if progress:
                progress(0, len(todo))
            while pending:
                futs = _submit_all(ex, plan_, list(pending.values()), record)
                broken = None
                for f in ex.as_completed(futs):
                    try:
                        results = f.result()
                    except _broken_pool_errors() as e:
                        broken = e
                        continue  # collect the batches that did finish
                    rows = _rows_of(plan_, runs_dir, results, where, record, argv, git)
                    with deferred_interrupts():  # traces, batch file, then registry rows
                        if record == "summary":
                            _collect_summary(sdir, results)
                        n_batch_files += 1
                        write_json(sdir / BATCH_DIR / f"{n_batch_files:05d}-{os.getpid()}.json",
                                   {"format": "satexp-sweep-batch/1", "sweep_id": plan_.sweep_id,
                                    "rows": [_jsonable_row(r) for r in rows]}, indent=None)  # compact: C encoder
                        reg.insert_rows(rows)
                        for r in rows:  # counted before a held interrupt is raised: the message matches the rows
                            pending.pop(r["run_id"], None)
                            res.statuses[r["status"]] = res.statuses.get(r["status"], 0) + 1
                        res.done += len(rows)
                    if progress:
                        progress(res.done, len(todo))
                if broken is None:
                    if pending:  # pragma: no cover - every batch returns all its runs
                        raise PoolBroken(f"{len(pending)} runs were not returned by their batches")
                    break
                lp = ex.pool
                why = lp.dead() if lp is not None else str(broken)
                if lp is None or lp.restarts >= MAX_POOL_RESTARTS:
                    raise PoolBroken(f"the process pool broke {1 + (lp.restarts if lp else 0)} times ({why}); "
                                     f"{res.done} of {len(todo)} runs done and kept, {len(pending)} not run")
                lp.restart()
                res.notes.append(f"{why}: {len(pending)} runs resubmitted on a new pool")
        aborting = False
    except KeyboardInterrupt:
        status, message = "interrupted", f"interrupted after {res.done} of {len(todo)} runs"
        raise
    except PoolBroken as e:
        status, message = "failed", str(e)
        raise SweepFailed(f"sweep {plan_.sweep_id} failed: {e}; resume with `satexp sweep --resume "
                          f"{plan_.sweep_id} --runs-dir {runs_dir}`") from None
    except BaseException as e:
        status, message = "failed", f"{type(e).__name__}: {e}"
        raise
    finally:
        try:
            if ex is not None:  # never with SIGINT/SIGTERM held: an abort does not block
                ex.cancel(futs)
                try:
                    ex.close(abort=aborting)
                except KeyboardInterrupt:  # during the idle workers' shutdown, every run written
                    ex.close(abort=True)
                    if aborting:
                        raise
        finally:  # the sweep's row is right whatever happened above
            res.status = status
            res.wall_s = time.perf_counter() - t0
            with deferred_interrupts():
                reg.upsert_sweep(plan_.sweep_id, plan_.definition["experiment"], plan_.def_hash, sweep_doc,
                                 plan_.n_runs, status, sweep_doc["created"], message, envinfo.now_iso())
    if record == "summary":
        from .report import write_summary_rrd

        res.rrd = write_summary_rrd(runs_dir, plan_.sweep_id)
    return res


class SweepFailed(SatexpError):
    """A sweep stopped as ``failed`` (its finished runs kept): one line, exit status 1."""

    exit_code = 1


class PoolBroken(RuntimeError):
    """The process pool broke more than :data:`MAX_POOL_RESTARTS` times."""


def _broken_pool_errors() -> tuple[type[BaseException], ...]:
    from concurrent.futures.process import BrokenProcessPool

    return (BrokenProcessPool,)


def _submit_all(ex: Executor, plan_: SweepPlan, todo: list[tuple[str, int, int, str]], record: str) -> list[Any]:
    bs = batch_size(len(todo), ex.workers)
    futs = []
    for i in range(0, len(todo), bs):
        chunk = [(rid, s, c, plan_.params[(g, c)], plan_.engine) for rid, g, s, c in todo[i:i + bs]]
        futs.append(ex.submit(run_batch, chunk, record))
    return futs


def _jsonable_row(r: dict[str, Any]) -> dict[str, Any]:
    """A row of a batch file: the spec as its JSON text (encoded once per grid point, not per run)."""
    d = dict(r)
    if "spec_json" in d:
        d.pop("spec", None)
    return d


def _collect_summary(sdir: Path, results: list[dict[str, Any]]) -> None:
    """Append the e1 traces of a batch to ``<sweep>/traces/<n>.npz`` (durable; read by the summary)."""
    from .durable import write_npz

    tdir = sdir / "traces"
    tdir.mkdir(exist_ok=True)
    arrs = {}
    for r in results:
        if "e1" in r:
            arrs[f"{r['run_id']}/e1"] = r["e1"]
            arrs[f"{r['run_id']}/t"] = r["e1_t"]
    if arrs:
        write_npz(tdir / f"{len(list(tdir.glob('*.npz'))):05d}-{os.getpid()}.npz", arrs)
