/* sx_control.c -- the controllers: tracking laws and NN compensators.
 *
 * One call computes every control of one sample from the current state and
 * the reference row, fills sim->cur and the held inputs of the right-hand
 * side (zero-order hold over the next RK4 step, as in Appendix A).
 *
 *   sx_ctrl_brunovsky  Ch. 3 (and the slow loop of Ch. 6 as coded in
 *                      Appendix A): (3.3)-(3.5), (3.9), (3.11), (3.13),
 *                      (3.17), (3.18)
 *   sx_ctrl_lagrange   Ch. 4: (4.2), (4.3), (4.5), (4.7), (4.10), (4.11),
 *                      (4.14), (4.15); and the text's form of the Ch. 6
 *                      slow loop: (6.12), (6.13), (6.15), (6.16), (6.19),
 *                      (6.20), (6.22), (6.23)
 *   sx_ctrl_fast       Ch. 6 fast loop: (6.30), (6.34), (6.35), (6.10)
 */
#include <math.h>
#include "sx_internal.h"

static double slow_f(const sx_params *p, const double *x)
{
    return p->plant == SX_PLANT_PENDULUM ? sx_pendulum_f(p, x) : sx_flex_slow_f(p, x);
}

static double slow_g(const sx_params *p)
{
    return p->plant == SX_PLANT_PENDULUM ? p->pend_g : p->flex_g;
}

static void actuate(sx_sim *sim, int j)
{
    sx_sample *s = &sim->cur;
    s->tau[j] = sx_act_sat(&sim->p.act, s->u[j]);   /* (1.1) */
    s->delta[j] = s->tau[j] - s->u[j];              /* (1.2) */
    sim->h_tau[j] = s->tau[j];
}

void sx_ctrl_brunovsky(sx_sim *sim, const double *ref)
{
    const sx_params *p = &sim->p;
    sx_sample *s = &sim->cur;
    const double *x = sim->state;
    const double *W = sim->state + SX_OFF_W(sim);
    const int L = p->nn.n_hidden;
    const double g = slow_g(p);
    const double k1 = p->lam[0];
    double fhat, Yd, xnn[4];

    s->xd[0] = ref[0];                       /* x_d = [y_d, y_d'] (3.2) */
    s->xd[1] = ref[1];
    s->e[0] = x[0] - ref[0];                 /* e = x - x_d (3.3) */
    s->e[1] = x[1] - ref[1];
    s->r[0] = k1 * s->e[0] + s->e[1];        /* r = K^T e, K = [k1, 1] (3.4) */
    fhat = p->fhat ? slow_f(p, x) : 0.0;     /* fixed estimate of f (3.10) */
    Yd = -ref[2] + k1 * s->e[1];             /* Y_d = -y_d^(n) + k1 e2 (3.5) */
    s->v[0] = p->robust ? -p->fM * sx_sign(s->r[0]) : 0.0;          /* (3.17) */
    s->w[0] = (-fhat - Yd + s->v[0] - p->Kv[0] * s->r[0]) / g;      /* (3.9) */

    s->nn_out[0] = 0.0;
    if (p->nn.on) {
        xnn[0] = s->xd[0]; xnn[1] = s->xd[1];    /* x_NN = [x_d, e] (Sec. 3.3) */
        xnn[2] = s->e[0]; xnn[3] = s->e[1];
        sx_nn_sigma(sim->V, sim->v0, 4, L, xnn, sim->sigma);
        sx_nn_output(W, L, 1, sim->sigma, s->nn_out);                 /* (3.13) */
    }
    s->u[0] = s->w[0] - s->nn_out[0];        /* u = w - phi_hat (3.11) */
    if (p->open_loop)                        /* feedforward along the reference */
        s->u[0] = (ref[2] - slow_f(p, s->xd)) / g;
    actuate(sim, 0);

    /* (3.18): W' = S sigma r g - k S |r| W, held over the step */
    sim->h_a[0] = p->nn.on ? p->nn.S * g * s->r[0] : 0.0;
    sim->h_c = (p->nn.on && p->nn.emod) ? p->nn.k * p->nn.S * fabs(s->r[0]) : 0.0;
}

