"""The certified march's expansion in real arithmetic (compiled; docs/theory.md §14).

The same bounds as :func:`wakeflutter.core.certified.expand` for the basis of
:mod:`wakeflutter.core.eigen_kernel`: X = V T, Y = T⁻¹ W with V the real eigenvector
matrix of ``dgeev``, W its computed inverse and T block-diagonal ([[1, 1], [i, −i]] on a
complex pair, 1 on a real root). Every product is real: with Λ_r = T Λ T⁻¹ (blocks
[[a, b], [−b, a]] for λ = a + ib),

    A X − X Λ = (A V − V Λ_r) T,   Y X − I = T⁻¹ (W V − I) T,   Y B X = T⁻¹ (W B V) T,

exactly, so each complex quantity is T⁻¹ (real product) T, a combination of at most four
real entries (O(m²)), and a rounding bound Δ of the real product becomes |T⁻¹| Δ |T| (plus
2ε of the real entries for the one addition per component of the transform). Real
products cost a quarter of complex ones. R T needs no arithmetic (its real and imaginary
parts are columns of R), so |R| is exact as before.
"""

from __future__ import annotations

import math

import numpy as np

from . import certified_kernel

_COMPILED = {}
EPS = float(np.finfo(np.float64).eps)


def _modulus(z):
    """|z| as √(x² + y²) (to ~1 ulp as ``abs``, without hypot's scaling: the moduli here
    are far from overflow and underflow, and the bounds' margin γ covers the ulp)."""
    return math.sqrt(z.real * z.real + z.imag * z.imag)


def _to_complex(mr, kind, tmp, out):
    """out = T⁻¹ mr T (complex) for a real (m, m) mr; kind 0: real root, 1 and 2: first
    and second of a complex pair; tmp (m, m) complex work."""
    m = mr.shape[0]
    for i in range(m):
        for j in range(m):
            if kind[i] == 0:
                tmp[i, j] = mr[i, j]
            elif kind[i] == 1:
                tmp[i, j] = complex(0.5 * mr[i, j], -0.5 * mr[i + 1, j])
            else:
                tmp[i, j] = complex(0.5 * mr[i - 1, j], 0.5 * mr[i, j])
    for i in range(m):
        for j in range(m):
            if kind[j] == 0:
                out[i, j] = tmp[i, j]
            elif kind[j] == 1:
                out[i, j] = tmp[i, j] + 1j * tmp[i, j + 1]
            else:
                out[i, j] = tmp[i, j - 1] - 1j * tmp[i, j]


def _abs_transform(br, mr, kind, tmp, out):
    """out = |T⁻¹| (br + 2ε |mr|) |T| (real (m, m)): the bound br of a real product mr,
    carried through the transform with the transform's own rounding."""
    m = br.shape[0]
    for i in range(m):
        for j in range(m):
            if kind[i] == 0:
                tmp[i, j] = br[i, j] + 2.0 * EPS * abs(mr[i, j])
            else:
                k = i if kind[i] == 1 else i - 1
                tmp[i, j] = 0.5 * (br[k, j] + br[k + 1, j]
                                   + 2.0 * EPS * (abs(mr[k, j]) + abs(mr[k + 1, j])))
    for i in range(m):
        for j in range(m):
            if kind[j] == 0:
                out[i, j] = tmp[i, j]
            else:
                k = j if kind[j] == 1 else j - 1
                out[i, j] = tmp[i, k] + tmp[i, k + 1]


