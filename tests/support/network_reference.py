"""Independent references for the TractionNetwork tests: a dense numpy nodal solve of the
same line (contact line per track, one shared rail, substations tying the tracks'
contact lines at their busbar), written without the FMU's node grouping, band storage or
active-set iteration, and the FMU driven through fmpy.

A case is a dict: line parameters (the FMU's names) plus ``substations`` (list of dicts
with position, voltage, resistance, reversible, in_service) and ``trains`` (list of dicts
with x, track, i or p)."""
from __future__ import annotations

import itertools

import numpy as np

from tests.support.fmu_exercise import Loaded

LINE_KEYS = ("line_length", "n_tracks", "r_contact", "r_rail", "train_mode", "u_limit", "u_min1", "u_max1", "thevenin")


class Network:
    """A TractionNetwork Co-Simulation instance set up for one case."""

    def __init__(self, fmu: Loaded, case: dict, name: str = "net"):
        self.fmu, self.case = fmu, case
        s = self.s = fmu.slave(name)
        s.instantiate()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        params = {k: case[k] for k in LINE_KEYS if k in case}
        params["n_substations"] = len(case["substations"])
        params["n_trains"] = len(case["trains"])
        for k, sub in enumerate(case["substations"], start=1):
            for key in ("position", "voltage", "resistance", "reversible", "in_service"):
                if key in sub:
                    params[f"substation_{k}_{key}"] = sub[key]
        fmu.set_values(s, params)
        self.set_trains(case["trains"])
        s.exitInitializationMode()
        self.time = 0.0

    def set_trains(self, trains: list[dict]) -> None:
        values = {}
        for i, t in enumerate(trains, start=1):
            values[f"x_{i}"] = t["x"]
            values[f"track_{i}"] = t.get("track", 1)
            values[f"active_{i}"] = t.get("active", True)
            values[f"i_{i}"] = t.get("i", 0.0)
            values[f"p_{i}"] = t.get("p", 0.0)
        # (a twin may leave out inputs the case does not use, e.g. track and p)
        self.fmu.set_values(self.s, {k: v for k, v in values.items() if k in self.fmu.vars})

    def get(self, names: list[str]) -> np.ndarray:
        return np.array(self.s.getReal([self.fmu.vr(n) for n in names]))

    def result(self) -> dict:
        nt, ns = len(self.case["trains"]), len(self.case["substations"])
        out = {key: self.get([f"{key}_{i}" for i in range(1, nt + 1)])
               for key in ("u", "i_line", "p_line", "p_brake_resistor")}
        for key in ("i_substation", "u_substation", "p_substation"):
            out[key] = self.get([f"{key}_{k}" for k in range(1, ns + 1)])
        line = ("p_substations", "p_trains", "p_traction", "p_brake_resistors", "p_loss_conductors",
                "p_loss_substations")
        out.update(zip(line, self.get(list(line))))
        out["converged"] = self.s.getBoolean([self.fmu.vr("converged")])[0]
        out["solver_iterations"] = self.s.getInteger([self.fmu.vr("solver_iterations")])[0]
        return out

    def step(self, h: float) -> None:
        self.s.doStep(self.time, h)
        self.time += h

    def close(self) -> None:
        self.s.terminate()
        self.s.freeInstance()


# ---- the dense reference -------------------------------------------------------------

def _positions(case: dict) -> list[float]:
    xs = [s["position"] for s in case["substations"] if s.get("in_service", True)]
    xs += [t["x"] for t in case["trains"] if t.get("active", True)]
    return sorted(set(xs))


def network_matrix(case: dict):
    """Nodal conductance matrix of the conductors alone, and the node numbering.

    Every position gets a rail node and one contact node per track; the contact nodes of
    the tracks at an in-service substation are one node (the busbar). Rail node 0 is the
    reference (its row and column are dropped)."""
    xs = _positions(case)
    nt = case.get("n_tracks", 1)
    bus_at = {s["position"] for s in case["substations"] if s.get("in_service", True)}
    index = {}
    n = 0
    for x in xs:
        index[("r", x)] = n
        n += 1
        if x in bus_at or nt == 1:
            for t in range(1, nt + 1):
                index[("c", t, x)] = n
            n += 1
        else:
            for t in range(1, nt + 1):
                index[("c", t, x)] = n
                n += 1
    G = np.zeros((n, n))

    def branch(a, b, g):
        G[a, a] += g
        G[b, b] += g
        G[a, b] -= g
        G[b, a] -= g

    for x0, x1 in zip(xs, xs[1:]):
        d_km = (x1 - x0) / 1000.0
        branch(index[("r", x0)], index[("r", x1)], 1.0 / (case.get("r_rail", 0.018) * d_km))
        for t in range(1, nt + 1):
            branch(index[("c", t, x0)], index[("c", t, x1)], 1.0 / (case.get("r_contact", 0.131) * d_km))
    return G, index, xs


