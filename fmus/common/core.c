/* The FMI-version-free core: see core.h. */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "solver.h"

/* The model's sizes: data of its model_vars.c (MODEL_INFO), so that this file is the
 * same for every model. */
#define NX MODEL_INFO.nx
#define NZ MODEL_INFO.nz
#define NU MODEL_INFO.nu
#define N_VARS MODEL_INFO.n_vars
#define MAX_VR MODEL_INFO.max_vr

/* The fields every model's Variables has (v: a Variables pointer). */
static double *real_field(const Variables *v, size_t offset)
{
    return (double *)((char *)(Variables *)v + offset);
}
#define V_TIME(v) (*real_field((v), MODEL_INFO.time_offset))
#define V_REL_TOL(v) (*real_field((v), MODEL_INFO.rel_tol_offset))
#define V_ABS_TOL(v) (*real_field((v), MODEL_INFO.abs_tol_offset))
#define V_MAX_STEP(v) (*real_field((v), MODEL_INFO.max_step_offset))

#define ANY_MODE (MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_EVENT | MODE_CONT | \
                  MODE_TERMINATED | MODE_ERROR)
#define GET_MODES (MODE_INIT | MODE_STEP | MODE_EVENT | MODE_CONT | MODE_TERMINATED | MODE_ERROR)

static const char *mode_name(int mode)
{
    switch (mode) {
    case MODE_INSTANTIATED: return "Instantiated";
    case MODE_INIT: return "Initialization Mode";
    case MODE_STEP: return "Step Mode";
    case MODE_EVENT: return "Event Mode";
    case MODE_CONT: return "Continuous-Time Mode";
    case MODE_TERMINATED: return "Terminated";
    default: return "Error";
    }
}

void core_log(Instance *inst, Status status, const char *category, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    if (!inst || !inst->log_fn) return;
    if (status < ST_WARNING && !inst->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->log_fn(inst, status, category, buf);
}

void core_format_token(char *msg, size_t len, const char *prefix, const char *given)
{
    char tok[128];
    size_t i;
    if (!given) given = "NULL";
    for (i = 0; given[i] && i < sizeof tok - 1; i++) tok[i] = given[i] == '%' ? '?' : given[i];
    tok[i] = '\0';
    snprintf(msg, len, "%s%s: expected %s.", prefix, tok, MODEL_INFO.guid);
}

int core_bad_mode(Instance *inst, const char *function, int allowed)
{
    if (inst->s->mode & allowed) return 0;
    core_log(inst, ST_ERROR, "logStatusError", "%s: Illegal call sequence: not allowed in %s.",
             function, mode_name(inst->s->mode));
    return 1;
}

int core_null_arg(Instance *inst, const char *function, const char *arg, const void *p, size_t n)
{
    if (p != NULL || n == 0) return 0;
    core_log(inst, ST_ERROR, "logStatusError", "%s: argument %s must not be NULL.", function, arg);
    return 1;
}

/* ---------------------------------------------------------------- variables */

/* Keep a copy of the state block (a set that fails is undone with restore_state). */
static void save_state(Instance *inst) { memcpy(inst->saved, inst->s, inst->layout.size); }
static void restore_state(Instance *inst) { memcpy(inst->s, inst->saved, inst->layout.size); }

/* Bytes of one element of a numeric type (0 for Boolean, String, Binary). */
static size_t elem_size(VarType t)
{
    switch (t) {
    case VT_REAL: return sizeof(double);
    case VT_INTEGER: return sizeof(int32_t);
    case VT_FLOAT32: return sizeof(float);
    case VT_INT8: case VT_UINT8: return 1;
    case VT_INT16: case VT_UINT16: return 2;
    case VT_UINT32: return 4;
    case VT_INT64: case VT_UINT64: return 8;
    default: return 0;
    }
}

/* Element k of a numeric field as a double (for range checks). */
static double elem_get(VarType t, const void *field, size_t k)
{
    const char *p = (const char *)field + k * elem_size(t);
    switch (t) {
    case VT_REAL: return *(const double *)p;
    case VT_INTEGER: return *(const int32_t *)p;
    case VT_FLOAT32: return *(const float *)p;
    case VT_INT8: return *(const int8_t *)p;
    case VT_UINT8: return *(const uint8_t *)p;
    case VT_INT16: return *(const int16_t *)p;
    case VT_UINT16: return *(const uint16_t *)p;
    case VT_UINT32: return *(const uint32_t *)p;
    case VT_INT64: return (double)*(const int64_t *)p;
    case VT_UINT64: return (double)*(const uint64_t *)p;
    default: return 0.0;
    }
}

/* Store x into element k of a numeric field (x is a start value, of the field's type). */
static void elem_put(VarType t, void *field, size_t k, double x)
{
    char *p = (char *)field + k * elem_size(t);
    switch (t) {
    case VT_REAL: *(double *)p = x; break;
    case VT_INTEGER: *(int32_t *)p = (int32_t)x; break;
    case VT_FLOAT32: *(float *)p = (float)x; break;
    case VT_INT8: *(int8_t *)p = (int8_t)x; break;
    case VT_UINT8: *(uint8_t *)p = (uint8_t)x; break;
    case VT_INT16: *(int16_t *)p = (int16_t)x; break;
    case VT_UINT16: *(uint16_t *)p = (uint16_t)x; break;
    case VT_UINT32: *(uint32_t *)p = (uint32_t)x; break;
    case VT_INT64: *(int64_t *)p = (int64_t)x; break;
    case VT_UINT64: *(uint64_t *)p = (uint64_t)x; break;
    default: break;
    }
}

static void set_start_values(Variables *v)
{
    size_t i, k;
    memset(v, 0, MODEL_INFO.vars_size);
    for (i = 0; i < N_VARS; i++) {
        const VarInfo *vi = &MODEL_VARS[i];
        char *p = (char *)v + vi->offset;
        if (!vi->has_start) continue;
        if (vi->type == VT_BOOLEAN) {
            *(int *)p = vi->start != 0.0;
        } else if (vi->type == VT_STRING) {
            strncpy(p, vi->start_text, TEXT_CAPACITY - 1);
        } else if (vi->type == VT_BINARY) {
            BinaryValue *b = (BinaryValue *)p;
            b->size = vi->start_size;
            memcpy(b->data, vi->start_text, vi->start_size);
        } else {
            for (k = 0; k < vi->count; k++)
                elem_put(vi->type, p, k, vi->start_values ? vi->start_values[k] : vi->start);
        }
    }
}

static const VarInfo *lookup(Instance *inst, const char *fn, unsigned int vr, VarType type)
{
    static const char *type_names[] = {"Real/Float64", "Integer/Int32", "Boolean", "Float32",
                                       "Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64",
                                       "UInt64", "String", "Binary"};
    const VarInfo *vi;
    if (vr > MAX_VR || MODEL_VR_INDEX[vr] < 0) {
        core_log(inst, ST_ERROR, "logStatusError", "%s: unknown value reference %u.", fn, vr);
        return NULL;
    }
    vi = &MODEL_VARS[MODEL_VR_INDEX[vr]];
    if (vi->type != type) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: variable %s (value reference %u) is of type %s, not %s.", fn, vi->name, vr,
                 type_names[vi->type], type_names[type]);
        return NULL;
    }
    return vi;
}

static double *input_ptr(Variables *v, int i) { return (double *)((char *)v + MODEL_U_OFFSET[i]); }

/* Index of vr in MODEL_U_VR (the continuous Real inputs), -1 if it is not one. */
static int input_slot(unsigned int vr)
{
    int i;
    for (i = 0; i < NU; i++) if (MODEL_U_VR[i] == vr) return i;
    return -1;
}

/* Restart the polynomial of input i at the current time from value. */
static void anchor_input(Instance *inst, int i, double value)
{
    inst->u_ref[i] = value;
    inst->u_tref[i] = V_TIME(inst->v);
}

/* The inputs that have a derivative, at time t (a stage or output time of the solver);
 * none when core_do_step found every derivative 0 (inputs_move). */
