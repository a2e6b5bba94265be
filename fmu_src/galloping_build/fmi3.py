"""FMI 3.0: ``modelDescription.xml`` and ``terminalsAndIcons.xml`` of the FMI 3.0 FMUs,
written from the same variable table as their FMI 2.0 twins' XML.

    from galloping_build import fmi3
    fmi3.model_description(spec, variables, arrays, "GallopingLineNative", token, header)
    fmi3.terminals_and_icons("GallopingLine")      # bytes, or None for an FMU without

What is the same as FMI 2.0 (:mod:`galloping_build.model_description`): the variables, their
value references (the table's positions), names, descriptions, causalities,
variabilities, units with their SI base exponents and display units
(``galloping_fmi.variables.UNITS``, ``DISPLAY_UNITS``), the bounds of their physics
ranges, the starts, the outputs' dependencies (``Variable.depends_on``), the log
categories and the default experiment. What FMI 3.0 adds, and these FMUs use:

* ``Float64`` / ``Int32`` / ``String`` elements (FMI 2.0 ``Real`` / ``Integer`` / ``String``),
  each Float64 with a unit that has a display unit declares it (``displayUnit="deg"`` on
  the angles), so a tool shows degrees and the FMU computes in radians;
* the independent variable ``time`` [s] (value reference = the table's length; get only);
* the arrays of the spec (``FmuSpec.arrays``: the line's ``q_v``, ``q_w``, ``q_theta``,
  ``<Dimension start="N"/>``) after it, beside the scalars they are made of;
* dependencies by value reference (FMI 2.0: by 1-based index);
* ``terminalsAndIcons/terminalsAndIcons.xml``: a terminal per line end and per tower side
  (:func:`terminals`), so a tool connects a whole support in one go.

Clocks and event mode are not used: the models have no events (a wind gust is a
function of time, the towers and the line are continuous).
"""
from __future__ import annotations

from datetime import datetime, timezone
from xml.etree import ElementTree as ET

import galloping
from galloping_fmi.coupling import AXES, FORCES, PREDICTION, SIDE_OF_END, TOWER_TO_LINE
from galloping_fmi.variables import (DEPENDENCY_KIND, DISPLAY_UNITS, array_elements,
                                     dependency_indices)

from .model_description import unit_definitions

#: FMI 2.0 kinds of the table -> FMI 3.0 element names.
TYPE = {"Real": "Float64", "Integer": "Int32", "String": "String", "Boolean": "Boolean"}

#: Log categories: the FMI 2.0 twins' (status warning, discard, error; everything).
LOG_CATEGORIES = (("logStatusWarning", "Log messages with fmi3Warning status."),
                  ("logStatusDiscard", "Log messages with fmi3Discard status."),
                  ("logStatusError", "Log messages with fmi3Error status."),
                  ("logAll", "Log all messages."))


def time_value_reference(variables) -> int:
    """The value reference of the independent variable ``time``: after the table's."""
    return len(variables)


def array_value_references(variables, arrays) -> dict[str, int]:
    """Array name -> its value reference: after ``time``, in the spec's order."""
    first = time_value_reference(variables) + 1
    return {a.name: first + i for i, a in enumerate(arrays)}


def _number(v, value) -> str:
    return str(int(value)) if v.kind == "Integer" else repr(float(value))


