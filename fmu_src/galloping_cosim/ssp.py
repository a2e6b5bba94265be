"""SSP 1.0 packages of the project's coupled systems, and runs of them in libcosim and fmpy.

    from galloping_cosim.ssp import system_description, write_ssp, run_ssp_libcosim
    ssp = write_ssp()                        # dist/LineWithTowers.ssp: wind, line, towerA, towerB
    ssp2 = write_ssp(spans=2)                # dist/LineSection_2spans.ssp: line1, line2, tower0..2
    res = run_ssp_libcosim(ssp, 20.0, 0.002, record=["line.q_v1", "line.tau", "towerA.v"])
    res["time"], res["line.q_v1"]

One description, :func:`system_description`, defines a system: its components (instance
name -> FMU), every component's parameter values (the FMU's own variable names) and its
connections ``"src.var -> dst.var"``. The SSP writer packs exactly that description, and
the project's coupling master takes the same one
(``CoSimulation(**description.coupling_arguments(fmu_dir))``), so that a comparison of
libcosim, fmpy and the master is a comparison on one system.

The system (docs/MODEL.md s.10): one ``WindGust`` source feeds every span's ``U``; span k
(``GallopingLine``) hangs between tower k-1 (its end A, at x = 0) and tower k (its end B,
x = l). Line outputs ``FA_x, FA_y, FA_z`` go to the inputs ``F2_*`` of the tower at A (side 2
of a tower is the A end of the span after it), ``FB_*`` to ``F1_*`` of the tower at B; the
tower outputs ``u, v, w, v_dot, w_dot, v_ddot, w_ddot`` go to the line inputs ``uA, vA, wA,
vA_dot, wA_dot, vA_ddot, wA_ddot`` (tower at A) or ``uB ...`` (tower at B). The towers'
static forces ``F1_*_static`` / ``F2_*_static`` are the line's static support forces
(:func:`galloping.static.static_support_forces`), so that the system at zero wind and zero
initial amplitudes stays at rest. The unused side of an end tower has static force 0 and
its inputs are set to 0 in its parameter set (the FMU's own input start values are the
default span's forces, which would load an end tower that has no line there).

What the package holds (``SystemStructure.ssd``, SSP 1.0, prefixes ``ssd``/``ssc``/``ssv``
as fmpy's reader and libcosim's parser, which matches literal prefixes, expect):

* ``resources/<Model>.fmu``: each FMU once, shared by all its components;
* one ``ssd:Component`` per instance with typed connectors (``ssc:Real unit=...``, the
  units defined in ``ssd:Units`` with their SI exponents) for every output and every
  connected input (an unconnected input, the unused side of an end tower, gets its value
  from the parameter set and no connector: fmpy 0.3.32's ``get_connections`` wires an input
  connector without a connection to the source of the last connection it examined);
* one component-level ``ssd:ParameterBinding`` per component, ``resources/<instance>.ssv``,
  with every parameter of the FMU under its own variable name (plus the zeroed unused
  tower inputs). A *system-level* binding with ``component.variable`` names would pass
  fmpy's reader but libcosim silently ignores it (FMI-NOTES.md), hence component level;
* ``ssd:DefaultExperiment startTime stopTime`` with libcosim's annotation
  ``com.opensimulationplatform`` / ``osp:FixedStepAlgorithm baseStepSize`` (libcosim's
  ssp_parser reads it; other importers ignore the annotation; fmpy has no step in the
  package and takes it as an argument).

Every package passes ``fmpy.ssp.ssd.read_ssd(path, validate=True)`` (SSD and every .ssv
against the SSP 1.0 schemas fmpy ships).

Running the packages (measured, tests/test_ssp.py):

* libcosim (:func:`run_ssp_libcosim`) runs them, and the project's master with
  ``algorithm="jacobi"`` (libcosim's fixed-step algorithm) reproduces it to round-off.
  Classical Jacobi (each FMU steps on the outputs of the previous communication point,
  read right after the step) feeds the towers a line force computed with the tower
  displacement of one step earlier still. The longitudinal loop (tower x-mode, the line's
  axial stiffness EA/L_e = 1.6e5 N/m per span, no longitudinal inertia in the line) is
  then unstable at 0.01 s even with the towers' line-stiffness predictor
  (``line_stiffness_*``, set here from the spans each tower carries): at U = 5 m/s the
  line refuses its step near t = 10 s. Measured at U = 8 m/s over 60 s against a
  converged run (Gauss-Seidel, linear extrapolation, consistent communication points,
  0.001 s): classical Jacobi at 0.002 s is off by 130 % in tau and 78 % in towerA.u, at
  0.001 s by 11 % and 6 %. The packages' default experiment therefore uses **0.001 s**;
  the project's master (:data:`COUPLING`) is within 2 % at 0.01 s and 0.5 % at 0.005 s.
* fmpy's ``simulate_ssp`` (:func:`run_ssp_fmpy`): see :data:`FMPY_DIFFERENCES`.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import sys
import tempfile
import warnings
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence
from xml.etree import ElementTree as ET

import numpy as np

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
#: libcosim's annotation namespace (open-simulation-platform/libcosim test data).
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
_PREFIXES = {"ssd": SSD_NS, "ssc": SSC_NS, "ssv": SSV_NS, "osp": OSP_NS}

#: How the project's master co-simulates these systems (``CoSimulation.run(..., **COUPLING)``):
#: Gauss-Seidel in the description's order (wind, lines, towers), inputs extrapolated
#: linearly, communication points made consistent for the feedthrough outputs (support
#: forces, tower accelerations). Stable and within 2 % of a converged run at 0.01 s.
COUPLING = {"algorithm": "gauss-seidel", "extrapolation": "linear", "refresh_feedthrough": True}

#: Tower outputs -> line inputs at the end they support (suffix "" for displacements).
TOWER_TO_LINE = (("u", "u{end}"), ("v", "v{end}"), ("w", "w{end}"),
                 ("v_dot", "v{end}_dot"), ("w_dot", "w{end}_dot"),
                 ("v_ddot", "v{end}_ddot"), ("w_ddot", "w{end}_ddot"))
AXES = ("x", "y", "z")
#: Largest number of nanoseconds libcosim's step or stop time may be off a float.
_NS = 1_000_000_000


# --------------------------------------------------------------------------------------
# the system description
# --------------------------------------------------------------------------------------
@dataclass
class SystemDescription:
    """A coupled system: components, their parameter values, their connections.

    ``components``: instance name -> FMU model name (a key of
    :data:`galloping_cosim.build.FMUS`); ``parameters``: instance -> {FMU variable name:
    value} (every parameter of the FMU, plus inputs that must not keep their start value);
    ``connections``: ``"src.var -> dst.var"`` strings, each input fed at most once;
    ``line_modes``: modes per direction of the GallopingLine components (its FMU variant).
    """

    name: str
    components: dict[str, str]
    parameters: dict[str, dict[str, float | int | str]]
    connections: list[str]
    line_modes: int = 2
    spans: int = 1
    stop_time: float = 600.0
    step: float = 0.01
    notes: dict[str, str] = field(default_factory=dict)

    def connection_pairs(self) -> list[tuple[str, str, str, str]]:
        """``(src, src_var, dst, dst_var)`` per connection."""
        pairs = []
        for text in self.connections:
            src, dst = (part.strip() for part in text.split("->"))
            s, sv = src.split(".", 1)
            d, dv = dst.split(".", 1)
            pairs.append((s, sv, d, dv))
        return pairs

    def modes_of(self, model: str) -> int | None:
        """The build variant of an FMU model (GallopingLine's modes), None otherwise."""
        return self.line_modes if model == "GallopingLine" else None

    def fmu_file_name(self, model: str) -> str:
        from galloping_build.registry import fmu_file_name

        return fmu_file_name(model, self.modes_of(model))

    def models(self) -> list[str]:
        """The FMU models used, each once, in first-use order."""
        return list(dict.fromkeys(self.components.values()))

    def fmu_paths(self, fmu_dir: Path | str | None = None, ensure: bool = True) -> dict[str, Path]:
        """instance -> FMU path; the FMUs come from ``fmu_dir`` (default dist/), (re)built
        there by :func:`galloping_cosim.build.ensure_fmu` when missing or older than the
        sources (``ensure=False``: taken as they are, so that several runs use the very
        same files while the sources change)."""
        from galloping_build import default_dist, ensure_fmu

        if ensure:
            built = {m: ensure_fmu(m, self.modes_of(m), out_dir=fmu_dir) for m in self.models()}
        else:
            folder = Path(fmu_dir) if fmu_dir is not None else default_dist()
            built = {m: folder / self.fmu_file_name(m) for m in self.models()}
            missing = [str(p) for p in built.values() if not p.is_file()]
            if missing:
                raise FileNotFoundError(f"FMUs not built: {', '.join(missing)}")
        return {inst: built[m] for inst, m in self.components.items()}

    def coupling_arguments(self, fmu_dir: Path | str | None = None, ensure: bool = True) -> dict:
        """The keyword arguments of the project's coupling master:
        ``CoSimulation(**description.coupling_arguments(fmu_dir))``."""
        return {"fmus": {k: str(v) for k, v in self.fmu_paths(fmu_dir, ensure).items()},
                "connections": list(self.connections),
                "start_values": {k: dict(v) for k, v in self.parameters.items()}}

    def validate(self) -> "SystemDescription":
        """Check names against the FMUs' variable tables and that every connected input
        is fed once and typed alike; returns self."""
        from galloping_build.registry import variable_table

        tables = {m: {v.name: v for v in variable_table(m, self.modes_of(m))} for m in self.models()}
        fed: dict[tuple[str, str], str] = {}
        for s, sv, d, dv in self.connection_pairs():
            for inst in (s, d):
                if inst not in self.components:
                    raise ValueError(f"{self.name}: connection names unknown component {inst!r}")
            out, inp = tables[self.components[s]].get(sv), tables[self.components[d]].get(dv)
            if out is None or out.causality != "output":
                raise ValueError(f"{self.name}: {s}.{sv} is not an output of {self.components[s]}")
            if inp is None or inp.causality != "input":
                raise ValueError(f"{self.name}: {d}.{dv} is not an input of {self.components[d]}")
            if out.unit != inp.unit or out.kind != inp.kind:
                raise ValueError(f"{self.name}: {s}.{sv} [{out.unit}] -> {d}.{dv} [{inp.unit}]")
            if (d, dv) in fed:
                raise ValueError(f"{self.name}: {d}.{dv} fed twice ({fed[(d, dv)]} and {s}.{sv})")
            fed[(d, dv)] = f"{s}.{sv}"
        for inst, values in self.parameters.items():
            table = tables[self.components[inst]]
            for name in values:
                v = table.get(name)
                if v is None or v.causality not in ("parameter", "input"):
                    raise ValueError(f"{self.name}: {inst}.{name} is not a parameter or input")
                if (inst, name) in fed:
                    raise ValueError(f"{self.name}: {inst}.{name} is both connected and set")
        return self


def _as_parameters(value, cls, label: str, changer=None):
    """A parameter dataclass from None (defaults), an instance, or a mapping of changes."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        base = cls()
        return changer(base, dict(value)) if changer else dataclasses.replace(base, **dict(value))
    raise TypeError(f"{label}: expected {cls.__name__}, a mapping of its fields, or None; "
                    f"got {type(value).__name__}")


def line_values(p, start: Mapping[str, float] | float | None = None) -> dict:
    """Every parameter of a GallopingLine FMU (its variable names) for LineParameters p.

    ``start``: the initial modal coordinates, either ``{"q_v1": 0.01, ...}`` (names as
    the outputs; the others 0) or one amplitude on q_v1, q_v2, q_w1, q_w2 as the FMU's
    default; None keeps the FMU's default (0.01 m there).
    """
    from galloping_build.registry import variable_table

    N = int(p.n_modes)
    values: dict[str, float | int] = {}
    for name in ("H", "l", "m", "E", "A", "GJ", "I", "theta0", "rho_a", "g", "D", "e_r"):
        values[name] = float(getattr(p, name))
    values["R_c"] = float(p.R_c_effective)
    for d in ("v", "w", "theta"):
        for k in range(1, max(2, N) + 1):
            values[f"xi_{d}{k}"] = float(p.damping_ratio(d, k))
    for c in "yzM":
        for i in range(4):
            values[f"r_{c}{i}"] = float(getattr(p.aero, f"r_{c}{i}"))
    values["x_probe"] = float(p.x_probe)
    values["n_quad"] = p.quadrature_points
    values["max_internal_step"] = float(p.max_internal_step)
    table = {v.name: v for v in variable_table("GallopingLine", N)}
    coords = [n[:-len("_start")] for n in table if n.endswith("_start")]
    if start is None:
        initial = {c: float(table[f"{c}_start"].start) for c in coords}
    elif isinstance(start, Mapping):
        unknown = set(start) - set(coords)
        if unknown:
            raise ValueError(f"line start: unknown coordinates {sorted(unknown)}; "
                             f"the {N}-mode line has {coords}")
        initial = {c: float(start.get(c, 0.0)) for c in coords}
    else:
        a = float(start)
        initial = {c: (a if c in ("q_v1", "q_v2", "q_w1", "q_w2") else 0.0) for c in coords}
    values.update({f"{c}_start": v for c, v in initial.items()})
    missing = [v.name for v in table.values() if v.causality == "parameter" and v.name not in values]
    if missing:  # the FMU gained a parameter this writer does not know
        raise RuntimeError(f"line_values: no value for GallopingLine parameters {missing}")
    return values


def _support_forces(p) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(FA, FB) of a span at rest (galloping.static.static_support_forces)."""
    from galloping.static import static_support_forces

    FA, FB = static_support_forces(p)
    return tuple(float(x) for x in FA), tuple(float(x) for x in FB)


def system_description(spans: int | None = None, wind_parameters=None, line_parameters=None,
                       tower_parameters=None, line_start=None, stop_time: float = 600.0,
                       step: float = 0.001) -> SystemDescription:
    """The system of one span between two towers (``spans=None``: instances ``wind``,
    ``line``, ``towerA``, ``towerB``; name ``LineWithTowers``) or of a line section of N
    spans (instances ``wind``, ``line1``..``lineN``, ``tower0``..``towerN``; name
    ``LineSection_{N}spans``).

    ``wind_parameters``: ``galloping.wind.WindParameters`` or a mapping of its fields
    (default: ``WindParameters()``, 5 m/s steady). ``line_parameters``:
    ``galloping.LineParameters``, a mapping of changes (``LineParameters.with_changes``),
    or for a section a sequence of N of them (one per span); all spans use one FMU variant,
    so they must agree on ``n_modes``. ``tower_parameters``: ``galloping.tower.TowerParameters``
    or a mapping of its fields, for every tower; its static forces are replaced by those of
    the spans each tower carries. ``line_start``: initial modal coordinates of every span
    (see :func:`line_values`; 0.0 for a line at rest). ``stop_time``/``step`` [s]: the
    default experiment written to the SSP (0.001 s: what classical Jacobi masters such
    as libcosim need for this system, see the module docstring). Every tower's
    ``line_stiffness_*`` is the sum of the ``support_stiffness`` of the spans it carries.
    """
    import galloping
    from galloping.tower import TowerParameters, support_stiffness
    from galloping.wind import WindParameters

    section = spans is not None
    n = 1 if spans is None else int(spans)
    if n < 1:
        raise ValueError(f"spans = {spans}: must be >= 1 (or None for one span with towers A, B)")
    wind = _as_parameters(wind_parameters, WindParameters, "wind_parameters")
    tower = _as_parameters(tower_parameters, TowerParameters, "tower_parameters")
    if isinstance(line_parameters, Sequence) and not isinstance(line_parameters, (str, bytes)):
        if len(line_parameters) != n:
            raise ValueError(f"line_parameters: {len(line_parameters)} given for {n} spans")
        lines = [_as_parameters(x, galloping.LineParameters, "line_parameters",
                                lambda b, c: b.with_changes(**c)) for x in line_parameters]
    else:
        lines = [_as_parameters(line_parameters, galloping.LineParameters, "line_parameters",
                                lambda b, c: b.with_changes(**c))] * n
    modes = {int(p.n_modes) for p in lines}
    if len(modes) != 1:
        raise ValueError(f"line_parameters: the spans differ in n_modes {sorted(modes)}; "
                         "one GallopingLine variant serves every span")
    line_modes = modes.pop()

    line_names = [f"line{k}" for k in range(1, n + 1)] if section else ["line"]
    tower_names = [f"tower{k}" for k in range(n + 1)] if section else ["towerA", "towerB"]
    components = {"wind": "WindGust"}
    components.update({name: "GallopingLine" for name in line_names})
    components.update({name: "Tower" for name in tower_names})

    wind_values = {}
    for f in dataclasses.fields(WindParameters):
        value = getattr(wind, f.name)
        if isinstance(value, str) and value == "":
            continue  # the FMU's default; fmpy's simulate_ssp cannot set Strings
        wind_values[f.name] = value if isinstance(value, (int, str)) else float(value)
    parameters: dict[str, dict] = {"wind": wind_values}
    forces = [_support_forces(p) for p in lines]
    for name, p in zip(line_names, lines):
        parameters[name] = line_values(p, line_start)
    tower_base = {f.name: float(getattr(tower, f.name)) for f in dataclasses.fields(TowerParameters)}
    for k, name in enumerate(tower_names):
        values = dict(tower_base)
        # the towers predict the force of the spans they carry within a step (a stable
        # coupling of the line's axial stiffness, docs/MODEL.md s.10.1)
        carried = [lines[j] for j in (k - 1, k) if 0 <= j < n]
        for i, axis in enumerate(AXES):
            values[f"line_stiffness_{axis}"] = float(sum(support_stiffness(q)[i] for q in carried))
        side1 = forces[k - 1][1] if k >= 1 else None      # FB of the span before the tower
        side2 = forces[k][0] if k < n else None            # FA of the span after it
        for side, force in (("1", side1), ("2", side2)):
            for axis, f_static in zip(AXES, force if force is not None else (0.0, 0.0, 0.0)):
                values[f"F{side}_{axis}_static"] = float(f_static)
                if force is None:  # no line on this side: the input is 0, never its start
                    values[f"F{side}_{axis}"] = 0.0
        parameters[name] = values

    connections = []
    for k, line in enumerate(line_names):
        connections.append(f"wind.U -> {line}.U")
        tower_a, tower_b = tower_names[k], tower_names[k + 1]
        for axis in AXES:
            connections.append(f"{line}.FA_{axis} -> {tower_a}.F2_{axis}")
            connections.append(f"{line}.FB_{axis} -> {tower_b}.F1_{axis}")
        for end, tower_name in (("A", tower_a), ("B", tower_b)):
            for out, inp in TOWER_TO_LINE:
                connections.append(f"{tower_name}.{out} -> {line}.{inp.format(end=end)}")
    name = f"LineSection_{n}spans" if section else "LineWithTowers"
    return SystemDescription(name=name, components=components, parameters=parameters,
                             connections=connections, line_modes=line_modes, spans=n,
                             stop_time=float(stop_time), step=float(step)).validate()


# --------------------------------------------------------------------------------------
# the SSP writer
# --------------------------------------------------------------------------------------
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
    root.append(_units_element("ssd", used_units))
    experiment = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                               startTime=_number(start_time), stopTime=_number(description.stop_time))
    annotations = ET.SubElement(experiment, _q("ssd", "Annotations"))
    annotation = ET.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION_TYPE)
    algorithm = ET.SubElement(annotation, _q("osp", "Algorithm"))
    ET.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"), baseStepSize=_number(description.step))
    return _xml_bytes(root)


