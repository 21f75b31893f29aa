/* The NMPC's recorded QPs condensed and solved by DAQP: time per step, iterations and first-move errors.
 *
 *   probe QPFILE [PASSES]
 *
 * QPFILE is written by record.py (the real NMPC's QPs in stage form, in closed-loop order, with a Clarabel 1e-10
 * reference). For each variant (condensing kernel: dense stage matrices or A_k in compressed rows; DAQP's warm
 * start: the working set of the last solve as it is, shifted one stage, or none) the probe replays every case's QPs
 * in order, as the controller meets them, PASSES times (default 3), and prints per case and pass the median and p99
 * of each phase [us] (condensing; DAQP's update of its LDP: Cholesky of H, R^-1, M = A R^-1, the bounds and the
 * working set's factorization; DAQP's iterations), the iteration counts and the first-move error against the
 * reference [rad or throttle fraction]. Times by clock_gettime(CLOCK_MONOTONIC), as `fwctl bench --sections export`;
 * the last column, the step's median and p99 in the thread's CPU time, leaves out the preemptions of a loaded machine.
 * The soft rows are DAQP's soft constraints with the NMPC's penalties (linear w1 = settings w_soft, quadratic w2 =
 * 1 / rho_soft), the exact equivalent of the NMPC's slack variables (one slack per row, both sides).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "api.h"
#include "utils.h"
#include "condense.h"
#include "ldp.h"

#define MAGIC 0x4E4D5051
#define INF 1e30
#define NCASE_MAX 16

static const char *CASE_NAMES[] = {"aerosonde climbing-turn", "aerosonde course-step", "cessna172 climbing-turn",
                                   "cessna172 course-step"};

typedef struct {
    int kase, osqp_iter;
    const double *gap, *Q, *qz, *A, *B, *c, *qu, *u_lo, *u_hi, *r_lo, *r_hi, *S, *s_lo, *s_hi, *osqp_u, *ref_u,
        *ref_s, *check_u;
    double ref_obj;
} Rec;

typedef struct {
    int N, nz, nu, ns, count, ncase;
    const double *Mu[NCASE_MAX]; /* per case (the input weights are the aircraft's) */
    double w1[NCASE_MAX], w2[NCASE_MAX];
    Rec *qp;
    char *blob;
} Data;

static double now_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e6 + (double)t.tv_nsec * 1e-3;
}

/* the thread's CPU time [us]: without the time the thread is preempted (the tail on a loaded machine) */
static double cpu_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return (double)t.tv_sec * 1e6 + (double)t.tv_nsec * 1e-3;
}

