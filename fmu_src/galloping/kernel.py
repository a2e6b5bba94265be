"""Compiled kernel: the set-up of the Galerkin model, the nonlinear right-hand side, RK4
stepping with its step-size rule, and the outputs.

This is the only place where the equations of docs/MODEL.md s.2-7 are evaluated, for both
line FMUs: the pythonfmu FMU calls these functions through numba's JIT, and the native
FMU is these same functions compiled ahead of time (``galloping_native.aot``). That is
why every function the FMUs reach allocates nothing and raises nothing (the ``*_in``
variants take their scratch space from the caller) and why the set-up has its own
eigenvalue and Gauss-Legendre routines: native code has no numpy allocator, no
exceptions and no LAPACK.

The module is self-contained (numpy, numba and math only) because ``jit.py`` imports it
from a content-addressed copy in a per-user cache folder, so that numba's on-disk cache
survives fmpy extracting every FMU into a new temporary folder.

Layouts (N modes per direction, nq quadrature points):

- state ``s`` (6N): ``q_v[0:N], q_w[N:2N], q_theta[2N:3N]`` [m, m, rad] then their rates
  [m/s, m/s, rad/s];
- inputs ``u`` (N_INPUTS): see the ``IN_*`` indices (wind speed [m/s], support
  displacements [m], support velocities [m/s] and accelerations [m/s^2]);
- parameters ``P`` (N_PARAMS): see the ``P_*`` indices;
- outputs (3N + N_EXTRA_OUTPUTS): the 3N modal coordinates, then ``OUT_*`` offsets.
"""
import math

import numpy as np
from numba import njit

# indices into the scalar parameter vector P
P_H = 0          # horizontal static tension H [N]
P_EA_LE = 1      # EA / L_e [N/m]
P_GJ = 2         # torsional stiffness [N m^2/rad]
P_M = 3          # mass per unit length [kg/m]
P_ER = 4         # eccentricity e_r [m]
P_COS0 = 5       # cos(theta0)
P_SIN0 = 6       # sin(theta0)
P_RHO = 7        # air density [kg/m^3]
P_D = 8          # diameter [m]
P_RC = 9         # aerodynamic arm R_c [m]
P_L = 10         # span [m]
P_SLOPE_A = 11   # y0_x(0) [-] (the catenary's end slopes: its weight term in the reactions)
P_SLOPE_B = 12   # y0_x(l) [-]
P_LIMIT_DISP = 13   # |q_v|, |q_w| beyond this [m] = diverged
P_LIMIT_THETA = 14  # |q_theta| beyond this [rad] = diverged
N_PARAMS = 15

# indices into the input vector
IN_U = 0
IN_UA = 1
IN_VA = 2
IN_WA = 3
IN_UB = 4
IN_VB = 5
IN_WB = 6
IN_VA_T = 7
IN_WA_T = 8
IN_VB_T = 9
IN_WB_T = 10
IN_VA_TT = 11
IN_WA_TT = 12
IN_VB_TT = 13
IN_WB_TT = 14
N_INPUTS = 15

# offsets of the outputs after the 3N modal coordinates
OUT_V = 0        # v at l/4, l/2, 3l/4, x_probe [m]
OUT_W = 4        # w at the same points [m]
OUT_THETA = 8    # theta at the same points [rad]
OUT_TAU = 12     # dynamic tension [N]
OUT_TA = 13      # total tension at A [N]
OUT_TB = 14      # total tension at B [N]
OUT_FA = 15      # FA_x, FA_y, FA_z [N]
OUT_FB = 18      # FB_x, FB_y, FB_z [N]
OUT_ALPHA_L2 = 21  # angle of attack deviation at midspan [rad]
N_EXTRA_OUTPUTS = 22

STATUS_OK = 0
STATUS_NOT_FINITE = 1
STATUS_LIMIT = 2
STATUS_BAD_INPUT = 3   # step(): an input is not finite or out of range (nothing was advanced)

# allowed ranges of the inputs (step() refuses others): 0 <= U <= INPUT_U_MAX [m/s];
# support displacements |.| <= P[P_LIMIT_DISP] (l/2) [m]; velocities |.| <= INPUT_RATE_MAX
# [m/s]; accelerations |.| <= INPUT_ACCELERATION_MAX [m/s^2]
INPUT_U_MAX = 150.0
INPUT_RATE_MAX = 1e3
INPUT_ACCELERATION_MAX = 1e5

# header of the packed model buffer M (see pack_views / step)
M_N = 0          # N, modes per direction (stored as a float)
M_NQ = 1         # n_quad (stored as a float)
M_HEADER = 2

# error_model="numpy": a division is plain IEEE division (no zero check and no Python
# exception path in the loops); the results are bit-for-bit those of the default model.
_JIT = dict(cache=True, error_model="numpy")


@njit(**_JIT)
def dynamic_tension(s, u, P, kap, c):
    """Dynamic tension increment tau [N] (docs/MODEL.md s.4 with the support field of s.7)."""
    n = kap.shape[0]
    l = P[P_L]
    sv = (u[IN_VB] - u[IN_VA]) / l
    sw = (u[IN_WB] - u[IN_WA]) / l
    stretch = u[IN_UB] - u[IN_UA] + 0.5 * l * (sv * sv + sw * sw)
    for k in range(n):
        qv = s[k]
        qw = s[n + k]
        stretch += c[k] * qv + 0.5 * kap[k] * (qv * qv + qw * qw)
    return P[P_EA_LE] * stretch


