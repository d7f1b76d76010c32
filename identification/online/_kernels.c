/* The filter bank's hot paths as compiled loops (see kernels.py, which documents each
 * function).  Arrays are C-contiguous float64, bool (one byte) and int64; the
 * padded chain has PAD = 7 symbols and at most two joint variables. */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>

#define PAD 7

typedef unsigned char flag;

static double wrap(double angle) {
    /* (angle + pi) mod 2 pi - pi, with the sign of the divisor as numpy's % */
    double m = fmod(angle + M_PI, 2.0 * M_PI);
    if (m < 0.0) m += 2.0 * M_PI;
    return m - M_PI;
}

/* z (3,) and dz/d(symbol) (3, 7) of one padded chain with symbol values (7,) */
static void evaluate(const double *v, double *z_hat, double d[3][PAD]) {
    double t0 = v[0], t1 = t0 + v[2], t2 = t1 + v[4], t3 = t2 + v[6];
    double c0 = cos(t0), s0 = sin(t0), c1 = cos(t1), s1 = sin(t1), c2 = cos(t2), s2 = sin(t2);
    double x2 = v[5] * c2, y2 = v[5] * s2;
    double x1 = x2 + v[3] * c1, y1 = y2 + v[3] * s1;
    double x0 = x1 + v[1] * c0, y0 = y1 + v[1] * s0;
    z_hat[0] = x0; z_hat[1] = y0; z_hat[2] = t3;
    for (int m = 0; m < 3; m++)
        for (int s = 0; s < PAD; s++) d[m][s] = 0.0;
    d[0][0] = -y0; d[0][2] = -y1; d[0][4] = -y2;
    d[1][0] = x0; d[1][2] = x1; d[1][4] = x2;
    d[2][0] = d[2][2] = d[2][4] = d[2][6] = 1.0;
    d[0][1] = c0; d[0][3] = c1; d[0][5] = c2;
    d[1][1] = s0; d[1][3] = s1; d[1][5] = s2;
}

/* whitened residual r (3,) and derivatives d (3, 7) of sample z with whitening w (3, 3) */
static void whitened_sample(const double *v, const double *z, const double *w, double *r,
                            double d[3][PAD]) {
    double z_hat[3], raw[3][PAD];
    evaluate(v, z_hat, raw);
    double e0 = z[0] - z_hat[0], e1 = z[1] - z_hat[1], e2 = wrap(z[2] - z_hat[2]);
    for (int m = 0; m < 3; m++) {
        const double *wm = w + 3 * m;
        r[m] = wm[0] * e0 + wm[1] * e1 + wm[2] * e2;
        for (int s = 0; s < PAD; s++)
            d[m][s] = wm[0] * raw[0][s] + wm[1] * raw[1][s] + wm[2] * raw[2][s];
    }
}

/* (B^T B + ridge)^-1 into inv for B = the columns slots[:p] of d; identity rows where absent */
static void joint_block(double d[3][PAD], const int64_t *slots, int64_t p, double ridge,
                        double inv[2][2]) {
    double b00 = 0.0, b01 = 0.0, b11 = 0.0;
    if (p >= 1)
        for (int m = 0; m < 3; m++) b00 += d[m][slots[0]] * d[m][slots[0]];
    if (p >= 2)
        for (int m = 0; m < 3; m++) {
            b01 += d[m][slots[0]] * d[m][slots[1]];
            b11 += d[m][slots[1]] * d[m][slots[1]];
        }
    double add = ridge * (b00 + b11 + ridge);
    double a = b00 + add + (p >= 1 ? 0.0 : 1.0);
    double c = b11 + add + (p >= 2 ? 0.0 : 1.0);
    double det = a * c - b01 * b01;
    inv[0][0] = c / det;
    inv[1][1] = a / det;
    inv[0][1] = inv[1][0] = -b01 / det;
}

/* B^T r into g (2,) */
static void joint_gradient(double d[3][PAD], const double *r, const int64_t *slots, int64_t p,
                           double *g) {
    g[0] = g[1] = 0.0;
    for (int m = 0; m < 3; m++) {
        if (p >= 1) g[0] += d[m][slots[0]] * r[m];
        if (p >= 2) g[1] += d[m][slots[1]] * r[m];
    }
}

