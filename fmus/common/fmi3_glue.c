/* FMI 3.0 (Co-Simulation and Model Exchange) onto the core (core.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "core.h"

typedef struct {
    Instance core;              /* first member: Instance* and Fmi3Instance* convert */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    int early_return_allowed;   /* Co-Simulation: earlyReturnAllowed of the instantiation */
} Fmi3Instance;

static void fmi3_log_cb(Instance *inst, Status status, const char *category, const char *message)
{
    Fmi3Instance *c = (Fmi3Instance *)inst;
    if (c->logger) c->logger(c->env, (fmi3Status)status, category, message);
}

#define INST ((Instance *)instance)
#define CHECK_I                                                                             \
    if (!instance) return fmi3Error

static int unsupported(fmi3Instance instance, const char *fn)
{
    core_log(INST, ST_ERROR, "logStatusError", "%s: not supported by this FMU.", fn);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    CHECK_I;
    INST->logging_on = loggingOn;
    return fmi3OK;
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                fmi3LogMessageCallback logMessage, Kind kind)
{
    Fmi3Instance *c;
    if (!instanceName) return NULL;
    if (!instantiationToken || strcmp(instantiationToken, MODEL_INFO.guid) != 0) {
        char msg[256];
        core_format_token(msg, sizeof msg, "fmi3Instantiate: wrong instantiationToken ",
                          instantiationToken);
        if (logMessage) logMessage(env, fmi3Error, "logStatusError", msg);
        return NULL;
    }
    c = (Fmi3Instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->env = env;
    c->logger = logMessage;
    if (!core_init(&c->core, instanceName, kind, loggingOn, fmi3_log_cb)) {
        free(c);
        return NULL;
    }
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)resourcePath;
    (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, KIND_ME);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Fmi3Instance *c;
    (void)resourcePath; (void)visible;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed && !MODEL_INFO.has_event_mode) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: eventModeUsed is not supported "
                       "(hasEventMode=false): events are handled inside fmi3DoStep.");
        return NULL;
    }
    if (eventModeUsed && MODEL_INFO.refuses_event_mode) {  /* a test model of a third-party FMU */
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: this instance cannot use Event Mode "
                       "(eventModeUsed refused although hasEventMode=true).");
        return NULL;
    }
    c = (Fmi3Instance *)instantiate(instanceName, instantiationToken, loggingOn,
                                    instanceEnvironment, logMessage, KIND_CS);
    if (c) {
        c->early_return_allowed = earlyReturnAllowed != fmi3False;
        /* event mode: doStep stops at events (before the end of the step only if early
         * return is allowed and the model might return early) */
        c->core.cs_event_mode = eventModeUsed != fmi3False;
        c->core.cs_early_return = c->core.cs_event_mode && c->early_return_allowed &&
                                  MODEL_INFO.might_return_early;
    }
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: Scheduled Execution is not supported.");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (!instance) return;
    core_free(INST);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)stopTimeDefined; (void)stopTime;
    CHECK_I;
    return (fmi3Status)core_enter_init(INST, startTime, toleranceDefined != fmi3False,
                                       tolerance);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    CHECK_I;
    return (fmi3Status)core_exit_init(INST);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    CHECK_I;
    if (INST->kind == KIND_CS && INST->cs_event_mode)
        return (fmi3Status)core_enter_event_mode_cs(INST);
    if (INST->kind != KIND_ME)
        return unsupported(instance, "fmi3EnterEventMode (Co-Simulation without eventModeUsed)");
    if (core_bad_mode(INST, "fmi3EnterEventMode", MODE_CONT | MODE_EVENT)) return fmi3Error;
    INST->s->mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    CHECK_I;
    if (core_bad_mode(INST, "fmi3Terminate", MODE_STEP | MODE_EVENT | MODE_CONT)) return fmi3Error;
    INST->s->mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    CHECK_I;
    core_reset(INST);
    INST->event_pending = 0;
    return fmi3OK;
}

/* ---- get/set */

