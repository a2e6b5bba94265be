"""The script a user would otherwise write: the galloping-line equations of docs/MODEL.md
(s.2-6, fixed supports, constant wind) in plain numpy, integrated by scipy's solve_ivp.

It shares no code with the ``galloping`` package: it assembles its own catenary
integrals, mass blocks, damping and quadrature from the physical parameters, and
evaluates the right-hand side vectorised over the quadrature points. The benchmark times
it against the FMU, and the accuracy checks use it at tight tolerance as the reference.

    >>> t, q = simulate(LineParameters(), U=5.0, t_end=60.0, dt_out=0.05,
    ...                 q0={"q_v1": 0.01}, rtol=1e-8)
    >>> q.shape                                    # (n_t, 3N): q_v1..q_vN, q_w.., q_theta..
    (1201, 6)
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp


class Equations:
    """First-order system ds/dt = f(s) of the Galerkin model (state: 3N coordinates,
    then their rates), from any object with LineParameters' attribute names."""

    def __init__(self, p, U: float):
        N, l = int(p.n_modes), float(p.l)
        self.N, self.U = N, float(U)
        k = np.arange(1, N + 1)
        # static catenary (docs/MODEL.md s.2) and its modal integrals (s.4), 200-point Gauss
        xg, wg = np.polynomial.legendre.leggauss(200)
        x, w = 0.5 * l * (xg + 1.0), 0.5 * l * wg
        slope = -np.sinh(p.m * p.g * (l - 2.0 * x) / (2.0 * p.H))
        L_e = np.sum(w * (1.0 + slope**2) ** 1.5)
        dphi = (k * np.pi / l) * np.cos(np.outer(x, k) * np.pi / l)
        self.c = (w * slope) @ dphi
        self.kap = (k * np.pi / l) ** 2 * (l / 2.0)
        self.EA_Le = p.E * p.A / L_e
        mh, Ih = p.m * l / 2.0, p.I * l / 2.0
        omega = np.vstack([np.sqrt((p.H * self.kap + self.EA_Le * self.c**2) / mh),
                           np.sqrt(p.H * self.kap / mh), np.sqrt(p.GJ * self.kap / Ih)])
        xi = np.array([[vals[min(j, len(vals)) - 1] for j in range(1, N + 1)]
                       for vals in (p.xi_v, p.xi_w, p.xi_theta)])
        self.damp = 2.0 * xi * omega * np.array([[mh], [mh], [Ih]])
        c0, s0 = math.cos(p.theta0), math.sin(p.theta0)
        mass = np.array([[mh, 0.0, mh * p.e_r * c0],
                         [0.0, mh, mh * p.e_r * s0],
                         [mh * p.e_r * c0, mh * p.e_r * s0, Ih]])
        self.minv = np.linalg.inv(mass)            # the same 3x3 block for every mode
        xq, wq = np.polynomial.legendre.leggauss(p.quadrature_points)
        xq = 0.5 * l * (xq + 1.0)
        self.phi = np.sin(np.outer(xq, k) * np.pi / l)      # (nq, N)
        self.wphi = (0.5 * l * wq)[:, None] * self.phi      # weights * phi
        a = p.aero
        self.coef = np.array([[a.r_y0, a.r_y1, a.r_y2, a.r_y3],
                              [a.r_z0, a.r_z1, a.r_z2, a.r_z3],
                              [a.r_M0, a.r_M1, a.r_M2, a.r_M3]])
        self.H, self.GJ, self.D = p.H, p.GJ, p.D
        self.Rc = 0.5 * p.D if p.R_c is None else p.R_c
        self.qfac = 0.5 * p.rho_a * p.D
        self.me, self.c0, self.s0 = p.m * p.e_r, c0, s0

    def rhs(self, t, s):
        N = self.N
        qv, qw, qth = s[:N], s[N:2 * N], s[2 * N:3 * N]
        rv, rw, rth = s[3 * N:4 * N], s[4 * N:5 * N], s[5 * N:]
        tau = self.EA_Le * (self.c @ qv + 0.5 * self.kap @ (qv**2 + qw**2))
        vt, wt, th, tht = self.phi @ rv, self.phi @ rw, self.phi @ qth, self.phi @ rth
        Vy, Vz = vt + self.Rc * tht, self.U - wt
        q = self.qfac * (Vy**2 + Vz**2)
        alpha = th - np.arctan2(Vy, Vz)
        C = np.polynomial.polynomial.polyval(alpha, self.coef.T)   # (3, nq)
        cent = self.me * tht**2
        Fv = q * C[0] + cent * self.s0
        Fw = q * C[1] - cent * self.c0
        M = q * self.D * C[2]
        f = np.vstack([-(self.H + tau) * self.kap * qv - tau * self.c - self.damp[0] * rv + Fv @ self.wphi,
                       -(self.H + tau) * self.kap * qw - self.damp[1] * rw + Fw @ self.wphi,
                       -self.GJ * self.kap * qth - self.damp[2] * rth + M @ self.wphi])
        acc = self.minv @ f                                            # (3, N)
        return np.concatenate([rv, rw, rth, acc.ravel()])


