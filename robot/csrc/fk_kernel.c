/* The compiled robot kernel: the plant's RK4 step (robot/plant.py, Plant.step_lists) and the
 * controller's law (robot/controller.py, RedundancyController.compute), one robot or n robots
 * per call. Interface and conventions: fk_kernel.cdef.
 *
 * The dynamics are the generated fk_terms.h. What is written here by hand mirrors the Python
 * it replaces expression by expression, with Python's left-to-right grouping spelled out in
 * parentheses, so that it performs the same IEEE operations in the same order; a change to one
 * side needs the same change to the other (tests/test_kernel.py compares them bit for bit).
 * Build with -ffp-contract=off and without -ffast-math. */

#include <math.h>
#include <fenv.h>
#if defined(__SSE2__)
#include <xmmintrin.h>
#endif

#include "fk_terms.h"

typedef struct {
    double px, py, nx, ny, stiffness, damping;
} fk_wall;

typedef struct {
    int kind, axis, has_stop;
    double start, stop, a0, a1, freq, phase;
} fk_dist;

struct fk_env {
    int n_walls, n_dist;
    const fk_wall *walls;
    const fk_dist *dist;
};

typedef struct {
    fk_consts K;
    double c;  /* r / (2 b): Plant._c */
    int has_env;
    fk_env env;
} fk_plant;

typedef struct {
    fk_consts K;
    double c;  /* r / (2 b): FastDynamics._c */
    double kv, kp, kf, k2, xi, kpv, kpw;
    int has_limits;
    double lim[4];
} fk_ctrl;

/* ------------------------------------------------------------------ exceptions */
/* The status flags of an invalid operation, a division by zero and an overflow: where Python
 * would raise (math domain error, ZeroDivisionError) or a value became infinite, the call is
 * reported so that the caller repeats it in Python. */
#if defined(__SSE2__)
#define FK_FLAGS 0x0D  /* MXCSR: IE | ZE | OE */
static inline void fk_clear(void) { _mm_setcsr(_mm_getcsr() & ~0x3Fu); }
static inline int fk_raised(void)
{
    __asm__ __volatile__("" ::: "memory");  /* every result stored before the flags are read */
    return (_mm_getcsr() & FK_FLAGS) != 0;
}
#else
static inline void fk_clear(void) { feclearexcept(FE_ALL_EXCEPT); }
static inline int fk_raised(void)
{
    __asm__ __volatile__("" ::: "memory");
    return fetestexcept(FE_INVALID | FE_DIVBYZERO | FE_OVERFLOW) != 0;
}
#endif