@njit(**_JIT)
def rhs(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, ds, f, loads=None):
    """Time derivative ds of the state s (docs/MODEL.md s.3-7). f (3N) is scratch space:
    the generalised forces of the v, w and theta modes.

    ``loads`` (4,), optional (outputs() passes it; advance() does not, and then numba
    compiles this function without it): filled with the span integrals, by the
    aerodynamic quadrature, of the distributed forces per length of the last loop,
    ``int F_v dx`` [N], ``int x F_v dx`` [N m], ``int F_w dx`` [N], ``int x F_w dx`` [N m],
    where F_v = q C_y + m e_r sin(theta0) theta_t^2 and F_w = q C_z - m e_r cos(theta0)
    theta_t^2: the aerodynamic force (docs/MODEL.md s.6) with the centripetal terms of s.3 moved
    to the right-hand side (the equilibrium reactions of s.7 need them).
    """
    n = kap.shape[0]
    nq = wq.shape[0]
    l = P[P_L]
    m = P[P_M]
    me = m * P[P_ER]
    cos0 = P[P_COS0]
    sin0 = P[P_SIN0]
    rho_half_D = 0.5 * P[P_RHO] * P[P_D]
    D = P[P_D]
    Rc = P[P_RC]
    U = u[IN_U]
    tau = dynamic_tension(s, u, P, kap, c)
    H_tau = P[P_H] + tau
    # structural, damping and support-inertia forces (s.4, s.5, s.7)
    acc_v = (u[IN_VA_TT], u[IN_VB_TT])
    acc_w = (u[IN_WA_TT], u[IN_WB_TT])
    for j in range(n):
        sv_tt = sup[0, j] * acc_v[0] + sup[1, j] * acc_v[1]
        sw_tt = sup[0, j] * acc_w[0] + sup[1, j] * acc_w[1]
        f[j] = -H_tau * kap[j] * s[j] - tau * c[j] - damp[0, j] * s[3 * n + j] - m * sv_tt
        f[n + j] = -H_tau * kap[j] * s[n + j] - damp[1, j] * s[4 * n + j] - m * sw_tt
        f[2 * n + j] = (-P[P_GJ] * kap[j] * s[2 * n + j] - damp[2, j] * s[5 * n + j]
                   - me * (cos0 * sv_tt + sin0 * sw_tt))
    # quasi-steady aerodynamics and centripetal terms by quadrature (s.6, s.4); the
    # loop-invariant values sit in locals (the stores into f below would otherwise make
    # the compiled loop load them again at every point)
    y0, y1, y2, y3 = aero[0, 0], aero[0, 1], aero[0, 2], aero[0, 3]
    z0, z1, z2, z3 = aero[1, 0], aero[1, 1], aero[1, 2], aero[1, 3]
    m0, m1, m2, m3 = aero[2, 0], aero[2, 1], aero[2, 2], aero[2, 3]
    va_t, vb_t, wa_t, wb_t = u[IN_VA_T], u[IN_VB_T], u[IN_WA_T], u[IN_WB_T]
    # span integrals of F_v, x F_v, F_w, x F_w (kept only when loads is given: without it
    # they are dead code that the compiler removes)
    iv0 = 0.0
    iv1 = 0.0
    iw0 = 0.0
    iw1 = 0.0
    for i in range(nq):
        xi = xq[i] / l
        vt = va_t * (1.0 - xi) + vb_t * xi
        wt = wa_t * (1.0 - xi) + wb_t * xi
        th = 0.0
        tht = 0.0
        for k in range(n):
            ph = phiq[i, k]
            vt += s[3 * n + k] * ph
            wt += s[4 * n + k] * ph
            th += s[2 * n + k] * ph
            tht += s[5 * n + k] * ph
        Vy = vt + Rc * tht
        Vz = U - wt
        q = rho_half_D * (Vy * Vy + Vz * Vz)
        a = th - math.atan2(Vy, Vz)
        Cy = y0 + a * (y1 + a * (y2 + a * y3))
        Cz = z0 + a * (z1 + a * (z2 + a * z3))
        Cm = m0 + a * (m1 + a * (m2 + a * m3))
        cent = me * tht * tht
        Fv = q * Cy + cent * sin0
        Fw = q * Cz - cent * cos0
        Mt = q * D * Cm
        for j in range(n):
            wp = wq[i] * phiq[i, j]
            f[j] += wp * Fv
            f[n + j] += wp * Fw
            f[2 * n + j] += wp * Mt
        if loads is not None:
            wi = wq[i]
            wx = wi * xq[i]
            iv0 += wi * Fv
            iv1 += wx * Fv
            iw0 += wi * Fw
            iw1 += wx * Fw
    if loads is not None:
        loads[0] = iv0
        loads[1] = iv1
        loads[2] = iw0
        loads[3] = iw1
    # solve the constant 3x3 mass block of each mode
    for j in range(n):
        ds[j] = s[3 * n + j]
        ds[n + j] = s[4 * n + j]
        ds[2 * n + j] = s[5 * n + j]
        for r in range(3):
            ds[(3 + r) * n + j] = minv[j, r, 0] * f[j] + minv[j, r, 1] * f[n + j] + minv[j, r, 2] * f[2 * n + j]


@njit(**_JIT)
def advance(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero):
    """Advance s in place by n_sub classical RK4 steps of h [s]; return a STATUS_* code.

    Stops at the first sub-step whose state is not finite or beyond the limits in P.
    (Allocates its scratch space; advance_in calls take it from the caller.)
    """
    ns = s.shape[0]
    work = np.empty(5 * ns + 3 * kap.shape[0])
    return advance_in(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, work)


@njit(**_JIT)
def advance_in(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, work):
    """:func:`advance` with its scratch space from the caller: ``work`` holds at least
    5 * 6N + 3N floats (RK4's four slopes, the trial state and rhs's f). Allocates
    nothing, so that it also compiles ahead of time into the native FMU."""
    ns = s.shape[0]
    n = kap.shape[0]
    k1 = work[0:ns]
    k2 = work[ns:2 * ns]
    k3 = work[2 * ns:3 * ns]
    k4 = work[3 * ns:4 * ns]
    tmp = work[4 * ns:5 * ns]
    f = work[5 * ns:5 * ns + 3 * n]
    for _ in range(n_sub):
        rhs(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, k1, f)
        for i in range(ns):
            tmp[i] = s[i] + 0.5 * h * k1[i]
        rhs(tmp, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, k2, f)
        for i in range(ns):
            tmp[i] = s[i] + 0.5 * h * k2[i]
        rhs(tmp, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, k3, f)
        for i in range(ns):
            tmp[i] = s[i] + h * k3[i]
        rhs(tmp, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, k4, f)
        for i in range(ns):
            s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(ns):
            if not math.isfinite(s[i]):
                return STATUS_NOT_FINITE
        for i in range(2 * n):
            if abs(s[i]) > P[P_LIMIT_DISP]:
                return STATUS_LIMIT
        for i in range(2 * n, 3 * n):
            if abs(s[i]) > P[P_LIMIT_THETA]:
                return STATUS_LIMIT
    return STATUS_OK


