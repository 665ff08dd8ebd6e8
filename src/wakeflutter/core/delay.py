"""Stability with quasi-unsteady flow lag (Price & Païdoussis): a delay system.

The displacement-dependent fluid forces act with the delay τ = μ b / |W0| (b the
conductor's diameter, W0 = V0 φ the local mean velocity), the velocity-dependent ones at
once, so the linearised motion is

    M q̈(t) + C(V) q̇(t) + K0 q(t) + V² Kv q(t − τ) = 0,     τ = s / V,  s = μ b / |φ|,

with C(V) = C0 + V Cv and Kv the aerodynamic stiffness per V² of
:class:`~wakeflutter.core.stability.SystemMatrices`. Its characteristic function

    F(λ, V) = det(λ² M + λ C(V) + K0 + V² Kv e^(−λ s/V))

has infinitely many roots; a root crosses the imaginary axis at λ = iω where F(iω, V) = 0.
Writing ω = u V (u [rad m-1], so that the delay phase ωτ = u s depends on u alone), the
crossing condition at fixed u is a *polynomial* in V,

    G_u(V) = det(V² (−u² M + iu Cv + e^(−ius) Kv) + V iu C0 + K0) = 0,

of degree 2n with complex coefficients, and a crossing is a real positive root V of G_u
for some u > 0 (u = 0 is λ = 0: divergence, det(K0 + V² Kv) = 0, which the lag does not
change). :func:`critical_speed` follows the 2n roots of G_u along u (in w = 1/V, whose
polynomial has the constant leading coefficient det K0), finds where one crosses the
real axis inside the searched speeds, refines each crossing by bisection and keeps the
lowest (docs/theory.md §17). Everything is vectorised over the batch.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..errors import ParameterError
from .delay_tools import coefficients, frequency_bound, horner, pack, polynomial_det, speed_bound
from .polynomials import first_root_in_unit_interval
from .stability import (
    DIVERGENCE,
    FLUTTER,
    NO_DATA,
    STABLE,
    Onset,
    SystemMatrices,
    characteristic_polynomial,
)
from .stability import critical_speed as quasi_steady_critical_speed

#: the lowest speed searched, as a fraction of speed_max (onsets below it are not sought;
#: below it the lag is irrelevant unless the structure is undamped)
SPEED_FLOOR = 1e-3
#: sample spacing of u: relative steps between these (the roots move like 1/u) ...
MAX_STEP = 0.2
MIN_STEP = 1e-3
#: ... and the largest step of the delay phase u s [rad]
PHASE_STEP = 0.05
BISECTIONS = 48


def lag_length(time_lag: float, diameter: float, phi_x, phi_y) -> np.ndarray:
    """s = μ b / |φ| [m]: the delay is τ = s / V0 (|W0| = V0 |φ|)."""
    if not (np.isfinite(time_lag) and time_lag >= 0):
        raise ParameterError(f"time_lag must be a number >= 0, found {time_lag!r}")
    return time_lag * diameter / np.hypot(phi_x, phi_y)


class Delays(NamedTuple):
    """Several delays: the aerodynamic stiffness Kv = K_now + Σ_k ``parts[k]``, part k
    acting with the delay τ_k = ``lags[k]`` / V0 and K_now (the rest) at once.

    ``parts``: arrays broadcastable to the batch's (N, n, n) [per V0²]; ``lags``: arrays
    (N,) [m]. A plain array ``lag`` wherever this module takes one is ``Delays((Kv,),
    (lag,))``: the whole Kv delayed by s = ``lag``.
    """

    parts: tuple
    lags: tuple

    def select(self, i: int) -> Delays:
        """The delays of batch row ``i`` (rows kept as a batch of one)."""
        def pick(a):
            a = np.asarray(a)
            return a[i:i + 1] if a.ndim == 3 else a
        return Delays(tuple(pick(a) for a in self.parts),
                      tuple(np.asarray(s, dtype=float).reshape(-1)[i:i + 1]
                            for s in self.lags))

    def repeat(self, count: int) -> Delays:
        """One position's delays repeated ``count`` times as a batch."""
        def rep(a):
            a = np.asarray(a)
            return np.repeat(a.reshape((-1,) + a.shape[-2:])[:1], count, axis=0)
        return Delays(tuple(rep(a) for a in self.parts),
                      tuple(np.full(count, float(np.asarray(s).reshape(-1)[0]))
                            for s in self.lags))


