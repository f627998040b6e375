/* exotwin fast torque-label kernel: Gauss-Newton + Riccati for paper Eq. 6, one hip-window at a
 * time, each window warm-started from the previous one's solution shifted by one step.
 *
 * The model and its Jacobians mirror exotwin/dynamics.py exactly (tests compare the three
 * implementations: this C, numpy, CasADi). Compiled on first use by exotwin/estimate/ckernel.py;
 * the pure-numpy solver in fast.py is used where no C compiler exists.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    double M, visc, sg, t0, dt, cq, cv, cp, ca;
    int integrator; /* 0 euler, 1 semi-implicit, 2 rk4 */
    int substeps;
} params_t;

static inline double accel(const params_t *p, double q, double v, double T) {
    return (T - p->visc * v - p->sg * sin(q) - p->t0) / p->M;
}

/* sin and cos of q + d from s = sin q, c = cos q: for |d| < 0.05 by Taylor series of sin d and
 * cos d to degree 9 / 10 (truncation < 1e-19, below double rounding), else from libm. The RK4
 * stages evaluate gravity at q plus a small offset; this saves three of four sin/cos pairs. */
static inline void sincos_shift(double q, double s, double c, double d, double *sd, double *cd) {
    if (fabs(d) < 0.05) {
        const double d2 = d * d;
        const double sn = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))));
        const double cs_m1 = -d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0))));
        *sd = s + (s * cs_m1 + c * sn);
        *cd = c + (c * cs_m1 - s * sn);
    } else {
        *sd = sin(q + d);
        *cd = cos(q + d);
    }
}

/* one step; A = [a00 a01 a10 a11] row-major d(qn,vn)/d(q,v); B = [b0 b1] d(qn,vn)/dT */
static void step(const params_t *p, double q, double v, double T, double *qn, double *vn, double *A, double *B) {
    const double M = p->M, sg = p->sg, visc = p->visc;
    if (p->integrator == 0) {
        const double h = p->dt;
        *qn = q + h * v;
        *vn = v + h * accel(p, q, v, T);
        if (A) {
            A[0] = 1.0; A[1] = h; A[2] = -h * sg * cos(q) / M; A[3] = 1.0 - h * visc / M;
            B[0] = 0.0; B[1] = h / M;
        }
        return;
    }
    if (p->integrator == 1) {
        const double h = p->dt, den = M + h * visc;
        const double v1 = (M * v + h * (T - sg * sin(q) - p->t0)) / den;
        *vn = v1;
        *qn = q + h * v1;
        if (A) {
            const double dq = -h * sg * cos(q) / den, dv = M / den, dt_ = h / den;
            A[2] = dq; A[3] = dv; A[0] = 1.0 + h * dq; A[1] = h * dv;
            B[1] = dt_; B[0] = h * dt_;
        }
        return;
    }
    /* rk4 with forward tangents; columns (d/dq, d/dv, d/dT) */
    const double h = p->dt / p->substeps;
    double Jq[3] = {1.0, 0.0, 0.0}, Jv[3] = {0.0, 1.0, 0.0};
    const double t0 = p->t0, iM = 1.0 / M, h6 = h / 6.0; /* multiply: divisions dominated the loop */
    for (int s = 0; s < p->substeps; ++s) {
        const double s1 = sin(q), c1 = cos(q);
        const double k1q = v, k1v = (T - visc * v - sg * s1 - t0) * iM;
        const double d2 = 0.5 * h * k1q, v2 = v + 0.5 * h * k1v;
        double s2, c2;
        sincos_shift(q, s1, c1, d2, &s2, &c2);
        const double k2q = v2, k2v = (T - visc * v2 - sg * s2 - t0) * iM;
        const double d3 = 0.5 * h * k2q, v3 = v + 0.5 * h * k2v;
        double s3, c3;
        sincos_shift(q, s1, c1, d3, &s3, &c3);
        const double k3q = v3, k3v = (T - visc * v3 - sg * s3 - t0) * iM;
        const double d4 = h * k3q, v4 = v + h * k3v;
        double s4, c4;
        sincos_shift(q, s1, c1, d4, &s4, &c4);
        const double k4q = v4, k4v = (T - visc * v4 - sg * s4 - t0) * iM;
        if (A) {
            const double g1 = sg * c1, g2 = sg * c2, g3 = sg * c3, g4 = sg * c4;
            double nq[3], nv[3];
            for (int j = 0; j < 3; ++j) {
                const double eT = (j == 2) ? 1.0 : 0.0;
                const double d1q = Jv[j], d1v = (eT - visc * Jv[j] - g1 * Jq[j]) * iM;
                const double s2q = Jq[j] + 0.5 * h * d1q, s2v = Jv[j] + 0.5 * h * d1v;
                const double d2q = s2v, d2v = (eT - visc * s2v - g2 * s2q) * iM;
                const double s3q = Jq[j] + 0.5 * h * d2q, s3v = Jv[j] + 0.5 * h * d2v;
                const double d3q = s3v, d3v = (eT - visc * s3v - g3 * s3q) * iM;
                const double s4q = Jq[j] + h * d3q, s4v = Jv[j] + h * d3v;
                const double d4q = s4v, d4v = (eT - visc * s4v - g4 * s4q) * iM;
                nq[j] = Jq[j] + h6 * (d1q + 2 * d2q + 2 * d3q + d4q);
                nv[j] = Jv[j] + h6 * (d1v + 2 * d2v + 2 * d3v + d4v);
            }
            memcpy(Jq, nq, sizeof nq);
            memcpy(Jv, nv, sizeof nv);
        }
        q = q + h6 * (k1q + 2 * k2q + 2 * k3q + k4q);
        v = v + h6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    }
    *qn = q; *vn = v;
    if (A) {
        A[0] = Jq[0]; A[1] = Jq[1]; A[2] = Jv[0]; A[3] = Jv[1];
        B[0] = Jq[2]; B[1] = Jv[2];
    }
}

