"""User-facing errors of satexp.

Every mistake a user can make (a bad spec, a bad argument, an unknown run)
raises a :class:`SatexpError` whose message is *one line* naming where the
mistake is (file and key, or the command-line argument) and what was
expected.  :func:`satexp.cli.main` prints it as ``satexp: error: <line>`` and
exits with status 2; no traceback is shown for these.
"""

from __future__ import annotations


class SatexpError(Exception):
    """A user error: one line, printed without a traceback."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class SpecError(SatexpError):
    """A mistake in an experiment spec (or a ``--set`` override).

    Parameters
    ----------
    where : str
        The file (``experiments/pendulum.toml``) or ``--set KEY=VALUE``.
    key : str
        Dotted key inside it, e.g. ``case.nn.params.nn.S``; may be empty.
    message : str
        What was expected / what is wrong.
    """

    def __init__(self, where: str, key: str, message: str) -> None:
        self.where = where
        self.key = key
        self.detail = message
        loc = f"{where}: {key}" if key else where
        super().__init__(f"{loc}: {message}")


class RunNotFound(SatexpError):
    """A run id (or prefix) that matches no run in the runs directory."""


class StorageError(SatexpError):
    """An OS, I/O, JSON or SQLite error: one line naming the path and the cause (exit status 1)."""

    exit_code = 1


class RegistryDamaged(StorageError):
    """The registry is truncated, not a database, or missing beside run folders.

    The message says what to run (``satexp registry rebuild``); nothing is
    recreated behind the user's back.
    """
