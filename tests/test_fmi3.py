"""FMI 3.0: the native FMUs' FMI 3.0 forms (``python build_fmu.py --fmi3``, docs/fmi3.md)
against their FMI 2.0 twins, which other tests check against the physics.

Both forms are the same variable table, core (``native_core.c``) and model file behind
two front ends, so the FMI 3.0 FMU must give its twin's numbers to the last bit: on the
default run, with driven inputs, through a state rollback and a serialised state (whose
bytes are the twin's), and refuse what the twin refuses, with the twin's words.
"""
import ctypes
import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from galloping_build.registry import REGISTRY, variable_table

ROOT = Path(__file__).resolve().parent.parent
NAMES = ["GallopingLine", "Tower", "WindGust"]
FMI_ERROR, FMI_DISCARD = 3, 2


@pytest.fixture(scope="session")
def fmi3_fmus(fmu_dir):
    """The three native FMUs as FMI 3.0 FMUs, built from the working tree for this session."""
    from galloping_build import build_native_fmu

    return {name: build_native_fmu(name, fmu_dir, fmi_version=3) for name in NAMES}


@pytest.fixture(scope="session")
def fmi2_fmus(native_line_fmu, native_tower_fmu, native_wind_fmu):
    return {"GallopingLine": native_line_fmu, "Tower": native_tower_fmu,
            "WindGust": native_wind_fmu}


# -- the XML --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_finds_no_problem(fmi3_fmus, name):
    assert validate_fmu(str(fmi3_fmus[name])) == []


@pytest.mark.parametrize("name", NAMES)
def test_binary_is_an_fmi3_binary_for_the_platform_tuple(fmi3_fmus, name):
    identifier = REGISTRY[name + "Native"].name
    with zipfile.ZipFile(fmi3_fmus[name]) as z:
        names = z.namelist()
    assert f"binaries/x86_64-linux/{identifier}.so" in names
    assert not any(n.startswith("binaries/linux64") for n in names)