def _system_text(d: SystemDescription) -> str:
    spans = "one span between towers towerA and towerB" if d.name == "LineWithTowers" else \
        f"a line section of {d.spans} spans line1..line{d.spans} on towers tower0..tower{d.spans}"
    return (f"Galloping iced conductor: {spans}, one wind source 'wind' for every span "
            f"(galloping_cosim.ssp; GallopingLine with {d.line_modes} modes per direction)")


def write_ssp(out_dir: Path | str | None = None, spans: int | None = None, wind_parameters=None,
              line_parameters=None, tower_parameters=None, stop_time: float = 600.0,
              step: float = 0.001, *, line_start=None, fmu_dir: Path | str | None = None,
              ensure: bool = True, description: SystemDescription | None = None) -> Path:
    """Write the SSP package of :func:`system_description` (same arguments) and return its
    path: ``out_dir/LineWithTowers.ssp`` (spans None) or ``out_dir/LineSection_{N}spans.ssp``;
    ``out_dir`` defaults to :func:`galloping_cosim.build.default_dist`.

    The FMUs are taken from ``fmu_dir`` (default: ``out_dir``), where
    :func:`galloping_cosim.build.ensure_fmu` builds them when missing or older than the
    project's sources (``ensure=False``: used as they are). ``description`` writes a ready
    description instead (the other system arguments are then ignored).
    """
    from galloping_build.registry import default_dist, variable_table

    out_dir = Path(out_dir) if out_dir is not None else default_dist()
    out_dir.mkdir(parents=True, exist_ok=True)
    if description is None:
        description = system_description(spans, wind_parameters, line_parameters,
                                         tower_parameters, line_start, stop_time, step)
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
            z.writestr(ssv_sources[inst], ssv_bytes(f"{inst}_parameters", values, table))
        for model, path in by_model.items():
            # an FMU is already compressed: store it, so that importers unpack it fast
            z.write(path, sources[model], compress_type=zipfile.ZIP_STORED)
    partial.replace(target)
    return target


