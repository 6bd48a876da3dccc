/* The compiled kernels of the sliding-mode blocks: one tick of the SAA, the PCA and the RRS, and the
 * kinematics of a robot's joint tree at one configuration.
 *
 * Each kernel reads float64 buffers (numpy arrays, C-contiguous) and writes its results into an output
 * buffer the caller owns; the constants of a block come packed in one ``params`` array
 * (sm_drake/kernels/__init__.py packs them and holds the numpy reference of each kernel). Built without
 * fast-math and with -ffp-contract=off (hatch_build.py): every operation rounds as written, in the order
 * the numpy reference writes it; only numpy's BLAS products and reductions may add in another order.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define MAX_H 4096 /* constraints per block */
#define MAX_ACTIVE 128 /* active constraints of the RRS, above which rrs hands the tick back */
#define MAX_N 32   /* task joints */
#define MAX_BODIES 64
#define MAX_FRAMES 32

/* ---------------------------------------------------------------- buffers */

typedef struct {
    Py_buffer view[32];
    int count;
} Buffers;

static void release(Buffers *b) {
    for (int i = 0; i < b->count; i++) PyBuffer_Release(&b->view[i]);
    b->count = 0;
}

/* A float64 C-contiguous buffer of at least ``size`` doubles; NULL with a ValueError otherwise. */
static double *doubles(Buffers *b, PyObject *obj, Py_ssize_t size, int writable, const char *what) {
    Py_buffer *view = &b->view[b->count];
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return NULL;
    b->count++;
    if (view->itemsize != 8 || !view->format || strcmp(view->format, "d") != 0) {
        PyErr_Format(PyExc_ValueError, "%s: need float64 values", what);
        return NULL;
    }
    if (view->len / 8 < size) {
        PyErr_Format(PyExc_ValueError, "%s: need %zd values, got %zd", what, size, view->len / 8);
        return NULL;
    }
    return (double *)view->buf;
}

static int count(double x, int limit, const char *what) {
    if (!(x >= 0 && x <= limit) || x != (double)(int)x) {
        PyErr_Format(PyExc_ValueError, "%s out of range", what);
        return -1;
    }
    return (int)x;
}

/* ---------------------------------------------------------------- shared laws */

/* max with numpy's NaN propagation */
static double nan_max(double m, double x) { return (x > m || isnan(x)) ? x : m; }

/* The smallest eigenvalue of a symmetric m x m matrix M (row-major; destroyed): the closed forms of
 * constraints.min_eigenvalue up to 2 x 2, cyclic Jacobi rotations above. */
static double min_eigenvalue(double *M, int m) {
    if (m == 1) return M[0];
    if (m == 2) {
        double a = M[0], b = M[1], d = M[3];
        return 0.5 * (a + d) - sqrt(0.25 * ((a - d) * (a - d)) + b * b);
    }
    for (int sweep = 0; sweep < 60; sweep++) {
        double off = 0.0, diag = 0.0;
        for (int i = 0; i < m; i++) {
            diag += M[i * m + i] * M[i * m + i];
            for (int j = i + 1; j < m; j++) off += M[i * m + j] * M[i * m + j];
        }
        if (off <= 1e-34 * diag || off == 0.0) break;
        for (int p = 0; p < m; p++) {
            for (int q = p + 1; q < m; q++) {
                double apq = M[p * m + q];
                if (apq == 0.0) continue;
                double theta = (M[q * m + q] - M[p * m + p]) / (2.0 * apq);
                double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < m; k++) {
                    double akp = M[k * m + p], akq = M[k * m + q];
                    M[k * m + p] = c * akp - s * akq;
                    M[k * m + q] = s * akp + c * akq;
                }
                for (int k = 0; k < m; k++) {
                    double apk = M[p * m + k], aqk = M[q * m + k];
                    M[p * m + k] = c * apk - s * aqk;
                    M[q * m + k] = s * apk + c * aqk;
                }
            }
        }
    }
    double least = M[0];
    for (int i = 1; i < m; i++) least = M[i * m + i] < least ? M[i * m + i] : least;
    return least;
}

/* constraints.SlidingBound */
static double sliding_bound(const double *D, int m, double eig_min) {
    if (eig_min <= 1e-12) return INFINITY;
    double total = 0.0;
    for (int i = 0; i < m; i++) total += D[i] > 0.0 ? D[i] : (isnan(D[i]) ? D[i] : 0.0);
    return total / eig_min;
}

/* constraints.SwitchingDirection: u = -A k / |k|, returns u+ = A / |k| (u = 0, 0 below the threshold) */
static double switching_direction(const double *k, int n, double amplitude, double *u) {
    double kk = 0.0;
    for (int i = 0; i < n; i++) kk += k[i] * k[i];
    double k_norm = sqrt(kk);
    if (k_norm <= 1e-6) {
        for (int i = 0; i < n; i++) u[i] = 0.0;
        return 0.0;
    }
    double scale = -amplitude / k_norm;
    for (int i = 0; i < n; i++) u[i] = scale * k[i];
    return amplitude / k_norm;
}

/* constraints.FollowBound, in place */
static double follow_bound(double *u, int n, double u_plus, double bound, double factor) {
    if (factor <= 0.0 || u_plus <= 0.0) return u_plus;
    double target = factor * bound < u_plus ? factor * bound : u_plus;
    double scale = target / u_plus;
    for (int i = 0; i < n; i++) u[i] = scale * u[i];
    return target;
}

/* ---------------------------------------------------------------- SAA */

/* saa(params, p_dot_d, qdot_d, f_prev, s): one tick of the speed auto-regulation.
 * params: [a, lambda_dot_d, groups, nv, then per group: kind (0: |p_dot_d| - bound, 1: |qdot_d,i| -
 * bound_i), its bounds (1 or nv)]. */
/* One SAA tick on checked buffers (groups and nv read from params); -1 with a ValueError on params too
 * short. */
static int saa_core(const double *params, Py_ssize_t params_size, const double *p, const double *qd,
                    const double *f_prev, double *s) {
    int groups = (int)params[2], nv = (int)params[3];
    double a = params[0], scale = params[1];
    const double *at = params + 4;
    for (int g = 0; g < groups; g++) {
        if (at + 1 > params + params_size) goto short_params;
        double sigma;
        if (at[0] == 0.0) {
            if (at + 2 > params + params_size) goto short_params;
            sigma = sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]) - at[1];
            at += 2;
        } else {
            if (at + 1 + nv > params + params_size || nv == 0) goto short_params;
            sigma = fabs(qd[0]) - at[1];
            for (int i = 1; i < nv; i++) sigma = nan_max(sigma, fabs(qd[i]) - at[1 + i]);
            at += 1 + nv;
        }
        double u = sigma >= 0.0 ? 0.0 : 1.0;
        double f = a * f_prev[g] + (1.0 - a) * u;
        s[3 * g] = u;
        s[3 * g + 1] = f;
        s[3 * g + 2] = sigma;
        scale *= f;
    }
    s[3 * groups] = scale;
    return 0;
short_params:
    PyErr_SetString(PyExc_ValueError, "saa params too short");
    return -1;
}

static PyObject *saa(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) return PyErr_Format(PyExc_TypeError, "saa takes 5 arguments");
    Buffers b = {.count = 0};
    double *params = doubles(&b, args[0], 4, 0, "saa params");
    if (!params) goto fail;
    int groups = count(params[2], MAX_H, "saa groups"), nv = count(params[3], MAX_H, "saa nv");
    if (groups < 0 || nv < 0) goto fail;
    double *p = doubles(&b, args[1], 3, 0, "p_dot_d"), *qd = doubles(&b, args[2], nv, 0, "qdot_d");
    double *f_prev = doubles(&b, args[3], groups, 0, "f_prev");
    double *s = doubles(&b, args[4], 3 * groups + 1, 1, "signals");
    if (!p || !qd || !f_prev || !s) goto fail;
    if (saa_core(params, b.view[0].len / 8, p, qd, f_prev, s) < 0) goto fail;
    release(&b);
    Py_RETURN_NONE;
fail:
    release(&b);
    return NULL;
}

/* ---------------------------------------------------------------- PCA */

