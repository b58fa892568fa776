/* Entry points over the generated omni_terms.h: each binds the parameters and evaluates one
 * generated function (robot.kinds.omni._terms.bind's closure of the same name).
 * s: control_terms phi, t1, t2, z0..z4 (8); plant_accel those, tm0..tm5, fx, fy (16);
 * motors phi, tau0..tau4 (6). */
#include "omni_terms.h"

void omni_eval_control_terms(const double *P, const double *s, double *out)
{
    omni_consts K;
    omni_bind(&K, P);
    omni_control_terms(&K, s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], out);
}

void omni_eval_plant_accel(const double *P, const double *s, double *out)
{
    omni_consts K;
    omni_bind(&K, P);
    omni_plant_accel(&K, s[0], s[1], s[2], s[3], s[4], s[5], s[6], s[7], s[8], s[9], s[10],
                     s[11], s[12], s[13], s[14], s[15], out);
}

void omni_eval_motors(const double *P, const double *s, double *out)
{
    omni_consts K;
    omni_bind(&K, P);
    omni_motors(&K, s[0], s[1], s[2], s[3], s[4], s[5], out);
}
