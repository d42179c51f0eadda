"""Durable files, one-line OS errors, and signals that stop a run cleanly.

* :func:`atomic_write` / :func:`write_json` / :func:`write_npz` -- a file is
  written to a temporary name in its directory, fsynced, renamed over its
  final name, and the directory is fsynced: after a crash a file is either
  absent or complete, never a prefix.
* :func:`os_error` -- an :class:`OSError` (or :class:`sqlite3.Error`) as one
  line naming the path and the cause (``ENOSPC`` named as such).
* :func:`terminate_as_interrupt` -- SIGTERM (what ``timeout`` and job
  schedulers send) raises :class:`Terminated`, a :class:`KeyboardInterrupt`,
  so it takes the same path as Ctrl-C.
* :func:`deferred_interrupts` -- SIGINT/SIGTERM are held while a run's files
  are written, and delivered once they are complete.
"""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import socket
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import StorageError

HOST = socket.gethostname()


class Terminated(KeyboardInterrupt):
    """SIGTERM, delivered as a :class:`KeyboardInterrupt` (same clean-up path as Ctrl-C)."""


def os_error(path: Path | str, e: BaseException, doing: str = "") -> StorageError:
    """One-line :class:`StorageError` for an OS/I/O error on ``path``.

    Parameters
    ----------
    path : Path or str
        The file or directory concerned.
    e : BaseException
        The error (``OSError``, ``sqlite3.Error``, ``ValueError`` from JSON, ...).
    doing : str
        What was being done (``"writing"``, ``"reading"``), for the message.

    Returns
    -------
    StorageError
    """
    what = f"{doing} {path}" if doing else str(path)
    if isinstance(e, OSError) and e.errno is not None:
        name = errno.errorcode.get(e.errno, str(e.errno))
        cause = f"{name}: {os.strerror(e.errno)}"
        if e.errno == errno.ENOSPC:
            cause = "ENOSPC: no space left on device"
        elif e.errno == errno.EROFS:
            cause = "EROFS: read-only file system"
        return StorageError(f"{what}: {cause}")
    msg = str(e) or type(e).__name__
    low = msg.lower()
    if "disk is full" in low or "database or disk is full" in low:
        return StorageError(f"{what}: ENOSPC: no space left on device ({msg})")
    if "readonly" in low or "read-only" in low:
        return StorageError(f"{what}: read-only ({msg})")
    return StorageError(f"{what}: {type(e).__name__}: {msg}")


def fsync_dir(d: Path) -> None:
    """fsync a directory, so a rename inside it is durable (no-op where unsupported)."""
    try:
        fd = os.open(d, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write(path: Path, write: Callable[[io.BufferedWriter], None], sync_dir: bool = True) -> None:
    """Write ``path`` durably: temporary name, fsync, rename, fsync the directory.

    Parameters
    ----------
    path : Path
    write : callable
        ``write(f)`` writes the content to the binary file ``f``.
    sync_dir : bool
        Fsync the directory after the rename (default).  False: the caller writes several files into one
        directory and fsyncs it once after the last (:func:`fsync_dir`), before anything points at them.

    Raises
    ------
    StorageError
        Any OS error (the temporary file is removed).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        if sync_dir:
            fsync_dir(path.parent)
    except OSError as e:
        _unlink_quiet(tmp)
        raise os_error(path, e, "writing") from None
    except BaseException:
        _unlink_quiet(tmp)
        raise


def _unlink_quiet(p: Path) -> None:
    try:
        p.unlink()
    except OSError:
        pass


def _write_all(f: Any, data: bytes) -> None:
    f.write(data)


def write_json(path: Path, doc: Any, indent: int | None = 2, sync_dir: bool = True) -> None:
    """:func:`atomic_write` of a JSON document (NaN/inf are refused); ``indent=None``: compact, C-encoded."""
    data = (json.dumps(doc, indent=indent, allow_nan=False) + "\n").encode("utf-8")
    atomic_write(path, lambda f: _write_all(f, data), sync_dir=sync_dir)


def write_npz(path: Path, arrays: dict[str, np.ndarray], sync_dir: bool = True) -> None:
    """:func:`atomic_write` of an ``.npz`` archive (uncompressed)."""
    atomic_write(path, lambda f: np.savez(f, **arrays), sync_dir=sync_dir)  # type: ignore[arg-type]


def read_json_file(path: Path, missing_ok: bool = True) -> dict[str, Any]:
    """Load a JSON object; ``{}`` when absent and ``missing_ok``.

    Raises
    ------
    StorageError
        Unreadable, not UTF-8, not JSON, or not an object: one line naming the path.
    """
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except FileNotFoundError:
        if missing_ok:
            return {}
        raise StorageError(f"reading {path}: no such file") from None
    except OSError as e:
        raise os_error(path, e, "reading") from None
    except UnicodeDecodeError as e:
        raise StorageError(f"reading {path}: not UTF-8 ({e.reason} at byte {e.start})") from None
    try:
        doc = json.loads(text)
    except ValueError as e:
        raise StorageError(f"reading {path}: corrupt JSON ({e})") from None
    if not isinstance(doc, dict):
        raise StorageError(f"reading {path}: corrupt JSON (expected an object, got {type(doc).__name__})")
    return doc


def proc_start(pid: int) -> int | None:
    """Start time of a process (``/proc/PID/stat`` field 22, clock ticks since boot), ``None`` if unknown.

    With the PID it identifies a process: a PID reused by another process
    has another start time.  ``None`` where there is no ``/proc`` (macOS),
    or the process is gone or a zombie.
    """
    try:
        with open(f"/proc/{int(pid)}/stat", "rb") as f:
            text = f.read().decode("ascii", "replace")
    except (OSError, ValueError):
        return None
    fields = text[text.rfind(")") + 2:].split()  # the name (field 2) may hold spaces and parentheses
    if len(fields) < 20 or fields[0] == "Z":
        return None
    try:
        return int(fields[19])
    except ValueError:  # pragma: no cover
        return None


def pid_alive(pid: int, start: int | None = None) -> bool:
    """Whether the process with this id (and, when given, this start time) exists on this host.

    Parameters
    ----------
    pid : int
    start : int, optional
        Its start time as recorded by :func:`proc_start`: a live process
        with another start time is another process (the PID was reused).
        Ignored where ``/proc`` is absent.
    """
    if pid <= 0:
        return False
    if start is not None and os.path.isdir("/proc/self"):
        return proc_start(pid) == start
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    except OSError:  # pragma: no cover
        return False
    return True


def _raise_terminated(signum: int, frame: Any) -> None:
    raise Terminated(f"signal {signum}")


def terminate_as_interrupt() -> None:
    """Make SIGTERM raise :class:`Terminated` in the main thread (idempotent; main thread only)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_terminated)