@pytest.mark.parametrize("name", NAMES)
def test_every_scalar_is_its_fmi2_twins_variable(fmi3_fmus, fmi2_fmus, name):
    """Same names, value references, causalities, variabilities, units, bounds, starts,
    descriptions, units' base exponents, default experiment and output dependencies."""
    md2 = read_model_description(str(fmi2_fmus[name]))
    md3 = read_model_description(str(fmi3_fmus[name]))
    kinds = {"Real": "Float64", "Integer": "Int32", "String": "String"}
    by_name3 = {v.name: v for v in md3.modelVariables}
    assert len(md3.modelVariables) > len(md2.modelVariables)
    for v2 in md2.modelVariables:
        v3 = by_name3[v2.name]
        assert v3.valueReference == v2.valueReference
        assert v3.type == kinds[v2.type], v2.name
        for attribute in ("causality", "variability", "unit", "description"):
            assert getattr(v3, attribute) == getattr(v2, attribute), (v2.name, attribute)
        for attribute in ("min", "max", "start"):
            a2, a3 = getattr(v2, attribute), getattr(v3, attribute)
            if v2.type == "String" or a2 is None:
                assert (a3 or None) == (a2 or None), (v2.name, attribute)
            else:   # FMI 2.0 via pythonfmu's 16 digits; FMI 3.0 the exact repr
                assert float(a3) == pytest.approx(float(a2), rel=1e-15, abs=0), (v2.name, attribute)
    def base(u):
        return {k: getattr(u.baseUnit, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")}

    units2 = {u.name: base(u) for u in md2.unitDefinitions}
    units3 = {u.name: base(u) for u in md3.unitDefinitions}
    assert {k: units3[k] for k in units2} == units2
    d2, d3 = md2.defaultExperiment, md3.defaultExperiment
    assert (d3.startTime, d3.stopTime, d3.stepSize) == (d2.startTime, d2.stopTime, d2.stepSize)
    deps2 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md2.outputs}
    deps3 = {u.variable.name: sorted(d.name for d in u.dependencies or []) for u in md3.outputs}
    assert {k: deps3[k] for k in deps2} == deps2
    assert md3.coSimulation.modelIdentifier == md2.coSimulation.modelIdentifier
    assert md3.guid != md2.guid   # its own instantiation token


@pytest.mark.parametrize("name", NAMES)
def test_time_arrays_and_display_units_are_what_fmi3_adds(fmi3_fmus, name):
    md3 = read_model_description(str(fmi3_fmus[name]))
    table = variable_table(name)
    by_name = {v.name: v for v in md3.modelVariables}
    time = by_name["time"]
    assert (time.causality, time.valueReference, time.unit) == ("independent", len(table), "s")
    angles = [v for v in md3.modelVariables if v.unit == "rad"]
    assert all(v.displayUnit == "deg" for v in angles)
    if angles:
        degree = next(u for u in md3.unitDefinitions if u.name == "rad").displayUnits[0]
        assert (degree.name, degree.factor) == ("deg", 180.0 / math.pi)
    assert bool(angles) == (name == "GallopingLine")
    arrays = [v for v in md3.modelVariables if v.dimensions]
    if name != "GallopingLine":
        assert arrays == []
        return
    assert [(a.name, a.valueReference, int(a.dimensions[0].start)) for a in arrays] == [
        ("q_v", len(table) + 1, 2), ("q_w", len(table) + 2, 2), ("q_theta", len(table) + 3, 2)]
    assert {a.unit for a in arrays[:2]} == {"m"} and arrays[2].unit == "rad"
    assert all(a.causality == "output" for a in arrays)
    with zipfile.ZipFile(fmi3_fmus[name]) as z:   # the documentation page lists them too
        page = z.read("documentation/index.html").decode()
    assert "FMI 3.0 co-simulation" in page and "FMI 2.0 co-simulation" not in page
    assert all(f"<code>{a.name}[2]</code>" in page for a in arrays)


# -- running ---------------------------------------------------------------------------------
def _same_numbers(r2, r3):
    assert len(r2) == len(r3)
    for field in r2.dtype.names:
        assert np.array_equal(r2[field], r3[field]), field


@pytest.mark.parametrize("name", NAMES)
def test_default_run_equals_the_fmi2_twin_to_the_last_bit(fmi3_fmus, fmi2_fmus, name):
    """The default experiment (600 s at 0.01 s; the wind also with turbulence and a gust)."""
    start_values = {"turbulence_intensity": 0.15, "gust_amplitude": 4.0} if name == "WindGust" else {}
    step = float(read_model_description(str(fmi3_fmus[name])).defaultExperiment.stepSize)
    r2 = simulate_fmu(str(fmi2_fmus[name]), start_values=start_values, output_interval=step)
    r3 = simulate_fmu(str(fmi3_fmus[name]), start_values=start_values, output_interval=step,
                      output=list(r2.dtype.names[1:]))
    assert r3["time"][-1] == 600.0 and len(r3) == 60001
    _same_numbers(r2, r3)
    assert np.ptp(r2[r2.dtype.names[1]]) > 0 or name == "Tower"   # something happens


def _line_inputs(t):
    signal = np.zeros(len(t), dtype=[("time", float), ("U", float), ("vA", float), ("wB", float),
                                     ("vA_dot", float), ("uA", float)])
    signal["time"] = t
    signal["U"] = 4.0 + 4.0 * t / t[-1]
    signal["vA"] = 0.05 * np.sin(2 * np.pi * 0.6 * t)
    signal["vA_dot"] = 0.05 * 2 * np.pi * 0.6 * np.cos(2 * np.pi * 0.6 * t)
    signal["wB"] = 0.03 * np.sin(2 * np.pi * 0.4 * t)
    signal["uA"] = 0.01 * np.sin(2 * np.pi * 0.2 * t)
    return signal


def _tower_inputs(t):
    signal = np.zeros(len(t), dtype=[("time", float), ("F1_y", float), ("F2_z", float),
                                     ("F1_x", float)])
    signal["time"] = t
    signal["F1_y"] = 2000.0 * np.sin(2 * np.pi * 1.7 * t)
    signal["F2_z"] = 1500.0 * np.sin(2 * np.pi * 0.9 * t)
    signal["F1_x"] = 500.0 * (t > 3.0)
    return signal


@pytest.mark.parametrize("name, inputs", [("GallopingLine", _line_inputs), ("Tower", _tower_inputs)])
def test_driven_inputs_give_the_fmi2_twins_numbers(fmi3_fmus, fmi2_fmus, name, inputs):
    signal = inputs(np.linspace(0.0, 30.0, 3001))
    r2 = simulate_fmu(str(fmi2_fmus[name]), stop_time=30.0, output_interval=0.01, input=signal)
    r3 = simulate_fmu(str(fmi3_fmus[name]), stop_time=30.0, output_interval=0.01, input=signal,
                      output=list(r2.dtype.names[1:]))
    _same_numbers(r2, r3)


_LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL"]


class _Messages(list):
    """The FMU's log messages, ``(status, text)``: FMI 3.0 through this logger; FMI 2.0
    through fmpy's own (printed, read back from ``capsys``). Not fmu_callbacks'
    logging_callbacks here: fmpy's variadic-logger proxy keeps one global Python logger,
    and a freed one breaks every later FMI 2.0 FMU's logging in this process."""

    def __init__(self, capsys=None):
        super().__init__()
        self.capsys = capsys

    def fmi3(self, env, status, category, message):
        self.append((int(status), message.decode()))

    def last(self):
        """The latest message (FMI 2.0: the printed lines read so far)."""
        if self.capsys is not None:
            for line in self.capsys.readouterr().out.splitlines():
                label, _, text = line.partition("] ")
                if label.lstrip("[") in _LABELS:
                    self.append((_LABELS.index(label.lstrip("[")), text))
        return self[-1]


def _open(path, fmi_version, messages, name="twin"):
    """An instantiated FMU2Slave (fmpy's callbacks: its messages reach ``messages.last()``
    through capsys) or FMU3Slave (logging into ``messages``); its value references by name."""
    md = read_model_description(str(path))
    folder = extract(str(path))
    cls = FMU3Slave if fmi_version == 3 else FMU2Slave
    fmu = cls(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName=name)
    if fmi_version == 3:
        fmu.instantiate(logMessage=messages.fmi3)
    else:
        assert messages.capsys is not None, "an FMI 2.0 FMU's messages need capsys"
        fmu.instantiate()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}


