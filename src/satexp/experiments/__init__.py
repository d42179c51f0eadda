"""Experiments: the TOML specs, their figures and the metrics of a run.

* :mod:`~satexp.experiments.spec` -- load and validate ``<name>.toml``, resolve its cases;
* :mod:`~satexp.experiments.figures` -- the figures a spec asks for;
* :mod:`~satexp.experiments.metrics` -- the metrics of one case.

The shipped specs live in the checkout's top-level ``experiments/``; the wheel
and the sdist map that folder into the package as ``satexp/experiments/specs/``
(package data, ``setup.py``), so they are found from any directory after
``pip install`` too.  Discovery (this
module): ``$SATEXP_EXPERIMENTS`` (an ``os.pathsep``-separated list of
directories, searched first), then the package's ``specs/``.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import SatexpError
from .spec import ExperimentSpec, load_spec

ENV_EXPERIMENTS = "SATEXP_EXPERIMENTS"
def _specs_dir() -> Path:
    """The package's ``specs/`` in an installed wheel, else the checkout's ``experiments/``."""
    here = Path(__file__).resolve().parent
    packaged = here / "specs"
    if packaged.is_dir():
        return packaged
    return here.parents[2] / "experiments"


SPECS_DIR = _specs_dir()
"""The shipped experiment specs (``experiments/`` of the checkout; package data of a wheel)."""


def experiment_dirs() -> list[Path]:
    """Directories searched for ``<name>.toml``, in order.

    Returns
    -------
    list of Path
        ``$SATEXP_EXPERIMENTS`` entries, then the package's ``specs/`` (those that exist).
    """
    dirs: list[Path] = []
    env = os.environ.get(ENV_EXPERIMENTS, "")
    dirs += [Path(d) for d in env.split(os.pathsep) if d.strip()]
    for d in dirs:
        if not d.is_dir():
            why = "is a file" if d.exists() else "no such directory"
            raise SatexpError(f"${ENV_EXPERIMENTS}: {str(d)!r}: {why} (expected directories of <name>.toml specs, "
                              f"separated by {os.pathsep!r})")
    dirs.append(SPECS_DIR)
    seen: list[Path] = []
    for d in dirs:
        if d.is_dir() and d.resolve() not in [s.resolve() for s in seen]:
            seen.append(d)
    return seen


def find_experiments() -> dict[str, Path]:
    """Every experiment name -> its spec file (earlier directories win)."""
    out: dict[str, Path] = {}
    for d in experiment_dirs():
        for f in sorted(d.glob("*.toml")):
            out.setdefault(f.stem, f)
    return out


def experiment_path(name: str) -> Path:
    """The spec file of an experiment.

    Raises
    ------
    SatexpError
        Unknown experiment (the message lists the known ones).
    """
    found = find_experiments()
    if name not in found:
        known = ", ".join(found) or f"none (set ${ENV_EXPERIMENTS})"
        raise SatexpError(f"unknown experiment {name!r} (known: {known})")
    return found[name]


_LOADED: dict[tuple[str, str], ExperimentSpec] = {}


def load_experiment(name: str) -> ExperimentSpec:
    """Load and validate an experiment spec by name.

    A spec file loaded before in this process, unchanged since (same path and the same bytes: a
    modification time can repeat within the file system's clock tick), is not parsed and validated
    again: the report and ``satexp verdicts`` ask for the same spec hundreds of times.  Nothing
    modifies a loaded spec (its resolution copies).
    """
    import hashlib

    path = experiment_path(name)
    try:
        data = Path(path).read_bytes()
    except OSError:
        return load_spec(path)
    key = (str(Path(path).resolve()), hashlib.sha256(data).hexdigest())
    if key not in _LOADED:
        if len(_LOADED) > 64:
            _LOADED.clear()
        _LOADED[key] = load_spec(path)
    return _LOADED[key]