_HELD: list[list[int]] = []  # signals held by the active deferred_interrupts blocks (innermost last)


def _raise_for(signum: int) -> None:
    if signum == signal.SIGTERM:
        raise Terminated(f"signal {signum}")
    raise KeyboardInterrupt


@contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold SIGINT and SIGTERM while the block runs; deliver them after it.

    Used while a run is registered and its files are written, so an
    interrupt never leaves a run half-written or a row half-updated: the
    block completes, then the interrupt is raised (:class:`KeyboardInterrupt`
    or :class:`Terminated`).  :func:`interruptible` opens a window inside it
    (the computation).  Outside the main thread this is a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        got.append(signum)

    old_int = signal.signal(signal.SIGINT, hold)
    old_term = signal.signal(signal.SIGTERM, hold)
    _HELD.append(got)
    try:
        yield
    finally:
        _HELD.pop()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    if got:
        _raise_for(got[0])


def pending_interrupt() -> bool:
    """Whether a signal is being held by the innermost :func:`deferred_interrupts` block."""
    return bool(_HELD and _HELD[-1])


@contextmanager
def interruptible() -> Iterator[None]:
    """Inside :func:`deferred_interrupts`: let SIGINT/SIGTERM raise at once (a held one is raised on entry)."""
    if threading.current_thread() is not threading.main_thread() or not _HELD:
        yield
        return
    got = _HELD[-1]
    if got:
        _raise_for(got.pop(0))
    old_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    old_term = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)


# ------------------------------------------------------------------ locks of a runs directory
LOCK_FILE = ".registry.lock"
REBUILD_LOCK_FILE = ".registry.rebuild.lock"
WRITER_WAIT_S = 120.0  # how long a writer waits for a rebuild to finish
_WRITERS: dict[str, list[int]] = {}  # runs dir -> [fd, depth] of this process's shared lock
_WRITERS_LOCK = threading.Lock()


def lock_holders(path: Path) -> list[int]:
    """PIDs holding a ``flock`` on ``path`` (from ``/proc/locks``; empty where unknown)."""
    try:
        st = os.stat(path)
        with open("/proc/locks") as f:
            lines = f.read().splitlines()
    except OSError:
        return []
    pids = []
    for line in lines:
        parts = line.split()
        if "->" in parts or len(parts) < 6:
            continue
        try:
            pid = int(parts[4])
            dev_ino = parts[5].split(":")
            ino = int(dev_ino[2])
        except (ValueError, IndexError):
            continue
        if ino == st.st_ino and pid not in pids:
            pids.append(pid)
    return pids


def _open_lock(path: Path) -> int | None:
    try:
        return os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError:
        return None


