"""Writing a built, checked :class:`~orchestrator.system.System` as a System
Structure Package (SSP 1.0), a zip archive with

* ``SystemStructure.ssd``: one ``ssd:Component`` per scenario component
  (``source="resources/<FMU file>"``), its inputs and outputs as connectors with
  their types and units (``ssc:Real unit="V"``), its bound parameters as connectors of
  kind ``parameter``, the connections, and an inline ``ssv:ParameterSet`` per
  component with the scenario's parameters and start values, every set under the one
  name :data:`~orchestrator.ssp.common.PARAMETER_SET`; the units used (``ssd:Units``);
  the ``ssd:DefaultExperiment`` (start, stop);
* the tool settings as annotations, each where its importer reads it (SSP 1.0,
  SystemStructureCommon.xsd, ``ssc:Annotation/@type``: types in reverse domain name
  notation "of a domain that is controlled by the entity defining the semantics and
  content of the annotation", e.g. the tool vendor's; an importer acts on the types
  it knows, so one SSD carries each tool's settings side by side): the step size for
  libcosim (``osp:FixedStepAlgorithm baseStepSize`` in the default experiment's
  annotations) and for OMSimulator (``oms:FixedStepMaster`` in the system's first
  annotation); ours (``org.traction-cosim``, on the system and the default
  experiment) carries what SSP has no element for (master algorithm, recording,
  plots, signal names, each component's step multiple and interface). Components
  carry no annotation of ours: OMSimulator refuses any child of ``ssd:Component``
  but connectors, geometry and parameter bindings (see :func:`_component_element`);
* ``resources/``: the FMUs, one copy per distinct FMU file;
* the scenario's signal sources as ``SignalSource`` components (the utility FMU,
  6 channels of up to 32 breakpoints each: constants become 1-point tables), its
  breakpoints bound as parameters and its outputs connected to the signal targets.

Connector, parameter and element names follow SSP 1.0 with the prefixes ``ssd``,
``ssc``, ``ssv`` (libcosim's parser matches these prefixes literally). The SSD is
validated against the SSP 1.0 XSD that fmpy ships (``fmpy/ssp/schema``).
"""
from __future__ import annotations

import math
import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree

from .. import fmus
from ..errors import ScenarioError
from ..scenario import Scenario
from ..system import Component, SignalFeed, System
from .common import (FMI_TO_SSC, NS, OMS_ANNOTATION, OSP_ANNOTATION, PARAMETER_SET, SIGNAL_SOURCE, SS_CHANNELS,
                     SS_MAX_BREAKPOINTS, SSD_NAME, TC_ANNOTATION, qname, schema_errors, unique_name)


def _num(x: float) -> str:
    """Shortest text that reads back as the same double (xs:double syntax)."""
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"{x} cannot be written to an SSP")
    return repr(x)


@dataclass
class _Channel:
    signal: SignalFeed
    channel: int  # 1-based


@dataclass
class _SourceInstance:
    name: str
    position: Any = None  # Variable of the position output, track tables only
    channels: list[_Channel] = field(default_factory=list)


def _signal_instances(system: System, taken: set[str]) -> list[_SourceInstance]:
    """Group the scenario's signals into SignalSource instances: time tables and
    constants together, track tables per position output; 6 channels each."""
    groups: dict[str | None, list] = {}
    for feed in system.signals:
        key = feed.position.ref if feed.position is not None else None
        groups.setdefault(key, []).append(feed)
    out = []
    for key, feeds in groups.items():
        for i in range(0, len(feeds), SS_CHANNELS):
            inst = _SourceInstance(unique_name("signals" if key is None else "track", taken))
            inst.position = feeds[0].position
            inst.channels = [_Channel(f, j + 1) for j, f in enumerate(feeds[i:i + SS_CHANNELS])]
            out.append(inst)
    return out


def _channel_parameters(feed: SignalFeed, c: int, file) -> list[tuple[str, str, Any]]:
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
    anns = etree.SubElement(parent, qname("ssd", "Annotations"))
    for typ, content in items:
        a = etree.SubElement(anns, qname("ssc", "Annotation"), type=typ)
        a.append(content)


def _connector(parent, name: str, kind: str, vkind: str, unit: str | None, description: str = "") -> None:
    c = etree.SubElement(parent, qname("ssd", "Connector"), name=name, kind=kind)
    if description:
        c.set("description", description)
    el = etree.SubElement(c, qname("ssc", FMI_TO_SSC[vkind]))
    if vkind == "real" and unit:
        el.set("unit", unit)


