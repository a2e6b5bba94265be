"""Parameters of one iced span, with Table 1 of the paper as the default.

Names follow docs/MODEL.md (and so the FMU's variable names). Every quantity is SI;
angles are radians. ``validate()`` is the one place where input is checked: it
raises :class:`ParameterError` whose message names the variable, the value and
the allowed range, e.g. ``D = 0.0: must be in (0, 1] (bare conductor diameter [m])``.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, fields, replace
from typing import Tuple


class ParameterError(ValueError):
    """A parameter is outside its allowed range; the message names it."""

    def __init__(self, name: str, value, rule: str, meaning: str = ""):
        self.name, self.value, self.rule = name, value, rule
        text = f"{name} = {value!r}: {rule}"
        if meaning:
            text += f" ({meaning})"
        super().__init__(text)


@dataclass(frozen=True)
class AeroCoefficients:
    """Cubic fits of the quasi-steady coefficients against the angle of attack (docs/MODEL.md s.6).

    ``C_y = r_y0 + r_y1 a + r_y2 a^2 + r_y3 a^3`` (likewise ``C_z``, ``C_M``), ``a`` the
    deviation [rad] of the angle of attack from the static ice angle ``theta0``.
    The default is the project's calibrated set of docs/MODEL.md s.8: a search
    within physically plausible bounds for the qualitative behaviour of the paper's
    Fig. 2, *not* measured data. Units: ``r_.0`` [-], ``r_.1`` [1/rad], ``r_.2`` [1/rad^2],
    ``r_.3`` [1/rad^3].
    """

    r_y0: float = 0.0
    r_y1: float = -6.0
    r_y2: float = 0.0
    r_y3: float = 40.0
    r_z0: float = 0.0
    r_z1: float = -3.0
    r_z2: float = 0.0
    r_z3: float = 0.0
    r_M0: float = 0.0
    r_M1: float = -6.0
    r_M2: float = 0.0
    r_M3: float = 0.0

    def as_rows(self) -> Tuple[Tuple[float, ...], ...]:
        """The coefficients as ((r_y0..r_y3), (r_z0..r_z3), (r_M0..r_M3))."""
        return tuple(
            tuple(getattr(self, f"r_{c}{i}") for i in range(4)) for c in ("y", "z", "M")
        )

    @classmethod
    def zero(cls, **nonzero: float) -> "AeroCoefficients":
        """All twelve coefficients zero except those given (e.g. ``zero(r_y1=-6.0)``)."""
        values = {f.name: 0.0 for f in fields(cls)}
        values.update(nonzero)
        return cls(**values)


#: Validity range of the aerodynamic fit and the law beyond it (docs/MODEL.md s.6.1):
#: the cubic applies for |alpha| <= alpha_fit_max [rad] (0.8 rad: twice the largest |alpha|,
#: 0.38 rad, on the default limit cycles at U = 1.7..25 m/s), blends over alpha_blend [rad]
#: into the drag of the bare conductor along the relative wind, C_D0 [-] (1.0: the drag
#: factor of conductors in IEC 60826 and EN 50341-1, their clauses on wind loads on
#: conductors).
ALPHA_FIT_MAX_DEFAULT = 0.8
ALPHA_BLEND_DEFAULT = 0.2
C_D0_DEFAULT = 1.0

#: Table 1 damping ratios; for mode k > len(tuple) the last value is used (docs/MODEL.md s.5).
TABLE1_XI_V = (0.01, 0.012)
TABLE1_XI_W = (0.03, 0.036)
TABLE1_XI_THETA = (0.10, 0.12)


@dataclass(frozen=True)
class LineParameters:
    """Everything that defines one span and how it is discretised (docs/MODEL.md s.8).

    Attributes
    ----------
    H : horizontal static tension [N]
    l : span length between the level supports [m]
    m : mass per unit length of the iced conductor [kg/m]
    E : Young's modulus of the conductor [N/m^2]
    A : cross-section area of the conductor [m^2]
    GJ : torsional stiffness [N m^2/rad]
    I : mass moment of inertia per unit length about the conductor axis [kg m]
    theta0 : static ice angle above the upwind horizontal [rad]
    rho_a : air density [kg/m^3]
    g : gravitational acceleration [m/s^2]
    D : bare conductor diameter [m] (LGJ-400/35 by default; not given by the paper)
    e_r : eccentricity of the iced section's mass centre [m] (calibrated default)
    R_c : aerodynamic arm of the torsional rate in the relative wind [m]; None -> D/2
    xi_v, xi_w, xi_theta : modal damping ratios per mode [-] (last value repeats)
    aero : aerodynamic coefficient set
    n_modes : sine modes per direction N [-]
    n_quad : Gauss-Legendre points for the aerodynamic integrals [-]; None ->
        :func:`default_quadrature_points` of n_modes (``quadrature_points``)
    x_probe : position of the probe outputs along the span [m]
    max_internal_step : largest RK4 step [s]; also capped at 0.25/omega_max
    alpha_fit_max : |alpha| [rad] up to which the cubic fit ``aero`` applies (docs/MODEL.md
        s.6.1; for a fitted table, its angle range: ``galloping.aero.FitReport``)
    alpha_blend : width [rad] of the blend from the fit to the drag law beyond it (s.6.1)
    C_D0 : drag coefficient of the bare conductor [-], the law far outside the fit (s.6.1)
    """

    H: float = 30000.0
    l: float = 125.88
    m: float = 2.379
    E: float = 4.78e10
    A: float = 423.24e-6
    GJ: float = 101.0
    I: float = 0.3344e-3
    theta0: float = math.radians(40.0)
    rho_a: float = 1.29
    g: float = 9.81
    D: float = 0.02682
    e_r: float = 0.0075
    R_c: float | None = None
    xi_v: Tuple[float, ...] = TABLE1_XI_V
    xi_w: Tuple[float, ...] = TABLE1_XI_W
    xi_theta: Tuple[float, ...] = TABLE1_XI_THETA
    aero: AeroCoefficients = field(default_factory=AeroCoefficients)
    n_modes: int = 2
    n_quad: int | None = None
    x_probe: float = 40.0
    max_internal_step: float = 0.005
    alpha_fit_max: float = ALPHA_FIT_MAX_DEFAULT
    alpha_blend: float = ALPHA_BLEND_DEFAULT
    C_D0: float = C_D0_DEFAULT

    # -- derived values -------------------------------------------------------------
    @property
    def EA(self) -> float:
        """Axial stiffness E*A [N]."""
        return self.E * self.A

    @property
    def R_c_effective(self) -> float:
        """Aerodynamic arm [m]: R_c, or D/2 when R_c is None."""
        return 0.5 * self.D if self.R_c is None else self.R_c

    @property
    def quadrature_points(self) -> int:
        """Gauss-Legendre points [-]: n_quad, or default_quadrature_points(n_modes) when
        n_quad is None."""
        return default_quadrature_points(self.n_modes) if self.n_quad is None else int(self.n_quad)

    @property
    def end_slope_squared(self) -> float:
        """y0_x^2 at the supports [-]: sinh(m g l / (2 H))^2, the largest value along the
        catenary (docs/MODEL.md s.2 assumes it is << 1)."""
        return math.sinh(self.m * self.g * self.l / (2.0 * self.H)) ** 2

    def damping_ratio(self, direction: str, k: int) -> float:
        """Damping ratio of mode k (1-based) for direction 'v', 'w' or 'theta' [-]."""
        values = {"v": self.xi_v, "w": self.xi_w, "theta": self.xi_theta}[direction]
        return float(values[min(k, len(values)) - 1])

    def with_changes(self, **changes) -> "LineParameters":
        """A copy with some fields replaced (aerodynamic ones by their r_ names too)."""
        aero_changes = {k: changes.pop(k) for k in list(changes) if k.startswith("r_")}
        if aero_changes:
            changes["aero"] = replace(changes.get("aero", self.aero), **aero_changes)
        return replace(self, **changes)

    # -- as the FMU's variables ---------------------------------------------------------
    def as_variables(self) -> dict:
        """The parameter values under the FMU's variable names (the one mapping between
        this class and a GallopingLine FMU's parameters): the scalars, R_c in use,
        xi_<d><k> for k = 1..max(2, N), r_<c><i>, x_probe, n_quad in use,
        max_internal_step. The inverse of :meth:`from_variables`."""
        values = {name: float(getattr(self, name)) for name in _SCALAR_VARIABLES}
        values["R_c"] = float(self.R_c_effective)
        values.update({f"xi_{d}{k}": float(self.damping_ratio(d, k))
                       for d in ("v", "w", "theta") for k in range(1, max(2, self.n_modes) + 1)})
        values.update({f.name: float(getattr(self.aero, f.name)) for f in fields(AeroCoefficients)})
        values["n_quad"] = self.quadrature_points
        return values

    @classmethod
    def from_variables(cls, values, n_modes: int, r_c_follows_d: bool = False) -> "LineParameters":
        """LineParameters (not validated) from FMU variable values (a mapping with every
        name of :meth:`as_variables`); ``r_c_follows_d``: R_c = D/2 (the importer did not
        set R_c)."""
        nd = max(2, int(n_modes))
        scalars = {name: values[name] for name in _SCALAR_VARIABLES + ("R_c", "n_quad")}
        if r_c_follows_d:
            scalars["R_c"] = None
        return cls(**scalars, n_modes=int(n_modes),
                   xi_v=tuple(values[f"xi_v{k}"] for k in range(1, nd + 1)),
                   xi_w=tuple(values[f"xi_w{k}"] for k in range(1, nd + 1)),
                   xi_theta=tuple(values[f"xi_theta{k}"] for k in range(1, nd + 1)),
                   aero=AeroCoefficients(**{f.name: values[f.name] for f in fields(AeroCoefficients)}))

    # -- checks ---------------------------------------------------------------------
    def validate(self) -> "LineParameters":
        """Check every field against :data:`LINE_RANGES` and the aerodynamic coefficients
        against :data:`AERO_RANGE`, then the rules that depend on other fields
        (``galloping.line_rules.PARAMETER_RULES``: ``e_r < sqrt(I/m)``, ``x_probe <= l``,
        the shallow-cable bound on ``H``, which warns with :class:`ShallowCableWarning`
        before it refuses); raise ParameterError naming the first bad one. Returns self so
        that ``LineParameters(...).validate()`` can be chained."""
        for name, allowed in LINE_RANGES.items():
            if name in ("xi_v", "xi_w", "xi_theta"):
                values = getattr(self, name)
                if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
                    raise ParameterError(name, values, "must be a sequence of damping ratios "
                                         "(one per mode, the last repeats), e.g. (0.01,)",
                                         allowed.meaning)
                if len(values) == 0:
                    raise ParameterError(name, values, "needs at least one damping ratio")
                for k, xi in enumerate(values, start=1):
                    allowed.check(f"{name}{k}", xi)
            elif not (name in _OPTIONAL and getattr(self, name) is None):
                allowed.check(name, getattr(self, name))
        for name, value in zip((f.name for f in fields(AeroCoefficients)),
                               (getattr(self.aero, f.name) for f in fields(AeroCoefficients))):
            AERO_RANGE.check(name, value)
        from .line_rules import PARAMETER_RULES   # (it imports this module's constants)
        check_rules(PARAMETER_RULES, {f.name: getattr(self, f.name) for f in fields(self)
                                      if f.name in _RULE_FIELDS}, ShallowCableWarning)
        return self


def check_fields(obj, ranges) -> None:
    """Check the fields of ``obj`` named by ``ranges`` ({field name: :class:`Range`}, in
    order) against their ranges; ParameterError naming the first bad one."""
    for name, allowed in ranges.items():
        allowed.check(name, getattr(obj, name))


def check_rules(rules, values, warning_class=UserWarning) -> None:
    """Check ``rules`` (galloping.rules.Rule) in order on ``values`` (name -> value): raise
    ParameterError with the first refusal's words, warn (``warning_class``) for the others."""
    for rule in rules:
        words = rule.violation(values)
        if words is None:
            continue
        if rule.refuses(values):
            raise ParameterError(rule.name, values[rule.name], words, rule.meaning)
        warnings.warn(warning_class(words), stacklevel=3)


