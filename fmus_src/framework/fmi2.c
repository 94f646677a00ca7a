/*
 * The FMI 2.0 API (Model Exchange and Co-Simulation in one binary), written once for
 * all models: a thin translation of FMI 2.0 types and callbacks onto the instance
 * (instance.h) and its jobs: api_common.c, values.c, cosim.c, model_exchange.c,
 * fmu_state.c. Every FMI 2.0 function is exported; the ones a capability flag says we
 * lack return fmi2Error and log why.
 */
#include "fmi2Functions.h"
#include "api_common.h"
#include "cosim.h"
#include "fmu_state.h"
#include "model_exchange.h"

typedef struct {
    Instance core; /* first member: an Fmi2Instance* is an Instance* */
    fmi2CallbackFunctions cb;
} Fmi2Instance;

static void log_fmi2(Instance *inst, Status status, const char *category, const char *message) {
    Fmi2Instance *f = (Fmi2Instance *)inst;
    if (f->cb.logger)
        f->cb.logger(f->cb.componentEnvironment, inst->name, (fmi2Status)status, category, "%s", message);
}

/* FMU states live in memory from the importer's callbacks. */
static void *allocate_state(Instance *inst, size_t size) { return ((Fmi2Instance *)inst)->cb.allocateMemory(1, size); }
static void free_state(Instance *inst, void *state) { ((Fmi2Instance *)inst)->cb.freeMemory(state); }

API_ELEMENT_ACCESS(fmi2Real)
API_ELEMENT_ACCESS(fmi2Integer)
API_ELEMENT_ACCESS(fmi2Boolean)

#define ENTER(fn, allowed) API_ENTER(c, fn, allowed, fmi2Error)
#define RETURN(status) return (fmi2Status)(status)
#define UNSUPPORTED(fn, why) RETURN(api_unsupported(inst, fn, why))

/* ---- common functions ------------------------------------------------------------- */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging", M_ANY);
    RETURN(api_set_debug_logging(inst, "fmi2SetDebugLogging", loggingOn, nCategories, categories));
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    Fmi2Instance *f;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    f = (Fmi2Instance *)functions->allocateMemory(1, sizeof(Fmi2Instance));
    if (!f) return NULL;
    f->cb = *functions;
    core_setup(&f->core, fmuType == fmi2ModelExchange ? KIND_ME : KIND_CS,
               instanceName ? instanceName : MODEL_IDENTIFIER_STRING, loggingOn, log_fmi2);
    if (!api_check_identity(&f->core, "fmi2Instantiate", instanceName, fmuGUID, "GUID")) {
        functions->freeMemory(f);
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        LOG_ERROR(&f->core, "fmi2Instantiate: unknown FMU type %d", (int)fmuType);
        functions->freeMemory(f);
        return NULL;
    }
    if (!api_register_instance(&f->core, "fmi2Instantiate")) {
        functions->freeMemory(f);
        return NULL;
    }
    return f;
}

/* A handle that is not a live instance (freed already, never one) is left alone. */
FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    Fmi2Instance *f = (Fmi2Instance *)c;
    if (api_unregister_instance(f)) f->cb.freeMemory(f);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ENTER("fmi2SetupExperiment", M_INSTANTIATED);
    if (!api_check_experiment(inst, "fmi2SetupExperiment", startTime, stopTimeDefined, stopTime)) return fmi2Error;
    inst->s.d.time = startTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ENTER("fmi2EnterInitializationMode", M_INSTANTIATED);
    RETURN(core_enter_initialization(inst, inst->s.d.time));
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER("fmi2ExitInitializationMode", M_INIT);
    RETURN(core_exit_initialization(inst));
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER("fmi2Terminate", M_STEP | M_EVENT | M_ERROR);
    RETURN(api_terminate(inst));
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    ENTER("fmi2Reset", M_ANY);
    core_reset(inst);
    return fmi2OK;
}

/* ---- get / set -------------------------------------------------------------------- */

