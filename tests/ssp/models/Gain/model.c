/* Test model of the SSP tests: y = k u + c (direct feedthrough, no state). */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { (void)v; }
void model_calculate(Variables *v) { v->y = v->k * v->u + v->c; }
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