# --------------------------------------------------------------------------------------
# reading a package back (the components' bound parameter values)
# --------------------------------------------------------------------------------------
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


# --------------------------------------------------------------------------------------
# libcosim
# --------------------------------------------------------------------------------------
class SspRunError(RuntimeError):
    """A co-simulation of an SSP package stopped before its stop time."""


def _to_ns(seconds: float, what: str) -> int:
    ns = int(round(float(seconds) * _NS))
    if ns <= 0 or abs(ns / _NS - float(seconds)) > 1e-12 * max(1.0, abs(float(seconds))):
        raise ValueError(f"{what} = {seconds!r} s: must be > 0 and a whole number of nanoseconds")
    return ns


_LEVELS = ("trace", "debug", "info", "warning", "error", "fatal")
_LEVEL_TAG = re.compile(r"\]\s*\[(trace|debug|info|warning|error|fatal)\]")


@contextmanager
def _captured_output():
    """Collect what C code writes to file descriptors 1 and 2 (libcosim's Boost.Log
    console sink writes to stdout) while the block runs; yields a function returning the
    text so far. Afterwards the text is given back to the caller's stdout by
    :func:`_echo` (filtered by level)."""
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(1), os.dup(2)]
    tmp = tempfile.TemporaryFile(mode="w+b")
    os.dup2(tmp.fileno(), 1)
    os.dup2(tmp.fileno(), 2)

    def text() -> str:
        tmp.flush()
        tmp.seek(0)
        return tmp.read().decode("utf-8", "replace")
    try:
        yield text
    finally:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        text.final = text()
        tmp.close()