def _batch(system: SystemMatrices, lag) -> tuple:
    """m, c0, cv, k0, kv (total), the lags s (N, K) [m], the delayed parts (K of (N, n, n))
    and the undelayed rest of kv (N, n, n)."""
    m = np.asarray(system.mass, dtype=float)
    n = m.shape[0]
    mats = np.broadcast_arrays(system.damping0, system.damping_per_speed,
                               system.stiffness0, system.stiffness_per_speed2)
    if isinstance(lag, Delays):
        lags = [np.asarray(s, dtype=float) for s in lag.lags]
        batch = np.broadcast_shapes(mats[0].shape[:-2], *(np.shape(s) for s in lags),
                                    *(np.shape(a)[:-2] for a in lag.parts))
    else:
        batch = np.broadcast_shapes(mats[0].shape[:-2], np.shape(lag))
    nb = int(np.prod(batch)) if batch else 1
    c0, cv, k0, kv = (np.broadcast_to(a, batch + (n, n)).reshape(nb, n, n) for a in mats)
    if isinstance(lag, Delays):
        s = np.stack([np.broadcast_to(a, batch).reshape(nb) for a in lags], axis=1)
        parts = [np.broadcast_to(np.asarray(a, dtype=float), batch + (n, n)).reshape(nb, n, n)
                 for a in lag.parts]
        now = kv - sum(parts)
    else:
        s = np.broadcast_to(np.asarray(lag, dtype=float), batch).reshape(nb)[:, None]
        parts = [kv]
        now = np.zeros_like(kv)
    return m, c0, cv, k0, kv, s, parts, now


def characteristic_function(system: SystemMatrices, lag, lam, speed) -> np.ndarray:
    """F(λ, V) = det(λ²M + λ(C0 + V Cv) + K0 + V² (K_now + Σ_k K_k e^(−λ s_k/V))), batched.

    ``lag`` s [m] (τ = s/V) or :class:`Delays`; ``lam`` [s-1] complex and ``speed``
    V [m s-1] broadcast against the batch. Returns the complex determinant (SI units).
    """
    m, c0, cv, k0, _, s, parts, now = _batch(system, lag)
    lam = np.asarray(lam, dtype=complex).reshape(-1)[:, None, None]
    v = np.asarray(speed, dtype=float).reshape(-1)[:, None, None]
    q = lam**2 * m + lam * (c0 + v * cv) + k0 + v * v * now
    for k, part in enumerate(parts):
        q = q + v * v * part * np.exp(-lam * s[:, k, None, None] / v)
    return np.linalg.det(q)


