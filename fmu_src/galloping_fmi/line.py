"""GallopingLine: the thin pythonfmu adapter over the ``galloping`` physics package.

It maps FMU variables to the model's arrays, validates the parameters once on leaving
initialisation, advances the compiled model in ``do_step`` and answers ``get_real`` from
one array that the kernel writes.

Status mapping (pythonfmu 0.7.0 cannot return fmi2Error, see FMI-NOTES.md):

- bad parameter when leaving initialisation -> message logged with status error, then
  an exception: the importer gets **fmi2Fatal** and the message;
- non-finite or out-of-range input, diverging state, non-positive step -> message
  logged, ``do_step`` returns False: the importer gets **fmi2Discard** (fmpy then reports
  fmi2Terminated / LastSuccessfulTime); the state stays at the last good communication
  point, so a master may roll back or stop;
- a parameter set after initialisation -> warning logged, value ignored.

Messages reach the importer's logger when logging is on (fmpy: ``debug_logging=True``).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from . import carried
from .fatal import fatal_on_error
from .variables import Variable, line_variables

#: Written by build_fmu.py into resources/; absent in development (then N = 2).
BUILD_CONFIG = "galloping_fmu.json"

_CAUSALITY = {"input": Fmi2Causality.input, "output": Fmi2Causality.output,
              "parameter": Fmi2Causality.parameter}
_VARIABILITY = {"input": Fmi2Variability.continuous, "output": Fmi2Variability.continuous,
                "parameter": Fmi2Variability.fixed}


def _never_called():  # getters/setters are bypassed: get_real/set_real use the arrays
    raise RuntimeError("internal: variable accessors are not used")


def read_build_config(resources) -> dict:
    """The build's configuration in resources/ ({'n_modes': N}), or the defaults."""
    if resources:
        path = Path(resources) / BUILD_CONFIG
        if path.is_file():
            return json.loads(path.read_text())
    return {"n_modes": 2}


