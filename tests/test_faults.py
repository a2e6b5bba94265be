"""Fault injection through fmpy's low-level API (``fmpy.fmi2.FMU2Slave``), for every FMU.

Each case drives one FMU the wrong way (call order, step sizes, times, parameters after
initialisation, FMU states of other FMUs or other sizes, broken serialised states) and
checks that the FMU answers with a status worse than OK and a logged message, never a
crash and never a silent acceptance; a state of another instance of the *same* FMU must
be accepted (FMI 2.0 allows it). A diverging line must end with fmi2Discard at the step
where it diverged, keep its last good outputs, and report the last successful time.

The FMUs run in child processes (this file is also the worker: ``python
tests/test_faults.py FMU OTHER CASE...``), because a fatal path can abort a process: a
crash, at any call or at exit, is a failed test. Cases that end in fmi2Fatal run alone
in their process (FMI 2.0: after fmi2Fatal no instance of the process may be used any
more); the others share one process per FMU, each case with its own instances. The
worker prints one ``RESULT {json}`` line per case, as soon as the case is done.

Statuses (fmi2Status): 0 OK, 1 Warning, 2 Discard, 3 Error, 4 Fatal. Messages are
``[status, category, text]`` as the FMU gave them to the logger callback (with
``loggingOn = fmi2True``; pythonfmu 0.7.0 calls the logger only then).
"""
from __future__ import annotations

import ctypes
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
LAST_SUCCESSFUL_TIME, TERMINATED = 2, 3   # fmi2StatusKind
STEP = 0.05
TIMEOUT_S = 300

#: Per FMU: start values set in initialisation mode (so that the outputs move), a Real
#: parameter and a new value for it (set after initialisation), a Real input and a value.
SETUP = {
    "GallopingLine": {"start": {"U": 6.0}, "parameter": ("H", 25000.0), "input": ("U", 7.0)},
    "Tower": {"start": {"F2_y": -2469.48}, "parameter": ("mass_x", 999.0),
              "input": ("F2_y", -3469.48)},
    "WindGust": {"start": {"turbulence_intensity": 0.1}, "parameter": ("U_mean", 12.0),
                 "input": None},
}


# ======================================================================================
# the worker (child process)
# ======================================================================================
_LOGS: dict = {}        # instance name -> [[status, category, text], ...]
_CALLBACKS = []         # the process's one fmi2CallbackFunctions (see _callbacks)


def _callbacks():
    """The fmi2CallbackFunctions of every instance of the process: its logger files
    [status, category, text] under the instance name. One for all, because fmpy's native
    proxy (which formats the printf-style message first, as importers do) keeps a single
    Python logger per process: a second addLoggerProxy would take the first's messages."""
    if not _CALLBACKS:
        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy

        def logger(env, instance_name, status, category, message):
            name = (instance_name or b"").decode("utf-8", "replace")
            _LOGS.setdefault(name, []).append(
                [int(status), (category or b"").decode("utf-8", "replace"),
                 (message or b"").decode("utf-8", "replace")])

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(callbacks))
        _CALLBACKS.append(callbacks)
    return _CALLBACKS[0]


