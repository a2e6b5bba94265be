"""The SSP 1.0 writer: a :class:`~galloping_cosim.system.SystemDescription` as a package.

What a package holds (``SystemStructure.ssd``, SSP 1.0, prefixes ``ssd``/``ssc``/``ssv``
as fmpy's reader and libcosim's parser, which matches literal prefixes, expect):

* ``resources/<Model>.fmu``: each FMU once, shared by all its components;
* one ``ssd:Component`` per instance with typed connectors (``ssc:Real unit=...``, the
  units defined in ``ssd:Units`` with their SI exponents) for every output and every
  connected input (an unconnected input, the unused side of an end tower, gets its value
  from the parameter set and no connector: fmpy 0.3.32's ``get_connections`` wires an input
  connector without a connection to the source of the last connection it examined; a
  package without such connectors is valid SSP for any importer, so this needs no
  version gate);
* one component-level ``ssd:ParameterBinding`` per component, ``resources/<instance>.ssv``,
  with every parameter of the FMU under its own variable name (plus the zeroed unused
  tower inputs). A *system-level* binding with ``component.variable`` names would pass
  fmpy's reader but libcosim silently ignores it (docs/fmi-notes.md), hence component level.
  Every ``.ssv`` of a package is one parameter set, ``ssv:ParameterSet name=``
  :data:`PARAMETER_SET` ("default"): ecos applies ``.ssv`` values only for the set named
  at ``init(parameter_set=NAME)``, grouping the files by that name, so one name gives every
  component its values (libcosim and OMSimulator apply the bindings whatever the name);
* ``ssd:DefaultExperiment startTime stopTime`` [s] with libcosim's annotation
  ``com.opensimulationplatform`` / ``osp:FixedStepAlgorithm baseStepSize`` [s] (libcosim's
  ssp_parser reads it; other importers ignore the annotation; fmpy has no step in the
  package and takes it as an argument);
* inside ``ssd:System``, OMSimulator's annotation ``org.openmodelica`` /
  ``oms:SimulationInformation`` / ``oms:FixedStepMaster stepSize`` [s] (the same step):
  OMSimulator 3.0 takes the system's type from it and refuses a package without it
  (``importFile``: "[NewSystem] internal error"); the other importers ignore it.

Every package passes ``fmpy.ssp.ssd.read_ssd(path, validate=True)`` (SSD and every .ssv
against the SSP 1.0 schemas fmpy ships).
"""
from __future__ import annotations

import math
import zipfile
from pathlib import Path
from typing import Mapping
from xml.etree import ElementTree as ET

from ..system import SystemDescription, system_description

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: libcosim's annotation namespace (open-simulation-platform/libcosim test data).
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
#: OMSimulator's annotation namespace (the schema URI that OMSimulator 3.0 writes).
OMS_NS = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OMS_ANNOTATION_TYPE = "org.openmodelica"
#: OMSimulator's fixed-step master: the tolerances it requires with it (unused by a
#: fixed-step co-simulation).
OMS_TOLERANCE = 1e-4
#: The name of the one parameter set of a package (every .ssv's ssv:ParameterSet name);
#: ecos: ``EcosSimulation(...).init(parameter_set=PARAMETER_SET)``.
PARAMETER_SET = "default"
_PREFIXES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS, "oms": OMS_NS}


def _q(prefix: str, tag: str) -> str:
    return f"{{{_PREFIXES[prefix]}}}{tag}"


