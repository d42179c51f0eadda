/* sx_plant_pendulum.c -- the pendulum-type Brunovsky system (3.30), Sec. 3.5:
 *   x1' = x2,  x2' = f(x) + g tau,  f(x) = -a x1^3 - b x2  (a = 5, b = 2, g = 1).
 * State [x1, x2], one input. */
#include <math.h>
#include "sx_internal.h"

static double pend_f(const sx_pendulum_params *q, const double *x)
{
    return -q->a * x[0] * x[0] * x[0] - q->b * x[1];
}

static int check(const sx_params *p)
{
    const sx_pendulum_params *q = &p->pendulum;
    if (!isfinite(q->a) || !isfinite(q->b) || !isfinite(q->g) || !(q->g != 0.0)) return SX_E_PARAM;
    return SX_OK;
}

static void init(const sx_params *p, double *x)
{
    x[0] = p->x0[0];
    x[1] = p->x0[1];
}

static int rhs(const sx_params *p, double t, const double *x, const double *u, double *xdot)
{
    (void)t;
    xdot[0] = x[1];
    xdot[1] = pend_f(&p->pendulum, x) + p->pendulum.g * u[0];
    return SX_OK;
}

/* tau = (y_d'' - f(x_d)) / g */
static int inverse(const sx_params *p, double t, const double *ref, double *tau)
{
    (void)t;
    tau[0] = (ref[2] - pend_f(&p->pendulum, ref)) / p->pendulum.g;
    return SX_OK;
}

static void affine(const sx_params *p, const double *x, double *f, double *g)
{
    *f = pend_f(&p->pendulum, x);
    *g = p->pendulum.g;
}

static const char *const labels[] = {"x1", "x2"};

/* Sec. 3.5: (3.30), (3.31), (3.32) */
static void example(sx_params *p)
{
    p->pendulum.a = 5; p->pendulum.b = 2; p->pendulum.g = 1;
    p->actuator.tau_max = 5; p->actuator.tau_min = -5; p->actuator.slope = 1;
    p->controller.law = SX_LAW_BRUNOVSKY;
    p->controller.Kv[0] = 10; p->controller.lam[0] = 2; p->controller.lam[1] = 1; p->controller.fhat = 1;
    p->nn.n_hidden = 10; p->nn.S = 5; p->nn.k = 1e-4;
}

const sx_plant_ops sx_plant_pendulum_ops = {
    "pendulum", 1, 2, 1, 0, labels, check, init, rhs, inverse, affine, NULL, NULL, 0, NULL, 0, example,
};
