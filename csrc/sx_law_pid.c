/* sx_law_pid.c -- PID = the PD tracking law of the plant's family plus an
 * integral term, with each anti-windup scheme of Sec. 1.2 (Figs. 1.3-1.5):
 *
 *   u_p  = w of the PD law: (3.9) (Brunovsky, plants with an affine model and
 *          one joint) or (4.7) (Lagrange), feedforward included;
 *   e_i  = y_d - y per joint (the text's e = ref - y of the VLPI, Sec. 1.2;
 *          = -e1 of (3.3), = e1 of (4.2));
 *   u_i  = the integrator state (torque units), u_i' = Ki e_i + anti-windup;
 *   w    = u_p + u_i, or sat_c(u_p + u_i) where the scheme limits the
 *          controller output (tracking_a, modified_tracking).
 *
 * sat_c, dz_c: the controller's model of the command range [u_min, u_max]
 * and its dead zone dz_c(v) = v - sat_c(v).  The sampled inputs (Ki e_i,
 * u_p, the saturation flag) are held over the step; u_i itself is a
 * continuous state integrated by the RK4 step of the plant.  The structures
 * the text leaves open, and what is chosen here: docs/fidelity.md. */
#include <math.h>
#include "sx_internal.h"

/* held inputs in sim->h_law: [rate (Ki e_i), u_p, vlpi's clamped u_i, -] x SX_MAX_J */
#define H_RATE 0
#define H_UP SX_MAX_J
#define H_UIC (2 * SX_MAX_J)

static const sx_law_ops *base_law(const sx_plant_ops *plant)
{
    return (plant->affine && plant->nj == 1) ? sx_law_lookup(SX_LAW_BRUNOVSKY) : sx_law_lookup(SX_LAW_LAGRANGE);
}

static double sat_c(const sx_controller_params *c, double v)
{
    if (v > c->u_max) return c->u_max;
    if (v < c->u_min) return c->u_min;
    return v;
}

static double dz_c(const sx_controller_params *c, double v) { return v - sat_c(c, v); }

static int check(const sx_params *p, const sx_plant_ops *plant)
{
    const sx_controller_params *c = &p->controller;
    int st, j;
    if ((st = base_law(plant)->check(p, plant)) != SX_OK) return st;
    for (j = 0; j < plant->nj; j++)
        if (!isfinite(c->Ki[j]) || !(c->Ki[j] >= 0.0)) return SX_E_PARAM;
    if (!isfinite(c->Tt) || !(c->Tt > 0.0)) return SX_E_PARAM;
    if (!isfinite(c->u_min) || !isfinite(c->u_max) || !(c->u_min < c->u_max)) return SX_E_PARAM;
    if (!isfinite(c->Kdz) || !(c->Kdz > 0.0)) return SX_E_PARAM;
    switch (c->antiwindup) {
    case SX_AW_NONE:
    case SX_AW_VLPI:
    case SX_AW_CONDITIONAL:
    case SX_AW_LIMITED:
    case SX_AW_TRACKING_A:
    case SX_AW_TRACKING_B:
    case SX_AW_MODIFIED_TRACKING:
    case SX_AW_VLPI_ZERO:
        return SX_OK;
    }
    return SX_E_PARAM;
}

static int nstate(const sx_params *p)
{
    const sx_plant_ops *plant = sx_plant_lookup((int)p->plant);
    return plant ? plant->nj : 0;
}

static void init(const sx_params *p, double *xc)
{
    int j, n = nstate(p);
    for (j = 0; j < n; j++) xc[j] = 0.0; /* u_i(0) = 0 */
}

