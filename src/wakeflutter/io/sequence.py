"""Sequences of snapshots of a 2-D velocity field, as one canonical series.

:func:`read_sequence` reads a series of snapshots into one :class:`xarray.Dataset` with
``phi_x``, ``phi_y`` on (time, y, x): coordinates in D about the body centre and
φ = velocity / V0, each snapshot canonicalised exactly as the single-field readers do it
(the readers of :mod:`wakeflutter.io.readers` and :func:`~wakeflutter.io.gridding.
normalise_grid` are called per snapshot). Three sources:

- a netCDF file with a time dimension (the one dimension of the velocities of length > 1
  besides y and x); the times from its coordinate (units ``s``, ``min``, ``h``, ``days``,
  ``ms``, ``us``, ``ns`` and their long names, ``<unit> since <date>``, or ``1`` for the
  reduced time t V0 / D), or ``sampling_interval``;
- an OpenFOAM case folder whose numeric time folders hold the instantaneous field (``U``
  by default, ``field_name=`` otherwise); the times from the folder names; time 0 (the
  initial condition) is skipped unless ``time_range`` starts at 0;
- a glob pattern (a string with ``*``, ``?`` or ``[``) or a list of files, one snapshot
  each, in any format the single-field readers take, ``sampling_interval`` [s] apart.
  Frame numbers in the names (``B00001.txt`` …) order the files and must be evenly
  spaced (a missing frame is an error); a number with a decimal point in some of the
  names (``U_0.5.csv``, ``U_1.csv``, … or time folders ``0.5/U.csv``, ``1/U.csv``, …) is
  a time [s] as OpenFOAM names them: it orders the files and gives the sampling
  interval (a ``sampling_interval`` given must agree) (:mod:`wakeflutter.io.frames`).
  A list whose names have no such number keeps the given order; a glob whose names
  cannot be put in frame order (different shapes, such as ``frame_256b.csv`` among
  ``frame_1.csv`` …, two runs ``runA_*``/``runB_*``, or no number at all) is
  refused, since its sorted order is not the time order.

The sampling must be uniform (steps within 0.1 % of the median step) and every snapshot
on the first one's grid; otherwise a :class:`~wakeflutter.errors.FieldError` names the
snapshot, what was expected and what was found.

With dask installed (the ``distributed`` extra) and a large series (or ``lazy=True``)
only the first snapshot is read at once and the others when the data are computed, in
parallel; small series, or without dask, are read in memory.
"""

from __future__ import annotations

import glob as _glob
import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from ..errors import FieldError, FieldOptionError
from . import readers
from .cdfheader import check_classic_header
from .frames import frame_order
from .gridding import normalise_grid
from .names import U_NAMES, U_STANDARD, V_NAMES, V_STANDARD, X_NAMES, Y_NAMES
from .readers import netcdf as _nc
from .readers import openfoam as _foam
from .regrid import pooled_regrid_error

#: relative deviation of a sampling step from the median step tolerated (name rounding)
STEP_TOLERANCE = 1e-3
#: series larger than this many values per component are read lazily when dask is there
LAZY_VALUES = 2 * 10**7
#: the reader options a sequence passes on to each snapshot's reader
READER_OPTIONS = tuple(k for k in readers.OPTION_DEFAULTS if k not in ("time", "time_mean"))
#: VTK readers (and lvpyio, a compiled library that states nothing) are not known to be
#: thread-safe, and the netCDF/HDF5 C libraries of the wheels are not built thread-safe
#: (concurrent reads of one file crashed the interpreter, "NetCDF: HDF error" then a
#: segmentation fault): snapshots read by them are read one at a time even when dask
#: reads the others in parallel
_SERIAL_LOCK = threading.RLock()
_SERIAL_READERS = ("vtk", "tecplot", "ensight", "openfoam", "davis", "netcdf")
#: OpenFOAM's instantaneous velocity (the single-field reader defaults to UMean)
FOAM_FIELD = "U"
_TIME_UNITS = {"s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
               "ms": 1e-3, "msec": 1e-3, "millisecond": 1e-3, "milliseconds": 1e-3,
               "us": 1e-6, "usec": 1e-6, "microsecond": 1e-6, "microseconds": 1e-6,
               "ns": 1e-9, "nanosecond": 1e-9, "nanoseconds": 1e-9,
               "min": 60.0, "minute": 60.0, "minutes": 60.0, "h": 3600.0, "hour": 3600.0,
               "hours": 3600.0, "d": 86400.0, "day": 86400.0, "days": 86400.0}


