"""The wake sanity check every reader ends with (``check=True``): φx beyond what a wake
holds is warned about; a field whose outer rows are not near the free stream is refused
(a reference speed or velocity unit off by a factor of 2 or more)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import xarray as xr

from ..errors import FieldError

#: φx outside this range is warned about (reversed flow beyond -1, a speed-up beyond 1.5)
PHI_X_RANGE = (-1.0, 1.5)

#: the band the median |φ| on a field's outermost cross-stream rows must lie in: a wake's
#: edge is the free stream, φ ≈ 1 (blockage adds a few %, the flow beside a body's
#: shoulder up to ~1.5); a value outside (0.1 for a reference speed 10 × too large, 1/V0
#: for velocities in φ labelled m/s) is a unit or reference-speed mistake
EDGE_PHI_RANGE = (0.5, 2.0)


def edge_speed_ratio(phi_x, phi_y, y) -> tuple[float, float, float]:
    """The median |φ| on the outermost cross-stream rows (y at or beyond the 2 % and 98 %
    quantiles of the finite samples' y, as ``reference_speed = "auto"`` takes them), and
    those two y [D]."""
    speed = np.hypot(phi_x, phi_y)
    y = np.broadcast_to(y, speed.shape)
    finite = np.isfinite(speed)
    lo, hi = np.quantile(y[finite], [0.02, 0.98])
    edge = finite & ((y <= lo) | (y >= hi))
    return float(np.median(speed[edge])), float(lo), float(hi)


def check_wake(ds: xr.Dataset, where: str) -> None:
    """Warn about φ values that make no sense for a wake (count and first location); refuse
    a field whose outer rows are not near the free stream (:data:`EDGE_PHI_RANGE`)."""
    px = ds["phi_x"].values
    bad = np.isfinite(px) & ((px > PHI_X_RANGE[1]) | (px < PHI_X_RANGE[0]))
    if bad.any():
        j, i = np.argwhere(bad)[0]
        warnings.warn(
            f"{where}: {int(bad.sum())} value(s) of phi_x outside [{PHI_X_RANGE[0]}, "
            f"{PHI_X_RANGE[1]}], first at x = {ds.x.values[i]:g} D, y = {ds.y.values[j]:g} D "
            f"(phi_x = {px[j, i]:g}): is reference_speed right?", stacklevel=3)
    if ds.sizes.get("y", 0) < 2 or not np.isfinite(px).any():
        return
    ratio, lo, hi = edge_speed_ratio(px, ds["phi_y"].values, ds["y"].values[:, None])
    if EDGE_PHI_RANGE[0] <= ratio <= EDGE_PHI_RANGE[1]:
        return
    rs = ds.attrs.get("reference_speed")
    known = isinstance(rs, int | float | np.number) and math.isfinite(rs)
    used = (f"reference_speed = {float(rs):g} m s-1 (the rows' own speed: "
            f"{ratio * float(rs):.4g} m s-1)" if known
            else "velocities already phi (no reference speed)")
    raise FieldError(
        f"{where}: the median |phi| on the outermost cross-stream rows (y <= {lo:g} D and "
        f"y >= {hi:g} D) is {ratio:.4g} with {used}, outside [{EDGE_PHI_RANGE[0]:g}, "
        f"{EDGE_PHI_RANGE[1]:g}], but a wake's edge is near the free stream (phi = 1). Check "
        "the unit of the velocities (already phi, or mm/s or km/h, labelled m/s?) and "
        "reference_speed (the free stream [m s-1]; 'auto' estimates it from these rows). "
        "Only a window lying entirely inside a wake has edges this far off: for one, set "
        "[field] check = false (field commands: --no-check)")
