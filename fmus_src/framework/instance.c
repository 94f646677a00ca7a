/* The FMI-version independent part of an instance (instance.h). */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "instance.h"

#ifndef MODEL_GUID
#error "MODEL_GUID must be defined (by fmu_build/CMakeLists.txt)"
#endif

#define STATE_MAGIC 0x54524143u /* "TRAC" */

typedef struct {
    unsigned magic;
    unsigned size;
    char guid[40];
} StateHeader;

/* ---- logging and checks ------------------------------------------------------------ */

void core_log(Instance *inst, Status status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!inst || !inst->log) return;
    if (status == ST_OK && !inst->logging_on) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    inst->log(inst, status, category, buf);
}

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

int core_check_mode(Instance *inst, const char *fn, int allowed) {
    if (!inst) return 0;
    if (!(inst->mode & allowed)) {
        LOG_ERROR(inst, "%s: not allowed in %s", fn, mode_name(inst->mode));
        return 0;
    }
    return 1;
}

int core_check_array(Instance *inst, const char *fn, size_t n, const void *a, const char *what) {
    if (n > 0 && !a) {
        LOG_ERROR(inst, "%s: %s is NULL for %u values", fn, what, (unsigned)n);
        return 0;
    }
    return 1;
}

int core_known_category(const char *c) {
    return c && (!strcmp(c, "logEvents") || !strcmp(c, "logStatusError") || !strcmp(c, "logStatusWarning"));
}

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

void core_setup(Instance *inst, Kind kind, const char *name, int logging_on, LogFunction log) {
    memset(inst, 0, sizeof *inst);
    inst->kind = kind;
    inst->log = log;
    inst->logging_on = logging_on;
    snprintf(inst->name, sizeof inst->name, "%s", name ? name : "");
    core_reset(inst);
}

void core_reset(Instance *inst) {
    set_start_values(&inst->s.d);
    inst->s.dirty = 1;
    inst->mode = M_INSTANTIATED;
}

/* ---- variables ---------------------------------------------------------------------- */

const VarInfo *core_lookup(Instance *inst, const char *fn, unsigned vr, VarType type) {
    static const char *tn[] = {"Real", "Integer", "Boolean"};
    if (vr >= NUMBER_OF_VARIABLES) {
        LOG_ERROR(inst, "%s: unknown value reference %u", fn, vr);
        return NULL;
    }
    if (MODEL_VARS[vr].type != type) {
        LOG_ERROR(inst, "%s: value reference %u is variable '%s', which is not of type %s", fn, vr,
                  MODEL_VARS[vr].name, tn[type]);
        return NULL;
    }
    return &MODEL_VARS[vr];
}

