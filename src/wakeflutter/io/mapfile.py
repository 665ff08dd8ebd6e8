"""Reading map files back: the checks every consumer of a map (compare, report, plots)
shares, and the flag codes of its ``instability`` variable."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import xarray as xr

from ..errors import DataError

# the kinds every map has; any other flag meaning is an instability (galloping, ...)
STABLE_NAME, NO_DATA_NAME = "stable", "no-data"
DEFAULT_FLAGS = {"stable": 0, "flutter": 1, "divergence": 2, "no-data": 3}


def read_map(path) -> xr.Dataset:
    """A map file, loaded into memory, or a one-line :class:`DataError` naming it."""
    p = Path(path)
    if p.is_dir():
        raise DataError(f"{p}: is a folder; expected a map file (netCDF) from wakeflutter map")
    if not p.is_file():
        raise DataError(f"{p}: no such map file")
    try:
        with xr.open_dataset(p) as ds:
            ds = ds.load()
    except (OSError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise DataError(f"{p}: not a readable netCDF map ({first[:160]})") from None
    if "displacement_rms" in ds:
        # a response map has the map's (y, x); a response is one position against V0
        what = ("a response map (from `wakeflutter response-map`)" if "x" in ds.dims
                else "a buffeting response at one position (from `wakeflutter response`)")
        raise DataError(f"{p}: {what}; expected a stability map (from `wakeflutter map`)")
    for v in ("critical_speed", "instability"):
        if v not in ds:
            raise DataError(f"{p}: no variable {v!r}: expected a wakeflutter map "
                            "(from `wakeflutter map`)")
    return ds


def flag_codes(da) -> dict:
    """``{meaning: value}`` of a flag variable, from its ``flag_values``/``flag_meanings``
    (the map's ``instability``: stable, flutter, divergence, no-data and any later kind)."""
    names = str(da.attrs.get("flag_meanings", "")).split()
    values = np.atleast_1d(da.attrs.get("flag_values", []))
    if not names or len(names) != len(values):
        return dict(DEFAULT_FLAGS)
    return {n: int(v) for n, v in zip(names, values, strict=True)}


#: the text a map's attribute holds when its value differs between sweep combinations;
#: the values are the named coordinate or variable on the swept dimensions
PER_COMBINATION = "per combination: the "
# attributes of the run, not of a combination (the history line's time may differ)
_RUN_ATTRS = frozenset({"history", "input_files"})  # joined apart


def scalar(value):
    """A numpy scalar as Python: a bool stays a bool (a swept switch), else float."""
    value = np.asarray(value)
    return bool(value) if value.dtype == bool else float(value)


def value_text(value) -> str:
    """A swept value as written in a case file: true/false for a switch, else %g."""
    if isinstance(value, bool | np.bool_):
        return "true" if value else "false"
    return f"{value:g}"


def _same(a, b) -> bool:
    try:
        return bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True))
    except TypeError:        # strings: no NaN to compare
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))


def mark_per_combination(out: xr.Dataset, combos: list[dict], dims: list,
                         shape: list) -> xr.Dataset:
    """Attributes of a sweep map that differ between its combinations.

    ``combos``: one ``{"": global attributes, variable: its attributes, ...}`` per
    combination, in the sweep's order (the last dimension fastest). Each attribute whose
    value is not the same in all of them is set to :data:`PER_COMBINATION` + the name of
    the coordinate (a swept key of that name holding the values) or of a new variable on
    ``dims`` that holds them; a global attribute never states one combination's value
    for all. Returns ``out``, changed in place.
    """
    def mark(var: str, key: str, text: str) -> None:
        # looked up each time: adding a variable gives ``out`` new attribute dicts
        (out.attrs if var == "" else out[var].attrs)[key] = PER_COMBINATION + text

    for var, first in combos[0].items():
        for key, v0 in first.items():
            # a variable or attribute some combinations lack (the deflection of a swept
            # static_equilibrium) has no value there to state: not marked
            if key in _RUN_ATTRS or any(key not in c.get(var, {}) for c in combos):
                continue
            values = [c[var][key] for c in combos]
            if all(_same(v, v0) for v in values[1:]):
                continue
            arr = np.asarray(values)
            if arr.ndim != 1:          # an array-valued attribute: no variable to hold it
                mark(var, key, "sweep coordinates (see case_toml)")
                continue
            arr = arr.reshape(shape)
            if key in dims and _same(out[key].broadcast_like(
                    xr.DataArray(arr, dims=dims)).transpose(*dims).values, arr):
                mark(var, key, f"{key} coordinate")
                continue
            name = key if key not in out.variables else f"{var or 'map'}_{key}"
            at = {"long_name": f"{key} of each sweep combination"}
            if arr.dtype.kind in "fiu":
                at["units"] = str(first.get(f"{key}_units", "1"))
            out[name] = (tuple(dims), arr, at)
            mark(var, key, f"{name} variable")
    return out


