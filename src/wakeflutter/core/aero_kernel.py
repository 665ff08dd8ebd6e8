"""Compiled arithmetic of the exact linearisation (core/aero.py, :func:`linearise`).

The velocity route's J, A = J ∇Φ / D, B and the mean loads, per position, from the unit
flow direction (c, s), |φ|, the coefficients and their slopes at the rest angle of attack
and the flow gradients: the same expressions as the numpy code of
:func:`wakeflutter.core.aero.linearise`, in the same order (``fastmath`` off), so the
results are the same bit for bit (``tests/test_aero_kernel.py``). One pass over memory
instead of ~60 numpy passes with strided writes into (N, 3, 3) arrays. Serial: a chunk
is ~1 ms of work, about what waking a second thread costs on a loaded machine.
"""

from __future__ import annotations

import numpy as np

from .compiled import jit


@jit()
def fill_linear(w, c, s, valid, cd, cl, cm, dcd, dcl, dcm, gxx, gxy, gyx, gyy, b, inv_d,
                rotation_radius, mean, a_mat, b_mat):
    """mean (N, 3), a_mat and b_mat (N, 3, 3) in place; NaN where not ``valid``."""
    for p in range(w.shape[0]):
        if not valid[p]:
            for i in range(3):
                mean[p, i] = np.nan
                for k in range(3):
                    a_mat[p, i, k] = np.nan
                    b_mat[p, i, k] = np.nan
            continue
        wp, cp, sp = w[p], c[p], s[p]
        cdp, clp, cmp = cd[p], cl[p], cm[p]
        dcdp, dclp, dcmp = dcd[p], dcl[p], dcm[p]
        j00 = wp * (cdp * (cp * cp + 1) - clp * sp * cp + sp * cp * dcdp - sp * sp * dclp)
        j01 = wp * (sp * cp * cdp - sp * sp * clp - cp * cp * dcdp + sp * cp * dclp - clp)
        j10 = wp * (sp * cp * cdp + cp * cp * clp + sp * sp * dcdp + sp * cp * dclp + clp)
        j11 = wp * (sp * sp * cdp + sp * cp * clp - sp * cp * dcdp - cp * cp * dclp + cdp)
        j20 = b * wp * (2 * cp * cmp + sp * dcmp)
        j21 = b * wp * (2 * sp * cmp - cp * dcmp)
        g00, g01 = gxx[p] * inv_d, gxy[p] * inv_d
        g10, g11 = gyx[p] * inv_d, gyy[p] * inv_d
        w2 = wp * wp
        t0 = w2 * (dcdp * cp - dclp * sp)
        t1 = w2 * (dcdp * sp + dclp * cp)
        t2 = b * w2 * dcmp
        a_mat[p, 0, 0] = j00 * g00 + j01 * g10
        a_mat[p, 0, 1] = j00 * g01 + j01 * g11
        a_mat[p, 1, 0] = j10 * g00 + j11 * g10
        a_mat[p, 1, 1] = j10 * g01 + j11 * g11
        a_mat[p, 2, 0] = j20 * g00 + j21 * g10
        a_mat[p, 2, 1] = j20 * g01 + j21 * g11
        a_mat[p, 0, 2] = t0
        a_mat[p, 1, 2] = t1
        a_mat[p, 2, 2] = t2
        b_mat[p, 0, 0], b_mat[p, 0, 1] = -j00, -j01
        b_mat[p, 1, 0], b_mat[p, 1, 1] = -j10, -j11
        b_mat[p, 2, 0], b_mat[p, 2, 1] = -j20, -j21
        r = -rotation_radius
        b_mat[p, 0, 2] = r * t0 / wp
        b_mat[p, 1, 2] = r * t1 / wp
        b_mat[p, 2, 2] = r * t2 / wp
        mean[p, 0] = w2 * (cdp * cp - clp * sp)
        mean[p, 1] = w2 * (cdp * sp + clp * cp)
        mean[p, 2] = b * w2 * cmp