@dataclass(frozen=True)
class Range:
    """An allowed range of one parameter: the one source for ``validate()`` and for the
    FMU's ``min``/``max`` attributes. Bounds are inclusive unless ``exclusive_minimum``;
    ``integer`` demands a whole number; ``meaning`` ends with the unit in brackets."""

    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    integer: bool = False
    meaning: str = ""
    words: str = ""

    def rule(self) -> str:
        """The range in words, e.g. 'must be > 0' or 'must be in [-pi, pi] rad'."""
        if self.words:
            return self.words
        lo, hi = self.minimum, self.maximum
        if lo is not None and hi is not None:
            return f"must be in {'(' if self.exclusive_minimum else '['}{lo:g}, {hi:g}]"
        if lo is not None:
            return f"must be {'>' if self.exclusive_minimum else '>='} {lo:g}"
        if hi is not None:
            return f"must be <= {hi:g}"
        return "must be finite"

    def check(self, name: str, value) -> None:
        """Raise ParameterError(name, value, rule, meaning) unless value is in the range."""
        if self.integer:
            if isinstance(value, bool) or not _is_number(value) or not float(value).is_integer():
                raise ParameterError(name, value, "must be an integer", self.meaning)
        require_finite(name, value, self.meaning)
        v = float(value)
        lo, hi = self.minimum, self.maximum
        below = lo is not None and (v <= lo if self.exclusive_minimum else v < lo)
        if below or (hi is not None and v > hi):
            raise ParameterError(name, value, self.rule(), self.meaning)