static void fold_sample_c(int64_t n, const double *lin, const flag *cst, const int64_t *var_slot,
                 const int64_t *p, const flag *revolute, const double *q_last,
                 const double *q_prev, const double *z, const double *w, double ridge,
                 double *info, double *grad, double *chi0, double *q_out) {
    for (int64_t c = 0; c < n; c++) {
        int64_t pc = p[c];
        const int64_t *slots = var_slot + 2 * c;
        const flag *k = cst + PAD * c;
        double v[PAD], r[3], d[3][PAD], inv[2][2], g[2];
        double q0 = pc >= 1 ? 2.0 * q_last[2 * c] - q_prev[2 * c] : 0.0;
        double q1 = pc >= 2 ? 2.0 * q_last[2 * c + 1] - q_prev[2 * c + 1] : 0.0;
        for (int s = 0; s < PAD; s++) v[s] = lin[PAD * c + s];
        for (int it = 0; it < 2; it++) { /* at the prediction, then at the corrected joints */
            if (pc >= 1) v[slots[0]] = q0;
            if (pc >= 2) v[slots[1]] = q1;
            whitened_sample(v, z, w, r, d);
            joint_block(d, slots, pc, ridge, inv);
            joint_gradient(d, r, slots, pc, g);
            q0 += inv[0][0] * g[0] + inv[0][1] * g[1];
            q1 += inv[1][0] * g[0] + inv[1][1] * g[1];
            if (pc >= 1 && revolute[2 * c]) q0 = wrap(q0);
            if (pc >= 2 && revolute[2 * c + 1]) q1 = wrap(q1);
        }
        q_out[2 * c] = q0;
        q_out[2 * c + 1] = q1;
        double proj[3][3], pa[3][PAD], pr[3];
        for (int m = 0; m < 3; m++)
            for (int j = 0; j < 3; j++) {
                double acc = m == j ? 1.0 : 0.0;
                for (int a = 0; a < pc; a++)
                    for (int b = 0; b < pc; b++)
                        acc -= d[m][slots[a]] * inv[a][b] * d[j][slots[b]];
                proj[m][j] = acc;
            }
        for (int m = 0; m < 3; m++) {
            pr[m] = proj[m][0] * r[0] + proj[m][1] * r[1] + proj[m][2] * r[2];
            for (int s = 0; s < PAD; s++)
                pa[m][s] = k[s] ? proj[m][0] * d[0][s] + proj[m][1] * d[1][s]
                                      + proj[m][2] * d[2][s] : 0.0;
        }
        double *ic = info + PAD * PAD * c;
        for (int s = 0; s < PAD; s++) {
            if (!k[s]) continue;
            grad[PAD * c + s] += pa[0][s] * r[0] + pa[1][s] * r[1] + pa[2][s] * r[2];
            for (int t = 0; t < PAD; t++)
                if (k[t])
                    ic[PAD * s + t] += d[0][s] * pa[0][t] + d[1][s] * pa[1][t]
                                       + d[2][s] * pa[2][t];
        }
        chi0[c] += r[0] * pr[0] + r[1] * pr[1] + r[2] * pr[2];
    }
}

static void swap(double *a, double *b) {
    double t = *a;
    *a = *b;
    *b = t;
}

/* out = h^-1 rhs (k, k) x (k, m) by Gaussian elimination with partial pivoting (as LAPACK's
 * gesv); h and rhs are overwritten.  0 where a pivot is exactly zero. */
static int lu_solve(int k, int m, double h[PAD][PAD], double rhs[PAD][PAD],
                    double out[PAD][PAD]) {
    for (int col = 0; col < k; col++) {
        int pivot = col;
        for (int i = col + 1; i < k; i++)
            if (fabs(h[i][col]) > fabs(h[pivot][col])) pivot = i;
        if (h[pivot][col] == 0.0) return 0;
        if (pivot != col) {
            for (int j = 0; j < k; j++) swap(&h[col][j], &h[pivot][j]);
            for (int j = 0; j < m; j++) swap(&rhs[col][j], &rhs[pivot][j]);
        }
        for (int i = col + 1; i < k; i++) {
            double f = h[i][col] / h[col][col];
            for (int j = col; j < k; j++) h[i][j] -= f * h[col][j];
            for (int j = 0; j < m; j++) rhs[i][j] -= f * rhs[col][j];
        }
    }
    for (int j = 0; j < m; j++)
        for (int i = k - 1; i >= 0; i--) {
            double acc = rhs[i][j];
            for (int t = i + 1; t < k; t++) acc -= h[i][t] * out[t][j];
            out[i][j] = acc / h[i][i];
        }
    return 1;
}

