/* Conformance model: terminates the simulation at the state event x = x_stop. */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->x = 0.0; }
void model_calculate(Variables *v) { v->der_x = v->u; v->z = v->x - v->x_stop; }
void model_event_update(Variables *v, ModelEventInfo *info)
{
    if (v->x >= v->x_stop) info->terminate = 1;
}
