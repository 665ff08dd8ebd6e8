"""Stability-map and flow-field figures (matplotlib PNGs fit for a report)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..io.mapfile import (
    NO_DATA_NAME,
    STABLE_NAME,
    confidence_threshold,
    flag_codes,
    map_attr,
    value_text,
)
from .files import save_figure

OUTLINE_COLOURS = ("r", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
MODE_HATCHES = ("////", "\\\\\\\\", "xxx", "+++", "ooo", "---")
NODATA_GREY = "0.75"


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_bodies(ax, diameter_d=1.0, label="windward conductor", ds=None):
    """The wake-making bodies: at the origin, or at a map's ``wake_bodies`` (several wakes)."""
    import json

    from matplotlib.patches import Circle

    bodies = [[0.0, 0.0]]            # maps from before wake_bodies: the body at the origin
    if ds is not None and "wake_bodies" in ds.attrs:
        # [] for a flow without a body; a sweep that moves them: the panel's own
        bodies = json.loads(str(map_attr(ds, "wake_bodies", None, None) or "[]"))
    near = None if ds is None else near_wake_distance(ds)
    for k, (bx, by) in enumerate(bodies):
        if near:   # the near wake, where the quasi-steady theory does not apply
            ax.add_patch(Circle((bx, by), float(near), facecolor="none", edgecolor="0.15",
                                linestyle="--", linewidth=1.2, zorder=4))
        ax.add_patch(Circle((bx, by), 0.5 * diameter_d, facecolor="0.2", edgecolor="k",
                            zorder=5, label=label if k == 0 else None))


def near_wake_distance(ds):
    """The near-wake distance [D] of a map or comparison (one panel of a sweep: its own),
    None where the file has none or a sweep holds several."""
    if "quasi_steady_flags" in getattr(ds, "data_vars", {}):
        return map_attr(ds, "near_wake_distance", "quasi_steady_flags", None)
    return map_attr(ds, "near_wake_distance", None, None)   # a comparison: A's


def panel_at(ds, where: dict):
    """The panel of a sweep map at the swept values ``where`` ({dim: value}, a value as
    summarised: a float or a bool), each dimension's nearest value (no label lookup: a
    value printed and read back, or a bool, would not be found)."""
    index = {}
    for d, v in where.items():
        values = np.asarray(ds[d].values).astype(float)
        index[d] = int(np.argmin(np.abs(values - float(v))))
    return ds.isel(index)


def outline_kinds(codes: dict) -> dict:
    """Instability kinds drawn as outlines (all but stable, no-data and flutter, whose
    region the colour fill shows), each with its colour: ``{meaning: (value, colour)}``."""
    others = [n for n in codes if n not in (STABLE_NAME, NO_DATA_NAME, "flutter")]
    return {n: (codes[n], OUTLINE_COLOURS[i % len(OUTLINE_COLOURS)])
            for i, n in enumerate(others)}


def nice_levels(lo: float, hi: float, nbins: int = 14) -> np.ndarray:
    """Round colour levels covering [lo, hi] [m s-1] (matplotlib's MaxNLocator)."""
    from matplotlib.ticker import MaxNLocator

    if not (np.isfinite(lo) and np.isfinite(hi)):
        return np.array([0.0, 1.0])
    if hi <= lo:
        hi = lo + max(abs(lo) * 0.01, 1e-3)
    levels = MaxNLocator(nbins=nbins, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi)
    levels = levels[(levels >= levels[levels <= lo].max()) & (levels <= levels[levels >= hi].min())]
    return levels


