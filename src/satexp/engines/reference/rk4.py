"""Classical RK4 step (Appendix A rk4()): the mirror of ``sx_rk4.c``."""

from __future__ import annotations

from collections.abc import Callable

from ...blocks.linalg import RhsError, Vec

__all__ = ["RhsError", "rk4_step"]


def rk4_step(f: Callable[[float, Vec], Vec], t: float, h: float, x: Vec) -> Vec:
    """x + h/6 (k1 + 2 k2 + 2 k3 + k4), with the sums in the order of ``sx_rk4_step``."""
    h2 = 0.5 * h
    k = f(t, x)
    acc = list(k)
    k = f(t + h2, [xi + h2 * ki for xi, ki in zip(x, k)])
    acc = [a + 2.0 * ki for a, ki in zip(acc, k)]
    k = f(t + h2, [xi + h2 * ki for xi, ki in zip(x, k)])
    acc = [a + 2.0 * ki for a, ki in zip(acc, k)]
    k = f(t + h, [xi + h * ki for xi, ki in zip(x, k)])
    h6 = h / 6.0
    return [xi + h6 * (a + ki) for xi, a, ki in zip(x, acc, k)]
