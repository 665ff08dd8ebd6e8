"""Running maps at scale: streamed to disk, resumable, serial or on a Dask cluster.

A ``[sweep]`` runs the same way, its chunks being (combination, rows) and its part file
having a leading combination dimension.

A map is cut into chunks of whole rows (fixed by the case and ``chunk_size``, so a resumed
run computes exactly the same chunks). Every result at a position depends on that position
only — the core normalises, isolates and refines each row of its batch independently — so
any chunking, on any number of workers, gives bit-identical numbers.

On disk, a run writes ``.OUT.part`` (classic netCDF: slabs land at fixed offsets, so a kill
can spoil at most the slab being written) and ``.OUT.part.json`` (the chunks completed,
replaced atomically after each slab is synced). ``resume=True`` continues from them. When
every chunk is done the file is converted to compressed netCDF-4 and renamed to ``OUT``:
an interrupted run leaves the previous ``OUT`` (or none), never a partial one.

The whole run holds an advisory lock on ``.OUT.lock`` (a second run into the same output
refuses at once). The part files are created as private temporary files and renamed into
place (a symbolic link planted at their names is replaced, never followed), and a resume
opens them only if they are regular files of this user. The fingerprint a resume must match
covers the case, the grid, the chunking, the package version and the *contents* (SHA-256)
of every file the case names.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import sys
from pathlib import Path

import netCDF4
import numpy as np
import xarray as xr

from ._version import __version__
from .case import case_files, load_case
from .core import stability
from .engine import VARIABLE_DTYPES, map_variables
from .errors import DataError, UsageError
from .io.atomic import (
    COMPANION_SUFFIX,
    check_destination,
    is_discard,
    named_write_errors,
    output_lock,
)
from .io.cf import file_digest, member_digests
from .maps import (
    DEFAULT_CHUNK,
    map_dataset,
    map_positions,
    stability_map,
    stack_sweep,
    structure_sweep_dataset,
    sweep_of,
    write_map,
)
from .model import build_model
from .parallel import (
    check_worker_timeout,
    compute_block,
    compute_chunk,
    compute_flagged_chunk,
    dask_client,
    group_tasks,
    row_chunks,
    scatter_model,
    stream_on_client,
    threaded,
)
from .partfiles import (
    PartState,
    _check_part_shape,
    _create_part,
    _create_plain_part,
    _create_sweep_part,
    _open_part,
    _publish,
    _write_state,
    check_done_slabs,
    read_part,
    result_vars,
    slab_digest,
)
from .response_map import (
    RESPONSE_MAP_CHUNK,
    ResponseMapper,
    response_map,
    response_map_dataset,
    write_response_map,
)


def chunk_plan(ny: int, nx: int, chunk_size: int) -> list[tuple[int, int]]:
    """Row ranges [j0, j1) of about ``chunk_size`` positions each."""
    return row_chunks(ny, nx, chunk_size)


def fingerprint_parts(case, xs, ys, chunk_size) -> dict[str, str]:
    """What a resumed run must share with the interrupted one, item by item."""
    def digest(*items):
        h = hashlib.sha256()
        for it in items:
            h.update(it)
        return h.hexdigest()

    parts = {"case": digest(json.dumps(case.data, sort_keys=True, default=str).encode()),
             "grid": digest(np.asarray(xs, dtype=float).tobytes(),
                            np.asarray(ys, dtype=float).tobytes()),
             "chunk size": str(chunk_size),
             "package version": __version__}
    for label, path in case_files(case).items():
        parts[f"{label} {path.name} (contents)"] = file_digest(path)
        # the files it names (a .pvd's datasets, ...): each its own item, to be named
        for name, digest in member_digests(path).items():
            parts[f"{label} {path.name}: {name}, the file it names (contents)"] = digest
    return parts


def case_fingerprint(case, xs, ys, chunk_size) -> str:
    """One digest of :func:`fingerprint_parts`."""
    parts = fingerprint_parts(case, xs, ys, chunk_size)
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


_PART_SUFFIX = COMPANION_SUFFIX   # the longest companion name: ".OUT.part.json"


def run_map(case, output, *, x=None, y=None, chunk_size: int = DEFAULT_CHUNK,
            workers: int | None = None, scheduler: str | None = None, resume: bool = False,
            progress: bool | None = None, stop_after: int | None = None,
            scheduler_timeout: float = 5.0,
            worker_timeout: float | None = None) -> xr.Dataset:
    """Compute a map chunk by chunk into ``output`` (netCDF), resumably.

    Parameters
    ----------
    case : path, mapping or Case
    output : path
        Final netCDF file; replaced only when the run completes. ``/dev/null`` computes
        the map without writing a file (nor part files).
    workers : int, optional
        Run on a local Dask cluster of this many worker processes.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:8786``).
    resume : bool
        Continue an interrupted run from its ``.part`` files.
    progress : bool or None
        Progress bar on stderr (None: when stderr is a terminal and the map is long).
    stop_after : int, optional
        Stop (without finishing) after this many chunks — for tests of resuming.
    scheduler_timeout : float
        Seconds to wait for ``scheduler`` to answer [s].
    worker_timeout : float, optional
        With ``workers`` or ``scheduler``: the longest wait [s] while the cluster has no
        worker (default :data:`wakeflutter.parallel.WORKER_TIMEOUT`, 60 s); then, or when
        the scheduler is lost, a DataError naming the scheduler (the finished chunks
        stay in the part file for ``resume``).

    Returns
    -------
    xarray.Dataset
        The finished map, loaded.

    Raises
    ------
    DataError
        Another run holds the output; a damaged part file; no scheduler answered; the
        cluster lost its scheduler or had no worker for ``worker_timeout``.
    UsageError
        An impossible output path; a resume of a different case, grid, version or input.
    """
    if workers and scheduler:
        raise UsageError("give either workers or a scheduler, not both")
    worker_timeout = check_worker_timeout(worker_timeout)
    case = load_case(case)
    output = check_destination(output, "output", extra_name=len(_PART_SUFFIX) + 1)
    if is_discard(output):
        with output_lock(output):
            ds = stability_map(case, x, y, progress=progress, workers=workers,
                               scheduler=scheduler, scheduler_timeout=scheduler_timeout,
                               worker_timeout=worker_timeout)
            write_map(ds, output)
        return ds
    part = output.with_name(f".{output.name}.part")
    state_path = output.with_name(f".{output.name}{_PART_SUFFIX}")
    with output_lock(output):
        xs, ys = map_positions(case, x, y)
        if case.data.get("sweep"):
            return _run_sweep(case, output, part, state_path, xs, ys, chunk_size, workers,
                              scheduler, scheduler_timeout, resume, progress, stop_after,
                              worker_timeout)
        model = build_model(case)
        plan = chunk_plan(ys.size, xs.size, chunk_size)
        parts = fingerprint_parts(case, xs, ys, chunk_size)
        fingerprint = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()
        static = bool(case["map"]["static_equilibrium"])
        # connect before any part file exists: a scheduler that does not answer leaves none
        with dask_client(workers, scheduler, scheduler_timeout) as client:
            done, todo, nc = _open_part(
                output, part, state_path, parts, fingerprint, len(plan), resume, stop_after,
                create=lambda: _create_part(part, case, model, xs, ys, static))
            bar = _bar(progress, xs.size * ys.size, len(plan), done, plan, xs.size)
            with nc:
                nc.set_auto_mask(False)
                _check_part_shape(nc, part, case, ys.size, xs.size)

                def where(i):
                    return slice(*plan[i]), slice(None)

                check_done_slabs(nc, part, state_path, done, where)

                def write(i, res):
                    for k, v in res.items():
                        nc.variables[k][where(i)] = v

                # every chunk with its quasi-steady flags, computed where the chunk is
                # (threads or workers), as maps.stability_map's Dask path does
                if client is None:
                    results = zip(todo, threaded(compute_flagged_chunk, (
                        (model, xs, ys, *plan[i]) for i in todo)), strict=True)
                else:
                    # tasks of several consecutive chunks, shrinking toward the end
                    # (group_tasks' guided tail); each chunk still written (and recorded
                    # done) on its own
                    remote = scatter_model(client, model, worker_timeout)
                    sizes = [(plan[i][1] - plan[i][0]) * xs.size for i in todo]
                    workers_now = max(1, sum(client.nthreads().values()))
                    results = stream_on_client(client, (
                        ([todo[k] for k in g], compute_flagged_chunk, remote,
                         [(xs, ys, *plan[todo[k]]) for k in g])
                        for g in group_tasks(sizes, workers=workers_now)),
                        worker_timeout=worker_timeout)
                _stream(nc, part, state_path, fingerprint, parts, done, results, write,
                        where, bar, lambda i: (plan[i][1] - plan[i][0]) * xs.size)
        if bar is not None:
            bar.close()
        if len(done) < len(plan):
            return None
        ds = map_dataset(model, xs, ys, read_part(
            part, (*result_vars(case), "quasi_steady_flags")))
        _publish(ds, output, part, state_path)
    return ds


def _stream(nc, part: Path, state_path: Path, fingerprint: str, parts: dict,
            done: PartState, results, write, where, bar, positions) -> None:
    """Store each (chunk, result) of ``results`` into the open part file by ``write``,
    then sync it and record the chunk done with its slab's digest (``where(i)``: chunk
    i's index; the state file replaced atomically): a kill can spoil at most the slab
    being written. ``positions(i)`` counts chunk i on the progress bar."""
    for i, res in results:
        with named_write_errors(part):
            write(i, res)
            nc.sync()
            done.digests[i] = slab_digest(nc, where(i))
            done.part_size = part.stat().st_size
            done.add(i)
            _write_state(state_path, fingerprint, done, parts)
        if bar is not None:
            bar.update(positions(i))


def run_response_map(case, output, speeds=None, *, x=None, y=None,
                     chunk_size: int = RESPONSE_MAP_CHUNK, resume: bool = False,
                     progress: bool | None = None,
                     stop_after: int | None = None) -> xr.Dataset | None:
    """The RMS response map (:func:`wakeflutter.response.response_map`) computed chunk by
    chunk into ``output``, resumably, as :func:`run_map` does a stability map.

    Parameters
    ----------
    case : path, mapping or Case
        With ``[turbulence]``.
    output : path
        Final netCDF file, replaced only when the run completes (``/dev/null``: compute,
        write nothing).
    speeds : array_like, optional
        V0 [m s-1]; default ``[response] speeds``.
    x, y : array_like, optional
        Positions [D]; default the ``[map]`` grid.
    chunk_size : int
        Positions per chunk (whole rows; part of what a resume must match).
    resume : bool
        Continue an interrupted run from its ``.part`` files.
    progress : bool or None
        Progress bar on stderr (None: when stderr is a terminal).
    stop_after : int, optional
        Stop unfinished after this many chunks (tests of resuming); returns None then.

    Returns
    -------
    xarray.Dataset or None
        The finished response map (None when stopped early).
    """
    case = load_case(case)
    output = check_destination(output, "output", extra_name=len(_PART_SUFFIX) + 1)
    mapper = ResponseMapper(case, speeds)      # the case and speeds checked before any file
    xs, ys = map_positions(case, x, y)
    mapper.check_size(xs, ys)
    if is_discard(output):
        with output_lock(output):
            ds = response_map(case, mapper.speeds, xs, ys, chunk_size=chunk_size,
                              progress=progress)
            write_response_map(ds, output)
        return ds
    part = output.with_name(f".{output.name}.part")
    state_path = output.with_name(f".{output.name}{_PART_SUFFIX}")
    speeds = mapper.speeds
    with output_lock(output):
        plan = chunk_plan(ys.size, xs.size, chunk_size)
        parts = fingerprint_parts(case, xs, ys, chunk_size)
        parts["product"] = "response-map"
        parts["speeds"] = hashlib.sha256(speeds.tobytes()).hexdigest()
        fingerprint = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()
        dims = {"speed": speeds.size, "component": len(mapper.components),
                "y": ys.size, "x": xs.size}
        variables = {"displacement_rms": (np.float64, ("speed", "component", "y", "x"),
                                          np.nan),
                     "stable": (np.int8, ("speed", "y", "x"), 2),
                     "critical_speed": (np.float64, ("y", "x"), np.nan),
                     "instability": (np.int8, ("y", "x"), stability.NO_DATA)}
        done, todo, nc = _open_part(
            output, part, state_path, parts, fingerprint, len(plan), resume, stop_after,
            create=lambda: _create_plain_part(part, dims, variables))
        bar = _bar(progress, xs.size * ys.size, len(plan), done, plan, xs.size,
                   desc="response-map")
        with nc:
            nc.set_auto_mask(False)
            for k, (_, vdims, _) in variables.items():
                shape = tuple(dims[d] for d in vdims)
                if k not in nc.variables or nc.variables[k].shape != shape:
                    raise DataError(f"{part}: damaged part file (variable {k} missing or of "
                                    "the wrong shape); rerun without --resume to start over")

            def where(i):
                return Ellipsis, slice(*plan[i]), slice(None)

            check_done_slabs(nc, part, state_path, done, where)

            def write(i, res):
                for k, v in res.items():
                    nc.variables[k][where(i)] = v

            results = ((i, mapper.rows(xs, ys, *plan[i])) for i in todo)
            _stream(nc, part, state_path, fingerprint, parts, done, results, write, where,
                    bar, lambda i: (plan[i][1] - plan[i][0]) * xs.size)
        if bar is not None:
            bar.close()
        if len(done) < len(plan):
            return None
        ds = response_map_dataset(mapper, xs, ys, read_part(part, variables))
        _publish(ds, output, part, state_path, writer=write_response_map)
    return ds


def _combinations(case) -> tuple[list[str], list[tuple]]:
    sweep = case.data["sweep"]
    names = list(sweep)
    return names, list(itertools.product(*(sweep[k] for k in names)))


def _run_sweep(case, output, part, state_path, xs, ys, chunk_size, workers, scheduler,
               scheduler_timeout, resume, progress, stop_after, worker_timeout):
    """A ``[sweep]`` streamed like a single map: chunks of (combinations, rows) into a part
    file with a leading combination dimension, with progress and ``--resume``. A sweep
    of structures (damping, detuning, tilt, ...: :class:`maps.Sweep` ``base``) has chunks
    of several combinations, the flow linearised once per chunk; on Dask, tasks of
    several chunks. The finished map is the same, bit for bit, as
    :func:`maps.stability_map`'s."""
    sw = sweep_of(case)
    plan = sw.blocks(ys.size, xs.size, chunk_size)
    parts = fingerprint_parts(case, xs, ys, chunk_size)
    # the chunks are numbered in the part state: a resume must cut the sweep the same way
    # (blocks of several combinations since issue 17; a part without this item is refused)
    parts["sweep chunks"] = hashlib.sha256(json.dumps(plan).encode()).hexdigest()
    fingerprint = hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()
    shape = (len(sw.combos), ys.size, xs.size)

    def evaluations(i):
        c0, c1, j0, j1 = plan[i]
        return (c1 - c0) * (j1 - j0) * xs.size

    with dask_client(workers, scheduler, scheduler_timeout) as client:
        done, todo, nc = _open_part(
            output, part, state_path, parts, fingerprint, len(plan), resume, stop_after,
            create=lambda: _create_sweep_part(part, _sweep_vars(case), shape))
        bar = _bar(progress, int(np.prod(shape)), len(plan), done,
                   [(0, evaluations(i) // xs.size) for i in range(len(plan))], xs.size)
        with nc:
            nc.set_auto_mask(False)
            for k in _sweep_vars(case):
                if k not in nc.variables or nc.variables[k].shape != shape:
                    raise DataError(f"{part}: damaged part file (variable {k} missing or of "
                                    "the wrong shape); rerun without --resume to start over")

            def where(i):
                c0, c1, j0, j1 = plan[i]
                return slice(c0, c1), slice(j0, j1), slice(None)

            check_done_slabs(nc, part, state_path, done, where)

            def write(i, res):
                c0, c1, j0, j1 = plan[i]
                for k, v in res.items():
                    nc.variables[k][where(i)] = v.reshape((c1 - c0, j1 - j0, xs.size))

            def unit(i):
                c0, c1, j0, j1 = plan[i]
                if sw.base is not None:
                    return compute_block, (sw.structures[c0:c1], xs, ys, j0, j1)
                return compute_chunk, (xs, ys, j0, j1)

            def calls():
                cached: dict[int, object] = {}
                for i in todo:
                    fn, args = unit(i)
                    if sw.base is not None:
                        yield fn, sw.base, *args
                        continue
                    c = plan[i][0]
                    if c not in cached:
                        cached.clear()          # one combination's model at a time
                        cached[c] = build_model(sw.sub_case(c))
                    yield fn, cached[c], *args

            def serial():
                return zip(todo, threaded(_call, calls()), strict=True)

            def on_client():
                # a task holds chunks of one model: the base, or one combination's
                remote = {}

                def model_of(c):
                    if sw.base is not None:
                        c = -1
                    if c not in remote:
                        remote.clear()
                        remote[c] = scatter_model(client, sw.base if c < 0 else
                                                  build_model(sw.sub_case(c)), worker_timeout)
                    return remote[c]

                runs = [list(g) for _, g in itertools.groupby(
                    todo, key=lambda i: 0 if sw.base is not None else plan[i][0])]
                workers_now = max(1, sum(client.nthreads().values()))
                for r, run in enumerate(runs):
                    # the last run's tail guided, as a single map's (group_tasks)
                    last = r == len(runs) - 1
                    for g in group_tasks([evaluations(i) for i in run],
                                         workers=workers_now if last else None):
                        ids = [run[k] for k in g]
                        yield ids, unit(ids[0])[0], model_of(plan[ids[0]][0]), [
                            unit(i)[1] for i in ids]

            results = serial() if client is None else stream_on_client(
                client, on_client(), worker_timeout=worker_timeout)
            _stream(nc, part, state_path, fingerprint, parts, done, results, write, where, bar,
                    evaluations)
    if bar is not None:
        bar.close()
    if len(done) < len(plan):
        return None
    with netCDF4.Dataset(part) as nc:
        nc.set_auto_mask(False)
        if sw.base is not None:
            ds = structure_sweep_dataset(sw, xs, ys, {k: np.array(nc.variables[k][:])
                                                      for k in result_vars(case)})
        else:
            maps_ = []
            for c in range(len(sw.combos)):
                sub = sw.sub_case(c)
                arrays = {k: np.array(nc.variables[k][c]) for k in result_vars(sub)}
                maps_.append(map_dataset(sw.model(c, sub), xs, ys, arrays))
            ds = stack_sweep(maps_, case.data["sweep"], sw.names)
    _publish(ds, output, part, state_path)
    return ds


def _sweep_vars(case) -> dict[str, type]:
    """Every variable some combination of the sweep computes, with its dtype."""
    names, combos = _combinations(case)
    static = {bool(case["map"]["static_equilibrium"])}
    if "map.static_equilibrium" in names:
        static = set(case.data["sweep"]["map.static_equilibrium"])
    confidence = {bool(case["map"]["field_confidence"])}
    if "map.field_confidence" in names:
        confidence = set(case.data["sweep"]["map.field_confidence"])
    return {k: VARIABLE_DTYPES[k]
            for k in map_variables(True in static, bool(case["span"]), True in confidence)}


def _call(fn, *args):
    return fn(*args)


def _bar(progress, total, n_chunks, done, plan, nx, desc="map"):
    if progress is None:
        progress = sys.stderr.isatty() and n_chunks > 4
    if not progress:
        return None
    from tqdm import tqdm

    initial = sum((plan[i][1] - plan[i][0]) * nx for i in done)
    return tqdm(total=total, initial=initial, unit="pos", unit_scale=True, file=sys.stderr,
                desc=desc, smoothing=0.1)
