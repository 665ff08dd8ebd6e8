"""Case keys given where another key switches their use off are refused, naming the file,
the key and what to set (a careless user's trial: each was accepted and silently ignored
before). Their defaults still work: a key not given is fine, and a validated case
validated again (as scripts do) holds no key without effect."""

from __future__ import annotations

import copy
import re
from pathlib import Path

import numpy as np
import pytest

from wakeflutter import build_model
from wakeflutter.case import load_case
from wakeflutter.case.schema import IN_EFFECT_ONLY
from wakeflutter.cli.main import main
from wakeflutter.errors import CaseError

BASE = {
    "conductor": {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
                  "damping_ratios": [0.005, 0.005], "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
    "map": {"speed_max": 60.0},
}
SPAN = {"length": 60.0, "tension": 28000.0, "modes": 3, "points": 24}


def _case(**tables):
    c = copy.deepcopy(BASE)
    for name, keys in tables.items():
        c.setdefault(name, {}).update(keys)
    return c


# (the case, the [table] key named, what the message tells to set)
IGNORED = [
    (_case(map={"confidence_threshold": 0.2}), "[map] confidence_threshold",
     "field_confidence = true"),
    (_case(map={"field_confidence": False, "confidence_threshold": 0.05}),
     "[map] confidence_threshold", "field_confidence = true"),
    (_case(conductor={"wake_lift_points": 8}), "[conductor] wake_lift_points",
     "wake_lift = \"diameter-average\""),
    (_case(conductor={"wake_lift": "blevins", "wake_lift_coefficient": 1.0,
                      "wake_lift_points": 8}), "[conductor] wake_lift_points",
     "wake_lift = \"diameter-average\""),
    (_case(conductor={"coefficient_frame": "body"}), "[conductor] coefficient_frame",
     "coefficients = \"table.csv\""),
    (_case(conductor={"extrapolate": True}), "[conductor] extrapolate",
     "coefficients = \"table.csv\""),
    (_case(conductor={"degrees_of_freedom": "xy", "inertia": 0.01,
                      "torsion_frequency": 1.2}), "[conductor] inertia", "\"xyt\""),
    (_case(conductor={"torsion_damping_ratio": 0.01}), "[conductor] torsion_damping_ratio",
     "\"xyt\""),
    (_case(map={"force_frame": "local-flow"}), "[map] force_frame",
     "route = \"force-field\""),
    (_case(map={"force_field": "forces.nc"}), "[map] force_field", "route = \"force-field\""),
    ({**_case(), "sweep": {"map.confidence_threshold": [0.05, 0.1]}},
     "[sweep] map.confidence_threshold", "field_confidence = true"),
]


@pytest.mark.parametrize(("case", "label", "fix"), IGNORED, ids=[i[1] for i in IGNORED])
def test_a_key_without_effect_is_refused(case, label, fix):
    with pytest.raises(CaseError) as err:
        load_case(case)
    msg = str(err.value)
    assert msg.startswith("<mapping>: ") and label in msg and "has no effect" in msg
    assert fix in msg and "or remove the key" in msg


def test_boundary_with_modes_file_is_refused(tmp_path):
    z = np.linspace(0.0, 60.0, 41)
    np.savetxt(tmp_path / "modes.csv", np.column_stack([z, np.sin(np.pi * z / 60.0)]),
               delimiter=",", header="z,mode1", comments="")
    span = {"length": 60.0, "modes_file": str(tmp_path / "modes.csv"),
            "mode_frequencies": [0.8], "frequency_ratio": 1.1}
    assert build_model(_case(span=span)).span is not None          # the file alone works
    with pytest.raises(CaseError, match=r"\[span\] boundary has no effect with modes_file"):
        load_case(_case(span={**span, "boundary": "clamped"}))


def test_the_keys_in_effect_and_the_defaults_still_work():
    # every key of IN_EFFECT_ONLY is fine where its controlling key turns it on
    on = load_case(_case(map={"field_confidence": True, "confidence_threshold": 0.2}))
    assert on["map"]["confidence_threshold"] == 0.2
    lift = load_case(_case(conductor={"wake_lift": "diameter-average"}))
    assert lift.conductor["wake_lift_points"] == 4                # the default, in effect
    torsion = load_case(_case(conductor={"inertia": 0.01, "torsion_frequency": 1.2,
                                         "torsion_damping_ratio": 0.01}))
    assert torsion.conductor["degrees_of_freedom"] == "xyt"
    # not given and not in effect: no key, and the documented default through option()
    plain = load_case(_case())
    for (table, key), _ in IN_EFFECT_ONLY.items():
        assert key not in (plain.data.get(table) or {})
    assert plain.option("map", "confidence_threshold") == 0.05
    assert build_model(plain).confidence_threshold == 0.05
    assert build_model(plain).force_frame == "free-stream"


@pytest.mark.parametrize("case", [
    _case(), _case(map={"field_confidence": True}),
    _case(conductor={"wake_lift": "diameter-average"}),
    _case(conductor={"inertia": 0.01, "torsion_frequency": 1.2}), _case(span=SPAN)])
def test_a_validated_case_validated_again_is_accepted(case):
    data = dict(load_case(case).data)
    for table in ("span", "turbulence", "response", "windward"):
        if not data[table]:
            data.pop(table)
    assert load_case(data).data == load_case(case).data


def test_a_sweep_that_turns_the_key_on_is_accepted():
    case = load_case({**_case(map={"confidence_threshold": 0.2}),
                      "sweep": {"map.field_confidence": [False, True]}})
    off = case.with_updates({"map.field_confidence": False})
    on = case.with_updates({"map.field_confidence": True})
    assert "confidence_threshold" not in off["map"]
    assert on["map"]["confidence_threshold"] == 0.2


def test_the_cli_prints_one_line_and_exits_2(tmp_path, capsys):
    path = tmp_path / "c.toml"
    text = (Path(__file__).parents[1] / "examples" / "gaussian.toml").read_text()
    path.write_text(text.replace("speed_max = 60.0",
                                 "speed_max = 60.0\nconfidence_threshold = 0.2"))
    assert main(["map", str(path), "-o", str(tmp_path / "m.nc"), "--no-plot"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err
    assert "[map] confidence_threshold has no effect without field_confidence = true" in err
    assert not (tmp_path / "m.nc").exists()


def test_axis_angle_profile_without_frequency_ratio_is_refused():
    twist = {"z": [0.0, 1.0], "angle": [0.0, 60.0]}
    with pytest.raises(CaseError, match=r"\[span\] axis_angle_profile has no effect with "
                                        r"frequency_ratio = 1.*set frequency_ratio"):
        load_case(_case(span={**SPAN, "axis_angle_profile": twist}))
    # what turns it on: plane frequencies apart, or unequal damping (the damping axes turn)
    load_case(_case(span={**SPAN, "frequency_ratio": 1.1, "axis_angle_profile": twist}))
    load_case(_case(conductor={"damping_ratios": [0.005, 0.008]},
                    span={**SPAN, "axis_angle_profile": twist}))
    load_case({**_case(span={**SPAN, "axis_angle_profile": twist}),
               "sweep": {"conductor.frequency_ratio": [1.0, 1.1]}})
    # all zeros stays the documented untwisted span
    load_case(_case(span={**SPAN, "axis_angle_profile": {"z": [0.0, 1.0], "angle": [0, 0]}}))


@pytest.mark.parametrize("tables, named", [
    # R θ̇/|W| without a rotation θ: 8.64228 m/s for R = 0, 0.5 and 5 (the attack's trial)
    ({"conductor": {"rotation_radius": 0.5}}, "[conductor] rotation_radius"),
    # the Davenport coherence along a span's strips, in a section case
    ({"turbulence": {"intensity_u": 0.1, "intensity_v": 0.08, "length_scale": 50.0,
                     "coherence_decay_u": 3.0}}, "[turbulence] coherence_decay_u"),
    ({"turbulence": {"intensity_u": 0.1, "intensity_v": 0.08, "length_scale": 50.0},
      "response": {"z": 0.1}}, "[response] z"),
])
def test_keys_without_effect_found_by_the_second_attack_are_refused(tables, named):
    case = _case(**tables)
    with pytest.raises(CaseError, match=re.escape(named) + " has no effect"):
        load_case(case)
    # in effect they are accepted: with torsion, or on a span
    if "rotation_radius" in named:
        case["conductor"].update(inertia=2e-4, torsion_frequency=1.6)
        load_case(case)
    else:
        case["span"] = dict(SPAN)
        case["conductor"].pop("frequencies")
        load_case(case)


def test_two_swept_keys_with_one_name_are_refused():
    """conductor.drag_coefficient and field.drag_coefficient would both be the dimension
    'drag_coefficient': the map crashed with an internal IndexError (exit 1) after an
    xarray warning. Now the case is refused naming both keys."""
    case = _case(sweep={"conductor.drag_coefficient": [1.0, 1.2],
                        "field.drag_coefficient": [1.0, 2.0]})
    with pytest.raises(CaseError, match=r"conductor\.drag_coefficient and "
                                        r"field\.drag_coefficient would both be"):
        load_case(case)
    load_case(_case(sweep={"conductor.drag_coefficient": [1.0, 1.2]}))