static int cmp_double(const void *a, const void *b) {
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* the q-quantile (0..1) of v[0..n-1], by sorting a copy */
static double quantile(const double *v, int n, double q) {
    double *s = malloc((size_t)n * sizeof(double));
    memcpy(s, v, (size_t)n * sizeof(double));
    qsort(s, (size_t)n, sizeof(double), cmp_double);
    double pos = q * (n - 1), r;
    int i = (int)pos;
    r = i + 1 < n ? s[i] + (pos - i) * (s[i + 1] - s[i]) : s[n - 1];
    free(s);
    return r;
}

static int load(const char *path, Data *d) {
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "probe: cannot open %s\n", path);
        return -1;
    }
    fseek(f, 0, SEEK_END);
    long size = ftell(f);
    fseek(f, 0, SEEK_SET);
    d->blob = malloc((size_t)size);
    if (!d->blob || fread(d->blob, 1, (size_t)size, f) != (size_t)size) {
        fprintf(stderr, "probe: cannot read %s\n", path);
        fclose(f);
        return -1;
    }
    fclose(f);
    int32_t h[8];
    memcpy(h, d->blob, sizeof h);
    if (h[0] != MAGIC || h[1] != 2) {
        fprintf(stderr, "probe: %s is not a QP recording of version 2 (record.py)\n", path);
        return -1;
    }
    d->N = h[2], d->nz = h[3], d->nu = h[4], d->ns = h[5], d->count = h[6], d->ncase = h[7];
    if (d->ncase < 1 || d->ncase > NCASE_MAX) {
        fprintf(stderr, "probe: %d cases (at most %d)\n", d->ncase, NCASE_MAX);
        return -1;
    }
    const int N = d->N, nz = d->nz, nu = d->nu, ns = d->ns, n = N * nu;
    char *p = d->blob + sizeof h;
    for (int c = 0; c < d->ncase; ++c) {
        d->Mu[c] = (const double *)p;
        p += (size_t)n * n * sizeof(double);
        memcpy(&d->w1[c], p, sizeof(double));
        memcpy(&d->w2[c], p + sizeof(double), sizeof(double));
        p += 2 * sizeof(double);
    }
    d->qp = calloc((size_t)d->count, sizeof(Rec));
    const size_t per = (size_t)nz + (N + 1) * (nz * nz + nz) + N * (nz * nz + nz * nu + nz) + 5 * n + N * ns * nz
                       + 2 * N * ns + 3 * n + N * ns;
    for (int i = 0; i < d->count; ++i) {
        Rec *r = d->qp + i;
        int32_t ci[2];
        if (p + 2 * sizeof(int32_t) + (per + 1) * sizeof(double) > d->blob + size) {
            fprintf(stderr, "probe: %s is truncated at QP %d\n", path, i);
            return -1;
        }
        memcpy(ci, p, sizeof ci);
        p += sizeof ci;
        r->kase = ci[0];
        r->osqp_iter = ci[1];
        const double *x = (const double *)p;
#define TAKE(field, len) (r->field = x, x += (len))
        TAKE(gap, nz);
        TAKE(Q, (N + 1) * nz * nz);
        TAKE(qz, (N + 1) * nz);
        TAKE(A, N * nz * nz);
        TAKE(B, N * nz * nu);
        TAKE(c, N * nz);
        TAKE(qu, n);
        TAKE(u_lo, n);
        TAKE(u_hi, n);
        TAKE(r_lo, n);
        TAKE(r_hi, n);
        TAKE(S, N * ns * nz);
        TAKE(s_lo, N * ns);
        TAKE(s_hi, N * ns);
        TAKE(osqp_u, n);
        TAKE(ref_u, n);
        TAKE(ref_s, N * ns);
        TAKE(check_u, n);
#undef TAKE
        memcpy(&r->ref_obj, x, sizeof(double));
        p = (char *)(x + 1);
        if (r->kase < 0 || r->kase >= d->ncase) {
            fprintf(stderr, "probe: bad case index %d\n", r->kase);
            return -1;
        }
    }
    return 0;
}

/* the union of A_k's nonzeros over all recorded QPs, as compressed rows */
static void a_pattern(const Data *d, int *ptr, int *col) {
    const int nz = d->nz;
    char *nzmask = calloc((size_t)nz * nz, 1);
    for (int i = 0; i < d->count; ++i)
        for (int k = 0; k < d->N; ++k)
            for (int e = 0; e < nz * nz; ++e)
                if (d->qp[i].A[(size_t)k * nz * nz + e] != 0.0) nzmask[e] = 1;
    int m = 0;
    for (int r = 0; r < nz; ++r) {
        ptr[r] = m;
        for (int c = 0; c < nz; ++c)
            if (nzmask[r * nz + c]) col[m++] = c;
    }
    ptr[nz] = m;
    free(nzmask);
}

typedef struct {
    const char *name;
    int sparse;
    int warm; /* 0: none (cold), 1: the last working set as it is, 2: shifted one stage */
    int ldp;  /* 1: the LDP formed by ldp_form (DAQP given H = NULL), 0: DAQP forms it from H */
} Variant;

typedef struct { /* per QP of one pass */
    double t_cond, t_ldp, t_solve, t_total, t_cpu, err_fm, err_plan;
    int iter, fail;
} Sample;

