"""pythonfmu slave script: a linear mass-spring-damper oscillator (test FMU of the master).

Plain pythonfmu (no code of the project's FMI layer), to show that
``galloping_cosim.master`` couples any FMI 2.0 co-simulation FMU. The only project import
is the exit guard that every pythonfmu 0.7.0 slave script needs (see
``docs/fmi-notes.md``, crash at process exit: the process crashes at exit without it).

Model (one body of mass ``m`` on a line)::

    m a = F - k x - c v - k_c (x - x_c) - c_c (v - v_c)

- ``k``, ``c``: spring [N/m] and damper [N.s/m] to the ground;
- ``k_c``, ``c_c``: coupling spring [N/m] and damper [N.s/m] between the body and an
  attachment point whose position ``x_c`` [m] and velocity ``v_c`` [m/s] are inputs;
- ``F``: external force input [N].

Outputs: ``x`` [m], ``v`` [m/s] (states: no direct feedthrough), ``a`` [m/s2] and
``F_c`` [N], the force that the coupling element exerts on the attachment point,
``k_c (x - x_c) + c_c (v - v_c)`` (both with direct feedthrough of the inputs); the
Integer output ``n_steps`` (steps taken) and the Boolean output ``positive`` (x > 0).
The Integer input ``i_in`` and Boolean input ``b_in`` do nothing (connection tests).

Integration: exact for inputs held constant over the step (zero-order hold, the FMI 2.0
co-simulation semantic without input derivatives): ``z(t+h) = Phi z(t) + Gamma f`` with
``z = (x, v)``, ``f = F + k_c x_c + c_c v_c`` and ``[[Phi, Gamma], [0, 1]] =
expm(h [[A, b], [0, 0]])`` (cached per step size), so its own error is round-off only.

Failure injection: with the Boolean parameter ``fail`` true, a step that would end after
``fail_time`` [s] is refused: ``do_step`` logs the reason and returns False, which
pythonfmu reports as fmi2Discard.

FMU state: ``_get_fmu_state``/``_set_fmu_state`` save every parameter, input and state
explicitly (pythonfmu's default would call a setter of the output properties ``a``/``F_c``).
Units are written into the model description (pythonfmu writes none) with a
``UnitDefinitions`` element, so the master's unit check can be tested.
"""
# first: the exit guard, before anything else of the FMU (pythonfmu 0.7.0 defects)
from galloping_fmi.pythonfmu_workarounds.exit_guard import protect_process

protect_process(globals())

from xml.etree.ElementTree import Element, SubElement  # noqa: E402

import numpy as np  # noqa: E402
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402
from scipy.linalg import expm  # noqa: E402

_PARAMETERS = ("m", "k", "c", "k_c", "c_c", "x0", "v0", "fail", "fail_time")
_INPUTS = ("F", "x_c", "v_c", "i_in", "b_in")
_STATES = ("x", "v", "n_steps")


