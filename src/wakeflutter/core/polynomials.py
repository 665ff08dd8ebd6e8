"""Batched polynomial arithmetic and exact real-root isolation on [0, 1].

Polynomials are numpy arrays whose *last* axis holds the coefficients in increasing
power: ``c[..., j]`` multiplies ``t**j``. Every function works on any number of leading
(batch) axes at once; Python loops run over coefficient indices or subdivision levels,
never over the batch.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np


def polymul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two batched polynomials (broadcast over the leading axes)."""
    na, nb = a.shape[-1], b.shape[-1]
    shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1]) + (na + nb - 1,)
    out = np.zeros(shape)
    for i in range(na):
        out[..., i:i + nb] += a[..., i:i + 1] * b
    return out


def polyadd(*polys: np.ndarray) -> np.ndarray:
    """Sum of batched polynomials of possibly different degrees."""
    n = max(p.shape[-1] for p in polys)
    shape = np.broadcast_shapes(*(p.shape[:-1] for p in polys)) + (n,)
    out = np.zeros(shape)
    for p in polys:
        out[..., : p.shape[-1]] += p
    return out


def polymul2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of batched bivariate polynomials, coefficients on the last two axes."""
    (ia, ja), (ib, jb) = a.shape[-2:], b.shape[-2:]
    shape = np.broadcast_shapes(a.shape[:-2], b.shape[:-2]) + (ia + ib - 1, ja + jb - 1)
    out = np.zeros(shape)
    for i in range(ia):
        for j in range(ja):
            out[..., i:i + ib, j:j + jb] += a[..., i:i + 1, j:j + 1] * b
    return out


def det_poly2(p: np.ndarray, bound: bool = False) -> np.ndarray:
    """Determinant of a batched n×n matrix of bivariate polynomials (n ≤ 3).

    ``p`` has shape (..., n, n, I, J); the result (..., n(I-1)+1, n(J-1)+1). With
    ``bound`` every Leibniz term is added (the permanent): pass |p| to get the scale of
    the rounding error of each coefficient.
    """
    n = p.shape[-4]
    if n == 1:
        return p[..., 0, 0, :, :].copy()
    if n == 2:
        perms = (((0, 1), 1), ((1, 0), -1))
    elif n == 3:
        perms = (((0, 1, 2), 1), ((1, 2, 0), 1), ((2, 0, 1), 1),
                 ((0, 2, 1), -1), ((2, 1, 0), -1), ((1, 0, 2), -1))
    else:
        raise ValueError(f"det_poly2 supports n <= 3, got {n}")
    total = None
    for cols, sign in perms:
        term = p[..., 0, cols[0], :, :]
        for r in range(1, n):
            term = polymul2(term, p[..., r, cols[r], :, :])
        term = term if (bound or sign > 0) else -term
        total = term if total is None else total + term
    return total


def polyval(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Evaluate batched polynomials ``c`` (..., m) at ``t`` (...) by Horner's rule."""
    p = np.array(c[..., -1], dtype=float) + 0 * t
    for j in range(c.shape[-1] - 2, -1, -1):
        p = p * t + c[..., j]
    return p


def polyval_deriv(c: np.ndarray, t: np.ndarray):
    """Value and first derivative of batched polynomials at ``t``."""
    p = np.array(c[..., -1], dtype=float) + 0 * t
    dp = np.zeros_like(p)
    for j in range(c.shape[-1] - 2, -1, -1):
        dp = dp * t + p
        p = p * t + c[..., j]
    return p, dp


def sign_at_zero_plus(c: np.ndarray) -> np.ndarray:
    """Sign of each polynomial just to the right of t = 0 (its lowest non-zero term).

    Rows that are identically zero get 0.
    """
    nonzero = c != 0
    first = np.argmax(nonzero, axis=-1)
    value = np.take_along_axis(c, first[..., None], axis=-1)[..., 0]
    return np.where(nonzero.any(axis=-1), np.sign(value), 0.0)


@lru_cache(maxsize=32)
def _power_to_bernstein_matrix(degree: int) -> np.ndarray:
    m = np.zeros((degree + 1, degree + 1))
    for i in range(degree + 1):
        for j in range(i + 1):
            m[i, j] = comb(i, j) / comb(degree, j)
    return m


def power_to_bernstein(c: np.ndarray) -> np.ndarray:
    """Bernstein coefficients on [0, 1] of power-basis polynomials (last axis)."""
    return c @ _power_to_bernstein_matrix(c.shape[-1] - 1).T


def sign_variations(b: np.ndarray) -> np.ndarray:
    """Number of sign changes along the last axis, zeros skipped (rows of a 2-D array)."""
    s = np.sign(b)
    nz = s != 0
    idx = np.where(nz, np.arange(b.shape[-1]), -1)
    last = np.maximum.accumulate(idx, axis=-1)
    # sign of the previous non-zero entry, for each entry
    prev_idx = np.concatenate([np.full(b.shape[:-1] + (1,), -1), last[..., :-1]], axis=-1)
    prev = np.take_along_axis(s, np.maximum(prev_idx, 0), axis=-1)
    change = nz & (prev_idx >= 0) & (prev != s)
    return change.sum(axis=-1)


