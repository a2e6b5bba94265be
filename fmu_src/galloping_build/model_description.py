"""The completion of ``modelDescription.xml`` shared by both kinds of build.

pythonfmu 0.7.0 writes no units, no min/max and no InitialUnknowns, and the native build
starts from the same form (:func:`galloping_build.native.base_model_description`). Both
are completed here from the FMU's variable table (``galloping_fmi.variables``), so the
two twins' XML cannot drift apart: every Real gets its unit with SI base exponents
(``galloping_fmi.variables.UNITS``, display units from ``DISPLAY_UNITS``), every
variable the bounds of its physics range, every output an InitialUnknown.
"""
from __future__ import annotations

from xml.etree import ElementTree as ET

from galloping_fmi.variables import DISPLAY_UNITS, UNITS


def complete_model_description(xml_bytes: bytes, variables) -> bytes:
    """Add units, min/max, InitialUnknowns to pythonfmu's modelDescription.xml (FMI 2.0
    element order kept); ``variables``: the FMU's variable table, in value-reference order."""
    root = ET.fromstring(xml_bytes)
    by_name = {v.name: v for v in variables}
    used = sorted({v.unit for v in variables if v.unit})
    if used:
        units = ET.Element("UnitDefinitions")
        for name in used:
            unit = ET.SubElement(units, "Unit", name=name)
            ET.SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
            if name in DISPLAY_UNITS:
                shown, factor = DISPLAY_UNITS[name]
                ET.SubElement(unit, "DisplayUnit", name=shown, factor=repr(factor))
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
    structure = root.find("ModelStructure")
    for child in list(structure):
        if child.tag == "InitialUnknowns":
            structure.remove(child)
    if outputs:
        initial = ET.SubElement(structure, "InitialUnknowns")
        for index in outputs:
            ET.SubElement(initial, "Unknown", index=str(index))
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