/* The lower bound (22) over the active planes (their Hessians are zero). */
static double pca_bound(const double *normals, const double *K, const int *active, int m, double alpha,
                        const double *p_ref, const double *p_ref_dot, const double *p_ref_ddot,
                        const double *p_star, const double *p_star_dot) {
    double D[64], M[64 * 64];
    double r2 = sqrt(2.0) / alpha, a2 = alpha * alpha, x[3];
    for (int c = 0; c < 3; c++) x[c] = (p_ref[c] + r2 * p_ref_dot[c]) + p_ref_ddot[c] / a2;
    for (int i = 0; i < m; i++) {
        const double *n = normals + 3 * active[i];
        double gx = n[0] * x[0] + n[1] * x[1] + n[2] * x[2];
        double gp = n[0] * p_star[0] + n[1] * p_star[1] + n[2] * p_star[2];
        double gv = n[0] * p_star_dot[0] + n[1] * p_star_dot[1] + n[2] * p_star_dot[2];
        D[i] = ((gx + 0.0 / a2) - gp) - (r2 - 1.0 / (a2 * K[active[i]])) * gv;
    }
    for (int i = 0; i < m; i++)
        for (int j = 0; j < m; j++) {
            const double *u = normals + 3 * active[i], *v = normals + 3 * active[j];
            M[i * m + j] = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        }
    return sliding_bound(D, m, min_eigenvalue(M, m));
}

/* pca(params, x, p_ref, p_ref_dot, p_ref_ddot, s) -> 0, or 1 when a constraint is active and p_ref_dot,
 * p_ref_ddot were None (call again with them). params: [alpha, amplitude, bound_factor, period, h,
 * normals (h x 3), offsets (h), K (h), A6 (6 x 6), B6 (6 x 3)]. x: [f, f_dot, p*_{k-1}, p*dot_{k-1}]. */
/* One PCA tick on checked buffers; 1 (nothing more written) when a constraint is active and p_ref_dot
 * or p_ref_ddot is NULL. */
static int pca_core(const double *params, const double *x, const double *p_ref, const double *p_ref_dot,
                    const double *p_ref_ddot, double *s) {
    int h = (int)params[4];
    double alpha = params[0], amplitude = params[1], factor = params[2], period = params[3];
    const double *normals = params + 5, *offsets = normals + 3 * h, *K = offsets + h, *A6 = K + h,
                 *B6 = A6 + 36;
    const double *p_prev = x + 6, *pd_prev = x + 9;
    double *sigma = s + 15, *phi = sigma + h, *act = phi + h;
    int active[64], m = 0;
    double k[3] = {0.0, 0.0, 0.0}, u[3] = {0.0, 0.0, 0.0}, u_plus = 0.0, bound = 0.0;
    for (int i = 0; i < h; i++) {
        const double *n = normals + 3 * i;
        sigma[i] = (n[0] * p_prev[0] + n[1] * p_prev[1] + n[2] * p_prev[2]) - offsets[i];
        phi[i] = sigma[i] + K[i] * (n[0] * pd_prev[0] + n[1] * pd_prev[1] + n[2] * pd_prev[2]);
        if (phi[i] >= 0.0) {
            active[m++] = i;
            for (int c = 0; c < 3; c++) k[c] += n[c];
        }
        act[i] = phi[i] >= 0.0 ? 1.0 : 0.0;
    }
    if (m > 0) {
        if (!p_ref_dot || !p_ref_ddot) return 1;
        u_plus = switching_direction(k, 3, amplitude, u);
        if (factor != 0.0) {
            double seen =
                pca_bound(normals, K, active, m, alpha, p_ref, p_ref_dot, p_ref_ddot, p_prev, pd_prev);
            u_plus = follow_bound(u, 3, u_plus, seen, factor);
        }
    }
    double *filtered = s + 6;
    for (int r = 0; r < 6; r++) {
        double acc = 0.0;
        for (int c = 0; c < 6; c++) acc += A6[6 * r + c] * x[c];
        filtered[r] = acc;
    }
    if (m > 0)
        for (int r = 0; r < 6; r++) filtered[r] += (B6[3 * r] * u[0] + B6[3 * r + 1] * u[1]) + B6[3 * r + 2] * u[2];
    for (int c = 0; c < 3; c++) {
        s[c] = p_ref[c] + filtered[c];
        s[3 + c] = (s[c] - p_prev[c]) / period;
    }
    if (m > 0)
        bound = pca_bound(normals, K, active, m, alpha, p_ref, p_ref_dot, p_ref_ddot, s, s + 3);
    for (int c = 0; c < 3; c++) s[12 + c] = u[c];
    s[15 + 3 * h] = u_plus;
    s[16 + 3 * h] = bound;
    return 0;
}

static PyObject *pca(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6) return PyErr_Format(PyExc_TypeError, "pca takes 6 arguments");
    Buffers b = {.count = 0};
    double *params = doubles(&b, args[0], 5, 0, "pca params");
    if (!params) goto fail;
    int h = count(params[4], 64, "pca constraints");
    if (h < 0) goto fail;
    if (!doubles(&b, args[0], 5 + 5 * h + 54, 0, "pca params")) goto fail;
    double *x = doubles(&b, args[1], 12, 0, "pca state"), *p_ref = doubles(&b, args[2], 3, 0, "p_ref");
    double *s = doubles(&b, args[5], 15 + 3 * h + 2, 1, "signals");
    if (!x || !p_ref || !s) goto fail;
    double *p_ref_dot = NULL, *p_ref_ddot = NULL;
    if (args[3] != Py_None && args[4] != Py_None) {
        p_ref_dot = doubles(&b, args[3], 3, 0, "p_ref_dot");
        p_ref_ddot = doubles(&b, args[4], 3, 0, "p_ref_ddot");
        if (!p_ref_dot || !p_ref_ddot) goto fail;
    }
    int status = pca_core(params, x, p_ref, p_ref_dot, p_ref_ddot, s);
    release(&b);
    return PyLong_FromLong(status);
fail:
    release(&b);
    return NULL;
}

/* ---------------------------------------------------------------- RRS */

/* rrs(params, sample, state, p_dot_d, qdot, s) -> 0, or 1 with more than MAX_ACTIVE constraints active
 * (the numpy reference then takes the tick): one tick of the redundancy resolution at a sample.
 * params: [n, nv, h, k3, alpha, amplitude, bound_factor, a, measured, saturate, K (h), rate_factor (h),
 * task (n, velocity indices), qdot_max (nv)]. sample: [J+ (n x 3), N (n x n), sigma (h), gradient
 * (h x n), curvature (h), points (k3), sigma_min]. state: [g (n), qdot_d over the task joints (n)]. */
/* One RRS tick on checked buffers: 0, 1 when more than MAX_ACTIVE constraints are active (the numpy
 * reference takes the tick), -1 with a ValueError on a bad task index. */
