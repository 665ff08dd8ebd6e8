"""Spans along their length (issue #7): modes, strip theory and the modal system.

References are independent of the code under test: closed-form string and beam results,
the section engine (exact Routh–Hurwitz, n ≤ 3) for each mode of a span in a field that
does not vary along it, and modal integrals worked out by hand (docs/theory.md §12).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from wakeflutter import analyze_point, build_model
from wakeflutter.core import span as core_span
from wakeflutter.core import stability
from wakeflutter.engine import linear_system
from wakeflutter.engine.span import (
    evaluate_spans,
    span_static_shape,
    span_system,
    uncoupled_modes,
)
from wakeflutter.maps import stability_map

SUBSPAN = {
    "conductor": {"diameter": 0.0281, "mass": 1.628, "damping_ratios": [0.005, 0.005],
                  "axis_angle": 10.0, "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake"},
    "map": {"speed_max": 100.0},
    "span": {"length": 60.0, "tension": 28000.0, "modes": 3, "points": 24,
             "frequency_ratio": 1.1},
}


def _case(**span):
    c = copy.deepcopy(SUBSPAN)
    c["span"].update(span)
    return c


# --- modes ---------------------------------------------------------------------------

def test_taut_string_frequencies_are_n_pi_over_l_sqrt_t_over_m():
    length, tension, mass = 60.0, 28000.0, 1.628
    modes = core_span.span_modes(length, mass, 6, tension=tension)
    n = np.arange(1, 7)
    expected = n * math.pi / length * math.sqrt(tension / mass) / (2 * math.pi)
    np.testing.assert_allclose(modes.frequencies, expected, rtol=1e-15)


def test_pinned_beam_with_tension_frequencies():
    # ω² = ((nπ/L)² T + (nπ/L)⁴ EI) / m, exact for sine modes on pinned ends
    modes = core_span.span_modes(12.0, 30.0, 4, tension=5e4, bending_stiffness=2e6)
    k = np.arange(1, 5) * math.pi / 12.0
    np.testing.assert_allclose(2 * math.pi * modes.frequencies,
                               np.sqrt((k**2 * 5e4 + k**4 * 2e6) / 30.0), rtol=1e-15)


@pytest.mark.parametrize("boundary, roots", [
    # β L of Euler–Bernoulli beams (Blevins, Formulas for natural frequency, table 8-1)
    ("clamped", [4.730040745, 7.853204624, 10.995607838, 14.137165491]),
    ("cantilever", [1.875104069, 4.694091133, 7.854757438, 10.995540734]),
])
def test_beam_modes_roots_and_boundary_conditions(boundary, roots):
    length = 8.0
    modes = core_span.span_modes(length, 20.0, 4, bending_stiffness=3e5, boundary=boundary)
    # the table's 10 significant digits: half a unit of the last is < 3e-10 relative
    np.testing.assert_allclose(modes.wavenumbers * length, roots, rtol=3e-10)
    np.testing.assert_allclose(2 * math.pi * modes.frequencies,
                               modes.wavenumbers**2 * math.sqrt(3e5 / 20.0), rtol=1e-14)
    h = 1e-6 * length
    ends = modes.shapes(np.array([0.0, h, length - h, length]))
    assert np.abs(ends[:, 0]).max() < 1e-12                 # φ(0) = 0
    assert np.abs(ends[:, 1] / h).max() < 1e-4              # φ'(0) = 0 (clamped at 0)
    if boundary == "clamped":
        assert np.abs(ends[:, 3]).max() < 1e-9              # φ(L) = 0
        assert np.abs((ends[:, 3] - ends[:, 2]) / h).max() < 1e-4
    # orthogonality by quadrature: ∫ φ_i φ_j dz = 0 for i ≠ j
    z, w = core_span.gauss_points(length, 200)
    gram = (modes.shapes(z) * w) @ modes.shapes(z).T
    off = gram - np.diag(np.diag(gram))
    assert np.abs(off).max() < 1e-10 * np.abs(np.diag(gram)).max()


def test_sine_modal_mass_and_quadrature_orthogonality():
    modes = core_span.span_modes(60.0, 1.628, 5, tension=28000.0)
    z, w = core_span.gauss_points(60.0, 24)
    gram = 1.628 * (modes.shapes(z) * w) @ modes.shapes(z).T
    # 24 Gauss points integrate sin(jπζ) sin(kπζ), j, k <= 5, to rounding
    np.testing.assert_allclose(gram, np.diag(modes.modal_mass(1.628)), atol=1e-12 * 48.84)


# --- a span in a field that does not vary along it = one section per mode ---------------

def test_uniform_span_is_a_section_for_each_mode():
    model = build_model(_case(modes=3))
    rng = np.random.default_rng(7)
    x = rng.uniform(3.0, 15.0, 300)
    y = rng.uniform(-2.0, 2.0, 300)
    system, reason, _, _ = span_system(model, x, y)
    assert (reason == 0).all()
    nmodes = 3
    # modal aerodynamic matrices couple no two spanwise modes (orthogonal shapes)
    for mat in (system.damping_per_speed, system.stiffness_per_speed2):
        mode_of = np.tile(np.arange(nmodes), 2)
        cross = mode_of[:, None] != mode_of[None, :]
        assert np.abs(mat[:, cross]).max() < 1e-13 * np.abs(mat).max()
    freqs = model.span.modes.frequencies
    section_vc = []
    for j in range(nmodes):
        sec = copy.deepcopy(SUBSPAN)
        del sec["span"]
        sec["conductor"]["frequencies"] = [freqs[j], 1.1 * freqs[j]]
        smodel = build_model(sec)
        ssys, _, lin, _ = linear_system(smodel, x, y)
        exact = stability.critical_speed(ssys, smodel.speed_max, smodel.omega_ref,
                                         valid=lin.valid)
        block = system.restrict([j, nmodes + j])
        from_span = stability.critical_speed(block, model.speed_max, smodel.omega_ref)
        np.testing.assert_array_equal(from_span.instability, exact.instability)
        both = np.isfinite(exact.critical_speed)
        assert both.sum() > 20
        # the modal block is (L/2) x the section's matrices up to quadrature rounding
        np.testing.assert_allclose(from_span.critical_speed[both], exact.critical_speed[both],
                                   rtol=1e-10)
        np.testing.assert_allclose(from_span.frequency[both], exact.frequency[both],
                                   rtol=1e-10)
        section_vc.append(np.where(np.isfinite(exact.critical_speed), exact.critical_speed,
                                   np.inf))
    # the whole span: the lowest mode's onset, and it names mode j. evaluate_spans
    # sees the uncoupled blocks and takes the exact engine per mode; the any-n scan of the
    # full 6-DOF system must agree with it (the scan's accuracy, 1e-11)
    res = evaluate_spans(model, x, y)
    mode = res.mode
    assert uncoupled_modes(system, 2).all()
    lowest = np.min(section_vc, axis=0)
    which = np.argmin(section_vc, axis=0) + 1
    has = np.isfinite(lowest)
    np.testing.assert_array_equal(np.isfinite(res.critical_speed), has)
    np.testing.assert_allclose(res.critical_speed[has], lowest[has], rtol=1e-12)
    np.testing.assert_array_equal(mode[has], which[has])
    scan = stability.scan_critical_speed(system, model.speed_max)
    np.testing.assert_array_equal(scan.instability, res.instability)
    np.testing.assert_allclose(scan.critical_speed[has], lowest[has], rtol=1e-10)
    np.testing.assert_array_equal(
        core_span.dominant_mode(scan.vector[has], model.span.modal_masses, 2), which[has])


def test_mode_two_is_reported_when_mode_one_is_held_stable():
    # with speed_max between V_cr of mode 1 and 2, nothing; with the frequencies of the
    # string, V_cr,n = n V_cr,1 exactly (reduced-velocity scaling)
    model = build_model(_case(modes=2))
    one = evaluate_spans(model, np.array([6.0]), np.array([-0.5]))
    v1 = one.critical_speed[0]
    section = copy.deepcopy(SUBSPAN)
    del section["span"]
    f = model.span.modes.frequencies
    section["conductor"]["frequencies"] = [f[1], 1.1 * f[1]]
    res = analyze_point(section, 6.0, -0.5)
    np.testing.assert_allclose(res.critical_speed, 2 * v1, rtol=1e-9)


# --- a position that varies along the span: the modal integral by hand --------------------

def _hand_integral(j, k):
    """I_jk = ∫₀¹ ζ(1−ζ) sin(jπζ) sin(kπζ) dζ in closed form.

    sin sin = ½[cos((j−k)πζ) − cos((j+k)πζ)], and ∫₀¹ ζ(1−ζ) cos(mπζ) dζ is 1/6 for
    m = 0 and −(1 + (−1)^m) / (mπ)² otherwise (two integrations by parts).
    """
    def c(m):
        return 1 / 6 if m == 0 else -(1 + (-1) ** m) / (m * math.pi) ** 2

    return 0.5 * (c(j - k) - c(j + k))


def test_quadratic_profile_gives_the_hand_modal_integral():
    # Flow A (φx = 1 − y/a), circular section, no lift: A_xy = −2 CD φx / (a D),
    # B_xx = −2 CD φx, B_yy = −CD φx, all others 0, so with y(ζ) = y0 + 4δ ζ(1−ζ),
    # φx(ζ) = (1 − y0/a) − (4δ/a) ζ(1−ζ) and every modal integral is L [·] of
    # ½(1 − y0/a) δ_jk − (4δ/a) I_jk.
    a_dist, y0, delta, cd = 10.0, 0.5, -0.8, 1.2
    length, d = 50.0, 0.03
    case = {
        "conductor": {"diameter": d, "mass": 2.0, "damping_ratios": [0.01, 0.01],
                      "drag_coefficient": cd},
        "field": {"model": "shear", "distance": a_dist},
        "map": {"speed_max": 50.0},
        "span": {"length": length, "tension": 2e4, "modes": 4, "points": 20,
                 "profile": {"z": [0.0, 0.5, 1.0], "dy": [0.0, delta, 0.0],
                             "interpolation": "cubic"}},
    }
    model = build_model(case)
    system, reason, _, _ = span_system(model, np.array([3.0]), np.array([y0]))
    q = 0.5 * model.density * d
    n = 4
    hand = np.array([[0.5 * (1 - y0 / a_dist) * (j == k) - 4 * delta / a_dist *
                      _hand_integral(j, k) for k in range(1, n + 1)] for j in range(1, n + 1)])
    a_mod = -system.stiffness_per_speed2[0] / q
    b_mod = -system.damping_per_speed[0] / q
    wake_d = model.wake_diameter
    scale = 2 * cd * length / (a_dist * wake_d)
    # 20 Gauss points integrate (quadratic) × sin × sin, harmonics <= 8, to rounding
    np.testing.assert_allclose(a_mod[:n, n:], -scale * hand, atol=1e-13 * scale)
    np.testing.assert_allclose(a_mod[:n, :n], 0.0, atol=1e-13 * scale)
    np.testing.assert_allclose(a_mod[n:, :], 0.0, atol=1e-13 * scale)
    np.testing.assert_allclose(b_mod[:n, :n], -2 * cd * length * hand, atol=1e-12)
    np.testing.assert_allclose(b_mod[n:, n:], -cd * length * hand, atol=1e-12)
    np.testing.assert_allclose(b_mod[:n, n:], 0.0, atol=1e-12)


def test_static_shape_in_uniform_drag_is_the_string_parabola_series():
    # uniform flow: constant drag F = ½ρ b V² CD on every strip, so the modal amplitudes
    # are exact, a_n = ∫ F sin(nπz/L) dz / K_n = F L (1 − (−1)^n) / (nπ K_n), and the
    # midspan deflection is the truncated sine series of F z (L − z) / (2T)
    case = _case(modes=7, points=32)
    case["field"] = {"model": "uniform"}
    case["conductor"]["axis_angle"] = 0.0
    model = build_model(case)
    speed = np.array([25.0])
    a, conv, _ = span_static_shape(model, np.array([5.0]), np.array([0.0]), speed,
                                   np.zeros((1, 14)))
    assert conv.all()
    force = 0.5 * model.density * 0.0281 * 25.0**2 * 1.0
    n = np.arange(1, 8)
    kn = 2 * math.pi * model.span.modes.frequencies
    kn = kn**2 * 0.5 * 1.628 * 60.0
    expected = force * 60.0 / (n * math.pi * kn) * (1 - (-1.0) ** n)
    # even modes get zero load: quadrature rounding, 1e-15 of the largest amplitude
    np.testing.assert_allclose(a[0, :7], expected, rtol=1e-12, atol=1e-15 * expected[0])
    np.testing.assert_allclose(a[0, 7:], 0.0, atol=1e-15)
    series = np.sum(expected * np.sin(n * math.pi / 2))
    parabola = force * 60.0**2 / (8 * 28000.0)
    # an alternating series of decreasing terms 4 F L² / (n³π³ T): the first omitted
    # term (n = 9) bounds the truncation error
    assert abs(series - parabola) < 4 * force * 60.0**2 / (28000.0 * 9**3 * math.pi**3)


# --- convergence (reported in docs/validation.md §8 by scripts/validation.py) ------------

def test_critical_speed_converges_with_modes_and_points():
    profile = {"z": [0.0, 0.5, 1.0], "dy": [0.0, -0.3, 0.0], "interpolation": "cubic"}
    x, y = np.array([6.0]), np.array([-0.5])

    def vc(modes, points):
        model = build_model(_case(modes=modes, points=points, profile=profile))
        return evaluate_spans(model, x, y).critical_speed[0]

    # a profile symmetric about midspan couples no antisymmetric (even) mode to mode 1
    np.testing.assert_allclose(vc(2, 40), vc(1, 40), rtol=1e-12)
    by_modes = np.array([vc(m, 40) for m in (1, 3, 5, 7, 9)])
    steps = np.abs(np.diff(by_modes))
    assert np.all(np.isfinite(by_modes))
    assert steps[0] > 1e-8 * by_modes[0]         # the coupling is real, not rounding
    assert steps[-1] < 0.2 * steps[0]            # the modal series converges
    assert steps[-1] < 1e-8 * by_modes[-1]
    by_points = np.array([vc(3, p) for p in (6, 8, 12, 24, 48)])
    # Gauss quadrature of smooth integrands: exponential convergence in the strips
    assert abs(by_points[-2] - by_points[-1]) < 1e-12 * by_points[-1]
    assert abs(by_points[0] - by_points[-1]) > abs(by_points[2] - by_points[-1])


# --- case files, maps and the CLI contract ------------------------------------------------

def test_point_json_adds_mode(tmp_path, capsys):
    import json

    from wakeflutter.cli.main import main

    from .helpers import CASE_TOML

    tilted = CASE_TOML.replace("drag_coefficient = 1.0\n",
                               "drag_coefficient = 1.0\naxis_angle = 10.0\n", 1)
    spanned = tmp_path / "span.toml"
    spanned.write_text(tilted.replace("frequencies = [1.0, 1.1]\n", "") +
                       "\n[span]\nlength = 60.0\ntension = 28000.0\nmodes = 2\npoints = 8\n"
                       "frequency_ratio = 1.1\n")
    assert main(["point", str(spanned), "--x", "6", "--y", "-0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["mode"] == 1 and out["instability"] == "flutter"
    assert len(out["span"]["natural_frequencies"]) == 2
    plain = tmp_path / "plain.toml"
    plain.write_text(tilted)
    assert main(["point", str(plain), "--x", "6", "--y", "-0.5", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mode"] == 1


def test_span_map_has_mode_and_matches_points():
    case = _case(modes=2, points=8)
    case["map"].update({"x": {"start": 4.0, "stop": 10.0, "num": 4},
                        "y": {"start": -1.5, "stop": 1.5, "num": 5}, "speed_max": 40.0})
    ds = stability_map(case)
    assert ds["mode"].dtype == np.int8
    unstable = np.isin(ds["instability"].values, (1, 2))
    assert unstable.any() and (~unstable).any()
    assert (ds["mode"].values[unstable] >= 1).all()
    assert (ds["mode"].values[~unstable] == 0).all()
    j, i = np.argwhere(unstable)[0]
    p = analyze_point(case, float(ds.x[i]), float(ds.y[j]))
    assert p.critical_speed == ds["critical_speed"].values[j, i]
    assert p.mode == ds["mode"].values[j, i]
    chunked = stability_map(case, chunk_size=3)
    for v in ("critical_speed", "mode", "instability"):
        np.testing.assert_array_equal(chunked[v].values, ds[v].values)


def test_span_static_equilibrium_map_runs_and_deflects_midspan():
    case = _case(modes=2, points=8)
    case["map"].update({"x": [5.0, 8.0], "y": [-0.6], "speed_max": 40.0,
                        "static_equilibrium": True})
    ds = stability_map(case)
    assert "deflected_x" in ds and "mode" in ds
    moved = ds["deflected_x"].values - ds["x"].values[None, :]
    ok = np.isfinite(moved)
    assert ok.any() and (moved[ok] > 0).all()       # drag blows the midspan downstream



# --- modes from a file (e.g. a finite-element model) ------------------------------------

def _write_modes(path, z, shapes, names=None):
    names = names or [f"mode_{j + 1}" for j in range(len(shapes))]
    header = "z [m]," + ",".join(names)
    np.savetxt(path, np.column_stack([z, *shapes]), delimiter=",", header=header,
               comments="")


@pytest.mark.parametrize("boundary", ["pinned", "clamped"])
def test_modes_file_reproduces_the_analytic_modes(tmp_path, boundary):
    if boundary == "pinned":
        analytic = _case(modes=3, points=24)
    else:
        analytic = _case(modes=3, points=24, tension=0.0, bending_stiffness=4e6,
                         boundary="clamped")
    ref = build_model(analytic)
    z = np.linspace(0.0, 60.0, 241)
    shapes = ref.span.modes.shapes(z)
    # columns out of frequency order, to check the sorting
    path = tmp_path / "modes.csv"
    _write_modes(path, z, shapes[[2, 0, 1]])
    case = _case(modes=3, points=24)
    case["span"].pop("tension")
    case["span"].update({"modes_file": str(path),
                         "mode_frequencies": list(ref.span.modes.frequencies[[2, 0, 1]])})
    model = build_model(case)
    np.testing.assert_array_equal(model.span.modes.frequencies, ref.span.modes.frequencies)
    x = np.linspace(4.0, 12.0, 25)
    y = np.full(25, -0.6)
    a = evaluate_spans(ref, x, y)
    b = evaluate_spans(model, x, y)
    np.testing.assert_array_equal(a.instability, b.instability)
    has = np.isfinite(a.critical_speed)
    assert has.sum() > 10
    # cubic-spline shapes at h = L/240: error ~ (βh)⁴/384 < 1e-8 for β L <= 11
    np.testing.assert_allclose(b.critical_speed[has], a.critical_speed[has], rtol=1e-7)
    assert (b.mode[has] == 1).all()


def test_modes_file_errors_name_the_problem(tmp_path):
    from wakeflutter.errors import CaseError, DataError

    z = np.linspace(0.0, 50.0, 11)
    path = tmp_path / "modes.csv"
    _write_modes(path, z, [np.sin(np.pi * z / 50.0)])
    case = _case(modes=1, points=8)
    case["span"].pop("tension")
    case["span"].update({"modes_file": str(path), "mode_frequencies": [1.0]})
    with pytest.raises(DataError, match="z runs from 0 to 50 m; expected 0 to the span "
                                        "length 60 m"):
        build_model(case)
    case["span"]["length"] = 50.0
    case["span"]["mode_frequencies"] = [1.0, 2.0]
    with pytest.raises(DataError, match="1 shape columns"):
        build_model(case)
    del case["span"]["mode_frequencies"]
    with pytest.raises(CaseError, match="needs mode_frequencies"):
        build_model(case)


def test_modes_file_normalisation_and_per_mode_damping(tmp_path):
    # FE shapes come in any normalisation with their generalised masses: shapes × 2 with
    # masses × 4 is the same structure (every modal matrix scales by 4), so the same onset
    ref = build_model(_case(modes=2, points=16))
    z = np.linspace(0.0, 60.0, 241)
    path = tmp_path / "modes.csv"
    _write_modes(path, z, 2.0 * ref.span.modes.shapes(z))
    case = _case(modes=2, points=16)
    case["span"].pop("tension")
    case["conductor"].pop("damping_ratios")     # no effect beside mode_damping_ratios
    case["span"].update({"modes_file": str(path),
                         "mode_frequencies": list(ref.span.modes.frequencies),
                         "modal_masses": [4 * 0.5 * 1.628 * 60.0] * 2,
                         "mode_damping_ratios": [0.005, 0.005]})
    x, y = np.linspace(4.0, 10.0, 13), np.full(13, -0.6)
    a = evaluate_spans(ref, x, y)
    b = evaluate_spans(build_model(case), x, y)
    has = np.isfinite(a.critical_speed)
    assert has.sum() > 5
    np.testing.assert_allclose(b.critical_speed[has], a.critical_speed[has], rtol=1e-7)
    # more damping in mode 1 alone raises its onset to that of a section so damped
    case["span"]["mode_damping_ratios"] = [0.02, 0.005]
    c = evaluate_spans(build_model(case), x, y)
    section = copy.deepcopy(SUBSPAN)
    del section["span"]
    f1 = ref.span.modes.frequencies[0]
    section["conductor"].update({"frequencies": [f1, 1.1 * f1], "damping_ratios": [0.02, 0.02]})
    sm = build_model(section)
    ssys, _, lin, _ = linear_system(sm, x, y)
    exact = stability.critical_speed(ssys, sm.speed_max, sm.omega_ref, valid=lin.valid)
    ok = np.isfinite(exact.critical_speed) & (exact.critical_speed < 2 * a.critical_speed)
    assert ok.sum() > 3
    np.testing.assert_allclose(c.critical_speed[ok], exact.critical_speed[ok], rtol=1e-7)


def test_a_span_across_the_wake_goes_unstable_in_higher_modes():
    # ends at y0 ∓ 3 D: the wake's unstable band meets only part of the span, and at some
    # spacer-end positions the growing mode is antisymmetric (mode 2). Independent checks:
    # the modal series has converged there (4 and 5 modes agree), every truncation with
    # mode 2 in it names mode 2, and with mode 1 alone most of those positions are not
    # unstable there at all (at one a separate mode-1 branch sets in 1 % earlier: the
    # coupling changes which branch goes first, so "most", not "all"). Measured: 3 modes
    # are up to 20 % off near 90 m/s here, where 4 and 5 agree to 0.2 %.
    profile = {"z": [0.0, 1.0], "dy": [-3.0, 3.0]}
    gx, gy = np.meshgrid(np.linspace(4.0, 20.0, 9), np.linspace(-3.0, 3.0, 13))
    x, y = gx.ravel(), gy.ravel()

    def run(modes):
        model = build_model(_case(modes=modes, points=24, profile=profile))
        return evaluate_spans(model, x, y)

    five = run(5)
    mode = five.mode
    second = mode == 2
    assert second.sum() >= 5
    four = run(4)
    np.testing.assert_allclose(four.critical_speed[second], five.critical_speed[second],
                               rtol=1e-2)
    for modes in (2, 3):
        named = run(modes).mode
        assert np.mean(named[second] == 2) >= 0.9
    one = run(1)
    vc1 = np.where(np.isfinite(one.critical_speed), one.critical_speed, np.inf)
    assert np.mean(vc1[second] > 1.05 * five.critical_speed[second]) >= 0.75


@pytest.mark.slow
def test_span_time_domain_growth_matches_the_modal_eigenvalues():
    # the nonlinear strip forces (Eqs. 3-6 at each strip, Gauss-weighted onto the modes),
    # integrated by RK4 from a 1e-3 D perturbation: below and above V_cr the small-
    # amplitude growth rate is the linear eigenvalue's (measured 4e-6 and 7e-5 relative;
    # 2 % asserted, as for the section in tests/test_validation.py)
    from wakeflutter.simulate import simulate

    case = _case(modes=2, points=8, profile={"z": [0.0, 1.0], "dy": [-1.0, 1.0]})
    res = analyze_point(case, 6.0, -0.5)
    assert res.instability == "flutter"
    for factor in (0.95, 1.05):
        ds = simulate(case, 6.0, -0.5, factor * res.critical_speed, 200.0)
        lin, meas = ds.attrs["linear_growth_rate"], ds.attrs["measured_growth_rate"]
        assert (lin < 0) == (factor < 1)
        assert meas == pytest.approx(lin, rel=0.02)


def test_root_locus_of_a_span_is_its_modal_system():
    from wakeflutter import root_locus

    case = _case(modes=2, points=8)
    res = analyze_point(case, 6.0, -0.5)
    locus = root_locus(case, 6.0, -0.5, speeds=[0.5 * res.critical_speed,
                                                res.critical_speed, 1.01 * res.critical_speed])
    assert locus.sizes["eigenvalue"] == 8                   # 2 modes x 2 planes, 2 states
    growth = locus["growth_rate"].max("eigenvalue").values
    assert growth[0] < 0 < growth[2]
    assert abs(growth[1]) < 1e-9 * np.abs(locus["frequency"].values).max()


# --- the sagged cable's in-plane modes (Irvine) --------------------------------------------

def _sag_ea(lam2, length=60.0, mass=1.628, tension=28000.0):
    """EA that gives the Irvine parameter λ² (it is linear in EA)."""
    return lam2 / core_span.irvine_parameter(length, mass, tension, 1.0)


def test_sagged_cable_crossover_and_taut_limit():
    # λ² = 4π²: the first symmetric in-plane mode has exactly the frequency of the first
    # antisymmetric one, ω̄ = 2π (Irvine & Caughey 1974, the "crossover")
    modes = core_span.sagged_cable_modes(60.0, 1.628, 28000.0, _sag_ea(4 * math.pi**2), 3)
    sym = modes.omega_bar[modes.symmetric]
    assert sym[0] == pytest.approx(2 * math.pi, rel=1e-13)
    # λ² → 0: the taut string, ω̄ = nπ, shapes sin(nπz/L)
    taut = core_span.sagged_cable_modes(60.0, 1.628, 28000.0, _sag_ea(1e-9), 4)
    np.testing.assert_allclose(taut.omega_bar, np.pi * np.arange(1, 5), rtol=1e-9)
    z = np.linspace(0.0, 60.0, 61)
    np.testing.assert_allclose(taut.shapes(z), core_span.span_modes(60.0, 1.628, 4,
                               tension=28000.0).shapes(z), atol=1e-8)


@pytest.mark.parametrize("lam2", [0.5, 1.46, 4 * math.pi**2, 150.0])
def test_sagged_cable_modes_diagonalise_the_cable_operator(lam2):
    # the in-plane operator of the shallow sagged cable, H v'' − (EA/L_e)(mg/H)² ∫v = m v̈,
    # in Galerkin form: its stiffness and mass matrices on the computed shapes must be
    # diagonal with K_jj = ω_j² M_jj (derivatives by central differences, h = 1e-6 L:
    # 1e-9 relative)
    length, mass, tension = 60.0, 1.628, 28000.0
    ea = _sag_ea(lam2)
    modes = core_span.sagged_cable_modes(length, mass, tension, ea, 5)
    g = 9.80665
    cable_length = length * (1 + (mass * g * length / tension) ** 2 / 8)
    k_cable = ea / cable_length * (mass * g / tension) ** 2
    k = modes.stiffness_matrix(tension, k_cable)
    m = np.diag(modes.modal_mass(mass))
    z, w = core_span.gauss_points(length, 200)
    gram = mass * (modes.shapes(z) * w) @ modes.shapes(z).T
    assert np.abs(gram - np.diag(np.diag(gram))).max() < 1e-12 * gram.max()
    assert np.abs(k - np.diag(np.diag(k))).max() < 1e-9 * k.max()
    np.testing.assert_allclose(np.diag(k), (2 * np.pi * modes.frequencies) ** 2 * np.diag(m),
                               rtol=1e-9)
    ends = modes.shapes(np.array([0.0, length]))
    assert np.abs(ends).max() < 1e-12


def test_sagged_subspan_has_stiffer_vertical_mode_one_only():
    # Drake, 60 m at 28 kN, EA = 3.5e7 N: λ² ≈ 1.46. The sag stiffens the symmetric
    # in-plane modes only: mode 1 vertical/horizontal ≈ 1.058, mode 2 exactly 1
    case = _case(modes=3, points=24)
    case["span"].pop("frequency_ratio")
    case["span"]["axial_stiffness"] = 3.5e7
    model = build_model(case)
    horizontal, vertical = model.span.plane_modes
    ratio = vertical.frequencies / horizontal.frequencies
    assert 1.03 < ratio[0] < 1.1
    assert ratio[1] == pytest.approx(1.0, abs=1e-15)
    res = evaluate_spans(model, np.array([6.0, 8.0]), np.array([-0.6, -0.8]))
    assert (res.instability == stability.FLUTTER).all() and (res.mode == 1).all()


def test_coupled_span_batch_with_no_onset():
    # regression (found by hypothesis): a coupled batch in which nothing goes unstable
    model = build_model(_case(modes=2, points=8, profile={"z": [0.0, 1.0], "dy": [0.0, 0.5]}))
    res = evaluate_spans(model, np.array([10.0, 12.0]), np.array([3.4, 3.4]))
    assert (res.instability == stability.STABLE).all() and (res.mode == 0).all()
    assert np.isnan(res.vector).all()


def test_uncoupled_modes_reads_per_position_structural_matrices():
    """A structural matrix given per position (N, d, d) is judged position by position:
    with as many positions as DOFs the old code indexed the batch axis with the DOF mask
    and called both positions coupled."""
    eye = np.eye(2)
    damping0 = np.stack([np.diag([0.1, 0.2]), np.array([[0.1, 0.05], [0.05, 0.2]])])
    diag = np.stack([np.diag([1.0, 2.0])] * 2)
    system = stability.SystemMatrices(eye, damping0, diag, 3.0 * eye, diag)
    np.testing.assert_array_equal(uncoupled_modes(system, n_planes=1), [True, False])
