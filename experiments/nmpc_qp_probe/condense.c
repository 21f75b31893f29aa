/* Condensing of the NMPC's QP: see condense.h. */
#include "condense.h"

#include <stdlib.h>
#include <string.h>

/* The dimensions, fixed at compile time when COND_N, COND_NZ, COND_NU, COND_NS are defined (as an export would, for
 * its design), so that the loops have constant trip counts; else read from the condenser. */
#ifndef COND_N
#define COND_N 0
#define COND_NZ 0
#define COND_NU 0
#define COND_NS 0
#endif
#define CH(c) (COND_N ? COND_N : (c)->N)
#define CZ(c) (COND_NZ ? COND_NZ : (c)->nz)
#define CU(c) (COND_NU ? COND_NU : (c)->nu)
#define CS(c) (COND_NS ? COND_NS : (c)->ns)
#define CN(c) (COND_N ? COND_N * COND_NU : (c)->n)

/* Gamma_k = dz_k / du (nz x n, row-major; only the first k nu columns nonzero) */
static double *gam(const Condenser *c, int k) { return c->G + (size_t)k * CZ(c) * CN(c); }

int cond_init(Condenser *c, int N, int nz, int nu, int ns, const int *a_ptr, const int *a_col) {
    memset(c, 0, sizeof *c);
    if (COND_N && (N != COND_N || nz != COND_NZ || nu != COND_NU || ns != COND_NS)) return -2; /* built for others */
    c->N = N;
    c->nz = nz;
    c->nu = nu;
    c->ns = ns;
    c->n = N * nu;
    c->P = calloc((size_t)(N + 1) * nz * nz, sizeof(double));
    c->W = calloc((size_t)N * nz * nu, sizeof(double));
    c->G = calloc((size_t)(N + 1) * nz * N * nu, sizeof(double));
    c->zf = calloc((size_t)(N + 1) * nz, sizeof(double));
    c->lam = calloc((size_t)(N + 1) * nz, sizeof(double));
    c->T = calloc((size_t)2 * nz * nz, sizeof(double));
    if (!c->P || !c->W || !c->G || !c->zf || !c->lam || !c->T) return -1;
    if (a_ptr != NULL) {
        c->sparse = 1;
        c->a_nnz = a_ptr[nz];
        c->a_ptr = malloc((size_t)(nz + 1) * sizeof(int));
        c->a_col = malloc((size_t)(c->a_nnz ? c->a_nnz : 1) * sizeof(int));
        c->a_val = malloc((size_t)N * (c->a_nnz ? c->a_nnz : 1) * sizeof(double));
        if (!c->a_ptr || !c->a_col || !c->a_val) return -1;
        memcpy(c->a_ptr, a_ptr, (size_t)(nz + 1) * sizeof(int));
        memcpy(c->a_col, a_col, (size_t)c->a_nnz * sizeof(int));
    }
    return 0;
}

void cond_free(Condenser *c) {
    free(c->P);
    free(c->W);
    free(c->G);
    free(c->zf);
    free(c->lam);
    free(c->T);
    free(c->a_ptr);
    free(c->a_col);
    free(c->a_val);
    memset(c, 0, sizeof *c);
}

/* y = M x (M m x p), accumulated into y when acc */
static void matvec(int m, int p, const double *restrict M, const double *restrict x, double *restrict y, int acc) {
    for (int i = 0; i < m; ++i) {
        double s = acc ? y[i] : 0.0;
        for (int l = 0; l < p; ++l) s += M[i * p + l] * x[l];
        y[i] = s;
    }
}

/* y += M' x (M m x p) */
static void matvec_t_acc(int m, int p, const double *restrict M, const double *restrict x, double *restrict y) {
    for (int l = 0; l < m; ++l) {
        const double xl = x[l];
        for (int i = 0; i < p; ++i) y[i] += M[l * p + i] * xl;
    }
}

/* C = A B (A m x p, B p x q) */
static void matmul(int m, int p, int q, const double *restrict A, const double *restrict B, double *restrict C) {
    memset(C, 0, (size_t)m * q * sizeof(double));
    for (int i = 0; i < m; ++i)
        for (int l = 0; l < p; ++l) {
            const double a = A[i * p + l];
            for (int j = 0; j < q; ++j) C[i * q + j] += a * B[l * q + j];
        }
}

