"""FMI 3.0 archives built from the same C sources, and FMUs rebuilt from their own
sources/ folder the way another platform's importer would (fmpy.build)."""
from __future__ import annotations

import os
import shutil
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.build import build_platform_binary
from fmpy.validation import validate_fmu

from tools.agreement.exercises import EXERCISES, input_signal
from orchestrator.fmus import fmu_path


def _simulate(path, model, fmi_type="CoSimulation"):
    ex = EXERCISES[model]
    md = read_model_description(str(path))
    kw = dict(stop_time=ex.stop_time, output_interval=ex.step, start_values=ex.start_values,
              input=input_signal(ex, md), output=list(ex.outputs))
    if fmi_type == "CoSimulation":
        kw["step_size"] = ex.step
    else:
        kw.update(solver="CVode", relative_tolerance=1e-7)
    return simulate_fmu(str(path), fmi_type=fmi_type, **kw)


def test_fmi3_archive_validates(model_identifier):
    path = fmu_path(model_identifier, fmi_version=3)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert md.fmiVersion == "3.0"
    assert md.coSimulation and md.modelExchange
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    assert f"binaries/x86_64-linux/{model_identifier}.so" in names
    assert "sources/buildDescription.xml" in names and "sources/fmi3.c" in names


def _start_value(text):
    return {"true": 1.0, "false": 0.0}.get(str(text).lower()) if str(text).lower() in ("true", "false") \
        else float(text)


def test_fmi3_has_the_fmi2_interface(model_identifier):
    """Same variables, units, causalities and start values in both archives."""
    md2 = read_model_description(str(fmu_path(model_identifier)))
    md3 = read_model_description(str(fmu_path(model_identifier, fmi_version=3)))
    v2 = {v.name: v for v in md2.modelVariables}
    v3 = {v.name: v for v in md3.modelVariables if v.causality != "independent"
          and not v.name.startswith("event_indicator_")}
    assert set(v2) == set(v3)
    for name, a in v2.items():
        b = v3[name]
        assert (a.causality, a.variability, a.unit, a.valueReference) == \
            (b.causality, b.variability, b.unit, b.valueReference), name
        if a.start is not None:
            assert _start_value(a.start) == _start_value(b.start), name
    assert md3.guid == md2.guid


@pytest.mark.fmu_misuse  # the FMI 3.0 layer's ordinary calls, in the sanitizer run too
def test_fmi3_cosimulation_reproduces_fmi2(model_identifier):
    """Same solver, same equations: equal to round-off (fmpy's FMI 2 and FMI 3 hosts
    compute the communication points differently, so the last bit may differ)."""
    r2 = _simulate(fmu_path(model_identifier), model_identifier)
    r3 = _simulate(fmu_path(model_identifier, fmi_version=3), model_identifier)
    for name in EXERCISES[model_identifier].outputs:
        scale = max(np.max(np.abs(r2[name])), 1.0)
        assert np.max(np.abs(r2[name] - r3[name])) <= 1e-12 * scale, name


@pytest.mark.fmu_misuse  # the FMI 3.0 layer's ordinary calls, in the sanitizer run too
def test_fmi3_model_exchange_agrees_with_cosimulation(model_identifier):
    cs = _simulate(fmu_path(model_identifier, fmi_version=3), model_identifier)
    me = _simulate(fmu_path(model_identifier, fmi_version=3), model_identifier, "ModelExchange")
    for name in EXERCISES[model_identifier].outputs:
        a = cs[name]
        b = np.interp(cs["time"], me["time"], me[name])
        assert np.max(np.abs(a - b)) <= 2e-3 * max(np.max(np.abs(a)), 1e-6), name


@pytest.mark.slow
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_rebuilt_from_its_sources_gives_the_same_results(model_identifier, fmi_version, tmp_path):
    """Strip the binary, rebuild it from sources/ with fmpy.build (CMake, the
    importer's FMI headers), and get identical outputs."""
    original = fmu_path(model_identifier, fmi_version=fmi_version)
    unzipped = tmp_path / "fmu"
    with zipfile.ZipFile(original) as z:
        z.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(str(unzipped), build_dir=str(tmp_path / "build"))
    platform = "linux64" if fmi_version == 2 else "x86_64-linux"
    assert (unzipped / "binaries" / platform / f"{model_identifier}.so").is_file()
    rebuilt = _simulate(unzipped, model_identifier)
    reference = _simulate(original, model_identifier)
    for name in EXERCISES[model_identifier].outputs:
        assert np.allclose(rebuilt[name], reference[name], rtol=1e-12, atol=1e-12), name