class Probe:
    """One FMU instance through FMU2Slave, every call answering its fmi2Status."""

    def __init__(self, fmu_path, instance_name: str = "probe", logging_on: bool = True):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.md = read_model_description(str(fmu_path))
        self.name = self.md.coSimulation.modelIdentifier
        self.unzipdir = extract(str(fmu_path))
        instance_name = f"{instance_name}{len(_LOGS)}"   # unique: messages are filed by it
        self.instance_name = instance_name
        self.messages = _LOGS.setdefault(instance_name, [])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v.valueReference for v in self.md.modelVariables if v.causality == "output"]
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.unzipdir,
                             modelIdentifier=self.name, instanceName=instance_name)
        self.fatal = False
        self.terminated = False
        self.time = 0.0
        self.fmu.instantiate(callbacks=_callbacks(), loggingOn=logging_on)

    # -- raw calls ------------------------------------------------------------------------
    def call(self, function: str, *args) -> int:
        """Status of fmi2<function>(component, *args) (fmpy raises above warning)."""
        from fmpy.fmi1 import FMICallException

        try:
            status = int(getattr(self.fmu, function)(self.fmu.component, *args))
        except FMICallException as err:
            status = int(err.status)
        self.fatal = self.fatal or status == FATAL
        return status

    def mark(self) -> int:
        return len(self.messages)

    def since(self, mark: int) -> list:
        return self.messages[mark:]

    def initialise(self, start=None) -> list:
        statuses = [self.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0),
                    self.call("fmi2EnterInitializationMode")]
        for name, value in (start or {}).items():
            statuses.append(self.set_real(name, value))
        statuses.append(self.call("fmi2ExitInitializationMode"))
        return statuses

    def step(self, t: float, h: float) -> int:
        return self.call("fmi2DoStep", float(t), float(h), 1)

    def run(self, n: int, h: float = STEP, inputs=None) -> list:
        """n good steps from self.time; the statuses."""
        statuses = []
        for _ in range(n):
            for name, value in (inputs or {}).items():
                self.set_real(name, value)
            statuses.append(self.step(self.time, h))
            self.time += h
        return statuses

    def set_real(self, name: str, value: float) -> int:
        vr = (ctypes.c_uint * 1)(self.vr[name])
        return self.call("fmi2SetReal", vr, 1, (ctypes.c_double * 1)(float(value)))

    def set_string(self, name: str, value: str) -> int:
        vr = (ctypes.c_uint * 1)(self.vr[name])
        return self.call("fmi2SetString", vr, 1, (ctypes.c_char_p * 1)(value.encode("utf-8")))

    def get_real(self, refs=None) -> list:
        """Values (as float.hex, bit-exact in JSON) of refs (default: every output)."""
        refs = self.outputs if refs is None else refs
        array = (ctypes.c_uint * len(refs))(*refs)
        values = (ctypes.c_double * len(refs))()
        status = self.call("fmi2GetReal", array, len(refs), values)
        if status > WARNING:
            raise RuntimeError(f"fmi2GetReal returned {status}")
        return [float(v).hex() for v in values]

    def value(self, name: str) -> float:
        return float.fromhex(self.get_real([self.vr[name]])[0])

    def get_state(self):
        from fmpy.fmi2 import fmi2FMUstate

        state = fmi2FMUstate()
        return self.call("fmi2GetFMUstate", ctypes.byref(state)), state

    def set_state(self, state) -> int:
        return self.call("fmi2SetFMUstate", state)

    def serialize(self, state) -> tuple[int, bytes]:
        size = ctypes.c_size_t()
        status = self.call("fmi2SerializedFMUstateSize", state, ctypes.byref(size))
        if status > WARNING:
            return status, b""
        buffer = ctypes.create_string_buffer(size.value)
        status = max(status, self.call("fmi2SerializeFMUstate", state, buffer, size))
        return status, buffer.raw

    def deserialize(self, blob: bytes):
        from fmpy.fmi2 import fmi2FMUstate

        state = fmi2FMUstate()
        buffer = ctypes.create_string_buffer(blob, size=len(blob))
        return self.call("fmi2DeSerializeFMUstate", buffer, len(blob), ctypes.byref(state)), state

    def real_status(self, kind: int = LAST_SUCCESSFUL_TIME) -> tuple[int, str]:
        """fmi2GetRealStatus through ctypes on the FMU's own library: (status, value.hex)."""
        function = self.fmu.dll["fmi2GetRealStatus"]   # a fresh function object
        function.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
        function.restype = ctypes.c_int
        value = ctypes.c_double(-12345.0)
        status = function(self.fmu.component, kind, ctypes.byref(value))
        return int(status), float(value.value).hex()

    def boolean_status(self, kind: int = TERMINATED) -> tuple[int, int]:
        function = self.fmu.dll["fmi2GetBooleanStatus"]
        function.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.POINTER(ctypes.c_int)]
        function.restype = ctypes.c_int
        value = ctypes.c_int(-1)
        status = function(self.fmu.component, kind, ctypes.byref(value))
        return int(status), int(value.value)

    def terminate(self) -> int:
        self.terminated = True
        return self.call("fmi2Terminate")

    def close(self) -> None:
        """Terminate (unless fatal or terminated), free the instance, remove the folder.
        After fmi2Fatal the instance is still freed, as fmpy's simulate_fmu does."""
        if not (self.fatal or self.terminated):
            self.call("fmi2Terminate")
        self.fmu.fmi2FreeInstance(self.fmu.component)
        self.fmu.freeLibrary()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def _started(fmu, name="probe", steps=2, logging_on=True) -> Probe:
    """An initialised instance with the FMU's start values after ``steps`` good steps."""
    probe = Probe(fmu, name, logging_on)
    statuses = probe.initialise(SETUP[probe.name]["start"]) + probe.run(steps)
    if any(s != OK for s in statuses):
        raise RuntimeError(f"{probe.name}: set-up failed with statuses {statuses}: {probe.messages}")
    return probe


# -- the cases: each returns a JSON-able dict ----------------------------------------------
def case_step_before_setup(fmu, other):
    p = Probe(fmu)
    m = p.mark()
    status = p.step(0.0, STEP)
    result = {"status": status, "messages": p.since(m)}
    result["then_initialised"] = p.initialise(SETUP[p.name]["start"]) + p.run(1)
    p.close()
    return result


