"""The completion of ``modelDescription.xml`` shared by both kinds of build.

pythonfmu 0.7.0 writes no units, no min/max and no InitialUnknowns, and the native build
starts from the same form (:func:`galloping_build.native.base_model_description`). Both
are completed here from the FMU's variable table (``galloping_fmi.variables``), so the
two twins' XML cannot drift apart: every Real gets its unit with SI base exponents
(``galloping_fmi.variables.UNITS``, display units from ``DISPLAY_UNITS``), every
variable the bounds of its physics range, every output an InitialUnknown, and every output
that declares them (``Variable.depends_on``) its dependencies:

* ``Outputs/Unknown dependencies``: the inputs it depends on at a communication point
  (1-based ``ModelVariables`` indices; ``""``: none), ``dependenciesKind`` "dependent"
  for each. Without them an importer must take every output as depending on every input
  (OMSimulator then sees algebraic loops through every connection);
* ``InitialUnknowns/Unknown dependencies``: in Initialization Mode the knowns are the
  inputs and the parameters (initial="exact"), so the same inputs plus every parameter
  (the parameters conservatively: an importer orders its initialisation by the inputs).
"""
from __future__ import annotations

from xml.etree import ElementTree as ET

from galloping_fmi.variables import DEPENDENCY_KIND, DISPLAY_UNITS, UNITS, dependency_indices


def unit_definitions(names) -> ET.Element:
    """``<UnitDefinitions>`` of the units ``names`` (keys of ``galloping_fmi.variables.UNITS``),
    each with its SI base exponents and display unit (``DISPLAY_UNITS``): the same element
    in FMI 2.0 and FMI 3.0."""
    units = ET.Element("UnitDefinitions")
    for name in names:
        unit = ET.SubElement(units, "Unit", name=name)
        ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        if name in DISPLAY_UNITS:
            shown, factor = DISPLAY_UNITS[name]
            ET.SubElement(unit, "DisplayUnit", name=shown, factor=repr(factor))
    return units


def complete_model_description(xml_bytes: bytes, variables) -> bytes:
    """Add units, min/max, InitialUnknowns and the outputs' dependencies to pythonfmu's
    modelDescription.xml (FMI 2.0 element order kept); ``variables``: the FMU's variable
    table, in value-reference order (ValueError if the XML's variables are not)."""
    root = ET.fromstring(xml_bytes)
    by_name = {v.name: v for v in variables}
    used = sorted({v.unit for v in variables if v.unit})
    if used:
        units = unit_definitions(used)
        children = list(root)
        cosim = next(i for i, c in enumerate(children) if c.tag == "CoSimulation")
        root.insert(cosim + 1, units)
    outputs = []
    for index, sv in enumerate(root.find("ModelVariables"), start=1):
        v = by_name[sv.get("name")]
        typed = sv[0]
        if v.unit:
            typed.set("unit", v.unit)
        for attribute, bound in (("min", v.minimum), ("max", v.maximum)):
            if bound is not None:
                typed.set(attribute, str(int(bound)) if v.kind == "Integer" else repr(float(bound)))
        if v.causality == "output":
            outputs.append(index)
    names = [sv.get("name") for sv in root.find("ModelVariables")]
    if names != [v.name for v in variables]:
        raise ValueError("the XML's ModelVariables are not the variable table in value-reference "
                         "order: the dependencies' indices would be wrong")
    parameters = [i for i, v in enumerate(variables, start=1) if v.causality == "parameter"]

    def declare(unknown, indices):
        if indices is not None:
            unknown.set("dependencies", " ".join(map(str, indices)))
            unknown.set("dependenciesKind", " ".join([DEPENDENCY_KIND] * len(indices)))

    structure = root.find("ModelStructure")
    for unknown in structure.findall("Outputs/Unknown"):
        declare(unknown, dependency_indices(variables, variables[int(unknown.get("index")) - 1]))
    for child in list(structure):
        if child.tag == "InitialUnknowns":
            structure.remove(child)
    if outputs:
        initial = ET.SubElement(structure, "InitialUnknowns")
        for index in outputs:
            unknown = ET.SubElement(initial, "Unknown", index=str(index))
            at_step = dependency_indices(variables, variables[index - 1])
            declare(unknown, None if at_step is None else sorted(at_step + parameters))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