void sx_ctrl_lagrange(sx_sim *sim, const double *ref)
{
    const sx_params *p = &sim->p;
    sx_sample *s = &sim->cur;
    const double *x = sim->state;
    const double *W = sim->state + SX_OFF_W(sim);
    const int L = p->nn.n_hidden, nj = sim->z.nj;
    double xnn[4 * SX_MAX_J], M[4], Vm[4], a[SX_MAX_J], b[SX_MAX_J], Ma[SX_MAX_J], Vb[SX_MAX_J];
    double fhat[SX_MAX_J], nr;
    /* flexible link, slow subsystem (6.11): M_r = 1/g, D_r = d/g (Appendix A) */
    const double Mr = 1.0 / p->flex_g, Dr = p->flex_d / p->flex_g;
    int j;

    for (j = 0; j < nj; j++) {
        s->xd[j] = ref[j];                             /* q_d */
        s->xd[nj + j] = ref[nj + j];                   /* q_d' */
        s->e[j] = ref[j] - x[j];                       /* e = q_d - q (4.2)/(6.12) */
        s->e[nj + j] = ref[nj + j] - x[nj + j];        /* e' */
        s->r[j] = s->e[nj + j] + p->lam[j] * s->e[j];  /* r = e' + Lambda e (4.3)/(6.13) */
        a[j] = ref[2 * nj + j] + p->lam[j] * s->e[nj + j];
        b[j] = ref[nj + j] + p->lam[j] * s->e[j];
    }
    if (p->fhat && p->plant == SX_PLANT_TWOLINK) {    /* (4.5) with the model, G = 0 */
        sx_twolink_M(p, x, M);
        sx_twolink_Vm(p, x, x + 2, Vm);
        sx_mat_vec(M, 2, 2, a, Ma);
        sx_mat_vec(Vm, 2, 2, b, Vb);
        fhat[0] = Ma[0] + Vb[0];
        fhat[1] = Ma[1] + Vb[1];
    } else if (p->fhat) {                             /* (6.15) with the slow model, F = G = 0 */
        fhat[0] = Mr * a[0] + Dr * b[0];
    } else {
        fhat[0] = fhat[1] = 0.0;                       /* Sec. 4.4: fhat = 0 */
    }
    nr = sx_vec_norm(s->r, nj);
    for (j = 0; j < nj; j++) {
        /* (4.14): v = -(f_M + tau_M) r / ||r||  (for one joint: -f_M sign(r), (6.22)) */
        s->v[j] = (p->robust && nr > 0.0) ? -(p->fM + p->tauM) * s->r[j] / nr : 0.0;
        s->w[j] = fhat[j] - s->v[j] + p->Kv[j] * s->r[j]; /* (4.7)/(6.16) */
    }
    for (j = 0; j < 2 * nj; j++) {                     /* x_NN = [q_d, q_d', e, e'] (Sec. 4.2, (6.20)) */
        xnn[j] = s->xd[j];
        xnn[2 * nj + j] = s->e[j];
    }
    for (j = 0; j < nj; j++) s->nn_out[j] = 0.0;
    if (p->nn.on) {
        sx_nn_sigma(sim->V, sim->v0, 4 * nj, L, xnn, sim->sigma);
        sx_nn_output(W, L, nj, sim->sigma, s->nn_out);  /* (4.11)/(6.20) */
    }
    for (j = 0; j < nj; j++) s->u[j] = s->w[j] - s->nn_out[j]; /* (4.10)/(6.19) */
    if (p->open_loop && p->plant == SX_PLANT_TWOLINK) {  /* inverse dynamics along q_d */
        sx_twolink_M(p, s->xd, M);
        sx_twolink_Vm(p, s->xd, s->xd + 2, Vm);
        sx_mat_vec(M, 2, 2, ref + 4, Ma);
        sx_mat_vec(Vm, 2, 2, ref + 2, Vb);
        s->u[0] = Ma[0] + Vb[0];
        s->u[1] = Ma[1] + Vb[1];
    } else if (p->open_loop) {
        s->u[0] = Mr * ref[2] + Dr * ref[1];
    }
    for (j = 0; j < nj; j++) actuate(sim, j);

    /* (4.15)/(6.23): W' = -S sigma r^T - k S ||r|| W */
    for (j = 0; j < nj; j++) sim->h_a[j] = p->nn.on ? -p->nn.S * s->r[j] : 0.0;
    sim->h_c = (p->nn.on && p->nn.emod) ? p->nn.k * p->nn.S * nr : 0.0;
}

