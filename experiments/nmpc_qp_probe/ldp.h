/* The condensed QP as a least-distance problem (LDP) for DAQP, formed with the structure of its rows.
 *
 * DAQP solves  min 1/2 u' H u + f' u,  bl <= A u <= bu  through the LDP  min 1/2 |y|^2 + v' y,  bl <= M y <= bu
 * with H = R' R (R upper triangular), y = R u, v = R^-T f, M = A R^-1. Given H, DAQP forms M as a dense product
 * (n^2 / 2 multiply-adds a row), also for the NMPC's input-rate rows, which have two nonzeros: their rows of M are
 * differences of two rows of R^-1. ldp_form computes R, R^-1, v and M itself, the rate rows by those differences,
 * the input bounds as the rows of R^-1 and the soft rows (nonzero in the inputs of the nodes before theirs only) as
 * products; DAQP then gets the LDP with every row general, in the form it takes without a Hessian and linear term
 * (H = f = NULL; DAQP reads H = NULL with an f as a linear program): min 1/2 |w|^2, bl + M v <= M w <= bu + M v,
 * w = y + v.
 */
#ifndef NMPC_LDP_H
#define NMPC_LDP_H

/* R, Rinv: n x n scratch (row-major, upper triangles used). M: (2 n + nsoft) x n, rows: the input bounds (n), the
 * rates u_i - u_i-nu (n, the first nu rows u_i), the soft rows Cs[soft[j]] (nsoft), Cs's row r being node
 * r / ns + 1's (nonzero in its first (r / ns + 1) nu columns). Returns 0, -1 when H is not positive definite, -2 for
 * dimensions other than those it was built for. */
int ldp_form(int n_, int nu_, int ns_, const double *H, const double *f, const double *Cs, const int *soft, int nsoft,
             double *R, double *Rinv, double *v, double *M);

/* The LDP's bounds dl = bl + M v, du = bu + M v (m rows; infinite bounds, |b| >= inf, kept). */
void ldp_bounds(int m, int n, const double *M, const double *v, const double *bl, const double *bu, double inf,
                double *dl, double *du);

/* The inputs u = R^-1 (w - v) of the LDP's solution w (scratch: n). */
void ldp_input(int n, const double *Rinv, const double *v, const double *w, double *scratch, double *u);

#endif
