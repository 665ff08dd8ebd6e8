#!/usr/bin/env python3
"""Strong scaling of a map on a local Dask cluster: the same map serially and with 1 and 2
worker processes, wall time and speed-up; prints one JSON line each.

    python scripts/scaling.py [--positions 1000000] [--workers 1,2] [--overhead]

The serial map is timed as configured (its chunks on the threads of
``parallel.threaded``, all cores by default) and, with ``--serial-one-thread``, on one
thread too (the chunks one after the other and the kernel on one thread: what a single
worker process runs). The Dask maps run on the same local cluster as ``wakeflutter map
--workers N`` (one single-threaded worker process per core); every worker is warmed (the
kernel loaded) before the timing. Each line also gives the CPU seconds spent (the
client's and, for Dask, every worker process's): the work, which a loaded machine
inflates less than the wall time. ``--overhead`` measures the scheduler's cost per task
on one worker: tasks of one 16384-position chunk, the wall time against the compute time
inside the tasks, and the pieces (an empty task's round trip, scattering the model, the
result's size). ``--profile`` says where the CPU seconds of a Dask map go (below).

The one command for the strong-scaling row (docs/scaling.md):

    python scripts/scaling.py --positions 1e7 --workers 1,2 --serial-one-thread --ceiling

prints, in one run: the machine's ceiling (``--ceiling``: the map's chunks in one plain
process on one core, then its two halves in two processes at once, no Dask: what any
split over two processes can gain at best), the serial map (threads), the serial map on
one core, 1 and 2 workers, each with wall and CPU seconds, and the ratios of 2 workers
against each (``speedup_vs_*``, ``cpu_vs_serial_one_thread``).

``--profile`` (with ``--workers N``, the first count) runs the map's tasks
(``parallel.stream_on_client`` of ``compute_flagged_chunk``, as ``stability_map``) on a
local cluster with wakeflutter's settings and on one with Dask's defaults
(``parallel.LOCAL_CLUSTER_CONFIG`` off), each six ways: the map as ``stability_map``
computes it (``parallel.dask_map_arrays``: the workers write their rows into the map's
shared arrays), the same over the connection, the tasks' results through shared memory,
over the connection (``parallel.SHARED_RESULTS`` off), the chunks computed and nothing
returned, and results of the same size returned without computing. Each line splits the
CPU seconds: inside the tasks (thread CPU of the chunks), the workers' rest (sending, the
worker's own threads), the client's main thread (placing the chunks) and its other
threads (the scheduler, which a local cluster runs in the client process, and receiving).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import os
import pickle
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import numpy as np  # noqa: E402

from wakeflutter import maps, parallel  # noqa: E402
from wakeflutter.maps import DEFAULT_CHUNK, stability_map  # noqa: E402
from wakeflutter.model import build_model  # noqa: E402
from wakeflutter.parallel import (  # noqa: E402
    compute_chunk,
    compute_flagged_chunk,
    dask_client,
    group_tasks,
    row_chunks,
    scatter_model,
    stream_on_client,
    threaded,
)


def _warm(case):
    stability_map(case, x=[5.0, 6.0], y=[0.0])      # loads the compiled kernel
    return True


def _timed_chunk(model, xs, ys, j0, j1):
    t0 = time.perf_counter()
    res = compute_chunk(model, xs, ys, j0, j1)
    return time.perf_counter() - t0, res


def _cpu():
    return time.process_time()


def _noop():
    return None


def _same(a, b) -> bool:
    return all(bool(((a[v] == b[v]) | (a[v].isnull() & b[v].isnull())).all())
               for v in b.data_vars)


def overhead(case, xs, ys):
    """Per-task cost on one worker, for tasks of one DEFAULT_CHUNK-position chunk."""
    model = build_model(case)
    rows = max(1, DEFAULT_CHUNK // xs.size)
    bounds = [(j, min(j + rows, ys.size)) for j in range(0, ys.size, rows)]
    with dask_client(workers=1) as client:
        client.run(_warm, case)
        t0 = time.perf_counter()
        client.gather([client.submit(_noop, pure=False) for _ in range(200)])
        noop = (time.perf_counter() - t0) / 200
        t0 = time.perf_counter()
        remote = scatter_model(client, model)
        scatter = time.perf_counter() - t0
        t0 = time.perf_counter()
        out = client.gather([client.submit(_timed_chunk, remote, xs, ys, *b, pure=False)
                             for b in bounds])
        wall = time.perf_counter() - t0
    compute = sum(t for t, _ in out)
    result_bytes = len(pickle.dumps(out[0][1], protocol=5))
    print(json.dumps({
        "mode": "overhead", "tasks": len(bounds), "positions_per_task": rows * xs.size,
        "wall_seconds": round(wall, 3), "compute_seconds_in_tasks": round(compute, 3),
        "overhead_ms_per_task": round(1e3 * (wall - compute) / len(bounds), 2),
        "compute_ms_per_task": round(1e3 * compute / len(bounds), 2),
        "empty_task_round_trip_ms": round(1e3 * noop, 2),
        "model_pickle_bytes": len(pickle.dumps(model, protocol=5)),
        "scatter_model_ms": round(1e3 * scatter, 2),
        "result_bytes_per_task": result_bytes}), flush=True)


def _task_cpu() -> float:
    """CPU seconds [s] the chunks of this worker took inside the tasks so far."""
    return sys.modules["builtins"].__dict__.get("_wakeflutter_task_cpu", 0.0)


def _counted(fn, model, *args):
    t0 = time.thread_time()
    res = fn(model, *args)
    b = sys.modules["builtins"].__dict__
    b["_wakeflutter_task_cpu"] = b.get("_wakeflutter_task_cpu", 0.0) + time.thread_time() - t0
    return res


def _flagged(model, xs, ys, j0, j1):
    return _counted(compute_flagged_chunk, model, xs, ys, j0, j1)


def _discarded(model, xs, ys, j0, j1):
    _counted(compute_flagged_chunk, model, xs, ys, j0, j1)
    return None


def _blank(model, xs, ys, j0, j1):
    shape = (j1 - j0, xs.size)
    return {"critical_speed": np.zeros(shape), "onset_frequency": np.zeros(shape),
            **{k: np.zeros(shape, np.int8)
               for k in ("instability", "no_data_reason", "quasi_steady_flags")}}


def _worker_cpu():
    return time.process_time(), _task_cpu()


def _count_in_worker():
    """In a worker: ``parallel.compute_flagged_chunk`` counted (``_counted``), so that the
    map's own tasks (``compute_placed_chunk``) report their chunks' CPU."""
    from wakeflutter import parallel as p

    original = getattr(p, "_uncounted", p.compute_flagged_chunk)
    p._uncounted = original
    p.compute_flagged_chunk = lambda *a: _counted(original, *a)
    return True


def _uncount_in_worker():
    from wakeflutter import parallel as p

    p.compute_flagged_chunk = getattr(p, "_uncounted", p.compute_flagged_chunk)
    return True


def _profiled_map(client, case, xs, ys, label):
    """``parallel.dask_map_arrays`` of the map (what ``stability_map`` runs), the CPU
    seconds split as :func:`_profiled_run`'s (no client placing of its own here)."""
    client.run(_count_in_worker)
    model = build_model(case)
    w0 = client.run(_worker_cpu)
    c0, m0, t0 = time.process_time(), time.thread_time(), time.perf_counter()
    parallel.dask_map_arrays({0: model}, xs, ys, DEFAULT_CHUNK)
    wall, cpu, main_cpu = (time.perf_counter() - t0, time.process_time() - c0,
                           time.thread_time() - m0)
    w1 = client.run(_worker_cpu)
    client.run(_uncount_in_worker)
    w_cpu = sum(w1[a][0] - w0[a][0] for a in w0)
    w_task = sum(w1[a][1] - w0[a][1] for a in w0)
    print(json.dumps({
        "mode": "profile", "run": label, "positions": xs.size * ys.size,
        "seconds": round(wall, 3), "cpu_seconds_total": round(cpu + w_cpu, 3),
        "cpu_in_tasks": round(w_task, 3), "cpu_workers_outside_tasks": round(w_cpu - w_task, 3),
        "cpu_client_main_thread": round(main_cpu, 3),
        "cpu_client_other_threads": round(cpu - main_cpu, 3),
        "load1": round(os.getloadavg()[0], 2)}), flush=True)