static void apply_inputs(Instance *inst, double t)
{
    int i;
    if (!inst->inputs_move) return;
    for (i = 0; i < NU; i++) {
        if (inst->u_der[i] != 0.0)
            *input_ptr(inst->v, i) = inst->u_ref[i] + inst->u_der[i] * (t - inst->u_tref[i]);
    }
}

/* After a set of vr (any type): a continuous Real input restarts from the value set; its
 * derivative stays (a value set stays until the next set, FMI 2 says nothing else). */
static void input_was_set(Instance *inst, unsigned int vr, double value)
{
    int i = input_slot(vr);
    if (i >= 0) anchor_input(inst, i, value);
}

static double *state_ptr(Variables *v, int i) { return (double *)((char *)v + MODEL_X_OFFSET[i]); }
static double *der_ptr(Variables *v, int i) { return (double *)((char *)v + MODEL_DX_OFFSET[i]); }
static double *ind_ptr(Variables *v, int i) { return (double *)((char *)v + MODEL_Z_OFFSET[i]); }

void core_update(Instance *inst)
{
    if (!inst->s->dirty) return;
    if (inst->s->mode & (MODE_INSTANTIATED | MODE_INIT)) model_initialize(inst->v);
    model_calculate(inst->v);
    inst->s->dirty = 0;
}

/* Can vi be set in the current mode?  Logs and returns 0 if not. */
static int settable(Instance *inst, const char *fn, const VarInfo *vi)
{
    int allowed = 0;
    if (vi->causality == CA_INPUT) {
        /* Model Exchange: a discrete input changes only at an event (FMI 2.0 3.2.3,
         * FMI 3.0 3.2.2), so it cannot be set in Continuous-Time Mode */
        allowed = MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_EVENT
                  | (vi->variability == VA_CONTINUOUS ? MODE_CONT : 0);
    } else if (vi->causality == CA_PARAMETER && vi->variability == VA_FIXED) {
        allowed = MODE_INSTANTIATED | MODE_INIT;
    } else if (vi->causality == CA_PARAMETER && vi->variability == VA_TUNABLE) {
        allowed = MODE_INSTANTIATED | MODE_INIT | MODE_STEP | MODE_EVENT;
    } else {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: variable %s (value reference %u) cannot be set: it is not an input or a "
                 "parameter.", fn, vi->name, vi->vr);
        return 0;
    }
    if (!(inst->s->mode & allowed)) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: Illegal call sequence: variable %s (value reference %u) cannot be set in %s.",
                 fn, vi->name, vi->vr, mode_name(inst->s->mode));
        return 0;
    }
    return 1;
}

static int check_range(Instance *inst, const char *fn, const VarInfo *vi, double x)
{
    if (isnan(x) || isinf(x)) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: variable %s (value reference %u): value %.16g is not finite.", fn, vi->name,
                 vi->vr, x);
        return 0;
    }
    if (x < vi->min || x > vi->max) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: variable %s (value reference %u): value %.16g is outside [%.16g, %.16g].", fn,
                 vi->name, vi->vr, x, vi->min, vi->max);
        return 0;
    }
    return 1;
}

/* Generic checks of the solver settings and of every Real value of v, then (with_model)
 * the model's. */
static int check_vars(Instance *inst, const char *fn, const Variables *v, int with_model)
{
    char msg[512];
    size_t i;
    for (i = 0; i < N_VARS; i++) {
        const VarInfo *vi = &MODEL_VARS[i];
        size_t k;
        if (vi->causality != CA_PARAMETER && vi->causality != CA_INPUT) continue;
        if (elem_size(vi->type) == 0) continue;
        for (k = 0; k < vi->count; k++)
            if (!check_range(inst, fn, vi, elem_get(vi->type, (const char *)v + vi->offset, k)))
                return 0;
    }
    if (!with_model) return 1;
    if (!(V_REL_TOL(v) > 0) || !(V_ABS_TOL(v) > 0) || !(V_MAX_STEP(v) > 0)) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: solver settings must be > 0: rel_tol = %.16g, abs_tol = %.16g, "
                 "max_step = %.16g.", fn, V_REL_TOL(v), V_ABS_TOL(v), V_MAX_STEP(v));
        return 0;
    }
    msg[0] = '\0';
    if (model_check(v, msg, sizeof msg) != 0) {
        core_log(inst, ST_ERROR, "logStatusError", "%s: invalid parameter: %s", fn, msg);
        return 0;
    }
    return 1;
}

static int check_all(Instance *inst, const char *fn) { return check_vars(inst, fn, inst->v, 1); }

/* Every Real variable of v finite?  Logs the first one that is not. */
static int check_finite_values(Instance *inst, const char *fn, const Variables *v,
                               const char *hint)
{
    size_t i;
    for (i = 0; i < N_VARS; i++) {
        const VarInfo *vi = &MODEL_VARS[i];
        double x;
        if (vi->type != VT_REAL) continue;
        x = *(const double *)((const char *)v + vi->offset);
        if (isnan(x) || isinf(x)) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "%s: variable %s (value reference %u) = %.16g is not finite%s", fn,
                     vi->name, vi->vr, x, hint);
            return 0;
        }
    }
    return 1;
}

/* A Real value that is NaN or infinite is not returned with OK: Discard with a message
 * (the parameters, start values, inputs or states are outside what the model can
 * evaluate; FMI 2.0, 2.1.3 and FMI 3.0, 2.2.3 on Discard).  The values are written.
 * A model built with [model] pass_non_finite_outputs = true (test models of an
 * importer's checks) returns its outputs as computed. */
static Status finite_or_discard(Instance *inst, const char *fn, const unsigned int vr[],
                                size_t n, const double value[])
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (isnan(value[i]) || isinf(value[i])) {
            const VarInfo *vi = &MODEL_VARS[MODEL_VR_INDEX[vr[i]]];
            if (MODEL_INFO.pass_non_finite_outputs && vi->causality == CA_OUTPUT) continue;
            core_log(inst, ST_DISCARD, "logStatusDiscard",
                     "%s: variable %s (value reference %u) = %.16g is not finite at t = %.16g: "
                     "the parameters, start values, inputs or states are outside what the "
                     "model can evaluate.", fn, vi->name, vi->vr, value[i], V_TIME(inst->v));
            return ST_DISCARD;
        }
    }
    return ST_OK;
}

static Status no_check(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       const int value[])
{
    (void)inst; (void)fn; (void)vr; (void)n; (void)value;
    return ST_OK;
}

#define DEFINE_GET(NAME, CTYPE, VT, FIELDTYPE, CHECK)                                           \
    Status NAME(Instance *inst, const char *fn, const unsigned int vr[], size_t n, CTYPE value[]) \
    {                                                                                           \
        size_t i;                                                                               \
        if (core_bad_mode(inst, fn, GET_MODES)) return ST_ERROR;                                \
        if (core_null_arg(inst, fn, "valueReferences", vr, n) ||                               \
            core_null_arg(inst, fn, "values", value, n))                                        \
            return ST_ERROR;                                                                    \
        core_update(inst);                                                                      \
        for (i = 0; i < n; i++) {                                                               \
            const VarInfo *vi = lookup(inst, fn, vr[i], VT);                                    \
            if (!vi) return ST_ERROR;                                                           \
            value[i] = (CTYPE) * (const FIELDTYPE *)((const char *)inst->v + vi->offset);    \
        }                                                                                       \
        return CHECK(inst, fn, vr, n, value);                                                   \
    }

DEFINE_GET(core_get_real, double, VT_REAL, double, finite_or_discard)
DEFINE_GET(core_get_int, int, VT_INTEGER, int32_t, no_check)
DEFINE_GET(core_get_bool, int, VT_BOOLEAN, int, no_check)

/* Set with checks; a tunable parameter changed during simulation is validated with the
 * model's check and reverted if invalid. */
