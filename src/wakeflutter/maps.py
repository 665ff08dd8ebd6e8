"""Stability maps: the critical speed over rest positions of the leeward conductor.

The map is computed in chunks of positions, each a pure vectorised call of the core (no
Python loop over positions or speeds); chunks can run serially (default), or on a Dask
cluster (:mod:`wakeflutter.parallel`). Results are an :class:`xarray.Dataset` on dims
(y, x) with CF attributes, written to netCDF atomically.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ._version import __version__
from .analysis import Model, build_model, linearise_model
from .case import Case, load_case
from .core import stability
from .core.sections import Tabulated
from .errors import CaseError
from .io.cf import REFERENCES, institution

# reasons why a position has no result
NO_DATA_NONE, NO_DATA_OUTSIDE, NO_DATA_REVERSED, NO_DATA_TABLE = 0, 1, 2, 3
NO_DATA_NO_EQUILIBRIUM = 4    # static equilibrium: Newton could not follow the branch
NO_DATA_MEANINGS = "none outside_field_or_missing_data reversed_or_stagnant_flow " \
                   "angle_outside_coefficient_table static_equilibrium_not_found"
REVERSED_FLOW_LIMIT = 1e-3   # φx below this: recirculation or stagnation, no quasi-static flow

DEFAULT_CHUNK = 16384  # positions per chunk: the working set stays in cache (measured fastest)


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


def screen_flow(model: Model, flow: dict, twist=0.0):
    """No-data reasons of evaluated flows, and the flows with those entries made harmless.

    ``twist`` [rad] is the static rotation added to the section's orientation θ0 (the
    angle of attack checked against a coefficient table is θ0 + twist − β). Returns
    ``reason`` (int8, ``NO_DATA_*``) and a copy of ``flow`` with a uniform stream wherever
    the reason is not ``NO_DATA_NONE`` (so that linearising never warns).
    """
    shape = np.shape(flow["phi_x"])
    reason = np.zeros(shape, dtype=np.int8)
    finite = np.ones(shape, dtype=bool)
    for k in flow:
        finite &= np.isfinite(flow[k])
    reason[~finite] = NO_DATA_OUTSIDE
    with np.errstate(invalid="ignore"):
        reversed_ = finite & (np.asarray(flow["phi_x"]) <= REVERSED_FLOW_LIMIT)
    reason[reversed_] = NO_DATA_REVERSED
    ok = reason == NO_DATA_NONE
    if isinstance(model.section, Tabulated) and not model.section.periodic \
            and not model.section.extrapolate and model.route != "force-field":
        lo, hi = model.section.range_rad
        with np.errstate(invalid="ignore"):
            alpha = model.orientation + twist - np.arctan2(flow["phi_y"], flow["phi_x"])
        out_of_table = ok & ((alpha < lo) | (alpha > hi))
        reason[out_of_table] = NO_DATA_TABLE
        ok &= ~out_of_table
    safe = {k: np.where(ok, v, 1.0 if k == "phi_x" else 0.0) for k, v in flow.items()}
    return reason, safe


def evaluate_positions(model: Model, x: np.ndarray, y: np.ndarray) -> ChunkResult:
    """Critical speeds at flat arrays of rest positions ``x``, ``y`` [D] (one chunk).

    Positions outside the field, in reversed or stagnant flow (φx ≤ 1e-3), or whose rest
    angle of attack falls outside a (non-extrapolating) coefficient table get
    ``instability = no-data`` with the reason; nothing raises for a single position.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    flow = model.field.evaluate(x, y)
    reason, safe = screen_flow(model, flow)
    ok = reason == NO_DATA_NONE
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
                  progress: bool | None = False, workers: int | None = None,
                  scheduler: str | None = None,
                  scheduler_timeout: float = 5.0) -> xr.Dataset:
    """Map of the critical speed over rest positions (x, y) of the leeward conductor.

    Parameters
    ----------
    case : path, mapping or Case
        With ``[sweep]``, each listed parameter adds a dimension (outer product).
    x, y : array_like, optional
        1-D positions [D]; default the case's ``[map] x``, ``y``.
    chunk_size : int
        Positions per vectorised chunk.
    progress : bool or None
        Show a progress bar on stderr (None: only on a terminal and for long maps).
    workers : int, optional
        Compute on a local Dask cluster of this many worker processes.
    scheduler : str, optional
        Compute on an existing Dask cluster (scheduler address).
    scheduler_timeout : float
        Seconds to wait for ``scheduler`` to answer [s].

    Returns
    -------
    xarray.Dataset
        ``critical_speed`` [m s-1] (NaN where stable or no data), ``instability`` (int8:
        0 stable, 1 flutter, 2 divergence, 3 no-data), ``onset_frequency`` [Hz],
        ``reduced_velocity`` [1] = critical_speed / (f1 D), ``no_data_reason`` (int8), on
        dims (sweep..., y, x); with static equilibrium also ``deflected_x``,
        ``deflected_y`` [D], the position at onset. The same numbers, bit for bit,
        whatever the chunking or the number of workers.
    """
    case = load_case(case)
    xs, ys = map_positions(case, x, y)
    if workers or scheduler:
        from .runner import dask_client

        with dask_client(workers, scheduler, scheduler_timeout):
            return _dask_map(case, xs, ys, chunk_size)
    sweep = case.data.get("sweep") or {}
    if not sweep:
        return _single_map(case, xs, ys, chunk_size, progress)
    names = list(sweep)
    combos = list(itertools.product(*(sweep[k] for k in names)))
    maps = []
    bar = _progress(progress, len(combos) * xs.size * ys.size, len(combos) * 8)
    for values in combos:
        sub = case.with_updates(dict(zip(names, values, strict=True)))
        maps.append(_single_map(sub, xs, ys, chunk_size, False, bar=bar))
    if bar is not None:
        bar.close()
    return _stack_sweep(maps, sweep, names)


