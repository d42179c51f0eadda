"""Small dense operations, row-major, summed left to right: the mirror of ``sx_linalg.c``.

Vectors are plain lists of floats; every sum is taken in the order the C core
takes it (built with ``-ffp-contract=off``), so results agree bit for bit.
"""

from __future__ import annotations

import math

Vec = list[float]


class RhsError(ArithmeticError):
    """A right-hand side could not be evaluated (a singular mass matrix): a divergence."""


def mat_vec(A: Vec, m: int, n: int, x: Vec) -> Vec:
    """y = A x for row-major A [m x n] (``sx_mat_vec``)."""
    y = []
    for i in range(m):
        s = 0.0
        for j in range(n):
            s += A[i * n + j] * x[j]
        y.append(s)
    return y


def mat_tvec(A: Vec, m: int, n: int, x: Vec) -> Vec:
    """y = A^T x for row-major A [m x n] (``sx_mat_tvec``)."""
    y = [0.0] * n
    for i in range(m):
        for j in range(n):
            y[j] += A[i * n + j] * x[i]
    return y


def mat_mul(A: Vec, m: int, n: int, B: Vec, p: int) -> Vec:
    """C = A B, A [m x n], B [n x p], row-major (``sx_mat_mul``)."""
    C = []
    for i in range(m):
        for j in range(p):
            s = 0.0
            for k in range(n):
                s += A[i * n + k] * B[k * p + j]
            C.append(s)
    return C


def dot(a: Vec, b: Vec) -> float:
    """a . b, summed left to right (``sx_vec_dot``)."""
    s = 0.0
    for ai, bi in zip(a, b):
        s += ai * bi
    return s


def norm(a: Vec) -> float:
    """Euclidean norm; the Frobenius norm (2.2) of a flattened matrix (``sx_vec_norm``)."""
    return math.sqrt(dot(a, a))


def chol_solve(n: int, A: Vec, b: Vec) -> Vec | None:
    """Solve A x = b for a symmetric positive definite A [n x n] by Cholesky (``sx_chol_solve``).

    Returns None when A is not positive definite.
    """
    L = list(A)
    for j in range(n):
        d = L[j * n + j]
        for k in range(j):
            d -= L[j * n + k] * L[j * n + k]
        if not (d > 0.0) or not math.isfinite(d):
            return None
        d = math.sqrt(d)
        L[j * n + j] = d
        for i in range(j + 1, n):
            s = L[i * n + j]
            for k in range(j):
                s -= L[i * n + k] * L[j * n + k]
            L[i * n + j] = s / d
    x = list(b)
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i * n + k] * x[k]
        x[i] = s / L[i * n + i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k * n + i] * x[k]
        x[i] = s / L[i * n + i]
    return x


def sign(v: float) -> float:
    """Standard sign function with sign(0) = 0 (as in Appendix A)."""
    return float((v > 0.0) - (v < 0.0))
