"""Stability maps: the critical speed over rest positions of the leeward conductor.

The map is computed in chunks of positions, each a pure vectorised call of the core (no
Python loop over positions or speeds); chunks can run serially (default), or on a Dask
cluster (:mod:`wakeflutter.parallel`). Results are an :class:`xarray.Dataset` on dims
(y, x) with CF attributes, written to netCDF atomically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from ._version import __version__
from .analysis import Model, build_model, linearise_model
from .case import Case, load_case
from .core import stability
from .core.sections import Tabulated
from .errors import CaseError

# reasons why a position has no result
NO_DATA_NONE, NO_DATA_OUTSIDE, NO_DATA_REVERSED, NO_DATA_TABLE = 0, 1, 2, 3
NO_DATA_MEANINGS = "none outside_field_or_missing_data reversed_or_stagnant_flow " \
                   "angle_outside_coefficient_table"
REVERSED_FLOW_LIMIT = 1e-3   # φx below this: recirculation or stagnation, no quasi-static flow

DEFAULT_CHUNK = 8192   # positions per chunk: fits the working set in cache (measured fastest)


def grid_axis(spec, name: str) -> np.ndarray:
    """Positions [D] of a [map] axis: ``{start, stop, num}`` or an explicit list."""
    if spec is None:
        raise CaseError(f"[map] {name} is not given: use {{ start, stop, num }} or a list")
    if isinstance(spec, dict):
        return np.linspace(spec["start"], spec["stop"], spec["num"])
    return np.asarray(spec, dtype=float)


@dataclass(frozen=True)
class ChunkResult:
    """Map results for a flat batch of positions."""

    critical_speed: np.ndarray
    instability: np.ndarray
    onset_frequency: np.ndarray
    no_data_reason: np.ndarray


def evaluate_positions(model: Model, x: np.ndarray, y: np.ndarray) -> ChunkResult:
    """Critical speeds at flat arrays of rest positions ``x``, ``y`` [D] (one chunk).

    Positions outside the field, in reversed or stagnant flow (φx ≤ 1e-3), or whose rest
    angle of attack falls outside a (non-extrapolating) coefficient table get
    ``instability = no-data`` with the reason; nothing raises for a single position.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    flow = model.field.evaluate(x, y)
    reason = np.zeros(x.size, dtype=np.int8)
    finite = np.ones(x.size, dtype=bool)
    for k in flow:
        finite &= np.isfinite(flow[k])
    reason[~finite] = NO_DATA_OUTSIDE
    reversed_ = finite & (np.asarray(flow["phi_x"]) <= REVERSED_FLOW_LIMIT)
    reason[reversed_] = NO_DATA_REVERSED
    ok = reason == NO_DATA_NONE
    if isinstance(model.section, Tabulated) and not model.section.periodic \
            and not model.section.extrapolate:
        lo, hi = model.section.range_rad
        with np.errstate(invalid="ignore"):
            alpha = model.orientation - np.arctan2(flow["phi_y"], flow["phi_x"])
        out_of_table = ok & ((alpha < lo) | (alpha > hi))
        reason[out_of_table] = NO_DATA_TABLE
        ok &= ~out_of_table
    safe = {k: np.where(ok, v, 1.0 if k == "phi_x" else 0.0) for k, v in flow.items()}
    lin = linearise_model(model, safe, x, y)
    system = stability.assemble(model.structure, lin, model.density, model.chord)
    onset = stability.critical_speed(system, model.speed_max, model.omega_ref,
                                     valid=ok & lin.valid)
    kind = onset.instability.copy()
    kind[~ok] = stability.NO_DATA
    vc = np.where(ok, onset.critical_speed, np.nan)
    freq = np.where(ok, onset.frequency, np.nan)
    reason[(kind == stability.NO_DATA) & (reason == NO_DATA_NONE)] = NO_DATA_OUTSIDE
    return ChunkResult(vc, kind.astype(np.int8), freq, reason)


