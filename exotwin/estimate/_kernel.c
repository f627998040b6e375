/* exotwin fast torque-label kernel: Gauss-Newton + Riccati for paper Eq. 6, lane-parallel.
 *
 * Each hip-window is a tiny optimal control problem (2 states, 1 input, L steps). The series is
 * cut into EXO_W / 2 contiguous chunks per hip; each of the EXO_W SIMD lanes walks through one
 * (hip, chunk) pair window by window, each window warm-started from the lane's previous solution
 * (shifted by one step, see TAIL_M). All lanes run the same sweep in lock step, written with
 * GCC/Clang vector extensions (compiled to AVX-512, AVX2, SSE2 or NEON, whatever the machine has):
 *
 *   sweep: rollout of each lane's trial torques with forward tangents (A_k, B_k)
 *          -> accept the trial where the cost did not rise beyond its rounding noise (else
 *             halve the step and retry)
 *          -> backward Riccati pass + forward pass: the Gauss-Newton step du
 *          -> a lane whose step is converged writes its label T_1 + du_1 and loads its next
 *             window; the others try T + du in the next sweep.
 *
 * A window thus costs one rollout per Gauss-Newton step: the converged step (see the stopping
 * rule in exo_label_series) is taken without rolling it out. sin and cos of the predicted angle are carried
 * along the rollout by the angle-addition formulas with Taylor series of the small increments,
 * from one libm sin/cos of the window's initial angle; a rollout in which some increment reached
 * SHIFT_SHORT (0.12 rad: 24 rad/s at 5 ms) is redone with longer series, one in which some
 * increment reached SHIFT_MAX (0.2 rad: 40 rad/s) with libm.
 *
 * The model and its Jacobians mirror exotwin/dynamics.py (tests compare this C, numpy and
 * CasADi). Compiled on first use by exotwin/estimate/ckernel.py; the pure-numpy solver in
 * fast.py is used where no C compiler exists.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* lanes: one 512-bit register of doubles with AVX-512, one 256-bit with AVX, else 128-bit (SSE2,
 * NEON). More lanes than registers hold spills the rollout's working set (measured: 8 lanes on
 * AVX2 run 2.5x slower than 4). */
#ifndef EXO_W
#if defined(__AVX512F__)
#define EXO_W 8
#elif defined(__AVX__)
#define EXO_W 4
#else
#define EXO_W 2
#endif
#endif

typedef double vd __attribute__((vector_size(8 * EXO_W)));
typedef long long vl __attribute__((vector_size(8 * EXO_W)));

#define BC(x) ((vd){0} + (double)(x))
#ifndef SHIFT_MAX
#define SHIFT_MAX 0.2
#endif
#ifndef SHIFT_SHORT
#define SHIFT_SHORT 0.12
#endif
#ifndef TAIL_M
#define TAIL_M 2
#endif

static inline vd vsel(vl m, vd a, vd b) { return (vd)(((vl)a & m) | ((vl)b & ~m)); }
static inline vd vabs(vd x) { return (vd)((vl)x & ((vl){0} + 0x7FFFFFFFFFFFFFFFLL)); }
static inline vd vmax(vd a, vd b) { return vsel(a > b, a, b); }

typedef struct {
    double M, visc, sg, t0, dt, cq, cv, cp, ca;
    int integrator; /* 0 euler, 1 semi-implicit, 2 rk4 */
    int substeps;
} params_t;

/* sin and cos of qb + d from s = sin qb, c = cos qb by the angle-addition formulas, with the
 * Taylor series of sin d and cos d (coefficients below). *d2max keeps the largest d^2 seen, so
 * that the caller can redo a rollout where some |d| was too large for the series used. */
