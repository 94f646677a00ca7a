"""System Structure Packages (SSP 1.0): export a scenario for other co-simulation
masters, and read an ``.ssp`` back into a scenario this orchestrator runs.

:func:`export_ssp` writes a zip archive with

* ``SystemStructure.ssd``: one ``ssd:Component`` per scenario component
  (``source="resources/<FMU file>"``), its inputs and outputs as connectors with
  their types and units (``ssc:Real unit="V"``), its bound parameters as connectors of
  kind ``parameter``, the connections, and an inline ``ssv:ParameterSet`` per
  component with the scenario's parameters and start values; the units used
  (``ssd:Units``); the ``ssd:DefaultExperiment`` (start, stop) carrying the step size
  as an OSP annotation (``osp:FixedStepAlgorithm baseStepSize``, read by libcosim)
  and as an annotation of ours (``org.traction-cosim``), which also carries what SSP
  has no element for (master algorithm, recording, plots, signal names);
* ``resources/``: the FMUs, one copy per distinct FMU file;
* the scenario's signal sources as ``SignalSource`` components (the utility FMU,
  6 channels of up to 32 breakpoints each: constants become 1-point tables), its
  breakpoints bound as parameters and its outputs connected to the signal targets.

Connector, parameter and element names follow SSP 1.0 with the prefixes ``ssd``,
``ssc``, ``ssv`` (libcosim's parser matches these prefixes literally). The SSD is
validated against the SSP 1.0 XSD that fmpy ships (``fmpy/ssp/schema``).

:func:`load_ssp` reads an ``.ssp`` (ours or another tool's, within what the
orchestrator can run: a flat system of FMU components, inline or ``.ssv`` parameter
sets, plain connections) into a scenario document; ``SignalSource`` components are
turned back into the scenario's signals by default. Every problem raises
:class:`SspError` naming the file, the SSD element and what is wrong.
"""
from __future__ import annotations

import hashlib
import logging
import math
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree

from .scenario import Scenario, ScenarioError, VarRef

log = logging.getLogger(__name__)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "tc": "https://traction-cosim.org/SSP/annotations",
}
#: annotation types (SSP: reverse domain names)
OSP_ANNOTATION = "com.opensimulationplatform"
TC_ANNOTATION = "org.traction-cosim"
SSD_NAME = "SystemStructure.ssd"

#: the SignalSource utility FMU (fmus_src/SignalSource)
SIGNAL_SOURCE = "SignalSource"
SS_CHANNELS = 6
SS_MAX_BREAKPOINTS = 32

_FMI_TO_SSC = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}


class SspError(ScenarioError):
    """A System Structure Package that cannot be written or run: names the file,
    the SSD element (an XPath-like location) and the problem."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _num(x: float) -> str:
    """Shortest text that reads back as the same double (xs:double syntax)."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{x} cannot be written to an SSP")
    r = repr(x)
    return r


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


# =================================================================================
# export


@dataclass
class _Channel:
    signal: Any  # SignalFeed
    channel: int  # 1-based


@dataclass
class _SourceInstance:
    name: str
    position: Any = None  # Variable of the position output, track tables only
    channels: list[_Channel] = field(default_factory=list)


def _unique_name(base: str, taken: set[str]) -> str:
    name, i = base, 2
    while name in taken:
        name = f"{base}_{i}"
        i += 1
    taken.add(name)
    return name


def _signal_instances(system, taken: set[str]) -> list[_SourceInstance]:
    """Group the scenario's signals into SignalSource instances: time tables and
    constants together, track tables per position output; 6 channels each."""
    groups: dict[str | None, list] = {}
    for feed in system.signals:
        key = feed.position.ref if feed.position is not None else None
        groups.setdefault(key, []).append(feed)
    out = []
    for key, feeds in groups.items():
        for i in range(0, len(feeds), SS_CHANNELS):
            inst = _SourceInstance(_unique_name("signals" if key is None else "track", taken))
            inst.position = feeds[0].position
            inst.channels = [_Channel(f, j + 1) for j, f in enumerate(feeds[i:i + SS_CHANNELS])]
            out.append(inst)
    return out


