/* sx_fast.c -- the fast loop of the composite controller, Ch. 6, for a plant
 * with a fast subsystem (plant ops nfast = 4: the flexible link):
 *   u_F = -K_F zeta - NN_F - v_F (6.30),  v_F = sign(B_F^T zeta) eps_M (6.34),
 *   tau_F = actuator(u_F) (6.10) on the plant's own fast input channel, or,
 *   where the plant has one actuator for both (the coupled arm, fast_in < nj),
 *   tau = actuator(u_bar + u_F) on that channel and tau_F = tau - tau_bar,
 *   tau_bar = actuator(u_bar), so that tau = u_bar + delta_bar + u_F + delta_F (6.10),
 *   W_F' = (1/eps)(Gamma sigma_F e^T B_F - h Gamma ||e|| W_F) (6.35) in t = eps eta,
 *   e = zeta (the text) or zeta_tilde (Appendix A),
 * and the estimator of zeta, with A_S = A_F - B_F K_F (6.32) (docs/fidelity.md):
 *   stable (from (6.31)-(6.32)):  zeta_hat' = (1/eps)(A_S zeta_hat + B_F (u_F + NN_F + K_F zeta)),
 *     whose error obeys zeta_tilde' = (1/eps)(A_S zeta_tilde + B_F (delta_F - NN_F));
 *   appendix (flexibleFE_dyn, A_S in place of its unstable AS):
 *     zeta_hat' = (1/eps)(A_S zeta_hat + B_F (u_F + NN_F)).
 * zeta comes from the plant's fast hook (what the controller measures).
 * Quasi-steady state (Sec. 6.2):
 *   zeta_bar = KH (-Vbar_fr1 q_r' + Bbar_f1 tau_bar),  KH = Ktilde_ff^{-1} Hbar_ff^{-1};
 * zeta, q_f and q_f' from the plant (reduced: q_f = eps^2 (zeta1 + zeta_bar) (6.9)).
 * Controller state: zeta_hat [4] (continuous); u_F of the previous sample.
 * x is what the controller measures (the sensor's y, or the state itself);
 * the signals tip, qf and qf_dot are from the true state. */
#include <math.h>
#include "sx_internal.h"

int sx_fast_check(const sx_params *p)
{
    int i;
    const sx_fast_params *f = &p->fast;
    if (p->nnf.n_hidden < 1 || !isfinite(p->nnf.S) || !isfinite(p->nnf.k) || !isfinite(f->epsM) ||
        !isfinite(f->uF0))
        return SX_E_PARAM;
    for (i = 0; i < SX_NF; i++)
        if (!isfinite(f->KF[i]) || !isfinite(f->zeta_hat0[i])) return SX_E_PARAM;
    if (f->err != SX_FASTERR_ZETA && f->err != SX_FASTERR_ZETA_TILDE) return SX_E_PARAM;
    if (f->estimator != SX_FASTEST_STABLE && f->estimator != SX_FASTEST_APPENDIX) return SX_E_PARAM;
    return SX_OK;
}

void sx_fast_init(sx_sim *sim)
{
    const sx_flexible_params *q = &sim->p.flexible;
    int i, j;
    /* A_S = A_F - B_F K_F (6.32) */
    for (i = 0; i < 4; i++)
        for (j = 0; j < 4; j++)
            sim->AS[i * 4 + j] = q->AF[i * 4 + j] - q->BF[i] * sim->p.fast.KF[j];
    sx_mat_mul(q->KffT_inv, 2, 2, q->Hff_inv, 2, sim->KH);
}

static void xi_bar(const sx_flexible_params *q, const double *KH, double qr_dot, double tau, double *xi)
{
    double vb[2];
    vb[0] = -q->Vfr[0] * qr_dot + q->Bf[0] * tau;
    vb[1] = -q->Vfr[1] * qr_dot + q->Bf[1] * tau;
    sx_mat_vec(KH, 2, 2, vb, xi);
}

