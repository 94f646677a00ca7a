/* Driver: reference speed from the itinerary and the speed limits (variables.h;
 * docs/design.md, decision 29).
 *
 *   running:  v_cap = min(limit here,
 *                         sqrt(v_beyond^2 + 2 b d_k)   for each lower limit ahead, d_k away,
 *                         v_stop_curve(d))             d: distance to the stopping point
 *   dwelling: v_cap = 0
 *   v_ref = max(0, min(v_accel, v_cap)),
 *   dv_accel/dt = min(a_accel, (v_cap - v_accel)/tau_accel, LEAD_RATE*(|v| + v_lead - v_accel))
 *
 * The ramp stays within v_lead of the train: one held back (a field reversal before the
 * drive gives torque, a drive at its power limit) catches up at about a_accel + kp_v*v_lead
 * instead of at the SlipController's a_ref_max. The lead term binds only when the train
 * falls behind: following the ramp within v_lead - a_accel/LEAD_RATE (0.2 m/s by
 * default), the train is asked a_accel.
 *
 * The stop curve brakes at b down to v1 = b^2/(2 j), then eases the braking to 0 at the
 * constant jerk j over the last d1 = b^3/(6 j^2) (v = (j/2)(6 d/j)^(2/3)): the curve and
 * its slope dv/dd are continuous at d1, and the train arrives at v = 0 with zero
 * deceleration, at the stopping point, in finite time. Followed by the SlipController,
 * whose acceleration reference is the slope of v_ref plus kp_v*(v_ref - v), a train
 * that is slightly behind the curve is led on by it (v_ref > 0 while d > 0), one ahead
 * is braked harder: no creeping, because the curve reaches 0 in finite time instead of
 * approaching it exponentially. Arrival is declared when |v| <= v_stop within
 * stop_window of the stopping point (or past it); from then on v_ref = 0 and the
 * SlipController's standstill hold keeps the train there. */
#include "model.h"

/* 1/s: rate at which the acceleration ramp falls back to v_lead ahead of a train held
 * back; fast against the 1 Hz acceleration loop of the SlipController, so the ramp
 * waits for the train instead of running away from it. */
#define LEAD_RATE 10.0

#define NSTOP DRIVER_MAX_STOPS
#define NLIM DRIVER_MAX_LIMITS

/* Offsets of the per-stop and per-section fields, from the same repetition macro as the table. */
#define OFF_STOP_X(X_, k) offsetof(ModelData, stop##k##_x),
#define OFF_STOP_DWELL(X_, k) offsetof(ModelData, stop##k##_dwell),
#define OFF_STOP_DEP(X_, k) offsetof(ModelData, stop##k##_departure),
#define OFF_LIMIT_X(X_, k) offsetof(ModelData, limit##k##_x),
#define OFF_LIMIT_V(X_, k) offsetof(ModelData, limit##k##_v),
static const size_t STOP_X[NSTOP] = {DRIVER_FOR_32(OFF_STOP_X, _)};
static const size_t STOP_DWELL[NSTOP] = {DRIVER_FOR_32(OFF_STOP_DWELL, _)};
static const size_t STOP_DEP[NSTOP] = {DRIVER_FOR_32(OFF_STOP_DEP, _)};
static const size_t LIMIT_X[NLIM] = {DRIVER_FOR_32(OFF_LIMIT_X, _)};
static const size_t LIMIT_V[NLIM] = {DRIVER_FOR_32(OFF_LIMIT_V, _)};

/* Stop k and section k, 0-based. */
static double stop_x(const ModelData *m, int k) { return REAL_AT(m, STOP_X[k]); }
static double stop_dwell(const ModelData *m, int k) { return REAL_AT(m, STOP_DWELL[k]); }
static double stop_departure(const ModelData *m, int k) { return REAL_AT(m, STOP_DEP[k]); }
static double limit_x(const ModelData *m, int k) { return REAL_AT(m, LIMIT_X[k]); }
static double limit_v(const ModelData *m, int k) { return REAL_AT(m, LIMIT_V[k]); }

/* Times within this of the departure count as reaching it (the framework's time-event
 * tolerance is 1e-12 s; sums such as t + h land within a few ulps of it). */
static double time_tolerance(double t) { return 1e-12 * fmax(1.0, fabs(t)); }

/* Position along the line now: continuous through turnbacks. */
static double line_position(const ModelData *m) {
    return m->in.line_turn + m->travel_direction * (m->x - m->in.x_turn);
}

