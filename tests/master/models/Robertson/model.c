/* Test model: Robertson's stiff kinetics (H. H. Robertson 1966), y(0) = (1, 0, 0). */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }

void model_initialize(Variables *v)
{
    v->y1 = 1.0;
    v->y2 = 0.0;
    v->y3 = 0.0;
}

void model_calculate(Variables *v)
{
    double a = v->k1 * v->y1, b = v->k3 * v->y2 * v->y3, c = v->k2 * v->y2 * v->y2;
    v->der_y1 = -a + b;
    v->der_y2 = a - b - c;
    v->der_y3 = c;
}

void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
