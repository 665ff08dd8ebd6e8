"""The canonical field and the way point or grid samples become it.

Every reader ends here: coordinates turned into D about the body centre (units, origin,
flow direction), velocities into φ (reference speed), a regular grid recognised as that
grid (to rounding) or scattered samples regridded, validity masks made missing, small
gaps filled, and the CF-described :class:`xarray.Dataset` assembled.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import xarray as xr

from .._version import __version__
from ..errors import FieldError, FieldOptionError
from .cf import history_line as cf_history_line
from .gaps import FILL_METHOD, fill_small_gaps
from .regrid import checked_region, checked_spacing, regrid_attrs, regrid_with_error
from .units import LENGTH_UNITS, SPEED_UNITS, length_key, speed_key  # noqa: F401
from .wake_check import (  # noqa: F401  (public names kept here)
    EDGE_PHI_RANGE,
    PHI_X_RANGE,
    check_wake,
    edge_speed_ratio,
)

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
        if not np.all(np.isfinite(c)):
            raise FieldError(f"{source}: {int((~np.isfinite(c)).sum())} non-finite {name} "
                             "coordinate(s); coordinates must be finite")
        if c.size < 4:
            raise FieldError(f"{source}: the grid has {c.size} distinct {name} value(s); "
                             "bicubic interpolation with gradients needs at least 4 along "
                             "each axis")
        if not np.all(np.diff(c) > 0):
            i = int(np.flatnonzero(np.diff(c) <= 0)[0])
            raise FieldError(f"{source}: {name} coordinates are not monotonic "
                             f"(at index {i}: {c[i]:g} then {c[i + 1]:g})")
    history = history_line or cf_history_line()
    ds = xr.Dataset(
        {
            "phi_x": (("y", "x"), phi_x, {"units": "1", "long_name":
                                          "mean streamwise velocity over free-stream speed"}),
            "phi_y": (("y", "x"), phi_y, {"units": "1", "long_name":
                                          "mean cross-stream velocity over free-stream speed"}),
        },
        coords={
            "x": ("x", x, {"units": "1", "long_name": "streamwise position over diameter D"}),
            "y": ("y", y, {"units": "1", "long_name": "cross-stream position over diameter D"}),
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
            # the coordinates are already about the body centre: origin (0, 0), so that
            # reading the file again does not shift them a second time; where the centre
            # was in the source's own coordinates is kept as source_origin
            "origin": np.zeros(2),
            "source_origin": np.asarray(origin, dtype=float),
            "wakeflutter_version": __version__,
        },
    )
    return ds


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


# --- normalisation shared by the readers ---------------------------------------------------


def _length_scale(unit, *, diameter, where):
    """Factor turning source lengths into D, and the diameter [m] used."""
    if diameter is not None and not (isinstance(diameter, int | float | np.number)
                                     and math.isfinite(diameter) and diameter > 0):
        # a negative D mirrored every coordinate (x/D < 0: the map behind nothing)
        raise FieldError(f"{where}: diameter must be a finite number > 0 [m], got {diameter!r}")
    if unit is None:
        unit = "m" if diameter is not None else None
    if unit is None:
        raise FieldError(f"{where}: the coordinates carry no unit; give length_unit "
                         "(m, mm, cm or D) and, for m, mm or cm, diameter [m]")
    metres = LENGTH_UNITS[length_key(unit, where)]
    if metres is None:
        return 1.0, diameter
    if diameter is None:
        raise FieldError(f"{where}: coordinates are in {unit}; give diameter [m] of the "
                         "wake-making body (or length_unit = 'D')")
    return metres / float(diameter), diameter


def _velocity_scale(unit, names, reference_speed, attrs_speed, where, u, v, x, y):
    """Factor turning source velocities into φ, and the reference speed used."""
    if unit is not None:
        unit = speed_key(unit, where)
    dimensionless = unit in ("1", "-") or (unit is None and names[0].startswith("phi")) \
        or (unit is None and names[0] == "drag_coefficient")     # a force field's data
    to_ms = SPEED_UNITS.get(unit, 1.0) if unit else 1.0
    if dimensionless:
        if reference_speed is not None and not (
                isinstance(reference_speed, int | float) and attrs_speed is not None
                and math.isclose(reference_speed, attrs_speed, rel_tol=1e-9)):
            # velocities already φ: V0 divides nothing (a case giving 6 m/s for a file of
            # 12 m/s would silently map the 12 m/s field)
            own = (f"the file's own reference speed is {attrs_speed:g} m s-1" if
                   attrs_speed is not None else "the file records no reference speed")
            raise FieldError(f"{where}: the velocities are already phi (dimensionless: "
                             f"{names[0]}{f' in {unit!r}' if unit else ''}), so "
                             f"reference_speed = {reference_speed!r} has no effect ({own}); "
                             "remove reference_speed (or, if the velocities are in m/s, "
                             "correct their unit in the file)")
        return 1.0, attrs_speed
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


#: a φ this large is no velocity ratio but a fill value or an overflow: refused, named
PHI_LIMIT = 1e3
#: coordinates this far from the body [D] are a unit or fill-value mistake: refused
COORD_LIMIT = 1e6


def _origin(origin, origin_attr, where) -> np.ndarray:
    if origin is None:
        origin = (np.asarray(origin_attr, dtype=float)
                  if origin_attr is not None else np.zeros(2))
    origin = np.asarray(origin, dtype=float).ravel()
    if origin.size != 2 or not np.all(np.isfinite(origin)):
        raise FieldError(f"{where}: origin must be two finite numbers (x, y), got {origin}")
    return origin


def _rotation(flow_direction, where):
    """(cos θ, sin θ) of the free stream's direction θ [deg] in the file's frame, exact at
    multiples of 90° (so that a grid stays a grid)."""
    theta = float(flow_direction or 0.0)
    if not math.isfinite(theta):
        raise FieldError(f"{where}: flow_direction must be a finite angle [deg], got {theta}")
    quarter = theta / 90.0
    if quarter == round(quarter):
        return {0: (1.0, 0.0), 1: (0.0, 1.0), 2: (-1.0, 0.0), 3: (0.0, -1.0)}[
            int(round(quarter)) % 4]
    return math.cos(math.radians(theta)), math.sin(math.radians(theta))


def _check_values(xd, yd, px, py, where, x_src, y_src):
    """Coordinates within ±COORD_LIMIT D and φ within ±PHI_LIMIT (NaN is missing)."""
    for name, c, src in (("x", xd, x_src), ("y", yd, y_src)):
        far = np.abs(c) > COORD_LIMIT
        if far.any():
            i = int(np.flatnonzero(far.ravel())[0])
            raise FieldError(f"{where}: {int(far.sum())} {name} coordinate(s) beyond "
                             f"±{COORD_LIMIT:g} D of the body (first {np.ravel(src)[i]:g} "
                             "in source units): a wrong length unit or a fill value?")
    for name, a in (("phi_x", px), ("phi_y", py)):
        with np.errstate(invalid="ignore"):
            big = np.abs(a) > PHI_LIMIT
        if big.any():
            i = int(np.flatnonzero(big.ravel())[0])
            raise FieldError(f"{where}: {int(big.sum())} value(s) of {name} beyond "
                             f"±{PHI_LIMIT:g} (first {np.ravel(a)[i]:.4g} at x = "
                             f"{np.ravel(np.broadcast_to(xd, a.shape))[i]:g} D, y = "
                             f"{np.ravel(np.broadcast_to(yd, a.shape))[i]:g} D): no velocity "
                             "ratio; a fill value (give fill_value=) or a wrong reference "
                             "speed?")


def normalise_grid(x, y, u, v, *, where, diameter, origin, length_unit, velocity_unit,
                   names, reference_speed, attrs_speed=None, origin_attr=None, check=True,
                   flow_direction=None, fill=True, fill_value=None,
                   fluctuations=None) -> xr.Dataset:
    """Gridded samples (1-D x, y in source units; u, v on (y, x)) to the canonical field.

    ``fluctuations`` (``u_rms``, ``v_rms``, ``uv_cov`` on (y, x), from a time mean) become
    ``phi_x_rms``, ``phi_y_rms`` and ``phi_xy_covariance`` in φ units.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    u, v = np.array(u, dtype=float), np.array(v, dtype=float)
    for name, c in (("x", x), ("y", y)):
        bad = ~np.isfinite(c)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise FieldError(f"{where}: {int(bad.sum())} non-finite {name} coordinate(s), "
                             f"first at index {i} ({c[i]}); coordinates must be finite")
    if _rotation(flow_direction, where) != (1.0, 0.0):
        if fluctuations is not None:
            raise FieldError(f"{where}: time_mean keeps the rms and covariance, which are "
                             "not turned by flow_direction here; turn the data first or "
                             "average without flow_direction")
        gx, gy = np.meshgrid(x, y)
        return points_to_field(gx.ravel(), gy.ravel(), u.ravel(), v.ravel(), where=where,
                               diameter=diameter, origin=origin, length_unit=length_unit,
                               velocity_unit=velocity_unit, names=names,
                               reference_speed=reference_speed, attrs_speed=attrs_speed,
                               origin_attr=origin_attr, check=check,
                               flow_direction=flow_direction, fill=fill,
                               fill_value=fill_value)
    scale, diameter = _length_scale(length_unit, diameter=diameter, where=where)
    origin = _origin(origin, origin_attr, where)
    xd = (x - origin[0]) * scale
    yd = (y - origin[1]) * scale
    for name, a in (("x velocity", u), ("y velocity", v)):
        inf = np.isinf(a)
        if inf.any():
            j, i = np.argwhere(inf)[0]
            raise FieldError(f"{where}: {int(inf.sum())} infinite value(s) of the {name}, "
                             f"first at x = {x[i]:g}, y = {y[j]:g} (source units)")
    masked = _apply_fill_value(u, v, fill_value)
    vel, rs = _velocity_scale(velocity_unit, names, reference_speed, attrs_speed, where,
                              u, v, xd[None, :], yd[:, None])
    px, py = u * vel, v * vel
    _check_values(xd[None, :], yd[:, None], px, py, where, x[None, :], y[:, None])
    ds = canonical_field(xd, yd, px, py, diameter=diameter, reference_speed=rs,
                         origin=origin, source=where)
    if fluctuations is not None:
        _add_fluctuations(ds, fluctuations, vel, xd, yd)
    return finish_field(ds, where, check=check, fill=fill, masked=masked)


