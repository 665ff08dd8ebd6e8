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
NO_DATA_MEANINGS = "none outside_field_or_missing_data reversed_or_stagnant_flow " \
                   "angle_outside_coefficient_table"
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


def screen_flow(model: Model, flow: dict):
    """No-data reasons of evaluated flows, and the flows with those entries made harmless.

    Returns ``reason`` (int8, ``NO_DATA_*``) and a copy of ``flow`` with a uniform
    stream wherever the reason is not ``NO_DATA_NONE`` (so that linearising never warns).
    """
    shape = np.shape(flow["phi_x"])
    reason = np.zeros(shape, dtype=np.int8)
    finite = np.ones(shape, dtype=bool)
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
                  scheduler: str | None = None) -> xr.Dataset:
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

        with dask_client(workers, scheduler):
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
        extra = "".join(f", {k} = {v:g}" for k, v in low.items() if k not in
                        ("speed", "x", "y", "instability", "frequency", "reduced_velocity"))
        lines.append(f"lowest critical  {low['speed']:.4g} m/s at x = {low['x']:.4g} D, "
                     f"y = {low['y']:.4g} D{extra} ({low['instability']}, "
                     f"{low['frequency']:.4g} Hz, V/(f1 D) = {low['reduced_velocity']:.4g})")
    else:
        lines.append("lowest critical  none: stable everywhere up to speed_max")
    return "\n".join(lines)


def write_map(ds: xr.Dataset, path) -> None:
    """Write a map to netCDF-4 with compression, atomically."""
    from .io.cf import write_cf

    write_cf(ds, path, nan_fill=("critical_speed", "onset_frequency", "reduced_velocity",
                                 "deflected_x", "deflected_y"))




# --- static equilibrium (Price): linearise about the blown-back position at each speed ----

STATIC_SPEED_STEPS = 200      # scan spacing 0.5 % of speed_max: no wider window is missed
STATIC_BISECTIONS = 34        # 2**-34 * 0.005 < 1e-9 * 0.5: 1e-9 relative at V0 >= 0.5 % Vmax


def _equilibrium(model, x, y, speed, q, iterations=30, tol=1e-12):
    """Vectorised Newton for K q = ½ρb V0² C(x + q/D): returns q and a converged mask."""
    s = model.structure
    idx = np.asarray(s.index)
    kq = 0.5 * model.density * model.chord * speed**2
    converged = np.zeros(x.size, dtype=bool)
    for _ in range(iterations):
        xq, yq = _displaced(model, x, y, q)
        flow = model.field.evaluate(xq, yq)
        lin = linearise_model(model, flow, xq, yq)
        mean = lin.mean[:, idx]
        a = lin.A[:, idx[:, None], idx[None, :]]
        resid = q @ s.stiffness_matrix.T - kq[:, None] * mean
        jac = s.stiffness_matrix[None] - kq[:, None, None] * a
        q, good, converged = newton_step(q, resid, jac, np.ones(x.size, dtype=bool),
                                         model.wake_diameter, tol)
        if converged.all() or not good.any():
            break
    return q, converged


def newton_step(state, resid, jac, ok, length: float, tol: float):
    """One batched Newton step state − jac⁻¹ resid where it can be taken.

    Rows with ``ok`` false, a non-finite residual or Jacobian, or a singular Jacobian get
    NaN (no equilibrium found from there). Returns the new state, the rows stepped, and
    the rows whose step was at most ``tol`` × ``length`` (converged).
    """
    n = jac.shape[-1]
    with np.errstate(all="ignore"):
        good = ok & np.isfinite(jac).all(axis=(1, 2)) & np.isfinite(resid).all(axis=1)
        step = np.zeros_like(state)
        good &= np.abs(np.linalg.det(np.where(good[:, None, None], jac, np.eye(n)))) > 0
        if good.any():
            step[good] = -np.linalg.solve(jac[good], resid[good][..., None])[..., 0]
    new = np.where(good[:, None], state + step, np.nan)
    converged = good & (np.abs(step).max(axis=1) / length <= tol)
    return new, good, converged


def _displaced(model, x, y, q):
    dofs = model.structure.dofs
    xq = x + (q[:, dofs.index("x")] / model.wake_diameter if "x" in dofs else 0.0)
    yq = y + (q[:, dofs.index("y")] / model.wake_diameter if "y" in dofs else 0.0)
    return xq, yq


