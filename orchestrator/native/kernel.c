/* The stepping kernel: the stepping pass of orchestrator.stepping (advance, step_finisher) in C.
 *
 * It must give the Python engine's results bit for bit, so every floating-point
 * expression is the Python one in the same order (the build turns off contraction
 * into fused multiply-adds):
 *   t = t0 + k*h,  t_next = t0 + (k+1)*h,  step = m*h or, on the last step of a
 *   multi-rate component, (n_steps - k)*h;
 *   tables: bisect_right, then vs[i-1] + (vs[i]-vs[i-1])*(x-x0)/(x1-x0).
 */
#include <math.h>
#include <stddef.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

#include "kernel.h"

#define KERNEL_ABI_VERSION 2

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

/* Status 0 goes on; Warning (1) is noted for Python to log and goes on; anything
 * else stops the chunk. Returns nonzero when the chunk must stop. */
static int failed(KernelState *state, int32_t component, int32_t call, int32_t status, double t)
{
    if (status == 0) return 0;
    if (status == 1) {
        if (state->n_warnings < KERNEL_MAX_WARNINGS) {
            KernelWarning *w = &state->warnings[state->n_warnings++];
            w->component = component;
            w->call = call;
            w->time = t;
        } else {
            state->warnings_dropped++;
        }
        return 0;
    }
    state->failure = KERNEL_FMI_STATUS;
    state->component = component;
    state->call = call;
    state->status = status;
    state->time = t;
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
static int set_inputs(const KernelPlan *plan, KernelState *state, int32_t index, double t)
{
    const KernelComponent *c = &plan->components[index];
    const KernelBlock *b;
    int32_t status;
    int64_t i;
    double started = 0.0;

    b = &c->inputs[KERNEL_REAL];
    if (b->n) {
        for (i = 0; i < b->n; i++) plan->scratch_real[i] = plan->real[b->src[i]];
        if (plan->timing) started = now_s();
        status = c->fmi_version == 3
            ? ((fmi3SetFloat64TYPE *)c->set[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, plan->scratch_real, (size_t)b->n)
            : ((fmi2SetRealTYPE *)c->set[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, plan->scratch_real);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(state, index, KERNEL_CALL_SET, status, t)) return 1;
    }
    b = &c->inputs[KERNEL_INTEGER];
    if (b->n) {
        for (i = 0; i < b->n; i++) plan->scratch_int[i] = plan->integer[b->src[i]];
        if (plan->timing) started = now_s();
        status = c->fmi_version == 3
            ? ((fmi3SetInt32TYPE *)c->set[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, plan->scratch_int, (size_t)b->n)
            : ((fmi2SetIntegerTYPE *)c->set[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, plan->scratch_int);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(state, index, KERNEL_CALL_SET, status, t)) return 1;
    }
    b = &c->inputs[KERNEL_BOOLEAN];
    if (b->n) {
        if (plan->timing) started = now_s();
        if (c->fmi_version == 3) {  /* fmi3Boolean is a C bool */
            for (i = 0; i < b->n; i++) plan->scratch_bool[i] = plan->boolean[b->src[i]] != 0;
            status = ((fmi3SetBooleanTYPE *)c->set[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, plan->scratch_bool, (size_t)b->n);
        } else {                    /* fmi2Boolean is an int */
            for (i = 0; i < b->n; i++) plan->scratch_int[i] = plan->boolean[b->src[i]];
            status = ((fmi2SetBooleanTYPE *)c->set[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, plan->scratch_int);
        }
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(state, index, KERNEL_CALL_SET, status, t)) return 1;
    }
    return 0;
}

/* Reads one set of blocks (the outputs, or the recorded extras) straight into their
 * contiguous slots of the exchange buffers. */
static int get_blocks(const KernelPlan *plan, KernelState *state, int32_t index,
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
            ? ((fmi3GetFloat64TYPE *)c->get[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, plan->real + b->first, (size_t)b->n)
            : ((fmi2GetRealTYPE *)c->get[KERNEL_REAL])(c->instance, b->vr, (size_t)b->n, plan->real + b->first);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(state, index, KERNEL_CALL_GET, status, t)) return 1;
    }
    b = &blocks[KERNEL_INTEGER];
    if (b->n) {
        if (plan->timing) started = now_s();
        status = c->fmi_version == 3
            ? ((fmi3GetInt32TYPE *)c->get[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, plan->integer + b->first, (size_t)b->n)
            : ((fmi2GetIntegerTYPE *)c->get[KERNEL_INTEGER])(c->instance, b->vr, (size_t)b->n, plan->integer + b->first);
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(state, index, KERNEL_CALL_GET, status, t)) return 1;
    }
    b = &blocks[KERNEL_BOOLEAN];
    if (b->n) {
        if (plan->timing) started = now_s();
        if (c->fmi_version == 3) {
            status = ((fmi3GetBooleanTYPE *)c->get[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, plan->scratch_bool, (size_t)b->n);
            for (i = 0; i < b->n; i++) plan->boolean[b->first + i] = plan->scratch_bool[i] ? 1 : 0;
        } else {
            status = ((fmi2GetBooleanTYPE *)c->get[KERNEL_BOOLEAN])(c->instance, b->vr, (size_t)b->n, plan->boolean + b->first);
        }
        if (plan->timing) add_exchange_time(plan, index, started);
        if (failed(state, index, KERNEL_CALL_GET, status, t)) return 1;
    }
    return 0;
}

/* ---- advance one component ------------------------------------------------------ */

/* Sets the inputs at t and steps over `step` (the adapters' set_inputs, then do_step). */
static int advance(const KernelPlan *plan, KernelState *state, int32_t index, double t, double step)
{
    KernelComponent *c = &plan->components[index];
    int32_t status;
    double started = 0.0;

    if (set_inputs(plan, state, index, t)) return 1;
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
        if (failed(state, index, KERNEL_CALL_DO_STEP, status, t)) return 1;
        if (terminate) {
            state->failure = KERNEL_TERMINATE;
            state->component = index;
            state->call = KERNEL_CALL_DO_STEP;
            state->status = status;
            state->time = t;
            return 1;
        }
        return 0;
    }
    status = ((fmi2DoStepTYPE *)c->do_step)(c->instance, t, step, fmi2True);
    if (plan->timing) {
        c->do_step_time_s += now_s() - started;
        c->do_steps_timed++;
    }
    return failed(state, index, KERNEL_CALL_DO_STEP, status, t);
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
static int read_extras(const KernelPlan *plan, KernelState *state, double t)
{
    int32_t i;
    for (i = 0; i < plan->n_record_readers; i++) {
        int32_t index = plan->record_readers[i];
        if (get_blocks(plan, state, index, plan->components[index].extras, t)) return 1;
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

int32_t kernel_run(KernelPlan *plan, KernelState *state, int64_t k_end)
{
    int64_t k;
    int32_t i;
    const int32_t n = plan->n_components;

    state->failure = KERNEL_OK;
    if (k_end > plan->n_steps) k_end = plan->n_steps;
    for (k = state->k_done; k < k_end; k++) {
        double t = plan->t0 + (double)k * plan->h;
        double t_next = plan->t0 + (double)(k + 1) * plan->h;
        int64_t k_next;
        int recording;

        if (plan->gauss_seidel) {
            /* each component sees the outputs just produced by those before it */
            for (i = 0; i < n; i++) {
                int64_t m = plan->components[i].step_multiple;
                if (k % m) continue;
                if (advance(plan, state, i, t, step_of(plan, k, m))) return state->failure;
                if (get_blocks(plan, state, i, plan->components[i].outputs, t_next)) return state->failure;
            }
        } else {
            /* Jacobi: all advance from the same exchanged values, then all publish */
            for (i = 0; i < n; i++) {
                int64_t m = plan->components[i].step_multiple;
                if (k % m) continue;
                if (advance(plan, state, i, t, step_of(plan, k, m))) return state->failure;
            }
            for (i = 0; i < n; i++) {
                if (k % plan->components[i].step_multiple) continue;
                if (get_blocks(plan, state, i, plan->components[i].outputs, t_next)) return state->failure;
            }
        }
        k_next = k + 1;
        recording = k_next % plan->decimation == 0 || k_next == plan->n_steps;
        write_signals(plan, t_next);
        if (recording && read_extras(plan, state, t_next)) return state->failure;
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