def _level_of(line: str) -> int | None:
    match = _LEVEL_TAG.search(line)
    return _LEVELS.index(match.group(1)) if match else None


def _echo(text: str, level: str) -> None:
    """Write the captured lines at ``level`` or above (and untagged ones) to stdout."""
    threshold = _LEVELS.index(level.lower())
    kept = [line for line in text.splitlines()
            if (_level_of(line) is None and line.strip()) or (_level_of(line) or 0) >= threshold]
    if kept:
        sys.stdout.write("\n".join(kept) + "\n")
        sys.stdout.flush()


def _reasons(text: str | None, lines: int = 20) -> str:
    """The FMUs' own messages and libcosim's warnings/errors from a captured log."""
    if text is None:
        return ""
    picked = [line for line in text.splitlines()
              if "FMI status=" in line or (_level_of(line) or 0) >= _LEVELS.index("warning")]
    picked = picked[-lines:]
    return ("libcosim log (FMU messages, warnings, errors):\n" + "\n".join(picked)) if picked \
        else "(libcosim logged no FMU message, warning or error)"


def run_ssp_libcosim(ssp_path: Path | str, stop_time: float, step: float,
                     record: Sequence[str] = ("line.q_v1", "line.tau", "towerA.v"),
                     log_level: str = "warning", isolate: bool = True,
                     timeout: float | None = None) -> np.ndarray:
    """Run an SSP package in libcosim (``libcosimpy``) with its fixed-step (Jacobi)
    algorithm, step ``step`` [s], from the package's start time to ``stop_time`` [s].

    ``record``: ``"component.variable"`` names (any Real variable of the component's FMU).
    Returns a structured array with ``time`` [s] and one float field per recorded name,
    one row per communication point after the start (``time = start + k step``,
    k = 1..n; libcosim initialises its components inside the first step, so the start
    point itself is not observed).

    libcosim's step and times are integers in nanoseconds: ``step`` and ``stop_time`` must
    be whole nanoseconds. libcosim reports an FMU's own messages (a refused step:
    fmi2Discard with the reason) only at its DEBUG level, so its log runs at DEBUG and is
    collected; the lines at ``log_level`` or above (trace, debug, info, warning, error,
    fatal) are echoed to stdout afterwards. When the run stops early, :class:`SspRunError`
    is raised with the time reached, libcosim's error message and the FMU messages,
    warnings and errors of the log.

    ``isolate`` (default): run libcosim in a child Python process. libcosimc 0.0.6 calls
    ``std::terminate`` (the process aborts, rc 134) when an FMU fails during its
    initialisation (an invalid parameter: fmi2Error/fmi2Fatal in
    fmi2ExitInitializationMode, thrown in libcosim's worker thread); in a child this
    becomes an :class:`SspRunError` with the FMU's message. ``isolate=False`` runs in this
    process (about 1 s faster; an initialisation failure then kills the caller).
    ``timeout`` [s]: of the child process (None: none).
    """
    if str(log_level).lower() not in _LEVELS:
        raise ValueError(f"log_level {log_level!r}: one of {', '.join(_LEVELS)}")
    ssp_path = Path(ssp_path).resolve()
    if not ssp_path.is_file():
        raise FileNotFoundError(ssp_path)
    _to_ns(step, "step")
    _to_ns(stop_time, "stop_time")
    for name in record:
        if not name.partition(".")[2]:
            raise ValueError(f"record {name!r}: expected 'component.variable'")
    if isolate:
        return _run_libcosim_child(ssp_path, stop_time, step, list(record), log_level, timeout)
    capture = _captured_output()
    log = capture.__enter__()
    try:
        rows = _libcosim_rows(ssp_path, stop_time, step, record, log)
    finally:
        capture.__exit__(None, None, None)
        _echo(log.final, log_level)
    return _structured(rows, list(record))


