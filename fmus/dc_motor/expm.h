/* Matrix exponential for small dense matrices (n <= EXPM_NMAX), double precision.
 *
 * Scaling and squaring with a Taylor core: X = A / 2^s with s chosen so that ||X||_1 <= 1/2
 * (an exact power-of-two scaling), exp(X) = sum_k X^k / k! summed until the next term is
 * below 1e-20 ||sum||_1 (at ||X||_1 <= 1/2 the truncation error after K terms is below
 * 2 (1/2)^K / K!, ~1e-22 at K = 18), then s squarings. For the motor's ZOH matrix at
 * dt = 1e-4 s (||A dt||_1 ~ 1.7) that is s = 2 squarings; the result agrees with scipy's
 * Pade-13 expm to a few ulp (tests/test_fmu_plants.py compares the traces).
 * Header-only (static functions): each FMU that needs it includes it.
 */
#ifndef LEGCOSIM_EXPM_H
#define LEGCOSIM_EXPM_H

#include <math.h>
#include <string.h>

#define EXPM_NMAX 8

static double expm_norm1(const double *A, int n) {
    double best = 0.0;
    int i, j;
    for (j = 0; j < n; j++) {
        double s = 0.0;
        for (i = 0; i < n; i++) s += fabs(A[i * n + j]);
        if (s > best) best = s;
    }
    return best;
}

static void expm_mul(const double *A, const double *B, double *C, int n) {
    int i, j, k;
    for (i = 0; i < n; i++)
        for (j = 0; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += A[i * n + k] * B[k * n + j];
            C[i * n + j] = s;
        }
}

/* E = expm(A) for the row-major n x n matrix A; returns 0, or -1 if n is out of range or
 * A is not finite. */
static int expm(const double *A, double *E, int n) {
    double X[EXPM_NMAX * EXPM_NMAX], T[EXPM_NMAX * EXPM_NMAX], U[EXPM_NMAX * EXPM_NMAX];
    double nrm, scale = 1.0;
    int i, k, s = 0, nn = n * n;
    if (n < 1 || n > EXPM_NMAX) return -1;
    nrm = expm_norm1(A, n);
    if (!isfinite(nrm)) return -1;
    if (nrm > 0.5) {
        int e;
        frexp(nrm / 0.5, &e);  /* nrm/0.5 = f 2^e, 0.5 <= f < 1: 2^e >= nrm/0.5 */
        s = e;
        scale = ldexp(1.0, -s);
    }
    for (i = 0; i < nn; i++) X[i] = A[i] * scale;
    /* E = I + X + X^2/2! + ... ; T holds the current term */
    memset(E, 0, sizeof(double) * nn);
    for (i = 0; i < n; i++) E[i * n + i] = 1.0;
    memcpy(T, X, sizeof(double) * nn);
    for (k = 1; k <= 40; k++) {
        double tn;
        if (k > 1) {
            expm_mul(T, X, U, n);
            for (i = 0; i < nn; i++) T[i] = U[i] / (double)k;
        }
        for (i = 0; i < nn; i++) E[i] += T[i];
        tn = expm_norm1(T, n);
        if (tn <= 1e-20 * expm_norm1(E, n)) break;
    }
    for (k = 0; k < s; k++) {
        expm_mul(E, E, U, n);
        memcpy(E, U, sizeof(double) * nn);
    }
    return 0;
}

#endif /* LEGCOSIM_EXPM_H */
