/* MotorGroup: one motor group of the light-rail vehicle, two separately-excited DC
 * motors in series with the TMI filter (L2, R2), driven by a GTO chopper from the DC
 * link, with the armature current loop, the excitation loop with field weakening,
 * the saturating flux with armature reaction (Eq 13/16) and field reversal for
 * electric braking. Paper sections 1 and 2.2, Figures 2 and 3, Eq 13 to 16;
 * docs/design.md#interface-contract and decisions 8 to 11, 13, 14, 18, 20 to 23. The vehicle uses two instances. */
#ifndef MOTORGROUP_VARIABLES_H
#define MOTORGROUP_VARIABLES_H

#define MODEL_DESCRIPTION "Motor group of a light-rail vehicle (Uyulan et al. 2017, sections 1 and 2.2): two separately-excited DC motors in series with the TMI filter inductor, GTO chopper (averaged, or switched PWM at 69 to 207 Hz), armature current PI loop, field current PI loop with field weakening from the induced-voltage reference and an open-circuit voltage margin, excitation from an ideal source or a field converter on the DC link, saturating flux with armature reaction (Eq 13/16), field reversal for electric braking."
/* The fastest dynamics of the averaged model are the armature current loop (poles at
 * -2*pi*20 Hz = -126 1/s and the anti-windup tracking at -(Rq+R2)/(Lq+L2) = -232 1/s;
 * the field circuit Lf/Rf = 1.19 s and its 1 Hz loop are far slower): at 1 ms
 * |h*lambda| <= 0.23, well inside ode5's stability (about 3.3), with a local error of
 * order (h*lambda)^6/720 = 2e-7 of a transient. The mode switches (field reversal,
 * armature current blocking) are located inside the sub-step by the framework's event
 * bisection, so they do not need a smaller step. The switched PWM option needs about
 * 1e-5 s (see pwm). */
#define MODEL_SOLVER_STEP 1e-3
#define MODEL_SOLVER_STEP_REASON ". Default 1 ms from the eigenvalues of the averaged model: armature current loop -2*pi*f_current = -126 1/s and anti-windup -(Rq+R2)/(Lq+L2) = -232 1/s, |h*lambda| <= 0.23 (ode5 stable to about 3.3); mode switches are located inside the step. The pwm option needs about 1e-5 s"
#define MODEL_DEFAULT_STOP_TIME 2.0
#define MODEL_DEFAULT_STEP_SIZE 1e-3
#define MODEL_NUMBER_OF_EVENT_INDICATORS 5

