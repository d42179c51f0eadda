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


def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists on this host."""
    if pid <= 0:
        return False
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
