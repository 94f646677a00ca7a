/*
 * An instance's variables: looked up by value reference, checked before they are set,
 * stored and read; and the Real inputs' extrapolation inside a Co-Simulation step
 * (canInterpolateInputs, first order).
 */
#ifndef TRACTION_VALUES_H
#define TRACTION_VALUES_H

#include "instance.h"

/* get/set: look a variable up by value reference and type; check a value may be set
 * now (all values of a call are checked before any is stored: see api_common.c). */
const VarInfo *core_lookup(Instance *inst, const char *fn, unsigned vr, VarType type);
int core_check_set(Instance *inst, const char *fn, unsigned vr, VarType type, double value);
void core_store(Instance *inst, unsigned vr, double value);
double core_load(Instance *inst, unsigned vr);

/* Input extrapolation: index of a Real input among the Real inputs (-1: vr is none);
 * its slope over the next steps (cleared when the input is set). */
int core_real_input_index(unsigned vr);
void core_set_input_slope(Instance *inst, unsigned vr, double slope);
/* At a step's start (time t): the inputs' values become their lines' origins. */
void core_start_input_lines(ModelData *d, double t);
/* The Real inputs at m->time on their lines from the step's start (nothing when no
 * slope is set); called before every model_calculate inside a step (cosim.c). */
void core_inputs_at_time(ModelData *m);

#endif
