"""Batched polynomial arithmetic and exact real-root isolation on [0, 1].

Layout: coefficients come *first*, the batch last, so that every operation is a
contiguous vector operation over positions: ``c[j, ...]`` multiplies ``t**j``; a
bivariate polynomial has ``c[i, j, ...]`` for ``mu**i t**j``. Python loops run over
coefficient indices or subdivision levels, never over the batch.
"""

from __future__ import annotations

from functools import lru_cache
from math import comb

import numpy as np


def polymul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product of two batched polynomials (coefficients on axis 0)."""
    na, nb = a.shape[0], b.shape[0]
    shape = (na + nb - 1,) + np.broadcast_shapes(a.shape[1:], b.shape[1:])
    out = np.zeros(shape)
    for i in range(na):
        out[i:i + nb] += a[i] * b
    return out


def polyadd(*polys: np.ndarray) -> np.ndarray:
    """Sum of batched polynomials of possibly different degrees."""
    n = max(p.shape[0] for p in polys)
    shape = (n,) + np.broadcast_shapes(*(p.shape[1:] for p in polys))
    out = np.zeros(shape)
    for p in polys:
        out[: p.shape[0]] += p
    return out


def sparse_det(p, bound: bool = False) -> dict:
    """Determinant of an n×n matrix (n ≤ 3) of sparse bivariate polynomials.

    ``p[r][c]`` maps (i, j) — the powers of μ and t — to a coefficient (array over the
    batch, or scalar); only non-zero terms are present, so no work is spent on the
    structural zeros of a mass-spring-damper entry (m μ² + (c0 + c1 t) μ + k0 + k2 t²).
    With ``bound`` every term is added (the permanent; pass absolute values).
    """
    n = len(p)
    if n == 1:
        return dict(p[0][0])
    if n == 2:
        perms = (((0, 1), 1), ((1, 0), -1))
    elif n == 3:
        perms = (((0, 1, 2), 1), ((1, 2, 0), 1), ((2, 0, 1), 1),
                 ((0, 2, 1), -1), ((2, 1, 0), -1), ((1, 0, 2), -1))
    else:
        raise ValueError(f"sparse_det supports n <= 3, got {n}")
    total: dict = {}
    for cols, sign in perms:
        term = p[0][cols[0]]
        for r in range(1, n):
            term = _sparse_mul(term, p[r][cols[r]])
        w = 1.0 if (bound or sign > 0) else -1.0
        for key, val in term.items():
            total[key] = total[key] + w * val if key in total else w * val
    return total


def _sparse_mul(a: dict, b: dict) -> dict:
    out: dict = {}
    for (i1, j1), va in a.items():
        for (i2, j2), vb in b.items():
            key = (i1 + i2, j1 + j2)
            prod = va * vb
            out[key] = out[key] + prod if key in out else prod
    return out


def sparse_to_dense(terms: dict, shape_ij, batch: int) -> np.ndarray:
    """Dense (I, J, N) coefficients of a sparse bivariate polynomial."""
    out = np.zeros(tuple(shape_ij) + (batch,))
    for (i, j), v in terms.items():
        out[i, j] += v
    return out


def polyval(c: np.ndarray, t) -> np.ndarray:
    """Evaluate batched polynomials ``c`` (m, ...) at ``t`` by Horner's rule."""
    p = c[-1] + 0 * np.asarray(t, dtype=float)
    for j in range(c.shape[0] - 2, -1, -1):
        p = p * t + c[j]
    return p


def polyval_deriv(c: np.ndarray, t):
    """Value and first derivative of batched polynomials (m, ...) at ``t``."""
    p = c[-1] + 0 * np.asarray(t, dtype=float)
    dp = np.zeros_like(p)
    for j in range(c.shape[0] - 2, -1, -1):
        dp = dp * t + p
        p = p * t + c[j]
    return p, dp


def sign_at_zero_plus(c: np.ndarray) -> np.ndarray:
    """Sign of each polynomial (m, N) just right of t = 0: its lowest non-zero term.

    Identically zero polynomials get 0.
    """
    out = np.sign(c[0])
    zero = np.flatnonzero(out == 0)          # only these need the lowest non-zero term
    if zero.size:
        sub = c[:, zero]
        nonzero = sub != 0
        first = np.argmax(nonzero, axis=0)
        value = np.take_along_axis(sub, first[None, :], axis=0)[0]
        out[zero] = np.where(nonzero.any(axis=0), np.sign(value), 0.0)
    return out


@lru_cache(maxsize=32)
def _power_to_bernstein_matrix(degree: int) -> np.ndarray:
    m = np.zeros((degree + 1, degree + 1))
    for i in range(degree + 1):
        for j in range(i + 1):
            m[i, j] = comb(i, j) / comb(degree, j)
    return m


