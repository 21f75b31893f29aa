/* The condensed QP as an LDP for DAQP: see ldp.h. */
#include "ldp.h"

#include <math.h>
#include <string.h>

#ifndef COND_N /* the dimensions fixed at compile time (see condense.c) */
#define COND_N 0
#define COND_NU 0
#define COND_NS 0
#endif

int ldp_form(int n_, int nu_, int ns_, const double *H, const double *f, const double *Cs, const int *soft, int nsoft,
             double *R, double *Rinv, double *v, double *M) {
    const int n = COND_N ? COND_N * COND_NU : n_, nu = COND_NU ? COND_NU : nu_, ns = COND_NS ? COND_NS : ns_;
    if (n != n_ || nu != nu_ || ns != ns_) return -2;
    /* Cholesky H = R' R, right-looking on the upper triangle (the inner loops run along rows) */
    memcpy(R, H, (size_t)n * n * sizeof(double));
    for (int k = 0; k < n; ++k) {
        double *rk = R + (size_t)k * n;
        if (!(rk[k] > 0.0)) return -1;
        const double d = sqrt(rk[k]), s = 1.0 / d;
        rk[k] = d;
        for (int j = k + 1; j < n; ++j) rk[j] *= s;
        for (int i = k + 1; i < n; ++i) {
            const double a = rk[i];
            double *ri = R + (size_t)i * n;
            for (int j = i; j < n; ++j) ri[j] -= a * rk[j];
        }
    }
    /* R^-1 row by row from the last: X_i = (e_i - sum_k>i R_ik X_k) / R_ii */
    for (int i = n - 1; i >= 0; --i) {
        const double *ri = R + (size_t)i * n;
        double *xi = Rinv + (size_t)i * n;
        memset(xi, 0, (size_t)n * sizeof(double));
        xi[i] = 1.0;
        for (int k = i + 1; k < n; ++k) {
            const double a = ri[k];
            const double *xk = Rinv + (size_t)k * n;
            for (int j = k; j < n; ++j) xi[j] -= a * xk[j];
        }
        const double s = 1.0 / ri[i];
        for (int j = i; j < n; ++j) xi[j] *= s;
    }
    /* v = R^-T f */
    memset(v, 0, (size_t)n * sizeof(double));
    for (int l = 0; l < n; ++l) {
        const double fl = f[l];
        const double *xl = Rinv + (size_t)l * n;
        for (int j = l; j < n; ++j) v[j] += fl * xl[j];
    }
    /* M: bounds = rows of R^-1, rates = their differences, soft rows = Cs R^-1 */
    memcpy(M, Rinv, (size_t)n * n * sizeof(double));
    for (int i = 0; i < n; ++i) {
        double *mi = M + (size_t)(n + i) * n;
        const double *a = Rinv + (size_t)i * n;
        if (i < nu) {
            memcpy(mi, a, (size_t)n * sizeof(double));
        } else {
            const double *b = Rinv + (size_t)(i - nu) * n;
            for (int j = 0; j < n; ++j) mi[j] = a[j] - b[j];
        }
    }
    for (int s = 0; s < nsoft; ++s) {
        const int r = soft[s], width = (r / ns + 1) * nu;
        const double *c = Cs + (size_t)r * n;
        double *ms = M + (size_t)(2 * n + s) * n;
        memset(ms, 0, (size_t)n * sizeof(double));
        for (int l = 0; l < width && l < n; ++l) {
            const double cl = c[l];
            if (cl == 0.0) continue;
            const double *xl = Rinv + (size_t)l * n;
            for (int j = l; j < n; ++j) ms[j] += cl * xl[j];
        }
    }
    return 0;
}

void ldp_bounds(int m, int n, const double *M, const double *v, const double *bl, const double *bu, double inf,
                double *dl, double *du) {
    for (int i = 0; i < m; ++i) {
        const double *mi = M + (size_t)i * n;
        double s = 0.0;
        for (int j = 0; j < n; ++j) s += mi[j] * v[j];
        dl[i] = bl[i] <= -inf ? bl[i] : bl[i] + s;
        du[i] = bu[i] >= inf ? bu[i] : bu[i] + s;
    }
}

void ldp_input(int n, const double *Rinv, const double *v, const double *w, double *y, double *u) {
    for (int j = 0; j < n; ++j) y[j] = w[j] - v[j];
    for (int i = 0; i < n; ++i) {
        const double *xi = Rinv + (size_t)i * n;
        double s = 0.0;
        for (int j = i; j < n; ++j) s += xi[j] * y[j];
        u[i] = s;
    }
}