static void output(sx_sim *sim, const double *x, const double *ref, double *xnn)
{
    const sx_params *p = &sim->p;
    const sx_controller_params *c = &p->controller;
    const int brunovsky = base_law(sx_plant_of(sim)) == sx_law_lookup(SX_LAW_BRUNOVSKY);
    const double *xc = sim->state + sim->z.off_law;
    sx_sample *s = &sim->cur;
    int j;

    base_law(sx_plant_of(sim))->output(sim, x, ref, xnn); /* u_p = w, e, r, v, x_NN, learning signal */
    for (j = 0; j < sim->z.nj; j++) {
        const double ei = brunovsky ? -s->e[j] : s->e[j]; /* y_d - y */
        const double up = s->w[j];
        double ui = xc[j], v, lim, rate = c->Ki[j] * ei;
        switch (c->antiwindup) {
        case SX_AW_NONE:
        case SX_AW_LIMITED:
        case SX_AW_TRACKING_B:
            s->w[j] = up + ui;
            break;
        case SX_AW_VLPI: /* Sec. 1.2 steps 2-5 */
            if (ei > 0.0 && c->u_max - up < ui) ui = c->u_max - up;
            else if (ei < 0.0 && c->u_min - up > ui) ui = c->u_min - up;
            s->w[j] = up + ui;
            break;
        case SX_AW_VLPI_ZERO: /* the same limit, but the clamp never drives u_i past 0 */
            if (ei > 0.0 && c->u_max - up < ui) {
                lim = c->u_max - up;
                if (lim < 0.0) lim = 0.0;
                if (ui > lim) ui = lim;
            } else if (ei < 0.0 && c->u_min - up > ui) {
                lim = c->u_min - up;
                if (lim > 0.0) lim = 0.0;
                if (ui < lim) ui = lim;
            }
            s->w[j] = up + ui;
            break;
        case SX_AW_CONDITIONAL: /* off while saturated and e, u of the same sign */
            v = up + ui;
            if ((v > c->u_max || v < c->u_min) && ei * v > 0.0) rate = 0.0;
            s->w[j] = v;
            break;
        case SX_AW_TRACKING_A:
        case SX_AW_MODIFIED_TRACKING:
            s->w[j] = sat_c(c, up + ui);
            break;
        }
        s->u_i[j] = ui;
        sim->h_law[H_RATE + j] = rate;
        sim->h_law[H_UP + j] = up;
        sim->h_law[H_UIC + j] = ui;
    }
}

static void rhs(const sx_sim *sim, const double *xc, double *xcdot)
{
    const sx_controller_params *c = &sim->p.controller;
    const double *h = sim->h_law;
    int j;
    for (j = 0; j < sim->z.nj; j++) {
        const double up = h[H_UP + j], ui = xc[j], it = 1.0 / c->Tt;
        double v, sp;
        switch (c->antiwindup) {
        case SX_AW_NONE:
        case SX_AW_VLPI:
        case SX_AW_VLPI_ZERO:
        case SX_AW_CONDITIONAL:
            xcdot[j] = h[H_RATE + j];
            break;
        case SX_AW_LIMITED: /* Fig. 1.3: dead zone of the integrator output, its own gain Kdz (Sec. 1.2) */
            xcdot[j] = h[H_RATE + j] - c->Kdz * dz_c(c, ui);
            break;
        case SX_AW_TRACKING_A: /* Fig. 1.4a: (sat_c(v) - v)/T_t */
            v = up + ui;
            xcdot[j] = h[H_RATE + j] + it * (sat_c(c, v) - v);
            break;
        case SX_AW_TRACKING_B: /* Fig. 1.4b: -dz_c(v)/T_t */
            v = up + ui;
            xcdot[j] = h[H_RATE + j] - it * dz_c(c, v);
            break;
        case SX_AW_MODIFIED_TRACKING: /* Fig. 1.5: the PD part limited before the feedback */
            sp = sat_c(c, up);
            v = sp + ui;
            xcdot[j] = h[H_RATE + j] + it * (sat_c(c, v) - v);
            break;
        }
    }
}

/* VLPI: the integrator itself holds the variable limit used by the output. */
static void commit(sx_sim *sim, double *xc)
{
    int j;
    if (sim->p.controller.antiwindup != SX_AW_VLPI && sim->p.controller.antiwindup != SX_AW_VLPI_ZERO) return;
    for (j = 0; j < sim->z.nj; j++) xc[j] = sim->h_law[H_UIC + j];
}

/* the driver's example gains (csrc/tests/sx_driver.c): the limits told to the controller */
static void example(sx_params *p)
{
    p->controller.Ki[0] = p->controller.Ki[1] = 5.0;
    p->controller.Tt = 0.3;
    p->controller.Kdz = 100.0;
    p->controller.u_min = p->actuator.tau_min;
    p->controller.u_max = p->actuator.tau_max;
}

/* the integrator output, one per joint */
static const sx_signal_desc signals[] = {{"u_i", SX_SRC_SAMPLE, SX_AT(u_i), SX_WIDTH_NJ, 0, SX_COLUMN(u_i)}};

const sx_law_ops sx_law_pid_ops = {"pid", check, output, nstate, init, rhs, commit, signals, 1, example};
