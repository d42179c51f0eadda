/* sx_nn.c -- the two-layer NN (2.6) with a fixed random first layer (Sec. 3.4,
 * "NN Weights Initialization") and its tuning law in the common form of
 * (3.18), (4.15)/(6.23) and (6.35):  Wdot = sigma a^T - c W. */
#include <math.h>
#include "satexp.h"

void sx_nn_sigma(const double *V, const double *v0, int n_in, int L, const double *x, double *sigma)
{
    int i, j;
    sigma[0] = 1.0; /* bias row of sigma, Ch. 2 Definition 3 */
    for (i = 0; i < L; i++) {
        double z = v0[i];
        for (j = 0; j < n_in; j++) z += V[j * L + i] * x[j]; /* (V^T x + v0)_i */
        sigma[i + 1] = 1.0 / (1.0 + exp(-z));             /* logistic sigmoid */
    }
}

void sx_nn_output(const double *W, int L, int m, const double *sigma, double *y)
{
    sx_mat_tvec(W, L + 1, m, sigma, y); /* y = W^T sigma (2.6) */
}

void sx_nn_wdot(const double *W, int L, int m, const double *sigma, const double *a, double c, double *Wdot)
{
    int i, k;
    for (i = 0; i <= L; i++)
        for (k = 0; k < m; k++)
            Wdot[i * m + k] = sigma[i] * a[k] - c * W[i * m + k];
}
