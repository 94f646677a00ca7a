/* MotorGroup physics. Paper section 1 (control structure), section 2.2 (power circuit,
 * Figures 2 and 3), Eq 13/16 (flux), Eq 15 (torque); docs/design.md#interface-contract and
 * decisions 8 (flux), 9 (Rq), 10 (Kt, Ke), 11 (DC-link current), 13 (excitation
 * source), 14 (gains).
 *
 * Armature circuit of the group (two motors in series with the TMI filter):
 *   (Lq+L2) di_a/dt = v_a - (Rq+R2)*i_a - e_b,     e_b = 2*Ke*phi*omega_m
 * GTO chopper, averaged over a switching period:
 *   motoring (field positive):  v_a = duty*v_dc,        i_dc = duty*i_a
 *   braking  (field reversed):  v_a = -(1-duty)*v_dc,   i_dc = -(1-duty)*i_a
 *   (GTO on shorts the armature through D5/D7; GTO off returns the current through
 *   the diodes to the DC link, Figure 3.) In both, v_dc*i_dc = v_a*i_a.
 * i_a >= 0 always: the GTO and the diodes conduct one way; in braking the torque
 * reverses with the field, not with the current (section 2.2).
 * Excitation: ideal controlled source v_f in [-uf, uf], Lf di_f/dt = v_f - Rf*i_f.
 * Flux (Eq 13, decision 8): phi = sign(i_f)*max(0, a*(1-exp(-b|i_f|)) - aa*|i_a|^nn)/100.
 * Torque of the group (Eq 15, two motors): torque = 2*Kt*phi*i_a.
 *
 * Control (section 1): torque_ref -> i_a_ref through the flux, a PI on i_a_ref - i_a
 * gives the duty; the induced-voltage reference e_b_ref from v_dc and i_a_ref, a PI
 * on e_b_ref - |e_b| gives the field current reference (field weakening), a PI on
 * i_f_ref - i_f gives v_f. All three PIs are continuous states with back-calculation
 * anti-windup (tracking time constant = the PI's integral time Ti = Kp/Ki, so a
 * saturated integrator settles at the limit).
 *
 * Field reversal for braking (section 2.2): first the armature current is brought to
 * zero, then the excitation is reversed, then the current is re-established. A
 * discrete sequence (reversal_phase) whose switches are all behind event indicators.
 */
#include "model.h"

enum { REVERSAL_RUNNING = 0, REVERSAL_ZEROING = 1, REVERSAL_FIELD = 2 };

#define OMEGA_SCHEDULE_MIN 1.0   /* rad/s: speed floor of the field-weakening gain schedule */
#define WEAKENING_ERROR_MAX 50.0 /* A: bound of the scheduled field-weakening error */
#define VDC_DIVISION_MIN 1.0     /* V: v_dc floor when converting a voltage into a duty */
#define CARRIER_MARGIN 1e-6      /* carrier spans [m, 1-m]: duty 0 and 1 never touch it */
#define MODE_ITERATIONS 8
/* An importer's root finder (e.g. CVODE) locates a crossing to about 1e-14 relative in
 * time and may stop just before it; the switching conditions therefore accept values
 * this close to their threshold, so the switch happens at the located event and is not
 * lost (the finder does not report a crossing again right after an event). */
#define EVENT_TOL_CURRENT 1e-6   /* A */
#define EVENT_TOL_VOLTAGE 1e-5   /* V */
#define EVENT_TOL_TORQUE 1e-6    /* N.m, at most half the deadband */
#define PWM_LOOKAHEAD 1e-9       /* s: the gate is decided just after the event time */
/* Strictly signed indicators (docs/design.md, decision 28): a rest point never sits on a
 * switching point, so an importer's root finder never meets an indicator that stays 0
 * (CVODE switches such a one off). A blocked armature starts conducting once v_drive
 * exceeds CONDUCTION_ON_VOLTAGE (at standstill v_drive rests at exactly 0; 1 mV holds
 * 0.9 mA in Table 1's Rq+R2 = 1.16 Ohm, 7 mA with Rq = 0.1128 Ohm, below 1 % of the
 * default iv_rf); a conducting one blocks once i_a has passed CONDUCTION_OFF_CURRENT
 * below zero (reset to 0 at the event), so right after a restart at i_a = 0 its
 * indicator is +CONDUCTION_OFF_CURRENT.
 * The torque request keeps a band of at least TORQUE_BAND_MIN, also with
 * torque_deadband = 0, whose rest point torque_ref = 0 would otherwise be its root. */