def _number(value) -> str:
    """A value as the XML text that reads back to the same float/int."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"parameter value {value!r}: SSP files need finite numbers")
    return repr(value)


def _units_element(prefix: str, units) -> ET.Element:
    from galloping_fmi.variables import UNITS

    element = ET.Element(_q(prefix, "Units"))
    for name in sorted(units):
        unit = ET.SubElement(element, _q("ssc", "Unit"), name=name)
        ET.SubElement(unit, _q("ssc", "BaseUnit"), {k: str(e) for k, e in UNITS[name].items()})
    return element


def _xml_bytes(root: ET.Element) -> bytes:
    for prefix, uri in _PREFIXES.items():
        ET.register_namespace(prefix, uri)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def ssv_bytes(name: str, values: Mapping, table: Mapping) -> bytes:
    """A ``.ssv`` parameter set (SSP 1.0) of ``values`` (names of the FMU whose variable
    table is ``table``), with the units of the Real ones defined in the file."""
    root = ET.Element(_q("ssv", "ParameterSet"), version="1.0", name=name)
    params = ET.SubElement(root, _q("ssv", "Parameters"))
    used = set()
    for var_name, value in values.items():
        v = table[var_name]
        p = ET.SubElement(params, _q("ssv", "Parameter"), name=var_name)
        if v.kind == "Real":
            attrs = {"value": _number(value)}
            if v.unit:
                attrs["unit"] = v.unit
                used.add(v.unit)
            ET.SubElement(p, _q("ssv", "Real"), attrs)
        elif v.kind == "Integer":
            ET.SubElement(p, _q("ssv", "Integer"), value=str(int(value)))
        elif v.kind == "Boolean":
            ET.SubElement(p, _q("ssv", "Boolean"), value="true" if value else "false")
        else:
            ET.SubElement(p, _q("ssv", "String"), value=str(value))
    if used:
        root.append(_units_element("ssv", used))
    return _xml_bytes(root)


def ssd_bytes(description: SystemDescription, sources: Mapping[str, str],
              ssv_sources: Mapping[str, str], start_time: float = 0.0) -> bytes:
    """``SystemStructure.ssd`` of a description; ``sources``: FMU model -> path in the
    package; ``ssv_sources``: instance -> its .ssv path in the package."""
    from galloping_build.registry import variable_table

    root = ET.Element(_q("ssd", "SystemStructureDescription"), version="1.0",
                      name=description.name, generationTool="galloping_cosim.ssp")
    system = ET.SubElement(root, _q("ssd", "System"), name=description.name,
                           description=_system_text(description))
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    used_units = set()
    fed = {(d, dv) for _, _, d, dv in description.connection_pairs()}
    for inst, model in description.components.items():
        comp = ET.SubElement(elements, _q("ssd", "Component"), name=inst,
                             type="application/x-fmu-sharedlibrary", source=sources[model])
        connectors = ET.SubElement(comp, _q("ssd", "Connectors"))
        for v in variable_table(model, description.modes_of(model)):
            # every output (they can be recorded), the inputs that a connection feeds; an
            # unconnected input has no connector (its value comes from the parameter set):
            # fmpy's get_connections would wire it to the last source it looked at
            if v.causality != "output" and (v.causality != "input" or (inst, v.name) not in fed):
                continue
            c = ET.SubElement(connectors, _q("ssd", "Connector"), name=v.name, kind=v.causality)
            attrs = {"unit": v.unit} if (v.kind == "Real" and v.unit) else {}
            ET.SubElement(c, _q("ssc", v.kind), attrs)
            if attrs:
                used_units.add(v.unit)
        if inst in ssv_sources:
            bindings = ET.SubElement(comp, _q("ssd", "ParameterBindings"))
            ET.SubElement(bindings, _q("ssd", "ParameterBinding"),
                          type="application/x-ssp-parameter-set", source=ssv_sources[inst])
    connections = ET.SubElement(system, _q("ssd", "Connections"))
    for s, sv, d, dv in description.connection_pairs():
        ET.SubElement(connections, _q("ssd", "Connection"), startElement=s, startConnector=sv,
                      endElement=d, endConnector=dv)
    _oms_annotation(system, description.step)
    root.append(_units_element("ssd", used_units))
    experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                               startTime=_number(start_time), stopTime=_number(description.stop_time))
    annotations = ET.SubElement(experiment, _q("ssd", "Annotations"))
    annotation = ET.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION_TYPE)
    algorithm = ET.SubElement(annotation, _q("osp", "Algorithm"))
    ET.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=_number(description.step))
    return _xml_bytes(root)


def _oms_annotation(system: ET.Element, step: float) -> None:
    """OMSimulator's ``ssd:Annotations`` (the last child of ``ssd:System`` in SSP 1.0): a
    fixed-step co-simulation master with ``step`` [s]."""
    annotations = ET.SubElement(system, _q("ssd", "Annotations"))
    annotation = ET.SubElement(annotations, _q("ssc", "Annotation"), type=OMS_ANNOTATION_TYPE)
    information = ET.SubElement(ET.SubElement(annotation, _q("oms", "Annotations")),
                                _q("oms", "SimulationInformation"))
    ET.SubElement(information, _q("oms", "FixedStepMaster"), description="oms-ma",
                  stepSize=_number(step), absoluteTolerance=_number(OMS_TOLERANCE),
                  relativeTolerance=_number(OMS_TOLERANCE))


def _system_text(d: SystemDescription) -> str:
    spans = f"a line section of {d.spans} spans line1..line{d.spans} on towers " \
        f"tower0..tower{d.spans}" if d.spans_named() else "one span between towers towerA and towerB"
    line = next(m for m in d.models() if m.startswith("GallopingLine"))
    kind = ", native FMUs (no Python in the host)" if d.is_native() else ""
    if d.fmi_version == 3:
        kind += ", FMI 3.0 (ecos runs it; libcosim 0.0.6 cannot load FMI 3.0)"
    return (f"Galloping iced conductor: {spans}, one wind source 'wind' for every span "
            f"(galloping_cosim.ssp; {line} with {d.line_modes} modes per direction{kind})")


def write_ssp(out_dir: Path | str | None = None, spans: int | None = None, wind_parameters=None,
              line_parameters=None, tower_parameters=None, stop_time: float = 600.0,
              step: float = 0.005, *, line_start=None, fmu_dir: Path | str | None = None,
              ensure: bool = True, description: SystemDescription | None = None,
              native: bool = False, reaction_band_hz: float | str | None = "towers",
              fmi_version: int = 2) -> Path:
    """Write the SSP package of :func:`system_description` (same arguments) and return its
    path: ``out_dir/LineWithTowers.ssp`` (spans None) or ``out_dir/LineSection_{N}spans.ssp``;
    ``out_dir`` defaults to :func:`galloping_build.default_dist`.

    The FMUs are taken from ``fmu_dir`` (default: ``out_dir``), where
    :func:`galloping_build.ensure_fmu` builds them when missing or older than the
    project's sources (``ensure=False``: used as they are). ``description`` writes a ready
    description instead (the other system arguments are then ignored). ``native=True``:
    the same system on the native twins of the FMUs (:meth:`SystemDescription.native`),
    ``LineWithTowersNative.ssp`` / ``LineSectionNative_{N}spans.ssp``: no Python in the
    importer's process. ``reaction_band_hz`` as :func:`system_description`'s: by default
    ("towers") the package carries the line variant that resolves the support reactions
    in the towers' band, ``resources/GallopingLine_12modes.fmu`` for the default span
    and towers (docs/MODEL.md s.7.3), built by ``ensure`` like the others. ``fmi_version``
    3: the system on the FMI 3.0 forms of the native FMUs (:meth:`SystemDescription.fmi3`,
    ``LineWithTowersNative_fmi3.ssp``), which ecos runs (:func:`run_ssp_ecos`) and libcosim
    0.0.6 cannot load (docs/fmi3.md).
    """
    from galloping_build.registry import default_dist, variable_table

    out_dir = Path(out_dir) if out_dir is not None else default_dist()
    out_dir.mkdir(parents=True, exist_ok=True)
    if description is None:
        description = system_description(spans, wind_parameters, line_parameters,
                                         tower_parameters, line_start, stop_time, step,
                                         reaction_band_hz=reaction_band_hz)
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version = {fmi_version!r}: must be 2 or 3")
    if fmi_version == 3:
        description = description.fmi3()
    elif native:
        description = description.native()
    paths = description.fmu_paths(fmu_dir if fmu_dir is not None else out_dir, ensure)
    by_model = {m: paths[next(i for i, mm in description.components.items() if mm == m)]
                for m in description.models()}
    sources = {m: f"resources/{description.fmu_file_name(m)}" for m in by_model}
    ssv_sources = {inst: f"resources/{inst}.ssv" for inst in description.parameters}
    target = out_dir / f"{description.name}.ssp"
    partial = target.with_name(target.name + ".part")
    with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd_bytes(description, sources, ssv_sources))
        for inst, values in description.parameters.items():
            model = description.components[inst]
            table = {v.name: v for v in variable_table(model, description.modes_of(model))}
            z.writestr(ssv_sources[inst], ssv_bytes(PARAMETER_SET, values, table))
        for model, path in by_model.items():
            # an FMU is already compressed: store it, so that importers unpack it fast
            z.write(path, sources[model], compress_type=zipfile.ZIP_STORED)
    partial.replace(target)
    return target


__all__ = ["OMS_ANNOTATION_TYPE", "OMS_NS", "OSP_ANNOTATION_TYPE", "OSP_NS", "PARAMETER_SET",
           "SSC_NS", "SSD_NS", "SSV_NS", "ssd_bytes", "ssv_bytes", "write_ssp"]
