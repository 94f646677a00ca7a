/*
 * The small generic interface between the shared FMI framework and one model.
 *
 * A model folder (fmus_src/<Model>/) holds two files:
 *   variables.h  the model's variables, written once as an X-macro table
 *                (MODEL_VARIABLES), its continuous states (MODEL_STATES), its
 *                internal (non-variable) data (ModelInternal) and a few constants.
 *                The C value references, the flat data struct, the get/set tables
 *                and modelDescription.xml (fmus_src/framework/describe.c) are all
 *                generated from that one table, so they cannot disagree.
 *   model.c      the physics: model_init, model_calculate, model_event_indicators,
 *                model_event_update, model_validate.
 *
 * Everything an instance carries between calls lives in one flat struct without
 * pointers (ModelData), so FMU state get/set/serialize is a plain copy.
 */
#ifndef TRACTION_MODEL_H
#define TRACTION_MODEL_H

#include "model_config.h" /* MODEL_IDENTIFIER, MODEL_GUID, ...: generated per build */

#include <stdbool.h>
#include <stddef.h>
#include <math.h>
#include <stdio.h>

/* Column values of the variable table. */
typedef enum { T_REAL, T_INTEGER, T_BOOLEAN } VarType;
typedef enum { C_PARAMETER, C_CALCULATED_PARAMETER, C_INPUT, C_OUTPUT, C_LOCAL } Causality;
typedef enum { V_CONSTANT, V_FIXED, V_TUNABLE, V_DISCRETE, V_CONTINUOUS } Variability;
typedef enum { I_NONE, I_EXACT, I_APPROX, I_CALCULATED } Initial;

#define CTYPE_T_REAL double
#define CTYPE_T_INTEGER int
#define CTYPE_T_BOOLEAN int

#include "variables.h"

/* Declared dependencies of outputs, so modelDescription.xml can say which outputs
 * have no direct feedthrough from (some) inputs: a model lists D(output) for an output
 * computed from the continuous states alone, or D(output, input_a, input_b) for one
 * that depends on the states and those inputs only. Outputs that are states are
 * detected by themselves; outputs not listed may depend on every input. A master uses
 * this to order Gauss-Seidel steps and to see which algebraic loops are real. */
#ifndef MODEL_OUTPUT_DEPENDENCIES
#define MODEL_OUTPUT_DEPENDENCIES(D)
#endif

/* Initial conditions as parameters (the Modelica convention): a model lists
 * P(state, start) for each continuous state whose initial value it calculates from
 * parameters, `start` being an expression of the fields of `m` (e.g. m->v_start, or
 * the PI integrator value that holds a start current steady). Such a state has
 * initial = I_CALCULATED in the variable table (describe.c refuses the build
 * otherwise); the framework sets it from `start` whenever the FMU computes its
 * initialization values (before model_init), so any importer that sets parameters,
 * and nothing else, gets the intended start: an SSP parameter binding, libcosim,
 * fmpy. States not listed keep initial = I_EXACT and the start value a master sets. */
#ifndef MODEL_STATE_STARTS
#define MODEL_STATE_STARTS(P)
#endif

#ifndef MODEL_NUMBER_OF_EVENT_INDICATORS
#define MODEL_NUMBER_OF_EVENT_INDICATORS 0
#endif
#define NZ MODEL_NUMBER_OF_EVENT_INDICATORS

/* The sub-step the Co-Simulation solver takes now. A model whose stiffness changes
 * with a discrete mode defines its own (PowerSupply: a small step only while the
 * pre-charge resistor is in circuit). */
#ifndef MODEL_SOLVER_STEP_NOW
#define MODEL_SOLVER_STEP_NOW(m) ((m)->solver_step)
#endif
/* Why the default MODEL_SOLVER_STEP is what it is (the model's eigenvalues), appended
 * to the description of solver_step. */
#ifndef MODEL_SOLVER_STEP_REASON
#define MODEL_SOLVER_STEP_REASON ""
#endif

/* Variables every model has, ahead of its own: the internal solver step of the
 * Co-Simulation interface (fixed-step Dormand-Prince, ode5). */
#define FRAMEWORK_VARIABLES(X) \
    X(T_REAL, solver_step, C_PARAMETER, V_FIXED, I_EXACT, MODEL_SOLVER_STEP, 1e-9, 1.0, "s", \
      "Fixed internal step of the Co-Simulation Dormand-Prince (ode5) solver; each communication step is split into equal sub-steps no longer than this" MODEL_SOLVER_STEP_REASON)

