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
        raise DataError(f"{p}: a response map (from `wakeflutter response-map`); expected a "
                        "stability map (from `wakeflutter map`)")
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


def confidence_threshold(ds) -> float:
    """``confidence_threshold`` of a map (or of one combination of a sweep map): the swept
    coordinate where it is one (a sweep of ``map.confidence_threshold``), else the
    attribute; NaN where a selection still holds several values."""
    if "confidence_threshold" in ds.coords:
        value = np.asarray(ds.coords["confidence_threshold"].values, dtype=float)
        return float(value) if value.ndim == 0 else math.nan
    return float(ds["field_confidence"].attrs.get("confidence_threshold", math.nan))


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
        out.append({"at": {d: float(sel[d].values) for d in dims},
                    "threshold": confidence_threshold(sel),
                    **{name: int((flags == code).sum()) for code, name in enumerate(names)}})
    return out