def model_description(spec, variables, arrays, identifier: str, token: str,
                      generation_tool: str, description: str) -> bytes:
    """The FMI 3.0 ``modelDescription.xml`` of a co-simulation FMU: ``variables`` the table
    (value reference = position), ``arrays`` its ``ArrayVariable`` s, ``token`` the
    instantiation token (the binary checks it), ``generation_tool`` and ``description`` the
    header's words (the FMI 2.0 twin's)."""
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": identifier, "instantiationToken": token,
        "description": description, "author": "galloping-line project",
        "version": galloping.__version__, "license": "MIT", "generationTool": generation_tool,
        "generationDateAndTime": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "variableNamingConvention": "structured"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": identifier, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false", "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true", "providesDirectionalDerivatives": "false",
        "providesAdjointDerivatives": "false", "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true", "maxOutputDerivativeOrder": "0",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    root.append(unit_definitions(sorted({v.unit for v in variables if v.unit} | {"s"})))
    categories = ET.SubElement(root, "LogCategories")
    for category, text in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=category, description=text)
    start, stop, step = spec.default_experiment
    ET.SubElement(root, "DefaultExperiment", startTime=repr(float(start)),
                  stopTime=repr(float(stop)), stepSize=repr(float(step)))

    model_variables = ET.SubElement(root, "ModelVariables")
    t_vr = time_value_reference(variables)
    ET.SubElement(model_variables, "Float64", {
        "name": "time", "valueReference": str(t_vr), "description": "Simulation time",
        "causality": "independent", "variability": "continuous", "unit": "s"})

    def typed(v, name, vr, description):
        element = ET.SubElement(model_variables, TYPE[v.kind], {
            "name": name, "valueReference": str(vr), "description": description,
            "causality": v.causality,
            "variability": "fixed" if v.causality == "parameter"
            else ("discrete" if v.kind != "Real" else (v.variability or "continuous"))})
        if v.unit:
            element.set("unit", v.unit)
            if v.unit in DISPLAY_UNITS:
                element.set("displayUnit", DISPLAY_UNITS[v.unit][0])
        for attribute, bound in (("min", v.minimum), ("max", v.maximum)):
            if bound is not None and v.kind != "String":
                element.set(attribute, _number(v, bound))
        return element

    for vr, v in enumerate(variables):
        element = typed(v, v.name, vr, v.description)
        if v.causality != "output" and v.start is not None:
            if v.kind == "String":
                ET.SubElement(element, "Start", value=str(v.start))
            else:
                element.set("start", _number(v, v.start))
    array_vrs = array_value_references(variables, arrays)
    for a in arrays:
        elements = array_elements(variables, a)
        if elements[0].causality != "output":
            raise ValueError(f"array {a.name!r}: only arrays of outputs are written (its elements "
                             f"are {elements[0].causality}s)")
        element = typed(elements[0], a.name, array_vrs[a.name], a.description)
        ET.SubElement(element, "Dimension", start=str(len(elements)))

    # the knowns, by value reference: the inputs at a communication point; in
    # Initialization Mode also the parameters (conservatively, as the FMI 2.0 twin)
    parameters = [vr for vr, v in enumerate(variables) if v.causality == "parameter"]

    def depends(v):
        indices = dependency_indices(variables, v)
        return None if indices is None else [i - 1 for i in indices]

    def declare(unknown, vrs):
        if vrs is not None:
            unknown.set("dependencies", " ".join(map(str, vrs)))
            unknown.set("dependenciesKind", " ".join([DEPENDENCY_KIND] * len(vrs)))

    # (value reference, the inputs it depends on at a communication point or None)
    unknowns = [(vr, depends(v)) for vr, v in enumerate(variables) if v.causality == "output"]
    for a in arrays:   # an array depends on what any of its elements depends on
        sets = [depends(e) for e in array_elements(variables, a)]
        merged = None if any(s is None for s in sets) else sorted({x for s in sets for x in s})
        unknowns.append((array_vrs[a.name], merged))
    structure = ET.SubElement(root, "ModelStructure")
    for vr, at_step in unknowns:
        declare(ET.SubElement(structure, "Output", valueReference=str(vr)), at_step)
    for vr, at_step in unknowns:
        declare(ET.SubElement(structure, "InitialUnknown", valueReference=str(vr)),
                None if at_step is None else sorted(at_step + parameters))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


# -- terminals ------------------------------------------------------------------------------
def terminals(model: str) -> list[tuple[str, str, list[tuple[str, str]]]]:
    """The terminals of FMU ``model`` (a pythonfmu name: ``GallopingLine``, ``Tower``):
    ``[(terminal name, description, [(member name, variable name), ...]), ...]``, derived
    from the coupling's one table of connection rules (:mod:`galloping_fmi.coupling`: the
    forces, ``TOWER_TO_LINE`` and the span's part of ``PREDICTION``), so that a line end's terminal and a tower
    side's terminal have the same member names ("plug": connect them and every connection
    of that support is made). The member name is the connection's quantity without the
    end or side (``u``, ``v_dot``, ``F_x``, ``K_x``, ``u_reported``, ``t_forces``). The
    tower-to-tower connections of the prediction (``u{s}_far`` ..., from the tower at the
    span's other end) are not in a line-tower terminal: connect them one by one."""
    def members(end, far):
        """[(member, line variable, tower variable)] of one support."""
        side = SIDE_OF_END[end]
        line_out, tower_in = FORCES
        rows = [(line_out.format(end="", axis=axis), line_out.format(end=end, axis=axis),
                 tower_in.format(s=side, axis=axis)) for axis in AXES]
        rows += [(line_in.format(end=""), line_in.format(end=end), tower_out)
                 for tower_out, line_in in TOWER_TO_LINE]
        rows += [(tower_in.format(s=""), out.format(end=end, far=far), tower_in.format(s=side))
                 for source, out, tower_in in PREDICTION if source == "line"]
        return rows

    ends = (("A", "B", "x = 0"), ("B", "A", "x = l"))
    if model == "GallopingLine":
        return [(f"support_{end}", f"Support {end} of the span ({x}): its motion in, the "
                 f"conductor's force on it and what the tower's prediction needs out; plugs into "
                 f"a Tower's terminal span_side{SIDE_OF_END[end]}",
                 [(m, line_var) for m, line_var, _ in members(end, far)])
                for end, far, x in ends]
    if model == "Tower":
        return [(f"span_side{SIDE_OF_END[end]}", f"The span on the tower's side "
                 f"{SIDE_OF_END[end]} (a span's support {end} plugs in here): its force and "
                 f"prediction data in, the tower top's motion out",
                 [(m, tower_var) for m, _, tower_var in members(end, far)])
                for end, far, _ in sorted(ends, key=lambda e: SIDE_OF_END[e[0]])]
    return []


def terminals_and_icons(model: str) -> bytes | None:
    """``terminalsAndIcons/terminalsAndIcons.xml`` of FMU ``model`` (its pythonfmu name),
    None when it has no terminals (the wind: one output)."""
    rows = terminals(model)
    if not rows:
        return None
    root = ET.Element("fmiTerminalsAndIcons", fmiVersion="3.0")
    holder = ET.SubElement(root, "Terminals")
    for name, description, members in rows:
        terminal = ET.SubElement(holder, "Terminal", name=name, matchingRule="plug",
                                 description=description)
        for member, variable in members:
            ET.SubElement(terminal, "TerminalMemberVariable", variableName=variable,
                          memberName=member, variableKind="signal")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
