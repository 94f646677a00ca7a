/* VehicleDynamics: longitudinal vehicle and equivalent wheelset with wheel-rail
 * adhesion. Paper section 2.1, Eq 1 to 12, Table 1; docs/design.md#interface-contract and
 * decisions 1 to 7. */
#ifndef VEHICLEDYNAMICS_VARIABLES_H
#define VEHICLEDYNAMICS_VARIABLES_H

#include "burckhardt.h"
#include "vehicle.h"

#define MODEL_DESCRIPTION "Light-rail vehicle longitudinal dynamics (Uyulan et al. 2017, section 2.1): vehicle mass and equivalent motored wheelset as two degrees of freedom coupled by Burckhardt wheel-rail adhesion (Eq 10 to 12), rolling, aerodynamic, gradient and Roeckl curve resistance (Eq 6 to 9), masses and inertias of Eq 3/4; rigid no-slip option (Eq 1)."
/* Internal ode5 step. The stiffest mode is the wheel creep: tau = Vd/((dmu/dlambda)*N*
 * (r0^2/(Jeqv*ng^2) + 1/m_stc)) with Vd = max(|V|, v_slip_min); with Table 1 and the
 * literal dry curve tau = 8.7 ms * Vd[m/s], 0.87 ms at standstill (0.15 ms with the
 * literal Eq 11 load). ode5 is stable for h < 3.3*tau: 0.25 ms covers both literal
 * load options at any speed. The per-unit adhesion (tau = 87 us * Vd) needs Vd >= 1 m/s
 * at this step (raise v_slip_min) or a smaller solver_step. */
#define MODEL_SOLVER_STEP 2.5e-4
#define MODEL_SOLVER_STEP_REASON ". Default 0.25 ms from the stiffest eigenvalue, the wheel creep -1/tau_creep: tau = 0.87 ms at standstill with the literal dry curve (0.15 ms with the literal Eq 11 load); ode5 is stable for h < 3.3*tau. The per-unit adhesion (tau = 87 us at v_slip_min = 1 m/s) is at that limit"
#define MODEL_DEFAULT_STOP_TIME 10.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3
#define MODEL_NUMBER_OF_EVENT_INDICATORS 0

#define INF INFINITY
/* Physical bounds of the initial conditions (docs/design.md, decision 27): finite, so a
 * start value such as 1e308 is refused by its declared range instead of overflowing
 * in the first steps. */