def _parameter_set(parent, params: list[tuple[str, str, Any, str | None]]) -> None:
    """ssd:ParameterBindings with one inline ssv:ParameterSet of (name, type, value, unit),
    named PARAMETER_SET (ssv:ParameterSet/@name is required by SSP 1.0 and has no
    meaning across components; ecos applies the sets of one name together)."""
    if not params:
        return
    pbs = etree.SubElement(parent, qname("ssd", "ParameterBindings"))
    pb = etree.SubElement(pbs, qname("ssd", "ParameterBinding"))
    pv = etree.SubElement(pb, qname("ssd", "ParameterValues"))
    ps = etree.SubElement(pv, qname("ssv", "ParameterSet"), version="1.0", name=PARAMETER_SET)
    plist = etree.SubElement(ps, qname("ssv", "Parameters"))
    for name, typ, value, unit in params:
        p = etree.SubElement(plist, qname("ssv", "Parameter"), name=name)
        if typ == "Real":
            v = etree.SubElement(p, qname("ssv", "Real"), value=_num(value))
            if unit:
                v.set("unit", unit)
        elif typ == "Integer":
            etree.SubElement(p, qname("ssv", "Integer"), value=str(int(value)))
        elif typ == "Boolean":
            etree.SubElement(p, qname("ssv", "Boolean"), value="true" if value else "false")
        else:
            etree.SubElement(p, qname("ssv", "String"), value=str(value))


def _component_element(elements, system: System, comp: Component, resources: dict[str, str],
                       unconnected_inputs: bool, used_units: set[str]) -> etree._Element:
    """One FMU component: connectors, parameter set, and an OSP step-size hint when it
    steps on a multiple of the base step. Returns our annotation's tc:Component (step
    multiple, interface, solver step), which goes into the system's annotation.

    The hint is the one annotation a component may get: libcosim and ecos read a step
    size hint only from the component's own ``ssd:Annotations`` (libcosim
    ssp_parser.cpp, ecos ssp.cpp parse_component), while OMSimulator's importer
    refuses every child of ``ssd:Component`` but ``ssd:Connectors``,
    ``ssd:ElementGeometry`` and ``ssd:ParameterBindings`` ("Unexpected tag",
    ComponentFMUCS::NewComponent and ComponentFMU3CS::NewComponent), although SSP 1.0
    allows ``ssd:Annotations`` there (SystemStructureDescription.xsd, TComponent). A scenario on one step (every shipped one)
    therefore loads in all three; a multirate one keeps its rates in libcosim and
    ecos, and OMSimulator (which steps all components alike) cannot read it."""
    spec, sc = comp.spec, system.scenario
    el = etree.SubElement(elements, qname("ssd", "Component"), name=comp.name,
                          type="application/x-fmu-sharedlibrary", source=resources[str(spec.fmu_path)])
    if spec.description:
        el.set("description", spec.description)
    conns = etree.SubElement(el, qname("ssd", "Connectors"))
    bound = {v.name for v, _ in comp.settings}
    for v in comp.variables.values():
        if v.kind not in FMI_TO_SSC:
            continue
        if v.causality == "input" and not unconnected_inputs and system.feeder_of(v) is None:
            continue
        if v.causality in ("input", "output"):
            _connector(conns, v.name, v.causality, v.kind, v.unit)
            if v.kind == "real" and v.unit:
                used_units.add(v.unit)
        elif v.causality == "parameter" and v.name in bound:
            _connector(conns, v.name, "parameter", v.kind, v.unit)
    params = [(v.name, FMI_TO_SSC[v.kind], value, v.unit if v.kind == "real" else None)
              for v, value in comp.settings]
    _parameter_set(el, params)
    if spec.step_multiple > 1:
        _annotations(el, [(OSP_ANNOTATION, etree.Element(qname("osp", "StepSizeHint"),
                                                         value=_num(spec.step_multiple * sc.step_s)))])
    tc = etree.Element(qname("tc", "Component"), name=comp.name, stepMultiple=str(spec.step_multiple),
                       interface=spec.interface)
    if spec.solver_step_s is not None:
        tc.set("solverStep", _num(spec.solver_step_s))
    return tc


