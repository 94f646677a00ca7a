/* SignalSource: a generic, physics-free table source for scenario signals (speed
 * profile, gradient, curve radius, rail condition, line voltage), so that a system
 * exported as an SSP (orchestrator/ssp.py) carries its signals in a plain FMU that
 * any FMI master can run. Not one of the four contract FMUs of docs/design.md#interface-contract.
 *
 * SS_CHANNELS channels, each a table of up to SS_MAX_BREAKPOINTS breakpoints:
 *   chC_n              number of breakpoints used (1 .. SS_MAX_BREAKPOINTS)
 *   chC_axis           0: the table is over time [s]; 1: over the input x [m]
 *   chC_interpolation  0: linear, 1: step (previous value, zero-order hold)
 *   chC_xK, chC_yK     breakpoint K: axis value and value (K = 1 .. chC_n; the
 *                      axis values must not decrease)
 * Outputs yC (Real) and yC_int (the value rounded to an Integer, for Integer inputs
 * such as rail_condition). Outside the table the first/last value is held; at a
 * breakpoint the table takes the value that starts there (as the orchestrator's own
 * tables: a step at x_K applies from x_K on).
 *
 * Units: the values and axis breakpoints deliberately carry no unit (a generic table
 * takes the unit of the input it feeds; an SSP declares it on the connector), so a
 * unit-aware importer neither rejects nor silently converts a connection
 * (e.g. to a gradient in 'permille', a unit with factor 0.001).
 *
 * Model Exchange: step tables change only at events: time breakpoints are time
 * events (next_event_time), position breakpoints event indicators (x - chC_xK), and
 * the step value is latched between events, so ME and CS give the same values. */
#ifndef SIGNALSOURCE_VARIABLES_H
#define SIGNALSOURCE_VARIABLES_H

#define MODEL_DESCRIPTION "Generic signal source: 6 channels of tables (up to 32 breakpoints each) over time or over the input position x, linear or step interpolation, with a Real and a rounded Integer output per channel. Physics-free; carries a scenario's signals into an SSP."
#define MODEL_SOLVER_STEP 1.0 /* no continuous states: one sub-step per communication step */
#define MODEL_DEFAULT_STOP_TIME 10.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3

#define SS_CHANNELS 6
#define SS_MAX_BREAKPOINTS 32
/* one indicator x - chC_xK per channel and breakpoint (constant 1 where unused) */
#define MODEL_NUMBER_OF_EVENT_INDICATORS 192 /* SS_CHANNELS * SS_MAX_BREAKPOINTS */

#define INF INFINITY

/* Repetition macros: M(X, c) for each channel, M(X, c, k) for each breakpoint. */
#define SS_FOR_CHANNELS(M, X) M(X, 1) M(X, 2) M(X, 3) M(X, 4) M(X, 5) M(X, 6)
#define SS_FOR_BREAKPOINTS(M, X, c) \
    M(X, c, 1) M(X, c, 2) M(X, c, 3) M(X, c, 4) M(X, c, 5) M(X, c, 6) M(X, c, 7) M(X, c, 8) \
    M(X, c, 9) M(X, c, 10) M(X, c, 11) M(X, c, 12) M(X, c, 13) M(X, c, 14) M(X, c, 15) M(X, c, 16) \
    M(X, c, 17) M(X, c, 18) M(X, c, 19) M(X, c, 20) M(X, c, 21) M(X, c, 22) M(X, c, 23) M(X, c, 24) \
    M(X, c, 25) M(X, c, 26) M(X, c, 27) M(X, c, 28) M(X, c, 29) M(X, c, 30) M(X, c, 31) M(X, c, 32)

#define SS_OUTPUT_REAL(X, c) \
    X(T_REAL, y##c, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "", \
      "Channel " #c ": table value at the current time or position (no unit of its own: the unit of the input it feeds)")
#define SS_OUTPUT_INT(X, c) \
    X(T_INTEGER, y##c##_int, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, -2147483647, 2147483647, "", \
      "Channel " #c ": y" #c " rounded to the nearest integer (for Integer inputs such as rail_condition; use step interpolation)")

#define SS_BREAKPOINT(X, c, k) \
    X(T_REAL, ch##c##_x##k, C_PARAMETER, V_FIXED, I_EXACT, 0, -INF, INF, "", \
      "Channel " #c ", breakpoint " #k ": axis value (time in s when ch" #c "_axis = 0, position x in m when 1); used when " #k " <= ch" #c "_n; must not decrease") \
    X(T_REAL, ch##c##_y##k, C_PARAMETER, V_FIXED, I_EXACT, 0, -INF, INF, "", \
      "Channel " #c ", breakpoint " #k ": value at ch" #c "_x" #k)

#define SS_CHANNEL(X, c) \
    X(T_INTEGER, ch##c##_n, C_PARAMETER, V_FIXED, I_EXACT, 1, 1, SS_MAX_BREAKPOINTS, "", \
      "Channel " #c ": number of breakpoints used (1 to 32; 1 = a constant ch" #c "_y1)") \
    X(T_INTEGER, ch##c##_axis, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", \
      "Channel " #c ": table axis, 0 = time [s], 1 = the input x [m] (track data over the vehicle position)") \
    X(T_INTEGER, ch##c##_interpolation, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", \
      "Channel " #c ": 0 = linear between breakpoints, 1 = step (the value of the last breakpoint reached)") \
    SS_FOR_BREAKPOINTS(SS_BREAKPOINT, X, c)

/* X(type, name, causality, variability, initial, start, min, max, unit, description) */
#define MODEL_VARIABLES(X) \
    X(T_REAL, x, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "m", \
      "Position along the track (connect VehicleDynamics.x) for channels with axis 1") \
    SS_FOR_CHANNELS(SS_OUTPUT_REAL, X) \
    SS_FOR_CHANNELS(SS_OUTPUT_INT, X) \
    SS_FOR_CHANNELS(SS_CHANNEL, X)

#define MODEL_STATES(S)

typedef struct {
    int seg[SS_CHANNELS]; /* step tables: index of the breakpoint in force (-1: before the first), latched at events */
} ModelInternal;

#endif
