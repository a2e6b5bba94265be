"""GallopingLine: the FMU of one galloping iced span, a thin declaration over the core.

Its variables (``line_variables``), its model (``galloping.GallopingModel`` made from the
parameter values) and its step (one compiled call that checks the inputs, advances,
rolls back on failure and writes the outputs). Registration, value access, the FMU
state and the status mapping are the core's (``core.py``).
"""
from __future__ import annotations

import warnings

import numpy as np

from pythonfmu.enums import Fmi2Status

from .core import CoreSlave, FmuSpec
from .physics import galloping
from .variables import ArrayVariable, Variable, check_order


def line_variables(physics, config: dict, start_amplitude: float = 0.01) -> list[Variable]:
    """All variables of a GallopingLine FMU with ``config['n_modes']`` modes per direction.

    ``physics`` (the galloping package) gives the defaults (``LineParameters``) and the
    ranges (``LINE_RANGES``); the initial conditions default to ``start_amplitude`` [m] on
    q_v1, q_v2, q_w1, q_w2 and 0 elsewhere.
    """
    n_modes = int(config["n_modes"])
    p = physics.LineParameters(n_modes=n_modes)
    ranges = physics.parameters.LINE_RANGES

    def low(name):
        return ranges[name].minimum
    N = n_modes
    V = []
    add = V.append
    # -- inputs (kernel order: galloping.model.INPUT_NAMES) --------------------------------
    add(Variable("U", "input", "m/s", "Mean wind speed normal to the span, toward +z (>= 0)", 5.0))
    for end, x in (("A", "x = 0"), ("B", "x = l")):
        add(Variable(f"u{end}", "input", "m", f"Longitudinal displacement of support {end} ({x}), +x", 0.0))
        add(Variable(f"v{end}", "input", "m", f"Vertical displacement of support {end} ({x}), +y up", 0.0))
        add(Variable(f"w{end}", "input", "m", f"Horizontal displacement of support {end} ({x}), +z downwind", 0.0))
    for order, unit, word in (("dot", "m/s", "velocity"), ("ddot", "m/s2", "acceleration")):
        for end in ("A", "B"):
            for comp, axis in (("v", "+y up"), ("w", "+z downwind")):
                add(Variable(f"{comp}{end}_{order}", "input", unit,
                             f"Optional {word} of support {end} along {axis} (0: quasi-static "
                             f"support motion without this term)", 0.0))
    # -- outputs (kernel order: galloping.model.output_names) ------------------------------
    # depends_on: the inputs each output depends on at a communication point (docs/MODEL.md
    # s.7; galloping/kernel/equations.py outputs_in): the modal coordinates are state; the
    # span displacements carry the quasi-static support field v_s, w_s (s.7.2); tau and the
    # longitudinal forces H + tau the support displacements (s.7.1); the transverse
    # reactions the accelerations of rhs(s, u), thus U, the displacements and rates, and
    # the support accelerations of their own direction only (s.7.3: m (q_v'' + e_r cos0
    # q_th'') is the in-plane modal equation's right-hand side, which holds vA_ddot and
    # vB_ddot but not w's; z likewise); T_A, T_B all of them; alpha_l2 the relative wind
    # at midspan, U and the support rates (s.6, s.7.2).
    inputs = tuple(v.name for v in V)
    support = ("uA", "vA", "wA", "uB", "vB", "wB")
    transverse = {axis: tuple(n for n in inputs if not n.endswith("_ddot") or n[0] == comp)
                  for axis, comp in (("y", "v"), ("z", "w"))}
    support_field = {"v": ("vA", "vB"), "w": ("wA", "wB"), "theta": ()}
    for d, unit, word in (("v", "m", "in-plane (+y up)"), ("w", "m", "out-of-plane (+z downwind)"),
                          ("theta", "rad", "torsional (radians, +: ice turns up)")):
        for k in range(1, N + 1):
            add(Variable(f"q_{d}{k}", "output", unit, f"Modal coordinate of the {word} sine mode {k}",
                         depends_on=()))
    where = {"l4": "x = l/4", "l2": "x = l/2", "3l4": "x = 3l/4", "probe": "x = x_probe"}
    for d, unit, word in (("v", "m", "In-plane displacement (+y up)"),
                          ("w", "m", "Out-of-plane displacement (+z downwind)"),
                          ("theta", "rad", "Torsion angle (radians)")):
        for key, text in where.items():
            add(Variable(f"{d}_{key}", "output", unit,
                         f"{word} at {text}, from the static configuration, support motion included",
                         depends_on=support_field[d]))
    add(Variable("tau", "output", "N", "Dynamic tension increment (uniform along the span)",
                 depends_on=support))
    add(Variable("T_A", "output", "N", "Total conductor tension at support A", depends_on=inputs))
    add(Variable("T_B", "output", "N", "Total conductor tension at support B", depends_on=inputs))
    for end, sense in (("A", "pulls A toward the span"), ("B", "pulls B toward the span")):
        for axis, text in (("x", "along +x"), ("y", "along +y (up)"), ("z", "along +z (downwind)")):
            add(Variable(f"F{end}_{axis}", "output", "N",
                         f"Force of the conductor on support {end} {text}; it {sense}",
                         depends_on=support if axis == "x" else transverse[axis]))
    add(Variable("alpha_l2", "output", "rad",
                 "Angle of attack at midspan, deviation from theta0 (radians)",
                 depends_on=("U", "vA_dot", "wA_dot", "vB_dot", "wB_dot")))
    # -- outputs for the towers' prediction (galloping.model.REPORTED_OUTPUT_NAMES) ----------
    for end in ("A", "B"):
        add(Variable(f"u{end}_reported", "output", "m",
                     f"Longitudinal support displacement u{end} at which the outputs were computed "
                     f"(the input held in the step): for the towers' prediction of F{end}_x",
                     depends_on=(f"u{end}",)))
    add(Variable("K_x", "output", "N/m", "Axial stiffness EA/L_e of the span against a support's "
                 "longitudinal motion (-dFA_x/duA = dFA_x/duB): for the towers' prediction",
                 depends_on=()))
    add(Variable("t_out", "output", "s", "Time of the communication point the outputs belong to "
                 "(for the towers' t1_forces, t2_forces)", depends_on=()))
    # -- parameters ------------------------------------------------------------------------
    par = [
        ("H", "N", "Horizontal static tension"),
        ("l", "m", "Span length between level supports"),
        ("m", "kg/m", "Mass per unit length of the iced conductor"),
        ("E", "Pa", "Young's modulus of the conductor"),
        ("A", "m2", "Conductor cross-section area"),
        ("GJ", "N.m2/rad", "Torsional stiffness"),
        ("I", "kg.m", "Mass moment of inertia per unit length about the conductor axis"),
        ("theta0", "rad", "Static ice angle above the upwind horizontal (radians; 40 deg = 0.6981)"),
        ("rho_a", "kg/m3", "Air density"),
        ("g", "m/s2", "Gravitational acceleration"),
        ("D", "m", "Bare conductor diameter (default LGJ-400/35; not given by the paper)"),
        ("e_r", "m", "Eccentricity of the iced mass centre (calibrated default; < sqrt(I/m))"),
    ]
    for name, unit, text in par:
        add(Variable(name, "parameter", unit, text, float(getattr(p, name)), allowed=ranges[name]))
    add(Variable("R_c", "parameter", "m", "Aerodynamic arm of the torsional rate in the relative "
                 "wind (default D/2: follows D unless R_c itself is set)", float(p.R_c_effective),
                 allowed=ranges["R_c"]))
    for d, word in (("v", "in-plane"), ("w", "out-of-plane"), ("theta", "torsional")):
        for k in range(1, max(2, N) + 1):
            extra = " (unused: this FMU has 1 mode per direction)" if k > N else ""
            add(Variable(f"xi_{d}{k}", "parameter", "1", f"Modal damping ratio of {word} mode {k}{extra}",
                         p.damping_ratio(d, k), allowed=ranges[f"xi_{d}"]))
    units = ("1", "1/rad", "1/rad2", "1/rad3")
    for c, word in (("y", "C_y (in-plane force)"), ("z", "C_z (out-of-plane force)"),
                    ("M", "C_M (moment)")):
        for i in range(4):
            add(Variable(f"r_{c}{i}", "parameter", units[i],
                         f"Coefficient of alpha^{i} in {word}; calibrated default, see documentation",
                         float(getattr(p.aero, f"r_{c}{i}")),
                         allowed=physics.parameters.AERO_RANGE))
    add(Variable("x_probe", "parameter", "m", "Position of the probe outputs along the span (0..l)",
                 float(p.x_probe), allowed=ranges["x_probe"]))
    add(Variable("n_quad", "parameter", None, "Gauss-Legendre points of the aerodynamic integrals "
                 f"(>= {low('n_quad')}; default max(16, 6 N) = {p.quadrature_points} for N = {N})",
                 p.quadrature_points, kind="Integer", allowed=ranges["n_quad"]))
    add(Variable("max_internal_step", "parameter", "s", "Largest internal RK4 step (also capped at "
                 "0.25/lambda_max, the largest eigenvalue magnitude of the coupled linearisation at the "
                 "current wind speed); "
                 "each communication step is cut into equal sub-steps",
                 float(p.max_internal_step), allowed=ranges["max_internal_step"]))
    add(Variable("alpha_fit_max", "parameter", "rad", "Largest alpha (either sign) at which the cubic "
                 "fit of C_y, C_z, C_M applies (for a fitted table: its angle range); beyond it the "
                 "coefficients blend into the bare conductor's drag (documentation s.6.1)",
                 float(p.alpha_fit_max), allowed=ranges["alpha_fit_max"]))
    add(Variable("alpha_blend", "parameter", "rad", "Width of the blend (quintic smoothstep) from "
                 "the cubic fit to the drag along the relative wind beyond alpha_fit_max",
                 float(p.alpha_blend), allowed=ranges["alpha_blend"]))
    add(Variable("C_D0", "parameter", "1", "Drag coefficient of the bare conductor along the "
                 "relative wind, beyond alpha_fit_max + alpha_blend (IEC 60826, EN 50341-1: 1.0)",
                 float(p.C_D0), allowed=ranges["C_D0"]))
    for d, unit in (("v", "m"), ("w", "m"), ("theta", "rad")):
        for k in range(1, N + 1):
            start = start_amplitude if d in ("v", "w") and k <= 2 else 0.0
            add(Variable(f"q_{d}{k}_start", "parameter", unit, f"Initial value of q_{d}{k}", start))
    check_order(V, physics.INPUT_NAMES,
                physics.output_names(N) + list(physics.model.REPORTED_OUTPUT_NAMES))
    return V


