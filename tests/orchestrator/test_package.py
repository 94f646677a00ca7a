"""The installed package exposes its FMUs, copies them out for other tools, and the
FMUs also build with plain CMake from fmu_build/."""
from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

import orchestrator
from orchestrator.fmus import ALL_IDENTIFIERS, MODEL_IDENTIFIERS, FMUNotFoundError

REPO = Path(__file__).resolve().parents[2]


def test_fmu_paths_point_at_the_four_fmus():
    paths = orchestrator.fmu_paths()
    assert set(paths) == set(MODEL_IDENTIFIERS) == {
        "PowerSupply", "MotorGroup", "VehicleDynamics", "SlipController"}
    for model, path in paths.items():
        md = read_model_description(str(path))
        assert md.fmiVersion == "2.0"
        assert md.coSimulation.modelIdentifier == model
        assert md.modelExchange.modelIdentifier == model


def test_unknown_fmu_name_is_a_clear_error():
    with pytest.raises(KeyError, match="unknown built-in FMU 'Motor'.*PowerSupply"):
        orchestrator.fmu_path("Motor")


def test_missing_fmu_folder_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("TRACTION_FMU_DIR", str(tmp_path))
    with pytest.raises(FMUNotFoundError, match="pip install"):
        orchestrator.fmu_path("MotorGroup")


@pytest.mark.slow
def test_cli_copies_fmus_into_a_folder(tmp_path):
    dest = tmp_path / "for-my-tool"
    r = subprocess.run([sys.executable, "-m", "orchestrator", "fmus", "--copy", str(dest)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    copied = sorted(p.name for p in dest.iterdir())
    assert copied == sorted(f"{m}.fmu" for m in ALL_IDENTIFIERS)
    for m in ALL_IDENTIFIERS:
        assert (dest / f"{m}.fmu").read_bytes() == orchestrator.fmu_path(m).read_bytes()
    # and the listing form prints every path
    r = subprocess.run([sys.executable, "-m", "orchestrator", "fmus"], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 0 and all(m in r.stdout for m in ALL_IDENTIFIERS)


@pytest.mark.slow
def test_cli_fmus_unknown_model_fails(tmp_path):
    r = subprocess.run([sys.executable, "-m", "orchestrator", "fmus", "NoSuchModel"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert "unknown built-in FMU 'NoSuchModel'" in r.stderr


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake not on PATH")
def test_plain_cmake_build_gives_the_same_interface(tmp_path):
    """Developers build the FMUs without pip: cmake -S fmu_build -B build. The result
    has the same GUID and variables as the installed FMU (same sources)."""
    build = tmp_path / "build"
    env = dict(os.environ)
    cfg = subprocess.run(["cmake", "-S", str(REPO / "fmu_build"), "-B", str(build),
                          f"-DPython3_EXECUTABLE={sys.executable}", "-DFMU_MODELS=PowerSupply"],
                         capture_output=True, text=True, env=env, timeout=300)
    assert cfg.returncode == 0, cfg.stdout + cfg.stderr
    assert "FMI headers:" in cfg.stdout and "fmpy" in cfg.stdout
    b = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True,
                       timeout=600)
    assert b.returncode == 0, b.stdout + b.stderr
    built = build / "fmus" / "PowerSupply.fmu"
    md_built = read_model_description(str(built))
    md_inst = read_model_description(str(orchestrator.fmu_path("PowerSupply")))
    assert md_built.guid == md_inst.guid
    assert [v.name for v in md_built.modelVariables] == [v.name for v in md_inst.modelVariables]
    with zipfile.ZipFile(built) as z:
        assert "binaries/linux64/PowerSupply.so" in z.namelist()



#: what the commands that do not run or draw must start without (each takes 0.1-0.5 s to import)
HEAVY_MODULES = ("pandas", "matplotlib", "dask", "distributed", "jinja2", "pyarrow")
#: what a command-line run without figures must do without: it writes its table with
#: pyarrow and its report with jinja2, and needs no DataFrame, plot or cluster
RUN_WITHOUT = ("pandas", "matplotlib", "dask", "distributed")


def imported_by_command(argv: list[str], modules: tuple[str, ...]) -> list[str]:
    """Run ``main(argv)`` in a fresh interpreter (its output discarded); asserts that
    it succeeded and returns which of ``modules`` it imported."""
    code = ("import sys, contextlib, io\n"
            "from orchestrator.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    code = main({argv!r})\n"
            f"print(code, [m for m in {modules!r} if m in sys.modules])\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO, env=env)
    assert r.returncode == 0, r.stderr
    exit_code, _, imported = r.stdout.strip().partition(" ")
    assert exit_code == "0", r.stdout + r.stderr
    return ast.literal_eval(imported)  # the printed list of names


@pytest.mark.parametrize("argv", [["list", "--brief"], ["list", "paper1"], ["validate", "paper2"], ["fmus"]])
def test_listing_and_validating_import_no_table_plot_or_cluster_library(argv):
    """``list``, ``validate`` and ``fmus`` in a fresh interpreter: the commands work,
    and afterwards none of pandas, matplotlib, dask, jinja2 or pyarrow is imported
    (they are imported where a run writes its table, figures and report, or where a
    study starts its cluster)."""
    assert imported_by_command(argv, HEAVY_MODULES) == [], argv


def test_a_run_without_figures_imports_no_table_plot_or_cluster_library(tmp_path):
    """``run paper1 --no-plots`` in a fresh interpreter writes its whole folder
    (Parquet table, summary, run.json, report) and afterwards none of pandas,
    matplotlib or dask is imported; a DataFrame is built only when the Python API
    asks for ``Result.data``."""
    out = tmp_path / "run"
    argv = ["run", "paper1", "--stop", "2", "--no-plots", "-q", "--out", str(out)]
    assert imported_by_command(argv, RUN_WITHOUT) == []
    assert {"results.parquet", "summary.json", "run.json", "report.html"} <= {p.name for p in out.iterdir()}


def test_the_package_names_are_there_when_used():
    """``import orchestrator`` defers its names; each is the object of its module."""
    from orchestrator import api, errors, fmus, results, studies

    assert orchestrator.run is api.run and orchestrator.validate is api.validate
    assert orchestrator.export_ssp is api.export_ssp and orchestrator.Result is results.Result
    assert orchestrator.ScenarioError is errors.ScenarioError and orchestrator.study is studies.study
    assert orchestrator.fmu_paths is fmus.fmu_paths
    assert set(orchestrator.__all__) <= set(dir(orchestrator))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        orchestrator.nothing
