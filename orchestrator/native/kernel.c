/* The stepping kernel: the stepping pass of orchestrator.stepping (advance, step_finisher) in C.
 *
 * It must give the Python engine's results bit for bit, so every floating-point
 * expression is the Python one in the same order (the build turns off contraction
 * into fused multiply-adds):
 *   t = t0 + k*h,  t_next = t0 + (k+1)*h,  step = m*h or, on the last step of a
 *   multi-rate component, (n_steps - k)*h;
 *   tables: bisect_right, then vs[i-1] + (vs[i]-vs[i-1])*(x-x0)/(x1-x0).
 */
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <sched.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#include "kernel.h"

#define KERNEL_ABI_VERSION 3

int32_t kernel_abi_version(void) { return KERNEL_ABI_VERSION; }

int64_t kernel_struct_size(int32_t which)
{
    switch (which) {
    case 0: return (int64_t)sizeof(KernelBlock);
    case 1: return (int64_t)sizeof(KernelComponent);
    case 2: return (int64_t)sizeof(KernelSignal);
    case 3: return (int64_t)sizeof(KernelPlan);
    case 4: return (int64_t)sizeof(KernelState);
    default: return -1;
    }
}

/* ---- outcome of one call ------------------------------------------------------- */

/* Warning statuses noted in one phase of a step, in stepping order. */
typedef struct {
    int32_t n;
    int64_t dropped;
    KernelWarning warnings[KERNEL_MAX_WARNINGS];
} WarningList;

/* The phases of a macro step whose calls a thread makes for its group; the
 * recorded extras (read by the first thread alone) count as the last. */
enum { PHASE_ADVANCE = 0, PHASE_OUTPUTS = 1, PHASE_EXTRAS = 2, PHASES = 3 };

/* What one thread needs of its own: scratch for gathered inputs, where the outputs
 * it reads go, the Warning statuses of the step so far per phase, and its first
 * failure per phase. Each thread writes only its own, so a step's outcome is merged
 * in stepping order afterwards. */
typedef struct {
    int32_t failure;   /* KERNEL_OK, or the first failure of the phase's calls */
    int32_t component, call, status;
    double time;
} Failure;

typedef struct {
    double *scratch_real;
    int32_t *scratch_int;
    bool *scratch_bool;
    double *out_real;
    int32_t *out_int;
    int32_t *out_bool;
    int32_t phase;
    WarningList noted[PHASES];
    Failure failed[PHASES];
} Worker;

static void note_failure(Worker *w, int32_t failure, int32_t component, int32_t call, int32_t status, double t)
{
    Failure *f = &w->failed[w->phase];
    f->failure = failure;
    f->component = component;
    f->call = call;
    f->status = status;
    f->time = t;
}

static void note_warning(WarningList *list, int32_t component, int32_t call, double t)
{
    if (list->n < KERNEL_MAX_WARNINGS) {
        KernelWarning *warning = &list->warnings[list->n++];
        warning->component = component;
        warning->call = call;
        warning->time = t;
    } else {
        list->dropped++;
    }
}

/* Status 0 goes on; Warning (1) is noted for Python to log and goes on; anything
 * else stops the thread's calls for this step. Returns nonzero when they must stop. */
