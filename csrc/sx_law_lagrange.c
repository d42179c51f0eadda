/* sx_law_lagrange.c -- the filtered-error tracking law of Ch. 4 for a
 * Lagrangian plant M(q) q'' + ... = tau (and the text's form of the Ch. 6
 * slow loop, (6.12)-(6.23)):
 *   e = q_d - q (4.2)/(6.12),  r = e' + Lambda e (4.3)/(6.13),
 *   fhat = M (q_d'' + Lambda e') + C (q_d' + Lambda e) (4.5)/(6.15), or 0,
 *   v = -(f_M + tau_M) r / ||r|| (4.14)/(6.22),
 *   w = fhat - v + Kv r (4.7)/(6.16),  x_NN = [q_d, q_d', e, e'] (Sec. 4.2, (6.20)),
 *   tuning law (4.15)/(6.23): W' = -S sigma r^T - k S ||r|| W.
 * The model comes from the plant's lagrange hook. */
#include <math.h>
#include "sx_internal.h"

static int check(const sx_params *p, const sx_plant_ops *plant)
{
    int j;
    if (!plant->lagrange) return SX_E_LAW;
    for (j = 0; j < plant->nj; j++)
        if (!isfinite(p->controller.Kv[j]) || !isfinite(p->controller.lam[j])) return SX_E_PARAM;
    return SX_OK;
}

static void output(sx_sim *sim, const double *x, const double *ref, double *xnn)
{
    const sx_params *p = &sim->p;
    const sx_controller_params *c = &p->controller;
    sx_sample *s = &sim->cur;
    const int nj = sim->z.nj;
    double a[SX_MAX_J] = {0.0}, b[SX_MAX_J] = {0.0}, fhat[SX_MAX_J], nr;
    int j;

    for (j = 0; j < nj; j++) {
        s->xd[j] = ref[j];                             /* q_d */
        s->xd[nj + j] = ref[nj + j];                   /* q_d' */
        s->e[j] = ref[j] - x[j];                       /* e = q_d - q (4.2)/(6.12) */
        s->e[nj + j] = ref[nj + j] - x[nj + j];        /* e' */
        s->r[j] = s->e[nj + j] + c->lam[j] * s->e[j];  /* r = e' + Lambda e (4.3)/(6.13) */
        a[j] = ref[2 * nj + j] + c->lam[j] * s->e[nj + j];
        b[j] = ref[nj + j] + c->lam[j] * s->e[j];
    }
    if (c->fhat) sx_plant_of(sim)->lagrange(p, x, a, b, fhat); /* (4.5)/(6.15) */
    else for (j = 0; j < nj; j++) fhat[j] = 0.0;               /* Sec. 4.4: fhat = 0 */
    nr = sx_vec_norm(s->r, nj);
    for (j = 0; j < nj; j++) {
        /* (4.14): v = -(f_M + tau_M) r / ||r||  (for one joint: -f_M sign(r), (6.22)) */
        s->v[j] = (c->robust && nr > 0.0) ? -(c->fM + c->tauM) * s->r[j] / nr : 0.0;
        s->w[j] = fhat[j] - s->v[j] + c->Kv[j] * s->r[j]; /* (4.7)/(6.16) */
    }
    for (j = 0; j < 2 * nj; j++) {                     /* x_NN = [q_d, q_d', e, e'] */
        xnn[j] = s->xd[j];
        xnn[2 * nj + j] = s->e[j];
    }
    /* (4.15)/(6.23): W' = -S sigma r^T - k S ||r|| W */
    for (j = 0; j < nj; j++) sim->h_a[j] = p->nn.on ? -p->nn.S * s->r[j] : 0.0;
    sim->h_c = (p->nn.on && p->nn.emod) ? p->nn.k * p->nn.S * nr : 0.0;
}

const sx_law_ops sx_law_lagrange_ops = {"lagrange", check, output, NULL, NULL, NULL, NULL, NULL, 0, NULL};
