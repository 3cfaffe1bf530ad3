/* FMI 1.0 Co-Simulation (CoSimulation_StandAlone) onto the core (core.h). */
#include <math.h>

#include "fmi1_glue.h"

#define INST ((Instance *)c)
#define CHECK_C                                                                             \
    if (!c) return fmi1Error

FMI1_EXPORT const char *FMI1(fmiGetTypesPlatform)(void) { return "standard32"; }

FMI1_EXPORT fmi1Component FMI1(fmiInstantiateSlave)(fmi1String instanceName, fmi1String fmuGUID,
                                                    fmi1String fmuLocation, fmi1String mimeType,
                                                    fmi1Real timeout, fmi1Boolean visible,
                                                    fmi1Boolean interactive,
                                                    fmi1CallbackFunctions functions,
                                                    fmi1Boolean loggingOn)
{
    (void)fmuLocation; (void)mimeType; (void)timeout; (void)visible; (void)interactive;
    return fmi1_instantiate("fmiInstantiateSlave", instanceName, fmuGUID, functions, loggingOn,
                            KIND_CS);
}

FMI1_EXPORT void FMI1(fmiFreeSlaveInstance)(fmi1Component c) { fmi1_free((Fmi1Instance *)c); }

/* Start values and parameters are set before; no experiment tolerance in FMI 1.0 CS. */
FMI1_EXPORT fmi1Status FMI1(fmiInitializeSlave)(fmi1Component c, fmi1Real tStart,
                                                fmi1Boolean StopTimeDefined, fmi1Real tStop)
{
    Status st;
    (void)StopTimeDefined; (void)tStop;
    CHECK_C;
    st = core_enter_init(INST, tStart, 0, 0.0);
    if (st != ST_OK) return (fmi1Status)st;
    return (fmi1Status)core_exit_init(INST);
}

FMI1_EXPORT fmi1Status FMI1(fmiTerminateSlave)(fmi1Component c)
{
    CHECK_C;
    if (core_bad_mode(INST, "fmiTerminateSlave", MODE_STEP)) return fmi1Error;
    INST->s->mode = MODE_TERMINATED;
    return fmi1OK;
}

FMI1_EXPORT fmi1Status FMI1(fmiResetSlave)(fmi1Component c)
{
    CHECK_C;
    core_reset(INST);
    return fmi1OK;
}

/* canInterpolateInputs ([model] can_interpolate_inputs): first derivatives of the
 * continuous Real inputs, as fmi2SetRealInputDerivatives (fmus/README.md). */
FMI1_EXPORT fmi1Status FMI1(fmiSetRealInputDerivatives)(fmi1Component c,
                                                        const fmi1ValueReference vr[],
                                                        size_t nvr, const fmi1Integer order[],
                                                        const fmi1Real value[])
{
    CHECK_C;
#if MODEL_CAN_INTERPOLATE_INPUTS
    return (fmi1Status)core_set_input_derivatives(INST, "fmiSetRealInputDerivatives", vr, nvr,
                                                  order, value);
#else
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi1OK;
    core_log(INST, ST_ERROR, "logStatusError",
             "fmiSetRealInputDerivatives: inputs are held constant over a step "
             "(canInterpolateInputs=false).");
    return fmi1Error;
#endif
}

FMI1_EXPORT fmi1Status FMI1(fmiGetRealOutputDerivatives)(fmi1Component c,
                                                         const fmi1ValueReference vr[],
                                                         size_t nvr, const fmi1Integer order[],
                                                         fmi1Real value[])
{
    (void)vr; (void)order; (void)value;
    CHECK_C;
    if (nvr == 0) return fmi1OK;
    core_log(INST, ST_ERROR, "logStatusError",
             "fmiGetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0).");
    return fmi1Error;
}

/* newStep = false (a repeated step) has no state to return to: the communication point
 * must still be the FMU's time (else "expected currentCommunicationPoint"). */
FMI1_EXPORT fmi1Status FMI1(fmiDoStep)(fmi1Component c, fmi1Real currentCommunicationPoint,
                                       fmi1Real communicationStepSize, fmi1Boolean newStep)
{
    (void)newStep;
    CHECK_C;
    return (fmi1Status)core_do_step(INST, currentCommunicationPoint, communicationStepSize);
}

FMI1_EXPORT fmi1Status FMI1(fmiCancelStep)(fmi1Component c)
{
    CHECK_C;
    core_log(INST, ST_ERROR, "logStatusError", "fmiCancelStep: fmiDoStep is synchronous.");
    return fmi1Error;
}

/* fmiDoStepStatus / fmiPendingStatus: fmiDoStep never returns fmiPending. */
FMI1_EXPORT fmi1Status FMI1(fmiGetStatus)(fmi1Component c, const fmi1StatusKind s,
                                          fmi1Status *value)
{
    (void)s; (void)value;
    CHECK_C;
    core_log(INST, ST_ERROR, "logStatusError", "fmiGetStatus: no asynchronous status.");
    return fmi1Discard;
}

/* fmiLastSuccessfulTime: after a fmiDoStep that returned fmiDiscard (the model ended
 * the simulation at an event inside the step), the time it stopped at. */
FMI1_EXPORT fmi1Status FMI1(fmiGetRealStatus)(fmi1Component c, const fmi1StatusKind s,
                                              fmi1Real *value)
{
    CHECK_C;
    if (core_null_arg(INST, "fmiGetRealStatus", "value", value, 1)) return fmi1Error;
    if (s == fmi1LastSuccessfulTime) {
        *value = core_time(INST);
        return fmi1OK;
    }
    core_log(INST, ST_ERROR, "logStatusError", "fmiGetRealStatus: unsupported status kind.");
    return fmi1Discard;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetIntegerStatus)(fmi1Component c, const fmi1StatusKind s,
                                                 fmi1Integer *value)
{
    (void)s; (void)value;
    CHECK_C;
    return fmi1Discard;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetBooleanStatus)(fmi1Component c, const fmi1StatusKind s,
                                                 fmi1Boolean *value)
{
    (void)s; (void)value;
    CHECK_C;
    return fmi1Discard;
}

FMI1_EXPORT fmi1Status FMI1(fmiGetStringStatus)(fmi1Component c, const fmi1StatusKind s,
                                                fmi1String *value)
{
    (void)s; (void)value;
    CHECK_C;
    return fmi1Discard;
}
