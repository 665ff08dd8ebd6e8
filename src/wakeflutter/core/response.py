"""Quasi-static buffeting: force spectra, aeroelastic frequency response and response spectra.

The turbulence w′ = (u′, v′) adds to the relative velocity as the body's velocity
subtracts from it (W = V0 φ + w′ − q̇), so the linearised fluctuating load is Eq. 7's
velocity term with w′ in place of −q̇:

    f(z, t) = −½ρb V0 B(z)[:, :2] w′(z, t)              [N m-1]

(B as in :class:`~wakeflutter.core.aero.LinearAero`). Its generalised forces
Q = ∫ Φᵀ f dz have the cross-spectral matrix

    S_Q(f) = (½ρb V0)² Σ_c S_c(f) G_c Coh_c(f) G_cᵀ,    G_c[:, p] = w_p Φ_pᵀ (−B_p[:, c]),

and the response a = H Q with H(ω) = (−ω²M + iω(C + C′) + K + K′)⁻¹ has
S_a = H S_Q Hᴴ, whose integral over f is the covariance of a (docs/theory.md §13).
"""

from __future__ import annotations

import numpy as np


def frequency_response(mass, damping, stiffness, frequency) -> np.ndarray:
    """H(ω) = (−ω²M + iωC + K)⁻¹ at f [Hz], shape (F, n, n) [m N-1 ...]."""
    w = 2 * np.pi * np.asarray(frequency, dtype=float)[:, None, None]
    dyn = -w * w * mass + 1j * w * damping + stiffness
    return np.linalg.inv(dyn)


def force_psd(gains, turbulence_psd, coherence, dynamic_pressure_speed: float):
    """Cross-spectral matrix of the generalised buffeting forces, shape (F, n, n).

    Parameters
    ----------
    gains : sequence of ndarray, shape (n, P)
        G_c of each turbulence component c (u, v).
    turbulence_psd : sequence of ndarray, shape (F,)
        S_c(f) [m2 s-2 Hz-1].
    coherence : sequence of ndarray, shape (F, P, P) or None
        Coh_c(f); None for one point (a section).
    dynamic_pressure_speed : float
        ½ρb V0 [kg m-2].
    """
    out = None
    for g, s, coh in zip(gains, turbulence_psd, coherence, strict=True):
        g = np.asarray(g)
        if coh is None:
            term = (g @ g.T)[None] * s[:, None, None]
        else:                       # G Coh Gᵀ as two matrix products (BLAS), per f
            term = (g @ coh @ g.T) * s[:, None, None]
        out = term if out is None else out + term
    return dynamic_pressure_speed**2 * out


def force_psd_local(gains, spectral_matrix, coherence, dynamic_pressure_speed: float):
    """Cross-spectral matrix of the generalised forces under turbulence whose spectra vary
    from strip to strip and whose u′ and v′ are correlated, shape (F, n, n).

    At strip p the 2 × 2 spectral matrix S_p = [[S_uu, S_uv], [S_vu, S_vv]] (entries
    E[w_i w_j*]) is written L_p L_pᴴ (Cholesky, L lower); strips are coupled through the
    root-coherence of each component of the factor,

        S_{w_p w_q} = L_p diag(Coh_u(p, q), Coh_v(p, q)) L_qᴴ,

    which is positive semi-definite, reproduces S_p at p = q, and with S_uv = 0 is the
    uncorrelated model of :func:`force_psd` with S_c √(S_c(p) S_c(q)). Then
    S_Q = (½ρb V0)² Σ_e A_e Coh_e A_eᴴ with A_e[:, p] = Σ_c G_c[:, p] L_p[c, e].

    Parameters
    ----------
    gains : sequence of 2 ndarray, shape (n, P)
        G_u, G_v.
    spectral_matrix : ndarray, shape (F, P, 2, 2)
        S_p(f) [m2 s-2 Hz-1], Hermitian, positive semi-definite.
    coherence : sequence of 2 (ndarray, shape (F, P, P) or None)
        Coh_u, Coh_v; None for one point.
    dynamic_pressure_speed : float
        ½ρb V0 [kg m-2].
    """
    s = np.asarray(spectral_matrix)
    l11 = np.sqrt(np.maximum(s[..., 0, 0].real, 0.0))                       # (F, P)
    with np.errstate(divide="ignore", invalid="ignore"):
        l21 = np.where(l11 > 0, s[..., 1, 0] / l11, 0.0)
    l22 = np.sqrt(np.maximum(s[..., 1, 1].real - np.abs(l21) ** 2, 0.0))
    g_u, g_v = (np.asarray(g) for g in gains)
    factors = [g_u[None] * l11[:, None, :] + g_v[None] * l21[:, None, :],  # (F, n, P)
               g_v[None] * l22[:, None, :]]
    out = None
    for a, coh in zip(factors, coherence, strict=True):
        a_h = np.swapaxes(a.conj(), -1, -2)                                  # (F, P, n)
        if coh is None:
            term = a @ a_h
        else:                       # Coh is real: two real products, not one complex
            term = ((a.real @ coh) + 1j * (a.imag @ coh)) @ a_h
        out = term if out is None else out + term
    return dynamic_pressure_speed**2 * out


