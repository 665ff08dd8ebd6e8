"""Certified bounds and polynomials for the delay engine (:mod:`.delay`).

The bounds take the engine's scaled system ``sc`` (attributes ``m``, ``c0``, ``cv``,
``k0`` and ``kv_norm``, the Frobenius norm of the aerodynamic stiffness per V̂², summed over
its delayed parts: at a crossing each part is multiplied by a unit complex number, so the
sum of their norms bounds the norm of the whole).
"""

from __future__ import annotations

import itertools
import math

import numpy as np


def polynomial_det(entries, n):
    """det of an n × n matrix of polynomials in several variables.

    ``entries`` (N, n, n, d1, …, dk): the coefficients of each entry (exponent j of
    variable i along axis 3 + i). Leibniz's formula (n ≤ 4 or so; 24 terms at n = 4).
    """
    out = None
    for perm in itertools.permutations(range(n)):
        prod = entries[:, 0, perm[0]]
        for r in range(1, n):
            prod = _polymul(prod, entries[:, r, perm[r]])
        prod = _perm_sign(perm) * prod
        out = prod if out is None else out + prod
    return out


def horner(coef, w):
    """p(w) = w^d + Σ coef_k w^k and p'(w), for roots w (R, d) of rows coef (R, d)."""
    d = coef.shape[-1]
    # the first step from p = 1, p' = 0 written out (exact: 1·w = w, 0·w + 1 = 1)
    p = w + coef[:, d - 1: d]
    dp = np.ones_like(w)
    for k in range(d - 2, -1, -1):
        dp = dp * w + p
        p = p * w + coef[:, k: k + 1]
    return p, dp


class _Packed:
    """The rows of the engine's polynomial (``delay._Scaled.polynomial``, without its
    leading row), only the coefficients the matrix's structure allows to be non-zero
    (the same set for every batch: a row's result does not depend on its chunk).
    ``vals`` (nnz, R), rows last so that the per-term products run over contiguous rows;
    ``power`` (nnz,) the power of w and ``flat`` (nnz,) the index into the flattened
    (û, E_1, …) basis of each."""

    def __init__(self, vals, power, flat, shape):
        self.vals, self.power, self.flat, self.shape = vals, power, flat, shape

    def __getitem__(self, rows) -> _Packed:
        return _Packed(self.vals[:, rows], self.power, self.flat, self.shape)


_PATTERNS: dict = {}


def _pattern(n: int, nk: int) -> np.ndarray:
    """Structurally non-zero coefficients (w power, flattened (û, E…) index) of the
    engine's polynomial for n DOFs and nk delays: those of generic (random) matrices in
    every entry."""
    if (n, nk) not in _PATTERNS:
        rng = np.random.default_rng(12345)
        ent = np.zeros((1, n, n, 3, 3) + (2,) * nk, dtype=complex)
        zero = (0,) * nk
        for key in ((0, 2) + zero, (0, 1) + zero, (0, 0) + zero, (1, 1) + zero,
                    (2, 0) + zero) + tuple((0, 0) + tuple(int(i == k) for i in range(nk))
                                           for k in range(nk)):
            ent[(Ellipsis,) + key] = rng.uniform(0.5, 1.5, (1, n, n)) * np.exp(
                2j * np.pi * rng.uniform(size=(1, n, n)))
        poly = polynomial_det(ent, n)[0]
        _PATTERNS[(n, nk)] = np.abs(poly.reshape(poly.shape[0], -1)) > 1e-12
    return _PATTERNS[(n, nk)]


