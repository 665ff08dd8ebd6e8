"""Stability maps: the critical speed over rest positions of the leeward conductor.

The map is computed in chunks of positions, each a pure vectorised call of the engine
(:func:`wakeflutter.engine.evaluate`; no Python loop over positions or speeds); chunks
run serially (default), or on a Dask cluster (:mod:`wakeflutter.parallel`). Results are
an :class:`xarray.Dataset` on dims (sweep..., y, x) with CF attributes, written to netCDF
atomically; :mod:`wakeflutter.runner` streams and resumes them.
"""

from __future__ import annotations

import itertools
import json
import sys
from dataclasses import dataclass, replace

import numpy as np
import xarray as xr

from ._version import __version__
from .case import Case, load_case
from .core import stability
from .engine import (
    CONFIDENCE_MEANINGS,
    NO_DATA_MEANINGS,
    QUASI_STEADY_MEANINGS,
    RESULT_VARS,
    VARIABLE_DTYPES,
    QuasiSteady,
    map_arrays,
    quasi_steady_flags,
    reduced_velocity,
    shares_linearisation,
)
from .errors import CaseError
from .io.cf import (
    REFERENCES,
    history_line,
    institution,
    join_inputs,
    write_cf,
)
from .io.mapfile import confidence_counts, mark_per_combination, scalar, value_text
from .io.mapfile import flatten_sweep as flatten_sweep
from .model import Model, build_model, provenance
from .model.build import build_structure
from .parallel import (
    STRUCTURE_KEYS,
    check_worker_timeout,
    compute_block,
    dask_client,
    dask_map_arrays,
    group_tasks,
    row_chunks,
    scatter_model,
    stream_on_client,
    threaded,
)

DEFAULT_CHUNK = 16384  # positions per chunk: the working set stays in cache (measured fastest)
STATIC_CHUNK = 2048    # with static equilibrium: Newton's batches stay small
#: evaluations (structures x positions) of one block of a sweep of structures, in chunks
#: of DEFAULT_CHUNK positions: about 35 MB of system matrices (2 DOFs)
SWEEP_BLOCK = 16 * DEFAULT_CHUNK