def port_terminals(case: dict, index: dict):
    subs = [(index[("c", 1, s["position"])], index[("r", s["position"])])
            for s in case["substations"] if s.get("in_service", True)]
    trains = [(index[("c", t.get("track", 1), t["x"])], index[("r", t["x"])])
              for t in case["trains"] if t.get("active", True)]
    return subs, trains


def voltages_from_currents(case: dict, i_sub: np.ndarray, i_train: np.ndarray) -> dict:
    """Kirchhoff: the node voltages the conductors alone give for these port currents
    (in-service substations and active trains in case order; the currents must sum to
    zero), as the port voltages of the substations and trains and the conductor losses."""
    G, index, xs = network_matrix(case)
    subs, trains = port_terminals(case, index)
    s = np.zeros(G.shape[0])
    for (c, r), i in zip(subs, i_sub):
        s[c] += i
        s[r] -= i
    for (c, r), i in zip(trains, i_train):
        s[c] -= i
        s[r] += i
    # the contact lines and the rail are joined only through the ports: two components,
    # each with its own free potential (least squares picks one solution of the
    # consistent singular system)
    v = np.linalg.lstsq(G, s, rcond=None)[0]
    return {"u_sub": np.array([v[c] - v[r] for c, r in subs]),
            "u_train": np.array([v[c] - v[r] for c, r in trains]),
            "loss": float(v @ G @ v), "residual": float(abs(s.sum()))}


def solve_current_mode(case: dict) -> dict:
    """Current mode by enumeration: for every conducting set of the diode substations,
    solve the linear network and keep the set whose solution satisfies every condition
    (conducting: current >= 0; blocking: busbar at or above the no-load voltage). Returns
    the pantograph and busbar voltages and substation currents; raises if not exactly
    one set qualifies (the solution of a resistive network with ideal diodes is unique)."""
    G0, index, xs = network_matrix(case)
    subs_in = [s for s in case["substations"] if s.get("in_service", True)]
    subs, trains = port_terminals(case, index)
    i_tr = np.array([t.get("i", 0.0) for t in case["trains"] if t.get("active", True)])
    fixed = [k for k, s in enumerate(subs_in) if s.get("reversible", False)]
    free = [k for k in range(len(subs_in)) if k not in fixed]
    found = []
    for pattern in itertools.product((0, 1), repeat=len(free)):
        on = set(fixed) | {k for k, b in zip(free, pattern) if b}
        G = G0.copy()
        s = np.zeros(G.shape[0])
        for k in on:
            c, r = subs[k]
            g = 1.0 / subs_in[k]["resistance"]
            G[c, c] += g
            G[r, r] += g
            G[c, r] -= g
            G[r, c] -= g
            s[c] += g * subs_in[k]["voltage"]
            s[r] -= g * subs_in[k]["voltage"]
        for (c, r), i in zip(trains, i_tr):
            s[c] -= i
            s[r] += i
        try:
            v = np.zeros(G.shape[0])
            v[1:] = np.linalg.solve(G[1:, 1:], s[1:])
        except np.linalg.LinAlgError:
            continue
        if abs(s.sum() - 0.0) > 1e-9 and len(on) == 0:
            continue
        u_sub = np.array([v[c] - v[r] for c, r in subs])
        i_sub = np.array([(subs_in[k]["voltage"] - u_sub[k]) / subs_in[k]["resistance"] if k in on else 0.0
                          for k in range(len(subs_in))])
        tol = 1e-9 * max(1.0, float(np.abs(i_tr).sum()))
        ok = all(i_sub[k] >= -tol for k in on if k not in fixed) and \
            all(u_sub[k] >= subs_in[k]["voltage"] - 1e-9 for k in range(len(subs_in)) if k not in on)
        # with no source conducting the injections must balance on their own
        if ok and (on or abs(i_tr.sum()) < 1e-12):
            found.append({"u_train": np.array([v[c] - v[r] for c, r in trains]), "u_sub": u_sub, "i_sub": i_sub})
    if len(found) != 1:
        raise AssertionError(f"{len(found)} diode patterns satisfy the conditions (expected exactly 1)")
    return found[0]


CLAMP_BAND = 0.01  # V: the regenerating train's power falls from p to 0 over this above u_max1


def train_law(case: dict, p: float, u: float) -> float:
    """Current a train demanding p draws at pantograph voltage u (power mode): full power
    above u_limit, linearly limited to 0 at u_min1; regenerating: p/u below u_max1 (held
    at p/u_min1 below u_min1), and at u_max1 the braking chopper's clamp: the power fed
    p (1 - s), s = (u - u_max1)/CLAMP_BAND, the resistor taking the rest."""
    u_limit, u_min1, u_max1 = case.get("u_limit", 650.0), case.get("u_min1", 500.0), case.get("u_max1", 900.0)
    if p >= 0:
        if u >= u_limit:
            return p / u
        if u > u_min1:
            return p * (u - u_min1) / (u_limit - u_min1) / u
        return 0.0
    if u < u_min1:
        return p / u_min1
    if u < u_max1:
        return p / u
    return p * (1.0 - (u - u_max1) / CLAMP_BAND) / u
