/* sx_nn.c -- the two-layer NN (2.6) with a fixed random first layer (Sec. 3.4,
 * "NN Weights Initialization") and its tuning law in the common form of
 * (3.18), (4.15)/(6.23) and (6.35):  Wdot = sigma a^T - c W,
 * integrated by RK4 in closed form (sx_nn_rk4). */
#include <math.h>
#include <stddef.h>
#include "sx_internal.h"

void sx_nn_sigma(const double *V, const double *v0, int n_in, int L, const double *x, double *sigma)
{
    int i, j = 0;
    double *z = sigma + 1;
    /* z = V^T x + v0.  Each z_i is summed in the order v0_i + V_0i x_0 + V_1i x_1 + ...,
     * four rows of V (contiguous) at a time; the order of the additions is that
     * of the plain double loop. */
    for (i = 0; i < L; i++) z[i] = v0[i];
    for (; j + 4 <= n_in; j += 4) {
        const double x0 = x[j], x1 = x[j + 1], x2 = x[j + 2], x3 = x[j + 3];
        const double *V0 = V + (size_t)j * (size_t)L, *V1 = V0 + L, *V2 = V1 + L, *V3 = V2 + L;
        for (i = 0; i < L; i++) z[i] = z[i] + V0[i] * x0 + V1[i] * x1 + V2[i] * x2 + V3[i] * x3;
    }
    for (; j < n_in; j++) {
        const double xj = x[j];
        const double *Vj = V + (size_t)j * (size_t)L;
        for (i = 0; i < L; i++) z[i] += Vj[i] * xj;
    }
    for (i = 0; i < L; i++) z[i] = 1.0 / (1.0 + exp(-z[i])); /* logistic sigmoid */
    sigma[0] = 1.0; /* bias row of sigma, Ch. 2 Definition 3 */
}

void sx_nn_output(const double *W, int L, int m, const double *sigma, double *y)
{
    if (m == 1) { /* same sum, in the same order, as sx_mat_tvec */
        int i;
        double s = 0.0;
        for (i = 0; i <= L; i++) s += W[i] * sigma[i];
        y[0] = s;
        return;
    }
    sx_mat_tvec(W, L + 1, m, sigma, y); /* y = W^T sigma (2.6) */
}

void sx_nn_wdot(const double *W, int L, int m, const double *sigma, const double *a, double c, double *Wdot)
{
    int i, k;
    if (m == 1) {
        const double a0 = a[0];
        for (i = 0; i <= L; i++) Wdot[i] = sigma[i] * a0 - c * W[i];
        return;
    }
    for (i = 0; i <= L; i++)
        for (k = 0; k < m; k++)
            Wdot[i * m + k] = sigma[i] * a[k] - c * W[i * m + k];
}

void sx_nn_rk4(double *W, int L, int m, const double *sigma, const double *a, double c, double h)
{
    int i, k;
    const double z = c * h;
    const double hP = h * (1.0 - z / 2.0 + z * z / 6.0 - z * z * z / 24.0);
    if (m == 1) {
        const double a0 = a[0];
        for (i = 0; i <= L; i++) W[i] += hP * (sigma[i] * a0 - c * W[i]);
        return;
    }
    for (i = 0; i <= L; i++)
        for (k = 0; k < m; k++)
            W[i * m + k] += hP * (sigma[i] * a[k] - c * W[i * m + k]);
}

/* The NN compensator of (3.11)/(4.10)/(6.19): sigma of the law's input x_NN
 * and the output phi_hat = W^T sigma that is subtracted from w; zero when the
 * NN is off (its sigma is then not computed). */
void sx_comp_output(const sx_nn_params *nn, const double *V, const double *v0, int n_in, int m,
                    const double *W, const double *xnn, double *sigma, double *out)
{
    int j;
    for (j = 0; j < m; j++) out[j] = 0.0;
    if (!nn->on) return;
    sx_nn_sigma(V, v0, n_in, nn->n_hidden, xnn, sigma);
    sx_nn_output(W, nn->n_hidden, m, sigma, out); /* (3.13)/(4.11)/(6.20) */
}