static void solve_bank_c(int64_t n, const double *info, const double *prior, const double *grad,
                const double *chi0, const flag *cst, double *step, double *chi2) {
    for (int64_t c = 0; c < n; c++) {
        double h[PAD][PAD], rhs[PAD][PAD], x[PAD][PAD];
        const double *ic = info + PAD * PAD * c, *gc = grad + PAD * c;
        for (int i = 0; i < PAD; i++) {
            for (int j = 0; j < PAD; j++) h[i][j] = ic[PAD * i + j];
            h[i][i] += prior[PAD * c + i];
            rhs[i][0] = gc[i];
        }
        if (!lu_solve(PAD, 1, h, rhs, x))
            for (int i = 0; i < PAD; i++) x[i][0] = NAN;
        double *sc = step + PAD * c;
        for (int i = 0; i < PAD; i++) sc[i] = cst[PAD * c + i] ? x[i][0] : 0.0;
        double value = chi0[c];
        for (int i = 0; i < PAD; i++) {
            value -= 2.0 * gc[i] * sc[i];
            for (int j = 0; j < PAD; j++) value += sc[i] * ic[PAD * i + j] * sc[j];
        }
        chi2[c] = value > 0.0 ? value : 0.0;  /* NaN stays NaN, as numpy's maximum */
        if (isnan(value)) chi2[c] = value;
    }
}

static int constant_variances_c(const double *info, const double *prior, double *out) {
    double h[PAD][PAD], eye[PAD][PAD], inverse[PAD][PAD];
    for (int i = 0; i < PAD; i++)
        for (int j = 0; j < PAD; j++) {
            h[i][j] = info[PAD * i + j] + (i == j ? prior[i] : 0.0);
            eye[i][j] = i == j ? 1.0 : 0.0;
        }
    if (!lu_solve(PAD, PAD, h, eye, inverse)) return 0;
    for (int i = 0; i < PAD; i++) out[i] = inverse[i][i] > 0.0 ? inverse[i][i] : 0.0;
    return 1;
}

static double relinearize_samples_c(const double *values, const flag *cst, const int64_t *slots,
                           int64_t p, int64_t l, const double *z, const double *w, double *q,
                           int64_t newton, double ridge, double *info, double *grad) {
    double x[PAD], r[3], d[3][PAD], inv[2][2], g[2], chi0 = 0.0;
    for (int s = 0; s < PAD; s++) x[s] = values[s];
    for (int s = 0; s < PAD * PAD; s++) info[s] = 0.0;
    for (int s = 0; s < PAD; s++) grad[s] = 0.0;
    for (int64_t i = 0; i < l; i++) {
        double *qi = q + 2 * i;
        for (int64_t it = 0; it <= newton; it++) {
            for (int j = 0; j < p; j++) x[slots[j]] = qi[j];
            whitened_sample(x, z + 3 * i, w + 9 * i, r, d);
            joint_block(d, slots, p, ridge, inv);
            joint_gradient(d, r, slots, p, g);
            if (it == newton) break;
            if (p >= 1) qi[0] += inv[0][0] * g[0] + inv[0][1] * g[1];
            if (p >= 2) qi[1] += inv[1][0] * g[0] + inv[1][1] * g[1];
        }
        for (int m = 0; m < 3; m++) chi0 += r[m] * r[m];
        chi0 -= inv[0][0] * g[0] * g[0] + 2.0 * inv[0][1] * g[0] * g[1] + inv[1][1] * g[1] * g[1];
        double wb[PAD][2];
        for (int s = 0; s < PAD; s++) {
            wb[s][0] = wb[s][1] = 0.0;
            for (int m = 0; m < 3; m++) {
                if (p >= 1) wb[s][0] += d[m][s] * d[m][slots[0]];
                if (p >= 2) wb[s][1] += d[m][s] * d[m][slots[1]];
            }
        }
        for (int s = 0; s < PAD; s++) {
            if (!cst[s]) continue;
            double v0 = wb[s][0] * inv[0][0] + wb[s][1] * inv[1][0];
            double v1 = wb[s][0] * inv[0][1] + wb[s][1] * inv[1][1];
            grad[s] += d[0][s] * r[0] + d[1][s] * r[1] + d[2][s] * r[2] - v0 * g[0] - v1 * g[1];
            for (int t = 0; t < PAD; t++)
                if (cst[t])
                    info[PAD * s + t] += d[0][s] * d[0][t] + d[1][s] * d[1][t]
                                         + d[2][s] * d[2][t] - v0 * wb[t][0] - v1 * wb[t][1];
        }
    }
    return chi0;
}

/* The inverse of the lower Cholesky factor of a 3 x 3 covariance (cov = L L^T, out = L^-1);
 * 0 where cov is not positive definite. */
