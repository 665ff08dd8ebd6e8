"""A moving windward conductor (issue #16 item 2) and the delay engine with several
delays and four DOFs, against independent references: a brute-force zero search of the
characteristic function on a fine (V, ω) grid, a method-of-steps integration of the
delay equations with scipy, closed forms (Den Hartog galloping of each conductor alone in
a uniform stream, the block-triangular factorisation without spacers) and mirror symmetry.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from wakeflutter.case import load_case
from wakeflutter.core import delay, stability
from wakeflutter.core.sections import ParkinsonSmithSquare
from wakeflutter.core.stability import SystemMatrices
from wakeflutter.engine import evaluate, windward_position
from wakeflutter.errors import CaseError
from wakeflutter.model import build_model
from wakeflutter.point import analyze_point
from wakeflutter.response import check_response_case
from wakeflutter.simulate import simulate

from .helpers import drake_case
from .test_delay import winding_search


def _det(lam, v, sysm, parts, lags):
    """F(λ, V) of one position with several delays (no core code): Kv − Σ parts acts at
    once, part k with the delay lags[k] / V."""
    m = np.asarray(sysm.mass, float)
    n = m.shape[0]
    c0, k0 = np.asarray(sysm.damping0, float), np.asarray(sysm.stiffness0, float)
    cv = np.asarray(sysm.damping_per_speed, float).reshape(n, n)
    kv = np.asarray(sysm.stiffness_per_speed2, float).reshape(n, n)
    lam = np.asarray(lam, complex)[..., None, None]
    vv = np.asarray(v, float)[..., None, None]
    q = lam**2 * m + lam * (c0 + vv * cv) + k0 + vv**2 * (kv - sum(parts))
    for part, s in zip(parts, lags, strict=True):
        q = q + vv**2 * part * np.exp(-lam * s / vv)
    return np.linalg.det(q)


def random_delay_system(rng, n=4):
    """A damped random n-DOF structure (random principal axes) with random aerodynamic
    damping, an undelayed stiffness part and two delayed parts."""
    w = 2 * np.pi * np.sort(rng.uniform(0.8, 2.0, size=n))
    z = rng.uniform(0.01, 0.06, size=n)
    rot, _ = np.linalg.qr(rng.normal(size=(n, n)))
    k0 = rot @ np.diag(w**2) @ rot.T
    c0 = rot @ np.diag(2 * z * w) @ rot.T
    cv = 0.02 * rng.normal(size=(n, n)) + 0.03 * np.eye(n)
    parts = [0.06 * rng.normal(size=(n, n)) for _ in range(2)]
    kv = 0.06 * rng.normal(size=(n, n)) + sum(parts)
    sysm = SystemMatrices(np.eye(n), c0, cv[None], k0, kv[None])
    lags = [rng.uniform(0.05, 1.0), rng.uniform(0.05, 1.0)]
    return sysm, parts, lags


def brute_force(sysm, parts, lags, speed_max, n_v=400, n_w=600):
    """Lowest zero of F(iω, V) on (0, V_max] × (0, 3 ω_max] by cell winding numbers, each
    candidate refined by fsolve; divergence (ω = 0) by brentq on det(K0 + V² Kv)."""
    return winding_search(lambda lam, v: _det(lam, v, sysm, parts, lags), sysm, speed_max,
                          n_v, n_w, candidates=8)


@pytest.mark.parametrize("seed", range(8))
def test_four_dof_two_delays_match_brute_force(seed):
    rng = np.random.default_rng(100 + seed)
    sysm, parts, lags = random_delay_system(rng)
    speed_max = 30.0
    on = delay.critical_speed(sysm, delay.Delays(tuple(p[None] for p in parts),
                                                 tuple(np.array([s]) for s in lags)),
                              speed_max, 2 * np.pi)
    v_ref, kind_ref, f_ref = brute_force(sysm, parts, lags, speed_max)
    assert on.instability[0] == kind_ref
    if np.isnan(v_ref):
        assert np.isnan(on.critical_speed[0])
        return
    # fsolve/brentq refine to ~1e-12; 1e-7 leaves room for their conditioning at n = 4
    assert on.critical_speed[0] == pytest.approx(v_ref, rel=1e-7)
    assert on.frequency[0] == pytest.approx(f_ref, rel=1e-6, abs=1e-9)


def test_the_random_four_dof_comparison_is_not_vacuous():
    kinds = []
    for seed in range(8):
        rng = np.random.default_rng(100 + seed)
        sysm, parts, lags = random_delay_system(rng)
        kinds.append(brute_force(sysm, parts, lags, 30.0)[1])
    assert kinds.count(stability.FLUTTER) >= 4


# --- the case: a Drake twin bundle in the Gaussian wake -------------------------------

def _case(windward=None, **conductor):
    case = drake_case(nx=5, ny=7, x=(5, 17), y=(-2.5, 2.5))
    case["conductor"].update(conductor)
    if windward is not None:
        case["windward"] = windward
    return case


def _grid(case):
    m = case["map"]
    x, y = np.meshgrid(np.linspace(m["x"]["start"], m["x"]["stop"], m["x"]["num"]),
                       np.linspace(m["y"]["start"], m["y"]["stop"], m["y"]["num"]))
    return x.ravel(), y.ravel()


@pytest.mark.parametrize("convection", [0.5, 1.0, 2.0])
def test_without_spacers_the_moving_wake_does_not_change_the_onset(convection):
    """The windward conductor's forces do not depend on the leeward one: without springs
    between them the 4-DOF matrix is block upper triangular, det = det(leeward) ×
    det(windward), and the onset is the fixed-wake one (the windward alone is stable in
    the free stream). 1e-8: the two engines' resolutions (bisection, Newton)."""
    x, y = _grid(_case())
    fixed = evaluate(build_model(_case()), x, y)
    moving = evaluate(build_model(_case({"wake_convection": convection})), x, y)
    assert (np.isfinite(fixed.critical_speed)).sum() >= 5
    np.testing.assert_array_equal(moving.instability, fixed.instability)
    np.testing.assert_allclose(moving.critical_speed, fixed.critical_speed, rtol=1e-8)


