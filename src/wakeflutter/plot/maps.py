"""Stability-map and flow-field figures (matplotlib PNGs fit for a report)."""

from __future__ import annotations

import numpy as np

from ..io.atomic import atomic_path


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw_body(ax, diameter_d=1.0, label="windward conductor"):
    from matplotlib.patches import Circle

    ax.add_patch(Circle((0.0, 0.0), 0.5 * diameter_d, facecolor="0.2", edgecolor="k",
                        zorder=5, label=label))


def plot_map(ds, path, contours=None, title=None) -> None:
    """Filled contours of critical speed over x/D, y/D.

    Stable positions are white with a light hatch, no-data positions grey; the windward
    conductor is drawn to scale at the origin; ``contours`` [m s-1] adds labelled lines.
    A span map (with ``mode``) is labelled by the spacer-end position and outlines where a
    higher spanwise mode goes unstable first.
    """
    plt = _pyplot()
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    x, y = ds["x"].values, ds["y"].values
    vc = ds["critical_speed"].values
    kind = ds["instability"].values
    fig, ax = plt.subplots(figsize=(9, 5.2), constrained_layout=True)
    finite = np.isfinite(vc)
    extent_x = (min(x.min(), -1.0), x.max())
    if finite.any():
        lo, hi = np.nanmin(vc), np.nanmax(vc)
        levels = np.linspace(lo, hi, 16) if hi > lo else np.array([lo, lo + 1])
        cf = ax.contourf(x, y, np.where(finite, vc, np.nan), levels=levels, cmap="viridis_r",
                         extend="neither")
        cb = fig.colorbar(cf, ax=ax, pad=0.01)
        cb.set_label("critical speed V_cr [m/s]")
        if contours:
            cs = ax.contour(x, y, np.where(finite, vc, np.nan), levels=sorted(contours),
                            colors="k", linewidths=0.8)
            ax.clabel(cs, fmt="%g m/s", fontsize=8)
    stable = (kind == 0).astype(float)
    if stable.any():
        ax.contourf(x, y, stable, levels=[0.5, 1.5], colors="none", hatches=["..."])
    nodata = kind == 3
    if nodata.any():
        ax.pcolormesh(x, y, np.where(nodata, 1.0, np.nan), cmap=ListedColormap(["0.75"]),
                      shading="nearest")
    div = kind == 2
    if div.any():
        ax.contour(x, y, div.astype(float), levels=[0.5], colors="r", linewidths=1.0)
    higher = "mode" in ds and bool((ds["mode"].values >= 2).any())
    if higher:
        ax.contour(x, y, (ds["mode"].values >= 2).astype(float), levels=[0.5],
                   colors="m", linewidths=1.2, linestyles="--")
    _draw_body(ax)
    ax.set_xlim(*extent_x)
    ax.set_ylim(y.min(), y.max())
    ax.set_aspect("equal")
    where = "spacer-end " if "mode" in ds else ""
    ax.set_xlabel(f"{where}x / D (downstream of the windward conductor)")
    ax.set_ylabel(f"{where}y / D")
    handles = [Patch(facecolor="white", edgecolor="k", hatch="...", label="stable up to "
                     f"{ds.attrs.get('speed_max', float('nan')):g} m/s"),
               Patch(facecolor="0.75", label="no data"),
               Patch(facecolor="none", edgecolor="r", label="divergence region"),
               Patch(facecolor="0.2", label="windward conductor")]
    if higher:
        handles.insert(3, Patch(facecolor="none", edgecolor="m", linestyle="--",
                                label="unstable in mode 2 or higher"))
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    ax.set_title(title or ds.attrs.get("title", "stability map"))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format="png")
    plt.close(fig)


def plot_field(ds, path, title=None, arrows=24) -> None:
    """φx contours with φy arrows, axes in x/D, y/D, the body at the origin to scale."""
    plt = _pyplot()
    x, y = ds["x"].values, ds["y"].values
    px, py = ds["phi_x"].values, ds["phi_y"].values
    fig, ax = plt.subplots(figsize=(9, 4.8), constrained_layout=True)
    cf = ax.contourf(x, y, px, levels=21, cmap="RdBu_r")
    fig.colorbar(cf, ax=ax, pad=0.01).set_label("φx = Vx / V0")
    sx = max(1, x.size // arrows)
    sy = max(1, y.size // (arrows // 2))
    q = ax.quiver(x[::sx], y[::sy], np.zeros_like(py[::sy, ::sx]), py[::sy, ::sx],
                  scale_units="xy", angles="xy", scale=0.05, width=0.002)
    ax.quiverkey(q, 0.85, 1.03, 0.05, "φy = 0.05", labelpos="E")
    _draw_body(ax, label="wake-making body")
    ax.set_xlim(min(x.min(), -1.0), x.max())
    ax.set_ylim(y.min(), y.max())
    ax.set_aspect("equal")
    ax.set_xlabel("x / D")
    ax.set_ylabel("y / D")
    ax.set_title(title or ds.attrs.get("title", "flow field"))
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format="png")
    plt.close(fig)


def plot_simulation(ds, path) -> None:
    """Orbit (v against u, in D) and displacement histories of a time-domain simulation."""
    plt = _pyplot()
    d = float(ds.attrs.get("diameter", 1.0))
    fig = plt.figure(figsize=(10, 4.5), constrained_layout=True)
    gs = fig.add_gridspec(2, 2, width_ratios=[1, 2])
    ax_orbit = fig.add_subplot(gs[:, 0])
    u = ds["u"].values / d if "u" in ds else np.zeros(ds.sizes["time"])
    v = ds["v"].values / d if "v" in ds else np.zeros(ds.sizes["time"])
    ax_orbit.plot(u, v, lw=0.6)
    ax_orbit.set_xlabel("u / D")
    ax_orbit.set_ylabel("v / D")
    ax_orbit.set_aspect("equal", adjustable="datalim")
    ax_orbit.set_title("orbit")
    t = ds["time"].values
    for k, (name, arr) in enumerate((("u / D", u), ("v / D", v))):
        ax = fig.add_subplot(gs[k, 1])
        ax.plot(t, arr, lw=0.6)
        ax.set_ylabel(name)
        if k == 1:
            ax.set_xlabel("time [s]")
    a = ds.attrs
    fig.suptitle(f"{a.get('title', '')}\nlinear growth {a.get('linear_growth_rate', np.nan):.4g}"
                 f" 1/s, measured {a.get('measured_growth_rate', np.nan):.4g} 1/s", fontsize=9)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=150, format="png")
    plt.close(fig)