static int whitening_c(const double *cov, double *out) {
    double l00 = cov[0];
    if (!(l00 > 0.0)) return 0;
    l00 = sqrt(l00);
    double l10 = cov[3] / l00, l20 = cov[6] / l00;
    double l11 = cov[4] - l10 * l10;
    if (!(l11 > 0.0)) return 0;
    l11 = sqrt(l11);
    double l21 = (cov[7] - l20 * l10) / l11;
    double l22 = cov[8] - l20 * l20 - l21 * l21;
    if (!(l22 > 0.0)) return 0;
    l22 = sqrt(l22);
    out[0] = 1.0 / l00;
    out[1] = out[2] = out[5] = 0.0;
    out[4] = 1.0 / l11;
    out[8] = 1.0 / l22;
    out[3] = -l10 * out[0] / l11;
    out[7] = -l21 * out[4] / l22;
    out[6] = -(l20 * out[0] + l21 * out[3]) / l22;
    return 1;
}

/* Whitened residuals r (l, 3), dz/d(constant) a (l, 3, 7) and dz/d(joint) jq (l, 3, 2) of one
 * padded chain at values and joints q (l, 2) over the samples z (l, 3), with the diagonal
 * whitening whiten (3,). */
static void chain_residuals(const double *values, const flag *k, const int64_t *slots,
                            int64_t p, int64_t l, const double *z, const double *whiten,
                            const double *q, double *r, double *a, double *jq) {
    double v[PAD], z_hat[3], d[3][PAD];
    for (int s = 0; s < PAD; s++) v[s] = values[s];
    for (int64_t i = 0; i < l; i++) {
        for (int j = 0; j < p; j++) v[slots[j]] = q[2 * i + j];
        evaluate(v, z_hat, d);
        const double *zi = z + 3 * i;
        double e[3] = {zi[0] - z_hat[0], zi[1] - z_hat[1], wrap(zi[2] - z_hat[2])};
        for (int m = 0; m < 3; m++) {
            r[3 * i + m] = e[m] * whiten[m];
            for (int s = 0; s < PAD; s++)
                a[(3 * i + m) * PAD + s] = k[s] ? d[m][s] * whiten[m] : 0.0;
            for (int j = 0; j < 2; j++)
                jq[(3 * i + m) * 2 + j] = j < p ? d[m][slots[j]] * whiten[m] : 0.0;
        }
    }
}

static double half_squares(const double *r, int64_t n) {
    double total = 0.0;
    for (int64_t i = 0; i < n; i++) total += r[i] * r[i];
    return 0.5 * total;
}

/* Levenberg-Marquardt on one padded chain (see fit_chains in kernels.py); values (7,) and q
 * (l, 2) are updated in place, the cost returned.  scratch holds FIT_SCRATCH l doubles. */
#define FIT_SCRATCH 86

typedef struct {
    int64_t max_iter;
    double ftol, initial_damping, max_damping, tiny;
} lm_settings;