def pack(poly) -> _Packed:
    """:class:`_Packed` of ``poly`` (R, d, du, dE…), rows already without the leading
    power of w."""
    nr, d = poly.shape[:2]
    flat = poly.reshape(nr, d, -1)
    mask = _pattern(int(poly.shape[2] - 1) // 2, poly.ndim - 3)[:d]
    power, index = np.nonzero(mask)
    return _Packed(np.ascontiguousarray(flat[:, power, index].T), power, index,
                   (d,) + poly.shape[2:])


def coefficients(poly: _Packed, s, u):
    """Monic coefficients in w (leading 1 dropped), (R, d), of the packed rows of
    the engine's polynomial (`delay._Scaled.polynomial`) at û = ``u``, lags ``s`` (R, K)."""
    basis = _powers(u.astype(complex), poly.shape[1])
    for k in range(s.shape[1]):
        epow = _powers(np.exp(-1j * u * s[:, k]), poly.shape[2 + k])
        basis = (basis[:, None, :] * epow[None, :, :]).reshape(-1, u.size)
    out = np.zeros((poly.shape[0], u.size), dtype=complex)
    for t in range(poly.power.size):
        out[poly.power[t]] += poly.vals[t] * basis[poly.flat[t]]
    return out.T


def _powers(z, count):
    """z^0 … z^(count − 1), (count, R), by repeated products (a complex power is slow)."""
    out = np.empty((count, z.size), dtype=complex)
    out[0] = 1.0
    for k in range(1, count):
        out[k] = out[k - 1] * z
    return out


def _polymul(a, b):
    shape = tuple(x + y - 1 for x, y in zip(a.shape[1:], b.shape[1:], strict=True))
    out = np.zeros((a.shape[0],) + shape, dtype=complex)
    tail = (None,) * (a.ndim - 1)
    for idx in itertools.product(*(range(s) for s in a.shape[1:])):
        c = a[(slice(None),) + idx]
        if np.any(c):
            where = (slice(None),) + tuple(slice(i, i + s) for i, s in
                                           zip(idx, b.shape[1:], strict=True))
            out[where] += c[(slice(None),) + tail] * b
    return out


def _perm_sign(perm) -> int:
    sign, p = 1, list(perm)
    for i in range(len(p)):
        while p[i] != i:
            j = p[i]
            p[i], p[j] = p[j], p[i]
            sign = -sign
    return sign


def frequency_bound(sc, v_hat=1.0) -> np.ndarray:
    """Ω̂(V̂): no root of F on the imaginary axis has |ω̂| above it at speeds up to V̂.

    At a crossing ω̂² M x = (iω̂ C + K0 + e K_a) x with |e| = 1, so
    ω̂² σmin(M) ≤ ω̂ (‖C0‖ + V̂‖Cv‖) + ‖K0‖ + V̂²‖Kv‖ (Frobenius norms bound the spectral
    ones). Ω̂(V̂)/V̂ decreases with V̂.
    """
    smin = np.linalg.svd(sc.m, compute_uv=False).min()
    b = np.linalg.norm(sc.c0, axis=(1, 2)) + v_hat * np.linalg.norm(sc.cv, axis=(1, 2))
    c = np.linalg.norm(sc.k0, axis=(1, 2)) + v_hat**2 * sc.kv_norm
    return (b + np.sqrt(b * b + 4 * smin * c)) / (2 * smin)


def _structural_cells(m, c0, k0, omega_hi: float):
    """Cells (upper frequency ω̂_k + h_k, lower bound g_k) covering [0, Ω̂] such that
    σmin(−ω̂² M + iω̂ C0 + K0) ≥ g_k on cell k; only the cells no other cell dominates.

    σmin is Lipschitz in ω̂ with constant L = 2Ω̂‖M‖ + ‖C0‖, so on a cell of half-width h
    around ω̂_k it is at least σmin(ω̂_k) − L h; cells whose bound is below half their
    sampled value are halved (up to 30 times; a bound still ≤ 0 is kept as 0).
    """
    lip = 2 * omega_hi * np.linalg.norm(m) + np.linalg.norm(c0)
    centres = np.linspace(0.0, omega_hi, 2049)
    half = np.full(centres.size, 0.5 * (centres[1] - centres[0]))
    done_w, done_g = [], []
    for depth in range(31):
        w = centres[:, None, None]
        sig = np.linalg.svd(-w * w * m + 1j * w * c0 + k0, compute_uv=False).min(axis=1)
        low = sig - lip * half
        split = (low < 0.5 * sig) & (depth < 30) & (sig > 0)
        keep = ~split
        done_w.append(centres[keep] + half[keep])
        done_g.append(np.maximum(low[keep], 0.0))
        if not split.any() or split.sum() > 100000:
            if split.any():
                done_w.append(centres[split] + half[split])
                done_g.append(np.zeros(split.sum()))
            break
        centres = np.concatenate([centres[split] - 0.5 * half[split],
                                  centres[split] + 0.5 * half[split]])
        half = np.concatenate([half[split], half[split]]) * 0.5
    w_up, g = np.concatenate(done_w), np.concatenate(done_g)
    order = np.argsort(-w_up)                  # from high frequency down: Pareto front
    w_up, g = w_up[order], g[order]
    front = g < np.minimum.accumulate(np.concatenate([[np.inf], g[:-1]]))
    w_up, g = w_up[front], g[front]
    # merged into at most 64 groups, each with its highest frequency and lowest bound
    # (conservative: the bound of each group holds on all its cells)
    groups = np.array_split(np.arange(w_up.size), min(64, w_up.size))
    return (np.array([w_up[i].max() for i in groups]),
            np.array([g[i].min() for i in groups]))


_CELLS: dict = {}


def _structure_bound(m, c0, k0):
    """The structure's cells of :func:`_structural_cells` on [0, ω̂_a] and the tail bound:
    for ω̂ ≥ ω̂_a, σmin ≥ g_a = ω̂_a² σmin(M) − ω̂_a ‖C0‖ − ‖K0‖ > 0 (and increasing).
    ω̂_a is 4 × the highest natural frequency (doubled until g_a > 0). Depends on the
    structure only (so every chunk of a map gets the same bound); memoised."""
    key = (m.tobytes(), c0.tobytes(), k0.tobytes())
    if key not in _CELLS:
        smin = np.linalg.svd(m, compute_uv=False).min()
        cn, kn = np.linalg.norm(c0), np.linalg.norm(k0)
        w_a = 4 * math.sqrt(max(np.abs(np.linalg.eigvals(np.linalg.solve(m, k0))).max(),
                                1e-12))
        while w_a * w_a * smin - w_a * cn - kn <= 0 or 2 * w_a * smin <= cn:
            w_a *= 2
        if len(_CELLS) > 16:
            _CELLS.clear()
        _CELLS[key] = (*_structural_cells(m, c0, k0, w_a), w_a,
                       w_a * w_a * smin - w_a * cn - kn)
    return _CELLS[key]


def speed_bound(sc, rows, omega_hi) -> np.ndarray:
    """V̂_lb: below it no root of F lies on the imaginary axis (0 if none is certified).

    At a crossing (P(iω̂) + e K_a) x = 0 with |e| = 1, so σmin(P) ≤ ‖K_a‖ = V̂²‖Kv‖, while
    σmin(P) ≥ σmin(P_s) − ω̂ V̂ ‖Cv‖ with P_s the structure alone: on a cell where
    σmin(P_s) ≥ g and ω̂ ≤ ω_up a crossing needs V̂²‖Kv‖ + V̂ ω_up ‖Cv‖ ≥ g
    (:func:`_structure_bound`: cells up to ω̂_a and the tail up to the row's Ω̂); V̂_lb is
    the smallest such root. Only for a structure shared by the batch (else 0).
    """
    if not sc.shared_structure:
        return np.zeros(rows.size)
    w_up, gap, w_a, g_a = _structure_bound(sc.m, sc.c0[0], sc.k0[0])
    w_up = np.broadcast_to(np.append(w_up, np.inf), (rows.size, w_up.size + 1)).copy()
    w_up[:, -1] = np.maximum(omega_hi, w_a)
    gap = np.append(gap, g_a)[None, :]
    a = sc.kv_norm[rows][:, None]
    b = np.linalg.norm(sc.cv[rows], axis=(1, 2))[:, None] * w_up
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(a > 0, 2 * gap / (b + np.sqrt(b * b + 4 * a * gap)),
                     np.where(b > 0, gap / b, np.inf))
    v = np.where(np.isfinite(v), v, 1.0).min(axis=1)
    return np.minimum(v, 1.0)