def _signal_source_element(elements, inst: _SourceInstance, source: str, file,
                           used_units: set[str]) -> etree._Element:
    """One SignalSource component carrying up to 6 of the scenario's signals. Returns
    our annotation's tc:Signals (the signals' names and kinds), which goes into the
    system's annotation (no component annotations: see :func:`_component_element`)."""
    el = etree.SubElement(elements, qname("ssd", "Component"), name=inst.name,
                          type="application/x-fmu-sharedlibrary", source=source,
                          description="the scenario's signal sources (SignalSource tables)")
    conns = etree.SubElement(el, qname("ssd", "Connectors"))
    if inst.position is not None:
        _connector(conns, "x", "input", "real", "m", "position along the track")
        used_units.add("m")
    params: list = []
    tcs = etree.Element(qname("tc", "Signals"), component=inst.name)
    for ch in inst.channels:
        feed, c = ch.signal, ch.channel
        spec = feed.spec
        units = {t.unit for t in feed.targets if t.unit}
        unit = spec.unit or (units.pop() if len(units) == 1 else None)
        if feed.kind == "boolean":
            raise ScenarioError(file, f"{spec.json_path}.to",
                                f"signal {spec.name} feeds Boolean input(s); the SSP export's SignalSource "
                                "has Real and Integer outputs only")
        _connector(conns, _channel_output(ch), "output", feed.kind, unit, f"signal {spec.name}")
        if unit and feed.kind == "real":
            used_units.add(unit)
        for pname, typ, value in _channel_parameters(feed, c, file):
            params.append((pname, typ, value, None))
        s = etree.SubElement(tcs, qname("tc", "Signal"), channel=str(c), name=spec.name, type=spec.kind,
                             interpolation=spec.interpolation)
        if spec.description:
            s.set("description", spec.description)
        if spec.unit:
            s.set("unit", spec.unit)
        if isinstance(spec.value, bool):
            s.set("boolean", "true")
    for pname, typ, _, _ in params:
        _connector(conns, pname, "parameter", typ.lower(), None)
    _parameter_set(el, params)
    return tcs


def _channel_output(ch: _Channel) -> str:
    return f"y{ch.channel}" if ch.signal.kind == "real" else f"y{ch.channel}_int"


def _connections(sysel, system: System, sources: list[_SourceInstance]) -> None:
    cons = etree.SubElement(sysel, qname("ssd", "Connections"))

    def connect(a: str, ac: str, b: str, bc: str) -> None:
        etree.SubElement(cons, qname("ssd", "Connection"), startElement=a, startConnector=ac, endElement=b, endConnector=bc)

    for c in system.connections:
        connect(c.source.component, c.source.name, c.target.component, c.target.name)
    for inst in sources:
        if inst.position is not None:
            connect(inst.position.component, inst.position.name, inst.name, "x")
        for ch in inst.channels:
            for t in ch.signal.targets:
                connect(inst.name, _channel_output(ch), t.component, t.name)
    if not len(cons):
        sysel.remove(cons)


def _units(root, system: System, used_units: set[str]) -> None:
    """ssd:Units for the units used, from the FMUs' unit definitions."""
    if not used_units:
        return
    defs = {}
    for comp in system.components.values():
        for u in comp.md.unitDefinitions or []:
            defs.setdefault(u.name, u)
    units_el = etree.SubElement(root, qname("ssd", "Units"))
    for uname in sorted(used_units):
        u = etree.SubElement(units_el, qname("ssc", "Unit"), name=uname)
        bu = etree.SubElement(u, qname("ssc", "BaseUnit"))
        d = defs.get(uname)
        base = d.baseUnit if d is not None else None
        if base is None:
            continue
        for attr in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"):
            val = getattr(base, attr, 0)
            if val:
                bu.set(attr, str(int(val)))
        if getattr(base, "factor", 1.0) not in (None, 1, 1.0):
            bu.set("factor", _num(base.factor))
        if getattr(base, "offset", 0.0) not in (None, 0, 0.0):
            bu.set("offset", _num(base.offset))


def _omsimulator_settings(step_s: float) -> etree._Element:
    """OMSimulator's fixed-step co-simulation master at the scenario's step:
    ``oms:Annotations/oms:SimulationInformation/oms:FixedStepMaster``. Its SSP importer
    (Model::getSystemType, src/OMSimulatorLib/Model.cpp) takes a system's type from
    the *first* ``ssc:Annotation`` of the system's ``ssd:Annotations`` only, when that
    is of type ``org.openmodelica`` and holds ``oms:SimulationInformation``; an
    ``oms:FixedStepMaster`` there makes the system weakly coupled (co-simulation);
    without it the type is none and loading fails ("[NewSystem] internal error",
    "Unable to add System"). SystemWC::importFromSSD_SimulationInformation then reads
    the master's name from ``description`` ("oms-ma", its fixed-step master) and the
    step from ``stepSize``. Its parser matches the prefixed names literally (pugixml),
    so the prefix ``oms`` is part of the requirement."""
    oms = etree.Element(qname("oms", "Annotations"))
    info = etree.SubElement(oms, qname("oms", "SimulationInformation"))
    etree.SubElement(info, qname("oms", "FixedStepMaster"), description="oms-ma", stepSize=_num(step_s))
    return oms


