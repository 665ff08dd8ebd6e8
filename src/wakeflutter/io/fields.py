"""Flow-field importers: netCDF, CSV / whitespace text, OpenFOAM case folders.

Every reader returns the *canonical field*: an :class:`xarray.Dataset` with ``phi_x``,
``phi_y`` [1] on dims (y, x), coordinates in D (diameters of the wake-making body) and
increasing, CF attributes, and global ``diameter`` [m], ``reference_speed`` [m s-1],
``origin`` (source coordinates of the body centre), ``source``, ``history``.

:func:`read_field` picks the reader by what the path is; :func:`open_field` wraps the
canonical field in an :class:`InterpolatedField` that answers ``evaluate(x, y)`` like the
analytic fields.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from .._version import __version__
from ..errors import FieldError
from .atomic import atomic_path

LENGTH_UNITS = {"m": 1.0, "metre": 1.0, "meter": 1.0, "meters": 1.0, "metres": 1.0,
                "mm": 1e-3, "millimetre": 1e-3, "millimeter": 1e-3, "cm": 1e-2, "D": None,
                "d": None, "diameter": None, "diameters": None, "1": None}
SPEED_UNITS = {"m s-1": 1.0, "m/s": 1.0, "m s^-1": 1.0, "ms-1": 1.0, "m.s-1": 1.0,
               "mm/s": 1e-3, "mm s-1": 1e-3, "cm/s": 1e-2, "1": None, "": None, "-": None}
X_NAMES = ("x", "X", "xc", "x_coordinate", "Points:0", "Points_0", "points_0", "ccx", "Cx",
           "C:0", "C_0", "coord_x", "x_D")
Y_NAMES = ("y", "Y", "yc", "y_coordinate", "Points:1", "Points_1", "points_1", "ccy", "Cy",
           "C:1", "C_1", "coord_y", "y_D")
Z_NAMES = ("z", "Z", "zc", "Points:2", "Points_2", "points_2", "ccz", "Cz", "C:2", "C_2")
U_NAMES = ("phi_x", "u", "U", "Ux", "U_x", "U:0", "U_0", "UMean_0", "UMean:0", "UMean_x",
           "UMeanx", "velocity_n", "vx", "Vx", "u_mean", "U_mean", "velocity_x", "VelocityX")
V_NAMES = ("phi_y", "v", "V", "Uy", "U_y", "U:1", "U_1", "UMean_1", "UMean:1", "UMean_y",
           "UMeany", "velocity_s", "vy", "Vy", "v_mean", "V_mean", "velocity_y", "VelocityY")
U_STANDARD = ("x_wind", "sea_water_x_velocity", "eastward_wind", "eastward_sea_water_velocity",
              "x_velocity")
V_STANDARD = ("y_wind", "sea_water_y_velocity", "northward_wind",
              "northward_sea_water_velocity", "y_velocity")
# wake sanity: outside these φx is not a wake of a body in a free stream
PHI_X_RANGE = (-1.0, 1.5)


# --- canonical form --------------------------------------------------------------------


def canonical_field(x, y, phi_x, phi_y, *, diameter, reference_speed, origin=(0.0, 0.0),
                    source="", title="", history_line=None) -> xr.Dataset:
    """Assemble the canonical field from 1-D coordinates [D] and (y, x) arrays of φ."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    phi_x = np.asarray(phi_x, dtype=float)
    phi_y = np.asarray(phi_y, dtype=float)
    if x.size >= 2 and x[0] > x[-1]:
        x, phi_x, phi_y = x[::-1], phi_x[:, ::-1], phi_y[:, ::-1]
    if y.size >= 2 and y[0] > y[-1]:
        y, phi_x, phi_y = y[::-1], phi_x[::-1], phi_y[::-1]
    for name, c in (("x", x), ("y", y)):
        if c.size < 4:
            raise FieldError(f"{source}: the grid has {c.size} distinct {name} value(s); "
                             "bicubic interpolation with gradients needs at least 4 along "
                             "each axis")
        if not np.all(np.diff(c) > 0):
            i = int(np.flatnonzero(np.diff(c) <= 0)[0])
            raise FieldError(f"{source}: {name} coordinates are not monotonic "
                             f"(at index {i}: {c[i]:g} then {c[i + 1]:g})")
    history = history_line or _history_line()
    ds = xr.Dataset(
        {
            "phi_x": (("y", "x"), phi_x, {"units": "1", "long_name":
                                          "mean streamwise velocity over free-stream speed"}),
            "phi_y": (("y", "x"), phi_y, {"units": "1", "long_name":
                                          "mean cross-stream velocity over free-stream speed"}),
        },
        coords={
            "x": ("x", x, {"units": "1", "long_name": "streamwise position over diameter D",
                           "axis": "X"}),
            "y": ("y", y, {"units": "1", "long_name": "cross-stream position over diameter D",
                           "axis": "Y"}),
        },
        attrs={
            "Conventions": "CF-1.10",
            "title": title or "wakeflutter canonical flow field",
            "source": source,
            "history": history,
            "diameter": float(diameter) if diameter is not None else np.nan,
            "diameter_units": "m",
            "reference_speed": float(reference_speed) if reference_speed is not None
            else np.nan,
            "reference_speed_units": "m s-1",
            "origin": np.asarray(origin, dtype=float),
            "wakeflutter_version": __version__,
        },
    )
    return ds