def _profiled_run(client, case, xs, ys, workers, fn, label):
    """One map's tasks on ``client``, the CPU seconds split (module docstring)."""
    model = build_model(case)
    chunks = row_chunks(ys.size, xs.size, DEFAULT_CHUNK)
    sizes = [(j1 - j0) * xs.size for j0, j1 in chunks]
    remote = scatter_model(client, model)
    out = {k: np.empty((ys.size, xs.size), dtype=d) for k, d in (
        ("critical_speed", float), ("onset_frequency", float), ("instability", np.int8),
        ("no_data_reason", np.int8), ("quasi_steady_flags", np.int8))}
    w0 = client.run(_worker_cpu)
    c0, m0, t0 = time.process_time(), time.thread_time(), time.perf_counter()
    placing = 0.0
    for i, res in stream_on_client(client, (
            (g, fn, remote, [(xs, ys, *chunks[i]) for i in g])
            for g in group_tasks(sizes, workers=workers))):
        if res is not None:
            p0 = time.thread_time()
            for k, arr in out.items():
                arr[slice(*chunks[i])] = res[k]
            placing += time.thread_time() - p0
    wall, cpu, main_cpu = (time.perf_counter() - t0, time.process_time() - c0,
                           time.thread_time() - m0)
    w1 = client.run(_worker_cpu)
    w_cpu = sum(w1[a][0] - w0[a][0] for a in w0)
    w_task = sum(w1[a][1] - w0[a][1] for a in w0)
    print(json.dumps({
        "mode": "profile", "run": label, "workers": workers, "positions": xs.size * ys.size,
        "tasks": len(group_tasks(sizes, workers=workers)), "seconds": round(wall, 3),
        "cpu_seconds_total": round(cpu + w_cpu, 3),
        "cpu_in_tasks": round(w_task, 3), "cpu_workers_outside_tasks": round(w_cpu - w_task, 3),
        "cpu_client_main_thread": round(main_cpu, 3), "cpu_client_placing": round(placing, 3),
        "cpu_client_other_threads": round(cpu - main_cpu, 3),
        "load1": round(os.getloadavg()[0], 2)}), flush=True)