class GallopingLineAdapter(Fmi2Slave):
    """FMI 2.0 co-simulation slave of one galloping span (see module docstring)."""

    author = "galloping-line project"
    license = "MIT"
    version = "0.1.0"
    description = ("Galloping of an iced overhead-line span: Galerkin model with coupled "
                   "in-plane, out-of-plane and torsional modes, dynamic tension and "
                   "quasi-steady aerodynamics (see documentation/index.html). Angles in radians.")
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=600.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.modelName = "GallopingLine"
        res = Path(self.resources) if self.resources else None
        if res is not None and (res / "galloping" / "__init__.py").is_file():
            self.physics = carried.load_package(res / "galloping")  # the physics it carries
        else:
            self.physics = carried.physics_package()
        config = read_build_config(self.resources)
        N = self.n_modes = int(config["n_modes"])
        self.variables: list[Variable] = line_variables(N, self.physics.LineParameters())
        names = [v.name for v in self.variables]
        self._vr = {n: i for i, n in enumerate(names)}
        self._flat = np.array([float(v.start) if v.start is not None else 0.0
                               for v in self.variables])
        self._parameter_flags = [v.causality == "parameter" for v in self.variables]
        self._get_vrs = None      # get_real: the last list of value references ...
        self._get_index = None    # ... and the index into _flat that answers it
        inputs = self.physics.INPUT_NAMES
        self._inputs = self._flat[self._vr[inputs[0]]:self._vr[inputs[-1]] + 1]
        outs = self.physics.output_names(N)
        self._outputs = self._flat[self._vr[outs[0]]:self._vr[outs[-1]] + 1]
        assert [names[self._vr[inputs[0]] + i] for i in range(len(inputs))] == list(inputs)
        assert [names[self._vr[outs[0]] + i] for i in range(len(outs))] == list(outs)
        for v in self.variables:
            cls = Integer if v.kind == "Integer" else Real
            self.register_variable(cls(v.name, causality=_CAUSALITY[v.causality],
                                       variability=_VARIABILITY[v.causality],
                                       description=v.description,
                                       getter=_never_called, setter=_never_called))
        self.initialized = False
        self.time = 0.0
        # build the default model now: this loads (or compiles) the kernel at
        # instantiation, so that the first doStep is not slow
        self.model = self.physics.GallopingModel(self._parameters())
        self.state = self._initial_state()
        self.model.warm_up()
        self.model.outputs(self.state, self._inputs, self._outputs)

    # -- parameters and state ------------------------------------------------------------
    def _value(self, name: str) -> float:
        return float(self._flat[self._vr[name]])

    def _parameters(self):
        """LineParameters from the current parameter values (not yet validated)."""
        N, val = self.n_modes, self._value
        nd = max(2, N)
        aero = self.physics.AeroCoefficients(**{f"r_{c}{i}": val(f"r_{c}{i}")
                                                for c in "yzM" for i in range(4)})
        return self.physics.LineParameters(
            H=val("H"), l=val("l"), m=val("m"), E=val("E"), A=val("A"), GJ=val("GJ"),
            I=val("I"), theta0=val("theta0"), rho_a=val("rho_a"), g=val("g"), D=val("D"),
            e_r=val("e_r"), R_c=val("R_c"),
            xi_v=tuple(val(f"xi_v{k}") for k in range(1, nd + 1)),
            xi_w=tuple(val(f"xi_w{k}") for k in range(1, nd + 1)),
            xi_theta=tuple(val(f"xi_theta{k}") for k in range(1, nd + 1)),
            aero=aero, n_modes=N, n_quad=int(round(val("n_quad"))), x_probe=val("x_probe"),
            max_internal_step=val("max_internal_step"))

    def _initial_state(self) -> np.ndarray:
        names = self.physics.coordinate_names(self.n_modes)
        return self.model.initial_state({n: self._value(f"{n}_start") for n in names})

    @fatal_on_error
    def exit_initialization_mode(self):
        try:
            params = self._parameters().validate()
        except self.physics.ParameterError as err:
            self.log(f"GallopingLine: invalid parameter {err}", status=Fmi2Status.error)
            err.already_logged = True
            raise
        if params != self.model.params:
            self.model = self.physics.GallopingModel(params)
        self.state = self._initial_state()
        self.initialized = True
        self.model.outputs(self.state, self._inputs, self._outputs)

    @fatal_on_error
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = float(start_time)

    # -- stepping --------------------------------------------------------------------------
    def _reject(self, message: str) -> bool:
        self.log(f"GallopingLine at t = {self.time:.9g} s: {message}", status=Fmi2Status.discard)
        return False

    def do_step(self, current_time: float, step_size: float) -> bool:
        # hot path, one Python frame: a single compiled call checks the inputs, advances,
        # rolls back on failure and writes the outputs (GallopingModel.step_for_master)
        try:
            if not step_size > 0.0:
                return self._reject(f"communication step size = {step_size!r}: must be > 0")
            status = self.model.step_for_master(self.state, self._inputs, step_size,
                                                self._outputs)
            if status:
                return self._rejected_step(status, step_size)
            self.time = current_time + step_size
            return True
        except Exception as err:  # never let an exception become fmi2Fatal mid-run
            return self._reject(f"internal error {type(err).__name__}: {err}")

    def _rejected_step(self, status: int, step_size: float) -> bool:
        """The message for a step that the kernel did not take (the state is unchanged)."""
        if status == self.model.kernel.STATUS_BAD_INPUT:
            u = self._inputs
            for name, value in zip(self.physics.INPUT_NAMES, u):
                if not math.isfinite(value):
                    return self._reject(f"input {name} = {float(value)!r}: must be finite")
            return self._reject(f"input U = {float(u[0])!r}: must be >= 0 m/s (wind toward +z; "
                                "the ice sits on the windward side)")
        return self._reject(f"step of {step_size:.6g} s rejected: "
                            f"{self.physics.model.STATUS_TEXT[status]} "
                            f"(limits |q_v|, |q_w| <= {self.model.P[self.model.kernel.P_LIMIT_DISP]:.6g} m, "
                            f"|q_theta| <= {self.physics.model.LIMIT_THETA:.6g} rad); "
                            "the state is kept at the last good point")

    # -- variable access (arrays, no per-variable getters) --------------------------------
    @fatal_on_error
    def get_real(self, vrs):
        # masters ask for the same list at every step: answer it with one cached index
        if not isinstance(vrs, list):
            vrs = list(vrs)
        if vrs != self._get_vrs:
            self._get_index = self._index_of(vrs)
            self._get_vrs = vrs[:]
        return self._flat[self._get_index].tolist()

    def _index_of(self, vrs):
        """A slice (contiguous value references) or an index array into _flat."""
        vrs = [int(vr) for vr in vrs]
        if vrs and not 0 <= min(vrs) <= max(vrs) < self._flat.shape[0]:
            raise IndexError(f"value reference out of range 0..{self._flat.shape[0] - 1}: {vrs}")
        if vrs and vrs == list(range(vrs[0], vrs[0] + len(vrs))):
            return slice(vrs[0], vrs[0] + len(vrs))
        return np.array(vrs, dtype=np.intp)

    @fatal_on_error
    def get_integer(self, vrs):
        return [int(self._flat[vr]) for vr in vrs]

    @fatal_on_error
    def set_real(self, vrs, values):
        self._set(vrs, values)

    @fatal_on_error
    def set_integer(self, vrs, values):
        self._set(vrs, values)

    def _set(self, vrs, values):
        flat = self._flat
        if not self.initialized:
            for vr, value in zip(vrs, values):
                flat[vr] = value
            return
        is_parameter = self._parameter_flags
        for vr, value in zip(vrs, values):
            if is_parameter[vr]:
                self.log(f"GallopingLine: parameter {self.variables[vr].name} cannot change "
                         f"after initialisation; {value!r} ignored", status=Fmi2Status.warning)
                continue
            flat[vr] = value

    # -- FMU state: everything needed to continue bit-identically --------------------------
    @fatal_on_error
    def _get_fmu_state(self):
        return {"time": self.time, "state": self.state.tolist(), "values": self._flat.tolist(),
                "initialized": self.initialized}

    @fatal_on_error
    def _set_fmu_state(self, saved):
        self._flat[:] = saved["values"]
        self.time = float(saved["time"])
        self.initialized = bool(saved["initialized"])
        params = self._parameters()
        if params != self.model.params:
            self.model = self.physics.GallopingModel(params.validate())
        self.state = np.array(saved["state"], dtype=float)