def case_step_in_initialization_mode(fmu, other):
    p = Probe(fmu)
    p.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
    p.call("fmi2EnterInitializationMode")
    m = p.mark()
    status = p.step(0.0, STEP)
    result = {"status": status, "messages": p.since(m)}
    result["then_initialised"] = [p.call("fmi2ExitInitializationMode")] + p.run(1)
    p.close()
    return result


def _bad_step(fmu, h):
    p = _started(fmu)
    before = p.get_real()
    m = p.mark()
    status = p.step(p.time, h)
    result = {"status": status, "messages": p.since(m), "outputs_kept": p.get_real() == before,
              "last_successful_time": p.real_status(), "time": p.time.hex(),
              "terminated": p.boolean_status()}
    result["then"] = p.run(1)   # the same communication point, a good step
    p.close()
    return result


def case_zero_step(fmu, other):
    return _bad_step(fmu, 0.0)


def case_negative_step(fmu, other):
    return _bad_step(fmu, -STEP)


def case_nan_step(fmu, other):
    return _bad_step(fmu, float("nan"))


def case_step_not_at_current_time(fmu, other):
    p = _started(fmu)
    before = p.get_real()
    result = {"time": p.time.hex()}
    for label, t in (("ahead", p.time + 1.0), ("behind", p.time - STEP)):
        m = p.mark()
        result[label] = {"status": p.step(t, STEP), "messages": p.since(m),
                         "outputs_kept": p.get_real() == before,
                         "last_successful_time": p.real_status(), "terminated": p.boolean_status()}
    result["then"] = p.run(1)
    result["last_successful_time_after_good_step"] = p.real_status()
    result["time_after_good_step"] = p.time.hex()
    p.close()
    return result


def case_parameter_after_initialisation(fmu, other):
    p, control = _started(fmu, "probe"), _started(fmu, "control")
    name, new = SETUP[p.name]["parameter"]
    old = p.value(name)
    m = p.mark()
    status = p.set_real(name, new)
    result = {"parameter": name, "status": status, "messages": p.since(m),
              "value_kept": p.value(name) == old, "old": old.hex(), "new": new}
    p.run(3), control.run(3)
    result["run_unchanged"] = p.get_real() == control.get_real()
    p.close(), control.close()
    return result


def case_state_of_another_instance(fmu, other):
    donor, receiver = _started(fmu, "donor", steps=4), _started(fmu, "receiver", steps=1)
    inputs = dict([SETUP[donor.name]["input"]]) if SETUP[donor.name]["input"] else {}
    status, state = donor.get_state()
    m = receiver.mark()
    result = {"get": status, "set": receiver.set_state(state)}
    result["outputs_equal"] = receiver.get_real() == donor.get_real()
    receiver.time = donor.time
    t0 = donor.time
    donor.run(3, inputs=inputs), receiver.run(3, inputs=inputs)
    after_three = donor.get_real()
    result["run_equal"] = receiver.get_real() == after_three
    # the same through the serialised form
    result["serialize"], blob = donor.serialize(state)
    result["deserialize"], restored = receiver.deserialize(blob)
    result["set_deserialized"] = receiver.set_state(restored)
    receiver.time = t0
    receiver.run(3, inputs=inputs)
    result["run_equal_from_bytes"] = receiver.get_real() == after_three
    result["messages"] = [msg for msg in receiver.since(m) if msg[0] > OK]
    donor.call("fmi2FreeFMUstate", ctypes.byref(state))
    receiver.call("fmi2FreeFMUstate", ctypes.byref(restored))
    donor.close(), receiver.close()
    return result


def case_step_after_terminate(fmu, other):
    p = _started(fmu)
    result = {"terminate": p.terminate()}
    m = p.mark()
    result["status"] = p.step(p.time, STEP)
    result["messages"] = p.since(m)
    p.close()
    return result


def case_exit_initialization_twice(fmu, other):
    p, control = _started(fmu, "probe", steps=3), _started(fmu, "control", steps=3)
    m = p.mark()
    result = {"status": p.call("fmi2ExitInitializationMode")}
    result["messages"] = p.since(m)
    if result["status"] < FATAL:   # after fmi2Fatal nothing more may be called
        result["outputs_kept"] = p.get_real() == control.get_real()
        p.run(2), control.run(2)
        result["run_unchanged"] = p.get_real() == control.get_real()
    p.close(), control.close()
    return result


def case_setup_after_initialisation(fmu, other):
    p = _started(fmu)
    m = p.mark()
    result = {"status": p.call("fmi2SetupExperiment", 0, 0.0, 100.0, 0, 0.0)}
    result["messages"] = p.since(m)
    if result["status"] < FATAL:
        m = p.mark()
        result["next_step"] = p.step(p.time, STEP)   # at the FMU's real time
        result["next_step_messages"] = p.since(m)
    p.close()
    return result


