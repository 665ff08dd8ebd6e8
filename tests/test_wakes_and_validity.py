"""Several wakes in one case (``[[field.wakes]]``) and the quasi-steady range flags."""

import copy

import numpy as np
import pytest

import wakeflutter as wf
from wakeflutter import build_model
from wakeflutter.core.fields import GaussianWake
from wakeflutter.errors import CaseError

DRAKE = {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
         "damping_ratios": [0.005, 0.005], "axis_angle": 0.0, "drag_coefficient": 1.0}
QUAD = {"conductor": DRAKE,
        "field": {"wakes": [{"model": "gaussian-wake", "drag_coefficient": 1.0,
                             "offset": [0.0, 8.13]},
                            {"model": "gaussian-wake", "drag_coefficient": 0.8,
                             "virtual_origin": -1.0, "offset": [1.0, -8.13]}]},
        "map": {"speed_max": 60.0, "x": {"start": 8, "stop": 20, "num": 13},
                "y": {"start": -10, "stop": 10, "num": 21}}}


def test_wakes_are_the_superposed_deficits_at_their_offsets():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(2, 30, 200), rng.uniform(-12, 12, 200)
    got = build_model(QUAD).field.evaluate(x, y)
    a = GaussianWake(1.0).evaluate(x, y - 8.13)
    b = GaussianWake(0.8, -1.0).evaluate(x - 1.0, y + 8.13)
    # by hand: one free stream, the two deficits and the cross-flows added
    np.testing.assert_allclose(got["phi_x"], 1 - (1 - a["phi_x"]) - (1 - b["phi_x"]),
                               rtol=0, atol=1e-15)
    for k in ("phi_y", "dphi_x_dx", "dphi_x_dy", "dphi_y_dx", "dphi_y_dy"):
        np.testing.assert_allclose(got[k], a[k] + b[k], rtol=0, atol=1e-15)


def test_one_wake_at_the_origin_is_the_plain_field_bit_for_bit():
    one = copy.deepcopy(QUAD)
    one["field"] = {"wakes": [{"model": "gaussian-wake", "drag_coefficient": 1.0,
                               "offset": [0.0, 0.0]}]}
    plain = copy.deepcopy(QUAD)
    plain["field"] = {"model": "gaussian-wake", "drag_coefficient": 1.0}
    a, b = wf.stability_map(one), wf.stability_map(plain)
    np.testing.assert_array_equal(a.critical_speed.values, b.critical_speed.values)
    np.testing.assert_array_equal(a.instability.values, b.instability.values)


def test_mirror_symmetric_bundle_gives_a_mirror_symmetric_map():
    # wakes at ±8.13 D: the map with tilt +γ at y is the map with tilt −γ at −y
    case = copy.deepcopy(QUAD)
    case["field"]["wakes"][1] = {"model": "gaussian-wake", "drag_coefficient": 1.0,
                                 "offset": [0.0, -8.13]}
    case["map"]["y"] = {"start": -10, "stop": 10, "num": 81}
    plus = wf.stability_map({**case, "conductor": {**DRAKE, "axis_angle": 10.0}})
    minus = wf.stability_map({**case, "conductor": {**DRAKE, "axis_angle": -10.0}})
    a, b = plus.critical_speed.values, minus.critical_speed.values[::-1]
    assert np.isfinite(a).sum() > 20
    np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b))
    np.testing.assert_allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=1e-9)
    np.testing.assert_array_equal(plus.instability.values, minus.instability.values[::-1])


@pytest.mark.parametrize("field, message", [
    ({"wakes": [{"model": "gaussian-wake", "offset": [0, 0]}], "model": "uniform"},
     "takes no other keys"),
    ({"wakes": [{"model": "gaussian-wake", "offset": [0, 0]}], "diameter": 0.03},
     "takes no other keys"),
    ({"wakes": [{"model": "gaussian-wake"}]}, "missing 'offset'"),
    ({"wakes": [{"model": "gaussian-wake", "ofset": [0, 1]}]}, "did you mean 'offset'"),
    ({"wakes": [{"offset": [0, 1]}]}, "give exactly one of"),
    ({"wakes": []}, "one or more"),
    ({"wakes": [{"model": "gaussian-wake", "offset": [0]}]}, "expected 2 values"),
    ({"wakes": [{"file": "a.nc", "diameter": 1.0, "offset": [0, 0]},
                {"file": "b.nc", "diameter": 2.0, "offset": [0, 5]}]},
     "different diameter"),
    # one entry's diameter was applied to both wakes (the other's D is the conductor's)
    ({"wakes": [{"file": "can.nc", "offset": [0, 0]},
                {"file": "can.nc", "diameter": 0.05, "offset": [0, 0.5]}]},
     r"wakes\[1\] gives diameter = 0.05 m but wakes\[0\] gives none, so takes the "
     r"conductor's diameter = 0.0281 m"),
    ({"wakes": [{"model": "gaussian-wake", "offset": [0, 0]},
                {"file": "can.nc", "diameter": 0.05, "offset": [0, 0.5]}]},
     r"wakes\[1\] gives diameter = 0.05 m but wakes\[0\] is analytic"),
])
def test_bad_wakes_are_case_errors(field, message):
    case = {**QUAD, "field": field}
    with pytest.raises(CaseError, match=message):
        wf.load_case(case)