/* rollout from (q0, v0) under T[0..L-1]; returns the cost; X, A, B filled when A != NULL */
static double rollout(const params_t *p, int L, double q0, double v0, const double *T, const double *rq,
                      const double *rv, double *eq, double *ev, double *A, double *B) {
    double q = q0, v = v0, cost = 0.0;
    for (int k = 0; k < L; ++k) {
        double qn, vn;
        step(p, q, v, T[k], &qn, &vn, A ? A + 4 * k : NULL, B ? B + 2 * k : NULL);
        q = qn; v = vn;
        const double wq = (k < L - 1) ? p->cq : p->cp, wv = (k < L - 1) ? p->cv : p->cp;
        const double e0 = q - rq[k], e1 = v - rv[k];
        if (eq) { eq[k] = e0; ev[k] = e1; }
        cost += wq * e0 * e0 + wv * e1 * e1 + p->ca * T[k] * T[k];
    }
    return cost;
}

/* Solve one hip-window in place (stopping rule: see the end of the loop). rq, rv: measured states at t+1 .. t+L; (q0, v0) at t.
 * work: 16 L doubles. Returns the number of iterations (negative if not converged). */
static int solve_one(const params_t *p, int L, double q0, double v0, const double *rq, const double *rv, double *T,
                     double tol, int max_iter, double *work) {
    double *eq = work, *ev = eq + L, *A = ev + L, *B = A + 4 * L, *kff = B + 2 * L, *K0 = kff + L, *K1 = K0 + L,
           *du = K1 + L, *Tn = du + L, *eqn = Tn + L, *evn = eqn + L;
    double *An = evn + L; /* 4L */
    double *Bn = An + 4 * L; /* 2L: total 16 L + ... allocated by caller as 20 L */
    double cost = rollout(p, L, q0, v0, T, rq, rv, eq, ev, A, B);
    const double ca = p->ca;
    double prev_step = INFINITY;
    for (int it = 1; it <= max_iter; ++it) {
        double p00 = p->cp, p01 = 0.0, p11 = p->cp;
        double g0 = p->cp * eq[L - 1], g1 = p->cp * ev[L - 1];
        for (int k = L - 1; k >= 0; --k) {
            const double a00 = A[4 * k], a01 = A[4 * k + 1], a10 = A[4 * k + 2], a11 = A[4 * k + 3];
            const double b0 = B[2 * k], b1 = B[2 * k + 1];
            const double pb0 = p00 * b0 + p01 * b1, pb1 = p01 * b0 + p11 * b1;
            const double quu = ca + b0 * pb0 + b1 * pb1;
            const double qu = ca * T[k] + b0 * g0 + b1 * g1;
            const double qx0 = pb0 * a00 + pb1 * a10, qx1 = pb0 * a01 + pb1 * a11;
            const double inv = 1.0 / quu;
            kff[k] = -qu * inv; K0[k] = -qx0 * inv; K1[k] = -qx1 * inv;
            if (k == 0) break;
            const double pa00 = p00 * a00 + p01 * a10, pa01 = p00 * a01 + p01 * a11;
            const double pa10 = p01 * a00 + p11 * a10, pa11 = p01 * a01 + p11 * a11;
            const double n00 = a00 * pa00 + a10 * pa10 - qx0 * qx0 * inv;
            const double n01 = a00 * pa01 + a10 * pa11 - qx0 * qx1 * inv;
            const double n11 = a01 * pa01 + a11 * pa11 - qx1 * qx1 * inv;
            const double h0 = a00 * g0 + a10 * g1 - qx0 * qu * inv;
            const double h1 = a01 * g0 + a11 * g1 - qx1 * qu * inv;
            const double wq = p->cq, wv = p->cv; /* stage k-1 < L-1 */
            p00 = n00 + wq; p01 = n01; p11 = n11 + wv;
            g0 = h0 + wq * eq[k - 1]; g1 = h1 + wv * ev[k - 1];
        }
        double d0 = 0.0, d1 = 0.0, step_max = 0.0;
        for (int k = 0; k < L; ++k) {
            const double u = kff[k] + K0[k] * d0 + K1[k] * d1;
            du[k] = u;
            const double a00 = A[4 * k], a01 = A[4 * k + 1], a10 = A[4 * k + 2], a11 = A[4 * k + 3];
            const double nd0 = a00 * d0 + a01 * d1 + B[2 * k] * u;
            const double nd1 = a10 * d0 + a11 * d1 + B[2 * k + 1] * u;
            d0 = nd0; d1 = nd1;
        }
        double alpha = 1.0, cn = 0.0;
        for (int ls = 0; ls < 30; ++ls) {
            for (int k = 0; k < L; ++k) Tn[k] = T[k] + alpha * du[k];
            cn = rollout(p, L, q0, v0, Tn, rq, rv, eqn, evn, An, Bn);
            if (!(cn > cost * (1.0 + 1e-14) + 1e-300)) break;
            alpha *= 0.5;
        }
        for (int k = 0; k < L; ++k) {
            const double s = fabs(alpha * du[k]);
            if (s > step_max) step_max = s;
        }
        memcpy(T, Tn, sizeof(double) * L);
        memcpy(eq, eqn, sizeof(double) * L);
        memcpy(ev, evn, sizeof(double) * L);
        memcpy(A, An, sizeof(double) * 4 * L);
        memcpy(B, Bn, sizeof(double) * 2 * L);
        cost = cn;
        /* Gauss-Newton converges linearly: the next step is about step^2 / previous step, and
         * the distance to the optimum about that too. Stop when it is below tol / 10. */
        if (step_max < tol || (it > 1 && alpha == 1.0 && step_max < prev_step && step_max * step_max < 0.1 * tol * prev_step)) return it;
        prev_step = step_max;
    }
    return -max_iter;
}

