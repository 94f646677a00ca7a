/* Driver: the train driver of one train on a line (docs/design.md#interface-contract,
 * decision 29). It reads the train's distance run x, its speed v and the time, and
 * gives the SlipController its reference speed v_ref: accelerate at the comfort rate to
 * the speed limit, cruise, brake on the comfort curve to stop at each stop's stopping
 * point, hold 0 while dwelling, depart at the timetabled time (or as soon as possible
 * when late), turn back at a terminus. It outputs the position along the line x_line
 * (for the network) and what it is doing (stop served or next, dwelling, delay,
 * stopping error).
 *
 * Route parameters, all positions along the line [m]:
 *   stops (itinerary, in the order served, up to DRIVER_MAX_STOPS): stopK_x (stopping
 *     point), stopK_dwell (least standing time), stopK_departure (timetabled
 *     departure). The train turns back at a stop whose successor lies behind it.
 *   speed limits (up to DRIVER_MAX_LIMITS sections): limitK_x (where section K
 *     starts, non-decreasing), limitK_v; section 1 also holds before limit1_x.
 *   x_line_start, direction: x_line = x_line_start + direction*x until the first
 *     turnback; each turnback reverses the direction, x_line stays continuous.
 *
 * Events: arrival is a state event (indicator max(d - stop_window, v - v_stop), d the
 * distance to the stopping point), departure a time event, the limit boundaries state
 * events (x_line - limitK_x); the turnback happens at the departure. */
#ifndef DRIVER_VARIABLES_H
#define DRIVER_VARIABLES_H

#define MODEL_DESCRIPTION "Train driver on a line: reference speed for the SlipController from the itinerary (up to 32 stops with stopping points, dwell and timetabled departures, turnback at a terminus) and the speed limits by position (up to 32 sections): comfort acceleration, cruise at the limit, jerk-limited comfort braking curve to each stopping point, dwell, departure on time or as soon as possible when late. Outputs the position along the line, the stop served, the delay and the stopping error."
/* The only continuous state is the acceleration ramp v_accel, whose fastest pole is its
 * lead limit's -LEAD_RATE = -10 1/s (model.c): ode5 at 10 ms, |h*lambda| = 0.1, is
 * exact to 1e-6 per step. */
#define MODEL_SOLVER_STEP 1e-2
#define MODEL_SOLVER_STEP_REASON ". Default 10 ms: the fastest pole is the acceleration ramp's lead limit, -10 1/s (|h*lambda| = 0.1)"
#define MODEL_DEFAULT_STOP_TIME 60.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3

#define DRIVER_MAX_STOPS 32
#define DRIVER_MAX_LIMITS 32
/* z[0] arrival; z[k], k = 1 .. 31, the boundary at the start of limit section k + 1 */
#define MODEL_NUMBER_OF_EVENT_INDICATORS 32 /* 1 + DRIVER_MAX_LIMITS - 1 */

#define INF INFINITY

/* Repetition macros: M(X, k) for each stop / limit section. */
#define DRIVER_FOR_32(M, X) \
    M(X, 1) M(X, 2) M(X, 3) M(X, 4) M(X, 5) M(X, 6) M(X, 7) M(X, 8) M(X, 9) M(X, 10) M(X, 11) M(X, 12) \
    M(X, 13) M(X, 14) M(X, 15) M(X, 16) M(X, 17) M(X, 18) M(X, 19) M(X, 20) M(X, 21) M(X, 22) M(X, 23) \
    M(X, 24) M(X, 25) M(X, 26) M(X, 27) M(X, 28) M(X, 29) M(X, 30) M(X, 31) M(X, 32)

