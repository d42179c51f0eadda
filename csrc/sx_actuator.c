/* sx_actuator.c -- the actuator block: ideal saturation (1.1); the part of the
 * command it cannot deliver is delta = tau - u (1.2), formed by sx_sim.c.
 *
 * An actuator has parameters (sx_actuator_params) and, per channel, a state
 * of ops->nstate doubles.  Its output is a pure function of the state, the
 * time and the command (computed in the output stage); the state changes only
 * in commit (the advance stage), so sx_sim_output stays idempotent. */
#include <math.h>
#include "sx_internal.h"

/* ------------------------------------------------------------ saturation */
static int sat_check(const sx_actuator_params *a)
{
    if (!(a->tau_min < a->tau_max) || !(a->slope > 0.0)) return SX_E_PARAM;
    if (!isfinite(a->tau_min) || !isfinite(a->tau_max) || !isfinite(a->slope)) return SX_E_PARAM;
    return SX_OK;
}

static void no_state(const sx_actuator_params *a, double *state)
{
    (void)a;
    (void)state;
}

/* (1.1): tau_max for u >= tau_max/m, tau_min for u <= tau_min/m, m u between. */
static double sat_output(const sx_actuator_params *a, const double *state, double t, double u)
{
    (void)state;
    (void)t;
    if (u >= a->tau_max / a->slope) return a->tau_max;
    if (u <= a->tau_min / a->slope) return a->tau_min;
    return a->slope * u;
}

const sx_actuator_ops sx_actuator_saturation_ops = {
    "saturation", 0, sat_check, no_state, sat_output, NULL, NULL,
};

/* ------------------------------------------------------------- dead zone */
/* Sec. 3.4 / 7.2 name the dead zone; the form is Tao and Kokotovic's:
 *   D(u) = m_r (u - b_r) for u >= b_r,  m_l (u - b_l) for u <= b_l,  0 between,
 * then clipped to [tau_min, tau_max] (the dead zone's slopes replace m). */
static int dz_check(const sx_actuator_params *a)
{
    int st = sat_check(a);
    if (st != SX_OK) return st;
    if (!isfinite(a->dz_left) || !isfinite(a->dz_right) || !(a->dz_left <= a->dz_right)) return SX_E_PARAM;
    if (!isfinite(a->dz_slope_left) || !isfinite(a->dz_slope_right)) return SX_E_PARAM;
    if (!(a->dz_slope_left > 0.0) || !(a->dz_slope_right > 0.0)) return SX_E_PARAM;
    return SX_OK;
}

static double clip(const sx_actuator_params *a, double v)
{
    if (v >= a->tau_max) return a->tau_max;
    if (v <= a->tau_min) return a->tau_min;
    return v;
}

static double dz_output(const sx_actuator_params *a, const double *state, double t, double u)
{
    (void)state;
    (void)t;
    if (u >= a->dz_right) return clip(a, a->dz_slope_right * (u - a->dz_right));
    if (u <= a->dz_left) return clip(a, a->dz_slope_left * (u - a->dz_left));
    return 0.0;
}

static void dz_example(sx_actuator_params *a)
{
    a->dz_right = 0.5; a->dz_left = -0.5;
    a->dz_slope_right = a->dz_slope_left = 1.0;
}

const sx_actuator_ops sx_actuator_deadzone_ops = {
    "deadzone", 0, dz_check, no_state, dz_output, NULL, dz_example,
};

/* -------------------------------------------------------------- backlash */
/* (1.1), then a backlash (play) of half width c = backlash/2 with unit slope:
 *   tau_k = max(s - c, min(s + c, tau_{k-1})),  s = sat(u_k);
 * state: tau_{k-1} (0 at reset).  tau stays inside the limits. */
static int bl_check(const sx_actuator_params *a)
{
    int st = sat_check(a);
    if (st != SX_OK) return st;
    return (isfinite(a->backlash) && a->backlash >= 0.0) ? SX_OK : SX_E_PARAM;
}

static void zero_state(const sx_actuator_params *a, double *state)
{
    int i, n = sx_actuator_nstate(a);
    for (i = 0; i < n; i++) state[i] = 0.0;
}

static double bl_output(const sx_actuator_params *a, const double *state, double t, double u)
{
    const double s = sat_output(a, NULL, t, u), c = 0.5 * a->backlash;
    const double hi = s + c, lo = s - c;
    const double y = state[0] < hi ? state[0] : hi;
    return y > lo ? y : lo;
}