@njit(**_JIT)
def support_reactions(s, u, P, damp, sup, ds, loads, tau):
    """Transverse support reactions (FA_y, FA_z, FB_y, FB_z) [N] from the equilibrium of
    the whole span (docs/MODEL.md s.7): the force that the conductor exerts on each support.

    ``ds`` is the state derivative rhs(s, u) and ``loads`` the integrals that rhs fills
    (int F_v, int x F_v, int F_w, int x F_w, with the centripetal terms inside F). With
    the vertical tension component S_y = (H + tau)(y0_x + v_x) and S_y' = g_y,

        g_y = m a_y + d_y - F_v^aero + H y0_xx,
        S_y(l) = (1/l) [ int x g_y dx + (H + tau)(vB - vA) ],  S_y(0) = S_y(l) - int g_y dx,
        FA_y = S_y(0),  FB_y = -S_y(l)     (likewise z: no weight term, wB - wA).

    The modal parts of g (accelerations, the support field's acceleration, the modal
    damping d_y = sum_k 2 xi_k omega_k m q_k' phi_k) are integrated in closed form
    (int phi_k dx = sup[0, k] + sup[1, k], int x phi_k dx = l sup[1, k]); the aerodynamic
    and centripetal forces, known only at the points, by the aerodynamic quadrature; and
    the catenary's weight in closed form, int H y0_xx = H (y0_x(l) - y0_x(0)),
    int x H y0_xx = H l y0_x(l) (y0 = 0 at both ends), so that at rest the reactions are
    exactly the catenary's H y0_x(0), -H y0_x(l), at any N and n_quad.
    """
    n = damp.shape[1]
    l = P[P_L]
    m = P[P_M]
    me = m * P[P_ER]
    cos0 = P[P_COS0]
    sin0 = P[P_SIN0]
    H = P[P_H]
    two_l = 2.0 / l
    # int g dx and int x g dx of the modal parts: m (q'' + e_r cos0 q_th'') + 2 xi omega m q'
    gy0 = 0.0
    gy1 = 0.0
    gz0 = 0.0
    gz1 = 0.0
    for k in range(n):
        thtt = ds[5 * n + k]
        ay = m * ds[3 * n + k] + me * cos0 * thtt + two_l * damp[0, k] * s[3 * n + k]
        az = m * ds[4 * n + k] + me * sin0 * thtt + two_l * damp[1, k] * s[4 * n + k]
        i0 = sup[0, k] + sup[1, k]
        i1 = l * sup[1, k]
        gy0 += ay * i0
        gy1 += ay * i1
        gz0 += az * i0
        gz1 += az * i1
    # the support field's acceleration: int (1 - x/l) = int x/l = l/2,
    # int x (1 - x/l) = l^2/6, int x x/l = l^2/3
    gy0 += m * 0.5 * l * (u[IN_VA_TT] + u[IN_VB_TT])
    gy1 += m * l * l * (u[IN_VA_TT] / 6.0 + u[IN_VB_TT] / 3.0)
    gz0 += m * 0.5 * l * (u[IN_WA_TT] + u[IN_WB_TT])
    gz1 += m * l * l * (u[IN_WA_TT] / 6.0 + u[IN_WB_TT] / 3.0)
    # distributed forces (aerodynamic, centripetal) by quadrature
    gy0 -= loads[0]
    gy1 -= loads[1]
    gz0 -= loads[2]
    gz1 -= loads[3]
    H_tau = H + tau
    chord_y = H_tau * (u[IN_VB] - u[IN_VA])
    chord_z = H_tau * (u[IN_WB] - u[IN_WA])
    # S(l) and S(0); the weight terms in closed form
    sy_l = H * P[P_SLOPE_B] + (gy1 + chord_y) / l
    sy_0 = H * P[P_SLOPE_A] + (gy1 + chord_y) / l - gy0
    sz_l = (gz1 + chord_z) / l
    sz_0 = sz_l - gz0
    return sy_0, sz_0, -sy_l, -sz_l


@njit(**_JIT)
def outputs(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x, out):
    """Fill out (3N + N_EXTRA_OUTPUTS) from the state s and inputs u (docs/MODEL.md s.6-7).

    Evaluates the state derivative rhs(s, u) once: the transverse reactions come from the
    equilibrium of the whole span (support_reactions), with its accelerations.
    (Allocates its scratch space; outputs_in takes it from the caller.)
    """
    work = np.empty(9 * kap.shape[0] + 4)
    outputs_in(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x, out, work)


@njit(**_JIT)
def outputs_in(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x, out, work):
    """:func:`outputs` with its scratch space from the caller (``work``: at least 9N + 4
    floats); allocates nothing."""
    n = kap.shape[0]
    l = P[P_L]
    b = 3 * n
    for k in range(3 * n):
        out[k] = s[k]
    for p in range(4):
        xi = probe_x[p] / l
        v = u[IN_VA] * (1.0 - xi) + u[IN_VB] * xi
        w = u[IN_WA] * (1.0 - xi) + u[IN_WB] * xi
        th = 0.0
        for k in range(n):
            v += s[k] * probe_phi[p, k]
            w += s[n + k] * probe_phi[p, k]
            th += s[2 * n + k] * probe_phi[p, k]
        out[b + OUT_V + p] = v
        out[b + OUT_W + p] = w
        out[b + OUT_THETA + p] = th
    # scratch: the state derivative, rhs's f and the load integrals
    ds = work[:6 * n]
    f = work[6 * n:9 * n]
    loads = work[9 * n:9 * n + 4]
    rhs(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, ds, f, loads)
    tau = dynamic_tension(s, u, P, kap, c)
    H_tau = P[P_H] + tau
    fa_y, fa_z, fb_y, fb_z = support_reactions(s, u, P, damp, sup, ds, loads, tau)
    out[b + OUT_TAU] = tau
    out[b + OUT_FA] = H_tau
    out[b + OUT_FA + 1] = fa_y
    out[b + OUT_FA + 2] = fa_z
    out[b + OUT_FB] = -H_tau
    out[b + OUT_FB + 1] = fb_y
    out[b + OUT_FB + 2] = fb_z
    out[b + OUT_TA] = math.sqrt(H_tau * H_tau + fa_y * fa_y + fa_z * fa_z)
    out[b + OUT_TB] = math.sqrt(H_tau * H_tau + fb_y * fb_y + fb_z * fb_z)
    # angle of attack at midspan (probe point 1 is l/2), as in rhs
    vt = 0.5 * (u[IN_VA_T] + u[IN_VB_T])
    wt = 0.5 * (u[IN_WA_T] + u[IN_WB_T])
    th = 0.0
    tht = 0.0
    for k in range(n):
        ph = probe_phi[1, k]
        vt += s[3 * n + k] * ph
        wt += s[4 * n + k] * ph
        th += s[2 * n + k] * ph
        tht += s[5 * n + k] * ph
    out[b + OUT_ALPHA_L2] = th - math.atan2(vt + P[P_RC] * tht, u[IN_U] - wt)


# -- the packed model buffer -----------------------------------------------------------
#: Blocks of the packed model buffer M after its header, in order, with their shapes
#: (N modes, nq points): P (N_PARAMS), minv (N, 3, 3), kap (N), c (N), damp (3, N),
#: phiq (nq, N), wq (nq), xq (nq), sup (2, N), aero (3, 4), probe_phi (4, N), probe_x (4),
#: then what only the set-up and the step-size rule read: cap (N_STEP_CAP: the uncoupled
#: step cap [s], then the coupled spectral radius [1/s] at each STEP_CAP_WIND_SPEEDS),
#: omega (3, N) [rad/s] and mass (N, 3, 3).
N_BLOCKS = 15


