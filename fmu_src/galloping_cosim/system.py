"""The project's coupled systems: wind, spans of line, towers (docs/MODEL.md s.10).

    from galloping_cosim.system import COUPLING, system_description
    d = system_description()            # LineWithTowers: wind, line, towerA, towerB
    d2 = system_description(spans=2)    # LineSection_2spans: wind, line1, line2, tower0..2
    with CoSimulation(**d.coupling_arguments()) as system:
        system.run(20.0, 0.01, **COUPLING)

One description, :func:`system_description`, defines a system: its components (instance
name -> FMU), every component's parameter values (the FMU's own variable names) and its
connections ``"src.var -> dst.var"``. The SSP writer (:mod:`galloping_cosim.ssp`) packs
exactly that description, and the project's coupling master takes the same one
(``CoSimulation(**description.coupling_arguments(fmu_dir))``), so that a comparison of
libcosim, fmpy and the master is a comparison on one system.

The system (docs/MODEL.md s.10): one ``WindGust`` source feeds every span's ``U``; span k
(``GallopingLine``) hangs between tower k-1 (its end A, at x = 0) and tower k (its end B,
x = l), with the modes that resolve its support reactions in the towers' band
(``reaction_band_hz="towers"``: 12 per direction for the defaults, the FMU variant
``GallopingLine_12modes``; docs/MODEL.md s.7.3). Line outputs ``FA_x, FA_y, FA_z`` [N] go to the inputs ``F2_*`` of the tower at A
(side 2 of a tower is the A end of the span after it), ``FB_*`` to ``F1_*`` of the tower at
B; the tower outputs ``u_ahead, v_ahead, w_ahead`` [m], ``v_dot, w_dot`` [m/s],
``v_ddot_ahead, w_ddot_ahead`` [m/s2] (:data:`TOWER_TO_LINE`) go to the line inputs
``uA, vA, wA, vA_dot, wA_dot, vA_ddot, wA_ddot`` (tower at A) or ``uB ...`` (tower at B).
The towers' static forces ``F1_*_static`` / ``F2_*_static`` [N] are the line's static
support forces (:func:`galloping.static.static_support_forces`), so that the system at
zero wind and zero initial amplitudes stays at rest. The unused side of
an end tower has static force 0 and its inputs are set to 0 in its parameter set (the
FMU's own input start values are the default span's forces, which would load an end tower
that has no line there).

Each tower predicts the forces of the spans it carries within a step from what the
connections of :data:`PREDICTION` bring it (the span's axial stiffness, the support
displacements and the time its forces were computed at, the far tower's displacement,
velocity and time; docs/MODEL.md s.10.1), and the line's support inputs take what the
towers give for its next step (displacements half a step ahead, mean accelerations): a
classical fixed-step Jacobi master (libcosim) then runs the system at 0.01 s (measured in
docs/coupling.md). The project's master with :data:`COUPLING` extrapolates the support
displacements itself: ``SystemDescription.coupling_arguments`` gives it the towers' plain
``u, v, w`` (``supports="held"``: the description's connections, as the SSP packages).

This module was split out of ``galloping_cosim.ssp``, which still re-exports its names
(``from galloping_cosim.ssp import COUPLING, system_description`` keeps working).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

# the connection rules between the FMUs (forces, tower -> line, the towers' prediction) are
# part of the FMUs' contract: written once in galloping_fmi.coupling (the FMI 3.0 terminals
# are built from them too)
from galloping_fmi.coupling import (AXES, EXTRAPOLATED_SUPPORTS, FORCES, PREDICTION,
                                    SIDE_OF_END, TOWER_TO_LINE)

#: How the project's master co-simulates these systems (``CoSimulation.run(..., **COUPLING)``,
#: with ``coupling_arguments()``'s default connections): Gauss-Seidel in the description's
#: order (wind, lines, towers), continuous inputs extrapolated linearly (the towers'
#: ``*_ahead`` outputs are discrete: held), communication points made consistent for the
#: feedthrough outputs (support forces, tower accelerations). At 0.01 s within 1 % of its
#: 0.001 s run over 20 s (docs/coupling.md).
COUPLING = {"algorithm": "gauss-seidel", "extrapolation": "linear", "refresh_feedthrough": True}


@dataclass
class SystemDescription:
    """A coupled system: components, their parameter values, their connections.

    ``components``: instance name -> FMU model name (a key of
    :data:`galloping_build.FMUS`); ``parameters``: instance -> {FMU variable name:
    value} (every parameter of the FMU, plus inputs that must not keep their start value);
    ``connections``: ``"src.var -> dst.var"`` strings, each input fed at most once;
    ``line_modes``: modes per direction of the GallopingLine components (its FMU variant);
    ``fmi_version``: 2, or 3 for the FMI 3.0 forms of the native FMUs (:meth:`fmi3`).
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
    fmi_version: int = 2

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
        """The build variant of an FMU model: the line's modes for an FMU with mode
        variants (galloping_build.registry), None otherwise."""
        from galloping_build.registry import modes_of

        return modes_of(model, self.line_modes)

    def fmu_file_name(self, model: str) -> str:
        """The FMU file of a model in this system (its mode variant and FMI version)."""
        from galloping_build.registry import entry

        return entry(model).file_name(self.modes_of(model), self.fmi_version)

    def models(self) -> list[str]:
        """The FMU models used, each once, in first-use order."""
        return list(dict.fromkeys(self.components.values()))

    def fmu_paths(self, fmu_dir: Path | str | None = None, ensure: bool = True) -> dict[str, Path]:
        """instance -> FMU path; the FMUs come from ``fmu_dir`` (default dist/), (re)built
        there by :func:`galloping_build.ensure` when missing or older than the
        sources (``ensure=False``: taken as they are, so that several runs use the very
        same files while the sources change)."""
        from galloping_build import default_dist
        from galloping_build import ensure as ensure_built

        if ensure:
            built = {m: ensure_built(m, self.modes_of(m), out_dir=fmu_dir,
                                     fmi_version=self.fmi_version) for m in self.models()}
        else:
            folder = Path(fmu_dir) if fmu_dir is not None else default_dist()
            built = {m: folder / self.fmu_file_name(m) for m in self.models()}
            missing = [str(p) for p in built.values() if not p.is_file()]
            if missing:
                raise FileNotFoundError(f"FMUs not built: {', '.join(missing)}")
        return {inst: built[m] for inst, m in self.components.items()}

    def coupling_arguments(self, fmu_dir: Path | str | None = None, ensure: bool = True,
                           supports: str = "extrapolated") -> dict:
        """The keyword arguments of the project's coupling master:
        ``CoSimulation(**description.coupling_arguments(fmu_dir))``.

        ``supports``: "extrapolated" (default) for the master with :data:`COUPLING`, which
        extrapolates continuous outputs itself: the lines' support displacements come from
        the towers' ``u, v, w`` (:meth:`extrapolated_connections`); "held": the
        description's own connections, as in the SSP packages (the towers' ``*_ahead``
        displacements, for a master that holds its inputs: ``algorithm="jacobi"`` without
        extrapolation reproduces libcosim). Measured in docs/coupling.md."""
        if supports not in ("extrapolated", "held"):
            raise ValueError(f"supports = {supports!r}: 'extrapolated' or 'held'")
        connections = (self.extrapolated_connections() if supports == "extrapolated"
                       else list(self.connections))
        return {"fmus": {k: str(v) for k, v in self.fmu_paths(fmu_dir, ensure).items()},
                "connections": connections,
                "start_values": {k: dict(v) for k, v in self.parameters.items()}}

    def extrapolated_connections(self) -> list[str]:
        """The connections with each line support displacement taken from the tower's
        ``u, v, w`` instead of ``u_ahead, v_ahead, w_ahead`` (:data:`EXTRAPOLATED_SUPPORTS`):
        for a master that extrapolates them over the step itself; a master with consistent
        communication points then also reads the line's outputs at the towers' positions
        there (docs/coupling.md)."""
        out = []
        for text, (s, sv, d, dv) in zip(self.connections, self.connection_pairs()):
            plain = EXTRAPOLATED_SUPPORTS.get(sv)
            if plain is not None and _pythonfmu_model(self.components.get(d)) == "GallopingLine":
                text = f"{s}.{plain} -> {d}.{dv}"
            out.append(text)
        return out

    def native(self) -> "SystemDescription":
        """The same system on the native twins of its FMUs (``GallopingLine`` ->
        ``GallopingLineNative``, ``Tower`` -> ``TowerNative``, ``WindGust`` ->
        ``WindGustNative``): the same variables, parameters and connections, so the same
        results; named ``LineWithTowersNative`` / ``LineSectionNative_{N}spans``.
        ValueError naming the FMU when one has no native twin."""
        from galloping_build.registry import native_twin

        if self.is_native():
            return self
        twins = {}
        for model in self.models():
            twin = native_twin(model)
            if twin is None:
                raise ValueError(f"{self.name}: FMU {model!r} has no native twin, so the system "
                                 "cannot run on native FMUs")
            twins[model] = twin.name
        name = self.name.replace("LineSection_", "LineSectionNative_") if self.spans_named() \
            else self.name + "Native"
        return dataclasses.replace(self, name=name,
                                   components={k: twins[m] for k, m in self.components.items()},
                                   parameters={k: dict(v) for k, v in self.parameters.items()},
                                   connections=list(self.connections), notes=dict(self.notes))

    def fmi3(self) -> "SystemDescription":
        """The same system on the FMI 3.0 forms of the native FMUs
        (``GallopingLineNative_fmi3.fmu`` ...; docs/fmi3.md): the same variables, value
        references, parameters and connections, so the same results; named
        ``LineWithTowersNative_fmi3`` / ``LineSectionNative_{N}spans_fmi3``."""
        if self.fmi_version == 3:
            return self
        native = self.native()
        return dataclasses.replace(native, name=native.name + "_fmi3", fmi_version=3)

    def is_native(self) -> bool:
        """True when every component is a native FMU (galloping_build.registry)."""
        from galloping_build.registry import entry

        return all(entry(m).kind == "native" for m in self.models())

    def spans_named(self) -> bool:
        """True for a line section's name (``LineSection_{N}spans``)."""
        return self.name.startswith("LineSection")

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
    values: dict[str, float | int] = p.as_variables()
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


