"""The Dask map path: its workers compute the quasi-steady flags, its tasks shrink toward
the end (guided tail), the workers on the client's host return their results through
shared memory (others over the connection); the map, in memory and streamed to disk by
the CLI path, equals the serial one bit for bit on a real LocalCluster, and the shared
directory goes on success, error and KeyboardInterrupt.

Each cluster test has its own wall-clock bound (pytest-timeout, the setup of the module's
cluster included in the first): a hung cluster fails the test instead of the run."""

import os

import numpy as np
import pytest

from wakeflutter import parallel
from wakeflutter.io import shared
from wakeflutter.maps import stability_map
from wakeflutter.parallel import group_tasks, stream_on_client
from wakeflutter.runner import run_map

from .helpers import drake_case

#: Wall-clock bound of one LocalCluster test [s]: its cluster starts in ~3-10 s and each
#: map takes ~1-5 s on this loaded 2-core machine; the suite-wide backstop is 1800 s.
CLUSTER_TIMEOUT = 120


def test_group_tasks_guided_tail_by_hand():
    """20 chunks of 1, target 4, 2 workers: a task takes at most remaining // 4 (at least
    one chunk), worked out by hand: 4, 4 (16 // 4), 3 (12 // 4), 2 (9 // 4), then single
    chunks (7 // 4 = 1, ...)."""
    tasks = group_tasks([1] * 20, 4, workers=2)
    assert [len(t) for t in tasks] == [4, 4, 3, 2] + [1] * 7
    assert [i for t in tasks for i in t] == list(range(20))
    # without workers: plain tasks of the target
    assert [len(t) for t in group_tasks([1] * 20, 4)] == [4] * 5


@pytest.mark.parametrize("workers", [1, 2, 3, 8])
def test_group_tasks_guided_covers_in_order_and_shrinks(workers):
    rng = np.random.default_rng(workers)
    sizes = [int(s) for s in rng.integers(1, 50, 300)]
    tasks = group_tasks(sizes, 400, workers=workers)
    assert [i for t in tasks for i in t] == list(range(len(sizes)))
    left = sum(sizes)
    for t in tasks:
        size = sum(sizes[i] for i in t)
        # never more than the target's overshoot of one chunk, nor (in the tail) more
        # than remaining / (2 workers) plus the chunk that crossed it
        assert size < 400 + max(sizes[i] for i in t)
        assert len(t) == 1 or size - sizes[t[-1]] < max(1, left // (2 * workers))
        left -= size
    # the last task is a small one (of the order of a chunk), not a whole target's worth
    assert sum(sizes[i] for i in tasks[-1]) < 2 * max(sizes) < 400


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("dask.distributed")
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None)
    client = distributed.Client(cl)
    yield cl
    client.close()
    cl.close()


@pytest.mark.timeout(CLUSTER_TIMEOUT)
def test_flags_from_the_workers_equal_the_serial_map(cluster, monkeypatch):
    """Positions in the near wake (x from 1.5 D, near_wake_distance 3 D) and a high
    quasi-steady minimum, so both flag bits occur; tasks of a few chunks and the guided
    tail: every variable (flags included) equals the serial map bit for bit."""
    case = drake_case("dask flags", f1=1.0, f2=1.1, nx=53, ny=41, x=(1.5, 24))
    case["map"] = {**case["map"], "quasi_steady_min_reduced_velocity": 400.0}
    monkeypatch.setattr(parallel, "TASK_EVALUATIONS", 1500)
    serial = stability_map(case)
    dask = stability_map(case, chunk_size=2 * 53, scheduler=cluster.scheduler_address)
    flags = serial["quasi_steady_flags"].values
    assert (flags & 1).any() and (flags & 2).any()            # both bits exercised
    assert set(dask.data_vars) == set(serial.data_vars)
    for v in serial.data_vars:
        assert dask[v].dtype == serial[v].dtype, v
        np.testing.assert_array_equal(dask[v].values, serial[v].values, err_msg=v)
        assert dask[v].attrs.keys() == serial[v].attrs.keys(), v


def _flagged_case():
    case = drake_case("dask shared", f1=1.0, f2=1.1, nx=53, ny=41, x=(1.5, 24))
    case["map"] = {**case["map"], "quasi_steady_min_reduced_velocity": 400.0}
    return case


def _assert_identical(got, want):
    assert set(got.data_vars) == set(want.data_vars)
    for v in want.data_vars:
        assert got[v].dtype == want[v].dtype, v
        # bit for bit, NaN payloads included
        assert np.ascontiguousarray(got[v].values).tobytes() == \
            np.ascontiguousarray(want[v].values).tobytes(), v


