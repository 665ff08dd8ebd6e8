"""Root isolation and refinement of the compiled stability kernel (core/kernels.py).

Univariate polynomials in t = V0/Vmax as coefficient arrays c[:m] (t^0 first): Horner
evaluation, sign variations, Bernstein first-root isolation on (0, 1] with de Casteljau
subdivision, bracketed Newton refinement; and the onset frequency and three-DOF flutter
polish. Each follows its numpy reference in core/polynomials.py and core/stability.py step
by step (same formulas, tolerances and decisions).
"""

from __future__ import annotations

from math import comb

import numpy as np

from . import kernels_n2
from .compiled import jit as _jit

MAX_DEPTH = 60
RTOL = 1e-13
MAX_ITER = 60
POLISH_ITER = 3


def _bernstein_matrices(max_degree: int = 15) -> np.ndarray:
    out = np.zeros((max_degree + 1, max_degree + 1, max_degree + 1))
    for d in range(max_degree + 1):
        for i in range(d + 1):
            for j in range(i + 1):
                out[d, i, j] = comb(i, j) / comb(d, j)
    return out


BERN = _bernstein_matrices()

# --- univariate polynomial helpers (coefficients of t^0 .. t^(m-1)) ----------------------

@_jit()
def _polyval(c, m, t):
    p = c[m - 1]
    for j in range(m - 2, -1, -1):
        p = p * t + c[j]
    return p


@_jit()
def _polyval_deriv(c, m, t):
    p = c[m - 1]
    dp = 0.0
    for j in range(m - 2, -1, -1):
        dp = dp * t + p
        p = p * t + c[j]
    return p, dp


@_jit()
def _sign(x):
    if x > 0:
        return 1.0
    if x < 0:
        return -1.0
    return 0.0


@_jit(inline="always")
def _sign_at_zero_plus(c, m):
    for j in range(m):
        if c[j] != 0.0:
            return _sign(c[j])
    return 0.0


@_jit()
def _variations(b, m):
    count = 0
    last = 0.0
    for i in range(m):
        s = _sign(b[i])
        if s * last < 0:
            count += 1
        if s != 0:
            last = s
    return count


@_jit()
def _refine(c, m, lo, hi, f_lo, f_hi):
    """Bracketed Newton for the sign change in (lo, hi] (as polynomials.refine_root)."""
    _, df_hi = _polyval_deriv(c, m, hi)
    s_hi = _sign(f_hi) if f_hi != 0 else -_sign(df_hi)
    if hi <= lo or s_hi == 0:
        return hi
    # 16-point sign scan: the points with the sign of hi form a suffix
    width = hi - lo
    new_lo = lo
    new_hi = hi
    for k in range(1, 17):
        pt = lo + (k / 16.0) * width
        if k == 16 or _sign(_polyval(c, m, pt)) == s_hi:
            new_hi = pt
            if k > 1:
                new_lo = lo + ((k - 1) / 16.0) * width
            break
    lo, hi = new_lo, new_hi
    t = 0.5 * (lo + hi)
    for _ in range(MAX_ITER):
        f, df = _polyval_deriv(c, m, t)
        if _sign(f) == s_hi:
            hi = t
        else:
            lo = t
        step = f / df if df != 0 else (np.inf if f != 0 else np.nan)
        newton = t - step
        conv = np.isfinite(step) and abs(step) <= RTOL * abs(t)
        bad = (not np.isfinite(newton)) or newton <= lo or newton >= hi
        t_new = 0.5 * (lo + hi) if bad else newton
        if f == 0:
            return t
        if conv:
            return min(max(newton, lo), hi)
        if hi - lo <= RTOL * hi:
            return t_new
        t = t_new
    return t