/* Labels of a uniform series. q, v: (N, 2) row-major [left, right]. labels: (N - L, 2).
 * pr: M, visc, sg, t0, dt, cq, cv, cp, ca. Returns the total Gauss-Newton iterations, or -1 on
 * an allocation failure, or -(2 + t) if window t did not converge. */
long exo_label_series(long N, int L, const double *q, const double *v, double *labels, const double *pr,
                      int integrator, int substeps, double tol, int max_iter) {
    params_t p = {pr[0], pr[1], pr[2], pr[3], pr[4], pr[5], pr[6], pr[7], pr[8], integrator, substeps};
    double *work = (double *)malloc(sizeof(double) * (24 * (size_t)L + 8));
    double *T = (double *)malloc(sizeof(double) * 2 * (size_t)L);
    double *rq = (double *)malloc(sizeof(double) * (size_t)L), *rv = (double *)malloc(sizeof(double) * (size_t)L);
    if (!work || !T || !rq || !rv) { free(work); free(T); free(rq); free(rv); return -1; }
    long total = 0;
    for (long t = 0; t + L < N; ++t) {
        for (int h = 0; h < 2; ++h) {
            double *Th = T + h * L;
            for (int k = 0; k < L; ++k) { rq[k] = q[2 * (t + k + 1) + h]; rv[k] = v[2 * (t + k + 1) + h]; }
            if (t == 0) { /* inverse dynamics of the measurement (trapezoidal) */
                for (int k = 0; k < L; ++k) {
                    const double qa = q[2 * (t + k) + h], qb = q[2 * (t + k + 1) + h];
                    const double va = v[2 * (t + k) + h], vb = v[2 * (t + k + 1) + h];
                    Th[k] = p.M * (vb - va) / p.dt + p.visc * 0.5 * (va + vb) + p.sg * sin(0.5 * (qa + qb)) + p.t0;
                }
            } else { /* warm start: the previous window's torques shifted by one step */
                memmove(Th, Th + 1, sizeof(double) * (L - 1));
            }
            const int it = solve_one(&p, L, q[2 * t + h], v[2 * t + h], rq, rv, Th, tol, max_iter, work);
            if (it < 0) { free(work); free(T); free(rq); free(rv); return -(2 + t); }
            total += it;
            labels[2 * t + h] = Th[0];
        }
    }
    free(work); free(T); free(rq); free(rv);
    return total;
}

/* One step of the model for n states (used by the tests to compare with numpy and CasADi). */
void exo_step(long n, const double *q, const double *v, const double *T, double *qn, double *vn, double *A,
              double *B, const double *pr, int integrator, int substeps) {
    params_t p = {pr[0], pr[1], pr[2], pr[3], pr[4], 0, 0, 0, 0, integrator, substeps};
    for (long i = 0; i < n; ++i) step(&p, q[i], v[i], T[i], qn + i, vn + i, A ? A + 4 * i : NULL, B ? B + 2 * i : NULL);
}