def _libcosim_rows(ssp_path: Path, stop_time: float, step: float, record: Sequence[str],
                   log) -> np.ndarray:
    """The libcosim run itself: rows (time, recorded...) after each step. ``log()``: the
    log text so far (for error messages)."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy._internal import get_last_error_message

    step_ns = _to_ns(step, "step")
    stop_ns = _to_ns(stop_time, "stop_time")
    log_output_level(CosimLogLevel.DEBUG)
    try:
        try:
            execution = CosimExecution.from_ssp_file(str(ssp_path), step_ns)
        except AssertionError as err:
            raise SspRunError(f"libcosim could not load {ssp_path.name}: "
                              f"{get_last_error_message()}\n{_reasons(log())}") from err
        slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
        refs = []
        for name in record:
            inst, _, var = name.partition(".")
            if inst not in slaves:
                raise KeyError(f"record {name!r}: no component {inst!r} in {ssp_path.name} "
                               f"(components: {', '.join(sorted(slaves))})")
            found = {v.name.decode(): v for v in execution.slave_variables(slaves[inst])}
            if var not in found:
                raise KeyError(f"record {name!r}: {inst} has no variable {var!r}")
            if found[var].type != CosimVariableType.REAL.value:
                raise TypeError(f"record {name!r}: only Real variables are recorded")
            refs.append((slaves[inst], found[var].reference))
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        start_ns = int(execution.status().current_time)
        n_steps = (stop_ns - start_ns) // step_ns
        if n_steps < 1 or start_ns + n_steps * step_ns != stop_ns:
            raise ValueError(f"stop_time {stop_time!r} s is not the start {start_ns / _NS!r} s "
                             f"plus a whole number of steps of {step!r} s")
        by_slave: dict[int, list[int]] = {}
        for index, ref in refs:
            by_slave.setdefault(index, []).append(ref)
        rows = np.empty((n_steps, 1 + len(refs)))
        for k in range(n_steps):
            if not execution.step():
                reached = int(execution.status().current_time) / _NS
                raise SspRunError(
                    f"libcosim stopped {ssp_path.name} at t = {reached:.9g} s (step {k + 1} of "
                    f"{n_steps}, target {stop_time:g} s): "
                    f"{get_last_error_message() or 'no error message'}\n{_reasons(log())}")
            values = {}
            for index, vrs in by_slave.items():
                values.update(zip(((index, vr) for vr in vrs),
                                  observer.last_real_values(index, vrs)))
            rows[k, 0] = int(execution.status().current_time) / _NS
            rows[k, 1:] = [values[r] for r in refs]
        del observer, execution  # frees the FMU instances now, while the log is collected
    finally:
        log_output_level(CosimLogLevel.ERROR)
    return rows


_CHILD = ("import sys; from galloping_cosim.ssp import _libcosim_child_main; "
          "sys.exit(_libcosim_child_main(sys.argv[1]))")


def _run_libcosim_child(ssp_path: Path, stop_time: float, step: float, record: list,
                        log_level: str, timeout: float | None) -> np.ndarray:
    import json
    import signal
    import subprocess

    with tempfile.TemporaryDirectory(prefix="galloping_libcosim_") as tmp:
        tmp = Path(tmp)
        job = {"ssp": str(ssp_path), "stop_time": float(stop_time), "step": float(step),
               "record": record, "rows": str(tmp / "rows.npy"), "error": str(tmp / "error.json")}
        (tmp / "job.json").write_text(json.dumps(job))
        env = dict(os.environ)
        here = str(Path(__file__).resolve().parents[1])  # make the child import this package
        env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
        try:
            done = subprocess.run([sys.executable, "-c", _CHILD, str(tmp / "job.json")],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                                  timeout=timeout)
        except subprocess.TimeoutExpired as err:
            output = (err.stdout or b"").decode("utf-8", "replace")
            raise SspRunError(f"libcosim run of {ssp_path.name} exceeded {timeout} s\n"
                              f"{_reasons(output)}") from None
        output = done.stdout.decode("utf-8", "replace")
        _echo(output, log_level)
        error = tmp / "error.json"
        if error.is_file():
            info = json.loads(error.read_text())
            kind = {"SspRunError": SspRunError, "KeyError": KeyError, "TypeError": TypeError,
                    "ValueError": ValueError}.get(info["type"], SspRunError)
            message = info["message"].rstrip()
            if kind is SspRunError:
                message += "\n" + _reasons(output)
            raise kind(message)
        rows_file = tmp / "rows.npy"
        if not rows_file.is_file():
            rc = done.returncode
            how = (f"was killed by signal {signal.Signals(-rc).name}" if rc < 0
                   else f"exited with rc {rc}" + (" (abort)" if rc == 134 else ""))
            raise SspRunError(
                f"libcosim's process for {ssp_path.name} {how} before the run ended (libcosimc "
                "0.0.6 terminates the process when an FMU fails during initialisation)\n"
                f"{_reasons(output)}")
        rows = np.load(rows_file)
        if done.returncode != 0:
            warnings.warn(f"libcosim's process for {ssp_path.name} wrote its results, then exited "
                          f"with rc {done.returncode}", RuntimeWarning, stacklevel=3)
    return _structured(rows, record)


def _libcosim_child_main(job_path: str) -> int:
    """Entry point of the child process of :func:`run_ssp_libcosim` (isolate=True): the
    log goes to this process's stdout (collected by the parent), the rows to a .npy."""
    import json

    job = json.loads(Path(job_path).read_text())
    try:
        rows = _libcosim_rows(Path(job["ssp"]), job["stop_time"], job["step"], job["record"],
                              lambda: None)  # the parent adds the log to the message
    except (SspRunError, KeyError, TypeError, ValueError) as err:
        sys.stdout.flush()
        Path(job["error"]).write_text(json.dumps({"type": type(err).__name__,
                                                  "message": str(err).strip("'\"")}))
        return 3
    np.save(job["rows"], rows)
    sys.stdout.flush()
    return 0


