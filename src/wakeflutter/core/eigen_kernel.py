"""Compiled batched eigen-decomposition for the certified march (:mod:`wakeflutter.core.certified`).

A(V0) = A0 + V0 (A1 + V0 A2) and A'(V0) = A1 + 2 V0 A2 are formed, A(V0) is decomposed by
LAPACK ``dgeev`` (the routine ``numpy.linalg.eig`` calls, here through scipy's LAPACK
bindings, one matrix at a time without numpy's per-call conversions), and X⁻¹ is built from
the inverse of the *real* eigenvector matrix (``dgetrf``/``dgetri``): a complex pair
x_k, x_k+1 = v_k ± i v_k+1 is X = V T with T's block [[1, 1], [i, −i]], so X⁻¹ = T⁻¹ V⁻¹,
rows y_k, y_k+1 = (w_k ∓ i w_k+1) / 2 of W = V⁻¹ (exact scalings). The certificate needs
no particular accuracy of X or X⁻¹: it bounds the residual A X − X Λ and F = X⁻¹ X − I that
it computes itself (docs/theory.md §14). A failed or non-finite decomposition gives X = I,
Λ = diag A (as :func:`wakeflutter.core.certified.decompose`): a valid, useless basis.

numba is optional (as core/kernels.py); :func:`decompose` returns None without it (the
march then uses ``numpy.linalg.eig`` and the numpy bounds).
"""

from __future__ import annotations

import numpy as np

from .certified_kernel import enabled

_COMPILED = {}


def _decompose_work(m):
    """Scratch of :func:`_decompose_one`: real (3, m, m), (2, m), LAPACK's work, pivots,
    integer arguments and the two job characters."""
    ints = np.empty(6, dtype=np.int32)      # m, 1, lwork, info (dgeev, dgetrf, dgetri)
    chars = np.empty(2, dtype=np.uint8)
    chars[0] = 78     # 'N': no left eigenvectors
    chars[1] = 86     # 'V': right eigenvectors
    return (np.empty((3, m, m)), np.empty((2, m)), np.empty(16 * m),
            np.empty(m, dtype=np.int32), ints, chars)


def _decompose(geev, getrf, getri, a0, a1, a2, speed, a, dv, lam, x, y, vv, ww, kind):
    n, m = lam.shape
    work = _work(m)
    for p in range(n):
        _one(geev, getrf, getri, a0[p], a1[p], a2[p], speed[p], a[p], dv[p], lam[p], x[p],
             y[p], vv[p], ww[p], kind[p], work)


