/*
 * ConstrainedArm: a planar Cartesian arm (two prismatic joints q1, q2) whose tip is held
 * on the circle q1^2 + q2^2 = r^2.  Equations and conventions: readme.md.  The state is
 * the angle on the circle, q = r [cos(theta), sin(theta)], and its rate omega, so the
 * constraint and its derivative hold by construction; the multiplier lambda is computed
 * algebraically from the state and the applied torques.  This file implements the
 * neutral model API of ../common/model_api.h and knows nothing of FMI.
 */
#include <math.h>
#include <stdio.h>

#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len)
{
    /* m1, m2, g, r, dq2_0 are range-checked on set (min/max of variables.toml); the
     * initial position depends on r, so it is checked here. */
    if (!(fabs(v->q2_0) < v->r)) {
        snprintf(msg, len,
                 "q2_0 = %.16g m: expected |q2_0| < r = %.16g m (a start on the branch q1 > 0 "
                 "of the circle)", v->q2_0, v->r);
        return 1;
    }
    return 0;
}

void model_initialize(Variables *v)
{
    /* branch q1 > 0: theta0 in (-pi/2, pi/2), dq2 = r cos(theta) omega */
    v->theta = asin(v->q2_0 / v->r);
    v->omega = v->dq2_0 / (v->r * cos(v->theta));
}

void model_calculate(Variables *v)
{
    const double r = v->r, m1 = v->m1, m2 = v->m2;
    const double M1 = m1 + m2;
    const double c = cos(v->theta), s = sin(v->theta), w = v->omega;
    /* tangent t = [-s, c], normal n = [c, s]: q' = r w t, q'' = r w' t - r w^2 n.
     * Tangential component of M q'' + G = tau + A^T lambda (A^T = 2 r n):        */
    const double inertia = r * (M1 * s * s + m2 * c * c); /* r t^T M t > 0 */
    const double dw = (-m1 * r * w * w * s * c + s * (M1 * v->g - v->tau1) + c * v->tau2) / inertia;
    /* normal component: 2 r lambda = n^T (M q'' + G - tau) */
    const double nMq = -m1 * r * s * c * dw - r * w * w * (M1 * c * c + m2 * s * s);
    v->der_theta = w;
    v->der_omega = dw;
    v->lambda = (nMq + M1 * v->g * c - c * v->tau1 - s * v->tau2) / (2.0 * r);
    v->q1 = r * c;
    v->q2 = r * s;
    v->dq1 = -r * w * s;
    v->dq2 = r * w * c;
}

void model_event_update(Variables *v, ModelEventInfo *info)
{
    (void)v; /* no events */
    (void)info;
}
