"""Paper scenario 2 (Fig 14-18): the super-twisting slip controller (Eq 19-21) drives
the wheelset from V(0) = 10.5 m/s, omega_w(0) = 50 rad/s through dry, wet (10 s) and
low (20 s) rail. Expected values come from Eq 12 and Eq 20 with Table 1, computed
here; plus the master's properties on this two-FMU system (Jacobi vs Gauss-Seidel,
step halving, multi-rate, Model Exchange, swapping in a copied FMU)."""
from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

import orchestrator
from orchestrator import fmu_path
from orchestrator.scenario import builtin_scenarios

#: Table 1: Burckhardt (alpha1, alpha2, alpha3) per rail condition, Eq 12
TABLE1 = {0: (0.4048, 2.0148, 0.0751), 1: (0.1417, 2.0148, 0.0263), 2: (0.0405, 2.0147, 0.0075)}
WINDOWS = {0: (0.0, 10.0), 1: (10.0, 20.0), 2: (20.0, 30.0)}


def lambda_star(a1, a2, a3):
    """Eq 20."""
    return (math.log(a1 * a2) - math.log(a3)) / a2


def mu_of(lam, a1, a2, a3):
    """Eq 12, lambda >= 0."""
    return a1 * (1.0 - math.exp(-a2 * lam)) - a3 * lam


