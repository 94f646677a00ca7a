/* One FMU instance: modes, logging, life cycle, initialization (instance.h). */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "instance.h"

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

/* ---- initialization and outputs up to date ---------------------------------------- */

/* The states whose initial value the model calculates from parameters (model.h,
 * MODEL_STATE_STARTS): set before every model_init of the initialization, so they
 * follow each parameter the importer sets. */
static void calculate_start_states(ModelData *m) {
#define P(state, start) m->state = (start);
    MODEL_STATE_STARTS(P)
#undef P
    (void)m;
}

/* Initialization values: calculated start states, then the model's discrete modes. */
static void initialize_model(ModelData *m) {
    calculate_start_states(m);
    model_init(m);
}

/* Bring outputs and derivatives up to date with the inputs. */
void core_update(Instance *inst) {
    if (!inst->s.dirty) return;
    if (inst->mode & (M_INSTANTIATED | M_INIT)) initialize_model(&inst->s.d);
    model_calculate(&inst->s.d);
    inst->s.dirty = 0;
}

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
    initialize_model(&inst->s.d);
    model_calculate(&inst->s.d);
    core_store_indicators(&inst->s.d, NULL);
    inst->s.dirty = 0;
    if (!core_values_finite(inst, "the parameters and start values give no finite initial values")) {
        inst->mode = M_ERROR;
        return ST_ERROR;
    }
    inst->mode = (inst->kind == KIND_CS) ? M_STEP : M_EVENT;
    return ST_OK;
}

/* ---- at an accepted point ----------------------------------------------------------- */

/* Indicators at an accepted point. z_before (or NULL): the indicators just before the
 * event at this point; one that the event itself moved to exactly zero (its
 * definition changed with the mode, e.g. from a voltage to a current) must not
 * trigger again by leaving zero, as an ME importer's root finding ignores a root at
 * the start of its interval. An indicator that was already zero keeps counting zero
 * as its negative side, so it still triggers when it becomes positive. */
void core_store_indicators(ModelData *d, const double *z_before) {
#if NZ > 0
    model_event_indicators(d, d->z_prev);
    for (int i = 0; i < NZ; i++)
        d->z_event_zero[i] = z_before && d->z_prev[i] == 0.0 && z_before[i] != 0.0;
#else
    (void)d;
    (void)z_before;
#endif
}

/* Did an event indicator change sign since the last accepted point (d->z_prev)?
 * (Zero counts as the negative side, except right after the event that left it there.)
 * The indicators at d are left in z (NZ values). */
int core_indicators_crossed(const ModelData *d, double z[]) {
#if NZ > 0
    int crossed = 0;
    model_event_indicators(d, z);
    for (int i = 0; i < NZ; i++)
        if (!d->z_event_zero[i] && (z[i] > 0) != (d->z_prev[i] > 0)) crossed = 1;
    return crossed;
#else
    (void)d;
    (void)z;
    return 0;
#endif
}

/* The point reached without an event: its indicators z (from core_indicators_crossed)
 * become the reference of the next sign check. */
void core_accept_indicators(ModelData *d, const double z[]) {
    for (int i = 0; i < NZ; i++) {
        d->z_prev[i] = z[i];
        d->z_event_zero[i] = 0;
    }
    (void)d;
    (void)z;
}

/* Every real variable finite; logs the first that is not, saying why it can be
 * (`why`: after a step, a solver step too long; at initialization, the parameters and
 * start values). */
int core_values_finite(Instance *inst, const char *why) {
    for (int i = 0; i < NUMBER_OF_VARIABLES; i++) {
        const VarInfo *v = &MODEL_VARS[i];
        if (v->type == T_REAL && !isfinite(REAL_AT(&inst->s.d, v->offset))) {
            LOG_ERROR(inst, "variable '%s' became %g at t=%.9g: %s", v->name, REAL_AT(&inst->s.d, v->offset),
                      inst->s.d.time, why);
            return 0;
        }
    }
    return 1;
}
