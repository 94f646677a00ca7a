"""A twin of the VehicleDynamics FMU written in Python for PyPI ``pythonfmu`` (FMI 2.0
Co-Simulation): a stand-in for a vendor's FMU from another toolchain.

It shares nothing with the C sources: the equations, Table 1 values and model options
are written out again here from the paper (Uyulan et al. 2017, Eq 1 to 12, Eq 20,
Table 1) and docs/design.md, decisions 1 to 7, with the same variable names, start values and
defaults as the C model, and the same integrator: fixed-step Dormand-Prince 5(4)
(ode5), each communication step split into equal sub-steps no longer than
``solver_step`` (default 2.5e-4 s, as the C model).

Build:  pythonfmu build -f vehicle_dynamics_twin.py -d OUTDIR   ->  OUTDIR/VehicleDynamics.fmu

pythonfmu 0.7 writes no units and no ModelStructure/InitialUnknowns; ``to_xml`` below
adds both (units as in the C FMU) so that importers that check them accept the twin.
"""
from __future__ import annotations

import math
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real

# ---- Table 1 (mechanical), Burckhardt (Eq 12) and Roeckl (Eq 9) defaults ------------
TABLE1 = dict(
    n=2, m=3, l=4, eta=0.98, ng=6.92, g=9.81, mr=120.0, mw=214.0, mx=157.0, mvb=32000.0,
    mb1=2500.0, mb2=2500.0, mb3=2500.0, mpass=20000.0, mbr=57.0, mg=60.0, Av=9.0,
    rr=0.121, r0=0.34, Jw=148.304, Jg=0.014, Jbr=0.0022, Jx=9.0746,
    k0=1203.4, k1=21.9086, k2=5.184, Bm=2.0,
    a1_dry=0.4048, a2_dry=2.0148, a3_dry=0.0751,
    a1_wet=0.1417, a2_wet=2.0148, a3_wet=0.0263,
    a1_low=0.0405, a2_low=2.0147, a3_low=0.0075,
    curve_radius_switch=350.0, Cr1_large=650.0, Cr2_large=55.0, Cr1_small=500.0, Cr2_small=30.0,
)
PER_UNIT_SCALE = 100.0  # docs/design.md, decision 4: per-unit variant, alpha2 and alpha3 times 100

# Dormand & Prince (1980), 5th-order weights (Simulink's ode5).
C2, C3, C4, C5 = 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9
A21 = 1.0 / 5
A31, A32 = 3.0 / 40, 9.0 / 40
A41, A42, A43 = 44.0 / 45, -56.0 / 15, 32.0 / 9
A51, A52, A53, A54 = 19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729
A61, A62, A63, A64, A65 = 9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656
B1, B3, B4, B5, B6 = 35.0 / 384, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84

