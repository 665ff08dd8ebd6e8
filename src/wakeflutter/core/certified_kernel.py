"""Compiled step search of the certified march (:mod:`wakeflutter.core.certified`).

The same bound as :func:`wakeflutter.core.certified.certified`, written for one position
and one trial step, and the search for the longest certified step around a guess, per
position. numba is optional: without it (or with ``WAKEFLUTTER_KERNEL=0``) the numpy
search runs; ``tests/test_span_certified.py`` checks that the two agree.
"""

from __future__ import annotations

import importlib.util
import math
import os

import numpy as np

_COMPILED = {}


def enabled() -> bool:
    """numba importable and not switched off by ``WAKEFLUTTER_KERNEL=0`` (as core/kernels.py)."""
    flag = os.environ.get("WAKEFLUTTER_KERNEL", "1").strip().lower()
    return flag not in ("0", "numpy", "off", "false", "no") and \
        importlib.util.find_spec("numba") is not None

#: relative precision of the certified step: the march closes the distance to a crossing
#: by this factor (or to second order) per step
STEP_RTOL = 2.0**-12


def _max_quadratic(a1, a2, h):
    end = h * a1 + h * h * a2
    best = end if end > 0.0 else 0.0
    if a2 < 0.0:
        vertex = -a1 / (2.0 * a2)
        if 0.0 < vertex < h:
            top = -a1 * a1 / (4.0 * a2)
            if top > best:
                best = top
    return best


def _cluster(k0, k1, e0, e1, e2, d1, d2, pad, dist, move1, move2, base, r0, r1, r2, h,
             e, rows):
    """Disc k0 (k1 = −1), or the discs k0 and k1 together, isolated by one scaling ε of
    their rows and in the left half-plane at every s ∈ [0, h].

    With the cluster's rows scaled by ε (and its columns by 1/ε), disc k of the cluster
    has radius ε out_k + in_k (out: its row outside the cluster, in: inside) and disc l
    outside it R_l + (1/ε − 1) c_l, c_l = Σ_{k in cluster} e_lk. If the cluster's discs
    miss every other disc they hold exactly as many eigenvalues as they are (Gershgorin).
    """
    m = base.shape[0]
    size = 1 if k1 < 0 else 2
    eps = 0.0
    # rows[m:3m] keep g of each outer disc (for k0, k1) and rows[3m:4m] its c, for the
    # second pass; rows[4m + k m + l]: the centres' distance less R_l (_certified_one)
    for t in range(size):
        k = k0 if t == 0 else k1
        inside = 0.0 if k1 < 0 else e[k, k1 if t == 0 else k0]
        out = rows[k] - inside
        four_out = 4.0 * out
        for l in range(m):
            if l == k0 or l == k1:
                continue
            c = e[l, k0] + (0.0 if k1 < 0 else e[l, k1])
            g = rows[4 * m + k * m + l] - inside + c
            if g <= 0.0:
                return False
            disc = g * g - four_out * c
            if disc <= 0.0:
                return False
            rows[(t + 1) * m + l] = g
            if t == 0:
                rows[3 * m + l] = c
            # the lower root 2c / (g + √disc) ≤ 2c / g: no larger than eps unless 2c > eps g
            if 2.0 * c > eps * g:
                low = 2.0 * c / (g + math.sqrt(disc))
                if low > eps:
                    eps = low
    eps = max(eps * (1.0 + 1e-6), 1e-300)
    if eps > 1.0:
        return False
    for t in range(size):
        k = k0 if t == 0 else k1
        other = -1 if k1 < 0 else (k1 if t == 0 else k0)
        inside = 0.0 if other < 0 else e[k, other]
        out = rows[k] - inside
        for l in range(m):
            if l == k0 or l == k1:
                continue
            if not eps * out + rows[3 * m + l] / eps < rows[(t + 1) * m + l]:
                return False
        in0 = 0.0 if other < 0 else e0[k, other] + pad
        in1 = 0.0 if other < 0 else e1[k, other]
        in2 = 0.0 if other < 0 else e2[k, other]
        edge = base[k] + eps * (r0[k] - in0) + in0 + _mq(
            d1[k].real + eps * (r1[k] - in1) + in1, d2[k].real + eps * (r2[k] - in2) + in2, h)
        if not edge < 0.0:
            return False
    return True


