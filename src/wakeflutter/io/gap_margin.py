"""How far the filled nodes of a gap reach into an interpolating bicubic spline.

The not-a-knot interpolating spline is global: a node's value enters every coefficient,
with a weight that decays only like (2 − √3)^k ≈ 0.27^k over k nodes. Filling a gap for
the fit therefore changes the spline at positions that have data, not only in the 4 × 4
stencil of the gap. :func:`gap_influence` bounds that change per grid cell, and
:func:`gap_margin_cells` marks the cells where it exceeds :data:`GAP_INFLUENCE_LIMIT`.

The spline is the tensor product of two 1-D interpolations, so its value is
Σ_ij A_i(x) B_j(y) z_ij with A_i, B_j the 1-D cardinal splines (the interpolant of the
unit vector e_i). A fill that is off by at most Δ at the filled nodes F changes the value
by at most Δ Σ_{(i, j) ∈ F} |A_i(x)| |B_j(y)|, and a derivative likewise with A_i′ or B_j′.
On one knot interval a spline lies between its active B-spline coefficients (the convex
hull property), and its derivative between the active coefficients of the derivative
spline, so the largest of those coefficients bounds |A_i| (|A_i′|) over a whole cell:
the bound below is rigorous, not sampled.
"""

from __future__ import annotations

import numpy as np

#: a filled node's value may enter a value with data with at most this weight (and a
#: gradient with at most this weight per grid spacing); cells above are no data
GAP_INFLUENCE_LIMIT = 1e-3


def _cardinal_bounds(nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell c and node i: bounds of |A_i| and h_c |A_i′| over cell c.

    ``A_i`` is the not-a-knot cubic spline through the unit vector e_i on ``nodes`` (the
    knots FITPACK uses for ``s = 0``). Returns two arrays of shape (n − 1, n).
    """
    from scipy.interpolate import make_interp_spline

    n = nodes.size
    spl = make_interp_spline(nodes, np.eye(n), k=3)       # not-a-knot, FITPACK's s = 0 knots
    t, c = spl.t, spl.c                                   # c[k, i]: coefficient k of A_i
    # derivative spline (quadratic): d_k = 3 (c_k − c_{k−1}) / (t_{k+3} − t_k), k = 1 … n−1
    d = 3.0 * (c[1:] - c[:-1]) / (t[4:n + 3] - t[1:n])[:, None]
    mid = 0.5 * (nodes[:-1] + nodes[1:])
    span = np.clip(np.searchsorted(t, mid, side="right") - 1, 3, n - 1)
    h = np.diff(nodes)
    abs_c, abs_d = np.abs(c), np.abs(d)
    value = np.max(np.stack([abs_c[span - 3 + r] for r in range(4)]), axis=0)
    slope = np.max(np.stack([abs_d[span - 3 + r] for r in range(3)]), axis=0)
    return value, slope * h[:, None]


def gap_influence(x: np.ndarray, y: np.ndarray, filled: np.ndarray) -> np.ndarray:
    """Bound of the filled nodes' weight in the value and the two gradients, per cell.

    Parameters
    ----------
    x, y : the grid's nodes [D] (increasing, at least 4 each).
    filled : (y, x) boolean, the nodes whose values were filled for the fit.

    Returns
    -------
    (3, ny − 1, nx − 1) array: the largest change of φ, h_x ∂φ/∂x and h_y ∂φ/∂y over
    each cell per unit error of the filled values (h the cell's spacing) [-].
    """
    ax0, ax1 = _cardinal_bounds(np.asarray(x, dtype=float))
    ay0, ay1 = _cardinal_bounds(np.asarray(y, dtype=float))
    rows = np.flatnonzero(filled.any(axis=1))
    cols = np.flatnonzero(filled.any(axis=0))
    m = filled[np.ix_(rows, cols)].astype(float)
    by0, by1 = ay0[:, rows], ay1[:, rows]
    mx0, mx1 = m @ ax0[:, cols].T, m @ ax1[:, cols].T     # (rows, nx − 1)
    return np.stack([by0 @ mx0, by0 @ mx1, by1 @ mx0])


def gap_margin_cells(x: np.ndarray, y: np.ndarray, filled: np.ndarray,
                     limit: float = GAP_INFLUENCE_LIMIT) -> np.ndarray:
    """(ny − 1, nx − 1) boolean: cells where a filled node weighs more than ``limit``."""
    if not filled.any():
        return np.zeros((y.size - 1, x.size - 1), dtype=bool)
    return (gap_influence(x, y, filled) > limit).any(axis=0)