#define S3 (-1.0 / 6.0)
#define S5 (1.0 / 120.0)
#define S7 (-1.0 / 5040.0)
#define S9 (1.0 / 362880.0)
#define S11 (-1.0 / 39916800.0)
#define C2 (-1.0 / 2.0)
#define C4 (1.0 / 24.0)
#define C6 (-1.0 / 720.0)
#define C8 (1.0 / 40320.0)
#define C10 (-1.0 / 3628800.0)
#define C12 (1.0 / 479001600.0)
static inline __attribute__((always_inline)) void rot(vd s, vd c, vd d, vd *so, vd *co, vd *d2max, int longer) {
    /* Estrin's scheme: the rollout is bound by the latency of its chain of stages. `longer`:
     * degree 11 / 12 for |d| < SHIFT_MAX (truncation < 1e-18 relative); else degree 9 / 10 for
     * |d| < SHIFT_SHORT (< 2e-17 relative), one dependent operation less */
    const vd d2 = d * d, d4 = d2 * d2, d3 = d * d2;
    vd sn, cs;
    if (longer) {
        const vd d8 = d4 * d4;
        sn = d + d3 * ((S3 + S5 * d2) + d4 * (S7 + S9 * d2) + d8 * S11);
        cs = 1.0 + d2 * ((C2 + C4 * d2) + d4 * (C6 + C8 * d2) + d8 * (C10 + C12 * d2));
    } else {
        sn = d + d3 * ((S3 + S5 * d2) + d4 * (S7 + S9 * d2));
        cs = 1.0 + d2 * ((C2 + C4 * d2) + d4 * ((C6 + C8 * d2) + d4 * C10));
    }
    *so = s * cs + c * sn;
    *co = c * cs - s * sn;
    *d2max = vmax(*d2max, d2);
}

/* the same with libm: sin and cos of qb + d (the slow path for large increments) */
static inline __attribute__((always_inline)) void rot_libm(vd qb, vd d, vd *so, vd *co) {
    for (int j = 0; j < EXO_W; ++j) { (*so)[j] = sin(qb[j] + d[j]); (*co)[j] = cos(qb[j] + d[j]); }
}

/* `slow`: 0 the short series, 1 the longer series, 2 libm */
#define ROT(qb, s_, c_, d_, so, co) \
    do { if (slow == 2) rot_libm(qb, d_, so, co); else rot(s_, c_, d_, so, co, d2max, slow); } while (0)

/* One step of the model for all lanes: (q, v) with s = sin q, c = cos q under T -> (qn, vn),
 * sn = sin qn, cn = cos qn; Jacobians a = d(qn, vn)/d(q, v) row-major, b = d(qn, vn)/dT when
 * a != NULL. */