#: The float fields that are FMU variables of the same name (as_variables, from_variables).
_SCALAR_VARIABLES = ("H", "l", "m", "E", "A", "GJ", "I", "theta0", "rho_a", "g", "D", "e_r",
                     "x_probe", "max_internal_step", "alpha_fit_max", "alpha_blend", "C_D0")
#: The fields the dependent rules (galloping.line_rules) read.
_RULE_FIELDS = ("H", "l", "m", "g", "I", "e_r", "x_probe")
_OPTIONAL = ("R_c", "n_quad")   # None: derived from other fields (R_c_effective, quadrature_points)

#: Shallow-cable validity (docs/MODEL.md s.2): the end slope squared y0_x^2 above which
#: validate() warns (sag/span about 5.6 %) and above which it rejects H (sag/span about 12 %).
SHALLOW_CABLE_SLOPE2_WARN = 0.05
SHALLOW_CABLE_SLOPE2_MAX = 0.25

#: Default Gauss-Legendre points: QUADRATURE_POINTS_PER_MODE per mode, at least
#: QUADRATURE_POINTS_MIN (docs/MODEL.md s.6, convergence table in docs/).
QUADRATURE_POINTS_MIN = 16
QUADRATURE_POINTS_PER_MODE = 6


def default_quadrature_points(n_modes: int) -> int:
    """Gauss-Legendre points for N modes: max(16, 6 N). The integrands phi_j F(x) carry
    harmonics up to about 6N (a cubic coefficient of the angle of attack times the dynamic
    pressure); measured on limit cycles of N = 1..8 at U = 5..25 m/s, this rule keeps the
    modal aerodynamic forces within 4e-6 of a 128-point quadrature (docs/MODEL.md s.6)."""
    return max(QUADRATURE_POINTS_MIN, QUADRATURE_POINTS_PER_MODE * int(n_modes))


