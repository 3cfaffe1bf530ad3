/* Conformance model: the unsprung mass of a quarter truck (deviations from equilibrium). */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->x = 0.0; v->v = 0.0; }
void model_calculate(Variables *v)
{
    v->F = v->k_s * (v->x - v->pos_s) + v->c_s * (v->v - v->vel_s);
    v->der_x = v->v;
    v->der_v = (-v->F - v->k_t * v->x) / v->m_u;
}
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