def roots_near(system: SystemMatrices, lag, speed, guess, iterations: int = 40):
    """Roots λ [s-1] of F(λ, V) by Newton's method from ``guess`` (one per batch row).

    ``lag`` s [m] or :class:`Delays`. dF/dλ = Σ_j det(Q with its column j replaced by
    that of Q′) (Jacobi's formula without an inverse, so a converged, singular Q is
    harmless). Returns λ and whether it converged (last step below 1e-12 |λ| + 1e-13 s-1).
    """
    m, c0, cv, k0, _, s, parts, now = _batch(system, lag)
    v = np.broadcast_to(np.asarray(speed, dtype=float).reshape(-1), s.shape[:1])[:, None, None]
    lam = np.broadcast_to(np.asarray(guess, dtype=complex).reshape(-1), s.shape[:1]).copy()
    c = c0 + v * cv
    k_now = k0 + v * v * now
    kas = [v * v * part for part in parts]
    svs = [(s[:, k] / v[:, 0, 0])[:, None, None] for k in range(len(parts))]
    ok = np.zeros(lam.shape, dtype=bool)
    for _ in range(iterations):
        lm = lam[:, None, None]
        q = lm**2 * m + lm * c + k_now
        dq = 2 * lm * m + c
        for ka, sv in zip(kas, svs, strict=True):
            kae = ka * np.exp(-lm * sv)
            q = q + kae
            dq = dq - sv * kae
        with np.errstate(all="ignore"):
            f = np.linalg.det(q)
            df = 0
            for j in range(q.shape[-1]):
                qj = q.copy()
                qj[..., :, j] = dq[..., :, j]
                df = df + np.linalg.det(qj)
            step = f / df
        good = np.isfinite(step)
        lam = np.where(good, lam - np.where(good, step, 0), lam)
        ok = good & (np.abs(step) <= 1e-12 * np.abs(lam) + 1e-13)
        if ok.all():
            break
    return lam, ok


class _Scaled:
    """The row-scaled, dimensionless system: V = V̂ Vmax, ω = ω̂ ω_ref, u = û ω_ref/Vmax."""

    def __init__(self, system, lag, speed_max, omega_ref):
        m, c0, cv, k0, kv, s, parts, now = _batch(system, lag)
        self.n = m.shape[0]
        row = (1.0 / (np.diag(m) * omega_ref**2))[:, None]
        self.m = m * row * omega_ref**2
        self.c0 = c0 * row * omega_ref
        self.cv = cv * row * (omega_ref * speed_max)
        self.k0 = k0 * row
        self.kv = kv * row * speed_max**2
        self.parts = [a * row * speed_max**2 for a in parts]
        self.now = now * row * speed_max**2
        self.s = s * omega_ref / speed_max                 # (N, K)
        self.s_max = self.s.max(axis=1)
        if isinstance(lag, Delays):
            self.kv_norm = np.linalg.norm(self.now, axis=(1, 2)) + sum(
                np.linalg.norm(a, axis=(1, 2)) for a in self.parts)
        else:
            self.kv_norm = np.linalg.norm(self.kv, axis=(1, 2))
        with np.errstate(all="ignore"):
            self.det_k0 = np.linalg.det(self.k0)
        # structure matrices given once for the batch (not per row): the speed floor of
        # speed_bound depends on them alone, identically for every chunk
        self.shared_structure = np.ndim(system.damping0) == 2 and \
            np.ndim(system.stiffness0) == 2

        self._poly = None

    def polynomial(self) -> np.ndarray:
        """det(K0 w² + iûC0 w − û²M + iûCv + K_now + Σ_k E_k K_k) as a polynomial in
        (w, û, E_1, …, E_K), per row: shape (N, 2n + 1, 2n + 1, n + 1, …), divided by its
        leading coefficient det K0."""
        if self._poly is None:
            n, nb, nk = self.n, self.s.shape[0], self.s.shape[1]
            ent = np.zeros((nb, n, n, 3, 3) + (2,) * nk, dtype=complex)
            zero = (0,) * nk
            ent[(Ellipsis, 0, 2) + zero] = -self.m
            ent[(Ellipsis, 0, 1) + zero] = 1j * self.cv
            ent[(Ellipsis, 0, 0) + zero] = self.now
            for k, part in enumerate(self.parts):
                ent[(Ellipsis, 0, 0) + tuple(int(i == k) for i in range(nk))] = part
            ent[(Ellipsis, 1, 1) + zero] = 1j * self.c0
            ent[(Ellipsis, 2, 0) + zero] = self.k0
            with np.errstate(all="ignore"):
                poly = polynomial_det(ent, n)
                self._poly = poly / poly[(slice(None), slice(-1, None))
                                         + (slice(0, 1),) * (poly.ndim - 2)]
        return self._poly


