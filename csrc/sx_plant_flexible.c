/* sx_plant_flexible.c -- the flexible link of Ch. 6 as simulated in Appendix A:
 * the slow (rigid) subsystem (6.6) and the fast boundary-layer subsystem
 * (6.7) as two decoupled models, each with its own input.
 *
 * State x = [q_r, q_r', zeta1 (2), zeta2 (2)], inputs u = [tau, tau_F].
 * Slow, Appendix A flexibleR_dyn:
 *   q_r'' = -d q_r' + g tau            (d = 0.0091, g = 0.4541 = 1/M_rr of (6.45))
 * Fast (6.7)/(6.8) in the fast time eta = t/eps, integrated in t:
 *   zeta' = (1/eps) (A_F zeta + B_F tau_F)                (flexibleF_dyn)
 * The composite controller's fast loop is sx_fast.c. */
#include <math.h>
#include "sx_internal.h"

static int finite_n(const double *a, int n)
{
    int i;
    for (i = 0; i < n; i++) if (!isfinite(a[i])) return 0;
    return 1;
}

int sx_flexible_check(const sx_params *p)
{
    const sx_flexible_params *q = &p->flexible;
    if (!(q->g != 0.0) || !isfinite(q->g) || !isfinite(q->d) || !(q->eps > 0.0) || !isfinite(q->eps)) return SX_E_PARAM;
    if (!finite_n(q->AF, 16) || !finite_n(q->BF, 4) || !finite_n(q->KffT_inv, 4) || !finite_n(q->Hff_inv, 4) ||
        !finite_n(q->Vfr, 2) || !finite_n(q->Bf, 2) || !finite_n(q->zeta0, 4))
        return SX_E_PARAM;
    return SX_OK;
}

static int check(const sx_params *p) { return sx_flexible_check(p); }

static void init(const sx_params *p, double *x)
{
    int i;
    x[0] = p->x0[0];
    x[1] = p->x0[1];
    for (i = 0; i < 4; i++) x[2 + i] = p->flexible.zeta0[i];
}

static int rhs(const sx_params *p, double t, const double *x, const double *u, double *xdot)
{
    const sx_flexible_params *q = &p->flexible;
    const double ie = 1.0 / q->eps;
    const double z0 = x[2], z1 = x[3], z2 = x[4], z3 = x[5];
    int i;
    (void)t;
    xdot[0] = x[1];
    xdot[1] = -q->d * x[1] + q->g * u[0];
    for (i = 0; i < 4; i++) {
        const double *a = q->AF + 4 * i; /* row i of A_F, summed left to right as sx_mat_vec does */
        const double Az = 0.0 + a[0] * z0 + a[1] * z1 + a[2] * z2 + a[3] * z3;
        xdot[2 + i] = ie * (Az + q->BF[i] * u[1]);
    }
    return SX_OK;
}

/* slow torque tau = (q_d'' - f(q_d')) / g, f = -d q_d' */
static int inverse(const sx_params *p, double t, const double *ref, double *tau)
{
    (void)t;
    tau[0] = (ref[2] - -p->flexible.d * ref[1]) / p->flexible.g;
    return SX_OK;
}

/* Appendix A's slow loop: Fhat = -0.0091 q_r', g = 0.4541 */
void sx_flexible_affine(const sx_params *p, const double *x, double *f, double *g)
{
    *f = -p->flexible.d * x[1];
    *g = p->flexible.g;
}

/* (6.15) with F = G = 0: fhat = M_r a + D_r b, M_r = 1/g, D_r = d/g (6.11) */
void sx_flexible_lagrange(const sx_params *p, const double *x, const double *a, const double *b, double *fhat)
{
    const double Mr = 1.0 / p->flexible.g, Dr = p->flexible.d / p->flexible.g;
    (void)x;
    fhat[0] = Mr * a[0] + Dr * b[0];
}

/* the fast state is the plant's own: zeta = x[2..6]; q_f = eps^2 (zeta1 + zeta_bar),
 * q_f' = eps zeta2 (6.9), Appendix A qf, qfp */
static void fast(const sx_params *p, const double *x, const double *zeta_bar, double *zeta, double *qf,
                 double *qf_dot)
{
    const double eps = p->flexible.eps, e2 = eps * eps;
    int i;
    for (i = 0; i < 4; i++) zeta[i] = x[2 + i];
    for (i = 0; i < 2; i++) {
        qf[i] = e2 * (zeta[i] + zeta_bar[i]);
        qf_dot[i] = eps * zeta[2 + i];
    }
}

static const char *const labels[] = {"q_r", "q_r_dot", "zeta1_1", "zeta1_2", "zeta2_1", "zeta2_2"};

/* Sec. 6.6.1 and Appendix A: the reduced model, the gains of (6.47)-(6.49); shared with the arm */
void sx_flexible_example(sx_params *p)
{
    static const double AF[16] = {0, 0, 1, 0, 0, 0, 0, 1, -2238.1, 13051, 0, 0, 815.7292, -6860.2, 0, 0};
    static const double BF[4] = {0, 0, 3.249, 14.7183};
    static const double KF[4] = {-0.01085, 0.1223, 0.0047, 0.0474};
    sx_flexible_params *f = &p->flexible;
    int i;
    f->d = 0.0091; f->g = 0.4541; f->eps = 0.26;
    for (i = 0; i < 16; i++) f->AF[i] = AF[i];
    for (i = 0; i < 4; i++) { f->BF[i] = BF[i]; p->fast.KF[i] = KF[i]; f->zeta0[i] = 0.1; p->fast.zeta_hat0[i] = -0.001; }
    f->KffT_inv[0] = 1.0511; f->KffT_inv[3] = 0.0657;
    f->Hff_inv[0] = 0.001386; f->Hff_inv[1] = f->Hff_inv[2] = 0.002637; f->Hff_inv[3] = 0.007235;
    f->Vfr[0] = -0.042; f->Vfr[1] = 0.337; f->Bf[0] = 3.2497; f->Bf[1] = 14.7183;
    p->actuator.tau_max = 2.5; p->actuator.tau_min = -2.5; p->actuator.slope = 1;
    p->controller.law = SX_LAW_BRUNOVSKY;
    p->controller.Kv[0] = 12; p->controller.lam[0] = 1; p->controller.lam[1] = 1; p->controller.fhat = 1;
    p->nn.n_hidden = 10; p->nn.S = 35; p->nn.k = 0.6;
    p->fast.on = 1; p->fast.epsM = 0.01; p->fast.uF0 = 1.0;
    p->nnf.emod = 1; p->nnf.n_hidden = 20; p->nnf.S = 0.001; p->nnf.k = 1e-6;
}

const sx_plant_ops sx_plant_flexible_ops = {
    "flexible", 1, 6, 2, 4, labels, check, init, rhs, inverse, sx_flexible_affine, sx_flexible_lagrange, fast, 1,
    NULL, 0, sx_flexible_example,
};