def power_to_bernstein(c: np.ndarray) -> np.ndarray:
    """Bernstein coefficients on [0, 1] of power-basis polynomials (m, N)."""
    return _power_to_bernstein_matrix(c.shape[0] - 1) @ c


def sign_variations(b: np.ndarray) -> np.ndarray:
    """Sign changes along axis 0 of (m, N), zeros skipped."""
    count = np.zeros(b.shape[1:], dtype=np.int64)
    last = np.zeros(b.shape[1:])
    for row in b:
        s = np.sign(row)
        count += (s * last < 0)
        last = np.where(s != 0, s, last)
    return count


def split_bernstein(b: np.ndarray):
    """de Casteljau subdivision at t = 1/2 of (m, N): Bernstein coefficients of both halves."""
    d = b.shape[0] - 1
    left = np.empty_like(b)
    right = np.empty_like(b)
    work = b
    left[0] = work[0]
    right[d] = work[d]
    for r in range(1, d + 1):
        work = 0.5 * (work[:-1] + work[1:])
        left[r] = work[0]
        right[d - r] = work[-1]
    return left, right


def first_root_in_unit_interval(c: np.ndarray, max_depth: int = 60,
                                rtol: float = 1e-13) -> np.ndarray:
    """Smallest t in (0, 1] at which each polynomial changes sign (an odd-order root).

    Exact root isolation: a polynomial whose Bernstein coefficients on an interval show
    no sign change has no root there, and one change means exactly one (simple) root.
    Intervals with more changes are halved (de Casteljau) until each is decided, so no
    root is missed however close it lies to another. Each isolated first root is then
    refined by bracketed Newton iteration on the power-basis polynomial. Even-order
    roots (tangencies: no sign change) are not reported.

    Parameters
    ----------
    c : ndarray, shape (m, N)
        Power-basis coefficients (coefficients first).
    max_depth : int
        Subdivision levels (interval width 2**-max_depth).
    rtol : float
        Relative size of the last Newton step (the error is then ~ rtol²).

    Returns
    -------
    ndarray, shape (N,)
        The first sign-change root, NaN where there is none (or the row is not finite).
    """
    c = np.asarray(c, dtype=float)
    n_rows = c.shape[1]
    result = np.full(n_rows, np.nan)
    if n_rows == 0:
        return result
    scale = np.max(np.abs(c), axis=0)
    finite = np.isfinite(scale) & (scale > 0)
    c = c / np.where(finite, scale, 1.0)
    bern = power_to_bernstein(c)
    # quick exit: most rows have no sign change at all on [0, 1]
    var = sign_variations(bern)
    rows = np.flatnonzero(finite & (var > 0))
    bern = bern[:, rows]
    var = var[rows]
    lo = np.zeros(rows.size)
    hi = np.ones(rows.size)
    best_hi = np.full(n_rows, np.inf)
    iso_rows, iso_lo, iso_hi, iso_flo, iso_fhi = [], [], [], [], []
    # a root exactly at t = 1 with a sign change into it (Bernstein: b[-1] = 0, b[-2] != 0)
    at_one = (bern[-1] == 0) & (bern[-2] != 0)
    if np.any(at_one):
        iso_rows.append(rows[at_one])
        iso_lo.append(np.ones(at_one.sum()))
        iso_hi.append(np.ones(at_one.sum()))
        iso_flo.append(np.zeros(at_one.sum()))
        iso_fhi.append(np.zeros(at_one.sum()))
        np.minimum.at(best_hi, rows[at_one], 1.0)
    for depth in range(max_depth + 1):
        if depth:
            keep = lo < best_hi[rows]
            rows, lo, hi, bern = rows[keep], lo[keep], hi[keep], bern[:, keep]
            if rows.size == 0:
                break
            var = sign_variations(bern)
        one = var == 1
        if depth == max_depth:
            # unresolved clusters narrower than 2**-max_depth: a root if the ends differ
            one = (var >= 1) & (np.sign(bern[0]) != np.sign(bern[-1]))
        if np.any(one):
            iso_rows.append(rows[one])
            iso_lo.append(lo[one])
            iso_hi.append(hi[one])
            iso_flo.append(bern[0, one])
            iso_fhi.append(bern[-1, one])
            np.minimum.at(best_hi, rows[one], hi[one])
        many = var >= 2
        if depth == max_depth or not np.any(many):
            break
        rows, lo, hi, bern = rows[many], lo[many], hi[many], bern[:, many]
        left, right = split_bernstein(bern)
        mid = 0.5 * (lo + hi)
        # a root exactly on the split point belongs to neither open half: keep it when the
        # polynomial changes sign through it (adjacent coefficients of opposite signs)
        on_mid = (left[-1] == 0) & (np.sign(left[-2]) * np.sign(right[1]) < 0)
        if np.any(on_mid):
            iso_rows.append(rows[on_mid])
            iso_lo.append(mid[on_mid])
            iso_hi.append(mid[on_mid])
            iso_flo.append(np.zeros(on_mid.sum()))
            iso_fhi.append(np.zeros(on_mid.sum()))
            np.minimum.at(best_hi, rows[on_mid], mid[on_mid])
        rows = np.concatenate([rows, rows])
        lo, hi = np.concatenate([lo, mid]), np.concatenate([mid, hi])
        bern = np.concatenate([left, right], axis=1)
    if not iso_rows:
        return result
    rows = np.concatenate(iso_rows)
    lo = np.concatenate(iso_lo)
    hi = np.concatenate(iso_hi)
    f_lo = np.concatenate(iso_flo)
    f_hi = np.concatenate(iso_fhi)
    order = np.lexsort((lo, rows))
    rows, lo, hi, f_lo, f_hi = rows[order], lo[order], hi[order], f_lo[order], f_hi[order]
    first = np.ones(rows.size, dtype=bool)
    first[1:] = rows[1:] != rows[:-1]
    rows, lo, hi, f_lo, f_hi = rows[first], lo[first], hi[first], f_lo[first], f_hi[first]
    result[rows] = refine_root(c[:, rows], lo, hi, rtol=rtol, f_lo=f_lo, f_hi=f_hi)
    return result


