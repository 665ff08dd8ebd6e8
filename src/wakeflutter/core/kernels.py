"""Compiled kernel of the exact 2- and 3-DOF stability engine (docs/theory.md §5).

One fused pass per position, from the assembled matrices M, C0, Cv, K0, Kv to the
critical speed, kind and onset frequency: the characteristic polynomial's coefficients
a_k(t), the Hurwitz conditions with the rounding-scale noise drop, Bernstein first-root
isolation with de Casteljau subdivision, bracketed Newton refinement, the onset frequency
and (three DOFs) the flutter polish on p(iω̂, t) = 0. It follows the numpy reference of
:func:`wakeflutter.core.stability.critical_speed_reference` step by step (same formulas, same
tolerances, same decisions), so the two agree to rounding; ``tests/test_kernels.py``
checks that on random batches.

Positions are split into blocks of :data:`BLOCK` that run in parallel threads
(``prange``); each block allocates its scratch once and reuses it for every position,
so the working set is a few kB per thread and the memory is the output arrays only.

The kernel is compiled on first use and cached on disk (``cache=True``): ~20–25 s once
per environment, ~0.5 s to load in every later process (docs/performance.md).
"""

from __future__ import annotations

import os
from math import comb

import numpy as np

try:
    from numba import njit, prange
    HAVE_NUMBA = True
except ImportError:     # pragma: no cover - numba is optional ([fast]); numpy path used
    HAVE_NUMBA = False

#: Positions per parallel block (scratch is allocated once per block).
BLOCK = 512

NOISE = 64 * np.finfo(float).eps
SUSPECT = 1e-8
MAX_DEPTH = 60
RTOL = 1e-13
MAX_ITER = 60
POLISH_ITER = 3

STABLE, FLUTTER, DIVERGENCE, NO_DATA = 0, 1, 2, 3


def enabled() -> bool:
    """Whether the compiled kernel is used: numba importable and not switched off.

    Set the environment variable ``WAKEFLUTTER_KERNEL=0`` (or ``numpy``) to force the
    numpy reference path everywhere (read at each call, so tests can switch it).
    """
    flag = os.environ.get("WAKEFLUTTER_KERNEL", "1").strip().lower()
    return HAVE_NUMBA and flag not in ("0", "numpy", "off", "false", "no")


def _bernstein_matrices(max_degree: int = 15) -> np.ndarray:
    out = np.zeros((max_degree + 1, max_degree + 1, max_degree + 1))
    for d in range(max_degree + 1):
        for i in range(d + 1):
            for j in range(i + 1):
                out[d, i, j] = comb(i, j) / comb(d, j)
    return out


BERN = _bernstein_matrices()

# Hurwitz determinants as (weight, indices of a_k), padded with -1 (see stability.py).
_H4 = [(1, (1, 2, 3)), (-1, (4, 1, 1)), (-1, (0, 3, 3))]
_H6_D3 = [(1, (3, 4, 5)), (-1, (2, 5, 5)), (-1, (3, 3, 6)), (1, (1, 5, 6))]
_H6 = [
    (-1, (0, 0, 5, 5, 5)), (-3, (0, 1, 3, 5, 6)), (2, (0, 1, 4, 5, 5)), (1, (0, 2, 3, 5, 5)),
    (1, (0, 3, 3, 3, 6)), (-1, (0, 3, 3, 4, 5)), (-1, (1, 1, 1, 6, 6)), (2, (1, 1, 2, 5, 6)),
    (1, (1, 1, 3, 4, 6)), (-1, (1, 1, 4, 4, 5)), (-1, (1, 2, 2, 5, 5)), (-1, (1, 2, 3, 3, 6)),
    (1, (1, 2, 3, 4, 5)),
]


def _table(terms):
    w = np.array([t[0] for t in terms], dtype=float)
    idx = np.full((len(terms), 5), -1, dtype=np.int64)
    for i, (_, f) in enumerate(terms):
        idx[i, :len(f)] = f
    return w, idx


H_LAST = {2: _table(_H4), 3: _table(_H6)}
H_D3 = _table(_H6_D3)


