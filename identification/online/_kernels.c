/* The filter bank's hot paths as compiled loops (see kernels.py, which loads this library and
 * documents each function).  Arrays are C-contiguous float64, bool (one byte) and int64; the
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

void fold_sample(int64_t n, const double *lin, const flag *cst, const int64_t *var_slot,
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
            for (int j = 0; j < k; j++) { double t = h[col][j]; h[col][j] = h[pivot][j]; h[pivot][j] = t; }
            for (int j = 0; j < m; j++) { double t = rhs[col][j]; rhs[col][j] = rhs[pivot][j]; rhs[pivot][j] = t; }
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

void solve_bank(int64_t n, const double *info, const double *prior, const double *grad,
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

int constant_variances(const double *info, const double *prior, double *out) {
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

double relinearize_samples(const double *values, const flag *cst, const int64_t *slots,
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

/* An importable module, so that the build and the package find this library; its functions
 * are called through ctypes (kinexplore.identification.online.kernels). */
static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels",
                                    "The online identifier's compiled kernels.", -1, NULL};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