def exponential_coherence_product(x, z, rate):
    """x Coh for the root-coherence Coh[p, q] = exp(−r |z_p − z_q|), without forming Coh.

    Y[..., q] = Σ_p x[..., p] exp(−r |z_p − z_q|). Along the sorted strips the kernel
    factors over the gaps, exp(−r (z_q − z_p)) = Π_{p<k≤q} exp(−r d_k), so Y is a forward
    and a backward recursion, Y = x + F + B with F_q = e_q (F_{q−1} + x_{q−1}) and
    B_q = e_{q+1} (B_{q+1} + x_{q+1}): P − 1 exponentials per node instead of P², and
    2P multiply-adds per row instead of P² (Davenport's coherence is this kernel with
    r = c f / V0).

    Parameters
    ----------
    x : ndarray, shape (N, ..., P)
        Strips last; real or complex.
    z : ndarray, shape (P,)
        Strip positions [m].
    rate : ndarray, shape (N,)
        r [m-1] of each of the N nodes.

    Returns
    -------
    ndarray, shape (N, ..., P)
    """
    x = np.asarray(x)
    z = np.asarray(z, dtype=float)
    order = np.argsort(z, kind="stable")
    complex_x = np.iscomplexobj(x)
    # strips first, nodes last (the decay broadcasts along the contiguous axis); the
    # kernel is real, so a complex x is carried as its real and imaginary parts
    parts = np.stack([x.real, x.imag]) if complex_x else x[None]
    if np.any(np.diff(order) != 1):
        parts = parts[..., order]
    xs = np.moveaxis(parts, (-1, 1), (0, -1))                            # (P, 2, ..., N)
    xs = np.ascontiguousarray(xs).reshape(z.size, -1, x.shape[0])
    gaps = np.diff(z[order])                                            # (P − 1,)
    decay = np.exp(-gaps[:, None] * np.asarray(rate, dtype=float)[None, :])    # (P − 1, N)
    y = xs.copy()
    carry = np.zeros_like(xs[0])
    for q in range(1, z.size):              # a loop over the strips, vectorised over nodes
        np.add(carry, xs[q - 1], out=carry)
        np.multiply(carry, decay[q - 1], out=carry)
        y[q] += carry
    carry[...] = 0.0
    for q in range(z.size - 2, -1, -1):
        np.add(carry, xs[q + 1], out=carry)
        np.multiply(carry, decay[q], out=carry)
        y[q] += carry
    y = np.moveaxis(y.reshape((z.size,) + parts.shape[:1] + x.shape[1:-1] + x.shape[:1]),
                    (0, -1), (-1, 1))                                  # (2, N, ..., P)
    y = y[0] + 1j * y[1] if complex_x else y[0]
    if np.all(np.diff(order) == 1):
        return y
    out = np.empty_like(y)
    out[..., order] = y
    return out


def output_transfer(mass, damping, stiffness, frequency, outputs) -> np.ndarray:
    """R H(ω) at N nodes, each with its own C and K, shape (N, k, n): the k outputs
    R (k, n) of the displacement per generalised force, H = (−ω²M + iωC + K)⁻¹, by one
    solve with the k outputs as right-hand sides (Hᵀ Rᵀ), not an inverse.

    Parameters
    ----------
    mass : ndarray, shape (n, n)
    damping, stiffness : ndarray, shape (N, n, n)
    frequency : ndarray, shape (N,)
        f [Hz].
    outputs : ndarray, shape (k, n)
        R, real.
    """
    w = 2 * np.pi * np.asarray(frequency, dtype=float)[:, None, None]
    dyn_t = np.swapaxes(-w * w * mass + 1j * w * damping + stiffness, -1, -2)
    r_t = np.broadcast_to(np.asarray(outputs, dtype=float).T, dyn_t.shape[:-1]
                          + (np.shape(outputs)[0],))
    return np.swapaxes(np.linalg.solve(dyn_t, r_t), -1, -2)


