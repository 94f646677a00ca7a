/* What the FMI 2.0 and FMI 3.0 API layers share (api_common.h). */
#include <stdlib.h>
#include <string.h>

#if defined(_WIN32)
#include <windows.h>
#else
#include <pthread.h>
#endif

#include "api_common.h"

/* ---- live instances ---------------------------------------------------------------- */

/* The instances this library created and has not freed. Instances of one FMU may be
 * created, used and freed from different threads, so the list has a lock; lookups
 * compare addresses only (a freed handle is never read). The list's own address is
 * the owner tag of its instances: unique to this loaded library. */
static struct {
    Instance **items;
    size_t count, capacity;
} live_instances;

#if defined(_WIN32)
static SRWLOCK live_instances_lock = SRWLOCK_INIT;
static void lock_live_instances(void) { AcquireSRWLockExclusive(&live_instances_lock); }
static void unlock_live_instances(void) { ReleaseSRWLockExclusive(&live_instances_lock); }
#else
static pthread_mutex_t live_instances_lock = PTHREAD_MUTEX_INITIALIZER;
static void lock_live_instances(void) { pthread_mutex_lock(&live_instances_lock); }
static void unlock_live_instances(void) { pthread_mutex_unlock(&live_instances_lock); }
#endif

int api_register_instance(Instance *inst, const char *fn) {
    int ok = 1;
    lock_live_instances();
    if (live_instances.count == live_instances.capacity) {
        const size_t capacity = live_instances.capacity ? 2 * live_instances.capacity : 16;
        Instance **items = (Instance **)realloc(live_instances.items, capacity * sizeof *items);
        if (items) {
            live_instances.items = items;
            live_instances.capacity = capacity;
        } else {
            ok = 0;
        }
    }
    if (ok) {
        live_instances.items[live_instances.count++] = inst;
        inst->owner = &live_instances;
    }
    unlock_live_instances();
    if (!ok) LOG_ERROR(inst, "%s: out of memory for the list of live instances", fn);
    return ok;
}

int api_unregister_instance(const void *handle) {
    int found = 0;
    if (!handle) return 0;
    lock_live_instances();
    for (size_t i = 0; i < live_instances.count; i++) {
        if ((const void *)live_instances.items[i] == handle) {
            live_instances.items[i]->owner = NULL;
            live_instances.items[i] = live_instances.items[--live_instances.count];
            found = 1;
            break;
        }
    }
    if (live_instances.count == 0) { /* the last one gone: nothing left behind */
        free(live_instances.items);
        live_instances.items = NULL;
        live_instances.capacity = 0;
    }
    unlock_live_instances();
    return found;
}

int api_is_live_instance(const Instance *inst) { return inst && inst->owner == &live_instances; }

/* ---- instantiation and life cycle ------------------------------------------------ */

int api_check_identity(Instance *inst, const char *fn, const char *instance_name, const char *token,
                       const char *token_name) {
    if (!instance_name || !*instance_name) {
        LOG_ERROR(inst, "%s: missing instance name", fn);
        return 0;
    }
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        LOG_ERROR(inst, "%s: %s '%s' does not match this binary's '%s' (modelDescription.xml and binary come "
                        "from different builds)", fn, token_name, token ? token : "(null)", MODEL_GUID);
        return 0;
    }
    return 1;
}

int api_check_experiment(Instance *inst, const char *fn, double start_time, int stop_time_defined, double stop_time) {
    if (!isfinite(start_time) || (stop_time_defined && !(stop_time >= start_time))) {
        LOG_ERROR(inst, "%s: invalid start time %g / stop time %g", fn, start_time, stop_time);
        return 0;
    }
    return 1;
}

Status api_set_debug_logging(Instance *inst, const char *fn, int logging_on, size_t n_categories,
                             const char *const categories[]) {
    if (!core_check_array(inst, fn, n_categories, categories, "categories")) return ST_ERROR;
    for (size_t i = 0; i < n_categories; i++) {
        if (!core_known_category(categories[i])) {
            LOG_ERROR(inst, "%s: unknown log category '%s'", fn, categories[i] ? categories[i] : "(null)");
            return ST_ERROR;
        }
    }
    inst->logging_on = logging_on;
    return ST_OK;
}