def _initialise(fmu, fmi_version, values=None, vrs=None):
    if fmi_version == 3:
        if values:
            fmu.setFloat64([vrs[k] for k in values], list(values.values()))
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        if values:
            fmu.setReal([vrs[k] for k in values], list(values.values()))
        fmu.enterInitializationMode()
    fmu.exitInitializationMode()


def _outputs(fmu, fmi_version, vrs):
    get = fmu.getFloat64 if fmi_version == 3 else fmu.getReal
    return get(vrs)


@pytest.mark.parametrize("name", NAMES)
def test_state_rollback_and_serialisation_repeat_the_twins_numbers_and_bytes(fmi3_fmus, fmi2_fmus, capsys,
                                                                            name):
    table = variable_table(name)
    out = [i for i, v in enumerate(table) if v.causality == "output"]
    values = {"U": 7.0, "q_v1_start": 0.2} if name == "GallopingLine" else (
        {"F1_y": 3000.0} if name == "Tower" else
        {"turbulence_intensity": 0.2, "gust_start": 2.0, "gust_amplitude": 3.0})
    runs, blobs = {}, {}
    for version, path in ((2, fmi2_fmus[name]), (3, fmi3_fmus[name])):
        messages = _Messages(capsys if version == 2 else None)
        fmu, vrs = _open(path, version, messages)
        _initialise(fmu, version, values, vrs)
        t, h = 0.0, 0.02
        for _ in range(150):
            fmu.doStep(t, h)
            t += h
        state = fmu.getFMUState() if version == 3 else fmu.getFMUstate()
        blob = fmu.serializeFMUState(state) if version == 3 else fmu.serializeFMUstate(state)
        after = []
        for _ in range(100):
            fmu.doStep(t + len(after) * h, h)
            after.append(_outputs(fmu, version, out))
        (fmu.setFMUState if version == 3 else fmu.setFMUstate)(state)
        again = []
        for _ in range(100):
            fmu.doStep(t + len(again) * h, h)
            again.append(_outputs(fmu, version, out))
        assert again == after
        restored = (fmu.deserializeFMUState(blob) if version == 3 else fmu.deSerializeFMUstate(blob))
        (fmu.setFMUState if version == 3 else fmu.setFMUstate)(restored)
        third = []
        for _ in range(100):
            fmu.doStep(t + len(third) * h, h)
            third.append(_outputs(fmu, version, out))
        assert third == after
        fmu.terminate()
        fmu.freeInstance()
        runs[version], blobs[version] = after, bytes(blob)
    assert runs[3] == runs[2]
    assert blobs[3] == blobs[2]   # one core, one layout
    assert np.ptp(np.array(runs[3])) > 0


