/* sx_plant_flexible.c -- the flexible link of Ch. 6 as simulated in Appendix A.
 *
 * Slow (rigid) subsystem (6.6), Appendix A flexibleR_dyn:
 *   q_r'' = -flex_d q_r' + flex_g tau     (flex_d = 0.0091, flex_g = 0.4541
 *                                           = 1/M_rr of (6.45))
 * Fast subsystem (6.7)/(6.8) in the fast time eta = t/eps, integrated in t:
 *   zeta' = (1/eps) (A_F zeta + B_F tau_F)                (flexibleF_dyn)
 * Estimator (Appendix A flexibleFE_dyn) uses the same form with A_S of
 * (6.32) in place of A_F (Appendix A's AS is unstable; docs/fidelity.md).
 * Flexible-mode outputs (Sec. 6.2, (6.9)):
 *   zeta_bar = KH (-Vbar_fr1 q_r' + Bbar_f1 tau),  KH = Ktilde_ff^{-1} Hbar_ff^{-1}
 * (KH is computed once, by sx_sim_init). */
#include "sx_internal.h"

double sx_flex_slow_f(const sx_params *p, const double *x)
{
    return -p->flex_d * x[1];
}

void sx_flex_slow_rhs(const sx_params *p, const double *x, const double *tau, double *xdot)
{
    xdot[0] = x[1];
    xdot[1] = sx_flex_slow_f(p, x) + p->flex_g * tau[0];
}

void sx_flex_fast_rhs(const sx_params *p, const double *A, const double *zeta, double input, double *zdot)
{
    int i;
    const double ie = 1.0 / p->eps;
    const double z0 = zeta[0], z1 = zeta[1], z2 = zeta[2], z3 = zeta[3];
    for (i = 0; i < 4; i++) {
        const double *a = A + 4 * i; /* row i of A, summed left to right as sx_mat_vec does */
        const double Az = 0.0 + a[0] * z0 + a[1] * z1 + a[2] * z2 + a[3] * z3;
        zdot[i] = ie * (Az + p->BF[i] * input);
    }
}

void sx_flex_xi_bar(const sx_params *p, const double *KH, double qr_dot, double tau, double *xi)
{
    double vb[2];
    vb[0] = -p->Vfr[0] * qr_dot + p->Bf[0] * tau;
    vb[1] = -p->Vfr[1] * qr_dot + p->Bf[1] * tau;
    sx_mat_vec(KH, 2, 2, vb, xi);
}
