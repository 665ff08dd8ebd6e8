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


def _span_case(span, **tables):
    """BASE on a span: without [conductor] frequencies (the span's modes give them)."""
    c = _case(span=span, **tables)
    c["conductor"].pop("frequencies")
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
    assert build_model(_span_case(span)).span is not None          # the file alone works
    with pytest.raises(CaseError, match=r"\[span\] boundary has no effect with modes_file"):
        load_case(_span_case({**span, "boundary": "clamped"}))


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
    _case(conductor={"inertia": 0.01, "torsion_frequency": 1.2}), _span_case(SPAN)])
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
        load_case(_span_case({**SPAN, "axis_angle_profile": twist}))
    # what turns it on: plane frequencies apart, or unequal damping (the damping axes turn)
    load_case(_span_case({**SPAN, "frequency_ratio": 1.1, "axis_angle_profile": twist}))
    load_case(_span_case({**SPAN, "axis_angle_profile": twist},
                         conductor={"damping_ratios": [0.005, 0.008]}))
    load_case({**_span_case({**SPAN, "axis_angle_profile": twist}),
               "sweep": {"conductor.frequency_ratio": [1.0, 1.1]}})
    # all zeros stays the documented untwisted span
    load_case(_span_case({**SPAN, "axis_angle_profile": {"z": [0.0, 1.0], "angle": [0, 0]}}))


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


MATRICES = {"mass_matrix": [[1.628, 0.0], [0.0, 1.628]],
            "damping_matrix": [[0.06, 0.0], [0.0, 0.07]],
            "stiffness_matrix": [[64.3, 0.0], [0.0, 77.8]]}


def _without(case, *keys):
    """The case without these [conductor] keys (BASE gives them)."""
    for key in keys:
        case["conductor"].pop(key)
    return case


def _matrix_case(**conductor):
    c = _case(conductor={**MATRICES, **conductor})
    for key in ("mass", "frequencies", "damping_ratios"):
        if key not in conductor:
            c["conductor"].pop(key)
    return c


# structure keys that the structure in use never reads (the third attack): each was
# accepted and silently ignored before
STRUCTURE_IGNORED = [
    # the span's modes give the frequencies (model/build.py takes the modes' own)
    (_case(span=SPAN), "[conductor] frequencies", "with [span]"),
    # every mode's own damping replaces damping_ratios
    (_span_case({"length": 60.0, "modes_file": "m.csv", "mode_frequencies": [0.8],
                 "mode_damping_ratios": [0.01]}), "[conductor] damping_ratios",
     "mode_damping_ratios"),
    ({**_without(_span_case({"length": 60.0, "modes_file": "m.csv",
                             "mode_frequencies": [0.8], "mode_damping_ratios": [0.01]}),
                 "damping_ratios"),
      "sweep": {"conductor.damping_ratio": [0.0, 0.01]}}, "[sweep] conductor.damping_ratio",
     "mode_damping_ratios"),
    # one translation: the letter is the direction, axis_angle turns the axes of xy
    (_case(conductor={"degrees_of_freedom": "y", "frequencies": [1.0],
                      "damping_ratios": [0.005], "axis_angle": 30.0}),
     "[conductor] axis_angle", "degrees_of_freedom = 'y'"),
    (_case(conductor={"degrees_of_freedom": "x", "frequencies": [1.0],
                      "damping_ratios": [0.005], "axis_angle": 30.0}),
     "[conductor] axis_angle", "degrees_of_freedom = 'x'"),
    (_case(conductor={"degrees_of_freedom": "yt", "frequencies": [1.0],
                      "damping_ratios": [0.005], "axis_angle": 30.0, "inertia": 2e-4,
                      "torsion_frequency": 1.6}), "[conductor] axis_angle", "'yt'"),
    ({**_case(conductor={"degrees_of_freedom": "y", "frequencies": [1.0],
                         "damping_ratios": [0.005]}),
      "sweep": {"conductor.axis_angle": [0.0, 30.0]}}, "[sweep] conductor.axis_angle",
     "'y'"),
    (_span_case(SPAN, conductor={"degrees_of_freedom": "y", "damping_ratios": [0.005],
                                 "axis_angle": 30.0}), "[conductor] axis_angle", "'y'"),
    # no translation: the rotation has its own damping ratio
    (_case(conductor={"degrees_of_freedom": "t", "frequencies": [1.0],
                      "damping_ratios": [0.005], "inertia": 2e-4, "torsion_frequency": 1.6}),
     "[conductor] damping_ratios", "torsion_damping_ratio"),
    # the matrices hold the mass, the damping and the axes
    (_matrix_case(mass=1.628), "[conductor] mass", "with mass_matrix"),
    (_matrix_case(damping_ratios=[0.01, 0.01]), "[conductor] damping_ratios",
     "with mass_matrix"),
    (_matrix_case(axis_angle=10.0), "[conductor] axis_angle", "with mass_matrix"),
    ({**_matrix_case(), "sweep": {"conductor.mass": [1.0, 2.0]}}, "[sweep] conductor.mass",
     "with mass_matrix"),
    # a circle with a constant drag and no lift looks the same at every orientation
    (_case(conductor={"orientation": 20.0}), "[conductor] orientation", "circular section"),
    # the force-field route reads the forces from its data, whatever the section's angle
    (_case(conductor={"orientation": 20.0, "section": "square"},
           map={"route": "force-field", "force_field": "forces.nc"}),
     "[conductor] orientation", "route = \"force-field\""),
]


