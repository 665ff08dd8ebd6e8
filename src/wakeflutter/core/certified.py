"""Critical speed of any-n systems by a certified march: no unstable window is missed.

The state matrix A(V) = A0 + V A1 + V² A2 is polynomial in the speed. At a speed V0 the
eigen-decomposition A(V0) = X Λ X⁻¹ turns every later A(V0 + s) into

    X⁻¹ A(V0 + s) X = Λ + E(s),   E(s) = E0 + s E1 + s² E2,

E0 = X⁻¹ A(V0) X − Λ (the decomposition's residual), E1 = X⁻¹ (A1 + 2 V0 A2) X,
E2 = X⁻¹ A2 X, exactly (a similarity keeps the eigenvalues). Gershgorin's theorem on
Λ + E(s), with each row's disc (or a close pair's two) shrunk by a diagonal scaling until
it is disjoint from the others (then it holds exactly one eigenvalue, or two), bounds every
eigenvalue's real part on a whole speed interval s ∈ [0, h]:

    Re λ_i(V0 + s) ≤ Re λ_i + max_s Re E_ii(s) + ε_i Σ_j |E_ij|,

where ε_i ~ |E_ji| / |λ_i − λ_j| makes the radius second order in s. The first-order
change of the real part (Re E1_ii, the eigenvalue derivative) is therefore exact, and
frequency shifts (imaginary E_ii) cost nothing. The march takes the longest step h that
keeps every bound below zero: long where the roots are far from the axis, and near a
simple crossing each step closes the remaining distance to second order (quadratic
convergence from the stable side, like Newton's method). The expansion holds for s < 0 too
(E1 → −E1, :func:`backward`), so one decomposition certifies both sides of its speed: the
march decomposes ahead of the speed it has certified and claims the interval back to it only
where the backward certificate holds. Rounding is bounded entry by entry (:func:`expand`).
docs/theory.md §14 derives it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import certified_kernel, certified_march, eigen_kernel, stability
from .batches import batch_matrices

EPS = np.finfo(float).eps
GAMMA = 4.0              # products' rounding: γ = GAMMA m ε (γ_2m of Higham, complex, margin)
STEP_SEARCH = 48         # numpy search: halvings (28) and bisections (20) of the step
STALL = 1e-10            # a certified step below STALL V_max: the march is at a crossing


@dataclass(frozen=True)
class StateMatrices:
    """A(V) = a0 + V a1 + V² a2 for a batch: a0, a1, a2 of shape (N, m, m) [s-1, m-1, m-2 s]."""

    a0: np.ndarray
    a1: np.ndarray
    a2: np.ndarray

    def at(self, speed) -> np.ndarray:
        """A at speeds (N,) [m s-1]."""
        v = np.asarray(speed, dtype=float)[:, None, None]
        return self.a0 + v * (self.a1 + v * self.a2)

    def subset(self, rows) -> StateMatrices:
        """The batch rows ``rows``."""
        return StateMatrices(self.a0[rows], self.a1[rows], self.a2[rows])


def state_polynomial(minv, c0, cv, k0, kv) -> StateMatrices:
    """A0, A1, A2 of [[0, I], [−M⁻¹K(V), −M⁻¹C(V)]], C = C0 + V Cv, K = K0 + V² Kv."""
    n = minv.shape[-1]
    batch = np.broadcast_shapes(np.shape(c0)[:-2], np.shape(cv)[:-2], np.shape(k0)[:-2],
                                np.shape(kv)[:-2])
    out = [np.zeros(batch + (2 * n, 2 * n)) for _ in range(3)]
    out[0][..., :n, n:] = np.eye(n)
    out[0][..., n:, :n] = -(minv @ k0)
    out[0][..., n:, n:] = -(minv @ c0)
    out[1][..., n:, n:] = -(minv @ cv)
    out[2][..., n:, :n] = -(minv @ kv)
    return StateMatrices(*out)


def _max_quadratic(a1, a2, h):
    """max over s ∈ [0, h] of s a1 + s² a2 (elementwise)."""
    end = h * a1 + h * h * a2
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = -a1 / (2 * a2)
        inside = (a2 < 0) & (vertex > 0) & (vertex < h)
        top = np.where(inside, -a1 * a1 / (4 * a2), -np.inf)
    return np.maximum(np.maximum(end, 0.0), top)


@dataclass(frozen=True)
class Expansion:
    """Λ, |E0|, |E1|, |E2| (off-diagonal) and the diagonal terms at V0, for a batch."""

    lam: np.ndarray         # (N, m) complex
    e0: np.ndarray          # (N, m, m) |E0| off the diagonal (the rounding pad is added
    #                         where it is used: ``pad``)
    e1: np.ndarray
    e2: np.ndarray
    d0: np.ndarray          # (N, m) complex E0_ii
    d1: np.ndarray          # (N, m) complex E1_ii: dλ_i/dV
    d2: np.ndarray
    pad: np.ndarray         # (N,) rounding pad of each bound [s-1]
    dist: np.ndarray        # (N, m, m) |λ_i − λ_j| − |E0_ii| − |E0_jj| − 2 pad (inf: i = j)
    move1: np.ndarray       # (N, m, m) |E1_ii − E1_jj|: the centres' relative motion
    move2: np.ndarray       # (N, m, m) |E2_ii − E2_jj|
    base: np.ndarray        # (N, m) Re λ_i + Re E0_ii + pad
    r0: np.ndarray          # (N, m) row sums of |E0| (with the pad), |E1|, |E2|
    r1: np.ndarray
    r2: np.ndarray


def decompose(state: StateMatrices, speed: np.ndarray):
    """A(V0), its eigenvalues Λ and eigenvectors X, and X⁻¹ (batched).

    A non-finite decomposition is replaced by X = I (a valid, useless basis: the bound
    then certifies nothing and the march stalls into the fallback).
    """
    a = state.at(speed)
    lam, x = np.linalg.eig(a)
    m = lam.shape[-1]
    ok = np.isfinite(lam).all(axis=-1)
    x = np.where(ok[:, None, None], x, np.eye(m))
    lam = np.where(ok[:, None], lam, np.diagonal(a, axis1=1, axis2=2))
    return a, lam, x, np.linalg.inv(x)


def expand(state: StateMatrices, speed: np.ndarray, limit: np.ndarray):
    """Eigen-decomposition at ``speed`` and the bounds of the certificate (the numpy
    statement of what the compiled search computes per position).

    Rounding is bounded entry by entry (Higham's γ_k |Y||A||X| for the products), and the
    computed Y is X⁻¹ only to rounding: with F = Y X − I, the exact X⁻¹ A X is
    (I + F)⁻¹ Y A X, within ‖F‖ / (1 − ‖F‖) · ‖Y A X‖ of the computed one (``pad``, for
    steps up to ``limit`` [m s-1]). E0 = Y A X − Λ = Y R + F Λ with R = A X − X Λ:
    bounded, not formed.
    """
    a, lam, x, y = decompose(state, speed)
    m = lam.shape[-1]
    n = m // 2
    speed = np.asarray(speed, dtype=float)
    limit = np.broadcast_to(np.asarray(limit, dtype=float), speed.shape)
    deriv = state.a1 + 2 * speed[:, None, None] * state.a2
    gamma = GAMMA * m * EPS
    ay, ax = np.abs(y), np.abs(x)
    alam = np.abs(lam)
    resid = a @ x - x * lam[:, None, :]
    f = y @ x - np.eye(m)
    b0 = (ay @ (np.abs(resid) + gamma * (np.abs(a) @ ax + ax * alam[:, None, :]))) \
        * (1 + gamma) + (np.abs(f) + gamma * (ay @ ax)) * alam[:, None, :]
    e1 = y[:, :, n:] @ (deriv[:, n:] @ x)
    e2 = y[:, :, n:] @ (state.a2[:, n:] @ x)
    p1 = gamma * (ay[:, :, n:] @ (np.abs(deriv[:, n:]) @ ax))
    p2 = gamma * (ay[:, :, n:] @ (np.abs(state.a2[:, n:]) @ ax))
    fn = np.linalg.norm(f, axis=(1, 2)) + gamma * np.linalg.norm(ay @ ax, axis=(1, 2))
    lim = np.minimum(limit, 1e300)
    norm_e = (np.linalg.norm(b0, axis=(1, 2)) + lim * np.linalg.norm(np.abs(e1) + p1, axis=(1, 2))
              + lim * lim * np.linalg.norm(np.abs(e2) + p2, axis=(1, 2)))
    with np.errstate(invalid="ignore", over="ignore"):
        pad = np.where(fn < 0.5, fn / (1 - fn) * (alam.max(axis=1) + norm_e), np.inf)
    diag = np.arange(m)
    off = ~np.eye(m, dtype=bool)
    e0a = np.where(off, b0, 0.0)
    e1a = np.where(off, np.abs(e1) + p1, 0.0)
    e2a = np.where(off, np.abs(e2) + p2, 0.0)
    d0 = b0[:, diag, diag].astype(complex)              # |E0_ii| ≤ b0_ii
    c1, c2 = e1[:, diag, diag], e2[:, diag, diag]
    u1, u2 = p1[:, diag, diag], p2[:, diag, diag]
    d1, d2 = c1 + u1, c2 + u2                           # Re E_ii bounded from above
    dist = np.abs(lam[:, :, None] - lam[:, None, :]) - (
        np.abs(d0)[:, :, None] + np.abs(d0)[:, None, :] + 2 * pad[:, None, None])
    dist[:, diag, diag] = np.inf
    move1 = np.abs(c1[:, :, None] - c1[:, None, :]) + u1[:, :, None] + u1[:, None, :]
    move2 = np.abs(c2[:, :, None] - c2[:, None, :]) + u2[:, :, None] + u2[:, None, :]
    base = lam.real + d0.real + pad[:, None]
    r0 = e0a.sum(axis=2) + (m - 1) * pad[:, None]
    return Expansion(lam, e0a, e1a, e2a, d0, d1, d2, pad, dist, move1, move2, base, r0,
                     e1a.sum(axis=2), e2a.sum(axis=2))


def certified(ex: Expansion, h: np.ndarray) -> np.ndarray:
    """Whether every eigenvalue stays in Re λ < 0 for all s ∈ [0, h] (batched, (N,)).

    |E_ij(s)| ≤ e0 + s e1 + s² e2 (the entries' absolute values), so each row sum R_i(s)
    and each disc's real extent are quadratics in s with known coefficients; the test
    is exact for those bounds, at every s of the interval. Plain Gershgorin, or every disc
    isolated by its own scaling; the compiled search (core/certified_kernel.py) also
    isolates the pairs of mutually nearest eigenvalues together, which certifies more.
    """
    m = ex.lam.shape[-1]
    eye = np.eye(m, dtype=bool)
    hh = h[:, None, None]
    pad = ex.pad[:, None]
    e = np.where(eye, 0.0, ex.e0 + pad[:, :, None] + hh * (ex.e1 + hh * ex.e2))  # e_ij(h)
    r0, r1, r2 = ex.r0, ex.r1, ex.r2                       # R_i(s) = r0 + s r1 + s² r2
    rows = e.sum(axis=2)                                   # R_i(h), the largest on [0, h]
    hv = h[:, None]
    base = ex.base
    # plain Gershgorin: every disc in the left half-plane at every s
    plain = (base + r0 + _max_quadratic(ex.d1.real + r1, ex.d2.real + r2, hv) < 0).all(axis=1)
    # centres c_i(s) = λ_i + E_ii(s): their distance, from their relative motion
    rel = ex.dist - hh * (ex.move1 + hh * ex.move2)
    # disc i scaled by ε_i: radius ε_i R_i; disc j: R_j − e_ji + e_ji / ε_i. Disjoint for
    # every j ⇔ ε_i R_i + e_ji / ε_i < G_ij = dist − R_j + e_ji; the smallest such ε is the
    # lower root of ε² R_i − ε G_ij + e_ji, 2 e_ji / (G_ij + √(G_ij² − 4 R_i e_ji))
    col = np.swapaxes(e, 1, 2)                             # col[i, j] = e_ji
    g = rel - rows[:, None, :] + col
    r = rows[:, :, None]
    disc = g * g - 4 * r * col
    with np.errstate(divide="ignore", invalid="ignore"):
        low = np.where((g > 0) & (disc > 0), 2 * col / (g + np.sqrt(disc)), np.inf)
        low = np.where(eye, 0.0, low)
        eps = np.maximum(low.max(axis=2) * (1 + 1e-6), 1e-300)
        fits = (eps <= 1.0) & ((eps[:, :, None] * r + col / eps[:, :, None] < g)
                               | eye).all(axis=2)
    with np.errstate(invalid="ignore"):      # eps = inf (no isolation) against r0 = 0
        edge = base + eps * r0 + _max_quadratic(ex.d1.real + eps * r1, ex.d2.real + eps * r2,
                                                hv)
    isolated = (fits & (edge < 0)).all(axis=1)
    return plain | isolated


def certified_step(ex: Expansion, limit: np.ndarray) -> np.ndarray:
    """The longest h ≤ ``limit`` (to within a factor 1 + 2⁻²⁰ of the halving bracket)
    that :func:`certified` accepts; 0 where even h → 0 is not certified."""
    ok = certified(ex, limit)
    lo = np.where(ok, limit, 0.0)
    # bracket by halving, then bisect
    hi = limit.copy()
    trial = limit.copy()
    pending = ~ok
    for _ in range(60):
        if not pending.any():
            break
        trial = np.where(pending, 0.5 * trial, trial)
        good = certified(ex, trial) & pending
        lo = np.where(good, trial, lo)
        hi = np.where(good, 2 * trial, hi)
        pending &= ~good & (trial > 1e-300)
    refine = (lo > 0) & ~ok
    for _ in range(STEP_SEARCH - 28):
        if not refine.any():
            break
        mid = 0.5 * (lo + hi)
        good = certified(ex, mid)
        lo = np.where(refine & good, mid, lo)
        hi = np.where(refine & ~good, mid, hi)
    return lo


def backward(ex: Expansion) -> Expansion:
    """The expansion for s → −s: E(−t) = E0 − t E1 + t² E2 has the same |E1| (and the same
    centres' motion), the diagonal derivative negated; :func:`certified` of it at t certifies
    [V0 − t, V0]."""
    return replace(ex, d1=-ex.d1)


def step_search(state: StateMatrices, speed: np.ndarray, limit: np.ndarray,
                guess: np.ndarray, floor: float, back: np.ndarray | None = None):
    """Longest certified steps from ``speed`` and the max Re λ there: the compiled
    decomposition, expansion (real products, core/certified_kernel.py) and search when numba
    is there, else the numpy ones.

    Where ``back`` > 0, the step is −1 unless [speed − back, speed] is certified too (one
    decomposition certifies on both sides of its speed).
    """
    speed = np.asarray(speed, dtype=float)
    back = np.zeros(speed.shape) if back is None else np.asarray(back, dtype=float)
    fast = eigen_kernel.decompose(state.a0, state.a1, state.a2, speed)
    if fast is not None:
        out = certified_kernel.fused_steps(fast, state.a2, limit, back, guess, floor,
                                           gamma=GAMMA)
        return out, fast[2].real.max(axis=-1)
    ex = expand(state, speed, np.maximum(limit, back))
    out = certified_step(ex, limit)
    behind = back > 0
    if behind.any():
        out = np.where(behind & ~certified(backward(ex), back), -1.0, out)
    return out, ex.lam.real.max(axis=-1)


AHEAD = 0.4              # the next decomposition this fraction of the last step ahead,
PREDICT = 0.3            # and at most this fraction of the way to a predicted crossing
COLLAPSE = 0.0625        # a step below this fraction of its guess: a crossing ahead
MAX_STEPS = 400          # march steps per position before the conservative fallback
PROBE = 1e-9             # past a stall, instability is probed at V0 + PROBE V_max
NOISE = 64 * EPS         # max Re λ above NOISE max |λ| at a probe is growth
REFINE_STEPS = 12        # Illinois steps (at most) on max Re λ in the probe's bracket
EARLY_PROBE = True       # probe before the stall's decomposition where a crossing is that near


def critical_speed(system: stability.SystemMatrices, speed_max: float,
                   valid: np.ndarray | None = None) -> stability.ScanOnset:
    """Lowest V0 in (0, speed_max] with a growing eigenvalue, by the certified march.

    Every speed interval the march steps over is certified stable (see the module
    docstring), so no unstable window is missed however narrow, except at a stall that is
    not an onset (a root touching the axis without crossing it, or two roots coinciding):
    there the march resumes past a gap of :data:`PROBE` speed_max that is not certified.
    Positions that need more than :data:`MAX_STEPS` steps (a numerically defective
    eigenvector matrix makes the steps tiny) finish with the equal-speed scan of
    :func:`~wakeflutter.core.stability.scan_critical_speed` from where the march stopped.

    Returns
    -------
    ScanOnset
        As :func:`~wakeflutter.core.stability.scan_critical_speed` (:func:`march` alone
        also gives the steps each position took).
    """
    minv, n_pos, ok, (c0, cv, k0, kv) = batch_matrices(system, valid)
    n = minv.shape[0]
    full = stability.SystemMatrices(
        system.mass, *(np.broadcast_to(np.where(np.isfinite(a), a, 0.0), (n_pos, n, n))
                       for a in (c0, cv, k0, kv)))
    result = compiled_march(full, speed_max, ok)
    onset, left, _ = march(full, speed_max, ok) if result is None else result
    speed = np.full(n_pos, np.nan)
    kind = np.where(ok, stability.STABLE, stability.NO_DATA).astype(np.int8)
    freq = np.full(n_pos, np.nan)
    vector = np.full((n_pos, n), np.nan, dtype=complex)
    rest = np.flatnonzero(np.isfinite(left))
    if rest.size:       # the conservative fallback: the equal-speed scan from there
        sub = full.subset(rest)
        scan = stability.scan_critical_speed(sub, speed_max, start=left[rest])
        onset[rest] = np.where(scan.critical_speed <= speed_max, scan.critical_speed, np.nan)
    found = np.flatnonzero(np.isfinite(onset))
    if found.size:
        v = onset[found]
        lam_on, vec_on, scale = stability.growing_mode(full.subset(found), v)
        real = np.abs(lam_on.imag) <= stability.DIVERGENCE_TOL * scale
        speed[found] = np.where(v <= 1e-12 * speed_max, 0.0, v)
        kind[found] = np.where(real, stability.DIVERGENCE, stability.FLUTTER)
        freq[found] = np.where(real, 0.0, np.abs(lam_on.imag) / (2 * np.pi))
        vector[found] = vec_on
    return stability.ScanOnset(critical_speed=speed, instability=kind, frequency=freq,
                               vector=vector)


def compiled_march(system: stability.SystemMatrices, speed_max: float, active: np.ndarray):
    """:func:`march` compiled whole, each position without returning to Python between its
    steps (core/certified_march.py; this module's constants read at each call); None
    without numba or with ``WAKEFLUTTER_KERNEL=0``."""
    if certified_march.compiled() is None:
        return None
    minv = np.linalg.inv(system.mass)
    state = state_polynomial(minv, system.damping0, system.damping_per_speed,
                             system.stiffness0, system.stiffness_per_speed2)
    params = [getattr(certified_kernel, name) if name.startswith("STEP_") else globals()[name]
              for name in certified_march.PARAMS]
    return certified_march.march(state.a0, state.a1, state.a2, speed_max, active, params)


def march(system: stability.SystemMatrices, speed_max: float, active: np.ndarray):
    """The certified march for a batch, a numpy loop over the steps of all positions at
    once (the reference of :func:`compiled_march`): onset speeds (NaN: stable to
    speed_max), for positions that hit :data:`MAX_STEPS` the speed they reached (NaN
    otherwise), and the number of eigen-decompositions (steps) of each position."""
    n_pos = active.size
    minv = np.linalg.inv(system.mass)
    state = state_polynomial(minv, system.damping0, system.damping_per_speed,
                             system.stiffness0, system.stiffness_per_speed2)
    v = np.zeros(n_pos)
    guess = np.full(n_pos, 0.125 * speed_max)
    ahead = np.full(n_pos, AHEAD * 0.125 * speed_max)
    g_last = np.full(n_pos, np.nan)          # max Re λ at the last decomposition, and where
    at_last = np.full(n_pos, np.nan)
    steps = np.zeros(n_pos, dtype=int)
    onset = np.full(n_pos, np.nan)
    left = np.full(n_pos, np.nan)
    rows = np.flatnonzero(active)
    while rows.size:
        # decompose ahead of the certified speed v and certify back to v and forward
        centre = np.minimum(v[rows] + ahead[rows], speed_max)
        h, g_now = step_search(state.subset(rows), centre, speed_max - centre, guess[rows],
                               STALL * speed_max, back=centre - v[rows])
        steps[rows] += 1
        behind = h < 0          # [v, centre] not certified: nothing gained, one-sided next
        h = np.where(behind, 0.0, h)
        v[rows] = np.where(behind, v[rows], np.minimum(centre + h, speed_max))
        collapse = h < COLLAPSE * guess[rows]       # a crossing ahead: one-sided steps
        # not past a crossing predicted from max Re λ at the last two decompositions
        # (a heuristic: where the next decomposition goes only costs or saves steps)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            slope = (g_now - g_last[rows]) / (centre - at_last[rows])
            room = np.where(slope > 0, centre - g_now / slope - v[rows], np.inf)
            cap = np.where(np.isfinite(room), PREDICT * np.maximum(room, 0.0), np.inf)
        ahead[rows] = np.where(behind | collapse, 0.0, np.minimum(AHEAD * h, cap))
        g_last[rows], at_last[rows] = g_now, centre
        guess[rows] = np.where(h > 0, 1.25 * h, guess[rows])
        done = v[rows] >= speed_max
        stall = ~done & ~behind & (h < STALL * speed_max)
        # after a collapsed step that ends within PROBE V_max of the predicted crossing,
        # the probe first: where it grows, the stall's decomposition is not needed
        early = EARLY_PROBE & ~done & ~behind & ~stall & collapse \
            & (room < PROBE * speed_max)
        probed = stall | early
        if probed.any():
            at = rows[probed]
            probe = np.minimum(v[at] + PROBE * speed_max, speed_max)
            c, k = system.subset(at).at_speed(probe)
            lam = np.linalg.eigvals(stability._state(minv, c, k))
            g_hi = lam.real.max(axis=-1)
            # growth beyond the eigenvalues' rounding (not the scan's 1e-12: a root between
            # the two would leave the bracket below without a sign change)
            grow = g_hi > NOISE * np.abs(lam).max(axis=-1)
            if grow.any():
                # a crossing in (v, probe], 1e-9 speed_max wide: Illinois (modified
                # regula falsi) on g = max Re λ inside that bracket, one eigenvalue call
                # per step; it stays inside the bracket (the scan's secant polish, with its
                # 1e-7 V difference step, would reach outside a window this narrow)
                sub = system.subset(at[grow])
                onset[at[grow]] = _illinois(sub, minv, v[at[grow]] - h[probed][grow],
                                            probe[grow], g_now[probed][grow], g_hi[grow])
            # a touch at a stall: resume past the probe (the one interval not certified);
            # an early probe that does not grow changes nothing
            touch = ~grow & stall[probed]
            v[at[touch]] = probe[touch]
            done[probed] = grow | (touch & (probe >= speed_max))
        over = ~done & (steps[rows] >= MAX_STEPS)
        left[rows[over]] = v[rows[over]]
        rows = rows[~done & ~over]
    return onset, left, steps


def _illinois(system, minv, a, b, ga, gb, steps: int = REFINE_STEPS):
    """Root of g(V) = max Re λ(V) in [a, b] (g(a) ≤ 0 < g(b)) by the Illinois method,
    each position until its bracket or its step is below 1e-14 V (at most ``steps``)."""
    side = np.zeros(a.shape, dtype=int)
    x = b.copy()
    live = np.arange(a.size)
    for _ in range(steps):
        if live.size == 0:
            break
        aa, bb, fa, fb = a[live], b[live], ga[live], gb[live]
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = np.where(fb != fa, bb - fb * (bb - aa) / (fb - fa), 0.5 * (aa + bb))
        xn = np.where(np.isfinite(xn) & (xn >= aa) & (xn <= bb), xn, 0.5 * (aa + bb))
        gx = _max_growth(system.subset(live), minv, xn)
        up = gx > 0
        sd = side[live]
        # the end kept twice in a row has its value halved (Illinois): superlinear
        fa = np.where(up & (sd == 1), 0.5 * fa, fa)
        fb = np.where(~up & (sd == -1), 0.5 * fb, fb)
        moved = np.abs(xn - x[live])
        x[live] = xn
        b[live], gb[live] = np.where(up, xn, bb), np.where(up, gx, fb)
        a[live], ga[live] = np.where(up, aa, xn), np.where(up, fa, gx)
        side[live] = np.where(up, 1, -1)
        tol = 1e-14 * np.abs(xn)
        live = live[(moved > tol) & (b[live] - a[live] > tol) & (gx != 0)]
    return x


def _max_growth(system, minv, speed):
    c, k = system.at_speed(speed)
    return np.linalg.eigvals(stability._state(minv, c, k)).real.max(axis=-1)
