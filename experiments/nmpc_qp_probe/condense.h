/* Condensing of the NMPC's real-time-iteration QP (time-varying stages) into a dense QP in the inputs.
 *
 * The stage QP (see record.py): states z_0..z_N (nz each, z_0 = gap fixed), inputs u_0..u_N-1 (nu each),
 *   min  sum_k 1/2 z_k' Q_k z_k + qz_k' z_k + 1/2 u' Mu u + qu' u
 *   s.t. z_k+1 = A_k z_k + B_k u_k + c_k,
 * becomes  min 1/2 u' H u + f' u  with z_k = zf_k + sum_j<k G_kj u_j  (zf the free response,
 * G_kj = A_k-1 ... A_j+1 B_j), by the backward recursion P_N = Q_N, P_k = Q_k + A_k' P_k+1 A_k:
 *   H_ii = Mu_ii + B_i' P_i+1 B_i,  H_ij = Mu_ij + (P_i+1 B_i)' G_i+1,j  (i > j),
 *   f_i = qu_i + B_i' lam_i+1,  lam_N = Q_N zf_N + qz_N,  lam_k = Q_k zf_k + qz_k + A_k' lam_k+1.
 * The soft rows S_k z_k (k = 1..N) become rows sum_j<k (S_k G_kj) u_j plus the constant S_k zf_k.
 *
 * Cost: the recursion for P is O(N nz^3), the G blocks O(N^2 nz^2 nu), H O(N^2 nz nu^2). The G blocks of node k are
 * kept as one row-major nz x (k nu) matrix Gamma_k, so that Gamma_k+1 = [A_k Gamma_k, B_k], H's block rows and the
 * soft rows are products whose inner loops run along rows of up to N nu entries (vectorized). Two kernels: dense
 * stage matrices, or A_k in compressed rows of a pattern fixed for the run (the union of the recorded nonzeros).
 * No allocation after cond_init.
 */
#ifndef NMPC_CONDENSE_H
#define NMPC_CONDENSE_H

typedef struct {
    int N, nz, nu, ns;
    /* the stage data (borrowed, row-major): gap (nz), Q (N+1 nz nz), qz (N+1 nz), A (N nz nz), B (N nz nu),
     * c (N nz), qu (N nu), Mu (N nu x N nu), S (N ns nz) */
    const double *gap, *Q, *qz, *A, *B, *c, *qu, *Mu, *S;
} StageQP;

typedef struct {
    int N, nz, nu, ns, n;
    int sparse;           /* 1: A_k through the compressed rows below */
    int *a_ptr, *a_col;   /* pattern of A_k: row pointers (nz + 1) and columns (nnz) */
    int a_nnz;
    double *a_val;        /* A_k's values in that pattern, all stages (N nnz) */
    const double *A_dense; /* the stage data's A (borrowed, set by cond_condense) */
    double *P;            /* P_k, k = 0..N (slot 0 unused), nz x nz */
    double *W;            /* P_k+1 B_k, k = 0..N-1, nz x nu */
    double *G;            /* Gamma_k = dz_k / du, k = 0..N: nz x n each (row-major, first k nu columns) */
    double *zf, *lam;     /* free response (N+1 nz), adjoint (N+1 nz) */
    double *T;            /* scratch 2 nz x nz */
} Condenser;

/* Allocate for the dimensions; the A pattern (nz + 1 row pointers, columns) if sparse, else NULL. */
int cond_init(Condenser *c, int N, int nz, int nu, int ns, const int *a_ptr, const int *a_col);
void cond_free(Condenser *c);

/* H (n x n, full, row-major), f (n); the soft rows' coefficients Cs (N ns x n, row-major, row k ns + j for node
 * k + 1) and constants cs (N ns): S_k z_k = Cs u + cs. */
void cond_condense(Condenser *c, const StageQP *qp, double *H, double *f, double *Cs, double *cs);

/* The predicted states z_1..z_N (N nz) of inputs u (n), from the free response and G of the last condensing. */
void cond_states(const Condenser *c, const double *u, double *z);

#endif
