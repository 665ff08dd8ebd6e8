"""Dask: a client on a local cluster or an existing scheduler, and maps computed on it.

Every chunk of positions is one call of :func:`wakeflutter.engine.map_arrays` (or, for a
sweep of structures, of :func:`wakeflutter.engine.map_arrays_structures`), the same as a
serial run's chunk, so that a map is the same bit for bit whatever the workers.

A Dask task is not one chunk but a run of consecutive chunks of about
:data:`TASK_EVALUATIONS` evaluations (~0.5 s of work): the scheduler costs a few ms per
task (messages, (de)serialisation, the worker's bookkeeping), which a 16384-position chunk
(~16 ms) did not amortise. The model is scattered to the workers once, never pickled into
each task, and at most a few tasks per worker thread are in flight, so that the results
waiting to be written stay bounded (docs/scaling.md). Workers on the client's host send
no results: they write them into shared memory (:mod:`wakeflutter.io.shared`; a map's
rows straight into its arrays), the others over the connection, chosen per task.

Without Dask, :func:`threaded` runs the chunks of one process on its cores: each chunk
whole on one thread (its compiled kernels serial), so that the field, the
linearisation and the assembly, serial numpy work, run in parallel as well.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .core import compiled
from .engine import (
    VARIABLE_DTYPES,
    map_arrays,
    map_arrays_structures,
    map_variables,
    quasi_steady_flags,
    reduced_velocity,
)
from .errors import DataError, UsageError
from .io.shared import (
    SharedBlock,
    place_rows,
    read_block,
    shared_arrays,
    shared_directory,
    write_block,
)

#: Evaluations (positions x structures) per Dask task: ~0.5 s at ~1 us each, so the
#: scheduler's few ms per task are ~1 % (measured, docs/scaling.md).
TASK_EVALUATIONS = 2**19

#: [sweep] keys that change only the structure (M, C, K) of a section: such a sweep is
#: evaluated with the flow linearised once per position for all its combinations
#: (:func:`wakeflutter.engine.evaluate_structures`).
STRUCTURE_KEYS = frozenset({
    "conductor.damping_ratio", "conductor.frequency_ratio", "conductor.axis_angle",
    "conductor.mass", "conductor.inertia", "conductor.torsion_frequency",
    "conductor.torsion_damping_ratio"})


def check_scheduler_address(address: str) -> str:
    """``tcp://host:port`` (or ``host:port``, or another Dask protocol), else a UsageError."""
    m = re.fullmatch(r"(?:(tcp|tls|inproc|ucx|ws|wss)://)?(\[[0-9a-fA-F:]+\]|[\w.-]+)"
                     r"(?::(\d{1,5}))?", address.strip())
    if not m or (m.group(3) is not None and not 0 < int(m.group(3)) < 65536):
        raise UsageError(f"--scheduler {address!r}: not a scheduler address; expected "
                         "tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786")
    if m.group(1) is None:
        return f"tcp://{address.strip()}"
    return address.strip()


#: Send the results of workers on the client's host through shared memory
#: (:mod:`wakeflutter.io.shared`) instead of the connection; False: always the connection.
SHARED_RESULTS = True

#: Dask settings of the local cluster ``--workers`` starts: its workers' statistical
#: profiler (a stack sample of every thread each 10 ms), work stealing (the guided tasks
#: need none) and the 20 ms event-loop tick cost an idle 2-worker cluster ~0.066 CPU-s per
#: second, against ~0.020 without, and a 10^7-position map 0.2-0.5 CPU-s (docs/scaling.md).
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False,
                        "distributed.scheduler.work-stealing": False,
                        "distributed.admin.tick.interval": "1s"}

#: Most local worker processes per core that ``--workers`` may start.
WORKERS_PER_CORE = 4

#: Default longest wait [s] of a Dask run while its cluster has no worker (its workers
#: died, or a job-queue cluster's have not started yet) before it ends with a DataError.
WORKER_TIMEOUT = 60.0

#: Seconds between looks at the cluster while a run waits for a task [s].
POLL_INTERVAL = 1.0

#: Longest wait for the scheduler to answer one look at the cluster [s] (a scheduler
#: that accepts the connection and then stalls answers nothing).
ASK_TIMEOUT = 5.0