static double fit_chain(const flag *k, const int64_t *slots, int64_t p, const flag *revolute,
                        int64_t l, const double *z, const double *whiten, double *values,
                        double *q, const lm_settings *lm, double *scratch) {
    double *r = scratch, *a = r + 3 * l, *jq = a + 21 * l;
    double *r_new = jq + 6 * l, *a_new = r_new + 3 * l, *jq_new = a_new + 21 * l;
    double *v_inv = jq_new + 6 * l, *w = v_inv + 4 * l, *gb = w + 14 * l;
    double *dv = gb + 2 * l, *dq = dv + 2 * l, *new_q = dq + 2 * l;
    chain_residuals(values, k, slots, p, l, z, whiten, q, r, a, jq);
    double cost = half_squares(r, 3 * l);
    double damping = lm->initial_damping, nu = 2.0;
    int active = isfinite(cost);
    for (int64_t it = 0; it < lm->max_iter && active; it++) {
        double u[PAD][PAD] = {{0}}, ga[PAD] = {0};
        double max_u = 0.0, max_v = 0.0;
        for (int64_t i = 0; i < l; i++) {
            double v2[2][2] = {{0}};
            for (int m = 0; m < 3; m++) {
                const double *am = a + (3 * i + m) * PAD, *jm = jq + (3 * i + m) * 2;
                double rm = r[3 * i + m];
                for (int s = 0; s < PAD; s++) {
                    ga[s] += am[s] * rm;
                    for (int t = 0; t < PAD; t++) u[s][t] += am[s] * am[t];
                }
                for (int x = 0; x < 2; x++)
                    for (int y = 0; y < 2; y++) v2[x][y] += jm[x] * jm[y];
            }
            for (int s = 0; s < PAD; s++)
                for (int x = 0; x < 2; x++) {
                    double acc = 0.0;
                    for (int m = 0; m < 3; m++)
                        acc += a[(3 * i + m) * PAD + s] * jq[(3 * i + m) * 2 + x];
                    w[(i * PAD + s) * 2 + x] = acc;
                }
            for (int x = 0; x < 2; x++) {
                double acc = 0.0;
                for (int m = 0; m < 3; m++) acc += jq[(3 * i + m) * 2 + x] * r[3 * i + m];
                gb[2 * i + x] = acc;
            }
            v_inv[4 * i] = v2[0][0];
            v_inv[4 * i + 1] = v2[0][1];
            v_inv[4 * i + 2] = v2[1][0];
            v_inv[4 * i + 3] = v2[1][1];
            if (v2[0][0] > max_v) max_v = v2[0][0];
            if (v2[1][1] > max_v) max_v = v2[1][1];
        }
        for (int s = 0; s < PAD; s++)
            if (u[s][s] > max_u) max_u = u[s][s];
        double floor = max_u > max_v ? max_u : max_v;
        floor = lm->tiny * (floor > 1.0 ? floor : 1.0);
        double du[PAD];
        for (int s = 0; s < PAD; s++) du[s] = damping * (u[s][s] > floor ? u[s][s] : floor);
        double sm[PAD][PAD], rhs[PAD][PAD], dx[PAD][PAD];
        for (int s = 0; s < PAD; s++) {
            for (int t = 0; t < PAD; t++) sm[s][t] = u[s][t];
            sm[s][s] += du[s] + (k[s] ? 0.0 : 1.0);
            rhs[s][0] = ga[s];
        }
        for (int64_t i = 0; i < l; i++) {
            double *vi = v_inv + 4 * i;
            double d0 = damping * (vi[0] > floor ? vi[0] : floor);
            double d1 = damping * (vi[3] > floor ? vi[3] : floor);
            dv[2 * i] = d0;
            dv[2 * i + 1] = d1;
            double m00 = vi[0] + d0 + (p >= 1 ? 0.0 : 1.0);
            double m11 = vi[3] + d1 + (p >= 2 ? 0.0 : 1.0);
            double m01 = vi[1], m10 = vi[2];
            double det = m00 * m11 - m01 * m10;
            vi[0] = m11 / det;
            vi[1] = -m01 / det;
            vi[2] = -m10 / det;
            vi[3] = m00 / det;
            const double *wi = w + i * PAD * 2, *gi = gb + 2 * i;
            for (int s = 0; s < PAD; s++) {
                double wv0 = wi[2 * s] * vi[0] + wi[2 * s + 1] * vi[2];
                double wv1 = wi[2 * s] * vi[1] + wi[2 * s + 1] * vi[3];
                for (int t = 0; t < PAD; t++) sm[s][t] -= wv0 * wi[2 * t] + wv1 * wi[2 * t + 1];
                rhs[s][0] -= wv0 * gi[0] + wv1 * gi[1];
            }
        }
        if (!lu_solve(PAD, 1, sm, rhs, dx))
            for (int s = 0; s < PAD; s++) dx[s][0] = NAN;
        double step[PAD], new_values[PAD];
        for (int s = 0; s < PAD; s++) {
            step[s] = k[s] ? dx[s][0] : 0.0;
            new_values[s] = values[s] + step[s];
        }
        double predicted = 0.0;
        for (int s = 0; s < PAD; s++) predicted += step[s] * (du[s] * step[s] + ga[s]);
        for (int64_t i = 0; i < l; i++) {
            const double *wi = w + i * PAD * 2, *vi = v_inv + 4 * i, *gi = gb + 2 * i;
            double rq0 = gi[0], rq1 = gi[1];
            for (int s = 0; s < PAD; s++) {
                rq0 -= wi[2 * s] * step[s];
                rq1 -= wi[2 * s + 1] * step[s];
            }
            double q0 = p >= 1 ? vi[0] * rq0 + vi[1] * rq1 : 0.0;
            double q1 = p >= 2 ? vi[2] * rq0 + vi[3] * rq1 : 0.0;
            dq[2 * i] = q0;
            dq[2 * i + 1] = q1;
            new_q[2 * i] = q[2 * i] + q0;
            new_q[2 * i + 1] = q[2 * i + 1] + q1;
            predicted += q0 * (dv[2 * i] * q0 + gi[0]) + q1 * (dv[2 * i + 1] * q1 + gi[1]);
        }
        predicted *= 0.5;
        chain_residuals(new_values, k, slots, p, l, z, whiten, new_q, r_new, a_new, jq_new);
        double cost_new = half_squares(r_new, 3 * l);
        double rho = predicted > 0.0 ? (cost - cost_new) / predicted : -1.0;
        int better = isfinite(cost_new) && cost_new < cost;
        int converged = better && (cost - cost_new <= lm->ftol * cost);
        if (better) {
            double f = 2.0 * rho - 1.0;
            f = 1.0 - f * f * f;
            damping *= f > 1.0 / 3.0 ? f : 1.0 / 3.0;
            nu = 2.0;
            for (int s = 0; s < PAD; s++) values[s] = new_values[s];
            for (int64_t i = 0; i < 2 * l; i++) q[i] = new_q[i];
            double *t;
            t = r; r = r_new; r_new = t;
            t = a; a = a_new; a_new = t;
            t = jq; jq = jq_new; jq_new = t;
            cost = cost_new;
        } else {
            damping *= nu;
            nu *= 2.0;
        }
        active = !converged && damping <= lm->max_damping;
    }
    for (int64_t i = 0; i < l; i++)
        for (int j = 0; j < p; j++)
            if (revolute[j]) q[2 * i + j] = wrap(q[2 * i + j]);
    return cost;
}

