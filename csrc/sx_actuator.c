/* sx_actuator.c -- the actuator: ideal saturation (1.1) and delta = tau - u (1.2). */
#include "satexp.h"

double sx_act_sat(const sx_actuator *a, double u)
{
    /* (1.1): tau_max for u >= tau_max/m, tau_min for u <= tau_min/m, m u between. */
    if (u >= a->tau_max / a->slope) return a->tau_max;
    if (u <= a->tau_min / a->slope) return a->tau_min;
    return a->slope * u;
}

double sx_act_delta(const sx_actuator *a, double u)
{
    return sx_act_sat(a, u) - u; /* (1.2) */
}