def _stable_at(model, x, y, q, speed):
    """Routh–Hurwitz stability of the linearisation about q at each speed (arrays)."""
    xq, yq = _displaced(model, x, y, q)
    flow = model.field.evaluate(xq, yq)
    lin = linearise_model(model, flow, xq, yq)
    system = stability.assemble(model.structure, lin, model.density, model.chord)
    a = _char_at(system, speed, model.omega_ref)
    last, others = stability.hurwitz_conditions(a)
    ok = np.isfinite(a).all(axis=(0, 1))
    stable = ok & (last[0] > 0)
    for c in others:
        stable &= c[0] > 0
    divergent = ok & (a[0, 0] <= 0)
    return stable, divergent, ok, a


def _char_at(system, speed, omega_ref):
    """Characteristic-polynomial coefficients a_k at one speed per position: (2n+1, 1, N)."""
    c, k = system.at_speed(speed)
    fixed = stability.SystemMatrices(system.mass, c, np.zeros_like(c), k, np.zeros_like(k))
    a = stability.characteristic_polynomial(fixed, 1.0, omega_ref)
    return a[:, :1, :]


def evaluate_positions_static(model: Model, x: np.ndarray, y: np.ndarray):
    """Critical speeds when each speed is linearised about its static equilibrium.

    A scan over ``STATIC_SPEED_STEPS`` speeds follows the equilibrium by Newton's method
    (continuation from the previous speed, vectorised over positions); the first speed
    that is unstable — or where no equilibrium is found (the mean load exceeds what the
    springs and the wake's restoring force can hold: divergence) — is refined by
    bisection to 1e-9 relative. Returns the :class:`ChunkResult` and the deflected
    position at onset (x, y) [D].
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    base = evaluate_positions(model, x, y)        # no-data reasons at the rest position
    n = x.size
    ok = base.instability != stability.NO_DATA

    def holds(rows, speeds, q0):
        q, conv = _equilibrium(model, x[rows], y[rows], speeds, q0)
        stable, _, _, _ = _stable_at(model, x[rows], y[rows],
                                     np.where(conv[:, None], q, 0.0), speeds)
        return q, conv & stable

    idx, hi, q_lo = static_onsets(ok, np.zeros((n, model.structure.n)), model.speed_max,
                                  holds)
    vc = np.full(n, np.nan)
    kind = np.where(ok, stability.STABLE, stability.NO_DATA).astype(np.int8)
    freq = np.full(n, np.nan)
    x_def, y_def = np.full(n, np.nan), np.full(n, np.nan)
    if idx.size:
        v_on = hi
        qh, conv = _equilibrium(model, x[idx], y[idx], v_on, q_lo)
        _, divergent, _, a = _stable_at(model, x[idx], y[idx],
                                        np.where(conv[:, None], qh, q_lo), v_on)
        is_div = ~conv | divergent
        vc[idx] = v_on
        kind[idx] = np.where(is_div, stability.DIVERGENCE, stability.FLUTTER)
        w_hat = stability.onset_frequency(a, np.ones(idx.size),
                                          np.where(is_div, stability.DIVERGENCE,
                                                   stability.FLUTTER))
        freq[idx] = np.where(is_div, 0.0, w_hat * model.omega_ref / (2 * np.pi))
        xd, yd = _displaced(model, x[idx], y[idx], q_lo)
        x_def[idx], y_def[idx] = xd, yd
    res = ChunkResult(vc, kind, freq, base.no_data_reason)
    return res, x_def, y_def


def static_onsets(ok, state0, speed_max: float, holds):
    """Speeds at which a statically deflected system first fails, for a batch.

    Scans ``STATIC_SPEED_STEPS`` equal speeds up to ``speed_max``, continuing each row's
    equilibrium state from the previous speed, then bisects ``STATIC_BISECTIONS`` times
    from the last good state. ``holds(rows, speeds, states)`` returns the new states and
    whether each row still has a stable equilibrium there.

    Returns
    -------
    rows, speed, state
        The rows that fail up to speed_max, the first failing speed (the bracket's upper
        end), and the last good equilibrium state.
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
    return rows, hi, state_lo


RESULT_VARS = ("critical_speed", "instability", "onset_frequency", "no_data_reason")
STATIC_VARS = ("deflected_x", "deflected_y")
SPAN_VARS = ("mode",)


def result_vars(case: Case) -> tuple:
    """Names of the computed map variables of a case (before ``reduced_velocity``)."""
    return (*RESULT_VARS, *(STATIC_VARS if case["map"]["static_equilibrium"] else ()),
            *(SPAN_VARS if case["span"] else ()))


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
        res, xd, yd = evaluate_positions_static(model, x, y)
        out = {"deflected_x": xd, "deflected_y": yd}
    else:
        res = evaluate_positions(model, x, y)
        out = {}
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