@pytest.mark.parametrize(("case", "label", "why"), STRUCTURE_IGNORED,
                         ids=[f"{i}:{c[1]}" for i, c in enumerate(STRUCTURE_IGNORED)])
def test_a_structure_key_without_effect_is_refused(case, label, why):
    with pytest.raises(CaseError) as err:
        load_case(case)
    msg = str(err.value)
    assert msg.startswith("<mapping>: ") and f"{label} has no effect" in msg, msg
    assert why in msg and "or remove the key" in msg, msg


@pytest.mark.parametrize(("conductor", "sweep", "named"), [
    ({"degrees_of_freedom": "y", "frequencies": [1.0, 1.1], "damping_ratios": [0.005]},
     None, "[conductor] frequencies = [1.0, 1.1]: the second value has no effect"),
    ({"degrees_of_freedom": "x", "frequencies": [1.0], "damping_ratios": [0.005, 0.01]},
     None, "[conductor] damping_ratios = [0.005, 0.01]: the second value has no effect"),
    ({"degrees_of_freedom": "y", "frequencies": [1.0], "damping_ratios": [0.005]},
     {"conductor.frequency_ratio": [1.0, 1.1]}, "[sweep] conductor.frequency_ratio has no "
                                                 "effect"),
    ({**MATRICES, "frequencies": [1.0, 1.1]}, None,
     "[conductor] frequencies = [1.0, 1.1]: the second value has no effect with "
     "mass_matrix"),
])
def test_a_second_value_without_effect_is_refused(conductor, sweep, named):
    case = _case(conductor=conductor)
    if "mass_matrix" in conductor:
        for key in ("mass", "damping_ratios"):
            case["conductor"].pop(key)
    if sweep:
        case["sweep"] = sweep
    with pytest.raises(CaseError, match=re.escape(named)):
        load_case(case)


def test_the_structure_keys_in_effect_are_accepted_and_unused_defaults_dropped():
    one = load_case(_case(conductor={"degrees_of_freedom": "y", "frequencies": [1.0],
                                     "damping_ratios": [0.005]}))
    assert "axis_angle" not in one.conductor and one.conductor["damping_ratios"] == [0.005]
    default = _case(conductor={"degrees_of_freedom": "y", "frequencies": [1.0]})
    default["conductor"].pop("damping_ratios")
    assert load_case(default).conductor["damping_ratios"] == [0.0]      # trimmed default
    torsion = load_case(_without(_case(conductor={
        "degrees_of_freedom": "t", "frequencies": [1.0], "inertia": 2e-4,
        "torsion_frequency": 1.6}), "damping_ratios"))
    torsion_c = torsion.conductor
    assert "damping_ratios" not in torsion_c and "axis_angle" not in torsion_c
    # mass is not required beside the matrices; frequencies[0] is their reference f1
    matrices = load_case(_matrix_case(frequencies=[0.9]))
    assert "mass" not in matrices.conductor and "axis_angle" not in matrices.conductor
    assert build_model(matrices).structure.reference_frequency == 0.9
    # ... but [windward] takes the conductor's as its defaults: in effect there
    windward = load_case({**_matrix_case(mass=1.628, frequencies=[1.0, 1.1],
                                         damping_ratios=[0.005, 0.005]),
                          "windward": {"wake_convection": 1.0}})
    assert build_model(windward).windward.structure.mass_matrix[0, 0] == 1.628
    # without the matrices mass is required as before
    nomass = _case()
    nomass["conductor"].pop("mass")
    with pytest.raises(CaseError, match=r"\[conductor\] missing required key 'mass'"):
        load_case(nomass)
    # orientation turns the square prism (or a table)
    assert build_model(_case(conductor={"orientation": 20.0, "section": "square"})
                       ).orientation == pytest.approx(np.radians(20.0), rel=1e-15)
    # damping_ratios is in effect on a span without per-mode damping, axis_angle with xy,
    # and a swept conductor.frequency_ratio sets the span's frequency_ratio
    load_case(_span_case(SPAN, conductor={"axis_angle": 10.0}))
    load_case({**_span_case(SPAN), "sweep": {"conductor.frequency_ratio": [1.0, 1.1]}})


