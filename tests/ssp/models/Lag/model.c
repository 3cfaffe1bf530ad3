/* Test model of the SSP tests: first-order lag tau dx/dt = b u + d - x, output x
   (no direct feedthrough), x(t0) = x0. */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->x = v->x0; }
void model_calculate(Variables *v) { v->der_x = (v->b * v->u + v->d - v->x) / v->tau; }
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