def _add_fluctuations(ds, f, vel, xd, yd):
    """The time series' rms and covariance as φ-unit variables on the canonical grid."""
    flip_x = xd.size >= 2 and xd[0] > xd[-1]
    flip_y = yd.size >= 2 and yd[0] > yd[-1]
    for name, key, scale, long in (
            ("phi_x_rms", "u_rms", vel, "rms of the streamwise velocity over V0"),
            ("phi_y_rms", "v_rms", vel, "rms of the cross-stream velocity over V0"),
            ("phi_xy_covariance", "uv_cov", vel * vel,
             "covariance of the two velocity fluctuations over V0 squared")):
        a = np.asarray(f[key], dtype=float) * scale
        a = a[:, ::-1] if flip_x else a
        a = a[::-1] if flip_y else a
        ds[name] = (("y", "x"), a, {"units": "1", "long_name": long})
    ds.attrs["time_mean_of"] = f"{f['samples']} samples along '{f['dimension']}'"


def _apply_fill_value(u, v, fill_value) -> int:
    """Make samples equal to the file's fill value missing, in place; their count."""
    if fill_value is None:
        return 0
    hit = (u == float(fill_value)) | (v == float(fill_value))
    u[hit] = np.nan
    v[hit] = np.nan
    return int(hit.sum())


