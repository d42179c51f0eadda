/* sx_sim.c -- the instance: it only composes the blocks.
 *
 * The loop of Appendix A main(), restructured as the S-function stages of
 * Ch. 5 (Table 5.1):
 *   sx_sim_sizes / sx_sim_init   mdlInitializeSizes / mdlInitializeConditions
 *   sx_sim_output                mdlOutputs   (controls of sample k, held)
 *   sx_sim_advance               mdlDerivatives + one RK4 step of dt, then
 *                                the actuator's state is committed
 *   sx_sim_run                   the whole horizon into signal columns
 * One sample:  law (sx_law_*.c) -> NN compensator (sx_nn.c) -> actuator
 * (sx_actuator.c) -> plant (sx_plant_*.c); the fast loop (sx_fast.c) where
 * the plant has a fast subsystem.  The blocks are found through the tables
 * of sx_blocks.c; nothing here knows a particular plant, law or actuator.
 *
 * Continuous state: [plant (nx) | controller (nxc) | W (nw) | WF (nwf)].
 * Work buffer: [state | RK4 work (3*nrk) | sigma (L+1) | sigmaF (LF+1) |
 * actuator state (nact) | sensor state (nsens)].  No malloc anywhere.
 * The sensor (sx_sensor.c): the controller side (law, NN input, fast loop)
 * reads the measured y = x + n_k; the plant integrates the true x. */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include "sx_internal.h"

static int finite_all(const double *a, int n)
{
    int i;
    for (i = 0; i < n; i++) if (!isfinite(a[i])) return 0;
    return 1;
}

static int lookup(const sx_params *p, const sx_plant_ops **plant, const sx_law_ops **law,
                  const sx_actuator_ops **act)
{
    if (!(*plant = sx_plant_lookup((int)p->plant))) return SX_E_PLANT;
    if (!(*law = sx_law_lookup((int)p->controller.law))) return SX_E_LAW;
    if (!(*act = sx_actuator_lookup((int)p->actuator.kind))) return SX_E_ACTUATOR;
    if (!sx_sensor_lookup((int)p->sensor.kind)) return SX_E_SENSOR;
    return SX_OK;
}

int sx_params_check(const sx_params *p)
{
    const sx_plant_ops *plant = NULL;
    const sx_law_ops *law = NULL;
    const sx_actuator_ops *act = NULL;
    const sx_controller_params *c;
    int st, i;
    if (!p) return SX_E_NULL;
    if ((st = lookup(p, &plant, &law, &act)) != SX_OK) return st;
    c = &p->controller;
    if (!(p->dt > 0.0) || !isfinite(p->dt) || isnan(p->bound)) return SX_E_PARAM;
    for (i = 0; i < 2 * plant->nj; i++) if (!isfinite(p->x0[i])) return SX_E_PARAM;
    if ((st = plant->check(p)) != SX_OK) return st;
    if ((st = act->check(&p->actuator)) != SX_OK) return st;
    if ((st = law->check(p, plant)) != SX_OK) return st;
    if (p->nn.n_hidden < 1 || !isfinite(p->nn.S) || !isfinite(p->nn.k)) return SX_E_PARAM;
    if (!isfinite(c->fM) || !isfinite(c->tauM)) return SX_E_PARAM;
    if (plant->nfast && (st = sx_fast_check(p)) != SX_OK) return st;
    if ((st = sx_sensor_lookup((int)p->sensor.kind)->check(&p->sensor, p->dt)) != SX_OK) return st;
    return SX_OK;
}

int sx_sim_sizes(const sx_params *p, sx_sizes *s)
{
    const sx_plant_ops *plant = NULL;
    const sx_law_ops *law = NULL;
    const sx_actuator_ops *act = NULL;
    int st = sx_params_check(p);
    if (st != SX_OK) return st;
    if (!s) return SX_E_NULL;
    lookup(p, &plant, &law, &act);
    s->nj = plant->nj;
    s->ny = 2 * plant->nj;
    s->nx = plant->nx;
    s->nu = plant->nu;
    s->nfast = plant->nfast;
    s->nlaw = law->nstate ? law->nstate(p) : 0; /* the law's states (PID integrators) */
    s->off_law = s->nx + (plant->nfast ? SX_NF : 0);
    s->nxc = (plant->nfast ? SX_NF : 0) + s->nlaw; /* the fast loop's estimator, then the law's */
    s->nact = act->nstate * plant->nu;
    s->nn_in = 2 * s->ny;
    s->nnf_in = plant->nfast ? 9 : 0;
    s->nw = (p->nn.n_hidden + 1) * s->nj;
    s->nwf = plant->nfast ? p->nnf.n_hidden + 1 : 0;
    s->off_c = s->nx;
    s->off_W = s->off_c + s->nxc;
    s->off_WF = s->off_W + s->nw;
    s->nrk = s->off_W;
    s->nstate = s->off_WF + s->nwf;
    s->nref = 3 * s->nj;
    s->nsens = sx_sensor_lookup((int)p->sensor.kind)->nstate * plant->nx;
    s->work_len = s->nstate + 3 * s->nrk + (p->nn.n_hidden + 1) + (plant->nfast ? p->nnf.n_hidden + 1 : 0) + s->nact +
                  s->nsens;
    return SX_OK;
}