def output_psd_nodes(factors, scales, z, rates, dynamic_pressure_speed):
    """Cross-spectral matrix of k outputs at N nodes, shape (N, k, k):
    R S_a Rᴴ = (½ρb V0)² Σ_e s_e Z_e Coh_e Z_eᴴ with Z_e = R H A_e.

    The batched form, projected on the outputs, of :func:`response_psd` of
    :func:`force_psd` (A_e = G_e, s_e = S_e(f)) and of :func:`force_psd_local` (A_e the
    strips' Cholesky factors times the gains, s_e = 1): the Davenport root-coherence
    exp(−r_e |Δz|) acts on the strips' axis, so it is applied to Z_e (k rows, not n) by
    :func:`exponential_coherence_product`.

    Parameters
    ----------
    factors : sequence of ndarray, shape (N, k, P)
        Z_e per turbulence column e.
    scales : sequence of (ndarray, shape (N,), or None)
        s_e [m2 s-2 Hz-1]; None: 1.
    z : ndarray, shape (P,), or None
        Strip positions [m]; None for one point (a section: Coh = 1).
    rates : sequence of ndarray, shape (N,)
        r_e = c_e f / V0 [m-1] (unused for a section).
    dynamic_pressure_speed : ndarray, shape (N,)
        ½ρb V0 [kg m-2].
    """
    out = None
    for zf, s, r in zip(factors, scales, rates, strict=True):
        y = zf if z is None else exponential_coherence_product(zf, z, r)
        term = y @ np.swapaxes(zf.conj(), -1, -2)
        if s is not None:
            term = term * np.asarray(s)[:, None, None]
        out = term if out is None else out + term
    qv = np.asarray(dynamic_pressure_speed, dtype=float)[:, None, None]
    return qv * qv * out


def response_psd(transfer, forces):
    """S_a = H S_Q Hᴴ, shape (F, n, n) [m2 Hz-1]."""
    return transfer @ forces @ np.swapaxes(transfer.conj(), -1, -2)


def resonance_quadrature(eigenvalues, frequency_max: float, frequency_low: float,
                         points: int = 2001, base_share: float = 0.5):
    """Nodes f [Hz] and weights [Hz] for ∫₀^fmax S(f) df with sharp resonance peaks.

    A smooth monotone change of variable u(f) ∈ [0, 1],

        u'(f) ∝ s / ((f_lo + f) ln(1 + fmax/f_lo)) + (1 − s)/R Σ_r (σ_r/π) / ((f − f_r)² + σ_r²),

    spreads ``base_share`` s of the nodes logarithmically and gives each of the R
    eigenvalues λ_r = −2π σ_r ± 2πi f_r (Im ≥ 0; real roots give f_r = 0) an equal share,
    distributed like its Lorentzian peak. In u the integrand S / u' is smooth however
    sharp the peaks are (a Lorentzian becomes a constant), so Simpson's rule on a uniform
    u grid converges at its O(h⁴) rate near the critical speed too. u(f) is inverted by
    safeguarded Newton steps from a table bracket (:func:`_invert`).

    Returns
    -------
    nodes, weights : ndarray, shape (points,)
        ``points`` is made odd (Simpson).
    """
    u_of, du_df = _resonance_map(eigenvalues, frequency_max, frequency_low, base_share)
    points = points + (1 - points % 2)
    u = np.linspace(0.0, 1.0, points)
    f = _invert(u_of, u, frequency_max, du_df)
    f[0], f[-1] = 0.0, frequency_max
    h = 1.0 / (points - 1)
    simpson = np.ones(points)
    simpson[1:-1:2] = 4.0
    simpson[2:-1:2] = 2.0
    return f, simpson * h / 3.0 / du_df(f)