@pytest.mark.parametrize("case", [
    _case(conductor={"degrees_of_freedom": "y", "frequencies": [1.0]}),
    _case(conductor={"degrees_of_freedom": "t", "frequencies": [1.0], "inertia": 2e-4,
                     "torsion_frequency": 1.6}),
    _matrix_case(), _span_case(SPAN, conductor={"degrees_of_freedom": "x"})])
def test_a_validated_structure_validated_again_is_accepted(case):
    case["conductor"].pop("damping_ratios", None)
    data = dict(load_case(case).data)
    for table in ("span", "turbulence", "response", "windward"):
        if not data[table]:
            data.pop(table)
    assert load_case(data).data == load_case(case).data


def test_one_translation_uses_its_own_first_frequency_and_damping():
    """What stays in effect with one translation: frequencies[0] and damping_ratios[0]
    along the letter's own axis (K = m ω², C = 2 m ζ ω, closed form), axis_angle gone."""
    one = build_model(_case(conductor={"degrees_of_freedom": "y", "frequencies": [1.0],
                                       "damping_ratios": [0.005]})).structure
    w = 2 * np.pi * 1.0
    np.testing.assert_allclose(one.stiffness_matrix, [[1.628 * w * w]], rtol=1e-15)
    np.testing.assert_allclose(one.damping_matrix, [[2 * 1.628 * 0.005 * w]], rtol=1e-15)


# --- the force-field route: the force data give the forces, not the section -------------

FORCE_FIELD = {"route": "force-field", "force_field": "forces.nc"}


def _force_case(**conductor):
    """BASE on the force-field route, without its drag_coefficient, plus ``conductor``."""
    c = _case(map=FORCE_FIELD, conductor=conductor)
    if "drag_coefficient" not in conductor:
        c["conductor"].pop("drag_coefficient")
    return c


@pytest.mark.parametrize(("case", "label"), [
    (_case(map=FORCE_FIELD), "[conductor] drag_coefficient"),
    (_force_case(coefficients="table.csv"), "[conductor] coefficients"),
    (_force_case(coefficients="table.csv", extrapolate=True), "[conductor] coefficients"),
    (_force_case(section="square"), "[conductor] section"),
    (_force_case(section="circular"), "[conductor] section"),
    ({**_force_case(), "sweep": {"conductor.drag_coefficient": [1.0, 2.0]}},
     "[sweep] conductor.drag_coefficient"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_section_keys_are_refused_on_the_force_field_route(case, label):
    """Without [windward] the section's coefficients enter no force of the force-field
    route (accepted and ignored before; drag_coefficient was even required)."""
    with pytest.raises(CaseError) as err:
        load_case(case)
    msg = str(err.value)
    assert msg.startswith("<mapping>: ") and f"{label} has no effect" in msg, msg
    assert "route = \"force-field\"" in msg and "or remove the key" in msg, msg


def test_the_force_field_route_needs_no_section(tmp_path):
    from .reference_model import ForceData

    ForceData().write(tmp_path / "forces.nc")
    case = _force_case()
    case["map"] = {**case["map"], "force_field": str(tmp_path / "forces.nc"),
                   "x": [8.0, 12.0], "y": [-1.0, 0.5]}
    loaded = load_case(case)
    assert not {"drag_coefficient", "section", "extrapolate"} & set(loaded.conductor)
    model = build_model(loaded)
    assert model.section is None
    from wakeflutter.maps import stability_map

    ds = stability_map(case)
    assert np.isfinite(ds.critical_speed.values).any()
    assert "force-field" in ds.attrs["section"]


def test_with_a_windward_conductor_the_section_acts_on_the_force_field_route(tmp_path):
    """The windward conductor's free-stream forces are the section's: its drag changes
    the coupled system's onset (so drag_coefficient is required and accepted there)."""
    from wakeflutter.maps import stability_map

    from .reference_model import ForceData

    ForceData().write(tmp_path / "forces.nc")
    windward = {"mass": 1.628, "coupling_stiffness": [50.0, 50.0]}

    def case(cd):
        c = _force_case(drag_coefficient=cd)
        c["map"] = {**c["map"], "force_field": str(tmp_path / "forces.nc"), "x": [8.0],
                    "y": [-1.0, 0.5], "speed_max": 80.0}
        c["windward"] = windward
        return c

    with pytest.raises(CaseError, match="missing 'drag_coefficient'"):
        load_case({k: v for k, v in case(1.0).items() if k != "conductor"} | {
            "conductor": {k: v for k, v in case(1.0)["conductor"].items()
                          if k != "drag_coefficient"}})
    a, b = (stability_map(case(cd)).critical_speed.values for cd in (1.0, 3.0))
    assert np.isfinite(a).any() and not np.array_equal(a, b, equal_nan=True)
