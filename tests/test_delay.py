"""The delay engine (issue #16 item 1): quasi-unsteady flow lag, against independent references.

References: a brute-force search of the characteristic function's zeros on the imaginary
axis (winding number of F(iω, V) around every cell of a fine (ω, V) grid, then 2-D Newton
by scipy), the closed-form crossing condition of m ẍ + c ẋ + k x + a x(t − τ) = 0, a
time-domain integration of the linear delay equations (RK4 with a Hermite history, written
here), and the quasi-steady exact engine as μ → 0+.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

import wakeflutter as wf
from wakeflutter.core import delay, stability
from wakeflutter.core.stability import SystemMatrices
from wakeflutter.engine import linear_system
from wakeflutter.errors import CaseError
from wakeflutter.model import build_model

from .helpers import CASE_TOML

SMALL_CASE = tomllib.loads(CASE_TOML)


def _det2(lam, v, sysm, s):
    """F(λ, V) of a one-position system, any broadcast shape of λ and V (no core code)."""
    m = np.asarray(sysm.mass, float)
    c0, k0 = np.asarray(sysm.damping0, float), np.asarray(sysm.stiffness0, float)
    cv = np.asarray(sysm.damping_per_speed, float).reshape(m.shape)
    kv = np.asarray(sysm.stiffness_per_speed2, float).reshape(m.shape)
    lam = np.asarray(lam, complex)[..., None, None]
    vv = np.asarray(v, float)[..., None, None]
    q = lam**2 * m + lam * (c0 + vv * cv) + k0 + vv**2 * kv * np.exp(-lam * s / vv)
    return np.linalg.det(q)


def random_system(rng, n=2, zeta=(0.02, 0.1), ratio=(0.8, 1.3)):
    """A damped random structure with random aerodynamic damping and stiffness per speed."""
    w = 2 * np.pi * np.array([1.0, rng.uniform(*ratio), rng.uniform(1.5, 2.5)])[:n]
    z = rng.uniform(*zeta, size=n)
    g = rng.uniform(0, np.pi)
    rot = np.eye(n)
    if n >= 2:
        rot[:2, :2] = [[math.cos(g), -math.sin(g)], [math.sin(g), math.cos(g)]]
    m = np.eye(n)
    k0 = rot @ np.diag(w**2) @ rot.T
    c0 = rot @ np.diag(2 * z * w) @ rot.T
    cv = 0.02 * rng.normal(size=(n, n)) + 0.03 * np.eye(n)
    kv = 0.1 * rng.normal(size=(n, n))
    return SystemMatrices(m, c0, cv[None], k0, kv[None])


def brute_force_crossing(sysm, s, speed_max, n_v=500, n_w=500, w_max=None):
    """Lowest V of a zero of F(iω, V) on (0, speed_max] × (0, w_max] (F of one delay s)."""
    return winding_search(lambda lam, v: _det2(lam, v, sysm, s), sysm, speed_max, n_v, n_w,
                          w_max)


def winding_search(det, sysm, speed_max, n_v, n_w, w_max=None, candidates=6):
    """Lowest V of a zero of ``det(iω, V)`` on (0, speed_max] × (0, w_max], by cell winding
    numbers.

    Every cell of the grid whose corner values of F wind around 0 holds a zero; the lowest
    ``candidates`` such cells are refined by 2-D Newton (scipy fsolve) on (Re F, Im F).
    Divergence (ω = 0) is the first sign change of det(K0 + V² Kv), by brentq. Returns
    (V, kind, frequency).
    """
    k0 = np.asarray(sysm.stiffness0, float)
    w_max = w_max or 3 * math.sqrt(np.linalg.eigvalsh(k0).max())
    vs = np.linspace(speed_max / n_v, speed_max, n_v)
    ws = np.linspace(1e-6, w_max, n_w)
    f = det(1j * ws[None, :], vs[:, None])
    ang = np.angle(f)

    def wrap(a):
        return (a + np.pi) % (2 * np.pi) - np.pi

    wind = (wrap(ang[:-1, 1:] - ang[:-1, :-1]) + wrap(ang[1:, 1:] - ang[:-1, 1:])
            + wrap(ang[1:, :-1] - ang[1:, 1:]) + wrap(ang[:-1, :-1] - ang[1:, :-1]))
    cells = np.argwhere(np.abs(wind) > np.pi)
    best = (np.nan, stability.STABLE, np.nan)
    found = []
    for i, j in cells[np.argsort(cells[:, 0])][:candidates]:
        def eqs(p):
            val = det(1j * p[1], p[0])
            return [val.real, val.imag]
        sol = fsolve(eqs, [0.5 * (vs[i] + vs[i + 1]), 0.5 * (ws[j] + ws[j + 1])], xtol=1e-13)
        corner = np.abs(f[i:i + 2, j:j + 2]).max()
        if sol[0] > 0 and abs(det(1j * sol[1], sol[0])) <= 1e-9 * corner:
            found.append(sol)
    if found:
        v, w = min(found, key=lambda p: p[0])
        best = (v, stability.FLUTTER, abs(w) / (2 * np.pi))
    kv = np.asarray(sysm.stiffness_per_speed2, float).reshape(k0.shape)
    d = np.linalg.det(k0[None] + (vs**2)[:, None, None] * kv[None])
    ch = np.flatnonzero(np.sign(d[1:]) != np.sign(d[:-1]))
    if ch.size:
        i = ch[0]
        vd = brentq(lambda v: np.linalg.det(k0 + v * v * kv), vs[i], vs[i + 1], xtol=1e-14)
        if not vd >= best[0]:
            best = (vd, stability.DIVERGENCE, 0.0)
    return best


@pytest.mark.parametrize("seed", range(12))
def test_engine_matches_brute_force_zero_search(seed):
    rng = np.random.default_rng(seed)
    sysm = random_system(rng, zeta=(0.01, 0.08))
    speed_max = 30.0
    s = rng.uniform(0.05, 1.0)          # delay phase ωτ = ω s / V of order 0.05 … 2
    qs = stability.critical_speed(sysm, speed_max, 2 * np.pi)
    if qs.critical_speed[0] == 0:
        pytest.skip("unstable from V0 = 0+")
    on = delay.critical_speed(sysm, np.array([s]), speed_max, 2 * np.pi)
    v_ref, kind_ref, f_ref = brute_force_crossing(sysm, s, speed_max)
    assert on.instability[0] == kind_ref
    if np.isnan(v_ref):
        assert np.isnan(on.critical_speed[0])
        return
    # the brute force is refined by fsolve/brentq to ~1e-12; 1e-8 leaves room for its
    # conditioning and for the engine's 48 bisections
    assert on.critical_speed[0] == pytest.approx(v_ref, rel=1e-8)
    assert on.frequency[0] == pytest.approx(f_ref, rel=1e-7, abs=1e-9)


def test_brute_force_finds_flutter_in_these_systems():
    """The comparison above must not be vacuous: most random systems flutter."""
    kinds = []
    for seed in range(12):
        rng = np.random.default_rng(seed)
        sysm = random_system(rng, zeta=(0.01, 0.08))
        s = rng.uniform(0.05, 1.0)
        kinds.append(brute_force_crossing(sysm, s, 30.0)[1])
    assert kinds.count(stability.FLUTTER) >= 6


def test_equal_frequencies_and_three_dofs_match_brute_force():
    """f2/f1 = 1 (two roots close together) and a 3-DOF system."""
    for seed, n, ratio in ((101, 2, (1.0, 1.0)), (102, 2, (1.0, 1.0)), (103, 3, (0.9, 1.1)),
                           (104, 3, (1.0, 1.0))):
        rng = np.random.default_rng(seed)
        sysm = random_system(rng, n=n, zeta=(0.01, 0.05), ratio=ratio)
        s = rng.uniform(0.2, 1.0)
        if stability.critical_speed(sysm, 30.0, 2 * np.pi).critical_speed[0] == 0:
            continue
        on = delay.critical_speed(sysm, np.array([s]), 30.0, 2 * np.pi)
        v_ref, kind_ref, _ = brute_force_crossing(sysm, s, 30.0, w_max=6 * 2 * np.pi)
        assert on.instability[0] == kind_ref, seed
        if np.isfinite(v_ref):
            assert on.critical_speed[0] == pytest.approx(v_ref, rel=1e-8), seed


def closed_form_one_dof(m, c0, cv, k, kv, s, speed_max):
    """Lowest crossing of m ẍ + (c0 + V cv) ẋ + k x + V² kv x(t − s/V) = 0.

    At λ = iω: k − mω² + a cos ωτ = 0 and cω − a sin ωτ = 0 (a = V² kv, c = c0 + V cv), so
    a² = (k − mω²)² + c²ω² (a quadratic in ω²) and ωτ ≡ atan2(cω/a, (mω² − k)/a) mod 2π.
    """
    def branches(v):
        a, c = v * v * kv, c0 + v * cv
        b = c * c - 2 * k * m
        disc = b * b - 4 * m * m * (k * k - a * a)
        out = []
        if disc < 0:
            return out
        for sgn in (1, -1):
            w2 = (-b + sgn * math.sqrt(disc)) / (2 * m * m)
            if w2 > 0:
                w = math.sqrt(w2)
                psi = math.atan2(c * w / a, (m * w2 - k) / a) % (2 * math.pi)
                out.append((w, psi))
        return out

    def mismatch(v, branch):
        b = branches(v)
        if len(b) <= branch:
            return np.nan
        w, psi = b[branch]
        x = w * s / v - psi
        return (x + math.pi) % (2 * math.pi) - math.pi   # 0 when ωτ ≡ ψ (mod 2π)

    vs = np.linspace(speed_max * 1e-3, speed_max, 20001)
    best = (np.nan, np.nan)
    for br in (0, 1):
        g = np.array([mismatch(v, br) for v in vs])
        ok = np.isfinite(g[1:]) & np.isfinite(g[:-1]) & (np.sign(g[1:]) != np.sign(g[:-1])) \
            & (np.abs(g[1:] - g[:-1]) < math.pi)     # a real zero, not the ±π wrap
        for i in np.flatnonzero(ok)[:1]:
            v = brentq(mismatch, vs[i], vs[i + 1], args=(br,), xtol=1e-14)
            if not v >= best[0]:
                best = (v, branches(v)[br][0])
    return best


@pytest.mark.parametrize("kv,s,cv", [(0.5, 0.05, 0.01), (2.0, 0.02, 0.0), (0.3, 0.4, 0.02)])
def test_one_dof_closed_form(kv, s, cv):
    m, k = 1.0, (2 * np.pi) ** 2
    c0 = 2 * 0.01 * 2 * np.pi
    sysm = SystemMatrices(np.array([[m]]), np.array([[c0]]), np.array([[[cv]]]),
                          np.array([[k]]), np.array([[[kv]]]))
    v_ref, w_ref = closed_form_one_dof(m, c0, cv, k, kv, s, 50.0)
    assert np.isfinite(v_ref)
    on = delay.critical_speed(sysm, np.array([s]), 50.0, 2 * np.pi)
    assert on.instability[0] == stability.FLUTTER
    assert on.critical_speed[0] == pytest.approx(v_ref, rel=1e-9)
    assert 2 * np.pi * on.frequency[0] == pytest.approx(w_ref, rel=1e-9)
    # without the lag the same oscillator is stable: the instability is the lag's
    assert np.isnan(stability.critical_speed(sysm, 50.0, 2 * np.pi).critical_speed[0])


def test_lag_to_zero_is_the_quasi_steady_engine():
    """μ → 0+: the crossing search converges on the exact polynomial engine's onset."""
    model = build_model("examples/gaussian.toml")
    rng = np.random.default_rng(3)
    x, y = rng.uniform(4, 24, 300), rng.uniform(-3.5, 3.5, 300)
    lin = linear_system(model, x, y)
    ok = lin.reason == 0
    s = delay.lag_length(1e-9, model.conductor_diameter, lin.flow["phi_x"], lin.flow["phi_y"])
    on = delay.critical_speed(lin.system, s, model.speed_max, model.omega_ref, valid=ok)
    qs = stability.critical_speed(lin.system, model.speed_max, model.omega_ref, valid=ok)
    assert np.array_equal(on.instability, qs.instability)
    assert np.isfinite(qs.critical_speed).sum() > 20
    np.testing.assert_allclose(on.critical_speed, qs.critical_speed, rtol=1e-8)
    np.testing.assert_allclose(on.frequency, qs.frequency, rtol=1e-6)


