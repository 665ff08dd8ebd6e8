"""Bicubic-spline interpolation of a canonical field with analytic gradients.

:class:`InterpolatedField` answers ``evaluate(x, y)`` like the analytic fields; missing
nodes make NaN every query on which a filled gap weighs more than
:data:`~.gap_margin.GAP_INFLUENCE_LIMIT` (the gap's 4 x 4 stencil and a margin around it,
see :mod:`.gap_margin`); queries outside the grid are NaN too, never extrapolated.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ..errors import FieldError
from .gap_margin import gap_margin_cells


class InterpolatedField:
    """Bicubic-spline interpolation of a canonical field, with analytic gradients.

    ``evaluate(x, y)`` returns φ and its derivatives [per D] like the analytic fields.
    By default the spline interpolates the data exactly (FITPACK ``s = 0``); with
    ``smoothing = σ`` (noise standard deviation of φ) the smoothing factor is
    ``s = n σ²`` (n grid nodes), FITPACK's own rule for data with that noise.

    Missing nodes (NaN) are filled for the fit (by the nearest valid neighbours along
    the grid). The spline is global, so the fill reaches beyond the gap: every query
    returns NaN where its 4 x 4 stencil of nodes contains a missing node, or where the
    filled values weigh more than ``GAP_INFLUENCE_LIMIT`` in φ or in h × its gradient
    (a rigorous per-cell bound, :func:`.gap_margin.gap_influence`; about 6 nodes around
    a gap), as does every query outside the grid: values are never extrapolated.
    ``no_data_cells`` is the resulting (y, x) cell mask. Smoothing with missing nodes is
    refused (:class:`FieldError`): the fill would enter the whole least-squares fit.
    """

    def __init__(self, ds: xr.Dataset, smoothing=None, source="<dataset>",
                 variables=("phi_x", "phi_y")):
        from scipy.interpolate import RectBivariateSpline

        for v in variables:
            if v not in ds:
                raise FieldError(f"{source}: no variable '{v}' in the field (found "
                                 f"{', '.join(map(str, ds.data_vars))})")
        self.x = np.asarray(ds["x"].values, dtype=float)
        self.y = np.asarray(ds["y"].values, dtype=float)
        self.source = source
        self.variables = tuple(variables)
        self.diameter = float(ds.attrs.get("diameter", np.nan))
        self.reference_speed = float(ds.attrs.get("reference_speed", np.nan))
        self.dataset = ds
        missing = np.zeros((self.y.size, self.x.size), dtype=bool)
        arrays = {}
        for v in variables:
            a = np.asarray(ds[v].transpose("y", "x").values, dtype=float)
            missing |= ~np.isfinite(a)
            arrays[v] = a
        if missing.all():
            raise FieldError(f"{source}: every value is missing")
        if smoothing and missing.any():
            raise FieldError(
                f"{source}: smoothing = {smoothing:g} with {int(missing.sum())} missing "
                "node(s): the values filled into a gap would enter the whole least-squares "
                "fit (FITPACK picks its knots from every node), so no position would be free "
                "of them; expected a field without gaps for smoothing: fill small holes "
                "(fill = true, holes of at most 4 nodes), cut the gaps off with region, or "
                "use smoothing = 0")
        self.missing = missing
        self._bad_cells = _dilate_cells(missing)
        if missing.any():
            self._bad_cells |= gap_margin_cells(self.x, self.y, missing)
        self._splines = {}
        for v, a in arrays.items():
            filled = _fill_missing(a, missing)
            s = 0.0 if not smoothing else float(smoothing) ** 2 * a.size
            self._splines[v] = RectBivariateSpline(self.y, self.x, filled, kx=3, ky=3, s=s)
        self.no_data_cells = self._bad_cells
        self._fast = _BicubicEvaluator(self._splines, self.x, self.y)
        self._uniform_x = bool(np.allclose(np.diff(self.x), np.diff(self.x)[0], rtol=1e-9))
        self._uniform_y = bool(np.allclose(np.diff(self.y), np.diff(self.y)[0], rtol=1e-9))

    def describe(self) -> str:
        return f"interpolated field from {self.source}"

    @staticmethod
    def _axis_index(nodes, uniform, u):
        """Index i of the cell [nodes[i], nodes[i+1]] holding u (arithmetic on a uniform
        grid, a binary search otherwise), clipped to the grid."""
        if uniform:
            i = np.floor((u - nodes[0]) * ((nodes.size - 1) / (nodes[-1] - nodes[0])))
            i = np.clip(np.nan_to_num(i, nan=0.0), 0, nodes.size - 2).astype(np.intp)
            # rounding at a node: step back or forward so that nodes[i] <= u < nodes[i+1]
            i = np.where((i > 0) & (u < nodes[i]), i - 1, i)
            i = np.where((i < nodes.size - 2) & (u >= nodes[np.minimum(i + 1, nodes.size - 1)]),
                         i + 1, i)
            return i
        return np.clip(np.searchsorted(nodes, u, side="right") - 1, 0, nodes.size - 2)

    def _cells(self, x, y):
        return (self._axis_index(self.x, self._uniform_x, x),
                self._axis_index(self.y, self._uniform_y, y))

    def _mask(self, x, y, cells=None):
        inside = (x >= self.x[0]) & (x <= self.x[-1]) & (y >= self.y[0]) & (y <= self.y[-1])
        ix, iy = self._cells(x, y) if cells is None else cells
        return inside & ~self._bad_cells[iy, ix]

    def evaluate_variable(self, name, x, y, dx=0, dy=0):
        """One variable (or its derivative) at ``(x, y)`` [D]; NaN where not defined."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        good = self._mask(x, y) & np.isfinite(x) & np.isfinite(y)
        out = np.full(x.shape, np.nan)
        if good.any():
            out[good] = self._splines[name].ev(y[good], x[good], dx=dy, dy=dx)
        return out

    def evaluate(self, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        cells = self._cells(x, y)
        good = self._mask(x, y, cells) & np.isfinite(x) & np.isfinite(y)
        out = {}
        xs, ys = x[good], y[good]
        vals = self._fast(xs, ys, cells[0][good], cells[1][good]) if xs.size else {}
        for comp, name in (("x", self.variables[0]), ("y", self.variables[1])):
            for key, k in ((f"phi_{comp}", 0), (f"dphi_{comp}_dx", 1),
                           (f"dphi_{comp}_dy", 2)):
                a = np.full(x.shape, np.nan)
                if xs.size:
                    a[good] = vals[name][k]
                out[key] = a
        return out


def _dilate_cells(missing: np.ndarray) -> np.ndarray:
    """Cells (between nodes i, i+1) whose 4 x 4 node stencil (i−1 … i+2) has a gap."""
    ny, nx = missing.shape
    pad = np.pad(missing, ((1, 2), (1, 2)), constant_values=False)
    bad = np.zeros((ny - 1, nx - 1), dtype=bool)
    for dj in range(4):
        for di in range(4):
            bad |= pad[dj:dj + ny - 1, di:di + nx - 1]
    return bad


def _fill_missing(a: np.ndarray, missing: np.ndarray) -> np.ndarray:
    """Fill gaps with the nearest valid value (for the spline fit only; masked later)."""
    if not missing.any():
        return a
    from scipy.ndimage import distance_transform_edt

    _, (iy, ix) = distance_transform_edt(missing, return_indices=True)
    return a[iy, ix]


def _cubic_basis(t: np.ndarray, u: np.ndarray, span=None):
    """Span index, the 4 cubic B-spline values and their first derivatives at ``u``.

    Cox–de Boor recursion (Piegl & Tiller A2.2), vectorised over the points; the
    derivatives from the quadratic basis of the same span:
    N′_{i,3} = 3 [N_{i,2}/(t_{i+3} − t_i) − N_{i+1,2}/(t_{i+4} − t_{i+1})].
    """
    k = 3
    if span is None:
        span = np.clip(np.searchsorted(t, u, side="right") - 1, k, t.size - k - 2)
    left = [None] + [u - t[span + 1 - j] for j in range(1, k + 1)]
    right = [None] + [t[span + j] - u for j in range(1, k + 1)]
    n = [np.ones_like(u)]
    quad = None
    for j in range(1, k + 1):
        saved = np.zeros_like(u)
        new = []
        for r in range(j):
            temp = n[r] / (right[r + 1] + left[j - r])
            new.append(saved + right[r + 1] * temp)
            saved = left[j - r] * temp
        new.append(saved)
        if j == k - 1:
            quad = new
        n = new
    dn = []
    for j in range(4):
        i = span - 3 + j
        a = quad[j - 1] / (t[i + 3] - t[i]) if j >= 1 else 0.0
        b = quad[j] / (t[i + 4] - t[i + 1]) if j <= 2 else 0.0
        dn.append(3.0 * (a - b))
    return span, n, dn


class _BicubicEvaluator:
    """Value and both first derivatives of several bicubic splines at once.

    Equal, to rounding, to ``RectBivariateSpline.ev`` with dx/dy = 0, 1; but the basis
    is computed once per point for all the splines on the same knots (interpolating
    splines share them; smoothing splines get their own), and each value is a 4 × 4
    contraction with the spline's own coefficients.
    """

    def __init__(self, splines: dict, x_nodes=None, y_nodes=None):
        self.groups = []          # (ty, tx, span_y, span_x, {name: coef})
        for name, sp in splines.items():
            ty, tx, c = sp.tck                              # knots along y, then x
            for g in self.groups:
                if np.array_equal(g[0], ty) and np.array_equal(g[1], tx):
                    g[4][name] = c.reshape(ty.size - 4, tx.size - 4)
                    break
            else:
                self.groups.append((ty, tx, self._spans(ty, y_nodes), self._spans(tx, x_nodes),
                                    {name: c.reshape(ty.size - 4, tx.size - 4)}))

    @staticmethod
    def _spans(t, nodes):
        """Knot span of each data cell (knots are data nodes, so a cell lies in one)."""
        if nodes is None:
            return None
        mid = 0.5 * (nodes[:-1] + nodes[1:])
        return np.clip(np.searchsorted(t, mid, side="right") - 1, 3, t.size - 5)

    def __call__(self, x: np.ndarray, y: np.ndarray, ix=None, iy=None) -> dict:
        out = {}
        for ty, tx, span_y, span_x, coefs in self.groups:
            sx = span_x[ix] if (ix is not None and span_x is not None) else None
            sy = span_y[iy] if (iy is not None and span_y is not None) else None
            sy, by, dby = _cubic_basis(ty, y, sy)
            sx, bx, dbx = _cubic_basis(tx, x, sx)
            ncol = tx.size - 4
            base = (sy - 3) * ncol + (sx - 3)        # flat index of the 4 x 4 patch corner
            for name, c in coefs.items():
                flat = c.ravel()
                val = np.zeros_like(x)
                ddx = np.zeros_like(x)
                ddy = np.zeros_like(x)
                for a in range(4):
                    row = base + a * ncol
                    gathered = [np.take(flat, row + b) for b in range(4)]
                    r_val = sum(bx[b] * gathered[b] for b in range(4))
                    r_dx = sum(dbx[b] * gathered[b] for b in range(4))
                    val += by[a] * r_val
                    ddx += by[a] * r_dx
                    ddy += dby[a] * r_val
                out[name] = (val, ddx, ddy)
        return out