# (name, unit, description) of each group of variables, in the C model's order.
INPUTS = [
    ("torque_1", "Real", 0.0, "N.m", "Motor-shaft torque of motor group 1 (negative = electric braking)"),
    ("torque_2", "Real", 0.0, "N.m", "Motor-shaft torque of motor group 2; Te = torque_1 + torque_2 (Eq 10)"),
    ("f_brake", "Real", 0.0, "N", "Mechanical brake force, a magnitude opposing the motion"),
    ("gradient", "Real", 0.0, "permille", "Track gradient, uphill positive"),
    ("curve_radius", "Real", 0.0, "m", "Track curve radius; 0 = straight, otherwise it must exceed Cr2 of Eq 9"),
    ("rail_condition", "Integer", 0, "", "Burckhardt parameters of Table 1: 0 dry, 1 wet, 2 low adhesion"),
]
PARAMETERS = [
    ("solver_step", "Real", 2.5e-4, "s", "Fixed internal step of the Dormand-Prince (ode5) solver"),
    *[(k, "Integer" if k in ("n", "m", "l") else "Real", v, u, d) for k, v, u, d in [
        ("n", TABLE1["n"], "", "Wheelsets per bogie (Table 1)"),
        ("m", TABLE1["m"], "", "Bogies (Table 1)"),
        ("l", TABLE1["l"], "", "Traction sets (motored wheelsets) (Table 1)"),
        ("eta", TABLE1["eta"], "1", "Gear efficiency (Table 1)"),
        ("ng", TABLE1["ng"], "1", "Gear reduction ratio (Table 1)"),
        ("g", TABLE1["g"], "m/s2", "Gravitational acceleration (Table 1)"),
        ("mr", TABLE1["mr"], "kg", "Traction motor mass (Table 1)"),
        ("mw", TABLE1["mw"], "kg", "Wheel mass (Table 1)"),
        ("mx", TABLE1["mx"], "kg", "Axle mass (Table 1)"),
        ("mvb", TABLE1["mvb"], "kg", "Vehicle body mass (Table 1)"),
        ("mb1", TABLE1["mb1"], "kg", "Mass of bogie 1 (Table 1)"),
        ("mb2", TABLE1["mb2"], "kg", "Mass of bogie 2 (Table 1)"),
        ("mb3", TABLE1["mb3"], "kg", "Mass of bogie 3 (Table 1)"),
        ("mpass", TABLE1["mpass"], "kg", "Passenger mass (Table 1)"),
        ("mbr", TABLE1["mbr"], "kg", "Brake system mass per wheelset (Table 1)"),
        ("mg", TABLE1["mg"], "kg", "Gearbox mass per traction set (Table 1)"),
        ("Av", TABLE1["Av"], "m2", "Frontal area (Table 1), informative"),
        ("rr", TABLE1["rr"], "m", "Rotor shaft radius (Table 1)"),
        ("r0", TABLE1["r0"], "m", "Nominal wheel rolling radius (Table 1)"),
        ("Jw", TABLE1["Jw"], "kg.m2", "Total wheel inertia (Table 1 as printed)"),
        ("Jg", TABLE1["Jg"], "kg.m2", "Gear inertia (Table 1)"),
        ("Jbr", TABLE1["Jbr"], "kg.m2", "Brake system inertia (Table 1)"),
        ("Jx", TABLE1["Jx"], "kg.m2", "Axle inertia (Table 1)"),
        ("k0", TABLE1["k0"], "N", "Rolling resistance, constant part (Eq 6)"),
        ("k1", TABLE1["k1"], "N.s/m", "Rolling resistance, speed part (Eq 6)"),
        ("k2", TABLE1["k2"], "N.s2/m2", "Aerodynamic drag coefficient (Eq 7)"),
        ("Bm", TABLE1["Bm"], "N.m.s/rad", "Viscous friction torque coefficient (Eq 10)"),
        *[(f"a{i}_{c}", TABLE1[f"a{i}_{c}"], "1", f"Burckhardt alpha{i}, {c} rail (Table 1)")
          for c in ("dry", "wet", "low") for i in (1, 2, 3)],
        ("curve_radius_switch", TABLE1["curve_radius_switch"], "m", "Radius from which the large-radius Roeckl set applies (Eq 9)"),
        ("Cr1_large", TABLE1["Cr1_large"], "m", "Roeckl Cr1, R >= curve_radius_switch (Eq 9)"),
        ("Cr2_large", TABLE1["Cr2_large"], "m", "Roeckl Cr2, R >= curve_radius_switch (Eq 9)"),
        ("Cr1_small", TABLE1["Cr1_small"], "m", "Roeckl Cr1, R < curve_radius_switch (Eq 9)"),
        ("Cr2_small", TABLE1["Cr2_small"], "m", "Roeckl Cr2, R < curve_radius_switch (Eq 9)"),
    ]],
    ("normal_load_option", "Integer", 0, "", "0 = (l/(n*m))*m_stc*g on the motored axles; 1 = Eq 11 literal m_stc*g*l"),
    ("adhesion_variant", "Integer", 0, "", "0 = Table 1 Burckhardt literal; 1 = per-unit (alpha2, alpha3 times 100)"),
    ("dynamics_option", "Integer", 0, "", "0 = two DOF coupled by adhesion (Eq 10 to 12); 1 = rigid, Eq 1 with m_dyn of Eq 3"),
    ("v_slip_min", "Real", 0.1, "m/s", "Slip denominator max(|V|, v_slip_min) (decision 3)"),
    ("v_stiction", "Real", 0.01, "m/s", "Band of the tanh(V/v_stiction) static-friction regularisation (decision 7)"),
    ("rigid_sync_time", "Real", 0.1, "s", "Rigid option: time constant pulling omega_w to V/r0"),
    ("v_start", "Real", 0.0, "m/s", "Initial vehicle speed V"),
    ("x_start", "Real", 0.0, "m", "Initial distance travelled x"),
    ("omega_w_start", "Real", 0.0, "rad/s", "Initial angular speed of the equivalent motored wheelset"),
]
#: States whose start is calculated from a parameter (initial="calculated").
STARTED_STATES = {"v": "v_start", "x": "x_start", "omega_w": "omega_w_start"}
CALCULATED_PARAMETERS = [
    ("m_stc", "kg", "Total static mass (Eq 4)"),
    ("Jm", "kg.m2", "Total motor inertia mr*rr^2*l/2"),
    ("Jeqv", "kg.m2", "Equivalent inertia at the motor shaft (after Eq 10)"),
    ("m_dyn", "kg", "Effective mass of Eq 3 at slip 0"),
    ("f_normal", "N", "Normal load of the adhesion force (decision 1)"),
    ("tau_creep_min", "s", "Smallest wheel-creep time constant"),
]
STATES = [  # (state, unit, description); v, x, omega_w start at their *_start parameter
    # (initial calculated), the energy integrals at 0 (initial exact, settable)
    ("v", "m/s", "Vehicle speed V (state; starts at v_start)"),
    ("x", "m", "Distance travelled (state; starts at x_start)"),
    ("omega_w", "rad/s", "Angular speed of the equivalent motored wheelset (state; starts at omega_w_start)"),
    ("e_motor_in", "J", "Integral of Te*omega_m"),
    ("e_resistance", "J", "Integral of (f_roll + f_aero + f_curve)*v"),
    ("e_potential", "J", "Integral of f_grad*v"),
    ("e_brake_mech", "J", "Integral of f_brake_applied*v"),
    ("e_slip", "J", "Integral of f_adhesion*(r0*omega_w - v)"),
    ("e_bearing", "J", "Integral of Bm*omega_w*omega_m"),
    ("e_gear", "J", "Integral of (1 - eta)*Te*omega_m (rigid option)"),
]
OUTPUTS = [
    ("a", "m/s2", "Vehicle acceleration dV/dt"),
    ("omega_m", "rad/s", "Motor shaft speed ng*omega_w"),
    ("slip", "1", "Slip of Eq 5, (r0*omega_w - V)/max(|V|, v_slip_min)"),
    ("slip_norm", "1", "Normalised slip of Eq 22"),
    ("mu", "1", "Adhesion coefficient (Eq 12)"),
    ("mu_opt", "1", "Peak adhesion coefficient mu* of the current rail condition"),
    ("lambda_opt", "1", "Optimal slip lambda* of the current rail condition (Eq 20)"),
    ("f_adhesion", "N", "Adhesion force mu*f_normal (Eq 11)"),
    ("f_resistance", "N", "Total resistance (Eq 2)"),
    ("f_roll", "N", "Rolling resistance k0*tanh(V/v_stiction) + k1*V (Eq 6)"),
    ("f_aero", "N", "Aerodynamic drag k2*V*|V| (Eq 7)"),
    ("f_grad", "N", "Gradient force m_stc*g*sin(atan(gradient/1000)) (Eq 8)"),
    ("f_curve", "N", "Curve resistance Cr1/(R - Cr2)*m_stc*g/1000 (Eq 9)"),
    ("f_traction", "N", "Te*ng/r0 (two DOF) or Te*ng*eta/r0 (rigid, Eq 14)"),
    ("f_brake_applied", "N", "f_brake*tanh(V/v_stiction)"),
    ("torque_total", "N.m", "Te = torque_1 + torque_2"),
    ("p_motor", "W", "Te*omega_m"),
    ("e_kinetic", "J", "Kinetic energy"),
    ("e_loss", "J", "e_slip + e_bearing + e_gear"),
]
STATE_NAMES = [s[0] for s in STATES]