def profile(case, xs, ys, workers):
    """Where the CPU seconds of a Dask map go (module docstring)."""
    model = build_model(case)
    import numba

    numba.set_num_threads(1)
    c0, t0 = time.process_time(), time.perf_counter()
    for j0, j1 in row_chunks(ys.size, xs.size, DEFAULT_CHUNK):
        compute_flagged_chunk(model, xs, ys, j0, j1)
    print(json.dumps({"mode": "profile", "run": "in-process, one core, chunks discarded",
                      "seconds": round(time.perf_counter() - t0, 3),
                      "cpu_seconds_total": round(time.process_time() - c0, 3),
                      "load1": round(os.getloadavg()[0], 2)}), flush=True)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    tuned = dict(parallel.LOCAL_CLUSTER_CONFIG)
    for settings, config in (("wakeflutter's", tuned), ("Dask's defaults", {})):
        parallel.LOCAL_CLUSTER_CONFIG = config
        try:
            with dask_client(workers=workers) as client:
                client.run(_warm, case)
                for shared in (True, False):
                    parallel.SHARED_RESULTS = shared
                    _profiled_map(client, case, xs, ys, (
                        f"cluster with {settings} settings: the map (dask_map_arrays), rows "
                        + ("written by the workers into shared arrays" if shared else
                           "over the connection")))
                for fn, how, shared in ((_flagged, "results through shared memory", True),
                                        (_flagged, "results over the connection", False),
                                        (_discarded, "chunks computed, nothing returned", True),
                                        (_blank, "results' size returned, no compute", False)):
                    parallel.SHARED_RESULTS = shared
                    _profiled_run(client, case, xs, ys, workers, fn,
                                  f"cluster with {settings} settings: {how}")
        finally:
            parallel.LOCAL_CLUSTER_CONFIG = tuned
            parallel.SHARED_RESULTS = True


def _pool_init():
    import numba

    numba.set_num_threads(1)


def _pool_rows(case, xs, ys, j0, j1):
    """Rows j0..j1 of the map computed one chunk after the other, discarded: [s] wall and
    CPU."""
    model = build_model(case)
    _warm(case)
    t0, c0 = time.perf_counter(), time.process_time()
    for a, b in row_chunks(j1 - j0, xs.size, DEFAULT_CHUNK):
        compute_flagged_chunk(model, xs, ys, j0 + a, j0 + b)
    return time.perf_counter() - t0, time.process_time() - c0