def test_an_infinitely_heavy_windward_conductor_is_the_fixed_wake():
    """With spacer springs k between the conductors and a windward mass of 1e12 kg/m the
    windward conductor does not move: the leeward one is today's fixed-wake section with
    k added to its stiffness (given as stiffness_matrix to the n <= 3 exact engine). The
    windward displacement is O(k / (m_W ω²)) ~ 1e-12 of the leeward's; 1e-7 is the
    engines' resolution."""
    k = 40.0
    heavy = _case({"mass": 1e12, "coupling_stiffness": [k, k], "wake_convection": 0.7})
    x, y = _grid(heavy)
    moving = evaluate(build_model(heavy), x, y)
    s = build_model(_case()).structure
    fixed_case = _case(mass_matrix=s.mass_matrix.tolist(),
                       damping_matrix=s.damping_matrix.tolist(),
                       stiffness_matrix=(s.stiffness_matrix + k * np.eye(2)).tolist(),
                       frequencies=[s.reference_frequency])
    for key in ("mass", "damping_ratios", "axis_angle"):    # the matrices hold them
        fixed_case["conductor"].pop(key)
    fixed = evaluate(build_model(fixed_case), x, y)
    assert np.isfinite(fixed.critical_speed).sum() >= 5
    np.testing.assert_array_equal(moving.instability, fixed.instability)
    np.testing.assert_allclose(moving.critical_speed, fixed.critical_speed, rtol=1e-7)


def test_spacers_make_the_convection_matter():
    """With springs between the conductors the moving wake changes the onsets, and
    differently for different convection speeds (the comparison above is not vacuous)."""
    x, y = _grid(_case())
    fixed = evaluate(build_model(_case()), x, y).critical_speed
    onsets = [evaluate(build_model(_case({"coupling_stiffness": [40.0, 40.0],
                                          "wake_convection": c})), x, y).critical_speed
              for c in (0.5, 2.0)]
    both = np.isfinite(onsets[0]) & np.isfinite(onsets[1]) & np.isfinite(fixed)
    assert both.sum() >= 5
    assert np.nanmax(np.abs(onsets[0][both] / fixed[both] - 1)) > 0.01
    assert np.nanmax(np.abs(onsets[0][both] / onsets[1][both] - 1)) > 1e-3


