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
        if coh is None:
            term = np.einsum("ip,jp->ij", g, g)[None] * s[:, None, None]
        else:
            term = np.einsum("ip,fpq,jq->fij", g, coh, g) * s[:, None, None]
        out = term if out is None else out + term
    return dynamic_pressure_speed**2 * out


def response_psd(transfer, forces):
    """S_a = H S_Q Hᴴ, shape (F, n, n) [m2 Hz-1]."""
    return np.einsum("fik,fkl,fjl->fij", transfer, forces, transfer.conj())


def resonance_frequencies(eigenvalues, points: int = 64, span: float = 200.0):
    """Frequencies [Hz] that resolve every lightly damped resonance peak.

    For λ = −σ + iω (σ > 0) the peak of |H|² is a Lorentzian of half-width σ about ω; the
    points ω + σ tan θ, θ uniform in (−θm, θm) with tan θm = ``span``, are equally spaced
    in the Lorentzian's cumulative integral, so the trapezoidal rule resolves the peak
    however sharp it is.
    """
    lam = np.asarray(eigenvalues)
    lam = lam[lam.imag > 0]
    theta_max = np.arctan(span)
    theta = np.linspace(-theta_max, theta_max, points)
    f = (lam.imag[:, None] + np.abs(lam.real)[:, None] * np.tan(theta)[None, :]) / (2 * np.pi)
    return f[f > 0].ravel()


def integrate_psd(frequency, psd):
    """∫ S df by the trapezoidal rule over the first axis of ``psd`` (sorted f)."""
    from scipy.integrate import trapezoid

    return trapezoid(psd, frequency, axis=0)
