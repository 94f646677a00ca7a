/* The Co-Simulation step with located events (cosim.h). */
#include <string.h>

#include "cosim.h"
#include "solver.h"
#include "values.h"

/* Bisection stops when the crossing is bracketed this tightly [s]. */
#define EVENT_TIME_TOLERANCE 1e-10
/* More events than this inside one sub-step (a chattering indicator): the rest of the
 * sub-step is taken whole, with the events at its end. */
#define MAX_EVENTS_PER_SUBSTEP 16

/* The right-hand side the solver integrates: the extrapolated inputs at the stage's
 * time, then the model's derivatives. */
static void derivatives_at_time(ModelData *d, void *context) {
    (void)context;
    core_inputs_at_time(d);
    model_calculate(d);
}

/* Integrate d in place to time t (one Dormand-Prince step) and compute its outputs
 * and derivatives there (the 7th stage, the next step's first). Every accepted point
 * has its derivatives computed (this function and apply_event end with
 * model_calculate, core_do_step brings them up to date first), so the step takes its
 * first stage from them. */
static void integrate_to(ModelData *d, double t) {
    if (t > d->time) solver_dopri5_step(d, t - d->time, true, derivatives_at_time, NULL);
    d->time = t;
    derivatives_at_time(d, NULL);
}

/* From the state saved in `from`, integrate to time t. */
static void integrate_from(ModelData *d, const ModelData *from, double t) {
    memcpy(d, from, sizeof *d);
    integrate_to(d, t);
}

/* The discrete changes an ME importer makes at an event (NewDiscreteStates / UpdateDiscreteStates). */
static void apply_event(Instance *inst) {
    ModelData *d = &inst->s.d;
    double z_before[NZ > 0 ? NZ : 1] = {0};
#if NZ > 0
    model_event_indicators(d, z_before);
#endif
    if (core_time_event_due(d)) d->next_event_time = INFINITY;
    model_event_update(d);
    model_calculate(d);
    core_store_indicators(d, z_before);
    LOG_EVENT(inst, "event at t=%.12g", d->time);
}

/* One sub-step from d->time to t1. A time event inside it shortens the step to the
 * event; an indicator that changes sign inside it is located by bisection (a fresh
 * Dormand-Prince step from the sub-step's start to each trial time), the event is
 * handled at the crossing, and integration goes on to t1. So mode switches happen
 * where an ME importer with root finding would put them, not at the sub-step's end. */
static void substep(Instance *inst, double t1) {
    ModelData *d = &inst->s.d;
    ModelData *start = &inst->substep_start;
    double z[NZ > 0 ? NZ : 1];
    for (int events = 0; events < MAX_EVENTS_PER_SUBSTEP; events++) {
        const double t0 = d->time;
        const double te = d->next_event_time;
        const int time_event_inside = te > t0 + TIME_EVENT_ROUNDOFF && te < t1 - TIME_EVENT_ROUNDOFF;
        const double ts = time_event_inside ? te : t1;
        /* the sub-step's start is kept only for the bisection of a state event */
        if (NZ > 0) memcpy(start, d, sizeof *d);
        integrate_to(d, ts);
        if (core_indicators_crossed(d, z)) {
            double lo = t0, hi = ts;
            while (hi - lo > EVENT_TIME_TOLERANCE * fmax(1.0, fabs(t0))) {
                const double mid = 0.5 * (lo + hi);
                integrate_from(d, start, mid);
                if (core_indicators_crossed(d, z)) hi = mid;
                else lo = mid;
            }
            integrate_from(d, start, hi);
            apply_event(inst);
        } else if (time_event_inside || core_time_event_due(d)) {
            apply_event(inst);
        } else {
            core_accept_indicators(d, z);
        }
        if (d->time >= t1) return;
    }
    /* A chattering indicator: finish the sub-step, events at its end. */
    integrate_to(d, t1);
    if (core_indicators_crossed(d, z) || core_time_event_due(d)) apply_event(inst);
    else core_accept_indicators(d, z);
}

/* After a step only outputs and locals can have become non-finite (inputs and
 * parameters are checked when set, calculated parameters when initialization ends).
 * The conditions are constants, so the compiler keeps only the tests of those. */
static int stepped_values_finite(const ModelData *d) {
    int ok = 1;
#define X(type, name, causality, ...) \
    if (type == T_REAL && (causality == C_OUTPUT || causality == C_LOCAL)) ok &= isfinite((double)d->name) != 0;
    ALL_VARIABLES(X)
#undef X
    return ok;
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
    core_start_input_lines(d, t);
    memcpy(&inst->backup, d, sizeof *d);
    if (d->time != t) { /* within the tolerance above: continue from exactly t */
        d->time = t;
        model_calculate(d);
    }
    /* Equal sub-steps no longer than the model's solver step now, landing exactly on t + h. */
    n = (long)ceil(h / MODEL_SOLVER_STEP_NOW(d) - 1e-9);
    if (n < 1) n = 1;
    dt = h / (double)n;
    t_end = t + h;
    for (long k = 1; k <= n; k++) substep(inst, (k == n) ? t_end : t + (double)k * dt);
    if (!stepped_values_finite(d) && !core_values_finite(inst, STEP_REJECTED)) {
        memcpy(d, &inst->backup, sizeof *d);
        return ST_ERROR;
    }
    inst->s.dirty = 0;
    return ST_OK;
}