def _structured(rows: np.ndarray, names: Sequence[str]) -> np.ndarray:
    dtype = np.dtype([("time", np.float64)] + [(n, np.float64) for n in names])
    out = np.empty(len(rows), dtype=dtype)
    out["time"] = rows[:, 0]
    for i, n in enumerate(names, start=1):
        out[n] = rows[:, i]
    return out


# --------------------------------------------------------------------------------------
# fmpy
# --------------------------------------------------------------------------------------
FMPY_DIFFERENCES = """fmpy.ssp.simulate_ssp (fmpy 0.3.32) is a fixed-step Jacobi master, but not the same
Jacobi master as libcosim's or the project's:
1. It ignores the SSD's ParameterBindings (it reads them, then never applies them). This
   function applies them itself: the bound .ssv values become simulate_ssp's own
   `parameter_set` argument (names 'component.variable'), which it sets between
   setupExperiment and enterInitializationMode, as libcosim sets start values.
2. It starts every connector at 0.0 and sets each input connector before every doStep from
   the value transferred after the previous step: the first step of every component runs
   on inputs = 0, not on the other components' initial outputs as libcosim (which
   propagates initial values through its initialisation) and the project's master do. In
   this system the line's first step sees U = 0 and the towers' first step sees no line
   force at all: each tower is released from its static load F_static for one step, an
   impulse of about |F_static| * step, and oscillates from it (towerA.u = -1.0e-3 m after
   the first 0.01 s step; libcosim's start-up: -3.2e-6 m). The results therefore differ from
   libcosim's by that transient (a tower at zero wind does not stay at rest), not by
   round-off: measured over 2 s, by 0.5..7 times libcosim's largest values; a Jacobi loop
   with this start-up reproduces simulate_ssp bit for bit. With the default U = 5 m/s the
   kicked system fails earlier (the line refuses its step at 4.06 s at a 0.002 s step).
3. Its rows carry the communication point at the *start* of each step with the values at
   its end; this function shifts the time column by one step (values at time t are the
   state at t, as libcosim's).
4. It cannot set String parameters (set_value raises) and matches parameters to
   components by name prefix: component names where one is a prefix of another
   (line1, line10) are refused here.
5. Its get_connections wires an input connector that no connection feeds to the source of
   the last connection it examined (a stale loop variable): in a first version of these
   packages the unused inputs F1_* of towerA received towerB.w_ddot and towerB's F2_*
   received line.FB_z. The packages therefore declare connectors only for connected inputs
   (and every output); unconnected inputs take their parameter-set value.
6. It instantiates without logging: an FMU's reason for refusing a step is lost (the
   error names the component and the time, found by this function).
"""


