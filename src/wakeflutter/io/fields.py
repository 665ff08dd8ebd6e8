"""Flow fields: the public entry points ``read_field``, ``open_field``, ``write_field``.

Every reader returns the *canonical field*: an :class:`xarray.Dataset` with ``phi_x``,
``phi_y`` [1] on dims (y, x), coordinates in D (diameters of the wake-making body) and
increasing, CF attributes, and global ``diameter`` [m], ``reference_speed`` [m s-1],
``origin`` (source coordinates of the body centre), ``source``, ``source_format``,
``reader``, ``history``, and the counts ``masked_samples``, ``filled_nodes``,
``missing_nodes``.

The readers live in :mod:`wakeflutter.io.readers` (one module per format family behind a
table), the way samples become the canonical grid in :mod:`wakeflutter.io.gridding`, the
interpolator in :mod:`wakeflutter.io.interpolate`; this module keeps the public names.
"""

from __future__ import annotations

import math
from pathlib import Path

import xarray as xr

from .cf import cf_globals, write_cf
from .gridding import (  # noqa: F401  (public names kept here)
    LENGTH_UNITS,
    PHI_X_RANGE,
    SPEED_UNITS,
    canonical_field,
    check_wake,
    points_to_field,
    sample_force_field,
)
from .interpolate import InterpolatedField
from .readers import choose
from .readers import read as _read
from .readers.netcdf import read_netcdf_field  # noqa: F401
from .readers.text import (
    read_text_field,  # noqa: F401
    stated_length_unit,
)
from .regrid import regrid  # noqa: F401  (public name kept here)
from .units import length_key

#: the two half-window mean fields a ``--time-mean`` import writes (io/statistics.py)
HALF_VARIABLES = ("phi_x_half1", "phi_y_half1", "phi_x_half2", "phi_y_half2")


def read_field(path, **options) -> xr.Dataset:
    """Read a measured or computed flow field into the canonical form.

    Parameters
    ----------
    path : str or Path
        A netCDF file, a text table (CSV/TSV, ParaView CSV, Fluent ASCII, PIVlab, DaVis),
        a VTK-family file (.vtk, .vtr, .vts, .vtu, .vtm, .pvd), a Tecplot ASCII file, an
        EnSight Gold case (.case), a DaVis vector field (.vc7, a one-field .set), or an
        OpenFOAM case folder. The format is detected from the name and the first bytes
        (:mod:`wakeflutter.io.readers`); docs/inputs.md describes each.
    diameter : float, optional
        D [m] of the wake-making body (required when the lengths are dimensional and the
        file does not say it).
    origin : (float, float), optional
        Centre of the body in source coordinates (source length units); default (0, 0).
    length_unit : {"m", "mm", "cm", "D"}, optional
        Unit of the source coordinates when the file does not say it.
    reference_speed : float or "auto", optional
        V0 [m s-1] to turn velocities into φ; "auto" estimates it from the outer edge of
        the data (with a warning). Not needed for dimensionless data.
    x_variable, y_variable, u_variable, v_variable, valid_variable : str, optional
        Names of the coordinate, velocity and validity variables or columns.
    time_mean : bool
        Average over a time dimension (netCDF).
    grid : {"auto", "regular", "scattered"}
        How to treat point data: detect a grid (to rounding), insist on one, or regrid.
    spacing : float or (float, float), optional
        Regridding spacing [D] (default: from the data).
    region : (x0, x1, y0, y1), optional
        Region [D] kept (a grid is cropped, scattered points regridded onto it).
    z_plane : float, optional
        z (source units) of the plane to take from 3-D data (the nearest level, which
        must be a layer spanning the points' x and y ranges).
    time : str, optional
        OpenFOAM time folder (default the latest holding the field), or a time value of
        a transient EnSight case (default its last).
    field_name : str, optional
        OpenFOAM vector field (default ``UMean``), VTK array or EnSight variable.
    flow_direction : float, optional
        Direction [deg] of the free stream in the file's frame, counter-clockwise from +x
        with y up; the field is turned so that the stream runs along +x.
    fill : bool
        Fill small gaps (holes of at most 4 nodes inside the grid, harmonic inpainting;
        default True); the count is in the ``filled_nodes`` attribute.
    fill_value : float, optional
        A value of the velocities meaning "no data".
    check : bool
        Warn about values that make no sense for a wake (default True).

    Returns
    -------
    xarray.Dataset
        The canonical field.

    Raises
    ------
    FieldError
        With the file, the format detected and what was expected and found; also for an
        unknown option or one that does not apply to the format.
    """
    return _read(Path(path), **options)


def open_field(path_or_dataset, **options) -> InterpolatedField:
    """An interpolating field (``evaluate(x, y)``) from a file or canonical dataset.

    ``smoothing`` (noise standard deviation of φ, default 0: interpolation) is passed to
    :class:`InterpolatedField`; the other options to :func:`read_field`.
    """
    smoothing = options.pop("smoothing", None)
    variables = options.pop("variables", ("phi_x", "phi_y"))
    if isinstance(path_or_dataset, xr.Dataset):
        ds = path_or_dataset
        source = ds.attrs.get("source", "<dataset>")
    else:
        ds = read_field(path_or_dataset, **options)
        source = str(path_or_dataset)
    return InterpolatedField(ds, smoothing=smoothing, source=source, variables=variables)


def open_force_field(path, diameter: float, *, prefer_file: bool = False
                     ) -> InterpolatedField:
    """The force coefficients of the force-field route (``drag_coefficient``,
    ``lift_coefficient`` on x, y): coordinates in D, or, where the file states a length
    (a netCDF x's ``units``, a table's ``x [mm]`` header: m, mm, cm), divided by
    ``diameter`` [m] of the wake-making body (the study's D: ``[field] diameter``, else
    the conductor's), as the field readers do. With ``prefer_file`` a netCDF file's own
    ``diameter`` attribute [m], where it has one, is that length instead (as a velocity
    field's is without ``[field] diameter``)."""
    opts = {"u_variable": "drag_coefficient", "v_variable": "lift_coefficient",
            "check": False}
    stated, own = _stated_x_unit(path)
    if stated and LENGTH_UNITS[length_key(stated, f"{path} (the force field's x, y)")]:
        own = own if prefer_file and own is not None and math.isfinite(own) else None
        return open_field(path, diameter=diameter if own is None else own, **opts)
    return open_field(path, length_unit="D", **opts)


def _stated_x_unit(path) -> tuple[str | None, float | None]:
    """The length unit a netCDF file's x (its ``units``) or a table's x, y headers state
    (None when none is stated, and for other formats), and a netCDF file's ``diameter``
    attribute [m] (None without one)."""
    if choose(Path(path)).name == "text":
        return stated_length_unit(path), None
    try:
        with xr.open_dataset(path) as raw:
            own = raw.attrs.get("diameter")
            try:
                own = float(own) if own is not None else None
            except (TypeError, ValueError):
                own = None      # (the reader names an unreadable attribute)
            unit = raw["x"].attrs.get("units") if "x" in raw.variables else None
            return (str(unit).strip() if unit is not None else None), own
    except (OSError, ValueError, KeyError):
        return None, None


def write_field(ds: xr.Dataset, path) -> Path:
    """Write a canonical field to netCDF-4 with compression, atomically."""
    path = Path(path)
    ds = cf_globals(ds.copy(), title="wakeflutter canonical flow field")
    write_cf(ds, path, nan_fill=[v for v in ("phi_x", "phi_y", "drag_coefficient",
                                            "lift_coefficient", *HALF_VARIABLES) if v in ds])
    return path