/* C = A B (A m x p, B p x 4) */
static void matmul4(int m, int p, const double *restrict A, const double *restrict B, double *restrict C) {
    for (int i = 0; i < m; ++i) {
        double c0 = 0.0, c1 = 0.0, c2 = 0.0, c3 = 0.0;
        for (int l = 0; l < p; ++l) {
            const double a = A[i * p + l];
            const double *b = B + l * 4;
            c0 += a * b[0];
            c1 += a * b[1];
            c2 += a * b[2];
            c3 += a * b[3];
        }
        C[i * 4] = c0, C[i * 4 + 1] = c1, C[i * 4 + 2] = c2, C[i * 4 + 3] = c3;
    }
}

/* C (+)= A' B (A p x m, B p x q), accumulated when acc */
static void matmul_tn(int m, int p, int q, const double *restrict A, const double *restrict B, double *restrict C,
                      int acc) {
    if (!acc) memset(C, 0, (size_t)m * q * sizeof(double));
    for (int l = 0; l < p; ++l)
        for (int i = 0; i < m; ++i) {
            const double a = A[l * m + i];
            for (int j = 0; j < q; ++j) C[i * q + j] += a * B[l * q + j];
        }
}

/* --- A_k products: dense or through the compressed rows ------------------------------------------------------ */

/* out (nz x q) = A_k X (X nz x q) */
static void a_mul(const Condenser *c, int k, const double *restrict X, int q, double *restrict out) {
    const int nz = CZ(c);
    if (!c->sparse) {
        matmul(nz, nz, q, c->A_dense + (size_t)k * nz * nz, X, out);
        return;
    }
    const double *v = c->a_val + (size_t)k * c->a_nnz;
    memset(out, 0, (size_t)nz * q * sizeof(double));
    for (int i = 0; i < nz; ++i)
        for (int e = c->a_ptr[i]; e < c->a_ptr[i + 1]; ++e) {
            const double a = v[e];
            const double *x = X + (size_t)c->a_col[e] * q;
            for (int j = 0; j < q; ++j) out[i * q + j] += a * x[j];
        }
}

/* out[:, :w] = A_k X[:, :w] (X, out: nz rows of stride n) */
static void a_mul_rows(const Condenser *c, int k, const double *restrict X, int w, double *restrict out) {
    const int nz = CZ(c), n = CN(c);
    for (int i = 0; i < nz; ++i) {
        double *o = out + (size_t)i * n;
        memset(o, 0, (size_t)w * sizeof(double));
        if (!c->sparse) {
            const double *a = c->A_dense + (size_t)k * nz * nz + (size_t)i * nz;
            for (int l = 0; l < nz; ++l) {
                const double al = a[l];
                if (al == 0.0) continue;
                const double *x = X + (size_t)l * n;
                for (int j = 0; j < w; ++j) o[j] += al * x[j];
            }
        } else {
            const double *v = c->a_val + (size_t)k * c->a_nnz;
            for (int e = c->a_ptr[i]; e < c->a_ptr[i + 1]; ++e) {
                const double al = v[e];
                const double *x = X + (size_t)c->a_col[e] * n;
                for (int j = 0; j < w; ++j) o[j] += al * x[j];
            }
        }
    }
}

/* out (nz x nz) (+)= A_k' X (X nz x nz) */
static void a_tmul(const Condenser *c, int k, const double *restrict X, double *restrict out) {
    const int nz = CZ(c);
    if (!c->sparse) {
        matmul_tn(nz, nz, nz, c->A_dense + (size_t)k * nz * nz, X, out, 1);
        return;
    }
    const double *v = c->a_val + (size_t)k * c->a_nnz;
    for (int l = 0; l < nz; ++l)
        for (int e = c->a_ptr[l]; e < c->a_ptr[l + 1]; ++e) {
            const double a = v[e];
            double *o = out + (size_t)c->a_col[e] * nz;
            const double *x = X + (size_t)l * nz;
            for (int j = 0; j < nz; ++j) o[j] += a * x[j];
        }
}