#define DEFINE_SET(NAME, CTYPE, VT, FIELDTYPE, CONVERT)                                        \
    Status NAME(Instance *inst, const char *fn, const unsigned int vr[], size_t n,            \
                const CTYPE value[])                                                           \
    {                                                                                          \
        size_t i;                                                                              \
        int tunable_changed = 0;                                                               \
        if (core_bad_mode(inst, fn, ANY_MODE & ~(MODE_TERMINATED | MODE_ERROR))) return ST_ERROR; \
        if (core_null_arg(inst, fn, "valueReferences", vr, n) ||                              \
            core_null_arg(inst, fn, "values", value, n))                                       \
            return ST_ERROR;                                                                   \
        save_state(inst);                                                                       \
        for (i = 0; i < n; i++) {                                                              \
            const VarInfo *vi = lookup(inst, fn, vr[i], VT);                                   \
            FIELDTYPE *p;                                                                      \
            if (!vi || !settable(inst, fn, vi)) { restore_state(inst); return ST_ERROR; }         \
            if (VT != VT_BOOLEAN && !check_range(inst, fn, vi, (double)value[i])) {            \
                restore_state(inst);                                                               \
                return ST_ERROR;                                                               \
            }                                                                                  \
            p = (FIELDTYPE *)((char *)inst->v + vi->offset);                                \
            *p = CONVERT(value[i]);                                                            \
            if (VT == VT_REAL) input_was_set(inst, vi->vr, (double)*p);                    \
            if (vi->vr == MODEL_INFO.rel_tol_vr) inst->s->rel_tol_set = 1;                                 \
            if (vi->causality == CA_PARAMETER && (inst->s->mode & (MODE_STEP | MODE_EVENT)))    \
                tunable_changed = 1;                                                           \
        }                                                                                      \
        if (tunable_changed && !check_all(inst, fn)) { restore_state(inst); return ST_ERROR; }    \
        inst->s->dirty = 1;                                                                     \
        return ST_OK;                                                                          \
    }

#define AS_IS(x) (x)
#define AS_BOOL(x) ((x) != 0)
DEFINE_SET(core_set_real, double, VT_REAL, double, AS_IS)
DEFINE_SET(core_set_int, int, VT_INTEGER, int32_t, (int32_t)AS_IS)
DEFINE_SET(core_set_bool, int, VT_BOOLEAN, int, AS_BOOL)

/* ---------------------------------------------------------------- life cycle */

/* Round n up to a multiple of a. */
static size_t round_up(size_t n, size_t a) { return (n + a - 1) / a * a; }

struct double_align { char c; double d; };

/* The layout of a state block of this model (see CoreLayout). */
static CoreLayout core_layout(void)
{
    CoreLayout L;
    size_t da = offsetof(struct double_align, d);
    size_t va = MODEL_INFO.vars_align > 0 ? MODEL_INFO.vars_align : 1;
    L.vars = round_up(sizeof(CoreState), va);
    L.z_prev = round_up(L.vars + MODEL_INFO.vars_size, da);
    L.u_der = L.z_prev + (size_t)NZ * sizeof(double);
    L.u_ref = L.u_der + (size_t)NU * sizeof(double);
    L.u_tref = L.u_ref + (size_t)NU * sizeof(double);
    L.size = round_up(L.u_tref + (size_t)NU * sizeof(double), da);
    return L;
}

/* Point the instance at the parts of its state block. */
static void point_into_block(Instance *inst)
{
    char *b = (char *)inst->s;
    inst->v = (Variables *)(b + inst->layout.vars);
    inst->z_prev = (double *)(b + inst->layout.z_prev);
    inst->u_der = (double *)(b + inst->layout.u_der);
    inst->u_ref = (double *)(b + inst->layout.u_ref);
    inst->u_tref = (double *)(b + inst->layout.u_tref);
}

/* The Co-Simulation step's arrays in inst->work, each of at least one element: x, xn,
 * err, the stages K[0..6] and their scratch (nx each), then the root finder's state (nx),
 * the indicators after a step and the root finder's (nz each). */
#define WORK_NX 12
#define WORK_NZ 2

static size_t work_doubles(void)
{
    return WORK_NX * (size_t)(NX > 0 ? NX : 1) + WORK_NZ * (size_t)(NZ > 0 ? NZ : 1);
}


double core_time(const Instance *inst) { return V_TIME(inst->v); }

int core_init(Instance *inst, const char *name, Kind kind, int logging_on, CoreLogFn log_fn)
{
    size_t len = strlen(name ? name : "");
    memset(inst, 0, sizeof *inst);
    inst->layout = core_layout();
    inst->name = (char *)malloc(len + 1);
    inst->s = (CoreState *)malloc(inst->layout.size);
    inst->saved = (unsigned char *)malloc(inst->layout.size);
    inst->work = (double *)malloc(work_doubles() * sizeof(double));
    if (!inst->name || !inst->s || !inst->saved || !inst->work) {
        core_free(inst);
        return 0;
    }
    memcpy(inst->name, name ? name : "", len + 1);
    point_into_block(inst);
    inst->kind = kind;
    inst->logging_on = logging_on;
    inst->log_fn = log_fn;
    core_reset(inst);
    return 1;
}

void core_reset(Instance *inst)
{
    memset(inst->s, 0, inst->layout.size);
    set_start_values(inst->v);
    inst->s->mode = MODE_INSTANTIATED;
    inst->s->dirty = 1;
    inst->s->next_event_time = INFINITY;
}

void core_free(Instance *inst)
{
    if (!inst) return;
    free(inst->name);
    free(inst->s);
    free(inst->saved);
    free(inst->work);
    inst->name = NULL;
    inst->s = NULL;
    inst->saved = NULL;
    inst->work = NULL;
}

Status core_enter_init(Instance *inst, double start_time, int tolerance_defined,
                       double tolerance)
{
    int i;
    if (core_bad_mode(inst, "EnterInitializationMode", MODE_INSTANTIATED)) return ST_ERROR;
    if (isnan(start_time) || isinf(start_time)) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "EnterInitializationMode: startTime = %.16g is not finite.", start_time);
        return ST_ERROR;
    }
    if (tolerance_defined && !(tolerance > 0 && tolerance < 1)) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "EnterInitializationMode: the experiment tolerance = %.16g must be in (0, 1).",
                 tolerance);
        return ST_ERROR;
    }
    if (tolerance_defined && !inst->s->rel_tol_set) V_REL_TOL(inst->v) = tolerance;
    V_TIME(inst->v) = start_time;
    inst->s->start_time = start_time;
    for (i = 0; i < NU; i++) anchor_input(inst, i, *input_ptr(inst->v, i));
    inst->s->mode = MODE_INIT;
    inst->s->dirty = 1;
    return ST_OK;
}

static void eval_indicators(Instance *inst, double z[])
{
    int i;
    for (i = 0; i < NZ; i++) z[i] = *ind_ptr(inst->v, i);
}

Status core_exit_init(Instance *inst)
{
    ModelEventInfo info;
    if (core_bad_mode(inst, "ExitInitializationMode", MODE_INIT)) return ST_ERROR;
    if (!check_all(inst, "ExitInitializationMode")) return ST_ERROR;
    model_initialize(inst->v);
    model_calculate(inst->v);
    if (!check_finite_values(inst, "ExitInitializationMode", inst->v,
                             " after initialization: the parameters or start values are too "
                             "extreme for the model (still in Initialization Mode).")) {
        inst->s->dirty = 1;
        return ST_ERROR;
    }
    if (inst->kind == KIND_CS && !inst->cs_event_mode) {
        memset(&info, 0, sizeof info);
        info.next_event_time = INFINITY;
        model_event_update(inst->v, &info);
        inst->s->next_event_time = info.next_event_time;
        model_calculate(inst->v);
        eval_indicators(inst, inst->z_prev);
        inst->s->z_valid = 1;
        inst->s->mode = MODE_STEP;
    } else {
        inst->s->mode = MODE_EVENT;
    }
    inst->s->dirty = 0;
    return ST_OK;
}

/* ---------------------------------------------------------------- Co-Simulation */