def case_discard_without_logging(fmu, other):
    p = _started(fmu, logging_on=False)
    m = p.mark()
    result = {"status": p.step(p.time, 0.0), "messages": p.since(m)}
    p.close()
    return result


# -- cases that end in fmi2Fatal (each alone in a process) ---------------------------------
def _references(instance_name: str):
    """Reference counts of the Python objects that pythonfmu's C++ holds for an instance
    (the slave, its class, its log queue), or None when the slave no longer exists.

    pythonfmu 0.7.0 releases them on every Python exception (``cleanPyObject``) and again
    in fmi2FreeInstance; the project's fatal-path work-around gives one reference back to
    each, so a fatal call must leave the counts as they were. An unbalanced count is a
    use after free at fmi2FreeInstance: it crashes the host or corrupts its memory,
    depending on what the allocator did in between (which is why a crash alone is not a
    deterministic test)."""
    import gc

    from pythonfmu import Fmi2Slave   # the module the FMUs' slaves derive from (one interpreter)

    for obj in gc.get_objects():
        if isinstance(obj, Fmi2Slave) and obj.instance_name == instance_name:
            cls = getattr(obj, "entry_class", type(obj))
            # minus the references of this frame, the loop and getrefcount's argument
            return [sys.getrefcount(obj) - 3, sys.getrefcount(cls) - 1,
                    sys.getrefcount(obj.log_queue) - 1]
    return None


def _fatal_call(p, result, key, function):
    """Call function() (it returns a status, or (status, state)); record the status in
    result[key], the messages, and, on fmi2Fatal, the slave's reference counts before and
    after. Returns the state (or None)."""
    m = p.mark()
    before = _references(p.instance_name)
    answer = function()
    status, state = answer if isinstance(answer, tuple) else (answer, None)
    result[key] = status
    result["messages"] = result.get("messages", []) + p.since(m)
    if status == FATAL:
        result["references"] = [before, _references(p.instance_name)]
    return state


def _deserialize_and_set(p, blob, result):
    """fmi2DeSerializeFMUstate(blob) and, if that was accepted, fmi2SetFMUstate of it."""
    state = _fatal_call(p, result, "deserialize", lambda: p.deserialize(blob))
    if result["deserialize"] <= WARNING:
        _fatal_call(p, result, "set", lambda: p.set_state(state))
    _emit(result, partial=True)   # what the FMU said, before the calls that may crash
    return result


def case_state_of_another_fmu(fmu, other):
    p, o = _started(fmu), _started(other, "other")
    status, state = o.get_state()
    result = {"other": o.name, "get": status}
    _fatal_call(p, result, "set", lambda: p.set_state(state))
    o.call("fmi2FreeFMUstate", ctypes.byref(state))
    o.close()
    p.close()
    return result


def case_serialized_state_of_another_fmu(fmu, other):
    p, o = _started(fmu), _started(other, "other")
    _, state = o.get_state()
    status, blob = o.serialize(state)
    o.call("fmi2FreeFMUstate", ctypes.byref(state))
    o.close()
    result = _deserialize_and_set(p, blob, {"other": o.name, "serialize": status})
    p.close()
    return result


def case_state_of_another_size(fmu, other):
    p = _started(fmu)
    _, state = p.get_state()
    _, blob = p.serialize(state)
    data = json.loads(blob)
    data["n_values"] += 1
    data["values"].append(0.0)
    result = _deserialize_and_set(p, json.dumps(data).encode(), {"n_values": data["n_values"]})
    p.close()
    return result


def _broken_state(fmu, cut):
    p = _started(fmu)
    _, state = p.get_state()
    _, blob = p.serialize(state)
    broken = cut(blob)
    result = _deserialize_and_set(p, broken, {"size": len(blob), "broken_size": len(broken)})
    p.close()
    return result


