"""The filtered-error tracking law of Ch. 4 (and (6.12)-(6.23)): parameters, metadata and reference ops (C twin ``sx_law_lagrange.c``).

e = q_d - q (4.2), r = e' + Lambda e (4.3), fhat = M a + C b (4.5)/(6.15) or 0,
v = -(f_M + tau_M) r / ||r|| (4.14), w = fhat - v + Kv r (4.7), x_NN = [q_d, q_d',
e, e']; tuning law (4.15)/(6.23): W' = -S sigma r^T - k S ||r|| W.
"""

from __future__ import annotations

from typing import Any

from ._base import Errors, Field, PlantParams, Signal
from .linalg import Vec, norm

NAME = "lagrange"
C_ENUM = "SX_LAW_LAGRANGE"
C_VALUE = 2
NSTATE_PER_JOINT = 0
"""Continuous states per joint (``sx_law_ops.nstate``), checked against ``sx_sim_sizes`` at import."""
FIELDS: tuple[Field, ...] = ()
"""Its own fields of the ``controller`` table (``sx_controller_params``)."""
SIGNALS: tuple[Signal, ...] = ()


def available(pt: type[PlantParams]) -> bool:
    """A plant with a Lagrangian model (4.5)."""
    return "lagrange" in pt.MODELS


def validate(c: Any, key: str, nj: int) -> Errors:
    """Checks of its own fields (the C ops' ``check``)."""
    return []


def filtered_error(p: Any, e: Vec, ed: Vec) -> Vec:
    """r = e' + Lambda e, eq. (4.3) / (6.13)."""
    return [ed[j] + p.controller.lam[j] * e[j] for j in range(len(e))]


def robust(p: Any, r: Vec, nr: float) -> Vec:
    """v = -(f_M + tau_M) r / ||r||, eq. (4.14) (for one joint, -f_M sign(r), (6.22))."""
    c = p.controller
    if c.robust and nr > 0.0:
        return [-(c.fM + c.tauM) * r[j] / nr for j in range(len(r))]
    return [0.0] * len(r)


def w_4_7(p: Any, fhat: Vec, v: Vec, r: Vec) -> Vec:
    """Outer tracking law w = fhat - v + Kv r, eq. (4.7) (= (6.16))."""
    return [fhat[j] - v[j] + p.controller.Kv[j] * r[j] for j in range(len(r))]


def output(p: Any, plant: object, x: Vec, ref: Vec) -> dict[str, object]:
    """e, r, v, w, x_NN and the learning signal (a, c) of (4.15) for one sample."""
    c = p.controller
    nj = p.nj
    xd = list(ref[0: 2 * nj])  # [q_d, q_d']
    e = [ref[j] - x[j] for j in range(nj)]  # e = q_d - q (4.2)/(6.12)
    ed = [ref[nj + j] - x[nj + j] for j in range(nj)]
    r = filtered_error(p, e, ed)  # (4.3)/(6.13)
    if c.fhat:
        a = [ref[2 * nj + j] + c.lam[j] * ed[j] for j in range(nj)]
        b = [ref[nj + j] + c.lam[j] * e[j] for j in range(nj)]
        fhat = plant.lagrange(p, x, a, b)  # type: ignore[attr-defined]  # (4.5)/(6.15)
    else:
        fhat = [0.0] * nj  # Sec. 4.4: fhat = 0
    nr = norm(r)
    v = robust(p, r, nr)  # (4.14)/(6.22)
    w = w_4_7(p, fhat, v, r)  # (4.7)/(6.16)
    la = [-p.nn.S * r[j] if p.nn.on else 0.0 for j in range(nj)]  # (4.15)/(6.23)
    cc = p.nn.k * p.nn.S * nr if (p.nn.on and p.nn.emod) else 0.0
    return {"xd": xd, "e": e + ed, "r": r, "v": v, "w": w, "xnn": xd + e + ed, "a": la, "c": cc}