static void keep_output(const sx_actuator_params *a, double *state, double t, double u, double tau)
{
    (void)a;
    (void)t;
    (void)u;
    state[0] = tau;
}

static void bl_example(sx_actuator_params *a) { a->backlash = 0.2; }

const sx_actuator_ops sx_actuator_backlash_ops = {
    "backlash", 1, bl_check, zero_state, bl_output, keep_output, bl_example,
};

/* ------------------------------------------------------------ rate limit */
/* (1.1), then a slew limit: tau_k = tau_{k-1} + clamp(sat(u_k) - tau_{k-1}, -R (t_k - t_{k-1}),
 * R (t_k - t_{k-1})); state [tau_{k-1}, t_{k-1}] = [0, 0] at reset (at rest at t = 0). */
static int rl_check(const sx_actuator_params *a)
{
    int st = sat_check(a);
    if (st != SX_OK) return st;
    return (isfinite(a->rate) && a->rate > 0.0) ? SX_OK : SX_E_PARAM;
}

static double rl_output(const sx_actuator_params *a, const double *state, double t, double u)
{
    const double s = sat_output(a, NULL, t, u), step = a->rate * (t - state[1]);
    const double d = s - state[0];
    if (d > step) return state[0] + step;
    if (d < -step) return state[0] - step;
    return s;
}

static void rl_commit(const sx_actuator_params *a, double *state, double t, double u, double tau)
{
    (void)a;
    (void)u;
    state[0] = tau;
    state[1] = t;
}

static void rl_example(sx_actuator_params *a) { a->rate = 20.0; }

const sx_actuator_ops sx_actuator_rate_limit_ops = {
    "rate_limit", 2, rl_check, zero_state, rl_output, rl_commit, rl_example,
};

/* --------------------------------------------------------- lock in place */
/* (1.1) for t < t_f; from t_f on the output stays at the last one delivered
 * before t_f (0 if t_f <= 0): the "lock-in-place" failure of Sec. 7.2. */
static int lock_check(const sx_actuator_params *a)
{
    int st = sat_check(a);
    if (st != SX_OK) return st;
    return isnan(a->t_fail) ? SX_E_PARAM : SX_OK;
}

static double lock_output(const sx_actuator_params *a, const double *state, double t, double u)
{
    return t >= a->t_fail ? state[0] : sat_output(a, NULL, t, u);
}

static void lock_commit(const sx_actuator_params *a, double *state, double t, double u, double tau)
{
    (void)u;
    if (t < a->t_fail) state[0] = tau;
}

static void lock_example(sx_actuator_params *a) { a->t_fail = 2.0; }

const sx_actuator_ops sx_actuator_lock_ops = {
    "lock_in_place", 1, lock_check, zero_state, lock_output, lock_commit, lock_example,
};

/* ------------------------------------------------- the block on its own */
int sx_actuator_nstate(const sx_actuator_params *a)
{
    const sx_actuator_ops *ops = a ? sx_actuator_lookup((int)a->kind) : NULL;
    return ops ? ops->nstate : -SX_E_ACTUATOR;
}

int sx_actuator_reset(const sx_actuator_params *a, double *state)
{
    const sx_actuator_ops *ops;
    int st;
    if (!a) return SX_E_NULL;
    if (!(ops = sx_actuator_lookup((int)a->kind))) return SX_E_ACTUATOR;
    if ((st = ops->check(a)) != SX_OK) return st;
    if (ops->nstate && !state) return SX_E_NULL;
    ops->reset(a, state);
    return SX_OK;
}

int sx_actuator_output(const sx_actuator_params *a, const double *state, double t, double u, double *tau)
{
    const sx_actuator_ops *ops;
    if (!a || !tau) return SX_E_NULL;
    if (!(ops = sx_actuator_lookup((int)a->kind))) return SX_E_ACTUATOR;
    if (ops->nstate && !state) return SX_E_NULL;
    *tau = ops->output(a, state, t, u);
    return SX_OK;
}

int sx_actuator_commit(const sx_actuator_params *a, double *state, double t, double u, double tau)
{
    const sx_actuator_ops *ops;
    if (!a) return SX_E_NULL;
    if (!(ops = sx_actuator_lookup((int)a->kind))) return SX_E_ACTUATOR;
    if (ops->nstate && !state) return SX_E_NULL;
    if (ops->commit) ops->commit(a, state, t, u, tau);
    return SX_OK;
}
