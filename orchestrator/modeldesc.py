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


def kind_of(fmi_type: str, fmi_major: int) -> str:
    """The master's value kind of an FMI type name (the type name when not exchangeable)."""
    kinds = VALUE_KINDS if fmi_major == 2 else FMI3_EXCHANGE_KINDS
    return kinds.get(fmi_type, fmi_type)


def read_variables(md: ModelDescription, component: str) -> dict[str, Variable]:
    """The model variables of an FMU as :class:`Variable`, by name, for one instance."""
    return {
        v.name: Variable(
            component=component, name=v.name, vr=v.valueReference,
            kind=kind_of(v.type, md.fmiMajorVersion), fmi_type=v.type, causality=v.causality,
            variability=v.variability, initial=v.initial, unit=unit_of(v), start=v.start,
            description=v.description or "",
        )
        for v in md.modelVariables
    }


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


def has_binary(fmu_path: Path, md: ModelDescription, model_identifier: str) -> bool:
    """Whether the archive holds the shared library of this interface for this platform."""
    with zipfile.ZipFile(fmu_path) as archive:
        names = set(archive.namelist())
    folder = fmpy.platform_tuple if md.fmiMajorVersion == 3 else fmpy.platform
    return f"binaries/{folder}/{model_identifier}{fmpy.sharedLibraryExtension}" in names


def fmi_version(fmu_path: Path) -> str:
    """The fmiVersion attribute of the FMU's modelDescription.xml."""
    with zipfile.ZipFile(fmu_path) as archive:
        root = ElementTree.fromstring(archive.read("modelDescription.xml"))
    return root.get("fmiVersion") or "?"