def _dde_growth(sysm, s, v, periods=60, steps_per_period=200):
    """Growth rate [s-1] of the linear delay equations, integrated by RK4 with the delayed
    displacement from a cubic Hermite interpolation of the stored steps."""
    m = np.asarray(sysm.mass, float)
    n = m.shape[0]
    c = np.asarray(sysm.damping0, float) + v * np.asarray(sysm.damping_per_speed)[0]
    k0 = np.asarray(sysm.stiffness0, float)
    ka = v * v * np.asarray(sysm.stiffness_per_speed2)[0]
    minv = np.linalg.inv(m)
    tau = s / v
    w1 = math.sqrt(np.linalg.eigvalsh(k0).min())
    period = 2 * np.pi / w1
    h = period / steps_per_period
    lag_steps = tau / h
    total = int(periods * steps_per_period)
    q = np.zeros((total + 1, n))
    dq = np.zeros((total + 1, n))
    q[0] = 1e-3 * np.ones(n) / math.sqrt(n)

    def delayed(t_index):
        """q at step position t_index − lag (fractional), constant history before 0."""
        p = t_index - lag_steps
        if p <= 0:
            return q[0]
        i = min(int(math.floor(p)), total - 1)
        f = p - i
        h00, h10 = 2 * f**3 - 3 * f**2 + 1, f**3 - 2 * f**2 + f
        h01, h11 = -2 * f**3 + 3 * f**2, f**3 - f**2
        return h00 * q[i] + h10 * h * dq[i] + h01 * q[i + 1] + h11 * h * dq[i + 1]

    def acc(qq, vv, qd):
        return -minv @ (c @ vv + k0 @ qq + ka @ qd)

    for i in range(total):
        if lag_steps < 1:
            raise AssertionError("step larger than the delay")
        qa, va = q[i], dq[i]
        d0, dh, d1 = delayed(i), delayed(i + 0.5), delayed(i + 1)
        k1q, k1v = va, acc(qa, va, d0)
        k2q, k2v = va + 0.5 * h * k1v, acc(qa + 0.5 * h * k1q, va + 0.5 * h * k1v, dh)
        k3q, k3v = va + 0.5 * h * k2v, acc(qa + 0.5 * h * k2q, va + 0.5 * h * k2v, dh)
        k4q, k4v = va + h * k3v, acc(qa + h * k3q, va + h * k3v, d1)
        q[i + 1] = qa + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        dq[i + 1] = va + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    amp = np.linalg.norm(q, axis=1)
    env_t, env = [], []
    for p in range(periods // 3, periods):
        seg = amp[p * steps_per_period:(p + 1) * steps_per_period]
        j = int(np.argmax(seg))
        env_t.append((p * steps_per_period + j) * h)
        env.append(seg[j])
    return np.polyfit(env_t, np.log(env), 1)[0]


def test_time_domain_growth_changes_sign_at_the_onset_and_equals_the_root():
    """The linear delay equations grow above the engine's onset and decay below it, at the
    rate of the rightmost characteristic root (2 %)."""
    m, k = 1.0, (2 * np.pi) ** 2
    c0 = 2 * 0.01 * 2 * np.pi
    sysm = SystemMatrices(np.array([[m]]), np.array([[c0]]), np.array([[[0.01]]]),
                          np.array([[k]]), np.array([[[0.5]]]))
    s = 0.5
    on = delay.critical_speed(sysm, np.array([s]), 50.0, 2 * np.pi)
    vc = on.critical_speed[0]
    assert np.isfinite(vc)
    for factor in (0.9, 1.1):
        v = factor * vc
        g = _dde_growth(sysm, s, v)
        lam, conv = delay.roots_near(sysm, np.array([s]), np.array([v]),
                                     np.array([1j * 2 * np.pi * on.frequency[0]]))
        assert conv[0]
        assert np.sign(g) == np.sign(factor - 1)
        assert g == pytest.approx(lam[0].real, rel=0.02)


def test_time_lag_zero_is_bit_identical(tmp_path):
    base = wf.load_case("examples/gaussian.toml")
    xs, ys = np.linspace(4, 24, 9), np.linspace(-3.5, 3.5, 11)
    a = wf.stability_map(base, x=xs, y=ys)
    b = wf.stability_map(base.with_updates({"aerodynamics.time_lag": 0.0}), x=xs, y=ys)
    a = a.transpose("x", "y")
    b = b.transpose("x", "y")
    for v in ("critical_speed", "instability", "onset_frequency", "no_data_reason"):
        np.testing.assert_array_equal(a[v].values, b[v].values)
    model = build_model(base)
    lin = linear_system(model, np.repeat(xs, ys.size), np.tile(ys, xs.size))
    qs = stability.critical_speed(lin.system, model.speed_max, model.omega_ref,
                                  valid=lin.reason == 0)
    np.testing.assert_array_equal(a.critical_speed.values.ravel(),
                                  np.where(lin.reason == 0, qs.critical_speed, np.nan))


def test_lag_changes_the_map():
    base = wf.load_case("examples/gaussian.toml")
    xs, ys = np.linspace(6, 20, 5), np.linspace(-2.5, 2.5, 7)
    a = wf.stability_map(base, x=xs, y=ys)
    b = wf.stability_map(base.with_updates({"aerodynamics.time_lag": 2.0}), x=xs, y=ys)
    assert not np.allclose(a.critical_speed.values, b.critical_speed.values, equal_nan=True)


def test_refusals():
    base = wf.load_case("examples/gaussian.toml")
    with pytest.raises(CaseError, match="time_lag"):
        build_model(base.with_updates({"aerodynamics.time_lag": 1.0,
                                       "map.static_equilibrium": True}))
    with pytest.raises(CaseError, match="time_lag"):
        build_model(wf.load_case("examples/subspan.toml").with_updates(
            {"aerodynamics.time_lag": 1.0}))
    with pytest.raises(CaseError, match=r"\[aerodynamics\] time_lag"):
        wf.load_case({**SMALL_CASE, "aerodynamics": {"time_lag": -1.0}})
    with pytest.raises(CaseError, match="unknown key"):
        wf.load_case({**SMALL_CASE, "aerodynamics": {"timelag": 1.0}})


def test_simulate_with_lag_grows_at_the_characteristic_root():
    """The nonlinear delay equations (history buffer) grow, just above the map's onset, at
    the rate of the rightmost root of the delay system linearised about the equilibrium."""
    from wakeflutter.simulate import simulate

    case = wf.load_case("examples/gaussian.toml").with_updates({"aerodynamics.time_lag": 2.0})
    p = wf.analyze_point(case, 15.0, -1.5)
    assert p.instability == "flutter"
    ds = simulate(case, 15.0, -1.5, 1.05 * p.critical_speed, 60.0)
    lin, meas = ds.attrs["linear_growth_rate"], ds.attrs["measured_growth_rate"]
    assert lin > 0          # unstable above the onset
    assert ds.attrs["delay"] == pytest.approx(
        2.0 * 0.0281 / (1.05 * p.critical_speed * np.hypot(
            *[build_model(case).field.evaluate(np.array([ds.attrs["equilibrium_x"]]),
                                               np.array([ds.attrs["equilibrium_y"]]))[k][0]
              for k in ("phi_x", "phi_y")])), rel=1e-12)
    assert meas == pytest.approx(lin, rel=0.02)


def test_point_with_lag_has_a_root_on_the_imaginary_axis_at_onset():
    case = wf.load_case("examples/gaussian.toml").with_updates({"aerodynamics.time_lag": 2.0})
    p = wf.analyze_point(case, 15.0, -1.5)
    lam = np.array(p.eigenvalues)
    top = np.argmax(lam.real)
    assert abs(lam[top].real) < 1e-9 * abs(lam[top])
    assert abs(lam[top].imag) == pytest.approx(2 * np.pi * p.frequency, rel=1e-9)
    with pytest.raises(CaseError, match="time_lag"):
        wf.buffeting_response(case.with_updates({"turbulence.intensity_u": 0.1,
                                                 "turbulence.intensity_v": 0.05,
                                                 "turbulence.length_scale": 60.0}), 15.0, -1.5)


def test_chunk_independence_with_lag():
    """Every number at a position depends on that position only (design rule): whole,
    chunked and one-by-one evaluations are bit-identical."""
    from wakeflutter.engine import evaluate

    model = build_model(wf.load_case("examples/gaussian.toml").with_updates(
        {"aerodynamics.time_lag": 1.0}))
    rng = np.random.default_rng(1)
    x, y = rng.uniform(4, 24, 1500), rng.uniform(-3.5, 3.5, 1500)
    whole = evaluate(model, x, y)
    parts = [evaluate(model, x[i:i + 400], y[i:i + 400]) for i in range(0, 1500, 400)]
    for k in ("critical_speed", "instability", "onset_frequency"):
        np.testing.assert_array_equal(getattr(whole, k),
                                      np.concatenate([getattr(p, k) for p in parts]))
    assert np.isfinite(whole.critical_speed).sum() > 100
    single = [evaluate(model, x[i:i + 1], y[i:i + 1]).critical_speed[0]
              for i in range(0, 1500, 150)]
    np.testing.assert_array_equal(single, whole.critical_speed[::150])


def test_sweep_over_time_lag():
    base = wf.load_case("examples/gaussian.toml")
    xs, ys = np.linspace(8, 16, 3), np.linspace(-2, 0, 3)
    data = {**base.data, "sweep": {"aerodynamics.time_lag": [0.0, 2.0]}}
    data = {k: v for k, v in data.items() if v != {}}
    swept = wf.stability_map(wf.load_case(data), x=xs, y=ys)
    plain = wf.stability_map(base, x=xs, y=ys)
    lagged = wf.stability_map(base.with_updates({"aerodynamics.time_lag": 2.0}), x=xs, y=ys)
    dim = [d for d in swept.critical_speed.dims if d not in ("x", "y")][0]
    np.testing.assert_array_equal(
        swept.critical_speed.isel({dim: 0}).transpose("x", "y").values,
        plain.critical_speed.transpose("x", "y").values)
    np.testing.assert_array_equal(
        swept.critical_speed.isel({dim: 1}).transpose("x", "y").values,
        lagged.critical_speed.transpose("x", "y").values)
