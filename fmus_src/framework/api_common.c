/* What the FMI 2.0 and FMI 3.0 API layers share (api_common.h). */
#include <string.h>

#include "api_common.h"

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
 * (instance.c, core_inputs_at_time) until it is set again. All values are checked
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

/* ---- FMU state -------------------------------------------------------------------- */

static Status out_of_memory(Instance *inst, const char *fn) {
    LOG_ERROR(inst, "%s: out of memory for an FMU state", fn);
    return ST_ERROR;
}

Status api_get_state(Instance *inst, const char *fn, void **state, StateAllocate allocate) {
    if (!api_check_not_null(inst, fn, state, "the FMU state pointer")) return ST_ERROR;
    if (!*state && !(*state = allocate(inst, sizeof(Snapshot)))) return out_of_memory(inst, fn);
    memcpy(*state, &inst->s, sizeof(Snapshot));
    return ST_OK;
}

Status api_set_state(Instance *inst, const char *fn, const void *state) {
    if (!api_check_not_null(inst, fn, state, "the FMU state")) return ST_ERROR;
    core_restore(inst, (const Snapshot *)state);
    return ST_OK;
}

Status api_free_state(Instance *inst, void **state, StateFree release) {
    if (state && *state) {
        release(inst, *state);
        *state = NULL;
    }
    return ST_OK;
}

Status api_serialized_state_size(Instance *inst, const char *fn, size_t *size) {
    if (!api_check_not_null(inst, fn, size, "size")) return ST_ERROR;
    *size = core_serialized_size();
    return ST_OK;
}

Status api_serialize_state(Instance *inst, const void *state, unsigned char bytes[], size_t size) {
    return core_serialize(inst, (const Snapshot *)state, bytes, size);
}

Status api_deserialize_state(Instance *inst, const char *fn, const unsigned char bytes[], size_t size, void **state,
                             StateAllocate allocate) {
    Snapshot read;
    if (!api_check_not_null(inst, fn, state, "the FMU state pointer")) return ST_ERROR;
    if (core_deserialize(inst, bytes, size, &read) != ST_OK) return ST_ERROR;
    if (!*state && !(*state = allocate(inst, sizeof(Snapshot)))) return out_of_memory(inst, fn);
    memcpy(*state, &read, sizeof read);
    return ST_OK;
}
