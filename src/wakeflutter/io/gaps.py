"""Small gaps in a gridded field: isolated invalid vectors filled, counted; holes kept.

PIV exports lose single vectors to outliers; every missing node costs the map its cubic
stencil and the margin where the spline's fill of it still weighs (about 6 nodes each
way, :mod:`.gap_margin`). Holes of at most :data:`FILL_MAX_NODES` nodes that
do not touch the grid's edge are filled by harmonic (Laplace) inpainting; larger holes
and holes on the edge stay missing (no data in a map).
"""

from __future__ import annotations

import numpy as np

#: holes of at most this many grid nodes, not touching the edge, are filled by default
FILL_MAX_NODES = 4
FILL_METHOD = ("harmonic (Laplace) inpainting of holes of at most 4 grid nodes not touching "
               "the edge; larger holes stay missing")


def fill_small_gaps(px, py, missing, max_nodes=FILL_MAX_NODES):
    """Harmonic inpainting of small interior holes; (px, py, number of nodes filled).

    A hole is a set of missing nodes connected through edges or corners. One of at most
    ``max_nodes`` nodes that does not touch the grid's edge is filled by solving the
    discrete Laplace equation (each filled node the mean of its 4 neighbours) with the
    valid neighbours as boundary values: exact for a linear field, error
    ``h² ∇²φ / 4`` at an isolated node. Larger holes, and holes on the edge, stay missing.
    """
    from scipy import ndimage, sparse
    from scipy.sparse.linalg import spsolve

    labels, n = ndimage.label(missing, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return px, py, 0
    sizes = np.bincount(labels.ravel())
    edge = np.zeros_like(missing)
    edge[[0, -1], :] = True
    edge[:, [0, -1]] = True
    on_edge = np.unique(labels[edge & missing])
    small = sizes <= max_nodes
    small[0] = False
    small[on_edge] = False
    target = small[labels]
    if not target.any():
        return px, py, 0
    ny, nx = missing.shape
    idx = np.full(missing.shape, -1, dtype=np.int64)
    jj, ii = np.nonzero(target)
    idx[jj, ii] = np.arange(jj.size)
    rows, cols = [np.arange(jj.size)], [np.arange(jj.size)]
    vals = [np.full(jj.size, 4.0)]
    out = []
    bx, by = np.zeros(jj.size), np.zeros(jj.size)
    for dj, di in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        nj, ni = jj + dj, ii + di            # in range: holes do not touch the edge
        k = idx[nj, ni]
        unknown = k >= 0
        rows.append(np.flatnonzero(unknown))
        cols.append(k[unknown])
        vals.append(np.full(int(unknown.sum()), -1.0))
        known = ~unknown
        bx[known] += px[nj[known], ni[known]]
        by[known] += py[nj[known], ni[known]]
    a = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(jj.size, jj.size))
    for arr, b in ((px, bx), (py, by)):
        filled = np.array(arr, dtype=float)
        filled[jj, ii] = spsolve(a.tocsc(), b) if jj.size > 1 else b / 4.0
        out.append(filled)
    return out[0], out[1], int(jj.size)
