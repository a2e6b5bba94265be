"""The kernel's own linear algebra and quadrature: the 3x3 inverse of the mass blocks, the
spectral radius of a dense matrix (balancing, Householder reduction to Hessenberg form,
Francis double-shift QR) and the Gauss-Legendre nodes and weights on [0, 1].

They serve the set-up (docs/MODEL.md s.2, s.4-6 and the step-size table of s.4.6) and
compile into the native FMU, which has no LAPACK, no numpy allocator and no exceptions:
hence they allocate nothing, raise nothing and work in place on the caller's arrays.
"""
import math

from numba import njit

from .constants import _JIT


@njit(**_JIT)
def inverse3(b, inv):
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


# -- spectral radius and Gauss-Legendre (allocation-free: they compile into the native FMU)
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