def declutter(fig, texts, spacing: float = 0.15) -> list:
    """Hide the texts (contour labels) whose boxes overlap an earlier kept one, or that
    repeat an earlier kept label of the same axes closer than ``spacing`` of its width;
    returns the kept texts."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    kept, boxes = [], []
    for t in texts:
        box = t.get_window_extent(renderer).expanded(1.1, 1.2)
        width = t.axes.get_window_extent(renderer).width if t.axes else 0.0
        centre = np.array([box.x0 + box.x1, box.y0 + box.y1]) / 2
        repeat = any(k.axes is t.axes and k.get_text() == t.get_text()
                     and np.hypot(*(centre - np.array([b.x0 + b.x1, b.y0 + b.y1]) / 2))
                     < spacing * width for k, b in zip(kept, boxes, strict=True))
        if repeat or any(box.overlaps(b) for b in boxes):
            t.set_visible(False)
            continue
        kept.append(t)
        boxes.append(box)
    return kept


def lowest_point(ds2d, codes=None):
    """The lowest critical speed of a 2-D map and where: (speed [m s-1], x [D], y [D]),
    or None when no position is unstable."""
    codes = codes or flag_codes(ds2d["instability"])
    kind = ds2d["instability"].values
    unstable = ~np.isin(kind, [codes.get(STABLE_NAME, 0), codes.get(NO_DATA_NAME, 3)])
    vc = np.where(unstable & np.isfinite(ds2d["critical_speed"].values),
                  ds2d["critical_speed"].values, np.inf)
    if not np.isfinite(vc).any():
        return None
    iy, ix = np.unravel_index(int(np.argmin(vc)), vc.shape)
    return float(vc[iy, ix]), float(ds2d["x"].values[ix]), float(ds2d["y"].values[iy])


def draw_map(ax, ds2d, levels, contours=None, show_minimum=True, label_size=7,
             compact=False):
    """Draw one (y, x) map on ``ax``: filled critical speed on ``levels``, stable hatched,
    no data grey, the other instability kinds outlined, span modes hatched, the lowest
    critical speed marked. Returns the filled contour set (or None) and the contour-label
    texts (to declutter once the figure is laid out)."""
    from matplotlib.colors import ListedColormap

    x, y = ds2d["x"].values, ds2d["y"].values
    vc = ds2d["critical_speed"].values
    kind = ds2d["instability"].values
    codes = flag_codes(ds2d["instability"])
    finite = np.isfinite(vc)
    cf, texts = None, []
    if finite.any():
        cf = ax.contourf(x, y, np.where(finite, vc, np.nan), levels=levels, cmap="viridis_r",
                         extend="neither")
        lines = sorted(contours) if contours else list(levels[1:-1:2])
        if lines:
            cs = ax.contour(x, y, np.where(finite, vc, np.nan), levels=lines, colors="k",
                            linewidths=0.6)
            texts = list(ax.clabel(cs, fmt="%g", fontsize=label_size, inline=True,
                                   inline_spacing=2))
    stable = kind == codes.get(STABLE_NAME, 0)
    if stable.any():
        ax.contourf(x, y, stable.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["..."])
    nodata = kind == codes.get(NO_DATA_NAME, 3)
    if nodata.any():
        ax.pcolormesh(x, y, np.where(nodata, 1.0, np.nan),
                      cmap=ListedColormap([NODATA_GREY]), shading="nearest")
    for _name, (code, colour) in outline_kinds(codes).items():
        region = kind == code
        if region.any() and region.shape[0] > 1 and region.shape[1] > 1:
            ax.contour(x, y, region.astype(float), levels=[0.5], colors=colour,
                       linewidths=1.1)
    if "mode" in ds2d:
        mode = ds2d["mode"].values
        for m in np.unique(mode[mode >= 2]):
            region = (mode == m).astype(float)
            hatch = MODE_HATCHES[(int(m) - 2) % len(MODE_HATCHES)]
            ax.contourf(x, y, region, levels=[0.5, 1.5], colors="none", hatches=[hatch])
            ax.contour(x, y, region, levels=[0.5], colors="m", linewidths=1.0,
                       linestyles="--")
    draw_confidence(ax, ds2d)
    draw_bodies(ax, ds=ds2d)
    if show_minimum:
        low = lowest_point(ds2d, codes)
        if low is not None:
            v, xm, ym = low
            ax.plot(xm, ym, marker="*", ms=12, mfc="w", mec="k", zorder=7)
            text = f"min {v:.3g} m/s" if compact else \
                f"lowest {v:.3g} m/s\nat x = {xm:.3g}, y = {ym:.3g}"
            if "quasi_steady_flags" in ds2d and \
                    int(ds2d["quasi_steady_flags"].sel(x=xm, y=ym).values) != 0:
                text += "\n(outside the quasi-steady range)"
            # in the lower-left corner (beside the windward body, outside most maps'
            # unstable band) with an arrow to the point
            ax.annotate(text, (xm, ym), xycoords="data", textcoords="axes fraction",
                        xytext=(0.01, 0.03), ha="left", va="bottom",
                        fontsize=label_size + 1,
                        bbox={"boxstyle": "round,pad=0.2", "fc": "w", "alpha": 0.9},
                        arrowprops={"arrowstyle": "->", "lw": 0.8}, zorder=8)
    ax.set_xlim(min(x.min(), -1.0), x.max())
    ax.set_ylim(y.min(), y.max())
    ax.set_aspect("equal")
    return cf, texts


#: marker and colour of each ``field_confidence`` flag drawn (0, converged, is not drawn)
CONFIDENCE_MARKERS = {1: ("x", "red", "V_cr by more than {t:g} %"),
                      2: ("o", "red", "the kind")}


def draw_confidence(ax, ds2d) -> None:
    """Mark the positions whose result is not converged between the half-window mean
    fields (``field_confidence`` 1: a cross, 2: a ring), when the map has the flags."""
    if "field_confidence" not in getattr(ds2d, "data_vars", {}):
        return
    flags = ds2d["field_confidence"].values
    gx, gy = np.meshgrid(ds2d["x"].values, ds2d["y"].values)
    ms = max(2.0, min(6.0, 240.0 / max(flags.shape)))
    for code, (marker, colour, _) in CONFIDENCE_MARKERS.items():
        at = flags == code
        if at.any():
            ax.plot(gx[at], gy[at], ls="none", marker=marker, ms=ms, mec=colour,
                    mfc="none", mew=0.8, zorder=6)


def _no_t(label: str) -> str:
    return label.replace("{t:g} %", "confidence_threshold")


def _confidence_handles(ds) -> list:
    from matplotlib.lines import Line2D

    if "field_confidence" not in getattr(ds, "data_vars", {}):
        return []
    t = 100 * confidence_threshold(ds)       # NaN over several swept thresholds
    flags = ds["field_confidence"].values
    out = []
    for code, (marker, colour, label) in CONFIDENCE_MARKERS.items():
        out.append(Line2D([], [], ls="none", marker=marker, ms=6, mec=colour, mfc="none",
                          label=f"averaging halves change "
                                f"{label.format(t=t) if t == t else _no_t(label)} "
                                f"({int((flags == code).sum())})"))
    return out


def legend_handles(ds, codes=None) -> list:
    """Legend patches for what :func:`draw_map` draws (kinds from the flag attributes)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    codes = codes or flag_codes(ds["instability"])
    kind = ds["instability"].values
    vmax = map_attr(ds, "speed_max", None, None)   # None: the panels' own (swept)
    handles = [Patch(facecolor="white", edgecolor="k", hatch="...", label="stable up to "
                     + (f"{float(vmax):g} m/s" if vmax is not None else
                        "each panel's speed_max" if sweep_dims(ds) else "speed_max")),
               Patch(facecolor=NODATA_GREY, label="no data")]
    for name, (code, colour) in outline_kinds(codes).items():
        if (kind == code).any():
            handles.append(Patch(facecolor="none", edgecolor=colour,
                                 label=f"{name} region"))
    if "mode" in ds:
        mode = ds["mode"].values
        if not (mode >= 2).any():
            handles.append(Patch(facecolor="white", edgecolor="none",
                                 label="spanwise mode 1 wherever unstable"))
        for m in np.unique(mode[mode >= 2]):
            hatch = MODE_HATCHES[(int(m) - 2) % len(MODE_HATCHES)]
            handles.append(Patch(facecolor="white", edgecolor="m", hatch=hatch,
                                 linestyle="--", label=f"spanwise mode {int(m)} unstable"))
    handles.append(Line2D([], [], marker="*", ls="none", ms=10, mfc="w", mec="k",
                          label="lowest critical speed"))
    handles += _confidence_handles(ds)
    if str(ds.attrs.get("wake_bodies", "[[0, 0]]")) != "[]":
        handles.append(Patch(facecolor="0.2", label="windward conductor"))
        if "quasi_steady_flags" in ds.data_vars:
            from matplotlib.lines import Line2D

            near = near_wake_distance(ds)
            within = f"{float(near):g} D" if near is not None else \
                "each panel's near_wake_distance"
            handles.append(Line2D([], [], color="0.15", linestyle="--", linewidth=1.2,
                                  label=f"near wake (< {within}): not quasi-steady"))
    return handles