def _stack_sweep(maps: list, sweep: dict, names: list) -> xr.Dataset:
    """Stack one map per combination of sweep values (outer product, in order)."""
    dims = [sweep_dim(k) for k in names]
    shape = [len(sweep[k]) for k in names]
    stacked = xr.concat(maps, dim="_combo", combine_attrs="override", coords="minimal")
    index = np.arange(len(maps)).reshape(shape)
    out = stacked.isel(_combo=xr.DataArray(index, dims=dims))
    for d, k in zip(dims, names, strict=True):
        out = out.assign_coords({d: (d, np.asarray(sweep[k]), {
            "long_name": k, "units": _sweep_units(k)})})
    out = out.drop_vars("_combo", errors="ignore")
    out.attrs["sweep"] = ", ".join(names)
    return out.transpose(*dims, "y", "x")


# units of the sweepable keys that have one (others are counts or names: "1")
_SWEEP_UNITS = {"diameter": "m", "mass": "kg m-1", "axis_angle": "degree",
                "orientation": "degree", "inertia": "kg m", "torsion_frequency": "Hz",
                "rotation_radius": "m", "density": "kg m-3", "speed_max": "m s-1",
                "length": "m", "tension": "N", "bending_stiffness": "N m2",
                "axial_stiffness": "N", "angle": "degree", "length_scale": "m",
                "table_speed": "m s-1", "frequency_max": "Hz"}


def _sweep_units(key: str) -> str:
    """UDUNITS string of a swept case key ("1" for ratios, counts and positions in D)."""
    return _SWEEP_UNITS.get(key.rpartition(".")[2], "1")


