/*
 * The FMI 2.0 API (Model Exchange and Co-Simulation in one binary), written once for
 * all models: a thin translation onto instance.c. Every FMI 2.0 function is exported;
 * the ones a capability flag says we lack return fmi2Error and log why.
 */
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

#define STR_(x) #x
#define STR(x) STR_(x)
#ifndef MODEL_IDENTIFIER
#error "MODEL_IDENTIFIER must be defined (by fmu_build/CMakeLists.txt)"
#endif

typedef struct {
    Instance core; /* first member: an Fmi2Instance* is an Instance* */
    fmi2CallbackFunctions cb;
} Fmi2Instance;

static void log_fmi2(Instance *inst, Status status, const char *category, const char *message) {
    Fmi2Instance *f = (Fmi2Instance *)inst;
    if (f->cb.logger)
        f->cb.logger(f->cb.componentEnvironment, inst->name, (fmi2Status)status, category, "%s", message);
}

#define ENTER(fn, allowed)                                         \
    Instance *inst = (Instance *)c;                                \
    if (!core_check_mode(inst, fn, allowed)) return fmi2Error;

#define UNSUPPORTED(fn, why)                                       \
    LOG_ERROR(inst, "%s: not supported (%s)", fn, why);            \
    return fmi2Error;

/* ---- common functions ------------------------------------------------------------- */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging", M_ANY);
    if (!core_check_array(inst, "fmi2SetDebugLogging", nCategories, categories, "categories")) return fmi2Error;
    for (size_t i = 0; i < nCategories; i++) {
        if (!core_known_category(categories[i])) {
            LOG_ERROR(inst, "fmi2SetDebugLogging: unknown log category '%s'", categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    inst->logging_on = loggingOn;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Instance *f;
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    f = (Fmi2Instance *)functions->allocateMemory(1, sizeof(Fmi2Instance));
    if (!f) return NULL;
    inst = &f->core;
    f->cb = *functions;
    core_setup(inst, fmuType == fmi2ModelExchange ? KIND_ME : KIND_CS,
               instanceName ? instanceName : STR(MODEL_IDENTIFIER), loggingOn, log_fmi2);
    if (!instanceName || !*instanceName) {
        LOG_ERROR(inst, "fmi2Instantiate: missing instance name");
    } else if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        LOG_ERROR(inst, "fmi2Instantiate: GUID '%s' does not match this binary's '%s' (modelDescription.xml and "
                        "binary come from different builds)", fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
    } else if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        LOG_ERROR(inst, "fmi2Instantiate: unknown FMU type %d", (int)fmuType);
    } else {
        return f;
    }
    functions->freeMemory(f);
    return NULL;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    Fmi2Instance *f = (Fmi2Instance *)c;
    if (f) f->cb.freeMemory(f);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER("fmi2SetupExperiment", M_INSTANTIATED);
    (void)toleranceDefined;
    (void)tolerance;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        LOG_ERROR(inst, "fmi2SetupExperiment: invalid start time %g / stop time %g", startTime, stopTime);
        return fmi2Error;
    }
    inst->s.d.time = startTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER("fmi2EnterInitializationMode", M_INSTANTIATED);
    return (fmi2Status)core_enter_initialization(inst, inst->s.d.time);
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER("fmi2ExitInitializationMode", M_INIT);
    return (fmi2Status)core_exit_initialization(inst);
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER("fmi2Terminate", M_STEP | M_EVENT | M_ERROR);
    inst->mode = M_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    ENTER("fmi2Reset", M_ANY);
    core_reset(inst);
    return fmi2OK;
}

/* ---- get / set -------------------------------------------------------------------- */

