/* sx_sim.c -- the instance: sizes, checks, init/reset, the sampled-data loop.
 *
 * The loop of Appendix A main(), restructured as the S-function stages of
 * Ch. 5 (Table 5.1):
 *   sx_sim_sizes / sx_sim_init   mdlInitializeSizes / mdlInitializeConditions
 *   sx_sim_output                mdlOutputs   (controls of sample k, held)
 *   sx_sim_advance               mdlDerivatives + one RK4 step of dt
 *   sx_sim_run                   the whole horizon into signal columns
 * Continuous state layout: [x (nx) | zeta (4) | zeta_hat (4) | W (nw) | WF (nwf)]
 * (zeta, zeta_hat and WF for the flexible link only).
 * Work buffer layout: [state | RK4 work (3*nstate) | sigma (L+1) | sigmaF (LF+1)].
 * No malloc anywhere. */
#include <math.h>
#include <string.h>
#include "sx_internal.h"

static int finite_all(const double *a, int n)
{
    int i;
    for (i = 0; i < n; i++) if (!isfinite(a[i])) return 0;
    return 1;
}

int sx_params_check(const sx_params *p)
{
    int i;
    if (!p) return SX_E_NULL;
    if (p->plant < SX_PLANT_PENDULUM || p->plant > SX_PLANT_FLEXIBLE) return SX_E_PLANT;
    /* pendulum: (3.9) only; two-link: (4.7) only; flexible: either (Appendix A uses (3.9)) */
    if (p->plant == SX_PLANT_TWOLINK && p->law != SX_LAW_LAGRANGE) return SX_E_LAW;
    if (p->plant == SX_PLANT_PENDULUM && p->law != SX_LAW_BRUNOVSKY) return SX_E_LAW;
    if (p->law != SX_LAW_LAGRANGE && p->law != SX_LAW_BRUNOVSKY) return SX_E_LAW;
    if (!(p->dt > 0.0) || !isfinite(p->dt)) return SX_E_PARAM;
    if (!(p->act.tau_min < p->act.tau_max) || !(p->act.slope > 0.0)) return SX_E_PARAM;
    if (!isfinite(p->act.tau_min) || !isfinite(p->act.tau_max) || !isfinite(p->act.slope)) return SX_E_PARAM;
    if (p->nn.n_hidden < 1) return SX_E_PARAM;
    for (i = 0; i < SX_MAX_J; i++)
        if (!isfinite(p->Kv[i]) || !isfinite(p->lam[i])) return SX_E_PARAM;
    if (!isfinite(p->nn.S) || !isfinite(p->nn.k) || !isfinite(p->fM) || !isfinite(p->tauM)) return SX_E_PARAM;
    if (p->plant == SX_PLANT_PENDULUM && !(p->pend_g != 0.0)) return SX_E_PARAM;
    if (p->plant == SX_PLANT_FLEXIBLE) {
        if (!(p->flex_g != 0.0) || !(p->eps > 0.0) || p->nnf.n_hidden < 1) return SX_E_PARAM;
        if (!isfinite(p->nnf.S) || !isfinite(p->nnf.k) || !isfinite(p->epsM)) return SX_E_PARAM;
        if (!finite_all(p->AF, 16) || !finite_all(p->BF, 4) || !finite_all(p->KF, 4)) return SX_E_PARAM;
    }
    if (p->plant == SX_PLANT_TWOLINK && !(p->m2 > 0.0 && p->l1 > 0.0 && p->l2 > 0.0 && p->m1 >= 0.0))
        return SX_E_PARAM;
    return SX_OK;
}

int sx_sim_sizes(const sx_params *p, sx_sizes *s)
{
    int st = sx_params_check(p);
    if (st != SX_OK) return st;
    if (!s) return SX_E_NULL;
    s->nj = p->plant == SX_PLANT_TWOLINK ? 2 : 1;
    s->nx = 2 * s->nj;
    s->nn_in = 2 * s->nx;
    s->nnf_in = p->plant == SX_PLANT_FLEXIBLE ? 9 : 0;
    s->nw = (p->nn.n_hidden + 1) * s->nj;
    s->nwf = s->nnf_in ? p->nnf.n_hidden + 1 : 0;
    s->nstate = s->nx + (s->nnf_in ? 8 : 0) + s->nw + s->nwf;
    s->nref = 3 * s->nj;
    s->work_len = 4 * s->nstate + (p->nn.n_hidden + 1) + (s->nnf_in ? p->nnf.n_hidden + 1 : 0);
    return SX_OK;
}

