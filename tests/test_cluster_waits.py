"""A Dask run never waits forever on a dead cluster: a scheduler without workers (they
died, or never started), a cluster whose workers go away in the middle of a run, and a
scheduler that closes under a run each end the run with one DataError naming the
scheduler, within the worker timeout and a few polls.

Each test has its own wall-clock bound (pytest-timeout): a failure of these bounds is a
failed test, not a CI job that hangs (as a ``-n 2`` run once did when the module cluster's
workers died)."""

from __future__ import annotations

import threading
import time

import pytest

from wakeflutter.cli.main import main
from wakeflutter.errors import DataError
from wakeflutter.parallel import stream_on_client
from wakeflutter.runner import run_map

from .helpers import CASE_TOML, drake_case

distributed = pytest.importorskip("dask.distributed")

pytestmark = pytest.mark.timeout(180)

CASE = drake_case("cluster waits", f1=1.0, f2=1.1, nx=21, ny=9, x=(4, 24))
# a worker timeout short enough for a test; the slack covers the polls (one
# POLL_INTERVAL each), a thread switch and a loaded machine's scheduler round trips
WORKER_TIMEOUT = 2.0
SLACK = 20.0


def _sleepy(_model, k, seconds):
    time.sleep(seconds)
    return k


def _tasks(n, seconds):
    for k in range(n):
        yield [k], _sleepy, None, [(k, seconds)]


def _one_worker():
    """A cluster (in this process) of one worker thread."""
    return distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                    protocol="tcp", host="127.0.0.1", dashboard_address=None)


@pytest.fixture
def no_workers():
    """A scheduler (in this process) that has no worker."""
    cluster = distributed.LocalCluster(n_workers=0, processes=False, protocol="tcp",
                                       host="127.0.0.1", dashboard_address=None)
    try:
        yield cluster
    finally:
        cluster.close()


def test_a_map_on_a_scheduler_without_workers_ends_with_one_error(no_workers, tmp_path):
    t0 = time.monotonic()
    with pytest.raises(DataError, match="no worker") as err:
        run_map(CASE, tmp_path / "m.nc", scheduler=no_workers.scheduler_address,
                worker_timeout=WORKER_TIMEOUT)
    assert no_workers.scheduler_address in str(err.value)
    assert time.monotonic() - t0 < WORKER_TIMEOUT + SLACK


def test_the_cli_on_a_scheduler_without_workers_exits_1_naming_it(no_workers, tmp_path,
                                                                   capsys):
    (tmp_path / "case.toml").write_text(CASE_TOML)
    t0 = time.monotonic()
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--no-plot", "--no-progress", "--scheduler", no_workers.scheduler_address,
                 "--worker-timeout", str(WORKER_TIMEOUT)]) == 1
    assert time.monotonic() - t0 < WORKER_TIMEOUT + SLACK
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert no_workers.scheduler_address in err[0] and "--worker-timeout" in err[0]
    assert not (tmp_path / "m.nc").exists()


def test_waiting_tasks_on_a_scheduler_without_workers_end(no_workers):
    """The wait on the tasks themselves (no scattered model to fail first)."""
    with distributed.Client(no_workers.scheduler_address, set_as_default=False) as client:
        t0 = time.monotonic()
        with pytest.raises(DataError, match=f"no worker for {WORKER_TIMEOUT:g} s") as err:
            list(stream_on_client(client, _tasks(3, 0.0), worker_timeout=WORKER_TIMEOUT))
        elapsed = time.monotonic() - t0
        assert no_workers.scheduler_address in str(err.value)
        assert WORKER_TIMEOUT <= elapsed < WORKER_TIMEOUT + SLACK
        # the run's tasks are not left queued on the cluster
        deadline = time.monotonic() + SLACK
        while client.processing() and any(client.processing().values()):
            assert time.monotonic() < deadline
            time.sleep(0.1)


def test_workers_that_go_away_in_a_run_end_it():
    """The first results arrive, then the only worker leaves: the rest of the run waits
    at most the worker timeout."""
    cluster = _one_worker()
    try:
        with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
            seen = []
            t0 = None
            with pytest.raises(DataError, match="no worker") as err:
                for k, res in stream_on_client(client, _tasks(8, 0.3), window=2,
                                               worker_timeout=WORKER_TIMEOUT):
                    seen.append((k, res))
                    if len(seen) == 1:
                        t0 = time.monotonic()
                        cluster.scale(0)
            assert seen and all(k == res for k, res in seen) and len(seen) < 8
            assert cluster.scheduler_address in str(err.value)
            assert time.monotonic() - t0 < WORKER_TIMEOUT + SLACK
    finally:
        cluster.close()


def test_a_scheduler_that_closes_under_a_run_ends_it():
    """The scheduler goes away with tasks in flight: their futures are cancelled, which
    is reported as the loss of the scheduler (before: a FuturesCancelledError, the CLI's
    'internal error'), not waited on."""
    cluster = _one_worker()
    address = cluster.scheduler_address
    client = distributed.Client(address, set_as_default=False, timeout="2s")
    try:
        closer = threading.Timer(1.0, cluster.close)
        closer.start()
        t0 = time.monotonic()
        with pytest.raises(DataError) as err:
            list(stream_on_client(client, _tasks(50, 0.5), window=2,
                                  worker_timeout=WORKER_TIMEOUT))
        assert address in str(err.value)
        assert "lost" in str(err.value) or "no worker" in str(err.value)
        assert time.monotonic() - t0 < 1.0 + WORKER_TIMEOUT + SLACK
        closer.join()
    finally:
        client.close()
        cluster.close()


def test_worker_timeout_is_refused_where_it_has_no_effect(tmp_path, capsys):
    (tmp_path / "case.toml").write_text(CASE_TOML)
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--no-plot", "--worker-timeout", "30"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--worker-timeout" in err[0] and "no effect" in err[0]
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--no-plot", "--workers", "1", "--worker-timeout", "0"]) == 2
    assert "--worker-timeout must be > 0" in capsys.readouterr().err
    assert not (tmp_path / "m.nc").exists()