def _channel_parameters(feed, c: int, file) -> list[tuple[str, str, Any]]:
    """(name, ssv type, value) of channel c for one signal."""
    spec = feed.spec
    if spec.kind == "constant":
        value = spec.value
        xs, ys, axis, interp = [0.0], [1.0 if value is True else 0.0 if value is False else float(value)], 0, 1
    else:
        key = "time_s" if spec.kind == "time_table" else "position_m"
        if len(spec.breakpoints) > SS_MAX_BREAKPOINTS:
            raise ScenarioError(
                file, f"{spec.json_path}.{key}",
                f"signal {spec.name} has {len(spec.breakpoints)} breakpoints; the SSP export carries "
                f"signals in the SignalSource FMU, which holds at most {SS_MAX_BREAKPOINTS} per signal "
                "(split the table into several signals or resample it)")
        xs, ys = spec.breakpoints, [float(v) for v in spec.values]
        axis = 0 if spec.kind == "time_table" else 1
        interp = 1 if spec.interpolation == "step" else 0
    p = [(f"ch{c}_n", "Integer", len(xs)), (f"ch{c}_axis", "Integer", axis),
         (f"ch{c}_interpolation", "Integer", interp)]
    for k, (x, y) in enumerate(zip(xs, ys), start=1):
        p += [(f"ch{c}_x{k}", "Real", float(x)), (f"ch{c}_y{k}", "Real", float(y))]
    return p


def _annotations(parent, items: list[tuple[str, etree._Element]]) -> None:
    if not items:
        return
    anns = etree.SubElement(parent, _q("ssd", "Annotations"))
    for typ, content in items:
        a = etree.SubElement(anns, _q("ssc", "Annotation"), type=typ)
        a.append(content)


def _type_element(parent, kind: str, unit: str | None) -> None:
    el = etree.SubElement(parent, _q("ssc", _FMI_TO_SSC[kind]))
    if kind == "real" and unit:
        el.set("unit", unit)


def _connector(parent, name: str, kind: str, vkind: str, unit: str | None, description: str = "") -> None:
    c = etree.SubElement(parent, _q("ssd", "Connector"), name=name, kind=kind)
    if description:
        c.set("description", description)
    _type_element(c, vkind, unit)


def _parameter_set(parent, set_name: str, params: list[tuple[str, str, Any, str | None]]) -> None:
    """ssd:ParameterBindings with one inline ssv:ParameterSet of (name, type, value, unit)."""
    if not params:
        return
    pbs = etree.SubElement(parent, _q("ssd", "ParameterBindings"))
    pb = etree.SubElement(pbs, _q("ssd", "ParameterBinding"))
    pv = etree.SubElement(pb, _q("ssd", "ParameterValues"))
    ps = etree.SubElement(pv, _q("ssv", "ParameterSet"), version="1.0", name=set_name)
    plist = etree.SubElement(ps, _q("ssv", "Parameters"))
    for name, typ, value, unit in params:
        p = etree.SubElement(plist, _q("ssv", "Parameter"), name=name)
        if typ == "Real":
            v = etree.SubElement(p, _q("ssv", "Real"), value=_num(value))
            if unit:
                v.set("unit", unit)
        elif typ == "Integer":
            etree.SubElement(p, _q("ssv", "Integer"), value=str(int(value)))
        elif typ == "Boolean":
            etree.SubElement(p, _q("ssv", "Boolean"), value="true" if value else "false")
        else:
            etree.SubElement(p, _q("ssv", "String"), value=str(value))


_SSV_TYPES = {"real": "Real", "integer": "Integer", "boolean": "Boolean", "string": "String"}


def _unit_definitions(system) -> dict[str, Any]:
    units = {}
    for comp in system.components.values():
        for u in comp.md.unitDefinitions or []:
            units.setdefault(u.name, u)
    return units


