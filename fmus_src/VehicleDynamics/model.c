/* VehicleDynamics physics. Paper section 2.1, Eq 1 to 12 with Table 1.
 *
 * Two degrees of freedom (docs/design.md, decision 2): the vehicle mass m_stc and the
 * equivalent motored wheelset (all l driven wheelsets lumped, inertia Jeqv referred
 * to the motor shaft) are coupled by the wheel-rail adhesion force F_a:
 *     m_stc * dV/dt            = F_a - F_R - F_brake                 (Newton, Eq 1/2)
 *     Jeqv * ng * domega_w/dt  = Te - Bm*omega_w - F_a*r0/ng         (Eq 10)
 *     F_a = mu(lambda) * N,  lambda = (r0*omega_w - V)/max(|V|, v_slip_min)
 * Multiplying the second line by omega_m = ng*omega_w gives the power balance
 *     Te*omega_m = d/dt(Jeqv*omega_m^2/2) + Bm*omega_w*omega_m + F_a*r0*omega_w,
 * and F_a*r0*omega_w = F_a*V + F_a*(r0*omega_w - V) splits into the power that moves
 * the vehicle and the creep loss: the energy integrals below close exactly.
 * In the no-slip limit (omega_w = V/r0) the two lines give the effective mass
 * m_stc + Jeqv*ng^2/r0^2, which is m_dyn of Eq 3 within 0.2 %.
 *
 * Rigid option (dynamics_option = 1): Eq 1 literally, m_dyn*dV/dt = F_tau - F_R with
 * F_tau = Te*ng*eta/r0 (Eq 14) and m_dyn of Eq 3 at slip 0; the wheel follows V/r0.
 *
 * The mechanical brake is a force on the vehicle (its energy is f_brake*|V|), not a
 * torque through the wheel-rail contact. */
#include "model.h"

/* Smooth sign for the forces that oppose motion (decision 7): a Coulomb-like force
 * F*sign(V) would chatter at V = 0 and push a stopped vehicle backwards; F*tanh(V/b)
 * is zero at rest, continuous, and equals F*sign(V) to 0.5 % beyond |V| = 3b. */
static double oppose(double V, double band) {
    return tanh(V / band);
}

void model_init(ModelData *m) {
    const double scale = m->adhesion_variant == 1 ? BURCKHARDT_PER_UNIT_SCALE : 1.0;
    const double a[3][3] = {{m->a1_dry, m->a2_dry, m->a3_dry},
                            {m->a1_wet, m->a2_wet, m->a3_wet},
                            {m->a1_low, m->a2_low, m->a3_low}};
    for (int k = 0; k < 3; k++) {
        /* Decision 4: the per-unit variant scales alpha2 and alpha3 by 100. */
        m->in.curve[k].a1 = a[k][0];
        m->in.curve[k].a2 = a[k][1] * scale;
        m->in.curve[k].a3 = a[k][2] * scale;
        m->in.lambda_opt[k] = burckhardt_lambda_opt(&m->in.curve[k]); /* Eq 20 */
        m->in.mu_opt[k] = burckhardt_mu_opt(&m->in.curve[k]);
    }
    m->in.gradient_in = NAN; /* the parameters may have changed: forces not yet computed */
    m->in.curve_radius_in = NAN;

    /* Eq 4, the text after Eq 3 and after Eq 10. */
    m->m_stc = vehicle_m_stc(m->mpass, m->mvb, m->n, m->m, m->mw, m->mx, m->mbr, m->mb1, m->mb2,
                             m->mb3, m->mr, m->mg, m->l);
    m->Jm = vehicle_Jm(m->mr, m->rr, m->l);
    m->Jeqv = vehicle_Jeqv(m->Jm, m->Jg, m->Jw, m->Jbr, m->Jx, m->ng);
    m->m_dyn = vehicle_m_dyn(m->m_stc, m->Jm, m->Jw, m->eta, m->ng, m->r0, 0.0);

    /* Decision 1: the l motored axles of n*m carry their share of the weight; Eq 11
     * read literally multiplies the whole weight by l. */
    m->f_normal = m->normal_load_option == 1 ? m->m_stc * m->g * m->l
                                             : ((double)m->l / (m->n * m->m)) * m->m_stc * m->g;

    /* Stiffness of the creep: near lambda = 0, dF_a/d(r0*omega_w - V) =
     * mu'(0)*N/Vd with mu'(0) = a1*a2 - a3, acting on the reduced mass of wheelset
     * (Jeqv*ng^2/r0^2) and vehicle (m_stc). */
    {
        double dmu0 = 0.0;
        for (int k = 0; k < 3; k++) {
            const Burckhardt *c = &m->in.curve[k];
            dmu0 = fmax(dmu0, c->a1 * c->a2 - c->a3);
        }
        const double rate = dmu0 * m->f_normal *
            (m->Jeqv > 0.0 ? m->r0 * m->r0 / (m->Jeqv * m->ng * m->ng) + 1.0 / m->m_stc : 1e30);
        m->tau_creep_min = rate > 0.0 ? m->v_slip_min / rate : 1e30; /* 1e30: no creep stiffness */
    }
    m->next_event_time = INFINITY;
}