/* Section k (k >= 1) has been reached at line position s when this is positive; it is
 * also the section boundary's event indicator, so the limit in force and the crossing an
 * importer sees agree exactly, x_line on the boundary counting as reached. */
static double boundary_indicator(const ModelData *m, int k, double s) {
    const double xk = limit_x(m, k);
    return s - xk + 1e-12 * fmax(1.0, fabs(xk));
}

/* Index (0-based) of the speed-limit section holding position s. */
static int section_at(const ModelData *m, double s) {
    int k = 0;
    while (k + 1 < m->n_limits && boundary_indicator(m, k + 1, s) > 0) k++;
    return k;
}

/* Comfort stop curve: the highest speed from which the train stops in distance d
 * braking at b_brake and easing off at jerk_stop over the last d1 (file comment). */
static double stop_curve(const ModelData *m, double d) {
    const double b = m->b_brake, j = m->jerk_stop;
    const double v1 = b * b / (2.0 * j), d1 = b * b * b / (6.0 * j * j);
    double c;
    if (!(d > 0.0)) return 0.0;
    if (d >= d1) return sqrt(v1 * v1 + 2.0 * b * (d - d1));
    c = cbrt(6.0 * d / j);
    return 0.5 * j * c * c;
}

/* Distance from line position s to the stopping point of the stop served or next,
 * along the direction of travel. */
static double distance_to(const ModelData *m, double s) {
    return m->travel_direction * (stop_x(m, m->station - 1) - s);
}

/* The speed the route allows at line position s while running. */
static double running_cap(const ModelData *m, double s) {
    const int dir = m->travel_direction;
    double cap = limit_v(m, section_at(m, s));
    for (int k = 1; k < m->n_limits; k++) {
        /* boundary k: between section k-1 (below it) and section k (above it) */
        const double ahead = dir * (limit_x(m, k) - s);
        if (ahead > 0.0) {
            const double beyond = limit_v(m, dir > 0 ? k : k - 1);
            cap = fmin(cap, sqrt(beyond * beyond + 2.0 * m->b_brake * ahead));
        }
    }
    return fmin(cap, stop_curve(m, distance_to(m, s)));
}

/* Arrival indicator while running: <= 0 once the train is within stop_window of its
 * stopping point (or past it) and slower than v_stop; away from that point it is
 * nonzero (positive before the window or while moving, negative never while running). */
static double arrival_indicator(const ModelData *m) {
    return fmax(distance_to(m, line_position(m)) - m->stop_window, fabs(m->v) - m->v_stop);
}

static int is_last_stop(const ModelData *m) { return m->station >= m->n_stops; }

/* Stop k (0-based) turns the train back: the next stop lies behind it. */
static int is_turnback(const ModelData *m, int k) {
    return k + 1 < m->n_stops && m->travel_direction * (stop_x(m, k + 1) - stop_x(m, k)) < 0.0;
}

static void arrive(ModelData *m) {
    const int k = m->station - 1;
    double earliest = m->time + stop_dwell(m, k);
    if (is_turnback(m, k)) earliest = fmax(earliest, m->time + m->turnback_time);
    m->dwelling = 1;
    m->arrival_time = m->time;
    if (!is_last_stop(m)) m->departure_time = fmax(stop_departure(m, k), earliest);
}

static void depart(ModelData *m) {
    const int k = m->station - 1;
    const double s = line_position(m);
    m->in.error_held = -distance_to(m, s);
    m->delay = m->time - stop_departure(m, k);
    if (is_turnback(m, k)) {
        m->in.line_turn = s;
        m->in.x_turn = m->x;
        m->travel_direction = -m->travel_direction;
    }
    m->station = k + 2;
    m->dwelling = 0;
    m->departure_time = m->time;
}

/* Arrival and departure as the state and time now call for; both in one call when a
 * stop with no standing time left is reached (dwell 0, timetable passed). */
static void update_discrete(ModelData *m) {
    if (!m->dwelling && arrival_indicator(m) <= 0.0) arrive(m);
    if (m->dwelling && !is_last_stop(m) && m->time >= m->departure_time - time_tolerance(m->departure_time))
        depart(m);
    m->next_event_time = (m->dwelling && !is_last_stop(m)) ? m->departure_time : INFINITY;
}

