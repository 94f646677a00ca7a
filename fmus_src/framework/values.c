/* An instance's variables and the extrapolation of its inputs (values.h). */
#include "values.h"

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
    if (inst->s.d.inputs_extrapolated && v->type == T_REAL && v->causality == C_INPUT)
        core_set_input_slope(inst, vr, 0.0); /* a new value: no slope until one is set */
    inst->s.dirty = 1;
}

double core_load(Instance *inst, unsigned vr) {
    const VarInfo *v = &MODEL_VARS[vr];
    const char *p = (const char *)&inst->s.d + v->offset;
    return v->type == T_REAL ? *(const double *)p : (double)*(const int *)p;
}

/* ---- input extrapolation (canInterpolateInputs) ----------------------------------- */

int core_real_input_index(unsigned vr) {
    int i = 0;
    if (vr >= NUMBER_OF_VARIABLES || MODEL_VARS[vr].type != T_REAL || MODEL_VARS[vr].causality != C_INPUT) return -1;
    for (unsigned k = 0; k < vr; k++) i += MODEL_VARS[k].type == T_REAL && MODEL_VARS[k].causality == C_INPUT;
    return i;
}

void core_set_input_slope(Instance *inst, unsigned vr, double slope) {
    ModelData *d = &inst->s.d;
    const int i = core_real_input_index(vr);
    if (i < 0) return;
    d->input_slope[i] = slope;
    d->inputs_extrapolated = 0;
    for (int j = 0; j < NU; j++) d->inputs_extrapolated |= d->input_slope[j] != 0.0;
}

void core_inputs_at_time(ModelData *m) {
    double dt;
    if (!m->inputs_extrapolated) return;
    dt = m->time - m->input_start_time;
    for (int k = 0, i = 0; k < NUMBER_OF_VARIABLES; k++) {
        const VarInfo *v = &MODEL_VARS[k];
        if (v->type != T_REAL || v->causality != C_INPUT) continue;
        /* kept inside the input's declared range, which a line may leave */
        REAL_AT(m, v->offset) = fmin(v->max, fmax(v->min, m->input_start[i] + m->input_slope[i] * dt));
        i++;
    }
}

void core_start_input_lines(ModelData *d, double t) {
    if (!d->inputs_extrapolated) return;
    for (int k = 0, i = 0; k < NUMBER_OF_VARIABLES; k++) {
        const VarInfo *v = &MODEL_VARS[k];
        if (v->type != T_REAL || v->causality != C_INPUT) continue;
        d->input_start[i++] = REAL_AT(d, v->offset);
    }
    d->input_start_time = t;
}