#define DRIVER_STOP(X, k) \
    X(T_REAL, stop##k##_x, C_PARAMETER, V_FIXED, I_EXACT, 0, -INF, INF, "m", \
      "Stop " #k " of the itinerary: stopping point along the line (the train's x_line there); used when " #k " <= n_stops") \
    X(T_REAL, stop##k##_dwell, C_PARAMETER, V_FIXED, I_EXACT, 20, 0, INF, "s", \
      "Stop " #k ": least standing time from arrival to departure (at a turnback stop at least turnback_time)") \
    X(T_REAL, stop##k##_departure, C_PARAMETER, V_FIXED, I_EXACT, 0, -INF, INF, "s", \
      "Stop " #k ": timetabled departure time; the train leaves then, or as soon as its dwell is over when it arrived late")

#define DRIVER_LIMIT(X, k) \
    X(T_REAL, limit##k##_x, C_PARAMETER, V_FIXED, I_EXACT, 0, -INF, INF, "m", \
      "Speed-limit section " #k ": position along the line where it starts (non-decreasing in k; section 1 also holds before it); used when " #k " <= n_limits") \
    X(T_REAL, limit##k##_v, C_PARAMETER, V_FIXED, I_EXACT, 20, 0.1, 200, "m/s", \
      "Speed-limit section " #k ": the speed limit from limit" #k "_x to the start of the next section, in both directions")

/* X(type, name, causality, variability, initial, start, min, max, unit, description) */
#define MODEL_VARIABLES(X) \
    /* ---- inputs ---- */ \
    X(T_REAL, x, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "m", "Distance run by the train (connect VehicleDynamics.x); grows in either direction of travel") \
    X(T_REAL, v, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "m/s", "Train speed (connect VehicleDynamics.v), for the arrival detection") \
    /* ---- route ---- */ \
    X(T_INTEGER, n_stops, C_PARAMETER, V_FIXED, I_EXACT, 1, 1, DRIVER_MAX_STOPS, "", "Number of stops in the itinerary (1 to 32)") \
    X(T_INTEGER, n_limits, C_PARAMETER, V_FIXED, I_EXACT, 1, 1, DRIVER_MAX_LIMITS, "", "Number of speed-limit sections (1 to 32; 1 = one limit everywhere, limit1_v)") \
    X(T_REAL, x_line_start, C_PARAMETER, V_FIXED, I_EXACT, 0, -INF, INF, "m", "Position along the line at x = 0: x_line = x_line_start + direction*x until the first turnback") \
    X(T_INTEGER, direction, C_PARAMETER, V_FIXED, I_EXACT, 1, -1, 1, "", "Direction of travel at the start along the line: +1 towards increasing x_line, -1 towards decreasing (0 is refused)") \
    X(T_REAL, turnback_time, C_PARAMETER, V_FIXED, I_EXACT, 120, 0, INF, "s", "Least time from arrival at a turnback stop (one whose next stop lies behind) to the departure the other way (the driver changes cabs)") \
    /* ---- driving (docs/design.md, decision 29) ---- */ \
    X(T_REAL, a_accel, C_PARAMETER, V_FIXED, I_EXACT, 1.0, 0.01, 5, "m/s2", "Comfort acceleration: the rate at which v_ref rises (light rail service value, docs/design.md, decision 29)") \
    X(T_REAL, b_brake, C_PARAMETER, V_FIXED, I_EXACT, 0.8, 0.01, 5, "m/s2", "Comfort service braking: the deceleration of the braking curves to stops and to lower speed limits (docs/design.md, decision 29)") \
    X(T_REAL, jerk_stop, C_PARAMETER, V_FIXED, I_EXACT, 0.5, 0.01, 10, "m/s3", "Jerk of the final part of a stop: the braking eases from b_brake to 0 at this rate, so the train halts without the stopping jolt (constant-jerk curve v = (jerk_stop/2)*(6*d/jerk_stop)^(2/3))") \
    X(T_REAL, tau_accel, C_PARAMETER, V_FIXED, I_EXACT, 1.0, 0.01, INF, "s", "Time constant with which the acceleration ramp v_accel settles on a speed limit it approaches from below (eases the end of an acceleration)") \
    X(T_REAL, v_lead, C_PARAMETER, V_FIXED, I_EXACT, 0.3, 0.01, INF, "m/s", "Largest lead of the acceleration ramp over the train's speed: a train held back (a field reversal before it can move, a weak drive) is asked at most kp_v*v_lead more than a_accel when it catches up, instead of being driven at the SlipController's a_ref_max") \
    X(T_REAL, v_stop, C_PARAMETER, V_FIXED, I_EXACT, 0.1, 1e-4, INF, "m/s", "Arrival: the train counts as stopped when |v| falls to v_stop within the stop window (SlipController's standstill hold engages at v_hold = 0.1 m/s)") \
    X(T_REAL, stop_window, C_PARAMETER, V_FIXED, I_EXACT, 0.5, 1e-3, INF, "m", "Arrival: the train counts as stopped only when it is less than stop_window before the stopping point (or past it); stopped further before, it is led on to the stopping point") \
    DRIVER_FOR_32(DRIVER_STOP, X) \
    DRIVER_FOR_32(DRIVER_LIMIT, X) \
    /* ---- state ---- */ \
    X(T_REAL, v_accel, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "m/s", "Acceleration ramp (state): rises at a_accel towards the speed the route allows now, settling on it with tau_accel, and no more than v_lead ahead of the train; v_ref is the lower of it and the allowed speed") \
    /* ---- outputs ---- */ \
    X(T_REAL, v_ref, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "m/s", "Reference speed for the SlipController (connect controller.v_ref): 0 while dwelling") \
    X(T_REAL, x_line, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m", "Position of the train along the line (for the network): x_line_start + direction*x, continuous through turnbacks") \
    X(T_REAL, v_limit, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "m/s", "Speed limit of the section the train is in") \
    X(T_REAL, distance_to_stop, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m", "Distance from the train to the stopping point of the stop served or next, along the direction of travel (negative past it)") \
    X(T_REAL, stop_error, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m", "Stopping error at the last stop: the train's position past its stopping point (negative = short of it), followed while it stands there and held after the departure; 0 before the first stop") \
    X(T_INTEGER, station, C_OUTPUT, V_DISCRETE, I_CALCULATED, 1, 1, DRIVER_MAX_STOPS, "", "Stop of the itinerary (1-based) being served while dwelling, or the next one while running") \
    X(T_BOOLEAN, dwelling, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, 0, 1, "", "The train stands at a stop (from the arrival to the departure; after the last stop for good)") \
    X(T_INTEGER, travel_direction, C_OUTPUT, V_DISCRETE, I_CALCULATED, 1, -1, 1, "", "Direction of travel along the line now: +1 increasing x_line, -1 decreasing (reversed at each turnback)") \
    X(T_REAL, delay, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, -INF, INF, "s", "Delay at the last departure: departure time minus timetabled departure (0 on time; 0 before the first departure)") \
    X(T_REAL, arrival_time, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, -INF, INF, "s", "Time of the last arrival at a stop (0 before the first)") \
    X(T_REAL, departure_time, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, -INF, INF, "s", "While dwelling, the time the train will leave, max(timetabled departure, arrival + dwell, and + turnback_time at a turnback stop); running, the time it left the last stop; at the last stop of the itinerary (no departure) the time of the previous departure") \
    /* ---- derivative ---- */ \
    X(T_REAL, der_v_accel, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Derivative of v_accel")

#define MODEL_OUTPUT_DEPENDENCIES(D) \
    D(v_accel) D(v_ref, VR_x) D(x_line, VR_x) D(v_limit, VR_x) D(distance_to_stop, VR_x) D(stop_error, VR_x)

#define MODEL_STATES(S) S(v_accel, der_v_accel)

typedef struct {
    double x_turn;      /* distance run x at the last turnback (0 before) */
    double line_turn;   /* x_line there (x_line_start before) */
    double error_held;  /* stopping error at the last departure */
} ModelInternal;

#endif