static int failed(Worker *w, int32_t component, int32_t call, int32_t status, double t)
{
    if (status == 0) return 0;
    if (status == 1) {
        note_warning(&w->noted[w->phase], component, call, t);
        return 0;
    }
    note_failure(w, KERNEL_FMI_STATUS, component, call, status, t);
    return 1;
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Sorts a few doubles in place (insertion sort: n is small). */
static void sort_doubles(double *values, int32_t n)
{
    int32_t i, j;
    for (i = 1; i < n; i++) {
        double v = values[i];
        for (j = i - 1; j >= 0 && values[j] > v; j--) values[j + 1] = values[j];
        values[j + 1] = v;
    }
}

double kernel_empty_interval_s(int32_t n)
{
    double intervals[1024];
    int32_t i;
    if (n > 1024) n = 1024;
    if (n < 1) n = 1;
    for (i = 0; i < n; i++) {
        double started = now_s();
        intervals[i] = now_s() - started;
    }
    sort_doubles(intervals, n);
    return intervals[n / 2];
}

/* Adds the time since `started` to an exchange-time account (when the plan times). */
static void add_exchange_time(const KernelPlan *plan, int32_t index, double started)
{
    KernelComponent *c = &plan->components[index];
    c->exchange_time_s += now_s() - started;
    c->exchange_calls_timed++;
}

/* ---- set inputs, get outputs ------------------------------------------------------ */

/* Gathers the component's inputs from the exchange buffers and sets them, one call
 * per kind (Real, Integer, Boolean), as the adapters' make_set_inputs (orchestrator/adapters). */
static int set_inputs(const KernelPlan *plan, Worker *w, int32_t index, double t)
{
    const KernelComponent *c = &plan->components[index];
    const KernelBlock *b;
    int32_t status;
    int64_t i;
    double started = 0.0;

    b = &c->inputs[KERNEL_REAL];
    if (b->n) {
        for (i = 0; i < b->n; i++) w->scratch_real[i] = plan->real[b->src[i]];
        if (plan->timing) started = now_s();
        status = c->fmi_version == 3
            ? ((fmi3SetFloat64TYPE *)c->set[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, w->scratch_real, (size_t)b->n)
            : ((fmi2SetRealTYPE *)c->set[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, w->scratch_real);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(w, index, KERNEL_CALL_SET, status, t)) return 1;
    }
    b = &c->inputs[KERNEL_INTEGER];
    if (b->n) {
        for (i = 0; i < b->n; i++) w->scratch_int[i] = plan->integer[b->src[i]];
        if (plan->timing) started = now_s();
        status = c->fmi_version == 3
            ? ((fmi3SetInt32TYPE *)c->set[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, w->scratch_int, (size_t)b->n)
            : ((fmi2SetIntegerTYPE *)c->set[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, w->scratch_int);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(w, index, KERNEL_CALL_SET, status, t)) return 1;
    }
    b = &c->inputs[KERNEL_BOOLEAN];
    if (b->n) {
        if (plan->timing) started = now_s();
        if (c->fmi_version == 3) {  /* fmi3Boolean is a C bool */
            for (i = 0; i < b->n; i++) w->scratch_bool[i] = plan->boolean[b->src[i]] != 0;
            status = ((fmi3SetBooleanTYPE *)c->set[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, w->scratch_bool, (size_t)b->n);
        } else {                    /* fmi2Boolean is an int */
            for (i = 0; i < b->n; i++) w->scratch_int[i] = plan->boolean[b->src[i]];
            status = ((fmi2SetBooleanTYPE *)c->set[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, w->scratch_int);
        }
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(w, index, KERNEL_CALL_SET, status, t)) return 1;
    }
    return 0;
}

/* Reads one set of blocks (the outputs, or the recorded extras) straight into their
 * contiguous slots of the thread's output buffers (the exchange buffers, or a
 * worker's copy of them, see step_components). */
static int get_blocks(const KernelPlan *plan, Worker *w, int32_t index,
                      const KernelBlock blocks[KERNEL_KINDS], double t)
{
    const KernelComponent *c = &plan->components[index];
    const KernelBlock *b;
    int32_t status;
    int64_t i;
    double started = 0.0;

    b = &blocks[KERNEL_REAL];
    if (b->n) {
        if (plan->timing) started = now_s();
        status = c->fmi_version == 3
            ? ((fmi3GetFloat64TYPE *)c->get[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, w->out_real + b->first, (size_t)b->n)
            : ((fmi2GetRealTYPE *)c->get[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, w->out_real + b->first);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(w, index, KERNEL_CALL_GET, status, t)) return 1;
    }
    b = &blocks[KERNEL_INTEGER];
    if (b->n) {
        if (plan->timing) started = now_s();
        status = c->fmi_version == 3
            ? ((fmi3GetInt32TYPE *)c->get[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, w->out_int + b->first, (size_t)b->n)
            : ((fmi2GetIntegerTYPE *)c->get[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, w->out_int + b->first);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(w, index, KERNEL_CALL_GET, status, t)) return 1;
    }
    b = &blocks[KERNEL_BOOLEAN];
    if (b->n) {
        if (plan->timing) started = now_s();
        if (c->fmi_version == 3) {
            status = ((fmi3GetBooleanTYPE *)c->get[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, w->scratch_bool, (size_t)b->n);
            for (i = 0; i < b->n; i++) w->out_bool[b->first + i] = w->scratch_bool[i] ? 1 : 0;
        } else {
            status = ((fmi2GetBooleanTYPE *)c->get[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, w->out_bool + b->first);
        }
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(w, index, KERNEL_CALL_GET, status, t)) return 1;
    }
    return 0;
}

/* ---- advance one component ------------------------------------------------------ */

/* Sets the inputs at t and steps over `step` (the adapters' set_inputs, then do_step). */
static int advance(const KernelPlan *plan, Worker *w, int32_t index, double t, double step)
{
    KernelComponent *c = &plan->components[index];
    int32_t status;
    double started = 0.0;

    if (set_inputs(plan, w, index, t)) return 1;
    if (plan->timing) started = now_s();
    if (c->fmi_version == 3) {
        fmi3Boolean event_needed = false, terminate = false, early_return = false;
        fmi3Float64 last_successful_time = 0.0;
        status = ((fmi3DoStepTYPE *)c->do_step)(c->instance, t, step, true, &event_needed, &terminate,
                                                &early_return, &last_successful_time);
        if (plan->timing) {
            c->do_step_time_s += now_s() - started;
            c->do_steps_timed++;
        }
        if (failed(w, index, KERNEL_CALL_DO_STEP, status, t)) return 1;
        if (terminate) {
            note_failure(w, KERNEL_TERMINATE, index, KERNEL_CALL_DO_STEP, status, t);
            return 1;
        }
        return 0;
    }
    status = ((fmi2DoStepTYPE *)c->do_step)(c->instance, t, step, fmi2True);
    if (plan->timing) {
        c->do_step_time_s += now_s() - started;
        c->do_steps_timed++;
    }
    return failed(w, index, KERNEL_CALL_DO_STEP, status, t);
}

/* ---- signal sources ------------------------------------------------------------- */

/* bisect.bisect_right(xs, x): the first index whose breakpoint is greater than x. */
static int64_t bisect_right(const double *xs, int64_t n, double x)
{
    int64_t lo = 0, hi = n;
    while (lo < hi) {
        int64_t mid = (lo + hi) / 2;
        if (x < xs[mid]) hi = mid;
        else lo = mid + 1;
    }
    return lo;
}

/* Value of a table at x, held constant outside its breakpoints (orchestrator.signals.table_function). */
static double table_value(const KernelSignal *s, double x)
{
    int64_t i = bisect_right(s->xs, s->n, x);
    double x0, x1;

    if (s->interpolation == KERNEL_STEP) return i - 1 < 0 ? s->vs[0] : s->vs[i - 1];
    if (i <= 0) return s->vs[0];
    if (i >= s->n) return s->vs[s->n - 1];
    x0 = s->xs[i - 1];
    x1 = s->xs[i];
    if (x1 == x0) return s->vs[i];
    return s->vs[i - 1] + (s->vs[i] - s->vs[i - 1]) * (x - x0) / (x1 - x0);
}

static void write_signals(const KernelPlan *plan, double t)
{
    int32_t j;
    for (j = 0; j < plan->n_signals; j++) {
        const KernelSignal *s = &plan->signals[j];
        double x = s->position_slot < 0 ? t : plan->real[s->position_slot];
        double v = s->interpolation == KERNEL_CONSTANT ? s->value : table_value(s, x);
        if (s->kind == KERNEL_REAL) plan->real[s->slot] = v;
        else if (s->kind == KERNEL_INTEGER) plan->integer[s->slot] = (int32_t)v;
        else plan->boolean[s->slot] = (int32_t)v;
    }
}

/* ---- checks and recording -------------------------------------------------------- */

/* Nonzero when a NaN or inf is among the exchanged Real values. A sum (four partial
 * sums, to keep the adds independent) is non-finite when any term is, or when it
 * overflowed; the scan then tells the two apart. */
static int any_not_finite(const double *values, int64_t n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0, s;
    int64_t i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += values[i];
        s1 += values[i + 1];
        s2 += values[i + 2];
        s3 += values[i + 3];
    }
    for (; i < n; i++) s0 += values[i];
    s = (s0 + s1) + (s2 + s3);
    if (s - s == 0.0) return 0;
    for (i = 0; i < n; i++)
        if (!isfinite(values[i])) return 1;
    return 0;
}

/* The recorded extras (recorded variables nothing reads every step), read from their
 * components on a recorded step (Stepping.read_extras). */
static int read_extras(const KernelPlan *plan, Worker *w, double t)
{
    int32_t i;
    for (i = 0; i < plan->n_record_readers; i++) {
        int32_t index = plan->record_readers[i];
        if (get_blocks(plan, w, index, plan->components[index].extras, t)) return 1;
    }
    return 0;
}

/* One row: the time and every recorded slot (Stepping.store_row). */
static void store_row(const KernelPlan *plan, KernelState *state, double t)
{
    const int64_t r = state->row;
    int64_t j, n;

    plan->times[r] = t;
    if ((n = plan->n_record[KERNEL_REAL]) > 0) {
        double *to = (double *)plan->record[KERNEL_REAL] + r * n;
        for (j = 0; j < n; j++) to[j] = plan->real[plan->record_slots[KERNEL_REAL][j]];
    }
    if ((n = plan->n_record[KERNEL_INTEGER]) > 0) {
        int32_t *to = (int32_t *)plan->record[KERNEL_INTEGER] + r * n;
        for (j = 0; j < n; j++) to[j] = plan->integer[plan->record_slots[KERNEL_INTEGER][j]];
    }
    if ((n = plan->n_record[KERNEL_BOOLEAN]) > 0) {
        int32_t *to = (int32_t *)plan->record[KERNEL_BOOLEAN] + r * n;
        for (j = 0; j < n; j++) to[j] = plan->boolean[plan->record_slots[KERNEL_BOOLEAN][j]];
    }
    state->row = r + 1;
}

/* ---- the loop ---------------------------------------------------------------------- */

/* The step over which a component with step multiple m advances at base step k: m
 * base steps, or what is left of the run. */
static double step_of(const KernelPlan *plan, int64_t k, int64_t m)
{
    return (double)(k + m <= plan->n_steps ? m : plan->n_steps - k) * plan->h;
}

/* ---- threads ------------------------------------------------------------------------ */

/* A reusable barrier for the threads of a plan: spins a while (a macro step of a
 * hundred small FMUs takes tens of microseconds, a sleep and wake-up about as much),
 * yielding the core now and then (with more threads than free cores the thread it
 * waits for may need it), then sleeps on a condition variable. The generation tells
 * one passage from the next. */
typedef struct {
    pthread_mutex_t lock;
    pthread_cond_t wake;
    int32_t n;
    int32_t arrived;
    uint32_t generation;
} Barrier;

#define BARRIER_SPINS 20000
#define BARRIER_SPINS_PER_YIELD 64

static void cpu_relax(void)
{
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
}

static void barrier_wait(Barrier *b)
{
    uint32_t generation = __atomic_load_n(&b->generation, __ATOMIC_ACQUIRE);
    int i;
    if (__atomic_add_fetch(&b->arrived, 1, __ATOMIC_ACQ_REL) == __atomic_load_n(&b->n, __ATOMIC_ACQUIRE)) {
        __atomic_store_n(&b->arrived, 0, __ATOMIC_RELAXED);
        pthread_mutex_lock(&b->lock);
        __atomic_store_n(&b->generation, generation + 1, __ATOMIC_RELEASE);
        pthread_cond_broadcast(&b->wake);
        pthread_mutex_unlock(&b->lock);
        return;
    }
    for (i = 0; i < BARRIER_SPINS; i++) {
        if (__atomic_load_n(&b->generation, __ATOMIC_ACQUIRE) != generation) return;
        if (i % BARRIER_SPINS_PER_YIELD == BARRIER_SPINS_PER_YIELD - 1) sched_yield();
        else cpu_relax();
    }
    pthread_mutex_lock(&b->lock);
    while (__atomic_load_n(&b->generation, __ATOMIC_ACQUIRE) == generation) pthread_cond_wait(&b->wake, &b->lock);
    pthread_mutex_unlock(&b->lock);
}

typedef struct Pool Pool;

typedef struct {
    Pool *pool;
    int32_t group;
} WorkerStart;

/* The worker threads of a plan and the step they make next (written by the first
 * thread before the barrier that lets them go). */
struct Pool {
    KernelPlan *plan;
    int32_t n;               /* threads, the caller's included */
    int32_t started;         /* worker threads running */
    pthread_t *threads;      /* [n]; [0] unused: the caller's */
    WorkerStart *starts;
    Worker *workers;         /* [n] */
    void *scratch;           /* the workers' scratch arrays, one allocation */
    double *out_real;        /* the outputs a threaded step reads, copied into the */
    int32_t *out_int;        /* exchange buffers once every thread is done */
    int32_t *out_bool;
    Barrier barrier;
    int64_t k;
    double t, t_next;
    int32_t quit;
};

/* ---- one macro step ------------------------------------------------------------------ */

static void begin_step(Worker *w)
{
    int p;
    for (p = 0; p < PHASES; p++) {
        w->noted[p].n = 0;
        w->noted[p].dropped = 0;
        w->failed[p].failure = KERNEL_OK;
    }
}

/* Jacobi on one thread: every due component's inputs set and step made from the
 * exchanged values, then every output read into its slots. */
static void jacobi_in_order(const KernelPlan *plan, Worker *w, int64_t k, double t, double t_next)
{
    int32_t i;
    w->phase = PHASE_ADVANCE;
    for (i = 0; i < plan->n_components; i++) {
        int64_t m = plan->components[i].step_multiple;
        if (k % m) continue;
        if (advance(plan, w, i, t, step_of(plan, k, m))) return;
    }
    w->phase = PHASE_OUTPUTS;
    for (i = 0; i < plan->n_components; i++) {
        if (k % plan->components[i].step_multiple) continue;
        if (get_blocks(plan, w, i, plan->components[i].outputs, t_next)) return;
    }
}

/* Jacobi for one thread's group: each due component's inputs set, step made and
 * outputs read in one go, the outputs into the pool's copy of the exchange buffers,
 * so that no thread reads an output of this step as an input. The calls one thread
 * would make stay the same: after a failed set or doStep nothing more; after a failed
 * get the remaining sets and steps (one thread makes them before any get), no more
 * gets. */
static void jacobi_group(const KernelPlan *plan, Worker *w, int32_t group, int64_t k, double t, double t_next)
{
    int32_t i;
    for (i = plan->group_first[group]; i < plan->group_first[group + 1]; i++) {
        int64_t m = plan->components[i].step_multiple;
        if (k % m) continue;
        w->phase = PHASE_ADVANCE;
        if (advance(plan, w, i, t, step_of(plan, k, m))) return;
        if (w->failed[PHASE_OUTPUTS].failure != KERNEL_OK) continue;
        w->phase = PHASE_OUTPUTS;
        get_blocks(plan, w, i, plan->components[i].outputs, t_next);
    }
}

/* Copies the outputs the threads read this step into the exchange buffers. */
static void publish_outputs(const KernelPlan *plan, const Pool *pool, int64_t k)
{
    int32_t i;
    for (i = 0; i < plan->n_components; i++) {
        const KernelBlock *b = plan->components[i].outputs;
        if (k % plan->components[i].step_multiple) continue;
        if (b[KERNEL_REAL].n)
            memcpy(plan->real + b[KERNEL_REAL].first, pool->out_real + b[KERNEL_REAL].first,
                   (size_t)b[KERNEL_REAL].n * sizeof(double));
        if (b[KERNEL_INTEGER].n)
            memcpy(plan->integer + b[KERNEL_INTEGER].first, pool->out_int + b[KERNEL_INTEGER].first,
                   (size_t)b[KERNEL_INTEGER].n * sizeof(int32_t));
        if (b[KERNEL_BOOLEAN].n)
            memcpy(plan->boolean + b[KERNEL_BOOLEAN].first, pool->out_bool + b[KERNEL_BOOLEAN].first,
                   (size_t)b[KERNEL_BOOLEAN].n * sizeof(int32_t));
    }
}

/* Appends one list of Warning statuses to the state's, as one thread noting them in
 * that order would (the first KERNEL_MAX_WARNINGS kept, the rest counted). */
static void merge_warnings(KernelState *state, const WarningList *list)
{
    int32_t i;
    for (i = 0; i < list->n; i++) {
        if (state->n_warnings < KERNEL_MAX_WARNINGS) state->warnings[state->n_warnings++] = list->warnings[i];
        else state->warnings_dropped++;
    }
    state->warnings_dropped += list->dropped;
}

/* Merges the threads' outcome of phases `from` .. `to` into the state in stepping
 * order (the groups are contiguous runs of it, in thread order), phase by phase:
 * what one thread would have noted, up to and including the first failure, which it
 * reports; what came after it, one thread would not have got to. */
static int32_t merge_step(KernelState *state, const Worker *workers, int32_t n, int from, int to)
{
    int p;
    int32_t g;
    for (p = from; p <= to; p++) {
        for (g = 0; g < n; g++) {
            const Failure *f = &workers[g].failed[p];
            merge_warnings(state, &workers[g].noted[p]);
            if (f->failure != KERNEL_OK) {
                state->failure = f->failure;
                state->component = f->component;
                state->call = f->call;
                state->status = f->status;
                state->time = f->time;
                return f->failure;
            }
        }
    }
    return KERNEL_OK;
}

/* The components' calls of macro step k: Gauss-Seidel on the caller's thread (each
 * component sees the outputs just produced by those before it), Jacobi by the groups,
 * on the pool's threads when it runs, joined at one barrier before and one after. */
static int32_t step_components(KernelPlan *plan, KernelState *state, Worker *serial, int64_t k, double t, double t_next)
{
    Pool *pool = (Pool *)plan->workers;
    Worker *w0;
    int32_t i;

    if (plan->gauss_seidel) {
        serial->phase = PHASE_ADVANCE;
        for (i = 0; i < plan->n_components; i++) {
            int64_t m = plan->components[i].step_multiple;
            if (k % m) continue;
            if (advance(plan, serial, i, t, step_of(plan, k, m))) break;
            if (get_blocks(plan, serial, i, plan->components[i].outputs, t_next)) break;
        }
        return merge_step(state, serial, 1, PHASE_ADVANCE, PHASE_ADVANCE);
    }
    if (pool == NULL) {
        jacobi_in_order(plan, serial, k, t, t_next);
        return merge_step(state, serial, 1, PHASE_ADVANCE, PHASE_OUTPUTS);
    }
    w0 = &pool->workers[0];
    pool->k = k;
    pool->t = t;
    pool->t_next = t_next;
    barrier_wait(&pool->barrier);    /* go */
    begin_step(w0);
    jacobi_group(plan, w0, 0, k, t, t_next);
    barrier_wait(&pool->barrier);    /* every thread done */
    if (merge_step(state, pool->workers, pool->n, PHASE_ADVANCE, PHASE_OUTPUTS) != KERNEL_OK) return state->failure;
    publish_outputs(plan, pool, k);
    return KERNEL_OK;
}

static void *worker_main(void *arg)
{
    const WorkerStart *start = (const WorkerStart *)arg;
    Pool *pool = start->pool;
    Worker *w = &pool->workers[start->group];
    for (;;) {
        barrier_wait(&pool->barrier);    /* go */
        if (pool->quit) return NULL;
        begin_step(w);
        jacobi_group(pool->plan, w, start->group, pool->k, pool->t, pool->t_next);
        barrier_wait(&pool->barrier);
    }
}

static void free_pool(Pool *pool)
{
    pthread_cond_destroy(&pool->barrier.wake);
    pthread_mutex_destroy(&pool->barrier.lock);
    free(pool->scratch);
    free(pool->out_real);
    free(pool->out_int);
    free(pool->out_bool);
    free(pool->workers);
    free(pool->starts);
    free(pool->threads);
    free(pool);
}

/* Lets the running workers out of their wait and joins them. */
static void join_workers(Pool *pool)
{
    int32_t g;
    pool->quit = 1;
    __atomic_store_n(&pool->barrier.n, pool->started + 1, __ATOMIC_RELEASE);
    barrier_wait(&pool->barrier);
    for (g = 1; g <= pool->started; g++) pthread_join(pool->threads[g], NULL);
}

int32_t kernel_threads_start(KernelPlan *plan)
{
    const int32_t n = plan->n_threads;
    const size_t size = plan->scratch_size > 0 ? (size_t)plan->scratch_size : 1;
    /* per worker: doubles, then int32s, then bools, each array aligned for a double */
    const size_t stride = size * (sizeof(double) + sizeof(double) + sizeof(double));
    int64_t extent[KERNEL_KINDS] = {1, 1, 1};   /* output slots per kind: up to the last block's end */
    Pool *pool;
    int32_t g, i, kind;
    int error;

    if (n <= 1 || plan->workers != NULL) return 0;
    for (i = 0; i < plan->n_components; i++)
        for (kind = 0; kind < KERNEL_KINDS; kind++) {
            const KernelBlock *b = &plan->components[i].outputs[kind];
            if (b->n && b->first + b->n > extent[kind]) extent[kind] = b->first + b->n;
        }
    if (n > KERNEL_MAX_THREADS) return EINVAL;
    pool = (Pool *)calloc(1, sizeof *pool);
    if (pool == NULL) return ENOMEM;
    pool->plan = plan;
    pool->n = n;
    pool->threads = (pthread_t *)calloc((size_t)n, sizeof *pool->threads);
    pool->starts = (WorkerStart *)calloc((size_t)n, sizeof *pool->starts);
    pool->workers = (Worker *)calloc((size_t)n, sizeof *pool->workers);
    pool->scratch = calloc((size_t)n, stride);
    pool->out_real = (double *)calloc((size_t)extent[KERNEL_REAL], sizeof(double));
    pool->out_int = (int32_t *)calloc((size_t)extent[KERNEL_INTEGER], sizeof(int32_t));
    pool->out_bool = (int32_t *)calloc((size_t)extent[KERNEL_BOOLEAN], sizeof(int32_t));
    pthread_mutex_init(&pool->barrier.lock, NULL);
    pthread_cond_init(&pool->barrier.wake, NULL);
    pool->barrier.n = n;
    if (!pool->threads || !pool->starts || !pool->workers || !pool->scratch || !pool->out_real || !pool->out_int
        || !pool->out_bool) {
        free_pool(pool);
        return ENOMEM;
    }
    for (g = 0; g < n; g++) {
        Worker *w = &pool->workers[g];
        if (g == 0) {   /* the caller's thread: the plan's scratch */
            w->scratch_real = plan->scratch_real;
            w->scratch_int = plan->scratch_int;
            w->scratch_bool = plan->scratch_bool;
        } else {
            char *base = (char *)pool->scratch + (size_t)g * stride;
            w->scratch_real = (double *)base;
            w->scratch_int = (int32_t *)(base + size * sizeof(double));
            w->scratch_bool = (bool *)(base + 2 * size * sizeof(double));
        }
        w->out_real = pool->out_real;
        w->out_int = pool->out_int;
        w->out_bool = pool->out_bool;
        pool->starts[g].pool = pool;
        pool->starts[g].group = g;
    }
    for (g = 1; g < n; g++) {
        error = pthread_create(&pool->threads[g], NULL, worker_main, &pool->starts[g]);
        if (error) {
            join_workers(pool);
            free_pool(pool);
            return error;
        }
        pool->started = g;
    }
    plan->workers = pool;
    return 0;
}

void kernel_threads_stop(KernelPlan *plan)
{
    Pool *pool = (Pool *)plan->workers;
    if (pool == NULL) return;
    join_workers(pool);
    free_pool(pool);
    plan->workers = NULL;
}

/* ---- the loop ---------------------------------------------------------------------- */

int32_t kernel_run(KernelPlan *plan, KernelState *state, int64_t k_end)
{
    Worker serial;   /* the caller's calls outside a threaded step: plan scratch, exchange buffers */
    int64_t k;

    memset(&serial, 0, sizeof serial);
    serial.scratch_real = plan->scratch_real;
    serial.scratch_int = plan->scratch_int;
    serial.scratch_bool = plan->scratch_bool;
    serial.out_real = plan->real;
    serial.out_int = plan->integer;
    serial.out_bool = plan->boolean;
    state->failure = KERNEL_OK;
    if (k_end > plan->n_steps) k_end = plan->n_steps;
    for (k = state->k_done; k < k_end; k++) {
        double t = plan->t0 + (double)k * plan->h;
        double t_next = plan->t0 + (double)(k + 1) * plan->h;
        int64_t k_next;
        int recording;

        begin_step(&serial);
        if (step_components(plan, state, &serial, k, t, t_next) != KERNEL_OK) return state->failure;
        k_next = k + 1;
        recording = k_next % plan->decimation == 0 || k_next == plan->n_steps;
        write_signals(plan, t_next);
        if (recording) {
            begin_step(&serial);
            serial.phase = PHASE_EXTRAS;
            read_extras(plan, &serial, t_next);
            if (merge_step(state, &serial, 1, PHASE_EXTRAS, PHASE_EXTRAS) != KERNEL_OK) return state->failure;
        }
        if (any_not_finite(plan->real, plan->n_real)) {
            state->failure = KERNEL_NOT_FINITE;
            state->component = -1;
            state->call = 0;
            state->status = 0;
            state->time = t_next;
            return state->failure;
        }
        state->k_done = k_next;
        if (recording) store_row(plan, state, t_next);
    }
    return KERNEL_OK;
}