#define CONDUCTION_ON_VOLTAGE 1e-3  /* V */
#define CONDUCTION_OFF_CURRENT 1e-7 /* A, below EVENT_TOL_CURRENT */
#define TORQUE_BAND_MIN 2e-6        /* N.m, twice EVENT_TOL_TORQUE */

static double clamp(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* Eq 13 saturation term a*(1 - exp(-b|i_f|)). */
static double flux_saturation(const ModelData *m, double i_f) {
    return m->a * (1.0 - exp(-m->b * fabs(i_f)));
}

/* Eq 13 with the armature reaction, |phi| in Wb, from the saturation term. */
static double flux_magnitude(const ModelData *m, double saturation, double i_q) {
    const double s = saturation - m->aa * pow(fabs(i_q), m->nn);
    return s > 0.0 ? s / 100.0 : 0.0;
}

/* Eq 13 / 16 (docs/design.md, decision 8): phi(i_f, i_q), signed like i_f. */
static double flux(const ModelData *m, double i_f, double i_q) {
    const double p = flux_magnitude(m, flux_saturation(m, i_f), i_q);
    return i_f < 0.0 ? -p : p;
}

/* d|phi|/d|i_f| of Eq 13 [Wb/A]. */
static double flux_slope(const ModelData *m, double i_f) {
    return m->a * m->b * exp(-m->b * fabs(i_f)) / 100.0;
}

/* Triangle PWM carrier in [CARRIER_MARGIN, 1 - CARRIER_MARGIN], at its minimum (the
 * valley) at t = k/f_pwm. The GTO conducts while the carrier is below the duty
 * command, so each on-pulse is centred on a valley. */
static double carrier_at(const ModelData *m, double t) {
    const double u = t * m->f_pwm;
    const double tri = 1.0 - fabs(2.0 * (u - floor(u)) - 1.0);
    return CARRIER_MARGIN + (1.0 - 2.0 * CARRIER_MARGIN) * tri;
}

static double carrier(const ModelData *m) { return carrier_at(m, m->time); }

/* Highest field current the field weakening may ask for (magnitude): full field
 * (if_max, or uf/Rf if lower), and no more than the field whose open-circuit induced
 * voltage 2*Ke*phi(i_f, 0)*|omega_m| (Eq 13 without armature reaction) is
 * k_emf_open*v_dc; never below if_min. With it, an armature current that falls (and
 * takes its armature reaction with it) cannot leave an induced voltage above the DC
 * link that blocks the chopper (docs/design.md, decision 21). */
static double field_limit(const ModelData *m) {
    const double if_full = fmin(m->if_max, m->uf / m->Rf);
    const double w = fabs(m->omega_m);
    const double sat_open = w > 0.0 ? 100.0 * m->k_emf_open * fmax(m->v_dc, 0.0) / (2.0 * m->Ke * w) : INFINITY;
    double i_open;
    if (sat_open >= m->a) return if_full; /* the curve never gets there */
    i_open = -log(1.0 - sat_open / m->a) / m->b; /* inverse of Eq 13's saturation term */
    return fmax(fmin(if_full, i_open), fmin(m->if_min, if_full));
}

/* Largest armature current reference in the direction dir. Braking: iqm. Motoring:
 * iref, but in field weakening no more than the current of maximum torque: with
 * |e_b| held at e_b_ref = k_eb*v_dc - R*i, the torque 2*Kt*phi*i is proportional to
 * i*(k_eb*v_dc - R*i), largest at i = k_eb*v_dc/(2R); beyond it more current gives
 * less torque and the loop would slide down to iref (with Table 1's Rq = 1.128 Ohm
 * this optimum, 291 A at 750 V, is below iref). The field-weakening boundary
 * (k_eb*v_dc - 2*Ke*phi_full*|omega_m|)/R blends the two limits, so the cap is iref
 * at low speed (constant torque) and falls with speed. */
static double current_cap(const ModelData *m, int dir) {
    const double r = m->Rq + m->R2;
    const double e_max = m->k_eb * m->v_dc;
    double phi_full, i_opt, i_fw;
    if (dir < 0) return m->iqm;
    phi_full = flux_magnitude(m, flux_saturation(m, field_limit(m)), m->iref);
    i_opt = e_max / (2.0 * r);
    i_fw = (e_max - 2.0 * m->Ke * phi_full * fabs(m->omega_m)) / r;
    return clamp(fmax(i_opt, i_fw), 0.0, m->iref);
}

/* Steady-state torque magnitude the group can give at this speed and v_dc, in the
 * direction dir (+1 motoring, -1 braking), with the controllers' own limits:
 * armature current up to current_cap; field current between if_min and full field
 * (if_max, or uf/Rf if lower) and below the open-circuit limit of field_limit; field
 * weakened so that |e_b| <= e_b_ref(i); current
 * limited by the chopper voltage: motoring (Rq+R2)*i <= v_dc - |e_b| (duty 1),
 * braking (Rq+R2)*i <= |e_b| (duty 1, armature short-circuited: the electric brake
 * fades towards standstill). A few fixed-point passes settle the armature reaction. */
static double torque_limit(const ModelData *m, int dir) {
    const double r = m->Rq + m->R2;
    const double w = fabs(m->omega_m);
    const double i_lim = current_cap(m, dir);
    const double if_full = field_limit(m);
    const double sat_full = flux_saturation(m, if_full);
    const double sat_low = flux_saturation(m, fmin(m->if_min, if_full));
    const double ke2 = 2.0 * m->Ke;
    double i = i_lim, phi_ss = 0.0;
    for (int k = 0; k < 6; k++) {
        const double phi_full = flux_magnitude(m, sat_full, i);
        const double phi_low = flux_magnitude(m, sat_low, i);
        const double e_ref = fmax(0.0, m->k_eb * m->v_dc - dir * r * i);
        double i_next;
        phi_ss = phi_full;
        if (ke2 * phi_full * w > e_ref) phi_ss = fmax(phi_low, e_ref / (ke2 * w));
        i_next = dir > 0 ? (m->v_dc - ke2 * phi_ss * w) / r : ke2 * phi_ss * w / r;
        i_next = clamp(i_next, 0.0, i_lim);
        if (fabs(i_next - i) < 1e-9) break;
        i = i_next;
    }
    return 2.0 * m->Kt * phi_ss * i;
}

/* The limits of the present v_dc and omega_m (a fixed-point iteration with two pow()
 * per pass): recomputed only when those inputs changed since the last call. */
static void update_limits(ModelData *m) {
    ModelInternal *s = &m->in;
    if (m->v_dc == s->limits_v_dc && m->omega_m == s->limits_omega_m) return;
    s->limits_v_dc = m->v_dc;
    s->limits_omega_m = m->omega_m;
    s->field_limit = field_limit(m);
    s->current_cap_motoring = current_cap(m, 1);
    s->torque_max_motoring = torque_limit(m, 1);
    s->torque_max_braking = torque_limit(m, -1);
}

void model_calculate(ModelData *m) {
    const double r = m->Rq + m->R2, l = m->Lq + m->L2;
    const int dir = m->in.field_dir < 0 ? -1 : 1; /* +1: motoring circuit and field */
    const double v_div = fmax(m->v_dc, VDC_DIVISION_MIN);
    double phi, e_b, t_dem, i_lim, i_dem, i_ref, e_ref, gain, err_w, ifm_u, ifm, i_f_ref;
    double field_ratio, uf_now, err_f, vf_u, v_f, p_field, p_field_in, i_dc_field;
    double err_a, va_u, duty, va_avg, v_a, i_dc, di_a;

    update_limits(m);

    /* Flux (Eq 13) and induced voltage of the two motors. */
    phi = flux(m, m->i_f, m->i_a);
    e_b = 2.0 * m->Ke * phi * m->omega_m;

    /* Armature current demand: the group torque 2*Kt*phi*i_a (Eq 15) asked for, in
     * the direction the field allows; limited by current_cap (iref, or less in field
     * weakening, when motoring; iqm when braking). */
    i_lim = dir < 0 ? m->iqm : m->in.current_cap_motoring; /* current_cap(m, dir) */
    t_dem = dir * m->torque_ref > 0.0 ? fabs(m->torque_ref) : 0.0;
    if (t_dem <= 0.0) i_dem = 0.0;
    else if (2.0 * m->Kt * fabs(phi) * i_lim <= t_dem) i_dem = i_lim;
    else i_dem = t_dem / (2.0 * m->Kt * fabs(phi));

    /* Induced-voltage reference from v_dc and the armature current reference
     * (section 1): the EMF the chopper can still oppose (motoring) or return to the
     * DC link (braking) while driving i_a_ref, with headroom 1 - k_eb. */
    e_ref = fmax(0.0, m->k_eb * m->v_dc - dir * r * i_dem);

    /* Field-weakening PI: e_b_ref - |e_b| -> field current reference. The error is
     * scheduled by the present gain d|e_b|/di_f, which turns it into amperes. */
    gain = 2.0 * m->Ke * fmax(fabs(m->omega_m), OMEGA_SCHEDULE_MIN) * flux_slope(m, m->i_f);
    err_w = clamp((e_ref - fabs(e_b)) / gain, -WEAKENING_ERROR_MAX, WEAKENING_ERROR_MAX);
    ifm_u = m->if_max + m->kp_eb * err_w + m->x_weakening;
    ifm = clamp(ifm_u, m->if_min, m->in.field_limit);
    m->der_x_weakening = m->ki_eb * err_w + (m->ki_eb / m->kp_eb) * (ifm - ifm_u);
    i_f_ref = dir * ifm;

    /* Armature current reference: the demand, limited while the field is not there
     * (after a reversal, or building at power-on) in proportion to the Eq 13
     * saturation flux present over field_return_fraction of the reference's; zero
     * while the current is brought down for (or blocked during) a reversal
     * (docs/design.md, decision 20). */
    field_ratio = dir * m->i_f > 0.0
        ? flux_saturation(m, m->i_f) / (m->field_return_fraction * flux_saturation(m, ifm)) : 0.0;
    i_ref = m->in.phase == REVERSAL_RUNNING ? fmin(i_dem, i_lim * fmin(1.0, field_ratio)) : 0.0;

    /* Field current PI and the excitation: the ideal source +-uf (decision 13), or
     * the field converter on the DC link, which cannot give more than v_dc. */
    uf_now = m->field_from_dc_link ? fmin(m->uf, fmax(m->v_dc, 0.0)) : m->uf;
    err_f = i_f_ref - m->i_f;
    vf_u = m->kp_field * err_f + m->x_field;
    v_f = clamp(vf_u, -uf_now, uf_now);
    m->der_x_field = m->ki_field * err_f + (m->ki_field / m->kp_field) * (v_f - vf_u);
    m->der_i_f = (v_f - m->Rf * m->i_f) / m->Lf;
    /* Field converter input: its losses on top of what it feeds, or taken from what
     * the field returns (a reversal takes the field's magnetic energy back). */
    p_field = v_f * m->i_f;
    p_field_in = !m->field_from_dc_link ? 0.0
        : (p_field >= 0.0 ? p_field / m->eta_field_converter : p_field * m->eta_field_converter);
    i_dc_field = p_field_in / v_div;

    /* Armature current PI with feed-forward of e_b: armature voltage command, then the
     * duty that gives it in the present circuit. */
    err_a = i_ref - m->i_a;
    va_u = e_b + m->kp_current * err_a + m->x_current;
    if (dir > 0) {
        duty = clamp(va_u / v_div, 0.0, 1.0);
        va_avg = duty * m->v_dc;
    } else {
        duty = clamp(1.0 + va_u / v_div, 0.0, 1.0);
        va_avg = -(1.0 - duty) * m->v_dc;
    }
    m->der_x_current = m->ki_current * err_a + (m->ki_current / m->kp_current) * (va_avg - va_u);
    if (m->in.phase != REVERSAL_RUNNING) {
        /* Reversal sequence: the GTO is kept off; the current decays through the
         * diodes (zeroing) and stays blocked while the field reverses. The current PI
         * has nothing to act on meanwhile: its integrator is bled to zero at the loop's
         * own rate instead of winding to the blocked voltage, so the current is
         * re-established from the e_b feed-forward at the loop's bandwidth (wound to
         * -v_dc, it held the chopper off for 0.3 s after a reversal at 16 m/s;
         * docs/design.md, decision 18). */
        duty = 0.0;
        va_avg = dir > 0 ? 0.0 : -m->v_dc;
        m->der_x_current = -PI_2 * m->f_current * m->x_current;
    }

    /* Chopper: averaged (decision 11) or switched. */
    if (m->pwm) {
        const int on = m->in.gate;
        if (dir > 0) {
            v_a = on ? m->v_dc : 0.0;   /* off: the current freewheels */
            i_dc = on ? m->i_a : 0.0;
        } else {
            v_a = on ? 0.0 : -m->v_dc;  /* on: short circuit; off: into the DC link */
            i_dc = on ? 0.0 : -m->i_a;
        }
    } else {
        v_a = va_avg;
        i_dc = dir > 0 ? duty * m->i_a : -(1.0 - duty) * m->i_a;
    }
    /* The GTO and the diodes conduct one way: once i_a has fallen to zero it stays
     * there (blocked) until the applied voltage exceeds the induced voltage again;
     * both switches are events (indicator 4). */
    m->v_drive = v_a - e_b - r * m->i_a;
    di_a = m->in.conducting ? m->v_drive / l : 0.0;
    if (m->in.phase == REVERSAL_FIELD) {
        /* While the field reverses the armature is cut off from the chopper and the
         * diodes (section 2.2: "first the motor armature current is made to go to
         * zero, then the excitation current is inverted"): the induced voltage, which
         * still has the old sign, drives no current in the new circuit; the residual
         * current below iv_rf runs down through the diodes if their voltage drives it
         * down, else decays with the armature time constant. */
        di_a = (m->in.conducting && m->i_a > 0.0) ? fmin(m->v_drive, -r * m->i_a) / l : 0.0;
    }
    m->der_i_a = di_a;

    /* Outputs. */
    m->phi = phi;
    m->e_b = e_b;
    m->torque = 2.0 * m->Kt * phi * m->i_a;
    m->i_dc = i_dc + i_dc_field;
    m->i_dc_field = i_dc_field;
    m->duty = duty;
    m->v_a = v_a;
    m->v_f = v_f;
    m->i_a_ref = i_ref;
    m->i_f_ref = i_f_ref;
    m->e_b_ref = e_ref;
    m->p_dc = m->v_dc * m->i_dc;
    m->p_mech = m->torque * m->omega_m;
    m->w_armature = 0.5 * l * m->i_a * m->i_a;
    m->w_field = 0.5 * m->Lf * m->i_f * m->i_f;
    m->torque_max_motoring = m->in.torque_max_motoring;
    m->torque_max_braking = m->in.torque_max_braking;
    m->torque_max = m->in.target_dir < 0 ? m->torque_max_braking : m->torque_max_motoring;
    m->braking = dir < 0;
    m->reversal_phase = m->in.phase;
    m->gate = m->pwm && m->in.gate;
    m->conducting = m->in.conducting;

    /* Energy audit. */
    m->der_e_dc = m->p_dc;
    m->der_e_mech = m->p_mech;
    m->der_e_loss_armature = r * m->i_a * m->i_a;
    m->der_e_field = p_field;
    m->der_e_loss_field = m->Rf * m->i_f * m->i_f;
    m->der_e_dc_field = m->v_dc * i_dc_field;
    m->der_e_loss_field_converter = m->v_dc * i_dc_field - p_field;
}

/* Torque hysteresis of a reversal request: torque_deadband, at least TORQUE_BAND_MIN. */
static double torque_band(const ModelData *m) { return fmax(m->torque_deadband, TORQUE_BAND_MIN); }

/* One transition of the field-reversal sequence; returns 1 when something changed. */
static int reversal_transition(ModelData *m) {
    ModelInternal *s = &m->in;
    /* Hysteresis in torque and time (docs/design.md, decision 22): the request must
     * pass torque_deadband to the other side and still be there reversal_delay later
     * (a time event) before the target direction flips. */
    if (s->target_dir * m->torque_ref < -torque_band(m) + fmin(EVENT_TOL_TORQUE, 0.5 * torque_band(m))) {
        if (isnan(s->t_request)) {
            s->t_request = m->time; /* the request changed direction: wait */
            return 1;
        }
        if (m->time >= s->t_request + m->reversal_delay - 1e-12) {
            s->target_dir = -s->target_dir; /* held long enough: reverse */
            s->t_request = NAN;
            return 1;
        }
    } else if (!isnan(s->t_request)) {
        s->t_request = NAN; /* withdrawn within the delay */
        return 1;
    }
    switch (s->phase) {
    case REVERSAL_RUNNING:
        if (s->target_dir != s->field_dir) {
            s->phase = REVERSAL_ZEROING; /* first bring the armature current to zero */
            return 1;
        }
        break;
    case REVERSAL_ZEROING:
        if (s->target_dir == s->field_dir) {
            s->phase = REVERSAL_RUNNING; /* request withdrawn */
            return 1;
        }
        if (m->i_a < m->iv_rf + EVENT_TOL_CURRENT) {
            s->field_dir = s->target_dir; /* then reverse the excitation */
            s->phase = REVERSAL_FIELD;
            return 1;
        }
        break;
    case REVERSAL_FIELD:
        if (s->target_dir != s->field_dir) {
            s->field_dir = s->target_dir; /* reversed back before the field got there */
            return 1;
        }
        if (s->field_dir * m->i_f > m->iv_rf - EVENT_TOL_CURRENT) {
            s->phase = REVERSAL_RUNNING; /* field established: re-establish the current */
            return 1;
        }
        break;
    }
    return 0;
}

/* PWM with regular sampling, as a digital chopper control does it: the duty command
 * of the current PI is sampled and held at each carrier valley (a time event), and
 * the held value is compared with the carrier (indicator 3), so each period has one
 * on-pulse of exactly the held duty, however the command ripples with the current. */
static void update_gate(ModelData *m) {
    ModelInternal *s = &m->in;
    if (!m->pwm) {
        s->gate = 0;
        return;
    }
    if (m->time >= s->t_sample - 1e-12) {
        s->duty_held = m->duty;
        s->t_sample = (floor(m->time * m->f_pwm + 1e-9) + 1.0) / m->f_pwm; /* next valley */
    }
    if (s->phase != REVERSAL_RUNNING) s->duty_held = 0.0; /* GTO kept off */
    s->gate = s->duty_held > carrier_at(m, m->time + PWM_LOOKAHEAD);
}

/* Next time event: the carrier valley (pwm) or the end of a pending reversal delay. */
static void schedule_time_events(ModelData *m) {
    const ModelInternal *s = &m->in;
    double next = m->pwm ? s->t_sample : INFINITY;
    if (!isnan(s->t_request)) next = fmin(next, s->t_request + m->reversal_delay);
    m->next_event_time = next;
}

void model_init(ModelData *m) {
    ModelInternal *s = &m->in;
    const double w_current = PI_2 * m->f_current, w_field = PI_2 * m->f_field;
    /* Gains (decision 14): pole-zero cancellation of the circuits' L/R. */
    m->kp_current = w_current * (m->Lq + m->L2);
    m->ki_current = w_current * (m->Rq + m->R2);
    m->kp_field = w_field * m->Lf;
    m->ki_field = w_field * m->Rf;
    m->ki_eb = PI_2 * m->f_weakening;
    s->limits_v_dc = NAN; /* the parameters may have changed: limits not yet computed */
    s->limits_omega_m = NAN;
    s->t_request = NAN;

    /* Field direction from the start field current, or from the request if there is
     * no field yet; a field below iv_rf is still being established (chopper blocked). */
    if (m->i_f > m->iv_rf) s->field_dir = 1;
    else if (m->i_f < -m->iv_rf) s->field_dir = -1;
    else s->field_dir = m->torque_ref < -m->torque_deadband ? -1 : 1;
    if (m->torque_ref > m->torque_deadband) s->target_dir = 1;
    else if (m->torque_ref < -m->torque_deadband) s->target_dir = -1;
    else s->target_dir = s->field_dir;
    s->phase = s->field_dir * m->i_f > m->iv_rf ? REVERSAL_RUNNING : REVERSAL_FIELD;
    for (int k = 0; k < MODE_ITERATIONS && reversal_transition(m); k++) {
    }
    s->gate = 0;
    s->t_sample = m->time; /* sample the duty now */
    s->conducting = 1;
    model_calculate(m);
    update_gate(m);
    schedule_time_events(m);
    model_calculate(m);
    s->conducting = m->i_a > 0.0 || m->v_drive > CONDUCTION_ON_VOLTAGE;
}

void model_event_indicators(const ModelData *m, double z[]) {
    const ModelInternal *s = &m->in;
    /* 0: torque request crossing to the other side of the deadband */
    z[0] = s->target_dir * m->torque_ref + torque_band(m);
    /* 1: armature current down to the reversal threshold */
    z[1] = s->phase == REVERSAL_ZEROING ? m->i_a - m->iv_rf : 1.0;
    /* 2: reversed field current established */
    z[2] = s->phase == REVERSAL_FIELD ? s->field_dir * m->i_f - m->iv_rf : -1.0;
    /* 3: PWM carrier crossing the duty command */
    z[3] = m->pwm ? s->duty_held - carrier(m) : 1.0;
    /* 4: armature current passing zero (conducting), or the voltage able to drive it
     * again (blocked), each with its offset so that neither rests at 0 */
    z[4] = s->conducting ? m->i_a + CONDUCTION_OFF_CURRENT : m->v_drive - CONDUCTION_ON_VOLTAGE;
}

/* Diode/GTO blocking of the armature current (after model_calculate). Returns true
 * when i_a was reset: a current that overshot below zero within a solver step is
 * set back to exactly zero, which is where the diode holds it. */
static bool update_conduction(ModelData *m) {
    bool reset = false;
    if (m->in.conducting && m->i_a <= EVENT_TOL_CURRENT) {
        if (m->i_a < 0.0) {
            m->i_a = 0.0;
            reset = true;
            model_calculate(m);
        }
        if (m->v_drive <= EVENT_TOL_VOLTAGE) {
            m->in.conducting = 0;
            if (m->i_a != 0.0) {
                m->i_a = 0.0;
                reset = true;
            }
        }
    } else if (!m->in.conducting && m->v_drive > CONDUCTION_ON_VOLTAGE - EVENT_TOL_VOLTAGE) {
        m->in.conducting = 1;
    }
    return reset;
}

bool model_event_update(ModelData *m) {
    bool reset;
    for (int k = 0; k < MODE_ITERATIONS && reversal_transition(m); k++) {
    }
    model_calculate(m); /* duty in the new phase */
    update_gate(m);
    schedule_time_events(m);
    model_calculate(m); /* applied voltage with the new gate */
    reset = update_conduction(m);
    return reset;
}

const char *model_validate(const ModelData *m, ValueReference vr, double value, char *msg, size_t n) {
    (void)value;
    if (vr == NUMBER_OF_VARIABLES && !(m->if_min < m->if_max)) { /* once all parameters are set */
        snprintf(msg, n, "if_min = %g A must be below if_max = %g A", m->if_min, m->if_max);
        return msg;
    }
    return NULL;
}

const char *model_check_state(const ModelData *m, const ModelData *initialized, char *msg, size_t n) {
    const ModelInternal *s = &m->in;
    (void)initialized;
    if ((s->field_dir != 1 && s->field_dir != -1) || (s->target_dir != 1 && s->target_dir != -1)) {
        snprintf(msg, n, "field direction %d / requested direction %d (each +1 or -1)", s->field_dir, s->target_dir);
        return msg;
    }
    if (s->phase != REVERSAL_RUNNING && s->phase != REVERSAL_ZEROING && s->phase != REVERSAL_FIELD) {
        snprintf(msg, n, "field reversal phase %d (0, 1 or 2)", s->phase);
        return msg;
    }
    if ((s->gate != 0 && s->gate != 1) || (s->conducting != 0 && s->conducting != 1)) {
        snprintf(msg, n, "GTO gate %d / armature conducting %d (each 0 or 1)", s->gate, s->conducting);
        return msg;
    }
    if (!isfinite(s->duty_held) || !isfinite(s->t_sample)) {
        snprintf(msg, n, "PWM duty %g / next sampling time %g (finite)", s->duty_held, s->t_sample);
        return msg;
    }
    /* the cached limits: none yet (NaN), or those of the inputs they were computed for */
    if (!isnan(s->limits_v_dc) || !isnan(s->limits_omega_m)) {
        ModelData fresh = *m;
        fresh.v_dc = s->limits_v_dc;
        fresh.omega_m = s->limits_omega_m;
        fresh.in.limits_v_dc = NAN;
        update_limits(&fresh);
        if (!isfinite(s->limits_v_dc) || !isfinite(s->limits_omega_m) ||
            fresh.in.current_cap_motoring != s->current_cap_motoring ||
            fresh.in.torque_max_motoring != s->torque_max_motoring ||
            fresh.in.torque_max_braking != s->torque_max_braking) {
            snprintf(msg, n, "cached limits (current cap %g A, torque %g / %g N.m at v_dc = %g V, omega_m = %g rad/s) "
                     "do not follow from the parameters", s->current_cap_motoring, s->torque_max_motoring,
                     s->torque_max_braking, s->limits_v_dc, s->limits_omega_m);
            return msg;
        }
    }
    return NULL;
}