static void rhs(void *ctx, double t, const double x[], double dx[])
{
    Instance *inst = (Instance *)ctx;
    int i;
    V_TIME(inst->v) = t;
    apply_inputs(inst, t);
    for (i = 0; i < NX; i++) *state_ptr(inst->v, i) = x[i];
    model_calculate(inst->v);
    for (i = 0; i < NX; i++) dx[i] = *der_ptr(inst->v, i);
}

static void load_states(Instance *inst, double t, const double x[])
{
    int i;
    V_TIME(inst->v) = t;
    apply_inputs(inst, t);
    for (i = 0; i < NX; i++) *state_ptr(inst->v, i) = x[i];
    model_calculate(inst->v);
}

/* A sign change of an event indicator: zero counts as negative. */
static int crossed(double a, double b) { return (a > 0.0) != (b > 0.0); }

/* Illinois root finding of indicator iz on the dense output over [0, 1]; returns theta of
 * the right end of the final bracket (on the far side of the crossing). */
static double locate_root(Instance *inst, int iz, double t, double h, const double x[],
                          const Dp5Stages *st, double zl, double zr, double tol)
{
    double tl = 0.0, tr = 1.0;
    double *y = inst->work + (WORK_NX - 1) * (size_t)(NX > 0 ? NX : 1);
    double *z = inst->work + WORK_NX * (size_t)(NX > 0 ? NX : 1) + (size_t)(NZ > 0 ? NZ : 1);
    int side = 0, it;
    for (it = 0; it < 200 && (tr - tl) * h > tol; it++) {
        double th = (tl * zr - tr * zl) / (zr - zl);
        double g;
        if (!(th > tl && th < tr)) th = 0.5 * (tl + tr);
        /* keep the bracket shrinking from both sides */
        if (it % 8 == 7) th = 0.5 * (tl + tr);
        dp5_dense(NX, h, x, st, th, y);
        load_states(inst, t + th * h, y);
        eval_indicators(inst, z);
        g = z[iz];
        if (crossed(zl, g)) {
            tr = th;
            zr = g;
            if (side == 1) zl *= 0.5;
            side = 1;
        } else {
            tl = th;
            zl = g;
            if (side == -1) zr *= 0.5;
            side = -1;
        }
    }
    return tr;
}

static int all_finite(const double x[], int n)
{
    int i;
    for (i = 0; i < n; i++) if (isnan(x[i]) || isinf(x[i])) return 0;
    return 1;
}

/* Returns non-zero if the model asks to terminate. */
static int handle_event(Instance *inst)
{
    ModelEventInfo info;
    memset(&info, 0, sizeof info);
    info.next_event_time = INFINITY;
    model_calculate(inst->v);
    model_event_update(inst->v, &info);
    inst->s->next_event_time = info.next_event_time;
    model_calculate(inst->v);
    eval_indicators(inst, inst->z_prev);
    inst->s->n_events++;
    return info.terminate;
}

/* The model asked to terminate at its event at time t (handle_event left the values
 * after the event in the instance): end the step there. */
static Status end_terminated(Instance *inst, double t)
{
    inst->s->dirty = 0;
    inst->s->terminated = 1;
    core_log(inst, ST_OK, "logEvents",
             "DoStep: the model terminated the simulation at t = %.16g.", t);
    return ST_DISCARD;
}

/* Refuse a doStep that cannot start: wrong mode, non-finite or non-positive step size,
 * a communication point that is not finite or not the FMU's time, a step needing more
 * internal steps than CORE_MAX_STEPS_PER_DOSTEP. */
static int bad_step_request(Instance *inst, double tc, double H)
{
    const Variables *v = inst->v;
    double tol_t, n_min;
    if (core_bad_mode(inst, "DoStep", MODE_STEP)) return 1;
    if (!(H > 0) || isinf(H)) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "DoStep: communicationStepSize = %.16g must be > 0 and finite.", H);
        return 1;
    }
    tol_t = 1e-9 * fmax(1.0, fabs(V_TIME(v)));
    if (isnan(tc) || isinf(tc) || fabs(tc - V_TIME(v)) > tol_t) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "DoStep: expected currentCommunicationPoint = %.16g but was %.16g.", V_TIME(v),
                 tc);
        return 1;
    }
    n_min = NX > 0 ? H / V_MAX_STEP(v) : 0.0;
    if (isinf(tc + H) || n_min > CORE_MAX_STEPS_PER_DOSTEP) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "DoStep: communicationStepSize = %.16g at t = %.16g needs at least %.3g internal "
                 "steps of max_step = %.3g (the limit is %.3g per doStep): use shorter "
                 "communication steps or a larger max_step.", H, tc, n_min, V_MAX_STEP(v),
                 CORE_MAX_STEPS_PER_DOSTEP);
        return 1;
    }
    return 0;
}

/* The work one doStep may do (internal steps, events): see core.h. */
static unsigned long step_budget(const Variables *v, double H)
{
    double n = NX > 0 ? ceil(H / V_MAX_STEP(v)) : 0.0;
    return CORE_STEP_BUDGET + (unsigned long)(CORE_STEPS_PER_MAX_STEP * n);
}

/* End a doStep in Error at t (states x): the instance goes to Error mode. */
static Status step_failed(Instance *inst, double t, const double x[])
{
    load_states(inst, t, x);
    inst->s->mode = MODE_ERROR;
    return ST_ERROR;
}

/* Event mode: does the step stop at an event at t (left to the importer's Event Mode)?
 * Before the end of the step only with early return; an event inside is handled here. */
static int stops_at_event(const Instance *inst, double t, double t_end)
{
    return inst->cs_event_mode && (inst->cs_early_return || t == t_end);
}

/* Stop the step at the event at t (states x, before the event's update). */
static Status stop_at_event(Instance *inst, double t, const double x[])
{
    load_states(inst, t, x);
    inst->s->dirty = 0;
    inst->event_pending = 1;
    core_log(inst, ST_OK, "logEvents", "DoStep: event at t = %.16g: event handling needed.", t);
    return ST_OK;
}

