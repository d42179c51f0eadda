/* sx_plant_toy.c -- the toy plant of docs/extending.md (the proof test):
 * x1' = x2, x2' = -b x2 + tau, z' = a (x1 - z); z is shown as a signal. */
#include <math.h>
#include "sx_internal.h"

static const char *const labels[] = {"x1", "x2", "z"};

static int check(const sx_params *p)
{
    return (isfinite(p->toy.a) && p->toy.a > 0.0 && isfinite(p->toy.b) && isfinite(p->toy.z0)) ? SX_OK : SX_E_PARAM;
}

static void init(const sx_params *p, double *x)
{
    x[0] = p->x0[0]; x[1] = p->x0[1]; x[2] = p->toy.z0;
}

static int rhs(const sx_params *p, double t, const double *x, const double *u, double *xdot)
{
    (void)t;
    xdot[0] = x[1];
    xdot[1] = -p->toy.b * x[1] + u[0];
    xdot[2] = p->toy.a * (x[0] - x[2]);
    return SX_OK;
}

static int inverse(const sx_params *p, double t, const double *ref, double *tau)
{
    (void)t;
    tau[0] = ref[2] - -p->toy.b * ref[1];
    return SX_OK;
}

static void affine(const sx_params *p, const double *x, double *f, double *g)
{
    *f = -p->toy.b * x[1];
    *g = 1.0;
}

static void example(sx_params *p)
{
    p->toy.a = 2.0; p->toy.b = 1.0;
    p->actuator.tau_max = 5; p->actuator.tau_min = -5; p->actuator.slope = 1;
    p->controller.law = SX_LAW_BRUNOVSKY;
    p->controller.Kv[0] = 10; p->controller.lam[0] = 2; p->controller.lam[1] = 1; p->controller.fhat = 1;
    p->nn.n_hidden = 10; p->nn.S = 5; p->nn.k = 1e-4;
}

static const sx_signal_desc signals[] = {{"z", SX_SRC_PLANT, 2, SX_WIDTH_FIXED, 1, SX_EXTRA(0)}};

const sx_plant_ops sx_plant_toy_ops = {
    "toy", 1, 3, 1, 0, labels, check, init, rhs, inverse, affine, NULL, NULL, 0, signals, 1, example,
};