/* out (nz x nz, symmetric) += A_k' X, the upper triangle only, then mirrored (sparse A_k) */
static void a_tmul_sym(const Condenser *c, int k, const double *restrict X, double *restrict out) {
    const int nz = CZ(c);
    const double *v = c->a_val + (size_t)k * c->a_nnz;
    for (int l = 0; l < nz; ++l)
        for (int e = c->a_ptr[l]; e < c->a_ptr[l + 1]; ++e) {
            const int col = c->a_col[e];
            const double a = v[e];
            double *o = out + (size_t)col * nz;
            const double *x = X + (size_t)l * nz;
            for (int j = col; j < nz; ++j) o[j] += a * x[j];
        }
    for (int i = 1; i < nz; ++i)
        for (int j = 0; j < i; ++j) out[(size_t)i * nz + j] = out[(size_t)j * nz + i];
}

/* T = P A_k (P nz x nz, symmetric): in the sparse case as (A_k' P)' (row updates, then a transpose) */
static void mul_a(const Condenser *c, int k, const double *restrict P, double *restrict T) {
    const int nz = CZ(c);
    if (!c->sparse) {
        matmul(nz, nz, nz, P, c->A_dense + (size_t)k * nz * nz, T);
        return;
    }
    double *U = c->T + (size_t)nz * nz; /* scratch: A_k' P */
    memset(U, 0, (size_t)nz * nz * sizeof(double));
    a_tmul(c, k, P, U);
    for (int i = 0; i < nz; ++i)
        for (int j = 0; j < nz; ++j) T[(size_t)i * nz + j] = U[(size_t)j * nz + i];
}