def map_attr(ds, key: str, var: str | None = None, default=math.nan):
    """An attribute of a map (``var``'s, or global) as it holds for ``ds``, a map or one
    combination (panel) of a sweep map: where it differs between combinations
    (:func:`mark_per_combination`), the value of the coordinate or variable named, and
    None where ``ds`` still holds several values; a coordinate named ``key`` (a swept
    key, also in files from before the marking) wins over the attribute."""
    at = ds[var].attrs if var else ds.attrs
    if key not in at and key not in ds.coords:
        return default
    v = at.get(key)
    name = key if key in ds.coords else None
    if isinstance(v, str) and v.startswith(PER_COMBINATION):
        name = v[len(PER_COMBINATION):].split()[0]
    if name is None:
        return v
    if name not in ds.variables:
        return None
    values = np.unique(np.asarray(ds[name].values).ravel())
    return values[0].item() if values.size == 1 else None


def map_attr_values(ds, key: str, var: str | None = None) -> list:
    """The distinct values of :func:`map_attr` over every combination of ``ds``."""
    v = map_attr(ds, key, var, None)
    if v is not None:
        return [v]
    at = ds[var].attrs if var else ds.attrs
    text = str(at.get(key, ""))
    name = text[len(PER_COMBINATION):].split()[0] if text.startswith(PER_COMBINATION) \
        else key
    if name not in ds.variables:
        return []
    return [u.item() for u in np.unique(np.asarray(ds[name].values).ravel())]


def confidence_threshold(ds) -> float:
    """``confidence_threshold`` of a map (or of one combination of a sweep map): the swept
    coordinate where it is one (a sweep of ``map.confidence_threshold``), else the
    attribute; NaN where a selection still holds several values."""
    value = map_attr(ds, "confidence_threshold", "field_confidence")
    return math.nan if value is None else float(value)


def confidence_counts(ds) -> list[dict]:
    """The ``field_confidence`` flag counts of each combination of a (sweep) map: a list of
    ``{"at": {dim: value}, "threshold": t, <flag meaning>: count, ...}``, one entry for
    a plain map (``at`` empty)."""
    da = ds["field_confidence"]
    names = da.attrs["flag_meanings"].split()
    dims = [d for d in da.dims if d not in ("y", "x")]
    out = []
    for index in np.ndindex(*(da.sizes[d] for d in dims)):
        sel = ds.isel(dict(zip(dims, index, strict=True)))
        flags = sel["field_confidence"].values
        out.append({"at": {d: scalar(sel[d].values) for d in dims},
                    "threshold": confidence_threshold(sel),
                    **{name: int((flags == code).sum()) for code, name in enumerate(names)}})
    return out


def flatten_sweep(ds: xr.Dataset) -> xr.Dataset:
    """A sweep map with its swept dimensions folded into one, ``sweep_case`` (the
    combinations in order, the last parameter fastest): every variable on
    (sweep_case, y, x), each swept parameter an auxiliary coordinate on ``sweep_case``.

    For viewers that read at most three dimensions (ParaView's NetCDF CF reader refuses
    variables of more than 3 dimensions unless the first is time). A map without a sweep
    is returned as it is.
    """
    dims = [d for d in ds["critical_speed"].dims if d not in ("y", "x")]
    if not dims:
        return ds
    names = list(dims)
    shape = [ds.sizes[d] for d in names]
    grids = np.meshgrid(*(ds[d].values for d in names), indexing="ij")
    out = ds.transpose(*names, "y", "x").stack(sweep_case=names)
    out = out.drop_vars(["sweep_case", *names]).transpose("sweep_case", "y", "x")
    out = out.assign_coords(sweep_case=("sweep_case", np.arange(int(np.prod(shape))), {
        "long_name": "index of the sweep combination (" + ", ".join(names)
                     + "; the last fastest)", "units": "1"}))
    for d, g in zip(names, grids, strict=True):
        out = out.assign_coords({d: ("sweep_case", g.ravel(), dict(ds[d].attrs))})
    for v in out.data_vars:
        out[v].attrs["coordinates"] = " ".join(names)
    return out
