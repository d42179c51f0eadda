/* sx_rk4.c -- classical fourth-order Runge-Kutta (Appendix A rk4()).
 * Appendix A calloc'ed seven buffers on every call; here the caller passes
 * one work buffer of 3*n doubles.  No malloc. */
#include "satexp.h"

int sx_rk4_step(sx_rhs f, double t, double h, int n, double *x, double *work, void *user_data)
{
    double *acc = work;        /* k1 + 2 k2 + 2 k3 + k4 */
    double *k = work + n;      /* current stage slope */
    double *xs = work + 2 * n; /* stage point */
    const double h2 = 0.5 * h;
    int i, st;

    if (!f || !x || !work) return SX_E_NULL;
    if ((st = f(t, x, k, user_data)) != SX_OK) return st;              /* k1 */
    for (i = 0; i < n; i++) { acc[i] = k[i]; xs[i] = x[i] + h2 * k[i]; }
    if ((st = f(t + h2, xs, k, user_data)) != SX_OK) return st;        /* k2 */
    for (i = 0; i < n; i++) { acc[i] += 2.0 * k[i]; xs[i] = x[i] + h2 * k[i]; }
    if ((st = f(t + h2, xs, k, user_data)) != SX_OK) return st;        /* k3 */
    for (i = 0; i < n; i++) { acc[i] += 2.0 * k[i]; xs[i] = x[i] + h * k[i]; }
    if ((st = f(t + h, xs, k, user_data)) != SX_OK) return st;         /* k4 */
    for (i = 0; i < n; i++) x[i] += (h / 6.0) * (acc[i] + k[i]);
    return SX_OK;
}