def test_arrays_hold_the_scalars_and_cannot_be_set(fmi3_fmus):
    messages = _Messages()
    fmu, vrs = _open(fmi3_fmus["GallopingLine"], 3, messages)
    _initialise(fmu, 3, {"q_v1_start": 0.3, "q_w2_start": 0.05, "q_theta1_start": 0.01}, vrs)
    for k in range(40):
        fmu.doStep(0.05 * k, 0.05)
    scalars = fmu.getFloat64([vrs[n] for n in ("q_v1", "q_v2", "q_w1", "q_w2", "q_theta1", "q_theta2")])
    assert all(x != 0.0 for x in scalars)
    arrays = fmu.getFloat64([vrs["q_v"], vrs["q_w"], vrs["q_theta"]], nValues=6)
    assert arrays == scalars
    mixed = fmu.getFloat64([vrs["U"], vrs["q_w"], vrs["time"]], nValues=4)
    assert mixed == [5.0, scalars[2], scalars[3], 2.0]
    with pytest.raises(FMICallException) as err:
        fmu.getFloat64([vrs["q_v"]], nValues=1)
    assert err.value.status == FMI_ERROR
    assert messages[-1][1] == "fmi3GetFloat64: nValues = 1: the 1 value references hold 2 values"
    with pytest.raises(FMICallException):
        fmu.setFloat64([vrs["q_v"]], [0.0, 0.0])
    assert messages[-1][1] == "fmi3SetFloat64: q_v is an output: it cannot be set"
    with pytest.raises(FMICallException):
        fmu.setFloat64([vrs["time"]], [0.0])
    assert messages[-1][1] == "fmi3SetFloat64: time is the independent variable: it cannot be set"
    assert fmu.getFloat64([vrs["q_v"]], nValues=2) == scalars[:2]   # nothing changed
    fmu.terminate()
    fmu.freeInstance()


def _fmi2_to_3(text):
    return text.replace("fmi2", "fmi3").replace("FMUstate", "FMUState")


@pytest.mark.parametrize("name, parameter, value", [
    ("GallopingLine", "H", -1.0), ("GallopingLine", "n_quad", 1), ("Tower", "f_y", 0.0),
    ("WindGust", "gust_duration", 0.0)])
def test_a_bad_parameter_is_fmi3Error_with_the_twins_words(fmi3_fmus, fmi2_fmus, capsys, name,
                                                           parameter, value):
    words = {}
    for version, path in ((2, fmi2_fmus[name]), (3, fmi3_fmus[name])):
        messages = _Messages(capsys if version == 2 else None)
        fmu, vrs = _open(path, version, messages)
        integer = variable_table(name)[vrs[parameter]].kind == "Integer"
        if version == 3:
            (fmu.setInt32 if integer else fmu.setFloat64)([vrs[parameter]], [value])
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            (fmu.setInteger if integer else fmu.setReal)([vrs[parameter]], [value])
            fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as err:
            fmu.exitInitializationMode()
        assert err.value.status == FMI_ERROR
        words[version] = messages.last()
        assert parameter in words[version][1]
        fmu.reset()    # starts over with the defaults
        if version == 3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.terminate()
        fmu.freeInstance()
    assert words[3] == (FMI_ERROR, _fmi2_to_3(words[2][1]))


def test_a_refused_step_is_fmi3Discard_and_the_state_stays_at_the_last_good_point(fmi3_fmus, fmi2_fmus,
                                                                                 capsys):
    runs = {}
    for version in (2, 3):
        messages = _Messages(capsys if version == 2 else None)
        fmu, vrs = _open((fmi3_fmus if version == 3 else fmi2_fmus)["GallopingLine"], version, messages)
        _initialise(fmu, version, {"U": 6.0, "q_v1_start": 0.1}, vrs)
        set_ = fmu.setFloat64 if version == 3 else fmu.setReal
        t, h = 0.0, 0.05
        for _ in range(20):
            fmu.doStep(t, h)
            t += h
        set_([vrs["U"]], [-1.0])
        if version == 3:   # fmpy raises before it returns doStep's flags: call it directly
            flags = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
            status = fmu.dll.fmi3DoStep(fmu.component, ctypes.c_double(t), ctypes.c_double(h),
                                        ctypes.c_bool(True), *map(ctypes.byref, flags))
            assert status == FMI_DISCARD
            assert [f.value for f in flags] == [False, True, False, t]
        else:
            with pytest.raises(FMICallException) as err:
                fmu.doStep(t, h)
            assert err.value.status == FMI_DISCARD
        runs[version] = [messages.last()]
        set_([vrs["U"]], [6.0])   # the state is the last good point's: go on from it
        for _ in range(20):
            fmu.doStep(t, h)
            t += h
        runs[version].append(_outputs(fmu, version, [vrs["q_v1"], vrs["FA_y"], vrs["T_A"]]))
        fmu.terminate()
        fmu.freeInstance()
    assert runs[3][0] == (FMI_DISCARD, _fmi2_to_3(runs[2][0][1]))
    assert "U = -1.0" in runs[3][0][1]
    assert runs[3][1] == runs[2][1]


