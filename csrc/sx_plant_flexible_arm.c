/* sx_plant_flexible_arm.c -- the flexible link of Ch. 6 as the coupled arm of
 * Sec. 6.6, the truth plant of the composite controller:
 *   M q'' + D q' + K q = B tau,   q = [q_r, q_f1, q_f2]      (6.45), F = G = 0,
 * driven by the one saturated joint torque tau (u = [tau], nu = 1).
 * State x = [q_r, q_r', q_f1, q_f2, q_f1', q_f2'].
 *
 * The controller measures q, q' and forms, as Sec. 6.2 defines them,
 *   eps^2 zeta = q_f,  zeta1 = zeta - zeta_bar,  zeta2 = d zeta / d eta = q_f' / eps
 * (eta = t/eps), with zeta_bar from the reduced model of p->flexible (the
 * fast loop's model, sx_fast.c).  Its slow-loop models (affine, lagrange) are
 * the reduced model's too; the torque the reference needs is the rigid-body
 * torque of (6.45), M_rr q_d'' + D_rr q_d' (q_f = 0). */
#include <math.h>
#include "sx_internal.h"

static int check(const sx_params *p)
{
    const sx_flexible_arm_params *a = &p->flexible_arm;
    double M[9], b[3] = {0.0, 0.0, 0.0};
    int i, st;
    for (i = 0; i < 9; i++)
        if (!isfinite(a->M[i]) || !isfinite(a->D[i]) || !isfinite(a->K[i])) return SX_E_PARAM;
    for (i = 0; i < 3; i++) if (!isfinite(a->B[i])) return SX_E_PARAM;
    for (i = 0; i < 2; i++) if (!isfinite(a->qf0[i]) || !isfinite(a->qf_dot0[i])) return SX_E_PARAM;
    for (i = 0; i < 3; i++) /* M symmetric positive definite (a mass matrix) */
        if (a->M[3 * i + (i + 1) % 3] != a->M[3 * ((i + 1) % 3) + i]) return SX_E_PARAM;
    for (i = 0; i < 9; i++) M[i] = a->M[i];
    if ((st = sx_chol_solve(3, M, b)) != SX_OK) return st;
    return sx_flexible_check(p); /* the fast loop's model */
}

static void init(const sx_params *p, double *x)
{
    x[0] = p->x0[0];
    x[1] = p->x0[1];
    x[2] = p->flexible_arm.qf0[0];
    x[3] = p->flexible_arm.qf0[1];
    x[4] = p->flexible_arm.qf_dot0[0];
    x[5] = p->flexible_arm.qf_dot0[1];
}

/* q'' = M^{-1} (B tau - D q' - K q), the solve by Cholesky (sx_chol_solve) */
static int rhs(const sx_params *p, double t, const double *x, const double *u, double *xdot)
{
    const sx_flexible_arm_params *a = &p->flexible_arm;
    const double q[3] = {x[0], x[2], x[3]}, qd[3] = {x[1], x[4], x[5]};
    double M[9], b[3];
    int i, st;
    (void)t;
    for (i = 0; i < 3; i++) {
        const double *d = a->D + 3 * i, *k = a->K + 3 * i;
        const double Dq = 0.0 + d[0] * qd[0] + d[1] * qd[1] + d[2] * qd[2];
        const double Kq = 0.0 + k[0] * q[0] + k[1] * q[1] + k[2] * q[2];
        b[i] = a->B[i] * u[0] - Dq - Kq;
    }
    for (i = 0; i < 9; i++) M[i] = a->M[i];
    if ((st = sx_chol_solve(3, M, b)) != SX_OK) return st;
    xdot[0] = x[1];
    xdot[1] = b[0];
    xdot[2] = x[4];
    xdot[3] = x[5];
    xdot[4] = b[1];
    xdot[5] = b[2];
    return SX_OK;
}

/* rigid-body torque of (6.45) along the reference: M_rr q_d'' + D_rr q_d' */
static int inverse(const sx_params *p, double t, const double *ref, double *tau)
{
    (void)t;
    tau[0] = p->flexible_arm.M[0] * ref[2] + p->flexible_arm.D[0] * ref[1];
    return SX_OK;
}

/* Sec. 6.2: eps^2 zeta = q_f, zeta1 = zeta - zeta_bar, zeta2 = q_f'/eps */
static void fast(const sx_params *p, const double *x, const double *zeta_bar, double *zeta, double *qf,
                 double *qf_dot)
{
    const double eps = p->flexible.eps, e2 = eps * eps;
    int i;
    for (i = 0; i < 2; i++) {
        zeta[i] = x[2 + i] / e2 - zeta_bar[i];
        zeta[2 + i] = x[4 + i] / eps;
        qf[i] = x[2 + i];
        qf_dot[i] = x[4 + i];
    }
}

static const char *const labels[] = {"q_r", "q_r_dot", "q_f1", "q_f2", "q_f1_dot", "q_f2_dot"};

/* (6.45), with the reduced model's controller (Sec. 6.6) */
static void example(sx_params *p)
{
    static const double M[9] = {2.2024, 0.0517, 0.0410, 0.0517, 0.0026, 0.0036, 0.0410, 0.0036, 0.0080};
    static const double D[9] = {0.0200, 0.0013, 0.0027, 0.0013, 0.0001, 0.0002, 0.0027, 0.0002, 0.0004};
    static const double K[9] = {0.0, 0.0, 0.0, 0.0, 14.0733, 0.0, 0.0, 0.0, 225.1734};
    static const double B[3] = {1.0, 0.0668, 0.1337};
    int i;
    sx_flexible_example(p);
    for (i = 0; i < 9; i++) { p->flexible_arm.M[i] = M[i]; p->flexible_arm.D[i] = D[i]; p->flexible_arm.K[i] = K[i]; }
    for (i = 0; i < 3; i++) p->flexible_arm.B[i] = B[i];
}

const sx_plant_ops sx_plant_flexible_arm_ops = {
    "flexible_arm", 1, 6, 1, 4, labels, check, init, rhs, inverse, sx_flexible_affine, sx_flexible_lagrange, fast, 0,
    NULL, 0, example,
};