#: The coupled system's default band, ``reaction_band_hz="towers"``: this factor times the
#: towers' highest horizontal natural frequency, max(f_x, f_z) of
#: ``galloping.tower.TowerParameters`` (the default towers' 2.0 Hz gives 2.5 Hz); the
#: towers' vertical mode (f_y, 10 Hz) is not covered (docs/validity.md, "Support reactions
#: in the towers' band")
TOWER_BAND_FACTOR = 1.25
#: Modes per band: N f_1 >= REACTION_BAND_MODE_RATIO x the band (docs/validity.md, "Support
#: reactions in the towers' band": 1.78 is the least ratio within 5 % on the default span
#: for bands of 0.5-3 Hz; 2 leaves a margin, 2.1 % at 2.5 Hz with N = 12)
REACTION_BAND_MODE_RATIO = 2.0


def modes_for_reaction_band(line_parameters, reaction_band_hz: float) -> int:
    """Modes per direction N [-] with which a span (``galloping.LineParameters``) resolves
    its support reactions within 5 % of the shallow cable's up to ``reaction_band_hz``
    [Hz]: the least N >= 2 with N f_1 >= REACTION_BAND_MODE_RATIO x reaction_band_hz, f_1 =
    sqrt(H/m)/(2 l) the taut string's first frequency (galloping.static.string_frequency;
    docs/MODEL.md s.4.5, s.7.3)."""
    band = reaction_band_hz
    if isinstance(band, bool) or not isinstance(band, (int, float)) or not math.isfinite(band) \
            or band <= 0.0:
        raise ValueError(f"reaction_band_hz = {band!r}: must be a finite frequency > 0 [Hz]")
    from galloping.static import string_frequency

    f1 = string_frequency(line_parameters)
    return max(2, math.ceil(REACTION_BAND_MODE_RATIO * band / f1 - 1e-9))


