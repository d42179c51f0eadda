/* sx_law_brunovsky.c -- the tracking law of Ch. 3 for a plant in Brunovsky
 * form q'' = f(x) + g tau (and Appendix A's slow loop of Ch. 6):
 *   e = x - x_d (3.3),  r = K^T e with K = [k1, 1] (3.4),
 *   Y_d = -y_d'' + k1 e2 (3.5),  v = -f_M sign(r) (3.17),
 *   w = (-fhat - Y_d + v - Kv r) / g (3.9),  x_NN = [x_d, e] (Sec. 3.3),
 *   tuning law (3.18): W' = S sigma r g - k S |r| W.
 * The model f, g comes from the plant's affine hook. */
#include <math.h>
#include "sx_internal.h"

static int check(const sx_params *p, const sx_plant_ops *plant)
{
    if (!plant->affine || plant->nj != 1) return SX_E_LAW;
    if (!isfinite(p->controller.Kv[0]) || !isfinite(p->controller.lam[0])) return SX_E_PARAM;
    return SX_OK;
}

static void output(sx_sim *sim, const double *x, const double *ref, double *xnn)
{
    const sx_params *p = &sim->p;
    const sx_controller_params *c = &p->controller;
    sx_sample *s = &sim->cur;
    const double k1 = c->lam[0];
    double f, g, fhat, Yd;

    sx_plant_of(sim)->affine(p, x, &f, &g);
    s->xd[0] = ref[0];                       /* x_d = [y_d, y_d'] (3.2) */
    s->xd[1] = ref[1];
    s->e[0] = x[0] - ref[0];                 /* e = x - x_d (3.3) */
    s->e[1] = x[1] - ref[1];
    s->r[0] = k1 * s->e[0] + s->e[1];        /* r = K^T e, K = [k1, 1] (3.4) */
    fhat = c->fhat ? f : 0.0;                /* fixed estimate of f (3.10) */
    Yd = -ref[2] + k1 * s->e[1];             /* Y_d = -y_d^(n) + k1 e2 (3.5) */
    s->v[0] = c->robust ? -c->fM * sx_sign(s->r[0]) : 0.0;          /* (3.17) */
    s->w[0] = (-fhat - Yd + s->v[0] - c->Kv[0] * s->r[0]) / g;      /* (3.9) */
    xnn[0] = s->xd[0]; xnn[1] = s->xd[1];    /* x_NN = [x_d, e] (Sec. 3.3) */
    xnn[2] = s->e[0]; xnn[3] = s->e[1];

    /* (3.18): W' = S sigma r g - k S |r| W, held over the step */
    sim->h_a[0] = p->nn.on ? p->nn.S * g * s->r[0] : 0.0;
    sim->h_c = (p->nn.on && p->nn.emod) ? p->nn.k * p->nn.S * fabs(s->r[0]) : 0.0;
}

const sx_law_ops sx_law_brunovsky_ops = {"brunovsky", check, output, NULL, NULL, NULL, NULL, NULL, 0, NULL};