Status core_do_step(Instance *inst, double tc, double H)
{
    CoreState *s = inst->s;
    Variables *v = inst->v;
    const size_t nx1 = (size_t)(NX > 0 ? NX : 1);
    double *x = inst->work, *xn = x + nx1, *err = xn + nx1;
    double *zn = inst->work + WORK_NX * nx1;
    double t, t_end;
    Dp5Stages st;
    int i, nonfinite = 0, after_rejection = 0;
    unsigned long budget, n_tries = 0, n_rejected = 0, n_events = 0;

    st.k = err + nx1;
    st.y = st.k + 7 * nx1;

    if (bad_step_request(inst, tc, H)) return ST_ERROR;
    if (s->terminated) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "DoStep: the model terminated the simulation at t = %.16g.", V_TIME(v));
        return ST_ERROR;
    }
    core_update(inst);
    inst->inputs_move = 0;
    for (i = 0; i < NU; i++) inst->inputs_move |= inst->u_der[i] != 0.0;
    t = tc;
    t_end = tc + H;
    budget = step_budget(v, H);
    for (i = 0; i < NX; i++) x[i] = *state_ptr(v, i);
    if (!s->z_valid) {
        load_states(inst, t, x);
        eval_indicators(inst, inst->z_prev);
        s->z_valid = 1;
    }

    while (t < t_end) {
        double target = fmin(t_end, s->next_event_time);
        double rem = target - t, h, en, fac, h_min;
        int landing = 0;
        double ev_tol = 1e-12 + 8.0 * DBL_EPSILON * fabs(t);
        if (n_tries >= budget || n_events >= budget) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "DoStep: gave up at t = %.16g of the step [%.16g, %.16g] after %lu internal "
                     "steps (%lu rejected, step size %.3g) and %lu events: the model is too "
                     "stiff here or its values are extreme (check the parameters, start values "
                     "and inputs; rel_tol = %.3g, abs_tol = %.3g).", t, tc, t_end, n_tries,
                     n_rejected, s->h, n_events, V_REL_TOL(v), V_ABS_TOL(v));
            return step_failed(inst, t, x);
        }
        if (rem <= ev_tol) {
            if (s->next_event_time > t + ev_tol) break;  /* at t_end up to rounding */
            /* time event at t */
            if (stops_at_event(inst, t, t_end)) return stop_at_event(inst, t, x);
            load_states(inst, t, x);
            n_events++;
            if (handle_event(inst)) return end_terminated(inst, t);
            for (i = 0; i < NX; i++) x[i] = *state_ptr(v, i);
            if (s->next_event_time <= t) s->next_event_time = INFINITY;
            continue;
        }
        h = s->h > 0 ? s->h : fmin(1e-4, rem);
        h = fmin(h, V_MAX_STEP(v));
        if (NX == 0) h = rem;  /* nothing to integrate: go straight to the target */
        if (h >= rem * (1.0 - 1e-12)) {
            h = rem;
            landing = 1;
        }
        /* smallest step: relative to t, but never more than a small part of the step
         * asked for (a legal tiny step far from t = 0 is integrated), and always one
         * that moves t */
        h_min = fmin(1e-14 * fmax(1.0, fabs(t)), 1e-3 * H);
        if (h < h_min || !(t + h > t)) {
            if (nonfinite) {
                core_log(inst, ST_ERROR, "logStatusError",
                         "DoStep: the derivatives are not finite after t = %.16g (step size "
                         "reduced to %.3g): check the inputs and parameters.", t, h);
            } else {
                core_log(inst, ST_ERROR, "logStatusError",
                         "DoStep: step size %.3g too small at t = %.16g (rel_tol = %.3g, "
                         "abs_tol = %.3g): the model is too stiff here or its values are "
                         "extreme.", h, t, V_REL_TOL(v), V_ABS_TOL(v));
            }
            return step_failed(inst, t, x);
        }
        n_tries++;
        dp5_step(rhs, inst, NX, t, h, x, xn, err, &st);
        en = dp5_error_norm(NX, x, xn, err, V_REL_TOL(v), V_ABS_TOL(v));
        nonfinite = !all_finite(xn, NX) || isnan(en) || isinf(en);
        if (nonfinite) {
            s->h = 0.25 * h;
            s->n_rejected++;
            n_rejected++;
            after_rejection = 1;
            continue;
        }
        fac = dp5_step_factor(en, after_rejection);
        if (en > 1.0) {
            s->h = h * fac;
            s->n_rejected++;
            n_rejected++;
            after_rejection = 1;
            continue;
        }
        after_rejection = 0;
        s->n_steps++;
        if (landing && s->h > 0) s->h = fac >= 1.0 ? fmax(s->h, h * fac) : fmin(s->h, h * fac);
        else s->h = h * fac;

        /* state events */
        if (NZ > 0) {
            double th_min = 2.0;
            load_states(inst, t + h, xn);
            eval_indicators(inst, zn);
            for (i = 0; i < NZ; i++) {
                if (crossed(inst->z_prev[i], zn[i])) {
                    double th = locate_root(inst, i, t, h, x, &st, inst->z_prev[i], zn[i], ev_tol);
                    if (th < th_min) th_min = th;
                }
            }
            if (th_min <= 1.0) {
                double he = th_min * h;
                double t_ev = (th_min == 1.0) ? (landing ? target : t + h) : t + he;
                if (th_min < 1.0) {
                    dp5_step(rhs, inst, NX, t, he, x, xn, err, &st);
                }
                t = t_ev;
                for (i = 0; i < NX; i++) x[i] = xn[i];
                if (stops_at_event(inst, t, t_end)) return stop_at_event(inst, t, x);
                load_states(inst, t, x);
                n_events++;
                if (handle_event(inst)) return end_terminated(inst, t);
                for (i = 0; i < NX; i++) x[i] = *state_ptr(v, i);
                continue;
            }
            for (i = 0; i < NZ; i++) inst->z_prev[i] = zn[i];
        }
        t = landing ? target : t + h;
        for (i = 0; i < NX; i++) x[i] = xn[i];
        if (t >= s->next_event_time) {
            if (stops_at_event(inst, t, t_end)) return stop_at_event(inst, t, x);
            load_states(inst, t, x);
            n_events++;
            if (handle_event(inst)) return end_terminated(inst, t);
            for (i = 0; i < NX; i++) x[i] = *state_ptr(v, i);
        }
    }
    load_states(inst, t_end, x);
    s->dirty = 0;
    return ST_OK;
}

Status core_set_input_derivatives(Instance *inst, const char *fn, const unsigned int vr[],
                                  size_t n, const int order[], const double value[])
{
    size_t i;
    if (inst->kind != KIND_CS) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: Illegal call sequence: instance is not Co-Simulation.", fn);
        return ST_ERROR;
    }
    if (core_bad_mode(inst, fn, MODE_INSTANTIATED | MODE_INIT | MODE_STEP)) return ST_ERROR;
    if (core_null_arg(inst, fn, "valueReferences", vr, n) ||
        core_null_arg(inst, fn, "order", order, n) || core_null_arg(inst, fn, "values", value, n))
        return ST_ERROR;
    for (i = 0; i < n; i++) {  /* check all first: nothing changes on an error */
        const VarInfo *vi = lookup(inst, fn, vr[i], VT_REAL);
        if (!vi) return ST_ERROR;
        if (input_slot(vr[i]) < 0) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "%s: variable %s (value reference %u) is not a continuous Real input: "
                     "only those take input derivatives.", fn, vi->name, vr[i]);
            return ST_ERROR;
        }
        if (order[i] != 1) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "%s: variable %s (value reference %u): derivative order %d %s.", fn,
                     vi->name, vr[i], (int)order[i],
                     order[i] < 1 ? "is not allowed (1 is the first derivative)"
                                  : "is not supported (inputs are interpolated linearly: "
                                    "order 1 only)");
            return ST_ERROR;
        }
        if (isnan(value[i]) || isinf(value[i])) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "%s: variable %s (value reference %u): derivative %.16g is not finite.",
                     fn, vi->name, vr[i], value[i]);
            return ST_ERROR;
        }
    }
    for (i = 0; i < n; i++) {
        int k = input_slot(vr[i]);
        /* the input is continuous: its polynomial restarts from its value now */
        anchor_input(inst, k, *input_ptr(inst->v, k));
        inst->u_der[k] = value[i];
    }
    return ST_OK;
}

Status core_enter_event_mode_cs(Instance *inst)
{
    if (core_bad_mode(inst, "fmi3EnterEventMode", MODE_STEP)) return ST_ERROR;
    inst->event_pending = 0;
    inst->s->mode = MODE_EVENT;
    return ST_OK;
}

Status core_enter_step_mode(Instance *inst)
{
    if (core_bad_mode(inst, "fmi3EnterStepMode", MODE_EVENT)) return ST_ERROR;
    inst->s->dirty = 1;
    core_update(inst);
    eval_indicators(inst, inst->z_prev);
    inst->s->z_valid = 1;
    inst->s->mode = MODE_STEP;
    return ST_OK;
}

/* ---------------------------------------------------------------- Model Exchange */

Status core_set_time(Instance *inst, double t)
{
    if (core_bad_mode(inst, "SetTime", MODE_INSTANTIATED | MODE_INIT | MODE_EVENT | MODE_CONT))
        return ST_ERROR;
    if (isnan(t) || isinf(t)) {
        core_log(inst, ST_ERROR, "logStatusError", "SetTime: time = %.16g is not finite.", t);
        return ST_ERROR;
    }
    V_TIME(inst->v) = t;
    inst->s->dirty = 1;
    return ST_OK;
}

static int check_nx(Instance *inst, const char *fn, const char *what, size_t n, size_t expected)
{
    if (n == expected) return 0;
    core_log(inst, ST_ERROR, "logStatusError", "%s: %s = %lu but the model has %lu.", fn, what,
             (unsigned long)n, (unsigned long)expected);
    return 1;
}

