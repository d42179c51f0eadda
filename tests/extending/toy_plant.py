"""The toy plant of docs/extending.md, the ONE Python file it needs (satexp/blocks/plant_toy.py).

x1' = x2, x2' = -b x2 + tau, z' = a (x1 - z): a one-joint plant in Brunovsky
form with a third state (a sensor lag) that the laws do not track; it shows
up as the signal ``z`` through ``SIGNALS`` alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from ._base import Errors, PlantParams, Signal
from .linalg import Vec

NAME = "toy"
C_ENUM = "SX_PLANT_TOY"
C_VALUE = 5
LABELS = (("x1", "rad"), ("x2", "rad/s"), ("z", "rad"))
SIGNALS: tuple[Signal, ...] = (Signal("z", "plant", ("z",), "rad", "sensor-lag state z' = a (x1 - z)", state=2),)
BASE: dict[str, Any] | None = None


@dataclass
class Toy(PlantParams):
    """x1' = x2, x2' = -b x2 + tau, z' = a (x1 - z)."""

    NJ: ClassVar[int] = 1
    NX: ClassVar[int] = 3
    NU: ClassVar[int] = 1
    NFAST: ClassVar[int] = 0
    MODELS: ClassVar[tuple[str, ...]] = ("affine",)

    a: float = 2.0
    b: float = 1.0
    z0: float = 0.0

    def validate(self, key: str) -> Errors:
        """a > 0."""
        return [] if self.a > 0 else [([f"{key}.a"], f"{key}.a must be > 0, got {self.a!r}")]


TABLE = Toy
labels = tuple(n for n, _ in LABELS)
fast_in = 0
lagrange = None
fast = None


def init(p: Any) -> Vec:
    """[x1, x2, z0]."""
    return [float(p.x0[0]), float(p.x0[1]), float(p.toy.z0)]


def rhs(p: Any, t: float, x: Vec, u: Vec) -> Vec:
    """The three states' derivatives."""
    return [x[1], -p.toy.b * x[1] + u[0], p.toy.a * (x[0] - x[2])]


def inverse(p: Any, t: float, ref: Vec) -> Vec:
    """tau = y_d'' - f(y_d'), f = -b x2."""
    return [ref[2] - -p.toy.b * ref[1]]


def affine(p: Any, x: Vec) -> tuple[float, float]:
    """(f, g) = (-b x2, 1)."""
    return -p.toy.b * x[1], 1.0