def sweep_dims(ds) -> list:
    """The swept dimensions of a map (all but y, x), outermost first."""
    return [d for d in ds["critical_speed"].dims if d not in ("y", "x")]


def plot_map(ds, path, contours=None, title=None) -> list:
    """Filled contours of critical speed over x/D, y/D; returns the PNGs written.

    Levels are round numbers; the colour bar is the height of the map; stable positions
    are hatched, no-data positions grey, kinds other than flutter outlined (from the
    ``instability`` flag attributes); ``contours`` [m s-1] are labelled lines (labels
    that would overlap are dropped); the lowest critical speed is marked. A span map
    (with ``mode``) is labelled by the spacer-end position and hatches each higher
    spanwise mode. A sweep map goes to :func:`plot_sweep` (small multiples and design
    curves).
    """
    check_plottable(ds)
    if sweep_dims(ds):
        return plot_sweep(ds, path, contours=contours, title=title)
    fig = map_figure(ds, contours=contours, title=title)
    save_png(fig, path, dpi=150)
    return [str(path)]


def check_plottable(ds, what: str = "a map plot",
                    advice: str = "widen [map] x/y or use --no-plot") -> None:
    """A map figure needs at least 2 positions along x and along y (contours): else a
    UsageError saying so, ``what`` needs them and ``advice`` what to do."""
    nx, ny = ds.sizes.get("x", 0), ds.sizes.get("y", 0)
    if nx < 2 or ny < 2:
        raise UsageError(f"{what} needs at least 2 positions along x and y, the map has "
                         f"{nx} x {ny}; {advice}")


