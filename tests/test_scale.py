"""Scale-out and long runs: a real Dask LocalCluster gives the serial results bit for bit;
a map killed with SIGKILL at random moments and resumed equals an uninterrupted run."""

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from wakeflutter.maps import stability_map
from wakeflutter.runner import run_map

from .helpers import DRAKE_CONDUCTOR_TOML, drake_case

# every test here bounded in wall-clock time (pytest-timeout), the cluster's start in the
# first test that uses it: a cluster whose workers die must fail the run, not hang CI;
# the package's own waits end after its worker timeout (tests/test_cluster_waits.py)
pytestmark = pytest.mark.timeout(600)

CASE = drake_case("scale test", f1=1.0, f2=1.1, nx=61, ny=47, x=(4, 24))


def _equal(a, b):
    assert set(a.data_vars) == set(b.data_vars)
    for v in a.data_vars:
        np.testing.assert_array_equal(a[v].values, b[v].values, err_msg=v)
    for k, v in a.attrs.items():
        if k != "history":
            assert np.array_equal(np.asarray(v), np.asarray(b.attrs[k])), k


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("dask.distributed")
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None)
    client = distributed.Client(cl, timeout="60s")
    yield cl
    client.close()
    cl.close()


def test_local_cluster_bit_for_bit(cluster):
    serial = stability_map(CASE, chunk_size=500)
    parallel = stability_map(CASE, chunk_size=500, scheduler=cluster.scheduler_address)
    _equal(serial, parallel)


def test_local_cluster_sweep_bit_for_bit(cluster):
    case = {**CASE, "sweep": {"conductor.axis_angle": [0.0, 15.0]}}
    _equal(stability_map(case, chunk_size=700),
           stability_map(case, chunk_size=700, scheduler=cluster.scheduler_address))


def test_local_cluster_static_equilibrium_sweep(cluster):
    case = {**CASE, "sweep": {"map.static_equilibrium": [True, False]}}
    _equal(stability_map(case, x=[10.0, 15.0], y=[-1.5, -1.0]),
           stability_map(case, x=[10.0, 15.0], y=[-1.5, -1.0],
                         scheduler=cluster.scheduler_address))


def test_runner_on_cluster_equals_serial(cluster, tmp_path):
    a = run_map(CASE, tmp_path / "a.nc", chunk_size=400)
    b = run_map(CASE, tmp_path / "b.nc", chunk_size=400, scheduler=cluster.scheduler_address)
    _equal(xr.open_dataset(tmp_path / "a.nc"), xr.open_dataset(tmp_path / "b.nc"))
    _equal(a, b)


def test_chunking_does_not_change_results():
    _equal(stability_map(CASE, chunk_size=97), stability_map(CASE, chunk_size=100000))


def test_resume_in_process(tmp_path):
    out = tmp_path / "m.nc"
    assert run_map(CASE, out, chunk_size=300, stop_after=3) is None
    assert not out.exists()                       # never a partial output
    state = json.loads((tmp_path / ".m.nc.part.json").read_text())
    assert len(state["done"]) == 3
    ds = run_map(CASE, out, chunk_size=300, resume=True)
    _equal(ds, stability_map(CASE))
    assert not (tmp_path / ".m.nc.part").exists()


def test_resume_of_a_different_case_is_refused(tmp_path):
    from wakeflutter.errors import UsageError

    out = tmp_path / "m.nc"
    run_map(CASE, out, chunk_size=300, stop_after=1)
    other = {**CASE, "title": "other"}
    with pytest.raises(UsageError, match="different case"):
        run_map(other, out, chunk_size=300, resume=True)


SLOW_CASE = """
title = "resume test (static equilibrium: slow enough to kill)"
""" + DRAKE_CONDUCTOR_TOML + """[field]
model = "gaussian-wake"
drag_coefficient = 1.0
[map]
speed_max = 60.0
static_equilibrium = true
x = { start = 6, stop = 20, num = 40 }
y = { start = -2.5, stop = 2.5, num = 30 }
"""


def _cli(*args):
    return [sys.executable, "-m", "wakeflutter", *args]


