/*
 * One FMU instance, whatever its FMI version: its data, its modes, logging, the life
 * cycle up to the end of initialization, and what both interfaces need at every
 * accepted point (outputs up to date, event indicators stored, values finite). The
 * jobs on top of it have their own files: values.c (get/set, input extrapolation),
 * cosim.c (the Co-Simulation step with located events), model_exchange.c, fmu_state.c
 * (FMU state copies and their one format); api_common.c holds what the FMI 2.0 and
 * 3.0 layers (fmi2.c, fmi3.c) share, each layer only translating its API's types and
 * callbacks.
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

/* One instance's state: everything fmi*SetFMUstate restores (fmu_state.c). The
 * orchestrator's Snapshot is another thing: the state of a whole system. */
typedef struct {
    ModelData d;
    int dirty; /* inputs/parameters/states changed since the last model_calculate */
} InstanceState;

typedef struct Instance Instance;
typedef void (*LogFunction)(Instance *inst, Status status, const char *category, const char *message);

struct Instance {
    /* The library that created the instance while it is live (api_common.c; cleared
     * when it is freed): first, so checking a handle from elsewhere reads little. */
    const void *owner;
    InstanceState s;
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

Status core_enter_initialization(Instance *inst, double start_time);
Status core_exit_initialization(Instance *inst);

/* Bring outputs and derivatives up to date with the inputs (during initialization,
 * the initialization values first). */
void core_update(Instance *inst);

/* ---- at an accepted point (cosim.c, model_exchange.c) ----------------------------- */

/* A time event less than this from a point [s] is at that point: the round-off of
 * adding sub-steps up, far below the event location's tolerance (cosim.c). */
#define TIME_EVENT_ROUNDOFF 1e-12

/* Has the model's time event (d->next_event_time) come at d->time? */
static inline int core_time_event_due(const ModelData *d) {
    return d->time >= d->next_event_time - TIME_EVENT_ROUNDOFF;
}

/* The indicators at an accepted point become the reference of the next sign check.
 * z_before (or NULL): the indicators just before the event at this point (instance.c
 * says why). */
void core_store_indicators(ModelData *d, const double *z_before);

/* Did an event indicator change sign since the last accepted point? The indicators
 * now are left in z (NZ values). */
int core_indicators_crossed(const ModelData *d, double z[]);
/* The point reached without an event: its indicators z become the reference. */
void core_accept_indicators(ModelData *d, const double z[]);

/* Every Real variable finite; logs the first that is not, saying why it can be (`why`). */
int core_values_finite(Instance *inst, const char *why);
#define STEP_REJECTED "the step was rejected (try a smaller solver_step)"

#endif
