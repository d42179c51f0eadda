"""The pendulum-type Brunovsky system (3.30), Sec. 3.5: parameters, metadata and reference ops.

x1' = x2,  x2' = f(x) + g tau,  f(x) = -a x1^3 - b x2  (a = 5, b = 2, g = 1).
C twin: ``csrc/sx_plant_pendulum.c`` (``SX_PLANT_PENDULUM``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ._base import Errors, PlantParams, Signal
from .linalg import Vec

NAME = "pendulum"
C_ENUM = "SX_PLANT_PENDULUM"
C_VALUE = 1
LABELS = (("x1", "rad"), ("x2", "rad/s"))
"""State names (``sx_plant_ops.labels``) with their units."""
SIGNALS: tuple[Signal, ...] = ()
BASE: dict[str, Any] = {}
"""The text's case on this plant: overrides of the :class:`~satexp.core.params.Params` defaults (Sec. 3.5)."""


@dataclass
class Pendulum(PlantParams):
    """Pendulum-type Brunovsky system (3.30): x1' = x2, x2' = -a x1^3 - b x2 + g tau."""

    NJ: ClassVar[int] = 1
    NX: ClassVar[int] = 2
    NU: ClassVar[int] = 1
    NFAST: ClassVar[int] = 0
    MODELS: ClassVar[tuple[str, ...]] = ("affine",)

    a: float = 5.0  # (3.30)
    b: float = 2.0  # (3.30)
    g: float = 1.0  # (3.30): g(x) = 1

    def validate(self, key: str) -> Errors:
        """Domain checks (the C core's plant check)."""
        return [([f"{key}.g"], f"{key}.g (input gain g of (3.30)) must be non-zero")] if self.g == 0 else []


TABLE = Pendulum
labels = tuple(n for n, _ in LABELS)
fast_in = 0


def f(p: Any, x: Vec) -> float:
    """f(x) = -a x1^3 - b x2 of (3.30)."""
    q = p.pendulum
    return -q.a * x[0] * x[0] * x[0] - q.b * x[1]


def init(p: Any) -> Vec:
    """Initial state [x1, x2]."""
    return [float(p.x0[0]), float(p.x0[1])]


def rhs(p: Any, t: float, x: Vec, u: Vec) -> Vec:
    """(3.30): [x2, f(x) + g tau]."""
    return [x[1], f(p, x) + p.pendulum.g * u[0]]


def inverse(p: Any, t: float, ref: Vec) -> Vec:
    """tau = (y_d'' - f(x_d)) / g."""
    return [(ref[2] - f(p, ref)) / p.pendulum.g]


def affine(p: Any, x: Vec) -> tuple[float, float]:
    """Model of the Brunovsky law: (f(x), g)."""
    return f(p, x), p.pendulum.g


lagrange = None
fast = None


def casadi_model(p: Any) -> Any:
    """The CasADi model of (3.30) for ``satexp floor``: x = [x1, x2], u = [tau] (:mod:`._casadi`)."""
    import numpy as np

    from ._casadi import CasadiModel, vertcat

    q = p.pendulum

    def rhs(t: Any, x: Any, u: Any) -> Any:  # (3.30)
        return vertcat(x[1], -q.a * x[0] * x[0] * x[0] - q.b * x[1] + q.g * u[0])

    return CasadiModel("pendulum", 2, 1, 1, rhs, np.array([p.x0[0], p.x0[1]], dtype=float))