static int rrs_core(const double *params, const double *sample, const double *state, const double *p_dot_d,
                    const double *qdot, double *s) {
    int n = (int)params[0], nv = (int)params[1], h = (int)params[2], k3 = (int)params[3];
    double alpha = params[4], amplitude = params[5], factor = params[6], a = params[7];
    int measured = params[8] != 0.0, saturate = params[9] != 0.0;
    const double *K = params + 10, *rate_factor = K + h, *task_d = rate_factor + h, *qdot_max = task_d + n;
    int task[MAX_N];
    for (int j = 0; j < n; j++) {
        task[j] = count(task_d[j], nv - 1, "rrs task index");
        if (task[j] < 0) return -1;
    }
    const double *J_pinv = sample, *N = J_pinv + 3 * n, *sigma = N + n * n, *gradient = sigma + h,
                 *curvature = gradient + h * n, *points = curvature + h, sigma_min = points[k3];
    const double *g_prev = state;
    double velocity[MAX_N];
    for (int j = 0; j < n; j++) velocity[j] = measured ? qdot[task[j]] : state[n + j];
    double *qdot_d = s, *sig = s + nv, *phi = sig + h, *act = phi + h, *u = act + h, *g = u + n;
    double sigma_dot[MAX_H], ksum[MAX_N] = {0.0}, Nk[MAX_N], base[MAX_N], u_plus = 0.0, bound = 0.0;
    int active[MAX_H], m = 0;
    for (int i = 0; i < h; i++) {
        const double *row = gradient + i * n;
        double acc = 0.0;
        for (int j = 0; j < n; j++) acc += row[j] * velocity[j];
        sigma_dot[i] = acc;
        phi[i] = sigma[i] + K[i] * acc;
        sig[i] = sigma[i];
        act[i] = phi[i] >= 0.0 ? 1.0 : 0.0;
        if (phi[i] >= 0.0) {
            active[m++] = i;
            for (int j = 0; j < n; j++) ksum[j] += row[j];
        }
    }
    for (int r = 0; r < n; r++) {
        double acc = 0.0;
        for (int c = 0; c < 3; c++) acc += J_pinv[3 * r + c] * p_dot_d[c];
        base[r] = acc;
    }
    for (int j = 0; j < n; j++) u[j] = 0.0;
    if (m > 0) {
        if (m > MAX_ACTIVE) return 1; /* the numpy reference takes this tick */
        for (int r = 0; r < n; r++) {
            double acc = 0.0;
            for (int c = 0; c < n; c++) acc += N[r * n + c] * ksum[c];
            Nk[r] = acc;
        }
        u_plus = switching_direction(Nk, n, amplitude, u);
        /* G N G^T, as (G N) G^T */
        static double GN[MAX_ACTIVE * MAX_N], M[MAX_ACTIVE * MAX_ACTIVE], D[MAX_ACTIVE];
        for (int i = 0; i < m; i++) {
            const double *row = gradient + active[i] * n;
            for (int c = 0; c < n; c++) {
                double acc = 0.0;
                for (int r = 0; r < n; r++) acc += row[r] * N[r * n + c];
                GN[i * n + c] = acc;
            }
        }
        for (int i = 0; i < m; i++)
            for (int j = 0; j < m; j++) {
                const double *row = gradient + active[j] * n;
                double acc = 0.0;
                for (int c = 0; c < n; c++) acc += GN[i * n + c] * row[c];
                M[i * m + j] = acc;
            }
        double eig_min = min_eigenvalue(M, m);
        for (int i = 0; i < m; i++) {
            int c = active[i];
            const double *row = gradient + c * n;
            double gb = 0.0;
            for (int j = 0; j < n; j++) gb += row[j] * base[j];
            D[i] = (rate_factor[c] * sigma_dot[c] + curvature[c] / alpha) + gb;
        }
        bound = sliding_bound(D, m, eig_min);
    }
    u_plus = follow_bound(u, n, u_plus, bound, factor);
    double ag[MAX_N];
    for (int j = 0; j < n; j++) ag[j] = a * g_prev[j];
    for (int r = 0; r < n; r++) {
        double acc = 0.0;
        for (int c = 0; c < n; c++) acc += N[r * n + c] * ag[c];
        g[r] = acc + (1.0 - a) * u[r];
    }
    for (int i = 0; i < nv; i++) qdot_d[i] = 0.0;
    for (int j = 0; j < n; j++) qdot_d[task[j]] = base[j] + g[j];
    double *tail = g + n;
    tail[0] = u_plus;
    tail[1] = bound;
    for (int i = 0; i < k3; i++) tail[2 + i] = points[i];
    tail[2 + k3] = sigma_min;
    double *sat = tail + 3 + k3, ratio = 1.0;
    if (saturate && nv > 0) {
        ratio = fabs(qdot_d[0]) / qdot_max[0];
        for (int i = 1; i < nv; i++) ratio = nan_max(ratio, fabs(qdot_d[i]) / qdot_max[i]);
    }
    for (int i = 0; i < nv; i++) sat[i] = ratio > 1.0 ? qdot_d[i] / ratio : qdot_d[i];
    return 0;
}

static PyObject *rrs(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6) return PyErr_Format(PyExc_TypeError, "rrs takes 6 arguments");
    Buffers b = {.count = 0};
    double *params = doubles(&b, args[0], 10, 0, "rrs params");
    if (!params) goto fail;
    int n = count(params[0], MAX_N, "rrs n"), nv = count(params[1], MAX_H, "rrs nv");
    int h = count(params[2], MAX_H, "rrs h"), k3 = count(params[3], 3 * MAX_FRAMES, "rrs k3");
    if (n < 0 || nv < 0 || h < 0 || k3 < 0) goto fail;
    if (!doubles(&b, args[0], 10 + 2 * h + n + nv, 0, "rrs params")) goto fail;
    double *sample = doubles(&b, args[1], 3 * n + n * n + h * (2 + n) + k3 + 1, 0, "rrs sample");
    double *state = doubles(&b, args[2], 2 * n, 0, "rrs state");
    double *p_dot_d = doubles(&b, args[3], 3, 0, "p_dot_d"), *qdot = doubles(&b, args[4], nv, 0, "qdot");
    double *s = doubles(&b, args[5], 2 * nv + 3 * h + 2 * n + 3 + k3, 1, "signals");
    if (!sample || !state || !p_dot_d || !qdot || !s) goto fail;
    int status = rrs_core(params, sample, state, p_dot_d, qdot, s);
    if (status < 0) goto fail;
    release(&b);
    return PyLong_FromLong(status);
fail:
    release(&b);
    return NULL;
}

/* ---------------------------------------------------------------- kinematics */

static void matmul3(const double *A, const double *B, double *C) { /* C = A B, 3 x 3 row-major */
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) C[3 * i + j] = (A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j]) + A[3 * i + 2] * B[6 + j];
}

static void matvec3(const double *A, const double *x, double *y) { /* y = A x */
    for (int i = 0; i < 3; i++) y[i] = (A[3 * i] * x[0] + A[3 * i + 1] * x[1]) + A[3 * i + 2] * x[2];
}

static void cross(const double *x, const double *y, double *z) {
    z[0] = x[1] * y[2] - x[2] * y[1];
    z[1] = x[2] * y[0] - x[0] * y[2];
    z[2] = x[0] * y[1] - x[1] * y[0];
}

#define BODY_PARAMS 35
#define FRAME_PARAMS 13

/* kinematics(params, q, v, out): positions, rotations, Jacobians over the task joints and bias
 * accelerations of frames fixed to a tree of revolute, prismatic and welded joints.
 * params: [bodies, frames, n, then per body (parents first): parent (-1: world), type (0 weld, 1
 * revolute, 2 prismatic), q index, v index, task column (-1: none), R_PF (9, row-major), p_PF (3),
 * axis in F (3), R_MC (9), p_MC (3), reserved (3); then per frame: body, R_BF (9), p_BF (3)].
 * out, per quantity for every frame: p_WF (3), R_WF (9), Jv (3 x n), Jw (3 x n), bias translational
 * acceleration (3), bias angular acceleration (3), the frame's velocity Jv v (3, summed over the task
 * joints in column order). */
/* The kinematics on checked buffers (bodies, frames, n read from params); -1 with a ValueError on a bad
 * tree. */