def _experiment(root, sc: Scenario) -> None:
    de = etree.SubElement(root, qname("ssd", "DefaultExperiment"), startTime=_num(sc.start_time_s),
                          stopTime=_num(sc.stop_time_s))
    alg = etree.Element(qname("osp", "Algorithm"))
    etree.SubElement(alg, qname("osp", "FixedStepAlgorithm"), baseStepSize=_num(sc.step_s))
    _annotations(de, [(OSP_ANNOTATION, alg),
                      (TC_ANNOTATION, etree.Element(qname("tc", "Master"), method=sc.method, stepSize=_num(sc.step_s)))])


def build_ssd(system: System, resources: dict[str, str], signal_fmu: Path | None,
              unconnected_inputs: bool = False) -> tuple[etree._Element, list]:
    """The SSD element tree of a checked system; ``resources`` maps FMU paths to
    their names inside the archive. Returns (root, signal instances).

    Connectors are the outputs and the fed inputs of each component; an unconnected
    input (it keeps its start value) gets a connector only with ``unconnected_inputs``
    (fmpy's simulate_ssp wires such a connector to the source of the connector before
    it)."""
    sc = system.scenario
    file = sc.path
    root = etree.Element(qname("ssd", "SystemStructureDescription"),
                         nsmap={k: NS[k] for k in ("ssd", "ssc", "ssv", "osp", "oms", "tc")},
                         name=sc.name, version="1.0", generationTool="traction-cosim orchestrator.ssp")
    if sc.description:
        root.set("description", sc.description)
    sysel = etree.SubElement(root, qname("ssd", "System"), name=sc.name)
    if sc.description:
        sysel.set("description", sc.description)
    elements = etree.SubElement(sysel, qname("ssd", "Elements"))
    used_units: set[str] = set()
    sources = _signal_instances(system, set(system.components)) if system.signals else []
    if sources and signal_fmu is None:
        raise ScenarioError(file, "$.signals", "the SignalSource FMU is needed to export signals but is not built")
    ours = [_component_element(elements, system, comp, resources, unconnected_inputs, used_units)
            for comp in system.components.values()]
    ours += [_signal_source_element(elements, inst, resources[str(signal_fmu)], file, used_units)
             for inst in sources]
    _connections(sysel, system, sources)
    rec = sc.record if sc.record == "outputs" else " ".join(str(v) for v in sc.record)
    tcs = etree.Element(qname("tc", "Scenario"), method=sc.method, stepSize=_num(sc.step_s),
                        initIterations=str(sc.init_iterations), decimation=str(sc.decimation), record=rec)
    if sc.plots is not None:
        tcs.set("plots", " ".join(str(p) for p in sc.plots))
    tcs.extend(ours)
    # OMSimulator's first (it reads no other: _omsimulator_settings)
    _annotations(sysel, [(OMS_ANNOTATION, _omsimulator_settings(sc.step_s)), (TC_ANNOTATION, tcs)])
    _units(root, system, used_units)
    _experiment(root, sc)
    return root, sources


def _resource_names(paths: list[Path]) -> dict[str, str]:
    """FMU path -> its name in the archive: one copy per distinct FMU file; the same
    file name from different folders gets a suffix."""
    resources: dict[str, str] = {}
    names: set[str] = set()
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
    return resources


def write_ssp(system: System, out_path: str | Path, unconnected_inputs: bool = False) -> Path:
    """Write a built system as a System Structure Package (written to a temporary
    name, then renamed). Unconnected inputs get no connector unless
    ``unconnected_inputs`` (see :func:`build_ssd`). Returns the .ssp path."""
    out_path = Path(out_path)
    if out_path.suffix.lower() != ".ssp":
        raise ScenarioError(out_path, "OUT", "the output file name must end in .ssp")
    signal_fmu = None
    if system.signals:
        try:
            signal_fmu = fmus.fmu_path(SIGNAL_SOURCE)
        except FileNotFoundError as e:
            raise ScenarioError(system.scenario.path, "$.signals", str(e)) from None
    paths = [c.spec.fmu_path for c in system.components.values()] + ([signal_fmu] if signal_fmu else [])
    resources = _resource_names(paths)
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