def test_no_wake_coupling_gives_two_independent_conductors():
    """A uniform stream (no gradients, so no wake coupling) and a square section that
    gallops: each conductor alone gallops across the wind when its total damping
    2 m ζ ω + ½ρ d V (CD − dCL/dα) (Den Hartog, α = θ − atan(Wy/Wx)) vanishes, i.e. at
    V = 4 m ζ ω / (ρ d (dCL/dα − CD)); the pair's onset is the lower one."""
    sq = ParkinsonSmithSquare()
    coef = sq.evaluate(np.array([0.0]))
    slope = float(coef["dcl"][0] - coef["cd"][0])
    assert slope > 0                                   # the square gallops
    rho, b, d = 1.225, 0.0281, 0.0281
    case = _case({"mass": 2.5, "frequencies": [1.2, 0.9], "damping_ratios": [0.004, 0.003],
                  "axis_angle": 0.0}, section="square", axis_angle=0.0)
    case["field"] = {"model": "uniform"}
    model = build_model(case)
    lee = 4 * 1.628 * 0.005 * 2 * np.pi * 1.05 / (rho * b * slope)
    wind = 4 * 2.5 * 0.003 * 2 * np.pi * 0.9 / (rho * d * slope)
    ev = evaluate(model, np.array([8.0]), np.array([0.5]))
    assert ev.critical_speed[0] == pytest.approx(min(lee, wind), rel=1e-8)
    # and each one: the heavier windward one alone (a stiff, damped leeward) and vice versa
    case["windward"]["damping_ratios"] = [0.5, 0.5]
    ev = evaluate(build_model(case), np.array([8.0]), np.array([0.5]))
    assert ev.critical_speed[0] == pytest.approx(lee, rel=1e-8)


def test_mirror_symmetry():
    """y → −y with both axis angles → −angle: the same onsets (flow lag and spacers on,
    so both delays act)."""
    def case(sign):
        return _case({"axis_angle": sign * 25.0, "coupling_stiffness": [30.0, 60.0],
                      "wake_convection": 0.8}, axis_angle=sign * 10.0)
    c1, c2 = case(1), case(-1)
    c1["aerodynamics"] = c2["aerodynamics"] = {"time_lag": 0.5}
    x, y = _grid(c1)
    a = evaluate(build_model(c1), x, y)
    b = evaluate(build_model(c2), x, -y)
    assert np.isfinite(a.critical_speed).sum() >= 5
    np.testing.assert_array_equal(a.instability, b.instability)
    np.testing.assert_allclose(a.critical_speed, b.critical_speed, rtol=1e-9)
    np.testing.assert_allclose(a.onset_frequency, b.onset_frequency, rtol=1e-9)


# --- the delay equations integrated by scipy (method of steps) ------------------------

