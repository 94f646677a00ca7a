/*
 * What the FMI 2.0 and FMI 3.0 API layers (fmi2.c, fmi3.c) share: an instance, its
 * modes, value checks, the Co-Simulation step, events, and FMU state copies.
 * Written once here, with the API-level helpers in api_common.h; each layer only
 * translates its API's types and callbacks.
 */
#ifndef TRACTION_INSTANCE_H
#define TRACTION_INSTANCE_H

#include "model.h"

/* Status values are the same numbers in FMI 2.0 and 3.0 (OK .. Fatal). */
typedef enum { ST_OK = 0, ST_WARNING = 1, ST_DISCARD = 2, ST_ERROR = 3, ST_FATAL = 4 } Status;

typedef enum {
    M_INSTANTIATED = 1 << 0,
    M_INIT = 1 << 1,
    M_STEP = 1 << 2,       /* CS: stepping; ME: continuous-time mode */
    M_EVENT = 1 << 3,      /* ME only */
    M_TERMINATED = 1 << 4,
    M_ERROR = 1 << 5,
} Mode;

#define M_ANY (M_INSTANTIATED | M_INIT | M_STEP | M_EVENT | M_TERMINATED | M_ERROR)
#define M_SETUP (M_INSTANTIATED | M_INIT)
#define M_RUNNING (M_INIT | M_STEP | M_EVENT)

typedef enum { KIND_ME, KIND_CS } Kind;

/* Everything fmi*SetFMUstate restores. */
typedef struct {
    ModelData d;
    int dirty; /* inputs/parameters/states changed since the last model_calculate */
} Snapshot;

typedef struct Instance Instance;
typedef void (*LogFunction)(Instance *inst, Status status, const char *category, const char *message);

struct Instance {
    /* The library that created the instance while it is live (api_common.c; cleared
     * when it is freed): first, so checking a handle from elsewhere reads little. */
    const void *owner;
    Snapshot s;
    Mode mode;
    Kind kind;
    int logging_on;
    LogFunction log;   /* set by the API layer */
    char name[128];
    ModelData backup;  /* pre-step copy, restored when a doStep fails */
    ModelData substep_start; /* scratch of the event location (not part of the FMU state) */
};

/* Logging; errors and warnings are always passed on, events only with logging on. */
void core_log(Instance *inst, Status status, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
#define LOG_ERROR(inst, ...) core_log(inst, ST_ERROR, "logStatusError", __VA_ARGS__)
#define LOG_WARNING(inst, ...) core_log(inst, ST_WARNING, "logStatusWarning", __VA_ARGS__)
#define LOG_EVENT(inst, ...) core_log(inst, ST_OK, "logEvents", __VA_ARGS__)

void core_setup(Instance *inst, Kind kind, const char *name, int logging_on, LogFunction log);
void core_reset(Instance *inst);
int core_check_mode(Instance *inst, const char *fn, int allowed);
int core_check_array(Instance *inst, const char *fn, size_t n, const void *a, const char *what);
int core_known_category(const char *category);

/* get/set: look a variable up by value reference and type; check a value may be set
 * now (all values of a call are checked before any is stored: see the layers). */
const VarInfo *core_lookup(Instance *inst, const char *fn, unsigned vr, VarType type);
int core_check_set(Instance *inst, const char *fn, unsigned vr, VarType type, double value);
void core_store(Instance *inst, unsigned vr, double value);
double core_load(Instance *inst, unsigned vr);
void core_update(Instance *inst);

/* Input extrapolation: index of a Real input among the Real inputs (-1: vr is none);
 * its slope over the next steps (cleared when the input is set). */
int core_real_input_index(unsigned vr);
void core_set_input_slope(Instance *inst, unsigned vr, double slope);

Status core_enter_initialization(Instance *inst, double start_time);
Status core_exit_initialization(Instance *inst);
Status core_do_step(Instance *inst, double t, double h);

/* Model Exchange */
Status core_new_discrete_states(Instance *inst, int *states_changed, int *next_defined, double *next_time);
Status core_set_time(Instance *inst, double time);
Status core_set_states(Instance *inst, const double x[], size_t nx);
Status core_get_states(Instance *inst, double x[], size_t nx);
Status core_get_derivatives(Instance *inst, double dx[], size_t nx);
Status core_get_event_indicators(Instance *inst, double z[], size_t nz);
Status core_get_nominals(Instance *inst, double x[], size_t nx);
/* *enter_event_mode: an event indicator changed sign since the last accepted point
 * without the importer stopping for it (an input changed it, see instance.c). */
Status core_completed_integrator_step(Instance *inst, int *enter_event_mode);

/* FMU state: the layer allocates sizeof(Snapshot); these copy and serialize. */
size_t core_serialized_size(void);
Status core_serialize(Instance *inst, const Snapshot *state, unsigned char *bytes, size_t size);
Status core_deserialize(Instance *inst, const unsigned char *bytes, size_t size, Snapshot *state);
void core_restore(Instance *inst, const Snapshot *state);

#endif