def _history_line(command=None):
    now = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    cmd = command or " ".join(Path(sys.argv[0]).name.split() + sys.argv[1:])
    return f"{now}: wakeflutter {__version__}: {cmd}"


def sample_force_field(forces, x, y, *, diameter: float, source: str = "") -> xr.Dataset:
    """Gridded force-field data (``drag_coefficient``, ``lift_coefficient`` on (y, x) in D)
    sampled from a force-coefficient field such as ``CircularForceField`` — Price-type
    data made from any φ field, for the ``force-field`` route."""
    gx, gy = np.meshgrid(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    c = forces.evaluate(gx, gy)
    ds = canonical_field(x, y, c["drag"], c["lift"], diameter=diameter, reference_speed=1.0,
                         source=source or "sampled force-coefficient field")
    ds = ds.rename({"phi_x": "drag_coefficient", "phi_y": "lift_coefficient"})
    for v, long in (("drag_coefficient", "drag force over free-stream dynamic pressure times b"),
                    ("lift_coefficient", "lift force over free-stream dynamic pressure times b")):
        ds[v].attrs = {"units": "1", "long_name": long}
    return ds


def write_field(ds: xr.Dataset, path) -> Path:
    """Write a canonical field to netCDF-4 with compression, atomically."""
    path = Path(path)
    encoding = {v: {"zlib": True, "complevel": 4, "_FillValue": np.nan}
                for v in ("phi_x", "phi_y") if v in ds}
    for v in ("drag_coefficient", "lift_coefficient"):
        if v in ds:
            encoding[v] = {"zlib": True, "complevel": 4, "_FillValue": np.nan}
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, format="NETCDF4", engine="netcdf4", encoding=encoding)
    return path


# --- dispatch ---------------------------------------------------------------------------


def read_field(path, **options) -> xr.Dataset:
    """Read a measured or computed flow field into the canonical form.

    Parameters
    ----------
    path : str or Path
        A netCDF file (NETCDF3 or NETCDF4), a CSV / whitespace text file (one point per
        row), or an OpenFOAM case folder.
    diameter : float, optional
        D [m] of the wake-making body (required when the lengths are dimensional and the
        file does not say it).
    origin : (float, float), optional
        Centre of the body in source coordinates (source length units); default (0, 0).
    length_unit : {"m", "mm", "D"}, optional
        Unit of the source coordinates when the file does not say it.
    reference_speed : float or "auto", optional
        V0 [m s-1] to turn velocities into φ; "auto" estimates it from the outer edge of
        the data (with a warning). Not needed for dimensionless data.
    x_variable, y_variable, u_variable, v_variable : str, optional
        Names of the coordinate and velocity variables or columns.
    time_mean : bool
        Average over a time dimension (netCDF).
    grid : {"auto", "regular", "scattered"}
        How to treat point data (CSV, OpenFOAM): detect, insist on a grid, or regrid.
    spacing : float or (float, float), optional
        Regridding spacing [D] (default: from the data).
    region : (x0, x1, y0, y1), optional
        Regridding region [D] (default: the data's bounding box).
    time : str, optional
        OpenFOAM time folder (default the latest).
    field_name : str
        OpenFOAM vector field (default ``UMean``).
    check : bool
        Warn about values that make no sense for a wake (default True).

    Returns
    -------
    xarray.Dataset
        The canonical field.

    Raises
    ------
    FieldError
        With the file and what was expected and found.
    """
    path = Path(path)
    if not path.exists():
        raise FieldError(f"{path}: no such file or folder")
    if path.is_dir():
        from .openfoam import read_openfoam

        return read_openfoam(path, **options)
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise FieldError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if not head:
        raise FieldError(f"{path}: the file is empty")
    if head[:3] == b"CDF" or head[:4] == b"\x89HDF":
        return read_netcdf_field(path, **options)
    if path.suffix.lower() in (".nc", ".nc4", ".cdf", ".netcdf"):
        raise FieldError(f"{path}: named like netCDF but is not a netCDF-3 or HDF5/netCDF-4 "
                         f"file (starts with {head[:4]!r})")
    return read_text_field(path, **options)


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