@njit(**_JIT)
def layout(n, nq):
    """Offsets into M of the N_BLOCKS blocks (see above) for N = n modes and nq points,
    and, last, the length of M: the one description of the layout (pack_views and the
    native FMU's views both read it)."""
    o_P = M_HEADER
    o_minv = o_P + N_PARAMS
    o_kap = o_minv + 9 * n
    o_c = o_kap + n
    o_damp = o_c + n
    o_phiq = o_damp + 3 * n
    o_wq = o_phiq + nq * n
    o_xq = o_wq + nq
    o_sup = o_xq + nq
    o_aero = o_sup + 2 * n
    o_probe_phi = o_aero + 12
    o_probe_x = o_probe_phi + 4 * n
    o_cap = o_probe_x + 4
    o_omega = o_cap + N_STEP_CAP
    o_mass = o_omega + 3 * n
    end = o_mass + 9 * n
    return (o_P, o_minv, o_kap, o_c, o_damp, o_phiq, o_wq, o_xq, o_sup, o_aero, o_probe_phi,
            o_probe_x, o_cap, o_omega, o_mass, end)


@njit(**_JIT)
def packed_size(n, nq):
    """Length of the packed model buffer M for N = n modes and nq quadrature points."""
    return layout(n, nq)[N_BLOCKS]


@njit(inline="always", **_JIT)
def pack_views(M):
    """Views into the packed model buffer M: (P, minv, kap, c, damp, phiq, wq, xq, sup,
    aero, probe_phi, probe_x), the arguments of advance() (the first ten) and outputs()
    (all twelve); see :func:`layout`.

    One buffer instead of twelve arrays makes a call from Python cheap (numba checks
    the type of every argument at each call: about 50 ns per array).
    """
    n = int(M[M_N])
    nq = int(M[M_NQ])
    o = layout(n, nq)
    P = M[o[0]:o[0] + N_PARAMS]
    minv = M[o[1]:o[1] + 9 * n].reshape((n, 3, 3))
    kap = M[o[2]:o[2] + n]
    c = M[o[3]:o[3] + n]
    damp = M[o[4]:o[4] + 3 * n].reshape((3, n))
    phiq = M[o[5]:o[5] + nq * n].reshape((nq, n))
    wq = M[o[6]:o[6] + nq]
    xq = M[o[7]:o[7] + nq]
    sup = M[o[8]:o[8] + 2 * n].reshape((2, n))
    aero = M[o[9]:o[9] + 12].reshape((3, 4))
    probe_phi = M[o[10]:o[10] + 4 * n].reshape((4, n))
    probe_x = M[o[11]:o[11] + 4]
    return P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x


@njit(**_JIT)
def setup_views(M):
    """The set-up blocks of M (see :func:`layout`): (cap, omega (3, N), mass (N, 3, 3))."""
    n = int(M[M_N])
    o = layout(n, int(M[M_NQ]))
    return (M[o[12]:o[12] + N_STEP_CAP], M[o[13]:o[13] + 3 * n].reshape((3, n)),
            M[o[14]:o[14] + 9 * n].reshape((n, 3, 3)))


@njit(**_JIT)
def input_ok(u, limit_displacement):
    """True when every input is finite and in its range (the INPUT_* limits above)."""
    for i in range(u.shape[0]):
        if not math.isfinite(u[i]):
            return False
    if not (0.0 <= u[IN_U] <= INPUT_U_MAX):
        return False
    for i in range(IN_UA, IN_WB + 1):
        if abs(u[i]) > limit_displacement:
            return False
    for i in range(IN_VA_T, IN_WB_T + 1):
        if abs(u[i]) > INPUT_RATE_MAX:
            return False
    for i in range(IN_VA_TT, IN_WB_TT + 1):
        if abs(u[i]) > INPUT_ACCELERATION_MAX:
            return False
    return True


@njit(**_JIT)
def step_work_size(n):
    """Floats of scratch space that :func:`step` needs for N = n modes: the state before
    the step (6N), advance_in's (30N + 3N) and outputs_in's (9N + 4)."""
    return 6 * n + 33 * n + 9 * n + 4


@njit(**_JIT)
def step(s, u, h, n_sub, M, work, out):
    """One communication step of a co-simulation master, in one compiled call.

    Checks the inputs u (input_ok; else STATUS_BAD_INPUT and nothing changes),
    copies s into the start of ``work`` (step_work_size floats), advances s in place by
    n_sub RK4 steps of h [s] (exactly as advance()), and then either fills out (as
    outputs()) and returns STATUS_OK, or, when a sub-step fails, restores s and returns
    the failure's STATUS_* code. ``M`` is the packed model buffer (pack_views).
    """
    P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x = pack_views(M)
    return step_in(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi,
                   probe_x, work, out)


@njit(**_JIT)
def step_in(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x,
            work, out):
    """:func:`step` on the blocks of M (the native FMU builds them without reshape)."""
    if not input_ok(u, P[P_LIMIT_DISP]):
        return STATUS_BAD_INPUT
    ns = s.shape[0]
    n = kap.shape[0]
    backup = work[:ns]
    for i in range(ns):
        backup[i] = s[i]
    rk4 = work[ns:ns + 33 * n]
    status = advance_in(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, rk4)
    if status != STATUS_OK:
        for i in range(ns):
            s[i] = backup[i]
        return status
    outputs_in(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x, out,
               work[ns + 33 * n:])
    return STATUS_OK


# -- the RK4 step size (docs/MODEL.md s.4.6) ----------------------------------------------
#: Divergence limits: a modal displacement beyond LIMIT_DISPLACEMENT_FRACTION * l, or a
#: torsion coordinate beyond LIMIT_THETA, means the run has left the model's validity.
LIMIT_DISPLACEMENT_FRACTION = 0.5
LIMIT_THETA = 20.0 * math.pi
#: The RK4 step h is capped so that h |lambda| <= RK4_OMEGA_H_MAX for every eigenvalue
#: lambda of the linearisation at rest, uncoupled (omega of each direction) and coupled
#: (the eccentric mass coupling and the aerodynamic stiffness and damping at the current
#: wind speed U). RK4 itself is stable up to h |lambda| of about 2.8.
RK4_OMEGA_H_MAX = 0.25
#: Floor of the RK4 step [s]: below it a step would cost more than 1e5 right-hand sides per
#: simulated second. Where the eigenvalues ask for less the floor is used; RK4 may then
#: diverge, and the step is refused as diverged instead of hanging the host.
MIN_INTERNAL_STEP = 1e-5
#: Wind speeds [m/s] at which the coupled spectral radius is tabulated; above the last one
#: it is extrapolated proportionally to U (aerodynamic stiffness ~ U^2, damping ~ U).
STEP_CAP_WIND_SPEEDS = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0, 256.0)
N_STEP_CAP = 1 + len(STEP_CAP_WIND_SPEEDS)
#: Most RK4 sub-steps in one communication step (tens of seconds of CPU at N = 2): a
#: longer step is refused with STATUS_TOO_MANY_SUBSTEPS, not run for hours.
MAX_SUBSTEPS = 10_000_000
STATUS_TOO_MANY_SUBSTEPS = 4
#: Central-difference increment of the Jacobians at rest (state units).
JACOBIAN_DELTA = 1e-6


