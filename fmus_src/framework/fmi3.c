/*
 * The FMI 3.0 API (Model Exchange and Co-Simulation in one binary) on the same
 * instance core as fmi2.c: a thin translation of FMI 3.0 types and callbacks onto
 * api_common.c and the instance's jobs (fmi2.c names them). Real variables are
 * Float64, Integer variables Int32.
 * Two kinds of variables exist only here: the independent variable `time` and one
 * Float64 local per event indicator (FMI 3.0 declares event indicators as
 * variables); their value references follow the model's (see describe.c).
 * Every FMI 3.0 function is exported; the ones we lack return fmi3Error and log why.
 */
#include <stdlib.h>

#include "fmi3Functions.h"
#include "api_common.h"
#include "cosim.h"
#include "fmu_state.h"
#include "model_exchange.h"

#define VR_TIME ((unsigned)NUMBER_OF_VARIABLES)
#define VR_Z0 ((unsigned)NUMBER_OF_VARIABLES + 1u)

typedef struct {
    Instance core; /* first member: an Fmi3Instance* is an Instance* */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
} Fmi3Instance;

static void log_fmi3(Instance *inst, Status status, const char *category, const char *message) {
    Fmi3Instance *f = (Fmi3Instance *)inst;
    if (f->logger) f->logger(f->env, (fmi3Status)status, category, message);
}

/* FMI 3.0 has no memory callbacks: instances and FMU states come from malloc. */
static void *allocate_state(Instance *inst, size_t size) { return malloc(size); }
static void free_state(Instance *inst, void *state) { free(state); }

API_ELEMENT_ACCESS(fmi3Float64)
API_ELEMENT_ACCESS(fmi3Int32)
API_ELEMENT_ACCESS(fmi3Boolean)

#define ENTER(fn, allowed) API_ENTER(instance, fn, allowed, fmi3Error)
#define RETURN(status) return (fmi3Status)(status)
#define UNSUPPORTED(fn, why) RETURN(api_unsupported(inst, fn, why))

/* ---- instantiation and life cycle ------------------------------------------------- */

static fmi3Instance instantiate(Kind kind, const char *fn, fmi3String instanceName, fmi3String token,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback logger) {
    Fmi3Instance *f = (Fmi3Instance *)calloc(1, sizeof(Fmi3Instance));
    if (!f) return NULL;
    f->env = env;
    f->logger = logger;
    core_setup(&f->core, kind, instanceName ? instanceName : MODEL_IDENTIFIER_STRING, loggingOn, log_fmi3);
    if (!api_check_identity(&f->core, fn, instanceName, token, "instantiation token") ||
        !api_register_instance(&f->core, fn)) {
        free(f);
        return NULL;
    }
    return f;
}

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                           const fmi3String categories[]) {
    ENTER("fmi3SetDebugLogging", M_ANY);
    RETURN(api_set_debug_logging(inst, "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage) {
    return instantiate(KIND_ME, "fmi3InstantiateModelExchange", instanceName, instantiationToken, loggingOn,
                       instanceEnvironment, logMessage);
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference requiredIntermediateVariables[], size_t nRequiredIntermediateVariables,
    fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3IntermediateUpdateCallback intermediateUpdate) {
    fmi3Instance f = instantiate(KIND_CS, "fmi3InstantiateCoSimulation", instanceName, instantiationToken,
                                 loggingOn, instanceEnvironment, logMessage);
    if (f && eventModeUsed) {
        LOG_ERROR((Instance *)f, "fmi3InstantiateCoSimulation: event mode is not supported (hasEventMode=false)");
        fmi3FreeInstance(f);
        return NULL;
    }
    return f;
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption) {
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: Scheduled Execution is not supported by this FMU");
    return NULL;
}

/* A handle that is not a live instance (freed already, never one) is left alone. */
FMI3_Export void fmi3FreeInstance(fmi3Instance instance) {
    if (api_unregister_instance(instance)) free(instance);
}

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    ENTER("fmi3EnterInitializationMode", M_INSTANTIATED);
    if (!api_check_experiment(inst, "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime))
        return fmi3Error;
    RETURN(core_enter_initialization(inst, startTime));
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    ENTER("fmi3ExitInitializationMode", M_INIT);
    RETURN(core_exit_initialization(inst));
}

FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    ENTER("fmi3EnterEventMode", M_STEP | M_EVENT);
    RETURN(api_enter_event_mode(inst, "fmi3EnterEventMode"));
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance instance) {
    ENTER("fmi3Terminate", M_STEP | M_EVENT | M_ERROR);
    RETURN(api_terminate(inst));
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance instance) {
    ENTER("fmi3Reset", M_ANY);
    core_reset(inst);
    return fmi3OK;
}

/* ---- get / set -------------------------------------------------------------------- */

/* Float64 also reads `time` and the event indicators, which only FMI 3.0 declares. */
FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Float64 values[], size_t nValues) {
    double z[NZ > 0 ? NZ : 1] = {0};
    int have_z = 0;
    ENTER("fmi3GetFloat64", API_GET_MODES);
    if (!api_check_value_arrays(inst, "fmi3GetFloat64", vr, nvr, values, nValues)) return fmi3Error;
    if (nvr > 0) core_update(inst);
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_TIME) {
            values[i] = inst->s.d.time;
        } else if (vr[i] >= VR_Z0 && vr[i] < VR_Z0 + NZ) {
            if (!have_z) model_event_indicators(&inst->s.d, z);
            have_z = 1;
            values[i] = z[vr[i] - VR_Z0];
        } else {
            if (!core_lookup(inst, "fmi3GetFloat64", vr[i], T_REAL)) return fmi3Error;
            values[i] = core_load(inst, vr[i]);
        }
    }
    return fmi3OK;
}