static inline __attribute__((always_inline)) void vstep(const params_t *p, int integrator, int substeps, int slow,
                                                        vd q, vd v, vd s, vd c, vd T, vd *qn, vd *vn, vd *sn, vd *cn,
                                                        vd *a, vd *b, vd *d2max) {
    const double M = p->M, sg = p->sg, visc = p->visc, t0 = p->t0, iM = 1.0 / M;
    if (integrator == 0) {
        const double h = p->dt;
        const vd q1 = q + h * v;
        *vn = v + h * ((T - visc * v - sg * s - t0) * iM);
        *qn = q1;
        if (a) {
            a[0] = BC(1.0); a[1] = BC(h); a[2] = -h * sg * c * iM; a[3] = BC(1.0 - h * visc * iM);
            b[0] = BC(0.0); b[1] = BC(h * iM);
        }
        ROT(q, s, c, q1 - q, sn, cn);
        return;
    }
    if (integrator == 1) {
        const double h = p->dt, den = M + h * visc, iden = 1.0 / den;
        const vd v1 = (M * v + h * (T - sg * s - t0)) * iden;
        const vd q1 = q + h * v1;
        *vn = v1; *qn = q1;
        if (a) {
            const vd dq = -h * sg * c * iden;
            a[2] = dq; a[3] = BC(M * iden); a[0] = 1.0 + h * dq; a[1] = BC(h * M * iden);
            b[1] = BC(h * iden); b[0] = BC(h * h * iden);
        }
        ROT(q, s, c, q1 - q, sn, cn);
        return;
    }
    /* rk4 with forward tangents: columns d/dq (Jq0, Jv0), d/dv (Jq1, Jv1), d/dT (Jq2, Jv2) */
    const double h = p->dt / substeps, h2 = 0.5 * h, h6 = h / 6.0, av = -visc * iM, gs = -sg * iM;
    vd Jq0 = BC(1.0), Jv0 = BC(0.0), Jq1 = BC(0.0), Jv1 = BC(1.0), Jq2 = BC(0.0), Jv2 = BC(0.0);
    /* acceleration (T - visc v - sg sin q - t0) / M = a0 + av v + gs sin q, written so that
     * sin q, the last input to arrive, is one FMA from the result */
    const vd a0 = (T - t0) * iM;
    for (int st = 0; st < substeps; ++st) {
        const vd s1 = s, c1 = c;
        const vd k1q = v, k1v = gs * s1 + (a0 + av * v);
        const vd d2 = h2 * k1q, v2 = v + h2 * k1v;
        vd s2, c2;
        ROT(q, s1, c1, d2, &s2, &c2);
        const vd k2q = v2, k2v = gs * s2 + (a0 + av * v2);
        const vd d3 = h2 * k2q, v3 = v + h2 * k2v;
        vd s3, c3;
        ROT(q, s1, c1, d3, &s3, &c3);
        const vd k3q = v3, k3v = gs * s3 + (a0 + av * v3);
        const vd d4 = h * k3q, v4 = v + h * k3v;
        vd s4, c4;
        ROT(q, s1, c1, d4, &s4, &c4);
        const vd k4q = v4, k4v = gs * s4 + (a0 + av * v4);
        if (a) {
            const vd g1 = (-sg * iM) * c1, g2 = (-sg * iM) * c2, g3 = (-sg * iM) * c3, g4 = (-sg * iM) * c4;
#define TAN(JQ, JV, ET)                                                                  \
    do {                                                                                 \
        const vd e1q = JV, e1v = av * JV + g1 * JQ + (ET);                               \
        const vd x2q = JQ + h2 * e1q, x2v = JV + h2 * e1v;                               \
        const vd e2q = x2v, e2v = av * x2v + g2 * x2q + (ET);                            \
        const vd x3q = JQ + h2 * e2q, x3v = JV + h2 * e2v;                               \
        const vd e3q = x3v, e3v = av * x3v + g3 * x3q + (ET);                            \
        const vd x4q = JQ + h * e3q, x4v = JV + h * e3v;                                 \
        const vd e4q = x4v, e4v = av * x4v + g4 * x4q + (ET);                            \
        JQ = JQ + h6 * (e1q + 2.0 * e2q + 2.0 * e3q + e4q);                              \
        JV = JV + h6 * (e1v + 2.0 * e2v + 2.0 * e3v + e4v);                              \
    } while (0)
            TAN(Jq0, Jv0, 0.0);
            TAN(Jq1, Jv1, 0.0);
            TAN(Jq2, Jv2, iM);
#undef TAN
        }
        const vd q1 = q + h6 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
        v = v + h6 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        ROT(q, s1, c1, q1 - q, &s, &c);
        q = q1;
    }
    *qn = q; *vn = v; *sn = s; *cn = c;
    if (a) {
        a[0] = Jq0; a[1] = Jq1; a[2] = Jv0; a[3] = Jv1;
        b[0] = Jq2; b[1] = Jv2;
    }
}

typedef struct {
    vd *T, *TT, *DU, *DN, *RQ, *RV, *EQ, *EV, *A, *B, *KF, *K0, *K1; /* A: 4 per step, B: 2 per step */
} lanes_t;

/* rollout of all lanes from (q0, v0) under TT; fills EQ, EV, A, B; returns the cost of Eq. 6 */
static inline __attribute__((always_inline)) vd rollout_(const params_t *p, int integrator, int substeps, int slow,
                                                         int L, vd q0, vd v0, vd s0, vd c0, lanes_t *w, vd *d2max) {
    vd q = q0, v = v0, s = s0, c = c0, cost = BC(0.0);
    for (int k = 0; k < L; ++k) {
        vd qn, vn, sn, cn;
        vstep(p, integrator, substeps, slow, q, v, s, c, w->TT[k], &qn, &vn, &sn, &cn, w->A + 4 * k, w->B + 2 * k,
              d2max);
        q = qn; v = vn; s = sn; c = cn;
        const double wq = (k < L - 1) ? p->cq : p->cp, wv = (k < L - 1) ? p->cv : p->cp;
        const vd e0 = q - w->RQ[k], e1 = v - w->RV[k];
        w->EQ[k] = e0; w->EV[k] = e1;
        cost += wq * e0 * e0 + wv * e1 * e1 + p->ca * w->TT[k] * w->TT[k];
    }
    return cost;
}