Status core_set_states(Instance *inst, const double x[], size_t nx)
{
    size_t i;
    if (core_bad_mode(inst, "SetContinuousStates", MODE_CONT | MODE_EVENT)) return ST_ERROR;
    if (check_nx(inst, "SetContinuousStates", "nx", nx, NX)) return ST_ERROR;
    if (core_null_arg(inst, "SetContinuousStates", "x", x, nx)) return ST_ERROR;
    for (i = 0; i < nx; i++) {
        if (isnan(x[i]) || isinf(x[i])) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "SetContinuousStates: x[%lu] = %.16g is not finite.", (unsigned long)i,
                     x[i]);
            return ST_ERROR;
        }
    }
    for (i = 0; i < nx; i++) *state_ptr(inst->v, (int)i) = x[i];
    inst->s->dirty = 1;
    return ST_OK;
}

/* Values computed at states the model cannot evaluate: Discard (FMI 2.0, 2.1.3: the
 * importer may retry with a smaller step; FMI 3.0, 2.2.3 alike). */
static Status discard_non_finite(Instance *inst, const char *fn, const char *what,
                                 const double y[], size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (isnan(y[i]) || isinf(y[i])) {
            core_log(inst, ST_DISCARD, "logStatusDiscard",
                     "%s: %s %lu = %.16g is not finite at t = %.16g: the parameters, start "
                     "values or states are outside what the model can evaluate.", fn, what,
                     (unsigned long)i, y[i],
                     V_TIME(inst->v));
            return ST_DISCARD;
        }
    }
    return ST_OK;
}

Status core_get_states(Instance *inst, double x[], size_t nx)
{
    size_t i;
    if (core_bad_mode(inst, "GetContinuousStates", GET_MODES)) return ST_ERROR;
    if (check_nx(inst, "GetContinuousStates", "nx", nx, NX)) return ST_ERROR;
    if (core_null_arg(inst, "GetContinuousStates", "x", x, nx)) return ST_ERROR;
    core_update(inst);
    for (i = 0; i < nx; i++) x[i] = *state_ptr(inst->v, (int)i);
    return discard_non_finite(inst, "GetContinuousStates", "state", x, nx);
}

Status core_get_derivatives(Instance *inst, double dx[], size_t nx)
{
    size_t i;
    if (core_bad_mode(inst, "GetDerivatives", GET_MODES)) return ST_ERROR;
    if (check_nx(inst, "GetDerivatives", "nx", nx, NX)) return ST_ERROR;
    if (core_null_arg(inst, "GetDerivatives", "derivatives", dx, nx)) return ST_ERROR;
    core_update(inst);
    for (i = 0; i < nx; i++) dx[i] = *der_ptr(inst->v, (int)i);
    return discard_non_finite(inst, "GetDerivatives", "derivative", dx, nx);
}

Status core_get_event_indicators(Instance *inst, double z[], size_t nz)
{
    size_t i;
    if (core_bad_mode(inst, "GetEventIndicators", GET_MODES)) return ST_ERROR;
    if (check_nx(inst, "GetEventIndicators", "ni", nz, NZ)) return ST_ERROR;
    if (core_null_arg(inst, "GetEventIndicators", "eventIndicators", z, nz)) return ST_ERROR;
    core_update(inst);
    for (i = 0; i < nz; i++) z[i] = *ind_ptr(inst->v, (int)i);
    return discard_non_finite(inst, "GetEventIndicators", "event indicator", z, nz);
}

Status core_get_nominals(Instance *inst, double x[], size_t nx)
{
    size_t i;
    if (core_bad_mode(inst, "GetNominalsOfContinuousStates", ANY_MODE)) return ST_ERROR;
    if (check_nx(inst, "GetNominalsOfContinuousStates", "nx", nx, NX)) return ST_ERROR;
    if (core_null_arg(inst, "GetNominalsOfContinuousStates", "x_nominal", x, nx)) return ST_ERROR;
    for (i = 0; i < nx; i++) x[i] = MODEL_X_NOMINAL[i];
    return ST_OK;
}

Status core_event_update(Instance *inst, ModelEventInfo *info)
{
    if (core_bad_mode(inst, "NewDiscreteStates", MODE_EVENT)) return ST_ERROR;
    memset(info, 0, sizeof *info);
    info->next_event_time = INFINITY;
    core_update(inst);
    model_event_update(inst->v, info);
    inst->s->next_event_time = info->next_event_time;
    inst->s->n_events++;
    inst->s->dirty = 1;
    return ST_OK;
}

/* ---------------------------------------------------------------- snapshots */

/* A zeroed snapshot: its magic, then a state block of this model. */
static CoreSnapshot *new_snapshot(const Instance *inst)
{
    return (CoreSnapshot *)calloc(1, offsetof(CoreSnapshot, s) + inst->layout.size);
}

/* The double at byte offset off of the state block s. */
static const double *block_doubles(const CoreState *s, size_t off)
{
    return (const double *)((const char *)s + off);
}

Status core_get_snapshot(Instance *inst, void **state)
{
    CoreSnapshot *snap;
    if (core_bad_mode(inst, "GetFMUstate", ANY_MODE)) return ST_ERROR;
    if (core_null_arg(inst, "GetFMUstate", "FMUstate", state, 1)) return ST_ERROR;
    snap = (CoreSnapshot *)*state;
    if (!snap) {
        snap = new_snapshot(inst);
        if (!snap) {
            core_log(inst, ST_ERROR, "logStatusError", "GetFMUstate: out of memory.");
            return ST_ERROR;
        }
    }
    snap->magic = CORE_SNAPSHOT_MAGIC;
    memcpy(&snap->s, inst->s, inst->layout.size);
    *state = snap;
    return ST_OK;
}

static int finite_array(const double a[], int n)
{
    int i;
    for (i = 0; i < n; i++) if (isnan(a[i]) || isinf(a[i])) return 0;
    return 1;
}

/* Is s a state this model can be in?  One mode, the parameters and inputs as a set would
 * accept them (and the model's check after initialization), finite time, states and
 * solver/input bookkeeping.  Logs the first defect as "<fn>: invalid FMU state: ...". */
static int valid_state(Instance *inst, const char *fn, const CoreState *s)
{
    static const int modes[] = {MODE_INSTANTIATED, MODE_INIT, MODE_STEP, MODE_EVENT,
                                MODE_CONT, MODE_TERMINATED, MODE_ERROR};
    const char *bad = NULL;
    const Variables *v = (const Variables *)((const char *)s + inst->layout.vars);
    size_t i;
    int k, one_mode = 0, initialized;
    for (i = 0; i < sizeof modes / sizeof modes[0]; i++) one_mode |= s->mode == modes[i];
    if (!one_mode) bad = "its mode is not one of the FMU's modes";
    else if (isnan(V_TIME(v)) || isinf(V_TIME(v)) || isnan(s->start_time) ||
             isinf(s->start_time))
        bad = "its time is not finite";
    else if (!(s->h >= 0) || isinf(s->h)) bad = "its solver step size is not finite and >= 0";
    else if (isnan(s->next_event_time) || s->next_event_time < -DBL_MAX)
        bad = "its next event time is not a time";
    else if ((s->dirty != 0 && s->dirty != 1) || (s->z_valid != 0 && s->z_valid != 1) ||
             (s->rel_tol_set != 0 && s->rel_tol_set != 1))
        bad = "its flags are not 0 or 1";
    else if (!finite_array(block_doubles(s, inst->layout.z_prev), NZ))
        bad = "its event indicators are not finite";
    else if (!finite_array(block_doubles(s, inst->layout.u_der), NU) ||
             !finite_array(block_doubles(s, inst->layout.u_ref), NU) ||
             !finite_array(block_doubles(s, inst->layout.u_tref), NU))
        bad = "its input derivatives are not finite";
    if (bad) {
        core_log(inst, ST_ERROR, "logStatusError", "%s: invalid FMU state: %s.", fn, bad);
        return 0;
    }
    for (k = 0; k < NX; k++) {
        double x = *state_ptr((Variables *)v, k);
        if (isnan(x) || isinf(x)) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "%s: invalid FMU state: continuous state %d = %.16g is not finite.", fn,
                     k, x);
            return 0;
        }
    }
    initialized = !(s->mode & (MODE_INSTANTIATED | MODE_INIT));
    return check_vars(inst, fn, v, initialized);
}

