/*
 * Model Exchange: the importer integrates the continuous states and locates the
 * events; the instance gives derivatives and event indicators and makes the discrete
 * changes at an event.
 */
#ifndef TRACTION_MODEL_EXCHANGE_H
#define TRACTION_MODEL_EXCHANGE_H

#include "instance.h"

Status core_new_discrete_states(Instance *inst, int *states_changed, int *next_defined, double *next_time);
Status core_set_time(Instance *inst, double time);
Status core_set_states(Instance *inst, const double x[], size_t nx);
Status core_get_states(Instance *inst, double x[], size_t nx);
Status core_get_derivatives(Instance *inst, double dx[], size_t nx);
Status core_get_event_indicators(Instance *inst, double z[], size_t nz);
Status core_get_nominals(Instance *inst, double x[], size_t nx);
/* *enter_event_mode: an event indicator changed sign since the last accepted point
 * without the importer stopping for it (an input changed it, see model_exchange.c). */
Status core_completed_integrator_step(Instance *inst, int *enter_event_mode);

#endif