@dataclass
class _Plan:
    """What a source holds before any snapshot is read."""

    labels: list[str]
    times: np.ndarray | None      # in ``time_unit``; None: only sampling_interval gives them
    time_unit: str                # "s" or "1" (t V0 / D)
    load: Callable[[int, dict], xr.Dataset]
    source_kind: str
    preload: Callable[[], None] | None = None     # read everything at once (in memory)
    extra_attrs: dict | None = None


def read_sequence(source, *, sampling_interval: float | None = None, time_range=None,
                  lazy: bool | None = None, **options) -> xr.Dataset:
    """Read a sequence of snapshots into the canonical series.

    Parameters
    ----------
    source : str, Path or sequence of paths
        A netCDF file with a time dimension, an OpenFOAM case folder, a glob pattern, or a
        list of snapshot files (see the module description).
    sampling_interval : float, optional
        Δt [s] between snapshots, for a list or glob of files (or a netCDF time without
        units); for the other sources, when given, it must agree with the times the
        source states. Without any time the series is kept with the snapshot number as
        ``time`` (a mean and rms can be formed, spectra cannot).
    time_range : (float, float), optional
        Only the snapshots with t0 <= t <= t1 (in the source's time unit: s, or t V0 / D
        for a netCDF time in units 1; for files, i Δt from the first file, or the
        snapshot number i without sampling_interval).
    lazy : bool, optional
        Read with dask (True), in memory (False), or decide from the size (None).
    **options
        The single-field reader options (:func:`~wakeflutter.read_field`): diameter,
        origin, length_unit, reference_speed (a number; ``"auto"`` is estimated on the
        first snapshot and used for all), x_variable … v_variable, valid_variable, grid,
        spacing, region, z_plane, field_name, flow_direction, fill, fill_value, check.
        ``time_mean`` is accepted and ignored (the series is kept); ``time`` is refused
        (it picks one snapshot).

    Returns
    -------
    xarray.Dataset
        ``phi_x``, ``phi_y`` on (time, y, x) [1]; coordinate ``time`` [s] (or [1] for a
        reduced time); the first snapshot's canonical attributes plus ``snapshots``,
        ``sampling_interval`` [s] (NaN when only the reduced one is known),
        ``sampling_interval_reduced`` (Δt V0 / D, NaN when D or V0 is unknown),
        ``sequence_source``, ``sequence_kind``.
    """
    opts = _check_options(options)
    plan = _plan(source, opts, sampling_interval)
    if not plan.labels:
        raise FieldError(f"{source}: no snapshots found")
    times, unit = _times(plan, sampling_interval, source)
    keep = np.ones(len(plan.labels), dtype=bool)
    if time_range is not None:
        if unit == "index":
            raise FieldError(f"{source}: time_range needs the snapshots' times, which these "
                             "files do not carry: give sampling_interval [s] "
                             "(--sampling-interval)")
        t0, t1 = map(float, time_range)
        if not t0 < t1:
            raise FieldError(f"{source}: time_range ({t0:g}, {t1:g}): t0 must be below t1")
        keep = (times >= t0 - 1e-9 * abs(t1 - t0)) & (times <= t1 + 1e-9 * abs(t1 - t0))
        if not keep.any():
            raise FieldError(f"{source}: no snapshot in time_range {t0:g} … {t1:g} "
                             f"{unit} (times {times[0]:g} … {times[-1]:g} {unit})")
    elif plan.source_kind == "OpenFOAM case" and times[0] == 0.0 and times.size > 1:
        keep[0] = False                       # the initial condition, not a snapshot
    index = np.flatnonzero(keep)
    times = times[index]
    labels = [plan.labels[i] for i in index]
    if index.size < 2:
        raise FieldError(f"{source}: {index.size} snapshot(s); a sequence needs at least 2")
    dt = _uniform_step(times, labels, unit, source)
    per_snapshot = dict(opts, check=False)
    first = plan.load(int(index[0]), per_snapshot)
    if per_snapshot.get("reference_speed") == "auto":
        per_snapshot["reference_speed"] = float(first.attrs["reference_speed"])
    ny, nx = first.sizes["y"], first.sizes["x"]
    use_dask = _want_dask(lazy, index.size * ny * nx)
    if not use_dask and plan.preload is not None:
        plan.preload()
    counts = {"masked_samples": int(first.attrs.get("masked_samples", 0)),
              "filled_nodes": int(first.attrs.get("filled_nodes", 0))}
    regridded = [first.attrs] if "regrid_error_samples" in first.attrs else []
    if use_dask:
        import dask
        import dask.array as da

        def one(i, label):
            ds = plan.load(i, per_snapshot)
            _same_grid(ds, first, label, labels[0])
            return np.stack([ds["phi_x"].values, ds["phi_y"].values])

        stacks = [da.from_array(np.stack([first["phi_x"].values, first["phi_y"].values]),
                                chunks=(2, ny, nx))]
        stacks += [da.from_delayed(dask.delayed(one)(int(i), lab), shape=(2, ny, nx),
                                   dtype=float) for i, lab in zip(index[1:], labels[1:],
                                                                  strict=True)]
        data = da.stack(stacks)
        px, py = data[:, 0], data[:, 1]
        counts["snapshot_counts_of"] = "the first snapshot only (read lazily)"
    else:
        px = np.empty((index.size, ny, nx))
        py = np.empty_like(px)
        px[0], py[0] = first["phi_x"].values, first["phi_y"].values
        for n, (i, label) in enumerate(zip(index[1:], labels[1:], strict=True), start=1):
            ds = plan.load(int(i), per_snapshot)
            _same_grid(ds, first, label, labels[0])
            px[n], py[n] = ds["phi_x"].values, ds["phi_y"].values
            for k in counts:
                counts[k] += int(ds.attrs.get(k, 0))
            regridded += [ds.attrs] if regridded else []
        counts["snapshot_counts_of"] = "all snapshots"
    d = float(first.attrs.get("diameter", np.nan))
    v0 = float(first.attrs.get("reference_speed", np.nan))
    if unit == "s":
        dt_s, dt_r = dt, dt * v0 / d
    elif unit == "1":
        dt_s, dt_r = dt * d / v0, dt
    else:                                   # no time given: the statistics need one
        dt_s = dt_r = np.nan
    attrs = dict(first.attrs)
    attrs.update(plan.extra_attrs or {})
    attrs.update(counts)
    if regridded:           # one snapshot when read lazily
        attrs.update(pooled_regrid_error(regridded))
        if len(regridded) < int(index.size):
            attrs["regrid_error_of"] = (f"the first snapshot only (of {int(index.size)}: "
                                        "read lazily, the others were not held out)")
    attrs.update({
        "snapshots": int(index.size), "sampling_interval": float(dt_s),
        "sampling_interval_units": "s", "sampling_interval_reduced": float(dt_r),
        "sequence_source": str(source if isinstance(source, str | Path) else
                               f"{len(plan.labels)} files"),
        "sequence_kind": plan.source_kind, "first_snapshot": labels[0],
        "last_snapshot": labels[-1], "source": f"{labels[0]} … {labels[-1]}",
    })
    time_attrs = {"s": {"units": "s", "long_name": "time of the snapshot",
                        "standard_name": "time"},
                  "1": {"units": "1", "long_name": "time of the snapshot times V0 / D"},
                  "index": {"long_name": "snapshot number (no sampling interval given)"}}[unit]
    return xr.Dataset(
        {"phi_x": (("time", "y", "x"), px, {"units": "1", "long_name":
                                            "streamwise velocity over free-stream speed"}),
         "phi_y": (("time", "y", "x"), py, {"units": "1", "long_name":
                                            "cross-stream velocity over free-stream speed"})},
        coords={"time": ("time", times, time_attrs), "x": first["x"], "y": first["y"]},
        attrs=attrs)