#define GETTER(FN, TYPE, VT)                                                                              \
    FMI2_Export fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, TYPE value[]) { \
        ENTER(#FN, API_GET_MODES);                                                                        \
        RETURN(api_get_values(inst, #FN, vr, nvr, VT, value, nvr, store_##TYPE));                         \
    }
#define SETTER(FN, TYPE, VT)                                                                                    \
    FMI2_Export fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const TYPE value[]) { \
        ENTER(#FN, API_SET_MODES);                                                                              \
        RETURN(api_set_values(inst, #FN, vr, nvr, VT, value, nvr, load_##TYPE));                                \
    }
/* String variables: this framework has none. */
#define NO_STRINGS(FN, CONST)                                                                                   \
    FMI2_Export fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, CONST fmi2String value[]) { \
        ENTER(#FN, M_ANY);                                                                                      \
        RETURN(api_no_variables_of_type(inst, #FN, vr, nvr));                                                   \
    }

GETTER(fmi2GetReal, fmi2Real, T_REAL)
GETTER(fmi2GetInteger, fmi2Integer, T_INTEGER)
GETTER(fmi2GetBoolean, fmi2Boolean, T_BOOLEAN)
SETTER(fmi2SetReal, fmi2Real, T_REAL)
SETTER(fmi2SetInteger, fmi2Integer, T_INTEGER)
SETTER(fmi2SetBoolean, fmi2Boolean, T_BOOLEAN)
NO_STRINGS(fmi2GetString, )
NO_STRINGS(fmi2SetString, const)

/* ---- FMU state -------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2GetFMUstate", M_ANY);
    RETURN(fmu_state_get(inst, "fmi2GetFMUstate", FMUstate, allocate_state));
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ENTER("fmi2SetFMUstate", M_ANY);
    RETURN(fmu_state_set(inst, "fmi2SetFMUstate", FMUstate));
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2FreeFMUstate", M_ANY);
    RETURN(fmu_state_free(inst, "fmi2FreeFMUstate", FMUstate, free_state));
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    ENTER("fmi2SerializedFMUstateSize", M_ANY);
    RETURN(fmu_state_serialized_size(inst, "fmi2SerializedFMUstateSize", size));
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size) {
    ENTER("fmi2SerializeFMUstate", M_ANY);
    RETURN(fmu_state_serialize(inst, "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size));
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate) {
    ENTER("fmi2DeSerializeFMUstate", M_ANY);
    RETURN(fmu_state_deserialize(inst, "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size,
                                 FMUstate, allocate_state));
}

/* ---- not supported (capability flags say so) -------------------------------------- */

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ENTER("fmi2GetDirectionalDerivative", M_ANY);
    UNSUPPORTED("fmi2GetDirectionalDerivative", "providesDirectionalDerivative=false");
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
    ENTER("fmi2SetRealInputDerivatives", M_INIT | M_STEP);
    RETURN(api_set_input_derivatives(inst, "fmi2SetRealInputDerivatives", vr, nvr, order, value));
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    ENTER("fmi2GetRealOutputDerivatives", M_INIT | M_STEP);
    RETURN(api_get_output_derivatives(inst, "fmi2GetRealOutputDerivatives", vr, nvr, order, value));
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep", M_ANY);
    UNSUPPORTED("fmi2CancelStep", "doStep always completes synchronously");
}

/* Status queries: fmi2Discard for what a synchronous doStep never has to report. */
FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    ENTER("fmi2GetStatus", M_ANY);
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
    LOG_ERROR(inst, "fmi2GetStringStatus: not supported");
    return fmi2Discard;
}

/* ---- Co-Simulation ---------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    ENTER("fmi2DoStep", M_STEP);
    if (!api_check_do_step(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize)) return fmi2Error;
    RETURN(core_do_step(inst, currentCommunicationPoint, communicationStepSize));
}

/* ---- Model Exchange --------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ENTER("fmi2EnterEventMode", M_STEP | M_EVENT);
    RETURN(api_enter_event_mode(inst, "fmi2EnterEventMode"));
}

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    int changed, defined;
    double next;
    ENTER("fmi2NewDiscreteStates", M_EVENT);
    if (!api_check_not_null(inst, "fmi2NewDiscreteStates", eventInfo, "eventInfo")) return fmi2Error;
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
    RETURN(api_enter_continuous_time_mode(inst));
}

FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    ENTER("fmi2CompletedIntegratorStep", M_STEP);
    if (!api_check_not_null(inst, "fmi2CompletedIntegratorStep", enterEventMode, "enterEventMode") ||
        !api_check_not_null(inst, "fmi2CompletedIntegratorStep", terminateSimulation, "terminateSimulation"))
        return fmi2Error;
    int enter = 0;
    const Status status = core_completed_integrator_step(inst, &enter);
    *enterEventMode = enter ? fmi2True : fmi2False;
    *terminateSimulation = fmi2False;
    RETURN(status);
}

FMI2_Export fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ENTER("fmi2SetTime", M_EVENT | M_STEP);
    RETURN(core_set_time(inst, time));
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    ENTER("fmi2SetContinuousStates", M_EVENT | M_STEP);
    RETURN(core_set_states(inst, x, nx));
}

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    ENTER("fmi2GetDerivatives", M_RUNNING | M_TERMINATED);
    RETURN(core_get_derivatives(inst, derivatives, nx));
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    ENTER("fmi2GetEventIndicators", M_RUNNING | M_TERMINATED);
    RETURN(core_get_event_indicators(inst, eventIndicators, ni));
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    ENTER("fmi2GetContinuousStates", M_RUNNING | M_TERMINATED);
    RETURN(core_get_states(inst, x, nx));
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    ENTER("fmi2GetNominalsOfContinuousStates", M_ANY);
    RETURN(core_get_nominals(inst, x_nominal, nx));
}
