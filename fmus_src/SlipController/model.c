/* SlipController physics.
 *
 * control_mode 0, profile tracking (paper section 1 and end of section 2.2):
 *   a_ref  = lowpass(sat(d/dt lowpass(v_ref) + kp_v*(v_ref - v)))  speed profile -> acceleration
 *   a_meas = d/dt lowpass2(r0*omega_w)                        "derivative after a low-pass filter"
 *   T_dem  = k_t*(ff_gain*a_ref + kp_a*(a_ref - a_meas)) + I  PI to torque, k_t = m_loop*r0/(2*ng)
 *   electric torque_ref = clamp(T_dem, +-torque_max); the mechanical brake gives the
 *   braking demand the motors do not give now, f_brake_ref = (-T_dem - B_el)*2*ng/r0 with
 *   B_el = max(0, -torque_achieved) the electric braking achieved (MotorGroup.torque):
 *   beyond -torque_max the electric torque stays at its limit while the mechanical brake,
 *   driven by the same acceleration-error PI, gives the rest (split-range blending); inside
 *   the drive's torque deadband and during a field reversal it gives all of it (blending
 *   on the achieved effort, docs/design.md, decision 26). At standstill with v_ref = 0
 *   the vehicle is held by the mechanical brake.
 *
 * control_mode 1, pure slip control (section 2.3, scenario 2):
 *   e  = omega_w - (1 + lambda*)*V/r0                                        Eq 21
 *   Te = Jeqv*(-gamma1*|e|^alpha*sign(e) - gamma2*int(|e|^beta*sign(e)))     Eq 19
 *   with lambda* of Eq 20; Te is applied directly (decision 15), Te/2 per group.
 *
 * control_mode 2, profile tracking with slip protection (an addition to the paper): as
 * mode 0, but once the slip passes lambda* the Eq 19 torque (negative then) reduces the
 * traction torque, so the wheel is held at lambda* instead of spinning up; its integral
 * is kept <= 0, and the acceleration PI sees the reduced torque (anti-windup). */
#include "model.h"

#define POWER_LIMIT_OMEGA_MIN 1.0 /* rad/s: speed floor of the power limit power_max/omega_m */
#define DRIVE_GIVES_NOTHING 1e-3 /* N.m: a torque_max at or below this is a drive that can give no torque now */

static double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }
static double sgn(double x) { return (x > 0) - (x < 0); }

/* Burckhardt parameters of the current rail condition (Table 1) and variant (decision 4). */
static Burckhardt adhesion_params(const ModelData *m) {
    Burckhardt p;
    switch (m->rail_condition) {
    case 1: p.a1 = m->a1_wet; p.a2 = m->a2_wet; p.a3 = m->a3_wet; break;
    case 2: p.a1 = m->a1_low; p.a2 = m->a2_low; p.a3 = m->a3_low; break;
    default: p.a1 = m->a1_dry; p.a2 = m->a2_dry; p.a3 = m->a3_dry; break;
    }
    if (m->adhesion_variant == 1) {
        p.a2 *= BURCKHARDT_PER_UNIT_SCALE;
        p.a3 *= BURCKHARDT_PER_UNIT_SCALE;
    }
    return p;
}

/* Per-group motor torque that accelerates the vehicle by 1 m/s2 (no-slip limit of
 * decision 2: (m_stc + Jeqv*ng^2/r0^2)*a = 2*torque*ng/r0). */
static double torque_per_accel(const ModelData *m) {
    const double m_loop = m->m_stc + m->Jeqv * m->ng * m->ng / (m->r0 * m->r0);
    return m_loop * m->r0 / (2.0 * m->ng);
}

/* Standstill hold: engages when v_ref <= v_release/2 and |v| <= v_hold, releases when
 * v_ref >= v_release (the gap is the hysteresis that keeps the two apart). */
static int hold_condition(const ModelData *m) {
    return 0.5 * m->v_release - m->v_ref >= 0.0 && m->v_hold - fabs(m->v) >= 0.0;
}

/* Hysteresis of the blending flag around torque_demand = -torque_max [N.m]. */
#define BLEND_HYSTERESIS 1e-3