class FmpySspWarning(UserWarning):
    """fmpy's simulate_ssp ran, but its start-up differs from libcosim's (see
    :data:`FMPY_DIFFERENCES`)."""


def fmpy_parameter_set(ssp_path: Path | str):
    """The package's component-level bound parameters as one ``fmpy.ssp.ssd.ParameterSet``
    with ``component.variable`` names, the form ``simulate_ssp(parameter_set=...)`` applies.
    Raises NotImplementedError where simulate_ssp cannot apply them (String values;
    component names of which one is a prefix of another)."""
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    ssd = read_ssd(str(ssp_path), validate=True)
    components = find_components(ssd.system)
    names = sorted(c.name for c in components)
    for a in names:
        for b in names:
            if a != b and b.startswith(a):
                raise NotImplementedError(
                    f"fmpy's simulate_ssp matches parameters to components by name prefix: "
                    f"{a!r} is a prefix of {b!r}, so {a}'s parameters would go to {b} too")
    parameter_set = ParameterSet(name="bound_parameters")
    for component in components:
        for binding in component.parameterBindings[:1]:  # libcosim's default set: the first
            for values in binding.parameterValues:
                for p in values.parameters:
                    if p.type not in ("Real", "Integer", "Boolean"):
                        raise NotImplementedError(
                            f"fmpy's simulate_ssp cannot set {component.name}.{p.name} "
                            f"(a {p.type}; it sets Real, Integer and Boolean only)")
                    parameter_set.parameters.append(
                        Parameter(name=f"{component.name}.{p.name}", type=p.type, value=p.value))
    return parameter_set


