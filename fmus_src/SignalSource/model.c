/* SignalSource: table lookup, physics-free (variables.h). The lookup is the same as
 * the orchestrator's own tables (orchestrator/master.py, _table_function): with
 * i = number of breakpoints x_k <= a (bisect_right),
 *   step:   y = y_1 if i = 0, else y_i;
 *   linear: y = y_1 if i = 0, y_n if i = n, else y_i + (y_{i+1} - y_i)*(a - x_i)/(x_{i+1} - x_i)
 * (1-based breakpoints), so a table gives the same numbers here and there. */
#include <limits.h>

#include "model.h"

#define NCH SS_CHANNELS
#define NBP SS_MAX_BREAKPOINTS

#define INT_AT(m, off) (*(int *)((char *)(m) + (off)))

/* Offsets of the per-channel fields, from the same repetition macros as the table. */
#define OFF_X(X_, c, k) offsetof(ModelData, ch##c##_x##k),
#define OFF_Y(X_, c, k) offsetof(ModelData, ch##c##_y##k),
#define ROW_X(X_, c) {SS_FOR_BREAKPOINTS(OFF_X, X_, c)},
#define ROW_Y(X_, c) {SS_FOR_BREAKPOINTS(OFF_Y, X_, c)},
static const size_t X_OFF[NCH][NBP] = {SS_FOR_CHANNELS(ROW_X, _)};
static const size_t Y_OFF[NCH][NBP] = {SS_FOR_CHANNELS(ROW_Y, _)};
#define OFF_FIELD(X_, c) offsetof(ModelData, ch##c##_n),
static const size_t N_OFF[NCH] = {SS_FOR_CHANNELS(OFF_FIELD, _)};
#undef OFF_FIELD
#define OFF_FIELD(X_, c) offsetof(ModelData, ch##c##_axis),
static const size_t AXIS_OFF[NCH] = {SS_FOR_CHANNELS(OFF_FIELD, _)};
#undef OFF_FIELD
#define OFF_FIELD(X_, c) offsetof(ModelData, ch##c##_interpolation),
static const size_t INTERP_OFF[NCH] = {SS_FOR_CHANNELS(OFF_FIELD, _)};
#undef OFF_FIELD
#define OFF_FIELD(X_, c) offsetof(ModelData, y##c),
static const size_t OUT_OFF[NCH] = {SS_FOR_CHANNELS(OFF_FIELD, _)};
#undef OFF_FIELD
#define OFF_FIELD(X_, c) offsetof(ModelData, y##c##_int),
static const size_t OUT_INT_OFF[NCH] = {SS_FOR_CHANNELS(OFF_FIELD, _)};
#undef OFF_FIELD

/* Times within this of a breakpoint count as reaching it (the framework's time-event
 * tolerance is 1e-12 s; sums such as t + h land within a few ulps of it). */
static double time_tolerance(double t) { return 1e-12 * fmax(1.0, fabs(t)); }

static int count(const ModelData *m, int c) { return INT_AT(m, N_OFF[c]); }
static int axis(const ModelData *m, int c) { return INT_AT(m, AXIS_OFF[c]); }
static int is_step(const ModelData *m, int c) { return INT_AT(m, INTERP_OFF[c]) == 1; }
static double bx(const ModelData *m, int c, int k) { return REAL_AT(m, X_OFF[c][k]); }
static double by(const ModelData *m, int c, int k) { return REAL_AT(m, Y_OFF[c][k]); }

/* The channel's axis value now. */
static double axis_value(const ModelData *m, int c) { return axis(m, c) == 0 ? m->time : m->x; }

/* Number of breakpoints with x_k <= a (0-based: the last one reached is i - 1). */
static int reached(const ModelData *m, int c, double a) {
    int n = count(m, c), i = 0;
    while (i < n && bx(m, c, i) <= a) i++;
    return i;
}

/* Position tables: breakpoint k counts as reached when this is positive. It is also
 * the event indicator, so a crossing the importer sees and the latched segment agree
 * exactly, including x landing exactly on a breakpoint (reached, as in the tables of
 * the orchestrator: x_k <= x), up to 1e-12 relative. */
static double position_indicator(const ModelData *m, int c, int k, double a) {
    double xk = bx(m, c, k);
    return a - xk + 1e-12 * fmax(1.0, fabs(xk));
}

static int reached_position(const ModelData *m, int c, double a) {
    int n = count(m, c), i = 0;
    while (i < n && position_indicator(m, c, i, a) > 0) i++;
    return i;
}