/* the rollout, specialised for each integrator and for RK4 with 1 or 2 sub-steps (unrolled) */
static vd rollout_fast(const params_t *p, int L, vd q0, vd v0, vd s0, vd c0, lanes_t *w, vd *d2max) {
    if (p->integrator == 0) return rollout_(p, 0, 1, 0, L, q0, v0, s0, c0, w, d2max);
    if (p->integrator == 1) return rollout_(p, 1, 1, 0, L, q0, v0, s0, c0, w, d2max);
    if (p->substeps == 2) return rollout_(p, 2, 2, 0, L, q0, v0, s0, c0, w, d2max);
    if (p->substeps == 1) return rollout_(p, 2, 1, 0, L, q0, v0, s0, c0, w, d2max);
    return rollout_(p, 2, p->substeps, 0, L, q0, v0, s0, c0, w, d2max);
}

/* the slower paths: `mode` 1 the longer series, 2 libm */
static __attribute__((noinline)) vd rollout_slow(const params_t *p, int L, vd q0, vd v0, vd s0, vd c0, lanes_t *w,
                                                 int mode, vd *d2max) {
    const int ns = p->integrator == 2 ? p->substeps : 1;
    if (mode == 1) return rollout_(p, p->integrator, ns, 1, L, q0, v0, s0, c0, w, d2max);
    return rollout_(p, p->integrator, ns, 2, L, q0, v0, s0, c0, w, d2max);
}

static int any_at_least(vd d2max, double bound) {
    int bad = 0;
    for (int j = 0; j < EXO_W; ++j) bad |= !(d2max[j] < bound * bound);
    return bad;
}

/* A bound on the rounding noise of rollout's cost: e = yhat - y cancels, so each term w e^2
 * carries about 2 w |e| eps (|y| + |e|) times the rounding grown over k steps. Near the optimum a
 * good Gauss-Newton step can lower the cost by less than this; the line search must not take
 * that for a rise. */
static vd cost_noise(const params_t *p, int L, const lanes_t *w) {
    vd acc = BC(0.0);
    for (int k = 0; k < L; ++k) {
        const double wq = (k < L - 1) ? p->cq : p->cp, wv = (k < L - 1) ? p->cv : p->cp;
        const vd a0 = vabs(w->EQ[k]), a1 = vabs(w->EV[k]);
        acc += (double)(k + 2) * (wq * a0 * (vabs(w->RQ[k]) + a0) + wv * a1 * (vabs(w->RV[k]) + a1));
    }
    return (8.0 * 2.220446049250313e-16) * acc;
}

/* the rollout: the short series, redone with the longer one where some angle increment
 * reached SHIFT_SHORT (24 rad/s at RK4's 5 ms sub-step), and with libm where one reached
 * SHIFT_MAX (40 rad/s) */
static vd rollout(const params_t *p, int L, vd q0, vd v0, vd s0, vd c0, lanes_t *w) {
    vd d2max = BC(0.0);
    vd cost = rollout_fast(p, L, q0, v0, s0, c0, w, &d2max);
    if (!any_at_least(d2max, SHIFT_SHORT)) return cost;
    d2max = BC(0.0);
    cost = rollout_slow(p, L, q0, v0, s0, c0, w, 1, &d2max);
    if (!any_at_least(d2max, SHIFT_MAX)) return cost;
    return rollout_slow(p, L, q0, v0, s0, c0, w, 2, &d2max);
}