class _UnitReal(Real):
    """pythonfmu Real that also writes a ``unit`` attribute."""

    def __init__(self, name, unit=None, **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        if self.unit:
            node.find("Real").set("unit", self.unit)
        return node


class Oscillator(Fmi2Slave):
    """Linear mass-spring-damper with a coupling spring-damper to an input point."""

    author = "galloping-line tests"
    description = "Linear oscillator m a = F - k x - c v - k_c (x - x_c) - c_c (v - v_c)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m, self.k, self.c = 1.0, 1.0, 0.0
        self.k_c, self.c_c = 0.0, 0.0
        self.x0, self.v0 = 0.0, 0.0
        self.fail, self.fail_time = False, 0.0
        self.F, self.x_c, self.v_c = 0.0, 0.0, 0.0
        self.i_in, self.b_in = 0, False
        self.x, self.v, self.n_steps = 0.0, 0.0, 0
        self._propagators = {}

        P, I, O = Fmi2Causality.parameter, Fmi2Causality.input, Fmi2Causality.output
        fixed, tunable, discrete = Fmi2Variability.fixed, Fmi2Variability.tunable, Fmi2Variability.discrete
        for name, unit, text in (("m", "kg", "mass"), ("k", "N/m", "spring to the ground"),
                                 ("c", "N.s/m", "damper to the ground"),
                                 ("k_c", "N/m", "coupling spring to the attachment point"),
                                 ("c_c", "N.s/m", "coupling damper to the attachment point"),
                                 ("x0", "m", "initial position"), ("v0", "m/s", "initial velocity")):
            self.register_variable(_UnitReal(name, unit=unit, causality=P, variability=fixed, description=text))
        self.register_variable(Boolean("fail", causality=P, variability=tunable,
                                       description="refuse (Discard) steps that end after fail_time"))
        self.register_variable(_UnitReal("fail_time", unit="s", causality=P, variability=tunable,
                                         description="time after which steps are refused when fail"))
        for name, unit, text in (("F", "N", "external force"),
                                 ("x_c", "m", "position of the attachment point"),
                                 ("v_c", "m/s", "velocity of the attachment point")):
            self.register_variable(_UnitReal(name, unit=unit, causality=I, description=text))
        self.register_variable(Integer("i_in", causality=I, variability=discrete, description="unused"))
        self.register_variable(Boolean("b_in", causality=I, variability=discrete, description="unused"))
        self.register_variable(_UnitReal("x", unit="m", causality=O, description="position"))
        self.register_variable(_UnitReal("v", unit="m/s", causality=O, description="velocity"))
        self.register_variable(_UnitReal("a", unit="m/s2", causality=O, description="acceleration",
                                         getter=self._acceleration))
        self.register_variable(_UnitReal("F_c", unit="N", causality=O, getter=self._coupling_force,
                                         description="force of the coupling element on the attachment point"))
        self.register_variable(Integer("n_steps", causality=O, variability=discrete, description="steps taken"))
        self.register_variable(Boolean("positive", causality=O, variability=discrete,
                                       getter=lambda: self.x > 0.0, description="x > 0"))

    # --- model description: units ---------------------------------------------------
    def to_xml(self, *args, **kwargs):
        root = super().to_xml(*args, **kwargs)
        units = sorted({v.unit for v in self.vars.values() if getattr(v, "unit", None)})
        definitions = Element("UnitDefinitions")
        for unit in units:
            SubElement(definitions, "Unit", attrib={"name": unit})
        position = list(root).index(root.find("CoSimulation")) + 1
        root.insert(position, definitions)
        # ModelStructure: which inputs each output depends on directly (x, v: none), and
        # the InitialUnknowns that pythonfmu leaves out (fmpy validate wants them)
        index = {v.name: i + 1 for i, v in enumerate(self.vars.values())}
        real_inputs = " ".join(str(index[n]) for n in ("F", "x_c", "v_c"))
        coupling_inputs = " ".join(str(index[n]) for n in ("x_c", "v_c"))
        feedthrough = {"x": "", "v": "", "a": real_inputs, "F_c": coupling_inputs, "n_steps": "", "positive": ""}
        structure = root.find("ModelStructure")
        for unknown in structure.find("Outputs"):
            name = list(self.vars.values())[int(unknown.get("index")) - 1].name
            unknown.set("dependencies", feedthrough[name])
        initial = SubElement(structure, "InitialUnknowns")
        for unknown in structure.find("Outputs"):
            SubElement(initial, "Unknown", attrib={"index": unknown.get("index")})
        return root

    # --- physics -----------------------------------------------------------------------
    def _coupling_force(self):
        return self.k_c * (self.x - self.x_c) + self.c_c * (self.v - self.v_c)

    def _acceleration(self):
        return (self.F - self.k * self.x - self.c * self.v - self._coupling_force()) / self.m

    def _propagator(self, h):
        key = (h, self.m, self.k, self.c, self.k_c, self.c_c)
        found = self._propagators.get(key)
        if found is None:
            M = np.zeros((3, 3))
            M[0, 1] = 1.0
            M[1, 0] = -(self.k + self.k_c) / self.m
            M[1, 1] = -(self.c + self.c_c) / self.m
            M[1, 2] = 1.0 / self.m
            E = expm(M * h)
            found = tuple(float(e) for e in (E[0, 0], E[0, 1], E[0, 2], E[1, 0], E[1, 1], E[1, 2]))
            if len(self._propagators) > 256:
                self._propagators.clear()
            self._propagators[key] = found
        return found

    def exit_initialization_mode(self):
        self.x, self.v, self.n_steps = float(self.x0), float(self.v0), 0

    def do_step(self, current_time, step_size):
        if self.fail and current_time + step_size > self.fail_time + 1e-12:
            self.log(f"{self.instance_name}: step [{current_time}, {current_time + step_size}] s refused: "
                     f"fail_time = {self.fail_time} s", status=Fmi2Status.discard)
            return False
        p00, p01, g0, p10, p11, g1 = self._propagator(step_size)
        f = self.F + self.k_c * self.x_c + self.c_c * self.v_c
        x, v = self.x, self.v
        self.x = p00 * x + p01 * v + g0 * f
        self.v = p10 * x + p11 * v + g1 * f
        self.n_steps += 1
        return True

    # --- FMU state: everything, explicitly -------------------------------------------------
    def _get_fmu_state(self):
        return {name: getattr(self, name) for name in _PARAMETERS + _INPUTS + _STATES}

    def _set_fmu_state(self, state):
        for name in _PARAMETERS + _INPUTS + _STATES:
            setattr(self, name, state[name])
