"""Buffeting-response figures: RMS against speed, response spectra, RMS along a span."""

from __future__ import annotations

import numpy as np

from .files import save_figure
from .maps import NODATA_GREY, draw_bodies, pyplot, save_png


def plot_response(ds, path, title=None) -> None:
    """RMS displacement over D against V0 (with the critical speed), the response spectra
    at a few speeds, and for a span the RMS along it."""
    plt = pyplot()
    span = "displacement_rms_along_span" in ds
    ncols = 3 if span else 2
    fig, axes = plt.subplots(1, ncols, figsize=(5.0 * ncols, 4.4), constrained_layout=True)
    d = float(ds.attrs["conductor_diameter"])
    v = ds["speed"].values
    vc = float(ds.attrs.get("critical_speed", np.nan))
    ax = axes[0]
    for comp in ds["component"].values:
        if comp == "theta":
            continue
        ax.plot(v, ds["displacement_rms"].sel(component=comp).values / d, marker=".",
                label=f"{comp} (along {'x' if comp == 'u' else 'y'})")
    if np.isfinite(vc):
        ax.axvline(vc, color="C3", ls="--", label=f"critical speed {vc:.3g} m/s")
    ax.set_yscale("log")
    ax.set_xlabel("free-stream speed V0 [m/s]")
    ax.set_ylabel("RMS displacement / D [-]")
    ax.set_title("buffeting RMS" + (" at the response point" if span else ""))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    stable = np.flatnonzero(ds["stable"].values == 1)
    picks = stable[np.unique(np.linspace(0, stable.size - 1, 4).astype(int))] \
        if stable.size else []
    f = ds["frequency"].values
    comp0 = "v" if "v" in ds["component"].values else str(ds["component"].values[0])
    for i in picks:
        s = ds["displacement_psd"].sel(component=comp0).values[i]
        ax.loglog(f[1:], s[1:] / d**2, label=f"V0 = {v[i]:.3g} m/s")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"PSD of {comp0} / D² [Hz⁻¹]")
    ax.set_title(f"response spectra ({comp0})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if span:
        ax = axes[2]
        z = ds["z"].values
        for i in picks:
            ax.plot(z, ds["displacement_rms_along_span"].sel(component=comp0).values[i] / d,
                    label=f"V0 = {v[i]:.3g} m/s")
        ax.set_xlabel("position along the span z [m]")
        ax.set_ylabel(f"RMS {comp0} / D [-]")
        ax.set_title("RMS along the span")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title or ds.attrs.get("title", "buffeting response") +
                 f"\nx = {ds.attrs['x']:g} D, y = {ds.attrs['y']:g} D", fontsize=10)
    save_figure(fig, path)


def plot_response_map(ds, path, title=None) -> None:
    """The RMS response map: one panel per speed (rows) and component (columns), RMS / D
    on a logarithmic colour scale shared by all panels; unstable positions hatched, no data
    grey, the windward conductor drawn."""
    from matplotlib.colors import ListedColormap, LogNorm

    plt = pyplot()
    d = float(ds.attrs["conductor_diameter"])
    comps = [str(c) for c in ds["component"].values]
    speeds = ds["speed"].values
    x, y = ds["x"].values, ds["y"].values
    rms = ds["displacement_rms"].values / d
    finite = np.isfinite(rms) & (rms > 0)
    norm = LogNorm(float(rms[finite].min()), float(rms[finite].max())) if finite.any() \
        else None
    width = 4.2 * max(1.0, (x.max() - min(x.min(), -1.0)) / max(np.ptp(y), 1e-9) / 2.5)
    fig, axes = plt.subplots(speeds.size, len(comps), squeeze=False,
                             figsize=(min(width, 8.0) * len(comps), 2.6 * speeds.size + 0.8),
                             constrained_layout=True)
    mesh = None
    for i, v in enumerate(speeds):
        unstable = ds["stable"].values[i] == 0
        nodata = ds["stable"].values[i] == 2
        for j, comp in enumerate(comps):
            ax = axes[i, j]
            if norm is not None:
                mesh = ax.pcolormesh(x, y, np.where(finite[i, j], rms[i, j], np.nan),
                                     norm=norm, cmap="magma_r", shading="nearest")
            if unstable.any():
                ax.contourf(x, y, unstable.astype(float), levels=[0.5, 1.5], colors="none",
                            hatches=["xx"])
            if nodata.any():
                ax.pcolormesh(x, y, np.where(nodata, 1.0, np.nan),
                              cmap=ListedColormap([NODATA_GREY]), shading="nearest")
            draw_bodies(ax, ds=ds)
            ax.set_xlim(min(x.min(), -1.0), x.max())
            ax.set_ylim(y.min(), y.max())
            ax.set_aspect("equal")
            ax.set_title(f"RMS {comp} / D at V0 = {v:.3g} m/s"
                         + (f" ({int(unstable.sum())} unstable)" if unstable.any() else ""),
                         fontsize=9)
            if i == speeds.size - 1:
                ax.set_xlabel("x / D")
            if j == 0:
                ax.set_ylabel("y / D")
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, label="RMS displacement / D [-] (hatched: unstable)",
                     shrink=0.9)
    fig.suptitle(title or ds.attrs.get("title", "buffeting response map"), fontsize=10)
    save_png(fig, path)
