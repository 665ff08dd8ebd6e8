"""The field-spectra response made faster (issue #18: "minutes at most for a subspan
map") must give the same numbers on the shipped turbulent wake.

Regression reference: ``tests/data/response_wake_regression.json`` holds RMS values
(maps and one position) and response spectra computed by the code *before* this
speed-up — the main branch at commit 3a751de — by running this module as a script
(``python -m tests.test_response_wake_speed``) with that version of the package on the
path. The values are not produced by the code under test. The independent references of
the same computation (the closed-form harmonic response, the brute-force double sum of
the force spectra, Monte Carlo) are in tests/test_response_field.py and
tests/test_simulate_field.py, which must still pass. The speed-up reorders sums (the
Davenport coherence applied by a recursion along the span instead of as a matrix, all
speeds of a position in one batch), so the numbers agree to rounding: 1e-10 relative is
asserted (observed: at most 4e-15).
"""

from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path

import pytest

from wakeflutter import response

from .helpers import assert_matches_reference

ROOT = Path(__file__).parents[1]
DATA = Path(__file__).parent / "data" / "response_wake_regression.json"
WAKE = ROOT / "data" / "cylinder_wake_urans_re3e4.nc"

CONDUCTOR = {"diameter": 0.0281, "mass": 1.628, "damping_ratios": [0.005, 0.005],
             "axis_angle": 10.0, "drag_coefficient": 1.0}
FIELD = {"file": str(WAKE), "smoothing": 0.005}
SUBSPAN = {     # examples/subspan.toml in the turbulent wake, spectra of the wake
    "conductor": CONDUCTOR, "field": FIELD,
    "span": {"length": 60.0, "tension": 28000.0, "modes": 3, "points": 24,
             "frequency_ratio": 1.1,
             "profile": {"z": [0.0, 0.5, 1.0], "dy": [0.0, -0.3, 0.0],
                         "interpolation": "cubic"}},
    "map": {"speed_max": 60.0},
    "turbulence": {"spectrum": "field", "coherence_decay_u": 10.0, "coherence_decay_v": 8.0},
    "response": {"z": 0.5},
}
SECTION = {
    "conductor": {**CONDUCTOR, "frequencies": [1.0, 1.1]}, "field": FIELD,
    "map": {"speed_max": 60.0}, "turbulence": {"spectrum": "field"},
}
XS = [6.0, 11.0, 17.5, 22.0]
YS = [-1.5, -0.4, 0.3]
# the vortex resonance of the 1 Hz mode is near f D / St = 0.106 m/s (St = 0.266)
SPEEDS = [0.106, 0.5, 5.0, 20.0]


def cases() -> dict:
    """The regression cases: name → (case, speeds)."""
    same_decay = copy.deepcopy(SUBSPAN)
    same_decay["turbulence"] = {"spectrum": "field"}
    return {"section": (SECTION, SPEEDS), "subspan": (SUBSPAN, SPEEDS),
            "subspan_one_decay": (same_decay, SPEEDS[1:3])}


def compute() -> dict:
    """The numbers the reference stores, by the public API of the package on the path."""
    import wakeflutter as wf

    out = {}
    for name, (case, speeds) in cases().items():
        m = wf.response_map(case, speeds, x=XS, y=YS)
        one = wf.buffeting_response(case, XS[1], YS[1], speeds=speeds)
        entry = {"map_rms": m["displacement_rms"].values.tolist(),
                 "map_stable": m["stable"].values.tolist(),
                 "rms": one["displacement_rms"].values.tolist(),
                 # every 40th frequency of the base grid (the file stays small)
                 "psd": one["displacement_psd"].values[:, ::40].tolist()}
        if "displacement_rms_along_span" in one:
            entry["along"] = one["displacement_rms_along_span"].values.tolist()
        out[name] = entry
    # the section's default speeds: 21 speeds around each vortex resonance added
    one = wf.buffeting_response(SECTION, XS[1], YS[1])
    out["section_default_speeds"] = {"speed": one["speed"].values.tolist(),
                                     "rms": one["displacement_rms"].values.tolist()}
    return out


@pytest.fixture(scope="module")
def computed():
    # the nodes of the reference's time: no start of the log nodes below 1e-4 f_n for
    # a narrow input bandwidth (added later, response.BANDWIDTH_SHARE; it moves the
    # subspan at 0.106 m/s by 9e-10, both within 2e-10 of 16001 nodes, and is tested
    # against its own independent reference in tests/test_response_bandwidth.py)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(response, "BANDWIDTH_SHARE", math.inf)
        return compute()


@pytest.mark.parametrize("name", ["section", "subspan", "subspan_one_decay",
                                  "section_default_speeds"])
def test_field_response_unchanged_by_the_speed_up(computed, name):
    # 1e-10 relative to each value (the speed-ups only reorder sums)
    assert_matches_reference(json.loads(DATA.read_text())[name], computed[name], name,
                             rtol=1e-10)


if __name__ == "__main__":      # write the reference (with the *old* code on the path)
    values = compute()
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps(values, allow_nan=True))
    print(f"wrote {DATA} ({len(values)} cases)", file=sys.stderr)