def scheduler_name(client) -> str:
    """The address of ``client``'s scheduler, for messages."""
    address = getattr(getattr(client, "scheduler", None), "address", None)
    return f"Dask scheduler {address}" if address else "the Dask scheduler"


def check_worker_timeout(worker_timeout) -> float:
    """``worker_timeout`` [s] as a positive finite float (None: :data:`WORKER_TIMEOUT`),
    else a UsageError."""
    if worker_timeout is None:
        return WORKER_TIMEOUT
    value = float(worker_timeout)
    if not np.isfinite(value) or value <= 0:
        raise UsageError(f"worker timeout must be a finite number of seconds > 0, got "
                         f"{worker_timeout!r}")
    return value


@contextlib.contextmanager
def dask_client(workers=None, scheduler=None, timeout: float = 5.0):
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
        address = check_scheduler_address(scheduler)
        try:
            client = Client(address, timeout=f"{float(timeout)}s")
        except (OSError, TimeoutError) as exc:
            raise DataError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                            f"{float(timeout):g} s ({type(exc).__name__}); check the address "
                            "or raise --scheduler-timeout") from None
        try:
            yield client
        finally:
            client.close()
        return
    cores = os.cpu_count() or 1
    if int(workers) > WORKERS_PER_CORE * cores:
        # a careless --workers 1000 started 1000 processes (load average > 100)
        raise UsageError(f"--workers {int(workers)}: this machine has {cores} core(s); a "
                         f"local cluster of more than {WORKERS_PER_CORE} worker processes "
                         "per core only shares them (one worker per core is fastest); use "
                         f"--workers {cores}, or --scheduler for a cluster")
    import dask

    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_ in its workers, which (glibc) also fixes
    # the mmap threshold at 128 KiB: every numpy temporary of a chunk is then mmap'ed and
    # page-faulted afresh, and a chunk took 1.6-1.9x longer in a worker than in-process.
    # A 64 MiB mmap threshold restores the in-process speed (docs/scaling.md).
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    environ.setdefault("MALLOC_MMAP_THRESHOLD_", str(64 * 2**20))
    # and Dask's own 64 KiB trim threshold gives the heap back after every chunk, to be
    # page-faulted in again by the next (a chunk ~20 % slower, measured): keep 256 MiB
    if str(environ.get("MALLOC_TRIM_THRESHOLD_", "65536")) == "65536":
        environ["MALLOC_TRIM_THRESHOLD_"] = str(256 * 2**20)
    # one worker process per core: the compiled kernel's own threads (numba prange) would
    # only oversubscribe the cores (its OpenMP threads spin between calls)
    environ.setdefault("NUMBA_NUM_THREADS", "1")
    saved = {k: os.environ.get(k) for k in environ}
    try:
        with dask.config.set({"distributed.nanny.pre-spawn-environ": environ,
                              **LOCAL_CLUSTER_CONFIG}):
            cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1,
                                   processes=True, host="127.0.0.1", dashboard_address=None)
    finally:
        # the nanny sets these in this process's own environment to spawn its workers:
        # put them back (NUMBA_NUM_THREADS=1 would leave a later serial map one thread)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


def local_threads() -> int:
    """Threads :func:`threaded` uses: the cores this process may run on, at most numba's
    thread count (``NUMBA_NUM_THREADS``); 1 without numba (the numpy reference path stays
    serial)."""
    if not compiled.enabled():
        return 1
    from numba import config  # optional third-party (compiled.enabled() checked it)

    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:          # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, int(config.NUMBA_NUM_THREADS)))


