/*
 * The Co-Simulation interface's integrator: fixed-step Dormand-Prince 5(4), 5th-order
 * solution (Simulink's ode5; the paper ran its model with ode5, section 3). It knows
 * only ModelData's state and derivative fields; the right-hand side comes in as a
 * function, so the solver calls nothing of the code that uses it.
 */
#ifndef TRACTION_SOLVER_H
#define TRACTION_SOLVER_H

#include "model.h"

/* Brings m's derivative fields to f(m->time, states of m): whatever the caller's model
 * needs at that time (e.g. its extrapolated inputs), then model_calculate. */
typedef void (*RightHandSide)(ModelData *m, void *context);

/* One fixed step of length h from m->time, in place on m's states (m->time is left at
 * the last stage's time, t0 + h). derivatives_current: m's derivative fields already
 * hold f at m->time and the present states and inputs (the right-hand side ran since
 * the last change), so the first stage is taken from them instead of being evaluated
 * again (first same as last). Scratch lives on the stack (no allocation). */
void solver_dopri5_step(ModelData *m, double h, bool derivatives_current, RightHandSide f, void *context);

#endif