def breakpoint_quadrature(eigenvalues, frequency_max: float, frequency_low: float,
                          breakpoints, points: int = 2001, base_share: float = 0.5):
    """Nodes and weights for ∫₀^fmax S(f) df when S also has kinks or jumps.

    The input spectrum (a table or a field's statistics, linearly interpolated) is smooth
    only between its own frequencies: a band narrower than the node spacing falls between
    nodes. Here the resonance-flattening variable u(f) of :func:`resonance_quadrature` is
    cut into (points − 1)/2 equal intervals *and* at u(b) of every breakpoint b, and each
    piece gets 3-point Gauss–Legendre (exact to degree 5 in u): the integrand is smooth on
    every piece, so a narrow band is integrated as accurately as a broad one.

    Parameters
    ----------
    breakpoints : array_like
        Frequencies [Hz] where S has a kink or a jump; those outside (0, fmax) are ignored.

    Returns
    -------
    nodes, weights : ndarray
        3 × (number of pieces) nodes [Hz] and weights [Hz].
    """
    u_of, du_df = _resonance_map(eigenvalues, frequency_max, frequency_low, base_share)
    b = np.asarray(breakpoints, dtype=float).ravel()
    b = b[(b > 0) & (b < frequency_max)]
    intervals = max((points - 1) // 2, 1)
    edges = np.unique(np.concatenate([np.linspace(0.0, 1.0, intervals + 1), u_of(b)]))
    edges = edges[np.concatenate([[True], np.diff(edges) > 1e-14])]
    edges[-1] = 1.0
    xi, wi = np.polynomial.legendre.leggauss(3)
    mid = 0.5 * (edges[1:] + edges[:-1])
    half = 0.5 * np.diff(edges)
    u = (mid[:, None] + half[:, None] * xi).ravel()
    w_u = (half[:, None] * wi).ravel()
    f = _invert(u_of, u, frequency_max, du_df)
    return f, w_u / du_df(f)


def _resonance_map(eigenvalues, frequency_max, frequency_low, base_share):
    """u(f) and u'(f) of :func:`resonance_quadrature`."""
    lam = np.asarray(eigenvalues)
    lam = lam[(lam.imag >= 0) & (lam.real < 0)]
    f_r = lam.imag / (2 * np.pi)
    sig = -lam.real / (2 * np.pi)
    keep = f_r <= frequency_max + 50 * sig
    f_r, sig = f_r[keep], sig[keep]
    n_res = f_r.size
    s = base_share if n_res else 1.0
    log_norm = np.log1p(frequency_max / frequency_low)

    def atan_part(f):
        return (np.arctan((f[..., None] - f_r) / sig) - np.arctan(-f_r / sig)) / np.pi

    end_res = atan_part(np.array([frequency_max]))[0] if n_res else np.zeros(0)

    def u_of(f):
        out = s * np.log1p(f / frequency_low) / log_norm
        if n_res:
            out = out + (1 - s) / n_res * np.sum(atan_part(f) / end_res, axis=-1)
        return out

    def du_df(f):
        out = s / ((frequency_low + f) * log_norm)
        if n_res:
            lor = (sig / np.pi) / ((f[..., None] - f_r) ** 2 + sig**2) / end_res
            out = out + (1 - s) / n_res * np.sum(lor, axis=-1)
        return out

    def table():
        """Frequencies [Hz] on which u is sampled evenly in each of its parts (log
        spaced, and f_r + σ_r tan θ at even θ around each peak): brackets for _invert."""
        parts = [np.concatenate([[0.0], frequency_low * np.expm1(
            np.linspace(0.0, log_norm, 129)[1:])])]
        if n_res:
            theta = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 131)[1:-1]
            parts.append((f_r[:, None] + sig[:, None] * np.tan(theta)).ravel())
        t = np.concatenate(parts)
        return np.unique(np.clip(t, 0.0, frequency_max))

    u_of.table = table
    return u_of, du_df


def _invert(u_of, u, frequency_max, du_df):
    """f with u_of(f) = u on [0, fmax]: safeguarded Newton's method, vectorised.

    u is increasing. Its values on ``u_of.table()`` (a few hundred frequencies where each
    part of u is evenly sampled) bracket every root in one cell [lo, hi] and give a first
    guess by linear interpolation; then Newton steps with the derivative du_df, a step
    that leaves the bracket replaced by a bisection, until every step is below 1e-13 f
    (3–5 steps; the 64-step bisection this replaces gave the same f to rounding).
    """
    grid = u_of.table()
    grid = grid[grid <= frequency_max]
    if grid[-1] < frequency_max:
        grid = np.append(grid, float(frequency_max))
    ug = u_of(grid)
    ug = np.maximum.accumulate(ug)          # monotone to rounding
    j = np.clip(np.searchsorted(ug, u, side="right") - 1, 0, grid.size - 2)
    lo, hi = grid[j].copy(), grid[j + 1].copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.clip((u - ug[j]) / (ug[j + 1] - ug[j]), 0.0, 1.0)
    f = np.where(np.isfinite(t), lo + t * (hi - lo), 0.5 * (lo + hi))
    f[u <= 0] = 0.0                   # u(0) = 0 exactly
    active = np.flatnonzero(u > 0)
    for _ in range(200):              # each pass is a Newton step or halves the bracket
        fa, ua = f[active], u[active]
        g = u_of(fa) - ua
        below = g < 0
        lo[active] = np.where(below, fa, lo[active])
        hi[active] = np.where(below, hi[active], fa)
        with np.errstate(divide="ignore", invalid="ignore"):
            new = fa - g / du_df(fa)
        la, ha = lo[active], hi[active]
        outside = ~((new >= la) & (new <= ha))
        new = np.where(outside, 0.5 * (la + ha), new)
        f[active] = new
        # quadratic convergence: after a step of 1e-13 f the error is at rounding (a
        # stricter test would chase the rounding noise of u_of)
        done = (np.abs(new - fa) <= 1e-13 * np.abs(fa)) | (ha - la <= 4 * np.spacing(ha))
        active = active[~done]
        if active.size == 0:
            break
    return f