# --- normalisation shared by the readers ---------------------------------------------------


def _parse_unit(name: str) -> tuple[str, str | None]:
    """Split 'x [mm]' / 'x (mm)' / 'x_mm' style headers into (name, unit)."""
    m = re.match(r"^\s*(.*?)\s*[\[\(]\s*([^\]\)]*)\s*[\]\)]\s*$", name)
    if m:
        return m.group(1), m.group(2)
    return name.strip(), None


def _length_scale(unit, *, diameter, where):
    """Factor turning source lengths into D, and the diameter [m] used."""
    if unit is None:
        unit = "m" if diameter is not None else None
    if unit is None:
        raise FieldError(f"{where}: the coordinates carry no unit; give length_unit "
                         "(m, mm or D) and, for m or mm, diameter [m]")
    key = unit.strip()
    if key not in LENGTH_UNITS:
        raise FieldError(f"{where}: unknown length unit '{unit}' (expected one of m, mm, cm, D)")
    metres = LENGTH_UNITS[key]
    if metres is None:
        return 1.0, diameter
    if diameter is None:
        raise FieldError(f"{where}: coordinates are in {unit}; give diameter [m] of the "
                         "wake-making body (or length_unit = 'D')")
    return metres / float(diameter), diameter


def _velocity_scale(unit, names, reference_speed, attrs_speed, where, u, v, x, y):
    """Factor turning source velocities into φ, and the reference speed used."""
    dimensionless = unit in ("1", "-") or (unit is None and names[0].startswith("phi"))
    if unit is not None and unit not in SPEED_UNITS:
        raise FieldError(f"{where}: unknown velocity unit '{unit}' (expected m s-1, m/s, "
                         "mm/s or 1 for φ)")
    to_ms = SPEED_UNITS.get(unit, 1.0) if unit else 1.0
    if dimensionless:
        rs = reference_speed if isinstance(reference_speed, int | float) else attrs_speed
        return 1.0, rs
    if reference_speed is None:
        reference_speed = attrs_speed
    if reference_speed is None or (isinstance(reference_speed, float)
                                   and not math.isfinite(reference_speed)):
        raise FieldError(f"{where}: velocities are dimensional ({unit or 'no unit given'}); "
                         "give reference_speed [m s-1] (or 'auto' to estimate it from the "
                         "outer edge of the data)")
    if reference_speed == "auto":
        reference_speed = _estimate_free_stream(u * to_ms, v * to_ms, x, y)
        warnings.warn(f"{where}: reference_speed estimated as {reference_speed:.6g} m s-1: "
                      "median speed on the data's two outermost cross-stream rows",
                      stacklevel=3)
    if not reference_speed > 0:
        raise FieldError(f"{where}: reference_speed must be > 0, got {reference_speed}")
    return to_ms / float(reference_speed), float(reference_speed)


def _estimate_free_stream(u, v, x, y) -> float:
    speed = np.hypot(u, v)
    y = np.broadcast_to(y, speed.shape)
    finite = np.isfinite(speed)
    if not finite.any():
        raise FieldError("cannot estimate reference_speed: no finite velocities")
    ys = y[finite]
    lo, hi = np.quantile(ys, [0.02, 0.98])
    edge = finite & ((y <= lo) | (y >= hi))
    return float(np.median(speed[edge]))


def check_wake(ds: xr.Dataset, where: str) -> None:
    """Warn about φ values that make no sense for a wake (count and first location)."""
    px = ds["phi_x"].values
    bad = np.isfinite(px) & ((px > PHI_X_RANGE[1]) | (px < PHI_X_RANGE[0]))
    if bad.any():
        j, i = np.argwhere(bad)[0]
        warnings.warn(
            f"{where}: {int(bad.sum())} value(s) of phi_x outside [{PHI_X_RANGE[0]}, "
            f"{PHI_X_RANGE[1]}], first at x = {ds.x.values[i]:g} D, y = {ds.y.values[j]:g} D "
            f"(phi_x = {px[j, i]:g}): is reference_speed right?", stacklevel=3)


# --- netCDF -------------------------------------------------------------------------------