def _jit(**kw):
    if HAVE_NUMBA:
        # error_model="numpy": x / 0 gives inf or NaN as in the numpy reference
        return njit(cache=True, fastmath=False, error_model="numpy", **kw)
    return lambda f: f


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


# --- the characteristic polynomial and the Hurwitz conditions -----------------------------

@_jit(inline="always")
def _entries(e, n, mass_s, row_s, c0, cv, k0, kv, p, absval):
    """Dense (μ^i t^j, i, j < 3) coefficients of every entry of μ²M̂ + μĈ(t) + K̂(t)."""
    for r in range(n):
        for c in range(n):
            for i in range(3):
                for j in range(3):
                    e[r, c, i, j] = 0.0
            v00 = k0[p, r, c] * row_s[r, 0]
            v02 = kv[p, r, c] * row_s[r, 1]
            v10 = c0[p, r, c] * row_s[r, 2]
            v11 = cv[p, r, c] * row_s[r, 3]
            v20 = mass_s[r, c]
            if absval:
                v00, v02, v10, v11, v20 = abs(v00), abs(v02), abs(v10), abs(v11), abs(v20)
            e[r, c, 0, 0] = v00
            e[r, c, 0, 2] = v02
            e[r, c, 1, 0] = v10
            e[r, c, 1, 1] = v11
            e[r, c, 2, 0] = v20


@_jit(inline="always")
def _mul_add(a, ai, aj, b, w, out):
    """out[:ai+2, :aj+2] += w · a[:ai, :aj] · b (b a 3 × 3 entry), skipping b's zeros."""
    for bi in range(3):
        for bj in range(3):
            bv = b[bi, bj]
            if bv == 0.0:
                continue
            bv = w * bv
            for i in range(ai):
                for j in range(aj):
                    out[i + bi, j + bj] += a[i, j] * bv


@_jit(inline="always")
def _char_poly(e, n, sgn, minor, out):
    """det (sgn = −1) or permanent (sgn = +1, of absolute values) into out (2n+1, 2n+1)."""
    for i in range(7):
        for j in range(7):
            out[i, j] = 0.0
    if n == 2:
        _mul_add(e[0, 0], 3, 3, e[1, 1], 1.0, out)
        _mul_add(e[0, 1], 3, 3, e[1, 0], sgn, out)
        return
    # n == 3: expansion along the first row, minor = e[1, a] e[2, b] ∓ e[1, b] e[2, a]
    cols = ((1, 2), (0, 2), (0, 1))
    for c in range(3):
        ca, cb = cols[c]
        for i in range(5):
            for j in range(5):
                minor[i, j] = 0.0
        _mul_add(e[1, ca], 3, 3, e[2, cb], 1.0, minor)
        _mul_add(e[1, cb], 3, 3, e[2, ca], sgn, minor)
        w = 1.0 if (c != 1 or sgn > 0) else -1.0
        _mul_add(minor, 5, 5, e[0, c], w, out)


@_jit(inline="always")
def _hurwitz(a, deg, weights, idx, absval, out, buf):
    """Σ w Π a_k(t) (a_k trimmed to degree deg − k) into out; returns its length."""
    length = 0
    for term in range(weights.shape[0]):
        # product of the listed a_k, left to right, in buf[0] (length lb)
        k = idx[term, 0]
        lb = deg - k + 1
        for j in range(lb):
            buf[0, j] = a[k, j]
        for f in range(1, idx.shape[1]):
            k = idx[term, f]
            if k < 0:
                break
            lk = deg - k + 1
            for j in range(lb + lk - 1):
                buf[1, j] = 0.0
            for i in range(lb):
                for j in range(lk):
                    buf[1, i + j] += buf[0, i] * a[k, j]
            lb = lb + lk - 1
            for j in range(lb):
                buf[0, j] = buf[1, j]
        w = abs(weights[term]) if absval else weights[term]
        if lb > length:
            for j in range(length, lb):
                out[j] = 0.0
            length = lb
        for j in range(lb):
            out[j] += w * buf[0, j]
    return length