const char *sx_state_label(const sx_params *p, int i)
{
    const sx_plant_ops *plant = p ? sx_plant_lookup((int)p->plant) : NULL;
    if (!plant || i < 0 || i >= plant->nx) return NULL;
    return plant->labels[i];
}

int sx_inverse_dynamics(const sx_params *p, double t, const double *ref, double *tau)
{
    const sx_plant_ops *plant = NULL;
    if (!p || !ref || !tau) return SX_E_NULL;
    if (!(plant = sx_plant_lookup((int)p->plant))) return SX_E_PLANT;
    return plant->inverse(p, t, ref, tau);
}

int sx_sim_init(sx_sim *sim, const sx_params *p, double *work, int work_len,
                const double *V, const double *v0, const double *VF, const double *vF0)
{
    const sx_plant_ops *plant = NULL;
    const sx_law_ops *law = NULL;
    const sx_actuator_ops *act = NULL;
    int st;
    if (!sim || !p || !work || !V || !v0) return SX_E_NULL;
    memset(sim, 0, sizeof *sim);
    if ((st = sx_sim_sizes(p, &sim->z)) != SX_OK) return st;
    if (work_len < sim->z.work_len) return SX_E_SIZE;
    if (sim->z.nnf_in && (!VF || !vF0)) return SX_E_NULL;
    lookup(p, &plant, &law, &act);
    sim->plant_ops = plant;
    sim->law_ops = law;
    sim->act_ops = act;
    sim->sens_ops = sx_sensor_lookup((int)p->sensor.kind);
    sim->p = *p;
    sim->V = V; sim->v0 = v0; sim->VF = VF; sim->vF0 = vF0;
    sim->state = work;
    sim->rkw = work + sim->z.nstate;
    sim->sigma = sim->rkw + 3 * sim->z.nrk;
    sim->sigmaF = sim->sigma + p->nn.n_hidden + 1;
    sim->act = sim->sigmaF + (sim->z.nfast ? p->nnf.n_hidden + 1 : 0);
    sim->sens = sim->act + sim->z.nact;
    if (sim->z.nfast) sx_fast_init(sim);
    return sx_sim_reset(sim, NULL, NULL);
}

int sx_sim_reset(sx_sim *sim, const double *W0, const double *WF0)
{
    const sx_actuator_ops *act = NULL;
    double *s;
    int i;
    if (!sim || !sim->state) return SX_E_NULL;
    act = sx_act_of(sim);
    s = sim->state;
    memset(s, 0, sizeof(double) * (size_t)sim->z.nstate);
    sx_plant_of(sim)->init(&sim->p, s);
    if (sim->z.nfast) {
        for (i = 0; i < SX_NF; i++) s[sim->z.off_c + i] = sim->p.fast.zeta_hat0[i];
        if (WF0) memcpy(s + sim->z.off_WF, WF0, sizeof(double) * (size_t)sim->z.nwf);
    }
    if (W0) memcpy(s + sim->z.off_W, W0, sizeof(double) * (size_t)sim->z.nw);
    if (sim->z.nlaw) sx_law_of(sim)->init(&sim->p, s + sim->z.off_law);
    for (i = 0; i < sim->z.nu; i++) act->reset(&sim->p.actuator, sim->act + i * act->nstate);
    if (sx_sens_of(sim)->reset) sx_sens_of(sim)->reset(&sim->p.sensor, sim->z.nj, sim->z.nx, sim->sens);
    sim->wnorm0 = sx_vec_norm(s + sim->z.off_W, sim->z.nw);
    sim->wfnorm0 = sim->z.nfast ? sx_vec_norm(s + sim->z.off_WF, sim->z.nwf) : 0.0;
    sim->k = 0;
    sim->uF_prev = sim->p.fast.uF0;
    sim->held = 0;
    memset(&sim->cur, 0, sizeof sim->cur);
    return SX_OK;
}