def _certified_one(e0, e1, e2, d1, d2, pad, dist, move1, move2, base, r0, r1, r2, partner,
                   h, e, rows):
    """The certificate for one position and one step h.

    Plain Gershgorin (every disc in Re λ < 0), or else a partition of the discs into
    isolated clusters each in Re λ < 0: singletons, and each pair of mutually nearest
    eigenvalues (``partner``; −1: none) either as two singletons or as one cluster.
    Clusters isolated by their own scalings are disjoint from one another (a disc outside
    a cluster only grows with the scaling), so they account for all m eigenvalues.
    """
    m = base.shape[0]
    for i in range(m):
        s = 0.0
        for j in range(m):
            if i == j:
                e[i, j] = 0.0
            else:
                e[i, j] = e0[i, j] + pad + h * (e1[i, j] + h * e2[i, j])
                s += e[i, j]
        rows[i] = s
    plain = True
    for i in range(m):
        if base[i] + r0[i] + _mq(d1[i].real + r1[i], d2[i].real + r2[i], h) >= 0.0:
            plain = False
            break
    if plain:
        return True
    # the centres' distance at h less the outer disc's radius, once per trial
    for k in range(m):
        for l in range(m):
            rows[4 * m + k * m + l] = dist[k, l] - h * (move1[k, l] + h * move2[k, l]) - rows[l]
    args = (e0, e1, e2, d1, d2, pad, dist, move1, move2, base, r0, r1, r2, h, e, rows)
    # from the cluster that failed last (where a failing trial fails fastest)
    start = int(rows[4 * m + m * m])
    for step in range(m):
        i = (start + step) % m
        j = partner[i]
        if j >= 0 and j < i:
            continue
        if _clus(i, -1, *args) and (j < 0 or _clus(j, -1, *args)):
            continue
        if j < 0 or not _clus(i, j, *args):
            rows[4 * m + m * m] = i
            return False
    return True


def _partners(dist, partner):
    """Mutually nearest eigenvalues (by ``dist``) as pairs; −1 for the others."""
    m = dist.shape[0]
    near = np.empty(m, dtype=np.int64)
    for i in range(m):
        best = np.inf
        near[i] = -1
        for j in range(m):
            if j != i and dist[i, j] < best:
                best = dist[i, j]
                near[i] = j
    for i in range(m):
        j = near[i]
        partner[i] = j if j >= 0 and near[j] == i else -1


def _steps(e0, e1, e2, d1, d2, pad, dist, move1, move2, base, r0, r1, r2, limit, guess,
           rtol, floor):
    n, m = base.shape
    out = np.zeros(n)
    e = np.empty((m, m))
    rows = np.zeros(4 * m + m * m + 1)     # row sums, then the clusters' work
    partner = np.empty(m, dtype=np.int64)
    for p in range(n):
        _part(dist[p], partner)
        args = (e0[p], e1[p], e2[p], d1[p], d2[p], pad[p], dist[p], move1[p], move2[p],
                base[p], r0[p], r1[p], r2[p], partner)
        out[p] = _search_c(args, limit[p], guess[p], rtol, floor, e, rows)
    return out


def _search(args, top, guess, rtol, floor, e, rows):
    """The longest h ≤ top that the certificate accepts.

    From the guess (a little more than the last step) up by doubling or down by quartering to a
    bracket, then bisection of the bracket's log: to 2⁻⁵ where the steps grow (far from
    the axis, where the precision only costs a little step length), to ``rtol`` where they
    collapse (towards a crossing, where it sets the rate of convergence). 0 when no step
    above ``floor`` is certified.
    """
    t = min(guess, top)
    if _one(*args, t, e, rows):
        lo = t
        hi = top
        while lo < top:
            t = min(2.0 * lo, top)
            if not _one(*args, t, e, rows):
                hi = t
                break
            lo = t
        if lo >= top:
            return top
        tol = 2.0**-5
    else:
        hi = t
        lo = 0.0
        t *= 0.25
        while t > floor:
            if _one(*args, t, e, rows):
                lo = t
                break
            hi = t
            t *= 0.25
        if lo == 0.0:
            return 0.0
        # fine only where the step collapses (a crossing ahead), coarse otherwise
        tol = rtol if lo < 0.0625 * guess else 2.0**-5
    # the certificate is monotone in h: bisect (geometric mean) to the precision
    while hi > lo * (1.0 + tol):
        mid = math.sqrt(lo * hi)
        if mid <= lo or mid >= hi:
            break
        if _one(*args, mid, e, rows):
            lo = mid
        else:
            hi = mid
    return lo


# the names the search calls: the Python functions, replaced by their compiled versions
# when :func:`compiled` first runs (numba resolves these globals at compile time)
_mq = _max_quadratic
_clus = _cluster
_part = _partners
_one = _certified_one
_search_c = _search


def compiled():
    """The jitted step search, or None without numba (compiled once, cached on disk)."""
    global _mq, _one, _clus, _part, _search_c
    if not enabled():
        return None
    if "steps" not in _COMPILED:
        from numba import njit  # optional third-party, imported where used

        _mq = njit(cache=True)(_max_quadratic)
        _clus = njit(cache=True)(_cluster)
        _part = njit(cache=True)(_partners)
        _one = njit(cache=True)(_certified_one)
        _search_c = njit(cache=True)(_search)
        _COMPILED["steps"] = njit(cache=True)(_steps)
    return _COMPILED["steps"]


def certified_steps(ex, limit, guess, floor: float, rtol: float = STEP_RTOL):
    """Longest certified steps [m s-1] (N,) of an :class:`~wakeflutter.core.certified.Expansion`
    with the compiled search, or None when it is not available."""
    fn = compiled()
    if fn is None:
        return None
    return fn(ex.e0, ex.e1, ex.e2, ex.d1, ex.d2, ex.pad, ex.dist, ex.move1, ex.move2,
              ex.base, ex.r0, ex.r1, ex.r2, np.asarray(limit, float),
              np.asarray(guess, float), float(rtol), float(floor))
