"""TractionNetwork swapped for a twin from another toolchain: the pythonfmu twin
(tools/agreement/twins/traction_network_twin.py: one track, current mode, a dense numpy solve over
every diode pattern, written from docs/fmus/traction_network.md) is built here. Alone in
fmpy it gives the C FMU's outputs for the same loads; in the coupled scenario
(orchestrator/scenarios/network/paper1_on_line.json) changing the network's one
``"fmu"`` line to the twin gives the same run. Both solve the same linear equations in
a different order, so they agree to rounding (TOL, relative to each signal's largest
magnitude), far below what a changed parameter gives (r_rail 0.018 -> 0.0181 Ohm/km
moves r_th by about 5e-4 relative)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import orchestrator
from tests.support.fmu_exercise import Loaded
from tests.support.network_reference import Network

TWIN_SOURCE = Path(__file__).resolve().parents[2] / "tools" / "agreement" / "twins" / "traction_network_twin.py"
SCENARIO = Path(orchestrator.__file__).resolve().parent / "scenarios" / "network" / "paper1_on_line.json"
ORIGINAL_LINE = '"fmu": "TractionNetwork",'
SWAPPED_LINE = '"fmu": "vendor/TractionNetwork.fmu",'
TOL = 1e-9


@pytest.fixture(scope="module")
def twin_fmu(tmp_path_factory) -> Path:
    dest = tmp_path_factory.mktemp("twin")
    proc = subprocess.run([sys.executable, "-m", "pythonfmu", "build", "-f", str(TWIN_SOURCE), "-d", str(dest)],
                          capture_output=True, text=True, cwd=dest)
    fmu = dest / "TractionNetwork.fmu"
    assert proc.returncode == 0 and fmu.is_file(), proc.stdout + proc.stderr
    return fmu


def outputs(loaded: Loaded, case: dict) -> dict:
    net = Network(loaded, case)
    try:
        names = [f"{k}_{i}" for i in (1, 2) for k in ("u", "i_line", "u_oc", "r_th", "i_min")]
        names += [f"{k}_{j}" for j in (1, 2) for k in ("i_substation", "u_substation")]
        return dict(zip(names, net.get(names)))
    finally:
        net.close()


@pytest.mark.parametrize("loads", [(300.0, 200.0), (-300.0, 500.0), (-300.0, 100.0), (0.0, 0.0)])
def test_twin_alone_gives_the_c_fmu_outputs(twin_fmu, loads):
    from orchestrator.fmus import fmu_path
    case = {"line_length": 5000.0, "thevenin": True,
            "substations": [{"position": 0.0, "voltage": 790.0, "resistance": 0.033},
                            {"position": 5000.0, "voltage": 750.0, "resistance": 0.033}],
            "trains": [{"x": 1200.0, "i": loads[0]}, {"x": 4100.0, "i": loads[1]}]}
    c_fmu, py_fmu = Loaded(fmu_path("TractionNetwork")), Loaded(twin_fmu)
    try:
        a, b = outputs(c_fmu, case), outputs(py_fmu, case)
    finally:
        c_fmu.cleanup()
        py_fmu.cleanup()
    for name, value in a.items():
        assert b[name] == pytest.approx(value, rel=TOL, abs=1e-9), name


@pytest.mark.slow
def test_scenario_runs_with_the_twin_by_changing_one_line(twin_fmu, tmp_path):
    original = SCENARIO.read_text()
    assert original.count(ORIGINAL_LINE) == 1
    (tmp_path / "vendor").mkdir()
    (tmp_path / "vendor" / "TractionNetwork.fmu").write_bytes(twin_fmu.read_bytes())
    swapped = tmp_path / "paper1_on_line_vendor.json"
    swapped.write_text(original.replace(ORIGINAL_LINE, SWAPPED_LINE))
    ref = orchestrator.run(SCENARIO, plots=False)
    twin = orchestrator.run(swapped, plots=False)
    assert ref.complete and twin.complete, (ref.error, twin.error)
    assert len(ref.data) == len(twin.data)
    for col in ("supply.v_dc", "supply.i_line", "network.u_1", "network.u_oc_1", "network.r_th_1", "vehicle.v"):
        r, t = ref.data[col].to_numpy(), twin.data[col].to_numpy()
        assert np.max(np.abs(t - r)) <= TOL * np.max(np.abs(r)), col