int sx_sim_init(sx_sim *sim, const sx_params *p, double *work, int work_len,
                const double *V, const double *v0, const double *VF, const double *vF0)
{
    int st, i, j;
    if (!sim || !p || !work || !V || !v0) return SX_E_NULL;
    memset(sim, 0, sizeof *sim);
    if ((st = sx_sim_sizes(p, &sim->z)) != SX_OK) return st;
    if (work_len < sim->z.work_len) return SX_E_SIZE;
    if (sim->z.nnf_in && (!VF || !vF0)) return SX_E_NULL;
    sim->p = *p;
    sim->V = V; sim->v0 = v0; sim->VF = VF; sim->vF0 = vF0;
    sim->state = work;
    sim->rkw = work + sim->z.nstate;
    sim->sigma = sim->rkw + 3 * sim->z.nstate;
    sim->sigmaF = sim->sigma + p->nn.n_hidden + 1;
    /* A_S = A_F - B_F K_F (6.32) */
    for (i = 0; i < 4; i++)
        for (j = 0; j < 4; j++)
            sim->AS[i * 4 + j] = p->AF[i * 4 + j] - p->BF[i] * p->KF[j];
    sx_mat_mul(p->KffT_inv, 2, 2, p->Hff_inv, 2, sim->KH);
    return sx_sim_reset(sim, NULL, NULL);
}

int sx_sim_reset(sx_sim *sim, const double *W0, const double *WF0)
{
    int i;
    double *s;
    if (!sim || !sim->state) return SX_E_NULL;
    s = sim->state;
    memset(s, 0, sizeof(double) * (size_t)sim->z.nstate);
    for (i = 0; i < sim->z.nx; i++) s[i] = sim->p.x0[i];
    if (sim->z.nnf_in) {
        for (i = 0; i < 4; i++) {
            s[SX_OFF_Z(sim) + i] = sim->p.zeta0[i];
            s[SX_OFF_ZH(sim) + i] = sim->p.zeta_hat0[i];
        }
        if (WF0) memcpy(s + SX_OFF_WF(sim), WF0, sizeof(double) * (size_t)sim->z.nwf);
    }
    if (W0) memcpy(s + SX_OFF_W(sim), W0, sizeof(double) * (size_t)sim->z.nw);
    sim->wnorm0 = sx_vec_norm(s + SX_OFF_W(sim), sim->z.nw);
    sim->wfnorm0 = sim->z.nnf_in ? sx_vec_norm(s + SX_OFF_WF(sim), sim->z.nwf) : 0.0;
    sim->k = 0;
    sim->uF_prev = sim->p.uF0;
    sim->held = 0;
    memset(&sim->cur, 0, sizeof sim->cur);
    return SX_OK;
}

int sx_sim_output(sx_sim *sim, const double *ref, sx_sample *out)
{
    sx_sample *s;
    int i;
    if (!sim || !ref) return SX_E_NULL;
    s = &sim->cur;
    s->t = (double)sim->k * sim->p.dt;
    for (i = 0; i < sim->z.nx; i++) s->x[i] = sim->state[i];
    if (sim->p.law == SX_LAW_BRUNOVSKY) sx_ctrl_brunovsky(sim, ref);
    else sx_ctrl_lagrange(sim, ref);
    /* ||W||_F (2.2); a switched-off NN keeps its initial weights and norm */
    s->nn_wnorm = sim->p.nn.on ? sx_vec_norm(sim->state + SX_OFF_W(sim), sim->z.nw) : sim->wnorm0;
    if (sim->z.nnf_in) {
        sx_ctrl_fast(sim);
        s->nnf_wnorm = sim->p.nnf.on ? sx_vec_norm(sim->state + SX_OFF_WF(sim), sim->z.nwf) : sim->wfnorm0;
    }
    sim->held = 1;
    if (out) *out = *s;
    if (!finite_all(s->u, sim->z.nj) || !isfinite(s->u_F)) return SX_E_DIVERGED;
    return SX_OK;
}

/* Right-hand side of the plant, fast subsystem and estimator with the held
 * inputs (the NN weights are advanced by sx_nn_rk4). */
static int sim_rhs(double t, const double *x, double *xd, void *ud)
{
    sx_sim *sim = (sx_sim *)ud;
    const sx_params *p = &sim->p;
    int st = SX_OK;
    switch (p->plant) {
    case SX_PLANT_PENDULUM: sx_pendulum_rhs(p, x, sim->h_tau, xd); break;
    case SX_PLANT_TWOLINK: st = sx_twolink_rhs(p, t, x, sim->h_tau, xd); break;
    default:
        sx_flex_slow_rhs(p, x, sim->h_tau, xd);
        sx_flex_fast_rhs(p, p->AF, x + SX_OFF_Z(sim), sim->h_tauF, xd + SX_OFF_Z(sim));
        sx_flex_fast_rhs(p, sim->AS, x + SX_OFF_ZH(sim), sim->h_uest, xd + SX_OFF_ZH(sim));
        break;
    }
    return st;
}