def save_png(fig, path, dpi=150) -> None:
    """Write a figure atomically in the format of its name (PNG for ``.png``) and close it."""
    pyplot()
    save_figure(fig, path, dpi=dpi)


def map_figure(ds, contours=None, title=None):
    """The figure of one (y, x) map (see :func:`plot_map`)."""
    plt = pyplot()
    x, y = ds["x"].values, ds["y"].values
    aspect = (y.max() - y.min()) / max(x.max() - min(x.min(), -1.0), 1e-9)
    fig, ax = plt.subplots(figsize=(9, min(max(7.6 * aspect + 1.4, 3.2), 9.0)),
                           constrained_layout=True)
    vc = ds["critical_speed"].values
    finite = np.isfinite(vc)
    levels = nice_levels(np.nanmin(vc), np.nanmax(vc)) if finite.any() else None
    cf, texts = draw_map(ax, ds, levels, contours=contours, label_size=8)
    if cf is not None:
        cax = ax.inset_axes([1.02, 0.0, 0.025, 1.0])
        cb = fig.colorbar(cf, cax=cax, ticks=levels)
        cb.set_label("critical speed V_cr [m/s]")
    where = "spacer-end " if "mode" in ds else ""
    body = str(ds.attrs.get("wake_bodies", "[[0, 0]]")) != "[]"
    ax.set_xlabel(f"{where}x / D" + (" (downstream of the windward conductor)" if body
                                     else " (along the free stream)"))
    ax.set_ylabel(f"{where}y / D")
    # below the axes, not on them: a legend over the map hides positions a reviewer reads
    fig.legend(handles=legend_handles(ds), loc="outside lower center", fontsize=7, ncols=4,
               frameon=False)
    ax.set_title(title or ds.attrs.get("title", "stability map"))
    declutter(fig, texts)
    return fig


def _value_label(ds, dim, value) -> str:
    return f"{ds[dim].attrs.get('long_name', dim).rpartition('.')[2]} = {value_text(value)}"


def _suffixed(path, ds, rest: dict, extra: str = "") -> Path:
    p = Path(path)
    tag = "".join(f"_{d}={value_text(v)}" for d, v in rest.items())
    return p.with_name(f"{p.stem}{extra}{tag}{p.suffix or '.png'}")


