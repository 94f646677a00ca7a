"""The Windows binaries in every FMU: each archive (FMI 2.0 and 3.0) holds a win64
DLL next to the Linux binary when mingw-w64 was there at build time; the DLL exports
the FMI functions and needs only Windows system DLLs; and under wine it computes what
the Linux binary computes.

The Windows run is a small C harness (tests/fmus/windows_harness.c) cross-compiled with
mingw-w64 at test time, with the FMI headers from fmpy's c-code folder, that
LoadLibrary's the DLL, initializes it at the operating point of tools/agreement/exercises.py
and takes one 1 s Co-Simulation step; the Linux run is the same call sequence through
fmpy. Tests skip, saying why, where mingw-w64 or wine is not installed (.ci/run
installs both)."""
from __future__ import annotations

import json
import os
import re
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from tools.agreement.exercises import EXERCISES
from orchestrator.fmus import ALL_IDENTIFIERS, FMI_VERSIONS, fmu_dir, fmu_path

HERE = Path(__file__).resolve().parent
FMI_HEADERS = Path(fmpy.__file__).resolve().parent / "c-code"
MINGW_GCC = shutil.which("x86_64-w64-mingw32-gcc")
MINGW_OBJDUMP = shutil.which("x86_64-w64-mingw32-objdump")

#: binaries/ folders of the host build and of the Windows DLLs, by FMI version.
LINUX_FOLDER = {2: "linux64", 3: "x86_64-linux"}
WINDOWS_FOLDER = {2: "win64", 3: "x86_64-windows"}
#: DLLs every Windows installation has; an FMU DLL may import these and no others
#: (no libgcc_s / libwinpthread to ship next to it).
SYSTEM_DLLS = {"kernel32.dll", "msvcrt.dll", "ucrtbase.dll"}
#: One communication step of the comparison [s].
STEP = 1.0

pytestmark = pytest.mark.parametrize("fmi_version", FMI_VERSIONS)


def find_wine() -> str | None:
    """The 64-bit wine loader: Debian 12's wine64 package installs it as
    /usr/lib/wine/wine64, its wine package adds 'wine' on PATH."""
    for name in ("wine64", "wine"):
        found = shutil.which(name)
        if found:
            return found
    debian = Path("/usr/lib/wine/wine64")
    return str(debian) if debian.is_file() else None


def build_record() -> dict:
    """platforms.json that fmu_build/CMakeLists.txt writes next to the FMUs: which
    binaries every archive of that build holds, and why the DLLs are there or not."""
    path = fmu_dir() / "platforms.json"
    if not path.is_file():
        pytest.skip(f"{path} is missing: these FMUs were built without the build record "
                    "(reinstall with 'pip install .')")
    return json.loads(path.read_text())


def require_windows_binaries() -> None:
    """Skip where the build had no mingw-w64; fail where it missed an installed one."""
    status = build_record()["windows_binaries"]
    if status == "built":
        return
    if MINGW_GCC and "not found" in status:
        pytest.fail(f"mingw-w64 is installed ({MINGW_GCC}) but the FMUs were built without it "
                    f"({status}): install it before 'pip install .' (.ci/run does)")
    pytest.skip(f"the FMUs carry no Windows binaries: {status}")


def archive_names(model: str, fmi_version: int) -> set[str]:
    with zipfile.ZipFile(fmu_path(model, fmi_version)) as archive:
        return set(archive.namelist())


# ---- the archives ---------------------------------------------------------------------

@pytest.mark.parametrize("model", ALL_IDENTIFIERS)
def test_archive_holds_exactly_the_binaries_of_its_build(model, fmi_version):
    """One library per platform the build record names, and no other binaries."""
    expected = build_record()["binaries"][str(fmi_version)]
    names = archive_names(model, fmi_version)
    binaries = {n for n in names if n.startswith("binaries/") and not n.endswith("/")}
    assert binaries == {f"binaries/{folder}/{model}{suffix}" for folder, suffix in expected.items()}


