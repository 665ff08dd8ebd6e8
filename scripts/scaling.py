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
result's size).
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

from wakeflutter import maps  # noqa: E402
from wakeflutter.maps import DEFAULT_CHUNK, stability_map  # noqa: E402
from wakeflutter.model import build_model  # noqa: E402
from wakeflutter.parallel import (  # noqa: E402
    compute_chunk,
    dask_client,
    scatter_model,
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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--positions", type=float, default=1e6)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    ap.add_argument("--serial-one-thread", action="store_true",
                    help="also time the serial map with the kernel on one thread")
    ap.add_argument("--overhead", action="store_true", help="measure the per-task cost")
    args = ap.parse_args()
    n = int(math.sqrt(args.positions))
    from bench import BASE  # the benchmark's own case (scripts/ is on the path)

    case = {**BASE, "title": "scaling",
            "map": {**BASE["map"], "x": {"start": 3, "stop": 25, "num": n},
                    "y": {"start": -3, "stop": 3, "num": n}}}
    if args.overhead:
        overhead(case, np.linspace(3, 25, n), np.linspace(-3, 3, n))
    import numba

    _warm(case)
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
        serial[threads] = dt
        print(json.dumps({"mode": "serial", "kernel_threads": threads, "positions": n * n,
                          "seconds": round(dt, 3), "cpu_seconds": round(cpu, 3),
                          "load1": round(os.getloadavg()[0], 2)}), flush=True)
        del ds
    numba.set_num_threads(serial_runs[0])
    for workers in (int(w) for w in args.workers.split(",")):
        with dask_client(workers=workers) as client:
            client.run(_warm, case)                     # every worker loads the kernel
            address = client.scheduler.address
            w0 = client.run(_cpu)
            c0, t0 = time.process_time(), time.perf_counter()
            ds = stability_map(case, scheduler=address)
            dt, cpu = time.perf_counter() - t0, time.process_time() - c0
            w1 = client.run(_cpu)
        print(json.dumps({"mode": "dask", "workers": workers, "positions": n * n,
                          "seconds": round(dt, 3),
                          "cpu_seconds_client": round(cpu, 3),
                          "cpu_seconds_workers": round(sum(w1[a] - w0[a] for a in w0), 3),
                          "load1": round(os.getloadavg()[0], 2),
                          "speedup_vs_serial": round(serial[serial_runs[0]] / dt, 2),
                          **({"speedup_vs_serial_one_thread": round(serial[1] / dt, 2)}
                             if 1 in serial else {}),
                          "identical_to_serial": _same(ds, ref)}), flush=True)
        del ds


if __name__ == "__main__":
    main()