def map_positions(case, x=None, y=None):
    """The (x, y) axes [D] of a map: the arguments, or the case's [map] grid."""
    case = load_case(case)
    xs = grid_axis(case["map"].get("x"), "x") if x is None else np.asarray(x, dtype=float)
    ys = grid_axis(case["map"].get("y"), "y") if y is None else np.asarray(y, dtype=float)
    if xs.ndim != 1 or ys.ndim != 1 or xs.size == 0 or ys.size == 0:
        raise CaseError("map positions x and y must be non-empty 1-D arrays")
    return xs, ys


def stability_map(case, x=None, y=None, *, chunk_size: int = DEFAULT_CHUNK,
                  progress: bool | None = False) -> xr.Dataset:
    """Map of the critical speed over rest positions (x, y) of the leeward conductor.

    Parameters
    ----------
    case : path, mapping or Case
    x, y : array_like, optional
        1-D positions [D]; default the case's ``[map] x``, ``y``.
    chunk_size : int
        Positions per vectorised chunk (memory ~ 3 kB per position).
    progress : bool or None
        Show a progress bar on stderr (None: only on a terminal and for long maps).

    Returns
    -------
    xarray.Dataset
        ``critical_speed`` [m s-1] (NaN where stable or no data), ``instability`` (int8:
        0 stable, 1 flutter, 2 divergence, 3 no-data), ``onset_frequency`` [Hz],
        ``reduced_velocity`` [1] = critical_speed / (f1 D), ``no_data_reason`` (int8), on
        dims (y, x).
    """
    case = load_case(case)
    model = build_model(case)
    xs, ys = map_positions(case, x, y)
    gx, gy = np.meshgrid(xs, ys)
    flat_x, flat_y = gx.ravel(), gy.ravel()
    n = flat_x.size
    out = {
        "critical_speed": np.full(n, np.nan),
        "instability": np.full(n, stability.NO_DATA, dtype=np.int8),
        "onset_frequency": np.full(n, np.nan),
        "no_data_reason": np.zeros(n, dtype=np.int8),
    }
    bounds = range(0, n, chunk_size)
    bar = _progress(progress, n, len(bounds))
    for start in bounds:
        stop = min(start + chunk_size, n)
        res = evaluate_positions(model, flat_x[start:stop], flat_y[start:stop])
        for k in out:
            out[k][start:stop] = getattr(res, k)
        if bar is not None:
            bar.update(stop - start)
    if bar is not None:
        bar.close()
    shape = gy.shape
    return map_dataset(case, model, xs, ys, {k: v.reshape(shape) for k, v in out.items()})


def _progress(progress, n, n_chunks):
    import sys

    if progress is None:
        progress = sys.stderr.isatty() and n_chunks > 4
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=n, unit="pos", unit_scale=True, file=sys.stderr, desc="map")


def map_dataset(case: Case, model: Model, xs, ys, arrays: dict) -> xr.Dataset:
    """Package map arrays (each (y, x)) as a CF-annotated :class:`xarray.Dataset`."""
    f1 = model.structure.reference_frequency
    vc = arrays["critical_speed"]
    dims = ("y", "x")
    ds = xr.Dataset(
        {
            "critical_speed": (dims, vc, {
                "units": "m s-1", "long_name": "critical free-stream speed",
                "comment": "lowest speed in (0, speed_max] with a growing eigenvalue; NaN "
                           "where stable up to speed_max or no data"}),
            "instability": (dims, arrays["instability"].astype(np.int8), {
                "long_name": "kind of instability at the critical speed",
                "flag_values": np.array([0, 1, 2, 3], dtype=np.int8),
                "flag_meanings": "stable flutter divergence no-data"}),
            "onset_frequency": (dims, arrays["onset_frequency"], {
                "units": "Hz", "long_name": "frequency of the growing mode at onset",
                "comment": "0 for divergence"}),
            "reduced_velocity": (dims, vc / (f1 * model.chord), {
                "units": "1", "long_name": "critical speed over f1 D"}),
            "no_data_reason": (dims, arrays["no_data_reason"].astype(np.int8), {
                "long_name": "why a position has no result",
                "flag_values": np.array([0, 1, 2, 3], dtype=np.int8),
                "flag_meanings": NO_DATA_MEANINGS}),
        },
        coords={
            "x": ("x", np.asarray(xs, dtype=float),
                  {"units": "1", "long_name": "rest position downstream of the windward "
                   "conductor, over its diameter", "axis": "X"}),
            "y": ("y", np.asarray(ys, dtype=float),
                  {"units": "1", "long_name": "rest position across the stream, over the "
                   "windward diameter", "axis": "Y"}),
        },
        attrs={
            "Conventions": "CF-1.10",
            "title": case["title"] or "wakeflutter stability map",
            "institution": "",
            "source": f"wakeflutter {__version__}",
            "history": _history(),
            "references": "quasi-static theory of bodies in non-uniform cross-flow; "
                          "Simpson (1971), Price (1975)",
            "case_toml": case.text,
            "case_file": case.source,
            "wakeflutter_version": __version__,
            "speed_max": model.speed_max,
            "speed_max_units": "m s-1",
            "route": case["map"]["route"],
            "field": model.field.describe(),
            "section": model.section.describe(),
            "reference_frequency": f1,
            "conductor_diameter": model.chord,
        },
    )
    if case["map"].get("contours"):
        ds.attrs["contours"] = np.asarray(case["map"]["contours"], dtype=float)
    return ds


