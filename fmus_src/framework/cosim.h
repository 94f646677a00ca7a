/*
 * The Co-Simulation step: a communication step split into equal Dormand-Prince (ode5)
 * sub-steps, with time events and the sign changes of event indicators located inside
 * them and handled where they happen.
 */
#ifndef TRACTION_COSIM_H
#define TRACTION_COSIM_H

#include "instance.h"

/* DoStep from communication point t over h (the API layer checked the arguments'
 * ranges, api_check_do_step); on a non-finite result the instance is left as it was. */
Status core_do_step(Instance *inst, double t, double h);

#endif
