"""A [sweep] of a key that cannot change a stability map is refused.

A map sweep of ``turbulence.intensity_u``, ``response.frequencies`` (tables the map never
reads) or ``response.z`` without ``[span]`` gave identical slices on a new dimension,
exit 0, while ``[response] z`` without ``[span]``, not swept, was refused as "no effect".
"""

from __future__ import annotations

import pytest

from wakeflutter.case import load_case
from wakeflutter.errors import CaseError
from wakeflutter.maps import stability_map

from .helpers import drake_case


def _case(sweep, **tables):
    case = drake_case(nx=3, ny=3, x=(6, 10), y=(-1, 1))
    case.update(tables)
    case["sweep"] = sweep
    return case


TURBULENCE = {"spectrum": "von-karman", "intensity_u": 0.1, "intensity_v": 0.05,
              "length_scale": 40.0}


@pytest.mark.parametrize("sweep, tables, expect", [
    ({"turbulence.intensity_u": [0.1, 0.2]}, {"turbulence": TURBULENCE,
                                              "response": {"speeds": [3.0, 5.0]}},
     r"\[sweep\] turbulence\.intensity_u has no effect on a stability map"),
    ({"response.frequencies": [1000, 2000]}, {},
     r"\[sweep\] response\.frequencies has no effect on a stability map"),
    ({"response.frequency_max": [10.0, 20.0]}, {"response": {"frequencies": 1000}},
     r"\[sweep\] response\.frequency_max has no effect"),
])
def test_a_map_sweep_of_a_table_the_map_never_reads_is_refused(sweep, tables, expect):
    with pytest.raises(CaseError, match=expect):
        stability_map(_case(sweep, **tables))


@pytest.mark.parametrize("tables", [{}, {"response": {"speeds": [3.0]}}])
def test_a_swept_response_z_without_span_is_refused_as_when_given(tables):
    """The no-effect rule of ``[response] z`` holds for the swept key too, with or
    without a [response] table (it was skipped when the table was absent)."""
    with pytest.raises(CaseError, match=r"\[sweep\] response\.z has no effect without "
                                        r"\[span\]"):
        load_case(_case({"response.z": [0.1, 0.2]}, **tables))
    given = drake_case()
    given["response"] = {"z": 0.1}
    with pytest.raises(CaseError, match=r"\[response\] z has no effect without \[span\]"):
        load_case(given)


def test_a_swept_coherence_decay_without_span_is_refused():
    with pytest.raises(CaseError, match=r"\[sweep\] turbulence\.coherence_decay_u has no "
                                        r"effect without \[span\]"):
        load_case(_case({"turbulence.coherence_decay_u": [5.0, 10.0]}))


def test_a_sweep_of_a_key_the_map_reads_still_runs():
    ds = stability_map(_case({"conductor.damping_ratio": [0.005, 0.02]}))
    assert ds.sizes["damping_ratio"] == 2