def _newton_all(coef, w, iterations=2):
    """Newton steps on every root w (R, d) at once from a predicted start. A row converges
    when the last steps of its roots with |w| ≥ 1/4 (speeds up to 4 V_max; the others
    cannot cross inside the searched speeds) are below 1e-5 of |w| — the error after a
    quadratically converging step is of the order of its square — and no two of them
    have merged."""
    for _ in range(iterations):
        p, dp = horner(coef, w)
        with np.errstate(all="ignore"):
            step = p / dp
        w = w - np.where(np.isfinite(step), step, 0)
    size = np.abs(w)
    relevant = size >= 0.25
    small = np.abs(np.nan_to_num(step, nan=np.inf)) <= 1e-5 * size
    ok = (small | ~relevant).all(axis=1)
    i, j = np.triu_indices(w.shape[1], 1)          # each pair once, squared distances
    diff = w[:, i] - w[:, j]
    gap2 = diff.real**2 + diff.imag**2
    pair = relevant[:, i] & relevant[:, j]
    merged = (pair & (gap2 <= 1e-12 * np.maximum(size[:, i], size[:, j])**2)).any(axis=1)
    return w, ok & ~merged & np.isfinite(w).all(axis=1)


def _initial_roots(sc: _Scaled, rows, poly, s, u):
    """The 2n roots at small û: from û = 0, where det(K0 w² + Kv) = 0 gives w² as the
    eigenvalues of −K0⁻¹ Kv, by Newton; the companion matrix where that fails."""
    with np.errstate(all="ignore"):
        a = -np.linalg.solve(sc.k0[rows], sc.kv[rows])
        if sc.n == 2:       # closed form of a 2 × 2 (the roots are polished by Newton below)
            half = 0.5 * (a[:, 0, 0] + a[:, 1, 1])
            disc = np.sqrt((0.5 * (a[:, 0, 0] - a[:, 1, 1]))**2 + a[:, 0, 1] * a[:, 1, 0]
                           + 0j)
            mu2 = np.stack([half + disc, half - disc], axis=1)
        else:
            mu2 = np.linalg.eigvals(a).astype(complex)
    root = np.sqrt(mu2)
    w0 = np.concatenate([root, -root], axis=1)
    coef = coefficients(poly, s, u)
    w, ok = _newton_all(coef, w0, iterations=4)
    bad = np.flatnonzero(~ok)
    if bad.size:
        w[bad] = _companion_roots(coef[bad])
    return w


def _companion_roots(coef):
    d = coef.shape[-1]
    comp = np.zeros(coef.shape[:-1] + (d, d), dtype=complex)
    comp[..., 1:, :-1] = np.eye(d - 1)
    comp[..., :, -1] = -coef
    return np.linalg.eigvals(comp)


def _match(prev, new):
    """Reorder the roots ``new`` (R, d) to follow ``prev`` (greedy nearest)."""
    out = np.empty_like(new)
    dist = np.abs(prev[:, :, None] - new[:, None, :])
    r = np.arange(prev.shape[0])
    for _ in range(prev.shape[1]):
        flat = dist.reshape(len(r), -1).argmin(axis=1)
        i, j = np.divmod(flat, prev.shape[1])
        out[r, i] = new[r, j]
        dist[r, i, :] = np.inf
        dist[r, :, j] = np.inf
    return out



