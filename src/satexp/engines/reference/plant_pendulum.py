"""The pendulum-type Brunovsky system (3.30), Sec. 3.5: the mirror of ``sx_plant_pendulum.c``.

x1' = x2,  x2' = f(x) + g tau,  f(x) = -a x1^3 - b x2  (a = 5, b = 2, g = 1).
"""

from __future__ import annotations

from ...core.params import Params
from .linalg import Vec

labels = ("x1", "x2")


def f(p: Params, x: Vec) -> float:
    """f(x) = -a x1^3 - b x2 of (3.30)."""
    q = p.pendulum
    return -q.a * x[0] * x[0] * x[0] - q.b * x[1]


def init(p: Params) -> Vec:
    """Initial state [x1, x2]."""
    return [float(p.x0[0]), float(p.x0[1])]


def rhs(p: Params, t: float, x: Vec, u: Vec) -> Vec:
    """(3.30): [x2, f(x) + g tau]."""
    return [x[1], f(p, x) + p.pendulum.g * u[0]]


def inverse(p: Params, t: float, ref: Vec) -> Vec:
    """tau = (y_d'' - f(x_d)) / g."""
    return [(ref[2] - f(p, ref)) / p.pendulum.g]


def affine(p: Params, x: Vec) -> tuple[float, float]:
    """Model of the Brunovsky law: (f(x), g)."""
    return f(p, x), p.pendulum.g


lagrange = None
