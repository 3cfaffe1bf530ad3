/* Conformance model (FMI 3.0 only): each FMI 3.0 type in and out (y = u + 1). */
#include <string.h>
#include "model_api.h"

int model_check(const Variables *v, char *msg, size_t len) { (void)v; (void)msg; (void)len; return 0; }
void model_initialize(Variables *v) { (void)v; }
void model_calculate(Variables *v)
{
    size_t i, n = strlen(v->name);
    v->y_f32 = (float)(v->u_f32 + 1);
    v->y_i8 = (int8_t)(v->u_i8 + 1);
    v->y_u8 = (uint8_t)(v->u_u8 + 1);
    v->y_i16 = (int16_t)(v->u_i16 + 1);
    v->y_u16 = (uint16_t)(v->u_u16 + 1);
    v->y_u32 = (uint32_t)(v->u_u32 + 1);
    v->y_i64 = (int64_t)(v->u_i64 + 1);
    v->y_u64 = (uint64_t)(v->u_u64 + 1);
    v->blob_out.size = v->blob.size;
    for (i = 0; i < v->blob.size; i++) v->blob_out.data[i] = (unsigned char)(v->blob.data[i] + 1);
    for (i = 0; i < n; i++) v->name_out[i] = v->name[n - 1 - i];
    v->name_out[n] = '\0';
}
void model_event_update(Variables *v, ModelEventInfo *info) { (void)v; (void)info; }