def _fused_real(a, dv, a2, v, w, kind, x, y, lam, limit, back, guess, rtol, floor,
                gamma_factor):
    """Expansion (real products) and step search per position; the results of
    :func:`wakeflutter.core.certified_kernel.fused_steps` for the same basis."""
    n_pos, m = lam.shape
    half = m // 2
    out = np.zeros(n_pos)
    e = np.empty((m, m))
    rows = np.zeros(4 * m + m * m + 1)     # the search's work (certified_kernel._search)
    gamma = gamma_factor * m * EPS
    tr = np.empty((half, m))
    ta = np.empty((half, m))
    rr = np.empty((m, m))
    rbr = np.empty((m, m))
    g = np.empty((m, m))
    gb = np.empty((m, m))
    mr = np.empty((2, m, m))
    pr = np.empty((2, m, m))
    ctmp = np.empty((m, m), dtype=np.complex128)
    rtmp = np.empty((m, m))
    cplx = np.empty((m, m), dtype=np.complex128)
    yx = np.empty((m, m))
    rb = np.empty((m, m))
    mats = np.empty((2, m, m), dtype=np.complex128)
    pm = np.empty((2, m, m))
    e0 = np.empty((m, m))
    e1 = np.empty((m, m))
    e2 = np.empty((m, m))
    b0 = np.empty((m, m))
    d1 = np.empty(m, dtype=np.complex128)
    d2 = np.empty(m, dtype=np.complex128)
    d1n = np.empty(m, dtype=np.complex128)
    dist = np.empty((m, m))
    move1 = np.empty((m, m))
    move2 = np.empty((m, m))
    base = np.empty(m)
    r0 = np.empty(m)
    r1 = np.empty(m)
    r2 = np.empty(m)
    partner = np.empty(m, dtype=np.int64)
    av = np.empty((m, m))
    ay = np.empty((m, m))
    aw = np.empty((m, m))
    vl = np.empty((m, m))        # V Λ_r and its magnitude bound |V| |Λ_r|
    vlb = np.empty((m, m))
    racc = np.empty(m)
    gacc = np.empty(m)
    bacc = np.empty(m)
    yacc = np.empty(m)
    for p in range(n_pos):
        kd = kind[p]
        lam_max = 0.0
        for j in range(m):
            lam_max = max(lam_max, abs(lam[p, j]))
        for i in range(m):
            for j in range(m):
                av[i, j] = abs(v[p, i, j])
                aw[i, j] = abs(w[p, i, j])
        for i in range(m):
            for j in range(m):
                ay[i, j] = _mod(y[p, i, j])
        for i in range(m):
            for j in range(m):
                if kd[j] == 0:
                    re = lam[p, j].real
                    vl[i, j] = v[p, i, j] * re
                    vlb[i, j] = av[i, j] * abs(re)
                elif kd[j] == 1:
                    re, im = lam[p, j].real, lam[p, j].imag
                    vl[i, j] = v[p, i, j] * re - v[p, i, j + 1] * im
                    vlb[i, j] = av[i, j] * abs(re) + av[i, j + 1] * abs(im)
                else:
                    re, im = lam[p, j - 1].real, lam[p, j - 1].imag
                    vl[i, j] = v[p, i, j - 1] * im + v[p, i, j] * re
                    vlb[i, j] = av[i, j - 1] * abs(im) + av[i, j] * abs(re)
        # R_r = A V − V Λ_r, G = W V − I and their rounding bounds (row by row)
        for i in range(m):
            for j in range(m):
                racc[j] = 0.0
                gacc[j] = 0.0
                bacc[j] = 0.0
                yacc[j] = 0.0
            for q in range(m):
                aiq = a[p, i, q]
                abq = abs(aiq)
                wiq = w[p, i, q]
                awq = aw[i, q]
                for j in range(m):
                    vqj = v[p, q, j]
                    racc[j] += aiq * vqj
                    gacc[j] += wiq * vqj
                    bacc[j] += abq * av[q, j]
                    yacc[j] += awq * av[q, j]
            for j in range(m):
                rr[i, j] = racc[j] - vl[i, j]
                rbr[i, j] = gamma * (bacc[j] + 2.0 * vlb[i, j])
                g[i, j] = gacc[j] - 1.0 if i == j else gacc[j]
                gb[i, j] = gamma * yacc[j]
        # |R| with R = R_r T (exact), its bound |ΔR_r| |T|
        for i in range(m):
            for j in range(m):
                if kd[j] == 0:
                    rb[i, j] = abs(rr[i, j]) + rbr[i, j]
                else:
                    k = j if kd[j] == 1 else j - 1
                    rb[i, j] = math.hypot(rr[i, k], rr[i, k + 1]) + rbr[i, k] + rbr[i, k + 1]
        _to_c(g, kd, ctmp, cplx)
        _abs_t(gb, g, kd, rtmp, yx)
        fn2 = 0.0
        en2 = 0.0
        for i in range(m):
            for j in range(m):
                f = cplx[i, j]
                f2 = f.real * f.real + f.imag * f.imag
                fn2 += f2
                en2 += yx[i, j] * yx[i, j]
                yx[i, j] += math.sqrt(f2)
        fn = math.sqrt(fn2) + math.sqrt(en2)
        nb0 = 0.0
        for i in range(m):
            for j in range(m):
                bacc[j] = 0.0
            for q in range(m):
                ayq = ay[i, q]
                for j in range(m):
                    bacc[j] += ayq * rb[q, j]
            for j in range(m):
                b0[i, j] = bacc[j] * (1.0 + gamma) + yx[i, j] * abs(lam[p, j])
                nb0 += b0[i, j] * b0[i, j]
        for k in range(2):
            src = dv[p] if k == 0 else a2[p]
            for i in range(half):
                for j in range(m):
                    tr[i, j] = 0.0
                    ta[i, j] = 0.0
                for q in range(m):
                    sq = src[half + i, q]
                    asq = abs(sq)
                    for j in range(m):
                        tr[i, j] += sq * v[p, q, j]
                        ta[i, j] += asq * av[q, j]
            for i in range(m):
                for j in range(m):
                    mr[k, i, j] = 0.0
                    pr[k, i, j] = 0.0
                for q in range(half):
                    wq = w[p, i, half + q]
                    awq = aw[i, half + q]
                    for j in range(m):
                        mr[k, i, j] += wq * tr[q, j]
                        pr[k, i, j] += awq * ta[q, j]
                for j in range(m):
                    pr[k, i, j] *= gamma
            _to_c(mr[k], kd, ctmp, mats[k])
            _abs_t(pr[k], mr[k], kd, rtmp, pm[k])
        ne1 = 0.0
        ne2 = 0.0
        for i in range(m):
            for j in range(m):
                v1 = _mod(mats[0, i, j]) + pm[0, i, j]
                v2 = _mod(mats[1, i, j]) + pm[1, i, j]
                e1[i, j] = v1
                e2[i, j] = v2
                ne1 += v1 * v1
                ne2 += v2 * v2
        lim = min(max(limit[p], back[p]), 1e300)
        norm_e = math.sqrt(nb0) + lim * math.sqrt(ne1) + lim * lim * math.sqrt(ne2)
        pad = fn / (1.0 - fn) * (lam_max + norm_e) if fn < 0.5 else np.inf
        for i in range(m):
            d1[i] = mats[0, i, i] + pm[0, i, i]
            d2[i] = mats[1, i, i] + pm[1, i, i]
            base[i] = lam[p, i].real + b0[i, i] + pad
        for i in range(m):
            s0 = (m - 1) * pad
            s1 = 0.0
            s2 = 0.0
            for j in range(m):
                if i == j:
                    e0[i, j] = 0.0
                    e1[i, j] = 0.0
                    e2[i, j] = 0.0
                    dist[i, j] = np.inf
                    move1[i, j] = 0.0
                    move2[i, j] = 0.0
                else:
                    e0[i, j] = b0[i, j]
                    dist[i, j] = _mod(lam[p, i] - lam[p, j]) - b0[i, i] - b0[j, j] - 2.0 * pad
                    move1[i, j] = _mod(mats[0, i, i] - mats[0, j, j]) + pm[0, i, i] + pm[0, j, j]
                    move2[i, j] = _mod(mats[1, i, i] - mats[1, j, j]) + pm[1, i, i] + pm[1, j, j]
                s0 += e0[i, j]
                s1 += e1[i, j]
                s2 += e2[i, j]
            r0[i] = s0
            r1[i] = s1
            r2[i] = s2
        _part(dist, partner)
        if back[p] > 0.0:
            for i in range(m):
                d1n[i] = -d1[i]
            if not _one(e0, e1, e2, d1n, d2, pad, dist, move1, move2, base, r0, r1, r2,
                        partner, back[p], e, rows):
                out[p] = -1.0
                continue
        args = (e0, e1, e2, d1, d2, pad, dist, move1, move2, base, r0, r1, r2, partner)
        out[p] = _search_c(args, limit[p], guess[p], rtol, floor, e, rows)
    return out