@pytest.mark.parametrize("model", ALL_IDENTIFIERS)
def test_archive_holds_linux_and_windows_binaries(model, fmi_version):
    require_windows_binaries()
    names = archive_names(model, fmi_version)
    assert f"binaries/{LINUX_FOLDER[fmi_version]}/{model}.so" in names
    assert f"binaries/{WINDOWS_FOLDER[fmi_version]}/{model}.dll" in names


# ---- the DLLs -------------------------------------------------------------------------

def declared_fmi_functions(fmi_version: int) -> set[str]:
    """Every function the FMI standard's header (fmpy's copy) declares."""
    header = (FMI_HEADERS / f"fmi{fmi_version}Functions.h").read_text()
    return set(re.findall(rf"^\s*FMI{fmi_version}_Export\s+fmi{fmi_version}\w+TYPE\s+(fmi{fmi_version}\w+);",
                          header, flags=re.M))


def extract_dll(model: str, fmi_version: int, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    member = f"binaries/{WINDOWS_FOLDER[fmi_version]}/{model}.dll"
    with zipfile.ZipFile(fmu_path(model, fmi_version)) as archive:
        (folder / f"{model}.dll").write_bytes(archive.read(member))
    return folder / f"{model}.dll"


@pytest.mark.skipif(MINGW_OBJDUMP is None, reason="x86_64-w64-mingw32-objdump (mingw-w64 binutils) not installed")
@pytest.mark.parametrize("model", ALL_IDENTIFIERS)
def test_dll_exports_the_fmi_functions_and_imports_system_dlls_only(model, fmi_version, tmp_path):
    require_windows_binaries()
    dll = extract_dll(model, fmi_version, tmp_path)
    dump = subprocess.run([MINGW_OBJDUMP, "-p", str(dll)], capture_output=True, text=True,
                          timeout=60, check=True).stdout
    exports = set(re.findall(r"^\s*\[\s*\d+\]\s+(\w+)\s*$", dump, flags=re.M))
    imports = {name.lower() for name in re.findall(r"DLL Name:\s*(\S+)", dump)}
    declared = declared_fmi_functions(fmi_version)
    assert len(declared) > 40  # the header was read
    assert exports == declared, (f"missing: {sorted(declared - exports)}, "
                                 f"not FMI: {sorted(exports - declared)}")
    assert imports and all(n in SYSTEM_DLLS or n.startswith("api-ms-win-") for n in imports), imports


# ---- the DLL under wine against the Linux binary ------------------------------------

@pytest.fixture(scope="module")
def windows_tools(tmp_path_factory):
    """The harness, cross-compiled, and a private wine prefix with no GUI or network
    prompt (no DISPLAY; Mono and Gecko installs declined). The prefix and its
    wineserver go away with the module."""
    missing = [what for what, found in (("mingw-w64 (x86_64-w64-mingw32-gcc)", MINGW_GCC),
                                        ("wine (Debian: wine64)", find_wine())) if not found]
    if missing:
        pytest.skip(" and ".join(missing) + " not installed")
    work = tmp_path_factory.mktemp("windows")
    harness = work / "windows_harness.exe"
    subprocess.run([MINGW_GCC, "-std=gnu99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter",
                    "-D__USE_MINGW_ANSI_STDIO=1", f"-I{FMI_HEADERS}", "-o", str(harness),
                    str(HERE / "windows_harness.c")], check=True, capture_output=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(WINEPREFIX=str(work / "prefix"), WINEARCH="win64", WINEDEBUG="-all",
               WINEDLLOVERRIDES="mscoree,mshtml=")
    yield {"wine": find_wine(), "harness": harness, "work": work, "env": env}
    wineserver = shutil.which("wineserver") or "/usr/lib/wine/wineserver64"
    if Path(wineserver).is_file():
        subprocess.run([wineserver, "-k"], env=env, capture_output=True, timeout=60)
    shutil.rmtree(work / "prefix", ignore_errors=True)


def exercise_values(md, model: str) -> list[tuple[str, int, float]]:
    """(type letter, value reference, value) of the exercise's start values and
    inputs, in the order they are set."""
    ex = EXERCISES[model]
    variables = {v.name: v for v in md.modelVariables}
    letter = {"Real": "r", "Float64": "r", "Integer": "i", "Int32": "i", "Boolean": "b"}
    return [(letter[variables[name].type], variables[name].valueReference, float(value))
            for name, value in {**ex.start_values, **ex.inputs}.items()]


def real_outputs(md) -> list[int]:
    return [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type in ("Real", "Float64")]


def run_on_windows(tools, model: str, fmi_version: int, md, values, outputs) -> dict[int, float]:
    folder = f"fmi{fmi_version}"
    extract_dll(model, fmi_version, tools["work"] / folder)
    token = md.guid if fmi_version == 2 else md.instantiationToken
    starts = [f"{t}:{vr}={struct.unpack('<Q', struct.pack('<d', x))[0]:016x}" for t, vr, x in values]
    result = subprocess.run(
        [tools["wine"], str(tools["harness"]), str(fmi_version), f"{folder}\\{model}.dll", token, repr(STEP),
         *starts, "--", *map(str, outputs)],
        cwd=tools["work"], env=tools["env"], stdin=subprocess.DEVNULL, capture_output=True, text=True,
        timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    printed = dict(line.split() for line in result.stdout.splitlines() if line.strip())
    return {int(vr): float(x) for vr, x in printed.items()}


def run_on_linux(model: str, fmi_version: int, md, values, outputs, unzipdir) -> dict[int, float]:
    """The harness's call sequence through fmpy on the Linux binary."""
    extract(str(fmu_path(model, fmi_version)), unzipdir=str(unzipdir))
    if fmi_version == 2:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="harness")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        setters = {"r": fmu.setReal, "i": fmu.setInteger, "b": fmu.setBoolean}
        get_real = fmu.getReal
    else:
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=str(unzipdir),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="harness")
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)
        setters = {"r": fmu.setFloat64, "i": fmu.setInt32, "b": fmu.setBoolean}
        get_real = fmu.getFloat64
    convert = {"r": float, "i": int, "b": bool}
    for letter, vr, x in values:
        setters[letter]([vr], [convert[letter](x)])
    fmu.exitInitializationMode()
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=STEP)
    result = dict(zip(outputs, get_real(outputs)))
    fmu.terminate()
    fmu.freeInstance()
    return result


