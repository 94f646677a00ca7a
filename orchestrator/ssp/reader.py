"""Reading a System Structure Package (SSP 1.0) into a scenario document.

:func:`load_ssp` reads an ``.ssp`` (ours or another tool's, within what the
orchestrator can run: a flat system of FMU components, inline or ``.ssv`` parameter
sets, plain connections) into a scenario document; ``SignalSource`` components are
turned back into the scenario's signals by default. Every problem raises
:class:`SspError` naming the file, the SSD element and what is wrong.
"""
from __future__ import annotations

import atexit
import logging
import math
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy.model_description import read_model_description
from lxml import etree

from ..modeldesc import read_variables
from .common import (FMI_TO_SSC, NS, OSP_ANNOTATION, SIGNAL_SOURCE, SS_CHANNELS, SSD_NAME, TC_ANNOTATION,
                     SspError, qname, schema_errors, unique_name)

log = logging.getLogger(__name__)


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


def private_unpack_dir() -> Path:
    """A fresh folder for one SSP's unpacked members, readable by this user only
    (``tempfile.mkdtemp`` creates it with mode 0700). Never a shared, predictable
    cache: another user of the machine could plant FMUs there for a known archive.
    The caller removes it (:func:`remove_unpack_dir`); it is also removed when the
    process exits, for callers of :func:`load_ssp` who keep the document."""
    folder = Path(tempfile.mkdtemp(prefix="traction-cosim-ssp-"))
    atexit.register(shutil.rmtree, folder, True)
    return folder


def remove_unpack_dir(folder: Path) -> None:
    """Remove a folder made by :func:`private_unpack_dir` and everything in it."""
    shutil.rmtree(folder, ignore_errors=True)


def _unpack(z: zipfile.ZipFile, dest: Path) -> Path:
    """Extract the archive into dest (zipfile drops absolute paths and '..' parts of
    member names, so no member lands outside dest)."""
    z.extractall(dest)
    return dest.resolve()


def _inside(folder: Path, relative: str) -> Path | None:
    """folder/relative when it resolves inside folder (no '..' or link out), else None."""
    candidate = (folder / relative).resolve()
    return candidate if candidate.is_relative_to(folder) and candidate != folder else None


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
                if doc.tag != qname("ssv", "ParameterSet"):
                    raise SspError(f"{file}!{src}", "/", "the root element is not ssv:ParameterSet")
                sets.append((doc, pb.get("prefix", "")))
            else:
                raise SspError(file, _where(pb), f"parameter source {src!r}: only files inside the archive are supported")
        for ps in pb.findall("ssd:ParameterValues/ssv:ParameterSet", NS):
            sets.append((ps, pb.get("prefix", "")))
    return sets


def _read_md(fmu_file: Path, file: str, where: str):
    try:
        return read_model_description(str(fmu_file), validate=False)
    except Exception as e:
        raise SspError(file, where, f"{fmu_file.name} is not a readable FMU: {e}") from None


def _annotation(el, typ: str, tag: str):
    for a in el.findall("ssd:Annotations/ssc:Annotation", NS):
        if a.get("type") == typ:
            found = a.find(tag, NS)
            if found is not None:
                return found
    return None


def _our_component_info(comp_el, scen, tag: str, key: str):
    """Our annotation's entry for one component: ``tag`` (tc:Component, tc:Signals)
    with ``key`` = the component's name inside the system's tc:Scenario, where the
    writer puts it (OMSimulator refuses component annotations), or else in the
    component's own annotations (packages written before that)."""
    name = comp_el.get("name")
    if scen is not None:
        for el in scen.findall(tag, NS):
            if el.get(key) == name:
                return el
    return _annotation(comp_el, TC_ANNOTATION, tag)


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
                taken: set[str], scen) -> tuple[dict, set[int]] | None:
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
    ann = _our_component_info(comp.el, scen, "tc:Signals", "component")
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
            name = unique_name(base if kind == "real" or not targets["real"] else f"{base}_int", taken)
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