@_jit(inline="always")
def _conditions(a, n, absval, h_w, h_idx, d3_w, d3_idx, last, oth, olen, buf):
    """Δ_{2n−1} into last (returns its length); the other conditions into oth, olen."""
    deg = 2 * n
    m_last = _hurwitz(a, deg, h_w, h_idx, absval, last, buf)
    for k in range(deg + 1):
        olen[k] = deg - k + 1
        for j in range(deg - k + 1):
            oth[k, j] = a[k, j]
    n_oth = deg + 1
    if n == 3:
        olen[n_oth] = _hurwitz(a, deg, d3_w, d3_idx, absval, oth[n_oth], buf)
        n_oth += 1
    return m_last, n_oth


@_jit(inline="always")
def _small0(c, m, scale):
    big = scale
    for j in range(m):
        big = max(big, abs(c[j]))
    return abs(c[0]) <= SUSPECT * big


@_jit()
def _scale0(a, weights, idx):
    """Σ |w| Π |a_k(0)|: the size of the terms that cancel in a Hurwitz determinant at t⁰."""
    total = 0.0
    for term in range(weights.shape[0]):
        prod = abs(weights[term])
        for f in range(idx.shape[1]):
            k = idx[term, f]
            if k < 0:
                break
            prod *= abs(a[k, 0])
        total += prod
    return total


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


# --- the fused pass ------------------------------------------------------------------------

@_jit(inline="always")
def _solve_one(p, n, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, d3_w, d3_idx, bern,
               e, minor, a, ab, last, lastb, oth, othb, olen, olenb, buf, stack, work):
    """Scaled onset t, kind and ω̂ of position p."""
    if not ok_in[p]:
        return np.nan, NO_DATA, np.nan
    _entries(e, n, mass_s, row_s, c0, cv, k0, kv, p, False)
    _char_poly(e, n, -1.0, minor, a)
    deg = 2 * n
    for k in range(deg + 1):
        for j in range(deg + 1):
            if not np.isfinite(a[k, j]):
                return np.nan, NO_DATA, np.nan
    m_last, n_oth = _conditions(a, n, False, h_w, h_idx, d3_w, d3_idx, last, oth, olen, buf)
    suspect = _small0(last, m_last, _scale0(a, h_w, h_idx))
    for q in range(n_oth):
        suspect = suspect or _small0(oth[q], olen[q], 0.0)
    if n == 3:
        suspect = suspect or _small0(oth[n_oth - 1], olen[n_oth - 1], _scale0(a, d3_w, d3_idx))
    if suspect:
        # rounding scale: the same formulas with every term in absolute value
        _entries(e, n, mass_s, row_s, c0, cv, k0, kv, p, True)
        _char_poly(e, n, 1.0, minor, ab)
        _conditions(ab, n, True, h_w, h_idx, d3_w, d3_idx, lastb, othb, olenb, buf)
        for j in range(m_last):
            if abs(last[j]) <= NOISE * lastb[j]:
                last[j] = 0.0
        for q in range(n_oth):
            for j in range(olen[q]):
                if abs(oth[q, j]) <= NOISE * othb[q, j]:
                    oth[q, j] = 0.0
    s_a0 = _sign_at_zero_plus(oth[0], olen[0])
    start_unstable = _sign_at_zero_plus(last, m_last) < 0 or s_a0 < 0
    for q in range(n_oth):
        start_unstable = start_unstable or _sign_at_zero_plus(oth[q], olen[q]) < 0
    if start_unstable:
        t = 0.0
        kind = DIVERGENCE if s_a0 < 0 else FLUTTER
    else:
        t_div = _first_root(oth[0], olen[0], bern, stack, work)
        t_flut = _first_root(last, m_last, bern, stack, work)
        if np.isnan(t_div):
            t_div = np.inf
        if np.isnan(t_flut):
            t_flut = np.inf
        t = min(t_div, t_flut)
        if not np.isfinite(t):
            return np.nan, STABLE, np.nan
        kind = DIVERGENCE if t_div <= t_flut else FLUTTER
    if kind == DIVERGENCE:
        return t, kind, 0.0
    w = _frequency(a, n, t)
    if n == 3 and t > 0:
        t, w = _polish(a, n, t, w)
    return t, kind, w


