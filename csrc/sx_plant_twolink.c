/* sx_plant_twolink.c -- planar two-link arm of Sec. 4.4 in the form (4.1):
 *   M(q) q'' + Vm(q, q') q' + G(q) + tau_d = tau,   G = 0, no friction,
 * point masses m1, m2 at the link ends (Lewis et al.), tau_d of (4.27).
 * State x = [q1, q2, q1', q2']. */
#include <math.h>
#include "sx_internal.h"

void sx_twolink_M(const sx_params *p, const double *q, double *M)
{
    const double c2 = cos(q[1]);
    const double a = p->m2 * p->l2 * p->l2;
    const double b = p->m2 * p->l1 * p->l2;
    M[0] = (p->m1 + p->m2) * p->l1 * p->l1 + a + 2.0 * b * c2;
    M[1] = a + b * c2;
    M[2] = M[1];
    M[3] = a;
}

void sx_twolink_Vm(const sx_params *p, const double *q, const double *qd, double *Vm)
{
    const double s = p->m2 * p->l1 * p->l2 * sin(q[1]);
    Vm[0] = -s * qd[1];
    Vm[1] = -s * (qd[0] + qd[1]);
    Vm[2] = s * qd[0];
    Vm[3] = 0.0;
}

void sx_twolink_disturbance(const sx_params *p, double t, double *td)
{
    /* (4.27): tau_d = [2 sin t, 2 cos t]^T */
    td[0] = p->td_amp[0] * sin(p->td_omega * t);
    td[1] = p->td_amp[1] * cos(p->td_omega * t);
}

int sx_twolink_rhs(const sx_params *p, double t, const double *x, const double *tau, double *xdot)
{
    double M[4], Minv[4], Vm[4], td[2], rhs[2], vq[2];
    int st;
    sx_twolink_M(p, x, M);
    sx_twolink_Vm(p, x, x + 2, Vm);
    sx_twolink_disturbance(p, t, td);
    sx_mat_vec(Vm, 2, 2, x + 2, vq);
    rhs[0] = tau[0] - vq[0] - td[0];
    rhs[1] = tau[1] - vq[1] - td[1];
    if ((st = sx_mat_inv2(M, Minv)) != SX_OK) return SX_E_DIVERGED;
    xdot[0] = x[2];
    xdot[1] = x[3];
    sx_mat_vec(Minv, 2, 2, rhs, xdot + 2); /* q'' = M^{-1}(tau - Vm q' - tau_d) */
    return SX_OK;
}