def critical_speed(system: SystemMatrices, lag, speed_max: float, omega_ref: float,
                   valid: np.ndarray | None = None) -> Onset:
    """Lowest V0 in (0, speed_max] at which a root of the delay system crosses into Re λ > 0.

    Parameters
    ----------
    system : SystemMatrices
        Batch of N positions (any n; the crossing polynomial has degree 2n).
    lag : array_like, shape (N,)
        s = μ b / |φ| [m] of each position (:func:`lag_length`); τ = s / V0.
    speed_max : float
        [m s-1].
    omega_ref : float
        Reference circular frequency for scaling [rad s-1].
    valid : ndarray of bool, optional
        Positions with defined matrices; the others get ``NO_DATA``.

    Returns
    -------
    Onset
        As :func:`~wakeflutter.core.stability.critical_speed`: speed [m s-1] (NaN when
        stable, 0 when unstable from V0 → 0+), kind (flutter or divergence) and frequency
        [Hz] (0 for divergence).

    Notes
    -----
    Divergence (a real root through 0) does not feel the lag: its first speed is the
    exact first sign change of det(K0 + V² Kv). Near V0 = 0 the lag acts at order V0²
    against the order-V0 aerodynamic damping, so a system the quasi-steady engine finds
    unstable from V0 → 0+ is so here too. Oscillatory crossings are the real roots of G_u
    (module docstring) for û up to Ω̂ / SPEED_FLOOR (Ω̂ from :func:`_frequency_bound`),
    sampled finely enough that the 2n roots are followed continuously.
    """
    sc = _Scaled(system, lag, speed_max, omega_ref)
    n_pos = sc.s.shape[0]
    ok = np.isfinite(sc.c0).all(axis=(1, 2)) & np.isfinite(sc.cv).all(axis=(1, 2)) \
        & np.isfinite(sc.k0).all(axis=(1, 2)) & np.isfinite(sc.kv).all(axis=(1, 2)) \
        & np.isfinite(sc.s).all(axis=1) & (sc.s >= 0).all(axis=1) \
        & (np.abs(sc.det_k0) > 0)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool).reshape(n_pos)
    speed = np.full(n_pos, np.nan)
    kind = np.where(ok, STABLE, NO_DATA).astype(np.int8)
    freq = np.full(n_pos, np.nan)
    rows = np.flatnonzero(ok)
    if rows.size == 0:
        return Onset(speed, kind, freq)
    sub = _subset(system, rows)
    if sc.n <= 3:
        # from V0 → 0+ the quasi-steady verdict holds (the lag enters at order V0²)
        qs = quasi_steady_critical_speed(sub, speed_max, omega_ref)
        at_zero = qs.critical_speed == 0
        zero_kind, zero_freq = qs.instability[at_zero], qs.frequency[at_zero]
        # divergence: exact first sign change of a0(t) = det K(t)
        a = characteristic_polynomial(sub, speed_max, omega_ref)
        t_div = first_root_in_unit_interval(a[0])
    else:
        at_zero, zero_kind, zero_freq = _unstable_at_rest(sub, speed_max, omega_ref)
        t_div = first_root_in_unit_interval(_stiffness_det(sc, rows))
    t_flut, w_flut = _first_crossing(sc, rows)
    t_best = np.fmin(t_div, t_flut)
    is_div = np.isfinite(t_div) & ~(t_flut < t_div)
    has = np.isfinite(t_best)
    speed[rows] = np.where(has, t_best * speed_max, np.nan)
    kind[rows] = np.where(has, np.where(is_div, DIVERGENCE, FLUTTER), STABLE)
    freq[rows] = np.where(has, np.where(is_div, 0.0, w_flut * omega_ref / (2 * math.pi)),
                          np.nan)
    zero_rows = rows[at_zero]
    speed[zero_rows] = 0.0
    kind[zero_rows] = zero_kind
    freq[zero_rows] = zero_freq
    return Onset(speed, kind, freq)


def _stiffness_det(sc: _Scaled, rows) -> np.ndarray:
    """Power-basis coefficients (2n + 1, R) in t = V/V_max of det(K̂0 + t² K̂v), for n > 3
    (the quasi-steady engine's polynomials stop at n = 3)."""
    ent = np.zeros((rows.size, sc.n, sc.n, 3), dtype=complex)
    ent[..., 0] = sc.k0[rows]
    ent[..., 2] = sc.kv[rows]
    with np.errstate(all="ignore"):
        return polynomial_det(ent, sc.n).real.T