@dataclass(frozen=True)
class Sweep:
    """The combinations of a case's ``[sweep]`` (outer product, the last key fastest).

    Attributes
    ----------
    names : list of str
        The swept keys, in order.
    combos : list of tuple
        The values of each combination.
    base : Model or None
        When every swept key changes only the structure of a section linearised at rest
        (:data:`~wakeflutter.parallel.STRUCTURE_KEYS`,
        :func:`~wakeflutter.engine.shares_linearisation`): the case's model, whose flow
        linearisation every combination shares; else None (one model per combination).
    structures : list or None
        With ``base``: the structure of each combination.
    """

    names: list
    combos: list
    base: Model | None
    structures: list | None
    case: Case

    def sub_case(self, c: int) -> Case:
        """The case of combination ``c`` (the sweep's values applied, validated)."""
        return self.case.with_updates(dict(zip(self.names, self.combos[c], strict=True)))

    def model(self, c: int, sub: Case | None = None) -> Model:
        """The model of combination ``c`` (with ``base``: its structure swapped in, the
        field not rebuilt)."""
        sub = self.sub_case(c) if sub is None else sub
        if self.base is None:
            return build_model(sub)
        return replace(self.base, case=sub, structure=self.structures[c])

    def blocks(self, ny: int, nx: int, chunk_size: int) -> list[tuple[int, int, int, int]]:
        """The chunks ``(c0, c1, j0, j1)``: combinations [c0, c1) × rows [j0, j1), rows of
        about ``chunk_size`` positions; with ``base``, blocks of combinations of about
        :data:`SWEEP_BLOCK` evaluations, else one combination each."""
        rows = row_chunks(ny, nx, chunk_size)
        per_row_chunk = max(1, (rows[0][1] - rows[0][0]) * nx)
        width = max(1, SWEEP_BLOCK // per_row_chunk) if self.base is not None else 1
        return [(c, min(c + width, len(self.combos)), j0, j1)
                for c in range(0, len(self.combos), width) for j0, j1 in rows]


#: tables a stability map never reads (the buffeting response's): a [sweep] of their keys
#: would add a dimension of identical maps
MAP_UNREAD_TABLES = ("turbulence", "response")


def sweep_of(case: Case) -> Sweep:
    """The :class:`Sweep` of a case with ``[sweep]`` (keys of MAP_UNREAD_TABLES refused)."""
    sweep = case.data["sweep"]
    names = list(sweep)
    unread = [k for k in names if k.partition(".")[0] in MAP_UNREAD_TABLES]
    if unread:
        raise CaseError(f"{case.source}: [sweep] {unread[0]} has no effect on a stability "
                        f"map, which never reads [{unread[0].partition('.')[0]}] ('response' "
                        "and 'response-map' do, and take no [sweep]); remove it from [sweep], "
                        "or run one case per value")
    combos = list(itertools.product(*(sweep[k] for k in names)))
    base = structures = None
    if set(names) <= STRUCTURE_KEYS and not case["span"]:
        model = build_model(case)
        if shares_linearisation(model):
            base = model
            structures = [build_structure(case.with_updates(dict(zip(names, v, strict=True))))
                          for v in combos]
    return Sweep(names, combos, base, structures, case)


def grid_axis(spec, name: str) -> np.ndarray:
    """Positions [D] of a [map] axis: ``{start, stop, num}`` or an explicit list."""
    if spec is None:
        raise CaseError(f"[map] {name} is not given: use {{ start, stop, num }} or a list")
    if isinstance(spec, dict):
        return np.linspace(spec["start"], spec["stop"], spec["num"])
    return np.asarray(spec, dtype=float)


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
                  scheduler_timeout: float = 5.0,
                  worker_timeout: float | None = None) -> xr.Dataset:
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
    worker_timeout : float, optional
        With ``workers`` or ``scheduler``: the longest wait [s] while the cluster has no
        worker (default :data:`wakeflutter.parallel.WORKER_TIMEOUT`, 60 s); then, or when
        the scheduler is lost, a DataError naming the scheduler.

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
        with dask_client(workers, scheduler, scheduler_timeout):
            return _dask_map(case, xs, ys, chunk_size, check_worker_timeout(worker_timeout))
    sweep = case.data.get("sweep") or {}
    if not sweep:
        return _single_map(case, xs, ys, chunk_size, progress)
    sw = sweep_of(case)
    if sw.base is not None:
        return _structure_sweep_map(sw, xs, ys, chunk_size, progress)
    maps = []
    bar = _progress(progress, len(sw.combos) * xs.size * ys.size, len(sw.combos) * 8)
    for values in sw.combos:
        sub = case.with_updates(dict(zip(sw.names, values, strict=True)))
        maps.append(_single_map(sub, xs, ys, chunk_size, False, bar=bar))
    if bar is not None:
        bar.close()
    return stack_sweep(maps, sweep, sw.names)


def _structure_sweep_map(sw: Sweep, xs, ys, chunk_size, progress, client=None,
                         worker_timeout=None):
    """A sweep of structures (``sw.base``) in blocks of combinations × rows, the flow
    linearised once per block (serially, or on ``client`` in tasks of several blocks)."""
    blocks = sw.blocks(ys.size, xs.size, chunk_size)
    shape = (len(sw.combos), ys.size, xs.size)
    arrays = {k: np.empty(shape, dtype=VARIABLE_DTYPES[k]) for k in RESULT_VARS}
    bar = _progress(progress, int(np.prod(shape)), len(blocks))

    def units(b):
        c0, c1, j0, j1 = blocks[b]
        return (sw.structures[c0:c1], xs, ys, j0, j1)

    if client is None:
        results = zip(range(len(blocks)), threaded(
            compute_block, ((sw.base, *units(b)) for b in range(len(blocks)))), strict=True)
    else:
        remote = scatter_model(client, sw.base, worker_timeout)
        sizes = [(c1 - c0) * (j1 - j0) * xs.size for c0, c1, j0, j1 in blocks]
        results = stream_on_client(client, (
            (g, compute_block, remote, [units(b) for b in g])
            for g in group_tasks(sizes)), worker_timeout=worker_timeout)
    for b, res in results:
        c0, c1, j0, j1 = blocks[b]
        for k in RESULT_VARS:
            arrays[k][c0:c1, j0:j1] = res[k]
        if bar is not None:
            bar.update((c1 - c0) * (j1 - j0) * xs.size)
    if bar is not None:
        bar.close()
    return structure_sweep_dataset(sw, xs, ys, arrays)


