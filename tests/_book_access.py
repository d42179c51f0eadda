"""The one place where the book-fidelity tests touch satexp.

Tests in test_book_numbers.py, test_weight_draws.py, test_tuning_laws.py and
the shipped-spec oracles of test_oracles.py import satexp ONLY through this
module, and read Params fields ONLY through :func:`get` / :func:`put`:

* a module move (satexp.params -> satexp.core.params, ...) is fixed in the
  ``_import`` calls below (the new path is tried first, then the old one);
* a re-nesting of the Params fields (``p.Kv`` -> ``p.controller.Kv``) is fixed
  in the :data:`FIELD` table: stable semantic name -> today's attribute path
  (dotted for nested dataclasses).
"""

from __future__ import annotations

import dataclasses
import importlib
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:  # a checkout without `pip install -e .`
    sys.path.insert(0, str(ROOT / "src"))


def _import(*names: str) -> ModuleType:
    """The first of ``names`` that imports (new layout first, then the old one)."""
    errors = []
    for name in names:
        try:
            return importlib.import_module(name)
        except ImportError as exc:
            errors.append(f"{name}: {exc}")
    raise ImportError("none of these satexp modules imports: " + "; ".join(errors))


def _attr(name: str, *modules: str) -> Any:
    """Attribute ``name`` of the first module of ``modules`` that imports and has it."""
    errors = []
    for m in modules:
        try:
            mod = importlib.import_module(m)
        except ImportError as exc:
            errors.append(f"{m}: {exc}")
            continue
        if hasattr(mod, name):
            return getattr(mod, name)
        errors.append(f"{m} has no {name!r}")
    raise ImportError(f"{name} not found: " + "; ".join(errors))


params_mod = _import("satexp.core.params", "satexp.params")
spec_mod = _import("satexp.experiments.spec", "satexp.spec")
weights_mod = _import("satexp.core.weights", "satexp.weights")
reference_mod = _import("satexp.engines.reference", "satexp.reference")
cbinding_mod = _import("satexp.engines.cbinding", "satexp.engine")
blocks_mod = _import("satexp.blocks")

Params = params_mod.Params
load_spec = spec_mod.load_spec
Weights = weights_mod.Weights
draw = weights_mod.draw
draw_appendix = weights_mod.draw_appendix
weights_for = weights_mod.weights_for
simulate = _attr("simulate", "satexp.engines", "satexp.engines.cbinding", "satexp.engine")
engine_available = _attr("available", "satexp.engines", "satexp.engines.cbinding", "satexp.engine")


def require_core() -> None:
    """Fail (not skip) when the C binding has not been built."""
    if not engine_available():
        pytest.fail("the C core is not built: run `make` first")


# ------------------------------------------------------------- Params fields
# stable semantic name -> today's attribute path on Params.
FIELD: dict[str, str] = {
    # loop structure and sampling
    "plant": "plant",
    "law": "controller.law",
    "dt": "dt",
    "t_final": "t_final",
    "open_loop": "controller.open_loop",
    "bound": "bound",
    # actuator (1.1)
    "act_kind": "actuator.kind",
    "tau_max": "actuator.tau_max",
    "tau_min": "actuator.tau_min",
    "slope": "actuator.slope",
    # other actuator models (Sec. 1.1, 3.4, 7.2; issue #8)
    "dz_right": "actuator.dz_right",
    "dz_left": "actuator.dz_left",
    "dz_slope_right": "actuator.dz_slope_right",
    "dz_slope_left": "actuator.dz_slope_left",
    "backlash": "actuator.backlash",
    "rate": "actuator.rate",
    "t_fail": "actuator.t_fail",
    # desired trajectory
    "ref_kind": "reference.kind",
    "ref_amp": "reference.amp",
    "ref_omega": "reference.omega",
    "ref_phase": "reference.phase",
    "ref_theta_f": "reference.theta_f",
    "ref_T": "reference.T",
    # pendulum (3.30)
    "pend_a": "pendulum.a",
    "pend_b": "pendulum.b",
    "pend_g": "pendulum.g",
    # two-link arm (4.25), (4.27)
    "m1": "twolink.m1",
    "m2": "twolink.m2",
    "l1": "twolink.l1",
    "l2": "twolink.l2",
    "td_amp": "twolink.td_amp",
    "td_omega": "twolink.td_omega",
    # flexible link (Appendix A)
    "flex_d": "flexible.d",
    "flex_g": "flexible.g",
    "eps": "flexible.eps",
    "AF": "flexible.AF",
    "BF": "flexible.BF",
    "KffT_inv": "flexible.KffT_inv",
    "Hff_inv": "flexible.Hff_inv",
    "Vfr": "flexible.Vfr",
    "Bf": "flexible.Bf",
    # flexible link, the coupled arm (6.45)
    "arm_M": "flexible_arm.M",
    "arm_D": "flexible_arm.D",
    "arm_K": "flexible_arm.K",
    "arm_B": "flexible_arm.B",
    "arm_qf0": "flexible_arm.qf0",
    "arm_qf_dot0": "flexible_arm.qf_dot0",
    # initial conditions
    "x0": "x0",
    "zeta0": "flexible.zeta0",
    "zeta_hat0": "fast.zeta_hat0",
    "uF0": "fast.uF0",
    # tracking loop
    "Kv": "controller.Kv",
    "lam": "controller.lam",
    "fhat": "controller.fhat",
    "robust": "controller.robust",
    "fM": "controller.fM",
    "tauM": "controller.tauM",
    # PID law and its anti-windup scheme (Sec. 1.2; issue #8)
    "antiwindup": "controller.antiwindup",
    "Ki": "controller.Ki",
    "Tt": "controller.Tt",
    "Kdz": "controller.Kdz",
    "u_min": "controller.u_min",
    "u_max": "controller.u_max",
    # NN (NN_R)
    "nn_on": "nn.on",
    "nn_emod": "nn.emod",
    "nn_L": "nn.n_hidden",
    "nn_S": "nn.S",
    "nn_k": "nn.k",
    "nn_v_range": "nn.v_range",
    "nn_v0_range": "nn.v0_range",
    # fast loop and NN_F
    "fast_on": "fast.on",
    "KF": "fast.KF",
    "robust_F": "fast.robust",
    "epsM": "fast.epsM",
    "fast_err": "fast.err",
    "fast_estimator": "fast.estimator",
    "nnf_on": "nnf.on",
    "nnf_emod": "nnf.emod",
    "nnf_L": "nnf.n_hidden",
    "nnf_Gamma": "nnf.S",
    "nnf_h": "nnf.k",
    "nnf_v_range": "nnf.v_range",
    "nnf_v0_range": "nnf.v0_range",
}
# Fields nobody typed a name for (a new block kind's): their Params path is their name.  The book
# tests need no hand edit for a new kind -- its fields are NA wherever the kind is not live
# (:func:`unused`), and its own cases are the kind's (see test_book_numbers.py).
FIELD_TYPED = dict(FIELD)
# derived sizes (read-only properties today)
DERIVED: dict[str, str] = {
    "nj": "nj",
    "nx": "nx",
    "nn_in": "nn_in",
    "nnf_in": "nnf_in",
    "n_samples": "n_samples",
}