def _unstable_at_rest(sub: SystemMatrices, speed_max: float, omega_ref: float):
    """For n > 3: rows unstable as V0 → 0+ (a growing eigenvalue of the quasi-static
    system at V0 = 1e-9 V_max, where the lag is immaterial), their kind and frequency [Hz].
    Not the exact verdict of the n ≤ 3 engine: a structure without damping whose
    first-order aerodynamic damping vanishes is decided by rounding."""
    v = 1e-9 * speed_max
    c, k = sub.at_speed(np.array([v]))
    n = np.shape(sub.mass)[0]
    minv = np.linalg.inv(sub.mass)
    nb = max(np.shape(c)[0], 1) if np.ndim(c) == 3 else 1
    state = np.zeros((nb, 2 * n, 2 * n))
    state[:, :n, n:] = np.eye(n)
    state[:, n:, :n] = -(minv @ np.broadcast_to(k, (nb, n, n)))
    state[:, n:, n:] = -(minv @ np.broadcast_to(c, (nb, n, n)))
    lam = np.linalg.eigvals(state)
    top = lam[np.arange(nb), np.argmax(lam.real, axis=1)]
    grows = top.real > 1e-12 * omega_ref
    osc = np.abs(top.imag) > 1e-9 * omega_ref
    kind = np.where(osc, FLUTTER, DIVERGENCE).astype(np.int8)[grows]
    return grows, kind, np.where(osc, np.abs(top.imag) / (2 * math.pi), 0.0)[grows]


def _subset(system: SystemMatrices, rows) -> SystemMatrices:
    n = np.shape(system.mass)[0]
    mats = np.broadcast_arrays(system.damping0, system.damping_per_speed,
                               system.stiffness0, system.stiffness_per_speed2)
    batch = mats[0].shape[:-2]
    nb = int(np.prod(batch)) if batch else 1
    c0, cv, k0, kv = (np.broadcast_to(a, batch + (n, n)).reshape(nb, n, n)[rows]
                      for a in mats)
    return SystemMatrices(system.mass, c0, cv, k0, kv)