def build_ssd(system, resources: dict[str, str], signal_fmu: Path | None,
              unconnected_inputs: bool = False) -> tuple[etree._Element, list]:
    """The SSD element tree of a checked system; ``resources`` maps FMU paths to
    their names inside the archive. Returns (root, signal instances).

    Connectors are the outputs and the fed inputs of each component; an unconnected
    input (it keeps its start value) gets a connector only with ``unconnected_inputs``
    (fmpy's simulate_ssp wires such a connector to the source of the connector before
    it)."""
    sc: Scenario = system.scenario
    file = sc.path
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp", "tc")},
                         name=sc.name, version="1.0", generationTool="traction-cosim orchestrator.ssp")
    if sc.description:
        root.set("description", sc.description)
    sysel = etree.SubElement(root, _q("ssd", "System"), name=sc.name)
    if sc.description:
        sysel.set("description", sc.description)
    elements = etree.SubElement(sysel, _q("ssd", "Elements"))
    used_units: set[str] = set()
    taken = set(system.components)
    sources = _signal_instances(system, taken) if system.signals else []
    if sources and signal_fmu is None:
        raise ScenarioError(file, "$.signals", "the SignalSource FMU is needed to export signals but is not built")

    for name, comp in system.components.items():
        spec = comp.spec
        el = etree.SubElement(elements, _q("ssd", "Component"), name=name,
                              type="application/x-fmu-sharedlibrary", source=resources[str(spec.fmu_path)])
        desc = spec_description(sc, name)
        if desc:
            el.set("description", desc)
        conns = etree.SubElement(el, _q("ssd", "Connectors"))
        bound = {v.name for v, _ in comp.settings}
        for v in comp.variables.values():
            if v.kind not in _FMI_TO_SSC:
                continue
            if v.causality == "input" and not unconnected_inputs and system.feeder_of(v) is None:
                continue
            if v.causality in ("input", "output"):
                _connector(conns, v.name, v.causality, v.kind, v.unit)
                if v.kind == "real" and v.unit:
                    used_units.add(v.unit)
            elif v.causality == "parameter" and v.name in bound:
                _connector(conns, v.name, "parameter", v.kind, v.unit)
        params = [(v.name, _SSV_TYPES[v.kind], value, v.unit if v.kind == "real" else None)
                  for v, value in comp.settings]
        _parameter_set(el, f"{name} parameters and start values", params)
        tc = etree.Element(_q("tc", "Component"), stepMultiple=str(spec.step_multiple), interface=spec.interface)
        if spec.solver_step_s is not None:
            tc.set("solverStep", _num(spec.solver_step_s))
        anns = [(TC_ANNOTATION, tc)]
        if spec.step_multiple > 1:
            anns.insert(0, (OSP_ANNOTATION, etree.Element(_q("osp", "StepSizeHint"),
                                                          value=_num(spec.step_multiple * sc.step_s))))
        _annotations(el, anns)

    for inst in sources:
        el = etree.SubElement(elements, _q("ssd", "Component"), name=inst.name,
                              type="application/x-fmu-sharedlibrary", source=resources[str(signal_fmu)],
                              description="the scenario's signal sources (SignalSource tables)")
        conns = etree.SubElement(el, _q("ssd", "Connectors"))
        if inst.position is not None:
            _connector(conns, "x", "input", "real", "m", "position along the track")
            used_units.add("m")
        params: list = []
        tcs = etree.Element(_q("tc", "Signals"))
        for ch in inst.channels:
            feed, c = ch.signal, ch.channel
            spec = feed.spec
            units = {t.unit for t in feed.targets if t.unit}
            unit = spec.unit or (units.pop() if len(units) == 1 else None)
            if feed.kind == "boolean":
                raise ScenarioError(file, f"{spec.json_path}.to",
                                    f"signal {spec.name} feeds Boolean input(s); the SSP export's SignalSource "
                                    "has Real and Integer outputs only")
            out = f"y{c}" if feed.kind == "real" else f"y{c}_int"
            _connector(conns, out, "output", feed.kind, unit, f"signal {spec.name}")
            if unit and feed.kind == "real":
                used_units.add(unit)
            for pname, typ, value in _channel_parameters(feed, c, file):
                params.append((pname, typ, value, None))
            s = etree.SubElement(tcs, _q("tc", "Signal"), channel=str(c), name=spec.name, type=spec.kind,
                                 interpolation=spec.interpolation)
            desc = (sc.raw.get("signals", {}).get(spec.name, {}) or {}).get("description")
            if desc:
                s.set("description", desc)
            if spec.unit:
                s.set("unit", spec.unit)
            if isinstance(spec.value, bool):
                s.set("boolean", "true")
        for pname, typ, _, _ in params:
            _connector(conns, pname, "parameter", typ.lower(), None)
        _parameter_set(el, f"{inst.name} tables", params)
        _annotations(el, [(TC_ANNOTATION, tcs)])

    cons = etree.SubElement(sysel, _q("ssd", "Connections"))

    def connect(a: str, ac: str, b: str, bc: str) -> None:
        etree.SubElement(cons, _q("ssd", "Connection"), startElement=a, startConnector=ac, endElement=b, endConnector=bc)

    for c in system.connections:
        connect(c.source.component, c.source.name, c.target.component, c.target.name)
    for inst in sources:
        if inst.position is not None:
            connect(inst.position.component, inst.position.name, inst.name, "x")
        for ch in inst.channels:
            out = f"y{ch.channel}" if ch.signal.kind == "real" else f"y{ch.channel}_int"
            for t in ch.signal.targets:
                connect(inst.name, out, t.component, t.name)
    if not len(cons):
        sysel.remove(cons)

    rec = sc.record if sc.record == "outputs" else " ".join(str(v) for v in sc.record)
    tcs = etree.Element(_q("tc", "Scenario"), method=sc.method, stepSize=_num(sc.step_s),
                        initIterations=str(sc.init_iterations), decimation=str(sc.decimation), record=rec)
    if sc.plots is not None:
        tcs.set("plots", " ".join(str(p) for p in sc.plots))
    _annotations(sysel, [(TC_ANNOTATION, tcs)])

    # units, from the FMUs' unit definitions
    defs = _unit_definitions(system)
    if used_units:
        units_el = etree.SubElement(root, _q("ssd", "Units"))
        for uname in sorted(used_units):
            u = etree.SubElement(units_el, _q("ssc", "Unit"), name=uname)
            bu = etree.SubElement(u, _q("ssc", "BaseUnit"))
            d = defs.get(uname)
            base = d.baseUnit if d is not None else None
            if base is not None:
                for attr in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
                    val = getattr(base, attr, 0)
                    if val:
                        bu.set(attr, str(int(val)))
                if getattr(base, "factor", 1.0) not in (None, 1, 1.0):
                    bu.set("factor", _num(base.factor))
                if getattr(base, "offset", 0.0) not in (None, 0, 0.0):
                    bu.set("offset", _num(base.offset))
    de = etree.SubElement(root, _q("ssd", "DefaultExperiment"), startTime=_num(sc.start_time_s),
                          stopTime=_num(sc.stop_time_s))
    alg = etree.Element(_q("osp", "Algorithm"))
    etree.SubElement(alg, _q("osp", "FixedStepAlgorithm"), baseStepSize=_num(sc.step_s))
    _annotations(de, [(OSP_ANNOTATION, alg),
                      (TC_ANNOTATION, etree.Element(_q("tc", "Master"), method=sc.method, stepSize=_num(sc.step_s)))])
    return root, sources