static inline int fk_finite(const double *x, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

/* ------------------------------------------------------------------ plant */
/* Plant._ee_force: the walls' and disturbances' world-frame force on an end-effector at
 * (x, y) moving with (vx, vy), at time t. */
static void fk_env_force(const fk_env *env, double t, double x, double y, double vx,
                         double vy, double *fx, double *fy)
{
    double sx = 0.0, sy = 0.0;
    for (int i = 0; i < env->n_walls; i++) {  /* Wall.force */
        const fk_wall *w = &env->walls[i];
        double wx = 0.0, wy = 0.0;
        double pen = ((w->px - x) * w->nx) + ((w->py - y) * w->ny);
        if (!(pen <= 0.0)) {
            double vn = (vx * w->nx) + (vy * w->ny);
            double f = (w->stiffness * pen) - (w->damping * vn);
            if (f < 0.0)
                f = 0.0;
            wx = f * w->nx;
            wy = f * w->ny;
        }
        sx = sx + wx;
        sy = sy + wy;
    }
    for (int i = 0; i < env->n_dist; i++) {
        const fk_dist *d = &env->dist[i];
        double dx = 0.0, dy = 0.0;
        if (t >= d->start && (!d->has_stop || t < d->stop)) {
            if (d->kind == 0) {  /* ConstantForce */
                dx = d->a0;
                dy = d->a1;
            } else {  /* TimeSineForce, PositionSineForce */
                double arg = d->kind == 1 ? t : (d->axis == 0 ? x : y);
                double s = sin((d->freq * arg) + d->phase);
                dx = d->a0 * s;
                dy = d->a1 * s;
            }
        }
        sx = sx + dx;
        sy = sy + dy;
    }
    *fx = sx;
    *fy = sy;
}

void fk_plant_init(fk_plant *p, const double *params, int n_walls, const fk_wall *walls,
                   int n_dist, const fk_dist *dist)
{
    fk_bind(&p->K, params);
    p->c = p->K.r / (2.0 * p->K.b);
    p->env.n_walls = n_walls;
    p->env.walls = walls;
    p->env.n_dist = n_dist;
    p->env.dist = dist;
    p->has_env = n_walls > 0 || n_dist > 0;
}

int fk_step(const fk_plant *p, double t0, double dt, int nsub, const double *q,
            const double *z, const double *tau_m, const double *F, double *qz)
{
    double k = p->c;
    double tR = tau_m[0], tL = tau_m[1], tm1 = tau_m[2], tm2 = tau_m[3];
    /* S^T E tau_m */
    double g0 = tR - (k * tm1), g1 = tL + (k * tm1), g2 = tm1 - tm2, g3 = tm2;
    double a[11], b[11];
    const double *qk = q, *zk = z;
    if (nsub < 1)
        return 1;
    fk_clear();
    for (int s = 0; s < nsub; s++) {
        double *o = s == nsub - 1 ? qz : (s % 2 ? b : a);
        /* the world's substeps start at t0 + k dt; the first is t0 as given (as in a single
         * Plant.step_lists call: the two differ only for t0 = -0.0) */
        double ts = s == 0 ? t0 : t0 + ((double)s * dt);
        if (p->has_env)
            fk_rk4_step_env(&p->K, qk, zk, g0, g1, g2, g3, F[0], F[1], dt, ts, &p->env, o);
        else
            fk_rk4_step(&p->K, qk, zk, g0, g1, g2, g3, F[0], F[1], dt, o);
        qk = o;
        zk = o + 7;
    }
    return fk_raised() || !fk_finite(qz, 11);
}

int fk_step1(const fk_plant *p, double t0, double dt, double q0, double q1, double q2,
             double q3, double q4, double q5, double q6, double z0, double z1, double z2,
             double z3, double tR, double tL, double t1, double t2, double Fx, double Fy,
             double *qz)
{
    double q[7] = {q0, q1, q2, q3, q4, q5, q6}, z[4] = {z0, z1, z2, z3};
    double tau[4] = {tR, tL, t1, t2}, F[2] = {Fx, Fy};
    return fk_step(p, t0, dt, 1, q, z, tau, F, qz);
}

int fk_step_batch(int n, fk_plant **p, double t0, double dt, int nsub, const double *q,
                  const double *z, const double *tau_m, const double *F, double *q_out,
                  double *z_out, int *flags)
{
    int bad = 0;
    for (int i = 0; i < n; i++) {
        double qz[11];
        flags[i] = fk_step(p[i], t0, dt, nsub, q + 7 * i, z + 4 * i, tau_m + 4 * i, F + 2 * i,
                           qz);
        for (int j = 0; j < 7; j++)
            q_out[7 * i + j] = qz[j];
        for (int j = 0; j < 4; j++)
            z_out[4 * i + j] = qz[7 + j];
        bad += flags[i] != 0;
    }
    return bad;
}

/* ------------------------------------------------------------------ controller */
void fk_ctrl_init(fk_ctrl *c, const double *params, const double *gains, int has_limits,
                  const double *limits)
{
    fk_bind(&c->K, params);
    c->c = c->K.r / (2.0 * c->K.b);
    c->kv = gains[0];
    c->kp = gains[1];
    c->kf = gains[2];
    c->k2 = gains[3];
    c->xi = gains[4];
    c->kpv = gains[5];
    c->kpw = gains[6];
    c->has_limits = has_limits;
    for (int i = 0; i < 4; i++)
        c->lim[i] = has_limits ? limits[i] : 0.0;
}

#define FK_PI 3.141592653589793  /* math.pi */

/* robot.base_tracking.wrap_angle */
static inline double fk_wrap(double a)
{
    a = fmod(a + FK_PI, 2.0 * FK_PI);
    if (a <= 0.0)
        a = a + (2.0 * FK_PI);
    return a - FK_PI;
}

/* Python's max(-m, min(m, x)): min keeps its first argument unless the second is smaller,
 * max unless the second is larger. */
static inline double fk_clip(double x, double m)
{
    double lo = x < m ? x : m;
    return lo > -m ? lo : -m;
}

int fk_control(const fk_ctrl *c, double t, const double *q, const double *z,
               const double *ref, const double *F, double *out)
{
    const fk_consts *K = &c->K;
    double T[FK_CONTROL_TERMS_N];
    fk_clear();
    double phi = q[2], t1 = q[5], t2 = q[6];
    double z0 = z[0], z1 = z[1], z2 = z[2], z3 = z[3];
    /* the base frame's terms: H (10), h (4), Jb (8), Jdot zdot (2), ee - C, ee vel (4), W (3) */
    fk_control_terms(K, t1 - phi, t2 - phi, z0, z1, z2, z3, T);
    const double *H = T, *h = T + 10, *J = T + 14, *Jdz = T + 22, *W = T + 28;
    double ex = T[24], ey = T[25], vx = T[26], vy = T[27];
    double cs = cos(phi), sn = sin(phi);
    double x0 = (q[0] + (cs * ex)) - (sn * ey), x1 = (q[1] + (sn * ex)) + (cs * ey);
    double xd0 = (cs * vx) - (sn * vy), xd1 = (sn * vx) + (cs * vy);
    /* task_law (Eq. 18): ref = x_d, xd_d, xdd_d, F_d */
    double u0 = ((ref[4] + (c->kv * (ref[2] - xd0))) + (c->kp * (ref[0] - x0)))
                + (c->kf * (ref[6] + F[0]));
    double u1 = ((ref[5] + (c->kv * (ref[3] - xd1))) + (c->kp * (ref[1] - x1)))
                + (c->kf * (ref[7] + F[1]));
    /* null_law (Eqs. 20-23) on the axle midpoint; base = ref[8..12]: x, y, phi, v, w */
    double ax = q[0] - (K->d * cos(phi)), ay = q[1] - (K->d * sin(phi));
    double v = (0.5 * K->r) * (z0 + z1);
    double w = (K->r / (2.0 * K->b)) * (z0 - z1);
    double dx = ref[8] - ax, dy = ref[9] - ay;
    double c2 = cos(phi), s2 = sin(phi);
    double e1 = (c2 * dx) + (s2 * dy), e2 = ((-s2) * dx) + (c2 * dy);
    double e3 = fk_wrap(ref[10] - phi);
    double v_r = ref[11], w_r = ref[12];
    double k1 = (2.0 * c->xi) * sqrt((w_r * w_r) + ((c->k2 * v_r) * v_r));
    double sinc = fabs(e3) > 1e-9 ? sin(e3) / e3 : 1.0 - ((e3 * e3) / 6.0);
    double v_s = (v_r * cos(e3)) + (k1 * e1);
    double w_s = (w_r + (((c->k2 * v_r) * sinc) * e2)) + (k1 * e3);
    double a_v = c->kpv * (v_s - v), a_w = c->kpw * (w_s - w);
    double vR = (a_v + (K->b * a_w)) / K->r, vL = (a_v - (K->b * a_w)) / K->r;
    double n0 = vR, n1 = vL, n2 = 0.0, n3 = 0.0;
    /* _eq16 in the base frame: u and F rotated into it */
    double ub0 = (cs * u0) + (sn * u1), ub1 = (cs * u1) - (sn * u0);
    double Fb0 = (cs * F[0]) + (sn * F[1]), Fb1 = (cs * F[1]) - (sn * F[0]);
    double r0 = (ub0 - Jdz[0]) - ((((J[0] * n0) + (J[1] * n1)) + (J[2] * n2)) + (J[3] * n3));
    double r1 = (ub1 - Jdz[1]) - ((((J[4] * n0) + (J[5] * n1)) + (J[6] * n2)) + (J[7] * n3));
    double f0 = ((W[0] * r0) + (W[1] * r1)) - Fb0;
    double f1 = ((W[1] * r0) + (W[2] * r1)) - Fb1;
    double g0 = (((((((H[0] * n0) + (H[1] * n1)) + (H[2] * n2)) + (H[3] * n3)) + h[0])
                  + (J[0] * f0)) + (J[4] * f1));
    double g1 = (((((((H[1] * n0) + (H[4] * n1)) + (H[5] * n2)) + (H[6] * n3)) + h[1])
                  + (J[1] * f0)) + (J[5] * f1));
    double g2 = (((((((H[2] * n0) + (H[5] * n1)) + (H[7] * n2)) + (H[8] * n3)) + h[2])
                  + (J[2] * f0)) + (J[6] * f1));
    double g3 = (((((((H[3] * n0) + (H[6] * n1)) + (H[8] * n2)) + (H[9] * n3)) + h[3])
                  + (J[3] * f0)) + (J[7] * f1));
    /* FastDynamics.StE_solve */
    double m2 = g3, m1 = g2 + g3;
    double tm[4] = {g0 + (c->c * m1), g1 - (c->c * m1), m1, m2};
    int saturated = 0;
    if (c->has_limits) {
        for (int i = 0; i < 4; i++) {
            double x = fk_clip(tm[i], c->lim[i]);
            saturated |= x != tm[i];
            tm[i] = x;
        }
    }
    for (int i = 0; i < 4; i++)
        out[i] = tm[i];
    out[4] = u0;
    out[5] = u1;
    out[6] = vR;
    out[7] = vL;
    out[8] = saturated;
    return fk_raised() || !fk_finite(out, 8);
}

int fk_control1(const fk_ctrl *c, double t, double q0, double q1, double q2, double q3,
                double q4, double q5, double q6, double z0, double z1, double z2, double z3,
                double xd0, double xd1, double vd0, double vd1, double ad0, double ad1,
                double Fd0, double Fd1, double bx, double by, double bphi, double bv,
                double bw, double F0, double F1, double *out)
{
    double q[7] = {q0, q1, q2, q3, q4, q5, q6}, z[4] = {z0, z1, z2, z3};
    double ref[13] = {xd0, xd1, vd0, vd1, ad0, ad1, Fd0, Fd1, bx, by, bphi, bv, bw};
    double F[2] = {F0, F1};
    return fk_control(c, t, q, z, ref, F, out);
}

int fk_control_batch(int n, fk_ctrl **c, double t, const double *q, const double *z,
                     const double *ref, const double *F, double *out, int *flags)
{
    int bad = 0;
    for (int i = 0; i < n; i++) {
        flags[i] = fk_control(c[i], t, q + 7 * i, z + 4 * i, ref + 13 * i, F + 2 * i,
                              out + 9 * i);
        bad += flags[i] != 0;
    }
    return bad;
}
