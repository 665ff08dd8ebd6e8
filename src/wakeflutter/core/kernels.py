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

The kernel is compiled on first use and cached on disk (``cache=True``): ~40 s of CPU once
per environment, ~0.5 s to load in every later process (docs/performance.md).
"""

from __future__ import annotations

import numpy as np

from . import kernels_n2
from .compiled import HAVE_NUMBA, jit, parallel_kernels
from .compiled import enabled as enabled  # re-exported: stability reads kernels.enabled()
from .kernel_roots import (
    BERN,
    MAX_DEPTH,
    _first_root,
    _frequency,
    _polish,
    _sign_at_zero_plus,
)

if HAVE_NUMBA:
    from numba import prange
else:       # pragma: no cover - numba is optional ([fast]); numpy path used
    prange = range

#: Positions per parallel block (scratch is allocated once per block).
BLOCK = 512

NOISE = 64 * np.finfo(float).eps
SUSPECT = 1e-8

STABLE, FLUTTER, DIVERGENCE, NO_DATA = 0, 1, 2, 3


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


_jit = jit


@_jit(inline="always")
def _row(matrices, p):
    """Position p's row of a batch of matrices (N, n, n), or row 0 when one (1, n, n) is
    shared by the batch (the structure's C0 and K0: no copy per position)."""
    return p if matrices.shape[0] > 1 else 0


# --- the characteristic polynomial and the Hurwitz conditions -----------------------------

@_jit(inline="always")
def _entries(e, n, mass_s, row_s, c0, cv, k0, kv, p, absval):
    """Dense (μ^i t^j, i, j < 3) coefficients of every entry of μ²M̂ + μĈ(t) + K̂(t)."""
    for r in range(n):
        for c in range(n):
            for i in range(3):
                for j in range(3):
                    e[r, c, i, j] = 0.0
            v00 = k0[_row(k0, p), r, c] * row_s[r, 0]
            v02 = kv[_row(kv, p), r, c] * row_s[r, 1]
            v10 = c0[_row(c0, p), r, c] * row_s[r, 2]
            v11 = cv[_row(cv, p), r, c] * row_s[r, 3]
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


# --- the fused pass ------------------------------------------------------------------------

@_jit(inline="always")
def _earliest_onset(t_div, t_flut):
    """(t, kind) of the earlier of the divergence and flutter roots (NaN: none; a tie is
    divergence), or (NaN, STABLE) when there is neither."""
    if np.isnan(t_div):
        t_div = np.inf
    if np.isnan(t_flut):
        t_flut = np.inf
    t = min(t_div, t_flut)
    if not np.isfinite(t):
        return np.nan, STABLE
    return t, (DIVERGENCE if t_div <= t_flut else FLUTTER)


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
        t, kind = _earliest_onset(_first_root(oth[0], olen[0], bern, stack, work),
                                  _first_root(last, m_last, bern, stack, work))
        if kind == STABLE:
            return np.nan, STABLE, np.nan
    if kind == DIVERGENCE:
        return t, kind, 0.0
    w = _frequency(a, n, t)
    if n == 3 and t > 0:
        t, w = _polish(a, n, t, w)
    return t, kind, w


@_jit(inline="always")
def _quadratic_in_t2_positive(c0, c2, c4):
    """Whether a0(t) = c0 + c2 t² + c4 t⁴ (two DOFs: det K̂(t), even in t) is positive on
    [0, 1] by a margin of 1e-9 (|c0| + |c2| + |c4|), from the minimum of the quadratic in
    u = t² on [0, 1] in closed form. Then the Bernstein search finds no sign change
    either (its rounding is ~1e-15 of that scale), so skipping it changes no result; the
    search often subdivides there (c2 < 0: the control polygon dips below the curve)."""
    margin = 1e-9 * (abs(c0) + abs(c2) + abs(c4))
    low = min(c0, c0 + c2 + c4)
    if c4 > 0 and 0 < -c2 < 2 * c4:     # the vertex u* = −c2 / (2 c4) inside (0, 1)
        low = min(low, c0 - c2 * c2 / (4 * c4))
    return low > margin


@_jit(inline="always")
def _solve_one_2dof(p, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, bern, a, last,
                    stack, work):
    """:func:`_solve_one` for two DOFs, bit for bit, with the formation unrolled.

    The degrees are constants here and the Hurwitz conditions are a's rows themselves (no
    copy). A row with a near-zero t⁰ coefficient, whose noise drop needs the rounding
    scale, returns kind −1: the caller hands it to the general code.
    """
    if not ok_in[p]:
        return np.nan, NO_DATA, np.nan
    if not kernels_n2.form(mass_s, row_s, c0, cv, k0, kv, p, a, last):
        return np.nan, NO_DATA, np.nan
    finite = 0.0
    for k in range(5):
        for j in range(5 - k):
            finite += a[k, j] * 0.0
    if finite != 0.0:       # an inf or NaN coefficient (x * 0 is NaN for those only)
        return np.nan, NO_DATA, np.nan
    m_last = kernels_n2.HURWITZ_LENGTH
    suspect = _small0(last, m_last, _scale0(a, h_w, h_idx))
    for q in range(5):
        suspect = suspect or _small0(a[q], 5 - q, 0.0)
    if suspect:
        return np.nan, -1, np.nan
    s_a0 = _sign_at_zero_plus(a[0], 5)
    start_unstable = _sign_at_zero_plus(last, m_last) < 0 or s_a0 < 0
    for q in range(5):
        start_unstable = start_unstable or _sign_at_zero_plus(a[q], 5 - q) < 0
    if start_unstable:
        return 0.0, (DIVERGENCE if s_a0 < 0 else FLUTTER), (0.0 if s_a0 < 0 else
                                                            _frequency(a, 2, 0.0))
    # a0 is scaled in place by the root search; the frequency needs a1 and a3 only
    t_div = np.nan if _quadratic_in_t2_positive(a[0, 0], a[0, 2], a[0, 4]) else \
        _first_root(a[0], 5, bern, stack, work)
    t, kind = _earliest_onset(t_div, _first_root(last, m_last, bern, stack, work))
    if kind == STABLE:
        return np.nan, STABLE, np.nan
    if kind == DIVERGENCE:
        return t, DIVERGENCE, 0.0
    return t, FLUTTER, _frequency(a, 2, t)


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


@_jit()
def _solve_block_2dof(start, stop, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, bern,
                      t_out, kind_out, w_out):
    """:func:`_solve_block` for two DOFs with :func:`_solve_one_2dof`. Its rare rows are
    left with kind −1 for the general pass (called from here, the general code would be
    linked and optimised into this function again: ~50 s more compile time)."""
    a = np.empty((7, 7))
    last = np.empty(16)
    stack = np.empty((2 * MAX_DEPTH + 4, 19))
    work = np.empty((3, 16))
    for p in range(start, stop):
        t, kind, w = _solve_one_2dof(p, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx,
                                     bern, a, last, stack, work)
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


@_jit(parallel=True)
def _solve_2dof(mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, bern, t_out, kind_out,
                w_out):
    n_pos = t_out.shape[0]
    n_blocks = (n_pos + BLOCK - 1) // BLOCK
    for blk in prange(n_blocks):
        _solve_block_2dof(blk * BLOCK, min(n_pos, (blk + 1) * BLOCK), mass_s, row_s, c0, cv,
                          k0, kv, ok_in, h_w, h_idx, bern, t_out, kind_out, w_out)


@_jit()
def _solve_serial(n, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, d3_w, d3_idx, bern,
                  t_out, kind_out, w_out):
    """:func:`_solve` on the calling thread (:func:`~.compiled.serial_kernels`)."""
    _solve_block(0, t_out.shape[0], n, mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx,
                 d3_w, d3_idx, bern, t_out, kind_out, w_out)


@_jit()
def _solve_2dof_serial(mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx, bern, t_out,
                       kind_out, w_out):
    """:func:`_solve_2dof` on the calling thread."""
    _solve_block_2dof(0, t_out.shape[0], mass_s, row_s, c0, cv, k0, kv, ok_in, h_w, h_idx,
                      bern, t_out, kind_out, w_out)


def critical_speed(system, speed_max: float, omega_ref: float, valid=None,
                   unrolled: bool = True):
    """The compiled equivalent of :func:`wakeflutter.core.stability.critical_speed`.

    For n = 2 or 3 DOFs only (the caller falls back to the reference otherwise).
    Returns scaled arrays: the critical speed [m s-1], kind (int8), frequency [Hz].
    ``unrolled=False`` runs two DOFs through the general loops as well (the tests check
    that both give the same bits).
    """
    m = np.asarray(system.mass, dtype=float)
    n = m.shape[0]
    arrays = [np.asarray(x, dtype=float) for x in (system.damping0, system.damping_per_speed,
                                                   system.stiffness0,
                                                   system.stiffness_per_speed2)]
    batch = np.broadcast_shapes(*(x.shape[:-2] for x in arrays))
    n_pos = int(np.prod(batch)) if batch else 1
    # a matrix shared by the batch stays one (1, n, n) array (the kernels read row 0)
    c0, cv, k0, kv = (np.ascontiguousarray(x.reshape(1, n, n)) if x.ndim == 2 else
                      np.ascontiguousarray(np.broadcast_to(x, batch + (n, n))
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
    threads = parallel_kernels()
    solve, solve_2dof = (_solve, _solve_2dof) if threads else \
        (_solve_serial, _solve_2dof_serial)
    if unrolled and n == 2:
        solve_2dof(mass_s, row_s, c0, cv, k0, kv, ok, h_w, h_idx, BERN, t, kind, w)
        rare = np.flatnonzero(kind < 0)
        if rare.size:       # near-zero t⁰ coefficients: the general loops' noise drop
            sub = tuple(x[rare] if x.shape[0] > 1 else x for x in (c0, cv, k0, kv))
            t_r, kind_r, w_r = np.empty(rare.size), np.empty(rare.size, np.int8), \
                np.empty(rare.size)
            solve(n, mass_s, row_s, *sub, np.ones(rare.size, np.bool_), h_w, h_idx, d3_w,
                  d3_idx, BERN, t_r, kind_r, w_r)
            t[rare], kind[rare], w[rare] = t_r, kind_r, w_r
    else:
        solve(n, mass_s, row_s, c0, cv, k0, kv, ok, h_w, h_idx, d3_w, d3_idx, BERN, t, kind,
              w)
    return t * speed_max, kind, w * omega_ref / (2 * np.pi)