/* One pass over the QPs of case `kase`; fills s[0..] in order, returns the number of QPs. */
static int run_case(const Data *d, int kase, const Variant *v, const int *aptr, const int *acol, Sample *out) {
    const int N = d->N, nz = d->nz, nu = d->nu, ns = d->ns, n = N * nu;
    int first = -1, cnt = 0;
    for (int i = 0; i < d->count; ++i)
        if (d->qp[i].kase == kase) {
            if (first < 0) first = i;
            ++cnt;
        }
    if (cnt == 0) return 0;
    /* the soft rows kept: those with a finite bound (fixed for a run: the bank bound from a fixed node on) */
    int *soft = malloc((size_t)N * ns * sizeof(int)), nsoft = 0;
    for (int r = 0; r < N * ns; ++r)
        if (d->qp[first].s_lo[r] > -INF || d->qp[first].s_hi[r] < INF) soft[nsoft++] = r;
    const int mA = n + nsoft, m = n + mA;
    double *H = malloc((size_t)n * n * sizeof(double)), *f = malloc((size_t)n * sizeof(double));
    double *Cs = malloc((size_t)N * ns * n * sizeof(double)), *cs = malloc((size_t)N * ns * sizeof(double));
    double *A = calloc((size_t)mA * n, sizeof(double));
    double *bu = malloc((size_t)m * sizeof(double)), *bl = malloc((size_t)m * sizeof(double));
    double *x = malloc((size_t)n * sizeof(double)), *lam = malloc((size_t)m * sizeof(double));
    int *sense = calloc((size_t)m, sizeof(int)), *shift = malloc((size_t)m * sizeof(int));
    double *stage = malloc(((size_t)nz + (N + 1) * (nz * nz + nz) + (size_t)N * (nz * nz + nz * nu + nz) + n
                            + (size_t)N * ns * nz) * sizeof(double));
    /* the LDP variant: R, R^-1, v, M (all rows general) and DAQP's solution y */
    double *R = malloc((size_t)n * n * sizeof(double)), *Rinv = malloc((size_t)n * n * sizeof(double));
    double *vl = malloc((size_t)n * sizeof(double)), *Ml = malloc((size_t)m * n * sizeof(double));
    double *y = malloc((size_t)n * sizeof(double)), *w = malloc((size_t)n * sizeof(double));
    double *dl = malloc((size_t)m * sizeof(double)), *du = malloc((size_t)m * sizeof(double));
    for (int i = 0; i < n; ++i) { /* the rate rows: u_i - u_i-nu (the first from the input now: in the bounds) */
        A[(size_t)i * n + i] = 1.0;
        if (i >= nu) A[(size_t)i * n + i - nu] = -1.0;
    }
    for (int j = 0; j < nsoft; ++j) sense[n + n + j] = DAQP_SOFT;
    /* the shift of the working set: constraint i takes the state of the same constraint one stage later */
    for (int i = 0; i < n; ++i) {
        shift[i] = i + nu < n ? i + nu : i;
        shift[n + i] = i + nu < n ? n + i + nu : n + i;
    }
    for (int j = 0; j < nsoft; ++j) {
        int to = -1;
        for (int l = 0; l < nsoft; ++l)
            if (soft[l] == soft[j] + ns) to = l;
        shift[2 * n + j] = to >= 0 ? 2 * n + to : 2 * n + j;
    }
    Condenser cd;
    if (cond_init(&cd, N, nz, nu, ns, v->sparse ? aptr : NULL, v->sparse ? acol : NULL)) {
        fprintf(stderr, "probe: out of memory, or built for other dimensions (COND_*)\n");
        exit(1);
    }
    DAQPProblem prob = {0};
    DAQPWorkspace work = {0};
    prob.n = n;
    prob.m = m;
    prob.ms = v->ldp ? 0 : n;
    prob.H = v->ldp ? NULL : H;
    prob.f = v->ldp ? NULL : f;
    prob.A = v->ldp ? Ml : A;
    prob.bupper = v->ldp ? du : bu;
    prob.blower = v->ldp ? dl : bl;
    prob.sense = sense;
    int ready = 0;
    for (int q = 0, k = 0; q < d->count; ++q) {
        const Rec *r = d->qp + q;
        if (r->kase != kase) continue;
        /* the stage data copied into one buffer first, untimed: in the controller they are the linearization's
         * outputs, just written (in cache), not a recording read from memory */
        double *st = stage;
        const double *src[] = {r->gap, r->Q, r->qz, r->A, r->B, r->c, r->qu, r->S};
        const size_t len[] = {(size_t)nz, (size_t)(N + 1) * nz * nz, (size_t)(N + 1) * nz, (size_t)N * nz * nz,
                              (size_t)N * nz * nu, (size_t)N * nz, (size_t)n, (size_t)N * ns * nz};
        const double *dst[8];
        for (int i = 0; i < 8; ++i) {
            memcpy(st, src[i], len[i] * sizeof(double));
            dst[i] = st;
            st += len[i];
        }
        StageQP sq = {N, nz, nu, ns, dst[0], dst[1], dst[2], dst[3], dst[4], dst[5], dst[6], d->Mu[kase], dst[7]};
        Sample *s = out + k++;
        const double c0 = cpu_us(), t0 = now_us();
        cond_condense(&cd, &sq, H, f, Cs, cs);
        for (int i = 0; i < n; ++i) {
            bl[i] = r->u_lo[i];
            bu[i] = r->u_hi[i];
            bl[n + i] = r->r_lo[i];
            bu[n + i] = r->r_hi[i];
        }
        for (int j = 0; j < nsoft; ++j) {
            const int row = soft[j];
            memcpy(A + (size_t)(n + j) * n, Cs + (size_t)row * n, (size_t)n * sizeof(double));
            bl[2 * n + j] = r->s_lo[row] > -INF ? r->s_lo[row] - cs[row] : -INF;
            bu[2 * n + j] = r->s_hi[row] < INF ? r->s_hi[row] - cs[row] : INF;
        }
        const double t1 = now_us();
        int flag = 0;
        if (v->ldp) {
            if (ldp_form(n, nu, ns, H, f, Cs, soft, nsoft, R, Rinv, vl, Ml) < 0) flag = -1;
            else ldp_bounds(m, n, Ml, vl, bl, bu, INF, dl, du);
        }
        if (flag < 0) {
        } else if (!ready) {
            allocate_daqp_settings(&work);
            work.settings->w_soft = d->w1[kase];
            work.settings->rho_soft = 1.0 / d->w2[kase];
            flag = setup_daqp_main(&prob, &work, NULL, 0);
            ready = flag >= 0;
        } else {
            int mask = (v->ldp ? 0 : DAQP_UPDATE_Rinv | DAQP_UPDATE_v) | DAQP_UPDATE_M | DAQP_UPDATE_d;
            if (v->warm != 1) {
                for (int i = 0; i < m; ++i) {
                    const int st = v->warm == 2 ? work.sense[shift[i]] & (DAQP_ACTIVE | DAQP_LOWER) : 0;
                    sense[i] = st | (i >= 2 * n ? DAQP_SOFT : 0);
                }
                mask |= DAQP_UPDATE_sense;
            }
            flag = daqp_update_ldp(mask, &work, &prob);
        }
        const double t2 = now_us();
        DAQPResult res = {0};
        res.x = v->ldp ? w : x;
        res.lam = lam;
        if (flag >= 0) daqp_solve(&res, &work);
        if (v->ldp && flag >= 0) ldp_input(n, Rinv, vl, w, y, x);
        const double t3 = now_us(), c3 = cpu_us();
        s->t_cond = t1 - t0;
        s->t_ldp = t2 - t1;
        s->t_solve = t3 - t2;
        s->t_total = t3 - t0;
        s->t_cpu = c3 - c0;
        s->iter = res.iter;
        s->fail = flag < 0 || res.exitflag <= 0;
        double efm = 0.0, epl = 0.0;
        for (int i = 0; i < n; ++i) {
            const double e = fabs(x[i] - r->ref_u[i]);
            if (i < nu && e > efm) efm = e;
            if (e > epl) epl = e;
        }
        s->err_fm = s->fail ? NAN : efm;
        s->err_plan = s->fail ? NAN : epl;
        if (s->fail) { /* start the next solve cold, as the exported MPC does */
            memset(sense, 0, (size_t)m * sizeof(int));
            for (int j = 0; j < nsoft; ++j) sense[2 * n + j] = DAQP_SOFT;
            if (ready) daqp_update_ldp(DAQP_UPDATE_sense, &work, &prob);
        }
    }
    if (ready) free_daqp_workspace(&work);
    cond_free(&cd);
    free(soft), free(H), free(f), free(Cs), free(cs), free(A), free(bu), free(bl), free(x), free(lam), free(sense);
    free(shift), free(R), free(Rinv), free(vl), free(Ml), free(y), free(w), free(dl), free(du), free(stage);
    return cnt;
}