def plot_sweep(ds, path, contours=None, title=None) -> list:
    """Figures of a sweep map; returns the PNGs written.

    ``path``: small multiples of the map over the first two swept parameters (columns,
    rows) with one colour scale; ``<stem>_design.png``: the design curves, the lowest
    critical speed over the mapped positions (and where it occurs) against each of those
    parameters, one line per value of the other. Beyond two swept parameters, one pair of
    figures per combination of the rest, named ``<stem>_<dim>=<value>.png``.
    """
    written = []
    for sel, kind, fig in sweep_figures(ds, contours=contours, title=title):
        png = _suffixed(path, ds, sel, "_design" if kind == "design" else "")
        save_png(fig, png, dpi=130)
        written.append(str(png))
    return written


def sweep_figures(ds, contours=None, title=None):
    """Yield ``(selection, "maps" | "design", figure)`` for each combination of the swept
    parameters beyond the first two (see :func:`plot_sweep`)."""
    dims = sweep_dims(ds)
    shown, rest = dims[:2], dims[2:]
    vc_all = ds["critical_speed"].values
    levels = nice_levels(np.nanmin(vc_all), np.nanmax(vc_all)) \
        if np.isfinite(vc_all).any() else None
    for values in itertools.product(*(ds[d].values for d in rest)):
        sel = dict(zip(rest, values, strict=True))
        sub = ds.sel(sel) if sel else ds
        where = ", ".join(_value_label(ds, d, v) for d, v in sel.items())
        yield sel, "maps", _small_multiples(sub, shown, levels, contours, title, where)
        yield sel, "design", _design_curves(sub, shown, title, where)


def _small_multiples(ds, shown, levels, contours, title, where):
    plt = pyplot()
    # panels: columns by the first swept parameter, rows by the second; one parameter
    # alone is wrapped three panels to a row
    if len(shown) > 1:
        grid = [[{shown[0]: c, shown[1]: r} for c in ds[shown[0]].values]
                for r in ds[shown[1]].values]
    else:
        vals = list(ds[shown[0]].values)
        ncol = min(len(vals), 3)
        grid = [[{shown[0]: v} for v in vals[i:i + ncol]] for i in range(0, len(vals), ncol)]
    nrow, ncol = len(grid), max(len(r) for r in grid)
    x, y = ds["x"].values, ds["y"].values
    aspect = (y.max() - y.min()) / (x.max() - min(x.min(), -1.0))
    w = 3.6
    fig, axes = plt.subplots(nrow, ncol, figsize=(w * ncol + 0.8, w * aspect * nrow + 1.9),
                             sharex=True, sharey=True, squeeze=False,
                             constrained_layout=True)
    cf, texts = None, []
    for i in range(nrow):
        for j in range(ncol):
            ax = axes[i, j]
            if j >= len(grid[i]):
                ax.set_visible(False)
                continue
            sel = grid[i][j]
            panel = ds.sel(sel)
            got, t = draw_map(ax, panel, levels, contours=contours, label_size=6,
                              compact=True)
            cf = cf or got
            texts += t
            ax.set_title(", ".join(_value_label(ds, d, v) for d, v in sel.items()),
                         fontsize=8)
            if i == nrow - 1 or j >= len(grid[-1]):
                ax.set_xlabel("x / D")
                ax.xaxis.set_tick_params(labelbottom=True)
            if j == 0:
                ax.set_ylabel("y / D")
    if cf is not None:
        cb = fig.colorbar(cf, ax=axes, orientation="horizontal", fraction=0.05,
                          aspect=60, ticks=levels)
        cb.set_label("critical speed V_cr [m/s] (one scale for every panel)")
    fig.legend(handles=legend_handles(ds), loc="outside lower center", fontsize=7,
               ncols=6)
    head = title or ds.attrs.get("title", "stability map")
    fig.suptitle(head + (f"\n{where}" if where else ""), fontsize=10)
    declutter(fig, texts)
    return fig