int sx_sim_output(sx_sim *sim, const double *ref, sx_sample *out)
{
    const sx_params *p;
    const sx_actuator_ops *act = NULL;
    const sx_sensor_ops *sens = NULL;
    sx_sample *s;
    double xnn[4 * SX_MAX_J], n[SX_MAX_X];
    const double *x, *xm;
    int j, st;
    if (!sim || !ref) return SX_E_NULL;
    p = &sim->p;
    act = sx_act_of(sim);
    s = &sim->cur;
    x = sim->state;
    s->t = (double)sim->k * p->dt;
    for (j = 0; j < sim->z.ny; j++) s->x[j] = x[j];
    /* the sensor: what the controller side reads, y = x + n_k (none: x itself) */
    sens = sx_sens_of(sim);
    xm = x;
    if (sens->output) {
        sens->output(&p->sensor, sim->z.nj, sim->z.nx, sim->sens, sim->k, n);
        for (j = 0; j < sim->z.nx; j++) s->y[j] = x[j] + n[j];
        xm = s->y;
    }
    /* feasibility: the torque the reference needs (inverse dynamics) */
    if ((st = sx_plant_of(sim)->inverse(p, s->t, ref, s->tau_needed)) != SX_OK) return st;
    /* tracking law: e, r, v, w, x_NN, learning signal */
    sx_law_of(sim)->output(sim, xm, ref, xnn);
    /* NN compensator: u = w - phi_hat (3.11)/(4.10)/(6.19) */
    sx_comp_output(&p->nn, sim->V, sim->v0, sim->z.nn_in, sim->z.nj, sim->state + sim->z.off_W, xnn,
                   sim->sigma, s->nn_out);
    for (j = 0; j < sim->z.nj; j++)
        s->u[j] = p->controller.open_loop ? s->tau_needed[j] : s->w[j] - s->nn_out[j];
    /* actuator (1.1) and delta = tau - u (1.2), one channel per joint */
    for (j = 0; j < sim->z.nj; j++) {
        s->tau[j] = act->output(&p->actuator, sim->act + j * act->nstate, s->t, s->u[j]);
        s->delta[j] = s->tau[j] - s->u[j];
        sim->h_u[j] = s->tau[j];
        sim->h_cmd[j] = s->u[j];
    }
    /* ||W||_F (2.2); a switched-off NN keeps its initial weights and norm */
    s->nn_wnorm = p->nn.on ? sx_vec_norm(sim->state + sim->z.off_W, sim->z.nw) : sim->wnorm0;
    if (sim->z.nfast) {
        sx_fast_output(sim, xm);
        s->nnf_wnorm = p->nnf.on ? sx_vec_norm(sim->state + sim->z.off_WF, sim->z.nwf) : sim->wfnorm0;
    }
    sim->held = 1;
    if (out) *out = *s;
    if (!finite_all(s->u, sim->z.nj) || !isfinite(s->u_F)) return SX_E_DIVERGED;
    return SX_OK;
}

/* Right-hand side of the plant and the controller's continuous states with
 * the held inputs (the NN weights are advanced by sx_nn_rk4). */
static int sim_rhs(double t, const double *x, double *xd, void *ud)
{
    sx_sim *sim = (sx_sim *)ud;
    int st = sx_plant_of(sim)->rhs(&sim->p, t, x, sim->h_u, xd);
    if (sim->z.nfast) sx_fast_rhs(sim, x + sim->z.off_c, xd + sim->z.off_c);
    if (sim->z.nlaw) sx_law_of(sim)->rhs(sim, x + sim->z.off_law, xd + sim->z.off_law);
    return st;
}