def structure_sweep_dataset(sw: Sweep, xs, ys, arrays: dict) -> xr.Dataset:
    """The sweep map of a sweep of structures from its arrays (each (combination, y, x)):
    the same dataset as :func:`stack_sweep` of one :func:`map_dataset` per combination,
    built at once (per-combination datasets cost ~14 ms each: minutes for 10⁴)."""
    first = map_dataset(sw.model(0), xs, ys, {k: v[0] for k, v in arrays.items()})
    sweep = sw.case.data["sweep"]
    dims = [sweep_dim(k) for k in sw.names]
    shape = [len(sweep[k]) for k in sw.names]
    f1 = np.array([s.reference_frequency for s in sw.structures])[:, None, None]
    vc = arrays["critical_speed"]
    rv = vc / (f1 * sw.base.conductor_diameter)
    gx, gy = np.meshgrid(np.asarray(xs, float), np.asarray(ys, float))
    near = quasi_steady_flags(sw.base, gx, gy, np.full(gx.shape, np.nan))
    with np.errstate(invalid="ignore"):
        low = np.isfinite(rv) & (rv < sw.base.quasi_steady_min_reduced_velocity)
    flags = (near[None] | np.where(low, np.int8(QuasiSteady.LOW_REDUCED_VELOCITY),
                                   np.int8(0))).astype(np.int8)
    full = {**{k: np.asarray(arrays[k]).astype(first[k].dtype, copy=False)
               for k in arrays}, "reduced_velocity": rv, "quasi_steady_flags": flags}
    out = xr.Dataset(
        {v: ((*dims, "y", "x"), full[v].reshape((*shape, ys.size, xs.size)),
             dict(first[v].attrs)) for v in first.data_vars},
        coords={c: first.coords[c] for c in first.coords}, attrs=dict(first.attrs))
    for d, k in zip(dims, sw.names, strict=True):
        out = out.assign_coords({d: (d, np.asarray(sweep[k]), {
            "long_name": k, "units": _sweep_units(k)})})
    out.attrs["sweep"] = ", ".join(sw.names)
    return mark_per_combination(out, [{"": {"reference_frequency": s.reference_frequency}}
                                      for s in sw.structures], dims, shape)


def stack_sweep(maps: list, sweep: dict, names: list) -> xr.Dataset:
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
    # not the first combination's values: each combination's (a swept speed_max, ...)
    mark_per_combination(out, [{"": m.attrs, **{v: m[v].attrs for v in m.data_vars}}
                               for m in maps], dims, shape)
    out.attrs["input_files"] = join_inputs(m.attrs for m in maps)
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


def _dask_map(case: Case, xs, ys, chunk_size: int, worker_timeout: float) -> xr.Dataset:
    """The map computed on the active Dask client: a sweep of structures in blocks of
    combinations (:func:`_structure_sweep_map`), else one model per sweep combination."""
    from dask.distributed import get_client

    sweep = case.data.get("sweep") or {}
    if sweep:
        sw = sweep_of(case)
        if sw.base is not None:
            return _structure_sweep_map(sw, xs, ys, chunk_size, False, client=get_client(),
                                        worker_timeout=worker_timeout)
    names = list(sweep)
    models = {}
    for values in itertools.product(*(sweep[k] for k in names)):
        sub = case.with_updates(dict(zip(names, values, strict=True))) if names else case
        models[values] = build_model(sub)
    arrays = dask_map_arrays(models, xs, ys, chunk_size, worker_timeout)
    maps_ = [map_dataset(model, xs, ys, arrays[key]) for key, model in models.items()]
    return maps_[0] if not names else stack_sweep(maps_, sweep, names)


def sweep_dim(key: str) -> str:
    """Dimension name of a sweep parameter: the key without its table."""
    return key.rpartition(".")[2]


def _single_map(case, xs, ys, chunk_size, progress, bar=None):
    model = build_model(case)
    gx, gy = np.meshgrid(xs, ys)
    flat_x, flat_y = gx.ravel(), gy.ravel()
    n = flat_x.size
    out = {}
    if model.static_equilibrium:
        chunk_size = min(chunk_size, STATIC_CHUNK)
    bounds = range(0, n, chunk_size)
    own_bar = bar is None
    if own_bar:
        bar = _progress(progress, n, len(bounds))
    rows = threaded(map_arrays, ((model, flat_x[start:start + chunk_size],
                                  flat_y[start:start + chunk_size]) for start in bounds))
    for start, res in zip(bounds, rows, strict=True):
        stop = min(start + chunk_size, n)
        for k, v in res.items():
            if k not in out:
                out[k] = np.empty(n, dtype=v.dtype)
            out[k][start:stop] = v
        if bar is not None:
            bar.update(stop - start)
    if own_bar and bar is not None:
        bar.close()
    return map_dataset(model, xs, ys, {k: v.reshape(gy.shape) for k, v in out.items()})