#define GETTER(FN, TYPE, VT)                                                                                  \
    FMI3_Export fmi3Status FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, TYPE values[], \
                              size_t nValues) {                                                               \
        ENTER(#FN, API_GET_MODES);                                                                            \
        RETURN(api_get_values(inst, #FN, vr, nvr, VT, values, nValues, store_##TYPE));                        \
    }
#define SETTER(FN, TYPE, VT)                                                                                  \
    FMI3_Export fmi3Status FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,               \
                              const TYPE values[], size_t nValues) {                                          \
        ENTER(#FN, API_SET_MODES);                                                                            \
        RETURN(api_set_values(inst, #FN, vr, nvr, VT, values, nValues, load_##TYPE));                         \
    }
/* Types this model has no variables of: the call is valid only with no value references. */
#define NO_SUCH_TYPE(FN, CONST, TYPE)                                                                         \
    FMI3_Export fmi3Status FN(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,               \
                              CONST TYPE values[], size_t nValues) {                                          \
        ENTER(#FN, M_ANY);                                                                                    \
        RETURN(api_no_variables_of_type(inst, #FN, vr, nvr));                                                 \
    }

GETTER(fmi3GetInt32, fmi3Int32, T_INTEGER)
GETTER(fmi3GetBoolean, fmi3Boolean, T_BOOLEAN)
SETTER(fmi3SetFloat64, fmi3Float64, T_REAL)
SETTER(fmi3SetInt32, fmi3Int32, T_INTEGER)
SETTER(fmi3SetBoolean, fmi3Boolean, T_BOOLEAN)

NO_SUCH_TYPE(fmi3GetFloat32, , fmi3Float32)
NO_SUCH_TYPE(fmi3GetInt8, , fmi3Int8)
NO_SUCH_TYPE(fmi3GetUInt8, , fmi3UInt8)
NO_SUCH_TYPE(fmi3GetInt16, , fmi3Int16)
NO_SUCH_TYPE(fmi3GetUInt16, , fmi3UInt16)
NO_SUCH_TYPE(fmi3GetUInt32, , fmi3UInt32)
NO_SUCH_TYPE(fmi3GetInt64, , fmi3Int64)
NO_SUCH_TYPE(fmi3GetUInt64, , fmi3UInt64)
NO_SUCH_TYPE(fmi3GetString, , fmi3String)
NO_SUCH_TYPE(fmi3SetFloat32, const, fmi3Float32)
NO_SUCH_TYPE(fmi3SetInt8, const, fmi3Int8)
NO_SUCH_TYPE(fmi3SetUInt8, const, fmi3UInt8)
NO_SUCH_TYPE(fmi3SetInt16, const, fmi3Int16)
NO_SUCH_TYPE(fmi3SetUInt16, const, fmi3UInt16)
NO_SUCH_TYPE(fmi3SetUInt32, const, fmi3UInt32)
NO_SUCH_TYPE(fmi3SetInt64, const, fmi3Int64)
NO_SUCH_TYPE(fmi3SetUInt64, const, fmi3UInt64)
NO_SUCH_TYPE(fmi3SetString, const, fmi3String)

FMI3_Export fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                     size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    ENTER("fmi3GetBinary", M_ANY);
    RETURN(api_no_variables_of_type(inst, "fmi3GetBinary", vr, nvr));
}

FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                     const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    ENTER("fmi3SetBinary", M_ANY);
    RETURN(api_no_variables_of_type(inst, "fmi3SetBinary", vr, nvr));
}

FMI3_Export fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    fmi3Clock values[]) {
    ENTER("fmi3GetClock", M_ANY);
    UNSUPPORTED("fmi3GetClock", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Clock values[]) {
    ENTER("fmi3SetClock", M_ANY);
    UNSUPPORTED("fmi3SetClock", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference vr,
                                                           size_t *nDependencies) {
    ENTER("fmi3GetNumberOfVariableDependencies", M_ANY);
    UNSUPPORTED("fmi3GetNumberOfVariableDependencies", "dependencies are not declared: every unknown may depend on every known");
}

FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    ENTER("fmi3GetVariableDependencies", M_ANY);
    UNSUPPORTED("fmi3GetVariableDependencies", "dependencies are not declared");
}

/* ---- FMU state -------------------------------------------------------------------- */

FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3GetFMUState", M_ANY);
    RETURN(fmu_state_get(inst, "fmi3GetFMUState", FMUState, allocate_state));
}

FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    ENTER("fmi3SetFMUState", M_ANY);
    RETURN(fmu_state_set(inst, "fmi3SetFMUState", FMUState));
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    ENTER("fmi3FreeFMUState", M_ANY);
    RETURN(fmu_state_free(inst, "fmi3FreeFMUState", FMUState, free_state));
}

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    ENTER("fmi3SerializedFMUStateSize", M_ANY);
    RETURN(fmu_state_serialized_size(inst, "fmi3SerializedFMUStateSize", size));
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                             size_t size) {
    ENTER("fmi3SerializeFMUState", M_ANY);
    RETURN(fmu_state_serialize(inst, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState) {
    ENTER("fmi3DeserializeFMUState", M_ANY);
    RETURN(fmu_state_deserialize(inst, "fmi3DeserializeFMUState", serializedState, size, FMUState, allocate_state));
}

/* ---- not supported ---------------------------------------------------------------- */

FMI3_Export fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                                    size_t nSensitivity) {
    ENTER("fmi3GetDirectionalDerivative", M_ANY);
    UNSUPPORTED("fmi3GetDirectionalDerivative", "providesDirectionalDerivatives=false");
}

FMI3_Export fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                                size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                                const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                                size_t nSensitivity) {
    ENTER("fmi3GetAdjointDerivative", M_ANY);
    UNSUPPORTED("fmi3GetAdjointDerivative", "providesAdjointDerivatives=false");
}

FMI3_Export fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    ENTER("fmi3EnterConfigurationMode", M_ANY);
    UNSUPPORTED("fmi3EnterConfigurationMode", "the model has no structural parameters");
}

FMI3_Export fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    ENTER("fmi3ExitConfigurationMode", M_ANY);
    UNSUPPORTED("fmi3ExitConfigurationMode", "the model has no structural parameters");
}

FMI3_Export fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                              fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    ENTER("fmi3GetIntervalDecimal", M_ANY);
    UNSUPPORTED("fmi3GetIntervalDecimal", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                               fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                               fmi3IntervalQualifier qualifiers[]) {
    ENTER("fmi3GetIntervalFraction", M_ANY);
    UNSUPPORTED("fmi3GetIntervalFraction", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                           fmi3Float64 shifts[]) {
    ENTER("fmi3GetShiftDecimal", M_ANY);
    UNSUPPORTED("fmi3GetShiftDecimal", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                            fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    ENTER("fmi3GetShiftFraction", M_ANY);
    UNSUPPORTED("fmi3GetShiftFraction", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                              const fmi3Float64 intervals[]) {
    ENTER("fmi3SetIntervalDecimal", M_ANY);
    UNSUPPORTED("fmi3SetIntervalDecimal", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                               const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    ENTER("fmi3SetIntervalFraction", M_ANY);
    UNSUPPORTED("fmi3SetIntervalFraction", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                           const fmi3Float64 shifts[]) {
    ENTER("fmi3SetShiftDecimal", M_ANY);
    UNSUPPORTED("fmi3SetShiftDecimal", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                            const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    ENTER("fmi3SetShiftFraction", M_ANY);
    UNSUPPORTED("fmi3SetShiftFraction", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    ENTER("fmi3EvaluateDiscreteStates", M_ANY);
    UNSUPPORTED("fmi3EvaluateDiscreteStates", "the model has no clocks");
}

FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                                const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    ENTER("fmi3GetOutputDerivatives", M_INIT | M_STEP);
    if (nValues < nvr) {
        LOG_ERROR(inst, "fmi3GetOutputDerivatives: %u values for %u value references", (unsigned)nValues, (unsigned)nvr);
        return fmi3Error;
    }
    RETURN(api_get_output_derivatives(inst, "fmi3GetOutputDerivatives", vr, nvr, orders, values));
}

FMI3_Export fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                                  fmi3Float64 activationTime) {
    ENTER("fmi3ActivateModelPartition", M_ANY);
    UNSUPPORTED("fmi3ActivateModelPartition", "Scheduled Execution is not supported");
}

/* ---- events (Model Exchange) -------------------------------------------------------- */

FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    int changed, defined;
    double next;
    ENTER("fmi3UpdateDiscreteStates", M_EVENT);
    core_new_discrete_states(inst, &changed, &defined, &next);
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = false;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = changed != 0;
    if (nextEventTimeDefined) *nextEventTimeDefined = defined != 0;
    if (nextEventTime) *nextEventTime = next;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    ENTER("fmi3EnterContinuousTimeMode", M_EVENT);
    RETURN(api_enter_continuous_time_mode(inst));
}

FMI3_Export fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    ENTER("fmi3CompletedIntegratorStep", M_STEP);
    if (!api_check_not_null(inst, "fmi3CompletedIntegratorStep", enterEventMode, "enterEventMode") ||
        !api_check_not_null(inst, "fmi3CompletedIntegratorStep", terminateSimulation, "terminateSimulation"))
        return fmi3Error;
    int enter = 0;
    const Status status = core_completed_integrator_step(inst, &enter);
    *enterEventMode = enter != 0;
    *terminateSimulation = false;
    RETURN(status);
}

FMI3_Export fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    ENTER("fmi3SetTime", M_EVENT | M_STEP);
    RETURN(core_set_time(inst, time));
}

FMI3_Export fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    ENTER("fmi3SetContinuousStates", M_EVENT | M_STEP);
    RETURN(core_set_states(inst, x, nx));
}

FMI3_Export fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nx) {
    ENTER("fmi3GetContinuousStateDerivatives", M_RUNNING | M_TERMINATED);
    RETURN(core_get_derivatives(inst, derivatives, nx));
}

FMI3_Export fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nz) {
    ENTER("fmi3GetEventIndicators", M_RUNNING | M_TERMINATED);
    RETURN(core_get_event_indicators(inst, eventIndicators, nz));
}

