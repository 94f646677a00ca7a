/* SlipController: the driver/traction loop with brake blending (paper section 1 and
 * end of section 2.2) and the modified super-twisting slip controller (section 2.3,
 * Eq 19 to 21, Table 1). docs/design.md#interface-contract and decisions 4, 14, 15. */
#ifndef SLIPCONTROLLER_VARIABLES_H
#define SLIPCONTROLLER_VARIABLES_H

#include "burckhardt.h"
#include "vehicle.h"

#define MODEL_DESCRIPTION "Traction controller of a light-rail vehicle (Uyulan et al. 2017): control_mode 0 = speed-profile tracking (acceleration reference, filtered measured acceleration, PI to torque, blending with the mechanical brake at the electric limit, standstill hold); control_mode 1 = modified super-twisting slip control to the optimal slip of the Burckhardt curve (Eq 19 to 21)."
/* Internal ode5 step. The model's own dynamics are linear filters and integrators: the
 * fastest pole is the measured-acceleration filter, -1/tau_meas = -20 1/s, and the
 * anti-windup tracking, -k_aw = -10 1/s; ode5 is stable for h < 3.3/20 s and its
 * error is (h/tau)^6 per step: 1 ms is exact to 1e-10. The super-twisting law has no
 * dynamics of its own (its integral depends on the inputs only, which are constant
 * over a communication step), so the slip loop's stability is set by the master's
 * communication step, not by this one. */
#define MODEL_SOLVER_STEP 1e-3
#define MODEL_SOLVER_STEP_REASON ". Default 1 ms: the fastest pole is the measured-acceleration filter, -1/tau_meas = -20 1/s (|h*lambda| = 0.02)"
#define MODEL_DEFAULT_STOP_TIME 10.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3
#define MODEL_NUMBER_OF_EVENT_INDICATORS 3