@njit(**_JIT)
def cap_wind_speed(U):
    """U [m/s] for the step-size rule: 0 when U is not a finite value >= 0 (the step
    refuses such an input anyway)."""
    return U if U >= 0.0 and math.isfinite(U) else 0.0


@njit(**_JIT)
def coupled_cap(U, cap):
    """RK4_OMEGA_H_MAX / |lambda|max [s] of the coupled linearisation at rest at wind speed
    U [m/s]: the radius tabulated in cap[1:] at STEP_CAP_WIND_SPEEDS, interpolated linearly
    in U and, beyond the last speed, proportional to U; 0 where it is not finite."""
    if not U >= 0.0:
        U = 0.0
    last = len(STEP_CAP_WIND_SPEEDS) - 1
    if U >= STEP_CAP_WIND_SPEEDS[last]:
        r = cap[1 + last] * U / STEP_CAP_WIND_SPEEDS[last]
    else:
        i = 0
        for k in range(last):
            if STEP_CAP_WIND_SPEEDS[k] <= U:
                i = k
        lo = STEP_CAP_WIND_SPEEDS[i]
        f = (U - lo) / (STEP_CAP_WIND_SPEEDS[i + 1] - lo)
        r = cap[1 + i] + f * (cap[2 + i] - cap[1 + i])
    return RK4_OMEGA_H_MAX / r if math.isfinite(r) and r > 0.0 else 0.0


@njit(**_JIT)
def internal_step_at(U, cap):
    """Largest RK4 step [s] at wind speed U [m/s]: the smallest of the uncoupled cap
    (cap[0]: max_internal_step and 0.25/omega of the fastest mode) and coupled_cap(U),
    never below MIN_INTERNAL_STEP."""
    return max(MIN_INTERNAL_STEP, min(cap[0], coupled_cap(U, cap)))


@njit(**_JIT)
def substep_count(dt, U, cap):
    """Number n of equal RK4 sub-steps h = dt / n <= internal_step_at(U) in a
    communication step of dt [s]; MAX_SUBSTEPS + 1 when more are needed."""
    ratio = dt / internal_step_at(U, cap) * (1.0 - 1e-12)
    if not ratio <= MAX_SUBSTEPS:
        return MAX_SUBSTEPS + 1
    n = int(math.ceil(ratio))
    return n if n > 1 else 1


@njit(**_JIT)
def step_dt(s, u, dt, M, work, out):
    """:func:`step` over a communication step dt [s] (> 0), cut into substep_count equal
    RK4 steps; STATUS_BAD_INPUT or STATUS_TOO_MANY_SUBSTEPS (nothing done) when the inputs
    are out of range or the step needs more than MAX_SUBSTEPS sub-steps."""
    P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x = pack_views(M)
    cap = setup_views(M)[0]
    return step_dt_in(s, u, dt, cap, P, minv, kap, c, damp, phiq, wq, xq, sup, aero,
                      probe_phi, probe_x, work, out)


@njit(**_JIT)
def step_dt_in(s, u, dt, cap, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi,
               probe_x, work, out):
    """:func:`step_dt` on the blocks of M (the native FMU's step)."""
    n_sub = substep_count(dt, cap_wind_speed(u[IN_U]), cap)
    if n_sub > MAX_SUBSTEPS:
        if not input_ok(u, P[P_LIMIT_DISP]):
            return STATUS_BAD_INPUT
        return STATUS_TOO_MANY_SUBSTEPS
    return step_in(s, u, dt / n_sub, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero,
                   probe_phi, probe_x, work, out)


# -- assembly at initialisation (docs/MODEL.md s.2, s.4-6) -------------------------
# indices into the raw parameter vector R (the FMU's parameter values, validated):
# R_N_SCALARS scalars, then the damping ratios xi (3, N) of the v, w and theta modes, then
# the aerodynamic coefficients (3, 4) of C_y, C_z, C_M
R_H = 0
R_L = 1
R_M = 2
R_E = 3
R_A = 4
R_GJ = 5
R_I = 6
R_THETA0 = 7
R_RHO = 8
R_G = 9
R_D = 10
R_RC = 11      # the arm in use (D/2 unless set)
R_ER = 12
R_X_PROBE = 13
R_MAX_STEP = 14
R_N_SCALARS = 15
#: Gauss-Legendre points of the static integrals L_e and c_k (smooth integrands: exact
#: to about 1e-15).
STATIC_QUADRATURE_POINTS = 200


@njit(**_JIT)
def raw_size(n):
    """Length of the raw parameter vector R for N = n modes."""
    return R_N_SCALARS + 3 * n + 12


@njit(**_JIT)
def assemble_work_size(n):
    """Floats of 1-D scratch space that :func:`assemble_in` needs for N = n modes (its
    Jacobians come in a separate (4, 6N, 6N) array)."""
    return 2 * STATIC_QUADRATURE_POINTS + 4 * 6 * n + 3 * n + N_INPUTS


@njit(**_JIT)
def assemble(R, M, jac, work):
    """Fill the packed model buffer M (its header N, nq already set) from the raw
    parameters R; ``jac`` (4, 6N, 6N) and ``work`` (assemble_work_size) are scratch."""
    n = int(M[M_N])
    nq = int(M[M_NQ])
    o = layout(n, nq)
    P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x = pack_views(M)
    cap, omega, mass = setup_views(M)
    assemble_in(R, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x, cap,
                omega, mass, jac, work)
    return o[N_BLOCKS]


