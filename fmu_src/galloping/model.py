"""The steppable galloping-line model: Galerkin assembly (docs/MODEL.md s.4-5) over the
compiled kernel, with the state as a plain float vector.

>>> model = GallopingModel(LineParameters())
>>> state = model.initial_state({"q_v1": 0.01})
>>> inputs = model.inputs(U=5.0)
>>> model.advance(state, inputs, 0.05)      # in place; returns a status code
0
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np

from .jit import load_kernel
from .parameters import LineParameters
from .static import StaticConfiguration, gauss_legendre, static_configuration

#: Divergence limits: a modal displacement beyond LIMIT_DISPLACEMENT_FRACTION * l, or a
#: torsion coordinate beyond LIMIT_THETA, means the run has left the model's validity.
LIMIT_DISPLACEMENT_FRACTION = 0.5
LIMIT_THETA = 20.0 * math.pi
#: The RK4 step h is also capped so that h |lambda| <= RK4_OMEGA_H_MAX for every eigenvalue
#: lambda of the linearisation at rest, uncoupled (omega of each direction) and coupled
#: (the eccentric mass coupling and the aerodynamic stiffness and damping at the current
#: wind speed U; docs/MODEL.md s.9). RK4 itself is stable up to h |lambda| of about 2.8.
RK4_OMEGA_H_MAX = 0.25
#: Wind speeds [m/s] at which the coupled spectral radius is tabulated (see
#: GallopingModel.internal_step_at); above the last one it is extrapolated proportionally
#: to U (aerodynamic stiffness ~ U^2, aerodynamic damping ~ U).
#: Floor of the RK4 step [s]: below it a step would cost more than 1e5 right-hand sides per
#: simulated second. Where the eigenvalues ask for less (huge aerodynamic coefficients, e_r
#: a hair below sqrt(I/m)) the floor is used; RK4 may then diverge, and the step is refused
#: as diverged instead of hanging the host (``below_step_floor`` says why).
MIN_INTERNAL_STEP = 1e-5
STEP_CAP_WIND_SPEEDS = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0)

INPUT_NAMES = ("U", "uA", "vA", "wA", "uB", "vB", "wB",
               "vA_dot", "wA_dot", "vB_dot", "wB_dot",
               "vA_ddot", "wA_ddot", "vB_ddot", "wB_ddot")

#: Most RK4 sub-steps in one call of advance() or step_for_master() (tens of seconds of
#: CPU at N = 2): a longer step is refused with STATUS_TOO_MANY_SUBSTEPS, not run for hours.
MAX_SUBSTEPS = 10_000_000
STATUS_TOO_MANY_SUBSTEPS = 4   # set here, not by the kernel (0..3 are the kernel's)

STATUS_TEXT = {0: "ok", 1: "the state is no longer finite",
               2: "the state left the model's range",
               3: "an input is not finite or out of its range",
               STATUS_TOO_MANY_SUBSTEPS: f"the step needs more than {MAX_SUBSTEPS} RK4 sub-steps"}


def coordinate_names(n_modes: int) -> list[str]:
    """q_v1..q_vN, q_w1..q_wN, q_theta1..q_thetaN (the order of the state vector)."""
    return [f"q_{d}{k}" for d in ("v", "w", "theta") for k in range(1, n_modes + 1)]


def output_names(n_modes: int) -> list[str]:
    """Names of the entries of :meth:`GallopingModel.outputs`, in order."""
    points = ("l4", "l2", "3l4", "probe")
    return (coordinate_names(n_modes)
            + [f"{f}_{p}" for f in ("v", "w", "theta") for p in points]
            + ["tau", "T_A", "T_B", "FA_x", "FA_y", "FA_z", "FB_x", "FB_y", "FB_z", "alpha_l2"])


def _wind_speed(inputs) -> float:
    """U [m/s] of an input vector for the step cap (0 when not a finite value >= 0: the
    kernel then refuses the step anyway)."""
    U = float(inputs[0])
    return U if U >= 0.0 and math.isfinite(U) else 0.0


def _python(function):
    """The plain Python function behind a numba dispatcher (itself without numba)."""
    return getattr(function, "py_func", function)


class ModelDivergedError(RuntimeError):
    """Raised by :meth:`GallopingModel.simulate` when a step fails."""


@dataclass
class SimulationResult:
    """Time histories: ``time`` [s], ``outputs`` (n_t, n_out) named by ``names``,
    ``states`` (n_t, 6N)."""

    time: np.ndarray
    outputs: np.ndarray
    states: np.ndarray
    names: list

    def __getitem__(self, name: str) -> np.ndarray:
        return self.outputs[:, self.names.index(name)]


class GallopingModel:
    """The Galerkin model of one span for validated parameters.

    Attributes hold the assembled modal quantities (docs/MODEL.md s.4-5): ``kappa`` [1/m],
    ``c`` [-], ``mass_blocks`` (N, 3, 3) [kg, kg m, kg m^2 per metre of span x l/2],
    ``omega_v``, ``omega_w``, ``omega_theta`` [rad/s] (uncoupled linear frequencies),
    ``damping`` (3, N) [N s/m, N s/m, N m s]. ``internal_step`` [s] is the largest RK4
    step; every communication step is cut into equal sub-steps no longer than it.
    """

    def __init__(self, params: LineParameters):
        p = params.validate()
        self.params = p
        self.kernel = load_kernel()
        N = self.n_modes = int(p.n_modes)
        st: StaticConfiguration = static_configuration(p)
        self.static = st
        k = np.arange(1, N + 1, dtype=float)
        half = 0.5 * p.l
        self.kappa = (k * np.pi / p.l) ** 2 * half
        self.c = np.array(st.c, dtype=float)
        EA_Le = p.EA / st.effective_length
        mh, Ih = p.m * half, p.I * half
        self.omega_v = np.sqrt((p.H * self.kappa + EA_Le * self.c**2) / mh)
        self.omega_w = np.sqrt(p.H * self.kappa / mh)
        self.omega_theta = np.sqrt(p.GJ * self.kappa / Ih)
        cos0, sin0 = math.cos(p.theta0), math.sin(p.theta0)
        blocks = np.zeros((N, 3, 3))
        blocks[:, 0, 0] = blocks[:, 1, 1] = mh
        blocks[:, 2, 2] = Ih
        blocks[:, 0, 2] = blocks[:, 2, 0] = mh * p.e_r * cos0
        blocks[:, 1, 2] = blocks[:, 2, 1] = mh * p.e_r * sin0
        self.mass_blocks = blocks
        self.minv = np.ascontiguousarray(np.linalg.inv(blocks))
        xi = np.array([[p.damping_ratio(d, j) for j in range(1, N + 1)]
                       for d in ("v", "w", "theta")])
        self.damping = np.ascontiguousarray(
            2.0 * xi * np.vstack([self.omega_v * mh, self.omega_w * mh, self.omega_theta * Ih]))
        xg, wg = gauss_legendre(p.quadrature_points)
        self.xq = np.ascontiguousarray(xg * p.l)
        self.wq = np.ascontiguousarray(wg * p.l)
        self.phiq = np.ascontiguousarray(np.sin(np.outer(self.xq, k) * np.pi / p.l))
        # int phi_j (1 - x/l) dx = l/(j pi), int phi_j x/l dx = -l cos(j pi)/(j pi)
        self.support_integrals = np.ascontiguousarray(
            np.vstack([p.l / (k * np.pi), -p.l * np.cos(k * np.pi) / (k * np.pi)]))
        self.aero = np.ascontiguousarray(np.array(p.aero.as_rows(), dtype=float))
        self.probe_x = np.array([0.25 * p.l, 0.5 * p.l, 0.75 * p.l, p.x_probe])
        self.probe_phi = np.ascontiguousarray(np.sin(np.outer(self.probe_x, k) * np.pi / p.l))
        # phi_k'(0), phi_k'(l) [1/m]: only for end_slope_reactions (not packed)
        self.dphi_end = np.ascontiguousarray(
            np.vstack([k * np.pi / p.l, k * np.pi / p.l * np.cos(k * np.pi)]))
        K = self.kernel
        P = np.zeros(K.N_PARAMS)
        P[K.P_H], P[K.P_EA_LE], P[K.P_GJ], P[K.P_M] = p.H, EA_Le, p.GJ, p.m
        P[K.P_ER], P[K.P_COS0], P[K.P_SIN0] = p.e_r, cos0, sin0
        P[K.P_RHO], P[K.P_D], P[K.P_RC], P[K.P_L] = p.rho_a, p.D, p.R_c_effective, p.l
        P[K.P_SLOPE_A], P[K.P_SLOPE_B] = st.slope_A, st.slope_B
        P[K.P_LIMIT_DISP], P[K.P_LIMIT_THETA] = LIMIT_DISPLACEMENT_FRACTION * p.l, LIMIT_THETA
        self.P = P
        self.n_states = 6 * N
        self.coordinate_names = coordinate_names(N)
        self.output_names = output_names(N)
        # one packed buffer holds every array the kernel reads (a compiled call with few
        # arguments is cheap from Python); the attributes become views into it
        # (the layout functions run as plain Python here: nothing to compile or load)
        nq = self.wq.shape[0]
        packed = np.zeros(_python(K.packed_size)(N, nq))
        packed[K.M_N], packed[K.M_NQ] = N, nq
        views = _python(K.pack_views)(packed)
        # packed_size and pack_views describe one layout twice: they must end together
        if K.M_HEADER + sum(v.size for v in views) != packed.size:
            raise RuntimeError("kernel.packed_size disagrees with kernel.pack_views")
        arrays = (self.P, self.minv, self.kappa, self.c, self.damping, self.phiq, self.wq,
                  self.xq, self.support_integrals, self.aero, self.probe_phi, self.probe_x)
        if len(views) != len(arrays) or any(v.shape != a.shape for v, a in zip(views, arrays)):
            raise RuntimeError("kernel.pack_views disagrees with the arrays model.py packs")
        for view, array in zip(views, arrays):
            view[...] = array
        (self.P, self.minv, self.kappa, self.c, self.damping, self.phiq, self.wq, self.xq,
         self.support_integrals, self.aero, self.probe_phi, self.probe_x) = views
        self.packed = packed
        self._backup = np.empty(self.n_states)   # step_for_master: the state before the step
        self._master_dt, self._master_U, self._master_substeps = None, None, None   # step_for_master's cache
        self._rhs_args = (self.P, self.minv, self.kappa, self.c, self.damping, self.phiq,
                          self.wq, self.xq, self.support_integrals, self.aero)
        self._out_args = self._rhs_args + (self.probe_phi, self.probe_x)
        omega_max = max(self.omega_v.max(), self.omega_w.max(), self.omega_theta.max())
        self._step_cap_uncoupled = min(p.max_internal_step, RK4_OMEGA_H_MAX / omega_max)
        self.spectral_radius = self._coupled_spectral_radius(STEP_CAP_WIND_SPEEDS)
        self._step_cap_speeds = STEP_CAP_WIND_SPEEDS
        #: largest RK4 step [s] in still air (internal_step_at(0))
        self.internal_step = self.internal_step_at(0.0)

    # -- vectors ----------------------------------------------------------------------
    def initial_state(self, coordinates: Mapping[str, float] | None = None,
                      rates: Mapping[str, float] | None = None) -> np.ndarray:
        """State vector (6N) from {'q_v1': 0.01, ...} [m, rad] and {'q_v1': 0.0} rates."""
        s = np.zeros(self.n_states)
        for values, offset in ((coordinates or {}, 0), (rates or {}, 3 * self.n_modes)):
            for name, value in values.items():
                s[offset + self.coordinate_names.index(name)] = float(value)
        return s

    @staticmethod
    def inputs(U: float = 0.0, **support: float) -> np.ndarray:
        """Input vector from the wind speed U [m/s] and support motion by INPUT_NAMES
        (displacements [m], ``*_dot`` velocities [m/s], ``*_ddot`` accelerations [m/s^2])."""
        u = np.zeros(len(INPUT_NAMES))
        u[0] = U
        for name, value in support.items():
            u[INPUT_NAMES.index(name)] = float(value)
        return u

    # -- physics ----------------------------------------------------------------------
    def rhs(self, state: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """ds/dt of the first-order system (docs/MODEL.md s.3-7)."""
        ds = np.empty(self.n_states)
        work = np.empty((3, self.n_modes))
        self.kernel.rhs(np.ascontiguousarray(state, dtype=float), inputs, *self._rhs_args,
                        ds, work)
        return ds

    def _coupled_spectral_radius(self, speeds) -> np.ndarray:
        """max |lambda| [1/s] of the Jacobian of rhs at rest (zero state and support
        motion) for each wind speed in ``speeds`` [m/s]. At rest the Jacobian is exactly
        J0 + U J1 + U^2 J2 (docs/MODEL.md s.6: the dynamic pressure ~ U^2, the angle of
        attack ~ velocity/U), so three central-difference Jacobians give it at any U."""
        n = self.n_states
        s0 = np.zeros(n)
        delta = 1e-6

        def jac(U):
            u = self.inputs(U)
            J = np.empty((n, n))
            for i in range(n):
                sp, sm = s0.copy(), s0.copy()
                sp[i], sm[i] = delta, -delta
                J[:, i] = (self.rhs(sp, u) - self.rhs(sm, u)) / (2.0 * delta)
            return J
        Ja, Jb, Jc = jac(0.0), jac(1.0), jac(2.0)
        J2 = 0.5 * (Jc - 2.0 * Jb + Ja)
        J1 = Jb - Ja - J2
        radius = np.empty(len(speeds))
        for i, U in enumerate(speeds):
            J = Ja + U * J1 + U * U * J2
            try:
                radius[i] = np.max(np.abs(np.linalg.eigvals(J))) if np.all(np.isfinite(J)) else np.inf
            except np.linalg.LinAlgError:   # no convergence: treat as unbounded (the floor)
                radius[i] = np.inf
        return radius

    def internal_step_at(self, U: float) -> float:
        """Largest RK4 step [s] at wind speed U [m/s]: the smallest of max_internal_step,
        0.25/omega of the fastest uncoupled mode and 0.25/|lambda|max of the coupled
        linearisation at rest (``spectral_radius``, tabulated at STEP_CAP_WIND_SPEEDS and
        interpolated linearly in U; beyond the last speed, proportional to U); never below
        MIN_INTERNAL_STEP."""
        return max(MIN_INTERNAL_STEP, min(self._step_cap_uncoupled, self._coupled_cap(U)))

    def _coupled_cap(self, U: float) -> float:
        speeds, radius = self._step_cap_speeds, self.spectral_radius
        U = U if U >= 0.0 else 0.0   # NaN or negative: the kernel refuses such a step anyway
        if U >= speeds[-1]:
            r = radius[-1] * U / speeds[-1]
        else:
            i = max(bisect.bisect_right(speeds, U) - 1, 0)
            f = (U - speeds[i]) / (speeds[i + 1] - speeds[i])
            r = radius[i] + f * (radius[i + 1] - radius[i])
        r = float(r)
        return RK4_OMEGA_H_MAX / r if math.isfinite(r) and r > 0.0 else 0.0

    def below_step_floor(self, U: float) -> bool:
        """True when the coupled eigenvalues at U [m/s] ask for a step below
        MIN_INTERNAL_STEP (then used anyway: RK4 may be unstable)."""
        return self._coupled_cap(U) < MIN_INTERNAL_STEP

    def substeps(self, dt: float, U: float = 0.0) -> tuple[int, float]:
        """(n, h): dt [s] cut into n equal RK4 steps h <= internal_step_at(U)."""
        ratio = dt / self.internal_step_at(U) * (1.0 - 1e-12)
        n = max(1, math.ceil(ratio)) if math.isfinite(ratio) else MAX_SUBSTEPS + 1
        return n, dt / n

    def advance(self, state: np.ndarray, inputs: np.ndarray, dt: float) -> int:
        """Advance ``state`` in place by dt [s], inputs held constant; return the kernel
        status (0 ok, 1 not finite, 2 beyond the divergence limits, 4 more than
        MAX_SUBSTEPS sub-steps: nothing done). On failure the state is left where the
        failing sub-step put it: keep a copy to roll back."""
        if dt <= 0.0:
            return 0
        n, h = self.substeps(dt, _wind_speed(inputs))
        if n > MAX_SUBSTEPS:
            bad = self.input_violation(inputs) is not None
            return self.kernel.STATUS_BAD_INPUT if bad else STATUS_TOO_MANY_SUBSTEPS
        return int(self.kernel.advance(state, inputs, h, n, *self._rhs_args))

    def step_for_master(self, state: np.ndarray, inputs: np.ndarray, dt: float,
                        out: np.ndarray) -> int:
        """One co-simulation step in one compiled call (the FMU's ``do_step``); dt > 0.

        Returns 3 and changes nothing when an input is not finite or U < 0. Otherwise
        advances ``state`` in place exactly as :meth:`advance` and returns its status:
        0 with ``out`` filled as by :meth:`outputs`, or 1 or 2 with ``state`` restored
        to its value before the step.
        """
        U = inputs[0]
        if dt != self._master_dt or U != self._master_U:   # masters mostly repeat them
            self._master_substeps = self.substeps(dt, _wind_speed(inputs))
            self._master_dt, self._master_U = dt, U
        n, h = self._master_substeps
        if n > MAX_SUBSTEPS:   # a bad input is the first reason, as in the kernel's step
            bad = self.input_violation(inputs) is not None
            return self.kernel.STATUS_BAD_INPUT if bad else STATUS_TOO_MANY_SUBSTEPS
        return self.kernel.step(state, inputs, h, n, self.packed, self._backup, out)

    def inputs_ok(self, inputs) -> bool:
        """True when every input is in its range: the kernel's own compiled check
        (kernel.input_ok), cheap enough for every output refresh."""
        return bool(self.kernel.input_ok(inputs, self.P[self.kernel.P_LIMIT_DISP]))

    def input_violation(self, inputs) -> str | None:
        """None when the inputs are in their ranges (kernel.input_ok), else the first bad
        one in words: ``input vA = 1e+300 m: must be in [-62.94, 62.94] m (|support
        displacement| <= l/2)``."""
        K = self.kernel
        limit = float(self.P[K.P_LIMIT_DISP])
        for i, (name, value) in enumerate(zip(INPUT_NAMES, (float(x) for x in inputs))):
            if i == K.IN_U:
                bound, rule = (0.0, K.INPUT_U_MAX), "m/s (wind toward +z; the ice on the windward side)"
            elif i <= K.IN_WB:
                bound, rule = (-limit, limit), "m (|support displacement| <= l/2)"
            elif i <= K.IN_WB_T:
                bound, rule = (-K.INPUT_RATE_MAX, K.INPUT_RATE_MAX), "m/s"
            else:
                bound, rule = (-K.INPUT_ACCELERATION_MAX, K.INPUT_ACCELERATION_MAX), "m/s^2"
            if not math.isfinite(value):
                return f"input {name} = {value!r}: must be finite"
            if not bound[0] <= value <= bound[1]:
                return f"input {name} = {value!r}: must be in [{bound[0]:g}, {bound[1]:g}] {rule}"
        return None

    def divergence_report(self, state: np.ndarray, inputs: np.ndarray, dt: float) -> str:
        """What went wrong in a step of dt [s] from ``state`` that :meth:`advance` refused:
        the step is re-run on a copy, sub-step by sub-step, to the failing one, and the
        coordinates that are not finite or beyond the limits are named with their values,
        e.g. ``after 0.005 s of the step: q_v1 = 71.3 m (limit |q_v1| <= 62.94 m)``."""
        s = np.array(state, dtype=float)
        n, h = self.substeps(dt, _wind_speed(inputs))
        N, limit_q = self.n_modes, self.P[self.kernel.P_LIMIT_DISP]
        for i in range(n):
            if self.kernel.advance(s, inputs, h, 1, *self._rhs_args):
                break
        else:
            return "the step does not fail when repeated"
        names = self.coordinate_names + [f"d{c}/dt" for c in self.coordinate_names]
        found = []
        for k, (name, value) in enumerate(zip(names, s.tolist())):
            unit = "rad" if N * 2 <= k % (3 * N) else "m"
            unit += "/s" if k >= 3 * N else ""
            if not math.isfinite(value):
                found.append(f"{name} = {value!r} {unit}")
            elif k < 2 * N and abs(value) > limit_q:
                found.append(f"{name} = {value:.6g} m (limit |{name}| <= {limit_q:.6g} m)")
            elif 2 * N <= k < 3 * N and abs(value) > LIMIT_THETA:
                found.append(f"{name} = {value:.6g} rad (limit |{name}| <= {LIMIT_THETA:.6g} rad)")
        if len(found) > 4:
            found = found[:4] + [f"and {len(found) - 4} more"]
        return f"after {(i + 1) * h:.6g} s of the step: " + (", ".join(found) or "no coordinate named")

    def warm_up(self) -> None:
        """Load the compiled calls from numba's cache (or compile them) now, so that the
        first step is not slow; changes nothing."""
        s, u = np.zeros(self.n_states), self.inputs()
        self.kernel.advance(s, u, 0.0, 0, *self._rhs_args)
        self.kernel.step(s, u, 0.0, 0, self.packed, np.empty(self.n_states),
                         np.empty(len(self.output_names)))
        self.outputs(s, u)

    def step(self, state: np.ndarray, inputs: np.ndarray, dt: float) -> np.ndarray:
        """Pure version of :meth:`advance`: a new state; raises ModelDivergedError."""
        s = np.array(state, dtype=float)
        status = self.advance(s, inputs, dt)
        if status:
            raise ModelDivergedError(STATUS_TEXT[status])
        return s

    def outputs(self, state: np.ndarray, inputs: np.ndarray,
                out: np.ndarray | None = None) -> np.ndarray:
        """Output vector named by ``output_names`` (docs/MODEL.md s.6-7); the transverse
        reactions FA_y .. FB_z [N] from the equilibrium of the whole span (s.7), with the
        accelerations of rhs(state, inputs)."""
        if out is None:
            out = np.empty(len(self.output_names))
        self.kernel.outputs(state, inputs, *self._out_args, out)
        return out

    def end_slope_reactions(self, state: np.ndarray,
                            inputs: np.ndarray) -> tuple[float, float, float, float]:
        """(FA_y, FA_z, FB_y, FB_z) [N] of the OLD end-slope form, for comparison only.

        The end values of the tension components S_y = (H + tau)(y0_x + v_x),
        S_z = (H + tau) w_x (docs/MODEL.md s.7, first paragraph), with v_x, w_x differentiated
        from the sine series at x = 0 and l (``dphi_end``) plus the support field's slope:
        FA = S(0), FB = -S(l). This form converges only like 1/N; the outputs FA_y .. FB_z
        use the equilibrium of the whole span instead (kernel.support_reactions).
        """
        N = self.n_modes
        s = np.asarray(state, dtype=float)
        u = np.asarray(inputs, dtype=float)
        names = INPUT_NAMES
        l = self.params.l
        H_tau = self.params.H + self.dynamic_tension(s, u)
        sv = (u[names.index("vB")] - u[names.index("vA")]) / l
        sw = (u[names.index("wB")] - u[names.index("wA")]) / l
        vx0, vxl = sv + self.dphi_end @ s[:N]
        wx0, wxl = sw + self.dphi_end @ s[N:2 * N]
        st = self.static
        return (float(H_tau * (st.slope_A + vx0)), float(H_tau * wx0),
                float(-H_tau * (st.slope_B + vxl)), float(-H_tau * wxl))

    def dynamic_tension(self, state: np.ndarray, inputs: np.ndarray) -> float:
        """tau [N] (docs/MODEL.md s.4)."""
        return float(self.kernel.dynamic_tension(state, inputs, self.P, self.kappa, self.c))

    def mechanical_energy(self, state: np.ndarray, inputs: np.ndarray | None = None) -> float:
        """T + V [J] of docs/MODEL.md s.3 in modal form (kinetic with the linearised
        eccentric coupling, strain with the H, tau^2 and GJ terms)."""
        N = self.n_modes
        inputs = self.inputs() if inputs is None else inputs
        q = state[:3 * N].reshape(3, N)
        r = state[3 * N:].reshape(3, N)
        kinetic = 0.5 * float(np.einsum("aj,jab,bj->", r, self.mass_blocks, r))
        tau = self.dynamic_tension(state, inputs)
        p = self.params
        strain = (0.5 * p.H * float(self.kappa @ (q[0] ** 2 + q[1] ** 2))
                  + 0.5 * tau**2 / self.P[self.kernel.P_EA_LE]
                  + 0.5 * p.GJ * float(self.kappa @ q[2] ** 2))
        return kinetic + strain

    # -- convenience ------------------------------------------------------------------
    def simulate(self, t_end: float, dt_out: float, U: float | Callable[[float], float] = 0.0,
                 state0: np.ndarray | None = None,
                 support: Callable[[float], Mapping[str, float]] | None = None,
                 progress: Callable[[float], None] | None = None) -> SimulationResult:
        """Run from 0 to t_end [s], recording every dt_out [s]; built on :meth:`advance`.

        ``U`` is a constant [m/s] or a function of time; ``support(t)`` returns support
        inputs by INPUT_NAMES. Inputs are sampled at the start of each interval (as a
        co-simulation master holds them).
        """
        n_out = int(round(t_end / dt_out))
        s = np.zeros(self.n_states) if state0 is None else np.array(state0, dtype=float)
        times = np.arange(n_out + 1) * dt_out
        outs = np.empty((n_out + 1, len(self.output_names)))
        states = np.empty((n_out + 1, self.n_states))
        for i, t in enumerate(times):
            u = self.inputs(U(t) if callable(U) else U, **(support(t) if support else {}))
            states[i] = s
            self.outputs(s, u, outs[i])
            if i == n_out:
                break
            status = self.advance(s, u, dt_out)
            if status:
                raise ModelDivergedError(f"at t = {t + dt_out:.6g} s: {STATUS_TEXT[status]}")
            if progress is not None:
                progress(t + dt_out)
        return SimulationResult(times, outs, states, list(self.output_names))


def limit_cycle_amplitude(time: np.ndarray, values: np.ndarray, keep_from: float) -> float:
    """Half peak-to-peak of ``values`` over time >= keep_from [s] (same unit as values)."""
    sel = np.asarray(time) >= keep_from
    if not np.any(sel):
        raise ValueError(f"keep_from = {keep_from}: no sample at or after it (last t = {time[-1]})")
    return 0.5 * float(np.ptp(np.asarray(values)[sel]))


def amplitudes(result: SimulationResult, keep_from: float,
               names: Sequence[str] | None = None) -> dict[str, float]:
    """:func:`limit_cycle_amplitude` of each named output of a SimulationResult."""
    names = result.names if names is None else names
    return {n: limit_cycle_amplitude(result.time, result[n], keep_from) for n in names}
