/* sx_plant_twolink.c -- planar two-link arm of Sec. 4.4 in the form (4.1):
 *   M(q) q'' + Vm(q, q') q' + G(q) + tau_d = tau,   G = 0, no friction,
 * point masses m1, m2 at the link ends (Lewis et al.), tau_d of (4.27).
 * State x = [q1, q2, q1', q2'], two inputs.  q'' by a Cholesky solve of the
 * mass matrix (sx_chol_solve). */
#include <math.h>
#include "sx_internal.h"

void sx_twolink_M(const sx_twolink_params *p, const double *q, double *M)
{
    const double c2 = cos(q[1]);
    const double a = p->m2 * p->l2 * p->l2;
    const double b = p->m2 * p->l1 * p->l2;
    M[0] = (p->m1 + p->m2) * p->l1 * p->l1 + a + 2.0 * b * c2;
    M[1] = a + b * c2;
    M[2] = M[1];
    M[3] = a;
}

void sx_twolink_Vm(const sx_twolink_params *p, const double *q, const double *qd, double *Vm)
{
    const double s = p->m2 * p->l1 * p->l2 * sin(q[1]);
    Vm[0] = -s * qd[1];
    Vm[1] = -s * (qd[0] + qd[1]);
    Vm[2] = s * qd[0];
    Vm[3] = 0.0;
}

/* (4.27): tau_d = [2 sin t, 2 cos t]^T */
static void disturbance(const sx_twolink_params *p, double t, double *td)
{
    td[0] = p->td_amp[0] * sin(p->td_omega * t);
    td[1] = p->td_amp[1] * cos(p->td_omega * t);
}

static int check(const sx_params *p)
{
    const sx_twolink_params *q = &p->twolink;
    if (!(q->m2 > 0.0 && q->l1 > 0.0 && q->l2 > 0.0 && q->m1 >= 0.0)) return SX_E_PARAM;
    if (!isfinite(q->m1) || !isfinite(q->m2) || !isfinite(q->l1) || !isfinite(q->l2)) return SX_E_PARAM;
    if (!isfinite(q->td_amp[0]) || !isfinite(q->td_amp[1]) || !isfinite(q->td_omega)) return SX_E_PARAM;
    return SX_OK;
}

static void init(const sx_params *p, double *x)
{
    int i;
    for (i = 0; i < 4; i++) x[i] = p->x0[i];
}

static int rhs(const sx_params *p, double t, const double *x, const double *u, double *xdot)
{
    double M[4], Vm[4], td[2], vq[2];
    sx_twolink_M(&p->twolink, x, M);
    sx_twolink_Vm(&p->twolink, x, x + 2, Vm);
    disturbance(&p->twolink, t, td);
    sx_mat_vec(Vm, 2, 2, x + 2, vq);
    xdot[0] = x[2];
    xdot[1] = x[3];
    xdot[2] = u[0] - vq[0] - td[0];
    xdot[3] = u[1] - vq[1] - td[1];
    /* q'' = M^{-1}(tau - Vm q' - tau_d) */
    if (sx_chol_solve(2, M, xdot + 2) != SX_OK) return SX_E_DIVERGED;
    return SX_OK;
}

/* tau = M(q_d) q_d'' + Vm(q_d, q_d') q_d' + tau_d(t) */
static int inverse(const sx_params *p, double t, const double *ref, double *tau)
{
    double M[4], Vm[4], td[2], Ma[2], Vb[2];
    sx_twolink_M(&p->twolink, ref, M);
    sx_twolink_Vm(&p->twolink, ref, ref + 2, Vm);
    disturbance(&p->twolink, t, td);
    sx_mat_vec(M, 2, 2, ref + 4, Ma);
    sx_mat_vec(Vm, 2, 2, ref + 2, Vb);
    tau[0] = Ma[0] + Vb[0] + td[0];
    tau[1] = Ma[1] + Vb[1] + td[1];
    return SX_OK;
}

/* (4.5) with the known model and G = 0: fhat = M(q) a + Vm(q, q') b */
static void lagrange(const sx_params *p, const double *x, const double *a, const double *b, double *fhat)
{
    double M[4], Vm[4], Ma[2], Vb[2];
    sx_twolink_M(&p->twolink, x, M);
    sx_twolink_Vm(&p->twolink, x, x + 2, Vm);
    sx_mat_vec(M, 2, 2, a, Ma);
    sx_mat_vec(Vm, 2, 2, b, Vb);
    fhat[0] = Ma[0] + Vb[0];
    fhat[1] = Ma[1] + Vb[1];
}

static const char *const labels[] = {"q1", "q2", "q1_dot", "q2_dot"};

/* Sec. 4.4: (4.25)-(4.28) */
static void example(sx_params *p)
{
    p->twolink.m1 = 1.8; p->twolink.m2 = 2.0; p->twolink.l1 = p->twolink.l2 = 1.0;
    p->twolink.td_amp[0] = p->twolink.td_amp[1] = 2.0; p->twolink.td_omega = 1.0;
    p->actuator.tau_max = 10; p->actuator.tau_min = -10; p->actuator.slope = 1;
    p->controller.law = SX_LAW_LAGRANGE;
    p->controller.Kv[0] = p->controller.Kv[1] = 500; p->controller.lam[0] = p->controller.lam[1] = 10;
    p->nn.n_hidden = 40; p->nn.S = 2; p->nn.k = 0.002;
}

const sx_plant_ops sx_plant_twolink_ops = {
    "twolink", 2, 4, 2, 0, labels, check, init, rhs, inverse, NULL, lagrange, NULL, 0, NULL, 0, example,
};