#define ALL_VARIABLES(X) FRAMEWORK_VARIABLES(X) MODEL_VARIABLES(X)

/* Value references: the index of the variable in the table (one enum for all types). */
typedef enum {
#define X(type, name, ...) VR_##name,
    ALL_VARIABLES(X)
#undef X
    NUMBER_OF_VARIABLES
} ValueReference;

/* Number of continuous states. */
enum {
#define S(x, der_x) STATE_INDEX_##x,
    MODEL_STATES(S)
#undef S
    NX
};

/* Number of Real inputs: each can follow a line inside a Co-Simulation step
 * (canInterpolateInputs, fmi2SetRealInputDerivatives). */
enum {
    NU = 0
#define X(type, name, causality, ...) + ((type) == T_REAL && (causality) == C_INPUT)
    ALL_VARIABLES(X)
#undef X
};

/* The flat data of one instance: every variable by name, the model's internals,
 * and the framework's event bookkeeping. No pointers. */
typedef struct {
    double time;
#define X(type, name, ...) CTYPE_##type name;
    ALL_VARIABLES(X)
#undef X
    ModelInternal in;
    /* Input extrapolation inside a doStep (fmi2SetRealInputDerivatives, first order): Real
     * input i (in table order) is input_start[i] + input_slope[i] * (time - input_start_time),
     * from its value at the step's start; a slope holds until the input is set again. */
    double input_slope[NU > 0 ? NU : 1];
    double input_start[NU > 0 ? NU : 1];
    double input_start_time;
    int inputs_extrapolated; /* some slope is nonzero */
    double next_event_time;        /* time event requested by the model, INFINITY if none */
    double z_prev[NZ > 0 ? NZ : 1]; /* event indicators after the last accepted step */
    int z_event_zero[NZ > 0 ? NZ : 1]; /* indicator left exactly at zero by an event */
} ModelData;

typedef struct {
    VarType type;
    const char *name;
    Causality causality;
    Variability variability;
    Initial initial;
    double start;
    double min, max;
    const char *unit;
    const char *description;
    size_t offset;
} VarInfo;

extern const VarInfo MODEL_VARS[NUMBER_OF_VARIABLES];

/* Offsets of the state and derivative fields (in MODEL_STATES order). */
extern const size_t STATE_OFFSET[NX > 0 ? NX : 1];
extern const size_t DERIVATIVE_OFFSET[NX > 0 ? NX : 1];

#define REAL_AT(m, off) (*(double *)((char *)(m) + (off)))

/* ---- implemented by the model (model.c) ---------------------------------------- */

/* Initial discrete modes and internals from parameters and start values. Called when
 * leaving initialization mode and before outputs are read during initialization, so
 * it may run more than once and must be idempotent. Must not change states (the
 * calculated ones of MODEL_STATE_STARTS are already set when it runs). */
void model_init(ModelData *m);

/* All algebraic outputs and state derivatives at m->time from states, inputs and
 * parameters. Called many times per step (solver stages): no side effects beyond the
 * output/derivative fields, except caches in ModelInternal of quantities that depend
 * on inputs and parameters only (recomputed when those inputs changed; model_init
 * invalidates them, as parameters change only during initialization). */
void model_calculate(ModelData *m);

/* NZ event indicators; a sign change triggers model_event_update. */
void model_event_indicators(const ModelData *m, double z[]);

/* Discrete changes at an event (mode switches, latches). Returns true when it reset
 * a continuous state. May set m->next_event_time. */
bool model_event_update(ModelData *m);

/* Checks a value before it is stored into variable vr. Returns NULL when acceptable,
 * otherwise writes why into msg (size n) and returns msg. Generic checks (NaN, min,
 * max, causality) are done by the framework already.
 * Called once more with vr == NUMBER_OF_VARIABLES (value unused) when initialization
 * mode ends, to check relations between several parameters that no order of single
 * sets could pass through (ExitInitializationMode fails with the message). */
const char *model_validate(const ModelData *m, ValueReference vr, double value, char *msg, size_t n);

/* Checks the model's own data (ModelInternal) of an FMU state read from bytes
 * (DeSerializeFMUstate), which may come from anywhere: every variable has been
 * checked already (finite, in range, consistent). `initialized` is the same state
 * after model_init, to compare internals that follow from the parameters. Returns
 * NULL when the model can go on from the state, otherwise writes why into msg. */
const char *model_check_state(const ModelData *m, const ModelData *initialized, char *msg, size_t n);

#endif