def burckhardt_mu(a1, a2, a3, slip):
    """Eq 12, odd in the slip, clamped at 0 beyond its zero crossing (decision 4)."""
    s = abs(slip)
    mu = a1 * (1.0 - math.exp(-a2 * s)) - a3 * s
    if mu < 0.0:
        mu = 0.0
    return -mu if slip < 0.0 else mu


def burckhardt_lambda_opt(a1, a2, a3):
    """Eq 20."""
    return (math.log(a1 * a2) - math.log(a3)) / a2


class VehicleDynamics(Fmi2Slave):
    """Light-rail vehicle longitudinal dynamics (Uyulan et al. 2017, section 2.1), Python twin."""

    author = "traction-cosim tests"
    description = ("Python (pythonfmu) twin of the VehicleDynamics FMU: vehicle mass and equivalent "
                   "motored wheelset coupled by Burckhardt adhesion (Eq 1 to 12), ode5 fixed step")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._units: dict[str, str] = {}
        self._initialized = False
        self._dirty = True
        self._error = ""
        self.time = 0.0

        def reg(name, kind, start, unit, desc, causality, variability, initial):
            setattr(self, name, int(start) if kind == "Integer" else float(start))
            cls = Integer if kind == "Integer" else Real
            getter = self._make_getter(name)
            setter = None
            if causality in (Fmi2Causality.input, Fmi2Causality.parameter) or initial == Fmi2Initial.exact:
                setter = self._make_setter(name, kind)
            self.register_variable(cls(name, causality=causality, variability=variability, initial=initial,
                                       description=desc, getter=getter, setter=setter))
            self._units[name] = unit

        C, V, I = Fmi2Causality, Fmi2Variability, Fmi2Initial
        for name, kind, start, unit, desc in INPUTS:
            reg(name, kind, start, unit, desc, C.input,
                V.discrete if kind == "Integer" else V.continuous, None)
        for name, kind, start, unit, desc in PARAMETERS:
            reg(name, kind, start, unit, desc, C.parameter, V.fixed, I.exact)
        for name, unit, desc in CALCULATED_PARAMETERS:
            reg(name, "Real", 0.0, unit, desc, C.calculatedParameter, V.fixed, I.calculated)
        for name, unit, desc in STATES:
            reg(name, "Real", 0.0, unit, desc, C.output, V.continuous,
                I.calculated if name in STARTED_STATES else I.exact)
        for name, unit, desc in OUTPUTS:
            reg(name, "Real", 0.0, unit, desc, C.output, V.continuous, I.calculated)
        self._init_model()
        self._calculate()

    # ---- variable access: outputs are brought up to date with the inputs on read --------
    def _make_getter(self, name):
        def get():
            if self._dirty:
                self._update()
            return getattr(self, name)
        return get

    def _make_setter(self, name, kind):
        def set_(value):
            setattr(self, name, int(value) if kind == "Integer" else float(value))
            self._dirty = True
        return set_

    def _update(self):
        if not self._initialized:
            self._init_model()
        self._calculate()
        self._dirty = False

    # ---- model -----------------------------------------------------------------------
    def _init_model(self):
        for state, parameter in STARTED_STATES.items():
            setattr(self, state, getattr(self, parameter))
        scale = PER_UNIT_SCALE if self.adhesion_variant == 1 else 1.0
        self._curves = [(getattr(self, f"a1_{c}"), getattr(self, f"a2_{c}") * scale,
                         getattr(self, f"a3_{c}") * scale) for c in ("dry", "wet", "low")]
        n, m, l = self.n, self.m, self.l
        # Eq 4 (the paper's mmotor is the motor mass mr), text after Eq 3 and Eq 10.
        self.m_stc = (self.mpass + self.mvb + n * m * (2.0 * self.mw + self.mx + self.mbr)
                      + (self.mb1 + self.mb2 + self.mb3) + (self.mr + self.mg) * l)
        self.Jm = 0.5 * self.mr * self.rr * self.rr * l
        self.Jeqv = self.Jm + self.Jg + (self.Jw + self.Jbr + self.Jx) / (self.ng * self.ng)
        k = 1.0 / (self.r0 * self.r0)  # Eq 3 at slip 0
        self.m_dyn = self.eta * self.ng * self.ng * self.Jm * k + self.Jw * k + self.m_stc
        # Decision 1 (default) or Eq 11 literal.
        self.f_normal = (self.m_stc * self.g * l if self.normal_load_option == 1
                         else (l / (n * m)) * self.m_stc * self.g)
        dmu0 = max([0.0] + [a1 * a2 - a3 for a1, a2, a3 in self._curves])
        rate = dmu0 * self.f_normal * (self.r0 ** 2 / (self.Jeqv * self.ng ** 2) + 1.0 / self.m_stc)
        self.tau_creep_min = self.v_slip_min / rate if rate > 0.0 else 1e30

    def _check(self):
        R = self.curve_radius
        if R > 0.0:
            cr2 = self.Cr2_large if R >= self.curve_radius_switch else self.Cr2_small
            if R <= cr2:
                return f"curve_radius = {R:g} m must be 0 (straight) or exceed Cr2 = {cr2:g} m of Eq 9"
        if self.l > self.n * self.m:
            return f"l = {self.l} traction sets exceed the n*m = {self.n * self.m} wheelsets"
        return ""

    def _rhs(self, V, w):
        """Derivatives of the 10 states (they depend on v and omega_w only) and the
        algebraic quantities, Eq 1 to 12 and docs/design.md, decisions 1 to 7."""
        Te = self.torque_1 + self.torque_2
        r0, ng = self.r0, self.ng
        omega_m = ng * w
        v_rim = r0 * w
        rc = self.rail_condition
        a1, a2, a3 = self._curves[rc if 0 <= rc <= 2 else 0]
        s = math.tanh(V / self.v_stiction)
        lam = (v_rim - V) / max(abs(V), self.v_slip_min)                        # Eq 5
        f_roll = self.k0 * s + self.k1 * V                                      # Eq 6
        f_aero = self.k2 * V * abs(V)                                           # Eq 7
        f_grad = self.m_stc * self.g * math.sin(math.atan(self.gradient / 1000.0))  # Eq 8
        f_curve = 0.0
        R = self.curve_radius
        if R > 0.0:                                                             # Eq 9
            large = R >= self.curve_radius_switch
            cr1 = self.Cr1_large if large else self.Cr1_small
            cr2 = self.Cr2_large if large else self.Cr2_small
            f_curve = cr1 / (R - cr2) * self.m_stc * self.g / 1000.0 * s
        f_res = f_roll + f_aero + f_grad + f_curve                             # Eq 2
        f_brake = self.f_brake * s
        if self.dynamics_option == 1:   # rigid: Eq 1 with m_dyn of Eq 3
            f_tr = Te * ng * self.eta / r0
            dv = (f_tr - f_res - f_brake) / self.m_dyn
            dw = dv / r0 + (V / r0 - w) / self.rigid_sync_time
            f_a = self.m_stc * dv + f_res + f_brake
            mu = f_a / self.f_normal if self.f_normal > 0.0 else 0.0
            d_bear, d_gear = 0.0, (1.0 - self.eta) * Te * omega_m
        else:                           # two DOF: Newton, Eq 10 to 12
            mu = burckhardt_mu(a1, a2, a3, lam)
            f_a = mu * self.f_normal
            dv = (f_a - f_res - f_brake) / self.m_stc
            dw = (Te - self.Bm * w - f_a * r0 / ng) / (self.Jeqv * ng)
            d_bear, d_gear = self.Bm * w * omega_m, 0.0
        der = (dv, V, dw, Te * omega_m, (f_roll + f_aero + f_curve) * V, f_grad * V,
               f_brake * V, f_a * (v_rim - V), d_bear, d_gear)
        alg = (Te, omega_m, v_rim, lam, mu, f_a, f_roll, f_aero, f_grad, f_curve, f_res, f_brake,
               (a1, a2, a3))
        return der, alg

    def _calculate(self):
        V, w = self.v, self.omega_w
        der, (Te, omega_m, v_rim, lam, mu, f_a, f_roll, f_aero, f_grad, f_curve, f_res, f_brake,
              curve) = self._rhs(V, w)
        self.a = der[0]
        self.omega_m = omega_m
        self.slip = lam
        self.slip_norm = abs(v_rim - V) / max(abs(V), abs(v_rim), self.v_slip_min)  # Eq 22
        self.mu = mu
        self.lambda_opt = burckhardt_lambda_opt(*curve)
        self.mu_opt = burckhardt_mu(*curve, self.lambda_opt)
        self.f_adhesion = f_a
        self.f_resistance = f_res
        self.f_roll, self.f_aero, self.f_grad, self.f_curve = f_roll, f_aero, f_grad, f_curve
        # Eq 14 with the gear efficiency in the rigid option only (docs/design.md,
        # decision 24)
        self.f_traction = Te * self.ng * (self.eta if self.dynamics_option == 1 else 1.0) / self.r0
        self.f_brake_applied = f_brake
        self.torque_total = Te
        self.p_motor = Te * omega_m
        if self.dynamics_option == 1:
            self.e_kinetic = 0.5 * self.m_dyn * V * V
        else:
            self.e_kinetic = 0.5 * self.m_stc * V * V + 0.5 * self.Jeqv * omega_m * omega_m
        self.e_loss = self.e_slip + self.e_bearing + self.e_gear

    def _dopri5_step(self, h):
        """One fixed Dormand-Prince step. The derivatives depend on (v, omega_w) only, so
        only those two are formed at the inner stages; every state gets the 5th-order sum."""
        x0 = [getattr(self, s) for s in STATE_NAMES]
        v0, w0 = x0[0], x0[2]
        rhs = self._rhs
        k1 = rhs(v0, w0)[0]
        k2 = rhs(v0 + h * A21 * k1[0], w0 + h * A21 * k1[2])[0]
        k3 = rhs(v0 + h * (A31 * k1[0] + A32 * k2[0]),
                 w0 + h * (A31 * k1[2] + A32 * k2[2]))[0]
        k4 = rhs(v0 + h * (A41 * k1[0] + A42 * k2[0] + A43 * k3[0]),
                 w0 + h * (A41 * k1[2] + A42 * k2[2] + A43 * k3[2]))[0]
        k5 = rhs(v0 + h * (A51 * k1[0] + A52 * k2[0] + A53 * k3[0] + A54 * k4[0]),
                 w0 + h * (A51 * k1[2] + A52 * k2[2] + A53 * k3[2] + A54 * k4[2]))[0]
        k6 = rhs(v0 + h * (A61 * k1[0] + A62 * k2[0] + A63 * k3[0] + A64 * k4[0] + A65 * k5[0]),
                 w0 + h * (A61 * k1[2] + A62 * k2[2] + A63 * k3[2] + A64 * k4[2] + A65 * k5[2]))[0]
        for i, s in enumerate(STATE_NAMES):
            setattr(self, s, x0[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]))

    # ---- FMI -------------------------------------------------------------------------
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = start_time

    def exit_initialization_mode(self):
        self._error = self._check()
        if self._error:
            self.log("ExitInitializationMode: inconsistent parameters: " + self._error)
        self._init_model()
        self._initialized = True
        self._calculate()
        self._dirty = False

    def do_step(self, current_time, step_size):
        if self._error or not step_size > 0.0:
            return False
        err = self._check()
        if err:
            self.log("DoStep: " + err)
            return False
        if self._dirty:
            self._update()
        saved = [getattr(self, s) for s in STATE_NAMES]
        n = max(1, math.ceil(step_size / self.solver_step - 1e-9))  # equal sub-steps <= solver_step
        dt = step_size / n
        for _ in range(n):
            self._dopri5_step(dt)
        self.time = current_time + step_size
        self._calculate()
        self._dirty = False
        if not all(math.isfinite(getattr(self, s)) for s in STATE_NAMES):
            self.log(f"a state became non-finite at t={self.time:.9g}: the step was rejected "
                     "(try a smaller solver_step)")
            for s, val in zip(STATE_NAMES, saved):
                setattr(self, s, val)
            self._calculate()
            return False
        return True

    # ---- modelDescription.xml: units and InitialUnknowns, which pythonfmu 0.7 omits ------
    def to_xml(self, model_options=None):
        root = super().to_xml(model_options or {})
        units = sorted({u for u in self._units.values() if u})
        unit_defs = Element("UnitDefinitions")
        for u in units:
            SubElement(unit_defs, "Unit", attrib={"name": u})
        # FMI 2.0 element order: ... UnitDefinitions, TypeDefinitions, LogCategories, ...
        children = list(root)
        pos = next(i for i, c in enumerate(children) if c.tag in ("LogCategories", "DefaultExperiment", "ModelVariables"))
        root.insert(pos, unit_defs)
        index = {}
        for i, sv in enumerate(root.find("ModelVariables")):
            name = sv.get("name")
            index[name] = i + 1
            unit = self._units.get(name)
            typ = sv[0]
            if unit and typ.tag == "Real":
                typ.set("unit", unit)
        structure = root.find("ModelStructure")
        init = SubElement(structure, "InitialUnknowns")
        calculated = [n for n, _, _ in CALCULATED_PARAMETERS] + [n for n, _, _ in OUTPUTS] + list(STARTED_STATES)
        for i in sorted(index[n] for n in calculated):
            SubElement(init, "Unknown", attrib={"index": str(i)})
        return root
