"""Coupled spans: the certified march (docs/theory.md §14, issue #17 item 2).

References are independent of the code under test: systems whose instability window is
known in closed form (a damping matrix whose determinant changes sign on an interval
whose ends are the roots of a quadratic), a divergence speed in closed form, and a dense
eigenvalue scan refined by brentq written here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import ortho_group

from wakeflutter import build_model
from wakeflutter.case import load_case
from wakeflutter.core import certified, stability
from wakeflutter.engine.span import span_system, uncoupled_modes

ROOT = Path(__file__).resolve().parents[1]


def _mixed(blocks_c0, blocks_cv, k0_diag, kv_diag, seed):
    """M = I, C(V) = T (C0 + V Cv) Tᵀ, K(V) = T (K0 + V² Kv) Tᵀ with T a random orthogonal
    6 × 6: every DOF is coupled to every other, the spectrum is that of the blocks."""
    t = ortho_group.rvs(6, random_state=seed)
    n = 6

    def mix(a):
        return t @ a @ t.T

    return stability.SystemMatrices(
        mass=np.eye(n), damping0=mix(blocks_c0), damping_per_speed=mix(blocks_cv)[None],
        stiffness0=mix(np.diag(k0_diag)), stiffness_per_speed2=mix(np.diag(kv_diag))[None])


def _window_system(centre, half_width, seed=1):
    """A 6-DOF system stable on [0, 60] except on (centre − w, centre + w), exactly.

    DOFs 0 and 1 share the stiffness ω² and have the damping block C(V) = [[a, b(V)],
    [c(V), a]], b = β (V − u1), c = −β (V − u2). With K = ω² I the block's roots solve
    λ² + γ λ + ω² = 0 for each eigenvalue γ of C(V), stable iff Re γ > 0; with tr C = 2a
    > 0 that fails iff det C(V) = a² + β² (V − u1)(V − u2) < 0, i.e. for
    |V − centre| < √((Δ/2)² − a²/β²) = w, u1,2 = centre ∓ Δ/2. The four other DOFs are
    damped oscillators whose damping grows with V.
    """
    # depth of the window: det C ≥ −β² w², so β sets how far the root gets past the axis
    # (here Re λ ≈ 6e-6 s-1 at the centre); a sets the damping of the block elsewhere
    beta, a = 100.0, 1.0
    delta_half = math.sqrt((a / beta)**2 + half_width**2)
    u1, u2 = centre - delta_half, centre + delta_half
    c0 = np.zeros((6, 6))
    cv = np.zeros((6, 6))
    c0[:2, :2] = [[a, -beta * u1], [beta * u2, a]]
    cv[:2, :2] = [[0.0, beta], [-beta, 0.0]]
    w = 2 * np.pi * np.array([1.0, 1.0, 1.3, 2.1, 2.9, 3.4])
    c0[2:, 2:] = np.diag(2 * 0.01 * w[2:])
    cv[2:, 2:] = np.diag([0.02, 0.03, 0.01, 0.02])
    return _mixed(c0, cv, w**2, np.zeros(6), seed), a, beta, u1, u2


def test_window_one_micron_per_second_wide_is_found():
    centre, w = 31.234567, 5e-7          # an unstable window 1e-6 m/s wide
    system, a, beta, u1, u2 = _window_system(centre, w)
    # the window's ends in closed form, and a check of the construction: det C changes sign
    lo_exact = 0.5 * (u1 + u2) - math.sqrt((0.5 * (u2 - u1))**2 - (a / beta)**2)
    assert abs(lo_exact - (centre - w)) < 1e-12
    assert not uncoupled_modes(system, 2)[0]        # the engine's coupled path
    onset = certified.critical_speed(system, 60.0)
    assert onset.instability[0] == stability.FLUTTER
    np.testing.assert_allclose(onset.critical_speed[0], lo_exact, rtol=1e-10)
    np.testing.assert_allclose(onset.frequency[0], 1.0, rtol=1e-6)   # ω of the block
    # the equal-speed scan steps over it (why the march is needed)
    assert stability.scan_critical_speed(system, 60.0).instability[0] == stability.STABLE


@pytest.mark.parametrize("centre", [0.5, 7.77, 59.9])
def test_narrow_windows_anywhere_are_found(centre):
    w = 5e-7
    system, *_ = _window_system(centre, w, seed=int(centre * 100))
    onset = certified.critical_speed(system, 60.0)
    assert onset.instability[0] == stability.FLUTTER
    np.testing.assert_allclose(onset.critical_speed[0], centre - w, rtol=1e-10)


def test_coupled_divergence_in_closed_form():
    # K(V) = T diag(ω_k² − κ_k V²) Tᵀ: the first real root crosses zero at ω_k / √κ_k
    w = 2 * np.pi * np.array([1.0, 1.2, 2.0, 2.3, 3.1, 3.3])
    kappa = np.array([0.01, 0.002, 0.05, 0.0, 0.001, 0.0])
    c0 = np.diag(2 * 0.005 * w)
    cv = np.diag(np.full(6, 0.01))
    system = _mixed(c0, cv, w**2, -kappa, seed=7)
    onset = certified.critical_speed(system, 100.0)
    expected = np.min(w[kappa > 0] / np.sqrt(kappa[kappa > 0]))
    assert onset.instability[0] == stability.DIVERGENCE
    np.testing.assert_allclose(onset.critical_speed[0], expected, rtol=1e-10)


def _brute_force(system, speed_max, steps=1500):
    """Dense eigenvalue scan of max Re λ, the first sign change refined by brentq."""
    minv = np.linalg.inv(system.mass)
    n = minv.shape[0]

    def growth(v, i):
        c = system.damping0 + v * system.damping_per_speed[i]
        k = system.stiffness0 + v * v * system.stiffness_per_speed2[i]
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:, :n] = -minv @ k
        a[n:, n:] = -minv @ c
        return np.linalg.eigvals(a).real.max()

    speeds = np.linspace(0.0, speed_max, steps + 1)[1:]
    c, k = system.at_speed(speeds[:, None])
    a = np.zeros(c.shape[:2] + (2 * n, 2 * n))
    a[..., :n, n:] = np.eye(n)
    a[..., n:, :n] = -(minv @ k)
    a[..., n:, n:] = -(minv @ c)
    g = np.linalg.eigvals(a).real.max(axis=-1)          # (speeds, positions)
    out = np.full(g.shape[1], np.nan)
    for i in range(g.shape[1]):
        up = np.flatnonzero(g[:, i] > 0)
        if up.size:
            j = up[0]
            lo = speeds[j - 1] if j else 1e-9 * speed_max
            out[i] = brentq(growth, lo, speeds[j], args=(i,), xtol=1e-14, rtol=1e-15)
    return out


@pytest.fixture(scope="module")
def sagging():
    model = build_model(load_case(ROOT / "examples" / "subspan.toml"))
    rng = np.random.default_rng(17)
    x, y = rng.uniform(3.0, 25.0, 24), rng.uniform(-3.0, 3.0, 24)
    system = span_system(model, x, y).system
    assert not uncoupled_modes(system, 2).any()
    return model, system


def test_sagging_subspan_agrees_with_a_dense_scan(sagging):
    model, system = sagging
    onset = certified.critical_speed(system, model.speed_max)
    ref = _brute_force(system, model.speed_max)
    has = np.isfinite(ref)
    assert 3 <= has.sum() <= has.size - 3          # both outcomes are exercised
    np.testing.assert_array_equal(np.isfinite(onset.critical_speed), has)
    np.testing.assert_allclose(onset.critical_speed[has], ref[has], rtol=1e-10)


def test_compiled_and_numpy_searches_agree(sagging, monkeypatch):
    pytest.importorskip("numba")
    model, system = sagging
    fast = certified.critical_speed(system, model.speed_max)
    monkeypatch.setenv("WAKEFLUTTER_KERNEL", "0")
    slow = certified.critical_speed(system, model.speed_max)
    np.testing.assert_array_equal(fast.instability, slow.instability)
    has = np.isfinite(slow.critical_speed)
    np.testing.assert_allclose(fast.critical_speed[has], slow.critical_speed[has], rtol=1e-12)


def test_certified_steps_are_stable_throughout(sagging):
    # the certificate's claim itself: at 400 speeds inside every certified step, every
    # eigenvalue has Re λ < 0 (a dense check independent of the bound)
    model, system = sagging
    minv = np.linalg.inv(system.mass)
    state = certified.state_polynomial(minv, system.damping0, system.damping_per_speed,
                                       system.stiffness0, system.stiffness_per_speed2)
    n = system.damping_per_speed.shape[0]
    for v0 in (0.0, 12.0, 25.0):
        speed = np.full(n, v0)
        h, _ = certified.step_search(state, speed, np.full(n, model.speed_max - v0),
                                     np.full(n, 5.0), certified.STALL * model.speed_max)
        ex = certified.expand(state, speed, np.full(n, model.speed_max - v0))
        h_np = certified.certified_step(ex, np.full(n, model.speed_max - v0))
        for step in (h, h_np):
            s = v0 + step[:, None] * np.linspace(0.0, 1.0, 400)[None, :]
            a = state.a0[:, None] + s[..., None, None] * (state.a1[:, None]
                                                          + s[..., None, None] * state.a2[:, None])
            worst = np.linalg.eigvals(a).real.max(axis=(1, 2))
            certified_rows = step > 0
            assert certified_rows.sum() >= n // 2
            assert (worst[certified_rows] < 0).all()


def test_march_out_of_steps_finishes_with_the_scan(sagging, monkeypatch):
    # a position that needs more than MAX_STEPS steps is finished by the equal-speed scan
    # from where the march stopped: with 2 steps allowed, the scan's answer throughout
    model, system = sagging
    monkeypatch.setattr(certified, "MAX_STEPS", 2)
    capped = certified.critical_speed(system, model.speed_max)
    scan = stability.scan_critical_speed(system, model.speed_max)
    np.testing.assert_array_equal(capped.instability, scan.instability)
    has = np.isfinite(scan.critical_speed)
    np.testing.assert_allclose(capped.critical_speed[has], scan.critical_speed[has],
                               rtol=1e-10)