@contextmanager
def writer_lock(runs_dir: Path, wait_s: float | None = None) -> Iterator[None]:
    """Hold the runs directory's shared writer lock (``.registry.lock``) while the block runs.

    Every run, sweep and registry write transaction holds it; ``satexp
    registry rebuild`` takes it exclusively, so it waits for (or refuses)
    writers, and writers wait for it.  Re-entrant within a process.  Where
    the lock file cannot be created (a read-only runs directory) the block
    runs unlocked: its writes fail with their own one-line error.

    Raises
    ------
    StorageError
        A rebuild held the lock for longer than ``wait_s`` (default
        :data:`WRITER_WAIT_S`).
    """
    import fcntl

    key = os.path.abspath(runs_dir)
    with _WRITERS_LOCK:
        held = _WRITERS.get(key)
        if held is not None:
            held[1] += 1
    if held is None:
        path = Path(runs_dir) / LOCK_FILE
        fd = _open_lock(path) if Path(runs_dir).is_dir() else None
        if fd is None:
            yield
            return
        got: bool | None
        try:
            got = _flock_wait(fd, fcntl.LOCK_SH, WRITER_WAIT_S if wait_s is None else wait_s, 0.05)
        except OSError:  # a file system without flock: unlocked
            os.close(fd)
            got = None
        if got is None:
            yield
            return
        if not got:
            os.close(fd)
            raise StorageError(f"{runs_dir}: a `satexp registry rebuild` is running "
                               f"({_who(Path(runs_dir) / REBUILD_LOCK_FILE)}); try again when it is done")
        held = [fd, 1]
        with _WRITERS_LOCK:
            _WRITERS[key] = held
    try:
        yield
    finally:
        with _WRITERS_LOCK:
            held[1] -= 1
            if held[1] == 0:
                _WRITERS.pop(key, None)
                _release(held[0])


def _flock_wait(fd: int, mode: int, wait_s: float, poll_s: float) -> bool:
    """Take the ``flock`` ``mode`` (``fcntl.LOCK_SH`` or ``fcntl.LOCK_EX``) on ``fd``, polling.

    Parameters
    ----------
    fd : int
        Open lock file.
    mode : int
        ``fcntl.LOCK_SH`` (a writer) or ``fcntl.LOCK_EX`` (a rebuild).
    wait_s : float
        Give up once this many seconds have passed and the lock is still held elsewhere.
    poll_s : float
        Seconds between tries.

    Returns
    -------
    bool
        True: held; False: still held elsewhere after ``wait_s``.

    Raises
    ------
    OSError
        The file system has no ``flock`` (anything but :class:`BlockingIOError`).
    """
    import fcntl
    import time

    deadline = time.monotonic() + wait_s
    while True:
        try:
            fcntl.flock(fd, mode | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            if time.monotonic() > deadline:
                return False
            time.sleep(poll_s)


def _release(fd: int) -> None:
    import fcntl

    try:
        fcntl.flock(fd, fcntl.LOCK_UN)  # also for forked children sharing the open file
    except OSError:  # pragma: no cover
        pass
    os.close(fd)


def _who(path: Path) -> str:
    try:
        text = path.read_text().strip()
    except OSError:
        text = ""
    pids = lock_holders(path)
    if pids:
        return "PID " + ", ".join(str(p) for p in pids)
    return f"PID {text}" if text.isdigit() else "another process"


@contextmanager
def exclusive_lock(runs_dir: Path, wait_s: float) -> Iterator[None]:
    """One rebuild at a time, and no writer while it runs (see :func:`writer_lock`).

    Takes ``.registry.rebuild.lock`` (refused at once if another rebuild
    holds it), then ``.registry.lock`` exclusively, waiting up to ``wait_s``
    seconds for the runs and sweeps writing to finish.

    Raises
    ------
    StorageError
        Another rebuild is running, or writers are still active after ``wait_s``
        (one line with their PIDs); nothing was changed.
    """
    import fcntl

    runs_dir = Path(runs_dir)
    rpath = runs_dir / REBUILD_LOCK_FILE
    rfd = _open_lock(rpath)
    if rfd is None:
        try:
            rpath.touch()
        except OSError as e:
            raise os_error(rpath, e, "creating the lock") from None
        raise StorageError(f"{rpath}: cannot open the lock")  # pragma: no cover
    try:
        try:
            fcntl.flock(rfd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StorageError(f"{runs_dir}: another `satexp registry rebuild` is running ({_who(rpath)}); "
                               "nothing was changed") from None
        os.ftruncate(rfd, 0)
        os.pwrite(rfd, str(os.getpid()).encode(), 0)
        wpath = runs_dir / LOCK_FILE
        wfd = _open_lock(wpath)
        if wfd is None:
            raise StorageError(f"{wpath}: cannot create the lock file (read-only runs directory?)")
        try:
            if not _flock_wait(wfd, fcntl.LOCK_EX, wait_s, 0.1):
                pids = [p for p in lock_holders(wpath) if p != os.getpid()]
                who = f"PID {', '.join(map(str, pids))}" if pids else "another process"
                raise StorageError(
                    f"{runs_dir}: a run or sweep is writing ({who}); waited {wait_s:g} s; nothing was "
                    "changed; rebuild when it is done (or stop it), or wait longer with --wait")
            try:
                yield
            finally:
                fcntl.flock(wfd, fcntl.LOCK_UN)
        finally:
            os.close(wfd)
    finally:
        try:
            fcntl.flock(rfd, fcntl.LOCK_UN)
        except OSError:  # pragma: no cover
            pass
        os.close(rfd)
