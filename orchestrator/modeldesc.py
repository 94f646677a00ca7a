"""Reading an FMU's model description: its variables, their value kinds and units,
the direct feedthrough of its outputs, and whether it has a binary for this platform.

A leaf module (fmpy only): the system check, the master and the SSP reader all see an
FMU's variables through :class:`Variable` and :func:`read_variables`.
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import fmpy
from fmpy.model_description import ModelDescription

#: FMI type names (2.0 and 3.0) -> the master's value kinds.
VALUE_KINDS = {
    "Real": "real", "Float64": "real", "Float32": "real",
    "Integer": "integer", "Enumeration": "integer", "Int32": "integer", "Int16": "integer",
    "Int8": "integer", "UInt32": "integer", "UInt16": "integer", "UInt8": "integer",
    "Int64": "integer", "UInt64": "integer",
    "Boolean": "boolean", "String": "string", "Binary": "binary", "Clock": "clock",
}
#: FMI 3.0 types the master exchanges (other FMI 3.0 types are not connectable).
FMI3_EXCHANGE_KINDS = {"Float64": "real", "Int32": "integer", "Boolean": "boolean", "String": "string"}
#: Values each FMI integer type can hold (FMI 2.0 Integer and Enumeration are 32-bit).
INTEGER_RANGES = {
    "Integer": (-2**31, 2**31 - 1), "Enumeration": (-2**31, 2**31 - 1), "Int32": (-2**31, 2**31 - 1),
    "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1), "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1),
    "UInt32": (0, 2**32 - 1), "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
}
#: Kinds held in the exchange buffers (connected, fed by signals, recorded).
EXCHANGEABLE_KINDS = ("real", "integer", "boolean")


@dataclass
class Variable:
    """One model variable of one component (instance)."""

    component: str
    name: str
    vr: int
    kind: str  # real | integer | boolean | string | ...
    fmi_type: str
    causality: str
    variability: str
    initial: str | None
    unit: str | None
    start: str | None
    description: str
    minimum: float | None = None   # declared min (of the variable or its type), if any
    maximum: float | None = None
    enumeration: tuple[int, ...] | None = None  # the declared item values of an Enumeration

    @property
    def ref(self) -> str:
        return f"{self.component}.{self.name}"


def unit_of(model_variable) -> str | None:
    """The unit of an fmpy model variable, or of its declared type."""
    if model_variable.unit:
        return model_variable.unit
    declared = model_variable.declaredType
    if declared is not None and declared.unit:
        return declared.unit
    return None


def _number(text: str | None) -> float | None:
    try:
        return float(text) if text is not None else None
    except ValueError:
        return None


def declared_range(model_variable) -> tuple[float | None, float | None, tuple[int, ...] | None]:
    """(min, max, enumeration item values) an fmpy model variable declares, on
    itself or on its declared type."""
    declared = model_variable.declaredType
    minimum = _number(model_variable.min if model_variable.min is not None else getattr(declared, "min", None))
    maximum = _number(model_variable.max if model_variable.max is not None else getattr(declared, "max", None))
    items = None
    if model_variable.type == "Enumeration" and declared is not None and declared.items:
        items = tuple(int(item.value) for item in declared.items if _number(item.value) is not None)
    return minimum, maximum, items


def kind_of(fmi_type: str, fmi_major: int) -> str:
    """The master's value kind of an FMI type name (the type name when not exchangeable)."""
    kinds = VALUE_KINDS if fmi_major == 2 else FMI3_EXCHANGE_KINDS
    return kinds.get(fmi_type, fmi_type)


def read_variables(md: ModelDescription, component: str) -> dict[str, Variable]:
    """The model variables of an FMU as :class:`Variable`, by name, for one instance."""
    return {v.name: _variable(v, md.fmiMajorVersion, component) for v in md.modelVariables}


def _variable(v, fmi_major: int, component: str) -> Variable:
    minimum, maximum, enumeration = declared_range(v)
    return Variable(
        component=component, name=v.name, vr=v.valueReference,
        kind=kind_of(v.type, fmi_major), fmi_type=v.type, causality=v.causality,
        variability=v.variability, initial=v.initial, unit=unit_of(v), start=v.start,
        description=v.description or "", minimum=minimum, maximum=maximum, enumeration=enumeration,
    )