void model_init(ModelData *m) {
    /* The filter states are deviations from the inputs at initialization, so the
     * filters start settled (a_meas = 0, slope = 0) whatever the initial speeds. */
    m->in.v_ref0 = m->v_ref;
    m->in.v_wheel0 = m->r0 * m->omega_w;
    m->holding = m->control_mode != 1 && hold_condition(m);
    m->blending = 0;
    model_calculate(m);
    m->blending = m->control_mode != 1 && !m->holding && m->torque_demand + m->torque_max + BLEND_HYSTERESIS <= 0.0;
    m->next_event_time = INFINITY;
}

/* Eq 19 torque of both groups now (proportional part plus the integral state), and the
 * derivative of its integral. */
static double st_torque(const ModelData *m, double *d_int) {
    const double e = m->slip_error;
    *d_int = -m->Jeqv * m->gamma2 * pow(fabs(e), m->beta) * sgn(e);
    return m->Jeqv * (-m->gamma1 * pow(fabs(e), m->alpha) * sgn(e)) + m->int_st;
}

/* Braking torque [N.m per group, >= 0] the motors give now: from the torque_achieved
 * input (MotorGroup.torque), or, while it is unconnected (its start value), the request
 * torque_ref itself, which makes the blending the split-range blending at -torque_max
 * of before (docs/design.md, decision 26). */
static double electric_braking(const ModelData *m) {
    const double achieved = m->torque_achieved >= NO_LIMIT ? m->torque_ref : m->torque_achieved;
    return fmax(0.0, -achieved);
}

static void profile_tracking(ModelData *m, int slip_guard) {
    const double k_t = torque_per_accel(m);          /* N.m per m/s2, per group */
    const double t_to_f = 2.0 * m->ng / m->r0;       /* per-group torque -> rim force */
    double e_a, t_dem, t_sat, t_applied;
    int waiting; /* for a drive that can give nothing now */

    e_a = m->a_ref - m->a_meas;

    if (m->holding) {
        /* Standstill: no torque, the mechanical brake holds; the idle PI bleeds to 0. */
        m->torque_demand = 0.0;
        m->torque_ref = 0.0;
        m->f_brake_ref = m->f_hold;
        m->der_int_accel = -m->k_aw * m->int_accel;
        m->der_int_st = -m->k_aw * m->int_st;
        return;
    }
    /* PI from acceleration error to torque, with the mass feedforward. */
    t_dem = k_t * (m->ff_gain * m->a_ref + m->kp_a * e_a) + m->int_accel;
    /* Range of the combined actuator: +torque_max (traction) down to -torque_max
     * (electric braking limit) plus the mechanical brake's f_brake_max. */
    t_sat = clamp(t_dem, -m->torque_max - m->f_brake_max / t_to_f, m->torque_max);
    m->torque_demand = t_dem;
    /* The request to the drive: the demand within what it can give now. A drive that
     * can give nothing now (torque_max = 0: its field still set for braking at
     * standstill, after a stop) gets the traction demand as it is, so that it reverses
     * its field back to motoring (decision 22); clamped to 0 it would never see a
     * traction request and the train could not start again (docs/design.md, decision 29).
     * Meanwhile the PI waits, its integral bled as at standstill: wound up against a
     * drive that cannot answer, it would ask the full torque the moment the field is
     * back and spin the wheels on wet rail. */
    waiting = t_dem > 0.0 && m->torque_max <= DRIVE_GIVES_NOTHING;
    m->torque_ref = waiting ? t_dem : clamp(t_sat, -m->torque_max, m->torque_max);
    t_applied = t_sat;
    m->f_brake_ref = 0.0;
    if (t_sat < 0.0) {
        /* Blending on the achieved electric effort (end of section 2.2; docs/design.md,
         * decision 26): the mechanical brake gives the braking demand the motors do not
         * give now: beyond -torque_max, inside the drive's torque deadband (decision 22:
         * the field is not reversed for it), during the reversal delay and the reversal
         * itself. When even f_brake_max falls short, the anti-windup sees what electric
         * and mechanical braking actually give. In traction nothing substitutes: the
         * demand may grow until the drive reverses its field back to motoring. */
        const double e_brake = electric_braking(m);
        const double f_needed = fmax(0.0, -t_sat - e_brake) * t_to_f;
        m->f_brake_ref = fmin(f_needed, m->f_brake_max);
        if (f_needed > m->f_brake_max) t_applied = -(e_brake + m->f_brake_max / t_to_f);
    }
    if (slip_guard) {
        /* The Eq 19 torque as a reduction of the traction torque (never an increase,
         * never below 0): it acts once the slip passes lambda* (e > 0) and its
         * integral, kept <= 0, holds the slip there. */
        double d_int;
        const double reduction = fmin(0.0, 0.5 * st_torque(m, &d_int));
        if (m->torque_ref > 0.0) {
            m->torque_ref = fmax(0.0, m->torque_ref + reduction);
            t_applied = m->torque_ref;
            m->der_int_st = (m->int_st >= 0.0 && d_int > 0.0) ? -m->k_aw * m->int_st : d_int;
        } else {
            m->der_int_st = -m->k_aw * m->int_st; /* no protection when braking: bleed */
        }
    } else {
        m->der_int_st = 0.0; /* idle */
    }
    /* Back-calculation anti-windup (against the effort electric plus mechanical give). */
    m->der_int_accel = waiting ? -m->k_aw * m->int_accel : k_t * m->ki_a * e_a + m->k_aw * (t_applied - t_dem);
}