static int kinematics_core(const double *params, const double *q, Py_ssize_t nq, const double *v,
                           Py_ssize_t nvel, double *out) {
    int nb = (int)params[0], nf = (int)params[1], n = (int)params[2];
    double vt[MAX_N] = {0.0}; /* the task joints' velocities, by column */
    static double R_WB[MAX_BODIES][9], p_WB[MAX_BODIES][3], w[MAX_BODIES][3], o[MAX_BODIES][3];
    static double omega_P[MAX_BODIES][3], omega_B[MAX_BODIES][3], v_o[MAX_BODIES][3], qd[MAX_BODIES];
    static int parent[MAX_BODIES], type[MAX_BODIES], column[MAX_BODIES];
    const double *body = params + 3;
    for (int i = 0; i < nb; i++, body += BODY_PARAMS) {
        int P = (int)body[0];
        if (!(P >= -1 && P < i)) {
            PyErr_SetString(PyExc_ValueError, "kinematics: a body's parent must come before it");
            return -1;
        }
        parent[i] = P;
        type[i] = (int)body[1];
        int qi = (int)body[2], vi = (int)body[3];
        column[i] = (int)body[4];
        if (type[i] != 0 && (qi < 0 || qi >= nq || vi < 0 || vi >= nvel || column[i] >= n)) {
            PyErr_SetString(PyExc_ValueError, "kinematics: a joint's index is out of range");
            return -1;
        }
        if (type[i] != 0 && column[i] >= 0) vt[column[i]] = v[vi];
        static const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, zero[3] = {0, 0, 0};
        const double *R_WP = P < 0 ? I : R_WB[P], *p_WP = P < 0 ? zero : p_WB[P];
        const double *R_PF = body + 5, *p_PF = body + 14, *axis = body + 17, *R_MC = body + 20,
                     *p_MC = body + 29;
        double R_WF[9], R_FM[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, p_FM[3] = {0, 0, 0}, R_WM[9], p_WM[3], t[3];
        matmul3(R_WP, R_PF, R_WF);
        matvec3(R_WP, p_PF, t);
        for (int c = 0; c < 3; c++) o[i][c] = p_WP[c] + t[c];
        matvec3(R_WF, axis, w[i]);
        qd[i] = 0.0;
        if (type[i] == 1 || type[i] == 2) qd[i] = column[i] >= 0 ? v[vi] : 0.0;
        if (type[i] == 1) {
            double th = q[qi], c = cos(th), s = sin(th), C = 1.0 - c, x = axis[0], y = axis[1], z = axis[2];
            double R[9] = {c + x * x * C,     x * y * C - z * s, x * z * C + y * s,
                           y * x * C + z * s, c + y * y * C,     y * z * C - x * s,
                           z * x * C - y * s, z * y * C + x * s, c + z * z * C};
            memcpy(R_FM, R, sizeof R);
        } else if (type[i] == 2) {
            for (int c = 0; c < 3; c++) p_FM[c] = axis[c] * q[qi];
        }
        matmul3(R_WF, R_FM, R_WM);
        matvec3(R_WF, p_FM, t);
        for (int c = 0; c < 3; c++) p_WM[c] = o[i][c] + t[c];
        matmul3(R_WM, R_MC, R_WB[i]);
        matvec3(R_WM, p_MC, t);
        for (int c = 0; c < 3; c++) p_WB[i][c] = p_WM[c] + t[c];
        for (int c = 0; c < 3; c++) {
            omega_P[i][c] = P < 0 ? 0.0 : omega_B[P][c];
            omega_B[i][c] = omega_P[i][c] + (type[i] == 1 ? w[i][c] * qd[i] : 0.0);
        }
        /* the velocity of o_i, a point fixed to the parent */
        for (int c = 0; c < 3; c++) v_o[i][c] = 0.0;
        for (int j = P; j >= 0; j = parent[j]) {
            if (qd[j] == 0.0) continue;
            double col[3], r[3];
            if (type[j] == 1) {
                for (int c = 0; c < 3; c++) r[c] = o[i][c] - o[j][c];
                cross(w[j], r, col);
            } else {
                memcpy(col, w[j], sizeof col);
            }
            for (int c = 0; c < 3; c++) v_o[i][c] += col[c] * qd[j];
        }
    }
    double *P_out = out, *R_out = P_out + 3 * nf, *Jv_out = R_out + 9 * nf, *Jw_out = Jv_out + 3 * n * nf,
           *a_out = Jw_out + 3 * n * nf, *al_out = a_out + 3 * nf, *v_out = al_out + 3 * nf;
    memset(Jv_out, 0, sizeof(double) * 6 * n * nf);
    const double *frame = params + 3 + nb * BODY_PARAMS;
    for (int f = 0; f < nf; f++, frame += FRAME_PARAMS) {
        int B = (int)frame[0];
        if (!(B >= 0 && B < nb)) {
            PyErr_SetString(PyExc_ValueError, "kinematics: a frame's body is out of range");
            return -1;
        }
        double *p = P_out + 3 * f, *R = R_out + 9 * f, *Jv = Jv_out + 3 * n * f, *Jw = Jw_out + 3 * n * f;
        double *acc = a_out + 3 * f, *alpha = al_out + 3 * f, t[3], vp[3] = {0, 0, 0};
        matmul3(R_WB[B], frame + 1, R);
        matvec3(R_WB[B], frame + 10, t);
        for (int c = 0; c < 3; c++) p[c] = p_WB[B][c] + t[c];
        /* columns, and the point's velocity */
        for (int j = B; j >= 0; j = parent[j]) {
            if (type[j] == 0) continue;
            double col[3], r[3];
            if (type[j] == 1) {
                for (int c = 0; c < 3; c++) r[c] = p[c] - o[j][c];
                cross(w[j], r, col);
            } else {
                memcpy(col, w[j], sizeof col);
            }
            int k = column[j];
            if (k >= 0)
                for (int c = 0; c < 3; c++) {
                    Jv[c * n + k] = col[c];
                    Jw[c * n + k] = type[j] == 1 ? w[j][c] : 0.0;
                }
            for (int c = 0; c < 3; c++) vp[c] += col[c] * qd[j];
        }
        /* bias accelerations: the sum over joints of qd_j d/dt(column_j) */
        for (int c = 0; c < 3; c++) acc[c] = alpha[c] = 0.0;
        for (int j = B; j >= 0; j = parent[j]) {
            if (type[j] == 0 || qd[j] == 0.0) continue;
            double w_dot[3], r[3], x1[3], x2[3], dv[3];
            cross(omega_P[j], w[j], w_dot);
            if (type[j] == 1) {
                for (int c = 0; c < 3; c++) {
                    r[c] = p[c] - o[j][c];
                    dv[c] = vp[c] - v_o[j][c];
                }
                cross(w_dot, r, x1);
                cross(w[j], dv, x2);
                for (int c = 0; c < 3; c++) {
                    acc[c] += (x1[c] + x2[c]) * qd[j];
                    alpha[c] += w_dot[c] * qd[j];
                }
            } else {
                for (int c = 0; c < 3; c++) acc[c] += w_dot[c] * qd[j];
            }
        }
        /* the frame's velocity Jv v over the task joints, column by column */
        for (int c = 0; c < 3; c++) {
            double x = 0.0;
            for (int k = 0; k < n; k++) x += Jv[c * n + k] * vt[k];
            v_out[3 * f + c] = x;
        }
    }
    return 0;
}

static PyObject *kinematics(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 4) return PyErr_Format(PyExc_TypeError, "kinematics takes 4 arguments");
    Buffers b = {.count = 0};
    double *params = doubles(&b, args[0], 3, 0, "kinematics params");
    if (!params) goto fail;
    int nb = count(params[0], MAX_BODIES, "bodies"), nf = count(params[1], MAX_FRAMES, "frames");
    int n = count(params[2], MAX_N, "task joints");
    if (nb < 0 || nf < 0 || n < 0) goto fail;
    if (!doubles(&b, args[0], 3 + nb * BODY_PARAMS + nf * FRAME_PARAMS, 0, "kinematics params")) goto fail;
    Py_ssize_t nq = PyObject_Length(args[1]), nvel = PyObject_Length(args[2]);
    if (nq < 0 || nvel < 0) goto fail;
    double *q = doubles(&b, args[1], nq, 0, "q"), *v = doubles(&b, args[2], nvel, 0, "v");
    double *out = doubles(&b, args[3], nf * (21 + 6 * n), 1, "kinematics out");
    if (!q || !v || !out) goto fail;
    if (kinematics_core(params, q, nq, v, nvel, out) < 0) goto fail;
    release(&b);
    Py_RETURN_NONE;
fail:
    release(&b);
    return NULL;
}


/* ---------------------------------------------------------------- RRS at a new sample */

/* Eigen-decomposition of a symmetric 3 x 3 matrix A (destroyed) by cyclic Jacobi: eigenvalues on A's
 * diagonal, eigenvectors in the columns of V. */
static void jacobi3(double *A, double *V) {
    static const double I[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    memcpy(V, I, sizeof I);
    for (int sweep = 0; sweep < 50; sweep++) {
        double off = A[1] * A[1] + A[2] * A[2] + A[5] * A[5];
        double diag = A[0] * A[0] + A[4] * A[4] + A[8] * A[8];
        if (off == 0.0 || off <= 1e-36 * diag) break;
        for (int p = 0; p < 2; p++)
            for (int q = p + 1; q < 3; q++) {
                double apq = A[3 * p + q];
                if (apq == 0.0) continue;
                double theta = (A[3 * q + q] - A[3 * p + p]) / (2.0 * apq);
                double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < 3; k++) {
                    double akp = A[3 * k + p], akq = A[3 * k + q];
                    A[3 * k + p] = c * akp - s * akq;
                    A[3 * k + q] = s * akp + c * akq;
                }
                for (int k = 0; k < 3; k++) {
                    double apk = A[3 * p + k], aqk = A[3 * q + k];
                    A[3 * p + k] = c * apk - s * aqk;
                    A[3 * q + k] = s * apk + c * aqk;
                }
                for (int k = 0; k < 3; k++) {
                    double vkp = V[3 * k + p], vkq = V[3 * k + q];
                    V[3 * k + p] = c * vkp - s * vkq;
                    V[3 * k + q] = s * vkp + c * vkq;
                }
            }
    }
}

