"""The tracking law of Ch. 3 for a plant in Brunovsky form: parameters, metadata and reference ops (C twin ``sx_law_brunovsky.c``).

e = x - x_d (3.3), r = K^T e with K = [k1, 1] (3.4), Y_d = -y_d'' + k1 e2 (3.5),
v = -f_M sign(r) (3.17), w = (-fhat - Y_d + v - Kv r) / g (3.9), x_NN = [x_d, e]
(Sec. 3.3); tuning law (3.18): W' = S sigma r g - k S |r| W.
"""

from __future__ import annotations

from typing import Any

from ._base import Errors, Field, PlantParams, Signal
from .linalg import Vec, sign

NAME = "brunovsky"
C_ENUM = "SX_LAW_BRUNOVSKY"
C_VALUE = 1
NSTATE_PER_JOINT = 0
"""Continuous states per joint (``sx_law_ops.nstate``), checked against ``sx_sim_sizes`` at import."""
FIELDS: tuple[Field, ...] = ()
"""Its own fields of the ``controller`` table (``sx_controller_params``)."""
SIGNALS: tuple[Signal, ...] = ()


def available(pt: type[PlantParams]) -> bool:
    """A plant with an affine model (3.9) and one joint."""
    return "affine" in pt.MODELS and pt.NJ == 1


def validate(c: Any, key: str, nj: int) -> Errors:
    """Checks of its own fields (the C ops' ``check``)."""
    return []


def filtered_error(k1: float, e: Vec) -> float:
    """r = K^T e with K = [k1, 1], eq. (3.4)."""
    return k1 * e[0] + e[1]


def Yd(k1: float, e: Vec, ydd: float) -> float:
    """Y_d = -y_d^(n) + k1 e2, eq. (3.5) with n = 2."""
    return -ydd + k1 * e[1]


def robust(p: Any, r: float) -> float:
    """v = -f_M sign(r), eq. (3.17) (and (6.22))."""
    c = p.controller
    return -c.fM * sign(r) if c.robust else 0.0


def w_3_9(p: Any, fhat: float, yd: float, v: float, r: float, g: float) -> float:
    """Tracking law w = (-fhat - Y_d + v - Kv r) / g, eq. (3.9)."""
    return (-fhat - yd + v - p.controller.Kv[0] * r) / g


def output(p: Any, plant: object, x: Vec, ref: Vec) -> dict[str, object]:
    """e, r, v, w, x_NN and the learning signal (a, c) of (3.18) for one sample."""
    c = p.controller
    f, g = plant.affine(p, x)  # type: ignore[attr-defined]
    k1 = c.lam[0]
    xd = [ref[0], ref[1]]  # x_d = [y_d, y_d'] (3.2)
    e = [x[0] - ref[0], x[1] - ref[1]]  # (3.3)
    r = filtered_error(k1, e)  # (3.4)
    fhat = f if c.fhat else 0.0  # (3.10)
    v = robust(p, r)  # (3.17)
    w = w_3_9(p, fhat, Yd(k1, e, ref[2]), v, r, g)  # (3.9)
    a = [p.nn.S * g * r if p.nn.on else 0.0]  # (3.18)
    cc = p.nn.k * p.nn.S * abs(r) if (p.nn.on and p.nn.emod) else 0.0
    return {"xd": xd, "e": e, "r": [r], "v": [v], "w": [w], "xnn": xd + e, "a": a, "c": cc}
