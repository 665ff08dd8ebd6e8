"""Static-equilibrium continuation against closed forms (docs/theory.md §9, §12)."""

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

import wakeflutter as wf

ROOT = Path(__file__).parents[1]


def _flow_b(**map_):
    case = tomllib.loads((ROOT / "examples" / "flow_b.toml").read_text())
    case["map"].update({"static_equilibrium": True, **map_})
    return case


def test_flow_b_centreline_fold_is_the_closed_form_divergence():
    # On y = 0, φx = Q/(a − x): the equilibrium k D ξ (a − ξ)² = C0 V² Q² (ξ = u/D) folds
    # where its left side peaks, ξ = a/3, at V² = 4 a³ k D / (27 C0 Q²). The rest-position
    # linearisation (Eq. 36) would give the larger √(m ω² a³ D / (2 C0 Q²)).
    case = _flow_b()
    c = case["conductor"]
    q, a, d = case["field"]["strength"], case["field"]["distance"], c["diameter"]
    k = c["mass"] * (2 * math.pi * c["frequencies"][0]) ** 2
    c0 = 0.5 * case["fluid"]["density"] * d * c["drag_coefficient"]
    v_fold = math.sqrt(4 * a**3 * k * d / (27 * c0 * q**2))
    res = wf.analyze_point(case, 0.0, 0.0)
    assert res.instability == "divergence"
    assert res.frequency == 0.0
    # the fold is bracketed to where Newton still converges next to the turning point:
    # 1e-9 of the speed is the engine's target (measured 8e-10); 1e-8 asserted
    assert res.critical_speed == pytest.approx(v_fold, rel=1e-8)
    # the branch is q ~ √(V_f − V) near the fold: at 1e-9 below it, ξ is within ~1e-4 of a/3
    assert res.deflected[0] == pytest.approx(a / 3, abs=1e-3)
    assert res.deflected[1] == 0.0


def test_map_and_point_agree_and_never_call_a_fold_flutter():
    case = _flow_b(x=[0.0], y=list(np.linspace(-2, 2, 11)))
    ds = wf.stability_map(case)
    kinds = ds.instability.values.ravel()
    # the static branch folds at every position of this row: divergence throughout
    assert (kinds == 2).all(), kinds
    for y, vc in zip(ds.y.values, ds.critical_speed.values[:, 0], strict=True):
        r = wf.analyze_point(case, 0.0, float(y))
        assert r.instability == "divergence"
        assert r.critical_speed == vc


def test_flow_a_untilted_with_static_equilibrium_is_stable_far_out():
    # φ does not depend on x, so the blown-back pipe (thousands of D at 2000 m/s) sees the
    # rest position's flow: stable at every speed (paper §5); a relative Newton tolerance
    # converges however large the deflection
    case = _flow_b(speed_max=2000.0)
    case["field"] = {"model": "shear", "distance": 5.0}
    res = wf.analyze_point(case, 0.0, 0.0)
    assert res.instability == "stable"


def test_polyline_profile_quadrature_converges_as_points_squared():
    # a kinked (linear) profile makes A(z) kinked: Gauss quadrature then converges as P⁻²,
    # so doubling the strips divides the error by 4 (docs/theory.md §12); a reference at
    # 192 strips carries 1/16 of the 48-strip error, which moves the ratio by < 10 %
    case = tomllib.loads((ROOT / "examples" / "subspan.toml").read_text())
    case.pop("turbulence", None)
    case["span"]["profile"]["interpolation"] = "linear"

    def vc(points):
        case["span"]["points"] = points
        return wf.analyze_point(case, 6.0, -0.5).critical_speed

    ref = vc(192)
    errs = [abs(vc(p) - ref) for p in (12, 24, 48)]
    assert 3.4 < errs[0] / errs[1] < 4.6
    assert 3.4 < errs[1] / errs[2] < 4.6


def test_simulate_a_rotation_only_section(tmp_path):
    # degrees_of_freedom = "t" has no u, v: the envelope is the arc b θ (was an IndexError).
    # With R = 0 the moment does not depend on θ̇, so the growth is the structure's −ζ ω
    alpha = np.radians(np.arange(-30.0, 30.01, 1.0))
    rows = "\n".join(f"{np.degrees(a):.6f},1.2,0.0,{0.02 + 0.3 * a + 0.5 * a * a:.12f}"
                     for a in alpha)
    (tmp_path / "cm.csv").write_text("alpha [deg],cd,cl,cm\n" + rows + "\n")
    case = {"conductor": {"diameter": 0.03, "mass": 2.0, "degrees_of_freedom": "t",
                          "frequencies": [1.0], "inertia": 5e-4, "torsion_frequency": 2.0,
                          "torsion_damping_ratio": 0.01,
                          "coefficients": str(tmp_path / "cm.csv")},
            "field": {"model": "uniform"}, "map": {"speed_max": 40.0}}
    from wakeflutter.simulate import simulate

    ds = simulate(case, 5.0, 0.0, 12.0, 60.0)
    growth = -0.01 * 2 * math.pi * 2.0
    assert ds.attrs["linear_growth_rate"] == pytest.approx(growth, rel=1e-9)
    # the envelope fit over ~100 periods of a clean exponential: 1e-3 is generous
    assert ds.attrs["measured_growth_rate"] == pytest.approx(growth, rel=1e-3)
