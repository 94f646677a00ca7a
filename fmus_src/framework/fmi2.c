/*
 * The FMI 2.0 API (Model Exchange and Co-Simulation), written once for all models.
 * A model supplies only its physics through model.h. Every API function is exported;
 * the ones a capability flag says we lack return fmi2Error and log why.
 */
#include <float.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"

#define STR_(x) #x
#define STR(x) STR_(x)
#ifndef MODEL_IDENTIFIER
#error "MODEL_IDENTIFIER must be defined (by fmu_build/CMakeLists.txt)"
#endif
#ifndef MODEL_GUID
#error "MODEL_GUID must be defined (by fmu_build/CMakeLists.txt)"
#endif

typedef enum {
    M_INSTANTIATED = 1 << 0,
    M_INIT = 1 << 1,
    M_STEP = 1 << 2,       /* CS: stepping; ME: continuous-time mode */
    M_EVENT = 1 << 3,      /* ME only */
    M_TERMINATED = 1 << 4,
    M_ERROR = 1 << 5,
} Mode;

#define M_ANY (M_INSTANTIATED | M_INIT | M_STEP | M_EVENT | M_TERMINATED | M_ERROR)
#define M_SETUP (M_INSTANTIATED | M_INIT)
#define M_RUNNING (M_INIT | M_STEP | M_EVENT)

#define STATE_MAGIC 0x54524143u /* "TRAC" */

typedef struct {
    unsigned magic;
    unsigned size;
    char guid[40];
} StateHeader;

typedef struct {
    ModelData d;
    int dirty;      /* inputs/parameters/states changed since the last model_calculate */
} Snapshot;

typedef struct {
    Snapshot s;     /* everything restored by fmi2SetFMUstate */
    Mode mode;
    fmi2Type type;
    fmi2Boolean logging_on;
    fmi2CallbackFunctions cb;
    char name[128];
    ModelData backup; /* pre-step copy, restored when a doStep fails */
} Instance;

/* ---- logging -------------------------------------------------------------------- */

static void log_msg(Instance *inst, fmi2Status status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!inst || !inst->cb.logger) return;
    if (status == fmi2OK && !inst->logging_on) return; /* errors and warnings always */
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, "%s", buf);
}

#define LOG_ERROR(inst, ...) log_msg(inst, fmi2Error, "logStatusError", __VA_ARGS__)
#define LOG_WARNING(inst, ...) log_msg(inst, fmi2Warning, "logStatusWarning", __VA_ARGS__)
#define LOG_EVENT(inst, ...) log_msg(inst, fmi2OK, "logEvents", __VA_ARGS__)

static const char *mode_name(Mode m) {
    switch (m) {
    case M_INSTANTIATED: return "instantiated";
    case M_INIT: return "initialization mode";
    case M_STEP: return "step/continuous-time mode";
    case M_EVENT: return "event mode";
    case M_TERMINATED: return "terminated";
    case M_ERROR: return "error";
    }
    return "?";
}

/* Common entry check: a live instance in an allowed mode. */
static int check_state(Instance *inst, const char *fn, int allowed) {
    if (!inst) return 0;
    if (!(inst->mode & allowed)) {
        LOG_ERROR(inst, "%s: not allowed in %s", fn, mode_name(inst->mode));
        return 0;
    }
    return 1;
}

#define ENTER(fn, allowed)                                   \
    Instance *inst = (Instance *)c;                          \
    if (!check_state(inst, fn, allowed)) return fmi2Error;

static int check_array(Instance *inst, const char *fn, size_t n, const void *a, const char *what) {
    if (n > 0 && !a) {
        LOG_ERROR(inst, "%s: %s is NULL for %u values", fn, what, (unsigned)n);
        return 0;
    }
    return 1;
}

/* ---- model helpers ---------------------------------------------------------------- */

static void set_start_values(ModelData *d) {
    memset(d, 0, sizeof *d);
    for (int i = 0; i < NUMBER_OF_VARIABLES; i++) {
        const VarInfo *v = &MODEL_VARS[i];
        char *p = (char *)d + v->offset;
        if (v->type == T_REAL) *(double *)p = v->start;
        else *(int *)p = (int)v->start;
    }
    d->next_event_time = INFINITY;
}

