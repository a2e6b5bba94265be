"""Tower: the FMU of a transmission-tower top, a thin declaration over the core.

Three modal mass-spring-dampers (longitudinal x, vertical y, transverse z) driven by the
change of the forces of up to two line ends from their static values (docs/MODEL.md
s.10, ``galloping.tower``). Its outputs are named to connect directly to a line end:
``towerA.u -> line.uA``, ``towerA.v_dot -> line.vA_dot``, ``line.FA_x -> towerA.F2_x``.
"""
from __future__ import annotations

import math

from dataclasses import fields

import numpy as np

from .core import CoreSlave, FmuSpec
from .physics import tower as T
from .variables import Variable, check_order

_AXES = (("x", "longitudinal (+x, along the line)"), ("y", "vertical (+y up)"),
         ("z", "transverse (+z downwind)"))
_SIDES = (("1", "line end on side 1 (the B end of the span before the tower)"),
          ("2", "line end on side 2 (the A end of the span after the tower)"))


def tower_variables(physics, config: dict) -> list[Variable]:
    """Inputs F1_x..F2_z [N], outputs u, v, w and their rates and accelerations, then the
    parameters of ``galloping.tower.TowerParameters``, with the defaults of a tower between
    two default spans (``TowerParameters.for_spans()``: their static forces and stiffness)."""
    p = T.TowerParameters.for_spans()   # a tower between two default spans
    ranges = T.TOWER_RANGES
    V = []
    for side, text in _SIDES:
        for axis, word in _AXES:
            V.append(Variable(f"F{side}_{axis}", "input", "N",
                              f"Force of the {text} on the tower top, {word}",
                              float(getattr(p, f"F{side}_{axis}_static"))))
    # depends_on (docs/MODEL.md s.10.1): displacement and velocity are state; the
    # acceleration (load - c u' - k u)/mass takes the forces of its own axis, both sides
    for suffix, unit, word in (("", "m", "Displacement"), ("_dot", "m/s", "Velocity"),
                               ("_ddot", "m/s2", "Acceleration")):
        for comp, (axis, text) in zip("uvw", _AXES):
            forces = tuple(f"F{side}_{axis}" for side, _ in _SIDES) if suffix == "_ddot" else ()
            V.append(Variable(f"{comp}{suffix}", "output", unit,
                              f"{word} of the tower top, {text}, from its static position",
                              depends_on=forces))
    words = {"mass": ("kg", "Modal mass of the tower-top mode"),
             "f": ("Hz", "Natural frequency of the tower-top mode"),
             "xi": ("1", "Damping ratio of the tower-top mode")}
    for f in fields(T.TowerParameters):
        head, _, axis = f.name.partition("_")
        if head in words:
            unit, text = words[head]
            word = dict(_AXES)[axis]
            V.append(Variable(f.name, "parameter", unit, f"{text}, {word}",
                              float(getattr(p, f.name)), minimum=ranges[f.name].minimum,
                              maximum=ranges[f.name].maximum))
        elif f.name.startswith("line_stiffness_"):
            word = dict(_AXES)[f.name[-1]]
            V.append(Variable(f.name, "parameter", "N/m",
                              f"Stiffness of the attached line ends against the tower's own "
                              f"displacement, {word} (-dF/du, summed over the ends): predicts "
                              "the line force within a step for a stable coupling (default: two default "
                              "spans; 0: forces held)", float(getattr(p, f.name)),
                              minimum=ranges[f.name].minimum, maximum=ranges[f.name].maximum))
        else:  # F1_x_static ...
            side, axis = f.name[1], f.name[3]
            V.append(Variable(f.name, "parameter", "N",
                              f"Static value of input F{side}_{axis}: the tower responds to the "
                              "change of the force from it (default: a default span at rest)",
                              float(getattr(p, f.name)), minimum=ranges[f.name].minimum,
                              maximum=ranges[f.name].maximum))
    check_order(V, T.INPUT_NAMES, T.OUTPUT_NAMES)
    return V