def case_truncated_state(fmu, other):
    return _broken_state(fmu, lambda blob: blob[: len(blob) // 2])


def case_garbage_state(fmu, other):
    return _broken_state(fmu, lambda blob: b"\x00\xff this is not an FMU state \x13\x37")


PERCENT_VALUE = "wind_100%_%s_%d_%n.csv"


def case_percent_after_initialisation(fmu, other):
    """WindGust: a String parameter with '%' set after initialisation (the warning quotes it)."""
    p = _started(fmu)
    m = p.mark()
    result = {"status": p.call("fmi2SetString", (ctypes.c_uint * 1)(p.vr["series_file"]), 1,
                               (ctypes.c_char_p * 1)(PERCENT_VALUE.encode()))}
    result["messages"] = p.since(m)
    p.close()
    return result


def case_percent_invalid_parameter(fmu, other):
    """WindGust: an invalid series_file with '%' (the error message quotes it)."""
    p = Probe(fmu)
    p.call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
    p.call("fmi2EnterInitializationMode")
    p.set_string("series_file", "/nonexistent/" + PERCENT_VALUE)
    result = {}
    _fatal_call(p, result, "status", lambda: p.call("fmi2ExitInitializationMode"))
    _emit(result, partial=True)
    p.close()
    return result


# -- the diverging line ----------------------------------------------------------------------
DIVERGING = {"r_y1": -1.0e4, "r_y3": 0.0, "U": 30.0}
DIVERGING_STEP = 0.001


def case_diverging(fmu, other):
    p = Probe(fmu)
    statuses = p.initialise(DIVERGING)
    last_good, k, status = p.get_real(), 0, OK
    for k in range(100000):
        m = p.mark()
        status = p.step(k * DIVERGING_STEP, DIVERGING_STEP)
        if status != OK:
            break
        last_good = p.get_real()
    result = {"init": statuses, "status": status, "failed_step": k,
              "failed_step_start": (k * DIVERGING_STEP).hex(), "messages": p.since(m)}
    if status == DISCARD:
        result["outputs"] = p.get_real()
        result["outputs_are_last_good"] = result["outputs"] == last_good
        result["names"] = [v.name for v in p.md.modelVariables if v.causality == "output"]
        result["last_successful_time"] = p.real_status(LAST_SUCCESSFUL_TIME)
        result["terminated"] = p.boolean_status(TERMINATED)
        status_kind = ctypes.c_int(-1)
        m = p.mark()
        result["get_status"] = p.call("fmi2GetStatus", 0, ctypes.byref(status_kind))
        result["get_status_messages"] = p.since(m)
        m = p.mark()
        result["retry"] = p.step(k * DIVERGING_STEP, DIVERGING_STEP)
        result["retry_messages"] = p.since(m)
        result["outputs_after_retry"] = p.get_real()
    p.close()
    return result


CASES = {name[len("case_"):]: f for name, f in globals().items() if name.startswith("case_")}


def _emit(result: dict, partial: bool = False) -> None:
    print(("PARTIAL " if partial else "RESULT ") + json.dumps(result), flush=True)


def worker(fmu: str, other: str, cases: list[str]) -> None:
    for case in cases:
        _emit({"case": case, **CASES[case](fmu, other)})
    print("DONE", flush=True)


# ======================================================================================
# the tests (parent process)
# ======================================================================================
if __name__ != "__main__":
    import pytest

    GROUPED = ["step_before_setup", "step_in_initialization_mode", "zero_step", "negative_step",
               "nan_step", "step_not_at_current_time", "parameter_after_initialisation",
               "state_of_another_instance", "step_after_terminate", "exit_initialization_twice",
               "setup_after_initialisation", "discard_without_logging"]
    #: the FMU whose state each FMU is given (another FMU, never the same)
    OTHER = {"GallopingLine": "tower_fmu", "Tower": "wind_fmu", "WindGust": "line_fmu"}
    _RUNS: dict = {}

    def _run_worker(fmu, other, cases) -> dict:
        """Run the worker once per (fmu, other, cases); {case: result} plus '_process'."""
        key = (str(fmu), str(other), tuple(cases))
        if key not in _RUNS:
            out = subprocess.run([sys.executable, __file__, str(fmu), str(other), *cases],
                                 capture_output=True, text=True, timeout=TIMEOUT_S,
                                 cwd=Path(__file__).resolve().parent.parent)
            results = {"_process": {"returncode": out.returncode, "stderr": out.stderr[-3000:],
                                    "done": "DONE" in out.stdout.splitlines()}}
            for line in out.stdout.splitlines():
                if line.startswith("RESULT "):
                    item = json.loads(line[len("RESULT "):])
                    results[item["case"]] = item
                elif line.startswith("PARTIAL "):
                    results.setdefault("_partial", []).append(json.loads(line[len("PARTIAL "):]))
            _RUNS[key] = results
        return _RUNS[key]

    def _grouped(fmu, case) -> dict:
        results = _run_worker(fmu, fmu, GROUPED)
        process = results["_process"]
        assert case in results, f"the worker died before finishing {case!r}: {process}"
        return results[case]

    def _alone(fmu, other, case) -> dict:
        """A case run alone; the process must finish the case, free everything and exit 0."""
        results = _run_worker(fmu, other, [case])
        process = results["_process"]
        said = results.get("_partial") or results.get(case)
        assert process["returncode"] == 0 and process["done"], (
            f"{Path(fmu).stem}: {case}: the process crashed (return code {process['returncode']}; "
            f"-11 = SIGSEGV, -6 = SIGABRT); what the FMU had said before: {said}; "
            f"stderr: {process['stderr'][-1500:]}")
        return results[case]

    def _assert_references_balanced(result):
        """After fmi2Fatal the slave's reference counts are as before (see _references)."""
        if "references" in result:
            before, after = result["references"]
            assert after == before, (
                f"the fatal call left the slave's reference counts at {after} (before: {before}; "
                f"None: the slave was already freed): fmi2FreeInstance then releases freed memory")

    def _texts(messages, min_status=WARNING) -> str:
        return " | ".join(text for status, _, text in messages if status >= min_status)

    def _assert_refused(result, status, *phrases, min_status=DISCARD):
        assert result[status] >= min_status, f"{status} = {result[status]} (accepted): {result}"
        text = _texts(result["messages"])
        for phrase in phrases:
            assert phrase in text, f"{phrase!r} not in the logged messages: {result['messages']}"

    ALONE = ["state_of_another_fmu", "serialized_state_of_another_fmu", "state_of_another_size",
             "truncated_state", "garbage_state"]

    @pytest.fixture(scope="session")
    def line_fmu_3_modes(tmp_path_factory):
        from galloping_build import build_fmu

        return build_fmu("GallopingLine", tmp_path_factory.mktemp("modes3"), modes=3)

    @pytest.fixture(scope="module")
    def all_runs(line_fmu, tower_fmu, wind_fmu, line_fmu_3_modes):
        """Start every worker process of this module at once, three at a time (they wait
        mostly on start-up; on 2 cores this about halves the module's time)."""
        import concurrent.futures

        fmus = {"line_fmu": line_fmu, "tower_fmu": tower_fmu, "wind_fmu": wind_fmu}
        runs = [(f, f, GROUPED) for f in fmus.values()]
        runs += [(f, fmus[OTHER[Path(f).stem]] if case.endswith("another_fmu") else f, [case])
                 for f in fmus.values() for case in ALONE]
        runs += [(line_fmu, line_fmu_3_modes, ["state_of_another_fmu"]),
                 (line_fmu, line_fmu, ["diverging"])]
        runs += [(wind_fmu, wind_fmu, [case]) for case in ("percent_after_initialisation",
                                                            "percent_invalid_parameter")]
        with concurrent.futures.ThreadPoolExecutor(3) as pool:
            list(pool.map(lambda run: _run_worker(*run), runs))

    @pytest.fixture
    def fmu(every_fmu, all_runs):
        return every_fmu

    def _other(request, fmu):
        return request.getfixturevalue(OTHER[Path(fmu).stem])

    def test_the_process_of_the_recoverable_cases_exits_cleanly(fmu):
        """All the cases without fmi2Fatal, one after the other in one process: it finishes
        them and exits with return code 0 (a crash at exit is a failure too)."""
        process = _run_worker(fmu, fmu, GROUPED)["_process"]
        assert process["returncode"] == 0 and process["done"], process

    # -- call order ---------------------------------------------------------------------------
    def test_step_before_setup_and_initialisation_is_discarded(fmu):
        r = _grouped(fmu, "step_before_setup")
        _assert_refused(r, "status", "doStep before exitInitializationMode")
        assert r["status"] == DISCARD
        assert r["then_initialised"] == [OK] * len(r["then_initialised"])

    def test_step_in_initialization_mode_is_discarded(fmu):
        r = _grouped(fmu, "step_in_initialization_mode")
        _assert_refused(r, "status", "doStep before exitInitializationMode")
        assert r["status"] == DISCARD
        assert r["then_initialised"] == [OK, OK]

    def test_step_after_terminate_is_refused(fmu):
        """FMI 2.0: fmi2DoStep is not allowed in state Terminated (only fmi2FreeInstance,
        fmi2Reset). The FMU must refuse it with a message, not step on silently."""
        r = _grouped(fmu, "step_after_terminate")
        assert r["terminate"] == OK
        _assert_refused(r, "status", "terminat")

    def test_second_exit_initialization_mode_is_refused_or_harmless(fmu):
        """fmi2ExitInitializationMode is allowed once, in initialisation mode. A second
        call after steps must be refused with a message, or at least be logged and leave
        the state alone; it must never silently restart the model."""
        r = _grouped(fmu, "exit_initialization_twice")
        assert r["status"] > OK or _texts(r["messages"]), f"accepted silently: {r}"
        if r["status"] < FATAL:
            assert r["outputs_kept"] and r["run_unchanged"], f"the call changed the state: {r}"

    def test_setup_experiment_after_initialisation_is_refused_or_harmless(fmu):
        """fmi2SetupExperiment is allowed only before initialisation. After it, it must be
        refused with a message (or ignored with a warning): the FMU's time must not jump."""
        r = _grouped(fmu, "setup_after_initialisation")
        assert r["status"] > OK or _texts(r["messages"]), f"accepted silently: {r}"
        if r["status"] < FATAL:
            assert r["next_step"] == OK, (f"the FMU's time moved to the new start time: the "
                                          f"next step at its real time was refused: {r}")

    # -- steps ----------------------------------------------------------------------------------
    @pytest.mark.parametrize("case,shown", [("zero_step", "0.0"), ("negative_step", "-0.05"),
                                            ("nan_step", "nan")])
    def test_non_positive_step_is_discarded_and_the_state_kept(fmu, case, shown):
        r = _grouped(fmu, case)
        _assert_refused(r, "status", f"communication step size = {shown}", "must be in (0, 1e+09] s")
        assert r["status"] == DISCARD
        assert r["outputs_kept"]
        assert r["then"] == [OK]   # the same communication point, a good step
        # the FMU stayed at its current time: that is the last successful time
        assert r["last_successful_time"] == [OK, r["time"]]

    def test_step_not_at_the_current_time_is_discarded_and_the_state_kept(fmu):
        r = _grouped(fmu, "step_not_at_current_time")
        for label in ("ahead", "behind"):
            _assert_refused(r[label], "status", "must be the current time")
            assert r[label]["status"] == DISCARD
            assert r[label]["outputs_kept"]
        assert r["then"] == [OK]
        assert r["last_successful_time_after_good_step"] == [OK, r["time_after_good_step"]]

    @pytest.mark.xfail(strict=True, reason=(
        "pythonfmu 0.7.0's fmi2DoStep (C++) sets lastSuccessfulTime = currentCommunicationPoint "
        "on every fmi2Discard, whatever the Python do_step does; for a step that does not start "
        "at the FMU's time it then reports the requested start (e.g. 1.1 s) instead of the "
        "FMU's time (0.1 s). Not fixable in Python (needs pythonfmu's export library)"))
    def test_last_successful_time_after_a_step_at_the_wrong_time_is_the_fmus_time(fmu):
        r = _grouped(fmu, "step_not_at_current_time")
        for label in ("ahead", "behind"):
            assert r[label]["last_successful_time"] == [OK, r["time"]]

    @pytest.mark.xfail(strict=True, reason=(
        "pythonfmu 0.7.0's fmi2DoStep (C++) sets its 'terminated' flag on every fmi2Discard and "
        "never clears it: fmi2GetBooleanStatus(fmi2Terminated) says fmi2True after a recoverable "
        "discard (a zero step: the FMU steps on right after) and forever after. Not fixable in "
        "Python"))
    def test_a_recoverable_discard_does_not_ask_to_terminate(fmu):
        r = _grouped(fmu, "zero_step")
        assert r["terminated"] == [OK, 0]

    def test_discard_status_does_not_depend_on_logging(fmu):
        """With loggingOn = fmi2False the status is the same (pythonfmu 0.7.0 itself then
        calls no logger; the message arrives all the same, see tests/test_refusals.py)."""
        r = _grouped(fmu, "discard_without_logging")
        assert r["status"] == DISCARD

    # -- parameters ---------------------------------------------------------------------------
    def test_parameter_after_initialisation_is_ignored_with_a_warning(fmu):
        r = _grouped(fmu, "parameter_after_initialisation")
        warnings = [m for m in r["messages"] if m[0] == WARNING]
        assert warnings, f"no warning logged: {r}"
        assert f"parameter {r['parameter']} cannot change after initialisation" in warnings[0][2]
        assert "ignored" in warnings[0][2]
        assert r["value_kept"] and r["run_unchanged"]
        # pythonfmu 0.7.0 returns fmi2OK from fmi2SetReal unless Python raises (then
        # fmi2Fatal): the warning is in the log only (next test)
        assert r["status"] in (OK, WARNING)

    @pytest.mark.xfail(strict=True, reason=(
        "pythonfmu 0.7.0's fmi2SetReal returns fmi2OK whenever the Python set_real returns and "
        "fmi2Fatal when it raises: it cannot return fmi2Warning (the warning is only logged). "
        "Not fixable in Python"))
    def test_parameter_after_initialisation_returns_warning(fmu):
        assert _grouped(fmu, "parameter_after_initialisation")["status"] == WARNING

    # -- FMU states -----------------------------------------------------------------------------
    def test_state_of_another_instance_of_the_same_fmu_is_accepted(fmu):
        """FMI 2.0 lets a state move between instances of the same FMU: the core accepts a
        state of its own FMU and size, and the receiver continues bit-identically."""
        r = _grouped(fmu, "state_of_another_instance")
        assert [r["get"], r["set"], r["serialize"], r["deserialize"], r["set_deserialized"]] == [OK] * 5
        assert r["outputs_equal"] and r["run_equal"] and r["run_equal_from_bytes"]
        assert r["messages"] == []

    def test_state_of_another_fmu_is_refused(fmu, request):
        r = _alone(fmu, _other(request, fmu), "state_of_another_fmu")
        _assert_refused(r, "set", f"FMU state of {r['other']!r} given to {Path(fmu).stem}",
                        "refused")
        _assert_references_balanced(r)

    def test_serialized_state_of_another_fmu_is_refused(fmu, request):
        r = _alone(fmu, _other(request, fmu), "serialized_state_of_another_fmu")
        assert r["serialize"] == OK
        assert r["deserialize"] > OK or r["set"] > OK
        _assert_refused(r, "set" if r["deserialize"] == OK else "deserialize", r["other"], "refused")
        _assert_references_balanced(r)

    def test_state_of_another_size_is_refused(fmu):
        r = _alone(fmu, fmu, "state_of_another_size")
        assert r["deserialize"] == OK   # valid JSON; the core checks it when it is set
        _assert_refused(r, "set", f"FMU state with {r['n_values']} values", "refused")
        _assert_references_balanced(r)

    def test_state_of_a_line_with_another_number_of_modes_is_refused(line_fmu, line_fmu_3_modes,
                                                                     all_runs):
        r = _alone(line_fmu, line_fmu_3_modes, "state_of_another_fmu")
        _assert_refused(r, "set", "FMU state with", "given to GallopingLine with", "refused")
        _assert_references_balanced(r)

    @pytest.mark.parametrize("case", ["truncated_state", "garbage_state"])
    def test_broken_serialized_state_is_refused_without_a_crash(fmu, case):
        """A truncated or garbage byte string given to fmi2DeSerializeFMUstate: a status
        worse than OK (at deserialisation or when it is set), a message, and the process
        frees the instance and exits cleanly."""
        r = _alone(fmu, fmu, case)
        refused = r["deserialize"] > OK or r.get("set", OK) > OK
        assert refused, f"a broken state was accepted: {r}"
        assert _texts(r["messages"]), f"refused without a message: {r}"
        _assert_references_balanced(r)

    # -- messages with '%' ----------------------------------------------------------------------
    @pytest.mark.parametrize("case", ["percent_after_initialisation", "percent_invalid_parameter"])
    def test_messages_quoting_a_value_with_percent_signs_arrive_intact(wind_fmu, all_runs, case):
        """The FMI 2.0 logger takes a printf format (importers format it: fmpy's proxy,
        any C host): a '%' in a quoted value must reach the log as written, and must not
        crash the importer."""
        r = _alone(wind_fmu, wind_fmu, case)
        assert PERCENT_VALUE in _texts(r["messages"]), r["messages"]
        _assert_references_balanced(r)

    # -- a diverging line ---------------------------------------------------------------------
    def test_diverging_line_ends_with_discard_at_the_diverging_step(line_fmu, all_runs):
        from dataclasses import replace

        import numpy as np
        from galloping import GallopingModel, LineParameters, ModelDivergedError
        from galloping.model import coordinate_names

        r = _alone(line_fmu, line_fmu, "diverging")
        assert r["init"] == [OK] * len(r["init"])
        assert r["status"] == DISCARD, r
        text = _texts(r["messages"])
        assert "rejected" in text, text
        assert "left the model's range" in text or "no longer finite" in text, text
        assert "q_v" in text and "last good point" in text, text
        # what diverged, by name and value: e.g. "q_theta1 = 2858.53 rad (limit |q_theta1| <= ...)"
        assert re.search(r"after [0-9.e-]+ s of the step: q_(v|w|theta)[0-9]+ = [-0-9.e+]+ (m|rad) "
                         r"\(limit \|q_", text), text
        # the step where the physics package diverges with the same parameters and step
        base = LineParameters()
        model = GallopingModel(replace(base, aero=replace(base.aero, r_y1=DIVERGING["r_y1"],
                                                             r_y3=DIVERGING["r_y3"])))
        state = model.initial_state({f"q_{d}{k}": 0.01 for d in "vw" for k in (1, 2)})
        inputs = model.inputs(U=DIVERGING["U"])
        for k in range(100000):
            try:
                state = model.step(state, inputs, DIVERGING_STEP)
            except ModelDivergedError:
                break
        assert r["failed_step"] == k > 0
        # the last good outputs stay readable, finite, and are those of the last good step
        outputs = [float.fromhex(x) for x in r["outputs"]]
        assert all(math.isfinite(x) for x in outputs)
        assert r["outputs_are_last_good"]
        q = dict(zip(r["names"], outputs))
        assert np.allclose([q[n] for n in coordinate_names(model.n_modes)], state[: 3 * model.n_modes],
                           rtol=1e-12, atol=0)
        # fmi2GetRealStatus(fmi2LastSuccessfulTime): fmi2OK, the start of the failed step
        assert r["last_successful_time"] == [OK, r["failed_step_start"]]
        # a retry is refused again, the outputs unchanged
        assert r["retry"] == DISCARD and r["outputs_after_retry"] == r["outputs"]


if __name__ == "__main__":
    worker(sys.argv[1], sys.argv[2], sys.argv[3:])
