/* sx_plant_pendulum.c -- the pendulum-type Brunovsky system (3.30), Sec. 3.5:
 *   x1' = x2,  x2' = f(x) + g tau,  f(x) = -a x1^3 - b x2  (a = 5, b = 2, g = 1). */
#include "sx_internal.h"

double sx_pendulum_f(const sx_params *p, const double *x)
{
    return -p->pend_a * x[0] * x[0] * x[0] - p->pend_b * x[1];
}

void sx_pendulum_rhs(const sx_params *p, const double *x, const double *tau, double *xdot)
{
    xdot[0] = x[1];
    xdot[1] = sx_pendulum_f(p, x) + p->pend_g * tau[0];
}