def _find_var(ds, explicit, names, standard, axis=None, what="variable", where=""):
    if explicit:
        if explicit not in ds.variables:
            raise FieldError(f"{where}: no variable '{explicit}' ({what}); found: "
                             f"{', '.join(map(str, ds.variables))}")
        return explicit
    for name, var in ds.variables.items():
        if axis and var.attrs.get("axis", "").upper() == axis:
            return name
    for name, var in ds.variables.items():
        if var.attrs.get("standard_name") in standard:
            return name
    for n in names:
        if n in ds.variables:
            return n
    return None


def read_netcdf_field(path, *, diameter=None, origin=None, length_unit=None,
                      reference_speed=None, x_variable=None, y_variable=None,
                      u_variable=None, v_variable=None, time_mean=False, check=True,
                      **_ignored) -> xr.Dataset:
    """Read a gridded field from netCDF (see :func:`read_field` for the options)."""
    path = Path(path)
    where = str(path)
    from .cdfheader import check_classic_header

    with open(path, "rb") as fh:
        head = fh.read(1 << 20)
    if head[:3] == b"CDF":
        size = path.stat().st_size
        check_classic_header(head if size <= len(head) else path.read_bytes(), where)
    try:
        raw = xr.open_dataset(path, engine="netcdf4", mask_and_scale=True,
                              decode_times=False)
    except Exception as exc:  # netCDF4 raises OSError/RuntimeError/ValueError variously
        raise FieldError(f"{path}: cannot read as netCDF ({type(exc).__name__}: "
                         f"{str(exc)[:200]})") from None
    with raw:
        _check_declared_sizes(raw, path)
        xs = _find_var(raw, x_variable, X_NAMES, ("projection_x_coordinate",), "X",
                       "x coordinate", where)
        ys = _find_var(raw, y_variable, Y_NAMES, ("projection_y_coordinate",), "Y",
                       "y coordinate", where)
        us = _find_var(raw, u_variable, U_NAMES, U_STANDARD, None, "x velocity", where)
        vs = _find_var(raw, v_variable, V_NAMES, V_STANDARD, None, "y velocity", where)
        missing = [w for w, n in (("x coordinate", xs), ("y coordinate", ys),
                                  ("x velocity", us), ("y velocity", vs)) if n is None]
        if missing:
            raise FieldError(f"{path}: no {', '.join(missing)} found (looked for axis / "
                             "standard_name attributes and common names); variables found: "
                             f"{', '.join(map(str, raw.variables)) or 'none'}; name them "
                             "with x_variable=, y_variable=, u_variable=, v_variable=")
        ua, va = raw[us], raw[vs]
        xdim = raw[xs].dims[0] if raw[xs].ndim == 1 else None
        ydim = raw[ys].dims[0] if raw[ys].ndim == 1 else None
        if xdim is None or ydim is None or xdim == ydim:
            raise FieldError(f"{path}: coordinates {xs}, {ys} must be 1-D on two different "
                             "dimensions (a regular grid); for point data use a CSV file")
        for a in (ua, va):
            if xdim not in a.dims or ydim not in a.dims or len(set(a.dims)) != a.ndim:
                raise FieldError(f"{path}: variable {a.name} has dimensions {a.dims}; "
                                 f"expected ({ydim}, {xdim}) (in either order, plus length-1 "
                                 "or time dimensions)")
        try:
            ua, va = (_reduce_dims(a, xdim, ydim, time_mean, where) for a in (ua, va))
            u = ua.transpose(ydim, xdim).values.astype(float)
            v = va.transpose(ydim, xdim).values.astype(float)
        except (ValueError, TypeError, IndexError, KeyError, RuntimeError, OSError) as exc:
            raise FieldError(f"{path}: cannot read {us}, {vs} ({type(exc).__name__}: "
                             f"{str(exc)[:160]})") from None
        xv = raw[xs].values.astype(float)
        yv = raw[ys].values.astype(float)
        attrs = dict(raw.attrs)
        lunit = length_unit or raw[xs].attrs.get("units")
        vunit = ua.attrs.get("units")
        names = (us, vs)
    if lunit in ("1",) and diameter is None:
        lunit = "D"
    d_attr = _attr_float(attrs.get("diameter"))
    diameter = diameter if diameter is not None else d_attr
    ds = _normalise_grid(xv, yv, u, v, where=where, diameter=diameter, origin=origin,
                         length_unit=lunit, velocity_unit=vunit, names=names,
                         reference_speed=reference_speed,
                         attrs_speed=_attr_float(attrs.get("reference_speed")),
                         origin_attr=attrs.get("origin"), check=check)
    # keep the file's own description and provenance, and add this step to its history
    for key in ("title", "source", "institution", "references", "comment"):
        if attrs.get(key):
            ds.attrs[key] = attrs[key]
    if attrs.get("history"):
        ds.attrs["history"] = f"{attrs['history']}\n{ds.attrs['history']}"
    if d_attr is not None and diameter != d_attr:
        ds.attrs["source_diameter"] = d_attr
    return ds


