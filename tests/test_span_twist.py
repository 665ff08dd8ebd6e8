"""Principal axes turning along the span (``[span] axis_angle_profile``, issue #16 item 4).

References, each independent of the code under test:

- no twist: today's model, bit for bit (the old code path is the reference);
- a constant twist c is a rigid rotation of the axes: the untwisted span at
  axis_angle + c (eigenvalues are invariant under that change of coordinates);
- an isotropic structure (f2 = f1, equal damping) has no principal axes, so no twist can
  change it;
- a pinned Euler–Bernoulli beam with bending stiffnesses EI1, EI2 along axes turning with
  z (the pretwisted beam, (EI(z) w'')'' = m ω² w): its frequencies from a finite-difference
  solution of that equation;
- mirror symmetry: the case mirrored in y (axes, twist and profile negated) at (x, −y).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from wakeflutter import analyze_point, build_model, stability_map
from wakeflutter.case import load_case, validate
from wakeflutter.engine.span import evaluate_spans, span_system
from wakeflutter.errors import CaseError

CASE = {
    "conductor": {"diameter": 0.0281, "mass": 1.628, "damping_ratios": [0.005, 0.008],
                  "axis_angle": 10.0, "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
    "map": {"speed_max": 60.0},
    "span": {"length": 60.0, "tension": 28000.0, "modes": 3, "points": 24,
             "frequency_ratio": 1.1,
             "profile": {"z": [0.0, 0.5, 1.0], "dy": [0.0, -0.3, 0.0],
                         "interpolation": "cubic"}},
}
X = np.array([4.0, 6.0, 9.0, 12.0, 5.0, 8.0, 15.0, 20.0])
Y = np.array([-0.25, 0.5, -1.0, 1.5, 1.0, -2.0, 0.75, -0.5])


def _case(twist=None, **conductor):
    c = copy.deepcopy(CASE)
    c["conductor"].update(conductor)
    if twist is not None:
        c["span"]["axis_angle_profile"] = twist
    return c


def _onsets(case, x=X, y=Y):
    return evaluate_spans(build_model(case), x, y)


def test_zero_twist_profile_is_bit_identical_to_no_profile():
    plain = build_model(_case())
    zero = build_model(_case({"z": [0.0, 0.4, 1.0], "angle": [0.0, 0.0, 0.0],
                              "interpolation": "cubic"}))
    for a, b in ((plain.span.stiffness_matrix, zero.span.stiffness_matrix),
                 (plain.span.damping_matrix, zero.span.damping_matrix),
                 (plain.span.mass_matrix, zero.span.mass_matrix)):
        assert np.array_equal(a, b)
    sa, sb = span_system(plain, X, Y).system, span_system(zero, X, Y).system
    assert np.array_equal(sa.stiffness_per_speed2, sb.stiffness_per_speed2)
    ea, eb = evaluate_spans(plain, X, Y), evaluate_spans(zero, X, Y)
    assert np.array_equal(ea.critical_speed, eb.critical_speed, equal_nan=True)
    assert np.array_equal(ea.onset_frequency, eb.onset_frequency, equal_nan=True)
    assert np.array_equal(ea.instability, eb.instability)


@pytest.mark.parametrize("shift", [-25.0, 12.0, 40.0])
def test_constant_twist_is_the_untwisted_span_at_the_turned_axis_angle(shift):
    twisted = _onsets(_case({"z": [0.0, 1.0], "angle": [shift, shift]}))
    turned = _onsets(_case(axis_angle=10.0 + shift))
    assert np.array_equal(twisted.instability, turned.instability)
    assert np.isfinite(turned.critical_speed).sum() >= 4      # the test has onsets to compare
    # the same eigenvalue problem in rotated coordinates: rounding, amplified by the
    # scan's bisection (g(V) crosses zero with a finite slope), stays far below 1e-8
    np.testing.assert_allclose(twisted.critical_speed, turned.critical_speed, rtol=1e-8)
    np.testing.assert_allclose(twisted.onset_frequency, turned.onset_frequency, rtol=1e-8)
    assert np.array_equal(twisted.mode, turned.mode)


def test_an_isotropic_span_does_not_feel_the_twist():
    iso = {"damping_ratios": [0.006, 0.006]}
    base = _case(**iso)
    base["span"]["frequency_ratio"] = 1.0
    twisted = copy.deepcopy(base)
    twisted["span"]["axis_angle_profile"] = {"z": [0.0, 0.3, 1.0], "angle": [0.0, 50.0, 80.0],
                                             "interpolation": "cubic"}
    with pytest.raises(CaseError, match="axis_angle_profile has no effect"):
        load_case(twisted)                   # a case file saying so is refused, so the
    twisted = validate(twisted, refuse_unused=False)  # engine is reached past that check
    a, b = _onsets(base), _onsets(twisted)
    np.testing.assert_allclose(build_model(twisted).span.stiffness_matrix,
                               build_model(base).span.stiffness_matrix, rtol=0, atol=1e-9)
    assert np.array_equal(a.instability, b.instability)
    np.testing.assert_allclose(a.critical_speed, b.critical_speed, rtol=1e-8)


def test_mirrored_twisted_span_gives_the_same_onsets_at_minus_y():
    twist = {"z": [0.0, 0.5, 1.0], "angle": [0.0, 20.0, 30.0], "interpolation": "linear"}
    case = _case(twist)
    mirror = copy.deepcopy(case)
    mirror["conductor"]["axis_angle"] = -10.0
    mirror["span"]["axis_angle_profile"]["angle"] = [-a for a in twist["angle"]]
    mirror["span"]["profile"]["dy"] = [0.0, 0.3, 0.0]
    a, b = _onsets(case), _onsets(mirror, X, -Y)
    assert np.isfinite(a.critical_speed).sum() >= 4
    assert np.array_equal(a.instability, b.instability)
    np.testing.assert_allclose(a.critical_speed, b.critical_speed, rtol=1e-8)


def _pretwisted_beam_fd(length, mass, ei1, ei2, twist_deg, n=600):
    """ω [rad/s] of (EI(z) w'')'' = m ω² w, w = w'' = 0 at both ends, EI(z) the 2x2
    tensor R diag(EI1, EI2) Rᵀ, by second-order finite differences on n interior nodes."""
    h = length / (n + 1)
    z = h * np.arange(1, n + 1)
    d2 = (np.diag(-2.0 * np.ones(n)) + np.diag(np.ones(n - 1), 1)
          + np.diag(np.ones(n - 1), -1)) / h**2
    g = np.radians(np.interp(z / length, [0.0, 1.0], twist_deg))
    c, s = np.cos(g), np.sin(g)
    exx, eyy, exy = ei1 * c * c + ei2 * s * s, ei1 * s * s + ei2 * c * c, (ei1 - ei2) * c * s
    # curvature κ = D2 w (w = 0 at the ends), moment EI κ (zero at the ends), load D2 M
    k = np.block([[d2 @ np.diag(exx) @ d2, d2 @ np.diag(exy) @ d2],
                  [d2 @ np.diag(exy) @ d2, d2 @ np.diag(eyy) @ d2]])
    lam = np.linalg.eigvalsh(k / mass)
    return np.sqrt(lam)


def test_pinned_pretwisted_beam_frequencies_match_finite_differences():
    length, mass, ei1, ratio = 10.0, 2.0, 5.0e3, 1.6
    twist = [0.0, 90.0]
    case = {
        "conductor": {"diameter": 0.05, "mass": mass, "damping_ratios": [0.0, 0.0],
                      "axis_angle": 0.0, "drag_coefficient": 1.0},
        "field": {"model": "uniform"},
        "span": {"length": length, "bending_stiffness": ei1, "modes": 12, "points": 64,
                 "frequency_ratio": ratio,
                 "axis_angle_profile": {"z": [0.0, 1.0], "angle": twist}},
    }
    span = build_model(case).span
    lam = np.linalg.eigvals(np.linalg.solve(span.mass_matrix, span.stiffness_matrix))
    galerkin = np.sort(np.sqrt(lam.real))[:4]
    fd = _pretwisted_beam_fd(length, mass, ei1, ei1 * ratio**2, twist)[:4]
    untwisted = np.sort(np.concatenate([(j * math.pi / length) ** 2 * math.sqrt(ei1 / mass)
                                        * np.array([1.0, ratio]) for j in (1, 2)]))
    # the twist moves the frequencies by several per cent (so the check has teeth) ...
    assert np.max(np.abs(fd / untwisted - 1)) > 0.03
    # ... and the modal model follows the beam equation. The FD error is O(h²): n = 300
    # and 600 differ by 3.3e-5, so n = 600 is ~1.1e-5 off; the 12-mode Galerkin agrees
    # with it to 1.1e-5 (a model without the twisted stiffness is 2-10 % off)
    np.testing.assert_allclose(galerkin, fd, rtol=5e-5)


def test_twist_profile_errors_name_the_key():
    bad = _case({"z": [0.0, 1.0], "angle": [0.0]})
    with pytest.raises(CaseError, match=r"axis_angle_profile.angle: expected 2 values"):
        load_case(bad)
    one = _case({"z": [0.0, 1.0], "angle": [0.0, 30.0]})
    one["conductor"]["degrees_of_freedom"] = "y"
    with pytest.raises(CaseError, match="needs degrees_of_freedom"):
        load_case(one)
    sag = _case({"z": [0.0, 1.0], "angle": [0.0, 30.0]})
    sag["span"].pop("frequency_ratio")
    sag["span"]["axial_stiffness"] = 3.5e7
    with pytest.raises(CaseError, match="axial_stiffness"):
        load_case(sag)


def test_twisted_span_reports_the_frequencies_of_its_coupled_modes(tmp_path):
    """The map attribute and `point --json` of a twisted span give the frequencies the
    span has, checked against the pretwisted beam's finite differences (they gave the
    untwisted per-plane values before, which the twist moves by several per cent). The
    tolerance is the FD-vs-Galerkin agreement of the test above (1.1e-5, asserted 5e-5)."""
    length, mass, ei1, ratio = 10.0, 2.0, 5.0e3, 1.6
    twist = [0.0, 90.0]
    case = {
        "conductor": {"diameter": 0.05, "mass": mass, "damping_ratios": [0.01, 0.01],
                      "axis_angle": 0.0, "drag_coefficient": 1.0},
        "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
        "map": {"speed_max": 30.0, "x": [6.0], "y": [0.5]},
        "span": {"length": length, "bending_stiffness": ei1, "modes": 12, "points": 64,
                 "frequency_ratio": ratio,
                 "axis_angle_profile": {"z": [0.0, 1.0], "angle": twist}},
    }
    fd = _pretwisted_beam_fd(length, mass, ei1, ei1 * ratio**2, twist)[:4] / (2 * math.pi)
    attr = np.asarray(stability_map(case).attrs["span_natural_frequencies"])
    np.testing.assert_allclose(attr[:4], fd, rtol=5e-5)
    row = analyze_point(case, 6.0, 0.5).span["natural_frequencies"]
    assert len(row) == 1
    np.testing.assert_allclose(row[0][:4], fd, rtol=5e-5)
