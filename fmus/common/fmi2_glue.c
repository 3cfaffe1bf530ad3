/* FMI 2.0 (Co-Simulation and Model Exchange) onto the core (core.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "core.h"

typedef struct {
    Instance core;              /* first member: Instance* and Fmi2Instance* convert */
    fmi2CallbackFunctions cb;
    double start_time;
    int tolerance_defined;      /* from fmi2SetupExperiment */
    double tolerance;
} Fmi2Instance;

static void fmi2_log_cb(Instance *inst, Status status, const char *category, const char *message)
{
    Fmi2Instance *c = (Fmi2Instance *)inst;
    if (c->cb.logger) {
        c->cb.logger(c->cb.componentEnvironment, inst->name, (fmi2Status)status, category,
                     message);
    }
}

#define INST ((Instance *)c)
#define CHECK_C(fn)                                                                         \
    if (!c) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    CHECK_C("SetDebugLogging");
    INST->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Fmi2Instance *c;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !instanceName) return NULL;
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "fmi2Instantiate: unknown fmuType.");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_INFO.guid) != 0) {
        char msg[256];
        core_format_token(msg, sizeof msg, "fmi2Instantiate: wrong GUID ", fmuGUID);
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", msg);
        return NULL;
    }
    c = (Fmi2Instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->cb = *functions;
    if (!core_init(&c->core, instanceName, fmuType == fmi2CoSimulation ? KIND_CS : KIND_ME,
                   loggingOn != fmi2False, fmi2_log_cb)) {
        free(c);
        return NULL;
    }
    return c;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c) return;
    core_free(INST);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Fmi2Instance *ci = (Fmi2Instance *)c;
    (void)stopTimeDefined;
    (void)stopTime;
    CHECK_C("SetupExperiment");
    if (core_bad_mode(INST, "fmi2SetupExperiment", MODE_INSTANTIATED)) return fmi2Error;
    ci->start_time = startTime;
    ci->tolerance_defined = toleranceDefined != fmi2False;
    ci->tolerance = tolerance;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    CHECK_C("EnterInitializationMode");
    Fmi2Instance *ci = (Fmi2Instance *)c;
    return (fmi2Status)core_enter_init(INST, ci->start_time, ci->tolerance_defined,
                                       ci->tolerance);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    CHECK_C("ExitInitializationMode");
    return (fmi2Status)core_exit_init(INST);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    CHECK_C("Terminate");
    if (core_bad_mode(INST, "fmi2Terminate", MODE_STEP | MODE_EVENT | MODE_CONT))
        return fmi2Error;
    INST->s->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    CHECK_C("Reset");
    core_reset(INST);
    return fmi2OK;
}

