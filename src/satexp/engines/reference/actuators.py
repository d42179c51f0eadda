"""The actuator block: the mirror of ``sx_actuator.c``.

An actuator has parameters and, per channel, a state of ``nstate`` floats.
Its output is a pure function of the state, the time and the command (the
output stage); the state changes only in ``commit`` (the advance stage).
"""

from __future__ import annotations

from ...core.params import Actuator
from .linalg import Vec


class Stateless:
    """An actuator without state: nothing to reset or commit (``nstate = 0``, ``commit = NULL`` in C)."""

    nstate = 0

    @staticmethod
    def reset(a: Actuator) -> Vec:
        """Initial state of one channel: none."""
        return []

    @staticmethod
    def commit(a: Actuator, state: Vec, t: float, u: float, tau: float) -> Vec:
        """New state after a sample with command u and output tau: unchanged."""
        return state


class Saturation(Stateless):
    """Ideal saturation (1.1): tau_max for u >= tau_max/m, tau_min for u <= tau_min/m, m u between."""

    @staticmethod
    def output(a: Actuator, state: Vec, t: float, u: float) -> float:
        """tau = sat(u), eq. (1.1)."""
        if u >= a.tau_max / a.slope:
            return a.tau_max
        if u <= a.tau_min / a.slope:
            return a.tau_min
        return a.slope * u


def _clip(a: Actuator, v: float) -> float:
    if v >= a.tau_max:
        return a.tau_max
    if v <= a.tau_min:
        return a.tau_min
    return v


class Deadzone(Stateless):
    """Dead zone m_r (u - b_r) above b_r, m_l (u - b_l) below b_l, 0 between, clipped to the limits."""

    @staticmethod
    def output(a: Actuator, state: Vec, t: float, u: float) -> float:
        """tau = clip(D(u)) (Sec. 3.4, 7.2; Tao and Kokotovic's form)."""
        if u >= a.dz_right:
            return _clip(a, a.dz_slope_right * (u - a.dz_right))
        if u <= a.dz_left:
            return _clip(a, a.dz_slope_left * (u - a.dz_left))
        return 0.0


class Backlash:
    """(1.1) then a play of half width c = backlash/2: tau = max(s - c, min(s + c, tau_prev))."""

    nstate = 1

    @staticmethod
    def reset(a: Actuator) -> Vec:
        """tau_prev = 0."""
        return [0.0]

    @staticmethod
    def output(a: Actuator, state: Vec, t: float, u: float) -> float:
        """The play operator on s = sat(u)."""
        s = Saturation.output(a, [], t, u)
        c = 0.5 * a.backlash
        hi, lo = s + c, s - c
        y = state[0] if state[0] < hi else hi
        return y if y > lo else lo

    @staticmethod
    def commit(a: Actuator, state: Vec, t: float, u: float, tau: float) -> Vec:
        """Keep the output."""
        return [tau]


class RateLimit:
    """(1.1) then |tau_k - tau_{k-1}| <= rate (t_k - t_{k-1}); state [tau_prev, t_prev] = [0, 0]."""

    nstate = 2

    @staticmethod
    def reset(a: Actuator) -> Vec:
        """At rest at t = 0."""
        return [0.0, 0.0]

    @staticmethod
    def output(a: Actuator, state: Vec, t: float, u: float) -> float:
        """Slew-limited sat(u)."""
        s = Saturation.output(a, [], t, u)
        step = a.rate * (t - state[1])
        d = s - state[0]
        if d > step:
            return state[0] + step
        if d < -step:
            return state[0] - step
        return s

    @staticmethod
    def commit(a: Actuator, state: Vec, t: float, u: float, tau: float) -> Vec:
        """Keep the output and its time."""
        return [tau, t]


class LockInPlace:
    """(1.1) until t_fail, then the last output before it (Sec. 7.2's lock-in-place failure)."""

    nstate = 1

    @staticmethod
    def reset(a: Actuator) -> Vec:
        """Last output 0."""
        return [0.0]

    @staticmethod
    def output(a: Actuator, state: Vec, t: float, u: float) -> float:
        """sat(u) before t_f, the held value from t_f on."""
        return state[0] if t >= a.t_fail else Saturation.output(a, [], t, u)

    @staticmethod
    def commit(a: Actuator, state: Vec, t: float, u: float, tau: float) -> Vec:
        """Keep the output while working."""
        return [tau] if t < a.t_fail else state


def delta(tau: float, u: float) -> float:
    """Control the actuator cannot deliver, delta = tau - u, eq. (1.2)."""
    return tau - u