/* Bring outputs and derivatives up to date with the inputs. */
static void update(Instance *inst) {
    if (!inst->s.dirty) return;
    if (inst->mode & (M_INSTANTIATED | M_INIT)) model_init(&inst->s.d);
    model_calculate(&inst->s.d);
    inst->s.dirty = 0;
}

static void store_indicators(ModelData *d) {
#if NZ > 0
    model_event_indicators(d, d->z_prev);
#else
    (void)d;
#endif
}

/* Event handling after an accepted solver step (Co-Simulation): the same discrete
 * changes an ME importer would trigger from the event indicators and time events. */
static void handle_events_cs(Instance *inst) {
    ModelData *d = &inst->s.d;
    int event = d->time >= d->next_event_time - 1e-12;
#if NZ > 0
    double z[NZ];
    model_event_indicators(d, z);
    for (int i = 0; i < NZ && !event; i++)
        if ((z[i] > 0) != (d->z_prev[i] > 0)) event = 1;
#endif
    if (!event) {
#if NZ > 0
        memcpy(d->z_prev, z, sizeof z);
#endif
        return;
    }
    if (d->time >= d->next_event_time - 1e-12) d->next_event_time = INFINITY;
    model_event_update(d);
    model_calculate(d);
    store_indicators(d);
    LOG_EVENT(inst, "event at t=%.9g", d->time);
}

static const VarInfo *lookup(Instance *inst, const char *fn, fmi2ValueReference vr, VarType type) {
    static const char *tn[] = {"Real", "Integer", "Boolean"};
    if (vr >= NUMBER_OF_VARIABLES) {
        LOG_ERROR(inst, "%s: unknown value reference %u", fn, (unsigned)vr);
        return NULL;
    }
    if (MODEL_VARS[vr].type != type) {
        LOG_ERROR(inst, "%s: value reference %u is variable '%s', which is not of type %s", fn,
                  (unsigned)vr, MODEL_VARS[vr].name, tn[type]);
        return NULL;
    }
    return &MODEL_VARS[vr];
}

/* May variable v be set now? FMI 2.0 section 2.2.7 (Table of allowed calls). */
static int settable(Instance *inst, const char *fn, const VarInfo *v) {
    const char *why = NULL;
    int setup = (inst->mode & M_SETUP) != 0;
    switch (v->causality) {
    case C_INPUT: break;
    case C_PARAMETER:
        if (v->variability == V_FIXED && !setup) why = "is a fixed parameter and can only be set before initialization ends";
        if (v->variability == V_TUNABLE && inst->type == fmi2ModelExchange && !setup && inst->mode != M_EVENT)
            why = "is a tunable parameter and can only be set in event mode";
        break;
    case C_OUTPUT:
    case C_LOCAL:
        if (v->initial != I_EXACT && v->initial != I_APPROX) why = "is calculated by the model and cannot be set";
        else if (!setup) why = "is a start value that can only be set before initialization ends";
        break;
    default: why = "cannot be set"; break;
    }
    if (v->variability == V_CONSTANT) why = "is a constant";
    if (why) {
        LOG_ERROR(inst, "%s: variable '%s' %s", fn, v->name, why);
        return 0;
    }
    return 1;
}

static int valid_value(Instance *inst, const char *fn, const VarInfo *v, ValueReference vr, double x) {
    char msg[256];
    if (isnan(x) || isinf(x)) {
        LOG_ERROR(inst, "%s: variable '%s' rejects non-finite value %g (t=%g)", fn, v->name, x, inst->s.d.time);
        return 0;
    }
    if (v->type != T_BOOLEAN && (x < v->min || x > v->max)) {
        LOG_ERROR(inst, "%s: variable '%s' = %g [%s] is outside its range %g to %g (t=%g)", fn, v->name, x,
                  v->unit, v->min, v->max, inst->s.d.time);
        return 0;
    }
    if (model_validate(&inst->s.d, vr, x, msg, sizeof msg)) {
        LOG_ERROR(inst, "%s: variable '%s' = %g rejected: %s (t=%g)", fn, v->name, x, msg, inst->s.d.time);
        return 0;
    }
    return 1;
}

