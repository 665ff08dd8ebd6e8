"""Data-quality report of a canonical field (``wakeflutter field info``)."""

from __future__ import annotations

import numpy as np
import xarray as xr

from .interpolate import InterpolatedField


def field_report(ds: xr.Dataset, source: str = "") -> dict:
    """Grid, spacing, ranges, extremes, missing fraction, the share of cells without data
    (a gap's stencil and margin, docs/theory.md §11) and continuity residual.

    The continuity residual ∂φx/∂x + ∂φy/∂y of the interpolated field is evaluated at the
    cell centres; an incompressible 2-D mean flow has it near zero, so a large value points
    at a wrong reference speed, a 3-D measurement or noise.
    """
    x, y = ds["x"].values, ds["y"].values
    px, py = ds["phi_x"].values, ds["phi_y"].values
    finite = np.isfinite(px) & np.isfinite(py)
    j, i = np.unravel_index(np.nanargmin(np.where(finite, px, np.nan)), px.shape)
    jy, iy = np.unravel_index(np.nanargmax(np.where(finite, np.abs(py), np.nan)), py.shape)
    field = InterpolatedField(ds, source=source)
    xc = 0.5 * (x[:-1] + x[1:])
    yc = 0.5 * (y[:-1] + y[1:])
    gx, gy = np.meshgrid(xc, yc)
    f = field.evaluate(gx, gy)
    div = f["dphi_x_dx"] + f["dphi_y_dy"]
    grad = np.sqrt(f["dphi_x_dx"] ** 2 + f["dphi_x_dy"] ** 2 + f["dphi_y_dx"] ** 2
                   + f["dphi_y_dy"] ** 2)
    dx, dy = np.diff(x), np.diff(y)
    return {
        "source": source,
        "grid": [int(y.size), int(x.size)],
        "x_range": [float(x[0]), float(x[-1])],
        "y_range": [float(y[0]), float(y[-1])],
        "spacing": [float(np.median(dx)), float(np.median(dy))],
        "uniform_spacing": bool(np.allclose(dx, dx[0], rtol=1e-6)
                                and np.allclose(dy, dy[0], rtol=1e-6)),
        "phi_x_min": {"value": float(px[j, i]), "x": float(x[i]), "y": float(y[j])},
        "phi_y_abs_max": {"value": float(abs(py[jy, iy])), "x": float(x[iy]),
                          "y": float(y[jy])},
        "missing_fraction": float(1 - finite.mean()),
        "no_data_cell_fraction": float(field.no_data_cells.mean()),
        "continuity_residual_rms": float(np.sqrt(np.nanmean(div**2))),
        "continuity_residual_max": float(np.nanmax(np.abs(div))),
        "gradient_rms": float(np.sqrt(np.nanmean(grad**2))),
        "format": str(ds.attrs.get("source_format", "")),
        "reader": str(ds.attrs.get("source_reader", "")),
        "columns": str(ds.attrs.get("source_columns", "")),
        "masked_samples": int(ds.attrs.get("masked_samples", 0)),
        "filled_nodes": int(ds.attrs.get("filled_nodes", 0)),
        "fill_method": str(ds.attrs.get("fill_method", "")),
        "diameter": float(ds.attrs.get("diameter", np.nan)),
        "reference_speed": float(ds.attrs.get("reference_speed", np.nan)),
        "regridded_from_points": int(ds.attrs.get("regridded_from_points", 0)),
        "regrid_error_rms": float(ds.attrs.get("regrid_error_rms", np.nan)),
        "regrid_error_max": float(ds.attrs.get("regrid_error_max", np.nan)),
        "regrid_error_samples": int(ds.attrs.get("regrid_error_samples", 0)),
    }


def format_report(r: dict) -> str:
    """Readable lines of :func:`field_report`."""
    regridded = [] if not r.get("regridded_from_points") else [
        f"regridded        from {r['regridded_from_points']} points (local cubic); "
        + (f"|d phi| at {r['regrid_error_samples']} held-out samples: rms "
           f"{r['regrid_error_rms']:.2g}, max {r['regrid_error_max']:.2g}"
           if r.get("regrid_error_samples") else "error not estimated")]
    return "\n".join([
        f"field            {r['source']}",
        f"format           {r['format'] or 'canonical dataset'}"
        + (f" ({r['columns']})" if r['columns'] else ""),
        f"reader           {r['reader'] or '-'}",
        f"grid             {r['grid'][0]} (y) x {r['grid'][1]} (x)"
        f"{'' if r['uniform_spacing'] else ', non-uniform spacing'}",
        f"x range          {r['x_range'][0]:g} .. {r['x_range'][1]:g} D",
        f"y range          {r['y_range'][0]:g} .. {r['y_range'][1]:g} D",
        f"spacing          dx = {r['spacing'][0]:.4g} D, dy = {r['spacing'][1]:.4g} D (median)",
        f"min phi_x        {r['phi_x_min']['value']:.4g} at x = {r['phi_x_min']['x']:g}, "
        f"y = {r['phi_x_min']['y']:g} D",
        f"max |phi_y|      {r['phi_y_abs_max']['value']:.4g} at x = {r['phi_y_abs_max']['x']:g},"
        f" y = {r['phi_y_abs_max']['y']:g} D",
        f"missing          {100 * r['missing_fraction']:.2f} % ({r['masked_samples']} "
        f"sample(s) marked invalid in the file; {r['filled_nodes']} small-gap node(s) "
        f"filled{' (fill off)' if r['fill_method'].startswith('none') else ''})",
        f"no data          {100 * r['no_data_cell_fraction']:.2f} % of the cells (gaps, "
        "their stencils and the margin where filled values weigh > 1e-3)",
        f"continuity       d(phi_x)/dx + d(phi_y)/dy: rms {r['continuity_residual_rms']:.3g}, "
        f"max {r['continuity_residual_max']:.3g} per D (gradient rms "
        f"{r['gradient_rms']:.3g} per D)",
        f"diameter         {_known(r['diameter'], 'm')}, reference speed "
        f"{_known(r['reference_speed'], 'm/s')}",
        *regridded,
    ])


def _known(value, unit: str) -> str:
    """A number with its unit, or "unknown" (the file does not say it: NaN)."""
    return f"{value:g} {unit}" if value is not None and np.isfinite(value) else "unknown"