static void slip_control(ModelData *m) {
    /* Per-group limit (docs/design.md, decisions 15 and 25): the optional
     * slip_torque_limit, what the motor group can give now (the torque_max input, with
     * slip_limit_to_torque_max) and the rated power at this motor speed
     * (power_max / omega_m, omega_m = ng*omega_w); on the total torque Te. */
    const double omega_m = fabs(m->ng * m->omega_w);
    const double t_drive = m->slip_limit_to_torque_max ? m->torque_max : NO_LIMIT;
    const double t_group = fmin(fmin(m->slip_torque_limit, t_drive),
                                m->power_max / fmax(omega_m, POWER_LIMIT_OMEGA_MIN));
    const double t_lim = 2.0 * t_group;
    double d_int;
    /* Eq 19: proportional part now, integral part in the state int_st. */
    const double te = st_torque(m, &d_int);
    const double te_sat = clamp(te, -t_lim, t_lim);

    /* Conditional integration when the optional limit is active. */
    if ((te > t_lim && d_int > 0) || (te < -t_lim && d_int < 0)) d_int = 0.0;
    m->der_int_st = d_int;
    m->torque_demand = 0.5 * te;
    m->torque_ref = 0.5 * te_sat;
    m->f_brake_ref = 0.0;
}

void model_calculate(ModelData *m) {
    const Burckhardt p = adhesion_params(m);
    double vf1, vrf, a_cmd;

    /* Eq 20 (no interior maximum when a1*a2 <= a3: the curve peaks at 0). */
    m->lambda_opt = p.a1 * p.a2 > p.a3 ? burckhardt_lambda_opt(&p) : 0.0;
    m->mu_opt = burckhardt_mu(&p, m->lambda_opt);
    /* Eq 21 and Eq 5 from the inputs. */
    m->omega_w_opt = (1.0 + m->lambda_opt) * m->v / m->r0;
    m->slip_error = m->omega_w - m->omega_w_opt;
    m->v_wheel = m->r0 * m->omega_w;
    m->slip = (m->v_wheel - m->v) / fmax(fabs(m->v), m->v_slip_min);

    /* Measured acceleration: two first-order low-pass filters on r0*omega_w, a_meas
     * is the derivative of the second one's output. */
    vf1 = m->x_vw1 + m->in.v_wheel0;
    m->der_x_vw1 = (m->v_wheel - vf1) / m->tau_meas;
    m->der_x_vw2 = (m->x_vw1 - m->x_vw2) / m->tau_meas;
    m->a_meas = m->der_x_vw2;
    /* Slope of the speed profile: derivative of the low-passed v_ref. */
    vrf = m->x_vref + m->in.v_ref0;
    m->der_x_vref = (m->v_ref - vrf) / m->tau_ref;
    /* Acceleration reference: slope plus speed-error term, limited, low-passed. */
    a_cmd = clamp(m->der_x_vref + m->kp_v * (m->v_ref - m->v), m->a_ref_min, m->a_ref_max);
    m->a_ref = m->x_aref;
    m->der_x_aref = (a_cmd - m->x_aref) / m->tau_aref;

    if (m->control_mode == 1) {
        slip_control(m);
        m->der_int_accel = -m->k_aw * m->int_accel; /* idle */
    } else {
        profile_tracking(m, m->control_mode == 2);
    }
    m->torque_wheelset = 2.0 * m->torque_ref;
}