def test_sigkill_and_resume_equals_uninterrupted(tmp_path):
    """Kill a real subprocess with SIGKILL at random moments (seeded), resume each time;
    the final file equals an uninterrupted run, and no partial map.nc ever appears."""
    case = tmp_path / "case.toml"
    case.write_text(SLOW_CASE)
    ref = tmp_path / "ref.nc"
    subprocess.run(_cli("map", str(case), "-o", str(ref), "--no-progress",
                        "--chunk-size", "60"), check=True, capture_output=True)
    out = tmp_path / "map.nc"
    rng = random.Random(20261213)
    kills = 0
    args = _cli("map", str(case), "-o", str(out), "--no-progress", "--chunk-size", "60")
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(4):
        time.sleep(rng.uniform(1.0, 2.5))
        if proc.poll() is not None:
            break
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        kills += 1
        assert not out.exists()
        proc = subprocess.Popen([*args, "--resume"], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
    assert proc.wait(timeout=300) == 0
    assert kills >= 1
    _equal(xr.open_dataset(ref), xr.open_dataset(out))
    assert not list(tmp_path.glob(".map.nc.part*"))


def test_sigterm_ends_a_map_in_one_line_keeping_its_part_file(tmp_path):
    """SIGTERM (``timeout``, a batch system's wall time) ends a map as Ctrl-C does: one
    line, exit 128 + 15, no output published, the part file kept for ``--resume``, which
    then finishes it (the old code died at once with exit -15, leaving what it had)."""
    case = tmp_path / "case.toml"
    case.write_text(SLOW_CASE)
    out = tmp_path / "map.nc"
    args = _cli("map", str(case), "-o", str(out), "--no-progress", "--no-plot",
                "--chunk-size", "60")
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 120
    while not list(tmp_path.glob(".map.nc.part*")) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    assert proc.poll() is None, "the map ended before it could be terminated"
    proc.send_signal(signal.SIGTERM)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 128 + signal.SIGTERM
    assert err.strip().splitlines() == ["wakeflutter: terminated (SIGTERM)"]
    assert not out.exists() and list(tmp_path.glob(".map.nc.part*"))
    r = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.exists() and not list(tmp_path.glob(".map.nc.part*"))


def test_no_progress_bar_when_not_a_terminal(tmp_path):
    r = subprocess.run(_cli("map", "-o", str(tmp_path / "m.nc"), "--no-plot"),
                       capture_output=True, text=True, cwd=tmp_path, check=True)
    assert "pos/s" not in r.stderr and "%|" not in r.stderr
    assert Path(tmp_path / "m.nc").exists()


@pytest.mark.parametrize("sweep, grid, chunk", [
    ({"conductor.axis_angle": [0.0, 15.0], "conductor.frequency_ratio": [1.05, 1.2]}, {},
     500),
    ({"map.static_equilibrium": [True, False]}, {"x": [10.0, 15.0], "y": [-1.5, -1.0]}, 2),
])
def test_sweep_streams_to_part_files_and_resumes(tmp_path, sweep, grid, chunk):
    """A [sweep] is streamed chunk by chunk (combination, rows) like a single map: stopped
    after a few chunks it leaves only the part files, and resumed it equals the in-memory
    sweep of maps.stability_map bit for bit (before, a sweep was held in memory whole and
    could not be resumed)."""
    case = {**CASE, "sweep": sweep}
    out = tmp_path / "s.nc"
    assert run_map(case, out, chunk_size=chunk, stop_after=3, **grid) is None
    assert not out.exists()
    state = json.loads((tmp_path / ".s.nc.part.json").read_text())
    assert len(state["done"]) == 3
    ds = run_map(case, out, chunk_size=chunk, resume=True, **grid)
    ref = stability_map(case, **grid)
    _equal(ds, ref)
    _equal(xr.open_dataset(out), ref)
    assert not list(tmp_path.glob(".s.nc.part*"))


def test_sweep_resume_refuses_a_changed_sweep(tmp_path):
    from wakeflutter.errors import UsageError

    out = tmp_path / "s.nc"
    run_map({**CASE, "sweep": {"conductor.axis_angle": [0.0, 15.0]}}, out, chunk_size=500,
            stop_after=1)
    with pytest.raises(UsageError, match="different case"):
        run_map({**CASE, "sweep": {"conductor.axis_angle": [0.0, 20.0]}}, out,
                chunk_size=500, resume=True)


def test_runner_sweep_on_cluster_equals_serial(cluster, tmp_path):
    case = {**CASE, "sweep": {"conductor.axis_angle": [0.0, 15.0]}}
    a = run_map(case, tmp_path / "a.nc", chunk_size=700)
    b = run_map(case, tmp_path / "b.nc", chunk_size=700, scheduler=cluster.scheduler_address)
    _equal(a, b)


# --- sweeps of structures: the flow linearised once for every combination ---------------

STRUCTURE_SWEEP = {"conductor.axis_angle": [0.0, 15.0], "conductor.frequency_ratio": [1.0, 1.2],
                   "conductor.damping_ratio": [0.0, 0.01]}


def _one_map_per_combination(case, sweep, **grid):
    """The independent reference: a plain map (no [sweep]) of each combination, with the
    combination's values written into [conductor] by hand, stacked in sweep order."""
    f1 = case["conductor"]["frequencies"][0]
    maps_ = []
    for angle in sweep["conductor.axis_angle"]:
        for ratio in sweep["conductor.frequency_ratio"]:
            for zeta in sweep["conductor.damping_ratio"]:
                conductor = {**case["conductor"], "axis_angle": angle,
                             "frequencies": [f1, f1 * ratio], "damping_ratios": [zeta, zeta]}
                maps_.append(stability_map({**case, "conductor": conductor}, **grid))
    return maps_


def _equal_to_stack(ds, maps_, sweep):
    dims = [k.rpartition(".")[2] for k in sweep]
    flat = ds.transpose(*dims, "y", "x")
    for c, ref in enumerate(maps_):
        idx = np.unravel_index(c, [len(v) for v in sweep.values()])
        one = flat.isel(dict(zip(dims, idx, strict=True)))
        for v in ref.data_vars:
            np.testing.assert_array_equal(one[v].values, ref[v].values, err_msg=f"{c} {v}")


@pytest.mark.parametrize("kernel", [True, False])
def test_structure_sweep_equals_one_map_per_combination(monkeypatch, kernel):
    """A sweep of damping (an undamped structure included), detuning and tilt (0°: exact
    zeros off the diagonal of K) takes the path that linearises the flow once for all
    combinations, and gives each combination's own map bit for bit, with the compiled
    kernel and with the numpy reference solver."""
    from wakeflutter.case import load_case
    from wakeflutter.core import stability
    from wakeflutter.maps import sweep_of

    monkeypatch.setattr(stability, "USE_KERNEL", kernel)
    case = {**CASE, "sweep": STRUCTURE_SWEEP}
    assert sweep_of(load_case(case)).base is not None          # the shared-flow path
    ds = stability_map(case)
    _equal_to_stack(ds, _one_map_per_combination(CASE, STRUCTURE_SWEEP), STRUCTURE_SWEEP)
    assert int((ds["instability"] == stability.FLUTTER).sum()) > 100   # not all stable


def test_structure_sweep_blocks_stream_and_resume(tmp_path, monkeypatch):
    """Streamed in blocks of 3 combinations × 5 rows (the last block of 2), stopped and
    resumed, the sweep equals the per-combination maps."""
    from wakeflutter import maps

    monkeypatch.setattr(maps, "SWEEP_BLOCK", 3 * 5 * 61)
    case = {**CASE, "sweep": STRUCTURE_SWEEP}
    out = tmp_path / "s.nc"
    assert run_map(case, out, chunk_size=5 * 61, stop_after=4) is None
    ds = run_map(case, out, chunk_size=5 * 61, resume=True)
    ref = _one_map_per_combination(CASE, STRUCTURE_SWEEP)
    _equal_to_stack(ds, ref, STRUCTURE_SWEEP)
    _equal_to_stack(xr.open_dataset(out), ref, STRUCTURE_SWEEP)


def test_sweep_of_other_keys_keeps_one_model_per_combination():
    from wakeflutter.case import load_case
    from wakeflutter.maps import sweep_of

    assert sweep_of(load_case({**CASE, "sweep": {"map.speed_max": [40.0, 60.0]}})).base is None
    static = {**CASE, "map": {**CASE["map"], "static_equilibrium": True},
              "sweep": {"conductor.damping_ratio": [0.005, 0.01]}}
    assert sweep_of(load_case(static)).base is None


def test_group_tasks():
    from wakeflutter.parallel import group_tasks

    assert group_tasks([3, 3, 3, 3, 3], 5) == [[0, 1], [2, 3], [4]]
    assert group_tasks([10, 1, 1], 5) == [[0], [1, 2]]
    assert group_tasks([], 5) == []


def test_structure_sweep_on_cluster_in_several_tasks(cluster, tmp_path, monkeypatch):
    """On the LocalCluster, in tasks of a few blocks each (so results arrive out of order,
    several per task), the map and the streamed run equal the serial sweep bit for bit."""
    from wakeflutter import maps, parallel

    monkeypatch.setattr(parallel, "TASK_EVALUATIONS", 4000)
    monkeypatch.setattr(maps, "SWEEP_BLOCK", 3 * 5 * 61)
    case = {**CASE, "sweep": STRUCTURE_SWEEP}
    serial = stability_map(case, chunk_size=5 * 61)
    _equal(serial, stability_map(case, chunk_size=5 * 61,
                                 scheduler=cluster.scheduler_address))
    _equal(serial, run_map(case, tmp_path / "c.nc", chunk_size=5 * 61,
                           scheduler=cluster.scheduler_address))


def test_map_on_cluster_in_several_tasks(cluster, tmp_path, monkeypatch):
    from wakeflutter import parallel

    monkeypatch.setattr(parallel, "TASK_EVALUATIONS", 1000)
    serial = stability_map(CASE)
    _equal(serial, stability_map(CASE, chunk_size=300, scheduler=cluster.scheduler_address))
    _equal(serial, run_map(CASE, tmp_path / "m.nc", chunk_size=300,
                           scheduler=cluster.scheduler_address))


def test_structure_sweep_dataset_is_the_stacked_one():
    """The sweep of structures is packaged at once (structure_sweep_dataset), not one
    dataset per combination; it is identical — variables, dtypes, coordinates, attributes,
    quasi-steady flags (near-wake positions included) — to stacking one plain map per
    combination with stack_sweep."""
    from wakeflutter.case import load_case
    from wakeflutter.maps import _single_map, map_positions, stack_sweep, sweep_of

    base = drake_case("pack", f1=1.0, f2=1.1, nx=31, ny=27, x=(2, 24))
    # a high quasi-steady minimum, so that some onsets are flagged as below it
    base["map"] = {**base["map"], "quasi_steady_min_reduced_velocity": 400.0}
    case = load_case({**base,
                      "sweep": {"conductor.axis_angle": [0.0, 15.0],
                                "conductor.frequency_ratio": [1.0, 1.2, 1.3],
                                "conductor.damping_ratio": [0.0, 0.01]}})
    sw = sweep_of(case)
    xs, ys = map_positions(case)
    new = stability_map(case)
    old = stack_sweep([_single_map(sw.sub_case(c), xs, ys, 16384, False)
                       for c in range(len(sw.combos))], case.data["sweep"], sw.names)
    new.attrs.pop("history")
    old.attrs.pop("history")
    xr.testing.assert_identical(new, old)
    for v in old.variables:
        assert new[v].dtype == old[v].dtype, v
    assert int((old["quasi_steady_flags"] & 2).sum()) > 0     # near-wake flags exercised
    assert int((old["quasi_steady_flags"] & 1).sum()) > 0     # low reduced velocity too


def test_stream_on_client_keeps_a_bounded_window(cluster):
    """At most ``window`` tasks are in flight: each task records the in-flight count the
    client sees when it is submitted, and results come back complete and in their ids."""
    from dask.distributed import Client

    from wakeflutter.parallel import stream_on_client

    with Client(cluster.scheduler_address, set_as_default=False, timeout="60s") as client:
        submitted = []

        def tasks():
            for k in range(12):
                submitted.append(k)
                yield [2 * k, 2 * k + 1], _double, None, [(k,), (k + 100,)]

        seen = {}
        for i, res in stream_on_client(client, tasks(), window=3):
            # when a result arrives, no more than window tasks beyond it were submitted
            assert len(submitted) <= len(seen) // 2 + 1 + 3
            seen[i] = res
    assert seen == {**{2 * k: 2 * k for k in range(12)},
                    **{2 * k + 1: 2 * (k + 100) for k in range(12)}}


def _double(_model, k):
    return 2 * k


def test_sweep_resume_refuses_a_part_cut_differently(tmp_path, monkeypatch):
    """The part state numbers the chunks: a resume whose sweep would be cut into other
    blocks (another block size; or a part of the older one-combination-per-chunk plan,
    which lacks the item) is refused, not read with the chunk numbers meaning others."""
    from wakeflutter import maps
    from wakeflutter.errors import UsageError

    case = {**CASE, "sweep": STRUCTURE_SWEEP}
    out = tmp_path / "s.nc"
    monkeypatch.setattr(maps, "SWEEP_BLOCK", 3 * 5 * 61)
    run_map(case, out, chunk_size=5 * 61, stop_after=2)
    monkeypatch.setattr(maps, "SWEEP_BLOCK", 2 * 5 * 61)
    with pytest.raises(UsageError, match="sweep chunks"):
        run_map(case, out, chunk_size=5 * 61, resume=True)
