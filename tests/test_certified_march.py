"""The certified march compiled whole (core/certified_march.py) against the numpy loop of
the same march, against a dense eigenvalue scan refined by brentq (written in
tests/test_span_certified.py, independent of the march), and bit for bit across batches,
blocks and threads (docs/theory.md §14, issue #17 item 2).

Tolerances: the compiled march follows the numpy loop's rules step for step (the same
compiled certificate), so they take the same steps; only the probes' and the onsets'
eigenvalues differ, by the rounding of forming A(V) two ways and of two LAPACK builds,
which moves an onset by ~1e-14 relative: 1e-12 is asserted. Against the dense scan
(brentq to 1e-14) the issue's 1e-10.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wakeflutter import build_model, parallel
from wakeflutter.case import load_case
from wakeflutter.core import certified, certified_march, compiled, stability
from wakeflutter.engine.span import span_system, uncoupled_modes

from .test_span_certified import _brute_force, _window_system

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(certified_march.compiled() is None,
                                reason="the compiled march needs numba")


def _random_systems(seed: int, n_pos: int, n: int) -> stability.SystemMatrices:
    """A batch of random n-DOF systems: SPD M and K0, C0 positive definite, Cv and Kv of
    either sign (aerodynamic terms that may destabilise within [0, 30] m/s)."""
    rng = np.random.default_rng(seed)
    q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    mass = q @ np.diag(rng.uniform(0.5, 2.0, n)) @ q.T
    k0 = q @ np.diag((2 * np.pi * rng.uniform(0.5, 3.0, n))**2) @ q.T
    b = rng.standard_normal((n_pos, n, n))
    c0 = 0.05 * np.eye(n) + 0.02 * b @ np.swapaxes(b, 1, 2)
    cv = 0.01 * rng.standard_normal((n_pos, n, n))
    kv = 0.05 * rng.standard_normal((n_pos, n, n))
    return stability.SystemMatrices(mass=mass, damping0=c0, damping_per_speed=cv,
                                    stiffness0=np.broadcast_to(k0, (n_pos, n, n)).copy(),
                                    stiffness_per_speed2=kv)


def _same_onsets(got, ref, rtol):
    np.testing.assert_array_equal(np.isfinite(got), np.isfinite(ref))
    has = np.isfinite(ref)
    np.testing.assert_allclose(got[has], ref[has], rtol=rtol)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.sampled_from([2, 3, 4, 6]))
def test_compiled_march_is_the_numpy_loop_on_random_batches(seed, n):
    system = _random_systems(seed, 12, n)
    active = np.ones(12, dtype=bool)
    active[seed % 12] = False                       # an inactive row stays untouched
    onset, left, steps = certified.compiled_march(system, 30.0, active)
    ref_onset, ref_left, ref_steps = certified.march(system, 30.0, active)
    np.testing.assert_array_equal(steps, ref_steps)
    np.testing.assert_array_equal(left, ref_left)
    _same_onsets(onset, ref_onset, 1e-12)
    assert steps[~active].max() == 0 and np.isnan(onset[~active]).all()


@pytest.fixture(scope="module")
def subspan():
    return build_model(load_case(ROOT / "examples" / "subspan.toml"))


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10**6))
def test_compiled_march_agrees_with_a_dense_scan_on_random_sagging_positions(subspan, seed):
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(3.0, 25.0, 6), rng.uniform(-3.0, 3.0, 6)
    system = span_system(subspan, x, y).system
    assert not uncoupled_modes(system, 2).any()
    onset = certified.critical_speed(system, subspan.speed_max).critical_speed
    _same_onsets(onset, _brute_force(system, subspan.speed_max), 1e-10)
    ref = certified.march(system, subspan.speed_max, np.ones(6, dtype=bool))[0]
    _same_onsets(onset, ref, 1e-12)


@pytest.mark.parametrize("centre", [0.5, 31.234567, 59.9])
def test_compiled_march_finds_a_window_one_micron_per_second_wide(centre):
    w = 5e-7
    system, *_ = _window_system(centre, w, seed=int(centre * 100))
    onset, left, _ = certified.compiled_march(system, 60.0, np.ones(1, dtype=bool))
    assert np.isnan(left[0])
    np.testing.assert_allclose(onset[0], centre - w, rtol=1e-10)
    assert stability.scan_critical_speed(system, 60.0).instability[0] == stability.STABLE


def test_compiled_march_reads_the_constants_at_each_call(monkeypatch):
    # MAX_STEPS = 2: every position is left to the fallback after two decompositions
    system = _random_systems(5, 8, 3)
    active = np.ones(8, dtype=bool)
    monkeypatch.setattr(certified, "MAX_STEPS", 2)
    onset, left, steps = certified.compiled_march(system, 30.0, active)
    ref = certified.march(system, 30.0, active)
    assert steps.max() == 2
    np.testing.assert_array_equal(left, ref[1])
    assert np.isfinite(left).any()


def test_compiled_march_bits_do_not_depend_on_batch_blocks_or_threads(subspan):
    rng = np.random.default_rng(3)
    n = 40
    x, y = rng.uniform(3.0, 25.0, n), rng.uniform(-3.0, 3.0, n)
    system = span_system(subspan, x, y).system
    active = np.ones(n, dtype=bool)
    whole = certified.compiled_march(system, subspan.speed_max, active)   # prange blocks
    assert np.isfinite(whole[0]).sum() >= 5
    with compiled.serial_kernels():
        serial = certified.compiled_march(system, subspan.speed_max, active)
    # reversed order, in batches of 7 on two threads (each thread's kernels serial)
    order = np.arange(n)[::-1]
    batches = [order[i:i + 7] for i in range(0, n, 7)]
    parts = list(parallel.threaded(
        lambda rows: certified.compiled_march(system.subset(rows), subspan.speed_max,
                                              active[rows]),
        ((rows,) for rows in batches), threads=2))
    for k in range(3):
        np.testing.assert_array_equal(whole[k], serial[k])
        pieces = np.empty(n, dtype=whole[k].dtype)
        for rows, part in zip(batches, parts, strict=True):
            pieces[rows] = part[k]
        np.testing.assert_array_equal(whole[k], pieces)


def test_without_the_compiled_march_the_numpy_loop_runs(monkeypatch):
    monkeypatch.setenv("WAKEFLUTTER_KERNEL", "0")
    assert certified.compiled_march(_random_systems(1, 2, 2), 30.0,
                                    np.ones(2, dtype=bool)) is None


def test_the_early_probe_saves_the_stall_decomposition_and_keeps_the_onsets(subspan,
                                                                             monkeypatch):
    # the probe before the stall's decomposition (docs/theory.md §14): the same onsets
    # (the same bracket of 1e-9 speed_max), fewer decompositions; both marches agree
    rng = np.random.default_rng(11)
    x, y = rng.uniform(3.0, 25.0, 30), rng.uniform(-3.0, 3.0, 30)
    system = span_system(subspan, x, y).system
    active = np.ones(30, dtype=bool)
    with_probe = certified.compiled_march(system, subspan.speed_max, active)
    monkeypatch.setattr(certified, "EARLY_PROBE", False)
    without = certified.compiled_march(system, subspan.speed_max, active)
    reference = certified.march(system, subspan.speed_max, active)
    np.testing.assert_array_equal(without[2], reference[2])
    unstable = np.isfinite(without[0])
    assert unstable.sum() >= 5
    _same_onsets(with_probe[0], without[0], 1e-12)
    assert (with_probe[2] <= without[2]).all()
    assert with_probe[2][unstable].sum() < without[2][unstable].sum()
    _same_onsets(with_probe[0], _brute_force(system, subspan.speed_max), 1e-10)


def test_the_compiled_march_releases_the_gil(subspan):
    # while one thread marches, this thread's Python loop keeps running (it would stop for
    # the whole call if the march held the GIL): the property that lets chunks on two
    # threads run at once. Rates, not counts, so the machine's load cancels out.
    # (A march holding the GIL leaves this loop only the switch intervals around the call,
    # ~20 ms against the call's 0.3-1 s for 600 positions: < 0.1 of its rate alone; one
    # releasing it shares the cores with it: ~0.5.)
    rng = np.random.default_rng(8)
    x, y = rng.uniform(3.0, 25.0, 600), rng.uniform(-3.0, 3.0, 600)
    system = span_system(subspan, x, y).system
    active = np.ones(600, dtype=bool)
    with compiled.serial_kernels():       # compiled or loaded before the timing
        certified.compiled_march(system.subset(np.arange(2)), subspan.speed_max, active[:2])

    def spin(until):
        count, t0 = 0, time.perf_counter()
        while not until():
            count += 1
        return count / (time.perf_counter() - t0)

    t_end = time.perf_counter() + 0.2
    alone = spin(lambda: time.perf_counter() > t_end)
    done = threading.Event()

    def march():
        with compiled.serial_kernels():
            certified.compiled_march(system, subspan.speed_max, active)
        done.set()

    worker = threading.Thread(target=march)
    worker.start()
    during = spin(done.is_set)
    worker.join()
    assert during > 0.25 * alone, (during, alone)