def _dask_map(case, xs, ys, chunk_size):
    """The map as an xarray computation over chunks (apply_ufunc, dask="parallelized"),
    sweep values included as broadcast dimensions; runs on the active Dask client."""
    import dask
    import dask.array as da

    sweep = case.data.get("sweep") or {}
    names = list(sweep)
    models = {}
    for values in itertools.product(*(sweep[k] for k in names)):
        sub = case.with_updates(dict(zip(names, values, strict=True))) if names else case
        models[values] = build_model(sub)
    rows = max(1, chunk_size // xs.size)
    # coordinates built lazily from the 1-D axes: the graph carries no full-size arrays
    gx, gy = da.meshgrid(da.from_array(xs, chunks=-1), da.from_array(ys, chunks=rows))
    X = xr.DataArray(gx, dims=("y", "x"))
    Y = xr.DataArray(gy, dims=("y", "x"))
    dtype = {"instability": np.int8, "no_data_reason": np.int8, "mode": np.int8}

    def block(xb, yb, key, names_out):
        res = map_results(models[key], xb.ravel(), yb.ravel())
        return tuple(res[k].reshape(xb.shape) for k in names_out)

    maps_ = []
    for key, model in models.items():
        # each combination by its own case: a sweep may switch static equilibrium
        names_out = result_vars(model.case)
        outs = xr.apply_ufunc(block, X, Y, kwargs={"key": key, "names_out": names_out},
                              dask="parallelized",
                              output_dtypes=[dtype.get(k, float) for k in names_out],
                              output_core_dims=[[]] * len(names_out))
        # one compute for all outputs: they share each block's task (separate calls
        # would run every block once per output)
        computed = dask.compute(*(o.data for o in outs))
        arrays = dict(zip(names_out, computed, strict=True))
        maps_.append(map_dataset(model.case, model, xs, ys, arrays))
    return maps_[0] if not names else _stack_sweep(maps_, sweep, names)


def sweep_dim(key: str) -> str:
    """Dimension name of a sweep parameter: the key without its table."""
    return key.rpartition(".")[2]


def _single_map(case, xs, ys, chunk_size, progress, bar=None):
    model = build_model(case)
    static = case["map"]["static_equilibrium"]
    gx, gy = np.meshgrid(xs, ys)
    flat_x, flat_y = gx.ravel(), gy.ravel()
    n = flat_x.size
    out = {}
    if static:
        chunk_size = min(chunk_size, 2048)
    bounds = range(0, n, chunk_size)
    own_bar = bar is None
    if own_bar:
        bar = _progress(progress, n, len(bounds))
    for start in bounds:
        stop = min(start + chunk_size, n)
        for k, v in map_results(model, flat_x[start:stop], flat_y[start:stop]).items():
            if k not in out:
                out[k] = np.empty(n, dtype=v.dtype)
            out[k][start:stop] = v
        if bar is not None:
            bar.update(stop - start)
    if own_bar and bar is not None:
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
                "flag_values": np.array(list(stability.INSTABILITY_NAMES), dtype=np.int8),
                "flag_meanings": " ".join(stability.INSTABILITY_NAMES.values())}),
            "onset_frequency": (dims, arrays["onset_frequency"], {
                "units": "Hz", "long_name": "frequency of the growing mode at onset",
                "comment": "0 for divergence"}),
            "reduced_velocity": (dims, vc / (f1 * model.chord), {
                "units": "1", "long_name": "critical speed over f1 D"}),
            "no_data_reason": (dims, arrays["no_data_reason"].astype(np.int8), {
                "long_name": "why a position has no result",
                "flag_values": np.arange(len(NO_DATA_MEANINGS.split()), dtype=np.int8),
                "flag_meanings": NO_DATA_MEANINGS}),
        },
        coords={
            "x": ("x", np.asarray(xs, dtype=float),
                  {"units": "1", "long_name": "rest position downstream of the windward "
                   "conductor, over its diameter"}),
            "y": ("y", np.asarray(ys, dtype=float),
                  {"units": "1", "long_name": "rest position across the stream, over the "
                   "windward diameter"}),
        },
        attrs={
            "Conventions": "CF-1.10",
            "title": case["title"] or "wakeflutter stability map",
            "institution": institution(),
            "source": f"wakeflutter {__version__}",
            "history": _history(),
            "references": REFERENCES,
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
    ds["quasi_steady_flags"] = (dims, quasi_steady_flags(
        case, *np.meshgrid(np.asarray(xs, float), np.asarray(ys, float)),
        vc / (f1 * model.chord)), {
        "long_name": "where the onset lies outside the quasi-steady theory's range",
        "flag_masks": np.array([QS_LOW_REDUCED_VELOCITY, QS_NEAR_WAKE], dtype=np.int8),
        "flag_meanings": "reduced_velocity_below_quasi_steady_minimum near_wake",
        "comment": "bit 1: the onset's V/(f1 D) is below [map] "
                   "quasi_steady_min_reduced_velocity; bit 2: the position is closer than "
                   "[map] near_wake_distance to a wake-making body (docs/theory.md §15). "
                   "Flagged values are not design values",
        "quasi_steady_min_reduced_velocity":
            float(case["map"]["quasi_steady_min_reduced_velocity"]),
        "near_wake_distance": float(case["map"]["near_wake_distance"]),
        "near_wake_distance_units": "1"})
    import json

    from .analysis import wake_bodies

    # JSON text (a netCDF round trip keeps it, a 1-element array would come back a scalar);
    # an empty list: the flow has no wake-making body
    ds.attrs["wake_bodies"] = json.dumps([[float(b[0]), float(b[1])] for b in wake_bodies(case)])
    ds.attrs["wake_bodies_comment"] = "[x, y] [D] of each wake-making body"
    where = "midspan position" if case["span"] else "position"
    for name, axis in (("deflected_x", "x"), ("deflected_y", "y")):
        if name in arrays:
            ds[name] = (dims, arrays[name], {
                "units": "1", "long_name": f"{axis} of the statically deflected {where} at "
                "onset, over the windward diameter"})
    if "mode" in arrays:
        ds["mode"] = (dims, arrays["mode"].astype(np.int8), {
            "units": "1", "long_name": "spanwise mode number of the growing mode at onset",
            "comment": "1-based, in order of natural frequency; 0 where stable or no data",
            "valid_min": np.int8(0)})
        sp = case["span"]
        ds.attrs.update({
            "span_length": sp["length"], "span_length_units": "m",
            "span_tension": sp["tension"], "span_tension_units": "N",
            "span_bending_stiffness": sp["bending_stiffness"],
            "span_bending_stiffness_units": "N m2",
            "span_boundary": model.span.modes.boundary, "span_modes": sp["modes"],
            "span_points": sp["points"],
            "span_natural_frequencies": model.span.natural_frequencies,
            "span_natural_frequencies_units": "Hz",
            "span_natural_frequencies_comment": "every plane's modes, plane 1 first",
            "position_meaning": "x, y are the spacer-end (span-end) positions"})
    ds.attrs["static_equilibrium"] = int(bool(case["map"]["static_equilibrium"]))
    if case["map"].get("contours"):
        ds.attrs["contours"] = np.asarray(case["map"]["contours"], dtype=float)
    return ds


QS_LOW_REDUCED_VELOCITY, QS_NEAR_WAKE = 1, 2   # bits of quasi_steady_flags


def quasi_steady_flags(case: Case, x, y, reduced_velocity) -> np.ndarray:
    """Bit flags marking results outside the quasi-steady theory's range (int8).

    ``QS_LOW_REDUCED_VELOCITY`` where an onset's V/(f1 D) is below ``[map]
    quasi_steady_min_reduced_velocity``; ``QS_NEAR_WAKE`` where the position (x, y) [D] is
    closer than ``[map] near_wake_distance`` to a wake-making body (docs/theory.md §15).
    """
    from .analysis import wake_bodies

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    rv = np.asarray(reduced_velocity, dtype=float)
    flags = np.zeros(np.broadcast_shapes(x.shape, y.shape, rv.shape), dtype=np.int8)
    with np.errstate(invalid="ignore"):
        low = np.isfinite(rv) & (rv < case["map"]["quasi_steady_min_reduced_velocity"])
    flags[low] |= QS_LOW_REDUCED_VELOCITY
    d = case["map"]["near_wake_distance"]
    for bx, by in wake_bodies(case):
        flags[np.hypot(x - bx, y - by) < d] |= QS_NEAR_WAKE
    return flags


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
    has = np.isin(kind, stability.UNSTABLE_KINDS)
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
        idx = np.unravel_index(int(np.argmin(vc)), vc.shape)
        dims = ds["critical_speed"].dims
        where = {d: float(ds[d].values[i]) for d, i in zip(dims, idx, strict=True)}
        out["lowest_critical_speed"] = {
            "speed": float(vc[idx]), **where,
            "instability": stability.INSTABILITY_NAMES[int(kind[idx])],
            "frequency": float(ds["onset_frequency"].values[idx]),
            "reduced_velocity": float(ds["reduced_velocity"].values[idx]),
        }
        if "mode" in ds:
            out["lowest_critical_speed"]["mode"] = int(ds["mode"].values[idx])
        if "quasi_steady_flags" in ds:
            flags = ds["quasi_steady_flags"].values
            out["lowest_critical_speed"]["quasi_steady_flags"] = int(flags[idx])
            out["unstable_outside_quasi_steady_range"] = int(((flags != 0) & has).sum())
    return out


def format_summary(summary: dict) -> str:
    """Human-readable lines for :func:`summarize`."""
    lines = [f"positions        {summary['positions']}",
             f"unstable         {100 * summary['fraction_unstable']:.1f} % "
             f"(flutter {summary['counts']['flutter']}, divergence "
             f"{summary['counts']['divergence']}, "
             + (f"galloping {summary['counts']['galloping']}, "
                if summary['counts'].get('galloping') else "")
             + f"stable {summary['counts']['stable']}, "
             f"no data {summary['counts']['no-data']})"]
    if summary["no_data_reasons"]:
        lines.append("no data because  " + ", ".join(
            f"{k.replace('_', ' ')}: {v}" for k, v in summary["no_data_reasons"].items()))
    low = summary["lowest_critical_speed"]
    if low:
        extra = "".join(f", {k} = {v:g}" for k, v in low.items() if k not in
                        ("speed", "x", "y", "instability", "frequency", "reduced_velocity",
                         "quasi_steady_flags"))
        lines.append(f"lowest critical  {low['speed']:.4g} m/s at x = {low['x']:.4g} D, "
                     f"y = {low['y']:.4g} D{extra} ({low['instability']}, "
                     f"{low['frequency']:.4g} Hz, V/(f1 D) = {low['reduced_velocity']:.4g})")
        if low.get("quasi_steady_flags"):
            lines.append("warning          the lowest onset is outside the quasi-steady range ("
                         + ", ".join(_qs_reasons(low["quasi_steady_flags"]))
                         + "): not a design value")
    else:
        lines.append("lowest critical  none: stable everywhere up to speed_max")
    if summary.get("unstable_outside_quasi_steady_range"):
        lines.append(f"quasi-steady     {summary['unstable_outside_quasi_steady_range']} "
                     "unstable positions flagged outside the theory's range "
                     "(quasi_steady_flags)")
    return "\n".join(lines)


def _qs_reasons(flags: int) -> list[str]:
    out = []
    if flags & QS_LOW_REDUCED_VELOCITY:
        out.append("reduced velocity below the quasi-steady minimum")
    if flags & QS_NEAR_WAKE:
        out.append("in the near wake")
    return out


def write_map(ds: xr.Dataset, path) -> None:
    """Write a map to netCDF-4 with compression, atomically."""
    from .io.cf import write_cf

    write_cf(ds, path, nan_fill=("critical_speed", "onset_frequency", "reduced_velocity",
                                 "deflected_x", "deflected_y"))




# --- static equilibrium (Price): linearise about the blown-back position at each speed ----

STATIC_SPEED_STEPS = 200      # scan spacing 0.5 % of speed_max: no wider window is missed
STATIC_BISECTIONS = 34        # 2**-34 * 0.005 < 1e-9 * 0.5: 1e-9 relative at V0 >= 0.5 % Vmax
NEWTON_ITERATIONS = 40
NEWTON_TOL = 1e-12            # converged: full step below this fraction of max(D, |q|)
NEWTON_HALVINGS = 12          # a trial outside the field is pulled back by halving the step
BRANCH_TOL = 1e-3             # re-solve within this fraction of max(D, |q|): same branch
FOLD_TOL = 1e-2               # K(V) scaled to a unit structural diagonal has a singular value
                              # below this at the last equilibrium: a fold (~1e-6 there)


def newton_solve(evaluate, state0, scale, iterations: int = NEWTON_ITERATIONS,
                 tol: float = NEWTON_TOL):
    """Batched, safeguarded Newton iteration for residual(state) = 0.

    ``evaluate(rows, state)`` returns the residual (m, n), its Jacobian (m, n, n) and a
    mask of rows where both are finite (the trial lies inside the data). A step whose trial
    is not finite is halved up to ``NEWTON_HALVINGS`` times: a trial iterate is never an
    error, only a row that cannot move. A row converges when a full step is at most ``tol``
    times ``scale(state)`` in every component.

    Returns
    -------
    state, converged
        The last iterate (NaN where no finite iterate was found) and the converged rows.
    """
    state = np.array(state0, dtype=float, copy=True)
    n_rows, n = state.shape
    resid, jac, alive = evaluate(np.arange(n_rows), state)
    converged = np.zeros(n_rows, dtype=bool)
    for _ in range(iterations):
        act = np.flatnonzero(alive & ~converged)
        if act.size == 0:
            break
        with np.errstate(all="ignore"):
            j = jac[act]
            solvable = np.isfinite(np.linalg.cond(j))
            step = np.zeros((act.size, n))
            if solvable.any():
                step[solvable] = -np.linalg.solve(j[solvable],
                                                  resid[act][solvable][..., None])[..., 0]
        alive[act[~solvable]] = False
        act, step = act[solvable], step[solvable]
        factor = np.ones(act.size)
        found = np.zeros(act.size, dtype=bool)
        pending = np.arange(act.size)
        for _h in range(NEWTON_HALVINGS + 1):
            trial = state[act[pending]] + factor[pending, None] * step[pending]
            r, jj, fin = evaluate(act[pending], trial)
            done = pending[fin]
            resid[act[done]], jac[act[done]] = r[fin], jj[fin]
            state[act[done]] = trial[fin]
            found[done] = True
            pending = pending[~fin]
            if pending.size == 0:
                break
            factor[pending] *= 0.5
        alive[act[~found]] = False
        full = found & (factor == 1.0)
        small = (np.abs(step) <= tol * scale(state[act])).all(axis=1)
        converged[act[full & small]] = True
    state[~alive & ~converged] = np.nan
    return state, converged


@dataclass(frozen=True)
class StaticProblem:
    """What the static continuation needs of a batch of rest positions (sections or spans).

    ``solve(rows, speeds, state0)`` returns the equilibrium states, a converged mask and the
    no-data reason at each converged equilibrium (``NO_DATA_NONE`` where it lies in the
    data); ``stable(rows, speeds, states)`` whether the linearisation about converged
    equilibria is stable; ``system(rows, states)`` that linearisation; ``scale(states)``
    the length (or angle) of each component against which changes are judged.
    """

    solve: object
    stable: object
    system: object
    scale: object


@dataclass(frozen=True)
class StaticOnsets:
    """Result of :func:`static_continuation` for the rows that lose stability."""

    rows: np.ndarray
    speed: np.ndarray        # the critical speed [m s-1]: upper end of the final bracket
    kind: np.ndarray         # FLUTTER or DIVERGENCE, NO_DATA where the data ran out
    reason: np.ndarray       # no-data reason (NO_DATA_* ) where kind is NO_DATA
    state: np.ndarray        # the equilibrium the onset is linearised at
    system: stability.SystemMatrices   # linearisation about ``state``


def static_continuation(problem: StaticProblem, ok, n_state: int, speed_max: float):
    """Follow each row's static equilibrium in V0 and find where, and how, it fails.

    A scan of ``STATIC_SPEED_STEPS`` speeds, each continued by Newton's method from the
    previous equilibrium, finds the first speed whose equilibrium is unstable or missing;
    ``STATIC_BISECTIONS`` bisections bracket it to 1e-9 relative. The failure is then
    classified on the tracked branch (docs/theory.md §9):

    - the equilibrium at the bracket's upper end exists on the same branch and is unstable:
      divergence if det K(V) changed sign (a real root crossed zero), else flutter;
    - it exists but has left the data (outside the field, reversed flow, outside the
      table): no data, with that reason;
    - otherwise, if K(V) at the last equilibrium is singular to the bracket's resolution:
      a fold of the static branch (the equilibrium ceases to exist), divergence;
    - it no longer exists otherwise: no data, ``NO_DATA_NO_EQUILIBRIUM`` (Newton could not
      follow the branch; never reported as an instability).
    """
    def holds(rows, speeds, state0):
        state, conv, reason = problem.solve(rows, speeds, state0)
        good = conv & (reason == NO_DATA_NONE)
        if good.any():
            good[good] = problem.stable(rows[good], speeds[good], state[good])
        return state, good

    rows, lo, hi, state_lo = static_onsets(ok, np.zeros((ok.size, n_state)), speed_max, holds)
    kind = np.full(rows.size, stability.NO_DATA, dtype=np.int8)
    reason = np.full(rows.size, NO_DATA_NO_EQUILIBRIUM, dtype=np.int8)
    if rows.size == 0:
        empty = problem.system(rows, state_lo)
        return StaticOnsets(rows, hi, kind, reason, state_lo, empty)
    state_hi, conv, reason_hi = problem.solve(rows, hi, state_lo)
    with np.errstate(invalid="ignore"):
        same = conv & (np.abs(state_hi - state_lo) <= BRANCH_TOL * problem.scale(state_lo)
                       ).all(axis=1)
    state = np.where(same[:, None], state_hi, state_lo)
    system = problem.system(rows, state)
    in_data = same & (reason_hi == NO_DATA_NONE)
    unstable = np.zeros(rows.size, dtype=bool)
    if in_data.any():
        unstable[in_data] = ~problem.stable(rows[in_data], hi[in_data], state[in_data])
    _, k_hi = system.at_speed(hi)
    _, k_lo = system.at_speed(lo)
    det_hi = np.linalg.det(_scaled(k_hi, system.stiffness0))
    kind[unstable] = np.where(det_hi[unstable] <= 0, stability.DIVERGENCE, stability.FLUTTER)
    left = same & (reason_hi != NO_DATA_NONE)
    reason[left] = reason_hi[left]
    with np.errstate(all="ignore"):
        sv = np.linalg.svd(_scaled(k_lo, system.stiffness0), compute_uv=False)
    # at a fold Newton fails at or just before the turning point, so the re-solve at hi
    # may still converge (and be stable): what marks the fold is the singular K(V)
    fold = ~unstable & ~left & (sv[:, -1] <= FOLD_TOL)
    kind[fold] = stability.DIVERGENCE
    reason[kind != stability.NO_DATA] = NO_DATA_NONE
    return StaticOnsets(rows, hi, kind, reason, state, system)


def _scaled(k, k0):
    """K S-scaled by the structural stiffness, S = diag(K0)^-1/2, so that translations and
    rotations are compared in one unit (det and singular values are then meaningful)."""
    d = np.sqrt(np.abs(np.diagonal(np.asarray(k0), axis1=-2, axis2=-1)))
    s = 1.0 / np.where(d > 0, d, 1.0)
    return k * s[..., :, None] * s[..., None, :]


def deflected_state(model: Model, x, y, q):
    """Position [D] and twist [rad] of sections at rest positions (x, y) displaced by q.

    ``q`` (N, n) holds the structure's DOFs (u, v [m], θ [rad]) in its order.
    """
    dofs = model.structure.dofs
    d = model.wake_diameter
    xq = x + (q[:, dofs.index("x")] / d if "x" in dofs else 0.0)
    yq = y + (q[:, dofs.index("y")] / d if "y" in dofs else 0.0)
    twist = q[:, dofs.index("t")] if "t" in dofs else np.zeros(np.shape(x))
    return xq, yq, twist


def _section_scale(model: Model):
    dofs = model.structure.dofs
    is_angle = np.array([d == "t" for d in dofs])

    def scale(q):
        return np.where(is_angle, np.maximum(1.0, np.abs(q)),
                        np.maximum(model.wake_diameter, np.abs(q)))
    return scale


def _finite_flow(flow):
    shape = np.shape(flow["phi_x"])
    finite = np.ones(shape, dtype=bool)
    for v in flow.values():
        finite &= np.isfinite(v)
    finite &= np.hypot(flow["phi_x"], flow["phi_y"]) > 0
    return finite, {k: np.where(finite, v, 1.0 if k == "phi_x" else 0.0)
                    for k, v in flow.items()}


def section_problem(model: Model, x, y) -> StaticProblem:
    """The :class:`StaticProblem` of sections at rest positions x, y [D] (flat arrays).

    The equilibrium K q = ½ρb V0² C(x + q/D, θ0 + θ) includes the static twist θ in the
    angle of attack; its Jacobian is K(V0) of the linearised system. Trial iterates may
    leave a coefficient table (the table is extrapolated for them); only the converged
    equilibrium is screened.
    """
    s = model.structure
    idx = np.asarray(s.index)
    k_struct = s.stiffness_matrix

    def solve(rows, speeds, state0):
        kq = 0.5 * model.density * model.chord * np.asarray(speeds, dtype=float) ** 2

        def evaluate(sub, q):
            xq, yq, tw = deflected_state(model, x[rows[sub]], y[rows[sub]], q)
            finite, flow = _finite_flow(model.field.evaluate(xq, yq))
            lin = linearise_model(model, flow, xq, yq, twist=tw, extrapolate=True)
            mean = lin.mean[:, idx]
            a = lin.A[:, idx[:, None], idx[None, :]]
            with np.errstate(all="ignore"):
                resid = q @ k_struct.T - kq[sub, None] * mean
                jac = k_struct[None] - kq[sub, None, None] * a
            finite &= np.isfinite(resid).all(axis=1) & np.isfinite(jac).all(axis=(1, 2))
            return resid, jac, finite

        q, conv = newton_solve(evaluate, state0, _section_scale(model))
        reason = np.full(rows.size, NO_DATA_NO_EQUILIBRIUM, dtype=np.int8)
        if conv.any():
            xq, yq, tw = deflected_state(model, x[rows[conv]], y[rows[conv]], q[conv])
            reason[conv], _ = screen_flow(model, model.field.evaluate(xq, yq), twist=tw)
        return q, conv, reason

    def system(rows, q):
        q = np.where(np.isfinite(q), q, 0.0)
        xq, yq, tw = deflected_state(model, x[rows], y[rows], q)
        _, safe = screen_flow(model, model.field.evaluate(xq, yq), twist=tw)
        lin = linearise_model(model, safe, xq, yq, twist=tw)
        return stability.assemble(s, lin, model.density, model.chord)

    def stable(rows, speeds, q):
        a = _char_at(system(rows, q), speeds, model.omega_ref)
        last, others = stability.hurwitz_conditions(a)
        good = np.isfinite(a).all(axis=(0, 1)) & (last[0] > 0)
        for c in others:
            good &= c[0] > 0
        return good

    return StaticProblem(solve=solve, stable=stable, system=system,
                         scale=_section_scale(model))


def _char_at(system, speed, omega_ref):
    """Characteristic-polynomial coefficients a_k at one speed per position: (2n+1, 1, N)."""
    c, k = system.at_speed(speed)
    fixed = stability.SystemMatrices(system.mass, c, np.zeros_like(c), k, np.zeros_like(k))
    a = stability.characteristic_polynomial(fixed, 1.0, omega_ref)
    return a[:, :1, :]


def equilibrium_at(model: Model, x, y, speed, state0=None):
    """Static equilibria q [m, m, rad] of sections at one speed each (no continuation).

    Returns q (N, n), the converged mask and the no-data reason at each equilibrium.
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    y = np.atleast_1d(np.asarray(y, dtype=float))
    speed = np.broadcast_to(np.asarray(speed, dtype=float), x.shape)
    q0 = np.zeros((x.size, model.structure.n)) if state0 is None else np.atleast_2d(state0)
    return section_problem(model, x, y).solve(np.arange(x.size), speed, q0)


def evaluate_positions_static(model: Model, x: np.ndarray, y: np.ndarray):
    """Critical speeds when each speed is linearised about its static equilibrium.

    The equilibrium, twist included, is continued in V0 and its loss classified by
    :func:`static_continuation`. Returns the :class:`ChunkResult` and the deflected
    position at onset (x, y) [D] and twist [rad].
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    base = evaluate_positions(model, x, y)        # no-data reasons at the rest position
    n = x.size
    ok = base.instability != stability.NO_DATA
    onsets = static_continuation(section_problem(model, x, y), ok, model.structure.n,
                                 model.speed_max)
    idx = onsets.rows
    vc = np.full(n, np.nan)
    kind = np.where(ok, stability.STABLE, stability.NO_DATA).astype(np.int8)
    reason = base.no_data_reason.copy()
    freq = np.full(n, np.nan)
    x_def, y_def, twist = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    if idx.size:
        has = onsets.kind != stability.NO_DATA
        vc[idx] = np.where(has, onsets.speed, np.nan)
        kind[idx] = onsets.kind
        reason[idx] = onsets.reason
        a = _char_at(onsets.system, onsets.speed, model.omega_ref)
        w_hat = stability.onset_frequency(a, np.ones(idx.size), onsets.kind)
        freq[idx] = np.where(onsets.kind == stability.FLUTTER,
                             w_hat * model.omega_ref / (2 * np.pi),
                             np.where(has, 0.0, np.nan))
        xd, yd, tw = deflected_state(model, x[idx], y[idx], onsets.state)
        x_def[idx] = np.where(has, xd, np.nan)
        y_def[idx] = np.where(has, yd, np.nan)
        twist[idx] = np.where(has, tw, np.nan)
    return ChunkResult(vc, kind, freq, reason), x_def, y_def, twist


def static_onsets(ok, state0, speed_max: float, holds):
    """Speeds at which a statically deflected system first fails, for a batch.

    Scans ``STATIC_SPEED_STEPS`` equal speeds up to ``speed_max``, continuing each row's
    equilibrium state from the previous speed, then bisects ``STATIC_BISECTIONS`` times
    from the last good state. ``holds(rows, speeds, states)`` returns the new states and
    whether each row still has a stable equilibrium there.

    Returns
    -------
    rows, lo, hi, state
        The rows that fail up to speed_max, the final bracket [lo, hi] of speeds (hi the
        first failing one), and the last good equilibrium state (at lo).
    """
    state = state0.copy()
    v_lo = np.zeros(ok.size)
    v_hi = np.full(ok.size, np.nan)
    active = np.flatnonzero(ok)
    for v in speed_max * np.arange(1, STATIC_SPEED_STEPS + 1) / STATIC_SPEED_STEPS:
        if active.size == 0:
            break
        new, good = holds(active, np.full(active.size, v), state[active])
        state[active[good]] = new[good]
        v_lo[active[good]] = v
        v_hi[active[~good]] = v
        active = active[good]
    rows = np.flatnonzero(np.isfinite(v_hi))
    lo, hi, state_lo = v_lo[rows], v_hi[rows], state[rows]
    for _ in range(STATIC_BISECTIONS):
        if rows.size == 0:
            break
        mid = 0.5 * (lo + hi)
        new, good = holds(rows, mid, state_lo)
        lo = np.where(good, mid, lo)
        state_lo = np.where(good[:, None], new, state_lo)
        hi = np.where(good, hi, mid)
    return rows, lo, hi, state_lo


RESULT_VARS = ("critical_speed", "instability", "onset_frequency", "no_data_reason")
STATIC_VARS = ("deflected_x", "deflected_y")
SPAN_VARS = ("mode",)


def result_vars(case: Case) -> tuple:
    """Names of the computed map variables of a case (before ``reduced_velocity``)."""
    return (*RESULT_VARS, *(STATIC_VARS if case["map"]["static_equilibrium"] else ()),
            *(SPAN_VARS if case["span"] else ()))


def label_kinds(model: Model, res: ChunkResult) -> ChunkResult:
    """The result with oscillatory onsets of one-translation-DOF systems named galloping."""
    kind = stability.name_oscillatory(res.instability, model.structure.dofs)
    return ChunkResult(res.critical_speed, kind, res.onset_frequency, res.no_data_reason)


def map_results(model: Model, x: np.ndarray, y: np.ndarray) -> dict:
    """The map variables at flat positions, by the case's method (section or span, with or
    without static equilibrium): the one evaluation that serial, chunked, resumed and Dask
    runs share."""
    static = model.case["map"]["static_equilibrium"]
    if model.span is not None:
        from .spans import evaluate_span_positions, evaluate_span_static

        if static:
            res, mode, xd, yd = evaluate_span_static(model, x, y)
            out = {"deflected_x": xd, "deflected_y": yd, "mode": mode}
        else:
            res, mode, _ = evaluate_span_positions(model, x, y)
            out = {"mode": mode}
    elif static:
        res, xd, yd, _ = evaluate_positions_static(model, x, y)
        out = {"deflected_x": xd, "deflected_y": yd}
    else:
        res = evaluate_positions(model, x, y)
        out = {}
    res = label_kinds(model, res)
    for k in RESULT_VARS:
        out[k] = getattr(res, k)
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