@njit(**_JIT)
def assemble_in(R, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x, cap,
                omega, mass, jac, work):
    """The Galerkin model of one span from the raw parameters R, into the blocks of M:

    - the catenary y0_x = -sinh(m g (l - 2x)/(2H)), L_e = int (1 + y0_x^2)^(3/2) dx and
      c_k = int y0_x phi_k' dx by 200-point Gauss-Legendre (docs/MODEL.md s.2, s.4);
    - kap_k = (k pi/l)^2 l/2, the 3x3 mass block of each mode and its inverse, the
      uncoupled frequencies and the modal damping 2 xi omega (mass) (s.4-5);
    - the aerodynamic quadrature (nq Gauss-Legendre points), the support-field integrals,
      the probe points and the scalar parameters P (s.6-7);
    - the step-size table: the uncoupled cap and the spectral radius of the Jacobian at
      rest J0 + U J1 + U^2 J2 at STEP_CAP_WIND_SPEEDS, from three central-difference
      Jacobians (s.4.6).
    """
    n = kap.shape[0]
    nq = wq.shape[0]
    H, l, m, g = R[R_H], R[R_L], R[R_M], R[R_G]
    half = 0.5 * l
    mh = m * half
    Ih = R[R_I] * half
    er = R[R_ER]
    cos0 = math.cos(R[R_THETA0])
    sin0 = math.sin(R[R_THETA0])
    # static catenary (s.2): L_e and c_k
    ns_ = STATIC_QUADRATURE_POINTS
    xs = work[0:ns_]
    ws = work[ns_:2 * ns_]
    gauss_legendre(ns_, xs, ws)
    L_e = 0.0
    for k in range(n):
        c[k] = 0.0
    for i in range(ns_):
        x = xs[i] * l
        w = ws[i] * l
        slope = -math.sinh(m * g * (l - 2.0 * x) / (2.0 * H))
        L_e += w * (1.0 + slope * slope) ** 1.5
        for k in range(n):
            kp = (k + 1) * math.pi / l
            c[k] += w * slope * kp * math.cos(kp * x)
    EA_Le = R[R_E] * R[R_A] / L_e
    # modal stiffness, mass blocks, frequencies and damping (s.4-5)
    for k in range(n):
        kp = (k + 1) * math.pi / l
        kap[k] = kp * kp * half
        omega[0, k] = math.sqrt((H * kap[k] + EA_Le * c[k] * c[k]) / mh)
        omega[1, k] = math.sqrt(H * kap[k] / mh)
        omega[2, k] = math.sqrt(R[R_GJ] * kap[k] / Ih)
        b = mass[k]
        b[0, 0] = mh
        b[0, 1] = 0.0
        b[0, 2] = mh * er * cos0
        b[1, 0] = 0.0
        b[1, 1] = mh
        b[1, 2] = mh * er * sin0
        b[2, 0] = b[0, 2]
        b[2, 1] = b[1, 2]
        b[2, 2] = Ih
        _inverse3(b, minv[k])
        damp[0, k] = 2.0 * R[R_N_SCALARS + k] * omega[0, k] * mh
        damp[1, k] = 2.0 * R[R_N_SCALARS + n + k] * omega[1, k] * mh
        damp[2, k] = 2.0 * R[R_N_SCALARS + 2 * n + k] * omega[2, k] * Ih
        # int phi_k (1 - x/l) dx = l/(k pi), int phi_k x/l dx = -l cos(k pi)/(k pi)
        sup[0, k] = l / ((k + 1) * math.pi)
        sup[1, k] = -l * math.cos((k + 1) * math.pi) / ((k + 1) * math.pi)
    # aerodynamic quadrature and probes (s.6-7)
    gauss_legendre(nq, xq, wq)
    for i in range(nq):
        xq[i] = xq[i] * l
        wq[i] = wq[i] * l
        for k in range(n):
            phiq[i, k] = math.sin(xq[i] * (k + 1) * math.pi / l)
    for r in range(3):
        for j in range(4):
            aero[r, j] = R[R_N_SCALARS + 3 * n + 4 * r + j]
    probe_x[0] = 0.25 * l
    probe_x[1] = 0.5 * l
    probe_x[2] = 0.75 * l
    probe_x[3] = R[R_X_PROBE]
    for p in range(4):
        for k in range(n):
            probe_phi[p, k] = math.sin(probe_x[p] * (k + 1) * math.pi / l)
    P[P_H] = H
    P[P_EA_LE] = EA_Le
    P[P_GJ] = R[R_GJ]
    P[P_M] = m
    P[P_ER] = er
    P[P_COS0] = cos0
    P[P_SIN0] = sin0
    P[P_RHO] = R[R_RHO]
    P[P_D] = R[R_D]
    P[P_RC] = R[R_RC]
    P[P_L] = l
    P[P_SLOPE_A] = -math.sinh(m * g * (l - 0.0) / (2.0 * H))
    P[P_SLOPE_B] = -math.sinh(m * g * (l - 2.0 * l) / (2.0 * H))
    P[P_LIMIT_DISP] = LIMIT_DISPLACEMENT_FRACTION * l
    P[P_LIMIT_THETA] = LIMIT_THETA
    # step-size table (s.4.6)
    step_table(R[R_MAX_STEP], P, minv, kap, c, damp, phiq, wq, xq, sup, aero, cap, omega, jac,
               work[2 * ns_:])


@njit(**_JIT)
def step_table(max_step, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, cap, omega, jac, work):
    """The step-size table cap (docs/MODEL.md s.4.6) of an assembled model: cap[0] the
    uncoupled cap min(max_step, 0.25/omega_max) [s], cap[1:] the spectral radius [1/s] of
    the Jacobian at rest J0 + U J1 + U^2 J2 at STEP_CAP_WIND_SPEEDS, from three
    central-difference Jacobians of rhs at U = 0, 1, 2 m/s. ``jac`` (4, 6N, 6N) and
    ``work`` (24N + 3N + N_INPUTS) are scratch."""
    n = kap.shape[0]
    omega_max = 0.0
    for d in range(3):
        for k in range(n):
            omega_max = max(omega_max, omega[d, k])
    cap[0] = min(max_step, RK4_OMEGA_H_MAX / omega_max)
    ns = 6 * n
    sp = work[0:ns]
    sm = work[ns:2 * ns]
    dp = work[2 * ns:3 * ns]
    dm = work[3 * ns:4 * ns]
    f = work[4 * ns:4 * ns + 3 * n]
    u = work[4 * ns + 3 * n:4 * ns + 3 * n + N_INPUTS]
    for i in range(N_INPUTS):
        u[i] = 0.0
    for q in range(3):   # Jacobians at rest at U = 0, 1, 2 m/s
        u[IN_U] = float(q)
        J = jac[q]
        for col in range(ns):
            for i in range(ns):
                sp[i] = 0.0
                sm[i] = 0.0
            sp[col] = JACOBIAN_DELTA
            sm[col] = -JACOBIAN_DELTA
            rhs(sp, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, dp, f)
            rhs(sm, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, dm, f)
            for i in range(ns):
                J[i, col] = (dp[i] - dm[i]) / (2.0 * JACOBIAN_DELTA)
    Ja = jac[0]
    Jb = jac[1]
    Jc = jac[2]
    J = jac[3]
    for k in range(len(STEP_CAP_WIND_SPEEDS)):
        U = STEP_CAP_WIND_SPEEDS[k]
        for i in range(ns):
            for j in range(ns):
                # J0 + U J1 + U^2 J2 with J2 = (Jc - 2 Jb + Ja)/2, J1 = Jb - Ja - J2
                j2 = 0.5 * (Jc[i, j] - 2.0 * Jb[i, j] + Ja[i, j])
                j1 = Jb[i, j] - Ja[i, j] - j2
                J[i, j] = Ja[i, j] + U * j1 + U * U * j2
        cap[1 + k] = spectral_radius(J, ns)