def threaded(fn: Callable, items: Iterable[tuple], threads: int | None = None,
             window: int | None = None) -> Iterator:
    """``fn(*item)`` for each of ``items``, yielded in order, computed on ``threads``
    threads (default :func:`local_threads`).

    Each call runs whole on one thread with the compiled kernels serial
    (:func:`wakeflutter.core.compiled.serial_kernels`) and in a copy of the caller's
    context (numpy's error state, a ``warnings`` filter set with ``catch_warnings``
    is process-wide anyway). At most ``window`` (default 2 per thread) calls are in
    flight or waiting to be consumed, so memory stays bounded. An exception in a call is
    raised here, at its place in the order; the calls not yet started are cancelled
    (also on KeyboardInterrupt). One thread: plain calls on the caller's thread.
    """
    threads = local_threads() if threads is None else int(threads)
    items = iter(items)
    if threads <= 1:
        for item in items:
            yield fn(*item)
        return
    window = 2 * threads if window is None else max(1, int(window))

    def call(context, item):
        def run():
            with compiled.serial_kernels():
                return fn(*item)
        return context.run(run)

    pool = ThreadPoolExecutor(threads, thread_name_prefix="wakeflutter-chunk")
    pending = []
    try:
        for item in items:
            pending.append(pool.submit(call, contextvars.copy_context(), item))
            if len(pending) >= window:
                yield pending.pop(0).result()
        while pending:
            yield pending.pop(0).result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def compute_chunk(model, xs, ys, j0, j1) -> dict:
    """Results of rows j0..j1 of the map (a pure function: same inputs, same bits)."""
    gx, gy = np.meshgrid(xs, ys[j0:j1])
    res = map_arrays(model, gx.ravel(), gy.ravel())
    return {k: v.reshape(gx.shape) for k, v in res.items()}


def compute_flagged_chunk(model, xs, ys, j0, j1) -> dict:
    """:func:`compute_chunk` and the chunk's ``quasi_steady_flags`` (int8), computed where
    the chunk is (on a Dask worker: in parallel, not in the client after the last task)."""
    res = compute_chunk(model, xs, ys, j0, j1)
    res["quasi_steady_flags"] = quasi_steady_flags(
        model, xs[None, :], ys[j0:j1, None], reduced_velocity(model, res["critical_speed"]))
    return res


def compute_block(model, structures, xs, ys, j0, j1) -> dict:
    """Results of rows j0..j1 of the map for each structure of ``structures``, the flow
    linearised once: arrays of shape (len(structures), j1 - j0, xs.size)."""
    gx, gy = np.meshgrid(xs, ys[j0:j1])
    res = map_arrays_structures(model, structures, gx.ravel(), gy.ravel())
    return {k: v.reshape((len(structures),) + gx.shape) for k, v in res.items()}


def run_units(fn, model, units, target=None):
    """``[fn(model, *u) for u in units]``: one Dask task of several chunks. With a
    ``target`` (:class:`wakeflutter.io.shared.SharedTarget`) this worker can reach (same
    host), the results go into shared memory and only their
    :class:`~wakeflutter.io.shared.SharedBlock` is returned."""
    results = [fn(model, *u) for u in units]
    block = write_block(target, results)
    return results if block is None else block