void sx_fast_output(sx_sim *sim, const double *x)
{
    const sx_params *p = &sim->p;
    const sx_flexible_params *q = &p->flexible;
    const sx_fast_params *f = &p->fast;
    const sx_actuator_ops *act = sx_act_of(sim);
    const int ch = sx_plant_of(sim)->fast_in; /* the plant's input channel of the fast torque */
    sx_sample *s = &sim->cur;
    double zeta[4];
    const double *zh = sim->state + sim->z.off_c;
    const double *WF = sim->state + sim->z.off_WF;
    const int LF = p->nnf.n_hidden;
    double xnn[9];
    const double *err;
    int i;

    /* quasi-steady state, Sec. 6.2, from the slow torque tau_bar = sat(u_bar) */
    xi_bar(q, sim->KH, x[1], s->tau[0], s->xi_bar);
    /* what the controller measures: zeta and the flexible modes (the plant's hook) */
    sx_plant_of(sim)->fast(p, x, s->xi_bar, zeta, s->qf, s->qf_dot);
    /* the tip (reflected tip of Sec. 6.2): q_r - w(L)/L, w(L) = sum_i sin(i pi) q_fi = 0 for the
     * pinned-pinned modes of Sec. 6.6: the tip lies on the joint angle */
    s->tip = sim->state[0]; /* the true joint angle (x is the measured state under a sensor) */
    if (x != sim->state) { /* a sensor: the recorded modes are the true ones, the control reads zeta from y */
        double xt[2], zt[4];
        xi_bar(q, sim->KH, sim->state[1], s->tau[0], xt);
        sx_plant_of(sim)->fast(p, sim->state, xt, zt, s->qf, s->qf_dot);
    }
    for (i = 0; i < 4; i++) {
        s->zeta[i] = zeta[i];
        s->zeta_hat[i] = zh[i];
        s->zeta_tilde[i] = zeta[i] - zh[i];
    }

    if (p->nnf.on) {
        for (i = 0; i < 4; i++) { xnn[i] = zeta[i]; xnn[4 + i] = s->zeta_tilde[i]; }
        xnn[8] = sim->uF_prev;             /* Appendix A x_NNF[8] = uF (previous sample) */
        sx_nn_sigma(sim->VF, sim->vF0, 9, LF, xnn, sim->sigmaF);
    }
    if (f->on && !p->controller.open_loop) {
        s->w_F = -sx_vec_dot(f->KF, zeta, 4);                                    /* -K_F zeta (6.30) */
        s->v_F = f->robust ? sx_sign(sx_vec_dot(q->BF, zeta, 4)) * f->epsM : 0.0; /* (6.34) */
        s->nnf_out = 0.0;
        if (p->nnf.on) sx_nn_output(WF, LF, 1, sim->sigmaF, &s->nnf_out);
        s->u_F = s->w_F - s->nnf_out - s->v_F;                                   /* (6.30) */
    } else {
        s->w_F = s->v_F = s->nnf_out = s->u_F = 0.0;
    }
    if (ch < sim->z.nj) { /* one actuator for the composite command u_bar + u_F */
        const double uc = sim->h_cmd[ch] + s->u_F;
        const double tc = act->output(&p->actuator, sim->act + ch * act->nstate, s->t, uc);
        s->tau_F = tc - s->tau[ch];       /* the fast share of the one torque, (6.10) */
        s->delta_F = s->tau_F - s->u_F;
        sim->h_u[ch] = tc;
        sim->h_cmd[ch] = uc;
    } else {              /* the fast subsystem's own input, tau_F = sat(u_F) (6.10) */
        s->tau_F = act->output(&p->actuator, sim->act + ch * act->nstate, s->t, s->u_F);
        s->delta_F = s->tau_F - s->u_F;
        sim->h_u[ch] = s->tau_F;
        sim->h_cmd[ch] = s->u_F;
    }
    sim->h_uest = s->u_F + s->nnf_out;        /* Appendix A: BF*(tauF + NNF) with tauF := uF */
    if (f->estimator == SX_FASTEST_STABLE)    /* + the output injection B_F K_F zeta (docs/fidelity.md) */
        sim->h_uest = sim->h_uest + sx_vec_dot(f->KF, zeta, 4);

    /* (6.35) in t = eps*eta */
    err = f->err == SX_FASTERR_ZETA_TILDE ? s->zeta_tilde : zeta;
    sim->h_aF = p->nnf.on ? p->nnf.S * sx_vec_dot(err, q->BF, 4) / q->eps : 0.0;
    sim->h_cF = (p->nnf.on && p->nnf.emod) ? p->nnf.k * p->nnf.S * sx_vec_norm(err, 4) / q->eps : 0.0;
}

