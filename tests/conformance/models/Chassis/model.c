/* Conformance model: the sprung mass of a quarter truck (deviations from equilibrium). */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->x = v->x0; v->v = 0.0; }
void model_calculate(Variables *v)
{
    v->der_x = v->v;
    v->der_v = v->F / v->m_s;
    v->pos = v->x;
    v->vel = v->v;
}
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