MAX_FIELD_VALUES = 2 * 10**8   # 1.6 GB of float64: larger grids are refused, not read


def _check_declared_sizes(raw, path: Path) -> None:
    """Refuse a header that declares more data than the file can hold (a corrupt or
    truncated classic file) or than memory should: checked before anything is read."""
    size = path.stat().st_size
    classic = path.read_bytes()[:3] == b"CDF" if size < 2**31 else False
    total = 0
    for name, var in raw.variables.items():
        n = int(np.prod(var.shape, dtype=np.int64)) if var.shape else 1
        if n > MAX_FIELD_VALUES:
            raise FieldError(f"{path}: variable {name} declares {n} values (shape "
                             f"{var.shape}), more than the {MAX_FIELD_VALUES} a field may have")
        total += n * var.dtype.itemsize
    if classic and total > size:
        raise FieldError(f"{path}: the header declares {total} bytes of data but the file has "
                         f"{size}: truncated or corrupt")


def _attr_float(v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _reduce_dims(a, xdim, ydim, time_mean, where):
    for d in list(a.dims):
        if d in (xdim, ydim):
            continue
        if a.sizes[d] == 1:
            a = a.isel({d: 0})
        elif time_mean:
            a = a.mean(d, skipna=True, keep_attrs=True)
        else:
            raise FieldError(f"{where}: variable {a.name} has dimension '{d}' of length "
                             f"{a.sizes[d]} besides {ydim}, {xdim}; pass time_mean=True to "
                             "average over it (or select one slice first)")
    return a


def _normalise_grid(x, y, u, v, *, where, diameter, origin, length_unit, velocity_unit,
                    names, reference_speed, attrs_speed=None, origin_attr=None, check=True):
    scale, diameter = _length_scale(length_unit, diameter=diameter, where=where)
    if origin is None:
        origin = (np.asarray(origin_attr, dtype=float)
                  if origin_attr is not None else np.zeros(2))
    origin = np.asarray(origin, dtype=float).ravel()
    if origin.size != 2:
        raise FieldError(f"{where}: origin must be two numbers (x, y), got {origin}")
    xd = (np.asarray(x, dtype=float) - origin[0]) * scale
    yd = (np.asarray(y, dtype=float) - origin[1]) * scale
    for name, a in (("x velocity", u), ("y velocity", v)):
        inf = np.isinf(a)
        if inf.any():
            j, i = np.argwhere(inf)[0]
            raise FieldError(f"{where}: {int(inf.sum())} infinite value(s) of the {name}, "
                             f"first at x = {x[i]:g}, y = {y[j]:g} (source units)")
    vel, rs = _velocity_scale(velocity_unit, names, reference_speed, attrs_speed, where,
                              u, v, xd[None, :], yd[:, None])
    ds = canonical_field(xd, yd, u * vel, v * vel, diameter=diameter, reference_speed=rs,
                         origin=origin, source=where)
    if check:
        check_wake(ds, where)
    return ds


# --- CSV / text -----------------------------------------------------------------------------


def read_text_field(path, *, diameter=None, origin=None, length_unit=None,
                    reference_speed=None, x_variable=None, y_variable=None, u_variable=None,
                    v_variable=None, grid="auto", spacing=None, region=None, check=True,
                    **_ignored) -> xr.Dataset:
    """Read point data, one point per row (see :func:`read_field` for the options).

    Columns are found by name (``x``, ``Points:0``, ``UMean_0``, ... with units in
    brackets accepted: ``x [mm]``); comment lines start with ``#`` (a commented header
    line, as OpenFOAM writes, is used as the header).
    """
    path = Path(path)
    where = str(path)
    table = _read_table(path)
    cols = {(_parse_unit(c)[0]): c for c in table.columns}
    units = {(_parse_unit(c)[0]): _parse_unit(c)[1] for c in table.columns}

    def pick(explicit, names, what):
        if explicit:
            if explicit in cols:
                return explicit
            if explicit in table.columns:
                return _parse_unit(explicit)[0]
            raise FieldError(f"{where}: no column '{explicit}' ({what}); columns found: "
                             f"{', '.join(map(str, table.columns))}")
        for n in names:
            if n in cols:
                return n
        lower = {k.lower(): k for k in cols}
        for n in names:
            if n.lower() in lower:
                return lower[n.lower()]
        return None

    xn = pick(x_variable, X_NAMES, "x coordinate")
    yn = pick(y_variable, Y_NAMES, "y coordinate")
    un = pick(u_variable, U_NAMES, "x velocity")
    vn = pick(v_variable, V_NAMES, "y velocity")
    missing = [w for w, n in (("x", xn), ("y", yn), ("u", un), ("v", vn)) if n is None]
    if missing:
        raise FieldError(f"{where}: no column for {', '.join(missing)}; columns found: "
                         f"{', '.join(map(str, table.columns))} (expected e.g. x, y, u, v or "
                         "Points:0, Points:1, U:0, U:1; or name them with x_variable= ...)")
    data = {}
    for key, n in (("x", xn), ("y", yn), ("u", un), ("v", vn)):
        col = table[cols[n]]
        values = _numeric(col, where, cols[n])
        data[key] = values
    zn = pick(None, Z_NAMES, "z")
    if zn is not None:
        z = _numeric(table[cols[zn]], where, cols[zn])
        zf = z[np.isfinite(z)]
        if zf.size and (zf.max() - zf.min()) > 1e-9 * max(1.0, np.abs(zf).max()):
            levels = np.unique(np.round(zf, 12))
            if levels.size > 1:
                raise FieldError(f"{where}: points lie on {levels.size} z levels "
                                 f"({levels[0]:g} to {levels[-1]:g}); a 2-D field needs one")
    lunit = length_unit or units.get(xn)
    vunit = units.get(un)
    return points_to_field(data["x"], data["y"], data["u"], data["v"], where=where,
                           diameter=diameter, origin=origin, length_unit=lunit,
                           velocity_unit=vunit, names=(un, vn), reference_speed=reference_speed,
                           grid=grid, spacing=spacing, region=region, check=check)


def _read_table(path):
    import pandas as pd

    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise FieldError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if b"\x00" in raw[:4096]:
        raise FieldError(f"{path}: binary data, not a text table (a NUL byte in the first "
                         "4 KiB)")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        try:
            text = raw.decode("latin-1")
        except UnicodeDecodeError as exc:  # pragma: no cover - latin-1 decodes anything
            raise FieldError(f"{path}: not text ({exc})") from None
    lines = text.splitlines()
    header = None
    body = []
    for line in lines:
        s = line.strip()
        if not s:
            continue
        if s.startswith("#"):
            candidate = s.lstrip("#").strip()
            if body == [] and candidate and not _looks_numeric(candidate):
                header = candidate
            continue
        if header is None and not body and not _looks_numeric(s):
            header = s
            continue
        body.append(s)
    if header is None:
        raise FieldError(f"{path}: no header line naming the columns (expected e.g. "
                         "'x,y,u,v')")
    if not body:
        raise FieldError(f"{path}: a header but no data rows")
    sep = "," if "," in header else (";" if ";" in header else r"\s+")
    names = [n.strip().strip('"') for n in re.split(sep, header.strip()) if n.strip()]
    rows = [re.split(sep, b.strip()) for b in body]
    bad = next((i for i, r in enumerate(rows) if len(r) != len(names)), None)
    if bad is not None:
        raise FieldError(f"{path}: data row {bad + 1} has {len(rows[bad])} fields, the header "
                         f"{len(names)} ({', '.join(names)})")
    if len(set(names)) != len(names):
        raise FieldError(f"{path}: duplicated column names in the header: {', '.join(names)}")
    return pd.DataFrame(rows, columns=names)


def _looks_numeric(s: str) -> bool:
    first = re.split(r"[,;\s]+", s.strip())[0]
    try:
        float(first)
    except ValueError:
        return False
    return True


def _numeric(col, where, name):
    import pandas as pd

    values = pd.to_numeric(col.str.strip().str.strip('"'), errors="coerce").to_numpy(float)
    bad = np.isnan(values) & ~col.str.strip().str.lower().isin(["nan", ""]).to_numpy()
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise FieldError(f"{where}: column '{name}', data row {i + 1}: '{col.iloc[i]}' is not "
                         f"a number ({int(bad.sum())} such cell(s))")
    return values


def points_to_field(x, y, u, v, *, where, diameter=None, origin=None, length_unit=None,
                    velocity_unit=None, names=("u", "v"), reference_speed=None, grid="auto",
                    spacing=None, region=None, check=True) -> xr.Dataset:
    """Turn point samples into the canonical grid: detect a regular grid or regrid."""
    x, y, u, v = (np.asarray(a, dtype=float) for a in (x, y, u, v))
    ok_xy = np.isfinite(x) & np.isfinite(y)
    if not ok_xy.all():
        i = int(np.flatnonzero(~ok_xy)[0])
        raise FieldError(f"{where}: data row {i + 1} has no finite x, y")
    if x.size < 16:
        raise FieldError(f"{where}: {x.size} point(s); a field needs at least 4 x 4")
    if grid not in ("auto", "regular", "scattered"):
        raise FieldError(f"{where}: grid must be auto, regular or scattered, got {grid!r}")
    x, y, u, v = _drop_duplicate_points(x, y, u, v, where)
    detected = _detect_grid(x, y, where) if grid != "scattered" else None
    if detected is None and grid == "regular":
        raise FieldError(f"{where}: the points do not form a regular grid")
    if detected is not None:
        xs, ys, ix, iy = detected
        uu = np.full((ys.size, xs.size), np.nan)
        vv = np.full((ys.size, xs.size), np.nan)
        _assign_unique(uu, vv, iy, ix, u, v, x, y, where)
        return _normalise_grid(xs, ys, uu, vv, where=where, diameter=diameter, origin=origin,
                               length_unit=length_unit, velocity_unit=velocity_unit,
                               names=names, reference_speed=reference_speed, check=check)
    # scattered: normalise coordinates and velocities first, then regrid in D
    scale, diameter = _length_scale(length_unit, diameter=diameter, where=where)
    org = np.zeros(2) if origin is None else np.asarray(origin, dtype=float).ravel()
    xd, yd = (x - org[0]) * scale, (y - org[1]) * scale
    vel, rs = _velocity_scale(velocity_unit, names, reference_speed, None, where, u, v, xd, yd)
    xs, ys, px, py = regrid(xd, yd, u * vel, v * vel, spacing=spacing, region=region,
                            where=where)
    ds = canonical_field(xs, ys, px, py, diameter=diameter, reference_speed=rs, origin=org,
                         source=where)
    ds.attrs["regridded_from_points"] = int(x.size)
    if check:
        check_wake(ds, where)
    return ds


def _cluster(values, tol):
    order = np.sort(values)
    breaks = np.flatnonzero(np.diff(order) > tol)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [order.size]])
    return np.array([order[s:e].mean() for s, e in zip(starts, ends, strict=True)])