def refine_root(c: np.ndarray, lo: np.ndarray, hi: np.ndarray, rtol: float = 1e-13,
                max_iter: int = 60, f_lo=None, f_hi=None) -> np.ndarray:
    """Bracketed Newton iteration for the sign change of each polynomial in (lo, hi].

    Stops when a Newton step is below ``rtol`` relative: convergence being quadratic, the
    error after that step is of order rtol², i.e. at rounding (a stricter test would only
    chase the last bits). ``c`` is (m, N). The bracket is kept by the sign at ``hi``:
    ``lo`` may be a root itself (t = 0 for an undamped structure) and carry no sign.
    ``f_lo``, ``f_hi`` are the
    end values from the isolating Bernstein coefficients, when known: where a neighbouring
    root sits within rounding of an end, only the arithmetic that isolated the root knows
    on which side it lies, and its signs must be the ones used.
    """
    lo = lo.copy()
    hi = hi.copy()
    p_hi, df_hi = polyval_deriv(c, hi)
    f_lo = polyval(c, lo) if f_lo is None else f_lo
    f_hi = p_hi if f_hi is None else f_hi
    # the sign just left of hi: of p(hi), or, where hi is itself a root, of −p′(hi)
    s_hi = np.where(f_hi != 0, np.sign(f_hi), -np.sign(df_hi))
    out = np.where((hi <= lo) | (s_hi == 0), hi, np.nan)
    active = np.flatnonzero(np.isnan(out))
    lo, hi, s_hi = lo[active], hi[active], s_hi[active]
    # narrow the bracket 16-fold by a 16-point sign scan (exactly one sign change
    # lies inside: the points with the sign of hi form a suffix), then Newton starts
    # close enough to converge quadratically instead of bisecting from [0, 1]
    frac = np.arange(1, 17)[:, None] / 16.0
    cc = c[:, active]
    for _ in range(1):
        pts = lo + frac * (hi - lo)
        side = np.sign(polyval(cc, pts)) == s_hi
        side[-1] = True
        k = np.argmax(side, axis=0)
        new_hi = np.take_along_axis(pts, k[None, :], axis=0)[0]
        new_lo = np.where(k > 0, np.take_along_axis(pts, np.maximum(k - 1, 0)[None, :],
                                                    axis=0)[0], lo)
        lo, hi = new_lo, new_hi
    t = 0.5 * (lo + hi)
    for _ in range(max_iter):
        if active.size == 0:
            break
        f, df = polyval_deriv(c[:, active], t)
        right = np.sign(f) == s_hi
        hi = np.where(right, t, hi)
        lo = np.where(right, lo, t)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = f / df
        newton = t - step
        # converged: the Newton step itself is below rtol (judged before the safeguard,
        # which would replace a step landing on the bracket end by a bisection)
        conv = np.isfinite(step) & (np.abs(step) <= rtol * np.abs(t))
        bad = ~np.isfinite(newton) | (newton <= lo) | (newton >= hi)
        t_new = np.where(bad, 0.5 * (lo + hi), newton)
        done = conv | (f == 0) | (hi - lo <= rtol * hi)
        final = np.where(f == 0, t, np.where(conv, np.clip(newton, lo, hi), t_new))
        out[active[done]] = final[done]
        keep = ~done
        active, t, lo, hi, s_hi = active[keep], t_new[keep], lo[keep], hi[keep], s_hi[keep]
    if active.size:
        out[active] = t
    return out