def is_sequence(source, **options) -> bool:
    """Whether ``source`` is a sequence :func:`read_sequence` reads: a list or a glob
    pattern of files, a netCDF with a time dimension of length > 1, or an OpenFOAM case
    with at least two time folders (besides 0) holding the instantaneous field (``U``, or
    ``field_name``). For the CLI's choice between a single field and a sequence; a list
    or a pattern is a sequence even when its files are wrong (its errors then say why).
    """
    if isinstance(source, Sequence) and not isinstance(source, str | bytes):
        return True
    if isinstance(source, str) and any(c in source for c in "*?["):
        return not Path(source).exists()
    try:
        checked = _check_options(options)
    except FieldError:
        return False
    try:
        plan = _plan(source, checked)
    except (FieldError, OSError):
        # a netCDF whose velocity has a time dimension is a sequence even when its times
        # cannot be read: read_sequence then says why, instead of a time mean without
        # the statistics
        return _netcdf_with_time_dimension(source)
    n = len(plan.labels)
    if plan.source_kind == "OpenFOAM case" and plan.times is not None and plan.times[0] == 0:
        n -= 1
    return n >= 2


def _netcdf_with_time_dimension(source) -> bool:
    """Whether ``source`` is a netCDF file whose two velocity variables have a third
    dimension (time-like) longer than 1."""
    path = Path(source)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
        if not (head[:3] == b"CDF" or head == b"\x89HDF"):
            return False
        with xr.open_dataset(path, engine="netcdf4", decode_times=False) as raw:
            for names, standard in ((U_NAMES, U_STANDARD), (V_NAMES, V_STANDARD)):
                name = _nc._find_var(raw, None, names, standard, None, "velocity", str(path))
                if name is None:
                    return False
                var = raw[name]
                if len([d for d in var.dims if var.sizes[d] > 1]) < 3:
                    return False
            return True
    except (OSError, ValueError, RuntimeError, TypeError, KeyError, FieldError):
        return False
    return False