#: Largest |input force| [N] (a conductor's breaking load is below 1e6 N; the static
#: forces' range is the same).
INPUT_FORCE_MAX = 1e9


class TowerAdapter(CoreSlave):
    """FMI 2.0 co-simulation slave of one tower top."""

    def create_model(self):
        params = T.TowerParameters(**{f.name: self.value(f.name) for f in fields(T.TowerParameters)})
        model = T.TowerModel(params)
        self.state = model.initial_state()
        return model

    def on_instantiate(self):
        self.state = np.zeros(6)

    def update_outputs(self):
        if self._input_violation() is None:   # else kept: the next step refuses the inputs
            self.outputs[:] = self.model.outputs(self.state, self.inputs)

    def _input_violation(self) -> str | None:
        """None, or the first input force that is not finite or beyond INPUT_FORCE_MAX."""
        for name, value in zip(T.INPUT_NAMES, self.inputs.tolist()):
            if not math.isfinite(value):
                return f"input {name} = {value!r}: must be finite"
            if abs(value) > INPUT_FORCE_MAX:
                return f"input {name} = {value!r}: must be in [{-INPUT_FORCE_MAX:g}, {INPUT_FORCE_MAX:g}] N"
        return None

    def advance(self, time, step):
        forces = self.inputs
        total = float(abs(forces).max())
        if not total <= INPUT_FORCE_MAX:   # one test for all six (NaN fails it too)
            return self._input_violation() or "an input force is out of its range"
        before = self.state.copy()
        self.model.advance(self.state, forces, step)
        if not math.isfinite(float(self.state.sum())):
            self.state[:] = before
            return ("the tower state is no longer finite: the input forces are too large "
                    f"for the modal masses (largest |input| = {float(abs(forces).max()):.3g} N); "
                    "the state is kept at the last good point")
        self.update_outputs()
        return None

    def model_state(self) -> list:
        return self.state.tolist()

    def restore_model_state(self, data):
        self.state = np.array(data, dtype=float)
        self.update_outputs()


SPEC = FmuSpec(
    name="Tower", module="tower", adapter="TowerAdapter",
    description=("Top of a steel lattice transmission tower as three modal mass-spring-dampers "
                 "(longitudinal, vertical, transverse) driven by the change of the forces of up "
                 "to two line ends from their static values; outputs connect directly to a "
                 "GallopingLine's support inputs."),
    variables=tower_variables,
    documentation=(("Equations", "For each direction d in (x, y, z):\n"
                    "  mass_d u_d'' + 2 xi_d mass_d (2 pi f_d) u_d' + mass_d (2 pi f_d)^2 u_d\n"
                    "      = (F1_d + F2_d) - (F1_d_static + F2_d_static)\n"
                    "Within a step the load is predicted as F_n - line_stiffness_d (u_d(t) - u_d,n) "
                    "(0: held). Set line_stiffness_x to EA/L_e per attached span (the line's "
                    "longitudinal stiffness): a held line force adds a negative damping "
                    "line_stiffness h / 2 that exceeds the tower's damping at steps above ~7 ms "
                    "for the default span; converged results do not depend on it.\n"
                    "(u, v, w) = (u_x, u_y, u_z). Forces are held constant over a communication "
                    "step and the step is the exact solution of the linear equation for that "
                    "constant force (no internal step). A tower at the end of a line section "
                    "leaves the unused side's inputs at their static values.\n"
                    "Connections for a span between towers A and B:\n"
                    "  line.FA_x -> towerA.F2_x (y, z likewise), towerA.u -> line.uA,\n"
                    "  towerA.v -> line.vA, towerA.v_dot -> line.vA_dot, towerA.v_ddot -> line.vA_ddot\n"
                    "  (w likewise), and line.FB_* -> towerB.F1_*, towerB.* -> line.*B.\n"
                    "The static values default to the forces of a default GallopingLine at rest; "
                    "set them to your line's static FA_*/FB_* (galloping.static.static_support_forces) "
                    "so that the system at zero wind stays at rest."),),
    default_experiment=(0.0, 600.0, 0.01))
TowerAdapter.spec = SPEC