def _detect_grid(x, y, where):
    """(xs, ys, ix, iy) when the points lie on a tensor grid; None when scattered.

    Raises when the points are *almost* a grid (as many distinct values as a grid would
    have, within a few percent of the spacing, but not exactly).
    """
    span = max(np.ptp(x), np.ptp(y), 1e-300)
    exact = 1e-9 * span
    xs, ys = _cluster(x, exact), _cluster(y, exact)
    n = x.size
    if xs.size * ys.size == n or (xs.size * ys.size >= n and xs.size * ys.size <= 1.2 * n):
        ix = np.clip(np.searchsorted(xs, x - exact), 0, xs.size - 1)
        iy = np.clip(np.searchsorted(ys, y - exact), 0, ys.size - 1)
        if np.all(np.abs(xs[ix] - x) <= exact) and np.all(np.abs(ys[iy] - y) <= exact):
            return xs, ys, ix, iy
    # almost regular? cluster with a coarse tolerance (5 % of a typical spacing)
    typical = span / max(math.sqrt(n), 1.0)
    xs2, ys2 = _cluster(x, 0.05 * typical), _cluster(y, 0.05 * typical)
    if xs2.size * ys2.size == n and xs2.size >= 4 and ys2.size >= 4:
        dev = max(np.max(np.abs(x[:, None] - xs2[None, :]).min(axis=1)),
                  np.max(np.abs(y[:, None] - ys2[None, :]).min(axis=1)))
        raise FieldError(f"{where}: the points are almost a regular {xs2.size} x {ys2.size} "
                         f"grid but off it by up to {dev:.3g} (source units); fix the "
                         "coordinates, or read them as scattered points (grid = 'scattered') "
                         "to regrid")
    return None