def _method_of_steps_growth(sysm, parts, lags, v, lam, periods=25):
    """Growth rate [s-1] of M q̈ + C q̇ + K0 q + V²(K_now q + Σ K_k q(t − τ_k)) = 0 by
    scipy's DOP853 on intervals shorter than the smallest delay, the history from the
    dense outputs of the earlier intervals. The initial history is Re(x e^(λt)), x the
    null vector of the characteristic matrix at ``lam`` (built here): if λ is the
    rightmost root the solution grows at Re λ throughout; if it were not a root, or not
    the rightmost, the measured rate would drift to the true one."""
    m = np.asarray(sysm.mass, float)
    n = m.shape[0]
    c = np.asarray(sysm.damping0) + v * np.asarray(sysm.damping_per_speed).reshape(n, n)
    kv = np.asarray(sysm.stiffness_per_speed2).reshape(n, n)
    k_now = np.asarray(sysm.stiffness0) + v * v * (kv - sum(parts))
    taus = [s / v for s in lags]
    minv = np.linalg.inv(m)
    mat = lam**2 * m + lam * c + k_now + sum(v * v * p * np.exp(-lam * tau)
                                              for p, tau in zip(parts, taus, strict=True))
    vec = np.linalg.svd(mat)[2][-1].conj()
    vec = 1e-3 * vec / np.abs(vec).max()
    q0 = vec.real
    segments = []

    def past(t):
        if t <= 0:
            return (vec * np.exp(lam * t)).real
        for t0, t1, sol in reversed(segments):
            if t >= t0 - 1e-15:
                return sol(min(t, t1))[:n]
        return q0

    def rhs(t, z):
        q, dq = z[:n], z[n:]
        f = k_now @ q + sum(v * v * p @ past(t - tau) for p, tau in zip(parts, taus,
                                                                          strict=True))
        return np.concatenate([dq, -minv @ (c @ dq + f)])

    w1 = math.sqrt(np.linalg.eigvalsh(np.asarray(sysm.stiffness0)).min())
    t_end = periods * 2 * np.pi / w1
    step = 0.999 * min(taus)
    z = np.concatenate([q0, (lam * vec).real])
    t = 0.0
    ts, amps = [], []
    while t < t_end:
        t1 = min(t + step, t_end)
        sol = solve_ivp(rhs, (t, t1), z, method="DOP853", dense_output=True, rtol=1e-10,
                        atol=1e-16)
        segments.append((t, t1, sol.sol))
        tt = np.linspace(t, t1, 8)
        ts.extend(tt)
        amps.extend(np.linalg.norm(sol.sol(tt)[:n], axis=0))
        z, t = sol.y[:, -1], t1
    ts, amps = np.array(ts), np.array(amps)
    late = ts > t_end / 3
    # envelope: the maxima of the amplitude over each period of the slowest mode
    period = 2 * np.pi / w1
    bins = np.floor(ts[late] / period).astype(int)
    env_t, env = [], []
    for k in np.unique(bins)[:-1]:
        sel = np.flatnonzero(bins == k)
        j = sel[np.argmax(amps[late][sel])]
        env_t.append(ts[late][j])
        env.append(amps[late][j])
    return np.polyfit(env_t, np.log(env), 1)[0]


def test_the_delay_equations_grow_at_the_rate_of_the_root():
    """A leeward position with spacers and flow lag (both delays): the scipy integration
    grows at 1.1 V_cr and decays at 0.9 V_cr at the rate of the rightmost root (2 %)."""
    case = _case({"coupling_stiffness": [40.0, 40.0], "wake_convection": 0.7})
    case["aerodynamics"] = {"time_lag": 1.0}
    model = build_model(case)
    x, y = np.array([8.0]), np.array([-1.0])
    vc = evaluate(model, x, y).critical_speed[0]
    assert np.isfinite(vc)
    system, delays, *_ = windward_position(model, x, y)
    one = system.select(0)
    parts = [np.asarray(p)[0] for p in delays.parts]
    lags = [float(s[0]) for s in delays.lags]
    for factor in (0.9, 1.1):
        v = factor * vc
        roots = delay.principal_roots(one, delays.select(0), [v])[0]
        top = roots[np.nanargmax(roots.real)]
        g = _method_of_steps_growth(one, parts, lags, v, top)
        assert np.sign(g) == np.sign(factor - 1)
        assert g == pytest.approx(top.real, rel=0.02)


def test_refused_where_not_implemented():
    for extra, key in (({"span": {"length": 60.0, "tension": 28000.0}}, "[span]"),
                       ({"map": {"speed_max": 60.0, "static_equilibrium": True}},
                        "static_equilibrium")):
        case = {**_case({"wake_convection": 1.0}), **extra}
        with pytest.raises(CaseError, match=r"\[windward\].*" + re.escape(key)):
            build_model(case)
    wakes = _case({"wake_convection": 1.0})
    wakes["field"] = {"wakes": [{"model": "gaussian-wake", "offset": [0.0, 0.0]}]}
    with pytest.raises(CaseError, match=r"\[windward\].*field\.wakes"):
        build_model(wakes)
    buffeting = {**_case({"wake_convection": 1.0}),
                 "turbulence": {"intensity_u": 0.1, "intensity_v": 0.05, "length_scale": 40.0}}
    with pytest.raises(CaseError, match=r"\[windward\]"):
        check_response_case(load_case(buffeting))



