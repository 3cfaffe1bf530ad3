/* Conformance model: the Stair model (time events at k * period) whose FMI 3 Co-Simulation
 * instantiation refuses eventModeUsed although it declares hasEventMode. */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { v->counter = 0; v->level = 0.0; v->x = 0.0; }
void model_calculate(Variables *v) { v->der_x = v->level; }
void model_event_update(Variables *v, ModelEventInfo *info)
{
    double next = (v->counter + 1) * v->period;
    if (v->time >= next) {
        v->counter += 1;
        v->level = v->counter;
        info->values_changed = 1;
        next = (v->counter + 1) * v->period;
    }
    info->next_event_time = next;
}