def _history():
    import datetime as dt
    import sys
    from pathlib import Path

    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{now}: wakeflutter {__version__}: " + " ".join(
        [Path(sys.argv[0]).name, *sys.argv[1:]])


def summarize(ds: xr.Dataset) -> dict:
    """Fraction unstable, lowest critical speed and where, its kind and frequency."""
    kind = ds["instability"].values
    n = kind.size
    has = np.isin(kind, (stability.FLUTTER, stability.DIVERGENCE))
    counts = {name: int((kind == code).sum()) for code, name in
              stability.INSTABILITY_NAMES.items()}
    reasons = ds["no_data_reason"].values
    meanings = ds["no_data_reason"].attrs["flag_meanings"].split()
    out = {
        "positions": int(n),
        "counts": counts,
        "fraction_unstable": float(has.sum() / n) if n else 0.0,
        "no_data_reasons": {meanings[i]: int((reasons == i).sum())
                            for i in range(1, len(meanings)) if (reasons == i).any()},
        "lowest_critical_speed": None,
    }
    if has.any():
        vc = np.where(has, ds["critical_speed"].values, np.inf)
        j, i = np.unravel_index(int(np.argmin(vc)), vc.shape)
        out["lowest_critical_speed"] = {
            "speed": float(vc[j, i]), "x": float(ds.x.values[i]), "y": float(ds.y.values[j]),
            "instability": stability.INSTABILITY_NAMES[int(kind[j, i])],
            "frequency": float(ds["onset_frequency"].values[j, i]),
            "reduced_velocity": float(ds["reduced_velocity"].values[j, i]),
        }
    return out


def format_summary(summary: dict) -> str:
    """Human-readable lines for :func:`summarize`."""
    lines = [f"positions        {summary['positions']}",
             f"unstable         {100 * summary['fraction_unstable']:.1f} % "
             f"(flutter {summary['counts']['flutter']}, divergence "
             f"{summary['counts']['divergence']}, stable {summary['counts']['stable']}, "
             f"no data {summary['counts']['no-data']})"]
    if summary["no_data_reasons"]:
        lines.append("no data because  " + ", ".join(
            f"{k.replace('_', ' ')}: {v}" for k, v in summary["no_data_reasons"].items()))
    low = summary["lowest_critical_speed"]
    if low:
        lines.append(f"lowest critical  {low['speed']:.4g} m/s at x = {low['x']:.4g} D, "
                     f"y = {low['y']:.4g} D ({low['instability']}, "
                     f"{low['frequency']:.4g} Hz, V/(f1 D) = {low['reduced_velocity']:.4g})")
    else:
        lines.append("lowest critical  none: stable everywhere up to speed_max")
    return "\n".join(lines)


def write_map(ds: xr.Dataset, path) -> None:
    """Write a map to netCDF-4 with compression, atomically."""
    from .io.atomic import atomic_path

    enc = {v: {"zlib": True, "complevel": 4} for v in ds.data_vars}
    for v in ("critical_speed", "onset_frequency", "reduced_velocity"):
        if v in ds:
            enc[v]["_FillValue"] = np.nan
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, format="NETCDF4", engine="netcdf4", encoding=enc)