/* -- the Python interface: every array argument through the buffer protocol, checked for
 * C-contiguity and item size -------------------------------------------------------------- */

#define F64 ((Py_ssize_t)sizeof(double))
#define I64 ((Py_ssize_t)sizeof(int64_t))
#define B8 ((Py_ssize_t)sizeof(flag))

/* A buffer of float64 (itemsize F64, float_item), int64 (F64 bytes, not float_item) or bool
 * (B8) items. */
static int take(PyObject *obj, Py_buffer *view, Py_ssize_t itemsize, int float_item,
                int writable, const char *what) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) {
        PyErr_Format(PyExc_ValueError, "%s must be a C-contiguous%s array", what,
                     writable ? " writable" : "");
        return -1;
    }
    const char *format = view->format ? view->format : "B";
    if (*format == '<' || *format == '=' || *format == '@') format++;
    char kind = *format;
    int ok = view->itemsize == itemsize
             && (itemsize == F64 ? (kind == 'd' || kind == 'l' || kind == 'q')
                                 : (kind == '?' || kind == 'B' || kind == 'b'));
    if (ok && itemsize == F64) ok = (kind == 'd') == float_item;
    if (!ok) {
        PyErr_Format(PyExc_TypeError, "%s must be an array of %s", what,
                     itemsize != F64 ? "bool" : float_item ? "float64" : "int64");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

typedef struct {
    const char *what;
    Py_ssize_t itemsize;
    int float_item;
    int writable;
} spec;

/* Take nargs buffers by spec; on failure release those taken and return -1. */
static int take_all(PyObject *const *args, const spec *specs, int nargs, Py_buffer *views) {
    for (int i = 0; i < nargs; i++)
        if (take(args[i], &views[i], specs[i].itemsize, specs[i].float_item, specs[i].writable,
                 specs[i].what) < 0) {
            for (int j = 0; j < i; j++) PyBuffer_Release(&views[j]);
            return -1;
        }
    return 0;
}

static void release_all(Py_buffer *views, int nargs) {
    for (int i = 0; i < nargs; i++) PyBuffer_Release(&views[i]);
}

/* Whether each buffer holds the number of items given; a ValueError naming the first that does
 * not otherwise. */
static int sized(const Py_buffer *views, const spec *specs, const int64_t *items, int nargs) {
    for (int i = 0; i < nargs; i++)
        if (views[i].len != items[i] * specs[i].itemsize) {
            PyErr_Format(PyExc_ValueError, "%s has %zd items, expected %lld", specs[i].what,
                         views[i].len / specs[i].itemsize, (long long)items[i]);
            return -1;
        }
    return 0;
}

static int arity(Py_ssize_t nargs, Py_ssize_t want, const char *name) {
    if (nargs == want) return 0;
    PyErr_Format(PyExc_TypeError, "%s takes %zd arguments (%zd given)", name, want, nargs);
    return -1;
}

static PyObject *py_fold_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const spec specs[] = {
        {"lin", F64, 1, 0}, {"const", B8, 0, 0}, {"var_slot", I64, 0, 0}, {"p", I64, 0, 0},
        {"revolute", B8, 0, 0}, {"q_last", F64, 1, 0}, {"q_prev", F64, 1, 0}, {"z", F64, 1, 0},
        {"w", F64, 1, 0}};
    static const spec outs[] = {{"info", F64, 1, 1}, {"grad", F64, 1, 1}, {"chi0", F64, 1, 1},
                                {"q_out", F64, 1, 1}};
    if (arity(nargs, 14, "fold_sample") < 0) return NULL;
    double ridge = PyFloat_AsDouble(args[9]);
    if (ridge == -1.0 && PyErr_Occurred()) return NULL;
    Py_buffer in[9], out[4];
    if (take_all(args, specs, 9, in) < 0) return NULL;
    if (take_all(args + 10, outs, 4, out) < 0) { release_all(in, 9); return NULL; }
    int64_t n = (int64_t)(in[0].len / (PAD * F64));
    const int64_t in_items[] = {PAD * n, PAD * n, 2 * n, n, 2 * n, 2 * n, 2 * n, 3, 9};
    const int64_t out_items[] = {PAD * PAD * n, PAD * n, n, 2 * n};
    if (sized(in, specs, in_items, 9) < 0 || sized(out, outs, out_items, 4) < 0) {
        release_all(in, 9);
        release_all(out, 4);
        return NULL;
    }
    fold_sample_c(n, in[0].buf, in[1].buf, in[2].buf, in[3].buf, in[4].buf, in[5].buf,
                  in[6].buf, in[7].buf, in[8].buf, ridge, out[0].buf, out[1].buf, out[2].buf,
                  out[3].buf);
    release_all(in, 9);
    release_all(out, 4);
    Py_RETURN_NONE;
}

