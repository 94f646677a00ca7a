/* Burckhardt adhesion curve (paper Eq 12), its optimum (Eq 20) and the Table 1
 * parameters for dry, wet and low-adhesion rail. Shared by VehicleDynamics (which
 * applies the curve) and SlipController (which needs the optimal slip). */
#ifndef TRACTION_BURCKHARDT_H
#define TRACTION_BURCKHARDT_H

#include <math.h>

/* Table 1. */
#define BURCKHARDT_A1_DRY 0.4048
#define BURCKHARDT_A2_DRY 2.0148
#define BURCKHARDT_A3_DRY 0.0751
#define BURCKHARDT_A1_WET 0.1417
#define BURCKHARDT_A2_WET 2.0148
#define BURCKHARDT_A3_WET 0.0263
#define BURCKHARDT_A1_LOW 0.0405
#define BURCKHARDT_A2_LOW 2.0147
#define BURCKHARDT_A3_LOW 0.0075

/* docs/design.md, decision 4: the per-unit variant multiplies a2 and a3 by 100, which moves
 * the optimum to about 1.2 % creep and keeps the peak mu. */
#define BURCKHARDT_PER_UNIT_SCALE 100.0

typedef struct {
    double a1, a2, a3;
} Burckhardt;

/* Eq 12 with the curve clamped at 0 beyond its zero crossing (docs/design.md, decision 4);
 * odd in the slip. */
static inline double burckhardt_mu(const Burckhardt *p, double slip) {
    const double s = fabs(slip);
    double mu = p->a1 * (1.0 - exp(-p->a2 * s)) - p->a3 * s;
    if (mu < 0.0) mu = 0.0;
    return slip < 0.0 ? -mu : mu;
}

/* Eq 20: slip of the curve's maximum, lambda* = (ln(a1*a2) - ln(a3))/a2. */
static inline double burckhardt_lambda_opt(const Burckhardt *p) {
    return (log(p->a1 * p->a2) - log(p->a3)) / p->a2;
}

/* Peak adhesion coefficient mu* = mu(lambda*). */
static inline double burckhardt_mu_opt(const Burckhardt *p) {
    return burckhardt_mu(p, burckhardt_lambda_opt(p));
}

#endif