#define VEHICLE_SPEED_BOUND 200.0 /* m/s */
#define WHEEL_SPEED_BOUND 1000.0  /* rad/s */
/* X(type, name, causality, variability, initial, start, min, max, unit, description) */
#define MODEL_VARIABLES(X) \
    /* ---- inputs ---- */ \
    X(T_REAL, torque_1, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "N.m", "Motor-shaft torque of motor group 1 (negative = electric braking)") \
    X(T_REAL, torque_2, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "N.m", "Motor-shaft torque of motor group 2; Te = torque_1 + torque_2 drives the equivalent wheelset (Eq 10)") \
    X(T_REAL, f_brake, C_INPUT, V_CONTINUOUS, I_NONE, 0, 0, INF, "N", "Mechanical (disc) brake force, a magnitude; it opposes the motion and cannot push a stopped vehicle") \
    X(T_REAL, gradient, C_INPUT, V_CONTINUOUS, I_NONE, 0, -1000, 1000, "permille", "Track gradient, uphill positive (2 = 2 per mille)") \
    X(T_REAL, curve_radius, C_INPUT, V_CONTINUOUS, I_NONE, 0, 0, INF, "m", "Track curve radius; 0 = straight track, otherwise it must exceed Cr2 of Eq 9 (30 m below 350 m, 55 m above)") \
    X(T_INTEGER, rail_condition, C_INPUT, V_DISCRETE, I_NONE, 0, 0, 2, "", "Wheel-rail contact condition selecting the Burckhardt parameters (Table 1): 0 dry, 1 wet, 2 low adhesion") \
    /* ---- Table 1 mechanical parameters ---- */ \
    X(T_INTEGER, n, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_N, 1, 100, "", "Number of wheelsets per bogie (Table 1)") \
    X(T_INTEGER, m, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_M, 1, 100, "", "Number of bogies (Table 1)") \
    X(T_INTEGER, l, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_L, 1, 100, "", "Number of traction sets (motors, motored wheelsets), at most n*m (Table 1)") \
    X(T_REAL, eta, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_ETA, 1e-3, 1, "1", "Gear efficiency (Table 1); used in the rigid option only, in Eq 14 (f_traction, with the gear losses) and Eq 3 (m_dyn); the two-DOF dynamics follow Eq 10 as printed, without it (docs/design.md, decision 24)") \
    X(T_REAL, ng, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_NG, 1e-3, INF, "1", "Gear reduction ratio, omega_m = ng*omega_w (Table 1)") \
    X(T_REAL, g, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_G, 0, INF, "m/s2", "Gravitational acceleration (Table 1)") \
    X(T_REAL, mr, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MR, 0, INF, "kg", "Traction motor mass, also the rotor mass of Jm (Table 1; 'mmotor' of Eq 4)") \
    X(T_REAL, mw, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MW, 0, INF, "kg", "Wheel mass (Table 1)") \
    X(T_REAL, mx, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MX, 0, INF, "kg", "Axle mass (Table 1)") \
    X(T_REAL, mvb, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MVB, 1, INF, "kg", "Vehicle body mass (Table 1)") \
    X(T_REAL, mb1, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MB1, 0, INF, "kg", "Mass of bogie 1 (Table 1)") \
    X(T_REAL, mb2, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MB2, 0, INF, "kg", "Mass of bogie 2 (Table 1)") \
    X(T_REAL, mb3, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MB3, 0, INF, "kg", "Mass of bogie 3 (Table 1)") \
    X(T_REAL, mpass, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MPASS, 0, INF, "kg", "Passenger mass (Table 1)") \
    X(T_REAL, mbr, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MBR, 0, INF, "kg", "Brake system mass per wheelset (Table 1)") \
    X(T_REAL, mg, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_MG, 0, INF, "kg", "Gearbox mass per traction set (Table 1)") \
    X(T_REAL, Av, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_AV, 0, INF, "m2", "Frontal area (Table 1); enters only through k2 = rho*Cd*Av/2 (Eq 7), informative") \
    X(T_REAL, rr, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_RR, 0, INF, "m", "Rotor shaft radius, Jm = mr*rr^2*l/2 (Table 1, text after Eq 3)") \
    X(T_REAL, r0, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_R0, 1e-3, INF, "m", "Nominal wheel rolling radius (Table 1)") \
    X(T_REAL, Jw, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_JW, 0, INF, "kg.m2", "Total wheel inertia (Table 1 as printed; mw*r0^2*n*m gives 148.43)") \
    X(T_REAL, Jg, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_JG, 0, INF, "kg.m2", "Gear inertia (Table 1)") \
    X(T_REAL, Jbr, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_JBR, 0, INF, "kg.m2", "Brake system inertia (Table 1)") \
    X(T_REAL, Jx, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_JX, 0, INF, "kg.m2", "Axle inertia (Table 1)") \
    X(T_REAL, k0, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_K0, 0, INF, "N", "Rolling resistance, constant part (Eq 6, Table 1)") \
    X(T_REAL, k1, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_K1, 0, INF, "N.s/m", "Rolling resistance, speed-proportional part (Eq 6, Table 1)") \
    X(T_REAL, k2, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_K2, 0, INF, "N.s2/m2", "Aerodynamic drag coefficient, F_aero = k2*V^2 (Eq 7, Table 1)") \
    X(T_REAL, Bm, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_BM, 0, INF, "N.m.s/rad", "Viscous friction torque coefficient of the drive, Bm*omega_w at the motor shaft (Eq 10, Table 1)") \
    /* ---- adhesion (Eq 12, Table 1) ---- */ \
    X(T_REAL, a1_dry, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A1_DRY, 0, INF, "1", "Burckhardt alpha1, dry rail (Table 1)") \
    X(T_REAL, a2_dry, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A2_DRY, 1e-9, INF, "1", "Burckhardt alpha2, dry rail (Table 1)") \
    X(T_REAL, a3_dry, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A3_DRY, 0, INF, "1", "Burckhardt alpha3, dry rail (Table 1)") \
    X(T_REAL, a1_wet, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A1_WET, 0, INF, "1", "Burckhardt alpha1, wet rail (Table 1)") \
    X(T_REAL, a2_wet, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A2_WET, 1e-9, INF, "1", "Burckhardt alpha2, wet rail (Table 1)") \
    X(T_REAL, a3_wet, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A3_WET, 0, INF, "1", "Burckhardt alpha3, wet rail (Table 1)") \
    X(T_REAL, a1_low, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A1_LOW, 0, INF, "1", "Burckhardt alpha1, low-adhesion rail (Table 1)") \
    X(T_REAL, a2_low, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A2_LOW, 1e-9, INF, "1", "Burckhardt alpha2, low-adhesion rail (Table 1)") \
    X(T_REAL, a3_low, C_PARAMETER, V_FIXED, I_EXACT, BURCKHARDT_A3_LOW, 0, INF, "1", "Burckhardt alpha3, low-adhesion rail (Table 1)") \
    /* ---- curve resistance (Eq 9, Roeckl) ---- */ \
    X(T_REAL, curve_radius_switch, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_CURVE_R_SWITCH, 0, INF, "m", "Radius from which the large-radius Roeckl set (Cr1_large, Cr2_large) applies (Eq 9)") \
    X(T_REAL, Cr1_large, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_CR1_LARGE, 0, INF, "m", "Roeckl Cr1 for R >= curve_radius_switch (Eq 9); F_curve = Cr1/(R - Cr2) N per kN of weight") \
    X(T_REAL, Cr2_large, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_CR2_LARGE, 0, INF, "m", "Roeckl Cr2 for R >= curve_radius_switch (Eq 9)") \
    X(T_REAL, Cr1_small, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_CR1_SMALL, 0, INF, "m", "Roeckl Cr1 for R < curve_radius_switch (Eq 9)") \
    X(T_REAL, Cr2_small, C_PARAMETER, V_FIXED, I_EXACT, VEHICLE_CR2_SMALL, 0, INF, "m", "Roeckl Cr2 for R < curve_radius_switch (Eq 9)") \
    /* ---- model options (docs/design.md, decisions 1 to 4) ---- */ \
    X(T_INTEGER, normal_load_option, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", "Normal load of the adhesion (decision 1): 0 = the l motored of n*m axles carry (l/(n*m))*m_stc*g; 1 = Eq 11 literal, m_stc*g*l") \
    X(T_INTEGER, adhesion_variant, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", "Burckhardt curve (decision 4): 0 = Table 1 literal (lambda* about 1.18); 1 = per-unit, alpha2 and alpha3 times 100 (lambda* about 0.012)") \
    X(T_INTEGER, dynamics_option, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", "Degrees of freedom (decision 2): 0 = vehicle and wheelset coupled by adhesion (Eq 10 to 12); 1 = rigid, no slip, Eq 1 with m_dyn of Eq 3 at slip 0") \
    X(T_REAL, v_slip_min, C_PARAMETER, V_FIXED, I_EXACT, 0.1, 1e-6, INF, "m/s", "Regularisation of the slip denominator, max(|V|, v_slip_min) (decision 3); raise it (about 1 m/s) with the per-unit adhesion to keep the creep dynamics stable at solver_step") \
    X(T_REAL, v_stiction, C_PARAMETER, V_FIXED, I_EXACT, 0.01, 1e-6, INF, "m/s", "Speed band of the static-friction regularisation: rolling resistance, curve resistance and the brake act as F*tanh(V/v_stiction), so they hold a vehicle at rest without pushing it backwards (decision 7)") \
    X(T_REAL, rigid_sync_time, C_PARAMETER, V_FIXED, I_EXACT, 0.1, 1e-6, INF, "s", "Rigid option only: time constant with which omega_w is pulled to V/r0 if the start values disagree") \
    /* ---- initial conditions (the states' starts are calculated from these) ---- */ \
    X(T_REAL, v_start, C_PARAMETER, V_FIXED, I_EXACT, 0, -VEHICLE_SPEED_BOUND, VEHICLE_SPEED_BOUND, "m/s", "Initial vehicle speed V, within +-200 m/s (720 km/h, above the rail speed record of 575 km/h)") \
    X(T_REAL, x_start, C_PARAMETER, V_FIXED, I_EXACT, 0, -INF, INF, "m", "Initial distance travelled x (the track position of the position tables)") \
    X(T_REAL, omega_w_start, C_PARAMETER, V_FIXED, I_EXACT, 0, -WHEEL_SPEED_BOUND, WHEEL_SPEED_BOUND, "rad/s", "Initial angular speed of the equivalent motored wheelset; v_start/r0 rolls without slip. Within +-1000 rad/s (a rim speed of 340 m/s at Table 1's r0, 1.7 times the speed bound of v_start: a wheel slipping at full speed)") \
    /* ---- calculated parameters ---- */ \
    X(T_REAL, m_stc, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "kg", "Total static mass (Eq 4)") \
    X(T_REAL, Jm, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "kg.m2", "Total motor inertia mr*rr^2*l/2 (text after Eq 3)") \
    X(T_REAL, Jeqv, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "kg.m2", "Equivalent inertia at the motor shaft, Jm + Jg + (Jw + Jbr + Jx)/ng^2 (after Eq 10)") \
    X(T_REAL, m_dyn, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "kg", "Effective (dynamic) mass of Eq 3 at slip 0") \
    X(T_REAL, f_normal, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "N", "Normal load of the adhesion force on the motored wheels (decision 1, normal_load_option)") \
    X(T_REAL, tau_creep_min, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "s", "Smallest time constant of the wheel creep (at |V| <= v_slip_min, steepest rail condition): v_slip_min/(dmu/dlambda(0)*f_normal*(r0^2/(Jeqv*ng^2) + 1/m_stc)); the ode5 solver_step must stay below about 3*tau_creep_min") \
    /* ---- states ---- */ \
    X(T_REAL, v, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s", "Vehicle speed V (state; starts at v_start)") \
    X(T_REAL, x, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m", "Distance travelled (state; starts at x_start)") \
    X(T_REAL, omega_w, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "rad/s", "Angular speed of the equivalent motored wheelset (state; starts at omega_w_start)") \
    X(T_REAL, e_motor_in, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Mechanical energy delivered by the motors, integral of Te*omega_m (negative when braking electrically)") \
    X(T_REAL, e_resistance, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Work against the running resistance (rolling, aerodynamic, curve), integral of (f_roll + f_aero + f_curve)*v; the gradient part of F_R is e_potential") \
    X(T_REAL, e_potential, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Potential energy gained on gradients, integral of f_grad*v") \
    X(T_REAL, e_brake_mech, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy dissipated by the mechanical brake, integral of f_brake_applied*v (= f_brake*|v| outside the stiction band)") \
    X(T_REAL, e_slip, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy dissipated by wheel-rail creep, integral of f_adhesion*(r0*omega_w - v)") \
    X(T_REAL, e_bearing, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy dissipated by the viscous drive friction, integral of Bm*omega_w*omega_m (two-DOF option)") \
    X(T_REAL, e_gear, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Gear loss, integral of (1 - eta)*Te*omega_m (rigid option only; the two-DOF Eq 10 has no gear loss)") \
    /* ---- outputs ---- */ \
    X(T_REAL, a, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Vehicle acceleration dV/dt") \
    X(T_REAL, omega_m, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "rad/s", "Motor shaft speed, ng*omega_w") \
    X(T_REAL, slip, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Slip ratio of Eq 5, signed, (r0*omega_w - V)/max(|V|, v_slip_min) (decision 3)") \
    X(T_REAL, slip_norm, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Normalised slip of Eq 22: |r0*omega_w - V| over the larger of |V| (braking) and |r0*omega_w| (driving), at least v_slip_min") \
    X(T_REAL, mu, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Adhesion coefficient (Eq 12); in the rigid option the adhesion the no-slip motion demands, f_adhesion/f_normal") \
    X(T_REAL, mu_opt, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Peak adhesion coefficient mu* of the current rail condition (at lambda*, Eq 20)") \
    X(T_REAL, lambda_opt, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "1", "Optimal slip lambda* of the current rail condition (Eq 20)") \
    X(T_REAL, f_adhesion, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Wheel-rail adhesion force F_a = mu*f_normal (Eq 11, decision 1)") \
    X(T_REAL, f_resistance, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Total resistance F_R = f_roll + f_aero + f_grad + f_curve (Eq 2)") \
    X(T_REAL, f_roll, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Rolling resistance k0*tanh(V/v_stiction) + k1*V (Eq 6, decision 7)") \
    X(T_REAL, f_aero, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Aerodynamic drag k2*V*|V| (Eq 7)") \
    X(T_REAL, f_grad, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Gradient force m_stc*g*sin(atan(gradient/1000)) (Eq 8, decision 5)") \
    X(T_REAL, f_curve, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Curve resistance Cr1/(R - Cr2)*m_stc*g/1000, opposing the motion (Eq 9, decision 6)") \
    X(T_REAL, f_traction, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Tractive force of the motor torque at the rim (Eq 14 for the total torque Te): Te*ng/r0 in the two-DOF dynamics (no gear losses, Eq 10), Te*ng*eta/r0 in the rigid option") \
    X(T_REAL, f_brake_applied, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N", "Mechanical brake force acting on the vehicle, f_brake*tanh(V/v_stiction), positive against forward motion") \
    X(T_REAL, torque_total, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N.m", "Total motor torque Te = torque_1 + torque_2") \
    X(T_REAL, p_motor, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Mechanical motor power Te*omega_m") \
    X(T_REAL, e_kinetic, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "J", "Kinetic energy: m_stc*V^2/2 + Jeqv*omega_m^2/2 (two-DOF), m_dyn*V^2/2 (rigid). Balance: e_motor_in = change of e_kinetic + e_potential + e_resistance + e_brake_mech + e_loss") \
    X(T_REAL, e_loss, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "J", "Losses inside the vehicle model: e_slip + e_bearing + e_gear") \
    /* ---- derivatives ---- */ \
    X(T_REAL, der_v, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s2", "Derivative of v") \
    X(T_REAL, der_x, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "m/s", "Derivative of x") \
    X(T_REAL, der_omega_w, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "rad/s2", "Derivative of omega_w") \
    X(T_REAL, der_e_motor_in, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_motor_in") \
    X(T_REAL, der_e_resistance, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_resistance") \
    X(T_REAL, der_e_potential, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_potential") \
    X(T_REAL, der_e_brake_mech, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_brake_mech") \
    X(T_REAL, der_e_slip, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_slip") \
    X(T_REAL, der_e_bearing, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_bearing") \
    X(T_REAL, der_e_gear, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_gear")

/* Outputs without direct feedthrough: D(output) from the states alone, see model.h. */
#define MODEL_OUTPUT_DEPENDENCIES(D) D(omega_m) D(slip) D(slip_norm) D(e_kinetic)

#define MODEL_STATES(S) \
    S(v, der_v) \
    S(x, der_x) \
    S(omega_w, der_omega_w) \
    S(e_motor_in, der_e_motor_in) \
    S(e_resistance, der_e_resistance) \
    S(e_potential, der_e_potential) \
    S(e_brake_mech, der_e_brake_mech) \
    S(e_slip, der_e_slip) \
    S(e_bearing, der_e_bearing) \
    S(e_gear, der_e_gear)

/* Initial conditions from parameters (model.h); the energy integrals start at 0. */
#define MODEL_STATE_STARTS(P) \
    P(v, m->v_start) \
    P(x, m->x_start) \
    P(omega_w, m->omega_w_start)

typedef struct {
    /* Burckhardt parameters (Eq 12) of dry, wet, low, with the per-unit scaling of
     * adhesion_variant applied; filled by model_init from the parameters. */
    Burckhardt curve[3];
    double lambda_opt[3], mu_opt[3]; /* Eq 20 of each curve (constants of the parameters) */
    /* Forces that depend on an input and the parameters only, computed once per change
     * of that input, not in every solver stage (NaN after model_init: none yet). */
    double gradient_in, f_grad;          /* Eq 8 at gradient_in */
    double curve_radius_in, curve_force; /* Eq 9 at curve_radius_in, before the stiction band */
} ModelInternal;

#endif