def _first_crossing(sc: _Scaled, rows: np.ndarray):
    """Lowest V̂ ∈ [SPEED_FLOOR, 1] and its ω̂ at which G_û has a real root, per row.

    The 2n roots w = 1/V̂ of G_û are followed from û ≈ 0 to û_hi = Ω̂(V̂_lb) / V̂_lb by
    Newton steps on all roots from a linear predictor; each step is at most MAX_STEP
    (relative), PHASE_STEP in the delay phase, and small enough that the linearly
    predicted change of Im w of every root near the searched speeds stays below half its
    size, so a root reaches the real axis in small steps and a sign change of Im w between
    two samples marks a crossing.
    """
    omega_hi = frequency_bound(sc)[rows]
    v_lb = np.maximum(speed_bound(sc, rows, omega_hi), SPEED_FLOOR)
    v_all = np.ones(sc.s.shape[0])
    v_all[rows] = v_lb
    u_hi = frequency_bound(sc, v_all)[rows] / v_lb
    # per row (each row's numbers depend on that row only)
    u_scale = np.maximum(np.sqrt(np.abs(np.diagonal(sc.k0[rows], axis1=1, axis2=2))
                                 .min(axis=1)), 1e-6)
    s = sc.s[rows]
    s_max = sc.s_max[rows]
    with np.errstate(divide="ignore"):
        cap = np.where(s_max > 0, PHASE_STEP / s_max, np.inf)
    n_rows = rows.size
    w_hi = 1.0 / SPEED_FLOOR
    poly = pack(sc.polynomial()[rows, :-1])
    u = MIN_STEP * u_scale
    w = _initial_roots(sc, rows, poly, s, u)
    rate = np.zeros_like(w)
    h = np.minimum(MIN_STEP * np.maximum(u, u_scale), cap)
    act = np.arange(n_rows)             # the rows still followed (all arrays compacted)
    ev_row, ev_lo_u, ev_hi_u, ev_lo_w, ev_hi_w = [], [], [], [], []
    while act.size:
        un = np.minimum(u + h, u_hi)
        du = (un - u)[:, None]
        coef = coefficients(poly, s, un)
        guess = w + rate * du
        new, conv = _newton_all(coef, guess)
        if not conv.all():
            bad = np.flatnonzero(~conv)
            more, conv_more = _newton_all(coef[bad], new[bad], iterations=4)
            new[bad] = more
            bad = bad[~conv_more]
            if bad.size:
                new[bad] = _match(guess[bad], _companion_roots(coef[bad]))
        sign_change = np.signbit(w.imag) != np.signbit(new.imag)
        inside = ((w.real >= 1.0) & (w.real <= w_hi)) | ((new.real >= 1.0) & (new.real <= w_hi))
        i, j = np.nonzero(sign_change & inside)
        if i.size:
            ev_row.append(act[i])
            ev_lo_u.append(u[i])
            ev_hi_u.append(un[i])
            ev_lo_w.append(w[i, j])
            ev_hi_w.append(new[i, j])
        rate = (new - w) / du
        w, u = new, un
        # next step: resolve Im w of the roots near the searched speeds
        near = (w.real >= 0.5) & (w.real <= 2 * w_hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            allow = 0.5 * (np.abs(w.imag) + 1e-3 * np.abs(w)) / np.abs(rate.imag)
        allow = np.where(near & np.isfinite(allow), allow, np.inf).min(axis=1)
        base = np.maximum(u, u_scale)
        h = np.minimum(np.clip(allow, MIN_STEP * base, MAX_STEP * base), cap)
        going = u < u_hi
        if not going.all():
            act, poly, s, u, u_hi, w, rate, h, cap, u_scale = (
                a[going] for a in (act, poly, s, u, u_hi, w, rate, h, cap, u_scale))
    t_best = np.full(n_rows, np.nan)
    w_best = np.full(n_rows, np.nan)
    if not ev_row:
        return t_best, w_best
    ev = np.concatenate(ev_row)
    u_c, w_c, good = _bisect(sc, rows[ev], np.concatenate(ev_lo_u), np.concatenate(ev_hi_u),
                             np.concatenate(ev_lo_w), np.concatenate(ev_hi_w))
    v_hat = 1.0 / w_c.real
    good &= (v_hat >= SPEED_FLOOR * (1 - 1e-12)) & (v_hat <= 1.0)
    order = np.lexsort((v_hat, ev))
    for k in order[good[order]]:
        r = ev[k]
        if not (t_best[r] <= v_hat[k]):
            t_best[r] = v_hat[k]
            w_best[r] = u_c[k] * v_hat[k]
    return t_best, w_best


def _newton_root(poly, s, u, w, iterations=3):
    coef = coefficients(poly, s, u)
    for _ in range(iterations):
        p, dp = horner(coef, w[:, None])
        with np.errstate(all="ignore"):
            step = (p / dp)[:, 0]
        w = w - np.where(np.isfinite(step), step, 0)
    return w


def _bisect(sc, rows, lo_u, hi_u, lo_w, hi_w):
    """Bisect û on the sign of Im w of one tracked root, Newton-following the root."""
    sign_lo = np.signbit(lo_w.imag)
    poly, s = pack(sc.polynomial()[rows, :-1]), sc.s[rows]
    w = lo_w
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo_u + hi_u)
        guess = 0.5 * (lo_w + hi_w)
        w = _newton_root(poly, s, mid, guess)
        left = np.signbit(w.imag) == sign_lo
        lo_u = np.where(left, mid, lo_u)
        lo_w = np.where(left, w, lo_w)
        hi_u = np.where(left, hi_u, mid)
        hi_w = np.where(left, hi_w, w)
    u_c = 0.5 * (lo_u + hi_u)
    w = _newton_root(poly, s, u_c, 0.5 * (lo_w + hi_w), iterations=4)
    # a genuine crossing: the followed root is real to the bracket's resolution
    good = np.isfinite(w) & (np.abs(w.imag) <= 1e-6 * np.maximum(np.abs(w), 1.0)) \
        & (w.real > 0)
    return u_c, w, good