int sx_sim_advance(sx_sim *sim)
{
    const sx_actuator_ops *act = NULL;
    const sx_params *p;
    int st, i;
    if (!sim) return SX_E_NULL;
    if (!sim->held) return SX_E_STATE;
    p = &sim->p;
    act = sx_act_of(sim);
    /* the law's discrete update with this sample's held values, before the step */
    if (sim->z.nlaw && sx_law_of(sim)->commit) sx_law_of(sim)->commit(sim, sim->state + sim->z.off_law);
    st = sx_rk4_step(sim_rhs, (double)sim->k * p->dt, p->dt, sim->z.nrk, sim->state, sim->rkw, sim);
    /* the tuning laws, same RK4 step, closed form; a switched-off NN keeps its weights */
    if (p->nn.on)
        sx_nn_rk4(sim->state + sim->z.off_W, p->nn.n_hidden, sim->z.nj, sim->sigma, sim->h_a, sim->h_c, p->dt);
    if (sim->z.nfast && p->nnf.on)
        sx_nn_rk4(sim->state + sim->z.off_WF, p->nnf.n_hidden, 1, sim->sigmaF, &sim->h_aF, sim->h_cF, p->dt);
    /* commit the actuator's state with this sample's command and output */
    if (act->commit)
        for (i = 0; i < sim->z.nu; i++)
            act->commit(&p->actuator, sim->act + i * act->nstate, sim->cur.t, sim->h_cmd[i], sim->h_u[i]);
    /* advance the sensor's state to the next sample */
    if (sx_sens_of(sim)->commit)
        sx_sens_of(sim)->commit(&p->sensor, sim->z.nj, sim->z.nx, p->dt, sim->sens, sim->k + 1);
    sim->k++;
    sim->held = 0;
    sim->uF_prev = sim->cur.u_F;
    if (st != SX_OK) return st;
    if (!finite_all(sim->state, sim->z.nrk)) return SX_E_DIVERGED;
    if (p->nn.on && !finite_all(sim->state + sim->z.off_W, sim->z.nw)) return SX_E_DIVERGED;
    if (sim->z.nfast && p->nnf.on && !finite_all(sim->state + sim->z.off_WF, sim->z.nwf)) return SX_E_DIVERGED;
    if (p->bound > 0.0)
        for (i = 0; i < sim->z.nx; i++)
            if (fabs(sim->state[i]) > p->bound) return SX_E_DIVERGED;
    return SX_OK;
}

int sx_sim_step(sx_sim *sim, const double *ref, sx_sample *out)
{
    int st = sx_sim_output(sim, ref, out);
    if (st != SX_OK) return st;
    return sx_sim_advance(sim);
}

int sx_sim_set_plant_state(sx_sim *sim, const double *x)
{
    if (!sim || !x) return SX_E_NULL;
    memcpy(sim->state, x, sizeof(double) * (size_t)sim->z.nx);
    return SX_OK;
}

const sx_sample *sx_sim_sample(const sx_sim *sim) { return sim ? &sim->cur : NULL; }
const double *sx_sim_state(const sx_sim *sim) { return sim ? sim->state : NULL; }
const double *sx_sim_weights(const sx_sim *sim) { return sim ? sim->state + sim->z.off_W : NULL; }
const double *sx_sim_weights_F(const sx_sim *sim)
{
    return (sim && sim->z.nfast) ? sim->state + sim->z.off_WF : NULL;
}

/* ------------------------------------------------------------- signals */
/* The signals every configuration writes, in the order of the Python
 * catalogue (satexp.core.signals); then the law's, the fast loop's (where
 * nfast > 0) and the plant's own (their ops tables). */
static const sx_signal_desc base_signals[] = {
    {"xd", SX_SRC_SAMPLE, SX_AT(xd), SX_WIDTH_NY, 0, SX_COLUMN(xd)},
    {"x", SX_SRC_SAMPLE, SX_AT(x), SX_WIDTH_NY, 0, SX_COLUMN(x)},
    {"e", SX_SRC_SAMPLE, SX_AT(e), SX_WIDTH_NY, 0, SX_COLUMN(e)},
    {"r", SX_SRC_SAMPLE, SX_AT(r), SX_WIDTH_NJ, 0, SX_COLUMN(r)},
    {"w", SX_SRC_SAMPLE, SX_AT(w), SX_WIDTH_NJ, 0, SX_COLUMN(w)},
    {"v", SX_SRC_SAMPLE, SX_AT(v), SX_WIDTH_NJ, 0, SX_COLUMN(v)},
    {"u", SX_SRC_SAMPLE, SX_AT(u), SX_WIDTH_NJ, 0, SX_COLUMN(u)},
    {"tau", SX_SRC_SAMPLE, SX_AT(tau), SX_WIDTH_NJ, 0, SX_COLUMN(tau)},
    {"delta", SX_SRC_SAMPLE, SX_AT(delta), SX_WIDTH_NJ, 0, SX_COLUMN(delta)},
    {"tau_needed", SX_SRC_SAMPLE, SX_AT(tau_needed), SX_WIDTH_NJ, 0, SX_COLUMN(tau_needed)},
    {"nn_out", SX_SRC_SAMPLE, SX_AT(nn_out), SX_WIDTH_NJ, 0, SX_COLUMN(nn_out)},
    {"nn_wnorm", SX_SRC_SAMPLE, SX_AT(nn_wnorm), SX_WIDTH_FIXED, 1, SX_COLUMN(nn_wnorm)},
    {"nn_W", SX_SRC_W, 0, SX_WIDTH_NW, 0, SX_COLUMN(nn_W)},
};

