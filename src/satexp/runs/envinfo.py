"""Environment of a run (``env.json``): code version, packages, compiler, host, times.

Everything here is cheap (a few short subprocesses, cached per process), so
collecting it does not spoil the half-second budget of ``satexp run``.
"""

from __future__ import annotations

import datetime as _dt
import functools
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

PACKAGES = ("satexp", "numpy", "cffi", "rerun-sdk", "rich", "scipy", "pyarrow")


def now_iso() -> str:
    """Current local time, ISO 8601 with offset and microseconds."""
    return _dt.datetime.now().astimezone().isoformat(timespec="microseconds")


def _run(cmd: list[str], cwd: Path | None = None) -> str | None:
    try:
        out = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def source_root() -> Path:
    """Root of the checkout the package runs from (src/satexp/runs/../../..), or the working directory."""
    root = Path(__file__).resolve().parents[3]
    return root if (root / ".git").exists() else Path.cwd()


@functools.lru_cache(maxsize=1)
def git_info() -> dict[str, Any]:
    """Commit and dirty flag of the checkout (``None`` outside git / before the first commit).

    Returns
    -------
    dict
        ``commit`` (str or None), ``dirty`` (bool or None), ``root`` (str).
    """
    root = source_root()
    commit = _run(["git", "rev-parse", "HEAD"], root)
    status = _run(["git", "status", "--porcelain", "--untracked-files=no"], root)
    return {
        "commit": commit.strip() if commit else None,
        "dirty": (bool(status.strip()) if status is not None else None) if commit else None,
        "root": str(root),
    }


@functools.lru_cache(maxsize=1)
def compiler() -> str | None:
    """First line of ``cc --version`` (the compiler that built the C core, by default)."""
    cc = os.environ.get("CC", "cc")
    out = _run([cc, "--version"])
    return out.splitlines()[0].strip() if out else None


@functools.lru_cache(maxsize=1)
def packages() -> dict[str, str | None]:
    """Installed versions of the packages a run depends on (``None`` if absent)."""
    from importlib import metadata  # lazy: ~10 ms of import

    out: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


_PREFETCH: list[Any] = []


def prefetch() -> None:
    """Start gathering the slow parts of :func:`collect` (the compiler, package versions: a subprocess and
    metadata scans, ~20-80 ms) on a background thread, so they overlap the computation; :func:`collect` waits
    for it.  Once per process."""
    import threading

    if _PREFETCH:
        return

    def work() -> None:  # (git_info is needed at once, for the registry row: not here)
        compiler()
        packages()

    t = threading.Thread(target=work, name="satexp-envinfo", daemon=True)
    _PREFETCH.append(t)
    t.start()


def _wait_prefetch() -> None:
    for t in _PREFETCH:
        t.join()


def core_version() -> str | None:
    """Version string of the built C core, if loaded."""
    mod = sys.modules.get("satexp.engines.cbinding")
    lib = getattr(mod, "lib", None)
    if lib is None:
        return None
    v = getattr(lib, "SX_VERSION", None)
    if isinstance(v, bytes):
        return v.decode()
    return v if isinstance(v, str) else None


def _pid_start() -> int | None:
    from .durable import proc_start

    return proc_start(os.getpid())


def collect(started: str, finished: str | None = None, status: str = "running",
            argv: list[str] | None = None) -> dict[str, Any]:
    """The ``env.json`` document of a run.

    Parameters
    ----------
    started, finished : str
        ISO times.
    status : str
        Run status.
    argv : list of str, optional
        The command line.

    Returns
    -------
    dict
    """
    from .._version import __version__

    _wait_prefetch()  # (the cached values, computed once, on the prefetch thread when there is one)
    return {
        "satexp": __version__,
        "core": core_version(),
        "git": git_info(),
        "packages": packages(),
        "python": sys.version.split()[0],
        "python_impl": platform.python_implementation(),
        "compiler": compiler(),
        "host": platform.node(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "pid": os.getpid(),
        "pid_start": _pid_start(),
        "cwd": os.getcwd(),
        "argv": list(argv) if argv is not None else list(sys.argv),
        "started": started,
        "finished": finished,
        "status": status,
    }