/* Event indicators, defined per mode so that each switch happens where its indicator
 * reaches 0 from the side it starts on (an importer may land exactly on the root):
 * z0: braking demand against the electric limit (blending flag, +-BLEND_HYSTERESIS);
 * z1, z2: standstill hold (enter: v_ref and |v| low; release: v_ref rises).
 * All constant in control_mode 1. */
void model_event_indicators(const ModelData *m, double z[]) {
    const double margin = m->torque_demand + m->torque_max;
    z[0] = z[1] = z[2] = 1.0;
    if (m->control_mode == 1) return;
    if (m->holding) {
        z[1] = m->v_ref - m->v_release;
    } else {
        z[0] = m->blending ? margin - BLEND_HYSTERESIS : margin + BLEND_HYSTERESIS;
        z[1] = 0.5 * m->v_release - m->v_ref;
        z[2] = m->v_hold - fabs(m->v);
    }
}

bool model_event_update(ModelData *m) {
    double margin;
    if (m->control_mode == 1) {
        m->holding = 0;
        m->blending = 0;
        return false;
    }
    if (m->holding) {
        if (m->v_ref - m->v_release >= 0.0) m->holding = 0;
    } else if (hold_condition(m)) {
        m->holding = 1;
    }
    model_calculate(m);
    margin = m->torque_demand + m->torque_max;
    if (m->holding) m->blending = 0;
    else if (m->blending && margin - BLEND_HYSTERESIS >= 0.0) m->blending = 0;
    else if (!m->blending && margin + BLEND_HYSTERESIS <= 0.0) m->blending = 1;
    return false; /* no continuous state is reset */
}

const char *model_validate(const ModelData *m, ValueReference vr, double value, char *msg, size_t n) {
    if ((vr == VR_gamma1 || vr == VR_gamma2) && !(value > 0)) {
        snprintf(msg, n, "Eq 19 requires gamma1, gamma2 > 0");
        return msg;
    }
    if (vr == VR_alpha && !(value >= 0.5 && value < 1.0)) {
        snprintf(msg, n, "Eq 19 requires 0.5 <= alpha < 1");
        return msg;
    }
    if (vr == VR_beta && !(value >= 0.0 && value < 1.0)) {
        snprintf(msg, n, "Eq 19 requires beta = 2*alpha - 1 with 0.5 <= alpha < 1, so 0 <= beta < 1");
        return msg;
    }
    /* Whole-set check when initialization ends (alpha and beta are set one at a time,
     * so their relation can only be checked once both are in). */
    if (vr == NUMBER_OF_VARIABLES && fabs(1.0 - 2.0 * m->alpha + m->beta) > 1e-9) {
        snprintf(msg, n, "Eq 19 requires 1 - 2*alpha + beta = 0, but alpha = %g and beta = %g give %g", m->alpha,
                 m->beta, 1.0 - 2.0 * m->alpha + m->beta);
        return msg;
    }
    return NULL;
}

const char *model_check_state(const ModelData *m, const ModelData *initialized, char *msg, size_t n) {
    (void)initialized;
    if (!isfinite(m->in.v_ref0) || !isfinite(m->in.v_wheel0)) {
        snprintf(msg, n, "filter offsets v_ref0 = %g, v_wheel0 = %g m/s (finite)", m->in.v_ref0, m->in.v_wheel0);
        return msg;
    }
    return NULL;
}