def _drop_duplicate_points(x, y, u, v, where):
    """Keep one of each repeated (x, y); conflicting values at the same point are an
    error naming the point and the rows."""
    order = np.lexsort((y, x))
    xs, ys = x[order], y[order]
    same = (np.diff(xs) == 0) & (np.diff(ys) == 0)
    if not same.any():
        return x, y, u, v
    first, second = order[:-1][same], order[1:][same]
    conflict = ~(np.isclose(u[first], u[second], rtol=1e-12, atol=0, equal_nan=True)
                 & np.isclose(v[first], v[second], rtol=1e-12, atol=0, equal_nan=True))
    if conflict.any():
        a, b = sorted((int(first[conflict][0]), int(second[conflict][0])))
        raise FieldError(f"{where}: {int(conflict.sum())} duplicated point(s) with conflicting "
                         f"values, first at x = {x[a]:g}, y = {y[a]:g} (data rows {a + 1} "
                         f"and {b + 1})")
    warnings.warn(f"{where}: {int(same.sum())} duplicated point(s) with equal values, kept "
                  "once", stacklevel=4)
    keep = np.ones(x.size, dtype=bool)
    keep[second] = False
    return x[keep], y[keep], u[keep], v[keep]


def _assign_unique(uu, vv, iy, ix, u, v, x, y, where):
    flat = iy * uu.shape[1] + ix
    order = np.argsort(flat, kind="stable")
    f_sorted = flat[order]
    dup = np.flatnonzero(np.diff(f_sorted) == 0)
    if dup.size:
        a, b = order[dup[0]], order[dup[0] + 1]
        conflict = [d for d in dup if not (np.allclose(u[order[d]], u[order[d + 1]],
                                                       equal_nan=True)
                                           and np.allclose(v[order[d]], v[order[d + 1]],
                                                           equal_nan=True))]
        if conflict:
            a, b = order[conflict[0]], order[conflict[0] + 1]
            raise FieldError(f"{where}: {len(conflict)} duplicated point(s) with conflicting "
                             f"values, first at x = {x[a]:g}, y = {y[a]:g} (rows {a + 1} and "
                             f"{b + 1})")
        warnings.warn(f"{where}: {dup.size} duplicated point(s) with equal values, kept once",
                      stacklevel=4)
    uu.ravel()[flat] = u
    vv.ravel()[flat] = v