def spec_description(sc: Scenario, name: str) -> str:
    return ((sc.raw.get("components", {}) or {}).get(name, {}) or {}).get("description", "")


def export_ssp(scenario, out_path: str | Path, overrides: list[str] | dict | None = None,
               algorithm: str | None = None, step_s: float | None = None,
               stop_time_s: float | None = None, unconnected_inputs: bool = False) -> Path:
    """Write the scenario (a built-in name, a path, a dict or a loaded Scenario) as a
    System Structure Package. The scenario is checked against its FMUs first (a bad
    scenario raises ScenarioError and writes nothing). ``overrides``, ``algorithm``,
    ``step_s`` and ``stop_time_s`` are applied as for a run. Unconnected inputs get no
    connector unless ``unconnected_inputs`` (see :func:`build_ssd`). Returns the .ssp
    path."""
    from . import fmus
    from .api import prepare

    system = prepare(scenario, overrides, algorithm, step_s, stop_time_s)
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".ssp":
        raise ScenarioError(out_path, "OUT", "the output file name must end in .ssp")
    signal_fmu = None
    if system.signals:
        try:
            signal_fmu = fmus.fmu_path(SIGNAL_SOURCE)
        except FileNotFoundError as e:
            raise ScenarioError(system.scenario.path, "$.signals", str(e)) from None
    # one copy per distinct FMU file; same file names from different folders get a suffix
    resources: dict[str, str] = {}
    names: set[str] = set()
    paths = [c.spec.fmu_path for c in system.components.values()] + ([signal_fmu] if signal_fmu else [])
    for p in paths:
        key = str(p)
        if key in resources:
            continue
        stem, n = p.stem, 2
        fname = p.name
        while fname in names:
            fname = f"{stem}_{n}{p.suffix}"
            n += 1
        names.add(fname)
        resources[key] = f"resources/{fname}"
    root, _ = build_ssd(system, resources, signal_fmu, unconnected_inputs)
    errors = schema_errors(root)
    if errors:  # a bug of this module, never the user's
        raise RuntimeError("the exported SystemStructure.ssd violates the SSP 1.0 schema: " + "; ".join(errors[:5]))
    xml = etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_path.with_name(out_path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(SSD_NAME, xml)
        for src, arc in resources.items():
            z.write(src, arc, compress_type=zipfile.ZIP_STORED)
    os.replace(tmp, out_path)
    return out_path


# =================================================================================
# import


def _where(el: etree._Element) -> str:
    """An XPath-like location of an SSD element, with its name attribute."""
    parts = []
    while el is not None and isinstance(el.tag, str):
        qn = etree.QName(el)
        prefix = next((p for p, u in NS.items() if u == qn.namespace), None)
        tag = f"{prefix}:{qn.localname}" if prefix else qn.localname
        if el.get("name") is not None:
            tag += f"[@name='{el.get('name')}']"
        parts.append(tag)
        el = el.getparent()
    return "/" + "/".join(reversed(parts))


def extract_dir_for(path: Path) -> Path:
    """A folder holding the unpacked SSP, reused while the archive is unchanged."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return Path(tempfile.gettempdir()) / "traction-cosim-ssp" / h.hexdigest()[:20]


def _unpack(path: Path, z: zipfile.ZipFile) -> Path:
    dest = extract_dir_for(path)
    marker = dest / ".complete"
    if not marker.is_file():
        tmp = Path(tempfile.mkdtemp(prefix="unpack-", dir=dest.parent if dest.parent.is_dir() else None))
        z.extractall(tmp)
        dest.parent.mkdir(parents=True, exist_ok=True)
        if dest.exists():
            shutil.rmtree(dest, ignore_errors=True)
        try:
            os.replace(tmp, dest)
        except OSError:  # another process won the race
            shutil.rmtree(tmp, ignore_errors=True)
        (dest / ".complete").touch()
    return dest


def _parse_value(p: etree._Element, file: str, var, owner: str) -> Any:
    """The value of an ssv:Parameter for FMU variable var (checked against its type)."""
    typed = [c for c in p if isinstance(c.tag, str) and etree.QName(c).namespace == NS["ssv"]]
    if not typed:
        raise SspError(file, _where(p), "parameter without a typed value (ssv:Real, ssv:Integer, ...)")
    t = typed[0]
    typ = etree.QName(t).localname
    text = t.get("value")
    if text is None:
        raise SspError(file, _where(t), "no value attribute")
    try:
        if typ == "Real":
            value: Any = float(text)
        elif typ in ("Integer", "Enumeration"):
            value = int(text)
        elif typ == "Boolean":
            if text not in ("true", "false", "1", "0"):
                raise ValueError(text)
            value = text in ("true", "1")
        elif typ == "String":
            value = text
        else:
            raise SspError(file, _where(t), f"ssv:{typ} parameters are not supported")
    except ValueError:
        raise SspError(file, _where(t), f"value {text!r} is not a valid {typ}") from None
    kind = var.kind
    if kind == "real" and typ in ("Real", "Integer"):
        return float(value)
    if kind == "integer" and typ == "Integer":
        return value
    if kind == "integer" and typ == "Real" and float(value).is_integer():
        return int(value)
    if kind == "boolean" and typ == "Boolean":
        return value
    if kind == "string" and typ == "String":
        return value
    raise SspError(file, _where(t), f"type mismatch: {owner}.{var.name} is {var.fmi_type}, the parameter is ssv:{typ} {text!r}")


def _parameter_sets(comp_el, z: zipfile.ZipFile, file: str) -> list[etree._Element]:
    """The ssv:ParameterSet elements bound to a component (inline or .ssv files),
    in binding order (later ones take priority)."""
    sets = []
    for pb in comp_el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
        if pb.find("ssd:ParameterMapping", NS) is not None:
            raise SspError(file, _where(pb), "ssd:ParameterMapping is not supported by this orchestrator")
        src = pb.get("source")
        if src is not None:
            if src.startswith("resources/") or not ("://" in src or src.startswith("/")):
                try:
                    doc = etree.fromstring(z.read(src))
                except KeyError:
                    raise SspError(file, _where(pb), f"parameter file {src!r} is not in the archive") from None
                except etree.XMLSyntaxError as e:
                    raise SspError(f"{file}!{src}", "/", f"not well-formed XML: {e}") from None
                if doc.tag != _q("ssv", "ParameterSet"):
                    raise SspError(f"{file}!{src}", "/", "the root element is not ssv:ParameterSet")
                sets.append((doc, pb.get("prefix", "")))
            else:
                raise SspError(file, _where(pb), f"parameter source {src!r}: only files inside the archive are supported")
        for ps in pb.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
            sets.append((ps, pb.get("prefix", "")))
    return sets


def _read_md(fmu_file: Path, file: str, where: str):
    from fmpy.model_description import read_model_description

    try:
        return read_model_description(str(fmu_file), validate=False)
    except Exception as e:
        raise SspError(file, where, f"{fmu_file.name} is not a readable FMU: {e}") from None


def _fmu_variables(md) -> dict[str, Any]:
    from .system import Variable, _KINDS, _FMI3_KINDS, _unit_of

    kinds = _KINDS if md.fmiMajorVersion == 2 else _FMI3_KINDS
    return {v.name: Variable(component="", name=v.name, vr=v.valueReference, kind=kinds.get(v.type, v.type),
                             fmi_type=v.type, causality=v.causality, variability=v.variability, initial=v.initial,
                             unit=_unit_of(v), start=v.start, description=v.description or "")
            for v in md.modelVariables}


def _annotation(el, typ: str, tag: str):
    for a in el.findall("ssd:Annotations/ssc:Annotation", NS):
        if a.get("type") == typ:
            found = a.find(tag, NS)
            if found is not None:
                return found
    return None


def _float_attr(el, attr: str, file: str) -> float | None:
    text = el.get(attr)
    if text is None:
        return None
    try:
        return float(text)
    except ValueError:
        raise SspError(file, _where(el), f"{attr}={text!r} is not a number") from None


@dataclass
class _Comp:
    name: str
    el: Any
    fmu: Path
    md: Any
    variables: dict
    values: dict  # variable name -> value
    signal_source: bool


def _round_half_away(y: float) -> int:
    return int(math.floor(abs(y) + 0.5)) * (1 if y >= 0 else -1)


def _as_signals(comp: _Comp, connections: list[tuple[str, str, str, str, Any]], file: str,
                taken: set[str]) -> tuple[dict, set[int]] | None:
    """The scenario signals equivalent to a SignalSource component, or None when the
    component cannot be written as the orchestrator's signals (it then stays an FMU).
    Returns ({signal name: signal}, indices of the connections it replaces)."""
    values = comp.values

    def par(name: str):
        if name in values:
            return values[name]
        v = comp.variables[name]
        s = v.start
        return int(s) if v.kind == "integer" else float(s)

    names = {}
    ann = _annotation(comp.el, TC_ANNOTATION, "tc:Signals")
    if ann is not None:
        for s in ann.findall("tc:Signal", NS):
            names[int(s.get("channel", "0"))] = s
    position = None
    used: set[int] = set()
    for i, (a, ac, b, bc, _) in enumerate(connections):
        if b == comp.name and bc == "x":
            position = f"{a}.{ac}"
            used.add(i)
    signals = {}
    for c in range(1, SS_CHANNELS + 1):
        outs = {f"y{c}": "real", f"y{c}_int": "integer"}
        targets: dict[str, list[str]] = {"real": [], "integer": []}
        for i, (a, ac, b, bc, _) in enumerate(connections):
            if a == comp.name and ac in outs:
                targets[outs[ac]].append(f"{b}.{bc}")
                used.add(i)
        for kind, tos in targets.items():
            if not tos:
                continue
            n, axis, interp = par(f"ch{c}_n"), par(f"ch{c}_axis"), par(f"ch{c}_interpolation")
            xs = [par(f"ch{c}_x{k}") for k in range(1, n + 1)]
            ys = [par(f"ch{c}_y{k}") for k in range(1, n + 1)]
            info = names.get(c)
            base = info.get("name") if info is not None else f"{comp.name}_ch{c}"
            if kind == "integer":
                if n > 1 and interp != 1:
                    return None  # rounding a linear table: only the FMU does that
                ys = [_round_half_away(y) for y in ys]
            name = _unique_name(base if kind == "real" or not targets["real"] else f"{base}_int", taken)
            sig: dict[str, Any] = {}
            if info is not None and info.get("description"):
                sig["description"] = info.get("description")
            if info is not None and info.get("unit"):
                sig["unit"] = info.get("unit")
            if n == 1 and (info is None or info.get("type") == "constant"):
                value: Any = ys[0]
                if info is not None and info.get("boolean") == "true":
                    value = bool(value)
                sig.update(type="constant", value=value)
            elif axis == 0:
                sig.update(type="time_table", interpolation="step" if interp == 1 else "linear", time_s=xs, values=ys)
            else:
                if position is None:
                    raise SspError(file, _where(comp.el),
                                   f"channel {c} is a table over x but no connection feeds {comp.name}.x")
                sig.update(type="track_table", position=position,
                           interpolation="step" if interp == 1 else "linear", position_m=xs, values=ys)
            sig["to"] = tos
            signals[name] = sig
    return signals, used


def load_ssp(path: str | Path, signal_sources: str = "native") -> dict:
    """Read a System Structure Package into a scenario document (a dict that
    :func:`orchestrator.scenario.load_scenario` accepts). The FMUs are unpacked into a
    cache folder and referenced by absolute path.

    ``signal_sources``: ``"native"`` (default) turns SignalSource components into the
    scenario's signals (fed by the master, as in the scenario JSON); ``"fmu"`` keeps
    them as FMU components.
    """
    if signal_sources not in ("native", "fmu"):
        raise ValueError("signal_sources must be 'native' or 'fmu'")
    path = Path(path)
    file = str(path)
    try:
        z = zipfile.ZipFile(path)
    except FileNotFoundError:
        raise SspError(file, "/", "no such file") from None
    except (zipfile.BadZipFile, OSError) as e:
        raise SspError(file, "/", f"not an SSP (zip) archive: {e}") from None
    with z:
        try:
            xml = z.read(SSD_NAME)
        except KeyError:
            raise SspError(file, "/", f"the archive has no {SSD_NAME}") from None
        ssd_file = f"{file}!{SSD_NAME}"
        try:
            root = etree.fromstring(xml)
        except etree.XMLSyntaxError as e:
            raise SspError(ssd_file, "/", f"not well-formed XML: {e}") from None
        if root.tag != _q("ssd", "SystemStructureDescription"):
            raise SspError(ssd_file, "/" + etree.QName(root).localname,
                           "the root element is not ssd:SystemStructureDescription (SSP 1.0 namespace "
                           f"{NS['ssd']})")
        errors = schema_errors(root)
        if errors:
            raise SspError(ssd_file, "/", "violates the SSP 1.0 schema: " + "; ".join(errors[:3]))
        unpacked = _unpack(path, z)
        return _document(root, z, ssd_file, unpacked, signal_sources, path)


def _document(root, z, file: str, unpacked: Path, signal_sources: str, path: Path) -> dict:
    system = root.find("ssd:System", NS)
    for tag in ("ssd:Elements/ssd:System", "ssd:Elements/ssd:SignalDictionaryReference"):
        el = system.find(tag, NS)
        if el is not None:
            raise SspError(file, _where(el), f"{tag.split('/')[-1]} is not supported: the orchestrator runs a flat system of FMU components")
    if system.find("ssd:Connectors/ssd:Connector", NS) is not None:
        log.warning("%s: connectors of the system itself are ignored", file)
    names = set(z.namelist())
    comps: dict[str, _Comp] = {}
    for el in system.findall("ssd:Elements/ssd:Component", NS):
        name = el.get("name")
        where = _where(el)
        typ = el.get("type", "application/x-fmu-sharedlibrary")
        if typ != "application/x-fmu-sharedlibrary":
            raise SspError(file, where, f"component type {typ!r} is not supported (only FMUs)")
        if name in comps:
            raise SspError(file, where, f"a second component named {name!r}")
        if not name.isidentifier():
            raise SspError(file, where, f"component name {name!r} is not usable as an instance name (letters, digits, _)")
        src = el.get("source")
        if src.startswith("./"):
            src = src[2:]
        if "://" in src or src.startswith("/"):
            raise SspError(file, where, f"source {src!r}: only FMUs inside the archive are supported")
        if src not in names:
            raise SspError(file, where, f"source {src!r} is not in the archive")
        fmu = unpacked / src
        md = _read_md(fmu, file, where)
        variables = _fmu_variables(md)
        for c in el.findall("ssd:Connectors/ssd:Connector", NS):
            cname, kind = c.get("name"), c.get("kind")
            v = variables.get(cname)
            if v is None:
                raise SspError(file, _where(c), f"{fmu.name} ({name}) has no variable {cname!r}")
            expect = {"input": ("input",), "output": ("output",), "parameter": ("parameter", "structuralParameter"),
                      "calculatedParameter": ("calculatedParameter",)}.get(kind, ())
            if v.causality not in expect:
                raise SspError(file, _where(c), f"connector kind {kind!r} does not match {name}.{cname}, which has causality {v.causality!r}")
            ctype = next((etree.QName(t).localname for t in c if isinstance(t.tag, str)
                          and etree.QName(t).namespace == NS["ssc"]), None)
            if ctype is not None and _FMI_TO_SSC.get(v.kind) != ctype:
                raise SspError(file, _where(c), f"type mismatch: connector is ssc:{ctype}, {name}.{cname} is {v.fmi_type}")
        values: dict[str, Any] = {}
        for ps, prefix in _parameter_sets(el, z, file):
            for p in ps.findall("ssv:Parameters/ssv:Parameter", NS):
                pname = p.get("name")
                if prefix and pname.startswith(prefix):
                    pname = pname[len(prefix):]
                v = variables.get(pname)
                if v is None:
                    raise SspError(file, _where(p), f"{fmu.name} ({name}) has no variable {pname!r} "
                                                    "(SSP allows ignoring it; this orchestrator does not, to catch typos)")
                values[pname] = _parse_value(p, file, v, name)
        is_source = md.modelName == SIGNAL_SOURCE and md.coSimulation is not None
        comps[name] = _Comp(name, el, fmu, md, variables, values, is_source)

    connections = []
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        where = _where(c) + f"[{c.get('startElement')}.{c.get('startConnector')} -> {c.get('endElement')}.{c.get('endConnector')}]"
        a, ac, b, bc = c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector")
        if a is None or b is None:
            raise SspError(file, where, "connections to the system's own connectors are not supported")
        for e, con in ((a, ac), (b, bc)):
            if e not in comps:
                raise SspError(file, where, f"no component named {e!r}")
            if con not in comps[e].variables:
                raise SspError(file, where, f"{comps[e].fmu.name} ({e}) has no variable {con!r}")
        if len([t for t in c if isinstance(t.tag, str) and etree.QName(t).localname not in ("Annotations", "ConnectionGeometry")]):
            raise SspError(file, where, "transformations on connections are not supported")
        connections.append((a, ac, b, bc, c))

    # experiment and master
    de = root.find("ssd:DefaultExperiment", NS)
    if de is None:
        raise SspError(file, _where(root), "no ssd:DefaultExperiment: the start and stop time are needed")
    start = _float_attr(de, "startTime", file) or 0.0
    stop = _float_attr(de, "stopTime", file)
    if stop is None:
        raise SspError(file, _where(de), "no stopTime")
    master = _annotation(de, TC_ANNOTATION, "tc:Master")
    osp = _annotation(de, OSP_ANNOTATION, "osp:Algorithm")
    step = None
    if master is not None:
        step = _float_attr(master, "stepSize", file)
    if step is None and osp is not None:
        fs = osp.find("osp:FixedStepAlgorithm", NS)
        if fs is not None:
            step = _float_attr(fs, "baseStepSize", file)
    if step is None:
        raise SspError(file, _where(de), "no communication step size (annotation osp:FixedStepAlgorithm "
                                         "baseStepSize or tc:Master stepSize)")
    scen = _annotation(system, TC_ANNOTATION, "tc:Scenario")
    doc: dict[str, Any] = {"name": root.get("name") or path.stem}
    desc = system.get("description") or root.get("description")
    if desc:
        doc["description"] = desc
    doc["start_time_s"] = start
    doc["stop_time_s"] = stop
    doc["components"] = {}
    signals: dict[str, Any] = {}
    dropped: set[int] = set()
    taken = set(comps)
    for name, comp in comps.items():
        if comp.signal_source and signal_sources == "native":
            conv = _as_signals(comp, connections, file, taken)
            if conv is not None:
                sigs, used = conv
                signals.update(sigs)
                dropped |= used
                continue
        entry: dict[str, Any] = {"fmu": str(comp.fmu)}
        if comp.el.get("description"):
            entry["description"] = comp.el.get("description")
        params = {n: v for n, v in comp.values.items() if comp.variables[n].causality in ("parameter", "structuralParameter")}
        starts = {n: v for n, v in comp.values.items() if n not in params}
        if params:
            entry["parameters"] = params
        if starts:
            entry["start_values"] = starts
        tc = _annotation(comp.el, TC_ANNOTATION, "tc:Component")
        hint = _annotation(comp.el, OSP_ANNOTATION, "osp:StepSizeHint")
        if tc is not None:
            if tc.get("stepMultiple") and tc.get("stepMultiple") != "1":
                entry["step_multiple"] = int(tc.get("stepMultiple"))
            if tc.get("interface") and tc.get("interface") != "auto":
                entry["interface"] = tc.get("interface")
            if tc.get("solverStep"):
                entry["solver_step_s"] = float(tc.get("solverStep"))
        elif hint is not None:
            m = _float_attr(hint, "value", file) / step
            if abs(m - round(m)) > 1e-9 or round(m) < 1:
                raise SspError(file, _where(hint), f"step size hint {hint.get('value')} s is not a whole multiple of the step {step} s")
            if round(m) > 1:
                entry["step_multiple"] = int(round(m))
        doc["components"][name] = entry
    doc["connections"] = [f"{a}.{ac} -> {b}.{bc}" for i, (a, ac, b, bc, _) in enumerate(connections) if i not in dropped]
    if signals:
        doc["signals"] = signals
    alg: dict[str, Any] = {"step_s": step}
    method = (master.get("method") if master is not None else None) or (scen.get("method") if scen is not None else None)
    if method:
        alg["method"] = method
    if scen is not None and scen.get("initIterations"):
        alg["init_iterations"] = int(scen.get("initIterations"))
    doc["algorithm"] = alg
    if scen is not None:
        rec: dict[str, Any] = {}
        if scen.get("record") and scen.get("record") != "outputs":
            rec["variables"] = scen.get("record").split()
        if scen.get("decimation"):
            rec["decimation"] = int(scen.get("decimation"))
        if rec:
            doc["recording"] = rec
        if scen.get("plots"):
            doc["plots"] = [int(p) for p in scen.get("plots").split()]
    return doc


def parameter_set_for_fmpy(path: str | Path) -> Any:
    """All ParameterBindings of an SSP as one fmpy ParameterSet with the names
    fmpy.ssp.simulation.simulate_ssp expects ('component.variable'): simulate_ssp
    applies only the set it is given, not the bindings in the SSD."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd

    ssd = read_ssd(str(path))
    out = ParameterSet(name="bindings")
    for comp in ssd.system.elements:
        for b in comp.parameterBindings:
            for ps in b.parameterValues:
                for p in ps.parameters:
                    out.parameters.append(Parameter(name=f"{comp.name}.{p.name}", type=p.type, value=p.value))
    return out


__all__ = ["SspError", "export_ssp", "load_ssp", "parameter_set_for_fmpy", "schema_errors", "VarRef"]
