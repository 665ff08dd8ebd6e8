"""Turbulence of the oncoming wind: spectra, spanwise coherence and synthetic histories.

u′ is the fluctuation along x (the mean wind), v′ the one along y (across the stream, in
the plane of motion). Spectra are one-sided, in frequency f [Hz]: σ² = ∫₀^∞ S(f) df.
Length scales are integral scales L; n = f L / V is the reduced frequency.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import gamma

# von Kármán's constant written exactly, so that each spectrum integrates to σ²:
# ∫₀^∞ 4 dn / (1 + a n²)^(5/6) = 1  ⇔  √a = 2 √π Γ(1/3) / Γ(5/6)   (a = 70.78…)
VON_KARMAN_A = (2 * math.sqrt(math.pi) * gamma(1 / 3) / gamma(5 / 6)) ** 2
SPECTRA = ("von-karman", "kaimal", "table", "field")


def von_karman_psd(frequency, sigma, length_scale, speed, component: str = "u"):
    """von Kármán spectrum S(f) [m2 s-2 Hz-1].

    Along-wind: f S / σ² = 4n / (1 + a n²)^(5/6); across-wind (v or w):
    f S / σ² = 4n (1 + (8/3) 4a n²) / (1 + 4a n²)^(11/6), with a = VON_KARMAN_A (70.8 in
    ESDU's rounding) and n = f L / V.
    """
    f = np.asarray(frequency, dtype=float)
    n = f * length_scale / speed
    scale = sigma * sigma * length_scale / speed
    a = VON_KARMAN_A
    if component == "u":
        return scale * 4.0 / (1 + a * n * n) ** (5 / 6)
    b = 4 * a
    return scale * 4.0 * (1 + (8 / 3) * b * n * n) / (1 + b * n * n) ** (11 / 6)


def kaimal_psd(frequency, sigma, length_scale, speed, component: str = "u"):
    """Kaimal spectrum in IEC 61400-1 form, S(f) = 4σ² L / V / (1 + 6 f L / V)^(5/3).

    The same form for both components, each with its own σ and L; it integrates to σ².
    """
    f = np.asarray(frequency, dtype=float)
    lv = length_scale / speed
    return 4.0 * sigma * sigma * lv / (1 + 6 * f * lv) ** (5 / 3)


PSD_MODELS = {"von-karman": von_karman_psd, "kaimal": kaimal_psd}


def table_psd(frequency, table_frequency, table_psd_values, table_speed, speed):
    """A measured spectrum taken at ``table_speed``, carried to ``speed`` [m s-1].

    At fixed intensity and length scale, S(f; V) = σ² (L/V) F(f L / V) with σ ∝ V, so
    S(f; V) = (V / V_t) S_t(f V_t / V). Linear interpolation; 0 outside the table.
    """
    f = np.asarray(frequency, dtype=float)
    ratio = speed / table_speed
    return ratio * np.interp(f / ratio, table_frequency, table_psd_values, left=np.nan,
                             right=0.0)


def reduced_psd(frequency, speed, diameter, reduced_frequency, values):
    """Dimensionless spectra of a wake carried to V0 and D: S(f) = V0 D s(f D / V0).

    ``values`` s(n) [1] on the increasing reduced frequencies n = f D / V0 (first axis);
    the spectrum of w′ = V0 × (the stored w′/V0) in [m2 s-2 Hz-1], since ∫ S df =
    V0² ∫ s dn. Linear interpolation in n; below the first n the first value, above the
    last 0 (as a table).

    Parameters
    ----------
    frequency : ndarray, shape (F,)
        f [Hz].
    speed : float or ndarray, shape (F,)
        V0 [m s-1] (one per frequency: nodes of several speeds at once).
    diameter : float
        D [m].
    reduced_frequency : ndarray, shape (K,)
    values : ndarray, shape (K, ...)
        Real or complex.

    Returns
    -------
    ndarray, shape (F, ...)
    """
    n = np.asarray(frequency, dtype=float) * diameter / speed
    nk = np.asarray(reduced_frequency, dtype=float)
    vals = np.asarray(values)
    i = np.clip(np.searchsorted(nk, n, side="right") - 1, 0, nk.size - 2)
    t = np.clip((n - nk[i]) / (nk[i + 1] - nk[i]), 0.0, None)
    t = t.reshape(t.shape + (1,) * (vals.ndim - 1))
    out = (1 - t) * vals[i] + t * vals[i + 1]
    out = np.where((n > nk[-1]).reshape(t.shape), 0.0, out)
    scale = np.asarray(speed, dtype=float) * diameter
    return scale.reshape(scale.shape + (1,) * (vals.ndim - 1)) * out


def davenport_coherence(frequency, separation, speed, decay: float):
    """Root-coherence exp(−c f Δz / V) [-] of a component at points Δz [m] apart, shape
    frequency.shape + separation.shape."""
    f = np.asarray(frequency, dtype=float)
    sep = np.abs(np.asarray(separation, dtype=float))
    # exp of each distinct separation once (strips at Gauss points repeat each |Δz|
    # about four times), the same arithmetic element by element, then gathered
    distinct, where = np.unique(sep, return_inverse=True)
    arg = -decay * f[..., None] * distinct
    arg /= speed
    np.exp(arg, out=arg)
    return np.take(arg, where.reshape(sep.shape), axis=-1)


def synthesize(psd_values, frequency_step: float, times_count: int, time_step: float,
               rng: np.random.Generator, coherence=None, members: int = 1) -> np.ndarray:
    """Gaussian histories with a given one-sided spectrum (Shinozuka–Deodatis).

    x_p(t) = Σ_k Σ_q H_pq(f_k) √(2 S(f_k) Δf) cos(2π f_k t + θ_qk), θ uniform on [0, 2π),
    with H the Cholesky factor of the coherence matrix (identity for one point), evaluated
    by FFT on the time grid t = 0, Δt, …  The frequencies are f_k = k Δf, k = 1 … K,
    with Δf = 1 / (times_count Δt): each history is periodic with period
    times_count Δt and its variance over one period is exactly Σ S(f_k) Δf.

    Parameters
    ----------
    psd_values : ndarray, shape (K,)
        S(f_k) [units² Hz-1] at f_k = k Δf; K must be below times_count / 2.
    frequency_step : float
        Δf [Hz]; must equal 1 / (times_count time_step).
    times_count : int
    time_step : float
        [s].
    rng : numpy.random.Generator
    coherence : ndarray, shape (K, P, P), optional
        Coherence matrices of P points.
    members : int
        Independent realisations.

    Returns
    -------
    ndarray, shape (members, P, times_count)
    """
    s = np.asarray(psd_values, dtype=float)
    k_count = s.size
    if not math.isclose(frequency_step * times_count * time_step, 1.0, rel_tol=1e-9):
        raise ValueError("frequency_step must be 1 / (times_count * time_step)")
    if k_count >= times_count // 2:
        raise ValueError("too many frequencies for the time grid (Nyquist)")
    p = 1 if coherence is None else coherence.shape[-1]
    amp = np.sqrt(2 * s * frequency_step)                              # (K,)
    phase = rng.uniform(0.0, 2 * math.pi, size=(members, p, k_count))
    z = np.exp(1j * phase) * amp                                        # (R, P, K)
    if coherence is not None:
        chol = np.linalg.cholesky(coherence + 1e-12 * np.eye(p))        # (K, P, P)
        z = np.einsum("kpq,rqk->rpk", chol, z)
    spec = np.zeros((members, p, times_count // 2 + 1), dtype=complex)
    spec[..., 1:k_count + 1] = z
    # irfft of c_k gives (1/N) Σ c_k e^{2πikn/N} + conj: times N/2 for Σ |c| cos(...)
    return np.fft.irfft(spec, n=times_count, axis=-1) * (times_count / 2)


def reduced_cell_variance(edges, speed, diameter, reduced_frequency, values):
    """Integrals of a wake's spectra S(f) = V0 D s(f D / V0) over frequency cells.

    s is linear between its reduced frequencies n_j, equal to its first value below the
    first and 0 above the last (as :func:`reduced_psd`), so its integral is piecewise
    quadratic and is taken exactly: ∫_{f_a}^{f_b} S df = V0² ∫_{n_a}^{n_b} s dn. A band of
    the spectrum narrower than a cell is kept whole (a sample S(f_k) Δf would miss it).

    Parameters
    ----------
    edges : ndarray, shape (K + 1,)
        Increasing cell edges f [Hz], ≥ 0.
    speed, diameter : float
        V0 [m s-1], D [m].
    reduced_frequency : ndarray, shape (J,)
    values : ndarray, shape (J, ...)
        s(n) [1], real or complex.

    Returns
    -------
    ndarray, shape (K, ...)
        [m2 s-2] (the variance, or covariance, of each cell).
    """
    nk = np.asarray(reduced_frequency, dtype=float)
    vals = np.asarray(values)
    h = np.diff(nk).reshape((-1,) + (1,) * (vals.ndim - 1))
    # cumulative integral at the nodes, from n = 0 (the first value held below n_0)
    seg = 0.5 * h * (vals[1:] + vals[:-1])
    cum = np.concatenate([nk[0] * vals[:1], nk[0] * vals[:1] + np.cumsum(seg, axis=0)])

    def integral(n):
        n = np.asarray(n, dtype=float)
        i = np.clip(np.searchsorted(nk, n, side="right") - 1, 0, nk.size - 2)
        t = np.clip((n - nk[i]) / (nk[i + 1] - nk[i]), 0.0, 1.0)
        shape = t.shape + (1,) * (vals.ndim - 1)
        t = t.reshape(shape)
        hh = (nk[i + 1] - nk[i]).reshape(shape)
        inside = cum[i] + hh * (vals[i] * t + 0.5 * (vals[i + 1] - vals[i]) * t * t)
        below = (n < nk[0]).reshape(shape)
        return np.where(below, n.reshape(shape) * vals[:1], inside)

    n_edges = np.asarray(edges, dtype=float) * diameter / speed
    c = integral(n_edges)
    return speed * speed * (c[1:] - c[:-1])


def synthesize_correlated(cell_covariance, frequency_step: float, times_count: int,
                          time_step: float, rng: np.random.Generator, coherence=(None, None),
                          members: int = 1) -> np.ndarray:
    """Gaussian histories of u′, v′ at P points with given 2 × 2 cross-spectra per point
    and a root-coherence between points (the model of docs/theory.md (13.5)).

    Spectral representation (Shinozuka–Deodatis): at each line f_k = k Δf the covariance
    V_p(k) of point p (the spectral matrix integrated over the line's cell, entries
    E[w_i w_j*]) is factored V_p = L_p L_pᴴ (Cholesky, lower), and

        w_p(t) = Re Σ_k √2 L_p(k) ξ_p(k) e^{2πi f_k t},   ξ_e(k) = C_e(k) e^{iθ_e(k)},

    with θ_e (one per point and column e = u, v of the factor) independent uniform phases
    and C_e the Cholesky factor of the column's coherence matrix over the points (1 for
    one point). Then E[w_p w_qᴴ] per line is L_p diag(Coh_u, Coh_v) L_qᴴ, i.e. V_p at
    p = q. Evaluated by FFT on the time grid t = 0, Δt, …; Δf = 1 / (times_count Δt),
    so each history is periodic.

    Parameters
    ----------
    cell_covariance : ndarray, shape (K, P, 2, 2)
        V_p(k) [units²] for k = 1 … K (Hermitian, positive semi-definite).
    frequency_step : float
        Δf [Hz]; must equal 1 / (times_count time_step).
    times_count : int
    time_step : float
        [s].
    rng : numpy.random.Generator
    coherence : pair of (ndarray, shape (K, P, P), or None)
        Root-coherence of the u and v columns; None: independent points (P = 1: unused).
    members : int
        Independent realisations.

    Returns
    -------
    ndarray, shape (members, 2, P, times_count)
        u′ and v′.
    """
    v = np.asarray(cell_covariance)
    k_count, p = v.shape[0], v.shape[1]
    if not math.isclose(frequency_step * times_count * time_step, 1.0, rel_tol=1e-9):
        raise ValueError("frequency_step must be 1 / (times_count * time_step)")
    if k_count >= times_count // 2:
        raise ValueError("too many frequencies for the time grid (Nyquist)")
    l11 = np.sqrt(np.maximum(v[..., 0, 0].real, 0.0))                      # (K, P)
    with np.errstate(divide="ignore", invalid="ignore"):
        l21 = np.where(l11 > 0, v[..., 1, 0] / l11, 0.0)
    l22 = np.sqrt(np.maximum(v[..., 1, 1].real - np.abs(l21) ** 2, 0.0))
    phases = rng.uniform(0.0, 2 * math.pi, size=(members, 2, p, k_count))
    xi = np.exp(1j * phases)                                               # (R, 2, P, K)
    cols = []
    for e in range(2):
        coh = coherence[e]
        z = xi[:, e]
        if coh is not None and p > 1:
            chol = np.linalg.cholesky(coh + 1e-12 * np.eye(p))             # (K, P, P)
            z = np.einsum("kpq,rqk->rpk", chol, z)
        cols.append(z)
    amp_u = math.sqrt(2.0) * l11.T * cols[0]                               # (R, P, K)
    amp_v = math.sqrt(2.0) * (l21.T * cols[0] + l22.T * cols[1])
    spec = np.zeros((members, 2, p, times_count // 2 + 1), dtype=complex)
    spec[:, 0, :, 1:k_count + 1] = amp_u
    spec[:, 1, :, 1:k_count + 1] = amp_v
    return np.fft.irfft(spec, n=times_count, axis=-1) * (times_count / 2)