/* Gradient (Eq 8, decision 5) and curve (Eq 9, decision 6) forces of the present
 * track inputs: recomputed only when the input changed since the last call. */
static void update_track_forces(ModelData *m) {
    ModelInternal *s = &m->in;
    if (m->gradient != s->gradient_in) {
        s->gradient_in = m->gradient;
        /* Eq 8 writes m_dyn; we use m_stc (docs/design.md, decision 5): gravity pulls on
         * the mass the vehicle has, m_stc. m_dyn of Eq 3 adds the rotating parts'
         * inertia referred to the rim, which resists acceleration but weighs nothing. */
        s->f_grad = m->m_stc * m->g * sin(atan(m->gradient / 1000.0));
    }
    if (m->curve_radius != s->curve_radius_in) {
        s->curve_radius_in = m->curve_radius;
        s->curve_force = 0.0;
        if (m->curve_radius > 0.0) {
            const int large = m->curve_radius >= m->curve_radius_switch;
            const double cr1 = large ? m->Cr1_large : m->Cr1_small;
            const double cr2 = large ? m->Cr2_large : m->Cr2_small;
            s->curve_force = cr1 / (m->curve_radius - cr2) * m->m_stc * m->g / 1000.0;
        }
    }
}

void model_calculate(ModelData *m) {
    const double V = m->v;
    const double Te = m->torque_1 + m->torque_2;
    const double omega_m = m->ng * m->omega_w;
    const double v_rim = m->r0 * m->omega_w;           /* wheel circumferential speed */
    /* rail_condition is range-checked on every set (0 dry, 1 wet, 2 low). */
    const Burckhardt *curve = &m->in.curve[m->rail_condition >= 0 && m->rail_condition <= 2 ? m->rail_condition : 0];
    const double s = oppose(V, m->v_stiction);
    double f_roll, f_aero, f_grad, f_curve = 0.0, f_res, f_brake, f_a, mu, dv, dw;
    double lambda, slip_norm;

    /* Eq 5 with the denominator regularised (decision 3); signed. */
    lambda = (v_rim - V) / fmax(fabs(V), m->v_slip_min);
    /* Eq 22: the creep over the wheel speed when driving (|r0*omega_w| > |V|), over
     * the vehicle speed when braking; output only. */
    slip_norm = fabs(v_rim - V) / fmax(fmax(fabs(V), fabs(v_rim)), m->v_slip_min);

    /* Resistances, Eq 2 and Eq 6 to 9. */
    f_roll = m->k0 * s + m->k1 * V;                                   /* Eq 6, decision 7 */
    f_aero = m->k2 * V * fabs(V);                                     /* Eq 7 */
    update_track_forces(m);
    f_grad = m->in.f_grad;                                            /* Eq 8, decision 5 */
    if (m->curve_radius > 0.0) f_curve = m->in.curve_force * s;       /* Eq 9, decision 6 */
    f_res = f_roll + f_aero + f_grad + f_curve;
    f_brake = m->f_brake * s;

    /* Eq 14, total Te. The gear efficiency eta enters the rigid option only (with its
     * gear losses, Eq 1/3/14 literally); the two-DOF dynamics follow Eq 10 as printed,
     * without eta, so their traction force at the rim is Te*ng/r0 (docs/design.md,
     * decision 24). */
    m->f_traction = Te * m->ng * (m->dynamics_option == 1 ? m->eta : 1.0) / m->r0;

    if (m->dynamics_option == 1) {
        /* Rigid: Eq 1 with m_dyn of Eq 3 at slip 0. The contact transmits what the
         * vehicle mass needs; mu is the adhesion this demands. */
        dv = (m->f_traction - f_res - f_brake) / m->m_dyn;
        dw = dv / m->r0 + (V / m->r0 - m->omega_w) / m->rigid_sync_time;
        f_a = m->m_stc * dv + f_res + f_brake;
        mu = m->f_normal > 0.0 ? f_a / m->f_normal : 0.0;
        m->der_e_bearing = 0.0;
        m->der_e_gear = (1.0 - m->eta) * Te * omega_m;
        m->e_kinetic = 0.5 * m->m_dyn * V * V;
    } else {
        mu = burckhardt_mu(curve, lambda);                           /* Eq 12 */
        f_a = mu * m->f_normal;                                       /* Eq 11, decision 1 */
        dv = (f_a - f_res - f_brake) / m->m_stc;
        dw = (Te - m->Bm * m->omega_w - f_a * m->r0 / m->ng) / (m->Jeqv * m->ng); /* Eq 10 */
        m->der_e_bearing = m->Bm * m->omega_w * omega_m;
        m->der_e_gear = 0.0;
        m->e_kinetic = 0.5 * m->m_stc * V * V + 0.5 * m->Jeqv * omega_m * omega_m;
    }

    m->der_v = dv;
    m->der_x = V;
    m->der_omega_w = dw;
    m->der_e_motor_in = Te * omega_m;
    m->der_e_resistance = (f_roll + f_aero + f_curve) * V;
    m->der_e_potential = f_grad * V;
    m->der_e_brake_mech = f_brake * V;
    m->der_e_slip = f_a * (v_rim - V);

    m->a = dv;
    m->omega_m = omega_m;
    m->slip = lambda;
    m->slip_norm = slip_norm;
    m->mu = mu;
    m->lambda_opt = m->in.lambda_opt[curve - m->in.curve];           /* Eq 20 */
    m->mu_opt = m->in.mu_opt[curve - m->in.curve];
    m->f_adhesion = f_a;
    m->f_resistance = f_res;
    m->f_roll = f_roll;
    m->f_aero = f_aero;
    m->f_grad = f_grad;
    m->f_curve = f_curve;
    m->f_brake_applied = f_brake;
    m->torque_total = Te;
    m->p_motor = Te * omega_m;
    m->e_loss = m->e_slip + m->e_bearing + m->e_gear;
}