def group_tasks(sizes, target: int | None = None,
                workers: int | None = None) -> list[list[int]]:
    """Consecutive indices of ``sizes`` (evaluations of each chunk) grouped into tasks of
    at least ``target`` (default :data:`TASK_EVALUATIONS`) evaluations each (the last may
    be smaller).

    With ``workers``, the tail is guided: a task takes at most a quarter of the remaining
    evaluations per worker (``remaining / (2 * workers)``, at least one chunk), so tasks
    shrink toward the end and the workers finish together instead of one of them
    computing a whole last task alone.
    """
    target = TASK_EVALUATIONS if target is None else int(target)
    sizes = [int(s) for s in sizes]
    remaining = sum(sizes)
    tasks, current, total = [], [], 0
    goal = target
    for i, size in enumerate(sizes):
        if not current and workers:
            goal = min(target, remaining // (2 * int(workers)))
        current.append(i)
        total += size
        remaining -= size
        if total >= goal:
            tasks.append(current)
            current, total = [], 0
    if current:
        tasks.append(current)
    return tasks


def stream_on_client(client, tasks, window: int | None = None,
                     worker_timeout: float | None = None, shared: bool = True):
    """Run ``tasks`` on the client and yield ``(id, result)`` of each chunk as its task
    completes.

    ``tasks`` is an iterable of ``(ids, fn, model, units)``: the task computes
    ``fn(model, *u)`` for each ``u`` of ``units``, the results belonging to ``ids`` in
    order. ``model`` should be a future of a scattered model (:func:`scatter_model`). At
    most ``window`` tasks (default two per worker thread, plus two, counted again as tasks
    complete) are in flight.

    Every wait is bounded: if the cluster has had no worker for ``worker_timeout``
    seconds (default :data:`WORKER_TIMEOUT`) while tasks wait, if the client loses its
    scheduler, or if a task's workers keep dying, a DataError naming the scheduler is
    raised (:func:`wait_for_tasks`); the tasks not yet finished are cancelled.

    With ``shared`` (and :data:`SHARED_RESULTS`), the workers on the client's host put
    their results into shared memory (:mod:`wakeflutter.io.shared`): the chunks' arrays
    are then read-only views of it, the same bytes; other workers send them as before.
    The shared directory is removed when the stream ends, fails or is closed.
    """
    worker_timeout = check_worker_timeout(worker_timeout)
    with shared_directory(shared and SHARED_RESULTS) as target:
        yield from _stream(client, tasks, window, worker_timeout, target)


def _stream(client, tasks, window, worker_timeout, target):
    """:func:`stream_on_client`'s loop, the tasks given ``target`` to write into."""
    last_limit = [2 * 1 + 2]

    def limit() -> int:
        if window is not None:
            return int(window)
        # asked again as tasks complete: workers of a job-queue cluster arrive late
        with contextlib.suppress(OSError, TimeoutError):
            threads = client.nthreads(callback_timeout=ASK_TIMEOUT).values()
            last_limit[0] = 2 * (sum(threads) or 1) + 2
        return last_limit[0]

    tasks = iter(tasks)
    ids_of: dict = {}
    finished = threading.Event()

    def submit_next() -> bool:
        try:
            ids, fn, model, units = next(tasks)
        except StopIteration:
            return False
        fut = client.submit(run_units, fn, model, list(units), target, pure=False)
        ids_of[fut] = list(ids)
        fut.add_done_callback(lambda _: finished.set())
        return True

    def refill():
        most = limit()
        while len(ids_of) < most and submit_next():
            pass

    try:
        refill()
        while ids_of:
            for fut in wait_for_tasks(client, list(ids_of), finished, worker_timeout):
                results = task_result(client, fut)
                if isinstance(results, SharedBlock):
                    results = read_block(target, results)
                yield from zip(ids_of.pop(fut), results, strict=True)
            refill()
    finally:
        if ids_of:
            # an error (or the consumer stopping): no task of this run left on the cluster
            with contextlib.suppress(Exception):
                client.cancel(list(ids_of))


def wait_for_tasks(client, futures: list, finished: threading.Event,
                   worker_timeout: float) -> list:
    """The futures of ``futures`` that have finished, in their order, once at least one
    has (``finished``: an event each future sets when done); a DataError naming the
    scheduler if the cluster has had no worker for ``worker_timeout`` seconds [s]
    meanwhile, or if the client has lost its scheduler.

    A wait on a Dask future has no end of its own: tasks wait for a worker forever, and
    a module's cluster whose workers died (under load, or killed) hung a run for good.
    """
    idle_since = None
    while True:
        finished.clear()
        done = [f for f in futures if f.done()]
        if done:
            return done
        if finished.wait(POLL_INTERVAL):
            continue
        if client.status in ("closing", "closed"):
            raise DataError(f"{scheduler_name(client)}: the client lost its scheduler (it "
                            "stopped, or the network failed); check the scheduler and rerun "
                            "(with --resume to keep the finished chunks)")
        now = time.monotonic()
        if _workers(client) > 0:
            idle_since = None
        elif idle_since is None:
            idle_since = now
        elif now - idle_since >= worker_timeout:
            raise DataError(f"{scheduler_name(client)}: no worker for {worker_timeout:g} s "
                            "while tasks wait (the workers died or never started, or the "
                            "scheduler stopped answering); check the cluster's workers, or "
                            "raise --worker-timeout")


def _workers(client) -> int:
    """Workers the scheduler knows (0 when it does not answer within ASK_TIMEOUT)."""
    if client.status != "running":
        return 0
    try:
        return len(client.nthreads(callback_timeout=ASK_TIMEOUT))
    except (OSError, TimeoutError):
        return 0


def task_result(client, future):
    """The result of a finished ``future``; its loss (cancelled: the scheduler connection
    or the scattered model lost with the workers holding it; or KilledWorker: its
    workers died while running it) as a DataError naming the scheduler. An error of
    the task itself is raised as it is."""
    from concurrent.futures import CancelledError

    try:
        return future.result()
    except CancelledError as exc:
        raise DataError(f"{scheduler_name(client)}: a task was lost ({_first_line(exc)}): "
                        "the scheduler connection, or the workers holding the model, were "
                        "lost; check the cluster and rerun (with --resume to keep the "
                        "finished chunks)") from None
    except Exception as exc:
        if type(exc).__name__ != "KilledWorker":
            raise
        raise DataError(f"{scheduler_name(client)}: the workers running a task died "
                        f"({_first_line(exc)}); check their memory and logs") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


def scatter_model(client, model, worker_timeout: float | None = None):
    """The model on every worker, once (a future to pass to tasks); a DataError naming
    the scheduler if no worker takes it within ``worker_timeout`` [s] (default
    :data:`WORKER_TIMEOUT`)."""
    worker_timeout = check_worker_timeout(worker_timeout)
    try:
        return client.scatter(model, broadcast=True, hash=False, timeout=worker_timeout)
    except (OSError, TimeoutError) as exc:
        raise DataError(f"{scheduler_name(client)}: no worker took the model within "
                        f"{worker_timeout:g} s ({_first_line(exc)}); check the cluster's "
                        "workers, or raise --worker-timeout") from None


def row_chunks(ny: int, nx: int, chunk_size: int) -> list[tuple[int, int]]:
    """Row ranges [j0, j1) of about ``chunk_size`` positions each."""
    rows = max(1, chunk_size // max(nx, 1))
    return [(j, min(j + rows, ny)) for j in range(0, ny, rows)]


def compute_placed_chunk(model, xs, ys, j0, j1, placement=None):
    """:func:`compute_flagged_chunk`, its rows written straight into the client's shared
    arrays (``placement``, :class:`wakeflutter.io.shared.SharedArrays`) when this worker
    is on the client's host: then None; else the results, to be sent."""
    res = compute_flagged_chunk(model, xs, ys, j0, j1)
    return None if place_rows(placement, j0, res) else res


def dask_map_arrays(models: dict, xs, ys, chunk_size: int,
                    worker_timeout: float | None = None) -> dict:
    """The map arrays (each (y, x)) of every model of ``models`` (a dict by any key),
    computed on the active Dask client in tasks of several chunks of whole rows; a dict
    by the same keys. The workers compute the ``quasi_steady_flags`` too
    (:func:`compute_flagged_chunk`): the client only places the blocks; workers on the
    client's host write their rows straight into the map's arrays, shared memory
    (:func:`wakeflutter.io.shared.shared_arrays`), and send nothing."""
    from dask.distributed import get_client

    client = get_client()
    chunks = row_chunks(ys.size, xs.size, chunk_size)
    # the tail guided over the workers there are now (see group_tasks); every
    # combination's tasks in one stream, so only the last combination's tail shrinks
    workers = max(1, sum(client.nthreads().values()))
    sizes = [(j1 - j0) * xs.size for j0, j1 in chunks]
    plain, guided = group_tasks(sizes), group_tasks(sizes, workers=workers)
    dtypes = {}
    for key, model in models.items():
        # each combination by its own model: a sweep may switch static equilibrium
        names = map_variables(model.static_equilibrium, model.span is not None,
                              bool(model.sub_average_fields))
        dtypes[key] = {k: VARIABLE_DTYPES[k] for k in (*names, "quasi_steady_flags")}
    with shared_directory(SHARED_RESULTS) as target:
        out, placement = {}, {}
        for n, (key, types) in enumerate(dtypes.items()):
            made = shared_arrays(target, f"map{n}", (ys.size, xs.size), types)
            placement[key], out[key] = made if made is not None else (None, {
                k: np.empty((ys.size, xs.size), dtype=t) for k, t in types.items()})

        def tasks():
            # one stream over every model's tasks: the workers stay busy across
            # combinations
            last = list(models)[-1]
            for key, model in models.items():
                remote = scatter_model(client, model, worker_timeout)
                for g in guided if key == last else plain:
                    yield [(key, i) for i in g], compute_placed_chunk, remote, [
                        (xs, ys, *chunks[i], placement[key]) for i in g]

        for (key, i), res in stream_on_client(client, tasks(), worker_timeout=worker_timeout,
                                              shared=False):
            if res is None:
                continue                    # written by the worker into out[key]
            j0, j1 = chunks[i]
            for k, arr in out[key].items():
                arr[j0:j1] = res[k]
    # the arrays stay mapped after their files are removed
    return out
