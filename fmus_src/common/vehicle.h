/* Mechanical parameters of the light-rail vehicle (paper Table 1) and the derived
 * masses and inertias of Eq 3, Eq 4 and Eq 10. Shared by VehicleDynamics (which
 * integrates the vehicle and wheelset) and SlipController (which needs Jeqv and r0
 * for Eq 19 and Eq 21). Keep these names stable: other models include this file.
 *
 * Reading of the text after Eq 3 (the extracted text loses the fraction bars):
 *   Jm = (1/2)*mr*rr^2*l   total motor (rotor) inertia, l rotors as solid cylinders
 *   Jw = mw*r0^2*n*m       total wheelset inertia; Table 1 prints Jw = 148.304 kg.m2,
 *                          the formula gives 148.4304 (a dropped digit): the
 *                          parameter default is the printed Table 1 value. */
#ifndef TRACTION_VEHICLE_H
#define TRACTION_VEHICLE_H

/* Table 1, mechanical parameters. */
#define VEHICLE_N 2            /* wheelsets per bogie */
#define VEHICLE_M 3            /* bogies */
#define VEHICLE_L 4            /* traction sets (motored axles) */
#define VEHICLE_ETA 0.98       /* gear efficiency [1] */
#define VEHICLE_NG 6.92        /* gear reduction ratio [1] */
#define VEHICLE_G 9.81         /* gravitational acceleration [m/s2] */
#define VEHICLE_MR 120.0       /* traction motor (rotor) mass [kg] */
#define VEHICLE_MW 214.0       /* wheel mass [kg] */
#define VEHICLE_MX 157.0       /* axle mass [kg] */
#define VEHICLE_MVB 32000.0    /* vehicle body mass [kg] */
#define VEHICLE_MB1 2500.0     /* bogie masses [kg] */
#define VEHICLE_MB2 2500.0
#define VEHICLE_MB3 2500.0
#define VEHICLE_MPASS 20000.0  /* passenger mass [kg] */
#define VEHICLE_MBR 57.0       /* brake system mass per wheelset [kg] */
#define VEHICLE_MG 60.0        /* gearbox mass [kg] */
#define VEHICLE_AV 9.0         /* frontal area [m2] */
#define VEHICLE_RR 0.121       /* rotor shaft radius [m] */
#define VEHICLE_R0 0.34        /* nominal wheel rolling radius [m] */
#define VEHICLE_JW 148.304     /* total wheel inertia [kg.m2] (Table 1 as printed) */
#define VEHICLE_JG 0.014       /* gear inertia [kg.m2] */
#define VEHICLE_JBR 0.0022     /* brake system inertia [kg.m2] */
#define VEHICLE_JX 9.0746      /* axle inertia [kg.m2] */
#define VEHICLE_K0 1203.4      /* rolling resistance, constant part [N] (Eq 6) */
#define VEHICLE_K1 21.9086     /* rolling resistance, speed part [N.s/m] (Eq 6) */
#define VEHICLE_K2 5.184       /* aerodynamic drag [N.s2/m2] (Eq 7) */
#define VEHICLE_BM 2.0         /* viscous friction of the wheelset drive [N.m.s/rad] (Eq 10) */

/* Röckl curve resistance (Eq 9), in N per kN of weight (docs/design.md, decision 6). */
#define VEHICLE_CURVE_R_SWITCH 350.0 /* radius [m] separating the two Röckl sets */
#define VEHICLE_CR1_LARGE 650.0      /* R >= 350 m */
#define VEHICLE_CR2_LARGE 55.0
#define VEHICLE_CR1_SMALL 500.0      /* R < 350 m */
#define VEHICLE_CR2_SMALL 30.0

/* Derived Table 1 values as constant expressions, for start values (a variable
 * table's start column cannot call the functions below): Eq 4 and the equivalent
 * inertia after Eq 10, Jeqv = mr*rr^2*l/2 + Jg + (Jw + Jbr + Jx)/ng^2. */
#define VEHICLE_M_STC_TABLE1 (VEHICLE_MPASS + VEHICLE_MVB + VEHICLE_N * VEHICLE_M * (2.0 * VEHICLE_MW + VEHICLE_MX + VEHICLE_MBR) + \
                              (VEHICLE_MB1 + VEHICLE_MB2 + VEHICLE_MB3) + (VEHICLE_MR + VEHICLE_MG) * VEHICLE_L)
#define VEHICLE_JEQV_TABLE1 (0.5 * VEHICLE_MR * VEHICLE_RR * VEHICLE_RR * VEHICLE_L + VEHICLE_JG + \
                             (VEHICLE_JW + VEHICLE_JBR + VEHICLE_JX) / (VEHICLE_NG * VEHICLE_NG))

/* Eq 4: total static mass. The paper's "mmotor" is the motor mass mr of Table 1. */
static inline double vehicle_m_stc(double mpass, double mvb, double n, double m, double mw,
                                   double mx, double mbr, double mb1, double mb2, double mb3,
                                   double mr, double mg, double l) {
    return mpass + mvb + n * m * (2.0 * mw + mx + mbr) + (mb1 + mb2 + mb3) + (mr + mg) * l;
}

/* Text after Eq 3: total motor inertia of the l rotors, Jm = mr*rr^2*l/2. */
static inline double vehicle_Jm(double mr, double rr, double l) {
    return 0.5 * mr * rr * rr * l;
}

/* Text after Eq 3: total wheel inertia from the masses, Jw = mw*r0^2*n*m (148.43 kg.m2
 * with Table 1; the printed Table 1 value VEHICLE_JW = 148.304 is the default). */
static inline double vehicle_Jw(double mw, double r0, double n, double m) {
    return mw * r0 * r0 * n * m;
}

/* Text after Eq 10: inertia referred to the motor shaft,
 * Jeqv = Jm + Jg + (Jw + Jbr + Jx)/ng^2. */
static inline double vehicle_Jeqv(double Jm, double Jg, double Jw, double Jbr, double Jx,
                                  double ng) {
    return Jm + Jg + (Jw + Jbr + Jx) / (ng * ng);
}

/* Eq 3: effective (dynamic) mass at slip lambda,
 * m_dyn = eta*ng^2*Jm/((1-lambda)^2*r0^2) + Jw/((1-lambda)^2*r0^2) + m_stc. */
static inline double vehicle_m_dyn(double m_stc, double Jm, double Jw, double eta, double ng,
                                   double r0, double lambda) {
    const double k = 1.0 / ((1.0 - lambda) * (1.0 - lambda) * r0 * r0);
    return eta * ng * ng * Jm * k + Jw * k + m_stc;
}

/* Table 1 values of the derived quantities (for models that do not carry every
 * mechanical parameter, e.g. SlipController). */
static inline double vehicle_Jm_default(void) {
    return vehicle_Jm(VEHICLE_MR, VEHICLE_RR, VEHICLE_L);
}

static inline double vehicle_Jeqv_default(void) {
    return vehicle_Jeqv(vehicle_Jm_default(), VEHICLE_JG, VEHICLE_JW, VEHICLE_JBR, VEHICLE_JX,
                        VEHICLE_NG);
}

static inline double vehicle_m_stc_default(void) {
    return vehicle_m_stc(VEHICLE_MPASS, VEHICLE_MVB, VEHICLE_N, VEHICLE_M, VEHICLE_MW,
                         VEHICLE_MX, VEHICLE_MBR, VEHICLE_MB1, VEHICLE_MB2, VEHICLE_MB3,
                         VEHICLE_MR, VEHICLE_MG, VEHICLE_L);
}

#endif