def _progress(progress, n, n_chunks):
    if not (sys.stderr.isatty() and n_chunks > 4 if progress is None else progress):
        return None
    from tqdm import tqdm

    return tqdm(total=n, unit="pos", unit_scale=True, file=sys.stderr, desc="map")


def position_coords(xs, ys) -> dict:
    """The (x, y) coordinates [D] of every map-shaped output, with their CF attributes."""
    return {
        "x": ("x", np.asarray(xs, dtype=float),
              {"units": "1", "long_name": "rest position downstream of the windward "
               "conductor, over its diameter"}),
        "y": ("y", np.asarray(ys, dtype=float),
              {"units": "1", "long_name": "rest position across the stream, over the "
               "windward diameter"}),
    }


def map_dataset(model: Model, xs, ys, arrays: dict) -> xr.Dataset:
    """Package map arrays (each (y, x)) as a CF-annotated :class:`xarray.Dataset`, with
    the model's case as provenance. ``quasi_steady_flags`` is computed here unless
    ``arrays`` has it (a Dask map's workers computed it, :mod:`wakeflutter.parallel`)."""
    case = model.case
    f1 = model.structure.reference_frequency
    vc = arrays["critical_speed"]
    rv = reduced_velocity(model, vc)
    dims = ("y", "x")
    ds = xr.Dataset(
        {
            "critical_speed": (dims, vc, {
                "units": "m s-1", "long_name": "critical free-stream speed",
                "comment": "lowest speed in (0, speed_max] with a growing eigenvalue; NaN "
                           "where stable up to speed_max or no data"}),
            "instability": (dims, arrays["instability"].astype(np.int8, copy=False), {
                "long_name": "kind of instability at the critical speed",
                "flag_values": np.array(list(stability.INSTABILITY_NAMES), dtype=np.int8),
                "flag_meanings": " ".join(stability.INSTABILITY_NAMES.values())}),
            "onset_frequency": (dims, arrays["onset_frequency"], {
                "units": "Hz", "long_name": "frequency of the growing mode at onset",
                "comment": "0 for divergence"}),
            "reduced_velocity": (dims, rv, {
                "units": "1", "long_name": "critical speed over f1 D"}),
            "no_data_reason": (dims, arrays["no_data_reason"].astype(np.int8, copy=False), {
                "long_name": "why a position has no result",
                "flag_values": np.arange(len(NO_DATA_MEANINGS.split()), dtype=np.int8),
                "flag_meanings": NO_DATA_MEANINGS}),
        },
        coords=position_coords(xs, ys),
        attrs={
            "Conventions": "CF-1.10",
            "title": case["title"] or "wakeflutter stability map",
            "institution": institution(),
            "source": f"wakeflutter {__version__}",
            "history": history_line(),
            "references": REFERENCES,
            **provenance(model),            # with input_files (case and named files)
            "speed_max": model.speed_max,
            "speed_max_units": "m s-1",
            "route": case["map"]["route"],
            "reference_frequency": f1,
            "conductor_diameter": model.conductor_diameter,
        },
    )
    flags = arrays.get("quasi_steady_flags")
    if flags is None:
        # the axes broadcast, not a meshgrid: 3x faster on 10⁷ positions, the same flags
        flags = quasi_steady_flags(model, np.asarray(xs, float)[None, :],
                                   np.asarray(ys, float)[:, None], rv)
    ds["quasi_steady_flags"] = (dims, flags, {
        "long_name": "where the onset lies outside the quasi-steady theory's range",
        "flag_masks": np.array(list(QuasiSteady), dtype=np.int8),
        "flag_meanings": QUASI_STEADY_MEANINGS,
        "comment": "bit 1: the onset's V/(f1 D) is below [map] "
                   "quasi_steady_min_reduced_velocity; bit 2: the position is closer than "
                   "[map] near_wake_distance to a wake-making body (docs/theory.md §15). "
                   "Flagged values are not design values",
        "quasi_steady_min_reduced_velocity": model.quasi_steady_min_reduced_velocity,
        "near_wake_distance": model.near_wake_distance,
        "near_wake_distance_units": "1"})
    # JSON text (a netCDF round trip keeps it, a 1-element array would come back a scalar);
    # an empty list: the flow has no wake-making body
    ds.attrs["wake_bodies"] = json.dumps([[float(b[0]), float(b[1])]
                                          for b in model.wake_bodies])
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
            "span_natural_frequencies": _span_frequencies(model.span),
            "span_natural_frequencies_units": "Hz",
            "span_natural_frequencies_comment": (
                "every plane's modes, plane 1 first" if model.span.axis_twist is None else
                "the coupled modes of the twisted span (axis_angle_profile), ascending"),
            "position_meaning": "x, y are the spacer-end (span-end) positions"})
    if "field_confidence" in arrays:
        _add_confidence(ds, model, arrays)
    ds.attrs["static_equilibrium"] = int(model.static_equilibrium)
    if case["map"].get("contours"):
        ds.attrs["contours"] = np.asarray(case["map"]["contours"], dtype=float)
    return ds


