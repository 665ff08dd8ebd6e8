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


#: nearest samples in each local fit (a cubic has 10 coefficients); a fit that is ill-posed
#: with them is made again with twice as many (cells stretched 3:1 put 20 samples on 3 rows)
FIT_SAMPLES = 20
#: a fit whose weighted design matrix has a smaller singular-value ratio is ill-posed (its
#: samples on three lines or fewer): that node is interpolated by Clough–Tocher instead
POISED = 1e-6
#: samples held out for the regridding error estimate at most
HELD_OUT = 2000
#: nodes fitted at a time (the design matrices of a chunk are 20000 x 20 x 10 numbers)
_CHUNK = 20000


def _cubic_design(d, dx, dy):
    """Weighted design matrices (m, k, 10) of a cubic in the local coordinates scaled by
    the fit's radius, and the (square roots of the) weights (m, k, 1)."""
    r = d[:, -1:] * (1.0 + 1e-4)
    sx, sy = dx / r, dy / r
    design = np.stack([np.ones_like(sx), sx, sy, sx * sx, sx * sy, sy * sy, sx**3,
                       sx * sx * sy, sx * sy * sy, sy**3], axis=-1)
    # the weight grows without bound as a sample nears the node (1/d): the fit then
    # passes through a sample on the node (interpolating moving least squares)
    w = ((1.0 - (d / r) ** 2) ** 2 / np.maximum(d / r, 1e-6))[..., None]
    return design * w, w


def local_cubic(pts, vals, nodes, tree, *, skip_self=False, samples=FIT_SAMPLES):
    """Values [same units as ``vals``] at ``nodes`` of the weighted least-squares cubic
    through each node's ``samples`` nearest samples, and whether each fit was well posed
    (a bool per node).

    The residuals are weighted by ((1 − (d/r)²)² r/d)²: zero at the fit's radius r (the
    farthest sample), without bound at a sample (to 1e-6 r), which the fit then passes
    through.
    For a smooth field the value errs by O(h⁴) and the gradient by O(h³) (h the samples'
    spacing), as for any local polynomial fit of degree 3 on a well-poised neighbourhood.
    ``skip_self``: the nearest sample is the node itself and is left out (leave-one-out).
    """
    k = samples + int(skip_self)
    out = np.full((nodes.shape[0], vals.shape[1]), np.nan)
    poised = np.zeros(nodes.shape[0], dtype=bool)
    for s in range(0, nodes.shape[0], _CHUNK):
        q = nodes[s:s + _CHUNK]
        d, i = tree.query(q, k=k)
        if skip_self:
            d, i = d[:, 1:], i[:, 1:]
        aw, w = _cubic_design(d, pts[i, 0] - q[:, None, 0], pts[i, 1] - q[:, None, 1])
        u, sv, vt = np.linalg.svd(aw, full_matrices=False)
        good = sv[:, -1] > POISED * sv[:, 0]
        rhs = np.einsum("mkj,mkv->mjv", u, w * vals[i])            # U^T (w v)
        # the constant coefficient: row 0 of V S^-1 U^T (w v)
        out[s:s + _CHUNK] = np.einsum("mj,mjv->mv", vt[:, :, 0] / sv, rhs)
        poised[s:s + _CHUNK] = good
    return out, poised


def _fit(pts, vals, nodes, tree, skip_self=False):
    """:func:`local_cubic`, made again with twice the samples where it is ill-posed."""
    out, poised = local_cubic(pts, vals, nodes, tree, skip_self=skip_self)
    if not poised.all() and pts.shape[0] > 2 * FIT_SAMPLES + 1:
        out[~poised], poised[~poised] = local_cubic(pts, vals, nodes[~poised], tree,
                                                    skip_self=skip_self,
                                                    samples=2 * FIT_SAMPLES)
    return out, poised


def regrid(x, y, px, py, *, spacing=None, region=None, where=""):
    """Scattered samples onto a regular grid [D]: (xs, ys, px, py) of
    :func:`regrid_with_error`, without its error estimate."""
    return regrid_with_error(x, y, px, py, spacing=spacing, region=region, where=where)[:4]