def test_simulate_grows_at_the_rate_of_the_root():
    """simulate's nonlinear delay integration (history buffer) with a moving windward
    conductor, 5 % above the map's onset: its measured growth equals the rightmost root's
    to 2 %, and it is not the fixed-wake simulation (the windward conductor moves)."""
    case = _case({"coupling_stiffness": [40.0, 40.0], "wake_convection": 0.7})
    vc = evaluate(build_model(case), np.array([8.0]), np.array([-1.0])).critical_speed[0]
    ds = simulate(case, 8.0, -1.0, 1.05 * vc, 60.0)
    assert ds.attrs["linear_growth_rate"] > 0
    assert ds.attrs["measured_growth_rate"] == pytest.approx(ds.attrs["linear_growth_rate"],
                                                             rel=0.02)
    assert ds.attrs["convection_delay"] == pytest.approx(8.0 * 0.0281 / (0.7 * 1.05 * vc))
    assert np.abs(ds["v_windward"].values).max() > 0.05 * np.abs(ds["v"].values).max()


def test_point_reports_the_four_dof_roots_and_mode():
    case = _case({"coupling_stiffness": [40.0, 40.0]})
    res = analyze_point(case, 8.0, -1.0)
    ev = evaluate(build_model(case), np.array([8.0]), np.array([-1.0]))
    assert res.critical_speed == ev.critical_speed[0]
    assert len(res.eigenvalues) == 8
    assert set(res.mode_shape) == {"x", "y", "x_windward", "y_windward"}
    # at the onset the rightmost root sits on the imaginary axis at the onset frequency
    top = max(res.eigenvalues, key=lambda lam: lam.real)
    assert abs(top.real) < 1e-6 * abs(top)
    assert abs(top.imag) / (2 * np.pi) == pytest.approx(res.frequency, rel=1e-6)


def test_a_leeward_conductor_with_torsion_five_dofs():
    """With torsion (n = 5: the leeward u, v, θ and the windward u_w, v_w) and no springs
    the onsets are the fixed-wake 3-DOF ones (18.6), through the n > 3 path of the engine
    (its divergence polynomial and low-speed verdict)."""
    torsion = {"inertia": 0.001, "torsion_frequency": 3.0, "torsion_damping_ratio": 0.01,
               "rotation_radius": 0.01}
    x, y = np.array([6.0, 8.0, 10.0]), np.array([-1.0, 0.5, 1.0])
    fixed = evaluate(build_model(_case(None, **torsion)), x, y)
    moving = evaluate(build_model(_case({"wake_convection": 0.6}, **torsion)), x, y)
    assert np.isfinite(fixed.critical_speed).sum() >= 2
    np.testing.assert_array_equal(moving.instability, fixed.instability)
    np.testing.assert_allclose(moving.critical_speed, fixed.critical_speed, rtol=1e-8)


def test_a_validated_case_validated_again_has_no_windward_conductor():
    """A case stores an absent [windward] as {}; validating its tables again (as the
    products and scripts do) must not turn that into a twin windward conductor (it did:
    the defaults were filled in)."""
    def again(case):
        data = dict(load_case(case).data)
        for table in ("span", "turbulence", "response"):   # as scripts/validation.py does
            data.pop(table)
        return load_case(data)

    assert build_model(again(_case())).windward is None
    assert build_model(again(_case({"wake_convection": 1.0}))).windward is not None


def test_a_swept_windward_case_equals_one_map_per_combination():
    """A [sweep] of the conductor's damping with a [windward] twin: the twin's damping
    follows [conductor] in each combination's own model, so the sweep must not take the
    path that swaps only the leeward structure under one linearisation. Reference: a
    plain map of each combination, its damping written into [conductor] by hand."""
    from wakeflutter.maps import stability_map, sweep_of

    base = _case({"coupling_stiffness": [40.0, 40.0]})
    zetas = [0.002, 0.03]
    swept = {**base, "sweep": {"conductor.damping_ratio": zetas}}
    assert sweep_of(load_case(swept)).base is None
    ds = stability_map(swept)
    for k, zeta in enumerate(zetas):
        one = {**base, "conductor": {**base["conductor"], "damping_ratios": [zeta, zeta]}}
        ref = stability_map(one)
        np.testing.assert_array_equal(ds["critical_speed"].isel(damping_ratio=k).values,
                                      ref["critical_speed"].values)
    assert not np.array_equal(ds["critical_speed"].isel(damping_ratio=0).values,
                              ds["critical_speed"].isel(damping_ratio=1).values)
