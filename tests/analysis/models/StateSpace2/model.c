/* dx/dt = A x + B u + w, A = [[a11, a12], [a21, a22]], B = [b1, b2]; the inputs are
   held over each communication step (the master's zero-order hold). */
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len)
{
    (void)v; (void)msg; (void)len;
    return 0;
}
void model_initialize(Variables *v) { v->x1 = v->x1_0; v->x2 = v->x2_0; }
void model_calculate(Variables *v)
{
    v->der_x1 = v->a11 * v->x1 + v->a12 * v->x2 + v->b1 * v->u + v->w1;
    v->der_x2 = v->a21 * v->x1 + v->a22 * v->x2 + v->b2 * v->u + v->w2;
}
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