FMI3_Export fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    ENTER("fmi3GetContinuousStates", M_RUNNING | M_TERMINATED);
    RETURN(core_get_states(inst, x, nx));
}

FMI3_Export fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nx) {
    ENTER("fmi3GetNominalsOfContinuousStates", M_ANY);
    RETURN(core_get_nominals(inst, nominals, nx));
}

FMI3_Export fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    ENTER("fmi3GetNumberOfEventIndicators", M_ANY);
    if (!api_check_not_null(inst, "fmi3GetNumberOfEventIndicators", nEventIndicators, "nEventIndicators"))
        return fmi3Error;
    *nEventIndicators = NZ;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    ENTER("fmi3GetNumberOfContinuousStates", M_ANY);
    if (!api_check_not_null(inst, "fmi3GetNumberOfContinuousStates", nContinuousStates, "nContinuousStates"))
        return fmi3Error;
    *nContinuousStates = NX;
    return fmi3OK;
}

/* ---- Co-Simulation ---------------------------------------------------------------- */

FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    ENTER("fmi3EnterStepMode", M_ANY);
    UNSUPPORTED("fmi3EnterStepMode", "Co-Simulation without event mode enters step mode on its own");
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                                  fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Status st;
    ENTER("fmi3DoStep", M_STEP);
    st = !api_check_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize)
             ? ST_ERROR
             : core_do_step(inst, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (earlyReturn) *earlyReturn = false;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->s.d.time;
    RETURN(st);
}