class GallopingLineAdapter(CoreSlave):
    """FMI 2.0 co-simulation slave of one galloping span (docs/MODEL.md s.3-7)."""

    def on_instantiate(self):
        self.n_modes = int(self.config["n_modes"])
        # the kernel's outputs, then the reported ones (galloping.model.REPORTED_OUTPUT_NAMES)
        n = len(galloping.output_names(self.n_modes))
        self._kernel_outputs, self._reported = self.outputs[:n], self.outputs[n:]
        self.kernel_library = self.carried_kernel_library()
        # build the default model now: this loads (or compiles) the kernel at
        # instantiation, so that the first doStep is not slow
        self.model = galloping.GallopingModel(self._parameters(), self.kernel_library)
        self.log_kernel(self.model)
        self.state = self._initial_state()
        self.model.warm_up()
        self.model.outputs(self.state, self.inputs, self._kernel_outputs)
        self.model.reported_outputs(self.inputs, self.time, self._reported)

    def _parameters(self):
        """LineParameters from the current parameter values (not yet validated); R_c
        follows D (D/2) unless the importer set it."""
        values = {v.name: self.value(v.name) for v in self.variables if v.causality == "parameter"}
        return galloping.LineParameters.from_variables(values, self.n_modes,
                                                       r_c_follows_d=not self.was_set("R_c"))

    def _initial_state(self) -> np.ndarray:
        """From the q_*_start parameters; ParameterError for a value that is not finite or
        beyond the model's limits (galloping.line_rules.initial_value_rules)."""
        names = galloping.coordinate_names(self.n_modes)
        values = {"l": self.model.params.l, **{f"{n}_start": self.value(f"{n}_start") for n in names}}
        galloping.parameters.check_rules(galloping.line_rules.initial_value_rules(self.n_modes),
                                         values)
        return self.model.initial_state({n: values[f"{n}_start"] for n in names})

    def create_model(self):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", galloping.parameters.ShallowCableWarning)
            params = self._parameters().validate()
            # (the model validates again: its warning is the same, and not shown twice)
            model = (self.model if params == self.model.params
                     else galloping.GallopingModel(params, self.kernel_library))
        for warning in caught[:1]:
            self.log(f"{self.spec.name}: {warning.message}", status=Fmi2Status.warning)
        self.model = model
        self._flat[self._vr["R_c"]] = params.R_c_effective   # getReal shows the arm in use
        self.state = self._initial_state()
        return model

    def update_outputs(self):
        # inputs out of range (the next step refuses them by name): the outputs stay as
        # they were, finite, instead of following absurd support motion to inf
        if self.model.inputs_ok(self.inputs):
            self.model.outputs(self.state, self.inputs, self._kernel_outputs)
            self.model.reported_outputs(self.inputs, self.time, self._reported)

    def model_state(self) -> list:
        return self.state.tolist()

    def restore_model_state(self, data):
        self.state = np.array(data, dtype=float)
        self.update_outputs()

    def advance(self, time, step):
        # hot path: a single compiled call checks the inputs, advances, rolls back on
        # failure and writes the outputs (GallopingModel.step_for_master)
        status = self.model.step_for_master(self.state, self.inputs, step, self._kernel_outputs)
        if status:
            return self.model.refusal(status, self.state, self.inputs, step)
        self.model.reported_outputs(self.inputs, time + step, self._reported)
        return None