@pytest.fixture(scope="module")
def paper2(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper2")
    return orchestrator.run("paper2", out_dir=out, csv=True)


def window(result, cond, settle_s):
    """Rows of a rail-condition window after settle_s seconds in it."""
    t0, t1 = WINDOWS[cond]
    d = result.data
    return d[(d.index >= t0 + settle_s) & (d.index < t1)]


def test_paper2_records_every_5th_step_to_30_s(paper2):
    """30 s at 1 ms recorded every 5 steps (the scenario's decimation): rows at
    t = 0, 0.005, ..., 30 s, 6001 of them; it starts where the scenario says."""
    assert paper2.complete, paper2.error
    assert paper2.summary["complete"] is True
    assert paper2.data.index.to_numpy() == pytest.approx(np.arange(30_000 // 5 + 1) * 0.005, abs=1e-9)
    assert paper2.data["vehicle.v"].iloc[0] == 10.5 and paper2.data["vehicle.omega_w"].iloc[0] == 50.0


@pytest.mark.parametrize("cond", [0, 1, 2], ids=["dry", "wet", "low"])
def test_slip_converges_to_optimal_slip(paper2, cond):
    """Fig 17: the slip of Eq 5 converges to lambda* in each window: within 1 % of
    lambda* over the window's last 3 s, within 0.3 % at its end, and the error shrinks
    through the window. (On the flat top of the curve 1 % in slip is 0.01 % in mu;
    the controller tracks the ramp of (1 + lambda*) V / r0 with a slowly vanishing lag.)"""
    lam_opt = lambda_star(*TABLE1[cond])
    late = window(paper2, cond, settle_s=7.0)
    slip = late["vehicle.slip"].to_numpy()
    assert np.all(np.abs(slip - lam_opt) < 0.01 * lam_opt), (slip.min(), slip.max(), lam_opt)
    assert abs(slip[-1] - lam_opt) < 0.003 * lam_opt
    err = np.abs(window(paper2, cond, settle_s=1.0)["vehicle.slip"].to_numpy() - lam_opt)
    assert err[-1] < 0.5 * err[0]
    assert late["controller.lambda_opt"].to_numpy() == pytest.approx(lam_opt, rel=1e-6)


@pytest.mark.parametrize("cond", [0, 1, 2], ids=["dry", "wet", "low"])
def test_adhesion_reaches_its_maximum(paper2, cond):
    """Fig 15/18: mu converges to the neighbourhood of mu* = mu(lambda*)."""
    a = TABLE1[cond]
    mu_star = mu_of(lambda_star(*a), *a)
    mu = window(paper2, cond, settle_s=3.0)["vehicle.mu"].to_numpy()
    assert np.all(mu > 0.999 * mu_star) and np.all(mu <= mu_star * (1 + 1e-9)), (mu.min(), mu_star)


def test_vehicle_accelerates_with_the_peak_adhesion_force(paper2):
    """Eq 10/11 with decision 1: dV/dt = (mu* F_N - F_R)/m_stc; F_N = (l/(n m)) m_stc g."""
    d = paper2.data
    w = window(paper2, 0, settle_s=3.0)
    a = TABLE1[0]
    mu_star = mu_of(lambda_star(*a), *a)
    m_stc = 20000 + 32000 + 2 * 3 * (2 * 214 + 157 + 57) + 3 * 2500 + (120 + 60) * 4  # Eq 4, Table 1
    f_n = 4 / 6 * m_stc * 9.81
    v = w["vehicle.v"].to_numpy()
    f_res = 1203.4 + 21.9086 * v + 5.184 * v ** 2  # Eq 6, 7 (straight, level)
    expected = (mu_star * f_n - f_res) / m_stc
    assert w["vehicle.a"].to_numpy() == pytest.approx(expected, rel=2e-3)
    assert d["vehicle.v"].iloc[0] == pytest.approx(10.5)
    assert d["vehicle.omega_w"].iloc[0] == pytest.approx(50.0)


def test_summary_slip_statistics(paper2):
    s = paper2.summary["slip_by_rail_condition"]
    assert list(s) == ["dry", "wet", "low"]
    for cond, name in ((0, "dry"), (1, "wet"), (2, "low")):
        assert s[name]["duration_s"] == pytest.approx(10.0, abs=0.01)
        assert s[name]["slip_end"] == pytest.approx(lambda_star(*TABLE1[cond]), rel=0.01)


def test_outputs_written(paper2):
    """The files hold the run: the Parquet table is the result's table, the CSV (asked
    for) the same numbers, each read back to the same double, summary.json the
    summary (and the columns' units), and the scenario's figures 14 to 18 are
    PNGs of the drawn size."""
    import pandas as pd
    from orchestrator.traction.figures import FIGURE_FILES
    out = paper2.out_dir
    assert not (out / "INCOMPLETE").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert {k: v for k, v in summary.items() if k != "units"} == json.loads(json.dumps(paper2.summary))
    assert summary["units"]["vehicle.v"] == "m/s" and summary["units"]["controller.torque_ref"] == "N.m"
    back = pd.read_parquet(out / "results.parquet")
    import pyarrow.parquet as pq
    assert json.loads(pq.read_schema(out / "results.parquet").metadata[b"units"]) == summary["units"]
    assert list(back.columns) == list(paper2.data.columns)
    assert np.array_equal(back.to_numpy(), paper2.data.to_numpy())
    assert np.array_equal(back.index.to_numpy(), paper2.data.index.to_numpy())
    csv = pd.read_csv(out / "results.csv", index_col=0)
    assert list(csv.columns) == list(paper2.data.columns)
    assert np.array_equal(csv.to_numpy(), paper2.data.to_numpy())
    assert np.array_equal(csv.index.to_numpy(), paper2.data.index.to_numpy())
    for n in (14, 15, 16, 17, 18):
        head = (out / FIGURE_FILES[n]).read_bytes()[:24]
        assert head[:8] == b"\x89PNG\r\n\x1a\n", n
        assert (int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")) == (880, 495), n


# -- master properties ----------------------------------------------------------------------

def max_rel_diff(a, b, col):
    x, y = a.data[col].to_numpy(), b.data[col].to_numpy()
    n = min(len(x), len(y))
    return float(np.max(np.abs(x[:n] - y[:n])) / np.max(np.abs(x[:n])))


#: Jacobi against Gauss-Seidel over the 30 s, measured on these runs (max_rel_diff
#: printed): v 3.2e-6, omega_w 3.2e-4, slip 1.8e-3, torque 6.5e-3 (its largest
#: differences in the first milliseconds, where Jacobi feeds the controller one step
#: older speeds); tolerances 1.5 to 3 times those
JACOBI_TOLERANCES = {"vehicle.v": 1e-5, "vehicle.omega_w": 1e-3, "vehicle.slip": 5e-3, "controller.torque_ref": 1e-2}
#: 1 ms against 0.5 ms at common times, measured: v 7.7e-7, omega_w 7.7e-5, slip 4.5e-4,
#: torque 1.5e-3; tolerances 3 to 4.5 times those
HALVING_TOLERANCES = {"vehicle.v": 3e-6, "vehicle.omega_w": 3e-4, "vehicle.slip": 2e-3, "controller.torque_ref": 5e-3}


def test_jacobi_and_gauss_seidel_agree(paper2):
    jac = orchestrator.run("paper2", algorithm="jacobi")
    assert jac.complete
    for col, tol in JACOBI_TOLERANCES.items():
        assert max_rel_diff(paper2, jac, col) < tol, col


def test_halving_the_step_changes_little(paper2):
    fine = orchestrator.run("paper2", step_s=5e-4, overrides=None)
    assert fine.complete
    # fine records every 5 steps of 0.5 ms: compare at the coarse run's times
    f = fine.data.reindex(paper2.data.index, method="nearest", tolerance=1e-9)
    for col, tol in HALVING_TOLERANCES.items():
        x, y = paper2.data[col].to_numpy(), f[col].to_numpy()
        ok = ~np.isnan(y)
        assert ok.sum() > 0.9 * len(x)
        assert np.max(np.abs(x[ok] - y[ok])) / np.max(np.abs(x)) < tol, col


def scenario_doc(name="paper2"):
    return json.loads(builtin_scenarios()[name].read_text())


def test_multi_rate_controller(paper2, tmp_path):
    """The controller communicating every 5 base steps gives the same slip story, and
    its held torque differs from the single-rate run's: measured 9.8 % of the largest
    torque (max_rel_diff printed), 6.6e-6 on v; required at least 1 % and at most
    3e-5. (The sample-and-hold itself is checked step by step against a hand-written
    master in test_master_reference.py.)"""
    doc = scenario_doc()
    doc["components"]["controller"]["step_multiple"] = 5
    p = tmp_path / "multirate.json"
    p.write_text(json.dumps(doc))
    mr = orchestrator.run(p)
    assert mr.complete
    for cond in (0, 1, 2):
        slip = window(mr, cond, settle_s=7.0)["vehicle.slip"].to_numpy()
        assert np.all(np.abs(slip - lambda_star(*TABLE1[cond])) < 0.01 * lambda_star(*TABLE1[cond]))
    assert max_rel_diff(paper2, mr, "vehicle.v") < 3e-5
    assert max_rel_diff(paper2, mr, "controller.torque_ref") > 1e-2


def test_model_exchange_vehicle_integrated_by_the_master(paper2, tmp_path):
    """The vehicle through its Model Exchange interface (master's RK4 at 0.25 ms)
    agrees with CS (ode5 at 0.25 ms inside the 1 ms step): measured v 1.1e-13,
    omega_w 1.3e-6, slip 2.4e-6 of their largest values; tolerances about 8 times."""
    doc = scenario_doc()
    doc["components"]["vehicle"]["interface"] = "model-exchange"
    doc["components"]["vehicle"]["solver_step_s"] = 2.5e-4
    p = tmp_path / "me.json"
    p.write_text(json.dumps(doc))
    me = orchestrator.run(p)
    assert me.complete, me.error
    for col, tol in (("vehicle.v", 1e-12), ("vehicle.omega_w", 1e-5), ("vehicle.slip", 2e-5)):
        assert max_rel_diff(paper2, me, col) < tol, col


def test_component_swap_to_a_copied_fmu(paper2, tmp_path):
    """Pointing the vehicle at another .fmu file (a copy) runs unchanged."""
    vendor = tmp_path / "vendor"
    vendor.mkdir()
    shutil.copy(fmu_path("VehicleDynamics"), vendor / "VendorVehicle.fmu")
    doc = scenario_doc()
    doc["components"]["vehicle"]["fmu"] = "vendor/VendorVehicle.fmu"
    p = tmp_path / "swapped.json"
    p.write_text(json.dumps(doc))
    swapped = orchestrator.run(p)
    assert swapped.complete
    assert swapped.data.equals(paper2.data)


# -- failures during the run -------------------------------------------------------------

def coasting(tmp_path, signals, stop=2.0, components=None, connections=()):
    doc = {
        "start_time_s": 0.0, "stop_time_s": stop,
        "components": {"vehicle": {"fmu": "VehicleDynamics", "parameters": {"v_start": 5.0, "omega_w_start": 14.7}},
                       **(components or {})},
        "connections": list(connections),
        "signals": signals,
        "algorithm": {"method": "jacobi", "step_s": 0.001},
        "recording": {"decimation": 10},
    }
    p = tmp_path / "coast.json"
    p.write_text(json.dumps(doc))
    return p


def coasting_into_a_tight_curve(tmp_path, at_s: float, stop: float = 2.0):
    """A 20 m curve from at_s, which VehicleDynamics refuses (Eq 9 needs R > Cr2 =
    30 m), given by another FMU during the run (a SignalSource table): the check
    before the run tries the scenario's own signals, not what another FMU computes."""
    track = {"fmu": "SignalSource", "parameters": {"ch1_n": 2, "ch1_interpolation": 1, "ch1_x2": at_s, "ch1_y2": 20.0}}
    return coasting(tmp_path, {}, stop, {"track": track}, ["track.y1 -> vehicle.curve_radius"])


def test_fmu_error_stops_the_run_and_keeps_the_data(tmp_path, caplog):
    """An FMU returning Error during the run: message names component, call and time;
    data kept, files marked incomplete."""
    p = coasting_into_a_tight_curve(tmp_path, at_s=1.0)
    out = tmp_path / "out"
    r = orchestrator.run(p, out_dir=out)
    assert not r.complete
    assert r.error.startswith("vehicle: ") and "t = 1 s" in r.error and "Error" in r.error
    assert "curve_radius" in r.error  # the FMU's own log message is carried along
    assert r.data.index[-1] == pytest.approx(1.0)
    assert len(r.data) == 101
    names = {f.name for f in out.iterdir()}
    assert {"results.INCOMPLETE.parquet", "summary.json", "INCOMPLETE"} <= names
    assert "results.csv" not in names and "results.parquet" not in names and "results.INCOMPLETE.csv" not in names
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and "vehicle" in s["error"]
    assert "orchestrator.fmu.vehicle" in [rec.name for rec in caplog.records]


def test_nan_in_a_signal_table_is_refused_before_the_run(tmp_path):
    """Python's JSON reader accepts NaN; the scenario check does not (the master's own
    NaN stop on exchanged values is tested with fake FMUs in test_master_fake)."""
    p = coasting(tmp_path, {"torque": {"type": "time_table", "time_s": [0, 0.5], "values": [0.0, float("nan")],
                                       "interpolation": "step", "to": ["vehicle.torque_1"]}})
    with pytest.raises(orchestrator.ScenarioError) as e:
        orchestrator.run(p, out_dir=tmp_path / "out")
    assert e.value.json_path == "$.signals.torque.values[1]" and "not a finite number" in e.value.problem
    assert not (tmp_path / "out").exists()


def test_a_state_that_overflows_stops_the_run_and_keeps_the_data(tmp_path):
    """1e308 N.m on both motor inputs from t = 0.5 s: the wheel speed overflows in the
    first sub-step; VehicleDynamics refuses the step, the run stops there."""
    p = coasting(tmp_path, {"torque": {"type": "time_table", "time_s": [0, 0.5], "values": [0.0, 1e308],
                                       "interpolation": "step", "to": ["vehicle.torque_1", "vehicle.torque_2"]}})
    r = orchestrator.run(p, out_dir=tmp_path / "out", plots=False)
    assert not r.complete
    assert r.error.startswith("vehicle: fmi2DoStep at t = 0.5 s") and "nan" in r.error
    assert r.data.index[-1] == pytest.approx(0.5)
    assert (tmp_path / "out" / "INCOMPLETE").is_file()


def test_cli_run_failure_exit_code(tmp_path):
    from orchestrator.cli import main
    p = coasting_into_a_tight_curve(tmp_path, at_s=0.5, stop=1.0)
    assert main(["run", str(p), "--out", str(tmp_path / "o"), "--quiet"]) == 1
    assert (tmp_path / "o" / "INCOMPLETE").is_file()
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["complete"] is False and "curve_radius" in summary["error"] and "t = 0.5 s" in summary["error"]
    import pandas as pd
    rows = pd.read_parquet(tmp_path / "o" / "results.INCOMPLETE.parquet")
    # recorded every 10 steps of 1 ms until the failing step at 0.5 s: 51 rows
    assert rows.index.to_numpy() == pytest.approx(np.arange(51) * 0.01, abs=1e-9)


def test_warning_status_is_logged_not_fatal(caplog):
    from orchestrator.adapters.fmi2 import Fmi2Instance
    inst = Fmi2Instance.__new__(Fmi2Instance)
    inst.name, inst.logs = "motor_1", None
    inst.check(1, "fmi2DoStep", 2.5)
    assert "fmi2DoStep returned Warning at t = 2.5 s" in caplog.text
    assert caplog.records[-1].name == "orchestrator.fmu.motor_1"


def test_cli_run_builtin_by_name(paper2, tmp_path, capsys):
    from orchestrator.cli import main
    out = tmp_path / "cli"
    assert main(["run", "paper2", "--stop", "1.0", "--out", str(out), "--set", "controller.gamma1=300", "--csv"]) == 0
    assert (out / "results.parquet").is_file() and (out / "results.csv").is_file() and (out / "summary.json").is_file()
    assert (out / "fig18_mu_lambda.png").is_file()
    printed = capsys.readouterr().out
    assert "distance_m" in printed and str(out) in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_time_s"] == pytest.approx(1.0)
    # Eq 19 at t = 0, its integral term still 0: Te = -Jeqv gamma1 |e|^alpha sign(e),
    # proportional to gamma1: 300/400 of the default run's first torque
    import pandas as pd
    first = pd.read_parquet(out / "results.parquet")["controller.torque_ref"].iloc[0]
    assert first == pytest.approx(300 / 400 * paper2.data["controller.torque_ref"].iloc[0], rel=1e-12)


def test_cli_list(capsys):
    from orchestrator.cli import main
    assert main(["list"]) == 0
    text = capsys.readouterr().out
    for name in ("paper1", "realistic1", "paper2", "PowerSupply", "MotorGroup", "VehicleDynamics",
                 "SlipController", "torque_ref", "v_dc"):
        assert name in text


@pytest.mark.parametrize("fmi3_components", [("vehicle", "controller"), ("vehicle",), ("controller",)])
def test_fmi3_versions_of_the_fmus_give_the_same_run(paper2, tmp_path, fmi3_components):
    """The master drives FMI 3.0 Co-Simulation FMUs too, alone or mixed with FMI 2.0
    ones: the FMI 3.0 builds of the same models swapped in give the same results."""
    from orchestrator.fmus import fmu_path
    models = {"vehicle": "VehicleDynamics", "controller": "SlipController"}
    doc = scenario_doc()
    for name in fmi3_components:
        doc["components"][name]["fmu"] = str(fmu_path(models[name], fmi_version=3))
    p = tmp_path / "fmi3.json"
    p.write_text(json.dumps(doc))
    r = orchestrator.run(p)
    assert r.complete, r.error
    for col in ("vehicle.v", "vehicle.slip", "controller.torque_ref"):
        assert max_rel_diff(paper2, r, col) < 1e-9, col