static void report(const char *what, const Sample *s, int cnt) {
    double *v = malloc((size_t)cnt * sizeof(double));
    int fails = 0;
#define COL(field, scale) \
    for (int i = 0; i < cnt; ++i) v[i] = (double)s[i].field * (scale);
    printf("  %-8s", what);
    COL(t_total, 1.0)
    printf(" total %6.1f / %6.1f", quantile(v, cnt, 0.5), quantile(v, cnt, 0.99));
    COL(t_cond, 1.0)
    printf(" | cond %6.1f / %6.1f", quantile(v, cnt, 0.5), quantile(v, cnt, 0.99));
    COL(t_ldp, 1.0)
    printf(" | ldp %6.1f / %6.1f", quantile(v, cnt, 0.5), quantile(v, cnt, 0.99));
    COL(t_solve, 1.0)
    printf(" | iter-time %6.1f / %6.1f", quantile(v, cnt, 0.5), quantile(v, cnt, 0.99));
    COL(iter, 1.0)
    printf(" | it %3.0f / %3.0f / %3.0f", quantile(v, cnt, 0.5), quantile(v, cnt, 0.99), quantile(v, cnt, 1.0));
    int k = 0;
    for (int i = 0; i < cnt; ++i) {
        if (s[i].fail) ++fails;
        else v[k++] = s[i].err_fm;
    }
    if (k) printf(" | fm-err %.1e / %.1e / %.1e", quantile(v, k, 0.5), quantile(v, k, 0.99), quantile(v, k, 1.0));
    k = 0;
    for (int i = 0; i < cnt; ++i)
        if (!s[i].fail) v[k++] = s[i].err_plan;
    if (k) printf(" | plan-err max %.1e", quantile(v, k, 1.0));
    printf(" | fail %d", fails);
    COL(t_cpu, 1.0)
    printf(" | cpu %6.1f / %6.1f\n", quantile(v, cnt, 0.5), quantile(v, cnt, 0.99));
#undef COL
    free(v);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s QPFILE [PASSES]\n", argv[0]);
        return 2;
    }
    const int passes = argc > 2 ? atoi(argv[2]) : 3;
    Data d;
    if (load(argv[1], &d)) return 1;
    int *aptr = malloc((size_t)(d.nz + 1) * sizeof(int)), *acol = malloc((size_t)d.nz * d.nz * sizeof(int));
    a_pattern(&d, aptr, acol);
    printf("%d QPs: N = %d, nz = %d, nu = %d, ns = %d (condensed: %d inputs); A_k: %d of %d entries nonzero\n",
           d.count, d.N, d.nz, d.nu, d.ns, d.N * d.nu, aptr[d.nz], d.nz * d.nz);
    printf("columns: median / p99 [us] of the step (condensing + DAQP), condensing, DAQP's LDP update, DAQP's "
           "iterations; iterations median / p99 / max; first-move error vs the reference median / p99 / max\n");
    const int ncase = d.ncase;
    /* the NMPC's own OSQP solutions (as recorded) against the reference, for comparison */
    for (int c = 0; c < ncase; ++c) {
        int cnt = 0;
        for (int i = 0; i < d.count; ++i) cnt += d.qp[i].kase == c;
        double *e = malloc((size_t)cnt * sizeof(double)), *it = malloc((size_t)cnt * sizeof(double)), chk = 0.0;
        int k = 0;
        for (int i = 0; i < d.count; ++i) {
            const Rec *r = d.qp + i;
            if (r->kase != c) continue;
            double m = 0.0;
            for (int a = 0; a < d.nu; ++a) m = fmax(m, fabs(r->osqp_u[a] - r->ref_u[a]));
            for (int a = 0; a < d.N * d.nu; ++a) chk = fmax(chk, fabs(r->check_u[a] - r->ref_u[a]));
            e[k] = m;
            it[k++] = r->osqp_iter;
        }
        printf("case %d %s: %d QPs; the NMPC's OSQP: iterations %.0f / %.0f / %.0f, first-move error %.1e / %.1e / "
               "%.1e; reference vs OSQP eps 1e-9: max %.1e\n",
               c, c < 4 ? CASE_NAMES[c] : "?", cnt, quantile(it, cnt, 0.5), quantile(it, cnt, 0.99),
               quantile(it, cnt, 1.0), quantile(e, cnt, 0.5), quantile(e, cnt, 0.99), quantile(e, cnt, 1.0), chk);
        free(e);
        free(it);
    }
    const Variant variants[] = {
        {"dense condensing, DAQP's LDP, warm start: last working set", 0, 1, 0},
        {"dense condensing, DAQP's LDP, warm start: shifted working set", 0, 2, 0},
        {"dense condensing, DAQP's LDP, cold start", 0, 0, 0},
        {"sparse-A_k condensing, DAQP's LDP, warm start: last working set", 1, 1, 0},
        {"sparse-A_k condensing, structured LDP, warm start: last working set", 1, 1, 1},
        {"sparse-A_k condensing, structured LDP, warm start: shifted working set", 1, 2, 1},
        {"sparse-A_k condensing, structured LDP, cold start", 1, 0, 1}};
    Sample *s = malloc((size_t)d.count * sizeof(Sample));
    for (size_t vi = 0; vi < sizeof variants / sizeof variants[0]; ++vi) {
        printf("\n%s\n", variants[vi].name);
        for (int c = 0; c < ncase; ++c) {
            printf(" case %d %s\n", c, c < 4 ? CASE_NAMES[c] : "?");
            for (int p = 0; p < passes; ++p) {
                char label[16];
                const int cnt = run_case(&d, c, variants + vi, aptr, acol, s);
                snprintf(label, sizeof label, "pass %d", p + 1);
                report(label, s, cnt);
            }
        }
    }
    free(s);
    free(aptr);
    free(acol);
    free(d.qp);
    free(d.blob);
    return 0;
}