/* The descriptors of a configuration, in order; returns their count or -SX_E_SIZE. */
static int signal_list(const sx_plant_ops *plant, const sx_law_ops *law, const sx_sensor_ops *sens,
                       const sx_signal_desc **out, int max)
{
    int n = 0, i;
#define SX_ADD(tab, cnt) for (i = 0; i < (cnt); i++) { if (n >= max) return -SX_E_SIZE; out[n++] = &(tab)[i]; }
    SX_ADD(base_signals, (int)(sizeof base_signals / sizeof base_signals[0]))
    SX_ADD(law->signals, law->nsignals)
    if (plant->nfast) SX_ADD(sx_fast_signals, sx_fast_nsignals)
    SX_ADD(plant->signals, plant->nsignals)
    SX_ADD(sens->signals, sens->nsignals)
#undef SX_ADD
    return n;
}

static int signal_width(const sx_sizes *z, const sx_signal_desc *d)
{
    switch (d->rule) {
    case SX_WIDTH_FIXED: return d->n;
    case SX_WIDTH_NJ: return z->nj;
    case SX_WIDTH_NY: return z->ny;
    case SX_WIDTH_NW: return z->nw;
    case SX_WIDTH_NWF: return z->nwf;
    case SX_WIDTH_NX: return z->nx;
    }
    return 0;
}

int sx_signal_table(const sx_params *p, sx_signal_info *out, int max, int *n)
{
    const sx_plant_ops *plant = NULL;
    const sx_law_ops *law = NULL;
    const sx_actuator_ops *act = NULL;
    const sx_signal_desc *d[SX_MAX_SIGNALS];
    sx_sizes z;
    int st, m, i;
    if (!p || !n || (max > 0 && !out)) return SX_E_NULL;
    if ((st = sx_sim_sizes(p, &z)) != SX_OK) return st;
    lookup(p, &plant, &law, &act);
    if ((m = signal_list(plant, law, sx_sensor_lookup((int)p->sensor.kind), d, SX_MAX_SIGNALS)) < 0) return -m;
    *n = m;
    if (m > max) return SX_E_SIZE;
    for (i = 0; i < m; i++) {
        out[i].name = d[i]->name;
        out[i].width = signal_width(&z, d[i]);
        out[i].column = d[i]->column;
    }
    return SX_OK;
}

/* One column of a run, resolved once per sx_sim_run: where to write, from where, how wide. */
typedef struct {
    double *dst;
    const double *src;
    int w;
} column;

static int resolve(const sx_sim *sim, const sx_signals *sig, column *cols)
{
    const sx_signal_desc *d[SX_MAX_SIGNALS];
    int n = signal_list(sx_plant_of(sim), sx_law_of(sim), sx_sens_of(sim), d, SX_MAX_SIGNALS), m = 0, i;
    for (i = 0; i < n; i++) {
        double *col = *(double *const *)(const void *)((const char *)sig + d[i]->column);
        const double *src = NULL;
        if (!col) continue;
        switch (d[i]->src) {
        case SX_SRC_SAMPLE: src = (const double *)(const void *)&sim->cur + d[i]->offset; break;
        case SX_SRC_PLANT: src = sim->state + d[i]->offset; break;
        case SX_SRC_W: src = sim->state + sim->z.off_W; break;
        case SX_SRC_WF: src = sim->state + sim->z.off_WF; break;
        }
        cols[m].dst = col;
        cols[m].src = src;
        cols[m].w = signal_width(&sim->z, d[i]);
        m++;
    }
    return m;
}

static void store(const column *cols, int m, long k)
{
    int i, j;
    for (i = 0; i < m; i++) {
        const int w = cols[i].w;
        double *dst = cols[i].dst + (size_t)k * (size_t)w;
        for (j = 0; j < w; j++) dst[j] = cols[i].src[j];
    }
}

int sx_sim_run(sx_sim *sim, long n_samples, const double *ref, const sx_signals *sig, long *n_done)
{
    column cols[SX_MAX_SIGNALS];
    long k;
    int st = SX_OK, m;
    if (!sim || !ref || !sig || !n_done) return SX_E_NULL;
    *n_done = 0;
    if (n_samples < 0) return SX_E_SIZE;
    m = resolve(sim, sig, cols);
    if (m < 0) return -m;
    for (k = 0; k < n_samples; k++) {
        st = sx_sim_output(sim, ref + (size_t)k * (size_t)sim->z.nref, NULL);
        if (sig->t) sig->t[k] = sim->cur.t;
        store(cols, m, k);
        *n_done = k + 1;
        if (st != SX_OK) break;
        if (k + 1 < n_samples && (st = sx_sim_advance(sim)) != SX_OK) break;
    }
    return st;
}