Status api_terminate(Instance *inst) {
    inst->mode = M_TERMINATED;
    return ST_OK;
}

Status api_enter_event_mode(Instance *inst, const char *fn) {
    if (inst->kind != KIND_ME) {
        LOG_ERROR(inst, "%s: only for Model Exchange (Co-Simulation has no event mode: hasEventMode=false)", fn);
        return ST_ERROR;
    }
    inst->mode = M_EVENT;
    return ST_OK;
}

Status api_enter_continuous_time_mode(Instance *inst) {
    inst->mode = M_STEP;
    return ST_OK;
}

/* ---- Co-Simulation ------------------------------------------------------------------ */

/* More sub-steps than this in one DoStep are refused: at 0.6 to 1.8 us each (the four
 * models, measured), a call that runs for minutes and cannot be interrupted. Below
 * 2^31, so the count fits the sub-step loop's counter (a 32-bit long on Windows) too. */
#define API_MAX_SUBSTEPS 1e8

int api_check_do_step(Instance *inst, const char *fn, double t, double h) {
    const double step = MODEL_SOLVER_STEP_NOW(&inst->s.d); /* the sub-step core_do_step takes now (model.h) */
    if (!isfinite(t)) {
        LOG_ERROR(inst, "%s: communication point %g is not finite (FMU time %.12g)", fn, t, inst->s.d.time);
        return 0;
    }
    if (!(h > 0) || !isfinite(h)) {
        LOG_ERROR(inst, "%s: communication step size %g must be positive and finite (t=%.12g)", fn, h, t);
        return 0;
    }
    if (!(t + h > t) || !isfinite(t + h)) {
        LOG_ERROR(inst, "%s: communication step size %g does not advance the time %.17g (t + h = %.17g)", fn, h, t,
                  t + h);
        return 0;
    }
    /* (h / step is at most 1.8e308 / 1e-9, so inf for absurd h: no overflow to undefined behaviour) */
    if (!(h / step <= API_MAX_SUBSTEPS)) {
        LOG_ERROR(inst, "%s: communication step size %g s would take %.3g sub-steps of %g s (the model's solver "
                        "step now), more than the %.0e one DoStep may take (t=%.12g): use shorter communication "
                        "steps or a larger solver_step", fn, h, h / step, step, API_MAX_SUBSTEPS, t);
        return 0;
    }
    return 1;
}

/* ---- checks and refusals ---------------------------------------------------------- */

int api_check_not_null(Instance *inst, const char *fn, const void *pointer, const char *what) {
    if (!pointer) {
        LOG_ERROR(inst, "%s: %s is NULL", fn, what);
        return 0;
    }
    return 1;
}

Status api_unsupported(Instance *inst, const char *fn, const char *why) {
    LOG_ERROR(inst, "%s: not supported (%s)", fn, why);
    return ST_ERROR;
}

Status api_no_variables_of_type(Instance *inst, const char *fn, const unsigned vr[], size_t nvr) {
    if (nvr == 0) return ST_OK;
    LOG_ERROR(inst, "%s: this model has no variables of this type (value reference %u)", fn, vr ? vr[0] : 0u);
    return ST_ERROR;
}

/* ---- get / set -------------------------------------------------------------------- */

int api_check_value_arrays(Instance *inst, const char *fn, const unsigned vr[], size_t nvr, const void *values,
                           size_t n_values) {
    if (!core_check_array(inst, fn, nvr, vr, "vr") || !core_check_array(inst, fn, nvr, values, "value")) return 0;
    if (n_values < nvr) {
        LOG_ERROR(inst, "%s: %u values for %u value references", fn, (unsigned)n_values, (unsigned)nvr);
        return 0;
    }
    return 1;
}

Status api_get_values(Instance *inst, const char *fn, const unsigned vr[], size_t nvr, VarType type, void *values,
                      size_t n_values, StoreElement store) {
    if (!api_check_value_arrays(inst, fn, vr, nvr, values, n_values)) return ST_ERROR;
    if (nvr > 0) core_update(inst);
    for (size_t i = 0; i < nvr; i++) {
        if (!core_lookup(inst, fn, vr[i], type)) return ST_ERROR;
        store(values, i, core_load(inst, vr[i]));
    }
    return ST_OK;
}