def _decompose_one(geev, getrf, getri, a0, a1, a2, v, a, dv, lam, x, y, vv, ww, kind,
                   scratch):
    """:func:`decompose` for one matrix ((m, m) arrays; speed ``v``), into a, dv, lam, x,
    y, vv, ww and kind; ``scratch`` from :func:`_decompose_work`."""
    m = lam.shape[0]
    mats, vecs, work, ipiv, ints, chars = scratch
    buf, vr, w = mats[0], mats[1], mats[2]
    wr, wi = vecs[0], vecs[1]
    fine = True
    for i in range(m):
        for j in range(m):
            aij = a0[i, j] + v * (a1[i, j] + v * a2[i, j])
            a[i, j] = aij
            dv[i, j] = a1[i, j] + 2.0 * v * a2[i, j]
            buf[j, i] = aij           # column-major for LAPACK
            if not np.isfinite(aij):
                fine = False
    if fine:
        ints[0] = m
        ints[1] = 1
        ints[2] = work.size
        ints[3] = 0
        geev(chars[0:].ctypes, chars[1:].ctypes, ints[0:].ctypes, buf.ctypes,
              ints[0:].ctypes, wr.ctypes, wi.ctypes, vr.ctypes, ints[1:].ctypes,
              vr.ctypes, ints[0:].ctypes, work.ctypes, ints[2:].ctypes, ints[3:].ctypes)
        fine = ints[3] == 0
        for k in range(m):
            if not (np.isfinite(wr[k]) and np.isfinite(wi[k])):
                fine = False
    if fine:
        # vr[k, :] is column k of V (column-major); W = V⁻¹ in place of a copy
        for k in range(m):
            for i in range(m):
                w[k, i] = vr[k, i]
        ints[4] = 0
        ints[5] = 0
        getrf(ints[0:].ctypes, ints[0:].ctypes, w.ctypes, ints[0:].ctypes, ipiv.ctypes,
               ints[4:].ctypes)
        if ints[4] == 0:
            getri(ints[0:].ctypes, w.ctypes, ints[0:].ctypes, ipiv.ctypes, work.ctypes,
                   ints[2:].ctypes, ints[5:].ctypes)
        fine = ints[4] == 0 and ints[5] == 0
        for k in range(m):
            for i in range(m):
                if not np.isfinite(w[k, i]):
                    fine = False
    if not fine:
        for i in range(m):
            lam[i] = a[i, i]
            kind[i] = 0
            for j in range(m):
                x[i, j] = 1.0 if i == j else 0.0
                y[i, j] = 1.0 if i == j else 0.0
                vv[i, j] = 1.0 if i == j else 0.0
                ww[i, j] = 1.0 if i == j else 0.0
        return
    # V and W column-major: V[i, k] = vr[k, i], W[i, j] = w[j, i]
    for i in range(m):
        for j in range(m):
            vv[i, j] = vr[j, i]
            ww[i, j] = w[j, i]
    k = 0
    while k < m:
        if wi[k] == 0.0 or k + 1 == m:
            lam[k] = wr[k]
            kind[k] = 0
            for i in range(m):
                x[i, k] = vr[k, i]
                y[k, i] = w[i, k]
            k += 1
        else:
            # the pair exactly conjugate: X Λ = V Λ_r T holds exactly
            lam[k] = complex(wr[k], wi[k])
            lam[k + 1] = complex(wr[k], -wi[k])
            kind[k] = 1
            kind[k + 1] = 2
            for i in range(m):
                x[i, k] = complex(vr[k, i], vr[k + 1, i])
                x[i, k + 1] = complex(vr[k, i], -vr[k + 1, i])
                y[k, i] = complex(0.5 * w[i, k], -0.5 * w[i, k + 1])
                y[k + 1, i] = complex(0.5 * w[i, k], 0.5 * w[i, k + 1])
            k += 2




# the names :func:`_decompose` calls, compiled by :func:`compiled`
_work = _decompose_work
_one = _decompose_one


def compiled():
    """The jitted decomposition and the LAPACK routines it calls, or None without numba
    (cached on disk: the routines are passed as arguments, so no address is compiled in;
    the GIL released)."""
    global _work, _one
    if not enabled():
        return None
    if "decompose" not in _COMPILED:
        import ctypes  # imported where used, with the optional numba

        from numba import njit
        from numba.extending import get_cython_function_address

        def bind(name, n_args):
            addr = get_cython_function_address("scipy.linalg.cython_lapack", name)
            return ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * n_args))(addr)

        _COMPILED["lapack"] = (bind("dgeev", 14), bind("dgetrf", 6), bind("dgetri", 7))
        _work = njit(cache=True, nogil=True)(_decompose_work)
        _one = njit(cache=True, nogil=True)(_decompose_one)
        _COMPILED["decompose"] = njit(cache=True, nogil=True)(_decompose)
    return _COMPILED["decompose"]


def decompose(a0, a1, a2, speed):
    """A(V0), A'(V0), Λ, X and X⁻¹ for a batch (a0, a1, a2 (N, m, m) or (m, m), speed (N,)
    [m s-1]), and the real V, W ≈ V⁻¹ and each root's kind (0 real, 1 and 2 the first and
    second of a complex pair: X = V T, X⁻¹ = T⁻¹ W); None without numba."""
    fn = compiled()
    if fn is None:
        return None
    speed = np.ascontiguousarray(speed, dtype=float)
    n = speed.size
    a0, a1, a2 = (np.ascontiguousarray(np.broadcast_to(np.asarray(t, float),
                                                       (n,) + np.shape(t)[-2:]))
                  for t in (a0, a1, a2))
    m = a0.shape[-1]
    a = np.empty((n, m, m))
    dv = np.empty((n, m, m))
    lam = np.empty((n, m), dtype=complex)
    x = np.empty((n, m, m), dtype=complex)
    y = np.empty((n, m, m), dtype=complex)
    v = np.empty((n, m, m))
    w = np.empty((n, m, m))
    kind = np.empty((n, m), dtype=np.int8)
    fn(*_COMPILED["lapack"], a0, a1, a2, speed, a, dv, lam, x, y, v, w, kind)
    return a, dv, lam, x, y, v, w, kind
