/* Model Exchange (model_exchange.h). */
#include "model_exchange.h"

Status core_new_discrete_states(Instance *inst, int *states_changed, int *next_defined, double *next_time) {
    ModelData *d = &inst->s.d;
    core_update(inst);
    if (core_time_event_due(d)) d->next_event_time = INFINITY;
    *states_changed = model_event_update(d) ? 1 : 0;
    model_calculate(d);
    core_store_indicators(d, NULL);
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

/* An accepted integrator step. An indicator whose sign differs from the last accepted
 * point's although the importer's root finding stopped on no crossing was moved by an
 * input set at a communication point: a root finder restarted there sees no sign change,
 * so the FMU asks for event mode itself and the switch happens at this step
 * (docs/design.md, decision 28). The reference is kept until that event. */
Status core_completed_integrator_step(Instance *inst, int *enter_event_mode) {
    double z[NZ > 0 ? NZ : 1];
    core_update(inst);
    *enter_event_mode = core_indicators_crossed(&inst->s.d, z);
    if (!*enter_event_mode) core_accept_indicators(&inst->s.d, z);
    return core_values_finite(inst, STEP_REJECTED) ? ST_OK : ST_ERROR;
}