int sx_sim_advance(sx_sim *sim)
{
    int st, i;
    if (!sim) return SX_E_NULL;
    if (!sim->held) return SX_E_STATE;
    st = sx_rk4_step(sim_rhs, (double)sim->k * sim->p.dt, sim->p.dt, SX_OFF_W(sim), sim->state, sim->rkw, sim);
    /* the tuning laws, same RK4 step, closed form; a switched-off NN keeps its weights */
    if (sim->p.nn.on)
        sx_nn_rk4(sim->state + SX_OFF_W(sim), sim->p.nn.n_hidden, sim->z.nj, sim->sigma, sim->h_a, sim->h_c,
                  sim->p.dt);
    if (sim->z.nnf_in && sim->p.nnf.on)
        sx_nn_rk4(sim->state + SX_OFF_WF(sim), sim->p.nnf.n_hidden, 1, sim->sigmaF, &sim->h_aF, sim->h_cF,
                  sim->p.dt);
    sim->k++;
    sim->held = 0;
    sim->uF_prev = sim->cur.u_F;
    if (st != SX_OK) return st;
    if (!finite_all(sim->state, SX_OFF_W(sim))) return SX_E_DIVERGED;
    if (sim->p.nn.on && !finite_all(sim->state + SX_OFF_W(sim), sim->z.nw)) return SX_E_DIVERGED;
    if (sim->z.nnf_in && sim->p.nnf.on && !finite_all(sim->state + SX_OFF_WF(sim), sim->z.nwf))
        return SX_E_DIVERGED;
    if (sim->p.bound > 0.0) {
        for (i = 0; i < sim->z.nx; i++)
            if (fabs(sim->state[i]) > sim->p.bound) return SX_E_DIVERGED;
        for (i = 0; i < (sim->z.nnf_in ? 4 : 0); i++)
            if (fabs(sim->state[SX_OFF_Z(sim) + i]) > sim->p.bound) return SX_E_DIVERGED;
    }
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
const double *sx_sim_weights(const sx_sim *sim) { return sim ? sim->state + SX_OFF_W(sim) : NULL; }
const double *sx_sim_weights_F(const sx_sim *sim)
{
    return (sim && sim->z.nnf_in) ? sim->state + SX_OFF_WF(sim) : NULL;
}

static void put(double *col, long k, const double *src, int w)
{
    int i;
    double *dst = col + (size_t)k * (size_t)w;
    for (i = 0; i < w; i++) dst[i] = src[i];
}

#define PUT(col, src, w) do { if (sig->col) put(sig->col, k, (src), (w)); } while (0)
#define PUT1(col, val) do { if (sig->col) sig->col[k] = (val); } while (0)

static void store(const sx_sim *sim, long k, const sx_signals *sig)
{
    const sx_sample *s = &sim->cur;
    const int nx = sim->z.nx, nj = sim->z.nj;
    PUT1(t, s->t);
    PUT(x, s->x, nx); PUT(xd, s->xd, nx); PUT(e, s->e, nx);
    PUT(r, s->r, nj); PUT(w, s->w, nj); PUT(v, s->v, nj); PUT(u, s->u, nj);
    PUT(tau, s->tau, nj); PUT(delta, s->delta, nj); PUT(nn_out, s->nn_out, nj);
    PUT1(nn_wnorm, s->nn_wnorm);
    PUT(nn_W, sim->state + SX_OFF_W(sim), sim->z.nw);
    if (sim->z.nnf_in) {
        PUT(zeta, s->zeta, 4); PUT(zeta_hat, s->zeta_hat, 4); PUT(zeta_tilde, s->zeta_tilde, 4);
        PUT(xi_bar, s->xi_bar, 2); PUT(qf, s->qf, 2); PUT(qf_dot, s->qf_dot, 2);
        PUT1(w_F, s->w_F); PUT1(v_F, s->v_F); PUT1(u_F, s->u_F); PUT1(tau_F, s->tau_F);
        PUT1(delta_F, s->delta_F); PUT1(nnf_out, s->nnf_out); PUT1(nnf_wnorm, s->nnf_wnorm);
        PUT(nnf_W, sim->state + SX_OFF_WF(sim), sim->z.nwf);
    }
}

int sx_sim_run(sx_sim *sim, long n_samples, const double *ref, const sx_signals *sig, long *n_done)
{
    long k;
    int st = SX_OK;
    if (!sim || !ref || !sig || !n_done) return SX_E_NULL;
    *n_done = 0;
    if (n_samples < 0) return SX_E_SIZE;
    for (k = 0; k < n_samples; k++) {
        st = sx_sim_output(sim, ref + (size_t)k * (size_t)sim->z.nref, NULL);
        store(sim, k, sig);
        *n_done = k + 1;
        if (st != SX_OK) break;
        if (k + 1 < n_samples && (st = sx_sim_advance(sim)) != SX_OK) break;
    }
    return st;
}
