"""Figure of a map comparison: speed ratio and difference, kind changes marked."""

from __future__ import annotations

import json

import numpy as np

from ..io.mapfile import map_attr, scalar, value_text
from .files import save_figure
from .maps import check_plottable, draw_bodies, nice_levels, panel_at, pyplot, sweep_dims


def _panel(cmp):
    """The (y, x) panel to draw: a sweep comparison at A's lowest critical speed (its
    ``lowest_a_<dim>`` values; the first panel where A is stable everywhere)."""
    dims = [d for d in cmp["speed_ratio"].dims if d not in ("y", "x")]
    if not dims:
        return cmp, ""
    where = {d: cmp.attrs.get(f"lowest_a_{d}", scalar(cmp[d].values[0])) for d in dims}
    sub = panel_at(cmp, where)
    text = ", ".join(f"{d} = {value_text(scalar(sub[d].values))}" for d in dims)
    return sub, f" (sweep panel {text}: where A is lowest)"


def _draw_bodies_b(ax, cmp) -> None:
    """B's wake-making bodies where they are not A's (outlined), and B's near wake
    (dotted circles) where its bodies or its near-wake distance are not A's."""
    from matplotlib.patches import Circle

    own = "wake_bodies_b" in cmp.attrs
    bodies = json.loads(str(cmp.attrs.get("wake_bodies_b" if own else "wake_bodies",
                                          "[[0.0, 0.0]]")))
    near = map_attr(cmp, "near_wake_distance_b", None, None)
    for k, (bx, by) in enumerate(bodies):
        if near:
            ax.add_patch(Circle((bx, by), float(near), facecolor="none", edgecolor="0.15",
                                linestyle=":", linewidth=1.2, zorder=4,
                                label="B's near wake" if k == 0 else None))
        if own:
            ax.add_patch(Circle((bx, by), 0.5, facecolor="none", edgecolor="k",
                                linewidth=1.0, zorder=5,
                                label="B's wake-making body" if k == 0 else None))


def check_comparison_plottable(ds) -> None:
    """The comparison figure is drawn on A's grid: at least 2 x 2 positions (a UsageError
    otherwise, as for a map plot)."""
    check_plottable(ds, "a comparison plot", "compare without --plot, or map A (the "
                    "first map) on at least 2 [map] x and 2 y positions")


def plot_comparison(cmp, path, title=None) -> list:
    """Two panels on A's grid: V_cr,B / V_cr,A (diverging about 1) and V_cr,B − V_cr,A
    [m s-1], positions whose kind changed marked with crosses; returns [path]."""
    plt = pyplot()
    from matplotlib.colors import TwoSlopeNorm

    check_comparison_plottable(cmp)
    sub, where = _panel(cmp)
    x, y = sub["x"].values, sub["y"].values
    aspect = (y.max() - y.min()) / max(x.max() - min(x.min(), -1.0), 1e-9)
    fig, axes = plt.subplots(2, 1, figsize=(9, 2 * min(max(7.6 * aspect + 1.0, 2.8), 5) + 1),
                             constrained_layout=True)
    ratio = sub["speed_ratio"].values
    diff = sub["speed_difference"].values
    changed = sub["kind_changed"].values == 1
    gx, gy = np.meshgrid(x, y)
    for ax, arr, label, cmap in ((axes[0], ratio, "V_cr,B / V_cr,A [-]", "RdBu"),
                                 (axes[1], diff, "V_cr,B − V_cr,A [m/s]", "RdBu")):
        finite = np.isfinite(arr)
        if finite.any():
            lo, hi = float(np.nanmin(arr)), float(np.nanmax(arr))
            centre = 1.0 if ax is axes[0] else 0.0
            pad = 1e-3 * max(abs(hi - centre), abs(centre - lo), 1e-6)
            levels = nice_levels(min(lo, centre - pad), max(hi, centre + pad), nbins=12)
            # white at "no change", each side its own scale
            norm = TwoSlopeNorm(vcenter=centre, vmin=levels[0], vmax=levels[-1])
            cf = ax.contourf(x, y, arr, levels=levels, cmap=cmap, norm=norm)
            cax = ax.inset_axes([1.02, 0.0, 0.025, 1.0])
            fig.colorbar(cf, cax=cax).set_label(label)
        if changed.any():
            ax.plot(gx[changed], gy[changed], "x", color="k", ms=3, mew=0.6,
                    label=f"kind changed ({int(changed.sum())} positions)")
            ax.legend(loc="upper left", fontsize=7)
        draw_bodies(ax, ds=sub)
        _draw_bodies_b(ax, sub)
        ax.set_xlim(min(x.min(), -1.0), x.max())
        ax.set_ylim(y.min(), y.max())
        ax.set_aspect("equal")
        ax.set_ylabel("y / D")
        ax.set_title(("ratio " if ax is axes[0] else "difference ") + label, fontsize=9)
    axes[1].set_xlabel("x / D")
    a = cmp.attrs
    low = (f"lowest A {a['lowest_a']:.4g} m/s, B {a['lowest_b']:.4g} m/s "
           f"(change {a['lowest_change']:+.3g} m/s)")
    import textwrap

    head = title or f"B: {a.get('map_b', '')}\nagainst A: {a.get('map_a', '')}"
    fig.suptitle(head + where + "\n" + low + "\n" +
                 textwrap.fill(str(a["comparison_note"]), 110), fontsize=8)
    save_figure(fig, path)
    return [str(path)]


__all__ = ["check_comparison_plottable", "plot_comparison", "sweep_dims"]