#define GETTER(FN, TYPE, VT)                                                                         \
    FMI2_Export fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, TYPE value[]) { \
        ENTER(#FN, M_RUNNING | M_TERMINATED | M_INSTANTIATED);                                       \
        if (!core_check_array(inst, #FN, nvr, vr, "vr") || !core_check_array(inst, #FN, nvr, value, "value")) \
            return fmi2Error;                                                                        \
        if (nvr > 0) core_update(inst);                                                              \
        for (size_t i = 0; i < nvr; i++) {                                                           \
            if (!core_lookup(inst, #FN, vr[i], VT)) return fmi2Error;                                \
            value[i] = (TYPE)core_load(inst, vr[i]);                                                 \
        }                                                                                            \
        return fmi2OK;                                                                               \
    }

GETTER(fmi2GetReal, fmi2Real, T_REAL)
GETTER(fmi2GetInteger, fmi2Integer, T_INTEGER)
GETTER(fmi2GetBoolean, fmi2Boolean, T_BOOLEAN)

/* All values are checked before any is stored, so a rejected call changes nothing. */
#define SETTER(FN, TYPE, VT)                                                                         \
    FMI2_Export fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const TYPE value[]) { \
        ENTER(#FN, M_SETUP | M_STEP | M_EVENT);                                                      \
        if (!core_check_array(inst, #FN, nvr, vr, "vr") || !core_check_array(inst, #FN, nvr, value, "value")) \
            return fmi2Error;                                                                        \
        for (size_t i = 0; i < nvr; i++)                                                             \
            if (!core_check_set(inst, #FN, vr[i], VT, (double)value[i])) return fmi2Error;           \
        for (size_t i = 0; i < nvr; i++) core_store(inst, vr[i], (double)value[i]);                  \
        return fmi2OK;                                                                               \
    }

SETTER(fmi2SetReal, fmi2Real, T_REAL)
SETTER(fmi2SetInteger, fmi2Integer, T_INTEGER)

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[]) {
    ENTER("fmi2SetBoolean", M_SETUP | M_STEP | M_EVENT);
    if (!core_check_array(inst, "fmi2SetBoolean", nvr, vr, "vr") ||
        !core_check_array(inst, "fmi2SetBoolean", nvr, value, "value"))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (!core_check_set(inst, "fmi2SetBoolean", vr[i], T_BOOLEAN, value[i] ? 1.0 : 0.0)) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) core_store(inst, vr[i], value[i] ? 1.0 : 0.0);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    ENTER("fmi2GetString", M_ANY);
    (void)value;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2GetString: this model has no String variables (value reference %u)", vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    ENTER("fmi2SetString", M_ANY);
    (void)value;
    if (nvr == 0) return fmi2OK;
    LOG_ERROR(inst, "fmi2SetString: this model has no String variables (value reference %u)", vr ? (unsigned)vr[0] : 0u);
    return fmi2Error;
}

/* ---- FMU state -------------------------------------------------------------------- */

static Snapshot *alloc_snapshot(Fmi2Instance *f) {
    Snapshot *s = (Snapshot *)f->cb.allocateMemory(1, sizeof(Snapshot));
    if (!s) LOG_ERROR(&f->core, "out of memory for an FMU state");
    return s;
}

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2GetFMUstate", M_ANY);
    if (!FMUstate) {
        LOG_ERROR(inst, "fmi2GetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (!*FMUstate && !(*FMUstate = alloc_snapshot((Fmi2Instance *)c))) return fmi2Error;
    memcpy(*FMUstate, &inst->s, sizeof(Snapshot));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ENTER("fmi2SetFMUstate", M_ANY);
    if (!FMUstate) {
        LOG_ERROR(inst, "fmi2SetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    core_restore(inst, (const Snapshot *)FMUstate);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2FreeFMUstate", M_ANY);
    if (FMUstate && *FMUstate) {
        ((Fmi2Instance *)c)->cb.freeMemory(*FMUstate);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize", M_ANY);
    (void)FMUstate;
    if (!size) {
        LOG_ERROR(inst, "fmi2SerializedFMUstateSize: size is NULL");
        return fmi2Error;
    }
    *size = core_serialized_size();
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size) {
    ENTER("fmi2SerializeFMUstate", M_ANY);
    return (fmi2Status)core_serialize(inst, (const Snapshot *)FMUstate, (unsigned char *)serializedState, size);
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate) {
    Snapshot tmp;
    ENTER("fmi2DeSerializeFMUstate", M_ANY);
    if (!FMUstate) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (core_deserialize(inst, (const unsigned char *)serializedState, size, &tmp) != ST_OK) return fmi2Error;
    if (!*FMUstate && !(*FMUstate = alloc_snapshot((Fmi2Instance *)c))) return fmi2Error;
    memcpy(*FMUstate, &tmp, sizeof tmp);
    return fmi2OK;
}

/* ---- not supported (capability flags say so) -------------------------------------- */

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ENTER("fmi2GetDirectionalDerivative", M_ANY);
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    UNSUPPORTED("fmi2GetDirectionalDerivative", "providesDirectionalDerivative=false");
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
    ENTER("fmi2SetRealInputDerivatives", M_ANY);
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED("fmi2SetRealInputDerivatives", "canInterpolateInputs=false");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    ENTER("fmi2GetRealOutputDerivatives", M_ANY);
    (void)vr; (void)nvr; (void)order; (void)value;
    UNSUPPORTED("fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder=0");
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep", M_ANY);
    UNSUPPORTED("fmi2CancelStep", "doStep always completes synchronously");
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ENTER("fmi2GetStatus", M_ANY);
    (void)s; (void)value;
    LOG_ERROR(inst, "fmi2GetStatus: not supported (doStep never returns fmi2Pending)");
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    ENTER("fmi2GetRealStatus", M_ANY);
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->s.d.time;
        return fmi2OK;
    }
    LOG_ERROR(inst, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is supported");
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    ENTER("fmi2GetIntegerStatus", M_ANY);
    (void)s; (void)value;
    LOG_ERROR(inst, "fmi2GetIntegerStatus: not supported");
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    ENTER("fmi2GetBooleanStatus", M_ANY);
    if (s == fmi2Terminated && value) {
        *value = fmi2False;
        return fmi2OK;
    }
    LOG_ERROR(inst, "fmi2GetBooleanStatus: only fmi2Terminated is supported");
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    ENTER("fmi2GetStringStatus", M_ANY);
    (void)s; (void)value;
    LOG_ERROR(inst, "fmi2GetStringStatus: not supported");
    return fmi2Discard;
}

/* ---- Co-Simulation ---------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER("fmi2DoStep", M_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)core_do_step(inst, currentCommunicationPoint, communicationStepSize);
}

/* ---- Model Exchange --------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ENTER("fmi2EnterEventMode", M_STEP | M_EVENT);
    if (inst->kind != KIND_ME) {
        LOG_ERROR(inst, "fmi2EnterEventMode: only for Model Exchange");
        return fmi2Error;
    }
    inst->mode = M_EVENT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    int changed, defined;
    double next;
    ENTER("fmi2NewDiscreteStates", M_EVENT);
    if (!eventInfo) {
        LOG_ERROR(inst, "fmi2NewDiscreteStates: eventInfo is NULL");
        return fmi2Error;
    }
    core_new_discrete_states(inst, &changed, &defined, &next);
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = defined ? fmi2True : fmi2False;
    eventInfo->nextEventTime = next;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ENTER("fmi2EnterContinuousTimeMode", M_EVENT);
    inst->mode = M_STEP;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ENTER("fmi2CompletedIntegratorStep", M_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!enterEventMode || !terminateSimulation) {
        LOG_ERROR(inst, "fmi2CompletedIntegratorStep: NULL argument");
        return fmi2Error;
    }
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return (fmi2Status)core_completed_integrator_step(inst);
}

FMI2_Export fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ENTER("fmi2SetTime", M_EVENT | M_STEP);
    return (fmi2Status)core_set_time(inst, time);
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    ENTER("fmi2SetContinuousStates", M_EVENT | M_STEP);
    return (fmi2Status)core_set_states(inst, x, nx);
}

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    ENTER("fmi2GetDerivatives", M_RUNNING | M_TERMINATED);
    return (fmi2Status)core_get_derivatives(inst, derivatives, nx);
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    ENTER("fmi2GetEventIndicators", M_RUNNING | M_TERMINATED);
    return (fmi2Status)core_get_event_indicators(inst, eventIndicators, ni);
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    ENTER("fmi2GetContinuousStates", M_RUNNING | M_TERMINATED);
    return (fmi2Status)core_get_states(inst, x, nx);
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    ENTER("fmi2GetNominalsOfContinuousStates", M_ANY);
    return (fmi2Status)core_get_nominals(inst, x_nominal, nx);
}