def split_bernstein(b: np.ndarray):
    """de Casteljau subdivision at t = 1/2: Bernstein coefficients of both halves."""
    d = b.shape[-1] - 1
    left = np.empty_like(b)
    right = np.empty_like(b)
    work = b.copy()
    left[..., 0] = work[..., 0]
    right[..., d] = work[..., d]
    for r in range(1, d + 1):
        work = 0.5 * (work[..., :-1] + work[..., 1:])
        left[..., r] = work[..., 0]
        right[..., d - r] = work[..., -1]
    return left, right


def first_root_in_unit_interval(c: np.ndarray, max_depth: int = 60,
                                rtol: float = 1e-15) -> np.ndarray:
    """Smallest t in (0, 1] at which each polynomial changes sign (an odd-order root).

    Exact root isolation: a polynomial whose Bernstein coefficients on an interval show
    no sign change has no root there, and one change means exactly one (simple) root.
    Intervals with more changes are halved (de Casteljau) until each is decided, so no
    root is missed however close it lies to another. Each isolated first root is then
    refined by bracketed Newton iteration on the power-basis polynomial. Even-order
    roots (tangencies: no sign change) are not reported.

    Parameters
    ----------
    c : ndarray, shape (N, m)
        Power-basis coefficients.
    max_depth : int
        Subdivision levels (interval width 2**-max_depth).
    rtol : float
        Relative tolerance of the Newton refinement on t.

    Returns
    -------
    ndarray, shape (N,)
        The first sign-change root, NaN where there is none (or the row is not finite).
    """
    c = np.asarray(c, dtype=float)
    n_rows = c.shape[0]
    result = np.full(n_rows, np.nan)
    if n_rows == 0:
        return result
    scale = np.max(np.abs(c), axis=-1, keepdims=True)
    finite = np.isfinite(scale[:, 0]) & (scale[:, 0] > 0)
    c = np.where(finite[:, None], c / np.where(finite[:, None], scale, 1.0), 0.0)
    rows = np.flatnonzero(finite)
    bern = power_to_bernstein(c[rows])
    lo = np.zeros(rows.size)
    hi = np.ones(rows.size)
    best_hi = np.full(n_rows, np.inf)
    iso_rows, iso_lo, iso_hi = [], [], []
    for depth in range(max_depth + 1):
        keep = lo < best_hi[rows]
        rows, lo, hi, bern = rows[keep], lo[keep], hi[keep], bern[keep]
        if rows.size == 0:
            break
        var = sign_variations(bern)
        one = var == 1
        if depth == max_depth:
            # unresolved clusters narrower than 2**-max_depth: a root if the ends differ
            one = (var >= 1) & (np.sign(bern[:, 0]) != np.sign(bern[:, -1]))
        if np.any(one):
            iso_rows.append(rows[one])
            iso_lo.append(lo[one])
            iso_hi.append(hi[one])
            np.minimum.at(best_hi, rows[one], hi[one])
        many = var >= 2
        if depth == max_depth or not np.any(many):
            break
        rows, lo, hi, bern = rows[many], lo[many], hi[many], bern[many]
        left, right = split_bernstein(bern)
        mid = 0.5 * (lo + hi)
        rows = np.concatenate([rows, rows])
        lo, hi = np.concatenate([lo, mid]), np.concatenate([mid, hi])
        bern = np.concatenate([left, right])
    if not iso_rows:
        return result
    rows = np.concatenate(iso_rows)
    lo = np.concatenate(iso_lo)
    hi = np.concatenate(iso_hi)
    order = np.lexsort((lo, rows))
    rows, lo, hi = rows[order], lo[order], hi[order]
    first = np.ones(rows.size, dtype=bool)
    first[1:] = rows[1:] != rows[:-1]
    rows, lo, hi = rows[first], lo[first], hi[first]
    result[rows] = refine_root(c[rows], lo, hi, rtol=rtol)
    return result


def refine_root(c: np.ndarray, lo: np.ndarray, hi: np.ndarray, rtol: float = 1e-15,
                max_iter: int = 100) -> np.ndarray:
    """Bracketed Newton iteration for the sign change of each polynomial in (lo, hi].

    The bracket is kept by the sign at ``hi``: ``lo`` may be a root itself (t = 0 for
    an undamped structure) and carry no sign.
    """
    lo = lo.copy()
    hi = hi.copy()
    s_hi = np.sign(polyval(c, hi))
    out = np.where(s_hi == 0, hi, np.nan)
    active = np.flatnonzero(s_hi != 0)
    lo, hi, s_hi = lo[active], hi[active], s_hi[active]
    t = 0.5 * (lo + hi)
    for _ in range(max_iter):
        if active.size == 0:
            break
        f, df = polyval_deriv(c[active], t)
        right = np.sign(f) == s_hi
        hi = np.where(right, t, hi)
        lo = np.where(right, lo, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_new = t - f / df
        bad = ~np.isfinite(t_new) | (t_new <= lo) | (t_new >= hi)
        t_new = np.where(bad, 0.5 * (lo + hi), t_new)
        done = (np.abs(t_new - t) <= rtol * np.abs(t_new)) | (f == 0) | (hi - lo <= rtol * hi)
        out[active[done]] = np.where(f[done] == 0, t[done], t_new[done])
        keep = ~done
        active, t, lo, hi, s_hi = active[keep], t_new[keep], lo[keep], hi[keep], s_hi[keep]
    if active.size:
        out[active] = t
    return out
