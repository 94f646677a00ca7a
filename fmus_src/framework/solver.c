/* Fixed-step Dormand-Prince 5(4) (Simulink's ode5), used by the Co-Simulation
 * interface (solver.h). */
#include "solver.h"

/* Butcher tableau of Dormand & Prince (1980), 5th-order weights. */
static const double C2 = 1.0 / 5, C3 = 3.0 / 10, C4 = 4.0 / 5, C5 = 8.0 / 9;
static const double A21 = 1.0 / 5;
static const double A31 = 3.0 / 40, A32 = 9.0 / 40;
static const double A41 = 44.0 / 45, A42 = -56.0 / 15, A43 = 32.0 / 9;
static const double A51 = 19372.0 / 6561, A52 = -25360.0 / 2187, A53 = 64448.0 / 6561,
                    A54 = -212.0 / 729;
static const double A61 = 9017.0 / 3168, A62 = -355.0 / 33, A63 = 46732.0 / 5247,
                    A64 = 49.0 / 176, A65 = -5103.0 / 18656;
static const double B1 = 35.0 / 384, B3 = 500.0 / 1113, B4 = 125.0 / 192,
                    B5 = -2187.0 / 6784, B6 = 11.0 / 84;

static void load_derivatives(ModelData *m, double k[], RightHandSide f, void *context) {
    f(m, context);
    for (int i = 0; i < NX; i++) k[i] = REAL_AT(m, DERIVATIVE_OFFSET[i]);
}

static void set_states(ModelData *m, const double x[]) {
    for (int i = 0; i < NX; i++) REAL_AT(m, STATE_OFFSET[i]) = x[i];
}

void solver_dopri5_step(ModelData *m, double h, bool derivatives_current, RightHandSide f, void *context) {
    enum { N = NX > 0 ? NX : 1 };
    double x0[N], xs[N], k1[N], k2[N], k3[N], k4[N], k5[N], k6[N];
    const double t0 = m->time;
    int i;

    for (i = 0; i < NX; i++) x0[i] = REAL_AT(m, STATE_OFFSET[i]);

    /* First same as last: the derivatives the caller computed at the end of the
     * previous step (Dormand-Prince's 7th stage, f(t0, x0)) are the first stage. */
    if (derivatives_current)
        for (i = 0; i < NX; i++) k1[i] = REAL_AT(m, DERIVATIVE_OFFSET[i]);
    else
        load_derivatives(m, k1, f, context);
    for (i = 0; i < NX; i++) xs[i] = x0[i] + h * A21 * k1[i];
    m->time = t0 + C2 * h; set_states(m, xs); load_derivatives(m, k2, f, context);
    for (i = 0; i < NX; i++) xs[i] = x0[i] + h * (A31 * k1[i] + A32 * k2[i]);
    m->time = t0 + C3 * h; set_states(m, xs); load_derivatives(m, k3, f, context);
    for (i = 0; i < NX; i++) xs[i] = x0[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
    m->time = t0 + C4 * h; set_states(m, xs); load_derivatives(m, k4, f, context);
    for (i = 0; i < NX; i++)
        xs[i] = x0[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
    m->time = t0 + C5 * h; set_states(m, xs); load_derivatives(m, k5, f, context);
    for (i = 0; i < NX; i++)
        xs[i] = x0[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
    m->time = t0 + h; set_states(m, xs); load_derivatives(m, k6, f, context);
    for (i = 0; i < NX; i++)
        xs[i] = x0[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
    set_states(m, xs);
}
