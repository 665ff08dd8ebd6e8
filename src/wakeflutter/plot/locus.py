"""Root-locus plot of one position: growth rate and frequency against V0."""

from __future__ import annotations

import numpy as np

from .files import save_figure


def track_branches(eigenvalues: np.ndarray) -> np.ndarray:
    """Reorder eigenvalues (speed, k) [1/s] so that each column follows one branch.

    At each speed the eigenvalues are assigned to the previous speed's by the least total
    distance |λ_i(V_j-1) − λ_k(V_j)| (the linear assignment problem); non-finite values
    are kept in place of their column. Returns an array of the same shape.
    """
    from scipy.optimize import linear_sum_assignment

    lam = np.asarray(eigenvalues, dtype=complex)
    out = lam.copy()
    for j in range(1, lam.shape[0]):
        prev, cur = out[j - 1], lam[j]
        cost = np.abs(prev[:, None] - cur[None, :])
        cost = np.where(np.isfinite(cost), cost, 1e300)
        rows, cols = linear_sum_assignment(cost)
        out[j, rows] = cur[cols]
    return out


def plot_root_locus(locus, path, critical_speed=None) -> None:
    """Write a two-panel PNG: growth rate [s-1] and frequency [Hz] against V0 [m s-1].

    Branches are followed by continuity (:func:`track_branches`), so a branch keeps its
    colour where two cross; only the upper half plane (frequency ≥ 0) is drawn.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = locus["speed"].values
    lam = track_branches(locus["growth_rate"].values
                         + 2j * np.pi * locus["frequency"].values)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6.5, 6), constrained_layout=True)
    colour = 0
    for i in range(lam.shape[1]):
        f = lam[:, i].imag / (2 * np.pi)
        keep = f >= -1e-12 * max(1.0, np.nanmax(np.abs(f)))
        if not keep.any():
            continue      # the lower-half-plane mirror of a branch drawn already
        g = np.where(keep, lam[:, i].real, np.nan)
        style = {"color": f"C{colour % 10}", "lw": 1.2, "marker": ".", "ms": 2,
                 "label": f"branch {colour + 1}"}
        ax1.plot(v, g, **style)
        ax2.plot(v, np.where(keep, f, np.nan), **style)
        colour += 1
    ax1.axhline(0.0, color="k", lw=0.8)
    if critical_speed is not None and np.isfinite(critical_speed):
        for ax in (ax1, ax2):
            ax.axvline(critical_speed, color="r", ls="--", lw=1)
        ax1.annotate(f"V_cr = {critical_speed:.4g} m/s", (critical_speed, 0),
                     textcoords="offset points", xytext=(5, 10), color="r")
    ax1.set_ylabel("growth rate Re(λ) [1/s]")
    ax2.set_ylabel("frequency Im(λ)/2π [Hz]")
    ax2.set_xlabel("free-stream speed V0 [m/s]")
    if colour <= 10:
        ax2.legend(fontsize=7, ncols=2)
    ax1.set_title(f"Root locus at x = {locus.attrs['x']:g} D, y = {locus.attrs['y']:g} D")
    save_figure(fig, path)
