/* FMI 1.0: the functions Co-Simulation and Model Exchange have in common (get/set,
 * debug logging, instantiation), onto the core (core.h). */
#include <stdlib.h>
#include <string.h>

#include "fmi1_glue.h"

static void fmi1_log_cb(Instance *inst, Status status, const char *category, const char *message)
{
    Fmi1Instance *c = (Fmi1Instance *)inst;
    /* the message is the format, as in fmi2_glue.c (the core formats it first) */
    if (c->cb.logger) c->cb.logger(c, inst->name, (fmi1Status)status, category, message);
}

Fmi1Instance *fmi1_instantiate(const char *function, fmi1String instanceName, fmi1String GUID,
                               fmi1CallbackFunctions functions, fmi1Boolean loggingOn,
                               Kind kind)
{
    Fmi1Instance *c;
    if (!instanceName) return NULL;
    if (!GUID || strcmp(GUID, MODEL_INFO.guid) != 0) {
        char prefix[64], msg[256];
        strcpy(prefix, function);
        strcat(prefix, ": wrong GUID ");
        core_format_token(msg, sizeof msg, prefix, GUID);
        if (functions.logger)
            functions.logger(NULL, instanceName, fmi1Error, "logStatusError", msg);
        return NULL;
    }
    c = (Fmi1Instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->cb = functions;
    if (!core_init(&c->core, instanceName, kind, loggingOn != fmi1False, fmi1_log_cb)) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi1_free(Fmi1Instance *c)
{
    if (!c) return;
    core_free(&c->core);
    free(c);
}

#define INST ((Instance *)c)
#define CHECK_C                                                                             \
    if (!c) return fmi1Error

FMI1_EXPORT const char *FMI1(fmiGetVersion)(void) { return "1.0"; }

FMI1_EXPORT fmi1Status FMI1(fmiSetDebugLogging)(fmi1Component c, fmi1Boolean loggingOn)
{
    CHECK_C;
    INST->logging_on = loggingOn != fmi1False;
    return fmi1OK;
}

/* FMI 1.0 Model Exchange sets inputs at any time after fmiInitialize, a discrete one
 * followed by fmiEventUpdate (FMI 1.0 ME, 2.9): the core accepts a set of a discrete
 * input in its Event Mode only, so Continuous-Time Mode is Event Mode for the set. */
#define WITH_SETTABLE_MODE(call)                                                            \
    do {                                                                                    \
        int cont_ = INST->s->mode == MODE_CONT;                                              \
        Status st_;                                                                         \
        if (cont_) INST->s->mode = MODE_EVENT;                                               \
        st_ = (call);                                                                       \
        if (cont_ && INST->s->mode == MODE_EVENT) INST->s->mode = MODE_CONT;                  \
        return (fmi1Status)st_;                                                             \
    } while (0)

/* FMI 1.0 importers read values before initializing (FMI Library, used by libcosim,
 * reads the start values after instantiation): in Instantiated the getters answer as in
 * Initialization Mode, from the start values and parameters set so far. */
#define WITH_GETTABLE_MODE(call)                                                            \
    do {                                                                                    \
        int inst_ = INST->s->mode == MODE_INSTANTIATED;                                      \
        Status st_;                                                                         \
        if (inst_) INST->s->mode = MODE_INIT;                                                \
        st_ = (call);                                                                       \
        if (inst_) {                                                                        \
            INST->s->mode = MODE_INSTANTIATED;                                               \
            INST->s->dirty = 1;                                                              \
        }                                                                                   \
        return (fmi1Status)st_;                                                             \
    } while (0)

FMI1_EXPORT fmi1Status FMI1(fmiGetReal)(fmi1Component c, const fmi1ValueReference vr[],
                                        size_t nvr, fmi1Real value[])
{
    CHECK_C;
    WITH_GETTABLE_MODE(core_get_real(INST, "fmiGetReal", vr, nvr, value));
}

FMI1_EXPORT fmi1Status FMI1(fmiGetInteger)(fmi1Component c, const fmi1ValueReference vr[],
                                           size_t nvr, fmi1Integer value[])
{
    CHECK_C;
    WITH_GETTABLE_MODE(core_get_int(INST, "fmiGetInteger", vr, nvr, value));
}

/* fmi1Boolean is a char, the core's Boolean an int: converted through a buffer. */
static Status get_bool(Instance *inst, const fmi1ValueReference vr[], size_t nvr,
                       fmi1Boolean value[])
{
    int small[64], *buf;
    size_t i;
    Status st;
    if (core_null_arg(inst, "fmiGetBoolean", "value", value, nvr)) return ST_ERROR;
    buf = nvr <= 64 ? small : (int *)malloc(nvr * sizeof *buf);
    if (!buf) return ST_ERROR;
    st = core_get_bool(inst, "fmiGetBoolean", vr, nvr, buf);
    if (st <= ST_WARNING)
        for (i = 0; i < nvr; i++) value[i] = buf[i] ? fmi1True : fmi1False;
    if (buf != small) free(buf);
    return st;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetBoolean)(fmi1Component c, const fmi1ValueReference vr[],
                                           size_t nvr, fmi1Boolean value[])
{
    CHECK_C;
    WITH_GETTABLE_MODE(get_bool(INST, vr, nvr, value));
}

FMI1_EXPORT fmi1Status FMI1(fmiGetString)(fmi1Component c, const fmi1ValueReference vr[],
                                          size_t nvr, fmi1String value[])
{
    CHECK_C;
    WITH_GETTABLE_MODE(core_get_string(INST, "fmiGetString", vr, nvr, value));
}

FMI1_EXPORT fmi1Status FMI1(fmiSetReal)(fmi1Component c, const fmi1ValueReference vr[],
                                        size_t nvr, const fmi1Real value[])
{
    CHECK_C;
    WITH_SETTABLE_MODE(core_set_real(INST, "fmiSetReal", vr, nvr, value));
}

FMI1_EXPORT fmi1Status FMI1(fmiSetInteger)(fmi1Component c, const fmi1ValueReference vr[],
                                           size_t nvr, const fmi1Integer value[])
{
    CHECK_C;
    WITH_SETTABLE_MODE(core_set_int(INST, "fmiSetInteger", vr, nvr, value));
}

static Status set_bool(Instance *inst, const fmi1ValueReference vr[], size_t nvr,
                       const fmi1Boolean value[])
{
    int small[64], *buf;
    size_t i;
    Status st;
    if (core_null_arg(inst, "fmiSetBoolean", "value", value, nvr)) return ST_ERROR;
    buf = nvr <= 64 ? small : (int *)malloc(nvr * sizeof *buf);
    if (!buf) return ST_ERROR;
    for (i = 0; i < nvr; i++) buf[i] = value[i] != fmi1False;
    st = core_set_bool(inst, "fmiSetBoolean", vr, nvr, buf);
    if (buf != small) free(buf);
    return st;
}

FMI1_EXPORT fmi1Status FMI1(fmiSetBoolean)(fmi1Component c, const fmi1ValueReference vr[],
                                           size_t nvr, const fmi1Boolean value[])
{
    CHECK_C;
    WITH_SETTABLE_MODE(set_bool(INST, vr, nvr, value));
}

FMI1_EXPORT fmi1Status FMI1(fmiSetString)(fmi1Component c, const fmi1ValueReference vr[],
                                          size_t nvr, const fmi1String value[])
{
    CHECK_C;
    WITH_SETTABLE_MODE(core_set_string(INST, "fmiSetString", vr, nvr, value));
}