static int states_finite(Instance *inst) {
    for (int i = 0; i < NUMBER_OF_VARIABLES; i++) {
        const VarInfo *v = &MODEL_VARS[i];
        if (v->type == T_REAL && !isfinite(REAL_AT(&inst->s.d, v->offset))) {
            LOG_ERROR(inst, "variable '%s' became %g at t=%.9g: the step was rejected (try a smaller solver_step)",
                      v->name, REAL_AT(&inst->s.d, v->offset), inst->s.d.time);
            return 0;
        }
    }
    return 1;
}

static const char *state_name(size_t i) {
    for (int k = 0; k < NUMBER_OF_VARIABLES; k++)
        if (MODEL_VARS[k].offset == STATE_OFFSET[i]) return MODEL_VARS[k].name;
    return "?";
}

/* ---- common functions ------------------------------------------------------------- */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[]) {
    ENTER("fmi2SetDebugLogging", M_ANY);
    if (!check_array(inst, "fmi2SetDebugLogging", nCategories, categories, "categories")) return fmi2Error;
    for (size_t i = 0; i < nCategories; i++) {
        if (!categories[i] || (strcmp(categories[i], "logEvents") && strcmp(categories[i], "logStatusError") &&
                               strcmp(categories[i], "logStatusWarning"))) {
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
    Instance *inst;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    memset(inst, 0, sizeof *inst);
    inst->cb = *functions;
    snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : STR(MODEL_IDENTIFIER));
    inst->logging_on = loggingOn;
    inst->mode = M_INSTANTIATED;
    if (!instanceName || !*instanceName) {
        LOG_ERROR(inst, "fmi2Instantiate: missing instance name");
        functions->freeMemory(inst);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        LOG_ERROR(inst, "fmi2Instantiate: GUID '%s' does not match this binary's '%s' (modelDescription.xml and binary "
                        "come from different builds)", fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        functions->freeMemory(inst);
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        LOG_ERROR(inst, "fmi2Instantiate: unknown FMU type %d", (int)fmuType);
        functions->freeMemory(inst);
        return NULL;
    }
    inst->type = fmuType;
    set_start_values(&inst->s.d);
    inst->s.dirty = 1;
    return inst;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    inst->cb.freeMemory(inst);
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
    inst->mode = M_INIT;
    inst->s.dirty = 1;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    ENTER("fmi2ExitInitializationMode", M_INIT);
    model_init(&inst->s.d);
    model_calculate(&inst->s.d);
    store_indicators(&inst->s.d);
    inst->s.dirty = 0;
    if (!states_finite(inst)) {
        inst->mode = M_ERROR;
        return fmi2Error;
    }
    inst->mode = (inst->type == fmi2CoSimulation) ? M_STEP : M_EVENT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) {
    ENTER("fmi2Terminate", M_STEP | M_EVENT | M_ERROR);
    inst->mode = M_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    ENTER("fmi2Reset", M_ANY);
    set_start_values(&inst->s.d);
    inst->s.dirty = 1;
    inst->mode = M_INSTANTIATED;
    return fmi2OK;
}

/* ---- get / set -------------------------------------------------------------------- */

#define GETTER(FN, TYPE, CTYPE, VT)                                                        \
    FMI2_Export fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, TYPE value[]) { \
        ENTER(#FN, M_RUNNING | M_TERMINATED | M_INSTANTIATED);                             \
        if (!check_array(inst, #FN, nvr, vr, "vr") || !check_array(inst, #FN, nvr, value, "value")) \
            return fmi2Error;                                                              \
        if (nvr > 0) update(inst);                                                         \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *v = lookup(inst, #FN, vr[i], VT);                               \
            if (!v) return fmi2Error;                                                      \
            value[i] = (TYPE)(*(const CTYPE *)((const char *)&inst->s.d + v->offset));     \
        }                                                                                  \
        return fmi2OK;                                                                     \
    }

GETTER(fmi2GetReal, fmi2Real, double, T_REAL)
GETTER(fmi2GetInteger, fmi2Integer, int, T_INTEGER)
GETTER(fmi2GetBoolean, fmi2Boolean, int, T_BOOLEAN)

/* All values are checked before any is stored, so a rejected call changes nothing. */
#define SETTER(FN, TYPE, CTYPE, VT)                                                        \
    FMI2_Export fmi2Status FN(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const TYPE value[]) { \
        ENTER(#FN, M_SETUP | M_STEP | M_EVENT);                                            \
        if (!check_array(inst, #FN, nvr, vr, "vr") || !check_array(inst, #FN, nvr, value, "value")) \
            return fmi2Error;                                                              \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *v = lookup(inst, #FN, vr[i], VT);                               \
            if (!v || !settable(inst, #FN, v)) return fmi2Error;                           \
            if (!valid_value(inst, #FN, v, (ValueReference)vr[i], (double)value[i])) return fmi2Error; \
        }                                                                                  \
        for (size_t i = 0; i < nvr; i++) {                                                 \
            const VarInfo *v = &MODEL_VARS[vr[i]];                                         \
            *(CTYPE *)((char *)&inst->s.d + v->offset) = (CTYPE)value[i];                  \
        }                                                                                  \
        if (nvr > 0) inst->s.dirty = 1;                                                    \
        return fmi2OK;                                                                     \
    }

SETTER(fmi2SetReal, fmi2Real, double, T_REAL)
SETTER(fmi2SetInteger, fmi2Integer, int, T_INTEGER)

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[]) {
    ENTER("fmi2SetBoolean", M_SETUP | M_STEP | M_EVENT);
    if (!check_array(inst, "fmi2SetBoolean", nvr, vr, "vr") || !check_array(inst, "fmi2SetBoolean", nvr, value, "value"))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        const VarInfo *v = lookup(inst, "fmi2SetBoolean", vr[i], T_BOOLEAN);
        if (!v || !settable(inst, "fmi2SetBoolean", v)) return fmi2Error;
        if (!valid_value(inst, "fmi2SetBoolean", v, (ValueReference)vr[i], value[i] ? 1.0 : 0.0)) return fmi2Error;
    }
    for (size_t i = 0; i < nvr; i++)
        *(int *)((char *)&inst->s.d + MODEL_VARS[vr[i]].offset) = value[i] ? 1 : 0;
    if (nvr > 0) inst->s.dirty = 1;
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

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2GetFMUstate", M_ANY);
    if (!FMUstate) {
        LOG_ERROR(inst, "fmi2GetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    if (!*FMUstate) {
        *FMUstate = inst->cb.allocateMemory(1, sizeof(Snapshot));
        if (!*FMUstate) {
            LOG_ERROR(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(*FMUstate, &inst->s, sizeof(Snapshot));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    ENTER("fmi2SetFMUstate", M_ANY);
    if (!FMUstate) {
        LOG_ERROR(inst, "fmi2SetFMUstate: FMUstate is NULL");
        return fmi2Error;
    }
    memcpy(&inst->s, FMUstate, sizeof(Snapshot));
    if (inst->mode == M_ERROR) inst->mode = (inst->type == fmi2CoSimulation) ? M_STEP : M_EVENT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    ENTER("fmi2FreeFMUstate", M_ANY);
    if (FMUstate && *FMUstate) {
        inst->cb.freeMemory(*FMUstate);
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
    *size = sizeof(StateHeader) + sizeof(Snapshot);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size) {
    StateHeader h;
    ENTER("fmi2SerializeFMUstate", M_ANY);
    if (!FMUstate || !serializedState || size < sizeof h + sizeof(Snapshot)) {
        LOG_ERROR(inst, "fmi2SerializeFMUstate: NULL state/buffer or buffer of %u bytes < %u", (unsigned)size,
                  (unsigned)(sizeof h + sizeof(Snapshot)));
        return fmi2Error;
    }
    memset(&h, 0, sizeof h);
    h.magic = STATE_MAGIC;
    h.size = (unsigned)sizeof(Snapshot);
    snprintf(h.guid, sizeof h.guid, "%s", MODEL_GUID);
    memcpy(serializedState, &h, sizeof h);
    memcpy(serializedState + sizeof h, FMUstate, sizeof(Snapshot));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate) {
    StateHeader h;
    ENTER("fmi2DeSerializeFMUstate", M_ANY);
    if (!serializedState || !FMUstate || size != sizeof h + sizeof(Snapshot)) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: NULL argument or %u bytes where %u were expected", (unsigned)size,
                  (unsigned)(sizeof h + sizeof(Snapshot)));
        return fmi2Error;
    }
    memcpy(&h, serializedState, sizeof h);
    if (h.magic != STATE_MAGIC || h.size != sizeof(Snapshot) || strncmp(h.guid, MODEL_GUID, sizeof h.guid) != 0) {
        LOG_ERROR(inst, "fmi2DeSerializeFMUstate: the bytes are not a state of this FMU (GUID %.39s)", h.guid);
        return fmi2Error;
    }
    if (!*FMUstate) {
        *FMUstate = inst->cb.allocateMemory(1, sizeof(Snapshot));
        if (!*FMUstate) {
            LOG_ERROR(inst, "fmi2DeSerializeFMUstate: out of memory");
            return fmi2Error;
        }
    }
    memcpy(*FMUstate, serializedState + sizeof h, sizeof(Snapshot));
    return fmi2OK;
}

/* ---- not supported (capability flags say so) -------------------------------------- */

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    ENTER("fmi2GetDirectionalDerivative", M_ANY);
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    LOG_ERROR(inst, "fmi2GetDirectionalDerivative: not supported (providesDirectionalDerivative=false)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[]) {
    ENTER("fmi2SetRealInputDerivatives", M_ANY);
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERROR(inst, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[]) {
    ENTER("fmi2GetRealOutputDerivatives", M_ANY);
    (void)vr; (void)nvr; (void)order; (void)value;
    LOG_ERROR(inst, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) {
    ENTER("fmi2CancelStep", M_ANY);
    LOG_ERROR(inst, "fmi2CancelStep: not supported (doStep always completes synchronously)");
    return fmi2Error;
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
    ModelData *d;
    double t_end, h;
    long n;
    ENTER("fmi2DoStep", M_STEP);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst->type != fmi2CoSimulation) {
        LOG_ERROR(inst, "fmi2DoStep: instance was instantiated for Model Exchange");
        return fmi2Error;
    }
    d = &inst->s.d;
    if (!(communicationStepSize > 0) || !isfinite(communicationStepSize)) {
        LOG_ERROR(inst, "fmi2DoStep: communication step size %g must be positive and finite", communicationStepSize);
        return fmi2Error;
    }
    if (fabs(currentCommunicationPoint - d->time) > 1e-9 * fmax(1.0, fabs(d->time))) {
        LOG_ERROR(inst, "fmi2DoStep: communication point %.12g does not match the FMU time %.12g",
                  currentCommunicationPoint, d->time);
        return fmi2Error;
    }
    update(inst);
    memcpy(&inst->backup, d, sizeof *d);
    /* Equal sub-steps no longer than solver_step, landing exactly on t_end. */
    n = (long)ceil(communicationStepSize / d->solver_step - 1e-9);
    if (n < 1) n = 1;
    h = communicationStepSize / (double)n;
    t_end = currentCommunicationPoint + communicationStepSize;
    for (long k = 1; k <= n; k++) {
        solver_dopri5_step(d, h);
        d->time = (k == n) ? t_end : currentCommunicationPoint + (double)k * h;
        model_calculate(d);
        handle_events_cs(inst);
    }
    if (!states_finite(inst)) {
        memcpy(d, &inst->backup, sizeof *d);
        return fmi2Error;
    }
    inst->s.dirty = 0;
    return fmi2OK;
}

/* ---- Model Exchange --------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ENTER("fmi2EnterEventMode", M_STEP | M_EVENT);
    if (inst->type != fmi2ModelExchange) {
        LOG_ERROR(inst, "fmi2EnterEventMode: only for Model Exchange");
        return fmi2Error;
    }
    inst->mode = M_EVENT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *eventInfo) {
    ModelData *d;
    bool states_changed;
    ENTER("fmi2NewDiscreteStates", M_EVENT);
    if (!eventInfo) {
        LOG_ERROR(inst, "fmi2NewDiscreteStates: eventInfo is NULL");
        return fmi2Error;
    }
    d = &inst->s.d;
    update(inst);
    if (d->time >= d->next_event_time - 1e-12) d->next_event_time = INFINITY;
    states_changed = model_event_update(d);
    model_calculate(d);
    store_indicators(d);
    inst->s.dirty = 0;
    eventInfo->newDiscreteStatesNeeded = fmi2False;
    eventInfo->terminateSimulation = fmi2False;
    eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    eventInfo->valuesOfContinuousStatesChanged = states_changed ? fmi2True : fmi2False;
    eventInfo->nextEventTimeDefined = isfinite(d->next_event_time) ? fmi2True : fmi2False;
    eventInfo->nextEventTime = isfinite(d->next_event_time) ? d->next_event_time : 0.0;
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
    update(inst);
    store_indicators(&inst->s.d);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    if (!states_finite(inst)) return fmi2Error;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ENTER("fmi2SetTime", M_EVENT | M_STEP);
    if (!isfinite(time)) {
        LOG_ERROR(inst, "fmi2SetTime: time %g is not finite", time);
        return fmi2Error;
    }
    inst->s.d.time = time;
    inst->s.dirty = 1;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    ENTER("fmi2SetContinuousStates", M_EVENT | M_STEP);
    if (nx != NX || (nx > 0 && !x)) {
        LOG_ERROR(inst, "fmi2SetContinuousStates: got %u states (array %s), model has %d", (unsigned)nx,
                  x ? "given" : "NULL", NX);
        return fmi2Error;
    }
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            LOG_ERROR(inst, "fmi2SetContinuousStates: state %u ('%s') is %g at t=%g", (unsigned)i,
                      state_name(i), x[i], inst->s.d.time);
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < nx; i++) REAL_AT(&inst->s.d, STATE_OFFSET[i]) = x[i];
    inst->s.dirty = 1;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    ENTER("fmi2GetDerivatives", M_RUNNING | M_TERMINATED);
    if (nx != NX || (nx > 0 && !derivatives)) {
        LOG_ERROR(inst, "fmi2GetDerivatives: asked for %u derivatives, model has %d", (unsigned)nx, NX);
        return fmi2Error;
    }
    update(inst);
    for (size_t i = 0; i < nx; i++) derivatives[i] = REAL_AT(&inst->s.d, DERIVATIVE_OFFSET[i]);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    ENTER("fmi2GetEventIndicators", M_RUNNING | M_TERMINATED);
    if (ni != NZ || (ni > 0 && !eventIndicators)) {
        LOG_ERROR(inst, "fmi2GetEventIndicators: asked for %u indicators, model has %d", (unsigned)ni, NZ);
        return fmi2Error;
    }
    update(inst);
#if NZ > 0
    model_event_indicators(&inst->s.d, eventIndicators);
#endif
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    ENTER("fmi2GetContinuousStates", M_RUNNING | M_TERMINATED);
    if (nx != NX || (nx > 0 && !x)) {
        LOG_ERROR(inst, "fmi2GetContinuousStates: asked for %u states, model has %d", (unsigned)nx, NX);
        return fmi2Error;
    }
    for (size_t i = 0; i < nx; i++) x[i] = REAL_AT(&inst->s.d, STATE_OFFSET[i]);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    ENTER("fmi2GetNominalsOfContinuousStates", M_ANY);
    if (nx != NX || (nx > 0 && !x_nominal)) {
        LOG_ERROR(inst, "fmi2GetNominalsOfContinuousStates: asked for %u nominals, model has %d", (unsigned)nx, NX);
        return fmi2Error;
    }
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}