def test_calls_the_fmu_does_not_allow_are_errors_with_reasons(fmi3_fmus):
    messages = _Messages()
    fmu, vrs = _open(fmi3_fmus["GallopingLine"], 3, messages)
    n = len(vrs)
    cases = [
        (lambda: fmu.doStep(0.0, 0.01), "fmi3DoStep: not allowed in the state 'instantiated'"),
        (lambda: fmu.getFloat64([n + 5]), f"fmi3GetFloat64: value reference {n + 5}: this FMU has "
                                          f"{n} (0 .. {n - 1})"),
        (lambda: fmu.getInt32([vrs["U"]]), f"fmi3GetInt32: value reference {vrs['U']} (U) is a Float64"),
        (lambda: fmu.getBoolean([0]), "fmi3GetBoolean: value reference 0: this FMU has no Boolean variable"),
        (lambda: fmu.enterEventMode(), "fmi3EnterEventMode: this FMU has no event mode (hasEventMode is false)"),
        (lambda: fmu.setFloat64([vrs["q_v1"]], [1.0]), "fmi3SetFloat64: q_v1 is an output: it cannot be set"),
    ]
    for call, text in cases:
        with pytest.raises(FMICallException) as err:
            call()
        assert err.value.status == FMI_ERROR
        assert messages[-1] == (FMI_ERROR, text)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    with pytest.raises(FMICallException):
        fmu.setFloat64([vrs["H"]], [30000.0])
    assert messages[-1][1] == ("fmi3SetFloat64: H is a fixed parameter: it can be set only before "
                               "fmi3ExitInitializationMode (now: stepping)")
    with pytest.raises(FMICallException):
        fmu.doStep(1.0, 0.01)
    assert messages[-1][1].startswith("fmi3DoStep: currentCommunicationPoint = 1.0 s: must be the "
                                      "current time 0.0 s")
    fmu.terminate()
    fmu.freeInstance()


def test_another_fmus_token_and_model_exchange_are_refused(fmi3_fmus):
    path = fmi3_fmus["WindGust"]
    md = read_model_description(str(path))
    folder = extract(str(path))
    for token in ("{not-this-fmu}",):
        messages = _Messages()
        fmu = FMU3Slave(guid=token, unzipDirectory=folder,
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="x")
        with pytest.raises(Exception, match="Failed to instantiate"):
            fmu.instantiate(logMessage=messages.fmi3)
        assert messages == [(FMI_ERROR, "fmi3InstantiateCoSimulation: instantiation token "
                             f"{token} is not this FMU's ({md.guid}): another FMU's "
                             "modelDescription.xml?")]
        fmu.freeLibrary()


# -- terminals ---------------------------------------------------------------------------------
def _terminals(path):
    from xml.etree import ElementTree as ET

    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("terminalsAndIcons/terminalsAndIcons.xml"))
    return {t.get("name"): {m.get("memberName"): m.get("variableName")
                            for m in t.findall("TerminalMemberVariable")}
            for t in root.iter("Terminal")}


@pytest.mark.parametrize("name", ["GallopingLine", "Tower"])
def test_terminals_are_valid_and_name_variables_of_the_fmu(fmi3_fmus, name):
    import fmpy
    from lxml import etree

    schema = etree.XMLSchema(etree.parse(str(Path(fmpy.__file__).parent / "schema" / "fmi3"
                                             / "fmi3TerminalsAndIcons.xsd")))
    with zipfile.ZipFile(fmi3_fmus[name]) as z:
        document = etree.fromstring(z.read("terminalsAndIcons/terminalsAndIcons.xml"))
    assert schema.validate(document), schema.error_log
    names = {v.name for v in read_model_description(str(fmi3_fmus[name])).modelVariables}
    terminals = _terminals(fmi3_fmus[name])
    assert len(terminals) == 2
    for members in terminals.values():
        assert set(members.values()) <= names


