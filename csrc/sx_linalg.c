/* sx_linalg.c -- small dense matrix and vector operations (row-major, no malloc).
 * Replaces Appendix A's MatrixAdd/MatrixMul/MatrixTransp (which reported
 * dimension errors through Windows MessageBox and carried on). */
#include <math.h>
#include "satexp.h"

void sx_mat_vec(const double *A, int m, int n, const double *x, double *y)
{
    int i, j;
    for (i = 0; i < m; i++) {
        double s = 0.0;
        for (j = 0; j < n; j++) s += A[i * n + j] * x[j];
        y[i] = s;
    }
}

void sx_mat_tvec(const double *A, int m, int n, const double *x, double *y)
{
    int i, j;
    for (j = 0; j < n; j++) y[j] = 0.0;
    for (i = 0; i < m; i++) {
        const double xi = x[i];
        for (j = 0; j < n; j++) y[j] += A[i * n + j] * xi;
    }
}

void sx_mat_mul(const double *A, int m, int n, const double *B, int p, double *C)
{
    int i, j, l;
    for (i = 0; i < m; i++) {
        for (j = 0; j < p; j++) {
            double s = 0.0;
            for (l = 0; l < n; l++) s += A[i * n + l] * B[l * p + j];
            C[i * p + j] = s;
        }
    }
}

void sx_mat_sub(const double *A, const double *B, int m, int n, double *C)
{
    int i;
    for (i = 0; i < m * n; i++) C[i] = A[i] - B[i];
}

double sx_vec_dot(const double *a, const double *b, int n)
{
    int i;
    double s = 0.0;
    for (i = 0; i < n; i++) s += a[i] * b[i];
    return s;
}

double sx_vec_norm(const double *a, int n)
{
    return sqrt(sx_vec_dot(a, a, n));
}

int sx_chol_solve(int n, double *A, double *b)
{
    int i, j, k;
    /* A = L L^T, L in the lower triangle of A (row-major), column by column */
    for (j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (k = 0; k < j; k++) d -= A[j * n + k] * A[j * n + k];
        if (!(d > 0.0) || !isfinite(d)) return SX_E_PARAM;
        d = sqrt(d);
        A[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (k = 0; k < j; k++) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s / d;
        }
    }
    for (i = 0; i < n; i++) { /* L y = b */
        double s = b[i];
        for (k = 0; k < i; k++) s -= A[i * n + k] * b[k];
        b[i] = s / A[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) { /* L^T x = y */
        double s = b[i];
        for (k = i + 1; k < n; k++) s -= A[k * n + i] * b[k];
        b[i] = s / A[i * n + i];
    }
    return SX_OK;
}