def finish_field(ds: xr.Dataset, where: str, *, check=True, fill=True, masked=0,
                 attrs=None) -> xr.Dataset:
    """The steps every reader ends with: small gaps filled (counted), missing nodes
    counted, an all-missing field refused, the wake sanity check."""
    px, py = ds["phi_x"].values, ds["phi_y"].values
    missing = ~(np.isfinite(px) & np.isfinite(py))
    if missing.all():
        raise FieldError(f"{where}: every value of the field is missing (NaN, masked or "
                         "fill values)")
    filled = 0
    if fill and missing.any():
        px, py, filled = fill_small_gaps(px, py, missing)
        ds["phi_x"].values[...] = px
        ds["phi_y"].values[...] = py
    ds.attrs["masked_samples"] = int(masked)
    ds.attrs["filled_nodes"] = int(filled)
    ds.attrs["fill_method"] = FILL_METHOD if fill else "none (no_fill)"
    ds.attrs["missing_nodes"] = int(missing.sum()) - int(filled)
    for k, val in (attrs or {}).items():
        ds.attrs[k] = val
    if check:
        check_wake(ds, where)
    return ds


def points_to_field(x, y, u, v, *, where, diameter=None, origin=None, length_unit=None,
                    velocity_unit=None, names=("u", "v"), reference_speed=None, grid="auto",
                    spacing=None, region=None, check=True, valid=None, fill=True,
                    fill_value=None, flow_direction=None, attrs_speed=None,
                    origin_attr=None) -> xr.Dataset:
    """Turn point samples into the canonical grid: recognise a regular grid (to rounding)
    or regrid.

    ``valid`` (non-zero: a valid sample) and ``fill_value`` make samples missing — they
    keep their place in a grid but are never data. ``flow_direction`` θ [deg] is the free
    stream's direction in the file's frame (counter-clockwise from +x, y up): the frame is
    turned by −θ so that the stream runs along +x.
    """
    x, y = np.asarray(x, dtype=float).ravel(), np.asarray(y, dtype=float).ravel()
    u, v = np.array(u, dtype=float).ravel(), np.array(v, dtype=float).ravel()
    for name, c in (("x", x), ("y", y)):
        bad = ~np.isfinite(c)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise FieldError(f"{where}: data row {i + 1} has no finite {name} ({c[i]}); "
                             f"{int(bad.sum())} such row(s): coordinates must be finite")
    if x.size < 16:
        raise FieldError(f"{where}: {x.size} point(s); a field needs at least 4 x 4")
    if grid not in ("auto", "regular", "scattered"):
        raise FieldError(f"{where}: grid must be auto, regular or scattered, got {grid!r}")
    region = checked_region(region, where)
    if checked_spacing(spacing, where) is not None and grid == "regular":
        raise FieldOptionError(f"{where}: spacing has no effect with grid = \"regular\" (--grid "
                               "regular): a grid is kept as it is, spacing is the step of "
                               "regridding scattered points; drop spacing or use grid = "
                               "\"scattered\"")
    masked = 0
    if valid is not None:
        invalid = ~(np.asarray(valid, dtype=float).ravel() != 0)
        u[invalid] = np.nan
        v[invalid] = np.nan
        masked = int(invalid.sum())
    masked += _apply_fill_value(u, v, fill_value)
    for name, a in (("x velocity", u), ("y velocity", v)):
        inf = np.isinf(a)
        if inf.any():
            i = int(np.flatnonzero(inf)[0])
            raise FieldError(f"{where}: {int(inf.sum())} infinite value(s) of the {name}, "
                             f"first at x = {x[i]:g}, y = {y[i]:g} (source units)")
    x, y, u, v = _drop_duplicate_points(x, y, u, v, where)
    scale, diameter = _length_scale(length_unit, diameter=diameter, where=where)
    org = _origin(origin, origin_attr, where)
    c, s = _rotation(flow_direction, where)
    xr_, yr_ = (x - org[0]) * scale, (y - org[1]) * scale
    xd, yd = c * xr_ + s * yr_, -s * xr_ + c * yr_
    u, v = c * u + s * v, -s * u + c * v
    vel, rs = _velocity_scale(velocity_unit, names, reference_speed, attrs_speed, where,
                              u, v, xd, yd)
    px, py = u * vel, v * vel
    _check_values(xd, yd, px, py, where, x, y)
    detected = None
    if grid != "scattered":        # a grid is kept as it is; spacing is for regridding
        detected = _detect_grid(xd, yd, where)
    if detected is None and grid == "regular":
        raise FieldError(f"{where}: the points do not form a regular grid")
    if detected is not None and spacing is not None:
        raise FieldOptionError(f"{where}: spacing has no effect: the points form a regular grid "
                               f"({detected[1].size} (y) x {detected[0].size} (x)), kept as it is "
                               "(spacing is the step of regridding scattered points); drop "
                               "spacing, or regrid with grid = \"scattered\" (--grid scattered)")
    extra = {}
    if detected is not None:
        xs, ys, ix, iy = detected
        gpx = np.full((ys.size, xs.size), np.nan)
        gpy = np.full((ys.size, xs.size), np.nan)
        _assign_unique(gpx, gpy, iy, ix, px, py, x, y, where)
        if region is not None:
            x0, x1, y0, y1 = region
            kx = (xs >= x0 - 1e-9 * abs(x1 - x0)) & (xs <= x1 + 1e-9 * abs(x1 - x0))
            ky = (ys >= y0 - 1e-9 * abs(y1 - y0)) & (ys <= y1 + 1e-9 * abs(y1 - y0))
            xs, ys, gpx, gpy = xs[kx], ys[ky], gpx[np.ix_(ky, kx)], gpy[np.ix_(ky, kx)]
    else:
        xs, ys, gpx, gpy, err = regrid_with_error(xd, yd, px, py, spacing=spacing,
                                                  region=region, where=where)
        extra["regridded_from_points"] = int(x.size)
        extra.update(regrid_attrs(err))
    ds = canonical_field(xs, ys, gpx, gpy, diameter=diameter, reference_speed=rs, origin=org,
                         source=where)
    if flow_direction:
        extra["flow_direction"] = float(flow_direction)
    return finish_field(ds, where, check=check, fill=fill, masked=masked, attrs=extra)