void sx_fast_rhs(const sx_sim *sim, const double *zh, double *zhdot)
{
    const sx_flexible_params *q = &sim->p.flexible;
    const double ie = 1.0 / q->eps;
    const double z0 = zh[0], z1 = zh[1], z2 = zh[2], z3 = zh[3];
    int i;
    for (i = 0; i < 4; i++) {
        const double *a = sim->AS + 4 * i;
        const double Az = 0.0 + a[0] * z0 + a[1] * z1 + a[2] * z2 + a[3] * z3;
        zhdot[i] = ie * (Az + q->BF[i] * sim->h_uest);
    }
}

/* The fast loop's signals (Ch. 6), written where the plant has a fast subsystem. */
const sx_signal_desc sx_fast_signals[] = {
    {"zeta", SX_SRC_SAMPLE, SX_AT(zeta), SX_WIDTH_FIXED, SX_NF, SX_COLUMN(zeta)},
    {"zeta_hat", SX_SRC_SAMPLE, SX_AT(zeta_hat), SX_WIDTH_FIXED, SX_NF, SX_COLUMN(zeta_hat)},
    {"zeta_tilde", SX_SRC_SAMPLE, SX_AT(zeta_tilde), SX_WIDTH_FIXED, SX_NF, SX_COLUMN(zeta_tilde)},
    {"xi_bar", SX_SRC_SAMPLE, SX_AT(xi_bar), SX_WIDTH_FIXED, 2, SX_COLUMN(xi_bar)},
    {"qf", SX_SRC_SAMPLE, SX_AT(qf), SX_WIDTH_FIXED, 2, SX_COLUMN(qf)},
    {"qf_dot", SX_SRC_SAMPLE, SX_AT(qf_dot), SX_WIDTH_FIXED, 2, SX_COLUMN(qf_dot)},
    {"w_F", SX_SRC_SAMPLE, SX_AT(w_F), SX_WIDTH_FIXED, 1, SX_COLUMN(w_F)},
    {"v_F", SX_SRC_SAMPLE, SX_AT(v_F), SX_WIDTH_FIXED, 1, SX_COLUMN(v_F)},
    {"u_F", SX_SRC_SAMPLE, SX_AT(u_F), SX_WIDTH_FIXED, 1, SX_COLUMN(u_F)},
    {"tau_F", SX_SRC_SAMPLE, SX_AT(tau_F), SX_WIDTH_FIXED, 1, SX_COLUMN(tau_F)},
    {"delta_F", SX_SRC_SAMPLE, SX_AT(delta_F), SX_WIDTH_FIXED, 1, SX_COLUMN(delta_F)},
    {"nnf_out", SX_SRC_SAMPLE, SX_AT(nnf_out), SX_WIDTH_FIXED, 1, SX_COLUMN(nnf_out)},
    {"nnf_wnorm", SX_SRC_SAMPLE, SX_AT(nnf_wnorm), SX_WIDTH_FIXED, 1, SX_COLUMN(nnf_wnorm)},
    {"nnf_W", SX_SRC_WF, 0, SX_WIDTH_NWF, 0, SX_COLUMN(nnf_W)},
    {"tip", SX_SRC_SAMPLE, SX_AT(tip), SX_WIDTH_FIXED, 1, SX_COLUMN(tip)},
};
const int sx_fast_nsignals = (int)(sizeof sx_fast_signals / sizeof sx_fast_signals[0]);