/* reached(m, c, a), searched from the segment latched at the last event (`seg`, the
 * last breakpoint reached then): between events the axis value stays in or next to
 * that segment, so only the breakpoints in use are looked at, not the whole table.
 * The breakpoints are non-decreasing, so the count is the same as a full scan. */
static int reached_near(const ModelData *m, int c, double a, int seg) {
    int n = count(m, c), i = seg + 1;
    if (i < 0) i = 0;
    if (i > n) i = n;
    while (i > 0 && bx(m, c, i - 1) > a) i--;
    while (i < n && bx(m, c, i) <= a) i++;
    return i;
}

static double linear(const ModelData *m, int c, double a) {
    int n = count(m, c), i = reached_near(m, c, a, m->in.seg[c]);
    double x0, x1, y0, y1;
    if (i <= 0) return by(m, c, 0);
    if (i >= n) return by(m, c, n - 1);
    x0 = bx(m, c, i - 1);
    x1 = bx(m, c, i);
    y0 = by(m, c, i - 1);
    y1 = by(m, c, i);
    return y0 + (y1 - y0) * (a - x0) / (x1 - x0);
}

static int round_to_int(double y) {
    if (y >= (double)INT_MAX) return INT_MAX;
    if (y <= (double)INT_MIN) return INT_MIN;
    return (int)lround(y);
}

/* Latch the step segments and schedule the next time event (from model_init and at
 * every event). */
static void update_discrete(ModelData *m) {
    double next = INFINITY;
    for (int c = 0; c < NCH; c++) {
        int n = count(m, c);
        if (axis(m, c) == 0) {
            double t = m->time + time_tolerance(m->time);
            int i = reached(m, c, t);
            m->in.seg[c] = i - 1;
            /* time events at every breakpoint ahead (steps jump there; linear tables
             * have a kink, where an ME integrator should not step across) */
            if (i < n) next = fmin(next, bx(m, c, i));
        } else {
            m->in.seg[c] = reached_position(m, c, m->x) - 1;
        }
    }
    m->next_event_time = next;
}

void model_init(ModelData *m) { update_discrete(m); }

void model_calculate(ModelData *m) {
    for (int c = 0; c < NCH; c++) {
        double y;
        if (is_step(m, c)) {
            int s = m->in.seg[c];
            y = by(m, c, s < 0 ? 0 : s);
        } else {
            y = linear(m, c, axis_value(m, c));
        }
        REAL_AT(m, OUT_OFF[c]) = y;
        INT_AT(m, OUT_INT_OFF[c]) = round_to_int(y);
    }
}

void model_event_indicators(const ModelData *m, double z[]) {
    for (int c = 0; c < NCH; c++) {
        int n = count(m, c), pos = axis(m, c) == 1;
        for (int k = 0; k < NBP; k++) z[c * NBP + k] = (pos && k < n) ? position_indicator(m, c, k, m->x) : 1.0;
    }
}

bool model_event_update(ModelData *m) {
    update_discrete(m);
    return false; /* no continuous states */
}

const char *model_validate(const ModelData *m, ValueReference vr, double value, char *msg, size_t n) {
    (void)value;
    if (vr != NUMBER_OF_VARIABLES) return NULL; /* single values: the framework's range checks */
    for (int c = 0; c < NCH; c++) {
        int nb = count(m, c);
        for (int k = 1; k < nb; k++) {
            if (bx(m, c, k) < bx(m, c, k - 1)) {
                snprintf(msg, n,
                         "channel %d: the axis breakpoints must not decrease, but ch%d_x%d = %g comes after "
                         "ch%d_x%d = %g (ch%d_n = %d)",
                         c + 1, c + 1, k + 1, bx(m, c, k), c + 1, k, bx(m, c, k - 1), c + 1, nb);
                return msg;
            }
        }
    }
    return NULL;
}

const char *model_check_state(const ModelData *m, const ModelData *initialized, char *msg, size_t n) {
    (void)initialized;
    /* the latched segment indexes the channel's breakpoints: -1 (before the first) to n - 1 */
    for (int c = 0; c < NCH; c++) {
        if (m->in.seg[c] < -1 || m->in.seg[c] >= count(m, c)) {
            snprintf(msg, n, "channel %d: latched breakpoint index %d is outside -1 to %d (ch%d_n = %d)", c + 1,
                     m->in.seg[c], count(m, c) - 1, c + 1, count(m, c));
            return msg;
        }
    }
    return NULL;
}