Status core_set_snapshot(Instance *inst, const void *state)
{
    const CoreSnapshot *snap = (const CoreSnapshot *)state;
    /* allowed in every mode, after an Error too: FMI 2.0, 2.1.3, "If one of the functions
     * returns fmi2Error, it can be tried to restart the simulation from a formerly stored
     * FMU state by calling fmi2SetFMUstate" (FMI 3.0, 2.2.3: "it is possible to restore a
     * previously retrieved FMU state by calling fmi3SetFMUState") */
    if (!snap || snap->magic != CORE_SNAPSHOT_MAGIC) {
        core_log(inst, ST_ERROR, "logStatusError", "SetFMUstate: not an FMU state of %s.",
                 MODEL_INFO.identifier);
        return ST_ERROR;
    }
    /* a state taken in a mode of the other interface would leave this instance there */
    if (snap->s.mode & (inst->kind == KIND_CS ? (MODE_EVENT | MODE_CONT) : MODE_STEP)) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "SetFMUstate: the state is of a %s instance (in %s), this one is %s.",
                 inst->kind == KIND_CS ? "Model Exchange" : "Co-Simulation",
                 mode_name(snap->s.mode),
                 inst->kind == KIND_CS ? "Co-Simulation" : "Model Exchange");
        return ST_ERROR;
    }
    if (!valid_state(inst, "SetFMUstate", &snap->s)) return ST_ERROR;
    memcpy(inst->s, &snap->s, inst->layout.size);
    return ST_OK;
}

Status core_free_snapshot(Instance *inst, void **state)
{
    (void)inst;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return ST_OK;
}

/* The serialized FMU state (fmus/README.md, "The serialized FMU state"):
 *
 *   offset  bytes  content
 *   0       8      "COSIMFMU"
 *   8       4      format version SER_VERSION, unsigned little-endian
 *   12      4      body size (the state block's, CoreLayout.size), unsigned little-endian
 *   16      40     instantiation token, zero padded
 *   56      body   the state block (CoreState, then the model's part: CoreLayout), a
 *                  memory image (this platform's layout)
 *   end-4   4      CRC-32 (IEEE 802.3, as zlib's crc32) of every byte before, little-endian
 *
 * DeSerialize refuses any other size, a header of another format, build or model, and
 * bytes whose CRC-32 does not match (every error of up to 32 consecutive bits, hence
 * every single flipped bit or byte, is detected), before it looks at the body. */
#define SER_MAGIC "COSIMFMU"
#define SER_VERSION 3UL
#define SER_TOKEN 40
#define SER_HEADER (8 + 4 + 4 + SER_TOKEN)
#define SER_CHECK 4

size_t core_serialized_size(void) { return SER_HEADER + core_layout().size + SER_CHECK; }

static void put_u32(unsigned char *p, unsigned long x)
{
    p[0] = (unsigned char)(x & 0xffUL);
    p[1] = (unsigned char)((x >> 8) & 0xffUL);
    p[2] = (unsigned char)((x >> 16) & 0xffUL);
    p[3] = (unsigned char)((x >> 24) & 0xffUL);
}

static unsigned long get_u32(const unsigned char *p)
{
    return (unsigned long)p[0] | (unsigned long)p[1] << 8 | (unsigned long)p[2] << 16 |
           (unsigned long)p[3] << 24;
}

/* CRC-32 of IEEE 802.3 (reflected polynomial 0xEDB88320, initial value and final xor
 * 0xFFFFFFFF): zlib's crc32(). */
static unsigned long crc32_ieee(const unsigned char *p, size_t n)
{
    unsigned long crc = 0xffffffffUL;
    size_t i;
    int k;
    for (i = 0; i < n; i++) {
        crc ^= p[i];
        for (k = 0; k < 8; k++) crc = (crc >> 1) ^ (0xedb88320UL & (0UL - (crc & 1UL)));
    }
    return crc ^ 0xffffffffUL;
}

static void ser_header(unsigned char h[SER_HEADER])
{
    size_t n = strlen(MODEL_INFO.guid);
    memset(h, 0, SER_HEADER);
    memcpy(h, SER_MAGIC, 8);
    put_u32(h + 8, SER_VERSION);
    put_u32(h + 12, (unsigned long)core_layout().size);
    memcpy(h + 16, MODEL_INFO.guid, n < SER_TOKEN ? n : SER_TOKEN);
}

Status core_serialize(Instance *inst, const void *state, unsigned char buf[], size_t size)
{
    const CoreSnapshot *snap = (const CoreSnapshot *)state;
    if (!snap || snap->magic != CORE_SNAPSHOT_MAGIC) {
        core_log(inst, ST_ERROR, "logStatusError", "SerializeFMUstate: not an FMU state.");
        return ST_ERROR;
    }
    if (size != core_serialized_size() || !buf) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "SerializeFMUstate: size = %lu but the serialized state has %lu bytes.",
                 (unsigned long)size, (unsigned long)core_serialized_size());
        return ST_ERROR;
    }
    ser_header(buf);
    memcpy(buf + SER_HEADER, &snap->s, inst->layout.size);
    put_u32(buf + SER_HEADER + inst->layout.size,
            crc32_ieee(buf, SER_HEADER + inst->layout.size));
    return ST_OK;
}

/* The token field of a serialized header as printable text ('%' and non-printable bytes
 * as '?': FMI 2 loggers take the message as a printf format). */
static void header_token(const unsigned char *h, char out[SER_TOKEN + 1])
{
    int i;
    for (i = 0; i < SER_TOKEN && h[16 + i]; i++)
        out[i] = (h[16 + i] >= 32 && h[16 + i] < 127 && h[16 + i] != '%') ? (char)h[16 + i] : '?';
    out[i] = '\0';
}

/* Is buf[0..size) an intact serialized state of this build?  Logs why not. */
static int intact_serialized(Instance *inst, const unsigned char buf[], size_t size)
{
    static const char *fn = "DeSerializeFMUstate";
    unsigned char h[SER_HEADER];
    unsigned long stored, actual;
    char token[SER_TOKEN + 1];
    if (!buf || size < SER_HEADER + SER_CHECK || memcmp(buf, SER_MAGIC, 8) != 0) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: not a serialized state of this FMU (%lu bytes; expected %lu bytes "
                 "starting with \"" SER_MAGIC "\", token %s).", fn, (unsigned long)size,
                 (unsigned long)core_serialized_size(), MODEL_INFO.guid);
        return 0;
    }
    if (get_u32(buf + 12) != size - SER_HEADER - SER_CHECK) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: damaged serialized state: %lu bytes, its header declares %lu (truncated "
                 "or extended).", fn, (unsigned long)size,
                 get_u32(buf + 12) + (unsigned long)(SER_HEADER + SER_CHECK));
        return 0;
    }
    stored = get_u32(buf + size - SER_CHECK);
    actual = crc32_ieee(buf, size - SER_CHECK);
    if (stored != actual) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: damaged serialized state: its CRC-32 is 0x%08lx, its bytes give 0x%08lx.",
                 fn, stored, actual);
        return 0;
    }
    ser_header(h);
    if (memcmp(buf, h, SER_HEADER) != 0 || size != core_serialized_size()) {
        header_token(buf, token);
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: not a serialized state of this FMU (format %lu, token %s, %lu bytes; "
                 "expected format %lu, token %s, %lu bytes): a state of another build or "
                 "model.", fn, get_u32(buf + 8), token, (unsigned long)size, SER_VERSION,
                 MODEL_INFO.guid, (unsigned long)core_serialized_size());
        return 0;
    }
    return 1;
}