def sequence_inputs(source) -> list[Path]:
    """The files a sequence reads, for the CLI's check that no output is one of them: the
    matches of a pattern or the files of a list; the source itself otherwise."""
    if isinstance(source, Sequence) and not isinstance(source, str | bytes):
        return [Path(p) for p in source]
    if isinstance(source, str) and any(c in source for c in "*?[") \
            and not Path(source).exists():
        return sorted(Path(p) for p in _glob.glob(source))
    return [Path(source)]


def _check_options(options: dict) -> dict:
    from difflib import get_close_matches

    known = set(READER_OPTIONS) | {"time", "time_mean"}
    for key in options:
        if key not in known:
            hint = get_close_matches(key, sorted(known), n=1)
            raise FieldError(f"read_sequence: unknown option '{key}'"
                             f"{f' (did you mean {hint[0]!r}?)' if hint else ''}; options: "
                             f"{', '.join(READER_OPTIONS)}, sampling_interval, time_range, "
                             "lazy")
    if options.get("time") is not None:
        raise FieldError(f"read_sequence: time={options['time']!r} picks one snapshot; a "
                         "sequence takes every snapshot, or those in time_range=(t0, t1)")
    return {k: v for k, v in options.items() if k in READER_OPTIONS and v is not None
            and v != readers.OPTION_DEFAULTS[k]}


def _want_dask(lazy, values: int) -> bool:
    try:
        import dask  # noqa: F401
        have = True
    except ImportError:
        have = False
    if lazy and not have:
        raise FieldError("lazy reading of a sequence needs dask: install the 'distributed' "
                         "extra (pip install 'wakeflutter[distributed]'), or read in memory "
                         "(lazy=False)")
    if lazy is None:
        return have and values > LAZY_VALUES
    return bool(lazy)


# --- the three sources ---------------------------------------------------------------------


def _plan(source, opts, sampling_interval=None) -> _Plan:
    if isinstance(source, Sequence) and not isinstance(source, str | bytes):
        return _files_plan([Path(p) for p in source], where="the file list", listed=True,
                           sampling_interval=sampling_interval)
    text = str(source)
    if isinstance(source, str) and any(c in text for c in "*?[") and not Path(text).exists():
        paths = sorted(Path(p) for p in _glob.glob(text))
        if not paths:
            raise FieldError(f"{text}: no file matches the pattern")
        return _files_plan(paths, where=text, sampling_interval=sampling_interval)
    path = Path(source)
    if not path.exists():
        raise FieldError(f"{path}: no such file, folder or pattern")
    if path.is_dir():
        if not _foam.guess_can_open(path):
            raise FieldError(f"{path}: a folder, but not an OpenFOAM case (no numeric time "
                             "folders); for snapshot files give a pattern such as "
                             f"'{path}/*.csv'")
        return _foam_plan(path, opts)
    with open(path, "rb") as fh:
        head = fh.read(8)
    if head[:3] == b"CDF" or head[:4] == b"\x89HDF":
        return _netcdf_plan(path, opts)
    raise FieldError(f"{path}: one file that is not netCDF holds one snapshot; a sequence "
                     "is a netCDF with a time dimension, an OpenFOAM case folder, or several "
                     "files (a pattern such as 'frames/B*.txt', or a list)")