/* ---- get/set */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    CHECK_C("GetReal");
    return (fmi2Status)core_get_real(INST, "fmi2GetReal", vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    CHECK_C("GetInteger");
    return (fmi2Status)core_get_int(INST, "fmi2GetInteger", vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    CHECK_C("GetBoolean");
    return (fmi2Status)core_get_bool(INST, "fmi2GetBoolean", vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    CHECK_C("GetString");
    return (fmi2Status)core_get_string(INST, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    CHECK_C("SetReal");
    return (fmi2Status)core_set_real(INST, "fmi2SetReal", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    CHECK_C("SetInteger");
    return (fmi2Status)core_set_int(INST, "fmi2SetInteger", vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    CHECK_C("SetBoolean");
    return (fmi2Status)core_set_bool(INST, "fmi2SetBoolean", vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    CHECK_C("SetString");
    return (fmi2Status)core_set_string(INST, "fmi2SetString", vr, nvr, value);
}

/* ---- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    CHECK_C("GetFMUstate");
    return (fmi2Status)core_get_snapshot(INST, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    CHECK_C("SetFMUstate");
    return (fmi2Status)core_set_snapshot(INST, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    CHECK_C("FreeFMUstate");
    return (fmi2Status)core_free_snapshot(INST, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    CHECK_C("SerializedFMUstateSize");
    if (core_null_arg(INST, "fmi2SerializedFMUstateSize", "size", size, 1)) return fmi2Error;
    *size = core_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    CHECK_C("SerializeFMUstate");
    return (fmi2Status)core_serialize(INST, FMUstate, (unsigned char *)serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    CHECK_C("DeSerializeFMUstate");
    return (fmi2Status)core_deserialize(INST, (const unsigned char *)serializedState, size,
                                        FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    CHECK_C("GetDirectionalDerivative");
    core_log(INST, ST_ERROR, "logStatusError",
             "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false).");
    return fmi2Error;
}

/* ---- Model Exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    CHECK_C("EnterEventMode");
    if (core_bad_mode(INST, "fmi2EnterEventMode", MODE_CONT | MODE_EVENT))
        return fmi2Error;
    INST->s->mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo)
{
    ModelEventInfo info;
    Status st;
    CHECK_C("NewDiscreteStates");
    if (core_null_arg(INST, "fmi2NewDiscreteStates", "eventInfo", eventInfo, 1)) return fmi2Error;
    st = core_event_update(INST, &info);
    if (st != ST_OK) return (fmi2Status)st;
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = info.terminate ? fmi2True : fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = info.states_changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = isinf(info.next_event_time) ? fmi2False : fmi2True;
    eventInfo->nextEventTime = isinf(info.next_event_time) ? 0.0 : info.next_event_time;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    CHECK_C("EnterContinuousTimeMode");
    if (core_bad_mode(INST, "fmi2EnterContinuousTimeMode", MODE_EVENT))
        return fmi2Error;
    INST->s->mode = MODE_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_C("CompletedIntegratorStep");
    if (core_bad_mode(INST, "fmi2CompletedIntegratorStep", MODE_CONT)) return fmi2Error;
    if (core_null_arg(INST, "fmi2CompletedIntegratorStep", "enterEventMode", enterEventMode, 1) ||
        core_null_arg(INST, "fmi2CompletedIntegratorStep", "terminateSimulation",
                      terminateSimulation, 1))
        return fmi2Error;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    CHECK_C("SetTime");
    return (fmi2Status)core_set_time(INST, time);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    CHECK_C("SetContinuousStates");
    return (fmi2Status)core_set_states(INST, x, nx);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    CHECK_C("GetDerivatives");
    return (fmi2Status)core_get_derivatives(INST, derivatives, nx);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    CHECK_C("GetEventIndicators");
    return (fmi2Status)core_get_event_indicators(INST, eventIndicators, ni);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    CHECK_C("GetContinuousStates");
    return (fmi2Status)core_get_states(INST, x, nx);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    CHECK_C("GetNominalsOfContinuousStates");
    return (fmi2Status)core_get_nominals(INST, x_nominal, nx);
}

/* ---- Co-Simulation */

/* canInterpolateInputs = true ([model] can_interpolate_inputs): first derivatives of the
 * continuous Real inputs, with respect to the start of the next communication step. */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    CHECK_C("SetRealInputDerivatives");
    if (MODEL_INFO.can_interpolate_inputs)
        return (fmi2Status)core_set_input_derivatives(INST, "fmi2SetRealInputDerivatives", vr,
                                                      nvr, order, value);
    if (nvr == 0) return fmi2OK;
    core_log(INST, ST_ERROR, "logStatusError",
             "fmi2SetRealInputDerivatives: inputs are held constant over a step "
             "(canInterpolateInputs=false).");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    CHECK_C("GetRealOutputDerivatives");
    if (nvr == 0) return fmi2OK;
    core_log(INST, ST_ERROR, "logStatusError",
             "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0).");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    CHECK_C("DoStep");
    if (INST->kind != KIND_CS) {
        core_log(INST, ST_ERROR, "logStatusError",
                 "fmi2DoStep: Illegal call sequence: instance is not Co-Simulation.");
        return fmi2Error;
    }
    return (fmi2Status)core_do_step(INST, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    CHECK_C("CancelStep");
    core_log(INST, ST_ERROR, "logStatusError", "fmi2CancelStep: doStep is synchronous.");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    CHECK_C("GetStatus");
    core_log(INST, ST_ERROR, "logStatusError", "fmi2GetStatus: no asynchronous status.");
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CHECK_C("GetRealStatus");
    if (core_null_arg(INST, "fmi2GetRealStatus", "value", value, 1)) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = core_time(INST);
        return fmi2OK;
    }
    core_log(INST, ST_ERROR, "logStatusError", "fmi2GetRealStatus: unsupported status kind.");
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    CHECK_C("GetIntegerStatus");
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    CHECK_C("GetBooleanStatus");
    if (core_null_arg(INST, "fmi2GetBooleanStatus", "value", value, 1)) return fmi2Error;
    if (s == fmi2Terminated) {  /* after a DoStep that returned Discard */
        *value = INST->s->terminated ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    CHECK_C("GetStringStatus");
    return fmi2Discard;
}