static PyObject *py_solve_bank(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const spec specs[] = {{"info", F64, 1, 0}, {"prior", F64, 1, 0}, {"grad", F64, 1, 0},
                                 {"chi0", F64, 1, 0}, {"const", B8, 0, 0}, {"step", F64, 1, 1},
                                 {"chi2", F64, 1, 1}};
    if (arity(nargs, 7, "solve_bank") < 0) return NULL;
    Py_buffer v[7];
    if (take_all(args, specs, 7, v) < 0) return NULL;
    int64_t n = (int64_t)(v[2].len / (PAD * F64));
    const int64_t items[] = {PAD * PAD * n, PAD * n, PAD * n, n, PAD * n, PAD * n, n};
    if (sized(v, specs, items, 7) < 0) {
        release_all(v, 7);
        return NULL;
    }
    solve_bank_c(n, v[0].buf, v[1].buf, v[2].buf, v[3].buf, v[4].buf, v[5].buf, v[6].buf);
    release_all(v, 7);
    Py_RETURN_NONE;
}

static PyObject *py_constant_variances(PyObject *self, PyObject *const *args,
                                       Py_ssize_t nargs) {
    static const spec specs[] = {{"info", F64, 1, 0}, {"prior", F64, 1, 0}, {"out", F64, 1, 1}};
    if (arity(nargs, 3, "constant_variances") < 0) return NULL;
    Py_buffer v[3];
    if (take_all(args, specs, 3, v) < 0) return NULL;
    const int64_t items[] = {PAD * PAD, PAD, PAD};
    if (sized(v, specs, items, 3) < 0) {
        release_all(v, 3);
        return NULL;
    }
    int ok = constant_variances_c(v[0].buf, v[1].buf, v[2].buf);
    release_all(v, 3);
    return PyBool_FromLong(ok);
}