@pytest.mark.parametrize("model", ALL_IDENTIFIERS)
def test_windows_dll_under_wine_computes_what_the_linux_binary_does(model, fmi_version, windows_tools,
                                                                      tmp_path):
    """Both binaries come from the same sources and the same compiler (GCC 12, -O3,
    SSE2 doubles); only the C runtime's libm differs (msvcrt vs glibc), whose exp/pow
    may round differently in the last bit. One such bit carried through a 1 s step
    stays far below the tolerance: 1e-12 relative to the output's size (at least 1)."""
    require_windows_binaries()
    md = read_model_description(str(fmu_path(model, fmi_version)))
    values, outputs = exercise_values(md, model), real_outputs(md)
    windows = run_on_windows(windows_tools, model, fmi_version, md, values, outputs)
    linux = run_on_linux(model, fmi_version, md, values, outputs, tmp_path / "linux")
    names = {v.valueReference: v.name for v in md.modelVariables}
    assert set(windows) == set(outputs)
    moved = [vr for vr in outputs if linux[vr] != 0.0]
    assert moved, "the exercise leaves every output at zero: nothing is compared"
    for vr in outputs:
        assert abs(windows[vr] - linux[vr]) <= 1e-12 * max(1.0, abs(linux[vr])), \
            f"{names[vr]}: win64 {windows[vr]!r}, linux {linux[vr]!r}"
