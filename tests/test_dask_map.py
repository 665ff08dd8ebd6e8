"""The Dask map path: its workers compute the quasi-steady flags, its tasks shrink toward
the end (guided tail); the map equals the serial one bit for bit on a real LocalCluster."""

import numpy as np
import pytest

from wakeflutter.maps import stability_map
from wakeflutter.parallel import group_tasks

from .helpers import drake_case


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


def test_flags_from_the_workers_equal_the_serial_map(cluster, monkeypatch):
    """Positions in the near wake (x from 1.5 D, near_wake_distance 3 D) and a high
    quasi-steady minimum, so both flag bits occur; tasks of a few chunks and the guided
    tail: every variable (flags included) equals the serial map bit for bit."""
    from wakeflutter import parallel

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