def _derive_fields() -> None:
    named = set(FIELD.values())
    for path in leaf_paths():
        if path not in named:
            FIELD[path] = path


def unused(p: Any) -> set[str]:
    """Semantic names of the fields case ``p`` does not use: those of the block kinds it does not run
    (:func:`satexp.blocks.unused_fields`, from the registry)."""
    paths = blocks_mod.unused_fields(p)
    return {name for name, path in FIELD.items() if path in paths}


def kinds(p: Any) -> tuple[str, str, str]:
    """(plant, actuator kind, law) of a case."""
    return (p.plant, p.actuator.kind, p.controller.law)


def _path(name: str) -> str:
    if name in FIELD:
        return FIELD[name]
    if name in DERIVED:
        return DERIVED[name]
    raise KeyError(f"no Params accessor named {name!r} in tests/_book_access.py FIELD/DERIVED")


def get(p: Any, name: str) -> Any:
    """Value of the Params field with semantic name ``name``."""
    obj = p
    for part in _path(name).split("."):
        obj = getattr(obj, part)
    return obj


def put(p: Any, name: str, value: Any) -> None:
    """Set the Params field with semantic name ``name`` (in place)."""
    if name in DERIVED:
        raise KeyError(f"{name!r} is derived, it cannot be set")
    parts = _path(name).split(".")
    obj = p
    for part in parts[:-1]:
        obj = getattr(obj, part)
    setattr(obj, parts[-1], value)


def leaf_paths(obj: Any = None, prefix: str = "") -> list[str]:
    """Every leaf attribute path of Params (nested dataclasses walked)."""
    if obj is None:
        obj = Params()
    out: list[str] = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(v):
            out += leaf_paths(v, path + ".")
        else:
            out.append(path)
    return out


_derive_fields()


# ------------------------------------------------------------------ specs
def specs_dir() -> Path:
    """The folder of the shipped specs: the package's ``SPECS_DIR`` (the checkout's experiments/,
    or the package data satexp/experiments/specs of a wheel)."""
    candidates = []
    try:
        d = getattr(importlib.import_module("satexp.experiments"), "SPECS_DIR", None)
    except ImportError:
        d = None
    if d is not None:
        candidates.append(Path(d))
    candidates += [ROOT / "experiments", ROOT / "src" / "satexp" / "experiments" / "specs"]
    for c in candidates:
        if c.is_dir() and any(c.glob("*.toml")):
            return c
    raise FileNotFoundError(f"no shipped experiment specs in any of {[str(c) for c in candidates]}")


def shipped_spec_paths() -> dict[str, Path]:
    """name -> path of every shipped spec (never empty: a missing folder is an error, not a skip)."""
    return {f.stem: f for f in sorted(specs_dir().glob("*.toml"))}


def resolve_cases(name: str) -> dict[str, Any]:
    """case name -> resolved Params of the shipped spec ``name``."""
    return load_spec(shipped_spec_paths()[name]).resolve()


def spec_seed(name: str) -> Any:
    """The default seed of the shipped spec ``name`` ([experiment].seed)."""
    return load_spec(shipped_spec_paths()[name]).meta.seed


# ------------------------------------------------------------------ weights
def with_initial_weights(w: Any, W0: np.ndarray, WF0: np.ndarray | None = None) -> Any:
    """Copy of Weights ``w`` with the initial second layers replaced."""
    kw = {"W0": np.ascontiguousarray(W0, dtype=np.float64)}
    if WF0 is not None:
        kw["WF0"] = np.ascontiguousarray(WF0, dtype=np.float64)
    return dataclasses.replace(w, **kw)