/* Value i of a set call as the framework stores it: a Boolean as 0.0 or 1.0. */
static double value_to_set(const void *values, size_t i, VarType type, LoadElement load) {
    const double x = load(values, i);
    return type == T_BOOLEAN ? (double)(x != 0.0) : x;
}

Status api_set_values(Instance *inst, const char *fn, const unsigned vr[], size_t nvr, VarType type,
                      const void *values, size_t n_values, LoadElement load) {
    if (!api_check_value_arrays(inst, fn, vr, nvr, values, n_values)) return ST_ERROR;
    for (size_t i = 0; i < nvr; i++)
        if (!core_check_set(inst, fn, vr[i], type, value_to_set(values, i, type, load))) return ST_ERROR;
    for (size_t i = 0; i < nvr; i++) core_store(inst, vr[i], value_to_set(values, i, type, load));
    return ST_OK;
}

/* ---- input and output derivatives -------------------------------------------------- */

/* First order only: inside the next doSteps the input follows value + slope * (t - t_step)
 * (values.c, core_inputs_at_time) until it is set again. All values are checked
 * before any is stored. */
Status api_set_input_derivatives(Instance *inst, const char *fn, const unsigned vr[], size_t nvr, const int order[],
                                 const double value[]) {
    if (!core_check_array(inst, fn, nvr, vr, "vr") || !core_check_array(inst, fn, nvr, order, "order") ||
        !core_check_array(inst, fn, nvr, value, "value"))
        return ST_ERROR;
    if (inst->kind != KIND_CS) {
        LOG_ERROR(inst, "%s: only for Co-Simulation", fn);
        return ST_ERROR;
    }
    for (size_t i = 0; i < nvr; i++) {
        if (core_real_input_index(vr[i]) < 0) {
            LOG_ERROR(inst, "%s: value reference %u is not a Real input", fn, vr[i]);
            return ST_ERROR;
        }
        if (order[i] != 1 || !isfinite(value[i])) {
            LOG_ERROR(inst, "%s: input '%s': derivative of order %d = %g (only a finite first derivative is taken)",
                      fn, MODEL_VARS[vr[i]].name, order[i], value[i]);
            return ST_ERROR;
        }
    }
    for (size_t i = 0; i < nvr; i++) core_set_input_slope(inst, vr[i], value[i]);
    return ST_OK;
}

/* The index of vr among the states, or -1. */
static int state_index(unsigned vr) {
    for (int i = 0; i < NX; i++)
        if (vr < NUMBER_OF_VARIABLES && MODEL_VARS[vr].offset == STATE_OFFSET[i]) return i;
    return -1;
}

/* First order, of outputs that are states (their derivative is the model's own); an
 * algebraic output has none here: the importer differences its values instead. */
Status api_get_output_derivatives(Instance *inst, const char *fn, const unsigned vr[], size_t nvr, const int order[],
                                  double value[]) {
    if (!core_check_array(inst, fn, nvr, vr, "vr") || !core_check_array(inst, fn, nvr, order, "order") ||
        !core_check_array(inst, fn, nvr, value, "value"))
        return ST_ERROR;
    for (size_t i = 0; i < nvr; i++) {
        const int x = state_index(vr[i]);
        if (vr[i] >= NUMBER_OF_VARIABLES || MODEL_VARS[vr[i]].causality != C_OUTPUT || x < 0 || order[i] != 1) {
            LOG_ERROR(inst, "%s: value reference %u, order %d: only the first derivative of an output that is a state "
                            "is given (an algebraic output's derivative is not computed by this model)", fn, vr[i],
                      order[i]);
            return ST_ERROR;
        }
    }
    if (nvr > 0) core_update(inst);
    for (size_t i = 0; i < nvr; i++) value[i] = REAL_AT(&inst->s.d, DERIVATIVE_OFFSET[state_index(vr[i])]);
    return ST_OK;
}
