"""Running maps at scale: streamed to disk, resumable, serial or on a Dask cluster.

A map is cut into chunks of whole rows (fixed by the case and ``chunk_size``, so a resumed
run computes exactly the same chunks). Every result at a position depends on that position
only — the core normalises, isolates and refines each row of its batch independently — so
any chunking, on any number of workers, gives bit-identical numbers.

On disk, a run writes ``.OUT.part`` (classic netCDF: slabs land at fixed offsets, so a kill
can spoil at most the slab being written) and ``.OUT.part.json`` (the chunks completed,
replaced atomically after each slab is synced). ``resume=True`` continues from them. When
every chunk is done the file is converted to compressed netCDF-4 and renamed to ``OUT``:
an interrupted run leaves the previous ``OUT`` (or none), never a partial one.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from .analysis import build_model
from .case import load_case
from .core import stability
from .errors import UsageError
from .maps import (
    DEFAULT_CHUNK,
    map_dataset,
    map_positions,
    map_results,
    result_vars,
    stability_map,
    write_map,
)


def chunk_plan(ny: int, nx: int, chunk_size: int) -> list[tuple[int, int]]:
    """Row ranges [j0, j1) of about ``chunk_size`` positions each."""
    rows = max(1, chunk_size // max(nx, 1))
    return [(j, min(j + rows, ny)) for j in range(0, ny, rows)]


def compute_chunk(model, xs, ys, j0, j1) -> dict:
    """Results of rows j0..j1 of the map (a pure function: same inputs, same bits)."""
    gx, gy = np.meshgrid(xs, ys[j0:j1])
    return {k: v.reshape(gx.shape) for k, v in map_results(model, gx.ravel(),
                                                           gy.ravel()).items()}


def case_fingerprint(case, xs, ys, chunk_size) -> str:
    h = hashlib.sha256()
    h.update(json.dumps(case.data, sort_keys=True, default=str).encode())
    h.update(np.asarray(xs, dtype=float).tobytes())
    h.update(np.asarray(ys, dtype=float).tobytes())
    h.update(str(chunk_size).encode())
    return h.hexdigest()


@contextlib.contextmanager
def dask_client(workers=None, scheduler=None):
    """A dask.distributed client: on an existing scheduler, a local cluster, or None."""
    if not workers and not scheduler:
        yield None
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise UsageError("--workers/--scheduler need dask.distributed: "
                         "pip install 'wakeflutter[distributed]'") from None
    if scheduler:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    import dask

    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_ in its workers, which (glibc) also fixes
    # the mmap threshold at 128 KiB: every numpy temporary of a chunk is then mmap'ed and
    # page-faulted afresh, and a chunk took 1.6-1.9x longer in a worker than in-process.
    # A 64 MiB mmap threshold restores the in-process speed (docs/scaling.md).
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    environ.setdefault("MALLOC_MMAP_THRESHOLD_", str(64 * 2**20))
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def run_map(case, output, *, x=None, y=None, chunk_size: int = DEFAULT_CHUNK,
            workers: int | None = None, scheduler: str | None = None, resume: bool = False,
            progress: bool | None = None, stop_after: int | None = None) -> xr.Dataset:
    """Compute a map chunk by chunk into ``output`` (netCDF), resumably.

    Parameters
    ----------
    case : path, mapping or Case
    output : path
        Final netCDF file; replaced only when the run completes.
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

    Returns
    -------
    xarray.Dataset
        The finished map, loaded.
    """
    case = load_case(case)
    if case.data.get("sweep"):
        ds = stability_map(case, x, y, progress=progress, workers=workers,
                           scheduler=scheduler)
        write_map(ds, output)
        return ds
    output = Path(output)
    part = output.with_name(f".{output.name}.part")
    state_path = output.with_name(f".{output.name}.part.json")
    model = build_model(case)
    xs, ys = map_positions(case, x, y)
    plan = chunk_plan(ys.size, xs.size, chunk_size)
    fingerprint = case_fingerprint(case, xs, ys, chunk_size)
    static = bool(case["map"]["static_equilibrium"])
    done: set[int] = set()
    if resume and part.exists() and state_path.exists():
        state = json.loads(state_path.read_text())
        if state.get("fingerprint") != fingerprint:
            raise UsageError(f"{output}: --resume found a partial run of a different case "
                             f"or grid ({part}); rerun without --resume to start over")
        done = set(state["done"])
    else:
        _create_part(part, case, model, xs, ys, static)
        _write_state(state_path, fingerprint, done)
    todo = [i for i in range(len(plan)) if i not in done]
    if stop_after is not None:
        todo = todo[:stop_after]
    bar = _bar(progress, xs.size * ys.size, len(plan), done, plan, xs.size)
    import netCDF4

    with netCDF4.Dataset(part, "r+") as nc:
        nc.set_auto_mask(False)

        def store(i, res):
            j0, j1 = plan[i]
            for k, v in res.items():
                nc.variables[k][j0:j1, :] = v
            nc.sync()
            done.add(i)
            _write_state(state_path, fingerprint, done)
            if bar is not None:
                bar.update((j1 - j0) * xs.size)

        with dask_client(workers, scheduler) as client:
            if client is None:
                for i in todo:
                    store(i, compute_chunk(model, xs, ys, *plan[i]))
            else:
                from dask.distributed import as_completed

                m = client.scatter(model, broadcast=True)
                futures = {client.submit(compute_chunk, m, xs, ys, *plan[i], pure=False): i
                           for i in todo}
                for fut in as_completed(futures):
                    store(futures[fut], fut.result())
    if bar is not None:
        bar.close()
    if len(done) < len(plan):
        return None
    with netCDF4.Dataset(part) as nc:
        nc.set_auto_mask(False)
        arrays = {k: np.array(nc.variables[k][:]) for k in result_vars(case)}
    ds = map_dataset(case, model, xs, ys, arrays)
    write_map(ds, output)
    for p in (part, state_path):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(p)
    return ds


def _create_part(part: Path, case, model, xs, ys, static: bool) -> None:
    """A classic-netCDF file with every variable of the final map, filled as 'not done'."""
    shape = (ys.size, xs.size)
    arrays = {"critical_speed": np.full(shape, np.nan),
              "instability": np.full(shape, stability.NO_DATA, dtype=np.int8),
              "onset_frequency": np.full(shape, np.nan),
              "no_data_reason": np.zeros(shape, dtype=np.int8)}
    if static:
        arrays["deflected_x"] = np.full(shape, np.nan)
        arrays["deflected_y"] = np.full(shape, np.nan)
    if case["span"]:
        arrays["mode"] = np.zeros(shape, dtype=np.int8)
    ds = map_dataset(case, model, xs, ys, arrays)
    # reduced_velocity follows from critical_speed at the end; keep it out of the slabs
    ds = ds.drop_vars("reduced_velocity")
    enc = {k: {"_FillValue": None} for k in ds.variables}
    tmp = part.with_suffix(".tmp")
    ds.to_netcdf(tmp, format="NETCDF3_64BIT", engine="netcdf4", encoding=enc)
    os.replace(tmp, part)


def _write_state(path: Path, fingerprint: str, done) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps({"fingerprint": fingerprint, "done": sorted(done)}))
    os.replace(tmp, path)


def _bar(progress, total, n_chunks, done, plan, nx):
    if progress is None:
        progress = sys.stderr.isatty() and n_chunks > 4
    if not progress:
        return None
    from tqdm import tqdm

    initial = sum((plan[i][1] - plan[i][0]) * nx for i in done)
    return tqdm(total=total, initial=initial, unit="pos", unit_scale=True, file=sys.stderr,
                desc="map", smoothing=0.1)
