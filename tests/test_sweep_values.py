"""Sweep values and grid axes that were accepted and silently mis-used (the third attack):
a swept value given twice (two map slices with one coordinate label: a selection returns
both), swept numbers out of order (zigzag design curves), and ``{ start, stop, num = 1 }``,
which ignored ``stop``. Each is refused naming the key and the value."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from wakeflutter.case import load_case
from wakeflutter.errors import CaseError

BASE = {
    "conductor": {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
                  "damping_ratios": [0.005, 0.005], "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
    "map": {"speed_max": 60.0, "x": {"start": 5, "stop": 10, "num": 3},
            "y": {"start": -1, "stop": 1, "num": 3}},
}


def _case(sweep=None, **map_keys):
    c = copy.deepcopy(BASE)
    c["map"].update(map_keys)
    if sweep:
        c["sweep"] = sweep
    return c


@pytest.mark.parametrize(("sweep", "named"), [
    ({"conductor.axis_angle": [0.0, 10.0, 0.0]}, "the value 0.0 is given twice"),
    ({"conductor.damping_ratio": [0.01, 0.01]}, "the value 0.01 is given twice"),
    ({"map.static_equilibrium": [False, False]}, "the value False is given twice"),
    ({"conductor.axis_angle": [20.0, 0.0, 10.0]}, "values must increase; got 20 then 0"),
    ({"conductor.mass": [2.0, 1.0]}, "values must increase; got 2 then 1"),
])
def test_repeated_or_unsorted_sweep_values_are_refused(sweep, named):
    with pytest.raises(CaseError, match=r"\[sweep\] " + list(sweep)[0].replace(".", r"\.")
                       + ".*" + named.replace("(", r"\(")):
        load_case(_case(sweep))


def test_increasing_sweeps_and_switches_either_way_are_accepted():
    case = load_case(_case({"conductor.axis_angle": [0.0, 10.0, 20.0],
                            "map.static_equilibrium": [True, False]}))
    assert case["sweep"]["conductor.axis_angle"] == [0.0, 10.0, 20.0]


@pytest.mark.parametrize("axis", ["x", "y"])
def test_num_1_with_a_different_stop_is_refused(axis):
    with pytest.raises(CaseError, match=rf"\[map\] {axis}: num = 1 is the single position "
                                        r"start = 5; stop = 9 would be ignored"):
        load_case(_case(**{axis: {"start": 5, "stop": 9, "num": 1}}))
    # one position written as such stays what it was
    one = load_case(_case(**{axis: {"start": 5, "stop": 5, "num": 1}}))
    assert one["map"][axis] == {"start": 5.0, "stop": 5.0, "num": 1}


def test_response_speeds_num_1_with_a_different_stop_is_refused():
    case = _case()
    case["turbulence"] = {"intensity_u": 0.1, "intensity_v": 0.05, "length_scale": 40.0}
    case["response"] = {"speeds": {"start": 10.0, "stop": 20.0, "num": 1}}
    with pytest.raises(CaseError, match=r"\[response\] speeds: num = 1 .* stop = 20 would "
                                        r"be ignored"):
        load_case(case)
    case["response"]["speeds"] = {"start": 10.0, "stop": 20.0, "num": 3}
    assert np.isclose(load_case(case)["response"]["speeds"]["stop"], 20.0)
