"""The one FMI core of every FMU of the project (pythonfmu 0.7.0, FMI 2.0 co-simulation).

An FMU module of ``galloping_fmi`` (``line``, ``tower``, ``wind``) holds only what is its
own: its variable table, how its model is made from the parameter values, its step and
its dynamic state. It declares them in an :class:`FmuSpec` and an adapter class derived
from :class:`CoreSlave`. Everything else is here, once:

- registration of the table's variables with pythonfmu (typed, with causality and
  variability), the flat value array behind ``get_*``/``set_*`` (inputs and outputs are
  contiguous views of it, so a model reads its inputs and writes its outputs in place),
  and a cached index that answers a master's repeated ``getReal`` list in one call;
- the parameter lock: a parameter set after initialisation is ignored with a warning;
- the FMU state: time, every value (Real, Integer, Boolean, String) and the model's own
  dynamic state, as JSON-able lists (bit-exact through get/set/serialise); a state of
  another FMU or of another size is refused;
- the status mapping (pythonfmu 0.7.0 cannot return fmi2Error, see
  ``pythonfmu_workarounds``):

  * invalid parameter on leaving initialisation: the message (variable, value, allowed
    range) is logged with status error, then the call raises: **fmi2Fatal**;
  * a step that the model refuses (bad input, divergence), a non-positive step or a step
    that does not start at the current time: message logged, ``do_step`` returns False:
    **fmi2Discard**; the model stays at the last good communication point;
  * any other exception inside a step: **fmi2Discard** with its text, never fatal;
  * a parameter set after initialisation: **warning**, value ignored.

Outputs that depend directly on inputs (feedthrough: the line's support forces, the
tower's accelerations) are recomputed at the next ``get`` after an input changed, so a
master reads consistent values at a communication point; a step computes them anyway.

The build (``galloping_build``) reads the same :class:`FmuSpec` for the XML
completion (units, ranges, InitialUnknowns), the documentation page and the README's
nomenclature.
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Callable

import numpy as np
from pythonfmu import (Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability,
                       Integer, Real, String)
from pythonfmu.enums import Fmi2Status

from . import contract
from .physics import galloping
from .pythonfmu_workarounds import exit_guard
from .pythonfmu_workarounds.importer_log import ImporterLog
from .pythonfmu_workarounds.fatal import fatal_on_error
from .variables import Variable

#: Written by the build into resources/ (e.g. {"n_modes": 4}); absent in development.
BUILD_CONFIG = "galloping_fmu.json"

#: The core's step rules and messages (``contract``: one source for both cores).
TIME_TOLERANCE = contract.TIME_TOLERANCE
MAX_STEP_SIZE = contract.MAX_STEP_SIZE

_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
              "parameter": Fmi2Causality.parameter}
_VARIABILITY = {"input": Fmi2Variability.continuous, "output": Fmi2Variability.continuous,
                "parameter": Fmi2Variability.fixed}
_PYTHONFMU_TYPE = {"Real": Real, "Integer": Integer, "Boolean": Boolean, "String": String}
_DISCRETE = {"Integer", "Boolean", "String"}


@dataclass(frozen=True)
class FmuSpec:
    """What the build and the core need to know of one FMU.

    name : model identifier, FMU file stem and slave-script class name
    module : module of ``galloping_fmi`` that defines the adapter
    adapter : name of the :class:`CoreSlave` subclass in that module
    description : one paragraph for the XML and the documentation page
    variables : ``(physics package, build config) -> list[Variable]``: the variable table
    documentation : ((title, text), ...) sections of the documentation page
    default_experiment : (start [s], stop [s], step [s])
    rules : build config -> the rules that depend on other quantities
    """

    name: str
    module: str
    adapter: str
    description: str
    variables: Callable[[ModuleType, dict], list]
    documentation: tuple = ()
    default_experiment: tuple = (0.0, 600.0, 0.01)
    config_defaults: dict = field(default_factory=dict)
    #: ``build config -> (galloping.rules.Rule, ...)``: the rules that depend on other
    #: quantities (listed on the documentation page; None: the FMU has none)
    rules: Callable[[dict], tuple] | None = None
    #: ``build config -> (variables.ArrayVariable, ...)``: the FMI 3.0 arrays over the
    #: table's scalars (e.g. the line's q_v[N]); None: none
    arrays: Callable[[dict], tuple] | None = None

    def array_table(self, config: dict | None = None) -> tuple:
        """The FMI 3.0 arrays for a build configuration (defaults filled in)."""
        if self.arrays is None:
            return ()
        return tuple(self.arrays({**self.config_defaults, **(config or {})}))

    def variable_table(self, physics: ModuleType, config: dict | None = None) -> list:
        """The variable table for a build configuration (defaults filled in)."""
        return self.variables(physics, {**self.config_defaults, **(config or {})})


def read_build_config(resources) -> dict:
    """The build's configuration in resources/, or {} (then the spec's defaults apply)."""
    if resources:
        path = Path(resources) / BUILD_CONFIG
        if path.is_file():
            return json.loads(path.read_text())
    return {}


def state_from_bytes(data: bytes) -> dict:
    """A serialised FMU state back to its dict; never raises. pythonfmu 0.7.0 calls this
    on the class, outside any instance, and an exception there left the host with a freed
    instance (a crash at fmi2FreeInstance): unreadable bytes (truncated, garbage) become a
    state that ``_set_fmu_state`` refuses with this reason."""
    try:
        state = json.loads(bytes(data).decode("utf-8"))
        if not isinstance(state, dict):
            raise ValueError(f"a JSON {type(state).__name__}, not an object")
        return state
    except Exception as err:
        return {"fmu": None, "unreadable": f"{type(err).__name__}: {err}"}


#: The entry classes made by the slave scripts, by name: pythonfmu executes the script at
#: every instantiate, and each new class would stay in memory (about 2.6 KB per instance).
_ENTRY_CLASSES_MODULE = "_galloping_fmi_entry_classes"


def reused_entry_class(cls: type) -> type:
    """The first entry class of this name made in this process (``cls`` the first time)."""
    store = sys.modules.get(_ENTRY_CLASSES_MODULE)
    if store is None:
        store = sys.modules[_ENTRY_CLASSES_MODULE] = ModuleType(_ENTRY_CLASSES_MODULE)
    return vars(store).setdefault(cls.__name__, cls)


def _never_called():  # getters/setters are bypassed: get_*/set_* use the value arrays
    raise RuntimeError("internal: variable accessors are not used")


class CoreSlave(Fmi2Slave):
    """FMI 2.0 co-simulation slave driven by a variable table (see the module docstring).

    A subclass sets ``spec`` and implements :meth:`create_model` and :meth:`advance`;
    it may override :meth:`on_instantiate`, :meth:`update_outputs`, :meth:`model_state`
    and :meth:`restore_model_state`. Its variable table must list the inputs, then the
    outputs, then the parameters, each group contiguous.
    """

    spec: FmuSpec
    author = "galloping-line project"
    license = "MIT"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._importer_log = ImporterLog.attach(kwargs.get("logger"), self.instance_name)
        spec = self.spec
        self.modelName = spec.name
        self.physics = galloping   # the carried physics package (physics.py)
        rules = galloping.rules
        self._step_size_ok = rules.function(contract.STEP_SIZE_OK, ("h",), contract.CONSTANTS)
        self._step_starts_now = rules.function(contract.STEP_STARTS_NOW, ("t_call", "t_fmu", "h"),
                                               contract.CONSTANTS)
        self.version = galloping.__version__
        self.description = spec.description
        start, stop, step = spec.default_experiment
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop,
                                                    step_size=step)
        self.config = {**spec.config_defaults, **read_build_config(self.resources)}
        self.variables: list[Variable] = spec.variables(galloping, self.config)
        self._vr = {v.name: i for i, v in enumerate(self.variables)}
        self._kinds = [v.kind for v in self.variables]
        self._flat = np.array([float(v.start) if v.start is not None and v.kind != "String"
                               else 0.0 for v in self.variables])
        self._strings = {i: str(v.start or "") for i, v in enumerate(self.variables)
                         if v.kind == "String"}
        self._parameter_flags = [v.causality == "parameter" for v in self.variables]
        self._parameters_set: set[int] = set()   # parameters the importer has set
        self._input_flags = [v.causality == "input" for v in self.variables]
        self._outputs_stale = False   # an input changed since the outputs were computed
        self.inputs = self._block("input")
        self.outputs = self._block("output")
        self._get_cache: dict[str, tuple] = {}
        self._set_cache: dict[str, tuple] = {}
        for v in self.variables:
            self.register_variable(_PYTHONFMU_TYPE[v.kind](
                v.name, causality=_CAUSALITY[v.causality],
                variability=(Fmi2Variability.discrete if v.variability == "discrete"
                             else _VARIABILITY[v.causality]),
                description=v.description, getter=_never_called, setter=_never_called))
        self.initialized = False
        self.terminated = False
        self.time = 0.0
        self.model = None
        self._model_parameters = None
        self.on_instantiate()
        self._outputs_stale = True   # a get before initialisation ends previews them
        guard = exit_guard.last_message()
        if any(words in guard for words in ("nothing applied", "NOT held", "not held")):
            # the importer may crash at its exit (docs/fmi-notes.md); say so where it can be seen
            self.log(f"{spec.name}: pythonfmu exit guard: {guard}", status=Fmi2Status.warning)

    # -- hooks for the FMU modules ---------------------------------------------------------
    def on_instantiate(self) -> None:
        """Called at the end of instantiation (e.g. to load a compiled kernel now)."""

    def create_model(self):
        """The model for the current parameter values; raise ParameterError if invalid."""
        raise NotImplementedError

    def carried_kernel_library(self) -> Path | None:
        """The compiled kernel library the FMU carries beside its physics package
        (``resources/libgalloping_kernel.so``; absent where the build had no C compiler:
        the model then runs numba's JIT, ``galloping.kernel_library``); None without a
        resources folder."""
        return (Path(self.resources) / galloping.kernel_library.LIBRARY_NAME
                if self.resources else None)

    def log_kernel(self, model) -> None:
        """Log which kernel ``model`` runs and why (its ``kernel_note``): status ok (seen
        with logging on), a warning when a library was found but refused."""
        self.log(f"{self.spec.name}: {model.kernel_note}",
                 status=Fmi2Status.warning if model.kernel_refused else Fmi2Status.ok)

    def advance(self, time: float, step: float) -> str | None:
        """Advance the model from ``time`` by ``step`` [s] and write the outputs; return
        None, or the reason the step was refused (the model must then be unchanged)."""
        raise NotImplementedError

    def update_outputs(self) -> None:
        """Write the outputs for the current state and inputs (after initialisation, after
        a state is restored, and before a get when inputs changed since the last step)."""

    def model_state(self) -> list:
        """The model's dynamic state as a JSON-able list (floats round-trip exactly)."""
        return []

    def restore_model_state(self, data: list) -> None:
        """Set the model's dynamic state from :meth:`model_state`'s list."""

    # -- values --------------------------------------------------------------------------------
    def _block(self, causality: str) -> np.ndarray:
        """A view of _flat over the contiguous block of one causality (empty if none)."""
        where = [i for i, v in enumerate(self.variables) if v.causality == causality]
        if not where:
            return self._flat[0:0]
        if where != list(range(where[0], where[-1] + 1)):
            raise RuntimeError(f"{self.spec.name}: the {causality}s are not contiguous in the table")
        return self._flat[where[0]:where[-1] + 1]

    def value(self, name: str):
        """Current value of a variable by name (float, int, bool or str by its kind)."""
        i = self._vr[name]
        kind = self._kinds[i]
        if kind == "String":
            return self._strings[i]
        if kind == "Integer":
            return int(self._flat[i])
        if kind == "Boolean":
            return bool(self._flat[i])
        return float(self._flat[i])

    def was_set(self, name: str) -> bool:
        """True when the importer set this parameter (a default that follows other
        parameters, like the line's R_c = D/2, applies only while it is not set)."""
        return self._vr[name] in self._parameters_set

    def parameter_values(self) -> tuple:
        """All parameter values, in table order (what the model is made from)."""
        return tuple(self.value(v.name) for v in self.variables if v.causality == "parameter")

    # -- messages ------------------------------------------------------------------------------
    def log(self, msg: str, status=Fmi2Status.ok, category=None, debug=None):
        """pythonfmu's log with '%' escaped: pythonfmu 0.7.0 hands the text to the
        importer's logger as its printf format, and a '%' from a value (a file name such
        as wind_100%.csv) then made the host read arguments that do not exist (a crash).
        A warning or worse goes straight to the importer's logger while its logging is off
        (FMI 2.0: loggingOn governs debug messages; pythonfmu 0.7.0 would drop it, see
        ``pythonfmu_workarounds.importer_log``)."""
        text = str(msg).replace("%", "%%")
        importer = getattr(self, "_importer_log", None)
        if importer is not None and status >= Fmi2Status.warning:
            category = category or f"logStatus{Fmi2Status(status).name.capitalize()}"
            if importer.send(status, category, text):
                return
        super().log(text, status=status, category=category)

    # -- initialisation ----------------------------------------------------------------------
    def _refuse_call(self, call: str, rule: str):
        """Log (status error) and raise: a call outside the order FMI 2.0 allows."""
        error = RuntimeError(f"{self.spec.name}: {call} {rule}; ignored (FMI 2.0 call order)")
        self.log(str(error), status=Fmi2Status.error)
        error.already_logged = True
        raise error

    @fatal_on_error
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        if self.initialized:
            self._refuse_call("fmi2SetupExperiment", "after initialisation: only before "
                              "fmi2EnterInitializationMode (or after fmi2Reset)")
        if not math.isfinite(float(start_time)):
            self._refuse_call("fmi2SetupExperiment", f"with startTime = {start_time!r} s: "
                              "must be finite")
        self.time = float(start_time)

    @fatal_on_error
    def enter_initialization_mode(self):
        if self.initialized:
            self._refuse_call("fmi2EnterInitializationMode", "after initialisation")

    @fatal_on_error
    def exit_initialization_mode(self):
        if self.initialized:
            self._refuse_call("fmi2ExitInitializationMode", "a second time: the FMU is "
                              "already initialised")
        self._make_model()
        self.initialized = True
        self.update_outputs()

    @fatal_on_error
    def terminate(self):
        self.terminated = True

    def _preview_outputs(self):
        """Outputs for the values set so far, read before initialisation ends (libcosim
        propagates connected values during initialisation): the model of the current
        parameters, when they are valid (else the outputs stay as they were; the error
        is reported when initialisation ends)."""
        try:
            if self.parameter_values() != self._model_parameters:
                self.model = self.create_model()
                self._model_parameters = self.parameter_values()
            self.update_outputs()
        except Exception:  # invalid so far: exitInitializationMode reports it, by name
            return

    def _check_table(self):
        """Each parameter against its table range (``Variable.allowed``), in table order:
        the same check, in the same order, as the native core's (native_core.c)."""
        for v in self.variables:
            if v.causality == "parameter" and v.allowed is not None:
                v.allowed.check(v.name, self.value(v.name))

    def _make_model(self):
        try:
            self._check_table()
            self.model = self.create_model()
        except galloping.ParameterError as err:
            self.log(f"{self.spec.name}: invalid parameter {err}", status=Fmi2Status.error)
            err.already_logged = True
            raise
        self._model_parameters = self.parameter_values()

    # -- stepping ------------------------------------------------------------------------------
    def _reject(self, message: str) -> bool:
        self.log(f"{self.spec.name} at t = {self.time:.9g} s: {message}", status=Fmi2Status.discard)
        return False

    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            if not self._step_size_ok(step_size):
                return self._reject(contract.MESSAGES["step_size"].format(
                    h=step_size, **contract.CONSTANTS))
            if not self.initialized:
                return self._reject("doStep before exitInitializationMode: not initialised")
            if self.terminated:
                return self._reject("doStep after fmi2Terminate: the simulation was terminated")
            if not self._step_starts_now(current_time, self.time, step_size):
                return self._reject(contract.MESSAGES["step_not_now"].format(
                    t_call=current_time, t_fmu=self.time))
            message = self.advance(current_time, step_size)
            if message is not None:
                return self._reject(message)
            self._outputs_stale = False   # advance() wrote them for these inputs
            self.time = current_time + step_size
            return True
        except Exception as err:  # never let an exception become fmi2Fatal mid-run
            return self._reject(f"internal error {type(err).__name__}: {err}")

    # -- variable access (one array, no per-variable getters) --------------------------------
    def _index_of(self, vrs: list, kind: str):
        """A slice (contiguous value references) or an index array into _flat, after
        checking that every reference exists and is of ``kind``."""
        n = len(self.variables)
        for vr in vrs:
            if not 0 <= vr < n:
                raise IndexError(f"value reference {vr} out of range 0..{n - 1}")
            if self._kinds[vr] != kind:
                raise TypeError(f"value reference {vr} ({self.variables[vr].name}) is a "
                                f"{self._kinds[vr]}, not a {kind}")
        if vrs and vrs == list(range(vrs[0], vrs[0] + len(vrs))):
            return slice(vrs[0], vrs[0] + len(vrs))
        return np.array(vrs, dtype=np.intp)

    def _get(self, vrs, kind: str) -> np.ndarray:
        # outputs with direct feedthrough (support forces, tower accelerations) follow the
        # inputs set since the last step, as FMI 2.0 asks of getReal after setReal
        if self._outputs_stale:
            self._outputs_stale = False
            if self.initialized:
                self.update_outputs()
            else:
                self._preview_outputs()
        # masters ask for the same list at every step: answer it with one cached index
        if not isinstance(vrs, list):
            vrs = list(vrs)
        cached = self._get_cache.get(kind)
        if cached is None or cached[0] != vrs:
            vrs = [int(vr) for vr in vrs]
            cached = self._get_cache[kind] = (vrs, self._index_of(vrs, kind))
        return self._flat[cached[1]]

    @fatal_on_error
    def get_real(self, vrs):
        return self._get(vrs, "Real").tolist()

    @fatal_on_error
    def get_integer(self, vrs):
        return [int(x) for x in self._get(vrs, "Integer")]

    @fatal_on_error
    def get_boolean(self, vrs):
        return [bool(x) for x in self._get(vrs, "Boolean")]

    @fatal_on_error
    def get_string(self, vrs):
        vrs = [int(vr) for vr in vrs]
        self._index_of(vrs, "String")
        return [self._strings[vr] for vr in vrs]

    @fatal_on_error
    def set_real(self, vrs, values):
        self._set(vrs, values, "Real")

    @fatal_on_error
    def set_integer(self, vrs, values):
        self._set(vrs, values, "Integer")

    @fatal_on_error
    def set_boolean(self, vrs, values):
        self._set(vrs, values, "Boolean")

    @fatal_on_error
    def set_string(self, vrs, values):
        self._set(vrs, values, "String")

    def _set(self, vrs, values, kind: str):
        # masters set the same list at every step: one cached index, one vector write
        if not isinstance(vrs, list):
            vrs = list(vrs)
        cached = self._set_cache.get(kind)
        if cached is None or cached[0] != vrs:
            ints = [int(vr) for vr in vrs]
            index = self._index_of(ints, kind)
            cached = self._set_cache[kind] = (
                list(vrs), ints, index, any(self._parameter_flags[vr] for vr in ints),
                any(self._input_flags[vr] for vr in ints))
        _, ints, index, has_parameter, has_input = cached
        if has_input or not self.initialized:
            self._outputs_stale = True
        if has_parameter and not self.initialized:
            self._parameters_set.update(vr for vr in ints if self._parameter_flags[vr])
        if kind != "String" and not (self.initialized and has_parameter):
            self._flat[index] = values
            return
        for vr, value in zip(ints, values):
            if self.initialized and self._parameter_flags[vr]:
                self.log(f"{self.spec.name}: parameter {self.variables[vr].name} cannot change "
                         f"after initialisation; {value!r} ignored", status=Fmi2Status.warning)
            elif kind == "String":
                self._strings[vr] = "" if value is None else str(value)
            else:
                self._flat[vr] = value

    # -- FMU state: everything needed to continue bit-identically ---------------------------
    @fatal_on_error
    def _get_fmu_state(self):
        return {"fmu": self.spec.name, "n_values": len(self.variables), "time": self.time,
                "values": self._flat.tolist(),
                "strings": {str(k): v for k, v in self._strings.items()},
                "initialized": self.initialized, "parameters_set": sorted(self._parameters_set),
                "model": self.model_state()}

    @fatal_on_error
    def _set_fmu_state(self, saved):
        if isinstance(saved, dict) and "unreadable" in saved:
            raise ValueError(f"serialised FMU state given to {self.spec.name} cannot be read "
                             f"({saved['unreadable']}): refused")
        if not isinstance(saved, dict) or saved.get("fmu") != self.spec.name:
            found = saved.get("fmu") if isinstance(saved, dict) else type(saved).__name__
            raise ValueError(f"FMU state of {found!r} given to {self.spec.name}: refused")
        if saved.get("n_values") != len(self.variables) or len(saved["values"]) != len(self.variables):
            raise ValueError(f"FMU state with {saved.get('n_values')} values given to "
                             f"{self.spec.name} with {len(self.variables)}: refused")
        self._flat[:] = saved["values"]
        self._strings = {int(k): v for k, v in saved["strings"].items()}
        self.time = float(saved["time"])
        self.initialized = bool(saved["initialized"])
        self._parameters_set = {int(vr) for vr in saved.get("parameters_set", ())}
        if self.initialized:
            if self.parameter_values() != self._model_parameters:
                self._make_model()
            self.restore_model_state(saved["model"])
