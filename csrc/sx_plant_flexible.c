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
 *   zeta_bar = Ktilde_ff^{-1} Hbar_ff^{-1} (-Vbar_fr1 q_r' + Bbar_f1 tau). */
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
    sx_mat_vec(A, 4, 4, zeta, zdot);
    for (i = 0; i < 4; i++) zdot[i] = ie * (zdot[i] + p->BF[i] * input);
}

void sx_flex_xi_bar(const sx_params *p, double qr_dot, double tau, double *xi)
{
    double KH[4], vb[2];
    sx_mat_mul(p->KffT_inv, 2, 2, p->Hff_inv, 2, KH);
    vb[0] = -p->Vfr[0] * qr_dot + p->Bf[0] * tau;
    vb[1] = -p->Vfr[1] * qr_dot + p->Bf[1] * tau;
    sx_mat_vec(KH, 2, 2, vb, xi);
}
