"""Scattered samples onto a regular grid, and the checks of the options that shape it
(``spacing``, ``region``), made before anything is allocated."""

from __future__ import annotations

import math

import numpy as np

from ..errors import FieldError

#: largest regridded grid [nodes]
MAX_REGRID_NODES = 5e7


def checked_spacing(spacing, where: str) -> tuple[float, float] | None:
    """``spacing`` [D] as (dx, dy): one number or two, each finite and > 0; None: none."""
    if spacing is None:
        return None
    values = [spacing] if np.isscalar(spacing) else list(spacing)
    try:
        steps = [float(v) for v in values]
    except (TypeError, ValueError):
        steps = []
    if len(steps) not in (1, 2) or not all(math.isfinite(h) and h > 0 for h in steps):
        raise FieldError(f"{where}: spacing must be one or two finite numbers > 0 [D] (the "
                         f"regridding step), found {spacing!r}")
    return (steps[0], steps[-1])


def checked_region(region, where: str) -> tuple[float, float, float, float] | None:
    """``region`` [D] as (x0, x1, y0, y1) with x0 < x1 and y0 < y1; None: none."""
    if region is None:
        return None
    try:
        x0, x1, y0, y1 = (float(v) for v in region)
    except (TypeError, ValueError):
        raise FieldError(f"{where}: region must be four numbers [x0, x1, y0, y1] [D], found "
                         f"{region!r}") from None
    for name, a, b in (("x", x0, x1), ("y", y0, y1)):
        if not a < b:
            raise FieldError(f"{where}: region {x0:g} {x1:g} {y0:g} {y1:g}: {name}0 = {a:g} "
                             f"must be below {name}1 = {b:g} (the window is [x0, x1] x "
                             "[y0, y1])")
    return x0, x1, y0, y1


def _count(a0, a1, h) -> int:
    return int(math.floor((a1 - a0) / h + 1e-6)) + 1


def _nodes(a0, a1, h):
    """Nodes a0, a0 + h, … up to a1, the last one *on* a1 when the span is a whole number
    of steps to rounding (an arange overshoots a1 by rounding and loses the edge)."""
    nodes = a0 + h * np.arange(_count(a0, a1, h))
    if abs(nodes[-1] - a1) <= 1e-6 * h:
        nodes[-1] = a1
    return np.minimum(nodes, a1)


def regrid(x, y, px, py, *, spacing=None, region=None, where=""):
    """Linear interpolation of scattered samples onto a regular grid [D].

    The data's own spacing is the median distance from a sample to its 4th nearest
    neighbour (h on a regular grid, ≈ 1.1/√density for random scatter); it is the default
    grid spacing, and grid nodes farther than 1.5 times it from every sample are left
    missing, never invented. The grid's size is checked before it is made.
    """
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import cKDTree

    steps = checked_spacing(spacing, where)
    window = checked_region(region, where)
    ok = np.isfinite(px) & np.isfinite(py)
    pts = np.column_stack([x[ok], y[ok]])
    if pts.shape[0] < 16:
        raise FieldError(f"{where}: only {pts.shape[0]} finite samples to regrid")
    tree = cKDTree(pts)
    nn, _ = tree.query(pts, k=5)
    own = float(np.median(nn[:, 4]))
    dx, dy = (own, own) if steps is None else steps
    x0, x1, y0, y1 = (x.min(), x.max(), y.min(), y.max()) if window is None else window
    nx, ny = _count(x0, x1, dx), _count(y0, y1, dy)
    if float(nx) * ny > MAX_REGRID_NODES:
        raise FieldError(f"{where}: regridding to {nx} x {ny} nodes (spacing {dx:g} x "
                         f"{dy:g} D) is too large (limit {MAX_REGRID_NODES:.0e} nodes); give "
                         "a coarser spacing")
    xs, ys = _nodes(x0, x1, dx), _nodes(y0, y1, dy)
    gx, gy = np.meshgrid(xs, ys)
    interp = LinearNDInterpolator(pts, np.column_stack([px[ok], py[ok]]))
    vals = interp(gx, gy)
    dist, _ = tree.query(np.column_stack([gx.ravel(), gy.ravel()]))
    far = (dist > 1.5 * own).reshape(gx.shape)
    vals[far] = np.nan
    return xs, ys, vals[..., 0], vals[..., 1]