/* Gauss-Newton step DN of all lanes about TT (backward Riccati, forward pass); returns max |DN| */
static vd riccati(const params_t *p, int L, lanes_t *w) {
    const double ca = p->ca;
    vd p00 = BC(p->cp), p01 = BC(0.0), p11 = BC(p->cp);
    vd g0 = p->cp * w->EQ[L - 1], g1 = p->cp * w->EV[L - 1];
    for (int k = L - 1; k >= 0; --k) {
        const vd a00 = w->A[4 * k], a01 = w->A[4 * k + 1], a10 = w->A[4 * k + 2], a11 = w->A[4 * k + 3];
        const vd b0 = w->B[2 * k], b1 = w->B[2 * k + 1];
        const vd pb0 = p00 * b0 + p01 * b1, pb1 = p01 * b0 + p11 * b1;
        const vd quu = ca + b0 * pb0 + b1 * pb1;
        const vd qu = ca * w->TT[k] + b0 * g0 + b1 * g1;
        const vd qx0 = pb0 * a00 + pb1 * a10, qx1 = pb0 * a01 + pb1 * a11;
        const vd inv = 1.0 / quu;
        w->KF[k] = -qu * inv; w->K0[k] = -qx0 * inv; w->K1[k] = -qx1 * inv;
        if (k == 0) break;
        const vd pa00 = p00 * a00 + p01 * a10, pa01 = p00 * a01 + p01 * a11;
        const vd pa10 = p01 * a00 + p11 * a10, pa11 = p01 * a01 + p11 * a11;
        const vd n00 = a00 * pa00 + a10 * pa10 - qx0 * qx0 * inv;
        const vd n01 = a00 * pa01 + a10 * pa11 - qx0 * qx1 * inv;
        const vd n11 = a01 * pa01 + a11 * pa11 - qx1 * qx1 * inv;
        const vd h0 = a00 * g0 + a10 * g1 - qx0 * qu * inv;
        const vd h1 = a01 * g0 + a11 * g1 - qx1 * qu * inv;
        p00 = n00 + p->cq; p01 = n01; p11 = n11 + p->cv; /* stage k-1 < L-1 */
        g0 = h0 + p->cq * w->EQ[k - 1]; g1 = h1 + p->cv * w->EV[k - 1];
    }
    vd d0 = BC(0.0), d1 = BC(0.0), smax = BC(0.0);
    for (int k = 0; k < L; ++k) {
        const vd u = w->KF[k] + w->K0[k] * d0 + w->K1[k] * d1;
        w->DN[k] = u;
        smax = vmax(smax, vabs(u));
        const vd nd0 = w->A[4 * k] * d0 + w->A[4 * k + 1] * d1 + w->B[2 * k] * u;
        const vd nd1 = w->A[4 * k + 2] * d0 + w->A[4 * k + 3] * d1 + w->B[2 * k + 1] * u;
        d0 = nd0; d1 = nd1;
    }
    return smax;
}

static void *lanes_alloc(size_t n) {
    void *ptr = NULL;
    if (posix_memalign(&ptr, sizeof(vd) < 64 ? 64 : sizeof(vd), n * sizeof(vd) + 64) != 0) return NULL;
    memset(ptr, 0, n * sizeof(vd));
    return ptr;
}

/* Labels of a uniform series. q, v: (N, 2) row-major [left, right]. labels: (N - L, 2).
 * pr: M, visc, sg, t0, dt, cq, cv, cp, ca. A window stops when its predicted distance to the
 * optimum is below tol / 10 (see the stopping rule in the loop).
 * Returns the total Gauss-Newton steps, or -1 on an allocation failure, or -(2 + t) if window
 * t did not converge in max_iter steps. */