def design_table(ds, dims) -> tuple:
    """Lowest critical speed over the (y, x) positions for every sweep combination of
    ``dims`` [m s-1], and where it is (x, y) [D]: three arrays on ``dims`` (NaN where no
    position is unstable)."""
    codes = flag_codes(ds["instability"])
    kind = ds["instability"].transpose(*dims, "y", "x").values
    vc = ds["critical_speed"].transpose(*dims, "y", "x").values
    unstable = ~np.isin(kind, [codes.get(STABLE_NAME, 0), codes.get(NO_DATA_NAME, 3)])
    flat = np.where(unstable & np.isfinite(vc), vc, np.inf).reshape(*vc.shape[:-2], -1)
    idx = np.argmin(flat, axis=-1)
    vmin = np.take_along_axis(flat, idx[..., None], axis=-1)[..., 0]
    iy, ix = np.unravel_index(idx, vc.shape[-2:])
    none = ~np.isfinite(vmin)
    xs = np.where(none, np.nan, ds["x"].values[ix])
    ys = np.where(none, np.nan, ds["y"].values[iy])
    return np.where(none, np.nan, vmin), xs, ys


def _design_curves(ds, shown, title, where):
    plt = pyplot()
    vmin, xs, ys = design_table(ds, shown)
    fig, axes = plt.subplots(3, len(shown), figsize=(5.2 * len(shown), 7.6), squeeze=False,
                             sharex="col", constrained_layout=True,
                             gridspec_kw={"height_ratios": [2.2, 1, 1]})
    for j, d in enumerate(shown):
        other = [o for o in shown if o != d]
        # arrays on (d, other) whatever the order of ``shown``
        order = [shown.index(d)] + [shown.index(o) for o in other]
        arrs = [np.transpose(a, order) for a in (vmin, xs, ys)]
        xv = ds[d].values
        switch = xv.dtype == bool
        if switch:           # a switch: two categories, not a number line from 0 to 1
            xv = xv.astype(float)
        lines = ds[other[0]].values if other else [None]
        for k, val in enumerate(lines):
            label = _value_label(ds, other[0], val) if other else None
            # markers shrink line by line: coinciding points stay visible
            style = {"marker": "osD^v<>"[k % 7], "ms": max(8.0 - 1.5 * k, 3.0),
                     "color": f"C{k}", "label": label}
            for row, arr in enumerate(arrs):
                col = arr[:, k] if other else arr
                axes[row, j].plot(xv, col, **style)
        # the position panels span the mapped range: a lowest point on the frame is on
        # the map's edge ("map further out")
        for row, ax_name in ((1, "x"), (2, "y")):
            lo, hi = float(ds[ax_name].values.min()), float(ds[ax_name].values.max())
            pad = 0.03 * (hi - lo) if hi > lo else 0.5
            axes[row, j].set_ylim(lo - pad, hi + pad)
        axes[0, j].set_ylabel("lowest critical speed [m/s]")
        axes[1, j].set_ylabel("at x / D")
        axes[2, j].set_ylabel("at y / D")
        if switch:
            axes[2, j].set_xticks(xv, [value_text(bool(v)) for v in xv])
            axes[2, j].set_xlim(xv.min() - 0.5, xv.max() + 0.5)
        unit = ds[d].attrs.get("units", "1")
        axes[2, j].set_xlabel(ds[d].attrs.get("long_name", d)
                              + (f" [{unit}]" if unit not in ("1", "") else ""))
        for row in range(3):
            axes[row, j].grid(True, alpha=0.3)
        if other:
            axes[0, j].legend(fontsize=8)
        axes[0, j].set_title(f"against {ds[d].attrs.get('long_name', d)}", fontsize=9)
    head = title or ds.attrs.get("title", "stability map")
    fig.suptitle(f"{head}: design curves" + (f"\n{where}" if where else "") +
                 "\n(lowest over the mapped positions; no point: stable everywhere; the "
                 "position panels span the mapped range)",
                 fontsize=9)
    return fig


def plot_field(ds, path, title=None, arrows=24) -> None:
    """φx contours with φy arrows, axes in x/D, y/D, the body at the origin to scale."""
    plt = pyplot()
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
    draw_bodies(ax, label="wake-making body")
    ax.set_xlim(min(x.min(), -1.0), x.max())
    ax.set_ylim(y.min(), y.max())
    ax.set_aspect("equal")
    ax.set_xlabel("x / D")
    ax.set_ylabel("y / D")
    ax.set_title(title or ds.attrs.get("title", "flow field"))
    save_figure(fig, path)


def plot_simulation(ds, path) -> None:
    """Orbit (v against u, in D) and displacement histories of a time-domain simulation."""
    plt = pyplot()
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
    save_figure(fig, path)
