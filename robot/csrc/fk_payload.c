/* The payload side of a physics step: interface and conventions in fk_payload.cdef. Written
 * by hand against the Python it replaces (robot/floor.py, payload/friction.py,
 * payload/world.py), with Python's left-to-right grouping spelled out in parentheses and
 * every sum in index order. Build with -ffp-contract=off and without -ffast-math. */

#include <math.h>

typedef struct {
    int k;
    const double *rx, *ry, *negp;
} fk_support;

typedef struct {
    const fk_support *support;
    double m, I, weight;
    int has_viscous;
    double h_K, K[9];
    double explicit2;
} fk_floor;

typedef struct {
    int n;
    const double *local, *kc;
    double *pos;
    double gx, gy, comx, comy;
    double m_inv, i_inv;
} fk_pins;

#define FK_TINY 1e-300  /* robot.floor.TINY */

/* ------------------------------------------------------------------ floor friction */
void fk_support_coulomb(const fk_support *s, double vx, double vy, double w, double *out)
{
    const double *rx = s->rx, *ry = s->ry, *negp = s->negp;
    double Fx = 0.0, Fy = 0.0, Mz = 0.0;
    for (int i = 0; i < s->k; i++) {
        double ux = vx - (w * ry[i]);
        double uy = vy + (w * rx[i]);
        double n = sqrt((ux * ux) + (uy * uy)) + FK_TINY;
        double q = negp[i] / n;
        double fx = ux * q, fy = uy * q;
        double mz = (rx[i] * fy) - (ry[i] * fx);
        if (i == 0) {  /* a cumulative sum starts from its first term, not from 0.0 */
            Fx = fx;
            Fy = fy;
            Mz = mz;
        } else {
            Fx += fx;
            Fy += fy;
            Mz += mz;
        }
    }
    out[0] = Fx;
    out[1] = Fy;
    out[2] = Mz;
}

int fk_floor_step(const fk_floor *f, double vx, double vy, double w, double c, double s,
                  double h, double *out)
{
    double w0 = w;
    double bx = (c * vx) + (s * vy), by = ((-s) * vx) + (c * vy);
    if (f->has_viscous) {
        if (h != f->h_K)
            return 1;
        const double *K = f->K;
        double x = ((K[0] * bx) + (K[1] * by)) + (K[2] * w);
        double y = ((K[3] * bx) + (K[4] * by)) + (K[5] * w);
        double z = ((K[6] * bx) + (K[7] * by)) + (K[8] * w);
        bx = x;
        by = y;
        w = z;
    }
    if (f->weight > 0.0 && (bx != 0.0 || by != 0.0 || w != 0.0)) {
        double m = f->m, I = f->I, k = h * f->weight, F[3];
        fk_support_coulomb(f->support, bx, by, w, F);
        double dx = (k * F[0]) / m, dy = (k * F[1]) / m, dw = (k * F[2]) / I;
        double e = (m * ((bx * bx) + (by * by))) + ((I * w) * w);
        if (!((m * ((dx * dx) + (dy * dy))) + ((I * dw) * dw) <= f->explicit2 * e))
            return 1;
        bx = bx + dx;
        by = by + dy;
        w = w + dw;
    }
    double nx = (c * bx) - (s * by), ny = (s * bx) + (c * by);
    out[0] = nx;
    out[1] = ny;
    out[2] = w;
    out[3] = (f->m * (nx - vx)) / h;
    out[4] = (f->m * (ny - vy)) / h;
    out[5] = (f->I * (w - w0)) / h;
    for (int i = 0; i < 6; i++)
        if (!isfinite(out[i]))
            return 1;
    return 0;
}

/* ------------------------------------------------------------------ pins */
void fk_pins_place(fk_pins *p, double x, double y, double c, double s, double gx, double gy,
                   double comx, double comy)
{
    const double *a = p->local;
    for (int i = 0; i < p->n; i++) {
        double ax = a[2 * i], ay = a[2 * i + 1];
        p->pos[2 * i] = (x + (c * ax)) - (s * ay);
        p->pos[2 * i + 1] = (y + (s * ax)) + (c * ay);
    }
    p->gx = gx;
    p->gy = gy;
    p->comx = comx;
    p->comy = comy;
}

