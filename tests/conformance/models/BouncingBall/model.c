/* Conformance model: a bouncing ball (state events).  While flying dh/dt = v,
 * dv/dt = -g; when h crosses 0 downwards the velocity is reversed, v <- -e v; a rebound
 * slower than v_min leaves the ball at rest (h = v = 0). */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }

void model_initialize(Variables *v)
{
    v->h = v->h0;
    v->v = 0.0;
    v->bounces = 0;
    v->resting = 0;
}

void model_calculate(Variables *v)
{
    v->der_h = v->resting ? 0.0 : v->v;
    v->der_v = v->resting ? 0.0 : -v->g;
    v->z = v->resting ? 1.0 : v->h;
}

void model_event_update(Variables *v, ModelEventInfo *info)
{
    if (v->resting || v->h > 0.0 || v->v >= 0.0) return;
    v->bounces += 1;
    v->v = -v->e * v->v;
    if (v->v < v->v_min) {
        v->resting = 1;
        v->v = 0.0;
    }
    v->h = 0.0;
    info->states_changed = 1;
    info->values_changed = 1;
}
