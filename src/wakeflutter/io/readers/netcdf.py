"""netCDF fields (NETCDF3 classic or NETCDF4/HDF5) on a regular grid."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import xarray as xr

from ...errors import FieldError, FieldOptionError
from ..cdfheader import check_classic_header
from ..gridding import normalise_grid
from ..names import U_NAMES, U_STANDARD, V_NAMES, V_STANDARD, X_NAMES, Y_NAMES
from ..regrid import REGRID_KEYS
from ..units import common_unit, length_unit_of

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
                      flow_direction=None, fill=True, fill_value=None) -> xr.Dataset:
    """Read a gridded field from netCDF (see :func:`read_field` for the options)."""
    path = Path(path)
    where = str(path)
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
        if time_mean and not any(ua.sizes[d] > 1 for d in ua.dims if d not in (xdim, ydim)):
            raise FieldOptionError(f"{where}: time_mean (--time-mean) has no effect: {us} has "
                                   f"no dimension besides {ydim}, {xdim} to average (one "
                                   "field, not a time series); drop it")
        try:
            fluct = _fluctuations(ua, va, xdim, ydim) if time_mean else None
            ua, va = (_reduce_dims(a, xdim, ydim, time_mean, where) for a in (ua, va))
            u = ua.transpose(ydim, xdim).values.astype(float)
            v = va.transpose(ydim, xdim).values.astype(float)
        except (ValueError, TypeError, IndexError, KeyError, RuntimeError, OSError) as exc:
            raise FieldError(f"{path}: cannot read {us}, {vs} ({type(exc).__name__}: "
                             f"{str(exc)[:160]})") from None
        xv = raw[xs].values.astype(float)
        yv = raw[ys].values.astype(float)
        attrs = dict(raw.attrs)
        lunit, vunit = stated_units(raw, (xs, ys), (ua, va), length_unit, where)
        names = (us, vs)
    lunit, diameter, d_attr = length_scale(where, (xs, ys), lunit, diameter, attrs)
    ds = normalise_grid(xv, yv, u, v, where=where, diameter=diameter, origin=origin,
                         length_unit=lunit, velocity_unit=vunit, names=names,
                         reference_speed=reference_speed,
                         attrs_speed=_attr_float(attrs.get("reference_speed")),
                         origin_attr=attrs.get("origin"), check=check,
                         flow_direction=flow_direction, fill=fill, fill_value=fill_value,
                         fluctuations=fluct)
    # keep the file's own description and provenance, and add this step to its history
    for key in ("title", "source", "institution", "references", "comment"):
        if attrs.get(key):
            ds.attrs[key] = attrs[key]
    if attrs.get("history"):
        ds.attrs["history"] = f"{attrs['history']}\n{ds.attrs['history']}"
    # a file written by an earlier import carries that import's counts: the samples it
    # masked and the nodes it filled are finite or NaN now, so this read cannot see them
    for key in ("masked_samples", "filled_nodes"):
        earlier = _attr_float(attrs.get(key))
        if earlier is not None and earlier > 0:
            ds.attrs[key] = int(ds.attrs.get(key, 0)) + int(earlier)
    # and its regridding of scattered samples, with the held-out error (`field info`)
    for key in ("regridded_from_points", *REGRID_KEYS):
        if key in attrs:
            ds.attrs[key] = attrs[key]
    if d_attr is not None and diameter != d_attr:
        ds.attrs["source_diameter"] = d_attr
    return ds


def length_scale(where, coords, lunit, diameter, attrs):
    """The length unit and diameter [m] a netCDF field or series is read with, and the
    file's own ``diameter`` attribute: coordinates stating ``1`` are in D unless a
    diameter is given; coordinates stating no unit next to a diameter (given, or the
    file's) are refused (:func:`ambiguous_length`); the given diameter wins over the
    file's."""
    if lunit == "1" and diameter is None:
        lunit = "D"
    d_attr = _attr_float(attrs.get("diameter"))
    if lunit is None and (diameter is not None or d_attr is not None):
        raise FieldError(ambiguous_length(where, coords, diameter, d_attr))
    return lunit, (diameter if diameter is not None else d_attr), d_attr


def ambiguous_length(where, coords, diameter, d_attr) -> str:
    """The message for coordinates without a units attribute next to a diameter: a
    number in D and one in metres look alike (x = 10 is 10 D, or 356 D for D = 28.1 mm),
    so neither is assumed."""
    d = (f"a diameter of {diameter:g} m (--diameter; in a case [field] diameter)"
         if diameter is not None else f"the file's diameter attribute ({d_attr:g} m)")
    names = " and ".join(coords)
    return (f"{where}: the coordinates {names} have no units attribute, so with {d} they "
            "could be metres or diameters; give them a units attribute ('1' or 'D' for "
            "diameters, 'm', 'mm' or 'cm'), or give --length-unit (m, mm, cm or D; in a "
            "case [field] length_unit)")


def stated_units(raw, coords, velocities, length_unit, where):
    """The length unit (``length_unit``, or the one x and y state) and the velocity unit
    (the one u and v state) of a netCDF field; two different ones refused."""
    stated = common_unit({c: raw[c].attrs.get("units") for c in coords}, where, "length")
    lunit = length_unit_of(length_unit, stated, where, ", ".join(coords))
    vunit = common_unit({a.name: a.attrs.get("units") for a in velocities}, where, "velocity")
    return lunit, vunit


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


def _fluctuations(ua, va, xdim, ydim):
    """Over the one dimension of length > 1 besides (y, x) — the time series — the rms of
    u and v about their means and their covariance (population, ddof = 0), on (y, x);
    None when there is no such dimension."""
    extra = [d for d in ua.dims if d not in (xdim, ydim) and ua.sizes[d] > 1]
    if len(extra) != 1 or extra[0] not in va.dims:
        return None
    t = extra[0]
    with np.errstate(invalid="ignore"):
        u = ua.transpose(t, ydim, xdim, ...).values.astype(float).reshape(
            ua.sizes[t], ua.sizes[ydim], ua.sizes[xdim])
        v = va.transpose(t, ydim, xdim, ...).values.astype(float).reshape(u.shape)
        du, dv = u - np.nanmean(u, axis=0), v - np.nanmean(v, axis=0)
        return {"u_rms": np.sqrt(np.nanmean(du**2, axis=0)),
                "v_rms": np.sqrt(np.nanmean(dv**2, axis=0)),
                "uv_cov": np.nanmean(du * dv, axis=0), "samples": int(ua.sizes[t]),
                "dimension": str(t)}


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
                             f"{a.sizes[d]} besides {ydim}, {xdim}; average over it with "
                             "time_mean=True (CLI: --time-mean), or select one slice first")
    return a




NAME = "netcdf"


def guess_can_open(path: Path, head: bytes) -> bool:
    """netCDF-3 (``CDF``) or HDF5 (netCDF-4) magic bytes; a ``.nc`` name that is neither
    is an error here rather than a text table."""
    if head[:3] == b"CDF" or head[:4] == b"\x89HDF":
        return True
    if path.suffix.lower() in (".nc", ".nc4", ".cdf", ".netcdf"):
        raise FieldError(f"{path}: named like netCDF but is not a netCDF-3 or HDF5/netCDF-4 "
                         f"file (starts with {head[:4]!r})")
    return False