void sx_ctrl_fast(sx_sim *sim)
{
    const sx_params *p = &sim->p;
    sx_sample *s = &sim->cur;
    const double *zeta = sim->state + SX_OFF_Z(sim);
    const double *zh = sim->state + SX_OFF_ZH(sim);
    const double *WF = sim->state + SX_OFF_WF(sim);
    const int LF = p->nnf.n_hidden;
    const double e2 = p->eps * p->eps;
    double xnn[9];
    const double *err;
    int i;

    for (i = 0; i < 4; i++) {
        s->zeta[i] = zeta[i];
        s->zeta_hat[i] = zh[i];
        s->zeta_tilde[i] = zeta[i] - zh[i];
    }
    /* flexible-mode outputs, Sec. 6.2 and (6.9): q_f = eps^2 (zeta1 + zeta_bar), q_f' = eps zeta2 */
    sx_flex_xi_bar(p, sim->KH, sim->state[1], s->tau[0], s->xi_bar);
    for (i = 0; i < 2; i++) {
        s->qf[i] = e2 * (zeta[i] + s->xi_bar[i]);
        s->qf_dot[i] = p->eps * zeta[2 + i];
    }

    if (p->nnf.on) {
        for (i = 0; i < 4; i++) { xnn[i] = zeta[i]; xnn[4 + i] = s->zeta_tilde[i]; }
        xnn[8] = sim->uF_prev;             /* Appendix A x_NNF[8] = uF (previous sample) */
        sx_nn_sigma(sim->VF, sim->vF0, 9, LF, xnn, sim->sigmaF);
    }
    if (p->fast_on && !p->open_loop) {
        s->w_F = -sx_vec_dot(p->KF, zeta, 4);                                   /* -K_F zeta (6.30) */
        s->v_F = p->robust_F ? sx_sign(sx_vec_dot(p->BF, zeta, 4)) * p->epsM : 0.0; /* (6.34) */
        s->nnf_out = 0.0;
        if (p->nnf.on) sx_nn_output(WF, LF, 1, sim->sigmaF, &s->nnf_out);
        s->u_F = s->w_F - s->nnf_out - s->v_F;                                  /* (6.30) */
    } else {
        s->w_F = s->v_F = s->nnf_out = s->u_F = 0.0;
    }
    s->tau_F = sx_act_sat(&p->act, s->u_F);   /* tau_F = sat(u_F) (6.10) */
    s->delta_F = s->tau_F - s->u_F;
    sim->h_tauF = s->tau_F;
    sim->h_uest = s->u_F + s->nnf_out;        /* Appendix A: BF*(tauF + NNF) with tauF := uF */

    /* (6.35) in t = eps*eta: W_F' = (1/eps)(Gamma sigma zeta^T B_F - h Gamma ||zeta|| W_F) */
    err = p->fast_err ? s->zeta_tilde : zeta;
    sim->h_aF = p->nnf.on ? p->nnf.S * sx_vec_dot(err, p->BF, 4) / p->eps : 0.0;
    sim->h_cF = (p->nnf.on && p->nnf.emod) ? p->nnf.k * p->nnf.S * sx_vec_norm(err, 4) / p->eps : 0.0;
}
