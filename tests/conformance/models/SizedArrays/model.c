/* Conformance model (FMI 3.0 only): arrays whose size is the structural parameter n
 * (the C storage is sized by n's start value, which the build fixes). */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->z = 0.0; }
void model_calculate(Variables *v)
{
    uint64_t i;
    v->der_z = 0.0;
    for (i = 0; i < v->n; i++) {
        v->y[i] = v->g * v->u[i] + v->c[i];
        v->der_z += v->u[i];
    }
}
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