/* May variable v be set now? FMI 2.0 section 2.2.7 / FMI 3.0 section 2.3.3. */
static int settable(Instance *inst, const char *fn, const VarInfo *v) {
    const char *why = NULL;
    int setup = (inst->mode & M_SETUP) != 0;
    switch (v->causality) {
    case C_INPUT: break;
    case C_PARAMETER:
        if (v->variability == V_FIXED && !setup)
            why = "is a fixed parameter and can only be set before initialization ends";
        if (v->variability == V_TUNABLE && inst->kind == KIND_ME && !setup && inst->mode != M_EVENT)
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

int core_check_set(Instance *inst, const char *fn, unsigned vr, VarType type, double x) {
    char msg[256];
    const VarInfo *v = core_lookup(inst, fn, vr, type);
    if (!v || !settable(inst, fn, v)) return 0;
    if (isnan(x) || isinf(x)) {
        LOG_ERROR(inst, "%s: variable '%s' rejects non-finite value %g (t=%g)", fn, v->name, x, inst->s.d.time);
        return 0;
    }
    if (v->type != T_BOOLEAN && (x < v->min || x > v->max)) {
        LOG_ERROR(inst, "%s: variable '%s' = %g [%s] is outside its range %g to %g (t=%g)", fn, v->name, x,
                  v->unit, v->min, v->max, inst->s.d.time);
        return 0;
    }
    if (model_validate(&inst->s.d, (ValueReference)vr, x, msg, sizeof msg)) {
        LOG_ERROR(inst, "%s: variable '%s' = %g rejected: %s (t=%g)", fn, v->name, x, msg, inst->s.d.time);
        return 0;
    }
    return 1;
}

void core_store(Instance *inst, unsigned vr, double x) {
    const VarInfo *v = &MODEL_VARS[vr];
    char *p = (char *)&inst->s.d + v->offset;
    if (v->type == T_REAL) *(double *)p = x;
    else if (v->type == T_INTEGER) *(int *)p = (int)x;
    else *(int *)p = x != 0.0;
    inst->s.dirty = 1;
}

double core_load(Instance *inst, unsigned vr) {
    const VarInfo *v = &MODEL_VARS[vr];
    const char *p = (const char *)&inst->s.d + v->offset;
    return v->type == T_REAL ? *(const double *)p : (double)*(const int *)p;
}

/* Bring outputs and derivatives up to date with the inputs. */
void core_update(Instance *inst) {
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

static int values_finite(Instance *inst) {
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

/* ---- initialization -------------------------------------------------------------- */

Status core_enter_initialization(Instance *inst, double start_time) {
    inst->s.d.time = start_time;
    inst->mode = M_INIT;
    inst->s.dirty = 1;
    return ST_OK;
}

Status core_exit_initialization(Instance *inst) {
    char msg[256];
    /* Relations between parameters, checked once all are set (model.h). */
    if (model_validate(&inst->s.d, NUMBER_OF_VARIABLES, 0.0, msg, sizeof msg)) {
        LOG_ERROR(inst, "ExitInitializationMode: inconsistent parameters: %s", msg);
        return ST_ERROR;
    }
    model_init(&inst->s.d);
    model_calculate(&inst->s.d);
    store_indicators(&inst->s.d);
    inst->s.dirty = 0;
    if (!values_finite(inst)) {
        inst->mode = M_ERROR;
        return ST_ERROR;
    }
    inst->mode = (inst->kind == KIND_CS) ? M_STEP : M_EVENT;
    return ST_OK;
}

/* ---- Co-Simulation ----------------------------------------------------------------- */

/* Event handling after an accepted solver step: the same discrete changes an ME
 * importer would trigger from the event indicators and time events. */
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

Status core_do_step(Instance *inst, double t, double h) {
    ModelData *d = &inst->s.d;
    double t_end, dt;
    long n;
    if (inst->kind != KIND_CS) {
        LOG_ERROR(inst, "DoStep: instance was instantiated for Model Exchange");
        return ST_ERROR;
    }
    if (!(h > 0) || !isfinite(h)) {
        LOG_ERROR(inst, "DoStep: communication step size %g must be positive and finite", h);
        return ST_ERROR;
    }
    if (fabs(t - d->time) > 1e-9 * fmax(1.0, fabs(d->time))) {
        LOG_ERROR(inst, "DoStep: communication point %.12g does not match the FMU time %.12g", t, d->time);
        return ST_ERROR;
    }
    core_update(inst);
    memcpy(&inst->backup, d, sizeof *d);
    /* Equal sub-steps no longer than solver_step, landing exactly on t + h. */
    n = (long)ceil(h / d->solver_step - 1e-9);
    if (n < 1) n = 1;
    dt = h / (double)n;
    t_end = t + h;
    for (long k = 1; k <= n; k++) {
        solver_dopri5_step(d, dt);
        d->time = (k == n) ? t_end : t + (double)k * dt;
        model_calculate(d);
        handle_events_cs(inst);
    }
    if (!values_finite(inst)) {
        memcpy(d, &inst->backup, sizeof *d);
        return ST_ERROR;
    }
    inst->s.dirty = 0;
    return ST_OK;
}

/* ---- Model Exchange ---------------------------------------------------------------- */

Status core_new_discrete_states(Instance *inst, int *states_changed, int *next_defined, double *next_time) {
    ModelData *d = &inst->s.d;
    core_update(inst);
    if (d->time >= d->next_event_time - 1e-12) d->next_event_time = INFINITY;
    *states_changed = model_event_update(d) ? 1 : 0;
    model_calculate(d);
    store_indicators(d);
    inst->s.dirty = 0;
    *next_defined = isfinite(d->next_event_time) ? 1 : 0;
    *next_time = *next_defined ? d->next_event_time : 0.0;
    return ST_OK;
}

Status core_set_time(Instance *inst, double time) {
    if (!isfinite(time)) {
        LOG_ERROR(inst, "SetTime: time %g is not finite", time);
        return ST_ERROR;
    }
    inst->s.d.time = time;
    inst->s.dirty = 1;
    return ST_OK;
}

static const char *state_name(size_t i) {
    for (int k = 0; k < NUMBER_OF_VARIABLES; k++)
        if (MODEL_VARS[k].offset == STATE_OFFSET[i]) return MODEL_VARS[k].name;
    return "?";
}

static int check_count(Instance *inst, const char *fn, size_t n, int expected, const void *a) {
    if (n != (size_t)expected || (n > 0 && !a)) {
        LOG_ERROR(inst, "%s: %u values (array %s), the model has %d", fn, (unsigned)n, a ? "given" : "NULL", expected);
        return 0;
    }
    return 1;
}

Status core_set_states(Instance *inst, const double x[], size_t nx) {
    if (!check_count(inst, "SetContinuousStates", nx, NX, x)) return ST_ERROR;
    for (size_t i = 0; i < nx; i++) {
        if (!isfinite(x[i])) {
            LOG_ERROR(inst, "SetContinuousStates: state %u ('%s') is %g at t=%g", (unsigned)i, state_name(i), x[i],
                      inst->s.d.time);
            return ST_ERROR;
        }
    }
    for (size_t i = 0; i < nx; i++) REAL_AT(&inst->s.d, STATE_OFFSET[i]) = x[i];
    inst->s.dirty = 1;
    return ST_OK;
}

Status core_get_states(Instance *inst, double x[], size_t nx) {
    if (!check_count(inst, "GetContinuousStates", nx, NX, x)) return ST_ERROR;
    for (size_t i = 0; i < nx; i++) x[i] = REAL_AT(&inst->s.d, STATE_OFFSET[i]);
    return ST_OK;
}

Status core_get_derivatives(Instance *inst, double dx[], size_t nx) {
    if (!check_count(inst, "GetDerivatives", nx, NX, dx)) return ST_ERROR;
    core_update(inst);
    for (size_t i = 0; i < nx; i++) dx[i] = REAL_AT(&inst->s.d, DERIVATIVE_OFFSET[i]);
    return ST_OK;
}

Status core_get_event_indicators(Instance *inst, double z[], size_t nz) {
    if (!check_count(inst, "GetEventIndicators", nz, NZ, z)) return ST_ERROR;
    core_update(inst);
#if NZ > 0
    model_event_indicators(&inst->s.d, z);
#endif
    return ST_OK;
}

Status core_get_nominals(Instance *inst, double x[], size_t nx) {
    if (!check_count(inst, "GetNominalsOfContinuousStates", nx, NX, x)) return ST_ERROR;
    for (size_t i = 0; i < nx; i++) x[i] = 1.0;
    return ST_OK;
}

Status core_completed_integrator_step(Instance *inst) {
    core_update(inst);
    store_indicators(&inst->s.d);
    return values_finite(inst) ? ST_OK : ST_ERROR;
}

/* ---- FMU state --------------------------------------------------------------------- */

size_t core_serialized_size(void) { return sizeof(StateHeader) + sizeof(Snapshot); }

Status core_serialize(Instance *inst, const Snapshot *state, unsigned char *bytes, size_t size) {
    StateHeader h;
    if (!state || !bytes || size < core_serialized_size()) {
        LOG_ERROR(inst, "SerializeFMUstate: NULL state/buffer or buffer of %u bytes < %u", (unsigned)size,
                  (unsigned)core_serialized_size());
        return ST_ERROR;
    }
    memset(&h, 0, sizeof h);
    h.magic = STATE_MAGIC;
    h.size = (unsigned)sizeof(Snapshot);
    snprintf(h.guid, sizeof h.guid, "%s", MODEL_GUID);
    memcpy(bytes, &h, sizeof h);
    memcpy(bytes + sizeof h, state, sizeof(Snapshot));
    return ST_OK;
}

Status core_deserialize(Instance *inst, const unsigned char *bytes, size_t size, Snapshot *state) {
    StateHeader h;
    if (!bytes || !state || size != core_serialized_size()) {
        LOG_ERROR(inst, "DeSerializeFMUstate: NULL argument or %u bytes where %u were expected", (unsigned)size,
                  (unsigned)core_serialized_size());
        return ST_ERROR;
    }
    memcpy(&h, bytes, sizeof h);
    if (h.magic != STATE_MAGIC || h.size != sizeof(Snapshot) || strncmp(h.guid, MODEL_GUID, sizeof h.guid) != 0) {
        LOG_ERROR(inst, "DeSerializeFMUstate: the bytes are not a state of this FMU (GUID %.39s)", h.guid);
        return ST_ERROR;
    }
    memcpy(state, bytes + sizeof h, sizeof(Snapshot));
    return ST_OK;
}

void core_restore(Instance *inst, const Snapshot *state) {
    memcpy(&inst->s, state, sizeof(Snapshot));
    if (inst->mode == M_ERROR) inst->mode = (inst->kind == KIND_CS) ? M_STEP : M_EVENT;
}
