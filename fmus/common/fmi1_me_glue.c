/* FMI 1.0 Model Exchange onto the core (core.h).  FMI 1.0 has no Event Mode of its own:
 * fmiInitialize is the core's initialization and first event update and ends in
 * Continuous-Time Mode; fmiEventUpdate is one event update from there and back. */
#include <math.h>

#include "fmi1_glue.h"

#define INST ((Instance *)c)
#define CHECK_C                                                                             \
    if (!c) return fmi1Error

FMI1_EXPORT const char *FMI1(fmiGetModelTypesPlatform)(void) { return "standard32"; }

FMI1_EXPORT fmi1Component FMI1(fmiInstantiateModel)(fmi1String instanceName, fmi1String GUID,
                                                    fmi1CallbackFunctions functions,
                                                    fmi1Boolean loggingOn)
{
    return fmi1_instantiate("fmiInstantiateModel", instanceName, GUID, functions, loggingOn,
                            KIND_ME);
}

FMI1_EXPORT void FMI1(fmiFreeModelInstance)(fmi1Component c) { fmi1_free((Fmi1Instance *)c); }

FMI1_EXPORT fmi1Status FMI1(fmiSetTime)(fmi1Component c, fmi1Real time)
{
    CHECK_C;
    return (fmi1Status)core_set_time(INST, time);
}

FMI1_EXPORT fmi1Status FMI1(fmiSetContinuousStates)(fmi1Component c, const fmi1Real x[],
                                                    size_t nx)
{
    CHECK_C;
    return (fmi1Status)core_set_states(INST, x, nx);
}

FMI1_EXPORT fmi1Status FMI1(fmiCompletedIntegratorStep)(fmi1Component c,
                                                        fmi1Boolean *callEventUpdate)
{
    CHECK_C;
    if (core_bad_mode(INST, "fmiCompletedIntegratorStep", MODE_CONT)) return fmi1Error;
    if (core_null_arg(INST, "fmiCompletedIntegratorStep", "callEventUpdate", callEventUpdate, 1))
        return fmi1Error;
    *callEventUpdate = fmi1False;
    return fmi1OK;
}

/* One event update (Event Mode), its result in eventInfo; then Continuous-Time Mode. */
static fmi1Status event_update(fmi1Component c, fmi1EventInfo *eventInfo)
{
    ModelEventInfo info;
    Status st = core_event_update(INST, &info);
    if (st != ST_OK) return (fmi1Status)st;
    eventInfo->iterationConverged = fmi1True;
    eventInfo->stateValueReferencesChanged = fmi1False;
    eventInfo->stateValuesChanged = info.states_changed ? fmi1True : fmi1False;
    eventInfo->terminateSimulation = info.terminate ? fmi1True : fmi1False;
    eventInfo->upcomingTimeEvent = isinf(info.next_event_time) ? fmi1False : fmi1True;
    eventInfo->nextEventTime = isinf(info.next_event_time) ? 0.0 : info.next_event_time;
    INST->s->mode = MODE_CONT;
    return fmi1OK;
}

/* The start time is the time of fmiSetTime (FMI 1.0 ME: called before fmiInitialize). */
FMI1_EXPORT fmi1Status FMI1(fmiInitialize)(fmi1Component c, fmi1Boolean toleranceControlled,
                                           fmi1Real relativeTolerance, fmi1EventInfo *eventInfo)
{
    Status st;
    CHECK_C;
    if (core_null_arg(INST, "fmiInitialize", "eventInfo", eventInfo, 1)) return fmi1Error;
    st = core_enter_init(INST, core_time(INST), toleranceControlled != fmi1False,
                         relativeTolerance);
    if (st != ST_OK) return (fmi1Status)st;
    st = core_exit_init(INST);
    if (st != ST_OK) return (fmi1Status)st;
    return event_update(c, eventInfo);
}

FMI1_EXPORT fmi1Status FMI1(fmiEventUpdate)(fmi1Component c, fmi1Boolean intermediateResults,
                                            fmi1EventInfo *eventInfo)
{
    (void)intermediateResults;
    CHECK_C;
    if (core_null_arg(INST, "fmiEventUpdate", "eventInfo", eventInfo, 1)) return fmi1Error;
    if (core_bad_mode(INST, "fmiEventUpdate", MODE_CONT)) return fmi1Error;
    INST->s->mode = MODE_EVENT;
    return event_update(c, eventInfo);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetDerivatives)(fmi1Component c, fmi1Real derivatives[], size_t nx)
{
    CHECK_C;
    return (fmi1Status)core_get_derivatives(INST, derivatives, nx);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetEventIndicators)(fmi1Component c, fmi1Real eventIndicators[],
                                                   size_t ni)
{
    CHECK_C;
    return (fmi1Status)core_get_event_indicators(INST, eventIndicators, ni);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetContinuousStates)(fmi1Component c, fmi1Real states[], size_t nx)
{
    CHECK_C;
    return (fmi1Status)core_get_states(INST, states, nx);
}

FMI1_EXPORT fmi1Status FMI1(fmiGetNominalContinuousStates)(fmi1Component c, fmi1Real x_nominal[],
                                                           size_t nx)
{
    CHECK_C;
    return (fmi1Status)core_get_nominals(INST, x_nominal, nx);
}

/* The value reference of each state: the variable stored at the state's offset. */
FMI1_EXPORT fmi1Status FMI1(fmiGetStateValueReferences)(fmi1Component c, fmi1ValueReference vrx[],
                                                        size_t nx)
{
    size_t i;
    int k;
    CHECK_C;
    if (nx != (size_t)NX) {
        core_log(INST, ST_ERROR, "logStatusError",
                 "fmiGetStateValueReferences: nx = %lu but the model has %lu.",
                 (unsigned long)nx, (unsigned long)NX);
        return fmi1Error;
    }
    if (core_null_arg(INST, "fmiGetStateValueReferences", "vrx", vrx, nx)) return fmi1Error;
    for (i = 0; i < nx; i++) {
        vrx[i] = fmi1UndefinedValueReference;
        for (k = 0; k < N_VARS; k++)
            if (MODEL_VARS[k].offset == MODEL_X_OFFSET[i] && MODEL_VARS[k].type == VT_REAL) {
                vrx[i] = MODEL_VARS[k].vr;
                break;
            }
    }
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiTerminate)(fmi1Component c)
{
    CHECK_C;
    if (core_bad_mode(INST, "fmiTerminate", MODE_EVENT | MODE_CONT)) return fmi1Error;
    INST->s->mode = MODE_TERMINATED;
    return fmi1OK;
}