#: a z level is a layer of the points when it spans this fraction of their x and y ranges
LAYER_COVERAGE = 0.99


def select_plane(z, z_plane, where, x=None, y=None) -> np.ndarray:
    """Rows on one z level: all of a 2-D case, else the level nearest ``z_plane`` (source
    units); several levels without ``z_plane`` are an error listing them.

    With the points' ``x`` and ``y``, the chosen level must be a layer — spanning
    :data:`LAYER_COVERAGE` of their x and y ranges — or it is an error: the cell centres
    of a mesh that is not extruded in z (or a scattered 3-D cloud) have no plane to take,
    and the nearest level would be a strip of the field, silently. (The VTK readers cut
    such a mesh with the plane instead, :func:`needs_slice`.)
    """
    z = np.asarray(z, dtype=float)
    levels, tol = _levels(z)
    if levels is None and z_plane is not None:
        raise FieldOptionError(f"{where}: z_plane = {float(z_plane):g} has no effect: the points "
                               "lie on one z level (2-D data); drop z_plane (--z-plane)")
    if levels is None:
        return np.ones(z.size, dtype=bool)
    if z_plane is None:
        shown = ", ".join(f"{lv:g}" for lv in levels[:6]) + (" …" if levels.size > 6 else "")
        raise FieldError(f"{where}: points lie on {levels.size} z levels ({shown}); a 2-D "
                         "field needs one: choose it with z_plane= (--z-plane)")
    level = levels[np.argmin(np.abs(levels - float(z_plane)))]
    keep = np.abs(z - level) <= tol
    gap = _layer_gap(x, y, keep) if x is not None and y is not None else None
    if gap is not None:
        name, part, whole = gap
        raise FieldError(
            f"{where}: the points are not in z layers: the level z = {level:g} nearest "
            f"z_plane = {float(z_plane):g} holds {int(keep.sum())} of {z.size} points, "
            f"spanning {part:g} of the {whole:g} {name} range ({levels.size} z levels in "
            "all); cut the plane in the CFD tool (ParaView: Slice, normal z; then Save Data "
            "as .vtu or .csv)")
    return keep


