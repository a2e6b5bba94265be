"""Reading an SSP package back: its bound parameter values and what it holds.

Both read the package as written by :mod:`galloping_cosim.ssp.writer` (SSP 1.0, prefixes
``ssd``/``ssc``/``ssv``/``osp``); :func:`bound_parameters` goes through fmpy's reader
(``fmpy.ssp.ssd.read_ssd``, with schema validation), :func:`ssp_contents` through
ElementTree.
"""
from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

from .writer import _PREFIXES


def bound_parameters(ssp_path: Path | str) -> dict[str, dict[str, str]]:
    """instance -> {variable: value text} of every component-level ParameterBinding of a
    package (read and validated by fmpy's reader), in the order libcosim applies them (the
    first binding of a component is its default set)."""
    from fmpy.ssp.ssd import find_components, read_ssd

    ssd = read_ssd(str(ssp_path), validate=True)
    result: dict[str, dict[str, str]] = {}
    for component in find_components(ssd.system):
        values: dict[str, str] = {}
        for binding in component.parameterBindings[:1]:
            for parameter_set in binding.parameterValues:
                for parameter in parameter_set.parameters:
                    values[parameter.name] = parameter.value
        result[component.name] = values
    return result



def ssp_contents(ssp_path: Path | str) -> dict:
    """What a package holds: ``fmus`` (archive names of the .fmu files), ``components``
    (instance -> source), ``connectors`` (instance -> {name: (kind, type, unit)}),
    ``connections`` ("src.var -> dst.var"), ``parameters`` (instance -> {name: value text}),
    ``units`` (names defined in ssd:Units), ``default_experiment`` (start, stop, step)."""
    with zipfile.ZipFile(ssp_path) as z:
        names = z.namelist()
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    ns = {k: v for k, v in _PREFIXES.items()}
    system = root.find("ssd:System", ns)
    components, connectors = {}, {}
    for c in system.findall("ssd:Elements/ssd:Component", ns):
        components[c.get("name")] = c.get("source")
        conns = {}
        for k in c.findall("ssd:Connectors/ssd:Connector", ns):
            if len(k):
                conns[k.get("name")] = (k.get("kind"), k[0].tag.split("}")[1], k[0].get("unit"))
            else:
                conns[k.get("name")] = (k.get("kind"), None, None)
        connectors[c.get("name")] = conns
    connections = [f"{c.get('startElement')}.{c.get('startConnector')} -> "
                   f"{c.get('endElement')}.{c.get('endConnector')}"
                   for c in system.findall("ssd:Connections/ssd:Connection", ns)]
    units = [u.get("name") for u in root.findall("ssd:Units/ssc:Unit", ns)]
    exp = root.find("ssd:DefaultExperiment", ns)
    default = None
    if exp is not None:
        fixed = exp.find(".//osp:FixedStepAlgorithm", ns)
        default = (float(exp.get("startTime", 0.0)), float(exp.get("stopTime")),
                   float(fixed.get("baseStepSize")) if fixed is not None else None)
    return {"fmus": [n for n in names if n.endswith(".fmu")], "components": components,
            "connectors": connectors, "connections": connections,
            "parameters": bound_parameters(ssp_path), "units": units,
            "default_experiment": default}



__all__ = ["bound_parameters", "ssp_contents"]