@njit(**_JIT)
def _inverse3(b, inv):
    """inv = b^-1 of a 3x3 matrix (cofactors over the determinant)."""
    c00 = b[1, 1] * b[2, 2] - b[1, 2] * b[2, 1]
    c01 = b[1, 2] * b[2, 0] - b[1, 0] * b[2, 2]
    c02 = b[1, 0] * b[2, 1] - b[1, 1] * b[2, 0]
    det = b[0, 0] * c00 + b[0, 1] * c01 + b[0, 2] * c02
    inv[0, 0] = c00 / det
    inv[1, 0] = c01 / det
    inv[2, 0] = c02 / det
    inv[0, 1] = (b[0, 2] * b[2, 1] - b[0, 1] * b[2, 2]) / det
    inv[1, 1] = (b[0, 0] * b[2, 2] - b[0, 2] * b[2, 0]) / det
    inv[2, 1] = (b[0, 1] * b[2, 0] - b[0, 0] * b[2, 1]) / det
    inv[0, 2] = (b[0, 1] * b[1, 2] - b[0, 2] * b[1, 1]) / det
    inv[1, 2] = (b[0, 2] * b[1, 0] - b[0, 0] * b[1, 2]) / det
    inv[2, 2] = (b[0, 0] * b[1, 1] - b[0, 1] * b[1, 0]) / det


# -- numerical tools of the set-up (allocation-free: they compile into the native FMU) ----
_EPS = 2.220446049250313e-16  # double-precision machine epsilon


@njit(**_JIT)
def spectral_radius(a, n):
    """Return max |lambda| over the eigenvalues of the leading n x n block of
    the C-contiguous float64 array ``a``, which is overwritten as work space.

    Returns math.inf if an entry is not finite or the QR iteration fails,
    and 0.0 for n <= 0.
    """
    # Stage 0: reject NaN/inf input (x - x is NaN for inf/NaN, else 0).
    bad = 0.0
    for i in range(n):
        for j in range(n):
            bad += a[i, j] - a[i, j]
    if n <= 0 or bad != 0.0:
        return 0.0 if n <= 0 else math.inf

    # Stage 1: balance -- a diagonal similarity by powers of 2 that makes the
    # off-diagonal row and column norms comparable (exact, so eigenvalues
    # are unchanged; it only improves the accuracy of what follows).
    for sweep in range(200):
        changed = False
        for i in range(n):
            c = 0.0
            r = 0.0
            for j in range(n):
                if j != i:
                    c += math.fabs(a[j, i])
                    r += math.fabs(a[i, j])
            s = c + r
            if c == 0.0 or r == 0.0 or not s < math.inf:
                continue
            f = 1.0
            while c < 0.5 * r:
                c *= 4.0
                f *= 2.0
            while c > 2.0 * r:
                c *= 0.25
                f *= 0.5
            if (c + r) / f < 0.95 * s:
                changed = True
                for j in range(n):
                    a[i, j] /= f
                for j in range(n):
                    a[j, i] *= f
        if not changed:
            break

    # Stage 2: Householder reduction to upper Hessenberg form, carried out on
    # the transpose so that every inner loop runs along contiguous rows:
    # transpose, reduce to LOWER Hessenberg form (a[i, j] = 0 for j > i + 1),
    # transpose back.  Step k: the reflector H = I - beta v v^T (indices
    # k+1..n-1) zeroes a[k, k+2:]; v[0] is held in v0 and v[1:] in a[k, k+2:]
    # until H A H is done.
    for i in range(n):
        for j in range(i):
            t = a[i, j]
            a[i, j] = a[j, i]
            a[j, i] = t
    for k in range(n - 2):
        scale = 0.0
        for j in range(k + 1, n):
            scale = max(scale, math.fabs(a[k, j]))
        if scale == 0.0:
            continue
        ss = 0.0
        for j in range(k + 1, n):
            a[k, j] /= scale
            ss += a[k, j] * a[k, j]
        sigma = math.copysign(math.sqrt(ss), a[k, k + 1])
        v0 = a[k, k + 1] + sigma
        beta = 1.0 / (sigma * v0)          # = 2 / |v|^2
        # Right product A H on rows k+1 .. n-1 (rows < k are zero there).
        for i in range(k + 1, n):
            t = v0 * a[i, k + 1]
            for j in range(k + 2, n):
                t += a[i, j] * a[k, j]
            t *= beta
            a[i, k + 1] -= t * v0
            for j in range(k + 2, n):
                a[i, j] -= t * a[k, j]
        # Left product H A on rows k+1 .. n-1, all columns, by row updates:
        # build w = v^T A in row k+1, update rows i > k+1 by -beta v_i w, and
        # rebuild row k+1 of H A as -(w + sum_i v_i * new row i) / v0
        # (this uses beta |v|^2 = 2).
        for j in range(n):
            a[k + 1, j] *= v0
        for i in range(k + 2, n):
            vi = a[k, i]
            for j in range(n):
                a[k + 1, j] += vi * a[i, j]
        for i in range(k + 2, n):
            t = beta * a[k, i]
            for j in range(n):
                a[i, j] -= t * a[k + 1, j]
        for i in range(k + 2, n):
            vi = a[k, i]
            for j in range(n):
                a[k + 1, j] += vi * a[i, j]
        for j in range(n):
            a[k + 1, j] /= -v0
        # Row k of H A H is (-sigma * scale) e_{k+1}^T.
        a[k, k + 1] = -sigma * scale
        for j in range(k + 2, n):
            a[k, j] = 0.0
    for i in range(n):
        for j in range(i):
            t = a[i, j]
            a[i, j] = a[j, i]
            a[j, i] = t

    # Stage 3: Francis double-shift QR on the Hessenberg matrix (eigenvalues
    # only, so transformations are restricted to the active block l..hi).
    anorm = 0.0
    for i in range(n):
        for j in range(max(i - 1, 0), n):
            anorm += math.fabs(a[i, j])
    rho = 0.0
    shift = 0.0      # accumulated exceptional shifts
    hi = n - 1       # last row of the still-undeflated block
    its = 0          # iterations since the last deflation
    total = 0        # all iterations
    maxit = 30 * n
    while hi >= 0:
        # Find the largest l <= hi with a negligible a[l, l-1] (or l = 0).
        l = hi
        searching = True
        while searching and l > 0:
            s = math.fabs(a[l - 1, l - 1]) + math.fabs(a[l, l])
            if s == 0.0:
                s = anorm
            if math.fabs(a[l, l - 1]) <= _EPS * s:
                a[l, l - 1] = 0.0
                searching = False
            else:
                l -= 1
        x = a[hi, hi]
        y = a[hi - 1, hi - 1] if hi > 0 else 0.0
        w = a[hi, hi - 1] * a[hi - 1, hi] if hi > 0 else 0.0
        if l == hi:
            # A 1x1 block has split off: one real eigenvalue.
            rho = max(rho, math.fabs(x + shift))
            hi -= 1
            its = 0
        elif l == hi - 1:
            # A 2x2 block has split off: a real or complex-conjugate pair.
            p = 0.5 * (y - x)
            q = p * p + w
            z = math.sqrt(math.fabs(q))
            x += shift
            if q >= 0.0:
                z = p + math.copysign(z, p)
                rho = max(rho, math.fabs(x + z))
                if z != 0.0:
                    rho = max(rho, math.fabs(x - w / z))
                else:
                    rho = max(rho, math.fabs(x))
            else:
                rho = max(rho, math.hypot(x + p, z))
            hi -= 2
            its = 0
        elif total >= maxit:
            # No convergence within 30 n iterations in total: give up.
            rho = math.inf
            hi = -1
        else:
            if its == 10 or its == 20:
                # Exceptional shift to break a stagnating cycle.
                shift += x
                for i in range(hi + 1):
                    a[i, i] -= x
                s = math.fabs(a[hi, hi - 1]) + math.fabs(a[hi - 1, hi - 2])
                x = 0.75 * s
                y = x
                w = -0.4375 * s * s
            its += 1
            total += 1
            # Find the start m >= l of the bulge: the first column of
            # (A - s1 I)(A - s2 I) is (p, q, r, 0, ...)^T at row m; start
            # where two small consecutive sub-diagonals let a[m, m-1] go.
            m = hi - 2
            searching = True
            while searching:
                z = a[m, m]
                r = x - z
                s = y - z
                p = (r * s - w) / a[m + 1, m] + a[m, m + 1]
                q = a[m + 1, m + 1] - z - r - s
                r = a[m + 2, m + 1]
                s = math.fabs(p) + math.fabs(q) + math.fabs(r)
                p /= s
                q /= s
                r /= s
                if m == l:
                    searching = False
                else:
                    u = math.fabs(a[m, m - 1]) * (math.fabs(q) + math.fabs(r))
                    v = math.fabs(p) * (math.fabs(a[m - 1, m - 1])
                                        + math.fabs(z)
                                        + math.fabs(a[m + 1, m + 1]))
                    if u <= _EPS * v:
                        searching = False
                    else:
                        m -= 1
            for i in range(m + 2, hi + 1):
                a[i, i - 2] = 0.0
                if i != m + 2:
                    a[i, i - 3] = 0.0
            # Chase the bulge down with 3x3 (last one 2x2) reflectors.
            for k in range(m, hi):
                last = k == hi - 1
                x = 1.0
                if k != m:
                    p = a[k, k - 1]
                    q = a[k + 1, k - 1]
                    r = 0.0 if last else a[k + 2, k - 1]
                    x = math.fabs(p) + math.fabs(q) + math.fabs(r)
                    if x != 0.0:
                        p /= x
                        q /= x
                        r /= x
                s = math.copysign(math.sqrt(p * p + q * q + r * r), p)
                if x != 0.0 and s != 0.0:
                    if k == m:
                        if l != m:
                            a[k, k - 1] = -a[k, k - 1]
                    else:
                        a[k, k - 1] = -s * x
                    p += s
                    x = p / s
                    y = q / s
                    z = r / s
                    q /= p
                    r /= p
                    # Reflector from the left: rows k..k+2, columns k..hi.
                    for j in range(k, hi + 1):
                        p = a[k, j] + q * a[k + 1, j]
                        if not last:
                            p += r * a[k + 2, j]
                            a[k + 2, j] -= p * z
                        a[k + 1, j] -= p * y
                        a[k, j] -= p * x
                    # Reflector from the right: columns k..k+2, rows l..k+3.
                    for i in range(l, min(hi, k + 3) + 1):
                        p = x * a[i, k] + y * a[i, k + 1]
                        if not last:
                            p += z * a[i, k + 2]
                            a[i, k + 2] -= p * r
                        a[i, k + 1] -= p * q
                        a[i, k] -= p
    if not rho < math.inf:
        rho = math.inf   # no convergence, or overflow/NaN on the way
    return rho