def needs_slice(x, y, z, z_plane) -> bool:
    """True when ``z_plane`` is given and the points' z level nearest it is not a layer
    (see :func:`select_plane`): a mesh to cut with the plane rather than pick a level of."""
    if z_plane is None:
        return False
    z = np.asarray(z, dtype=float)
    levels, tol = _levels(z)
    if levels is None:
        return False
    level = levels[np.argmin(np.abs(levels - float(z_plane)))]
    return _layer_gap(x, y, np.abs(z - level) <= tol) is not None


def _levels(z):
    """The distinct z levels (clustered to 1e-9 of their span) and that tolerance; None
    for points on one level."""
    zf = z[np.isfinite(z)]
    scale = max(1.0, float(np.abs(zf).max())) if zf.size else 1.0
    if not zf.size or np.ptp(zf) <= 1e-9 * scale:
        return None, 0.0
    tol = 1e-9 * max(np.ptp(zf), scale)
    return _cluster(zf, tol), tol


def _layer_gap(x, y, keep):
    """None when the rows ``keep`` span :data:`LAYER_COVERAGE` of the x and y ranges of
    all the points, else (axis, their span, the whole range)."""
    for name, c in (("x", np.asarray(x, dtype=float)), ("y", np.asarray(y, dtype=float))):
        finite = np.isfinite(c)
        whole = np.ptp(c[finite]) if finite.any() else 0.0
        part = np.ptp(c[keep & finite]) if (keep & finite).any() else 0.0
        if part < LAYER_COVERAGE * whole:
            return name, float(part), float(whole)
    return None


def _cluster(values, tol):
    order = np.sort(values)
    breaks = np.flatnonzero(np.diff(order) > tol)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks + 1, [order.size]])
    return np.add.reduceat(order, starts) / (ends - starts)


def _off_nodes(values, nodes) -> float:
    """Largest distance of a value from its nearest node (nodes sorted), O(n log m)."""
    i = np.clip(np.searchsorted(nodes, values), 1, nodes.size - 1)
    return float(np.minimum(np.abs(values - nodes[i - 1]), np.abs(values - nodes[i])).max())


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
        dev = max(_off_nodes(x, xs2), _off_nodes(y, ys2))
        raise FieldError(f"{where}: the points are almost a regular {xs2.size} x {ys2.size} "
                         f"grid but off it by up to {dev:.3g} D; fix the "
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