static fmi3Status check_n(fmi3Instance instance, const char *fn, size_t nvr, size_t nValues)
{
    if (nvr == nValues) return fmi3OK;
    core_log(INST, ST_ERROR, "logStatusError",
             "%s: nValues = %lu but nValueReferences = %lu (arrays are not supported).", fn,
             (unsigned long)nValues, (unsigned long)nvr);
    return fmi3Error;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    CHECK_I;
    if (MODEL_INFO.has_arrays)
        return (fmi3Status)core_get_typed(INST, "fmi3GetFloat64", vr, nvr, VT_REAL, values,
                                          nValues);
    if (check_n(instance, "fmi3GetFloat64", nvr, nValues)) return fmi3Error;
    return (fmi3Status)core_get_real(INST, "fmi3GetFloat64", vr, nvr, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    CHECK_I;
    if (MODEL_INFO.has_arrays)
        return (fmi3Status)core_set_typed(INST, "fmi3SetFloat64", vr, nvr, VT_REAL, values,
                                          nValues);
    if (check_n(instance, "fmi3SetFloat64", nvr, nValues)) return fmi3Error;
    return (fmi3Status)core_set_real(INST, "fmi3SetFloat64", vr, nvr, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    int buf[64];
    size_t i0;
    CHECK_I;
    if (MODEL_INFO.has_arrays)
        return (fmi3Status)core_get_typed(INST, "fmi3GetInt32", vr, nvr, VT_INTEGER, values,
                                          nValues);
    if (check_n(instance, "fmi3GetInt32", nvr, nValues)) return fmi3Error;
    if (core_null_arg(INST, "fmi3GetInt32", "values", values, nvr)) return fmi3Error;
    for (i0 = 0; i0 < nvr; i0 += 64) {
        size_t n = nvr - i0 < 64 ? nvr - i0 : 64, i;
        Status st = core_get_int(INST, "fmi3GetInt32", vr + i0, n, buf);
        if (st != ST_OK) return (fmi3Status)st;
        for (i = 0; i < n; i++) values[i0 + i] = (fmi3Int32)buf[i];
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    int buf[64];
    size_t i0;
    CHECK_I;
    if (MODEL_INFO.has_arrays)
        return (fmi3Status)core_set_typed(INST, "fmi3SetInt32", vr, nvr, VT_INTEGER, values,
                                          nValues);
    if (check_n(instance, "fmi3SetInt32", nvr, nValues)) return fmi3Error;
    if (core_null_arg(INST, "fmi3SetInt32", "values", values, nvr)) return fmi3Error;
    for (i0 = 0; i0 < nvr; i0 += 64) {
        size_t n = nvr - i0 < 64 ? nvr - i0 : 64, i;
        Status st;
        for (i = 0; i < n; i++) buf[i] = (int)values[i0 + i];
        st = core_set_int(INST, "fmi3SetInt32", vr + i0, n, buf);
        if (st != ST_OK) return (fmi3Status)st;
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues)
{
    int buf[64];
    size_t i0;
    CHECK_I;
    if (check_n(instance, "fmi3GetBoolean", nvr, nValues)) return fmi3Error;
    if (core_null_arg(INST, "fmi3GetBoolean", "values", values, nvr)) return fmi3Error;
    for (i0 = 0; i0 < nvr; i0 += 64) {
        size_t n = nvr - i0 < 64 ? nvr - i0 : 64, i;
        Status st = core_get_bool(INST, "fmi3GetBoolean", vr + i0, n, buf);
        if (st != ST_OK) return (fmi3Status)st;
        for (i = 0; i < n; i++) values[i0 + i] = buf[i] != 0;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    int buf[64];
    size_t i0;
    CHECK_I;
    if (check_n(instance, "fmi3SetBoolean", nvr, nValues)) return fmi3Error;
    if (core_null_arg(INST, "fmi3SetBoolean", "values", values, nvr)) return fmi3Error;
    for (i0 = 0; i0 < nvr; i0 += 64) {
        size_t n = nvr - i0 < 64 ? nvr - i0 : 64, i;
        Status st;
        for (i = 0; i < n; i++) buf[i] = values[i0 + i] ? 1 : 0;
        st = core_set_bool(INST, "fmi3SetBoolean", vr + i0, n, buf);
        if (st != ST_OK) return (fmi3Status)st;
    }
    return fmi3OK;
}

/* The other numeric types (scalars and arrays), through the core's typed access. */
#define TYPED_GET(NAME, CTYPE, VT)                                                           \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,       \
                    CTYPE values[], size_t nValues)                                          \
    {                                                                                        \
        CHECK_I;                                                                             \
        return (fmi3Status)core_get_typed(INST, #NAME, vr, nvr, VT, values, nValues);        \
    }
#define TYPED_SET(NAME, CTYPE, VT)                                                           \
    fmi3Status NAME(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,       \
                    const CTYPE values[], size_t nValues)                                    \
    {                                                                                        \
        CHECK_I;                                                                             \
        return (fmi3Status)core_set_typed(INST, #NAME, vr, nvr, VT, values, nValues);        \
    }

TYPED_GET(fmi3GetFloat32, fmi3Float32, VT_FLOAT32)
TYPED_GET(fmi3GetInt8, fmi3Int8, VT_INT8)
TYPED_GET(fmi3GetUInt8, fmi3UInt8, VT_UINT8)
TYPED_GET(fmi3GetInt16, fmi3Int16, VT_INT16)
TYPED_GET(fmi3GetUInt16, fmi3UInt16, VT_UINT16)
TYPED_GET(fmi3GetUInt32, fmi3UInt32, VT_UINT32)
TYPED_GET(fmi3GetInt64, fmi3Int64, VT_INT64)
TYPED_GET(fmi3GetUInt64, fmi3UInt64, VT_UINT64)
TYPED_SET(fmi3SetFloat32, fmi3Float32, VT_FLOAT32)
TYPED_SET(fmi3SetInt8, fmi3Int8, VT_INT8)
TYPED_SET(fmi3SetUInt8, fmi3UInt8, VT_UINT8)
TYPED_SET(fmi3SetInt16, fmi3Int16, VT_INT16)
TYPED_SET(fmi3SetUInt16, fmi3UInt16, VT_UINT16)
TYPED_SET(fmi3SetUInt32, fmi3UInt32, VT_UINT32)
TYPED_SET(fmi3SetInt64, fmi3Int64, VT_INT64)
TYPED_SET(fmi3SetUInt64, fmi3UInt64, VT_UINT64)

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    CHECK_I;
    if (check_n(instance, "fmi3GetString", nvr, nValues)) return fmi3Error;
    return (fmi3Status)core_get_string(INST, "fmi3GetString", vr, nvr, values);
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    CHECK_I;
    if (check_n(instance, "fmi3SetString", nvr, nValues)) return fmi3Error;
    return (fmi3Status)core_set_string(INST, "fmi3SetString", vr, nvr, values);
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    CHECK_I;
    if (check_n(instance, "fmi3GetBinary", nvr, nValues)) return fmi3Error;
    return (fmi3Status)core_get_binary(INST, "fmi3GetBinary", vr, nvr, valueSizes, values);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    CHECK_I;
    if (check_n(instance, "fmi3SetBinary", nvr, nValues)) return fmi3Error;
    return (fmi3Status)core_set_binary(INST, "fmi3SetBinary", vr, nvr, valueSizes, values);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)vr; (void)values;
    CHECK_I;
    return nvr == 0 ? fmi3OK : (fmi3Status)unsupported(instance, "fmi3GetClock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)vr; (void)values;
    CHECK_I;
    return nvr == 0 ? fmi3OK : (fmi3Status)unsupported(instance, "fmi3SetClock");
}

/* ---- dependencies, FMU state, derivatives */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CHECK_I;
    return (fmi3Status)core_get_snapshot(INST, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    CHECK_I;
    return (fmi3Status)core_set_snapshot(INST, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CHECK_I;
    return (fmi3Status)core_free_snapshot(INST, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    CHECK_I;
    if (core_null_arg(INST, "fmi3SerializedFMUStateSize", "size", size, 1)) return fmi3Error;
    *size = core_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    CHECK_I;
    return (fmi3Status)core_serialize(INST, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    CHECK_I;
    return (fmi3Status)core_deserialize(INST, serializedState, size, FMUState);
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3ExitConfigurationMode");
}

/* ---- clocks: none */

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    CHECK_I;
    return (fmi3Status)unsupported(instance, "fmi3ActivateModelPartition");
}

/* ---- Model Exchange */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    ModelEventInfo info;
    Status st;
    CHECK_I;
    if (INST->kind != KIND_ME && !INST->cs_event_mode)
        return (fmi3Status)unsupported(instance, "fmi3UpdateDiscreteStates (Co-Simulation without "
                                                 "eventModeUsed)");
    st = core_event_update(INST, &info);
    if (st != ST_OK) return (fmi3Status)st;
    if (INST->kind == KIND_CS && info.terminate) INST->s->terminated = 1;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = info.terminate ? fmi3True : fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged)
        *valuesOfContinuousStatesChanged = info.states_changed ? fmi3True : fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = isinf(info.next_event_time) ? fmi3False : fmi3True;
    if (nextEventTime) *nextEventTime = isinf(info.next_event_time) ? 0.0 : info.next_event_time;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    CHECK_I;
    if (core_bad_mode(INST, "fmi3EnterContinuousTimeMode", MODE_EVENT))
        return fmi3Error;
    INST->s->mode = MODE_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_I;
    if (core_bad_mode(INST, "fmi3CompletedIntegratorStep", MODE_CONT)) return fmi3Error;
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    CHECK_I;
    return (fmi3Status)core_set_time(INST, time);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    CHECK_I;
    return (fmi3Status)core_set_states(INST, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    CHECK_I;
    return (fmi3Status)core_get_derivatives(INST, derivatives, nContinuousStates);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    CHECK_I;
    return (fmi3Status)core_get_event_indicators(INST, eventIndicators, nEventIndicators);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    CHECK_I;
    return (fmi3Status)core_get_states(INST, continuousStates, nContinuousStates);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    CHECK_I;
    return (fmi3Status)core_get_nominals(INST, nominals, nContinuousStates);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    CHECK_I;
    if (core_null_arg(INST, "fmi3GetNumberOfEventIndicators", "nEventIndicators",
                      nEventIndicators, 1))
        return fmi3Error;
    *nEventIndicators = (size_t)MODEL_INFO.nz;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    CHECK_I;
    if (core_null_arg(INST, "fmi3GetNumberOfContinuousStates", "nContinuousStates",
                      nContinuousStates, 1))
        return fmi3Error;
    *nContinuousStates = (size_t)MODEL_INFO.nx;
    return fmi3OK;
}

/* ---- Co-Simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    CHECK_I;
    if (INST->kind != KIND_CS || !INST->cs_event_mode)
        return (fmi3Status)unsupported(instance, "fmi3EnterStepMode (no event mode)");
    return (fmi3Status)core_enter_step_mode(INST);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)orders; (void)values; (void)nValues;
    CHECK_I;
    return nvr == 0 ? fmi3OK : (fmi3Status)unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Status st;
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_I;
    if (INST->kind != KIND_CS) {
        core_log(INST, ST_ERROR, "logStatusError",
                 "fmi3DoStep: Illegal call sequence: instance is not Co-Simulation.");
        return fmi3Error;
    }
    if (INST->event_pending) {
        core_log(INST, ST_ERROR, "logStatusError",
                 "fmi3DoStep: Illegal call sequence: the event at t = %.16g needs handling "
                 "(fmi3EnterEventMode) first.", core_time(INST));
        return fmi3Error;
    }
    st = core_do_step(INST, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = INST->event_pending ? fmi3True : fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = core_time(INST);
    if (earlyReturn && INST->event_pending)  /* stopped at an event before the end */
        *earlyReturn = core_time(INST) < currentCommunicationPoint + communicationStepSize
                       ? fmi3True : fmi3False;
    if (st == ST_DISCARD && INST->s->terminated) {
        /* the model asked to terminate: the step ended at lastSuccessfulTime (an early
         * return if the importer allowed it) */
        if (terminateSimulation) *terminateSimulation = fmi3True;
        if (earlyReturn && ((Fmi3Instance *)instance)->early_return_allowed)
            *earlyReturn = fmi3True;
        return fmi3OK;
    }
    return (fmi3Status)st;
}