EQUATIONS = """Static catenary y0(x) under m g; effective length L_e = int (1 + y0_x^2)^(3/2) dx.
Fields v, w, theta = sum_k q_k sin(k pi x / l) (k = 1..N) plus the quasi-static support field.
Dynamic tension  tau = (EA/L_e) [ uB - uA + sum c_k q_vk + 1/2 sum kap_k (q_vk^2 + q_wk^2) ].
Per mode j (3x3 constant mass block with the eccentric coupling m e_r cos/sin theta0):
  (m l/2)(q_vj'' + e_r cos theta0 q_thj'') = -(H + tau) kap_j q_vj - tau c_j + Q_vj - D_vj
  (m l/2)(q_wj'' + e_r sin theta0 q_thj'') = -(H + tau) kap_j q_wj + Q_wj - D_wj
  (I l/2) q_thj'' + (m l/2) e_r (cos theta0 q_vj'' + sin theta0 q_wj'') = -GJ kap_j q_thj + Q_thj - D_thj
Quasi-steady aerodynamics at Gauss-Legendre points: V_y = v_t + R_c theta_t, V_z = U - w_t,
alpha = theta - atan2(V_y, V_z), C = r0 + r1 alpha + r2 alpha^2 + r3 alpha^3 for |alpha| <= alpha_fit_max;
beyond it C blends (quintic smoothstep over alpha_blend) into the drag of the bare conductor along
the relative wind, C_y = -C_D0 V_y/U_r, C_z = C_D0 V_z/U_r, C_M = 0 (still air, reversed flow).
F_v = 1/2 rho_a U_r^2 D C_y, F_w = 1/2 rho_a U_r^2 D C_z, M = 1/2 rho_a U_r^2 D^2 C_M.
Modal viscous damping D = 2 xi omega (mass) q'. Support forces: F_x = +-(H + tau); the transverse
components from the equilibrium of the whole span (inertia, damping, aerodynamic and weight
loads integrated along it), exact for the static catenary at any N.
Integration: classical RK4 with equal sub-steps no longer than max_internal_step inside each
communication step."""