@_jit()
def _solve_block(start, stop, n, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, d3_w,
                 d3_idx, bern, t_out, kind_out, w_out):
    """Positions start..stop−1 with one set of scratch arrays.

    A serial function of its own: inside a parallel loop body every scratch array handed
    to a helper costs an atomic reference count (measured ~80 ns per call); here the
    helpers are inlined and the scratch stays in L1.
    """
    e = np.empty((3, 3, 3, 3))
    minor = np.empty((5, 5))
    a = np.empty((7, 7))
    ab = np.empty((7, 7))
    last = np.empty(16)
    lastb = np.empty(16)
    oth = np.empty((8, 16))
    othb = np.empty((8, 16))
    olen = np.empty(8, dtype=np.int64)
    olenb = np.empty(8, dtype=np.int64)
    buf = np.empty((2, 16))
    stack = np.empty((2 * MAX_DEPTH + 4, 19))
    work = np.empty((3, 16))
    for p in range(start, stop):
        if not ok_in[p]:
            t_out[p] = np.nan
            kind_out[p] = NO_DATA
            w_out[p] = np.nan
            continue
        t, kind, w = _solve_one(p, n, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx,
                                d3_w, d3_idx, bern, e, minor, a, ab, last, lastb, oth,
                                othb, olen, olenb, buf, stack, work)
        t_out[p] = t
        kind_out[p] = kind
        w_out[p] = w


@_jit(parallel=True)
def _solve(n, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, d3_w, d3_idx, bern,
           t_out, kind_out, w_out):
    n_pos = t_out.shape[0]
    n_blocks = (n_pos + BLOCK - 1) // BLOCK
    for blk in prange(n_blocks):
        _solve_block(blk * BLOCK, min(n_pos, (blk + 1) * BLOCK), n, mass_s, row_s, c0, cv,
                     k0, kv, ok_in, h_w, h_idx, d3_w, d3_idx, bern, t_out, kind_out, w_out)


def critical_speed(system, speed_max: float, omega_ref: float, valid=None):
    """The compiled equivalent of :func:`wakeflutter.core.stability.critical_speed`.

    For n = 2 or 3 DOFs only (the caller falls back to the reference otherwise).
    Returns scaled arrays: the critical speed [m s-1], kind (int8), frequency [Hz].
    """
    m = np.asarray(system.mass, dtype=float)
    n = m.shape[0]
    arrays = [np.asarray(x, dtype=float) for x in (system.damping0, system.damping_per_speed,
                                                   system.stiffness0,
                                                   system.stiffness_per_speed2)]
    batch = np.broadcast_shapes(*(x.shape[:-2] for x in arrays))
    n_pos = int(np.prod(batch)) if batch else 1
    c0, cv, k0, kv = (np.ascontiguousarray(np.broadcast_to(x, batch + (n, n))
                                           .reshape(n_pos, n, n)) for x in arrays)
    row = 1.0 / (np.diag(m) * omega_ref**2)
    row_s = np.ascontiguousarray(np.stack([row, row * speed_max**2, row * omega_ref,
                                           row * omega_ref * speed_max], axis=1))
    mass_s = np.ascontiguousarray(m * row[:, None] * omega_ref**2)
    ok = np.ones(n_pos, dtype=np.bool_) if valid is None else \
        np.ascontiguousarray(np.asarray(valid, dtype=bool).reshape(n_pos))
    h_w, h_idx = H_LAST[n]
    d3_w, d3_idx = H_D3
    t = np.empty(n_pos)
    kind = np.empty(n_pos, dtype=np.int8)
    w = np.empty(n_pos)
    _solve(n, mass_s, row_s, c0, cv, k0, kv, ok, h_w, h_idx, d3_w, d3_idx, BERN, t, kind, w)
    return t * speed_max, kind, w * omega_ref / (2 * np.pi)
