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
    "saturation", 0, sat_check, no_state, sat_output, NULL,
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