/* rrs_sample(params, kinematics_out, q, v, sample) -> 0, or 1 where J is rank-deficient (the numpy
 * reference then computes the sample). What the RRS derives from a new sensor sample: J+ damped near
 * singular configurations and the projector N (from J J^T = U S^2 U^T: J+ = J^T U (S^2 + l^2)^-1 U^T,
 * N = I - J^T U S^-2 U^T J), and every constraint's sigma, gradient and qdot^T H qdot, written as the
 * rrs kernel's sample. params: [n, k, h, groups, threshold, max_damping, task q indices (n), task v
 * indices (n), then per group: 0 (planes): planes, points, normals (3 each), offsets, point indices;
 * 1 (joint ranges): q_mid (n), half ranges (n); 2 (tool cone): beta_max, canvas normal (3), tool axis in
 * the tool frame (3)]. */
/* What the RRS derives from a new sample, on checked buffers: 0, 1 where J is rank-deficient (the
 * constraints written, J+, N, the points and sigma_min not), -1 with a ValueError when params do not
 * match. */
static int rrs_sample_core(const double *params, Py_ssize_t params_size, const double *kin, const double *q,
                           Py_ssize_t nq, const double *v, Py_ssize_t nv, double *out) {
    int n = (int)params[0], k = (int)params[1], h = (int)params[2], groups = (int)params[3];
    if (params_size < 6 + 2 * n) goto short_params;
    int nf = k + 2;
    double threshold = params[4], max_damping = params[5];
    double qt[MAX_N], vt[MAX_N];
    for (int j = 0; j < n; j++) {
        int qi = (int)params[6 + j], vi = (int)params[6 + n + j];
        if (qi < 0 || qi >= nq || vi < 0 || vi >= nv) goto short_params;
        qt[j] = q[qi];
        vt[j] = v[vi];
    }
    const double *P = kin, *R = P + 3 * nf, *Jv = R + 9 * nf, *Jw = Jv + 3 * n * nf, *acc = Jw + 3 * n * nf,
                 *alpha_tool = acc + 3 * nf + 3;
    const double *J = Jv; /* the tcp's, 3 x n */
    double *J_pinv = out, *N = J_pinv + 3 * n, *sigma = N + n * n, *gradient = sigma + h,
           *curvature = gradient + h * n, *points = curvature + h;
    /* the constraints */
    const double *at = params + 6 + 2 * n, *end = params + params_size;
    int row = 0;
    for (int g = 0; g < groups; g++) {
        if (at >= end) goto short_params;
        int kind = (int)at[0];
        if (kind == 0) {
            if (at + 3 > end) goto short_params;
            int planes = (int)at[1], m = (int)at[2];
            const double *normals = at + 3, *offsets = normals + 3 * planes, *index = offsets + planes;
            if (planes < 0 || m < 0 || index + m > end || row + planes * m > h) goto short_params;
            for (int j = 0; j < planes; j++)
                for (int i = 0; i < m; i++, row++) {
                    int pi = (int)index[i];
                    if (pi < 0 || pi >= k) goto short_params;
                    const double *nj = normals + 3 * j, *p = P + 3 * (2 + pi), *Jp = Jv + 3 * n * (2 + pi),
                                 *ap = acc + 3 * (2 + pi);
                    sigma[row] = (nj[0] * p[0] + nj[1] * p[1] + nj[2] * p[2]) - offsets[j];
                    for (int c = 0; c < n; c++)
                        gradient[row * n + c] = (nj[0] * Jp[c] + nj[1] * Jp[n + c]) + nj[2] * Jp[2 * n + c];
                    curvature[row] = (nj[0] * ap[0] + nj[1] * ap[1]) + nj[2] * ap[2];
                }
            at = index + m;
        } else if (kind == 1) {
            const double *q_mid = at + 1, *half = q_mid + n;
            if (half + n > end || row + n > h) goto short_params;
            for (int i = 0; i < n; i++, row++) {
                double x = (qt[i] - q_mid[i]) / half[i];
                sigma[row] = fabs(x) - 1.0;
                double sign = x > 0 ? 1.0 : (x < 0 ? -1.0 : (isnan(x) ? x : 0.0));
                for (int c = 0; c < n; c++) gradient[row * n + c] = c == i ? sign / half[i] : 0.0;
                curvature[row] = 0.0;
            }
            at = half + n;
        } else if (kind == 2) {
            if (at + 8 > end || row + 1 > h) goto short_params;
            double beta_max = at[1];
            const double *nW = at + 2, *axis = at + 5, *Rt = R + 9, *Jt = Jw + 3 * n;
            double a[3], w[3], omega[3] = {0, 0, 0};
            matvec3(Rt, axis, a);
            cross(a, nW, w); /* a x n */
            double sw = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
            double c = (a[0] * nW[0] + a[1] * nW[1]) + a[2] * nW[2];
            sigma[row] = atan2(sw, c) - beta_max;
            for (int j = 0; j < n; j++)
                gradient[row * n + j] =
                    sw < 1e-12 ? 0.0 : -(((w[0] / sw) * Jt[j] + (w[1] / sw) * Jt[n + j]) + (w[2] / sw) * Jt[2 * n + j]);
            double s = sqrt(1.0 - c * c > 0.0 ? 1.0 - c * c : 0.0);
            if (s < 1e-12) {
                curvature[row] = 0.0;
            } else {
                for (int i = 0; i < 3; i++)
                    for (int j = 0; j < n; j++) omega[i] += Jt[i * n + j] * vt[j];
                double a_dot[3], x1[3], x2[3];
                cross(omega, a, a_dot);
                cross(alpha_tool, a, x1);
                cross(omega, a_dot, x2);
                double c_dot = (nW[0] * a_dot[0] + nW[1] * a_dot[1]) + nW[2] * a_dot[2];
                double c_ddot = (nW[0] * (x1[0] + x2[0]) + nW[1] * (x1[1] + x2[1])) + nW[2] * (x1[2] + x2[2]);
                curvature[row] = -c_ddot / s - c * (c_dot * c_dot) / (s * s * s);
            }
            row++;
            at += 8;
        } else {
            goto short_params;
        }
    }
    if (row != h) goto short_params;
    /* J+ and N */
    double A[9], U[9];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double x = 0.0;
            for (int c = 0; c < n; c++) x += J[i * n + c] * J[j * n + c];
            A[3 * i + j] = x;
        }
    jacobi3(A, U);
    double lambda[3] = {A[0], A[4], A[8]}, lambda_max = lambda[0], lambda_min = lambda[0];
    for (int i = 1; i < 3; i++) {
        lambda_max = lambda[i] > lambda_max ? lambda[i] : lambda_max;
        lambda_min = lambda[i] < lambda_min ? lambda[i] : lambda_min;
    }
    if (!(lambda_min > 1e-20 * lambda_max && lambda_max > 0) || n < 3) return 1;
    double sigma_min = sqrt(lambda_min);
    double damping2 = sigma_min >= threshold
                          ? 0.0
                          : (1.0 - (sigma_min / threshold) * (sigma_min / threshold)) * (max_damping * max_damping);
    double JtU[MAX_N * 3]; /* J^T U, n x 3 */
    for (int r = 0; r < n; r++)
        for (int c = 0; c < 3; c++) {
            double x = 0.0;
            for (int i = 0; i < 3; i++) x += J[i * n + r] * U[3 * i + c];
            JtU[3 * r + c] = x;
        }
    for (int r = 0; r < n; r++)
        for (int c = 0; c < 3; c++) {
            double x = 0.0;
            for (int i = 0; i < 3; i++) x += JtU[3 * r + i] * U[3 * c + i] / (lambda[i] + damping2);
            J_pinv[3 * r + c] = x;
        }
    for (int r = 0; r < n; r++)
        for (int c = 0; c < n; c++) {
            double x = 0.0;
            for (int i = 0; i < 3; i++) x += JtU[3 * r + i] * JtU[3 * c + i] / lambda[i];
            N[r * n + c] = (r == c ? 1.0 : 0.0) - x;
        }
    for (int i = 0; i < 3 * k; i++) points[i] = P[6 + i];
    points[3 * k] = sigma_min;
    return 0;