def principal_roots(system: SystemMatrices, lag, speeds) -> np.ndarray:
    """The 2n roots of F(λ, V) that continue the quasi-static ones, at each speed.

    ``lag``: s [m] (a float) or one position's :class:`Delays`.
    Newton's method (:func:`roots_near`) from every eigenvalue of the system without lag,
    for one position's ``system`` at ``speeds`` [m s-1]; NaN where it does not converge.
    The delay's further roots (from Re λ = −∞) are not among them. Returns (S, 2n).
    """
    n = np.shape(system.mass)[0]
    speeds = np.atleast_1d(np.asarray(speeds, dtype=float))
    c, k = system.at_speed(speeds)
    state = np.zeros((speeds.size, 2 * n, 2 * n))
    minv = np.linalg.inv(system.mass)
    state[:, :n, n:] = np.eye(n)
    state[:, n:, :n] = -(minv @ k.reshape(-1, n, n))
    state[:, n:, n:] = -(minv @ c.reshape(-1, n, n))
    lam0 = np.linalg.eigvals(state)                       # (S, 2n)
    reps = _subset(system, np.zeros(lam0.size, dtype=int))
    v = np.repeat(speeds, 2 * n)
    with np.errstate(all="ignore"):
        lags = lag.repeat(lam0.size) if isinstance(lag, Delays) else \
            np.full(lam0.size, float(lag))
        lam, ok = roots_near(reps, lags, np.where(v > 0, v, 1e-300), lam0.ravel())
    out = np.where(ok, lam, np.nan + 0j).reshape(lam0.shape)
    return np.where((speeds > 0)[:, None], out, lam0)


def mode_shape(system: SystemMatrices, lag, speed: float, frequency_hz: float,
               dofs) -> dict:
    """Mode shape at onset: null vector of −ω²M + iωC + K0 + Ka e^(−iω s/V), largest 1.

    ``lag``: s [m] or one position's :class:`Delays`. Amplitudes normalised to the
    largest and phases [deg] relative to it, by DOF name (``dofs``: a string of one-letter
    names or a sequence of names).
    """
    if isinstance(lag, Delays):
        w = 2 * np.pi * frequency_hz
        _, c0, cv, k0, _, s, parts, now = _batch(system.subset(slice(0, 1)), lag.select(0))
        dyn = -w * w * system.mass + 1j * w * (c0[0] + speed * cv[0]) + k0[0] + \
            speed**2 * now[0]
        for k, part in enumerate(parts):
            dyn = dyn + speed**2 * part[0] * np.exp(-1j * w * s[0, k] / speed)
        return _named_null_vector(dyn, dofs)
    c, k0 = np.asarray(system.damping0), np.asarray(system.stiffness0)
    c = (c + speed * np.asarray(system.damping_per_speed)).reshape(c.shape[-2:])
    ka = (speed**2 * np.asarray(system.stiffness_per_speed2)).reshape(c.shape)
    w = 2 * np.pi * frequency_hz
    dyn = -w * w * system.mass + 1j * w * c + k0.reshape(c.shape) + \
        ka * np.exp(-1j * w * lag / speed)
    return _named_null_vector(dyn, dofs)


def _named_null_vector(dyn, dofs) -> dict:
    _, _, vh = np.linalg.svd(dyn)
    vec = vh[-1].conj()
    vec = vec / vec[np.argmax(np.abs(vec))]
    return {d: (float(abs(vec[i])), float(np.degrees(np.angle(vec[i]))))
            for i, d in enumerate(dofs)}
