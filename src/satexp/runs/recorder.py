"""A recorder process: rerun is imported there while the engine computes here.

``import rerun`` costs about 0.4 s, more than a whole C run of
``flexible_sine``, and a thread cannot hide it: an import executes Python
bytecode under the GIL.  ``satexp run`` therefore forks this small process
first; it imports rerun and the recording code on the other core while the
parent parses the spec and simulates, then writes each run's ``.rrd`` when
the parent hands it the computed run (:meth:`RecorderProcess.record`).  The
parent waits for the file before it commits the registry row, so a run is as
durable as before.  If the process is gone for any reason, the parent
records in-process (:func:`satexp.runs.store.record_to`, :func:`satexp.recording.run.record_output`).
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from ..errors import SatexpError


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_parent(parent: int) -> None:
    """Make this (forked) process exit when ``parent`` dies, even by SIGKILL.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` through ctypes, then a check
    that the parent did not die before the call.  Elsewhere (and as a second
    line of defence) a daemon thread polls ``os.getppid()``.
    """
    import ctypes
    import ctypes.util
    import os
    import threading
    import time

    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        pass
    if os.getppid() != parent:  # it died before the prctl
        os._exit(1)

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.25)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="satexp-parent-watch").start()


class RecorderGone(RuntimeError):
    """The recorder process died or cannot be reached: record in-process instead."""


class RecorderProcess:
    """The forked recorder (Linux and macOS ``fork``; elsewhere :func:`start` returns None)."""

    def __init__(self) -> None:
        import os

        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_main, args=(child, self._conn, os.getpid()), name="satexp-recorder",
                                 daemon=True)
        self._proc.start()
        child.close()

    def submit(self, path: Path, run_id: str, req: Any, out: Any) -> None:
        """Hand the computed run to the recorder; it writes ``path`` while the caller goes on.

        Raises
        ------
        RecorderGone
            The process is not there: the caller records in-process.
        """
        try:
            self._conn.send((path, run_id, req, out))
        except (OSError, ValueError) as e:
            raise RecorderGone(str(e)) from None

    def wait(self) -> None:
        """Return when the file of the last :meth:`submit` is complete.

        Raises
        ------
        SatexpError
            The recording failed (one line).
        RecorderGone
            The process died: the caller records in-process.
        """
        try:
            err = self._conn.recv()
        except (EOFError, OSError, ValueError) as e:
            raise RecorderGone(str(e)) from None
        if err:
            raise SatexpError(err)

    def record(self, path: Path, run_id: str, req: Any, out: Any) -> None:
        """:meth:`submit`, then :meth:`wait`."""
        self.submit(path, run_id, req, out)
        self.wait()

    def close(self) -> None:
        """Stop the process (it also exits by itself when this one does)."""
        try:
            self._conn.send(None)
        except (OSError, ValueError):
            pass
        self._proc.join(timeout=5.0)
        if self._proc.is_alive():  # pragma: no cover - a hung rerun
            self._proc.terminate()
        self._conn.close()


def start() -> RecorderProcess | None:
    """Fork the recorder, or None where ``fork`` is not available."""
    if "fork" not in mp.get_all_start_methods():  # pragma: no cover - Windows
        return None
    try:
        return RecorderProcess()
    except OSError:  # pragma: no cover - no processes left
        return None


def _main(conn: Connection, parent_end: Connection, parent: int) -> None:  # pragma: no cover - in the child
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    die_with_parent(parent)  # a SIGKILLed `satexp run` leaves no orphan recorder
    parent_end.close()  # so the pipe reads EOF once the parent is gone
    try:
        import rerun  # noqa: F401
        import rerun.blueprint  # noqa: F401

        from .. import recording  # noqa: F401
        from ..recording import record  # noqa: F401
    except Exception:  # reported by record_output below, with its own message
        pass
    from ..recording.run import record_output
    from .envinfo import git_info

    commit = git_info().get("commit") or ""

    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            record_output(*job, git_commit=commit)
            conn.send("")
        except SatexpError as e:
            conn.send(str(e))
        except Exception as e:  # noqa: BLE001 - one line to the parent, never a traceback
            conn.send(f"cannot record {Path(job[0]).name}: {type(e).__name__}: {e}")
