"""Chunks of one process on its cores (parallel.threaded): the same map bit for bit as
one chunk after another on one thread, in order, errors where they occur, memory bounded,
the caller's numpy error state kept."""

from __future__ import annotations

import threading
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from wakeflutter import maps, parallel
from wakeflutter.core import compiled, kernels, stability
from wakeflutter.runner import run_map

from .helpers import drake_case

ROOT = Path(__file__).resolve().parents[1]


def test_results_come_in_order_and_bounded():
    live, most = [0], [0]
    lock = threading.Lock()

    def slow(i):
        with lock:
            live[0] += 1
            most[0] = max(most[0], live[0])
        time.sleep(0.002 * (i % 3))          # finish out of order
        with lock:
            live[0] -= 1
        return i * i

    got = list(parallel.threaded(slow, ((i,) for i in range(40)), threads=2, window=3))
    assert got == [i * i for i in range(40)]
    assert most[0] <= 2


def test_an_error_is_raised_at_its_place_and_the_rest_is_cancelled():
    started = []

    def fn(i):
        started.append(i)
        if i == 5:
            raise ValueError("chunk 5")
        time.sleep(0.001)
        return i

    out = []
    with pytest.raises(ValueError, match="chunk 5"):
        for v in parallel.threaded(fn, ((i,) for i in range(1000)), threads=2):
            out.append(v)
    assert out == [0, 1, 2, 3, 4]
    assert len(started) < 20             # a window of 4 ahead, not the 1000


def test_the_callers_numpy_error_state_holds_in_the_threads():
    """The CLI computes inside np.errstate(all="ignore"): a thread started without the
    caller's context would warn (numpy >= 2 keeps the state in a context variable)."""
    def divide(x):
        return np.float64(x) / np.float64(0.0)

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="ignore"):
            got = list(parallel.threaded(divide, ((1.0,), (0.0,)), threads=2))
        assert got[0] == np.inf and np.isnan(got[1])
        with np.errstate(divide="raise"), pytest.raises(FloatingPointError):
            list(parallel.threaded(divide, ((1.0,),), threads=2))


@pytest.mark.skipif(not compiled.enabled(), reason="the compiled kernels need numba")
def test_serial_kernels_give_the_parallel_bits():
    rng = np.random.default_rng(7)
    n = 3000
    mass = np.diag([1.0, 1.3])
    c0 = np.broadcast_to(np.diag([0.02, 0.03]), (n, 2, 2)).copy()
    k0 = np.broadcast_to(np.diag([1.0, 1.6]), (n, 2, 2)).copy()
    cv = rng.normal(scale=0.05, size=(n, 2, 2))
    kv = rng.normal(scale=0.05, size=(n, 2, 2))
    system = stability.SystemMatrices(mass=mass, damping0=c0, damping_per_speed=cv,
                                      stiffness0=k0, stiffness_per_speed2=kv)
    for unrolled in (True, False):
        par = kernels.critical_speed(system, 40.0, 1.0, unrolled=unrolled)
        with compiled.serial_kernels():
            assert not compiled.parallel_kernels()
            ser = kernels.critical_speed(system, 40.0, 1.0, unrolled=unrolled)
        assert compiled.parallel_kernels()
        for a, b in zip(par, ser, strict=True):
            np.testing.assert_array_equal(a, b)
        assert np.isfinite(par[0]).sum() > n // 10       # a batch with onsets


@pytest.mark.parametrize("extra", [
    {}, {"sweep": {"conductor.damping_ratio": [0.002, 0.01]}},
    {"sweep": {"map.static_equilibrium": [True, False]}}, "span"],
    ids=["map", "structure-sweep", "static-sweep", "sagging-span"])
def test_a_threaded_map_is_the_one_thread_map_bit_for_bit(tmp_path, monkeypatch, extra):
    """Chunks on two threads (forced, whatever the machine) against one thread (plain
    calls), by the Python API and by the streamed run of the CLI; chunks of 69 positions
    (3 rows), so that many are in flight; the static sweep runs Newton in the threads."""
    if extra == "span":      # the coupled span's certified march (LAPACK, compiled steps)
        data = tomllib.loads((ROOT / "examples" / "subspan.toml").read_text())
        case = {k: v for k, v in data.items() if k not in ("turbulence", "response")}
        case["map"] = {**case["map"], "x": {"start": 4, "stop": 20, "num": 5},
                       "y": {"start": -2, "stop": 2, "num": 6}}
        chunk = 5
    else:
        case = {**drake_case("threads", nx=23, ny=19), **extra}
        chunk = 69
    maps_of = {}
    for n in (1, 2):
        monkeypatch.setattr(parallel, "local_threads", lambda n=n: n)
        maps_of[n] = (maps.stability_map(case, chunk_size=chunk, progress=False),
                      run_map(case, tmp_path / f"{n}.nc", chunk_size=chunk, progress=False))
    for a, b in ((maps_of[1][0], maps_of[2][0]), (maps_of[1][1], maps_of[2][1]),
                 (maps_of[1][0], maps_of[2][1])):
        assert set(a.data_vars) == set(b.data_vars)
        for name in a.data_vars:
            np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    assert np.isfinite(maps_of[1][0]["critical_speed"].values).any()
