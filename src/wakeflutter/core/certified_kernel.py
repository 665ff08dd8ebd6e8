"""Compiled expansion and step search of the certified march (:mod:`wakeflutter.core.certified`).

The bounds of :func:`wakeflutter.core.certified.expand` computed with real products from
the real eigenvector basis of :mod:`wakeflutter.core.eigen_kernel` (:func:`_fused_real`),
the bound of :func:`wakeflutter.core.certified.certified` written for one position and one
trial step (with pairs of discs as clusters too), and the search for the longest certified
step around a guess, per position. One module, so that numba's disk cache of a caller is
invalidated with its callees. numba is optional: without it (or with
``WAKEFLUTTER_KERNEL=0``) the numpy statement runs; ``tests/test_span_certified.py``
checks that the two agree.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import enabled as _compiled_enabled

_COMPILED = {}
_EPS = float(np.finfo(np.float64).eps)


def enabled() -> bool:
    """numba importable and not switched off by ``WAKEFLUTTER_KERNEL=0`` (compiled.py)."""
    return _compiled_enabled()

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
    bracket, then bisection of the bracket's log: to 2⁻³ where the steps grow (far from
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
        tol = 2.0**-3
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
        tol = rtol if lo < 0.0625 * guess else 2.0**-3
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
                tmp[i, j] = br[i, j] + 2.0 * _EPS * abs(mr[i, j])
            else:
                k = i if kind[i] == 1 else i - 1
                tmp[i, j] = 0.5 * (br[k, j] + br[k + 1, j]
                                   + 2.0 * _EPS * (abs(mr[k, j]) + abs(mr[k + 1, j])))
    for i in range(m):
        for j in range(m):
            if kind[j] == 0:
                out[i, j] = tmp[i, j]
            else:
                k = j if kind[j] == 1 else j - 1
                out[i, j] = tmp[i, k] + tmp[i, k + 1]


def _fused_work(m):
    """Scratch of :func:`_fused_one` for m states: real (28, m, m), complex (4, m, m),
    real (8, m), complex (3, m), the search's row work and the pairs' partners."""
    return (np.empty((28, m, m)), np.empty((4, m, m), dtype=np.complex128),
            np.empty((8, m)), np.empty((3, m), dtype=np.complex128),
            np.zeros(4 * m + m * m + 1), np.empty(m, dtype=np.int64))


def _fused_real(a, dv, a2, v, w, kind, x, y, lam, limit, back, guess, rtol, floor,
                gamma_factor):
    """:func:`_fused_one` for each position of a batch (one scratch for all)."""
    n_pos, m = lam.shape
    out = np.zeros(n_pos)
    work = _work(m)
    gamma = gamma_factor * m * np.finfo(np.float64).eps
    for p in range(n_pos):
        out[p] = _fused_c(a[p], dv[p], a2[p], v[p], w[p], kind[p], y[p], lam[p], limit[p],
                          back[p], guess[p], rtol, floor, gamma, work)
    return out


def _fused_one(a, dv, a2, v, w, kd, y, lam, limit, back, guess, rtol, floor, gamma, work):
    """Expansion (real products) and step search for one position ((m, m) matrices,
    ``kd`` the roots' kinds, ``work`` from :func:`_fused_work`).

    The bounds of :func:`wakeflutter.core.certified.expand` for the basis X = V T,
    Y = T⁻¹ W of :mod:`wakeflutter.core.eigen_kernel`, every product real: with
    Λ_r = T Λ T⁻¹ (blocks [[a, b], [−b, a]] for λ = a + ib), A X − X Λ = (A V − V Λ_r) T,
    Y X − I = T⁻¹ (W V − I) T and Y B X = T⁻¹ (W B V) T exactly; each complex quantity is
    T⁻¹ (real product) T (:func:`_to_complex`, O(m²)) and a rounding bound Δ of the real
    product becomes |T⁻¹| Δ |T| (:func:`_abs_transform`). R T needs no arithmetic (its
    real and imaginary parts are columns of R_r), so |R| is exact as before. The first
    half of the rows of A' and A2 is zero (only −M⁻¹C and −M⁻¹K depend on the speed), so
    W A' V = W[:, n:] (A'[n:] V).

    Where ``back`` > 0 the interval [V0 − back, V0] is checked first (the same certificate
    with E1 → −E1: s → −s); where it fails the result is −1 and no forward step is searched.
    """
    m = lam.shape[0]
    half = m // 2
    rm, cm, rv, cv, rows, partner = work
    e, rr, rbr, g, gb, rtmp, yx, rb = rm[0], rm[1], rm[2], rm[3], rm[4], rm[5], rm[6], rm[7]
    e0, e1, e2, b0, dist, move1, move2 = rm[8], rm[9], rm[10], rm[11], rm[12], rm[13], rm[14]
    av, ay, aw, vl, vlb = rm[15], rm[16], rm[17], rm[18], rm[19]  # vl: V Λ_r, vlb: |V| |Λ_r|
    mr, pr, pm = rm[20:22], rm[22:24], rm[24:26]
    tr, ta = rm[26, :half], rm[27, :half]
    ctmp, cplx, mats = cm[0], cm[1], cm[2:4]
    base, r0, r1, r2, racc, gacc, bacc, yacc = (rv[0], rv[1], rv[2], rv[3], rv[4], rv[5],
                                                rv[6], rv[7])
    d1, d2, d1n = cv[0], cv[1], cv[2]
    lam_max = 0.0
    for j in range(m):
        lam_max = max(lam_max, abs(lam[j]))
    for i in range(m):
        for j in range(m):
            av[i, j] = abs(v[i, j])
            aw[i, j] = abs(w[i, j])
    for i in range(m):
        for j in range(m):      # the second row of a pair: the first's conjugate
            ay[i, j] = ay[i - 1, j] if kd[i] == 2 else _mod(y[i, j])
    for i in range(m):
        for j in range(m):
            if kd[j] == 0:
                re = lam[j].real
                vl[i, j] = v[i, j] * re
                vlb[i, j] = av[i, j] * abs(re)
            elif kd[j] == 1:
                re, im = lam[j].real, lam[j].imag
                vl[i, j] = v[i, j] * re - v[i, j + 1] * im
                vlb[i, j] = av[i, j] * abs(re) + av[i, j + 1] * abs(im)
            else:
                re, im = lam[j - 1].real, lam[j - 1].imag
                vl[i, j] = v[i, j - 1] * im + v[i, j] * re
                vlb[i, j] = av[i, j - 1] * abs(im) + av[i, j] * abs(re)
    # R_r = A V − V Λ_r, G = W V − I and their rounding bounds (row by row)
    for i in range(m):
        for j in range(m):
            racc[j] = 0.0
            gacc[j] = 0.0
            bacc[j] = 0.0
            yacc[j] = 0.0
        for q in range(m):
            aiq = a[i, q]
            abq = abs(aiq)
            wiq = w[i, q]
            awq = aw[i, q]
            for j in range(m):
                vqj = v[q, j]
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
            b0[i, j] = bacc[j] * (1.0 + gamma) + yx[i, j] * abs(lam[j])
            nb0 += b0[i, j] * b0[i, j]
    for k in range(2):
        src = dv if k == 0 else a2
        for i in range(half):
            for j in range(m):
                tr[i, j] = 0.0
                ta[i, j] = 0.0
            for q in range(m):
                sq = src[half + i, q]
                asq = abs(sq)
                for j in range(m):
                    tr[i, j] += sq * v[q, j]
                    ta[i, j] += asq * av[q, j]
        for i in range(m):
            for j in range(m):
                mr[k, i, j] = 0.0
                pr[k, i, j] = 0.0
            for q in range(half):
                wq = w[i, half + q]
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
    lim = min(max(limit, back), 1e300)
    norm_e = math.sqrt(nb0) + lim * math.sqrt(ne1) + lim * lim * math.sqrt(ne2)
    pad = fn / (1.0 - fn) * (lam_max + norm_e) if fn < 0.5 else np.inf
    for i in range(m):
        d1[i] = mats[0, i, i] + pm[0, i, i]
        d2[i] = mats[1, i, i] + pm[1, i, i]
        base[i] = lam[i].real + b0[i, i] + pad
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
                if j < i:       # symmetric in i, j
                    dist[i, j] = dist[j, i]
                    move1[i, j] = move1[j, i]
                    move2[i, j] = move2[j, i]
                else:
                    dist[i, j] = (_mod(lam[i] - lam[j]) - b0[i, i] - b0[j, j]
                                  - 2.0 * pad)
                    move1[i, j] = (_mod(mats[0, i, i] - mats[0, j, j]) + pm[0, i, i]
                                   + pm[0, j, j])
                    move2[i, j] = (_mod(mats[1, i, i] - mats[1, j, j]) + pm[1, i, i]
                                   + pm[1, j, j])
            s0 += e0[i, j]
            s1 += e1[i, j]
            s2 += e2[i, j]
        r0[i] = s0
        r1[i] = s1
        r2[i] = s2
    _part(dist, partner)
    if back > 0.0:
        for i in range(m):
            d1n[i] = -d1[i]
        if not _one(e0, e1, e2, d1n, d2, pad, dist, move1, move2, base, r0, r1, r2,
                    partner, back, e, rows):
            return -1.0
    args = (e0, e1, e2, d1, d2, pad, dist, move1, move2, base, r0, r1, r2, partner)
    return _search_c(args, limit, guess, rtol, floor, e, rows)


# the names the search calls: the Python functions, replaced by their compiled versions
# when :func:`compiled` first runs (numba resolves these globals at compile time)
_mq = _max_quadratic
_clus = _cluster
_part = _partners
_one = _certified_one
_search_c = _search
_to_c = _to_complex
_abs_t = _abs_transform
_mod = _modulus
_work = _fused_work
_fused_c = _fused_one


def compiled():
    """The jitted step search, or None without numba (compiled once, cached on disk; the
    GIL released, so that chunks on several threads run at once)."""
    global _mq, _one, _clus, _part, _search_c, _to_c, _abs_t, _mod, _work, _fused_c
    if not enabled():
        return None
    if "steps" not in _COMPILED:
        from numba import njit  # optional third-party, imported where used

        def jit(function):
            return njit(cache=True, nogil=True)(function)

        _mq = jit(_max_quadratic)
        _clus = jit(_cluster)
        _part = jit(_partners)
        _one = jit(_certified_one)
        _search_c = jit(_search)
        _COMPILED["steps"] = jit(_steps)
        _mod = jit(_modulus)
        _to_c = jit(_to_complex)
        _abs_t = jit(_abs_transform)
        _work = jit(_fused_work)
        _fused_c = jit(_fused_one)
        _COMPILED["fused"] = jit(_fused_real)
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


def fused_steps(decomposition, a2, limit, back, guess, floor: float,
                rtol: float = STEP_RTOL, gamma: float = 4.0):
    """Longest certified steps [m s-1] from a :func:`wakeflutter.core.eigen_kernel.decompose`
    result (−1 where [V0 − back, V0] is not certified); None without numba."""
    if compiled() is None:
        return None
    fn = _COMPILED["fused"]
    a, dv, lam, x, y, v, w, kind = decomposition
    a2 = np.ascontiguousarray(np.broadcast_to(a2, a.shape))
    return fn(a, dv, a2, v, w, kind, x, y, lam, np.asarray(limit, float),
              np.asarray(back, float), np.asarray(guess, float), float(rtol), float(floor),
              float(gamma))
