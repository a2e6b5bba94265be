"""One FMU instance driven through fmpy's low-level API (``fmpy.fmi2.FMU2Slave``), every
call answering its fmi2Status, every logged message kept: the probe of the fault cases.

Used by ``tests/fault_worker.py`` (the child process of ``tests/test_faults.py``); the
statuses and the per-FMU set-up are also read by the tests. Messages are
``[status, category, text]`` as the FMU gave them to the logger callback (with
``loggingOn = fmi2True``; pythonfmu 0.7.0 calls the logger only then).
"""
from __future__ import annotations

import ctypes
import shutil

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
LAST_SUCCESSFUL_TIME, TERMINATED = 2, 3   # fmi2StatusKind
STEP = 0.05

#: Per FMU: start values set in initialisation mode (so that the outputs move), a Real
#: parameter and a new value for it (set after initialisation), a Real input and a value.
SETUP = {
    "GallopingLine": {"start": {"U": 6.0}, "parameter": ("H", 25000.0), "input": ("U", 7.0)},
    "Tower": {"start": {"F2_y": -2469.48}, "parameter": ("mass_x", 999.0),
              "input": ("F2_y", -3469.48)},
    "WindGust": {"start": {"turbulence_intensity": 0.1}, "parameter": ("U_mean", 12.0),
                 "input": None},
}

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


def started(fmu, name="probe", steps=2, logging_on=True) -> Probe:
    """An initialised instance with the FMU's start values after ``steps`` good steps."""
    probe = Probe(fmu, name, logging_on)
    statuses = probe.initialise(SETUP[probe.name]["start"]) + probe.run(steps)
    if any(s != OK for s in statuses):
        raise RuntimeError(f"{probe.name}: set-up failed with statuses {statuses}: {probe.messages}")
    return probe