long exo_label_series(long N, int L, const double *q, const double *v, double *labels, const double *pr,
                      int integrator, int substeps, double tol, int max_iter) {
    params_t p = {pr[0], pr[1], pr[2], pr[3], pr[4], pr[5], pr[6], pr[7], pr[8], integrator, substeps};
    const long nwin = N - L;
    if (nwin <= 0) return 0;
    vd *buf = (vd *)lanes_alloc((size_t)L * 19);
    if (!buf) return -1;
    lanes_t w = {buf, buf + L, buf + 2 * L, buf + 3 * L, buf + 4 * L, buf + 5 * L, buf + 6 * L, buf + 7 * L,
                 buf + 8 * L, buf + 12 * L, buf + 14 * L, buf + 15 * L, buf + 16 * L};
    const int nchunk = EXO_W / 2;
    long t_cur[EXO_W], t_end[EXO_W];
    int hip[EXO_W] = {0}, it[EXO_W] = {0}, ls[EXO_W] = {0}, fresh[EXO_W] = {0}, nfull[EXO_W] = {0},
        alive[EXO_W] = {0};
    double prev[EXO_W] = {0}, rprev[EXO_W] = {0};
    vd Q0 = BC(0.0), V0 = BC(0.0), S0 = BC(0.0), C0 = BC(1.0), COST = BC(0.0), NOISE = BC(0.0), ALPHA = BC(1.0);
    long total = 0;
    int n_alive = 0;

    /* load window t into lane j (T of the lane must already hold the warm start) */
#define LOAD(j, t)                                                                                  \
    do {                                                                                            \
        const long t_ = (t);                                                                        \
        const int h_ = hip[j];                                                                      \
        Q0[j] = q[2 * t_ + h_]; V0[j] = v[2 * t_ + h_];                                             \
        S0[j] = sin(Q0[j]); C0[j] = cos(Q0[j]);                                                     \
        for (int k = 0; k < L; ++k) {                                                               \
            w.RQ[k][j] = q[2 * (t_ + k + 1) + h_]; w.RV[k][j] = v[2 * (t_ + k + 1) + h_];           \
            w.TT[k][j] = w.T[k][j];                                                                 \
        }                                                                                           \
        it[j] = 0; ls[j] = 0; fresh[j] = 1; nfull[j] = 0; prev[j] = INFINITY; rprev[j] = INFINITY;  \
        ALPHA[j] = 1.0;                                                                             \
    } while (0)

    for (int j = 0; j < EXO_W; ++j) {
        const int c = j / 2;
        hip[j] = j % 2;
        t_cur[j] = nwin * c / nchunk;
        t_end[j] = nwin * (c + 1) / nchunk;
        alive[j] = t_cur[j] < t_end[j];
        if (!alive[j]) { C0[j] = 1.0; continue; }
        ++n_alive;
        const long t = t_cur[j];
        for (int k = 0; k < L; ++k) { /* cold start: inverse dynamics of the measurement (trapezoidal) */
            const double qa = q[2 * (t + k) + hip[j]], qb = q[2 * (t + k + 1) + hip[j]];
            const double va = v[2 * (t + k) + hip[j]], vb = v[2 * (t + k + 1) + hip[j]];
            w.T[k][j] = p.M * (vb - va) / p.dt + p.visc * 0.5 * (va + vb) + p.sg * sin(0.5 * (qa + qb)) + p.t0;
        }
        LOAD(j, t);
    }

    while (n_alive > 0) {
        const vd cost = rollout(&p, L, Q0, V0, S0, C0, &w), noise = cost_noise(&p, L, &w);
        /* accept where fresh, where the cost did not rise beyond its rounding noise, or after 30
         * halvings */
        vl acc;
        for (int j = 0; j < EXO_W; ++j)
            acc[j] = (fresh[j] || ls[j] >= 30 || !(cost[j] > COST[j] * (1.0 + 1e-14) + NOISE[j] + noise[j] + 1e-300))
                         ? -1 : 0;
        for (int k = 0; k < L; ++k) w.T[k] = vsel(acc, w.TT[k], w.T[k]);
        COST = vsel(acc, cost, COST);
        NOISE = vsel(acc, noise, NOISE);
        const vd smax = riccati(&p, L, &w);
        vl cont = {0}, rej = {0};
        for (int j = 0; j < EXO_W; ++j) {
            if (!alive[j]) continue;
            if (!acc[j]) { rej[j] = -1; ALPHA[j] *= 0.5; ++ls[j]; continue; }
            if (!fresh[j]) nfull[j] = (ALPHA[j] == 1.0) ? nfull[j] + 1 : 0; /* the step just accepted */
            ++it[j];
            const double s = smax[j];
            /* stopping rule: Gauss-Newton converges linearly; with rho the larger of the last two
             * step ratios (after two full steps), the distance to the optimum after this step is
             * about s rho / (1 - rho): stop when that is below tol / 10. Also stop on a first step
             * below tol / 10 (an exact warm start), a step below tol / 1000, or a step below
             * 10 tol that no longer shrinks (rho >= 0.5) or follows a halved one: the rounding
             * floor, where the cost's rounding noise stalls the line search. */
            const double r = s / prev[j], rho = r > rprev[j] ? r : rprev[j];
            const int done = (it[j] == 1 && s < 0.1 * tol) || s < 1e-3 * tol ||
                             (nfull[j] >= 2 && rho < 1.0 && s * rho < 0.1 * tol * (1.0 - rho)) ||
                             (it[j] > 1 && s < 10.0 * tol && (nfull[j] == 0 || (nfull[j] >= 2 && rho >= 0.5)));
            if (!done) {
                if (it[j] >= max_iter) { free(buf); return -(2 + t_cur[j]); }
                rprev[j] = nfull[j] >= 1 ? r : INFINITY;
                cont[j] = -1;
                fresh[j] = 0;
                ls[j] = 0;
                continue;
            }
            total += it[j];
            const long t = t_cur[j];
            labels[2 * t + hip[j]] = w.TT[0][j] + w.DN[0][j];
            if (t + 1 >= t_end[j]) { alive[j] = 0; --n_alive; continue; }
            /* warm start: this window's torques (with the final step) shifted by one step, except
             * the last TAIL_M, kept in place: the terminal weight makes the torques of a window's
             * last steps large (they steer the final state), and the next window's solution has
             * that shape again at the same place (this saves ~0.5 Gauss-Newton steps a window) */
            for (int k = 0; k < L; ++k) {
                const int src = (k < L - TAIL_M) ? k + 1 : k;
                w.T[k][j] = w.TT[src][j] + w.DN[src][j];
            }
            t_cur[j] = t + 1;
            LOAD(j, t + 1);
        }
        /* lanes going on: du = DN, trial T + du; rejected lanes: trial T + alpha du */
        for (int k = 0; k < L; ++k) {
            w.DU[k] = vsel(cont, w.DN[k], w.DU[k]);
            w.TT[k] = vsel(cont, w.T[k] + w.DN[k], vsel(rej, w.T[k] + ALPHA * w.DU[k], w.TT[k]));
        }
        for (int j = 0; j < EXO_W; ++j) /* prev: the step about to be tried (taken if alpha stays 1) */
            if (cont[j]) { ALPHA[j] = 1.0; prev[j] = smax[j]; }
    }
    free(buf);
    return total;
#undef LOAD
}