static PyObject *py_relinearize_samples(PyObject *self, PyObject *const *args,
                                        Py_ssize_t nargs) {
    /* values, const, slots, p, z, w, q, newton, ridge, info, grad */
    static const spec ins[] = {{"values", F64, 1, 0}, {"const", B8, 0, 0},
                               {"slots", I64, 0, 0}};
    static const spec mid[] = {{"z", F64, 1, 0}, {"w", F64, 1, 0}, {"q", F64, 1, 1}};
    static const spec outs[] = {{"info", F64, 1, 1}, {"grad", F64, 1, 1}};
    if (arity(nargs, 11, "relinearize_samples") < 0) return NULL;
    long long p = PyLong_AsLongLong(args[3]);
    long long newton = PyLong_AsLongLong(args[7]);
    double ridge = PyFloat_AsDouble(args[8]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer a[3], b[3], c[2];
    if (take_all(args, ins, 3, a) < 0) return NULL;
    if (take_all(args + 4, mid, 3, b) < 0) { release_all(a, 3); return NULL; }
    if (take_all(args + 9, outs, 2, c) < 0) {
        release_all(a, 3);
        release_all(b, 3);
        return NULL;
    }
    int64_t l = (int64_t)(b[0].len / (3 * F64));
    const int64_t a_items[] = {PAD, PAD, 2}, b_items[] = {3 * l, 9 * l, 2 * l};
    const int64_t c_items[] = {PAD * PAD, PAD};
    if (p < 0 || p > 2 || newton < 0 || sized(a, ins, a_items, 3) < 0
        || sized(b, mid, b_items, 3) < 0 || sized(c, outs, c_items, 2) < 0) {
        if (!PyErr_Occurred())
            PyErr_SetString(PyExc_ValueError, "p must be 0, 1 or 2 and newton >= 0");
        release_all(a, 3);
        release_all(b, 3);
        release_all(c, 2);
        return NULL;
    }
    double chi0 = relinearize_samples_c(a[0].buf, a[1].buf, a[2].buf, p, l, b[0].buf,
                                        b[1].buf, b[2].buf, newton, ridge, c[0].buf, c[1].buf);
    release_all(a, 3);
    release_all(b, 3);
    release_all(c, 2);
    return PyFloat_FromDouble(chi0);
}

static PyObject *py_whitening(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    static const spec specs[] = {{"covariance", F64, 1, 0}, {"out", F64, 1, 1}};
    if (arity(nargs, 2, "whitening") < 0) return NULL;
    Py_buffer v[2];
    if (take_all(args, specs, 2, v) < 0) return NULL;
    const int64_t items[] = {9, 9};
    if (sized(v, specs, items, 2) < 0) {
        release_all(v, 2);
        return NULL;
    }
    int ok = whitening_c(v[0].buf, v[1].buf);
    release_all(v, 2);
    return PyBool_FromLong(ok);
}

static PyObject *py_fit_chains(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    /* const, var_slot, p, revolute, z, whiten, values, q, cost, max_iter, ftol,
     * initial_damping, max_damping, tiny */
    static const spec specs[] = {
        {"const", B8, 0, 0}, {"var_slot", I64, 0, 0}, {"p", I64, 0, 0}, {"revolute", B8, 0, 0},
        {"z", F64, 1, 0}, {"whiten", F64, 1, 0}, {"values", F64, 1, 1}, {"q", F64, 1, 1},
        {"cost", F64, 1, 1}};
    if (arity(nargs, 14, "fit_chains") < 0) return NULL;
    lm_settings lm = {PyLong_AsLongLong(args[9]), PyFloat_AsDouble(args[10]),
                      PyFloat_AsDouble(args[11]), PyFloat_AsDouble(args[12]),
                      PyFloat_AsDouble(args[13])};
    if (PyErr_Occurred()) return NULL;
    Py_buffer v[9];
    if (take_all(args, specs, 9, v) < 0) return NULL;
    int64_t b = (int64_t)(v[2].len / I64), l = (int64_t)(v[4].len / (3 * F64));
    const int64_t items[] = {PAD * b, 2 * b, b, 2 * b, 3 * l, 3, PAD * b, 2 * l * b, b};
    if (sized(v, specs, items, 9) < 0) {
        release_all(v, 9);
        return NULL;
    }
    const int64_t *p = v[2].buf;
    for (int64_t c = 0; c < b; c++)
        if (p[c] < 0 || p[c] > 2) {
            release_all(v, 9);
            PyErr_SetString(PyExc_ValueError, "p must be 0, 1 or 2");
            return NULL;
        }
    double *scratch = PyMem_Malloc((size_t)(FIT_SCRATCH * (l > 0 ? l : 1)) * sizeof(double));
    if (scratch == NULL) {
        release_all(v, 9);
        return PyErr_NoMemory();
    }
    const flag *k = v[0].buf, *revolute = v[3].buf;
    const int64_t *slots = v[1].buf;
    double *values = v[6].buf, *q = v[7].buf, *cost = v[8].buf;
    Py_BEGIN_ALLOW_THREADS
    for (int64_t c = 0; c < b; c++)
        cost[c] = fit_chain(k + PAD * c, slots + 2 * c, p[c], revolute + 2 * c, l, v[4].buf,
                            v[5].buf, values + PAD * c, q + 2 * l * c, &lm, scratch);
    Py_END_ALLOW_THREADS
    PyMem_Free(scratch);
    release_all(v, 9);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"fold_sample", (PyCFunction)(void (*)(void))py_fold_sample, METH_FASTCALL, NULL},
    {"solve_bank", (PyCFunction)(void (*)(void))py_solve_bank, METH_FASTCALL, NULL},
    {"constant_variances", (PyCFunction)(void (*)(void))py_constant_variances, METH_FASTCALL,
     NULL},
    {"relinearize_samples", (PyCFunction)(void (*)(void))py_relinearize_samples,
     METH_FASTCALL, NULL},
    {"fit_chains", (PyCFunction)(void (*)(void))py_fit_chains, METH_FASTCALL, NULL},
    {"whitening", (PyCFunction)(void (*)(void))py_whitening, METH_FASTCALL, NULL},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels",
                                    "The online identifier's compiled kernels (documented in "
                                    "kinexplore.identification.online.kernels).",
                                    -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