AERO_NOTE = """The paper gives neither the conductor diameter, nor the ice eccentricity, nor its nine
aerodynamic fitting coefficients. The defaults are a calibrated set: D = 26.82 mm (LGJ-400/35,
whose area matches Table 1), e_r = 7.5 mm, R_c = D/2, r_y1 = -6, r_y3 = 40, r_z1 = -3,
r_M1 = -6 (all others 0), chosen by a search within physically plausible bounds for the
qualitative behaviour of the paper's Fig. 2. They are not measured data. Replace them with
the r_ parameters, or fit a measured table with galloping.aero.load_coefficient_table
(CSV with alpha or alpha_deg, C_y, C_z, C_M)."""

def line_arrays(config: dict) -> tuple[ArrayVariable, ...]:
    """The FMI 3.0 arrays of the line: its modal coordinates by direction, ``q_v[N]``,
    ``q_w[N]``, ``q_theta[N]`` (docs/MODEL.md s.4.1: the Galerkin trial functions), over the scalar
    outputs q_v1 .. q_vN and so on."""
    N = int(config["n_modes"])
    return tuple(ArrayVariable(f"q_{d}", f"Modal coordinates of the {word} sine modes 1..{N} "
                               f"(the scalars q_{d}1 .. q_{d}{N})",
                               tuple(f"q_{d}{k}" for k in range(1, N + 1)))
                 for d, word in (("v", "in-plane (+y up)"), ("w", "out-of-plane (+z downwind)"),
                                 ("theta", "torsional (radians)")))


SPEC = FmuSpec(
    name="GallopingLine", module="line", adapter="GallopingLineAdapter",
    description=("Galloping of an iced overhead-line span: Galerkin model with coupled "
                 "in-plane, out-of-plane and torsional modes, dynamic tension and "
                 "quasi-steady aerodynamics (see documentation/index.html). Angles in radians."),
    variables=line_variables, config_defaults={"n_modes": 2}, arrays=line_arrays,
    rules=lambda config: (galloping.line_rules.PARAMETER_RULES
                          + galloping.line_rules.initial_value_rules(int(config["n_modes"]))
                          + galloping.line_rules.INPUT_RULES),
    documentation=(("Equations in brief", EQUATIONS),
                   ("Default aerodynamic coefficients and eccentricity", AERO_NOTE)),
    default_experiment=(0.0, 600.0, 0.01))
GallopingLineAdapter.spec = SPEC