def test_wakes_agreeing_on_the_conductors_diameter_are_accepted():
    """A file entry giving the conductor's own diameter beside one giving none: one D."""
    case = {**QUAD, "field": {"wakes": [
        {"file": "can.nc", "offset": [0, 0]},
        {"file": "can.nc", "diameter": DRAKE["diameter"], "offset": [0, 0.5]},
        {"model": "gaussian-wake", "offset": [0, -8]}]}}
    assert len(wf.load_case(case)["field"]["wakes"]) == 3


def test_quasi_steady_flags_mark_low_reduced_velocity_and_the_near_wake():
    case = copy.deepcopy(QUAD)
    case["field"] = {"model": "gaussian-wake", "drag_coefficient": 1.0}
    case["map"].update({"x": {"start": 1, "stop": 9, "num": 9},
                        "y": {"start": -2, "stop": 2, "num": 9},
                        "quasi_steady_min_reduced_velocity": 250.0,
                        "near_wake_distance": 3.0})
    ds = wf.stability_map(case)
    flags = ds.quasi_steady_flags.values
    rv = ds.critical_speed.values / (1.0 * 0.0281)            # V / (f1 D), by hand
    gx, gy = np.meshgrid(ds.x.values, ds.y.values)
    low = np.isfinite(rv) & (rv < 250.0)
    near = np.hypot(gx, gy) < 3.0
    assert low.any() and near.any() and (~low & ~near).any()
    np.testing.assert_array_equal(flags & 1, low.astype(np.int8))
    np.testing.assert_array_equal(flags & 2, 2 * near.astype(np.int8))
    assert ds.quasi_steady_flags.attrs["flag_meanings"].split() == [
        "reduced_velocity_below_quasi_steady_minimum", "near_wake"]
    res = wf.analyze_point(case, 2.0, -0.5)
    assert res.to_dict()["quasi_steady"]["valid"] is False
    assert any("closer than 3 D" in r for r in res.quasi_steady["reasons"])
    far = wf.analyze_point({**case, "map": {**case["map"],
                                            "quasi_steady_min_reduced_velocity": 20.0}},
                           8.0, -0.5)
    assert far.quasi_steady == {"valid": True, "flags": 0, "reasons": []}


def test_flows_without_a_body_have_no_near_wake():
    case = {"conductor": DRAKE, "field": {"model": "sink", "strength": 2.0, "distance": 5.0},
            "map": {"speed_max": 400.0, "x": [0.0, 1.0], "y": [0.0]}}
    ds = wf.stability_map(case)
    assert not (ds.quasi_steady_flags.values & 2).any()


def test_reader_options_in_the_case_file_reach_the_reader(tmp_path):
    # a case can set the field readers' options (region, fill, grid ...) like the CLI;
    # the region is checked against the field it produces, a typo is a case error
    import tomllib
    from pathlib import Path

    root = Path(__file__).parents[1]
    case = tomllib.loads((root / "examples" / "piv_field.toml").read_text())
    case["field"]["file"] = str(root / "data" / "piv_wake_mm.csv")
    case["field"].update({"region": [3.0, 20.0, -3.0, 3.0], "fill": False})
    model = build_model(case)
    xs, ys = model.field.x, model.field.y
    assert xs.min() >= 3.0 - 1e-9 and xs.max() <= 20.0 + 1e-9
    assert ys.min() >= -3.0 - 1e-9 and ys.max() <= 3.0 + 1e-9
    case["field"]["regoin"] = [0, 1, 0, 1]
    with pytest.raises(CaseError, match="did you mean 'region'"):
        wf.load_case(case)