short_params:
    PyErr_SetString(PyExc_ValueError, "rrs_sample params do not match its buffers");
    return -1;
}

static PyObject *rrs_sample(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 5) return PyErr_Format(PyExc_TypeError, "rrs_sample takes 5 arguments");
    Buffers b = {.count = 0};
    double *params = doubles(&b, args[0], 6, 0, "rrs_sample params");
    if (!params) goto fail;
    int n = count(params[0], MAX_N, "rrs_sample n"), k = count(params[1], MAX_FRAMES - 2, "points");
    int h = count(params[2], MAX_H, "rrs_sample h"), groups = count(params[3], MAX_H, "groups");
    if (n < 0 || k < 0 || h < 0 || groups < 0) goto fail;
    int nf = k + 2;
    double *kin = doubles(&b, args[1], nf * (21 + 6 * n), 0, "kinematics out");
    Py_ssize_t nq = PyObject_Length(args[2]), nv = PyObject_Length(args[3]);
    if (nq < 0 || nv < 0) goto fail;
    double *q = doubles(&b, args[2], nq, 0, "q"), *v = doubles(&b, args[3], nv, 0, "v");
    double *out = doubles(&b, args[4], 3 * n + n * n + h * (2 + n) + 3 * k + 1, 1, "rrs sample");
    if (!kin || !q || !v || !out) goto fail;
    int status = rrs_sample_core(params, b.view[0].len / 8, kin, q, nq, v, nv, out);
    if (status < 0) goto fail;
    release(&b);
    return PyLong_FromLong(status);
fail:
    release(&b);
    return NULL;
}


/* ---------------------------------------------------------------- the Main Loop, offline */

/* sm_drake.paths.FlowerPath.evaluate: f = [centre (3), radius, frequency, phase]; the same operations in
 * the same order. */
static void flower(const double *f, double lam, double *v, double *dv, double *ddv) {
    double x = f[0], y = f[1], z = f[2], r = f[3], k = f[4], phase = f[5];
    double angle = lam - phase, c = cos(angle), s = sin(angle), sk = sin(k * lam), ck = cos(k * lam);
    double a = (k * k + 1) * sk, b = (2 * k) * ck;
    v[0] = x;
    v[1] = y + (r * sk) * c;
    v[2] = z + (r * sk) * s;
    dv[0] = 0.0;
    dv[1] = r * ((k * ck) * c - sk * s);
    dv[2] = r * ((k * ck) * s + sk * c);
    ddv[0] = 0.0;
    ddv[1] = r * ((-a) * c - b * s);
    ddv[2] = r * ((-a) * s + b * c);
}

/* A path's v, v', v'' at lam from its Python evaluate(lam) (three 3-vectors); -1 with its error. */
static int path_call(PyObject *evaluate, double lam, double *v, double *dv, double *ddv) {
    PyObject *arg = PyFloat_FromDouble(lam);
    if (!arg) return -1;
    PyObject *result = PyObject_CallOneArg(evaluate, arg);
    Py_DECREF(arg);
    if (!result) return -1;
    int status = -1;
    if (!PyTuple_Check(result) || PyTuple_GET_SIZE(result) != 3) {
        PyErr_SetString(PyExc_TypeError, "a path's evaluate(lambda) must return (v, dv, ddv)");
    } else {
        Buffers b = {.count = 0};
        double *out[3] = {v, dv, ddv};
        status = 0;
        for (int i = 0; i < 3 && status == 0; i++) {
            double *x = doubles(&b, PyTuple_GET_ITEM(result, i), 3, 0, "a path's value");
            if (!x) status = -1;
            else memcpy(out[i], x, 3 * sizeof(double));
        }
        release(&b);
    }
    Py_DECREF(result);
    return status;
}

#define LAYOUT_HEAD 30

/* main_loop(layout, kinematics, sample, saa, pca, rrs, states, rows, k0, count, path) -> (done, reason):
 * ticks k0, k0 + 1, ... of the offline scheme (sm_drake.run.main_loop: the integrator robot, its exact
 * sensors, the path source, PCA, kinematic controller, RRS, SAA and spray gun, each block's CalcSignals
 * then its NextState, in that order), the rows of tick k0 + i written at row i. Stops after ``count``
 * ticks (reason 0), at the tick lambda reaches its end (1), before a tick past duration_max (2), or before
 * a tick the numpy reference must take (3: the RRS's sample or tick handed back).
 * layout: [T, duration_max, lambda_end, nq, nv, n, groups, h_pca, h_rrs, k, sensor ticks, controller ticks,
 * robot ticks, extrapolated, K_p (3), saturate p_dot_d, p_dot_max, gun threshold, gun p_dot_max,
 * proportional flow, lambda_dot_d, path kind (0 flower, 1 path), flower (6), task velocity indices (n)].
 * kinematics, sample, saa, pca, rrs: the kernels' params. states: (path source, SAA, PCA, RRS, spray gun,
 * sensors, robot, kinematics out, RRS sample, memo key (q, qdot of the sample, then 1 if valid)).
 * rows: (t, path source, SAA, PCA, kinematic controller, RRS, robot's qdot_d, sensors, spray gun, robot
 * state). path: the path's evaluate (kind 1) or None. */
