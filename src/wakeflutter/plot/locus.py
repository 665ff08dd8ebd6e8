"""Root-locus plot of one position: growth rate and frequency against V0."""

from __future__ import annotations

import numpy as np

from ..io.atomic import atomic_path


def plot_root_locus(locus, path, critical_speed=None) -> None:
    """Write a two-panel PNG: growth rate [s-1] and frequency [Hz] against V0 [m s-1]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = locus["speed"].values
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(6.5, 6), constrained_layout=True)
    for i in range(locus.sizes["eigenvalue"]):
        f = locus["frequency"].values[:, i]
        keep = f >= 0
        ax1.plot(v[keep], locus["growth_rate"].values[keep, i], ".", ms=2)
        ax2.plot(v[keep], f[keep], ".", ms=2)
    ax1.axhline(0.0, color="k", lw=0.8)
    if critical_speed is not None and np.isfinite(critical_speed):
        for ax in (ax1, ax2):
            ax.axvline(critical_speed, color="r", ls="--", lw=1)
        ax1.annotate(f"V_cr = {critical_speed:.4g} m/s", (critical_speed, 0),
                     textcoords="offset points", xytext=(5, 10), color="r")
    ax1.set_ylabel("growth rate Re(λ) [1/s]")
    ax2.set_ylabel("frequency Im(λ)/2π [Hz]")
    ax2.set_xlabel("free-stream speed V0 [m/s]")
    ax1.set_title(f"Root locus at x = {locus.attrs['x']:g} D, y = {locus.attrs['y']:g} D")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format="png")
    plt.close(fig)