def coordinate_names(N: int) -> list[str]:
    return [f"q_{d}{k}" for d in ("v", "w", "theta") for k in range(1, N + 1)]


def simulate(p, U: float, t_end: float, dt_out: float, q0: dict | None = None,
             rtol: float = 1e-8, atol: float = 1e-10, method: str = "DOP853"):
    """solve_ivp from rest at the coordinates q0 ({'q_v1': 0.01, ...}); returns (t, q)
    with q (n_t, 3N) the modal coordinates on the grid 0, dt_out, ..., t_end."""
    eq = Equations(p, U)
    names = coordinate_names(eq.N)
    s0 = np.zeros(6 * eq.N)
    for name, value in (q0 or {}).items():
        s0[names.index(name)] = value
    t = np.arange(int(round(t_end / dt_out)) + 1) * dt_out
    sol = solve_ivp(eq.rhs, (0.0, t[-1]), s0, method=method, t_eval=t, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol.t, sol.y[:3 * eq.N].T


def amplitude_and_mean(t, q, keep_from: float):
    """Per column of q (n_t, n): (half peak-to-peak, mean) over t >= keep_from."""
    sel = np.asarray(t) >= keep_from
    q = np.asarray(q)[sel]
    return 0.5 * np.ptp(q, axis=0), np.mean(q, axis=0)


def unit_scale(names, amplitudes):
    """Per coordinate: the largest amplitude among the coordinates of its unit (metres:
    q_v, q_w; radians: q_theta); 1 where that is 0."""
    amplitudes = np.asarray(amplitudes, dtype=float)
    is_angle = np.array(["theta" in n for n in names])
    scale = np.where(is_angle, amplitudes[is_angle].max(initial=0.0),
                     amplitudes[~is_angle].max(initial=0.0))
    return np.where(scale > 0.0, scale, 1.0)


def agreement(t, q, q_ref, names, keep_from: float) -> dict:
    """How closely the modal histories q agree with q_ref (both (n_t, n) on the grid t).

    Per coordinate: ``amplitude`` = |A - A_ref|, ``mean`` = |mean - mean_ref| (both over
    t >= keep_from) and ``history`` = max over all t of |q - q_ref|, each divided by the
    scale of its unit (:func:`unit_scale` of the reference amplitudes), so that a mode
    that has died out is judged against the motion, not against its own round-off.
    Returns {name: (amplitude, mean, history)}, 'worst' (the largest amplitude or mean
    deviation: the figure the 1e-5 goal is about) and 'worst_history'.
    """
    q, q_ref = np.asarray(q), np.asarray(q_ref)
    amp, mean = amplitude_and_mean(t, q, keep_from)
    amp_ref, mean_ref = amplitude_and_mean(t, q_ref, keep_from)
    scale = unit_scale(names, amp_ref)
    history = np.max(np.abs(q - q_ref), axis=0)
    out = {name: (abs(amp[i] - amp_ref[i]) / scale[i], abs(mean[i] - mean_ref[i]) / scale[i],
                  history[i] / scale[i]) for i, name in enumerate(names)}
    out["worst"] = float(max(max(v[:2]) for v in out.values()))
    out["worst_history"] = float(max(v[2] for k, v in out.items() if k != "worst"))
    return out