void cond_condense(Condenser *c, const StageQP *qp, double *H, double *f, double *Cs, double *cs) {
    const int N = CH(c), nz = CZ(c), nu = CU(c), ns = CS(c), n = CN(c);
    const size_t zz = (size_t)nz * nz, zu = (size_t)nz * nu;
    c->A_dense = qp->A;
    if (c->sparse) /* gather A_k's values into the pattern (the stage data arrive dense from the recording) */
        for (int k = 0; k < N; ++k)
            for (int i = 0; i < nz; ++i)
                for (int e = c->a_ptr[i]; e < c->a_ptr[i + 1]; ++e)
                    c->a_val[(size_t)k * c->a_nnz + e] = qp->A[k * zz + (size_t)i * nz + c->a_col[e]];
    /* free response zf_k+1 = A_k zf_k + c_k */
    memcpy(c->zf, qp->gap, (size_t)nz * sizeof(double));
    for (int k = 0; k < N; ++k) {
        a_mul(c, k, c->zf + (size_t)k * nz, 1, c->zf + (size_t)(k + 1) * nz);
        for (int i = 0; i < nz; ++i) c->zf[(size_t)(k + 1) * nz + i] += qp->c[(size_t)k * nz + i];
    }
    /* P_N = Q_N, P_k = Q_k + A_k' P_k+1 A_k (k = N-1 .. 1); lam likewise */
    double *P = c->P, *lam = c->lam;
    memcpy(P + N * zz, qp->Q + N * zz, zz * sizeof(double));
    matvec(nz, nz, qp->Q + N * zz, c->zf + (size_t)N * nz, lam + (size_t)N * nz, 0);
    for (int i = 0; i < nz; ++i) lam[(size_t)N * nz + i] += qp->qz[(size_t)N * nz + i];
    for (int k = N - 1; k >= 1; --k) {
        mul_a(c, k, P + (k + 1) * zz, c->T);
        memcpy(P + k * zz, qp->Q + k * zz, zz * sizeof(double));
        if (c->sparse)
            a_tmul_sym(c, k, c->T, P + k * zz);
        else
            a_tmul(c, k, c->T, P + k * zz);
        double *lk = lam + (size_t)k * nz;
        matvec(nz, nz, qp->Q + k * zz, c->zf + (size_t)k * nz, lk, 0);
        for (int i = 0; i < nz; ++i) lk[i] += qp->qz[(size_t)k * nz + i];
        /* lk += A_k' lam_k+1 */
        if (!c->sparse) {
            matvec_t_acc(nz, nz, qp->A + k * zz, lam + (size_t)(k + 1) * nz, lk);
        } else {
            const double *v = c->a_val + (size_t)k * c->a_nnz, *ln = lam + (size_t)(k + 1) * nz;
            for (int l = 0; l < nz; ++l)
                for (int e = c->a_ptr[l]; e < c->a_ptr[l + 1]; ++e) lk[c->a_col[e]] += v[e] * ln[l];
        }
    }
    /* W_i = P_i+1 B_i; f_i = qu_i + B_i' lam_i+1 */
    for (int i = 0; i < N; ++i) {
        if (nu == 4) /* the aircraft's four inputs: a fixed-width inner loop (one vector) */
            matmul4(nz, nz, P + (i + 1) * zz, qp->B + i * zu, c->W + i * zu);
        else
            matmul(nz, nz, nu, P + (i + 1) * zz, qp->B + i * zu, c->W + i * zu);
        for (int a = 0; a < nu; ++a) f[i * nu + a] = qp->qu[i * nu + a];
        matvec_t_acc(nz, nu, qp->B + i * zu, lam + (size_t)(i + 1) * nz, f + i * nu);
    }
    /* Gamma_1 = [B_0], Gamma_k+1 = [A_k Gamma_k, B_k]: one product over all earlier inputs (rows of k nu) */
    for (int k = 0; k < N; ++k) {
        double *g1 = gam(c, k + 1);
        const int w = k * nu;
        if (k > 0) a_mul_rows(c, k, gam(c, k), w, g1);
        for (int i = 0; i < nz; ++i)
            memcpy(g1 + (size_t)i * n + w, qp->B + k * zu + (size_t)i * nu, nu * sizeof(double));
    }
    /* H = Mu + the block rows i: H_i,0..i = W_i' Gamma_i+1 (lower triangle, mirrored) */
    memcpy(H, qp->Mu, (size_t)n * n * sizeof(double));
    for (int i = 0; i < N; ++i) {
        const double *g = gam(c, i + 1), *W = c->W + i * zu;
        const int w = (i + 1) * nu;
        for (int a = 0; a < nu; ++a) {
            double *h = H + (size_t)(i * nu + a) * n;
            for (int l = 0; l < nz; ++l) {
                const double x = W[l * nu + a];
                const double *gl = g + (size_t)l * n;
                for (int j = 0; j < w; ++j) h[j] += x * gl[j];
            }
        }
    }
    for (int r = 0; r < n; ++r) /* the upper triangle from the lower one (Mu's part included once) */
        for (int j = (r / nu + 1) * nu; j < n; ++j) H[(size_t)r * n + j] = H[(size_t)j * n + r];
    /* soft rows of node k = 1..N: S_k Gamma_k, constant S_k zf_k */
    memset(Cs, 0, (size_t)N * ns * n * sizeof(double));
    for (int k = 1; k <= N; ++k) {
        const double *S = qp->S + (size_t)(k - 1) * ns * nz, *g = gam(c, k);
        const int w = k * nu;
        for (int s = 0; s < ns; ++s) {
            double *row = Cs + (size_t)((k - 1) * ns + s) * n;
            double v = 0.0;
            for (int l = 0; l < nz; ++l) {
                const double sl = S[s * nz + l];
                if (sl == 0.0) continue;
                v += sl * c->zf[(size_t)k * nz + l];
                const double *gl = g + (size_t)l * n;
                for (int j = 0; j < w; ++j) row[j] += sl * gl[j];
            }
            cs[(k - 1) * ns + s] = v;
        }
    }
}

void cond_states(const Condenser *c, const double *u, double *z) {
    const int N = CH(c), nz = CZ(c), nu = CU(c), n = CN(c);
    for (int k = 1; k <= N; ++k) {
        const double *g = gam(c, k);
        for (int i = 0; i < nz; ++i) {
            double v = c->zf[(size_t)k * nz + i];
            for (int j = 0; j < k * nu; ++j) v += g[(size_t)i * n + j] * u[j];
            z[(size_t)(k - 1) * nz + i] = v;
        }
    }
}