static PyObject *main_loop(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 11) return PyErr_Format(PyExc_TypeError, "main_loop takes 11 arguments");
    if (!PyTuple_Check(args[6]) || PyTuple_GET_SIZE(args[6]) != 10 || !PyTuple_Check(args[7]) ||
        PyTuple_GET_SIZE(args[7]) != 10)
        return PyErr_Format(PyExc_TypeError, "main_loop: states and rows are tuples of 10 arrays");
    long long k0 = PyLong_AsLongLong(args[8]);
    Py_ssize_t count_ = PyLong_AsSsize_t(args[9]);
    if (PyErr_Occurred()) return NULL;
    Buffers b = {.count = 0};
    double *L = doubles(&b, args[0], LAYOUT_HEAD, 0, "main_loop layout");
    if (!L) goto fail;
    int nq = count(L[3], MAX_H, "nq"), nv = count(L[4], MAX_H, "nv"), n = count(L[5], MAX_N, "n");
    int groups = count(L[6], 8, "groups"), hp = count(L[7], 64, "h_pca"), hr = count(L[8], MAX_H, "h_rrs");
    int kp = count(L[9], MAX_FRAMES - 2, "points");
    if (nq < 0 || nv < 0 || n < 0 || groups < 0 || hp < 0 || hr < 0 || kp < 0) goto fail;
    if (nq != nv || count_ < 0 || k0 < 0) {
        PyErr_SetString(PyExc_ValueError, "main_loop: the robot needs nq == nv; k0, count >= 0");
        goto fail;
    }
    if (!doubles(&b, args[0], LAYOUT_HEAD + n, 0, "main_loop layout")) goto fail;
    int N = nq + nv, nf = kp + 2, kin_size = nf * (21 + 6 * n);
    int sample_size = 3 * n + n * n + hr * (2 + n) + 3 * kp + 1;
    int S_pca = 17 + 3 * hp, S_rrs = 2 * nv + 3 * hr + 2 * n + 3 + 3 * kp, S_saa = 3 * groups + 1;
    double *kin_params = doubles(&b, args[1], 3, 0, "kinematics params");
    double *sample_params = doubles(&b, args[2], 6, 0, "rrs_sample params");
    double *saa_params = doubles(&b, args[3], 4, 0, "saa params");
    double *pca_params = doubles(&b, args[4], 5, 0, "pca params");
    double *rrs_params = doubles(&b, args[5], 10, 0, "rrs params");
    if (!kin_params || !sample_params || !saa_params || !pca_params || !rrs_params) goto fail;
    Py_ssize_t sample_params_size = b.view[2].len / 8, saa_size = b.view[3].len / 8;
    int nb = count(kin_params[0], MAX_BODIES, "bodies");
    if (nb < 0) goto fail;
    if (kin_params[1] != nf || kin_params[2] != n || sample_params[0] != n || sample_params[1] != kp ||
        sample_params[2] != hr || saa_params[2] != groups || saa_params[3] != nv || pca_params[4] != hp ||
        rrs_params[0] != n || rrs_params[1] != nv || rrs_params[2] != hr || rrs_params[3] != 3 * kp) {
        PyErr_SetString(PyExc_ValueError, "main_loop: the kernels' params do not match the layout");
        goto fail;
    }
    if (!doubles(&b, args[1], 3 + nb * BODY_PARAMS + nf * FRAME_PARAMS, 0, "kinematics params") ||
        !doubles(&b, args[4], 5 + 5 * hp + 54, 0, "pca params") ||
        !doubles(&b, args[5], 10 + 2 * hr + n + nv, 0, "rrs params"))
        goto fail;
    PyObject *const *st = &PyTuple_GET_ITEM(args[6], 0), *const *rw = &PyTuple_GET_ITEM(args[7], 0);
    double *x_ps = doubles(&b, st[0], 2, 1, "path source state"), *x_saa = doubles(&b, st[1], groups, 1, "SAA state");
    double *x_pca = doubles(&b, st[2], 12, 1, "PCA state"), *x_rrs = doubles(&b, st[3], 2 * n, 1, "RRS state");
    double *x_gun = doubles(&b, st[4], 2, 1, "gun state"), *x_sh = doubles(&b, st[5], 1 + 2 * N, 1, "sensors state");
    double *x_kr = doubles(&b, st[6], 2 * nv + 1, 1, "robot state");
    double *kin = doubles(&b, st[7], kin_size, 1, "kinematics out");
    double *sample = doubles(&b, st[8], sample_size, 1, "RRS sample");
    double *key = doubles(&b, st[9], N + 1, 1, "memo key");
    if (!x_ps || !x_saa || !x_pca || !x_rrs || !x_gun || !x_sh || !x_kr || !kin || !sample || !key) goto fail;
    Py_ssize_t m = count_;
    double *t_rows = doubles(&b, rw[0], m, 1, "t rows"), *ps_rows = doubles(&b, rw[1], m * 12, 1, "path rows");
    double *saa_rows = doubles(&b, rw[2], m * S_saa, 1, "SAA rows");
    double *pca_rows = doubles(&b, rw[3], m * S_pca, 1, "PCA rows");
    double *kc_rows = doubles(&b, rw[4], m * 15, 1, "controller rows");
    double *rrs_rows = doubles(&b, rw[5], m * S_rrs, 1, "RRS rows");
    double *kr_rows = doubles(&b, rw[6], m * nv, 1, "robot command rows");
    double *sh_rows = doubles(&b, rw[7], m * N, 1, "sensor rows");
    double *gun_rows = doubles(&b, rw[8], m * 4, 1, "gun rows");
    double *robot_rows = doubles(&b, rw[9], m * N, 1, "robot rows");
    if (!t_rows || !ps_rows || !saa_rows || !pca_rows || !kc_rows || !rrs_rows || !kr_rows || !sh_rows ||
        !gun_rows || !robot_rows)
        goto fail;
    int columns[MAX_N];
    for (int j = 0; j < n; j++) {
        columns[j] = count(L[LAYOUT_HEAD + j], nv - 1, "task velocity index");
        if (columns[j] < 0) goto fail;
    }
    double T = L[0], end = L[1], lambda_end = L[2];
    int sensor_ticks = (int)L[10], kc_ticks = (int)L[11], robot_ticks = (int)L[12], extrapolated = L[13] != 0.0;
    if (sensor_ticks < 1 || kc_ticks < 1 || robot_ticks < 1) {
        PyErr_SetString(PyExc_ValueError, "main_loop: ticks per sample must be >= 1");
        goto fail;
    }
    const double *Kp = L + 14, *fl = L + 24;
    int saturate = L[17] != 0.0, proportional = L[21] != 0.0, path_kind = (int)L[23];
    double p_dot_max = L[18], gun_threshold = L[19], gun_p_dot_max = L[20], lambda_dot_d = L[22];
    PyObject *path = args[10];
    if (path_kind != 0 && !PyCallable_Check(path)) {
        PyErr_SetString(PyExc_TypeError, "main_loop: a path of kind 1 needs its evaluate");
        goto fail;
    }
    const double *p_tcp = kin, *v_tcp = kin + nf * (18 + 6 * n); /* frame 0: the tcp */
    double vt[MAX_H];
    int f_rr = nv + 3 * hr + n, sat = nv + 3 * hr + 2 * n + 3 + 3 * kp;
    Py_ssize_t done = 0;
    int reason = 0;
    for (Py_ssize_t i = 0; i < m; i++) {
        long long k = k0 + i;
        double t = (double)k * T;
        if (!(t <= end)) {
            reason = 2;
            break;
        }
        /* the robot (an integrator) and its sensors */
        double *y = robot_rows + i * N, dt = t - x_kr[2 * nv];
        for (int j = 0; j < nv; j++) {
            y[j] = x_kr[j] + dt * x_kr[nv + j];
            y[nv + j] = x_kr[nv + j];
        }
        double *sh = sh_rows + i * N;
        long long tick = (long long)x_sh[0];
        memcpy(sh, tick % sensor_ticks == 0 ? y : x_sh + 1, N * sizeof(double));
        const double *q = sh, *qdot = sh + nq;
        /* the path source, with the SAA's lambda_dot of the tick before */
        double prod = groups ? x_saa[0] : 1.0;
        for (int g = 1; g < groups; g++) prod *= x_saa[g];
        double *ps = ps_rows + i * 12, lam_prev = x_ps[0], ld_prev = x_ps[1], ld = lambda_dot_d * prod;
        double lam = lam_prev + T * ld;
        if (lam > lambda_end) {
            lam = lambda_end;
            ld = (lambda_end - lam_prev) / T;
        }
        double ldd = (ld - ld_prev) / T, v[3], dv[3], ddv[3];
        if (path_kind == 0) flower(fl, lam, v, dv, ddv);
        else if (path_call(path, lam, v, dv, ddv) < 0) goto fail;
        ps[0] = lam;
        ps[1] = ld;
        ps[2] = ldd;
        for (int c = 0; c < 3; c++) {
            ps[3 + c] = v[c];
            ps[6 + c] = dv[c] * ld;
            ps[9 + c] = ddv[c] * (ld * ld) + dv[c] * ldd;
        }
        /* PCA */
        double *pc = pca_rows + i * S_pca;
        pca_core(pca_params, x_pca, ps + 3, ps + 6, ps + 9, pc);
        /* the kinematics and what the RRS derives from them, at a new sample (RobotKinematics' memo: the
         * exact bits of q and qdot) */
        if (key[N] == 0.0 || memcmp(key, sh, N * sizeof(double)) != 0) {
            for (int j = 0; j < nv; j++) vt[j] = 0.0;
            for (int j = 0; j < n; j++) vt[columns[j]] = qdot[columns[j]];
            if (kinematics_core(kin_params, q, nq, vt, nv, kin) < 0) goto fail;
            int status = rrs_sample_core(sample_params, sample_params_size, kin, q, nq, vt, nv, sample);
            if (status < 0) goto fail;
            memcpy(key, sh, N * sizeof(double));
            key[N] = status == 0 ? 1.0 : 0.0;
            if (status == 1) {
                reason = 3;
                break;
            }
        }
        /* the kinematic controller */
        double *kc = kc_rows + i * 15;
        for (int c = 0; c < 3; c++) {
            kc[c] = p_tcp[c];
            kc[3 + c] = pc[c] - p_tcp[c];
            kc[6 + c] = pc[3 + c] + Kp[c] * kc[3 + c];
        }
        double speed = sqrt((kc[6] * kc[6] + kc[7] * kc[7]) + kc[8] * kc[8]);
        for (int c = 0; c < 3; c++) {
            kc[9 + c] = saturate && speed > p_dot_max ? kc[6 + c] * (p_dot_max / speed) : kc[6 + c];
            kc[12 + c] = v_tcp[c];
        }
        /* RRS */
        double *rr = rrs_rows + i * S_rrs;
        int status = rrs_core(rrs_params, sample, x_rrs, kc + 9, qdot, rr);
        if (status < 0) goto fail;
        if (status == 1) {
            reason = 3;
            break;
        }
        /* SAA, on p_dot_d extrapolated from the sample's age (or held) and the RRS's qdot_d */
        double pe[3];
        const double *p_dot_d = kc + 6;
        if (extrapolated) {
            double tau = (double)(k % kc_ticks) * T;
            for (int c = 0; c < 3; c++) pe[c] = kc[6 + c] - Kp[c] * (tau * kc[12 + c]);
            p_dot_d = pe;
        }
        double *sa = saa_rows + i * S_saa;
        if (saa_core(saa_params, saa_size, p_dot_d, rr, x_saa, sa) < 0) goto fail;
        /* the spray gun */
        double *gn = gun_rows + i * 4, ex = kc[3], ey = kc[4], ez = kc[5], vx = kc[12], vy = kc[13], vz = kc[14];
        double gun_speed = sqrt((vx * vx + vy * vy) + vz * vz);
        int on = sqrt((ex * ex + ey * ey) + ez * ez) < gun_threshold;
        double ratio = gun_speed / gun_p_dot_max;
        gn[0] = on ? 1.0 : 0.0;
        gn[1] = on ? (proportional ? (ratio < 1.0 ? ratio : 1.0) : 1.0) : 0.0;
        gn[2] = x_gun[0] + (on ? gun_speed * T : 0.0);
        gn[3] = x_gun[1] + (on ? 0.0 : T);
        memcpy(kr_rows + i * nv, x_kr + nv, nv * sizeof(double));
        t_rows[i] = t;
        /* the updates of tick k, each block from its own signals */
        x_ps[0] = ps[0];
        x_ps[1] = ps[1];
        for (int g = 0; g < groups; g++) x_saa[g] = sa[3 * g + 1];
        for (int c = 0; c < 6; c++) {
            x_pca[c] = pc[6 + c];
            x_pca[6 + c] = pc[c];
        }
        for (int j = 0; j < n; j++) {
            x_rrs[j] = rr[f_rr + j];
            x_rrs[n + j] = rr[sat + columns[j]];
        }
        x_gun[0] = gn[2];
        x_gun[1] = gn[3];
        x_sh[0] += 1;
        memcpy(x_sh + 1, sh, N * sizeof(double));
        if (k % robot_ticks == 0) {
            memcpy(x_kr, y, nv * sizeof(double));
            memcpy(x_kr + nv, rr + sat, nv * sizeof(double));
            x_kr[2 * nv] = t;
        }
        done = i + 1;
        if (ps[0] >= lambda_end) {
            reason = 1;
            break;
        }
    }
    release(&b);
    return Py_BuildValue("(ni)", done, reason);