void model_init(ModelData *m) {
    m->in.x_turn = 0.0;
    m->in.line_turn = m->x_line_start;
    m->in.error_held = 0.0;
    m->travel_direction = m->direction;
    m->station = 1;
    m->dwelling = 0;
    m->delay = 0.0;
    m->arrival_time = 0.0;
    m->departure_time = 0.0;
    update_discrete(m); /* a train that starts standing at its first stop dwells there */
}

void model_calculate(ModelData *m) {
    const double s = line_position(m);
    double cap;
    m->x_line = s;
    m->v_limit = limit_v(m, section_at(m, s));
    m->distance_to_stop = distance_to(m, s);
    if (m->dwelling) {
        cap = 0.0;
        m->stop_error = -m->distance_to_stop;
    } else {
        cap = running_cap(m, s);
        m->stop_error = m->in.error_held;
    }
    m->v_ref = fmax(0.0, fmin(m->v_accel, cap));
    m->der_v_accel = fmin(fmin(m->a_accel, (cap - m->v_accel) / m->tau_accel),
                          LEAD_RATE * (fabs(m->v) + m->v_lead - m->v_accel));
}

void model_event_indicators(const ModelData *m, double z[]) {
    const double s = line_position(m);
    z[0] = m->dwelling ? 1.0 : arrival_indicator(m);
    for (int k = 1; k < NLIM; k++) z[k] = k < m->n_limits ? boundary_indicator(m, k, s) : 1.0;
}

bool model_event_update(ModelData *m) {
    update_discrete(m);
    return false; /* no continuous state is reset */
}

/* The relations between route parameters, checked when initialization ends. */
static const char *check_route(const ModelData *m, char *msg, size_t n) {
    const double s0 = m->x_line_start + m->direction * m->x;
    if (m->direction == 0) {
        snprintf(msg, n, "direction must be +1 or -1, not 0");
        return msg;
    }
    for (int k = 1; k < m->n_limits; k++) {
        if (limit_x(m, k) < limit_x(m, k - 1)) {
            snprintf(msg, n, "speed limits: limit%d_x = %g m comes after limit%d_x = %g m; the sections must not go backwards (n_limits = %d)",
                     k + 1, limit_x(m, k), k, limit_x(m, k - 1), m->n_limits);
            return msg;
        }
    }
    if (m->direction * (stop_x(m, 0) - s0) < -m->stop_window) {
        snprintf(msg, n, "stop1_x = %g m lies behind the train's start x_line = %g m in direction %+d (more than stop_window = %g m)",
                 stop_x(m, 0), s0, m->direction, m->stop_window);
        return msg;
    }
    for (int k = 1; k < m->n_stops; k++) {
        if (!(fabs(stop_x(m, k) - stop_x(m, k - 1)) > m->stop_window)) {
            snprintf(msg, n, "stop%d_x = %g m is within stop_window = %g m of stop%d_x = %g m; consecutive stops must be further apart",
                     k + 1, stop_x(m, k), m->stop_window, k, stop_x(m, k - 1));
            return msg;
        }
        if (stop_departure(m, k) < stop_departure(m, k - 1)) {
            snprintf(msg, n, "stop%d_departure = %g s is before stop%d_departure = %g s; the timetable must not go backwards",
                     k + 1, stop_departure(m, k), k, stop_departure(m, k - 1));
            return msg;
        }
    }
    return NULL;
}

const char *model_validate(const ModelData *m, ValueReference vr, double value, char *msg, size_t n) {
    if (vr == VR_direction && value == 0.0) {
        snprintf(msg, n, "direction must be +1 or -1, not 0");
        return msg;
    }
    if (vr != NUMBER_OF_VARIABLES) return NULL; /* other single values: the framework's range checks */
    return check_route(m, msg, n);
}

const char *model_check_state(const ModelData *m, const ModelData *initialized, char *msg, size_t n) {
    (void)initialized;
    if (m->station < 1 || m->station > m->n_stops) {
        snprintf(msg, n, "station %d is outside the itinerary's stops 1 to %d", m->station, m->n_stops);
        return msg;
    }
    if (m->travel_direction != 1 && m->travel_direction != -1) {
        snprintf(msg, n, "travel_direction %d is neither +1 nor -1", m->travel_direction);
        return msg;
    }
    if (!isfinite(m->in.x_turn) || !isfinite(m->in.line_turn) || !isfinite(m->in.error_held)) {
        snprintf(msg, n, "turnback point x = %g m, x_line = %g m or held stopping error %g m is not finite",
                 m->in.x_turn, m->in.line_turn, m->in.error_held);
        return msg;
    }
    return NULL;
}