def _files_plan(paths: list[Path], *, where: str, listed: bool = False,
                sampling_interval=None) -> _Plan:
    if not paths:
        raise FieldError(f"{where}: no files given")
    paths, times = frame_order(paths, where, listed=listed,
                               sampling_interval=_interval_or_none(sampling_interval))
    serial = readers.choose(paths[0]).name in _SERIAL_READERS

    def load(i, opts):
        if serial:
            with _SERIAL_LOCK:
                return readers.read(paths[i], **opts)
        return readers.read(paths[i], **opts)

    # times named by the files (U_0.5.csv, 0.5/U.csv): seconds, as OpenFOAM writes them
    return _Plan([str(p) for p in paths], times, "s", load, "snapshot files")


def _foam_plan(case: Path, opts) -> _Plan:
    field = opts.get("field_name") or FOAM_FIELD
    base = case
    folders = [(t, p) for t, p in _foam.time_folders(case) if _foam._has_field(p, field)]
    if not folders:
        procs = sorted(case.glob("processor[0-9]*"))
        if procs:
            base = procs[0]
            folders = [(t, p) for t, p in _foam.time_folders(base)
                       if _foam._has_field(p, field)]
    if not folders:
        names = ", ".join(p.name for _, p in _foam.time_folders(base)) or "none"
        raise FieldError(f"{case}: no time folder holds '{field}' (times: {names}); a "
                         "sequence reads the instantaneous field of every time folder: name "
                         "it with field_name= (--field-name)")
    names = [p.name for _, p in folders]

    def load(i, o):
        with _SERIAL_LOCK:      # the meshed route reads with VTK
            return readers.read(case, time=names[i], **dict(o, field_name=field))

    return _Plan([f"{case}/{n}/{field}" for n in names], np.array([t for t, _ in folders]),
                 "s", load, "OpenFOAM case")


_NETCDF_OPTIONS = ("diameter", "origin", "length_unit", "reference_speed", "x_variable",
                   "y_variable", "u_variable", "v_variable", "check", "flow_direction",
                   "fill", "fill_value")


