/*
 * FMU states (fmi2GetFMUstate .. fmi2DeSerializeFMUstate, fmi3GetFMUState ..
 * fmi3DeserializeFMUState): copies of an instance's state in memory the API layer
 * allocates and frees, and their bytes. One format for both, described in fmu_state.c.
 *
 * Every state handle that comes in is checked (its tag: magic number, FMI version,
 * size, GUID): a state of another model, of the other FMI version (allocated
 * differently) or freed already is refused with a message instead of being read past
 * its end. Bytes that come in (DeSerialize) have their header and then every field
 * checked as if it had been set through the API.
 */
#ifndef TRACTION_FMU_STATE_H
#define TRACTION_FMU_STATE_H

#include "instance.h"

/* How the API layer allocates and frees a state's memory. */
typedef void *(*StateAllocate)(Instance *inst, size_t size);
typedef void (*StateFree)(Instance *inst, void *state);

/* fn: the API function's name, for the messages. */
Status fmu_state_get(Instance *inst, const char *fn, void **state, StateAllocate allocate);
Status fmu_state_set(Instance *inst, const char *fn, const void *state);
Status fmu_state_free(Instance *inst, const char *fn, void **state, StateFree release);
Status fmu_state_serialized_size(Instance *inst, const char *fn, size_t *size);
Status fmu_state_serialize(Instance *inst, const char *fn, const void *state, unsigned char bytes[], size_t size);
Status fmu_state_deserialize(Instance *inst, const char *fn, const unsigned char bytes[], size_t size, void **state,
                             StateAllocate allocate);

#endif
