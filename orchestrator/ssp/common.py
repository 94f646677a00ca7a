"""What the SSP reader and writer share: namespaces, annotation types, the
SignalSource utility FMU's shape, the error type, and the SSD schema check."""
from __future__ import annotations

from pathlib import Path

from lxml import etree

from ..errors import ScenarioError

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
    "tc": "https://traction-cosim.org/SSP/annotations",
}
#: annotation types (SSP 1.0, ssc:Annotation/@type: reverse domain names; an importer
#: skips the types it does not know)
OSP_ANNOTATION = "com.opensimulationplatform"
OMS_ANNOTATION = "org.openmodelica"
TC_ANNOTATION = "org.traction-cosim"
SSD_NAME = "SystemStructure.ssd"
#: the name of every exported inline ssv:ParameterSet. SSP 1.0 gives the name no
#: meaning across components; ecos gathers all sets of one name into one named set
#: and applies only the set named in init(parameter_set=...), so one common name makes
#: ecos apply all bindings at once (the name of ecos's and sspgen's own examples);
#: libcosim applies each component's first set whatever its name.
PARAMETER_SET = "initialValues"

#: the SignalSource utility FMU (fmus_src/SignalSource)
SIGNAL_SOURCE = "SignalSource"
SS_CHANNELS = 6
SS_MAX_BREAKPOINTS = 32

#: the master's value kinds -> SSC connector types (and SSV parameter types)
FMI_TO_SSC = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}


class SspError(ScenarioError):
    """A System Structure Package that cannot be written or run: names the file,
    the SSD element (an XPath-like location) and the problem."""


def qname(prefix: str, tag: str) -> str:
    """``{namespace}tag`` of a prefixed SSP tag."""
    return f"{{{NS[prefix]}}}{tag}"


def unique_name(base: str, taken: set[str]) -> str:
    """base, or base_2, base_3, ... : the first not in taken (which it joins)."""
    name, i = base, 2
    while name in taken:
        name = f"{base}_{i}"
        i += 1
    taken.add(name)
    return name


def _schema_path() -> Path | None:
    try:
        import fmpy
    except ImportError:  # pragma: no cover
        return None
    p = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
    return p if p.is_file() else None


def schema_errors(root: etree._Element) -> list[str]:
    """Violations of the SSP 1.0 SSD schema (empty when valid or no schema is found)."""
    p = _schema_path()
    if p is None:
        return []
    schema = etree.XMLSchema(etree.parse(str(p)))
    if schema.validate(root):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]