@pytest.fixture
def root(tmp_path, monkeypatch):
    """The shared directory made under tmp_path (same host as the workers), and a record
    of how each result reached the client: "block" (a task's results read from shared
    memory), "placed" (a chunk the worker wrote into the map's shared arrays: None
    returned) or "sent" (over the connection)."""
    monkeypatch.setattr(shared, "SHARED_ROOTS", (str(tmp_path),))
    reads = []
    original = parallel.stream_on_client

    def counting(target, block):
        reads.append("block")
        return shared.read_block(target, block)

    def recording(*args, **kwargs):
        for i, res in original(*args, **kwargs):
            reads.append("placed" if res is None else "sent")
            yield i, res

    monkeypatch.setattr(parallel, "read_block", counting)
    monkeypatch.setattr(parallel, "stream_on_client", recording)
    monkeypatch.setattr(parallel, "TASK_EVALUATIONS", 1500)
    return tmp_path, reads


@pytest.mark.timeout(CLUSTER_TIMEOUT)
def test_shared_results_and_the_fallback_equal_the_serial_map(cluster, root, monkeypatch):
    """Workers on this host write every chunk's rows straight into the map's shared arrays
    (21 chunks of 2 rows, none sent), the map bit-identical to the serial one, nothing left
    in the directory's root. A client whose host id differs from its workers' (a remote
    cluster): every chunk sent over the connection, the same map."""
    tmp, reads = root
    case = _flagged_case()
    serial = stability_map(case)
    same_host = stability_map(case, chunk_size=2 * 53, scheduler=cluster.scheduler_address)
    assert reads == ["placed"] * 21
    _assert_identical(same_host, serial)
    assert list(tmp.iterdir()) == []
    reads.clear()
    monkeypatch.setattr(shared, "host_id", lambda: "a-remote-client:0")
    remote = stability_map(case, chunk_size=2 * 53, scheduler=cluster.scheduler_address)
    assert reads == ["sent"] * 21
    _assert_identical(remote, serial)
    assert list(tmp.iterdir()) == []


@pytest.mark.timeout(CLUSTER_TIMEOUT)
def test_cli_path_on_workers_equals_the_serial_map(cluster, root, tmp_path_factory):
    """``run_map`` (the CLI's path) streamed to disk on the cluster, its workers' flags
    and guided tasks, equals the in-memory serial map bit for bit, flags included; so
    does its serial run."""
    tmp, reads = root
    case = _flagged_case()
    serial = stability_map(case)
    flags = serial["quasi_steady_flags"].values
    assert (flags & 1).any() and (flags & 2).any()
    out = tmp_path_factory.mktemp("cli")
    on_workers = run_map(case, out / "workers.nc", chunk_size=2 * 53,
                         scheduler=cluster.scheduler_address)
    # each task's results through shared memory (blocks of several chunks)
    assert reads and set(reads) == {"block"}
    _assert_identical(on_workers, serial)
    _assert_identical(run_map(case, out / "serial.nc", chunk_size=2 * 53), serial)
    assert list(tmp.iterdir()) == []


def _chunk_or_fail(_model, k):
    if k == 3:
        raise ValueError("chunk 3 fails")
    return {"value": np.full(1000, float(k))}


@pytest.mark.timeout(CLUSTER_TIMEOUT)
def test_shared_directory_removed_on_error_and_interrupt(cluster, root):
    """A task's error and a KeyboardInterrupt in the consumer end the stream with the
    shared directory (and the blocks not yet read) removed."""
    from dask.distributed import Client

    tmp, reads = root
    with Client(cluster.scheduler_address, set_as_default=False, timeout="60s") as client:
        def tasks(n):
            for k in range(n):
                yield [k], _chunk_or_fail, None, [(k,)]

        with pytest.raises(ValueError, match="chunk 3 fails"):
            for _ in stream_on_client(client, tasks(6), window=2):
                pass
        assert list(tmp.iterdir()) == []
        seen = []
        with pytest.raises(KeyboardInterrupt):
            for k, res in stream_on_client(client, tasks(3), window=3):
                seen.append((k, float(res["value"][0])))
                assert os.listdir(tmp)               # the directory is there meanwhile
                raise KeyboardInterrupt
        # the first task to finish (any of the three): its own value, read from memory
        assert len(seen) == 1 and seen[0][1] == float(seen[0][0]) and reads
        assert list(tmp.iterdir()) == []