def _netcdf_plan(path: Path, opts) -> _Plan:
    wrong = [k for k in opts if k not in _NETCDF_OPTIONS]
    if wrong:
        raise FieldOptionError(f"{path}: option {wrong[0]} does not apply to a netCDF time series "
                               f"(its options: {', '.join(_NETCDF_OPTIONS)})")
    where = str(path)
    head = path.read_bytes()[: 1 << 20] if path.stat().st_size <= 1 << 20 else b""
    if head[:3] == b"CDF":
        check_classic_header(head, where)
    try:
        raw = xr.open_dataset(path, engine="netcdf4", mask_and_scale=True, decode_times=False)
    except Exception as exc:  # netCDF4 raises OSError/RuntimeError/ValueError variously
        raise FieldError(f"{path}: cannot read as netCDF ({type(exc).__name__}: "
                         f"{str(exc)[:200]})") from None
    with raw:
        _nc._check_declared_sizes(raw, path)
        find = _nc._find_var
        xs = find(raw, opts.get("x_variable"), X_NAMES, ("projection_x_coordinate",), "X",
                  "x coordinate", where)
        ys = find(raw, opts.get("y_variable"), Y_NAMES, ("projection_y_coordinate",), "Y",
                  "y coordinate", where)
        us = find(raw, opts.get("u_variable"), U_NAMES, U_STANDARD, None, "x velocity", where)
        vs = find(raw, opts.get("v_variable"), V_NAMES, V_STANDARD, None, "y velocity", where)
        missing = [w for w, n in (("x coordinate", xs), ("y coordinate", ys),
                                  ("x velocity", us), ("y velocity", vs)) if n is None]
        if missing:
            raise FieldError(f"{path}: no {', '.join(missing)} found; variables found: "
                             f"{', '.join(map(str, raw.variables)) or 'none'}; name them "
                             "with x_variable=, y_variable=, u_variable=, v_variable=")
        xdim, ydim = raw[xs].dims[0], raw[ys].dims[0]
        if raw[xs].ndim != 1 or raw[ys].ndim != 1 or xdim == ydim:
            raise FieldError(f"{path}: coordinates {xs}, {ys} must be 1-D on two different "
                             "dimensions (a regular grid)")
        ua, va = raw[us], raw[vs]
        extra = [d for d in ua.dims if d not in (xdim, ydim) and ua.sizes[d] > 1]
        if len(extra) != 1 or set(va.dims) != set(ua.dims) or xdim not in ua.dims \
                or ydim not in ua.dims:
            raise FieldError(f"{path}: {us} has dimensions {ua.dims} ({vs}: {va.dims}); a "
                             f"sequence needs ({ydim}, {xdim}) and one time dimension of "
                             "length > 1 (plus length-1 dimensions)")
        tdim = extra[0]
        singles = {d: 0 for d in ua.dims if d not in (xdim, ydim, tdim)}
        nt = ua.sizes[tdim]
        xv, yv = raw[xs].values.astype(float), raw[ys].values.astype(float)
        times, unit = _netcdf_times(raw, tdim, where)
        block = _time_block(ua, tdim, ua.sizes[xdim] * ua.sizes[ydim])
        attrs = dict(raw.attrs)
        lunit, vunit = _nc.stated_units(raw, (xs, ys), (ua, va), opts.get("length_unit"),
                                        where)
    lunit, diameter, _ = _nc.length_scale(where, (xs, ys), lunit, opts.get("diameter"), attrs)
    names = (us, vs)
    cache = {}

    def values(r, select):
        picked = (r[n].isel(select) for n in names)
        return tuple(a.transpose(*(d for d in (tdim, ydim, xdim) if d in a.dims)
                                 ).values.astype(float) for a in picked)

    def preload():
        with xr.open_dataset(path, engine="netcdf4", mask_and_scale=True,
                             decode_times=False) as r:
            cache["u"], cache["v"] = values(r, singles)

    def snapshot(i):
        if "u" in cache:
            return cache["u"][i], cache["v"][i]
        # a compressed file is decompressed a whole chunk at a time: read the block of
        # snapshots that shares i's chunk once and serve its neighbours from it
        # (dask's threads work on neighbouring snapshots: the last two blocks are kept)
        first = (i // block) * block
        with _SERIAL_LOCK:
            blocks = cache.setdefault("blocks", {})
            if first not in blocks:
                with xr.open_dataset(path, engine="netcdf4", mask_and_scale=True,
                                     decode_times=False) as r:
                    blocks[first] = values(r, dict(singles, **{
                        tdim: slice(first, min(nt, first + block))}))
                while len(blocks) > 2:
                    del blocks[next(iter(blocks))]
            u, v = blocks[first]
            return u[i - first].copy(), v[i - first].copy()

    def load(i, o):
        u, v = snapshot(i)
        return normalise_grid(
            xv, yv, u, v, where=f"{where} ({tdim}[{i}])", diameter=diameter,
            origin=o.get("origin"), length_unit=lunit, velocity_unit=vunit, names=names,
            reference_speed=o.get("reference_speed"),
            attrs_speed=_nc._attr_float(attrs.get("reference_speed")),
            origin_attr=attrs.get("origin"), check=False,
            flow_direction=o.get("flow_direction"), fill=o.get("fill", True),
            fill_value=o.get("fill_value"))

    labels = [f"{where} ({tdim}[{i}])" for i in range(nt)]
    return _Plan(labels, times, unit, load, "netCDF time series", preload=preload,
                 extra_attrs={"source_format": "netCDF time series",
                              "source_reader": "xarray + netCDF4", "reader": "netcdf"})


def _time_block(var, tdim: str, values_per_snapshot: int) -> int:
    """How many snapshots a lazy read of ``var`` takes at once: its chunk length along
    ``tdim`` (1 for a contiguous variable), at most half of :data:`LAZY_VALUES` values
    per component (two blocks are kept in memory)."""
    chunks = var.encoding.get("chunksizes")
    along = 1
    if chunks is not None and tdim in var.dims:
        along = int(chunks[var.dims.index(tdim)])
    return max(1, min(along, LAZY_VALUES // (2 * max(1, values_per_snapshot))))


def _netcdf_times(raw, tdim, where):
    """The time coordinate's values in s (or in t V0 / D for units 1), or None."""
    if tdim not in raw.variables:
        return None, "s"
    var = raw[tdim]
    units = str(var.attrs.get("units", "")).strip()
    values = np.asarray(var.values, dtype=float)
    if not units:
        return None, "s"                   # a bare index: the times are not known
    if units in ("1", "-") or units.lower().startswith("d/") or "V0" in units:
        return values, "1"
    key = units.split(" since ")[0].strip().lower()
    if key not in _TIME_UNITS:
        raise FieldError(f"{where}: time coordinate '{tdim}' has units '{units}'; expected "
                         "s, ms, us, ns, min, h, days (or '<unit> since <date>'), or 1 for "
                         "t V0 / D; or "
                         "drop it and give sampling_interval")
    return values * _TIME_UNITS[key], "s"


def _interval_or_none(sampling_interval):
    """A sampling interval to order names by, None where it is not a number > 0 (refused
    with its own message by :func:`_times`)."""
    try:
        dt = float(sampling_interval)
    except (TypeError, ValueError):
        return None
    return dt if math.isfinite(dt) and dt > 0 else None


def _times(plan: _Plan, sampling_interval, source):
    """The snapshot times and their unit: "s", "1" (t V0 / D), or "index" (the snapshot
    number, when neither the source nor ``sampling_interval`` gives a time)."""
    if sampling_interval is not None:
        dt = float(sampling_interval)
        if not (math.isfinite(dt) and dt > 0):
            raise FieldError(f"{source}: sampling_interval must be a finite number > 0 [s], "
                             f"got {sampling_interval}")
    if plan.times is None:
        if sampling_interval is None:
            return np.arange(len(plan.labels), dtype=float), "index"
        return np.arange(len(plan.labels)) * float(sampling_interval), "s"
    if sampling_interval is not None and plan.time_unit == "s" and len(plan.times) > 1:
        step = float(np.median(np.diff(plan.times)))
        if abs(step - float(sampling_interval)) > STEP_TOLERANCE * step:
            raise FieldError(f"{source}: sampling_interval {float(sampling_interval):g} s "
                             f"given, but the source's times are {step:g} s apart")
    if sampling_interval is not None and plan.time_unit == "1":
        raise FieldError(f"{source}: the time coordinate is the reduced time t V0 / D (units "
                         "1); sampling_interval [s] does not apply")
    return np.asarray(plan.times, dtype=float), plan.time_unit


def _uniform_step(times, labels, unit, source) -> float:
    steps = np.diff(times)
    if not np.all(steps > 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise FieldError(f"{source}: times not increasing: {labels[i]} at {times[i]:g} then "
                         f"{labels[i + 1]} at {times[i + 1]:g} {unit}")
    step = float(np.median(steps))
    bad = np.flatnonzero(np.abs(steps - step) > STEP_TOLERANCE * step)
    if bad.size:
        i = int(bad[0])
        raise FieldError(f"{source}: unequal sampling intervals: {labels[i + 1]} is "
                         f"{steps[i]:g} {unit} after {labels[i]}, expected {step:g} {unit} "
                         f"(the median step; {bad.size} step(s) differ): a missing or extra "
                         "snapshot? Choose the snapshots with time_range=")
    return step


def _describe(ds) -> str:
    x, y = ds["x"].values, ds["y"].values
    return (f"{y.size} x {x.size} grid, x {x[0]:g} … {x[-1]:g} D, y {y[0]:g} … {y[-1]:g} D")


def _same_grid(ds, first, label, first_label) -> None:
    x0, y0 = first["x"].values, first["y"].values
    x, y = ds["x"].values, ds["y"].values
    span = max(np.ptp(x0), np.ptp(y0), 1e-300)
    if x.shape != x0.shape or y.shape != y0.shape or not (
            np.allclose(x, x0, rtol=0, atol=1e-9 * span)
            and np.allclose(y, y0, rtol=0, atol=1e-9 * span)):
        raise FieldError(f"{label}: {_describe(ds)}; expected the grid of the first "
                         f"snapshot {first_label} ({_describe(first)}): every snapshot must "
                         "be on one grid")
    for key, unit in (("diameter", "m"), ("reference_speed", "m s-1")):
        a, b = float(ds.attrs.get(key, np.nan)), float(first.attrs.get(key, np.nan))
        if not (np.isnan(a) and np.isnan(b)) and not math.isclose(a, b, rel_tol=1e-12):
            raise FieldError(f"{label}: {key} {a:g} {unit}; expected {b:g} {unit} as in the "
                             f"first snapshot {first_label}")
