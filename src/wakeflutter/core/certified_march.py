"""The certified march compiled whole: :func:`wakeflutter.core.certified.march`, position by
position, without returning to Python between its steps.

For each position the loop of the numpy statement runs here in compiled code: the
decomposition ahead of the certified speed (:func:`wakeflutter.core.eigen_kernel._decompose_one`),
the expansion and the search for the longest step certified on both sides
(:func:`wakeflutter.core.certified_kernel._fused_one`), the choice of the next
decomposition speed, the probe past a stall and the Illinois refinement of an onset in the
probe's bracket (eigenvalues by LAPACK ``dgeev`` without vectors). The rules are those of
:func:`~wakeflutter.core.certified.march` step for step, with its constants passed at each
call, so the certificate and the no-miss argument (docs/theory.md §14) are the same; only
the probes' state matrix is formed as A0 + V (A1 + V A2) instead of from C(V) and K(V), a
difference of rounding. The GIL is released: chunks on several threads
(:func:`wakeflutter.parallel.threaded`) run at once. Every position is marched alone, so
the bits do not depend on the batch.

numba resolves the callees in the other two kernel modules at compile time, and its disk
cache keys a function on its own file only: the compiled march is a closure over a hash of
those two modules' sources, which numba puts in its cache key, so that a change there
recompiles it.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np

from . import certified_kernel, eigen_kernel
from .compiled import parallel_kernels

_COMPILED = {}

#: the order of the march's constants in the ``params`` array of :func:`march`
PARAMS = ("AHEAD", "PREDICT", "COLLAPSE", "PROBE", "NOISE", "STALL", "STEP_RTOL", "GAMMA",
          "MAX_STEPS", "REFINE_STEPS", "EARLY_PROBE")


def _growth(geev, a0, a1, a2, speed, scratch):
    """max Re λ and max |λ| of A0 + V (A1 + V A2) at V = ``speed`` (eigenvalues only);
    NaN where the matrix is not finite or ``dgeev`` fails."""
    m = a0.shape[0]
    mats, vecs, work, _, ints, chars = scratch
    buf = mats[0]
    wr, wi = vecs[0], vecs[1]
    for i in range(m):
        for j in range(m):
            aij = a0[i, j] + speed * (a1[i, j] + speed * a2[i, j])
            if not np.isfinite(aij):
                return np.nan, np.nan
            buf[j, i] = aij               # column-major for LAPACK
    ints[0] = m
    ints[1] = 1
    ints[2] = work.size
    ints[3] = 0
    # chars[0] = 'N': neither left nor right vectors (mats[1] is an unused placeholder)
    geev(chars[0:].ctypes, chars[0:].ctypes, ints[0:].ctypes, buf.ctypes, ints[0:].ctypes,
         wr.ctypes, wi.ctypes, mats[1].ctypes, ints[1:].ctypes, mats[1].ctypes,
         ints[1:].ctypes, work.ctypes, ints[2:].ctypes, ints[3:].ctypes)
    if ints[3] != 0:
        return np.nan, np.nan
    top = -np.inf
    size = 0.0
    for k in range(m):
        if not (np.isfinite(wr[k]) and np.isfinite(wi[k])):
            return np.nan, np.nan
        top = max(top, wr[k])
        size = max(size, math.hypot(wr[k], wi[k]))
    return top, size


def _illinois(geev, a0, a1, a2, a, b, fa, fb, steps, scratch):
    """Root of g(V) = max Re λ(V) in [a, b] (g(a) ≤ 0 < g(b)) by the Illinois method, until
    the bracket or the step is below 1e-14 V (at most ``steps``), as
    :func:`wakeflutter.core.certified._illinois`; NaN if an eigenvalue call fails."""
    side = 0
    x = b
    for _ in range(steps):
        if fb != fa:
            xn = b - fb * (b - a) / (fb - fa)
        else:
            xn = 0.5 * (a + b)
        if not (np.isfinite(xn) and xn >= a and xn <= b):
            xn = 0.5 * (a + b)
        gx, _ = _grow(geev, a0, a1, a2, xn, scratch)
        if gx != gx:
            return np.nan
        up = gx > 0
        # the end kept twice in a row has its value halved (Illinois): superlinear
        if up and side == 1:
            fa = 0.5 * fa
        if not up and side == -1:
            fb = 0.5 * fb
        moved = abs(xn - x)
        x = xn
        if up:
            b, fb = xn, gx
        else:
            a, fa = xn, gx
        side = 1 if up else -1
        tol = 1e-14 * abs(xn)
        if not (moved > tol and b - a > tol and gx != 0):
            break
    return x


# the names the march calls: replaced by their compiled versions in :func:`compiled`
_grow = _growth
_refine = _illinois


#: positions per block of the parallel march (each block with its own scratch)
BLOCK = 8


def _make_rows(salt):
    """The march of positions lo..hi of a batch, a closure over ``salt`` (the callees'
    sources' hash)."""

    def march_rows(geev, getrf, getri, a0, a1, a2, active, speed_max, params, onset, left,
                   steps, lo, hi):
        if salt < 0:        # never: ``salt`` is referenced so that it is in the closure
            return
        m = a0.shape[1]
        ahead_f, predict, collapse_f, probe_f, noise, stall_f = (
            params[0], params[1], params[2], params[3], params[4], params[5])
        rtol = params[6]
        gamma = params[7] * m * np.finfo(np.float64).eps
        max_steps, refine = int(params[8]), int(params[9])
        early_on = params[10] != 0.0
        floor = stall_f * speed_max
        fwork = certified_kernel._work(m)
        dwork = eigen_kernel._work(m)
        a = np.empty((m, m))
        dv = np.empty((m, m))
        lam = np.empty(m, dtype=np.complex128)
        x = np.empty((m, m), dtype=np.complex128)
        y = np.empty((m, m), dtype=np.complex128)
        vv = np.empty((m, m))
        ww = np.empty((m, m))
        kind = np.empty(m, dtype=np.int8)
        start = 4 * m + m * m          # the search's first cluster (certified_kernel._search)
        for p in range(lo, hi):
            onset[p] = np.nan
            left[p] = np.nan
            steps[p] = 0
            if not active[p]:
                continue
            fwork[4][start] = 0.0      # the same start at every position: timing alone
            v = 0.0
            guess = 0.125 * speed_max
            ahead = ahead_f * 0.125 * speed_max
            g_last = np.nan            # max Re λ at the last decomposition, and where
            at_last = np.nan
            count = 0
            while True:
                # decompose ahead of the certified speed v, certify back to v and forward
                centre = min(v + ahead, speed_max)
                eigen_kernel._one(geev, getrf, getri, a0[p], a1[p], a2[p], centre, a, dv,
                                  lam, x, y, vv, ww, kind, dwork)
                g_now = -np.inf
                for k in range(m):
                    g_now = max(g_now, lam[k].real)
                h = certified_kernel._fused_c(a, dv, a2[p], vv, ww, kind, y, lam,
                                              speed_max - centre, centre - v, guess, rtol,
                                              floor, gamma, fwork)
                count += 1
                behind = h < 0          # [v, centre] not certified: one-sided next
                if behind:
                    h = 0.0
                else:
                    v = min(centre + h, speed_max)
                collapse = h < collapse_f * guess     # a crossing ahead: one-sided steps
                # not past a crossing predicted from max Re λ at the last two
                # decompositions (a heuristic: it only costs or saves steps)
                slope = (g_now - g_last) / (centre - at_last)
                room = centre - g_now / slope - v if slope > 0 else np.inf
                cap = predict * max(room, 0.0) if np.isfinite(room) else np.inf
                ahead = 0.0 if behind or collapse else min(ahead_f * h, cap)
                g_last, at_last = g_now, centre
                if h > 0:
                    guess = 1.25 * h
                done = v >= speed_max
                stall = not done and not behind and h < floor
                # after a collapsed step that ends within PROBE V_max of the predicted
                # crossing, the probe first (where it grows, no stall decomposition)
                early = (early_on and not done and not behind and not stall and collapse
                         and room < probe_f * speed_max)
                if stall or early:
                    probe = min(v + probe_f * speed_max, speed_max)
                    g_hi, size = _grow(geev, a0[p], a1[p], a2[p], probe, dwork)
                    if g_hi != g_hi:        # no eigenvalues: the conservative fallback
                        left[p] = v
                        break
                    # growth beyond the eigenvalues' rounding
                    if g_hi > noise * size:
                        # a crossing in (v, probe]: Illinois inside that bracket
                        root = _refine(geev, a0[p], a1[p], a2[p], v - h, probe, g_now,
                                       g_hi, refine, dwork)
                        if root != root:
                            left[p] = v
                        else:
                            onset[p] = root
                        break
                    if stall:                # a touch: resume past the probe
                        v = probe
                        done = probe >= speed_max
                if done:
                    break
                if count >= max_steps:
                    left[p] = v
                    break
            steps[p] = count

    return march_rows


def _make_drivers(salt):
    """The march of a whole batch on the calling thread, and in blocks over numba's
    threads (``prange``); closures over ``salt`` as :func:`_make_rows`."""

    def serial(geev, getrf, getri, a0, a1, a2, active, speed_max, params, onset, left,
               steps):
        if salt < 0:
            return
        _rows(geev, getrf, getri, a0, a1, a2, active, speed_max, params, onset, left,
              steps, 0, a0.shape[0])

    def parallel(geev, getrf, getri, a0, a1, a2, active, speed_max, params, onset, left,
                 steps):
        if salt < 0:
            return
        n = a0.shape[0]
        for b in prange((n + BLOCK - 1) // BLOCK):
            _rows(geev, getrf, getri, a0, a1, a2, active, speed_max, params, onset, left,
                  steps, b * BLOCK, min(n, (b + 1) * BLOCK))

    return serial, parallel


_rows = None
prange = range         # numba's, set by :func:`compiled` (numba is imported on first use)


def _salt() -> int:
    digest = hashlib.sha256()
    for module in (certified_kernel, eigen_kernel):
        digest.update(Path(module.__file__).read_bytes())
    return int(digest.hexdigest()[:15], 16)


def compiled():
    """The jitted march on the calling thread, or over numba's threads where the
    calling thread's kernels may use them (:func:`wakeflutter.core.compiled.parallel_kernels`);
    None without numba. Error model "numpy": 0/0 is NaN as in the numpy statement.
    Compiled once, cached on disk."""
    global _grow, _refine, _rows, prange
    if certified_kernel.compiled() is None or eigen_kernel.compiled() is None:
        return None
    if "serial" not in _COMPILED:
        from numba import njit, prange  # optional third-party, imported where used

        def jit(function, **options):
            return njit(cache=True, nogil=True, error_model="numpy", **options)(function)

        salt = _salt()
        _grow = jit(_growth)
        _refine = jit(_illinois)
        _rows = jit(_make_rows(salt))
        serial, parallel = _make_drivers(salt)
        _COMPILED["serial"] = jit(serial)
        _COMPILED["parallel"] = jit(parallel, parallel=True)
    return _COMPILED["parallel" if parallel_kernels() else "serial"]


def march(a0, a1, a2, speed_max: float, active, params):
    """The certified march of state matrices A(V) = a0 + V a1 + V² a2 ((N, m, m) each)
    to ``speed_max`` [m s-1] for the positions where ``active``, with the constants
    ``params`` (the values of :data:`PARAMS`, in that order).

    Returns onset speeds [m s-1] (NaN: stable to speed_max or left), the speed where a
    position was left to the conservative fallback (NaN otherwise) and the number of
    decompositions of each position; None without numba.
    """
    fn = compiled()
    if fn is None:
        return None
    a0, a1, a2 = (np.ascontiguousarray(t, dtype=float) for t in (a0, a1, a2))
    n = a0.shape[0]
    onset = np.empty(n)
    left = np.empty(n)
    steps = np.empty(n, dtype=np.int64)
    fn(*eigen_kernel._COMPILED["lapack"], a0, a1, a2,
       np.ascontiguousarray(active, dtype=np.bool_), float(speed_max),
       np.asarray(params, dtype=float), onset, left, steps)
    return onset, left, steps