#define INF INFINITY
#define PI_2 6.283185307179586
/* X(type, name, causality, variability, initial, start, min, max, unit, description) */
#define MODEL_VARIABLES(X) \
    X(T_REAL, v_dc, C_INPUT, V_CONTINUOUS, I_NONE, 750, 0, INF, "V", "DC-link (filter capacitor) voltage feeding the chopper") \
    X(T_REAL, omega_m, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "rad/s", "Motor shaft speed (both motors of the group turn at the same speed); the model is meant for forward running, omega_m >= 0") \
    X(T_REAL, torque_ref, C_INPUT, V_CONTINUOUS, I_NONE, 0, -INF, INF, "N.m", "Requested group torque (sum of both motors); negative = electric braking, which needs a field reversal first") \
    /* Table 1, electrical */ \
    X(T_REAL, L2, C_PARAMETER, V_FIXED, I_EXACT, 3e-3, 0, INF, "H", "TMI filter (motor current smoothing) inductance (Table 1)") \
    X(T_REAL, R2, C_PARAMETER, V_FIXED, I_EXACT, 0.0328, 0, INF, "Ohm", "TMI filter winding resistance (Table 1)") \
    X(T_REAL, Lq, C_PARAMETER, V_FIXED, I_EXACT, 2e-3, 1e-7, INF, "H", "Equivalent armature inductance of the group (Table 1)") \
    X(T_REAL, Rq, C_PARAMETER, V_FIXED, I_EXACT, 1.128, 1e-6, 10, "Ohm", "Equivalent armature resistance of the whole group, two motors in series (Table 1 as printed, docs/design.md, decision 9; the realistic scenario uses 0.1128). At most 10 Ohm, 9 times the literal value: the armature time constant (Lq+L2)/(Rq+R2) then stays above 0.5 ms, which the default 1 ms ode5 step integrates stably (h < 3.3 tau; decision 27)") \
    X(T_REAL, Kt, C_PARAMETER, V_FIXED, I_EXACT, 144, 1e-6, INF, "N.m/A", "Motor torque constant: each motor gives Kt*phi*i_a (Eq 15), the group 2*Kt*phi*i_a (Table 1)") \
    X(T_REAL, Ke, C_PARAMETER, V_FIXED, I_EXACT, 142.85, 1e-6, INF, "V.s/rad", "Motor induced-voltage constant: each motor induces Ke*phi*omega_m, the group 2*Ke*phi*omega_m (Table 1; kept apart from Kt as printed, docs/design.md, decision 10: Kt/Ke = 1.008 makes torque*omega 0.8 % larger than e_b*i_a)") \
    X(T_REAL, uf, C_PARAMETER, V_FIXED, I_EXACT, 267, 1e-3, INF, "V", "Limit of the ideal controlled excitation source, v_f in [-uf, uf] (Table 1, docs/design.md, decision 13)") \
    X(T_REAL, Rf, C_PARAMETER, V_FIXED, I_EXACT, 11.72, 1e-6, INF, "Ohm", "Excitation circuit resistance of the group (Table 1)") \
    X(T_REAL, Lf, C_PARAMETER, V_FIXED, I_EXACT, 14, 1e-7, INF, "H", "Excitation circuit inductance of the group (Table 1)") \
    X(T_REAL, a, C_PARAMETER, V_FIXED, I_EXACT, 2.6, 0, INF, "1", "Magnetisation curve saturation coefficient: phi = sign(i_f)*max(0, a*(1-exp(-b*|i_f|)) - aa*|i_a|^nn)/100 Wb (Eq 13, Table 1, docs/design.md, decision 8)") \
    X(T_REAL, b, C_PARAMETER, V_FIXED, I_EXACT, 0.08563, 1e-9, INF, "1/A", "Magnetisation curve exponent coefficient of Eq 13 (Table 1)") \
    X(T_REAL, aa, C_PARAMETER, V_FIXED, I_EXACT, 0.000021, 0, INF, "1", "Armature reaction coefficient of Eq 13 (Table 1; multiplies |i_a|^nn with i_a in A)") \
    X(T_REAL, nn, C_PARAMETER, V_FIXED, I_EXACT, 1.5345, 0, 10, "1", "Armature reaction exponent of Eq 13 (Table 1; Eq 16 prints 1.534537, the same curve)") \
    X(T_REAL, iref, C_PARAMETER, V_FIXED, I_EXACT, 460, 1e-3, INF, "A", "Maximum armature current reference when motoring (Table 1); sets the locked-rotor torque 2*Kt*phi*iref") \
    X(T_REAL, iqm, C_PARAMETER, V_FIXED, I_EXACT, 500, 1e-3, INF, "A", "Maximum armature current reference in electric braking (Table 1; our reading: the current-reference maximum of section 2.2 at which the mechanical brake is blended in)") \
    X(T_REAL, iv_rf, C_PARAMETER, V_FIXED, I_EXACT, 0.75, 1e-6, INF, "A", "Field-reversal current threshold (Table 1 value; the paper gives no meaning, our reading): the field is reversed only once the armature current is below iv_rf, and the armature current is re-established once the reversed field current exceeds iv_rf") \
    /* Control (docs/design.md, decision 14: gains are not in the paper) */ \
    X(T_REAL, f_current, C_PARAMETER, V_FIXED, I_EXACT, 20, 1e-3, INF, "Hz", "Armature current loop bandwidth: PI with pole-zero cancellation of (Lq+L2, Rq+R2) plus feed-forward of e_b, so i_a/i_a_ref = 1/(1 + s/(2*pi*f_current)); back-calculation anti-windup with time constant Ti = (Lq+L2)/(Rq+R2)") \
    X(T_REAL, f_field, C_PARAMETER, V_FIXED, I_EXACT, 1, 1e-3, INF, "Hz", "Field current loop bandwidth: PI with pole-zero cancellation of (Lf, Rf), so i_f/i_f_ref = 1/(1 + s/(2*pi*f_field)) while the source is not at +-uf; back-calculation anti-windup with Ti = Lf/Rf") \
    X(T_REAL, f_weakening, C_PARAMETER, V_FIXED, I_EXACT, 0.3, 1e-4, INF, "Hz", "Field-weakening (induced-voltage) loop: integral gain ki_eb = 2*pi*f_weakening of the PI from e_b_ref - |e_b| to the field current reference; crossover about 0.3 Hz with the 1 Hz field loop inside (phase margin about 90 deg)") \
    X(T_REAL, kp_eb, C_PARAMETER, V_FIXED, I_EXACT, 0.3, 1e-3, INF, "1", "Proportional gain of the field-weakening PI. The error e_b_ref - |e_b| is divided by the present gain d|e_b|/di_f = 2*Ke*|omega_m|*a*b*exp(-b*|i_f|)/100 (gain scheduling, so the loop is the same at every speed and flux); the PI output lowers the field current reference below if_max") \
    X(T_REAL, k_eb, C_PARAMETER, V_FIXED, I_EXACT, 0.9, 0.1, 1, "1", "Share of v_dc given to the induced voltage in the reference (paper section 1: from v_dc and the armature current reference): motoring e_b_ref = k_eb*v_dc - (Rq+R2)*i_a_ref, braking e_b_ref = k_eb*v_dc + (Rq+R2)*i_a_ref; the rest is duty-cycle headroom of the current loop") \
    X(T_REAL, if_max, C_PARAMETER, V_FIXED, I_EXACT, 23, 1e-3, INF, "A", "Field current reference at full field; just above uf/Rf = 22.8 A, so at full field the excitation source saturates at uf and i_f = uf/Rf (paper section 2.2: about 22 A)") \
    X(T_REAL, if_min, C_PARAMETER, V_FIXED, I_EXACT, 2, 0, INF, "A", "Lowest field current reference in field weakening (2 A gives about 18 % of the full flux); below it the drive is voltage limited") \
    X(T_REAL, torque_deadband, C_PARAMETER, V_FIXED, I_EXACT, 150, 0, INF, "N.m", "Torque hysteresis of a field reversal: it is started only when torque_ref has passed this far to the other side of zero for reversal_delay (docs/design.md, decision 22). 150 N.m per group is 6.1 kN at the wheels with Table 1 (ng = 6.92, r0 = 0.34 m, both groups), about 0.15 m/s2: a smaller braking demand is left to coasting and the mechanical brake") \
    X(T_REAL, reversal_delay, C_PARAMETER, V_FIXED, I_EXACT, 1.0, 0, INF, "s", "Time the request must stay beyond torque_deadband on the other side before the field is reversed (a time event); 0 = at once") \
    X(T_REAL, field_return_fraction, C_PARAMETER, V_FIXED, I_EXACT, 0.8, 0.01, 1, "1", "The armature current limit rises with the field actually present: i_a_ref <= cap * min(1, sat(i_f)/(field_return_fraction*sat(i_f_ref))), sat the Eq 13 saturation term; so after a reversal, or while the field builds at power-on, the current is re-established only as the field returns, full once the field gives this fraction of its reference flux (docs/design.md, decision 20)") \
    X(T_REAL, k_emf_open, C_PARAMETER, V_FIXED, I_EXACT, 0.95, 0.1, 10, "1", "Voltage margin of the field weakening: the field current reference is limited so that the open-circuit induced voltage 2*Ke*phi(i_f, i_a = 0)*|omega_m| stays below k_emf_open*v_dc, so when the armature current falls and its armature reaction vanishes the induced voltage cannot exceed the DC link and block the chopper (docs/design.md, decision 21)") \
    X(T_BOOLEAN, field_from_dc_link, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", "False: the excitation is an ideal source of +-uf (paper runs, docs/design.md, decision 13). True: a field converter (H-bridge) fed from the DC link gives v_f in [-min(uf, v_dc), min(uf, v_dc)] and draws its input power v_f*i_f/eta_field_converter (or v_f*i_f*eta_field_converter when the field returns energy) from v_dc, as part of i_dc (docs/design.md, decision 23)") \
    X(T_REAL, eta_field_converter, C_PARAMETER, V_FIXED, I_EXACT, 0.95, 0.01, 1, "1", "Efficiency of the field converter (field_from_dc_link): its losses are (1/eta - 1)*v_f*i_f feeding the field, (1 - eta)*|v_f*i_f| returning energy") \
    X(T_BOOLEAN, pwm, C_PARAMETER, V_FIXED, I_EXACT, 0, 0, 1, "", "False: averaged chopper (duty-cycle model, default). True: switched GTO at f_pwm: the duty command is sampled at each valley of a triangle carrier (a time event) and compared with the carrier, each crossing an event; set solver_step to about 1e-5 s or less in Co-Simulation") \
    X(T_REAL, f_pwm, C_PARAMETER, V_FIXED, I_EXACT, 138, 1, 1e5, "Hz", "GTO switching frequency of the PWM option (paper section 2.2: 69 to 207 Hz)") \
    /* Initial conditions (the states' starts are calculated from these) */ \
    X(T_REAL, i_a_start, C_PARAMETER, V_FIXED, I_EXACT, 0, -1e4, 1e4, "A", "Initial armature current i_a, within +-10 kA (20 times iqm); the current PI integrator x_current starts at (Rq+R2)*i_a_start, the voltage that holds it") \
    X(T_REAL, i_f_start, C_PARAMETER, V_FIXED, I_EXACT, 0, -1e3, 1e3, "A", "Initial excitation current i_f, within +-1 kA (44 times uf/Rf). 0: de-energised at power-on, the source then builds the field with Lf/Rf = 1.19 s to uf/Rf = 22.8 A while the chopper waits for i_f > iv_rf (paper section 2.2: the excitation rises to about 22 A before the motors act). uf/Rf = 22.78157 A: the field established at the start. The field PI integrator x_field starts at the excitation voltage that holds i_f_start, Rf*i_f_start limited to +-uf") \
    /* Gains calculated from the bandwidths */ \
    X(T_REAL, kp_current, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "Ohm", "Armature current PI proportional gain, 2*pi*f_current*(Lq+L2) (0.628 V/A with Table 1)") \
    X(T_REAL, ki_current, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "Ohm/s", "Armature current PI integral gain, 2*pi*f_current*(Rq+R2) (145.9 V/(A.s) with Table 1)") \
    X(T_REAL, kp_field, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "Ohm", "Field current PI proportional gain, 2*pi*f_field*Lf (88.0 V/A with Table 1)") \
    X(T_REAL, ki_field, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "Ohm/s", "Field current PI integral gain, 2*pi*f_field*Rf (73.6 V/(A.s) with Table 1)") \
    X(T_REAL, ki_eb, C_CALCULATED_PARAMETER, V_FIXED, I_CALCULATED, 0, -INF, INF, "1/s", "Field-weakening PI integral gain, 2*pi*f_weakening (1.885 1/s), on the scheduled error (A)") \
    /* Continuous states */ \
    X(T_REAL, i_a, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A", "Armature current of the group (both motors in series carry it); >= 0, the GTO and the diodes conduct one way (state; starts at i_a_start)") \
    X(T_REAL, i_f, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A", "Excitation current, negative when the field is reversed for braking (state; starts at i_f_start, see there for an established field)") \
    X(T_REAL, x_current, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V", "Integral part of the armature current PI (armature voltage command beyond the e_b feed-forward); starts at (Rq+R2)*i_a_start") \
    X(T_REAL, x_field, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V", "Integral part of the field current PI (excitation voltage command). At full field it settles at uf (the saturated equilibrium); starts at Rf*i_f_start limited to +-uf (uf = 267 V for i_f_start = uf/Rf)") \
    X(T_REAL, x_weakening, C_LOCAL, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "A", "Integral part of the field-weakening PI: field current reference change from if_max (0 = full field, negative = weakened)") \
    X(T_REAL, e_dc, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy drawn from the DC link, integral of v_dc*i_dc (negative net = regenerated)") \
    X(T_REAL, e_mech, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Mechanical energy delivered at the shaft, integral of torque*omega_m (negative when braking)") \
    X(T_REAL, e_loss_armature, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy dissipated in the armature circuit, integral of (Rq+R2)*i_a^2") \
    X(T_REAL, e_field, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy delivered to the excitation circuit, integral of v_f*i_f (from the ideal source, docs/design.md, decision 13, or with field_from_dc_link from the field converter)") \
    X(T_REAL, e_loss_field, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy dissipated in the excitation circuit, integral of Rf*i_f^2") \
    X(T_REAL, e_dc_field, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy the field converter drew from the DC link, integral of v_dc*i_dc_field (part of e_dc; 0 with the ideal source)") \
    X(T_REAL, e_loss_field_converter, C_OUTPUT, V_CONTINUOUS, I_EXACT, 0, -INF, INF, "J", "Energy dissipated in the field converter (field_from_dc_link): e_dc_field = e_field + e_loss_field_converter") \
    /* Algebraic outputs */ \
    X(T_REAL, torque, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "N.m", "Electromagnetic torque of the group, 2*Kt*phi*i_a (two motors in series carry the same current)") \
    X(T_REAL, i_dc, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A", "Current drawn from the DC link: the chopper's duty*i_a motoring, -(1-duty)*i_a braking (docs/design.md, decision 11; the switched current with pwm), plus i_dc_field") \
    X(T_REAL, i_dc_field, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A", "Part of i_dc drawn by the field converter (field_from_dc_link; 0 with the ideal source)") \
    X(T_REAL, phi, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "Wb", "Magnetic flux per motor, Eq 13 with saturation and armature reaction; sign of i_f") \
    X(T_REAL, e_b, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V", "Induced voltage of the group, 2*Ke*phi*omega_m (negative when braking)") \
    X(T_REAL, duty, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, 1, "1", "GTO duty cycle (averaged command; with pwm the carrier compares with it)") \
    X(T_REAL, torque_max, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "N.m", "Torque the group can give in steady state at this speed and v_dc in the requested direction (magnitude >= 0): torque_max_motoring unless a braking torque is requested, then torque_max_braking. For the brake blending of the SlipController") \
    X(T_REAL, torque_max_motoring, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "N.m", "Steady-state motoring torque limit: 2*Kt*phi*i with i = iref (or the cap of i_a_ref) at full field (constant torque), the field weakened so that e_b = e_b_ref (field weakening), and i limited by (v_dc - e_b)/(Rq+R2) once the field is at if_min") \
    X(T_REAL, torque_max_braking, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "N.m", "Steady-state electric braking torque limit (magnitude): i = iqm, the field weakened at high speed, and i <= |e_b|/(Rq+R2) at low speed (chopper short-circuit, electric braking fades towards standstill)") \
    X(T_REAL, i_a_ref, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "A", "Armature current reference: |torque_ref|/(2*Kt*|phi|) limited to iqm when braking, and when motoring to iref, or in field weakening to the current of maximum torque k_eb*v_dc/(2*(Rq+R2)) if that is lower (291 A with Table 1); 0 while the current is brought down for a field reversal") \
    X(T_REAL, i_f_ref, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A", "Field current reference from the field-weakening PI, in [if_min, if_max] and below the open-circuit voltage limit (k_emf_open), with the sign of the field direction") \
    X(T_REAL, e_b_ref, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, 0, INF, "V", "Induced-voltage reference (magnitude), see k_eb") \
    X(T_REAL, v_a, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V", "Chopper output voltage across the armature and TMI filter: duty*v_dc motoring, -(1-duty)*v_dc braking (averaged), or the switched value with pwm") \
    X(T_REAL, v_f, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V", "Excitation source voltage, in [-uf, uf]") \
    X(T_REAL, p_dc, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Power drawn from the DC link, v_dc*i_dc") \
    X(T_REAL, p_mech, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Shaft power, torque*omega_m") \
    X(T_REAL, w_armature, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "J", "Magnetic energy stored in the armature circuit, (Lq+L2)*i_a^2/2 (for the energy audit: e_dc - e_dc_field = (Ke/Kt)*e_mech + e_loss_armature + change of w_armature)") \
    X(T_REAL, w_field, C_OUTPUT, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "J", "Magnetic energy stored in the excitation circuit, Lf*i_f^2/2 (e_field = e_loss_field + change of w_field)") \
    X(T_BOOLEAN, braking, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, 0, 1, "", "Braking configuration: field reversed (negative), the armature current returns through the diodes to the DC link") \
    X(T_INTEGER, reversal_phase, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, 0, 2, "", "Field reversal sequence: 0 running (current controlled), 1 armature current being brought to zero, 2 field being reversed (chopper blocked)") \
    X(T_BOOLEAN, conducting, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, 0, 1, "", "Armature current flowing; false when it has fallen to zero and the applied voltage cannot drive it (GTO and diodes block the reverse current)") \
    X(T_BOOLEAN, gate, C_OUTPUT, V_DISCRETE, I_CALCULATED, 0, 0, 1, "", "GTO conducting (pwm only; false in the averaged model)") \
    X(T_REAL, v_drive, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V", "Net voltage driving the armature current, v_a - e_b - (Rq+R2)*i_a (across Lq+L2 while conducting)") \
    /* Derivatives */ \
    X(T_REAL, der_i_a, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A/s", "Derivative of i_a") \
    X(T_REAL, der_i_f, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A/s", "Derivative of i_f") \
    X(T_REAL, der_x_current, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V/s", "Derivative of x_current") \
    X(T_REAL, der_x_field, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "V/s", "Derivative of x_field") \
    X(T_REAL, der_x_weakening, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "A/s", "Derivative of x_weakening") \
    X(T_REAL, der_e_dc, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_dc") \
    X(T_REAL, der_e_mech, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_mech") \
    X(T_REAL, der_e_loss_armature, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_loss_armature") \
    X(T_REAL, der_e_field, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_field") \
    X(T_REAL, der_e_loss_field, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_loss_field") \
    X(T_REAL, der_e_dc_field, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_dc_field") \
    X(T_REAL, der_e_loss_field_converter, C_LOCAL, V_CONTINUOUS, I_CALCULATED, 0, -INF, INF, "W", "Derivative of e_loss_field_converter")

/* Outputs computed from the states alone (no direct feedthrough), see model.h: the
 * torque and the flux depend on i_f and i_a only, so a master may take the torque
 * before stepping the group without an algebraic loop. */
/* torque_max follows v_dc and omega_m, and the requested direction only through a
 * discrete mode switched at events: no feedthrough from torque_ref. */
#define MODEL_OUTPUT_DEPENDENCIES(D) D(torque) D(phi) D(w_armature) D(w_field) D(torque_max, VR_v_dc, VR_omega_m)

#define MODEL_STATES(S) \
    S(i_a, der_i_a) \
    S(i_f, der_i_f) \
    S(x_current, der_x_current) \
    S(x_field, der_x_field) \
    S(x_weakening, der_x_weakening) \
    S(e_dc, der_e_dc) \
    S(e_mech, der_e_mech) \
    S(e_loss_armature, der_e_loss_armature) \
    S(e_field, der_e_field) \
    S(e_loss_field, der_e_loss_field) \
    S(e_dc_field, der_e_dc_field) \
    S(e_loss_field_converter, der_e_loss_field_converter)

/* Initial conditions from parameters (model.h): the currents, and the PI integrators
 * at the values that hold those currents steady (their errors zero): the armature
 * voltage (Rq+R2)*i_a beyond e_b, the excitation voltage Rf*i_f within the source's
 * +-uf. x_weakening (0 = full field) and the energy integrals keep their start 0. */
#define MODEL_STATE_STARTS(P) \
    P(i_a, m->i_a_start) \
    P(i_f, m->i_f_start) \
    P(x_current, (m->Rq + m->R2) * m->i_a_start) \
    P(x_field, fmin(m->uf, fmax(-m->uf, m->Rf * m->i_f_start)))

/* Discrete state of the field-reversal sequence and of the switched chopper. */
typedef struct {
    int field_dir;  /* +1 motoring field, -1 reversed (braking) field: what the excitation is driven to */
    int target_dir; /* direction asked for by torque_ref, with the deadband hysteresis */
    int phase;      /* REVERSAL_RUNNING, REVERSAL_ZEROING, REVERSAL_FIELD */
    double t_request; /* time the request passed the deadband to the other side (NaN: none pending) */
    int gate;         /* GTO on (pwm) */
    double duty_held; /* duty command sampled at the last carrier valley (pwm) */
    double t_sample;  /* time of the next carrier valley, where the duty is sampled (pwm) */
    int conducting; /* armature current flowing (else blocked at zero) */
    /* The steady-state limits (current_cap, torque_limit in model.c) depend on v_dc,
     * omega_m and the parameters only: computed once per change of those inputs, not
     * in every solver stage. limits_v_dc/limits_omega_m: the inputs they belong to
     * (NaN after model_init: none yet). */
    double limits_v_dc, limits_omega_m;
    double field_limit;            /* field_limit(): highest field current reference */
    double current_cap_motoring;   /* current_cap(+1); braking: iqm */
    double torque_max_motoring;    /* torque_limit(+1) */
    double torque_max_braking;     /* torque_limit(-1) */
} ModelInternal;

#endif