_to_c = _to_complex
_abs_t = _abs_transform
_mod = _modulus
_part = None
_one = None
_search_c = None


def compiled():
    """The jitted expansion and search, or None without numba (cached on disk)."""
    global _to_c, _abs_t, _mod, _part, _one, _search_c
    if certified_kernel.compiled() is None:
        return None
    if "fused" not in _COMPILED:
        from numba import njit  # optional third-party, imported where used

        _part = certified_kernel._part
        _one = certified_kernel._one
        _search_c = certified_kernel._search_c
        _mod = njit(cache=True)(_modulus)
        _to_c = njit(cache=True)(_to_complex)
        _abs_t = njit(cache=True)(_abs_transform)
        _COMPILED["fused"] = njit(cache=True)(_fused_real)
    return _COMPILED["fused"]


def fused_steps(decomposition, a2, limit, back, guess, floor: float,
                rtol: float = certified_kernel.STEP_RTOL, gamma: float = 4.0):
    """Longest certified steps [m s-1] from a :func:`wakeflutter.core.eigen_kernel.decompose`
    result (−1 where [V0 − back, V0] is not certified); None without numba."""
    fn = compiled()
    if fn is None:
        return None
    a, dv, lam, x, y, v, w, kind = decomposition
    a2 = np.ascontiguousarray(np.broadcast_to(a2, a.shape))
    return fn(a, dv, a2, v, w, kind, x, y, lam, np.asarray(limit, float),
              np.asarray(back, float), np.asarray(guess, float), float(rtol), float(floor),
              float(gamma))
