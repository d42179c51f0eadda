"""CasADi models of the plants, for the optimal-control floor (:mod:`satexp.optimize.floor`).

Each model is the same right-hand side as the reference engine's plant module
(``satexp/engines/reference/plant_*.py``, the mirror of ``csrc/sx_plant_*.c``),
written once more in CasADi's symbolic algebra so that IPOPT gets exact
derivatives.  ``tests/test_optimize_models.py`` checks every model against the
reference engine's ``rhs`` at random states, inputs and times (to ~1e-12), which
keeps this second copy honest.  (These models belong beside each block's own
module once the blocks live in one place; see the report of issue 15.)

A model is the *optimised* part of the plant:

* ``pendulum`` (3.30): x = [x1, x2], u = [tau];
* ``twolink`` (4.1), (4.25), with the disturbance (4.27) as a function of t:
  x = [q1, q2, q1', q2'], u = [tau1, tau2];
* ``flexible`` (the reduced model of Appendix A): only the slow loop
  q_r'' = -d q_r' + g tau (6.6); the fast subsystem (6.8) is driven by its own
  channel tau_F and never reaches q_r, so it cannot change the position error;
  x = [q_r, q_r'], u = [tau];
* ``flexible_arm`` (6.45): M q'' + D q' + K q = B tau, x = [q_r, q_r', q_f1,
  q_f2, q_f1', q_f2'], u = [tau] (the one joint torque).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..core.params import Params

FLOOR_PLANTS = ("pendulum", "twolink", "flexible", "flexible_arm")


@dataclass
class Model:
    """A plant as the floor sees it.

    Attributes
    ----------
    plant : str
    nx, nu, nj : int
        States, inputs, position components (the first ``nj`` states).
    rhs : callable
        ``rhs(t, x, u)`` on CasADi symbols (or numbers) -> the state derivative (casadi).
    x0 : ndarray, shape (nx,)
        The simulator's initial state.
    time_varying : bool
        The right-hand side depends on t (the two-link disturbance (4.27)).
    """

    plant: str
    nx: int
    nu: int
    nj: int
    rhs: Any
    x0: np.ndarray
    time_varying: bool = False


def _vertcat(*xs: Any) -> Any:
    import casadi as ca

    return ca.vertcat(*xs)


def model(p: Params) -> Model:
    """The CasADi model of ``p``'s plant.

    Parameters
    ----------
    p : Params

    Returns
    -------
    Model

    Raises
    ------
    ValueError
        A plant without a floor model.
    """
    import casadi as ca

    if p.plant == "pendulum":
        q = p.pendulum

        def rhs(t: Any, x: Any, u: Any) -> Any:  # (3.30)
            return _vertcat(x[1], -q.a * x[0] * x[0] * x[0] - q.b * x[1] + q.g * u[0])

        return Model("pendulum", 2, 1, 1, rhs, np.array([p.x0[0], p.x0[1]], dtype=float))
    if p.plant == "twolink":
        tl = p.twolink
        a, b = tl.m2 * tl.l2 * tl.l2, tl.m2 * tl.l1 * tl.l2
        m11c = (tl.m1 + tl.m2) * tl.l1 * tl.l1 + a

        def rhs(t: Any, x: Any, u: Any) -> Any:  # (4.1) with G = 0, Sec. 4.4's M, Vm; tau_d (4.27)
            c2, s2 = ca.cos(x[1]), ca.sin(x[1])
            m11, m12, m22 = m11c + 2.0 * b * c2, a + b * c2, a
            s = b * s2
            qd1, qd2 = x[2], x[3]
            v1 = -s * qd2 * qd1 + -s * (qd1 + qd2) * qd2
            v2 = s * qd1 * qd1
            td1 = tl.td_amp[0] * ca.sin(tl.td_omega * t)
            td2 = tl.td_amp[1] * ca.cos(tl.td_omega * t)
            r1, r2 = u[0] - v1 - td1, u[1] - v2 - td2
            det = m11 * m22 - m12 * m12
            return _vertcat(qd1, qd2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)

        return Model("twolink", 4, 2, 2, rhs, np.array(p.x0[:4], dtype=float), time_varying=True)
    if p.plant == "flexible":
        fl = p.flexible

        def rhs(t: Any, x: Any, u: Any) -> Any:  # Appendix A flexibleR_dyn, (6.6)
            return _vertcat(x[1], -fl.d * x[1] + fl.g * u[0])

        return Model("flexible", 2, 1, 1, rhs, np.array([p.x0[0], p.x0[1]], dtype=float))
    if p.plant == "flexible_arm":
        fa = p.flexible_arm
        M = np.array(fa.M, dtype=float).reshape(3, 3)
        D = np.array(fa.D, dtype=float).reshape(3, 3)
        K = np.array(fa.K, dtype=float).reshape(3, 3)
        B = np.array(fa.B, dtype=float)
        Mi = np.linalg.inv(M)
        MiD, MiK, MiB = Mi @ D, Mi @ K, Mi @ B

        def rhs(t: Any, x: Any, u: Any) -> Any:  # (6.45)
            q = _vertcat(x[0], x[2], x[3])
            qd = _vertcat(x[1], x[4], x[5])
            qdd = ca.DM(MiB) * u[0] - ca.mtimes(ca.DM(MiD), qd) - ca.mtimes(ca.DM(MiK), q)
            return _vertcat(x[1], qdd[0], x[4], x[5], qdd[1], qdd[2])

        x0 = np.array([p.x0[0], p.x0[1], *fa.qf0, *fa.qf_dot0], dtype=float)
        return Model("flexible_arm", 6, 1, 1, rhs, x0)
    raise ValueError(f"no floor model for plant {p.plant!r} (floor plants: {', '.join(FLOOR_PLANTS)})")


def rk4_function(m: Model, dt: float) -> Any:
    """One RK4 step of the simulator (``sx_rk4_step``): ``F(x, u, t) -> x+``, u held, stages at t, t+h/2, t+h.

    Parameters
    ----------
    m : Model
    dt : float

    Returns
    -------
    casadi.Function
    """
    import casadi as ca

    x = ca.SX.sym("x", m.nx)
    u = ca.SX.sym("u", m.nu)
    t = ca.SX.sym("t")
    h, h2 = dt, 0.5 * dt
    k1 = m.rhs(t, x, u)
    k2 = m.rhs(t + h2, x + h2 * k1, u)
    k3 = m.rhs(t + h2, x + h2 * k2, u)
    k4 = m.rhs(t + h, x + h * k3, u)
    xn = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("rk4", [x, u, t], [xn], ["x", "u", "t"], ["xn"])


def simulate_inputs(m: Model, dt: float, U: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
    """The state sequence of the inputs ``U`` (N, nu) from ``x0``, one RK4 step per sample.

    Returns
    -------
    ndarray, shape (N + 1, nx)
    """
    import casadi as ca

    F = rk4_function(m, dt)
    N = U.shape[0]
    acc = F.mapaccum("sim", N, [0], [0])  # x accumulates; u, t per step
    t = np.arange(N, dtype=np.float64) * dt
    X = np.asarray(acc(ca.DM(m.x0 if x0 is None else x0), ca.DM(U.T), ca.DM(t.reshape(1, -1))))
    return np.vstack([(m.x0 if x0 is None else x0).reshape(1, -1), X.T])