def regrid(x, y, px, py, *, spacing=None, region=None, where=""):
    """Linear interpolation of scattered samples onto a regular grid [D].

    The data's own spacing is the median distance from a sample to its 4th nearest
    neighbour (h on a regular grid, ≈ 1.1/√density for random scatter); it is the default
    grid spacing, and grid nodes farther than 1.5 times it from every sample are left
    missing, never invented.
    """
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import cKDTree

    ok = np.isfinite(px) & np.isfinite(py)
    pts = np.column_stack([x[ok], y[ok]])
    if pts.shape[0] < 16:
        raise FieldError(f"{where}: only {pts.shape[0]} finite samples to regrid")
    tree = cKDTree(pts)
    nn, _ = tree.query(pts, k=5)
    own = float(np.median(nn[:, 4]))
    if spacing is None:
        dx = dy = own
    else:
        dx, dy = (float(spacing), float(spacing)) if np.isscalar(spacing) else map(float, spacing)
    if region is None:
        x0, x1, y0, y1 = x.min(), x.max(), y.min(), y.max()
    else:
        x0, x1, y0, y1 = map(float, region)
    xs = np.arange(x0, x1 + 0.5 * dx, dx)
    ys = np.arange(y0, y1 + 0.5 * dy, dy)
    if xs.size * ys.size > 5e7:
        raise FieldError(f"{where}: regridding to {xs.size} x {ys.size} nodes is too large; "
                         "give a coarser spacing")
    gx, gy = np.meshgrid(xs, ys)
    interp = LinearNDInterpolator(pts, np.column_stack([px[ok], py[ok]]))
    vals = interp(gx, gy)
    dist, _ = tree.query(np.column_stack([gx.ravel(), gy.ravel()]))
    far = (dist > 1.5 * own).reshape(gx.shape)
    vals[far] = np.nan
    return xs, ys, vals[..., 0], vals[..., 1]


# --- interpolation with gradients -------------------------------------------------------------


class InterpolatedField:
    """Bicubic-spline interpolation of a canonical field, with analytic gradients.

    ``evaluate(x, y)`` returns φ and its derivatives [per D] like the analytic fields.
    By default the spline interpolates the data exactly (FITPACK ``s = 0``); with
    ``smoothing = σ`` (noise standard deviation of φ) the smoothing factor is
    ``s = n σ²`` (n grid nodes), FITPACK's own rule for data with that noise.

    Missing nodes (NaN) are filled for the fit (by the nearest valid neighbours along
    the grid) and every query whose 4 x 4 stencil of nodes — the support of the cubic
    B-splines at that point — contains a missing node returns NaN, as does every query
    outside the grid: values are never extrapolated.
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
        self.missing = missing
        self._bad_cells = _dilate_cells(missing)
        self._splines = {}
        for v, a in arrays.items():
            filled = _fill_missing(a, missing)
            s = 0.0 if not smoothing else float(smoothing) ** 2 * a.size
            self._splines[v] = RectBivariateSpline(self.y, self.x, filled, kx=3, ky=3, s=s)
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