def feedthrough(md: ModelDescription) -> dict[str, set[str]]:
    """Output name -> names of the inputs it depends on directly (ModelStructure).

    An output without ``dependencies`` depends on every input (FMI 2.0 section 3.2.6);
    an output the ModelStructure does not list is taken the same way."""
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    out: dict[str, set[str]] = {}
    for unknown in md.outputs:
        if unknown.dependencies is None:
            out[unknown.variable.name] = set(inputs)
        else:
            out[unknown.variable.name] = {d.name for d in unknown.dependencies if d.name in inputs}
    for v in md.modelVariables:
        if v.causality == "output" and v.name not in out:
            out[v.name] = set(inputs)
    return out


def binary_folder(md: ModelDescription) -> str:
    """The archive folder of the shared libraries for this platform (FMI 2.0: linux64,
    FMI 3.0: x86_64-linux)."""
    return f"binaries/{fmpy.platform_tuple if md.fmiMajorVersion == 3 else fmpy.platform}/"


def binary_member(md: ModelDescription, model_identifier: str) -> str:
    """The archive member holding the shared library for this platform."""
    return f"{binary_folder(md)}{model_identifier}{fmpy.sharedLibraryExtension}"


def needed_to_load(md: ModelDescription):
    """Which archive members an instance needs on disk (a filter for fmpy.extract): the
    model description, the resources and this platform's binaries; not the sources,
    the documentation or other platforms' binaries (unpacking those cost most of the time)."""
    folder = binary_folder(md)
    return lambda name: name == "modelDescription.xml" or name.startswith(("resources/", folder))


def has_binary(fmu_path: Path, md: ModelDescription, model_identifier: str) -> bool:
    """Whether the archive holds the shared library of this interface for this platform."""
    with zipfile.ZipFile(fmu_path) as archive:
        names = set(archive.namelist())
    return binary_member(md, model_identifier) in names


#: ELF e_machine of the Linux platforms fmpy knows
_ELF_MACHINES = {"x86_64-linux": 62, "aarch64-linux": 183}


def elf_problem(binary: bytes) -> str | None:
    """Why a Linux shared library cannot be loaded here without trying (not ELF, not
    64-bit little-endian, another machine, or a segment beyond the end of the file:
    a truncated library maps pages past its end, and touching them kills the process
    with SIGBUS), or None. Other platforms' libraries are not inspected."""
    if not fmpy.platform_tuple.endswith("-linux"):
        return None
    if binary[:4] != b"\x7fELF":
        kind = "a Windows DLL" if binary[:2] == b"MZ" else "a macOS library" if binary[:4] in (
            b"\xcf\xfa\xed\xfe", b"\xca\xfe\xba\xbe") else "not a shared library"
        return f"the {fmpy.platform_tuple} binary is {kind}"
    if len(binary) < 64 or binary[4] != 2 or binary[5] != 1:
        return "the binary is not a 64-bit little-endian ELF file"
    machine = int.from_bytes(binary[18:20], "little")
    expected = _ELF_MACHINES.get(fmpy.platform_tuple)
    if expected is not None and machine != expected:
        return f"the binary is for another processor (ELF machine {machine}, this is {fmpy.platform_tuple})"
    phoff = int.from_bytes(binary[32:40], "little")
    phentsize, phnum = int.from_bytes(binary[54:56], "little"), int.from_bytes(binary[56:58], "little")
    if phoff + phentsize * phnum > len(binary):
        return "the binary is truncated (its program headers end after the file)"
    for i in range(phnum):
        header = binary[phoff + i * phentsize: phoff + (i + 1) * phentsize]
        offset, size = int.from_bytes(header[8:16], "little"), int.from_bytes(header[32:40], "little")
        if offset + size > len(binary):
            return f"the binary is truncated ({len(binary)} bytes; a segment ends at byte {offset + size})"
    return None


def binary_problem(fmu_path: Path, md: ModelDescription, model_identifier: str) -> str | None:
    """Why the FMU's binary for this platform cannot be loaded (see elf_problem), or None."""
    with zipfile.ZipFile(fmu_path) as archive:
        return elf_problem(archive.read(binary_member(md, model_identifier)))


def fmi_version(fmu_path: Path) -> str:
    """The fmiVersion attribute of the FMU's modelDescription.xml."""
    with zipfile.ZipFile(fmu_path) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    return root.get("fmiVersion") or "?"