/* SIMD lanes this build uses. */
int exo_lanes(void) { return EXO_W; }

/* One step of the model for n states (the tests compare it with numpy and CasADi). */
void exo_step(long n, const double *q, const double *v, const double *T, double *qn, double *vn, double *A,
              double *B, const double *pr, int integrator, int substeps) {
    params_t p = {pr[0], pr[1], pr[2], pr[3], pr[4], 0, 0, 0, 0, integrator, substeps};
    for (long i0 = 0; i0 < n; i0 += EXO_W) {
        vd vq = BC(0.0), vv = BC(0.0), vT = BC(0.0), vs = BC(0.0), vc = BC(1.0), oq, ov, os, oc, a[4], b[2];
        const int m = (n - i0) < EXO_W ? (int)(n - i0) : EXO_W;
        for (int j = 0; j < m; ++j) {
            vq[j] = q[i0 + j]; vv[j] = v[i0 + j]; vT[j] = T[i0 + j];
            vs[j] = sin(vq[j]); vc[j] = cos(vq[j]);
        }
        vd d2max = BC(0.0);
        vstep(&p, p.integrator, p.substeps, 0, vq, vv, vs, vc, vT, &oq, &ov, &os, &oc, a, b, &d2max);
        if (any_at_least(d2max, SHIFT_SHORT)) {
            d2max = BC(0.0);
            vstep(&p, p.integrator, p.substeps, 1, vq, vv, vs, vc, vT, &oq, &ov, &os, &oc, a, b, &d2max);
            if (any_at_least(d2max, SHIFT_MAX))
                vstep(&p, p.integrator, p.substeps, 2, vq, vv, vs, vc, vT, &oq, &ov, &os, &oc, a, b, &d2max);
        }
        for (int j = 0; j < m; ++j) {
            const long i = i0 + j;
            qn[i] = oq[j]; vn[i] = ov[j];
            if (A) { A[4 * i] = a[0][j]; A[4 * i + 1] = a[1][j]; A[4 * i + 2] = a[2][j]; A[4 * i + 3] = a[3][j]; }
            if (B) { B[2 * i] = b[0][j]; B[2 * i + 1] = b[1][j]; }
        }
    }
}