@_jit()
def _first_root(c, m, bern_mat, stack, work):
    """Smallest sign-change root in (0, 1] (as polynomials.first_root_in_unit_interval).

    ``stack`` (2 MAX_DEPTH + 4, 3 + 16) holds pending intervals: lo, hi, depth,
    Bernstein coefficients; ``work`` (3, 16) is scratch. Depth-first, left half first, so the first
    isolated interval is the leftmost one.
    """
    scale = 0.0
    for j in range(m):
        a = abs(c[j])
        if not a <= scale:          # also catches NaN
            scale = a
    if not (np.isfinite(scale) and scale > 0):
        return np.nan
    for j in range(m):
        c[j] = c[j] / scale
    d = m - 1
    if m == 5 or m == 7:        # the same sums, unrolled (kernels_n2.py)
        kernels_n2.to_bernstein(c, m, stack[0, 3:])
    else:
        for i in range(m):
            s = 0.0
            for j in range(i + 1):
                s += bern_mat[d, i, j] * c[j]
            stack[0, 3 + i] = s
    if _variations(stack[0, 3:], m) == 0:
        return np.nan
    at_one = stack[0, 3 + d] == 0 and stack[0, 3 + d - 1] != 0
    stack[0, 0] = 0.0
    stack[0, 1] = 1.0
    stack[0, 2] = 0.0
    top = 1
    while top > 0:
        top -= 1
        lo = stack[top, 0]
        hi = stack[top, 1]
        depth = int(stack[top, 2])
        if depth < 0:       # a root exactly on a split point
            return _refine(c, m, lo, hi, 0.0, 0.0)
        b = stack[top, 3:]
        var = _variations(b, m)
        if depth == MAX_DEPTH:
            if var >= 1 and _sign(b[0]) != _sign(b[d]):
                return _refine(c, m, lo, hi, b[0], b[d])
            continue
        if var == 0:
            continue
        if var == 1:
            return _refine(c, m, lo, hi, b[0], b[d])
        # de Casteljau at 1/2 (in place on work[1]): left into work[0], right into stack
        for i in range(m):
            work[1, i] = b[i]
        work[0, 0] = b[0]
        work[2, d] = b[d]
        for r in range(1, d + 1):
            for i in range(d - r + 1):
                work[1, i] = 0.5 * (work[1, i] + work[1, i + 1])
            work[0, r] = work[1, 0]
            work[2, d - r] = work[1, d - r]
        mid = 0.5 * (lo + hi)
        # a root exactly on the split point belongs to neither open half: keep it when
        # the polynomial changes sign through it
        on_mid = work[0, d] == 0 and _sign(work[0, d - 1]) * _sign(work[2, 1]) < 0
        # push right, the mid point, then left (popped first)
        stack[top, 0] = mid
        stack[top, 1] = hi
        stack[top, 2] = depth + 1
        for i in range(m):
            stack[top, 3 + i] = work[2, i]
        top += 1
        if on_mid:
            stack[top, 0] = mid
            stack[top, 1] = mid
            stack[top, 2] = -1.0
            top += 1
        stack[top, 0] = lo
        stack[top, 1] = mid
        stack[top, 2] = depth + 1
        for i in range(m):
            stack[top, 3 + i] = work[0, i]
        top += 1
    if at_one:
        return _refine(c, m, 1.0, 1.0, 0.0, 0.0)
    return np.nan


# --- onset frequency and the three-DOF polish ----------------------------------------------

@_jit()
def _positive(x):
    return x if x > 0 else np.nan


@_jit()
def _frequency(a, n, t):
    """Scaled ω̂ of the crossing pair at t (as stability.onset_frequency)."""
    m = 2 * n + 1
    if n == 2:
        w2 = _polyval(a[1], m, t) / _polyval(a[3], m, t)
    else:
        a0, a1, a2, a3 = (_polyval(a[0], m, t), _polyval(a[1], m, t), _polyval(a[2], m, t),
                          _polyval(a[3], m, t))
        a4, a5, a6 = _polyval(a[4], m, t), _polyval(a[5], m, t), _polyval(a[6], m, t)
        qa, qb, qc = a5, -a3, a1
        dd = qb * qb - 4 * qa * qc
        disc = np.sqrt(dd if (dd > 0.0 or np.isnan(dd)) else 0.0)
        c1 = _positive((-qb + disc) / (2 * qa))
        c2 = _positive((-qb - disc) / (2 * qa))
        c3 = _positive(qc / -qb if abs(qa) < 1e-300 else np.nan)
        # the candidate that best satisfies the even part (first of equals, as argmin)
        w2 = c1
        best = _even_residual(a0, a2, a4, a6, c1)
        r = _even_residual(a0, a2, a4, a6, c2)
        if r < best:
            w2, best = c2, r
        r = _even_residual(a0, a2, a4, a6, c3)
        if r < best:
            w2 = c3
    if np.isnan(w2):
        return np.nan
    return np.sqrt(w2 if w2 > 0.0 else 0.0)


@_jit()
def _even_residual(a0, a2, a4, a6, x):
    r = abs(a0 - a2 * x + a4 * x * x - a6 * x ** 3)
    return r if np.isfinite(r) else np.inf


@_jit()
def _polish(a, n, t, w):
    """Newton on p(iω̂, t) = 0 (as stability.polish_flutter)."""
    nk = 2 * n + 1
    t0, w0 = t, w
    for _ in range(POLISH_ITER):
        p = 0j
        dp_dt = 0j
        dp_dw = 0j
        iw = 1j * w
        power = 1.0 + 0j
        prev = 0j
        for k in range(nk):
            val, der = _polyval_deriv(a[k], nk, t)
            p += val * power
            dp_dt += der * power
            if k:
                dp_dw += (val * k * 1j) * prev
            prev = power
            power = power * iw
        det = dp_dw.real * dp_dt.imag - dp_dt.real * dp_dw.imag
        dw = -(p.real * dp_dt.imag - dp_dt.real * p.imag) / det
        dt = -(dp_dw.real * p.imag - dp_dw.imag * p.real) / det
        if np.isfinite(dw) and np.isfinite(dt):
            w = w + dw
            t = t + dt
    if np.isfinite(t) and abs(t - t0) <= 1e-3 and t > 0 and t <= 1.0 and w > 0:
        return t, w
    return t0, w0
