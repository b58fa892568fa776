/* The payload side of a physics step: interface and conventions in fk_payload.cdef. Written
 * by hand against the Python it replaces (robot/floor.py, payload/friction.py,
 * payload/world.py), with Python's left-to-right grouping spelled out in parentheses and
 * every sum in index order. Build with -ffp-contract=off and without -ffast-math. */

#include <math.h>

typedef struct {
    int k;
    const double *rx, *ry, *negp, *p;
    int nf;
    const double *normals, *offsets;
    double scale;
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

double fk_support_dissipation(const fk_support *s, double vx, double vy, double w)
{
    const double *rx = s->rx, *ry = s->ry, *p = s->p;
    double D = 0.0;
    for (int i = 0; i < s->k; i++) {
        double ux = vx - (w * ry[i]);
        double uy = vy + (w * rx[i]);
        double t = p[i] * sqrt((ux * ux) + (uy * uy));
        D = i == 0 ? t : D + t;
    }
    return D;
}

void fk_support_hessian(const fk_support *s, double vx, double vy, double w, double *out)
{
    const double *rx = s->rx, *ry = s->ry, *p = s->p;
    double h[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    for (int i = 0; i < s->k; i++) {
        double x = rx[i], y = ry[i];
        double ux = vx - (w * y);
        double uy = vy + (w * x);
        double n = sqrt((ux * ux) + (uy * uy)) + FK_TINY;
        double q = p[i] / n;
        double ax = ux / n, ay = uy / n;
        double pxx = q * (1.0 - (ax * ax));
        double pxy = ((-q) * ax) * ay;
        double pyy = q * (1.0 - (ay * ay));
        double t[6];
        t[0] = pxx;
        t[1] = pxy;
        t[2] = (pxy * x) - (pxx * y);
        t[3] = pyy;
        t[4] = (pyy * x) - (pxy * y);
        t[5] = ((pxx * (y * y)) - ((2.0 * pxy) * (x * y))) + (pyy * (x * x));
        for (int j = 0; j < 6; j++)
            h[j] = i == 0 ? t[j] : h[j] + t[j];
    }
    for (int j = 0; j < 6; j++)
        out[j] = h[j];
}

int fk_support_sticks(const fk_support *s, double fx, double fy, double tz)
{
    const double *nm = s->normals, *off = s->offsets;
    double t = tz / s->scale;
    for (int j = 0; j < s->nf; j++) {
        double v = ((nm[3 * j] * fx) + (nm[3 * j + 1] * fy)) + (nm[3 * j + 2] * t);
        if (!(v <= off[j]))
            return 0;
    }
    return 1;
}

void fk_solve_spd3(const double *h, const double *b, double *x)
{
    double a00 = h[0], a01 = h[1], a02 = h[2], a11 = h[3], a12 = h[4], a22 = h[5];
    double l10 = a01 / a00, l20 = a02 / a00;
    double d1 = a11 - (l10 * a01);
    double e21 = a12 - (l20 * a01);
    double l21 = e21 / d1;
    double d2 = (a22 - (l20 * a02)) - (l21 * e21);
    double y0 = b[0];
    double y1 = b[1] - (l10 * y0);
    double y2 = (b[2] - (l20 * y0)) - (l21 * y1);
    double x2 = y2 / d2;
    double x1 = (y1 / d1) - (l21 * x2);
    double x0 = ((y0 / a00) - (l10 * x1)) - (l20 * x2);
    x[0] = x0;
    x[1] = x1;
    x[2] = x2;
}

static double fk_norm2(double m, double I, double a, double b, double c)
{
    return ((m * (a * a)) + (m * (b * b))) + (I * (c * c));
}

static double fk_newton_f(const fk_support *s, double m, double I, double k, const double *V,
                          double a, double b, double c)
{
    return (0.5 * fk_norm2(m, I, a - V[0], b - V[1], c - V[2]))
        + (k * fk_support_dissipation(s, a, b, c));
}

/* FloorFriction._implicit: Newton's method from X on the implicit step's objective; the
 * result in out (3). */
static void fk_floor_implicit(const fk_floor *f, const double *V, const double *X, double k,
                              double *out)
{
    const fk_support *sup = f->support;
    double m = f->m, I = f->I;
    double scale = sqrt(fk_norm2(m, I, V[0], V[1], V[2]));
    double x0 = X[0], x1 = X[1], x2 = X[2];
    if (((m * (x0 * V[0])) + (m * (x1 * V[1]))) + (I * (x2 * V[2])) <= 0.0) {
        x0 = 0.5 * V[0];
        x1 = 0.5 * V[1];
        x2 = 0.5 * V[2];
    }
    double fX = fk_newton_f(sup, m, I, k, V, x0, x1, x2);
    for (int it = 0; it < 60; it++) {
        double C[3], hs[6], g[3], H[6], st[3];
        fk_support_coulomb(sup, x0, x1, x2, C);
        g[0] = (m * (x0 - V[0])) - (k * C[0]);
        g[1] = (m * (x1 - V[1])) - (k * C[1]);
        g[2] = (I * (x2 - V[2])) - (k * C[2]);
        fk_support_hessian(sup, x0, x1, x2, hs);
        H[0] = m + (k * hs[0]);
        H[1] = k * hs[1];
        H[2] = k * hs[2];
        H[3] = m + (k * hs[3]);
        H[4] = k * hs[4];
        H[5] = I + (k * hs[5]);
        fk_solve_spd3(H, g, st);
        double s0 = -st[0], s1 = -st[1], s2 = -st[2];
        double slope = ((g[0] * s0) + (g[1] * s1)) + (g[2] * s2);
        double t = 1.0, y0, y1, y2, fY;
        for (;;) {
            y0 = x0 + (t * s0);
            y1 = x1 + (t * s1);
            y2 = x2 + (t * s2);
            fY = fk_newton_f(sup, m, I, k, V, y0, y1, y2);
            if (fY <= fX + ((1e-4 * t) * slope) || t < 1e-12)
                break;
            t *= 0.5;
        }
        double moved = sqrt(fk_norm2(m, I, y0 - x0, y1 - x1, y2 - x2));
        x0 = y0;
        x1 = y1;
        x2 = y2;
        fX = fY;
        if (sqrt(fk_norm2(m, I, x0, x1, x2)) <= 1e-9 * scale) {
            out[0] = out[1] = out[2] = 0.0;
            return;
        }
        if (moved <= 1e-14 * scale)
            break;
    }
    if (fX >= (0.5 * scale) * scale) {
        out[0] = out[1] = out[2] = 0.0;
        return;
    }
    out[0] = x0;
    out[1] = x1;
    out[2] = x2;
}

int fk_floor_step(const fk_floor *f, double vx, double vy, double w, double c, double s,
                  double h, double *out)
{
    fk_clear();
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
        if ((m * ((dx * dx) + (dy * dy))) + ((I * dw) * dw) <= f->explicit2 * e) {
            bx = bx + dx;
            by = by + dy;
            w = w + dw;
        } else {
            const fk_support *sup = f->support;
            if (sup->nf == 0)
                return 1;  /* the polyhedron is built in Python, on the first stop check */
            if (fk_support_sticks(sup, (m * bx) / k, (m * by) / k, (I * w) / k)) {
                bx = by = w = 0.0;
            } else {
                double V[3] = {bx, by, w}, X[3] = {bx + dx, by + dy, w + dw}, Y[3];
                fk_floor_implicit(f, V, X, k, Y);
                bx = Y[0];
                by = Y[1];
                w = Y[2];
            }
        }
    }
    double nx = (c * bx) - (s * by), ny = (s * bx) + (c * by);
    out[0] = nx;
    out[1] = ny;
    out[2] = w;
    out[3] = (f->m * (nx - vx)) / h;
    out[4] = (f->m * (ny - vy)) / h;
    out[5] = (f->I * (w - w0)) / h;
    return fk_raised() || !fk_finite(out, 6);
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

int fk_ee_batch(int n, fk_plant **p, const double *q, const double *z, double *out,
                int *flags)
{
    int bad = 0;
    for (int i = 0; i < n; i++) {
        const double *qi = q + 7 * i, *zi = z + 4 * i;
        double *o = out + 6 * i;
        int f = fk_ee_state(p[i], qi[0], qi[1], qi[2], qi[5], qi[6], zi[0], zi[1], zi[2],
                            zi[3], o);
        double d = p[i]->K.d;  /* Plant.axle_midpoint */
        o[4] = qi[0] - (d * cos(qi[2]));
        o[5] = qi[1] - (d * sin(qi[2]));
        f = f || !fk_finite(o + 4, 2);
        flags[i] = f;
        bad += f;
    }
    return bad;
}

/* ------------------------------------------------------------------ a coupled step */
/* fleet/sim/coupling.py's PinCoupling.advance, its pin and payload parts fused; see
 * fk_payload.cdef. Chipmunk (pymunk's build of it) is called through the function pointers
 * pymunk's module hands out, the very functions pymunk's Python calls. */
typedef struct { double x, y; } fk_vect;

typedef struct {
    void (*space_step)(void *space, double dt);
    fk_vect (*get_position)(void *body);
    double (*get_angle)(void *body);
    fk_vect (*get_velocity)(void *body);
    double (*get_angular_velocity)(void *body);
    void (*set_velocity)(void *body, fk_vect v);
    void (*set_angular_velocity)(void *body, double w);
    void (*each_arbiter)(void *body, void (*f)(void *, void *, void *), void *data);
    void (*arbiter_get_shapes)(void *arb, void **a, void **b);
    fk_vect (*arbiter_total_impulse)(void *arb);
    void *(*shape_get_body)(void *shape);
    fk_vect (*local_to_world)(void *body, fk_vect p);
} fk_chipmunk;

typedef struct {
    int n;
    fk_plant **plants;
    double *q, *z;
    fk_pins *pins;
    const fk_floor *floor;
    double *F, *rates, *wrench;
    double *ee, *F_new, *rates_new;
    double vel[3], fric[3], acc[9];
    const fk_chipmunk *cp;
    void *space, *body;
    int has_static, cog_zero, apart;
    double cog[2], moment;
    double cs[2], synced[3], contact[3];
    int decline;
} fk_couple;

int fk_couple_kick(fk_couple *c, double half, double h)
{
    int n = c->n;
    double *z = c->z;
    const double *r = c->rates;
    for (int i = 0; i < 4 * n; i++)  /* RobotBank.kick: z + h * rate */
        z[i] = z[i] + (half * r[i]);
    fk_pins_kick(c->pins, c->F, half, c->vel);  /* PayloadWorld._kicked */
    if (c->floor == 0) {
        c->fric[0] = c->fric[1] = c->fric[2] = 0.0;
        return 0;
    }
    if (c->decline & 1)
        return 1;
    double out[6];
    if (fk_floor_step(c->floor, c->vel[0], c->vel[1], c->vel[2], c->cs[0], c->cs[1], h, out))
        return 1;  /* c->vel holds the kicked twist, for the Python friction */
    for (int j = 0; j < 3; j++) {
        c->vel[j] = out[j];
        c->fric[j] = out[3 + j];
    }
    return 0;
}

typedef struct {
    const fk_chipmunk *cp;
    void *body;
    double jx, jy;
    int touched;
} fk_contacts;

static void fk_collect(void *body, void *arb, void *data)
{
    /* PayloadWorld.drift's collect: the impulse on the arbiter's first shape, made the
     * payload's */
    fk_contacts *k = (fk_contacts *) data;
    void *a, *b;
    (void) body;
    k->touched = 1;
    k->cp->arbiter_get_shapes(arb, &a, &b);
    double sign = k->cp->shape_get_body(a) == k->body ? 1.0 : -1.0;
    fk_vect j = k->cp->arbiter_total_impulse(arb);
    k->jx += sign * j.x;
    k->jy += sign * j.y;
}

static int fk_couple_pins(fk_couple *c, double half)
{
    int n = c->n;
    const double *q = c->q;
    double *z = c->z, *ee = c->ee, *eev = c->ee + 2 * n, *Fn = c->F_new, *rn = c->rates_new;
    double vx = c->synced[0], vy = c->synced[1], w = c->synced[2];
    double wr[3], st[4], d[4];
    const double *r = c->rates;
    for (int i = 0; i < n; i++) {  /* RobotBank.ee_states(rates, half): the kept kick ahead */
        const double *qi = q + 7 * i, *zi = z + 4 * i, *ri = r + 4 * i;
        if (fk_ee_state(c->plants[i], qi[0], qi[1], qi[2], qi[5], qi[6],
                        zi[0] + (half * ri[0]), zi[1] + (half * ri[1]),
                        zi[2] + (half * ri[2]), zi[3] + (half * ri[3]), st))
            return 1;
        ee[2 * i] = st[0];
        ee[2 * i + 1] = st[1];
        eev[2 * i] = st[2];
        eev[2 * i + 1] = st[3];
    }
    double ahead[3] = {vx, vy, w};  /* PayloadWorld.kicked(kept forces, half) */
    fk_pins_kick(c->pins, c->F, half, ahead);
    fk_pins_forces(c->pins, ee, eev, ahead[0], ahead[1], ahead[2], Fn, wr);
    for (int i = 0; i < n; i++) {  /* RobotBank.kick_rates: Plant.kick from rest over 1 s */
        const double *qi = q + 7 * i;
        if (fk_kick_rate(c->plants[i], qi[2], qi[5], qi[6], Fn[2 * i], Fn[2 * i + 1], d))
            return 2;
        for (int j = 0; j < 4; j++)
            rn[4 * i + j] = 0.0 + (1.0 * d[j]);
    }
    /* every call went through: the step's second half kick, kept */
    for (int i = 0; i < 4 * n; i++) {
        c->rates[i] = rn[i];
        z[i] = z[i] + (half * rn[i]);
    }
    for (int i = 0; i < 2 * n; i++)
        c->F[i] = Fn[i];
    c->vel[0] = vx;
    c->vel[1] = vy;
    c->vel[2] = w;
    fk_pins_kick(c->pins, c->F, half, c->vel);
    double *a = c->acc, *w0 = c->wrench, *ct = c->contact;
    a[0] += 0.5 * (w0[0] + wr[0]);
    a[1] += 0.5 * (w0[1] + wr[1]);
    a[2] += 0.5 * (w0[2] + wr[2]);
    a[3] += c->fric[0];
    a[4] += c->fric[1];
    a[5] += c->fric[2];
    a[6] += ct[0];
    a[7] += ct[1];
    a[8] += ct[2];
    w0[0] = wr[0];
    w0[1] = wr[1];
    w0[2] = wr[2];
    return 0;
}

int fk_couple_drift(fk_couple *c, double half, double h)
{
    const fk_chipmunk *cp = c->cp;
    void *body = c->body;
    /* PayloadWorld.drift: pymunk told the twist, its step, the contacts */
    fk_vect v = {c->vel[0], c->vel[1]};
    cp->set_velocity(body, v);
    cp->set_angular_velocity(body, c->vel[2]);
    double w0 = c->vel[2];
    cp->space_step(c->space, h);
    fk_contacts k = {cp, body, 0.0, 0.0, 0};
    if (c->has_static)
        cp->each_arbiter(body, fk_collect, &k);
    c->apart = k.touched ? 0 : c->apart + 1;
    /* PayloadWorld.sync */
    fk_vect p = cp->get_position(body), u = cp->get_velocity(body);
    double x = p.x, y = p.y, th = cp->get_angle(body), w = cp->get_angular_velocity(body);
    c->synced[0] = u.x;
    c->synced[1] = u.y;
    c->synced[2] = w;
    c->contact[0] = k.jx / h;
    c->contact[1] = k.jy / h;
    c->contact[2] = (c->moment * (w - w0)) / h;
    if (isinf(th))
        return 3;  /* math.cos raises: the Python's sync */
    double cs = cos(th), sn = sin(th), cgx = c->cog[0], cgy = c->cog[1];
    c->cs[0] = cs;
    c->cs[1] = sn;
    double gx = (x + (cs * cgx)) - (sn * cgy), gy = (y + (sn * cgx)) + (cs * cgy);
    double comx = x, comy = y;
    if (!c->cog_zero) {
        fk_vect cg = {cgx, cgy}, m = cp->local_to_world(body, cg);
        comx = m.x;
        comy = m.y;
    }
    fk_pins_place(c->pins, x, y, cs, sn, gx, gy, comx, comy);
    if (c->decline & 2)
        return 1;
    return fk_couple_pins(c, half);
}