#define INF INFINITY
#define NO_LIMIT 1e12
/* X(type, name, causality, variability, initial, start, min, max, unit, description) */
#define MODEL_VARIABLES(X) \
    /* ---- inputs ---- */ \
    X(T_REAL, v_ref, C_INPUT, V_CONTINUOUS, I_NONE, 0, -200, 200, "m/s", "Reference speed from the scenario's speed profile (control_mode 0), within +-200 m/s like VehicleDynamics.v_start") \
    X(T_REAL, v, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "m/s", "Vehicle speed V") \
    X(T_REAL, omega_w, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "rad/s", "Angular speed of the (equivalent) motored wheelset") \
    X(T_INTEGER, rail_condition, C_INPUT, V_DISCRETE, I_NONE, 0, 0, 2, "", "Wheel-rail contact condition selecting the Burckhardt parameters for lambda_opt (Table 1): 0 dry, 1 wet, 2 low adhesion") \
    X(T_REAL, torque_max, C_INPUT, V_CONTINUOUS, I_NONE, NO_LIMIT, 0, INF, "N.m", "Torque one motor group can give now, in traction and in electric braking (MotorGroup.torque_max); the start value 1e12 means no limit (unconnected)") \
    X(T_REAL, torque_achieved, C_INPUT, V_CONTINUOUS, I_NONE, NO_LIMIT, -INF, INF, "N.m", "Electromagnetic torque one motor group gives now (MotorGroup.torque; negative = electric braking), for blending on the achieved electric effort (control_mode 0 and 2): the mechanical brake gives the braking demand the motors do not give now (inside the torque deadband, during a field reversal), docs/design.md, decision 26; the start value 1e12 means unconnected: the electric torque is taken to equal torque_ref") \
    /* ---- options ---- */ \
    X(T_INTEGER, control_mode, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 2, "", "0 = speed-profile tracking with brake blending (scenario 1); 1 = pure slip control, Eq 19 torque applied directly (scenario 2, decision 15); 2 = profile tracking whose traction torque is reduced by the Eq 19 torque once the slip passes lambda* (slip protection, not in the paper)") \
    X(T_INTEGER, adhesion_variant, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", "Burckhardt curve for lambda_opt (decision 4), as VehicleDynamics.adhesion_variant: 0 = Table 1 literal (lambda* about 1.18); 1 = per-unit, alpha2 and alpha3 times 100 (lambda* about 0.012)") \
    /* ---- adhesion (Eq 12, Eq 20, Table 1) ---- */ \
    X(T_REAL, a1_dry, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A1_DRY, 0, INF, "1", "Burckhardt alpha1, dry rail (Table 1)") \
    X(T_REAL, a2_dry, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A2_DRY, 1e-9, INF, "1", "Burckhardt alpha2, dry rail (Table 1)") \
    X(T_REAL, a3_dry, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A3_DRY, 1e-12, INF, "1", "Burckhardt alpha3, dry rail (Table 1)") \
    X(T_REAL, a1_wet, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A1_WET, 0, INF, "1", "Burckhardt alpha1, wet rail (Table 1)") \
    X(T_REAL, a2_wet, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A2_WET, 1e-9, INF, "1", "Burckhardt alpha2, wet rail (Table 1)") \
    X(T_REAL, a3_wet, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A3_WET, 1e-12, INF, "1", "Burckhardt alpha3, wet rail (Table 1)") \
    X(T_REAL, a1_low, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A1_LOW, 0, INF, "1", "Burckhardt alpha1, low-adhesion rail (Table 1)") \
    X(T_REAL, a2_low, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A2_LOW, 1e-9, INF, "1", "Burckhardt alpha2, low-adhesion rail (Table 1)") \
    X(T_REAL, a3_low, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A3_LOW, 1e-12, INF, "1", "Burckhardt alpha3, low-adhesion rail (Table 1)") \
    /* ---- vehicle (Table 1, via vehicle.h) ---- */ \
    X(T_REAL, Jeqv, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_JEQV_TABLE1, 1e-9, INF, "kg.m2", "Equivalent inertia at the motor shaft, Jm + Jg + (Jw + Jbr + Jx)/ng^2 (after Eq 10, Table 1); scales the Eq 19 torque") \
    X(T_REAL, r0, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_R0, 1e-3, INF, "m", "Nominal wheel rolling radius (Table 1); enters Eq 21 and the wheel-speed-based linear speed r0*omega_w") \
    X(T_REAL, ng, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_NG, 1e-3, INF, "1", "Gear reduction ratio (Table 1); converts the acceleration loop's force to motor torque") \
    X(T_REAL, m_stc, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_M_STC_TABLE1, 1, INF, "kg", "Total static mass (Eq 4, Table 1); with Jeqv it gives the loop mass m_stc + Jeqv*ng^2/r0^2 of the acceleration loop") \
    X(T_REAL, v_slip_min, C_PARAMETER, V_FIXED, I_EXACT, 0.1, 1e-6, INF, "m/s", "Regularisation of the slip output's denominator, max(|V|, v_slip_min) (decision 3)") \
    /* ---- slip control, Eq 19 (control_mode 1) ---- */ \
    X(T_REAL, gamma1, C_PARAMETER, V_FIXED, I_EXACT, 400, 0, INF, "1", "Super-twisting proportional gain gamma1 > 0 (Eq 19, Table 1; SI numbers: e in rad/s, Te in N.m)") \
    X(T_REAL, gamma2, C_PARAMETER, V_FIXED, I_EXACT, 80, 0, INF, "1", "Super-twisting integral gain gamma2 > 0 (Eq 19, Table 1; SI numbers)") \
    X(T_REAL, alpha, C_PARAMETER, V_FIXED, I_EXACT, 0.6, 0.5, 1, "1", "Exponent of the proportional term, 0.5 <= alpha < 1 (Eq 19, Table 1)") \
    X(T_REAL, beta, C_PARAMETER, V_FIXED, I_EXACT, 0.2, 0, 1, "1", "Exponent of the integral term; Eq 19 requires 1 - 2*alpha + beta = 0 (checked when initialization ends) (Table 1)") \
    X(T_REAL, slip_torque_limit, C_PARAMETER, V_FIXED, I_EXACT, NO_LIMIT, 0, INF, "N.m", "Optional limit of the per-group torque in control_mode 1, with conditional-integration anti-windup; 1e12 = unsaturated, as the paper (decision 15). slip_limit_to_torque_max and power_max limit it too") \
    X(T_BOOLEAN, slip_limit_to_torque_max, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", "control_mode 1: false (default, decision 15) ignores the torque_max input; true limits the Eq 19 torque per group to torque_max, what the MotorGroup can give now (realistic2, docs/design.md, decision 25)") \
    X(T_REAL, power_max, C_PARAMETER, V_FIXED, I_EXACT, NO_LIMIT, 0, INF, "W", "Rated power of one motor group in control_mode 1: the Eq 19 torque is limited to power_max/omega_m per group (omega_m = ng*omega_w, floor 1 rad/s), with the same anti-windup; 1e12 = no limit (paper2). realistic2: 150 kW, two 75 kW motors (docs/design.md, decision 25)") \
    /* ---- profile tracking (control_mode 0), gains of decision 14 ---- */ \
    X(T_REAL, kp_v, C_PARAMETER, V_FIXED, I_EXACT, 1.0, 0, INF, "1/s", "Speed-error gain of the acceleration reference, a_ref = slope + kp_v*(v_ref - v): speed loop crossover 1 rad/s (0.16 Hz), six times inside the 1 Hz acceleration loop") \
    X(T_REAL, tau_ref, C_PARAMETER, V_FIXED, I_EXACT, 0.2, 1e-4, INF, "s", "Time constant of the filter whose output derivative is the speed profile's slope, (v_ref - v_ref_filtered)/tau_ref") \
    X(T_REAL, tau_aref, C_PARAMETER, V_FIXED, I_EXACT, 0.2, 1e-4, INF, "s", "Time constant of the low-pass filter on the acceleration reference (comfort: a 0.5 m/s2 step in the profile's slope gives a jerk below 1.5 m/s3)") \
    X(T_REAL, a_ref_max, C_PARAMETER, V_FIXED, I_EXACT, 1.5, 0, INF, "m/s2", "Upper limit of the acceleration reference") \
    X(T_REAL, a_ref_min, C_PARAMETER, V_FIXED, I_EXACT, -1.5, -INF, 0, "m/s2", "Lower limit of the acceleration reference (strongest service braking)") \
    X(T_REAL, tau_meas, C_PARAMETER, V_FIXED, I_EXACT, 0.05, 1e-4, INF, "s", "Time constant of each of the two low-pass filters on the wheel-speed-based linear speed r0*omega_w; a_meas is the derivative of the filtered speed (paper section 1); 35 degrees of lag at 1 Hz") \
    X(T_REAL, kp_a, C_PARAMETER, V_TUNABLE, I_EXACT, 0.3, 0, INF, "1", "Proportional gain of the acceleration PI, relative to the loop mass: kp_a*m_loop*r0/(2*ng) N.m per m/s2 of error per group; tunable (a gain may change during the run, e.g. in a fork from a snapshot)") \
    X(T_REAL, ki_a, C_PARAMETER, V_TUNABLE, I_EXACT, 6.28, 0, INF, "1/s", "Integral gain of the acceleration PI, relative to the loop mass; with the static plant a = 2*ng*torque/(r0*m_loop) it is the crossover, 6.28 1/s = 1 Hz (decision 14; phase margin about 70 degrees with tau_meas)") \
    X(T_REAL, ff_gain, C_PARAMETER, V_TUNABLE, I_EXACT, 1.0, 0, INF, "1", "Weight of the mass feedforward m_loop*a_ref*r0/(2*ng) in the torque demand (0 = PI only)") \
    X(T_REAL, k_aw, C_PARAMETER, V_FIXED, I_EXACT, 10.0, 0, INF, "1/s", "Back-calculation anti-windup rate of the acceleration PI (tracking time 0.1 s); also the rate at which an idle integrator is bled to zero") \
    X(T_REAL, f_brake_max, C_PARAMETER, V_FIXED, I_EXACT, 1.2e5, 0, INF, "N", "Largest mechanical brake force the blending may demand (about 1.8 m/s2 on the Table 1 vehicle)") \
    X(T_REAL, f_hold, C_PARAMETER, V_FIXED, I_EXACT, 3.0e4, 0, INF, "N", "Mechanical brake force that holds the vehicle at standstill (holds it on 40 per mille with the Table 1 mass)") \
    X(T_REAL, v_hold, C_PARAMETER, V_FIXED, I_EXACT, 0.1, 0, INF, "m/s", "Standstill hold engages when |v| <= v_hold while v_ref <= v_release/2") \
    X(T_REAL, v_release, C_PARAMETER, V_FIXED, I_EXACT, 0.01, 0, INF, "m/s", "Standstill hold releases when v_ref rises to v_release; it engages below v_release/2 (hysteresis)") \
    /* ---- states ---- */ \
    X(T_REAL, int_accel, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "N.m", "Integral part of the acceleration PI, per-group torque equivalent of electric plus mechanical braking effort (state)") \
    X(T_REAL, int_st, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "N.m", "Integral term of Eq 19, -Jeqv*gamma2*integral(|e|^beta*sign(e)), total torque of both groups (state); in control_mode 2 the torque reduction of the slip protection, kept <= 0") \
    X(T_REAL, x_vref, C_LOCAL, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "m/s", "Filtered reference speed minus v_ref at initialization (state of the slope filter)") \
    X(T_REAL, x_aref, C_LOCAL, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "m/s2", "Filtered acceleration reference (state; a_ref = x_aref; start 0 = no acceleration demanded)") \
    X(T_REAL, x_vw1, C_LOCAL, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "m/s", "Wheel-speed-based linear speed after the first low-pass filter, minus r0*omega_w at initialization (state)") \
    X(T_REAL, x_vw2, C_LOCAL, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "m/s", "Wheel-speed-based linear speed after the second low-pass filter, minus r0*omega_w at initialization (state)") \
    /* ---- outputs ---- */ \
    X(T_REAL, torque_ref, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N.m", "Torque reference of each motor group (the same for both; negative = electric braking); the wheelset torque is 2*torque_ref") \
    X(T_REAL, f_brake_ref, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "N", "Mechanical brake force reference (>= 0): the braking demand the motors do not give now (beyond torque_max, inside the drive's torque deadband, during a field reversal; blending on torque_achieved), at most f_brake_max, or the standstill hold") \
    X(T_REAL, a_ref, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Acceleration reference: filtered slope of v_ref plus kp_v*(v_ref - v), limited to a_ref_min..a_ref_max and low-pass filtered (tau_aref)") \
    X(T_REAL, a_meas, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Measured acceleration: derivative of r0*omega_w after two low-pass filters (tau_meas)") \
    X(T_REAL, lambda_opt, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Optimal slip lambda* of the current rail condition and adhesion variant (Eq 20; 0 if the curve has no interior maximum)") \
    X(T_REAL, slip_error, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "rad/s", "Slip error of Eq 21, e = omega_w - (1 + lambda*)*V/r0 (positive = wheel faster than at the optimum)") \
    X(T_REAL, omega_w_opt, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "rad/s", "Wheel speed at the optimal slip, (1 + lambda*)*V/r0 (Eq 21)") \
    X(T_REAL, mu_opt, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Peak adhesion coefficient mu* = mu(lambda*) of the current rail condition (Eq 12)") \
    X(T_REAL, slip, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Slip ratio of Eq 5 from the inputs, (r0*omega_w - V)/max(|V|, v_slip_min)") \
    X(T_REAL, v_wheel, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s", "Wheel-speed-based linear speed r0*omega_w") \
    X(T_REAL, torque_demand, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N.m", "Unlimited per-group torque demand of the active controller (mode 0: electric plus mechanical braking effort as torque; mode 1: Eq 19 torque / 2)") \
    X(T_REAL, torque_wheelset, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N.m", "Total motor torque asked of both groups, 2*torque_ref (Te of Eq 10 and Eq 19)") \
    X(T_BOOLEAN, blending, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, 0, 1, "", "Brake blending active: the braking demand exceeds torque_max, the electric torque is held at -torque_max and the mechanical brake gives the rest") \
    X(T_BOOLEAN, holding, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, 0, 1, "", "Standstill hold active: torque 0, mechanical brake f_hold") \
    /* ---- derivatives ---- */ \
    X(T_REAL, der_int_accel, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N.m/s", "Derivative of int_accel") \
    X(T_REAL, der_int_st, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N.m/s", "Derivative of int_st") \
    X(T_REAL, der_x_vref, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Derivative of x_vref (the filtered slope of v_ref)") \
    X(T_REAL, der_x_aref, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s3", "Derivative of x_aref (jerk of the reference)") \
    X(T_REAL, der_x_vw1, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Derivative of x_vw1") \
    X(T_REAL, der_x_vw2, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Derivative of x_vw2 (= a_meas)")

#define MODEL_STATES(S) \
    S(int_accel, der_int_accel) \
    S(int_st, der_int_st) \
    S(x_vref, der_x_vref) \
    S(x_aref, der_x_aref) \
    S(x_vw1, der_x_vw1) \
    S(x_vw2, der_x_vw2)

typedef struct {
    double v_ref0;   /* v_ref at initialization: offset of the slope filter state */
    double v_wheel0; /* r0*omega_w at initialization: offset of the measurement filters */
} ModelInternal;

#endif