def ceiling(case, xs, ys):
    """What two processes can gain on this machine at best: the whole map's chunks in one
    plain process (no Dask, one core), then each half in one of two processes at once."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(2, mp_context=ctx, initializer=_pool_init) as pool:
        list(pool.map(_pool_rows, [case] * 2, [xs] * 2, [ys[:2]] * 2, [0] * 2, [2] * 2))
        one_wall, one_cpu = pool.submit(_pool_rows, case, xs, ys, 0, ys.size).result()
        half = ys.size // 2
        t0 = time.perf_counter()
        halves = list(pool.map(_pool_rows, [case] * 2, [xs] * 2, [ys] * 2, [0, half],
                               [half, ys.size]))
        two_wall = time.perf_counter() - t0
    print(json.dumps({"mode": "ceiling", "positions": xs.size * ys.size,
                      "one_process_seconds": round(one_wall, 3),
                      "one_process_cpu_seconds": round(one_cpu, 3),
                      "two_processes_seconds": round(two_wall, 3),
                      "two_processes_cpu_seconds": round(sum(c for _, c in halves), 3),
                      "speedup_two_processes": round(one_wall / two_wall, 2),
                      "load1": round(os.getloadavg()[0], 2)}), flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--positions", type=float, default=1e6)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--serial-one-thread", action="store_true",
                    help="also time the serial map with the kernel on one thread")
    ap.add_argument("--overhead", action="store_true", help="measure the per-task cost")
    ap.add_argument("--ceiling", action="store_true",
                    help="also the best two plain processes (no Dask) gain over one")
    ap.add_argument("--profile", action="store_true",
                    help="where a Dask map's CPU seconds go (then stop)")
    args = ap.parse_args()
    n = int(math.sqrt(args.positions))
    from bench import BASE  # the benchmark's own case (scripts/ is on the path)

    case = {**BASE, "title": "scaling",
            "map": {**BASE["map"], "x": {"start": 3, "stop": 25, "num": n},
                    "y": {"start": -3, "stop": 3, "num": n}}}
    if args.overhead:
        overhead(case, np.linspace(3, 25, n), np.linspace(-3, 3, n))
    if args.profile:
        _warm(case)
        profile(case, np.linspace(3, 25, n), np.linspace(-3, 3, n),
                int(args.workers.split(",")[0]))
        return
    import numba

    _warm(case)
    if args.ceiling:
        ceiling(case, np.linspace(3, 25, n), np.linspace(-3, 3, n))
    serial_runs = [numba.get_num_threads()]
    if args.serial_one_thread:
        serial_runs.append(1)
    ref = None
    serial = {}
    for threads in serial_runs:
        numba.set_num_threads(threads)
        # one thread: the chunks one after the other too (parallel.threaded would still
        # run two chunks at a time, each with its kernel on one thread)
        maps.threaded = functools.partial(threaded, threads=1) if threads == 1 else threaded
        c0, t0 = time.process_time(), time.perf_counter()
        ds = stability_map(case)
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        maps.threaded = threaded
        if ref is None:
            ref = ds
        serial[threads] = dt, cpu
        print(json.dumps({"mode": "serial", "kernel_threads": threads, "positions": n * n,
                          "seconds": round(dt, 3), "cpu_seconds": round(cpu, 3),
                          "load1": round(os.getloadavg()[0], 2)}), flush=True)
        del ds
    numba.set_num_threads(serial_runs[0])
    dask = {}
    for workers in (int(w) for w in args.workers.split(",")):
        with dask_client(workers=workers) as client:
            client.run(_warm, case)                     # every worker loads the kernel
            address = client.scheduler.address
            w0 = client.run(_cpu)
            c0, t0 = time.process_time(), time.perf_counter()
            ds = stability_map(case, scheduler=address)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            w1 = client.run(_cpu)
        w_cpu = sum(w1[a] - w0[a] for a in w0)
        dask[workers] = dt, cpu + w_cpu
        print(json.dumps({"mode": "dask", "workers": workers, "positions": n * n,
                          "seconds": round(dt, 3),
                          "cpu_seconds": round(cpu + w_cpu, 3),
                          "cpu_seconds_client": round(cpu, 3),
                          "cpu_seconds_workers": round(w_cpu, 3),
                          "load1": round(os.getloadavg()[0], 2),
                          "speedup_vs_serial": round(serial[serial_runs[0]][0] / dt, 2),
                          **({"speedup_vs_serial_one_thread": round(serial[1][0] / dt, 2),
                              "cpu_vs_serial_one_thread": round((cpu + w_cpu) / serial[1][1],
                                                                2)}
                             if 1 in serial else {}),
                          **({"speedup_vs_workers_1": round(dask[1][0] / dt, 2)}
                             if 1 in dask and workers != 1 else {}),
                          "identical_to_serial": _same(ds, ref)}), flush=True)
        del ds


if __name__ == "__main__":
    main()