@contextmanager
def _fmpy_step_reporter():
    """While simulate_ssp runs, remember which component's doStep failed and when (fmpy's
    own exception names neither). Restores fmpy's function afterwards."""
    import fmpy.ssp.simulation as simulation

    original = simulation.do_step
    failure: dict = {}

    def do_step(component, time, step_size):
        try:
            original(component, time, step_size)
        except Exception:
            failure.update(component=component.name, time=time)
            raise
    simulation.do_step = do_step
    try:
        yield failure
    finally:
        simulation.do_step = original


def run_ssp_fmpy(ssp_path: Path | str, stop_time: float, step: float,
                 record: Sequence[str] | None = ("line.q_v1", "line.tau", "towerA.v"),
                 warn: bool = True) -> np.ndarray:
    """Run an SSP package with ``fmpy.ssp.simulate_ssp`` and return ``time`` plus the
    recorded connectors (``"component.variable"``; None: every connector), one row per
    communication point after the start, like :func:`run_ssp_libcosim`.

    It runs, with the package's bound parameter values applied by this function (fmpy
    ignores bindings: :func:`fmpy_parameter_set`), and then runs the same steps as a
    Jacobi master, but from another start: every input is 0 in the first step (point 2
    below), so its results differ from libcosim's and the master's by that transient; a
    :class:`FmpySspWarning` says so unless ``warn=False``. Only connectors can be
    recorded (fmpy records the connectors, not other variables). A refused step raises
    :class:`SspRunError` naming the component and the time.
    """
    from fmpy.ssp.simulation import simulate_ssp

    parameter_set = fmpy_parameter_set(ssp_path)
    n_steps = int(round(float(stop_time) / float(step)))
    if n_steps < 1 or abs(n_steps * float(step) - float(stop_time)) > 1e-9 * float(stop_time):
        raise ValueError(f"stop_time {stop_time!r} s is not a whole number of steps of {step!r} s")
    if warn:
        warnings.warn(FmpySspWarning(
            "fmpy's simulate_ssp starts every input at 0 for the first step (towers released "
            "from their static load for one step), so its results differ from libcosim's; "
            "see galloping_cosim.ssp.FMPY_DIFFERENCES"), stacklevel=2)
    # simulate_ssp loops `while time < stop_time: ...; time += step`: half a step short of
    # the stop time gives exactly n_steps steps whatever the float round-off of the sum
    with _fmpy_step_reporter() as failure:
        try:
            result = simulate_ssp(str(ssp_path), start_time=0.0,
                                  stop_time=(n_steps - 0.5) * float(step),
                                  step_size=float(step), parameter_set=parameter_set)
        except Exception as err:
            where = (f" in {failure['component']}'s doStep at t = {failure['time']:.9g} s"
                     if failure else "")
            raise SspRunError(f"fmpy's simulate_ssp stopped {Path(ssp_path).name}{where}: "
                              f"{err} (simulate_ssp instantiates without logging, so the FMU's "
                              "reason is not available; run_ssp_libcosim reports it)") from err
    names = list(result.dtype.names[1:]) if record is None else list(record)
    missing = [n for n in names if n not in result.dtype.names]
    if missing:
        raise KeyError(f"fmpy records connectors only; not connectors of the package: {missing}")
    rows = np.empty((len(result), 1 + len(names)))
    rows[:, 0] = result["time"] + float(step)
    for i, n in enumerate(names, start=1):
        rows[:, i] = result[n]
    return _structured(rows, names)


run_ssp_fmpy.__doc__ += "\n" + "\n".join("    " + line for line in FMPY_DIFFERENCES.splitlines())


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


__all__ = ["SystemDescription", "system_description", "line_values", "write_ssp",
           "run_ssp_libcosim", "run_ssp_fmpy", "bound_parameters", "fmpy_parameter_set",
           "ssp_contents", "SspRunError", "FmpySspWarning", "FMPY_DIFFERENCES"]
