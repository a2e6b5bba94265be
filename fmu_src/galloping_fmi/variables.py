"""The GallopingLine FMU's variables: one table for the registration, the XML units,
the HTML documentation and the README's nomenclature.

Names are a contract (scenarios, SSP files and other people's masters rely on them).
Defaults are read from the physics package's dataclasses, never restated here.
Value references are the positions in :func:`line_variables`; inputs and outputs are
contiguous and in the kernel's order, so the adapter reads and writes them as array views.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: Units used by the FMU: name -> SI base-unit exponents (FMI 2.0 <BaseUnit>).
UNITS = {
    "m": {"m": 1},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "kg/m": {"kg": 1, "m": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "m2": {"m": 2},
    "N.m2/rad": {"kg": 1, "m": 3, "s": -2, "rad": -1},
    "kg.m": {"kg": 1, "m": 1},
    "kg/m3": {"kg": 1, "m": -3},
    "s": {"s": 1},
    "1": {},
    "1/rad": {"rad": -1},
    "1/rad2": {"rad": -2},
    "1/rad3": {"rad": -3},
}
#: Display units offered to importers (unit -> (display name, factor)).
DISPLAY_UNITS = {"rad": ("deg", 180.0 / math.pi)}


@dataclass(frozen=True)
class Variable:
    """One FMU variable. ``kind`` is 'Real' or 'Integer'; ``causality`` 'input',
    'output' or 'parameter'; ``unit`` a key of UNITS (Real only); ``start`` the default
    (inputs and parameters); ``minimum`` an optional lower bound written to the XML."""

    name: str
    causality: str
    unit: str | None
    description: str
    start: float | int | None = None
    kind: str = "Real"
    minimum: float | None = None


def _damping_count(n_modes: int) -> int:
    return max(2, n_modes)


def line_variables(n_modes: int, params, start_amplitude: float = 0.01) -> list[Variable]:
    """All variables of a GallopingLine FMU with n_modes modes per direction.

    ``params`` (a galloping.LineParameters) gives the defaults; the initial conditions
    default to ``start_amplitude`` [m] on q_v1, q_v2, q_w1, q_w2 and 0 elsewhere.
    """
    p = params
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
    for d, unit, word in (("v", "m", "in-plane (+y up)"), ("w", "m", "out-of-plane (+z downwind)"),
                          ("theta", "rad", "torsional (radians, +: ice turns up)")):
        for k in range(1, N + 1):
            add(Variable(f"q_{d}{k}", "output", unit, f"Modal coordinate of the {word} sine mode {k}"))
    where = {"l4": "x = l/4", "l2": "x = l/2", "3l4": "x = 3l/4", "probe": "x = x_probe"}
    for d, unit, word in (("v", "m", "In-plane displacement (+y up)"),
                          ("w", "m", "Out-of-plane displacement (+z downwind)"),
                          ("theta", "rad", "Torsion angle (radians)")):
        for key, text in where.items():
            add(Variable(f"{d}_{key}", "output", unit,
                         f"{word} at {text}, from the static configuration, support motion included"))
    add(Variable("tau", "output", "N", "Dynamic tension increment (uniform along the span)"))
    add(Variable("T_A", "output", "N", "Total conductor tension at support A"))
    add(Variable("T_B", "output", "N", "Total conductor tension at support B"))
    for end, sense in (("A", "pulls A toward the span"), ("B", "pulls B toward the span")):
        for axis, text in (("x", "along +x"), ("y", "along +y (up)"), ("z", "along +z (downwind)")):
            add(Variable(f"F{end}_{axis}", "output", "N",
                         f"Force of the conductor on support {end} {text}; it {sense}"))
    add(Variable("alpha_l2", "output", "rad",
                 "Angle of attack at midspan, deviation from theta0 (radians)"))
    # -- parameters ------------------------------------------------------------------------
    par = [
        ("H", "N", "Horizontal static tension", 0.0),
        ("l", "m", "Span length between level supports", 0.0),
        ("m", "kg/m", "Mass per unit length of the iced conductor", 0.0),
        ("E", "Pa", "Young's modulus of the conductor", 0.0),
        ("A", "m2", "Conductor cross-section area", 0.0),
        ("GJ", "N.m2/rad", "Torsional stiffness", 0.0),
        ("I", "kg.m", "Mass moment of inertia per unit length about the conductor axis", 0.0),
        ("theta0", "rad", "Static ice angle above the upwind horizontal (radians; 40 deg = 0.6981)", None),
        ("rho_a", "kg/m3", "Air density", 0.0),
        ("g", "m/s2", "Gravitational acceleration", 0.0),
        ("D", "m", "Bare conductor diameter (default LGJ-400/35; not given by the paper)", 0.0),
        ("e_r", "m", "Eccentricity of the iced mass centre (calibrated default; < sqrt(I/m))", 0.0),
    ]
    for name, unit, text, lo in par:
        add(Variable(name, "parameter", unit, text, float(getattr(p, name)), minimum=lo))
    add(Variable("R_c", "parameter", "m", "Aerodynamic arm of the torsional rate in the relative "
                 "wind (default D/2 of the default D: set it together with D)", float(p.R_c_effective), minimum=0.0))
    for d, word in (("v", "in-plane"), ("w", "out-of-plane"), ("theta", "torsional")):
        for k in range(1, _damping_count(N) + 1):
            extra = " (unused: this FMU has 1 mode per direction)" if k > N else ""
            add(Variable(f"xi_{d}{k}", "parameter", "1", f"Modal damping ratio of {word} mode {k}{extra}",
                         p.damping_ratio(d, k), minimum=0.0))
    units = ("1", "1/rad", "1/rad2", "1/rad3")
    for c, word in (("y", "C_y (in-plane force)"), ("z", "C_z (out-of-plane force)"),
                    ("M", "C_M (moment)")):
        for i in range(4):
            add(Variable(f"r_{c}{i}", "parameter", units[i],
                         f"Coefficient of alpha^{i} in {word}; calibrated default, see documentation",
                         float(getattr(p.aero, f"r_{c}{i}"))))
    add(Variable("x_probe", "parameter", "m", "Position of the probe outputs along the span (0..l)",
                 float(p.x_probe), minimum=0.0))
    add(Variable("n_quad", "parameter", None, "Gauss-Legendre points of the aerodynamic integrals (>= 4)",
                 int(p.n_quad), kind="Integer"))
    add(Variable("max_internal_step", "parameter", "s", "Largest internal RK4 step (also capped at "
                 "0.25/omega_max); each communication step is cut into equal sub-steps",
                 float(p.max_internal_step)))
    for d, unit in (("v", "m"), ("w", "m"), ("theta", "rad")):
        for k in range(1, N + 1):
            start = start_amplitude if d in ("v", "w") and k <= 2 else 0.0
            add(Variable(f"q_{d}{k}_start", "parameter", unit, f"Initial value of q_{d}{k}", start))
    return V