def regrid_with_error(x, y, px, py, *, spacing=None, region=None, where=""):
    """Local cubic least-squares interpolation of scattered samples onto a regular grid [D],
    with a leave-one-out estimate of its error.

    Each node's value is that of the weighted cubic fitted to its :data:`FIT_SAMPLES`
    nearest samples (:func:`local_cubic`): the map's stiffness is made of gradients of φ,
    which a linear (Delaunay) interpolant makes piecewise constant with O(h) errors,
    whereas the cubic's node values err by O(h⁴), so the grid spline's gradients by
    O(h³). A fit that is ill-posed (its samples on three lines or fewer: a stretched
    mesh) is made again through twice as many samples, and a node where that is still
    ill-posed is interpolated by Clough–Tocher (C1, gradients first order). Nodes
    outside the samples' convex hull, or farther than 1.5 times the data's own spacing
    from every sample, are left missing, never invented. The data's own spacing is the
    median distance from a sample to its 4th nearest neighbour (h on a regular grid,
    ≈ 1.1/√density for random scatter); it is the default grid spacing. The grid's size
    is checked before it is made.

    Returns
    -------
    xs, ys, px, py, error
        The nodes [D], the values on (ys, xs), and a dict: ``samples`` held out,
        ``rms`` and ``max`` of |Δφ| between each held-out sample and the fit through its
        neighbours without it (the value error of the regridding at a sample's distance
        from the others, data noise included), ``ill_posed_nodes``.
    """
    from scipy.interpolate import CloughTocher2DInterpolator
    from scipy.spatial import Delaunay, cKDTree

    steps = checked_spacing(spacing, where)
    window = checked_region(region, where)
    ok = np.isfinite(px) & np.isfinite(py)
    pts = np.column_stack([x[ok], y[ok]])
    if pts.shape[0] <= FIT_SAMPLES:
        raise FieldError(f"{where}: only {pts.shape[0]} finite samples to regrid (the local "
                         f"fits need at least {FIT_SAMPLES + 1})")
    vals = np.column_stack([px[ok], py[ok]])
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
    nodes = np.column_stack([gx.ravel(), gy.ravel()])
    hull = Delaunay(pts)
    dist, _ = tree.query(nodes)
    keep = np.flatnonzero((hull.find_simplex(nodes) >= 0) & (dist <= 1.5 * own))
    out = np.full((nodes.shape[0], 2), np.nan)
    out[keep], poised = _fit(pts, vals, nodes[keep], tree)
    if not poised.all():
        ct = CloughTocher2DInterpolator(hull, vals)
        out[keep[~poised]] = ct(nodes[keep[~poised]])
    out = out.reshape(gx.shape + (2,))
    return xs, ys, out[..., 0], out[..., 1], _held_out_error(pts, vals, tree, window) | {
        "ill_posed_nodes": int((~poised).sum())}


def _held_out_error(pts, vals, tree, window) -> dict:
    """Leave-one-out error of the local cubic at up to :data:`HELD_OUT` samples inside
    the window, chosen evenly through the samples' order (reproducible)."""
    inside = np.ones(pts.shape[0], dtype=bool) if window is None else (
        (pts[:, 0] >= window[0]) & (pts[:, 0] <= window[1]) & (pts[:, 1] >= window[2])
        & (pts[:, 1] <= window[3]))
    idx = np.flatnonzero(inside)
    idx = idx[np.linspace(0, idx.size - 1, min(HELD_OUT, idx.size)).astype(int)] \
        if idx.size else idx
    fit, poised = _fit(pts, vals, pts[idx], tree, skip_self=True)
    err = np.hypot(*(fit - vals[idx]).T)[poised]
    return {"samples": int(err.size),
            "rms": float(np.sqrt(np.mean(err**2))) if err.size else np.nan,
            "max": float(err.max()) if err.size else np.nan}


def regrid_attrs(error: dict) -> dict:
    """The attributes a regridded field carries: the method and the held-out error."""
    return {"regrid_method": f"local cubic least squares through the {FIT_SAMPLES} nearest "
                             f"samples ({2 * FIT_SAMPLES} where ill-posed, then "
                             "Clough-Tocher)",
            "regrid_error_rms": error["rms"], "regrid_error_max": error["max"],
            "regrid_error_samples": error["samples"],
            "regrid_error_comment": "|delta phi| between held-out samples and the fit "
                                    "through their neighbours (leave-one-out)",
            "regrid_ill_posed_nodes": error["ill_posed_nodes"]}


#: the attributes of :func:`regrid_attrs` (a time mean carries them)
REGRID_KEYS = ("regrid_method", "regrid_error_rms", "regrid_error_max",
               "regrid_error_samples", "regrid_error_comment", "regrid_ill_posed_nodes",
               "regrid_error_of")


def pooled_regrid_error(snapshots: list) -> dict:
    """The held-out errors of regridded snapshots (their attribute dicts) pooled: the
    rms over all their held-out samples, the largest error and the sample count; the
    ill-posed nodes as the largest count of one snapshot."""
    n = np.array([int(a.get("regrid_error_samples", 0)) for a in snapshots])
    rms = np.array([float(a.get("regrid_error_rms", np.nan)) for a in snapshots])
    top = np.array([float(a.get("regrid_error_max", np.nan)) for a in snapshots])
    used = n > 0
    total = int(n[used].sum())
    return {"regrid_error_samples": total,
            "regrid_error_rms": float(np.sqrt(np.sum(n[used] * rms[used] ** 2) / total))
            if total else np.nan,
            "regrid_error_max": float(top[used].max()) if total else np.nan,
            "regrid_ill_posed_nodes": max(int(a.get("regrid_ill_posed_nodes", 0))
                                          for a in snapshots),
            "regrid_error_of": f"the {len(snapshots)} snapshots pooled"}
