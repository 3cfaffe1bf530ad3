/*
 * TwoMassContact: two masses with Dahl friction and a contact spring with a gap.
 * Equations: readme.md (the paper's model: docs/rascon2012.md).  This file implements
 * the neutral model API of ../common/model_api.h and knows nothing of FMI.
 */
#include <math.h>
#include <stdio.h>

#include "model_api.h"

/* Contact side of the exact model: 1 for Delta >= c/2, -1 for Delta <= -c/2, 0 between. */
static int side_of(double delta, double c)
{
    if (delta >= 0.5 * c) return 1;
    if (delta <= -0.5 * c) return -1;
    return 0;
}

static double contact_force(int model, double k, double c, double delta)
{
    switch (model) {
    case 1: /* exact dead band, eq. 3 */
        if (delta >= 0.5 * c) return k * (delta - 0.5 * c);
        if (delta <= -0.5 * c) return k * (delta + 0.5 * c);
        return 0.0;
    case 2: /* eqs. 6-8 read literally: eta = -c tanh(Delta/c), asymptotes k(Delta -/+ c) */
        return k * (delta - c * tanh(delta / c));
    default: /* 3: asymptote-corrected: eta = -(c/2) tanh(2 Delta/c), asymptotes k(Delta -/+ c/2) */
        return k * (delta - 0.5 * c * tanh(2.0 * delta / c));
    }
}

#define CHECK(cond, ...)                         \
    do {                                         \
        if (!(cond)) {                           \
            snprintf(msg, len, __VA_ARGS__);     \
            return 1;                            \
        }                                        \
    } while (0)

int model_check(const Variables *v, char *msg, size_t len)
{
    CHECK(v->m1 > 0, "m1 = %.16g kg: expected m1 > 0", v->m1);
    CHECK(v->m2 > 0, "m2 = %.16g kg: expected m2 > 0", v->m2);
    CHECK(v->fc1 > 0, "fc1 = %.16g N: expected fc1 > 0", v->fc1);
    CHECK(v->fc2 > 0, "fc2 = %.16g N: expected fc2 > 0", v->fc2);
    CHECK(v->c >= 0, "c = %.16g m: expected c >= 0", v->c);
    CHECK(v->contact_model >= 1 && v->contact_model <= 3,
          "contact_model = %d: expected 1 (exact), 2 (smooth, literal) or 3 (smooth, "
          "asymptote-corrected)", (int)v->contact_model);
    CHECK(v->contact_model == 1 || v->c > 0,
          "c = %.16g m with contact_model = %d: the smooth contact models need c > 0", v->c,
          (int)v->contact_model);
    return 0;
}

static double deflection(const Variables *v) { return v->x1 + v->a - v->x2 + v->b + 0.5 * v->c; }

void model_initialize(Variables *v)
{
    v->x1 = v->x1_0;
    v->x2 = v->x2_0;
    v->v1 = v->v1_0;
    v->v2 = v->v2_0;
    v->Fd1 = v->Fd1_0;
    v->Fd2 = v->Fd2_0;
    v->contact_side = side_of(deflection(v), v->c);
    v->n_switch = 0;
    v->t_switch = -1.0;
}

void model_calculate(Variables *v)
{
    double delta = deflection(v);
    double f = contact_force(v->contact_model, v->k, v->c, delta);
    v->delta = delta;
    v->f = f;
    v->der_x1 = v->v1;
    v->der_x2 = v->v2;
    v->der_v1 = (v->u + v->w1 - v->sigma01 * v->v1 - v->Fd1 - f) / v->m1;
    v->der_v2 = (v->w2 - v->sigma02 * v->v2 - v->Fd2 + f) / v->m2;
    v->der_Fd1 = v->sigma11 * v->v1 - v->sigma11 * fabs(v->v1) * v->Fd1 / v->fc1 + v->w3;
    v->der_Fd2 = v->sigma12 * v->v2 - v->sigma12 * fabs(v->v2) * v->Fd2 / v->fc2 + v->w4;
    if (v->contact_model == 1) {
        v->z_open_pos = delta - 0.5 * v->c;
        v->z_open_neg = delta + 0.5 * v->c;
    } else {
        v->z_open_pos = 1.0;
        v->z_open_neg = 1.0;
    }
}

void model_event_update(Variables *v, ModelEventInfo *info)
{
    int side;
    (void)info; /* no time events, no state jumps */
    if (v->contact_model != 1) return;
    side = side_of(deflection(v), v->c);
    if (side != v->contact_side) {
        v->contact_side = side;
        v->n_switch += 1;
        v->t_switch = v->time;
    }
}