void model_event_indicators(const ModelData *m, double z[]) {
    (void)m;
    (void)z;
}

bool model_event_update(ModelData *m) {
    (void)m;
    return false; /* no discrete modes: the stiction logic is a smooth band */
}

/* Cr2 that applies at radius R (Eq 9). */
static double cr2_at(const ModelData *m, double R) {
    return R >= m->curve_radius_switch ? m->Cr2_large : m->Cr2_small;
}

const char *model_validate(const ModelData *m, ValueReference vr, double value, char *msg, size_t n) {
    if (vr == VR_curve_radius && value > 0.0 && value <= cr2_at(m, value)) {
        snprintf(msg, n, "curve_radius must be 0 (straight) or exceed Cr2 = %g m of Eq 9 (Roeckl)",
                 cr2_at(m, value));
        return msg;
    }
    if (vr != NUMBER_OF_VARIABLES) return NULL;

    /* Relations between parameters, checked when initialization ends. */
    if (m->l > m->n * m->m) {
        snprintf(msg, n, "l = %d traction sets exceed the n*m = %d wheelsets", m->l, m->n * m->m);
        return msg;
    }
    if (m->Cr2_small >= m->curve_radius_switch || m->Cr2_large >= m->curve_radius_switch) {
        snprintf(msg, n, "Cr2_small = %g m and Cr2_large = %g m must be below curve_radius_switch = %g m",
                 m->Cr2_small, m->Cr2_large, m->curve_radius_switch);
        return msg;
    }
    if (m->curve_radius > 0.0 && m->curve_radius <= cr2_at(m, m->curve_radius)) {
        snprintf(msg, n, "curve_radius = %g m must be 0 (straight) or exceed Cr2 = %g m of Eq 9",
                 m->curve_radius, cr2_at(m, m->curve_radius));
        return msg;
    }
    if (!(m->Jg + m->mr * m->rr * m->rr + (m->Jw + m->Jbr + m->Jx) > 0.0)) {
        snprintf(msg, n, "the wheelset inertia Jeqv is zero (Jw, Jg, Jbr, Jx, mr*rr^2 all 0)");
        return msg;
    }
    return NULL;
}

const char *model_check_state(const ModelData *m, const ModelData *initialized, char *msg, size_t n) {
    /* the adhesion curves follow from the a* parameters (model_init) */
    for (int k = 0; k < 3; k++) {
        const Burckhardt *c = &m->in.curve[k], *expected = &initialized->in.curve[k];
        if (c->a1 != expected->a1 || c->a2 != expected->a2 || c->a3 != expected->a3) {
            snprintf(msg, n, "adhesion curve %d (%g, %g, %g) does not follow from the parameters (%g, %g, %g)", k,
                     c->a1, c->a2, c->a3, expected->a1, expected->a2, expected->a3);
            return msg;
        }
    }
    return NULL;
}
