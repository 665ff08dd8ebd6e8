"""Stability of the spring-supported section in the flow (Eqs. 31–32 with Eq. 7).

The linearised system at free-stream speed V0 is

    M q̈ + (C − q V0 B) q̇ + (K − q V0² A) q = 0,     q = ½ρb,

so with t = V0 / V_max its characteristic polynomial det(λ²M + λC(t) + K(t)) has
coefficients that are polynomials in t. The system is stable while all roots λ lie in the
left half-plane; by the Routh–Hurwitz / Liénard–Chipart criterion, starting from the
stable structure at t = 0+, stability is first lost where either

- a0(t) = det K(t) changes sign: a real root crosses zero (divergence), or
- the Hurwitz determinant Δ_{2n−1}(t) changes sign: a pair ±iω crosses (flutter),

(Orlando's formula: Δ_{2n−1} ∝ Π_{i<j}(λi + λj) vanishes only when two roots sum to zero).
Both are polynomials in t, whose first sign change in (0, 1] is found exactly by
:func:`~wakeflutter.core.polynomials.first_root_in_unit_interval`, vectorised over
positions. The speed is then refined to machine precision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .batches import batch_matrices
from .polynomials import (
    first_root_in_unit_interval,
    polyadd,
    polymul,
    polyval,
    polyval_deriv,
    sign_at_zero_plus,
    sparse_det,
    sparse_to_dense,
)

STABLE, FLUTTER, DIVERGENCE, NO_DATA, GALLOPING = 0, 1, 2, 3, 4
INSTABILITY_NAMES = {STABLE: "stable", FLUTTER: "flutter", DIVERGENCE: "divergence",
                     NO_DATA: "no-data", GALLOPING: "galloping"}
UNSTABLE_KINDS = (FLUTTER, DIVERGENCE, GALLOPING)
TRANSLATIONS = ("x", "y")


def name_oscillatory(kind: np.ndarray, dofs: str) -> np.ndarray:
    """Oscillatory onsets of a one-translation-DOF system are galloping (Den Hartog).

    The engines find an oscillatory onset (``FLUTTER``); where the system has exactly one
    degree of freedom and it is a translation (``dofs`` "x" or "y", for a span: one plane),
    that is single-degree-of-freedom galloping, labelled ``GALLOPING``. Rotation alone
    ("t") stays flutter (torsional flutter), as do all coupled systems.
    """
    kind = np.asarray(kind)
    if dofs in TRANSLATIONS:
        return np.where(kind == FLUTTER, GALLOPING, kind).astype(kind.dtype)
    return kind


@dataclass(frozen=True)
class SystemMatrices:
    """M, C(V0) = C0 + V0 Cv, K(V0) = K0 + V0² Kv for a batch of positions.

    Shapes: ``mass`` (n, n); the others (N, n, n) (or broadcastable). SI units.
    """

    mass: np.ndarray
    damping0: np.ndarray
    damping_per_speed: np.ndarray
    stiffness0: np.ndarray
    stiffness_per_speed2: np.ndarray

    def select(self, i: int) -> SystemMatrices:
        """The matrices of position ``i`` of the batch (shared ones kept as they are)."""
        return self.subset(i)

    def subset(self, rows) -> SystemMatrices:
        """The matrices of the positions ``rows`` of the batch."""
        def pick(a):
            a = np.asarray(a)
            return a[rows] if a.ndim == 3 else a

        return SystemMatrices(self.mass, pick(self.damping0), pick(self.damping_per_speed),
                              pick(self.stiffness0), pick(self.stiffness_per_speed2))

    def restrict(self, dofs) -> SystemMatrices:
        """The matrices of the DOFs ``dofs`` only (indices into the n of the system)."""
        r = np.asarray(dofs)
        sel = (r[:, None], r[None, :])

        def pick(a):
            a = np.asarray(a)
            return a[(slice(None),) + sel] if a.ndim == 3 else a[sel]

        return SystemMatrices(pick(self.mass), pick(self.damping0),
                              pick(self.damping_per_speed), pick(self.stiffness0),
                              pick(self.stiffness_per_speed2))

    def at_speed(self, speed):
        """C and K at the speeds ``speed`` [m s-1] (broadcast against the batch)."""
        v = np.asarray(speed, dtype=float)[..., None, None]
        return (self.damping0 + v * self.damping_per_speed,
                self.stiffness0 + v * v * self.stiffness_per_speed2)


def assemble(structure, aero, density: float, diameter: float) -> SystemMatrices:
    """Structural plus aerodynamic matrices, restricted to the structure's DOFs.

    The aerodynamic damping is C′ = −q B V0 and stiffness K′ = −q A V0² (q = ½ρb).
    """
    idx = np.asarray(structure.index)
    q = 0.5 * density * diameter
    a_sub = aero.A[..., idx[:, None], idx[None, :]]
    b_sub = aero.B[..., idx[:, None], idx[None, :]]
    return SystemMatrices(
        mass=structure.mass_matrix,
        damping0=structure.damping_matrix,
        damping_per_speed=-q * b_sub,
        stiffness0=structure.stiffness_matrix,
        stiffness_per_speed2=-q * a_sub,
    )


def characteristic_polynomial(system: SystemMatrices, speed_max: float, omega_ref: float,
                              bound: bool = False):
    """Coefficients a_k(t) of det(μ²M̂ + μĈ(t) + K̂(t)), λ = ω_ref μ, V0 = t V_max.

    Rows are scaled by 1 / (M_ii ω_ref²) (a constant factor of the determinant) so that
    the coefficients are dimensionless and of order one. With ``bound`` the permanent of
    the absolute values: the scale of each coefficient's rounding error.

    Returns
    -------
    ndarray, shape (2n + 1, 2n + 1, N)
        ``a[k, j]`` is the coefficient of μ^k t^j (batch last).
    """
    m = np.asarray(system.mass, dtype=float)
    n = m.shape[0]
    c0, cv = np.broadcast_arrays(system.damping0, system.damping_per_speed)
    k0, kv = np.broadcast_arrays(system.stiffness0, system.stiffness_per_speed2)
    batch = np.broadcast_shapes(c0.shape[:-2], k0.shape[:-2])
    if len(batch) != 1:
        c0, cv, k0, kv = (np.broadcast_to(a, batch + (n, n)).reshape(-1, n, n)
                          for a in (c0, cv, k0, kv))
    nb = c0.shape[0]
    row = 1.0 / (np.diag(m) * omega_ref**2)
    f = np.abs if bound else (lambda a: a)
    entries = []
    for r in range(n):
        line = []
        for c in range(n):
            terms = {}
            for key, val in (((0, 0), k0[:, r, c] * row[r]),
                             ((0, 2), kv[:, r, c] * (row[r] * speed_max**2)),
                             ((1, 0), c0[:, r, c] * (row[r] * omega_ref)),
                             ((1, 1), cv[:, r, c] * (row[r] * omega_ref * speed_max))):
                if np.any(val):
                    terms[key] = f(val)
            if m[r, c]:
                terms[(2, 0)] = abs(m[r, c] * row[r] * omega_ref**2) if bound else \
                    m[r, c] * row[r] * omega_ref**2
            line.append(terms)
        entries.append(line)
    return sparse_to_dense(sparse_det(entries, bound=bound), (2 * n + 1, 2 * n + 1), nb)


def hurwitz_conditions(a: np.ndarray, bound: bool = False):
    """Hurwitz determinants of the characteristic polynomial, as polynomials in t.

    Parameters
    ----------
    a : ndarray, shape (2n + 1, J, N)
        From :func:`characteristic_polynomial`.
    bound : bool
        Add every term's absolute value instead (a rounding-error scale; pass |a|).

    Returns
    -------
    last : ndarray
        Δ_{2n−1}(t), whose sign change marks flutter.
    others : list of ndarray
        The remaining Liénard–Chipart conditions (all a_k, and Δ_{2n−3}, ...), which
        must be positive at t = 0+ for the structure to start stable.
    """
    deg = a.shape[0] - 1
    # a_k(t) has degree <= 2n - k in t (every matrix entry has total degree <= 2 in μ, t)
    ak = [a[k][: deg - k + 1] for k in range(deg + 1)]

    def combine(terms):
        return polyadd(*[(abs(w) if bound else w) * _multi(*[ak[i] for i in idx])
                         for w, idx in terms])

    if deg == 2:
        return ak[1], ak
    if deg == 4:
        return combine(_HURWITZ_4), ak
    if deg == 6:
        return combine(_HURWITZ_6), [*ak, combine(_HURWITZ_6_D3)]
    raise ValueError(f"characteristic polynomial of degree {deg} not supported (n <= 3 DOFs)")


# Hurwitz determinants as (weight, indices of a_k multiplied), from the symbolic
# expansion of the Hurwitz matrices (see docs/theory.md).
_HURWITZ_4 = [(1, (1, 2, 3)), (-1, (4, 1, 1)), (-1, (0, 3, 3))]
_HURWITZ_6_D3 = [(1, (3, 4, 5)), (-1, (2, 5, 5)), (-1, (3, 3, 6)), (1, (1, 5, 6))]
_HURWITZ_6 = [
    (-1, (0, 0, 5, 5, 5)), (-3, (0, 1, 3, 5, 6)), (2, (0, 1, 4, 5, 5)), (1, (0, 2, 3, 5, 5)),
    (1, (0, 3, 3, 3, 6)), (-1, (0, 3, 3, 4, 5)), (-1, (1, 1, 1, 6, 6)), (2, (1, 1, 2, 5, 6)),
    (1, (1, 1, 3, 4, 6)), (-1, (1, 1, 4, 4, 5)), (-1, (1, 2, 2, 5, 5)), (-1, (1, 2, 3, 3, 6)),
    (1, (1, 2, 3, 4, 5)),
]


def _multi(*polys):
    out = polys[0]
    for p in polys[1:]:
        out = polymul(out, p)
    return out


@dataclass(frozen=True)
class Onset:
    """Critical speeds of a batch of positions (arrays of shape (N,))."""

    critical_speed: np.ndarray
    instability: np.ndarray
    frequency: np.ndarray


#: Use the compiled kernel (core/kernels.py) for 2 and 3 DOFs when numba is available.
#: ``False`` (or the environment variable ``WAKEFLUTTER_KERNEL=0``) forces the numpy
#: reference, :func:`critical_speed_reference`, which the tests compare the kernel with.
USE_KERNEL = True


def critical_speed(system: SystemMatrices, speed_max: float, omega_ref: float,
                   valid: np.ndarray | None = None) -> Onset:
    """Lowest V0 in (0, speed_max] at which the system loses stability, exactly.

    For 2 and 3 DOFs the fused compiled kernel of :mod:`wakeflutter.core.kernels` (the
    same algorithm, agreeing with the reference to rounding); otherwise, or with
    :data:`USE_KERNEL` off, the numpy reference :func:`critical_speed_reference`.

    Parameters
    ----------
    system : SystemMatrices
        Batch of N positions.
    speed_max : float
        [m s-1].
    omega_ref : float
        Reference circular frequency for scaling [rad s-1] (e.g. 2π f1).
    valid : ndarray of bool, optional
        Positions with defined matrices; the others get ``NO_DATA``.

    Returns
    -------
    Onset
        ``critical_speed`` [m s-1] (NaN when stable up to ``speed_max`` or no data; 0 when
        unstable from V0 → 0+), ``instability`` codes, onset ``frequency`` [Hz] (0 for
        divergence).
    """
    from . import kernels  # here: it imports numba (optional, slow) on first use

    n = np.shape(system.mass)[0]
    if USE_KERNEL and n in (2, 3) and kernels.enabled():
        speed, kind, frequency = kernels.critical_speed(system, speed_max, omega_ref, valid)
        return Onset(critical_speed=speed, instability=kind, frequency=frequency)
    return critical_speed_reference(system, speed_max, omega_ref, valid)


def critical_speed_reference(system: SystemMatrices, speed_max: float, omega_ref: float,
                             valid: np.ndarray | None = None) -> Onset:
    """The numpy reference of :func:`critical_speed` (vectorised over positions, any n ≤ 3).

    Characteristic polynomial in (μ, t), Hurwitz conditions with the rounding-scale noise
    drop, Bernstein first-root isolation, Newton refinement, onset frequency and the
    three-DOF flutter polish, each one numpy pass over the batch.
    """
    a = characteristic_polynomial(system, speed_max, omega_ref)
    n_pos = a.shape[-1]
    ok = np.isfinite(a).all(axis=(0, 1))
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool).reshape(n_pos)
    a = np.where(ok, a, 0.0)
    last, others = hurwitz_conditions(a)
    # Rounding scale of every coefficient: the same formulas with every term added in
    # absolute value. A coefficient below it is zero in exact arithmetic (an undamped mode
    # makes Δ(t) = O(t) or O(t²) exactly) and must neither be read as a sign at t = 0+
    # nor start a spurious root at t ≈ 1e-16.
    # Only rows with a near-zero t^0 coefficient can be affected (a damped structure keeps
    # every Hurwitz condition clearly positive at t = 0, and noise in a higher coefficient
    # only moves a genuine root by rounding), so the bounds are computed for those only.
    # "Near zero" is judged against the coefficient itself and against the sum of the
    # absolute values of the terms whose cancellation gave the t^0 coefficient of each
    # Hurwitz determinant (products of |a_k(0)|): a determinant whose coefficients are all
    # small (here ~1e-5) can carry a rounding residue at t^0 that is large against them.
    def small0(c, scale):
        return np.abs(c[0]) <= 1e-8 * np.maximum(np.max(np.abs(c), axis=0), scale)

    last_0, others_0 = hurwitz_conditions(np.abs(a[:, :1]), bound=True)
    suspect = small0(last, last_0[0])
    for c, c0 in zip(others, others_0, strict=True):
        suspect |= small0(c, c0[0])
    rows = np.flatnonzero(suspect & ok)
    a0 = others[0]
    if rows.size:
        sub = system.subset(rows)
        a_abs = characteristic_polynomial(sub, speed_max, omega_ref, bound=True)
        last_abs, others_abs = hurwitz_conditions(a_abs, bound=True)
        noise = 64 * np.finfo(float).eps
        last = last.copy()
        last[:, rows] = _drop_noise(last[:, rows], noise * last_abs)
        others = [c.copy() for c in others]
        for c, ca in zip(others, others_abs, strict=True):
            c[:, rows] = _drop_noise(c[:, rows], noise * ca)
        a0 = others[0]
    t_div = first_root_in_unit_interval(a0)
    t_flut = first_root_in_unit_interval(last)
    start_unstable = (sign_at_zero_plus(last) < 0) | (sign_at_zero_plus(a0) < 0)
    for cond in others:
        start_unstable |= sign_at_zero_plus(cond) < 0
    t_div = np.where(np.isnan(t_div), np.inf, t_div)
    t_flut = np.where(np.isnan(t_flut), np.inf, t_flut)
    t = np.minimum(t_div, t_flut)
    kind = np.where(t_div <= t_flut, DIVERGENCE, FLUTTER)
    kind = np.where(np.isfinite(t), kind, STABLE)
    t = np.where(np.isfinite(t), t, np.nan)
    # unstable from the start: V0 → 0+ (undamped structure with negative aerodynamic damping)
    kind = np.where(start_unstable, np.where(sign_at_zero_plus(a0) < 0, DIVERGENCE, FLUTTER), kind)
    t = np.where(start_unstable, 0.0, t)
    kind = np.where(ok, kind, NO_DATA)
    t = np.where(ok, t, np.nan)
    w_hat = onset_frequency(a, t, kind)
    # Polish only where the Hurwitz determinant is ill-conditioned: for three DOFs
    # (degree 15 in t). For n <= 2 it is degree <= 6 and its root is already accurate
    # to ~1e-14 (measured against an eigenvalue reference in tests/test_stability_engine.py).
    flutter = np.flatnonzero((kind == FLUTTER) & (t > 0)) if a.shape[0] > 5 else \
        np.zeros(0, dtype=int)
    if flutter.size:
        t[flutter], w_hat[flutter] = polish_flutter(a[..., flutter], t[flutter],
                                                    w_hat[flutter])
    frequency = w_hat * omega_ref / (2 * np.pi)
    return Onset(critical_speed=t * speed_max, instability=kind.astype(np.int8),
                 frequency=frequency)


def _drop_noise(c: np.ndarray, bound: np.ndarray) -> np.ndarray:
    return np.where(np.abs(c) <= bound, 0.0, c)


def onset_frequency(a: np.ndarray, t: np.ndarray, kind: np.ndarray) -> np.ndarray:
    """Scaled frequency ω̂ of the root pair ±iω̂ on the imaginary axis at onset.

    At μ = iω̂ the real and imaginary parts of the characteristic polynomial vanish; the
    odd part gives ω̂² in closed form (a0/a2 for n = 1, a1/a3 for n = 2, the root of
    a1 − a3 ω̂² + a5 ω̂⁴ that satisfies the even part for n = 3). 0 for divergence.
    """
    out = np.zeros(t.shape)
    flutter = kind == FLUTTER
    if not np.any(flutter):
        out[kind == NO_DATA] = np.nan
        out[kind == STABLE] = np.nan
        return out
    tt = t[flutter]
    ak = [polyval(a[k][:, flutter], tt) for k in range(a.shape[0])]
    deg = len(ak) - 1
    with np.errstate(divide="ignore", invalid="ignore"):
        if deg == 2:
            w2 = ak[0] / ak[2]
        elif deg == 4:
            w2 = ak[1] / ak[3]
        else:
            qa, qb, qc = ak[5], -ak[3], ak[1]
            disc = np.sqrt(np.maximum(qb * qb - 4 * qa * qc, 0.0))
            r1 = (-qb + disc) / (2 * qa)
            r2 = (-qb - disc) / (2 * qa)
            r_lin = qc / -qb  # a5 -> 0

            def even(x):
                return ak[0] - ak[2] * x + ak[4] * x * x - ak[6] * x**3

            cand = np.stack([r1, r2, np.where(np.abs(qa) < 1e-300, r_lin, np.nan)])
            cand = np.where(cand > 0, cand, np.nan)
            resid = np.abs(even(cand))
            resid = np.where(np.isfinite(resid), resid, np.inf)
            pick = np.argmin(resid, axis=0)
            w2 = np.take_along_axis(cand, pick[None, :], axis=0)[0]
    out[flutter] = np.sqrt(np.maximum(w2, 0.0))
    out[kind == NO_DATA] = np.nan
    out[kind == STABLE] = np.nan
    return out


def polish_flutter(a: np.ndarray, t: np.ndarray, w: np.ndarray, iterations: int = 3):
    """Refine a flutter onset by Newton's method on p(iω̂, t) = 0 in (ω̂, t).

    The Hurwitz determinant isolates the onset without missing any, but for three DOFs it
    is a degree-15 product of the a_k with cancellation, good to ~1e-7 near its root; the
    a_k themselves are accurate, and the purely imaginary root of p is as well conditioned
    as the eigenvalue; starting within ~1e-7, three quadratically convergent steps reach
    rounding. A step that would leave the neighbourhood (|Δt| > 1e-3) or does not
    converge leaves the value from the isolation.
    """
    t0, w0 = t.copy(), w.copy()
    nk = a.shape[0]
    for _ in range(iterations):
        p = np.zeros(t.shape, dtype=complex)
        dp_dt = np.zeros(t.shape, dtype=complex)
        dp_dw = np.zeros(t.shape, dtype=complex)
        iw = 1j * w
        power = np.ones(t.shape, dtype=complex)   # (iω)^k
        prev = np.zeros(t.shape, dtype=complex)   # (iω)^(k-1)
        for k in range(nk):
            val, der = polyval_deriv(a[k], t)
            p += val * power
            dp_dt += der * power
            if k:
                dp_dw += val * k * 1j * prev
            prev = power
            power = power * iw
        det = dp_dw.real * dp_dt.imag - dp_dt.real * dp_dw.imag
        with np.errstate(divide="ignore", invalid="ignore"):
            dw = -(p.real * dp_dt.imag - dp_dt.real * p.imag) / det
            dt = -(dp_dw.real * p.imag - dp_dw.imag * p.real) / det
        ok = np.isfinite(dw) & np.isfinite(dt)
        w = np.where(ok, w + dw, w)
        t = np.where(ok, t + dt, t)
    good = np.isfinite(t) & (np.abs(t - t0) <= 1e-3) & (t > 0) & (t <= 1.0) & (w > 0)
    return np.where(good, t, t0), np.where(good, w, w0)


def state_matrix(mass, damping, stiffness):
    """First-order state matrix [[0, I], [−M⁻¹K, −M⁻¹C]] (batched over leading axes)."""
    return _state(np.linalg.inv(mass), np.asarray(damping), np.asarray(stiffness))


def eigenvalues(system: SystemMatrices, speeds) -> np.ndarray:
    """Eigenvalues λ [s-1] of the state matrix at each speed, sorted per speed.

    Sorted by descending frequency (imaginary part) then descending growth rate, so that
    each complex mode appears as the conjugate pair (+ω first).
    """
    c, k = system.at_speed(speeds)
    lam = np.linalg.eigvals(state_matrix(system.mass, c, k))
    order = np.lexsort((-lam.real, -lam.imag), axis=-1)
    return np.take_along_axis(lam, order, axis=-1)


def mode_shape(system: SystemMatrices, speed: float, frequency_hz: float, dofs: str):
    """Complex mode shape at onset: null vector of −ω²M + iωC + K, largest entry 1.

    For divergence (ω = 0) the null vector of K(V0). Returns amplitudes normalised to
    the largest, and phases [deg] relative to it.
    """
    c, k = system.at_speed(speed)
    c, k = c.reshape(c.shape[-2:]), k.reshape(k.shape[-2:])
    w = 2 * np.pi * frequency_hz
    dyn = -w * w * system.mass + 1j * w * c + k
    _, _, vh = np.linalg.svd(dyn)
    vec = vh[-1].conj()
    big = np.argmax(np.abs(vec))
    vec = vec / vec[big]
    return {d: (float(abs(vec[i])), float(np.degrees(np.angle(vec[i]))))
            for i, d in enumerate(dofs)}


# --- any number of DOFs: eigenvalue scan and bisection -----------------------------------

SCAN_STEPS = 200        # speed_max / 200: instability windows narrower than this may be missed
SCAN_BISECTIONS = 44    # 2**-44 / 200 < 1e-15: the bracket shrinks to rounding
GROWTH_TOL = 1e-12      # max Re λ above this fraction of max |λ| is growth, not rounding
DIVERGENCE_TOL = 1e-6   # |Im λ| below this fraction of max |λ|: a real root (divergence)


@dataclass(frozen=True)
class ScanOnset(Onset):
    """An :class:`Onset` with the complex displacement amplitudes of the growing mode."""

    vector: np.ndarray = None


def growth_is_positive(mass_inverse, damping, stiffness):
    """Whether the state matrix has an eigenvalue with Re λ > GROWTH_TOL max |λ| (batched)."""
    lam = np.linalg.eigvals(_state(mass_inverse, damping, stiffness))
    scale = np.abs(lam).max(axis=-1)
    return lam.real.max(axis=-1) > GROWTH_TOL * scale


def _state(minv, c, k):
    n = minv.shape[-1]
    batch = np.broadcast_shapes(c.shape[:-2], k.shape[:-2])
    out = np.zeros(batch + (2 * n, 2 * n))
    out[..., :n, n:] = np.eye(n)
    out[..., n:, :n] = -(minv @ k)
    out[..., n:, n:] = -(minv @ c)
    return out


def scan_critical_speed(system: SystemMatrices, speed_max: float,
                        valid: np.ndarray | None = None, steps: int = SCAN_STEPS,
                        bisections: int = SCAN_BISECTIONS, start=0.0) -> ScanOnset:
    """Lowest V0 in (0, speed_max] with a growing eigenvalue, for any number of DOFs.

    The state-matrix eigenvalues are computed at ``steps`` equal speeds (vectorised over the
    batch); the first unstable speed is refined by bisection to rounding. The growing
    eigenvalue at the onset gives the kind (a real root: divergence) and the frequency,
    its eigenvector the mode shape. Unlike :func:`critical_speed` (exact, n ≤ 3), an
    unstable window narrower than speed_max / steps can be missed.

    Parameters
    ----------
    system : SystemMatrices
        Batch of N positions, any n.
    speed_max : float
        [m s-1].
    valid : ndarray of bool, optional
        Positions with defined matrices; the others get ``NO_DATA``.
    start : float or ndarray, shape (N,)
        Scan (start, start + speed_max] [m s-1] instead (the rest of an interval).

    Returns
    -------
    ScanOnset
        As :func:`critical_speed`, plus ``vector`` (N, n) complex displacement amplitudes
        of the growing mode at onset (largest entry 1; NaN where stable or no data).
    """
    minv, n_pos, ok, (c0, cv, k0, kv) = batch_matrices(system, valid)
    n = minv.shape[0]

    def unstable(rows, speed):
        sub = system.subset(rows)
        c, k = sub.at_speed(speed)
        return growth_is_positive(minv, c, k)

    start = np.broadcast_to(np.asarray(start, dtype=float), (n_pos,))
    lo = start.copy()
    hi = np.full(n_pos, np.nan)
    active = np.flatnonzero(ok)
    for v in speed_max * np.arange(1, steps + 1) / steps:
        if active.size == 0:
            break
        grow = unstable(active, start[active] + v)
        hi[active[grow]] = start[active[grow]] + v
        lo[active[~grow]] = start[active[~grow]] + v
        active = active[~grow]
    found = np.flatnonzero(np.isfinite(hi))
    a, b = lo[found], hi[found]
    for _ in range(bisections):
        if found.size == 0:
            break
        mid = 0.5 * (a + b)
        grow = unstable(found, mid)
        b = np.where(grow, mid, b)
        a = np.where(grow, a, mid)
    speed = np.full(n_pos, np.nan)
    kind = np.where(ok, STABLE, NO_DATA).astype(np.int8)
    freq = np.full(n_pos, np.nan)
    vector = np.full((n_pos, n), np.nan, dtype=complex)
    if found.size:
        b = _secant_polish(system.subset(found), minv, b)
        onset = np.where(b <= 1e-12 * speed_max, 0.0, b)
        lam_on, vec_on, scale = growing_mode(system.subset(found), b)
        real = np.abs(lam_on.imag) <= DIVERGENCE_TOL * scale
        speed[found] = onset
        kind[found] = np.where(real, DIVERGENCE, FLUTTER)
        freq[found] = np.where(real, 0.0, np.abs(lam_on.imag) / (2 * np.pi))
        vector[found] = vec_on
    return ScanOnset(critical_speed=speed, instability=kind, frequency=freq, vector=vector)


def growing_mode(system: SystemMatrices, speeds):
    """The least stable root at each position's speed, with its displacement shape.

    Of a conjugate pair, the root with +ω. Returns λ (N,) [s-1], the displacement part of
    its eigenvector (N, n), largest entry 1, and max |λ| (N,).
    """
    n = system.mass.shape[0]
    c, k = system.at_speed(speeds)
    lam, vec = np.linalg.eig(state_matrix(system.mass, c, k))
    scale = np.abs(lam).max(axis=-1)
    score = lam.real + (lam.imag > 0) * (1e-9 * scale[:, None])
    pick = np.argmax(score, axis=-1)
    lam_on = np.take_along_axis(lam, pick[:, None], axis=-1)[:, 0]
    vec_on = np.take_along_axis(vec, pick[:, None, None], axis=-1)[:, :n, 0]
    big = np.argmax(np.abs(vec_on), axis=-1)
    return lam_on, vec_on / np.take_along_axis(vec_on, big[:, None], axis=-1), scale


def _max_growth(system, minv, speed):
    c, k = system.at_speed(speed)
    return np.linalg.eigvals(_state(minv, c, k)).real.max(axis=-1)


def _secant_polish(system, minv, speed, steps: int = 2):
    """Move a bisected onset from where max Re λ = GROWTH_TOL max |λ| to where it is 0.

    Secant steps on g(V) = max Re λ(V), a smooth function at a simple crossing; a step
    that would move by more than 1e-6 V (a kink: two roots exchanging the lead) is not
    taken.
    """
    v = speed.copy()
    for _ in range(steps):
        h = 1e-7 * np.maximum(v, 1e-300)
        g1 = _max_growth(system, minv, v)
        g0 = _max_growth(system, minv, v - h)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = -g1 * h / (g1 - g0)
        good = np.isfinite(step) & (np.abs(step) <= 1e-6 * v)
        v = np.where(good, v + step, v)
    return v