Status core_deserialize(Instance *inst, const unsigned char buf[], size_t size, void **state)
{
    CoreSnapshot *snap;
    /* the contents checked in the instance's roll-back copy (aligned, of the size) */
    CoreState *contents = (CoreState *)inst->saved;
    if (core_null_arg(inst, "DeSerializeFMUstate", "FMUstate", state, 1)) return ST_ERROR;
    if (!intact_serialized(inst, buf, size)) return ST_ERROR;
    memcpy(contents, buf + SER_HEADER, inst->layout.size);
    if (!valid_state(inst, "DeSerializeFMUstate", contents)) return ST_ERROR;
    snap = (CoreSnapshot *)*state;
    if (!snap) snap = new_snapshot(inst);
    if (!snap) {
        core_log(inst, ST_ERROR, "logStatusError", "DeSerializeFMUstate: out of memory.");
        return ST_ERROR;
    }
    snap->magic = CORE_SNAPSHOT_MAGIC;
    memcpy(&snap->s, contents, inst->layout.size);
    *state = snap;
    return ST_OK;
}

/* ---------------------------------------------------------------- typed values (FMI 3
 * numeric types and arrays, String, Binary) */

Status core_get_typed(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                      VarType type, void *values, size_t nvalues)
{
    size_t i, at = 0, size = elem_size(type);
    if (core_bad_mode(inst, fn, GET_MODES)) return ST_ERROR;
    if (core_null_arg(inst, fn, "valueReferences", vr, nvr) ||
        core_null_arg(inst, fn, "values", values, nvalues))
        return ST_ERROR;
    core_update(inst);
    for (i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(inst, fn, vr[i], type);
        if (!vi) return ST_ERROR;
        if (at + vi->count > nvalues) break;
        memcpy((char *)values + at * size, (const char *)inst->v + vi->offset,
               vi->count * size);
        at += vi->count;
    }
    if (i < nvr || at != nvalues) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: nValues = %lu does not match the %lu value reference(s) given.", fn,
                 (unsigned long)nvalues, (unsigned long)nvr);
        return ST_ERROR;
    }
    return ST_OK;
}

Status core_set_typed(Instance *inst, const char *fn, const unsigned int vr[], size_t nvr,
                      VarType type, const void *values, size_t nvalues)
{
    size_t i, k, at = 0, size = elem_size(type);
    int tunable_changed = 0;
    if (core_bad_mode(inst, fn, ANY_MODE & ~(MODE_TERMINATED | MODE_ERROR))) return ST_ERROR;
    if (core_null_arg(inst, fn, "valueReferences", vr, nvr) ||
        core_null_arg(inst, fn, "values", values, nvalues))
        return ST_ERROR;
    save_state(inst);
    for (i = 0; i < nvr; i++) {
        const VarInfo *vi = lookup(inst, fn, vr[i], type);
        const char *src = (const char *)values + at * size;
        if (!vi || !settable(inst, fn, vi)) { restore_state(inst); return ST_ERROR; }
        if (at + vi->count > nvalues) break;
        for (k = 0; k < vi->count; k++) {
            if (!check_range(inst, fn, vi, elem_get(type, src, k))) {
                restore_state(inst);
                return ST_ERROR;
            }
        }
        memcpy((char *)inst->v + vi->offset, src, vi->count * size);
        if (type == VT_REAL && vi->count == 1) input_was_set(inst, vi->vr, elem_get(type, src, 0));
        if (vi->causality == CA_PARAMETER && (inst->s->mode & (MODE_STEP | MODE_EVENT)))
            tunable_changed = 1;
        at += vi->count;
    }
    if (i < nvr || at != nvalues) {
        core_log(inst, ST_ERROR, "logStatusError",
                 "%s: nValues = %lu does not match the %lu value reference(s) given.", fn,
                 (unsigned long)nvalues, (unsigned long)nvr);
        restore_state(inst);
        return ST_ERROR;
    }
    if (tunable_changed && !check_all(inst, fn)) { restore_state(inst); return ST_ERROR; }
    inst->s->dirty = 1;
    return ST_OK;
}

Status core_get_string(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       const char *values[])
{
    size_t i;
    if (core_bad_mode(inst, fn, GET_MODES)) return ST_ERROR;
    if (core_null_arg(inst, fn, "valueReferences", vr, n) ||
        core_null_arg(inst, fn, "values", values, n))
        return ST_ERROR;
    core_update(inst);
    for (i = 0; i < n; i++) {
        const VarInfo *vi = lookup(inst, fn, vr[i], VT_STRING);
        if (!vi) return ST_ERROR;
        values[i] = (const char *)inst->v + vi->offset;
    }
    return ST_OK;
}

Status core_set_string(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       const char *const values[])
{
    size_t i;
    if (core_bad_mode(inst, fn, ANY_MODE & ~(MODE_TERMINATED | MODE_ERROR))) return ST_ERROR;
    if (core_null_arg(inst, fn, "valueReferences", vr, n) ||
        core_null_arg(inst, fn, "values", values, n))
        return ST_ERROR;
    save_state(inst);
    for (i = 0; i < n; i++) {
        const VarInfo *vi = lookup(inst, fn, vr[i], VT_STRING);
        if (!vi || !settable(inst, fn, vi)) { restore_state(inst); return ST_ERROR; }
        if (!values[i] || strlen(values[i]) >= TEXT_CAPACITY) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "%s: variable %s (value reference %u): expected a string of at most %d "
                     "bytes.", fn, vi->name, vi->vr, TEXT_CAPACITY - 1);
            restore_state(inst);
            return ST_ERROR;
        }
        strcpy((char *)inst->v + vi->offset, values[i]);
    }
    inst->s->dirty = 1;
    return ST_OK;
}

Status core_get_binary(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       size_t sizes[], const unsigned char *values[])
{
    size_t i;
    if (core_bad_mode(inst, fn, GET_MODES)) return ST_ERROR;
    if (core_null_arg(inst, fn, "valueReferences", vr, n) ||
        core_null_arg(inst, fn, "valueSizes", sizes, n) ||
        core_null_arg(inst, fn, "values", values, n))
        return ST_ERROR;
    core_update(inst);
    for (i = 0; i < n; i++) {
        const VarInfo *vi = lookup(inst, fn, vr[i], VT_BINARY);
        const BinaryValue *b;
        if (!vi) return ST_ERROR;
        b = (const BinaryValue *)((const char *)inst->v + vi->offset);
        sizes[i] = b->size;
        values[i] = b->data;
    }
    return ST_OK;
}

Status core_set_binary(Instance *inst, const char *fn, const unsigned int vr[], size_t n,
                       const size_t sizes[], const unsigned char *const values[])
{
    size_t i;
    if (core_bad_mode(inst, fn, ANY_MODE & ~(MODE_TERMINATED | MODE_ERROR))) return ST_ERROR;
    if (core_null_arg(inst, fn, "valueReferences", vr, n) ||
        core_null_arg(inst, fn, "valueSizes", sizes, n) ||
        core_null_arg(inst, fn, "values", values, n))
        return ST_ERROR;
    save_state(inst);
    for (i = 0; i < n; i++) {
        const VarInfo *vi = lookup(inst, fn, vr[i], VT_BINARY);
        BinaryValue *b;
        if (!vi || !settable(inst, fn, vi)) { restore_state(inst); return ST_ERROR; }
        if (sizes[i] > TEXT_CAPACITY || (sizes[i] > 0 && !values[i])) {
            core_log(inst, ST_ERROR, "logStatusError",
                     "%s: variable %s (value reference %u): expected at most %d bytes, got %lu.",
                     fn, vi->name, vi->vr, TEXT_CAPACITY, (unsigned long)sizes[i]);
            restore_state(inst);
            return ST_ERROR;
        }
        b = (BinaryValue *)((char *)inst->v + vi->offset);
        b->size = sizes[i];
        if (sizes[i]) memcpy(b->data, values[i], sizes[i]);
    }
    inst->s->dirty = 1;
    return ST_OK;
}
