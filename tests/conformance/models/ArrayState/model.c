/* Conformance model (FMI 3.0 only): an array state, der(x) = A x + B u, x of size 3. */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v)
{
    int i;
    for (i = 0; i < 3; i++) v->x[i] = v->x0[i];
}
void model_calculate(Variables *v)
{
    int i, j;
    for (i = 0; i < 3; i++) {
        v->der_x[i] = v->B[i] * v->u;
        for (j = 0; j < 3; j++) v->der_x[i] += v->A[3 * i + j] * v->x[j];
    }
}
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