fail:
    release(&b);
    return NULL;
}


/* ---------------------------------------------------------------- a run's true states */

/* true_rows(kinematics, sample, q_rows, v_rows, velocity_rows, sigma_rows): at each row of q (and v, the
 * robot's velocities with zeros off the task joints), the tcp's velocity J v (3) and, with the RRS
 * sample's params (else None, and sigma_rows None), every configuration constraint's sigma (h): what a
 * run's metrics judge the true robot by. */
static PyObject *true_rows(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    if (nargs != 6) return PyErr_Format(PyExc_TypeError, "true_rows takes 6 arguments");
    Buffers b = {.count = 0};
    double *out = NULL, *sample = NULL;
    double *kin_params = doubles(&b, args[0], 3, 0, "kinematics params");
    if (!kin_params) goto fail;
    int nb = count(kin_params[0], MAX_BODIES, "bodies"), nf = count(kin_params[1], MAX_FRAMES, "frames");
    int n = count(kin_params[2], MAX_N, "task joints");
    if (nb < 0 || nf < 0 || n < 0) goto fail;
    if (!doubles(&b, args[0], 3 + nb * BODY_PARAMS + nf * FRAME_PARAMS, 0, "kinematics params")) goto fail;
    double *sample_params = NULL;
    Py_ssize_t sample_params_size = 0;
    int h = 0;
    if (args[1] != Py_None) {
        sample_params = doubles(&b, args[1], 6, 0, "rrs_sample params");
        if (!sample_params) goto fail;
        sample_params_size = b.view[b.count - 1].len / 8;
        h = count(sample_params[2], MAX_H, "constraints");
        if (h < 0) goto fail;
        if (sample_params[0] != n || sample_params[1] != nf - 2) {
            PyErr_SetString(PyExc_ValueError, "true_rows: the sample's params do not match the kinematics");
            goto fail;
        }
    }
    Py_buffer *qv = &b.view[b.count];
    double *q_rows = doubles(&b, args[2], 0, 0, "q rows");
    if (!q_rows) goto fail;
    if (qv->ndim != 2) {
        PyErr_SetString(PyExc_ValueError, "true_rows: q rows must be 2-D");
        goto fail;
    }
    Py_ssize_t rows = qv->shape[0], nq = qv->shape[1];
    Py_buffer *vv = &b.view[b.count];
    double *v_rows = doubles(&b, args[3], 0, 0, "v rows");
    if (!v_rows) goto fail;
    if (vv->ndim != 2 || vv->shape[0] != rows) {
        PyErr_SetString(PyExc_ValueError, "true_rows: v rows must be 2-D, as many as q's");
        goto fail;
    }
    Py_ssize_t nv = vv->shape[1];
    double *velocity = doubles(&b, args[4], rows * 3, 1, "velocity rows");
    if (!velocity) goto fail;
    double *sigma = NULL;
    if (sample_params) {
        sigma = doubles(&b, args[5], rows * h, 1, "sigma rows");
        if (!sigma) goto fail;
    }
    int kin_size = nf * (21 + 6 * n), k = nf - 2, sample_size = 3 * n + n * n + h * (2 + n) + 3 * k + 1;
    out = PyMem_Malloc(kin_size * sizeof(double));
    sample = PyMem_Malloc(sample_size * sizeof(double));
    if (!out || !sample) {
        PyErr_NoMemory();
        goto fail;
    }
    const double *tcp_velocity = out + nf * (18 + 6 * n);
    for (Py_ssize_t i = 0; i < rows; i++) {
        const double *q = q_rows + i * nq, *v = v_rows + i * nv;
        if (kinematics_core(kin_params, q, nq, v, nv, out) < 0) goto fail;
        memcpy(velocity + 3 * i, tcp_velocity, 3 * sizeof(double));
        if (sample_params) {
            if (rrs_sample_core(sample_params, sample_params_size, out, q, nq, v, nv, sample) < 0) goto fail;
            memcpy(sigma + h * i, sample + 3 * n + n * n, h * sizeof(double));
        }
    }
    PyMem_Free(out);
    PyMem_Free(sample);
    release(&b);
    Py_RETURN_NONE;
fail:
    PyMem_Free(out);
    PyMem_Free(sample);
    release(&b);
    return NULL;
}

static PyMethodDef methods[] = {
    {"saa", (PyCFunction)(void (*)(void))saa, METH_FASTCALL, "One tick of the speed auto-regulation."},
    {"pca", (PyCFunction)(void (*)(void))pca, METH_FASTCALL, "One tick of the path conditioning."},
    {"rrs", (PyCFunction)(void (*)(void))rrs, METH_FASTCALL, "One tick of the redundancy resolution."},
    {"rrs_sample", (PyCFunction)(void (*)(void))rrs_sample, METH_FASTCALL,
     "What the redundancy resolution derives from a new sensor sample."},
    {"kinematics", (PyCFunction)(void (*)(void))kinematics, METH_FASTCALL,
     "Positions, Jacobians and bias accelerations of frames on a joint tree."},
    {"true_rows", (PyCFunction)(void (*)(void))true_rows, METH_FASTCALL,
     "The tcp's velocity and the configuration constraints' sigma at each row of a run's states."},
    {"main_loop", (PyCFunction)(void (*)(void))main_loop, METH_FASTCALL,
     "Ticks of the offline scheme, every block in the Main Loop's order."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels", "The compiled kernels.", -1, methods};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