def test_plugging_line_terminals_into_tower_terminals_makes_the_systems_connections(fmi3_fmus):
    """A line end's terminal and a tower side's terminal, matched member by member
    ("plug"), give exactly the line-tower connections of the coupled system
    (galloping_cosim.system.system_description), in each direction by causality."""
    from galloping_cosim.system import system_description

    line, tower = _terminals(fmi3_fmus["GallopingLine"]), _terminals(fmi3_fmus["Tower"])
    causality = {"line": {v.name: v.causality for v in read_model_description(
        str(fmi3_fmus["GallopingLine"])).modelVariables},
                 "tower": {v.name: v.causality for v in read_model_description(
                     str(fmi3_fmus["Tower"])).modelVariables}}
    plugged = set()
    for support, tower_name, side in (("support_A", "towerA", "span_side2"),
                                      ("support_B", "towerB", "span_side1")):
        assert set(line[support]) == set(tower[side])
        for member, line_var in line[support].items():
            tower_var = tower[side][member]
            if causality["line"][line_var] == "output":
                assert causality["tower"][tower_var] == "input"
                plugged.add(f"line.{line_var} -> {tower_name}.{tower_var}")
            else:
                assert causality["tower"][tower_var] == "output"
                plugged.add(f"{tower_name}.{tower_var} -> line.{line_var}")
    system = {c for c in system_description().connections
              if "line." in c and "tower" in c}
    assert plugged == system


@pytest.mark.slow
def test_build_command_line_builds_the_fmi3_fmus(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "build_fmu.py"), "--fmi3", "--fmu", "WindGust",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == f"built {tmp_path / 'WindGustNative_fmi3.fmu'}"
    assert read_model_description(str(tmp_path / "WindGustNative_fmi3.fmu")).fmiVersion == "3.0"


# -- SSP -----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def fmi3_package(fmu_dir, tmp_path_factory):
    """LineWithTowersNative_fmi3.ssp and LineWithTowersNative.ssp of the default system,
    their FMUs built into the session's folder."""
    from galloping_cosim.ssp import write_ssp

    out = tmp_path_factory.mktemp("ssp_fmi3")
    return (write_ssp(out, fmu_dir=fmu_dir, native=True),
            write_ssp(out, fmu_dir=fmu_dir, fmi_version=3))


@pytest.mark.slow
def test_the_fmi3_package_runs_in_ecos_with_the_fmi2_packages_numbers(fmi3_package):
    from galloping_cosim.ssp import run_ssp_ecos

    fmi2_package, fmi3_package_path = fmi3_package
    assert fmi3_package_path.name == "LineWithTowersNative_fmi3.ssp"
    assert "resources/GallopingLineNative_12modes_fmi3.fmu" in zipfile.ZipFile(fmi3_package_path).namelist()
    record = ("line.q_v1", "line.q_w1", "line.tau", "line.FA_y", "line.FB_z", "towerA.v",
              "towerB.u", "wind.U")
    r2 = run_ssp_ecos(fmi2_package, 5.0, 0.005, record=record)
    r3 = run_ssp_ecos(fmi3_package_path, 5.0, 0.005, record=record)
    _same_numbers(r2, r3)
    assert len(r3) == 1000 and np.ptp(r3["line.tau"]) > 10.0


@pytest.mark.slow
@pytest.mark.parametrize("runner, engine", [("run_ssp_libcosim", "libcosim"),
                                            ("run_ssp_fmpy", "fmpy's simulate_ssp")])
def test_engines_that_cannot_load_fmi3_refuse_the_package_by_name(fmi3_package, runner, engine):
    import galloping_cosim.ssp as ssp

    with pytest.raises(ValueError) as err:
        getattr(ssp, runner)(fmi3_package[1], 1.0, 0.01)
    text = str(err.value)
    assert text.startswith(f"LineWithTowersNative_fmi3.ssp: {engine}")
    assert "resources/TowerNative_fmi3.fmu" in text and "run_ssp_ecos" in text
