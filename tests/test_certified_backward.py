"""The certified march's two-sided steps and its compiled decomposition (docs/theory.md §14).

References are independent of the bounds under test: a dense eigenvalue evaluation of the
state matrix over the certified interval (numpy.linalg.eigvals at 300 speeds), and
numpy.linalg.eig for the decomposition.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wakeflutter.core import certified, certified_kernel, eigen_kernel, stability

from .test_span_certified import _window_system


def _random_state(seed: int, n: int = 3):
    """A(V) of a random n-DOF system: SPD M, K0; C0 positive definite; Cv, Kv of either
    sign (aerodynamic damping and stiffness that may destabilise within [0, 20] m/s)."""
    rng = np.random.default_rng(seed)
    q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    mass = q @ np.diag(rng.uniform(0.5, 2.0, n)) @ q.T
    k0 = q @ np.diag((2 * np.pi * rng.uniform(0.5, 3.0, n))**2) @ q.T
    c0 = 0.05 * np.eye(n) + 0.02 * (lambda b: b @ b.T)(rng.standard_normal((n, n)))
    cv = 0.01 * rng.standard_normal((n, n))
    kv = 0.05 * rng.standard_normal((n, n))
    return certified.state_polynomial(np.linalg.inv(mass), c0, cv[None], k0, kv[None])


def _dense_max_growth(state, lo, hi, points=300):
    s = np.linspace(lo, hi, points)[:, None, None]
    a = state.a0[0] + s * (state.a1[0] + s * state.a2[0])
    return np.linalg.eigvals(a).real.max()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10**6), v0=st.floats(0.5, 20.0))
def test_backward_certificate_holds_against_dense_eigenvalues(seed, v0):
    # [V0 − t, V0] certified by the expansion at V0 with E1 → −E1: no eigenvalue with
    # Re λ ≥ 0 at 300 speeds of it, for the numpy bound and for the compiled one
    state = _random_state(seed)
    speed = np.array([v0])
    ex = certified.expand(state, speed, speed)
    t_np = certified.certified_step(certified.backward(ex), speed)[0]
    if t_np > 0:
        assert _dense_max_growth(state, v0 - t_np, v0) < 0
    if certified_kernel.compiled() is None:
        return
    # just inside the numpy bound's step (the two expansions differ in their rounding
    # terms, ~1e-14 of the bounds; the numpy step's bracket is 2⁻²⁰ wide)
    t_in = t_np * (1 - 1e-6)
    for t in {t_in, 0.5 * v0, v0}:
        if t <= 0:
            continue
        # the march's own call (compiled decomposition and real-arithmetic expansion)
        h = certified.step_search(state, speed, np.array([0.0]), np.array([1.0]), 1e-12,
                                  back=np.array([t]))[0][0]
        if h >= 0:                          # certified back to V0 − t
            assert _dense_max_growth(state, v0 - t, v0) < 0
        if t == t_in:                       # singletons or pairs: at least the numpy bound
            assert h >= 0


def test_backward_certificate_is_not_vacuous():
    # on a fixed stable system the backward step is long, and stops before the crossing
    # behind V0 (the window of _window_system at 31.2 m/s, seen from 40 m/s)
    system, *_ = _window_system(31.234567, 0.5)
    minv = np.linalg.inv(system.mass)
    state = certified.state_polynomial(minv, system.damping0, system.damping_per_speed,
                                       system.stiffness0, system.stiffness_per_speed2)
    speed = np.array([40.0])
    ex = certified.expand(state, speed, speed)
    t = certified.certified_step(certified.backward(ex), speed)[0]
    assert 0.1 < t < 40.0 - 31.734567
    assert _dense_max_growth(state, 40.0 - t, 40.0) < 0


@pytest.mark.parametrize("centre", [7.77, 31.234567, 59.9])
def test_windows_found_however_far_ahead_the_decompositions_go(centre, monkeypatch):
    # the no-miss property does not rest on where the march decomposes: with every
    # decomposition as far ahead as allowed (past the windows), the backward certificate
    # refuses the interval and the march still finds the 1e-6 m/s window
    monkeypatch.setattr(certified, "AHEAD", 50.0)
    monkeypatch.setattr(certified, "PREDICT", 1e300)
    w = 5e-7
    system, *_ = _window_system(centre, w, seed=int(centre * 100))
    onset = certified.critical_speed(system, 60.0)
    assert onset.instability[0] == stability.FLUTTER
    np.testing.assert_allclose(onset.critical_speed[0], centre - w, rtol=1e-10)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10**6), m=st.sampled_from([2, 5, 12]))
def test_compiled_decomposition_against_numpy_eig(seed, m):
    if eigen_kernel.compiled() is None:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(seed)
    a0, a1, a2 = rng.standard_normal((3, 4, m, m))
    speed = rng.uniform(0.0, 3.0, 4)
    a, dv, lam, x, y, v_real, w_real, kind = eigen_kernel.decompose(a0, a1, a2, speed)
    v = speed[:, None, None]
    np.testing.assert_allclose(a, a0 + v * (a1 + v * a2), rtol=0, atol=1e-13 * np.abs(a).max())
    np.testing.assert_allclose(dv, a1 + 2 * v * a2, rtol=0, atol=1e-13 * np.abs(dv).max())
    ref = np.linalg.eigvals(a)
    scale = np.abs(ref).max()
    for k in range(4):
        # the same multiset of eigenvalues (each matched to its nearest)
        d = np.abs(lam[k][:, None] - ref[k][None, :])
        assert d.min(axis=1).max() < 1e-10 * scale
        assert d.min(axis=0).max() < 1e-10 * scale
    np.testing.assert_allclose(a @ x, x * lam[:, None, :], atol=1e-11 * scale)
    np.testing.assert_allclose(y @ x, np.broadcast_to(np.eye(m), x.shape), atol=1e-9)
    # the real basis: W V ≈ I, X = V T, each pair exactly conjugate
    np.testing.assert_allclose(w_real @ v_real, np.broadcast_to(np.eye(m), x.shape), atol=1e-9)
    for p, k in zip(*np.nonzero(kind == 1), strict=True):
        assert kind[p, k + 1] == 2 and lam[p, k + 1] == np.conj(lam[p, k])
        np.testing.assert_array_equal(x[p, :, k], v_real[p, :, k] + 1j * v_real[p, :, k + 1])
    real_columns = np.swapaxes(x, 1, 2)[kind == 0]
    np.testing.assert_array_equal(real_columns.imag, np.zeros(real_columns.shape))


def test_compiled_decomposition_of_a_non_finite_matrix_is_the_identity_basis():
    if eigen_kernel.compiled() is None:
        pytest.skip("numba not installed")
    a0 = np.tile(np.diag([-1.0, -2.0, -3.0]), (2, 1, 1))
    a0[1, 0, 1] = np.nan
    a, dv, lam, x, y, *_ = eigen_kernel.decompose(a0, np.zeros((3, 3)), np.zeros((3, 3)),
                                              np.zeros(2))
    np.testing.assert_array_equal(x[1], np.eye(3))
    np.testing.assert_array_equal(y[1], np.eye(3))
    np.testing.assert_array_equal(lam[1], [-1.0, -2.0, -3.0])
    np.testing.assert_allclose(np.sort(lam[0].real), [-3.0, -2.0, -1.0])