class ShallowCableWarning(UserWarning):
    """The static tension is low enough that the shallow-cable model loses accuracy."""


def _is_number(value) -> bool:
    try:
        float(value)
        return True
    except (TypeError, ValueError):
        return False


#: Largest N and n_quad: beyond them the model's matrices grow past any useful size
#: (the paper uses N = 2; the quadrature table of the README ends at N = 8).
MAX_MODES = 64
MAX_QUADRATURE_POINTS = 4096

#: Allowed ranges of LineParameters' fields (xi_*: every entry of the tuple). The upper
#: bounds of e_r (sqrt(I/m)) and x_probe (l) depend on other fields: validate() checks
#: those two itself.
LINE_RANGES = {
    "H": Range(0.0, 1e7, exclusive_minimum=True, meaning="horizontal static tension [N]"),
    "l": Range(1.0, 5000.0, meaning="span length [m]"),
    "m": Range(0.01, 1000.0, meaning="mass per unit length [kg/m]"),
    "E": Range(1e6, 1e13, meaning="Young's modulus [N/m^2]"),
    "A": Range(1e-8, 1.0, meaning="conductor cross-section [m^2]"),
    "GJ": Range(0.0, 1e9, exclusive_minimum=True, meaning="torsional stiffness [N m^2/rad]"),
    "I": Range(0.0, 100.0, exclusive_minimum=True,
               meaning="mass moment of inertia per unit length [kg m]"),
    "theta0": Range(-math.pi, math.pi, meaning="static ice angle [rad]",
                    words="must be in [-pi, pi] rad"),
    "rho_a": Range(0.0, 10.0, meaning="air density [kg/m^3]"),
    "g": Range(0.0, 100.0, exclusive_minimum=True, meaning="gravitational acceleration [m/s^2]"),
    "D": Range(0.0, 1.0, exclusive_minimum=True, meaning="bare conductor diameter [m]"),
    "e_r": Range(0.0, meaning="eccentricity of the iced section [m]"),
    "R_c": Range(0.0, 1.0, meaning="aerodynamic arm [m]"),
    "xi_v": Range(0.0, 10.0, meaning="modal damping ratio [-]"),
    "xi_w": Range(0.0, 10.0, meaning="modal damping ratio [-]"),
    "xi_theta": Range(0.0, 10.0, meaning="modal damping ratio [-]"),
    "n_modes": Range(1, MAX_MODES, integer=True, meaning="sine modes per direction"),
    "n_quad": Range(4, MAX_QUADRATURE_POINTS, integer=True, meaning="Gauss-Legendre points"),
    "x_probe": Range(0.0, meaning="probe position along the span [m]"),
    "max_internal_step": Range(0.0, 10.0, exclusive_minimum=True,
                               meaning="largest internal RK4 step [s]"),
    "alpha_fit_max": Range(0.0, 10.0, exclusive_minimum=True,
                           meaning="|alpha| up to which the aerodynamic fit applies [rad]"),
    "alpha_blend": Range(0.0, math.pi, exclusive_minimum=True,
                         meaning="width of the blend from the fit to the drag law [rad]"),
    "C_D0": Range(0.0, 3.0, meaning="drag coefficient of the bare conductor [-]"),
}
#: The aerodynamic fitting coefficients r_.. [1/rad^k]: |r| <= this (measured sets are of
#: order 1 to 100; beyond it the quasi-steady forces are no longer meaningful).
AERO_COEFFICIENT_MAX = 1e6


AERO_RANGE = Range(-AERO_COEFFICIENT_MAX, AERO_COEFFICIENT_MAX,
                   meaning="aerodynamic fitting coefficient [1/rad^k]")


def require_finite(name: str, value, meaning: str = "") -> None:
    """Raise ParameterError(name, value, ...) unless value is a finite real number (a bool
    is not); the one finiteness check of every parameter class of the package."""
    if isinstance(value, (bool, str, bytes, bytearray)):   # float("1") works: not a number
        raise ParameterError(name, value, "must be a real number", meaning)
    try:
        ok = math.isfinite(float(value))
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a real number", meaning) from None
    if not ok:
        raise ParameterError(name, value, "must be finite", meaning)