def towers_reaction_band(tower_parameters) -> float:
    """The band [Hz] of ``reaction_band_hz="towers"``: :data:`TOWER_BAND_FACTOR` x the
    highest horizontal natural frequency max(f_x, f_z) [Hz] of ``tower_parameters``
    (``galloping.tower.TowerParameters``; docs/MODEL.md s.7.3, s.10.1): 2.5 Hz for the
    default towers (f_x = 2.0 Hz, f_z = 1.8 Hz). The vertical f_y (10 Hz by default) is
    left out: resolving it would take some 45 modes per span (docs/validity.md)."""
    return TOWER_BAND_FACTOR * max(float(tower_parameters.f_x), float(tower_parameters.f_z))


def system_description(spans: int | None = None, wind_parameters=None, line_parameters=None,
                       tower_parameters=None, line_start=None, stop_time: float = 600.0,
                       step: float = 0.005,
                       reaction_band_hz: float | str | None = "towers") -> SystemDescription:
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
    default experiment written to the SSP (0.005 s: libcosim's fixed-step Jacobi within
    1.4 % of its 0.001 s run over 600 s at 8 m/s, docs/coupling.md; 0.01 s is stable and
    within 4.3 %). The towers predict the spans' forces through the connections of
    :data:`PREDICTION` (docs/MODEL.md s.10.1); their ``line_stiffness_*`` (the older
    predictor from their own position) is 0.

    ``reaction_band_hz`` [Hz]: every span carries at least :func:`modes_for_reaction_band`
    modes, so that the support reactions it feeds the towers are within 5 % of the shallow
    cable's up to that frequency (docs/MODEL.md s.7.3; docs/validity.md, "Support
    reactions in the towers' band"). ``"towers"`` (the default): the band of the towers'
    horizontal modes, :func:`towers_reaction_band` = 1.25 x max(f_x, f_z) of
    ``tower_parameters``: 2.5 Hz and N = 12 on the default span and towers (1.8-2 Hz);
    the towers' vertical mode (f_y = 10 Hz) is NOT covered (some 45 modes; at 10 Hz
    the 12-mode line's vertical reactions are far off, docs/validity.md). A number: that
    band [Hz]. None: the spans' own ``n_modes`` (2 by default), the opt-out for studies of
    the galloping alone that do not use the reactions (about 3x cheaper in the coupled
    system, docs/performance.md). A span with more modes than the band needs keeps them.
    """
    import galloping
    from galloping.parameters import MAX_MODES
    from galloping.tower import TowerParameters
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
    band = reaction_band_hz
    if isinstance(band, str):
        if band != "towers":
            raise ValueError(f"reaction_band_hz = {band!r}: must be 'towers', a finite "
                             "frequency > 0 [Hz] or None")
        band = towers_reaction_band(tower)
    if band is not None:
        needed = max(modes_for_reaction_band(p, band) for p in lines)
        if needed > MAX_MODES:
            what = (f"'towers' ({band:g} Hz: {TOWER_BAND_FACTOR:g} x the towers' highest "
                    "horizontal frequency)" if isinstance(reaction_band_hz, str) else f"{band!r} Hz")
            raise ValueError(f"reaction_band_hz = {what} needs {needed} modes per span, more "
                             f"than the line's {MAX_MODES}: give a band [Hz] up to which the "
                             "reactions matter, or None for the spans' own n_modes (towers that "
                             "hardly move, e.g. rigid ones, need no band)")
        lines = [p if p.n_modes >= needed else p.with_changes(n_modes=needed) for p in lines]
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
        # the towers predict the spans' forces from the PREDICTION connections
        # (docs/MODEL.md s.10.1), not from their own position
        for axis in AXES:
            values[f"line_stiffness_{axis}"] = 0.0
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
        line_out, tower_in = FORCES
        for axis in AXES:
            for end, tower_name in (("A", tower_a), ("B", tower_b)):
                connections.append(f"{line}.{line_out.format(end=end, axis=axis)} -> "
                                   f"{tower_name}.{tower_in.format(s=SIDE_OF_END[end], axis=axis)}")
        for end, tower_name in (("A", tower_a), ("B", tower_b)):
            for out, inp in TOWER_TO_LINE:
                connections.append(f"{tower_name}.{out} -> {line}.{inp.format(end=end)}")
        # the tower at A carries the span on its side 2, the tower at B on its side 1
        for end, far, tower_name, far_tower in (("A", "B", tower_a, tower_b),
                                                ("B", "A", tower_b, tower_a)):
            side = SIDE_OF_END[end]
            for source, out, inp in PREDICTION:
                src = line if source == "line" else far_tower
                connections.append(f"{src}.{out.format(end=end, far=far)} -> "
                                   f"{tower_name}.{inp.format(s=side)}")
    name = f"LineSection_{n}spans" if section else "LineWithTowers"
    return SystemDescription(name=name, components=components, parameters=parameters,
                             connections=connections, line_modes=line_modes, spans=n,
                             stop_time=float(stop_time), step=float(step)).validate()


def _pythonfmu_model(model: str | None) -> str | None:
    """The pythonfmu FMU a model is or is the native twin of (``GallopingLineNative`` ->
    ``GallopingLine``); None for None."""
    from galloping_build.registry import entry

    return None if model is None else (entry(model).twin_of or model)


__all__ = ["AXES", "COUPLING", "EXTRAPOLATED_SUPPORTS", "PREDICTION", "TOWER_BAND_FACTOR",
           "TOWER_TO_LINE", "SystemDescription", "line_values", "modes_for_reaction_band",
           "system_description", "towers_reaction_band"]