@njit(**_JIT)
def gauss_legendre(n, x, w):
    """Fill x[0:n], w[0:n] with the n-point Gauss-Legendre nodes (ascending)
    and weights on [0, 1]; the caller supplies x and w of length >= n."""
    for i in range((n + 1) // 2):
        # Newton's method for the i-th largest root t of P_n on [-1, 1].
        t = math.cos(math.pi * (i + 0.75) / (n + 0.5))
        u = 1.0 - t
        stage = 0        # 0: iterating, 1: extra step taken, 2: done
        p = 0.0
        dp = 1.0
        for it in range(103):
            # P_n(t) by the three-term recurrence, and P_n'(t) by
            # P_k' = t P_{k-1}' + k P_{k-1}.  For t > 1/2 the recurrence is
            # run on the differences d_k = P_k - P_{k-1} with u = 1 - t
            # (Reinsch's form), which avoids the ~n^1.5 eps error growth of
            # the plain recurrence near t = 1.
            dp = 0.0
            if t > 0.5:
                p = 1.0
                d = 0.0
                for k in range(1, n + 1):
                    dp = t * dp + k * p
                    d = ((k - 1.0) * d - (2.0 * k - 1.0) * u * p) / k
                    p += d
            else:
                p = 1.0
                q = 0.0
                for k in range(1, n + 1):
                    dp = t * dp + k * p
                    r = q
                    q = p
                    p = ((2.0 * k - 1.0) * t * q - (k - 1.0) * r) / k
            if stage == 2:
                break    # p, dp are now evaluated at the final root
            # Newton step; once |dt| <= 1e-15, take exactly one more.
            dt = p / dp
            t -= dt
            u = 1.0 - t
            if stage == 1 or it == 101:
                stage = 2
            elif math.fabs(dt) <= 1e-15:
                stage = 1
        # Weight 2 / ((1 - t^2) P_n'(t)^2) on [-1, 1], halved for [0, 1].
        # The exact root is t - p/dp (below one ulp of t); since
        # d log w / dt = -2t / (1 - t^2) at a root, correct w to first
        # order, which removes an O(n^2 ulp) relative error near t = 1.
        omt2 = u * (1.0 + t)
        wi = (1.0 + 2.0 * t * (p / dp) / omt2) / (omt2 * dp * dp)
        # Map t to [0, 1] and mirror: 1 - xh is exact (Sterbenz), so the
        # nodes are exactly symmetric about 1/2.
        xh = 0.5 + 0.5 * t
        if 2 * i + 1 == n:
            xh = 0.5     # middle node of odd n (t = 0 up to rounding)
        x[n - 1 - i] = xh
        x[i] = 1.0 - xh
        w[n - 1 - i] = wi
        w[i] = wi
