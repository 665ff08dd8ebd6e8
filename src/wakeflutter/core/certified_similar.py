"""A second-order certificate for the certified march: Gershgorin after one step of
diagonalisation of E(s) (docs/theory.md §14, "A second-order similarity").

At V0 the certificate of :mod:`wakeflutter.core.certified` works on Y A(V0 + s) X =
Λ + E(s), E(s) = E0 + s E1 + s² E2. Here that matrix is transformed once more by
N(s) = I + P(s), P = s P1 + s² P2, (P_k)_ij = (E_k)_ij / (λ_j − λ_i) (i ≠ j), which removes
the off-diagonal part of s E1 + s² E2:

    N⁻¹ (Λ + E) N = Λ + s D1 + s² C2 + s³ C3 + s⁴ C4 + R(s),

D1 = diag E1, C2 = diag E2 + E1 P1 − P1 D1, C3 = E1 P2 + E2 P1 − P2 D1, C4 = E2 P2, and R
bounded by rows (E0 and the decomposition's pad, the residual of P, the products'
rounding, P Q̃ and P² N⁻¹ Q through the Neumann bound ‖N⁻¹‖∞ ≤ 1 / (1 − ‖P‖∞)). The
discs of the transformed matrix have radii of second order in s for every eigenvalue at
once, and no isolation of one cluster from the others is needed: [V0, V0 + h] is certified
when ‖P(h)‖∞ < 1 and every disc lies in Re λ < 0 at every s ∈ [0, h]. A numpy statement
for a batch, not used by the march (its products cost more than the decompositions it
saves, docs/performance.md); ``tests/test_certified_similar.py`` checks the inclusion
against dense eigenvalues.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import certified

#: the search: halvings of the step, then bisections of its logarithm
HALVINGS = 40
BISECTIONS = 20


@dataclass(frozen=True)
class Similar:
    """The second-order expansion at V0 for a batch (N positions, m states). The
    transformed matrix is Λ + s D + s² C2 + s³ C3 + s⁴ C4 + R(s)."""

    lam: np.ndarray         # (N, m) eigenvalues at V0 [s-1]
    diag1: np.ndarray       # (N, m) D = diag E1 (computed) [m-1]
    c: tuple                # C2 = diag E2 + E1 P1, C3 = E1 P2 + E2 P1, C4 = E2 P2 (computed)
    c_err: tuple            # their rounding, entry by entry
    p1: np.ndarray          # (N, m, m) |P1|, |P2|
    p2: np.ndarray
    z: tuple                # bounds on |Z| (E0, pad), |Z1| (E1's rounding, G1), |Z2|


def _transform(e, gap, usable):
    """P_ij = E_ij / (λ_j − λ_i) off the diagonal, and a bound on |Λ P − P Λ + E_off|
    (zero in exact arithmetic: the rounding of one division, product and sum)."""
    p = np.where(usable, e / np.where(usable, gap, 1.0), 0.0)
    g = np.abs(np.where(usable, e - gap * p, 0.0)) \
        + 8 * certified.EPS * (np.abs(gap) * np.abs(p) + np.abs(e))
    return p, np.where(usable, g, 0.0)


def expand_similar(state: certified.StateMatrices, speed: np.ndarray,
                   limit: np.ndarray, products: bool = True) -> Similar:
    """The decomposition at ``speed`` [m s-1] and the bounds of the second-order
    certificate, for steps up to ``limit`` [m s-1] (the pad of the computed inverse).

    ``products=False``: the off-diagonal parts of C2, C3, C4 replaced by bounds on their
    moduli that need no m × m product (O(m²): rows of |E| times the row sums of |P|, and
    the relative motion |D1_i − D1_j| |P_ij|; docs/theory.md §14), the diagonals exact.
    """
    speed = np.asarray(speed, dtype=float)
    ex = certified.expand(state, speed, limit)
    _, lam, x, y = certified.decompose(state, speed)
    if not np.array_equal(lam, ex.lam):
        raise ValueError("expand_similar: the two decompositions of the same matrices "
                         f"differ (max |Δλ| = {np.abs(lam - ex.lam).max()}); expected equal")
    m = lam.shape[-1]
    gamma = certified.GAMMA * m * certified.EPS
    eye = np.eye(m, dtype=bool)
    deriv = state.a1 + 2 * speed[:, None, None] * state.a2
    ay, ax = np.abs(y), np.abs(x)
    e1 = y @ (deriv @ x)
    e2 = y @ (state.a2 @ x)
    r1 = gamma * (ay @ (np.abs(deriv) @ ax))                # rounding of E1, E2
    r2 = gamma * (ay @ (np.abs(state.a2) @ ax))
    gap = lam[:, None, :] - lam[:, :, None]                 # λ_j − λ_i
    usable = ~eye & (np.abs(gap) > 0)
    p1, g1 = _transform(e1, gap, usable)
    p2, g2 = _transform(e2, gap, usable)
    a1, a2, b1, b2 = np.abs(e1), np.abs(e2), np.abs(p1), np.abs(p2)
    d2 = np.where(eye, e2, 0.0)
    d1 = np.diagonal(e1, axis1=1, axis2=2)[:, None, :]      # P D1: column j times E1_jj
    c2 = d2 + e1 @ p1 - p1 * d1
    c3 = e1 @ p2 + e2 @ p1 - p2 * d1
    c4 = e2 @ p2
    ad1 = np.abs(d1)
    err = (gamma * (a1 @ b1 + np.abs(d2) + b1 * ad1) + 2 * certified.EPS * np.abs(c2),
           gamma * (a1 @ b2 + a2 @ b1 + b2 * ad1) + 2 * certified.EPS * np.abs(c3),
           gamma * (a2 @ b2))
    if not products:
        c2, c3, c4 = _moduli(e1, e2, b1, b2, (c2, c3, c4), eye)
        err = tuple(np.where(eye, x, 0.0) for x in err)
    z0 = ex.e0 + ex.pad[:, None, None] * ~eye           # e0: without the pad
    z0 = z0 + np.where(eye, np.abs(ex.d0)[:, :, None] + ex.pad[:, None, None], 0.0)
    return Similar(lam, np.diagonal(e1, axis1=1, axis2=2).copy(), (c2, c3, c4), err, b1, b2,
                   (z0, r1 + g1, r2 + g2))


def _moduli(e1, e2, b1, b2, c, eye):
    """C2, C3, C4 with their off-diagonal entries replaced by bounds on their moduli whose
    row sums are what the radii need: for i ≠ j, C2_ij = Σ_{k≠i,j} E1_ik P1_kj +
    (D1_i − D1_j) P1_ij, C3_ij = Σ_{k≠i,j} E1_ik P2_kj + (D1_i − D1_j) P2_ij +
    Σ_{k≠j} E2_ik P1_kj, C4_ij = Σ_k E2_ik P2_kj; the bound of each row sum (rows of |E|
    times the row sums π of |P|, with a margin for its own rounding) is put on the row's
    first off-diagonal entry, so that the row sums of the moduli hold it (O(m²))."""
    off = ~eye
    a1 = np.where(off, np.abs(e1), 0.0)
    a2 = np.abs(e2)
    d1 = np.diagonal(e1, axis1=1, axis2=2)
    rel = np.abs(d1[:, :, None] - d1[:, None, :])
    pi1, pi2 = b1.sum(axis=2), b2.sum(axis=2)
    rows = (np.einsum("nik,nk->ni", a1, pi1) + (rel * b1).sum(axis=2),
            np.einsum("nik,nk->ni", a1, pi2) + (rel * b2).sum(axis=2)
            + np.einsum("nik,nk->ni", a2, pi1),
            np.einsum("nik,nk->ni", a2, pi2))
    m = eye.shape[0]
    first = np.zeros((m, m), dtype=bool)
    first[np.arange(m), (np.arange(m) + 1) % m] = True
    margin = 1 + 2 * certified.GAMMA * m * certified.EPS
    return tuple(np.where(eye, ck, 0.0) + np.where(first, r[:, :, None] * margin, 0.0)
                 for ck, r in zip(c, rows, strict=True))


def _remainder(sim: Similar, h: np.ndarray):
    """Row sums (N, m) of a bound on |R(s)| for every s ∈ [0, h] (monotone in s: at h),
    and whether the Neumann series of N⁻¹ converges (‖P(h)‖∞ < 1)."""
    hh = h[:, None, None]
    z = sim.z[0] + hh * (sim.z[1] + hh * sim.z[2])         # |Z(s)|
    p = hh * (sim.p1 + hh * sim.p2)                          # |P(s)|
    zn = z.sum(axis=2) + np.einsum("nij,nj->ni", z, p.sum(axis=2))     # rows of |Z| (I + |P|)
    err = sum(hh**(k + 2) * e for k, e in enumerate(sim.c_err)).sum(axis=2)
    cs = sum(hh**(k + 2) * np.abs(c) for k, c in enumerate(sim.c)).sum(axis=2)
    # Q = s D1 + Q̃: rows of |Q̃|, Q̃ = s² C2 + s³ C3 + s⁴ C4 + s P D1 + s G + Z N
    # (C2, C3 hold −s P D1, which is not in Q̃)
    # (|s² C2 + s³ C3| + |s P D1| bounds the first)
    q_rows = cs + err + zn + np.einsum("nij,nj->ni", p, np.abs(sim.diag1))
    pi = p.sum(axis=2)
    sp = pi.max(axis=1)
    ok = sp < 1
    # −P N⁻¹ Q = −s P D1 − P Q̃ + P² N⁻¹ Q: the first term is in C2, C3; the second by
    # rows of |P| |Q̃|, the third (one order higher) through ‖N⁻¹‖∞ ≤ 1 / (1 − ‖P‖∞)
    with np.errstate(divide="ignore", invalid="ignore"):
        q_norm = (q_rows + h[:, None] * np.abs(sim.diag1)).max(axis=1)
        neumann = np.where(ok, q_norm / (1 - sp), np.inf)
    p_q = np.einsum("nij,nj->ni", p, q_rows)
    p_pi = np.einsum("nij,nj->ni", p, pi)
    return zn + err + p_q + p_pi * neumann[:, None], ok


def _off_radius(sim: Similar, h: np.ndarray):
    hh = h[:, None, None]
    m = sim.lam.shape[-1]
    off = ~np.eye(m, dtype=bool)
    return sum(hh**(k + 2) * np.where(off, np.abs(c), 0.0) for k, c in enumerate(sim.c)).sum(axis=2)


def discs(sim: Similar, s: np.ndarray, h: np.ndarray | None = None):
    """Gershgorin discs of N⁻¹ (Λ + E(s)) N at one s per position (N,) [m s-1]: centres
    (N, m) complex [s-1] and radii (N, m) [s-1], the remainder bounded for s ≤ h (default
    h = s). Every eigenvalue of A(V0 + s) lies in their union (NaN radii where the
    Neumann series does not converge)."""
    s = np.asarray(s, dtype=float)
    h = s if h is None else np.asarray(h, dtype=float)
    rest, ok = _remainder(sim, h)
    ss = s[:, None]
    centre = sim.lam + ss * sim.diag1 + sum(
        ss**(k + 2) * np.diagonal(c, axis1=1, axis2=2) for k, c in enumerate(sim.c))
    radius = _off_radius(sim, s) + rest
    return centre, np.where(ok[:, None], radius, np.nan)


def certified_similar(sim: Similar, h: np.ndarray) -> np.ndarray:
    """Whether every eigenvalue of A(V0 + s) has Re λ < 0 for all s ∈ [0, h] (N,)."""
    h = np.asarray(h, dtype=float)
    rest, ok = _remainder(sim, h)
    hh = h[:, None]
    c_ii = [np.diagonal(c, axis1=1, axis2=2).real for c in sim.c]
    # max over s ∈ [0, h] of s Re D + s² Re C2_ii, plus the largest cubic and quartic terms
    edge = sim.lam.real + certified._max_quadratic(sim.diag1.real, c_ii[0], hh) \
        + hh**3 * np.maximum(c_ii[1], 0.0) + hh**4 * np.maximum(c_ii[2], 0.0) \
        + _off_radius(sim, h) + rest
    return ok & (edge < 0).all(axis=1)


def similar_step(sim: Similar, limit: np.ndarray) -> np.ndarray:
    """The longest h ≤ ``limit`` [m s-1] (bracket 2⁻²⁰ wide in log h) that
    :func:`certified_similar` accepts; 0 where none above limit 2⁻⁴⁰ is."""
    limit = np.asarray(limit, dtype=float)
    lo = np.zeros_like(limit)
    hi = limit.copy()
    t = limit.copy()
    for _ in range(HALVINGS):
        good = certified_similar(sim, t) & (lo == 0)
        lo = np.where(good, t, lo)
        hi = np.where((lo == 0), t, hi)
        t = np.where(lo == 0, 0.5 * t, t)
    top = lo == limit
    for _ in range(BISECTIONS):
        mid = np.sqrt(lo * hi)
        good = (lo > 0) & ~top & certified_similar(sim, np.where(lo > 0, mid, 0.0))
        lo = np.where(good, mid, lo)
        hi = np.where(good | top | (lo == 0), hi, mid)
    return lo
