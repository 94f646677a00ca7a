/* The stepping kernel of the co-simulation master: runs a chunk of macro steps of a
 * plan built by the Python master (orchestrator/native/plan.py), whose binding
 * (orchestrator/native/binding.py) mirrors these structs with ctypes. Plain C, no Python API: loaded with ctypes.
 *
 * Everything the loop touches lives in memory owned by Python: the three exchange
 * buffers (Real as double, Integer and Boolean as int32), the value-reference and
 * slot arrays, the record arrays. The kernel only reads and writes through the
 * pointers of the plan, so a chunk ends, Python updates the progress bar or sees a
 * Ctrl-C, and the next chunk continues where the state says.
 */
#ifndef TRACTION_KERNEL_H
#define TRACTION_KERNEL_H

#include <stdint.h>
#include <stdbool.h>

/* Value kinds, the index of every per-kind array below. */
enum { KERNEL_REAL = 0, KERNEL_INTEGER = 1, KERNEL_BOOLEAN = 2, KERNEL_KINDS = 3 };

/* Signal table interpolation. */
enum { KERNEL_CONSTANT = 0, KERNEL_STEP = 1, KERNEL_LINEAR = 2 };

/* Why a chunk stopped early (KernelState.failure). */
enum {
    KERNEL_OK = 0,
    KERNEL_FMI_STATUS = 1,   /* an FMI call returned Discard, Error or Fatal */
    KERNEL_TERMINATE = 2,    /* FMI 3.0 doStep asked to terminate the simulation */
    KERNEL_NOT_FINITE = 3    /* a NaN or inf among the exchanged Real values */
};

/* Which call (KernelState.call, KernelWarning.call). */
enum { KERNEL_CALL_SET = 1, KERNEL_CALL_GET = 2, KERNEL_CALL_DO_STEP = 3 };

/* One block of variables of one kind of one component: inputs gathered from the
 * slots `src` of the buffer of that kind, or outputs read into the contiguous
 * slots first .. first + n - 1. */
typedef struct {
    int64_t n;
    const uint32_t *vr;
    const int64_t *src;   /* inputs: the source slot of each value */
    int64_t first;        /* outputs and recorded extras: first slot of the block */
} KernelBlock;

typedef struct {
    int32_t fmi_version;          /* 2 or 3 */
    int32_t step_multiple;        /* advances every m-th base step by m base steps */
    void *instance;               /* fmi2Component / fmi3Instance */
    void *do_step;                /* fmi2DoStep / fmi3DoStep */
    void *set[KERNEL_KINDS];      /* fmi2SetReal/Integer/Boolean, fmi3SetFloat64/Int32/Boolean */
    void *get[KERNEL_KINDS];      /* the matching getters */
    KernelBlock inputs[KERNEL_KINDS];
    KernelBlock outputs[KERNEL_KINDS];
    KernelBlock extras[KERNEL_KINDS];  /* recorded variables read on record steps only */
    /* when the plan times: time inside doStep, and inside the set/get calls of the
     * exchange, with the number of timed calls of each */
    double do_step_time_s;
    double exchange_time_s;
    int64_t do_steps_timed;
    int64_t exchange_calls_timed;
} KernelComponent;

typedef struct {
    int32_t kind;                 /* buffer of the target slot */
    int32_t interpolation;        /* KERNEL_CONSTANT, KERNEL_STEP, KERNEL_LINEAR */
    int64_t slot;
    int64_t position_slot;        /* Real slot of the position it is a function of; -1: time */
    int64_t n;                    /* breakpoints */
    const double *xs;
    const double *vs;
    double value;                 /* KERNEL_CONSTANT */
} KernelSignal;

typedef struct {
    int32_t n_components;
    int32_t gauss_seidel;         /* 0: Jacobi */
    KernelComponent *components;  /* in stepping order */
    int32_t n_signals;
    KernelSignal *signals;
    /* exchange buffers */
    double *real;
    int32_t *integer;
    int32_t *boolean;
    int64_t n_real;               /* Real slots checked for NaN/inf after every step */
    /* scratch for gathered inputs and FMI 3.0 Booleans, as long as the largest block */
    double *scratch_real;
    int32_t *scratch_int;
    bool *scratch_bool;
    /* time grid */
    double t0;
    double h;
    int64_t n_steps;
    /* recording */
    int64_t decimation;
    double *times;
    int64_t n_record[KERNEL_KINDS];
    const int64_t *record_slots[KERNEL_KINDS];
    void *record[KERNEL_KINDS];   /* row-major (rows x n_record) double / int32 / int32 */
    int32_t n_record_readers;     /* components with extras, in the order they are read */
    const int32_t *record_readers;
    int32_t timing;
    /* threads (Jacobi only): thread g steps components group_first[g] ..
     * group_first[g + 1] - 1, a contiguous run of the stepping order; 1 thread: the
     * caller's; more: persistent workers started by kernel_threads_start */
    int32_t n_threads;
    const int32_t *group_first;   /* n_threads + 1 boundaries */
    int64_t scratch_size;         /* length of each scratch array (the largest block) */
    void *workers;                /* the running worker pool, NULL when none */
} KernelPlan;

#define KERNEL_MAX_WARNINGS 16
#define KERNEL_MAX_THREADS 64

typedef struct {
    int32_t component;
    int32_t call;
    double time;
} KernelWarning;

typedef struct {
    int64_t k_done;               /* macro steps completed */
    int64_t row;                  /* rows recorded */
    int32_t failure;              /* KERNEL_OK or why the chunk stopped */
    int32_t component;            /* index in the plan's components */
    int32_t call;
    int32_t status;
    double time;
    int32_t n_warnings;           /* Warning statuses since Python last emptied the list */
    int64_t warnings_dropped;     /* ... beyond KERNEL_MAX_WARNINGS */
    KernelWarning warnings[KERNEL_MAX_WARNINGS];
} KernelState;

/* Runs macro steps state->k_done .. k_end - 1 (k_end <= plan->n_steps). Returns
 * state->failure: KERNEL_OK at the end of the chunk, else the step that failed is
 * not counted in k_done and the state names the component, call, status and time. */
int32_t kernel_run(KernelPlan *plan, KernelState *state, int64_t k_end);

/* Starts plan->n_threads - 1 worker threads (the caller is the first), waiting for
 * kernel_run. Returns 0, or an errno (no thread is left running then). */
int32_t kernel_threads_start(KernelPlan *plan);

/* Stops and joins the workers of kernel_threads_start (nothing when none run). */
void kernel_threads_stop(KernelPlan *plan);

/* The layout version Python checks before it builds a plan. */
int32_t kernel_abi_version(void);

/* sizeof of KernelBlock, KernelComponent, KernelSignal, KernelPlan, KernelState
 * (which = 0..4; -1 otherwise): Python checks its ctypes mirrors against them. */
int64_t kernel_struct_size(int32_t which);

/* What timing an empty interval reads (median of n back-to-back clock reads), to
 * subtract per timed call. */
double kernel_empty_interval_s(int32_t n);

#endif