def _add_confidence(ds: xr.Dataset, model: Model, arrays: dict) -> None:
    """The ``[map] field_confidence`` variables (docs/outputs-cf.md)."""
    dims = ("y", "x")
    threshold = float(model.confidence_threshold)
    meanings = CONFIDENCE_MEANINGS.split()
    ds["field_confidence"] = (dims, arrays["field_confidence"].astype(np.int8), {
        "long_name": "whether the result at a position survives the field's averaging noise",
        "flag_values": np.arange(len(meanings), dtype=np.int8),
        "flag_meanings": CONFIDENCE_MEANINGS,
        "confidence_threshold": threshold,
        "sub_averages": "the two halves of the field's averaging window (phi_x_half1, "
                        "phi_y_half1 and phi_x_half2, phi_y_half2 of the field file)",
        "comment": "the map recomputed on each half-window mean field: kind_changed where "
                   "the kind of instability (or stable, or no-data) differs between the "
                   "halves, critical_speed_changed where both are unstable of one kind and "
                   "(max - min) / min of their critical speeds exceeds confidence_threshold, "
                   "converged elsewhere"})
    ds["critical_speed_spread"] = (dims, arrays["critical_speed_spread"], {
        "units": "m s-1",
        "long_name": "spread of the critical speed between the half-window mean fields",
        "comment": "max - min of the halves' critical speeds where both are unstable of one "
                   "kind; NaN elsewhere"})
    ds.attrs["confidence_threshold"] = threshold
    ds.attrs["sub_average_fields"] = " | ".join(f.describe()
                                                for f in model.sub_average_fields)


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
        where = {d: scalar(ds[d].values[i]) for d, i in zip(dims, idx, strict=True)}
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
    if "field_confidence" in ds:
        combos = confidence_counts(ds)       # a swept threshold differs between them
        names = ds["field_confidence"].attrs["flag_meanings"].split()
        one = len({c["threshold"] for c in combos}) == 1
        out["field_confidence"] = {"threshold": combos[0]["threshold"] if one else None,
                                   **{n: sum(c[n] for c in combos) for n in names},
                                   **({"combinations": combos} if len(combos) > 1 else {})}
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
        extra = "".join(f", {k} = {value_text(v)}" for k, v in low.items() if k not in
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
    conf = summary.get("field_confidence")
    for c in ([] if not conf else [conf] if conf["threshold"] is not None
              else conf["combinations"]):
        at = ", ".join(f"{k} = {value_text(v)}" for k, v in c.get("at", {}).items())
        lines.append(f"field confidence {at + ': ' if at else ''}{c['converged']} converged "
                     f"between the averaging window's halves; critical speed changed by > "
                     f"{100 * c['threshold']:g} %: {c['critical_speed_changed']}, kind "
                     f"changed: {c['kind_changed']} (field_confidence)")
    return "\n".join(lines)


def _qs_reasons(flags: int) -> list[str]:
    out = []
    if flags & QuasiSteady.LOW_REDUCED_VELOCITY:
        out.append("reduced velocity below the quasi-steady minimum")
    if flags & QuasiSteady.NEAR_WAKE:
        out.append("in the near wake")
    return out


def write_map(ds: xr.Dataset, path) -> None:
    """Write a map to netCDF-4 with compression, atomically."""
    write_cf(ds, path, nan_fill=("critical_speed", "onset_frequency", "reduced_velocity",
                                 "deflected_x", "deflected_y", "critical_speed_spread"))


def _span_frequencies(span) -> np.ndarray:
    """The span's natural frequencies [Hz] as the map reports them: per plane, or the
    coupled modes' where the axes twist along the span (the planes are then not modes)."""
    return span.natural_frequencies if span.axis_twist is None else \
        span.structural_frequencies
