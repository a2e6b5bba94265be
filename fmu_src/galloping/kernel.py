"""Compiled kernel: the nonlinear right-hand side, RK4 stepping and the outputs.

This is the only place where the equations of motion of docs/MODEL.md s.3-7 are evaluated.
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
    """Time derivative ds of the state s (docs/MODEL.md s.3-7). f (3, N) is scratch space.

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
        f[0, j] = -H_tau * kap[j] * s[j] - tau * c[j] - damp[0, j] * s[3 * n + j] - m * sv_tt
        f[1, j] = -H_tau * kap[j] * s[n + j] - damp[1, j] * s[4 * n + j] - m * sw_tt
        f[2, j] = (-P[P_GJ] * kap[j] * s[2 * n + j] - damp[2, j] * s[5 * n + j]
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
            f[0, j] += wp * Fv
            f[1, j] += wp * Fw
            f[2, j] += wp * Mt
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
            ds[(3 + r) * n + j] = minv[j, r, 0] * f[0, j] + minv[j, r, 1] * f[1, j] + minv[j, r, 2] * f[2, j]


@njit(**_JIT)
def advance(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero):
    """Advance s in place by n_sub classical RK4 steps of h [s]; return a STATUS_* code.

    Stops at the first sub-step whose state is not finite or beyond the limits in P.
    """
    ns = s.shape[0]
    n = kap.shape[0]
    k1 = np.empty(ns)
    k2 = np.empty(ns)
    k3 = np.empty(ns)
    k4 = np.empty(ns)
    tmp = np.empty(ns)
    f = np.empty((3, n))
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
    """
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
    # scratch in one allocation: the state derivative, rhs's f and the load integrals
    work = np.empty(9 * n + 4)
    ds = work[:6 * n]
    f = work[6 * n:9 * n].reshape((3, n))
    loads = work[9 * n:]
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


@njit(**_JIT)
def packed_size(n, nq):
    """Length of the packed model buffer M for N = n modes and nq quadrature points."""
    return M_HEADER + N_PARAMS + 9 * n + n + n + 3 * n + nq * n + nq + nq + 2 * n + 12 + 4 * n + 4


@njit(inline="always", **_JIT)
def pack_views(M):
    """Views into the packed model buffer M: (P, minv, kap, c, damp, phiq, wq, xq, sup,
    aero, probe_phi, probe_x), the arguments of advance() (the first ten) and outputs()
    (all twelve).

    Layout after the header (N = n modes, nq points): P (N_PARAMS), minv (N, 3, 3),
    kap (N), c (N), damp (3, N), phiq (nq, N), wq (nq), xq (nq), sup (2, N), aero (3, 4),
    probe_phi (4, N), probe_x (4).

    One buffer instead of twelve arrays makes a call from Python cheap (numba checks
    the type of every argument at each call: about 50 ns per array).
    """
    n = int(M[M_N])
    nq = int(M[M_NQ])
    o = M_HEADER
    P = M[o:o + N_PARAMS]
    o += N_PARAMS
    minv = M[o:o + 9 * n].reshape((n, 3, 3))
    o += 9 * n
    kap = M[o:o + n]
    o += n
    c = M[o:o + n]
    o += n
    damp = M[o:o + 3 * n].reshape((3, n))
    o += 3 * n
    phiq = M[o:o + nq * n].reshape((nq, n))
    o += nq * n
    wq = M[o:o + nq]
    o += nq
    xq = M[o:o + nq]
    o += nq
    sup = M[o:o + 2 * n].reshape((2, n))
    o += 2 * n
    aero = M[o:o + 12].reshape((3, 4))
    o += 12
    probe_phi = M[o:o + 4 * n].reshape((4, n))
    o += 4 * n
    probe_x = M[o:o + 4]
    return P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x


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
def step(s, u, h, n_sub, M, backup, out):
    """One communication step of a co-simulation master, in one compiled call.

    Checks the inputs u (input_ok; else STATUS_BAD_INPUT and nothing changes),
    copies s into backup (same size), advances s in place by n_sub RK4 steps of h [s]
    (exactly as advance()), and then either fills out (as outputs()) and returns
    STATUS_OK, or, when a sub-step fails, restores s and returns the failure's STATUS_*
    code. ``M`` is the packed model buffer (pack_views).
    """
    if not input_ok(u, M[M_HEADER + P_LIMIT_DISP]):
        return STATUS_BAD_INPUT
    P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x = pack_views(M)
    ns = s.shape[0]
    for i in range(ns):
        backup[i] = s[i]
    status = advance(s, u, h, n_sub, P, minv, kap, c, damp, phiq, wq, xq, sup, aero)
    if status != STATUS_OK:
        for i in range(ns):
            s[i] = backup[i]
        return status
    outputs(s, u, P, minv, kap, c, damp, phiq, wq, xq, sup, aero, probe_phi, probe_x, out)
    return STATUS_OK