void fk_pins_forces(const fk_pins *p, const double *ee, const double *eev, double vx,
                    double vy, double w, double *F, double *wrench)
{
    const double *pos = p->pos, *kc = p->kc;
    double gx = p->gx, gy = p->gy, cx = p->comx, cy = p->comy;
    double fx = 0.0, fy = 0.0, mz = 0.0;
    for (int i = 0; i < p->n; i++) {
        double ax = pos[2 * i], ay = pos[2 * i + 1], k = kc[2 * i], d = kc[2 * i + 1];
        double f0 = (k * (ax - ee[2 * i])) + (d * ((vx - (w * (ay - gy))) - eev[2 * i]));
        double f1 = (k * (ay - ee[2 * i + 1])) + (d * ((vy + (w * (ax - gx))) - eev[2 * i + 1]));
        F[2 * i] = f0;
        F[2 * i + 1] = f1;
        fx -= f0;
        fy -= f1;
        mz -= ((ax - cx) * f1) - ((ay - cy) * f0);
    }
    wrench[0] = fx;
    wrench[1] = fy;
    wrench[2] = mz;
}

void fk_pins_kick(const fk_pins *p, const double *F, double h, double *vel)
{
    /* Chipmunk's cpBodyApplyImpulseAtWorldPoint: r = point - the centre of mass's world
     * position; v += j m_inv; w += i_inv (r x j), one impulse after another */
    const double *pos = p->pos;
    double vx = vel[0], vy = vel[1], w = vel[2], mi = p->m_inv, ii = p->i_inv;
    for (int i = 0; i < p->n; i++) {
        double jx = (-F[2 * i]) * h, jy = (-F[2 * i + 1]) * h;
        double rx = pos[2 * i] - p->comx, ry = pos[2 * i + 1] - p->comy;
        vx = vx + (jx * mi);
        vy = vy + (jy * mi);
        w = w + (ii * ((rx * jy) - (ry * jx)));
    }
    vel[0] = vx;
    vel[1] = vy;
    vel[2] = w;
}

/* ------------------------------------------------------------------ the robots' side */
/* On fk_kernel.c's plant (this file is compiled after it, in one unit): Plant.kick and
 * FastDynamics.ee_state (robot/plant.py, robot/dynamics.py). */
int fk_kick_rate(const fk_plant *p, double phi, double t1, double t2, double fx, double fy,
                 double *out)
{
    fk_clear();
    double c = cos(phi), s = sin(phi);
    fk_plant_accel(&p->K, t1 - phi, t2 - phi, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                   (c * fx) + (s * fy), (c * fy) - (s * fx), out);
    return fk_raised() || !fk_finite(out, 4);
}

int fk_ee_state(const fk_plant *p, double q0, double q1, double phi, double t1, double t2,
                double z0, double z1, double z2, double z3, double *out)
{
    fk_clear();
    const fk_consts *K = &p->K;
    double c = cos(phi), s = sin(phi);
    double c1 = cos(t1), s1 = sin(t1), c2 = cos(t2), s2 = sin(t2);
    double v = (0.5 * K->r) * (z0 + z1);
    double w = p->c * (z0 - z1);
    double dw = K->d * w;
    double la = K->L_a, l1 = K->L1, l2 = K->L2;
    out[0] = ((q0 + (la * c)) + (l1 * c1)) + (l2 * c2);
    out[1] = ((q1 + (la * s)) + (l1 * s1)) + (l2 * s2);
    out[2] = ((((v * c) - (dw * s)) - ((la * s) * w)) - ((l1 * s1) * z2)) - ((l2 * s2) * z3);
    out[3] = ((((v * s) + (dw * c)) + ((la * c) * w)) + ((l1 * c1) * z2)) + ((l2 * c2) * z3);
    return fk_raised() || !fk_finite(out, 4);
}