def load_ssp(path: str | Path, signal_sources: str = "native", unpack_dir: str | Path | None = None) -> dict:
    """Read a System Structure Package into a scenario document (a dict that
    :func:`orchestrator.scenario.scenario_from_document` accepts). The FMUs are unpacked into
    ``unpack_dir`` (default: a fresh private folder, :func:`private_unpack_dir`, removed at
    exit) and referenced by absolute path; every component source must resolve inside it.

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
        if root.tag != qname("ssd", "SystemStructureDescription"):
            raise SspError(ssd_file, "/" + etree.QName(root).localname,
                           "the root element is not ssd:SystemStructureDescription (SSP 1.0 namespace "
                           f"{NS['ssd']})")
        errors = schema_errors(root)
        if errors:
            raise SspError(ssd_file, "/", "violates the SSP 1.0 schema: " + "; ".join(errors[:3]))
        unpacked = _unpack(z, Path(unpack_dir) if unpack_dir is not None else private_unpack_dir())
        return _document(root, z, ssd_file, unpacked, signal_sources, path)


def _check_connectors(el, name: str, fmu: Path, variables: dict, file: str) -> None:
    """Each connector names a variable of the FMU with a matching kind and type."""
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
        if ctype is not None and FMI_TO_SSC.get(v.kind) != ctype:
            raise SspError(file, _where(c), f"type mismatch: connector is ssc:{ctype}, {name}.{cname} is {v.fmi_type}")


def _read_component(el, z, file: str, unpacked: Path, names: set[str], taken: dict) -> _Comp:
    """One ssd:Component: its FMU (unpacked), connectors checked, bound values."""
    name = el.get("name")
    where = _where(el)
    typ = el.get("type", "application/x-fmu-sharedlibrary")
    if typ != "application/x-fmu-sharedlibrary":
        raise SspError(file, where, f"component type {typ!r} is not supported (only FMUs)")
    if name in taken:
        raise SspError(file, where, f"a second component named {name!r}")
    if not name.isidentifier():
        raise SspError(file, where, f"component name {name!r} is not usable as an instance name (letters, digits, _)")
    src = el.get("source") or ""
    if src.startswith("./"):
        src = src[2:]
    if "://" in src or src.startswith("/"):
        raise SspError(file, where, f"source {src!r}: only FMUs inside the archive are supported")
    if src not in names:
        raise SspError(file, where, f"source {src!r} is not in the archive")
    fmu = _inside(unpacked, src)
    if fmu is None:
        raise SspError(file, where + "/@source", f"source {src!r} resolves outside the unpacked archive")
    md = _read_md(fmu, file, where)
    variables = read_variables(md, "")
    _check_connectors(el, name, fmu, variables, file)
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
    return _Comp(name, el, fmu, md, variables, values, is_source)


def _read_connections(system, comps: dict[str, _Comp], file: str) -> list[tuple[str, str, str, str, Any]]:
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
    return connections


def _read_experiment(root, file: str) -> tuple[float, float, float, Any]:
    """(start, stop, step, tc:Master annotation or None) of ssd:DefaultExperiment."""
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
    return start, stop, step, master


def _component_entry(comp: _Comp, step: float, file: str, scen) -> dict[str, Any]:
    """The scenario's entry for an FMU component."""
    entry: dict[str, Any] = {"fmu": str(comp.fmu)}
    if comp.el.get("description"):
        entry["description"] = comp.el.get("description")
    params = {n: v for n, v in comp.values.items() if comp.variables[n].causality in ("parameter", "structuralParameter")}
    starts = {n: v for n, v in comp.values.items() if n not in params}
    if params:
        entry["parameters"] = params
    if starts:
        entry["start_values"] = starts
    tc = _our_component_info(comp.el, scen, "tc:Component", "name")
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
    return entry


def _master_options(doc: dict, master, scen, step: float, file: str) -> None:
    """algorithm, recording and plots of the document, from our annotations."""
    alg: dict[str, Any] = {"step_s": step}
    method = (master.get("method") if master is not None else None) or (scen.get("method") if scen is not None else None)
    if method:
        alg["method"] = method
    if scen is not None and scen.get("initIterations"):
        alg["init_iterations"] = int(scen.get("initIterations"))
    doc["algorithm"] = alg
    if scen is None:
        return
    rec: dict[str, Any] = {}
    if scen.get("record") and scen.get("record") != "outputs":
        rec["variables"] = scen.get("record").split()
    if scen.get("decimation"):
        rec["decimation"] = int(scen.get("decimation"))
    if rec:
        doc["recording"] = rec
    if scen.get("plots") is not None:  # "" is no figures
        try:
            doc["plots"] = [int(p) for p in scen.get("plots").split()]
        except ValueError:
            raise SspError(file, _where(scen) + "/@plots", f"plots {scen.get('plots')!r} are not figure numbers") from None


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
        comps[el.get("name")] = _read_component(el, z, file, unpacked, names, comps)
    connections = _read_connections(system, comps, file)
    start, stop, step, master = _read_experiment(root, file)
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
            conv = _as_signals(comp, connections, file, taken, scen)
            if conv is not None:
                sigs, used = conv
                signals.update(sigs)
                dropped |= used
                continue
        doc["components"][name] = _component_entry(comp, step, file, scen)
    doc["connections"] = [f"{a}.{ac} -> {b}.{bc}" for i, (a, ac, b, bc, _) in enumerate(connections) if i not in dropped]
    if signals:
        doc["signals"] = signals
    _master_options(doc, master, scen, step, file)
    return doc

def parameter_set_for_fmpy(path: str | Path) -> Any:
    """All ParameterBindings of an SSP as one fmpy ParameterSet with the names
    fmpy.ssp.simulation.simulate_ssp expects ('component.variable'): simulate_ssp
    applies only the set it is given, not the bindings in the SSD."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd  # fmpy.ssp loads on demand

    ssd = read_ssd(str(path))
    out = ParameterSet(name="bindings")
    for comp in ssd.system.elements:
        for b in comp.parameterBindings:
            for ps in b.parameterValues:
                for p in ps.parameters:
                    out.parameters.append(Parameter(name=f"{comp.name}.{p.name}", type=p.type, value=p.value))
    return out
