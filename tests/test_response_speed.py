"""The buffeting response made faster (issue #18, "What done looks like": seconds for a
section, minutes at most for a subspan map) must give the same numbers.

Regression reference: ``tests/data/response_regression.json`` holds RMS values (and, for
one position each, the response spectra) computed by the code *before* the speed-up (the
main branch at the time, commit e9f5bfc), by running this module as a script
(``python -m tests.test_response_speed``) with that version of the package on the path.
The values are not produced by the code under test; the independent reference of the
same computation is the closed-form harmonic response of tests/test_response_field.py,
which must still pass. The speed-up reorders sums (modal projection before the frequency
loop, matrix products instead of einsum, one quadrature-node inversion for all
positions), so the numbers agree to rounding: 1e-12 relative is asserted.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from wakeflutter import response

from .helpers import assert_matches_reference

DATA = Path(__file__).parent / "data" / "response_regression.json"

SUBSPAN = {
    "conductor": {"diameter": 0.0281, "mass": 1.628, "damping_ratios": [0.005, 0.005],
                  "axis_angle": 10.0, "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
    "span": {"length": 60.0, "tension": 28000.0, "modes": 3, "points": 24,
             "frequency_ratio": 1.1,
             "profile": {"z": [0.0, 0.5, 1.0], "dy": [0.0, -0.3, 0.0],
                         "interpolation": "cubic"}},
    "map": {"speed_max": 60.0},
    "turbulence": {"spectrum": "von-karman", "intensity_u": 0.10, "intensity_v": 0.05,
                   "length_scale": 40.0, "coherence_decay_u": 10.0,
                   "coherence_decay_v": 8.0},
    "response": {"z": 0.5},
}
SECTION = {
    "conductor": {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
                  "damping_ratios": [0.005, 0.005], "axis_angle": 10.0,
                  "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
    "map": {"speed_max": 60.0},
    "turbulence": {"intensity_u": 0.1, "intensity_v": 0.05, "length_scale": 60.0},
}
XS = [6.0, 11.0, 17.5]
YS = [-1.5, -0.4, 0.3]
SPEEDS = [5.0, 10.0, 20.0]
FIELD_SPEEDS = [0.15, 0.6, 3.0]


def smooth_statistics(path, scale=1.0):
    """A wake statistics file with smooth spectra (deterministic): a Gaussian v′ peak at
    n = 0.2 of relative width 0.1 on a broadband floor, a weaker u′ peak at 0.4, and a
    cross-spectrum of half the largest coherent amplitude with a phase varying in x; all
    spectra times ``scale`` (rms w′/V0 ≈ 0.05 √scale)."""
    from wakeflutter.fields import field_from_config
    from wakeflutter.io.fields import canonical_field

    gx, gy = np.linspace(4.0, 20.0, 17), np.linspace(-2.5, 2.5, 11)
    xx, yy = np.meshgrid(gx, gy)
    phi = field_from_config({"model": "gaussian-wake"}).evaluate(xx.ravel(), yy.ravel())
    ds = canonical_field(gx, gy, phi["phi_x"].reshape(xx.shape),
                         phi["phi_y"].reshape(xx.shape), diameter=1.0, reference_speed=1.0)
    n = np.linspace(0.0, 1.5, 151)
    env = np.exp(-yy**2 / 2)[None] * (1 + 0.02 * xx[None])
    peak_v = np.exp(-0.5 * ((n - 0.2) / 0.02) ** 2)[:, None, None]
    peak_u = np.exp(-0.5 * ((n - 0.4) / 0.04) ** 2)[:, None, None]
    floor = (0.02 / (1 + (n / 0.3) ** 2))[:, None, None]
    psd_v = scale * (0.05 * env * peak_v + 0.002 * floor)
    psd_u = scale * (0.01 * env * peak_u + 0.004 * floor)
    cross = 0.5 * np.sqrt(psd_u * psd_v) * np.exp(1j * 0.3 * xx[None])
    dims = ("reduced_frequency", "y", "x")
    ds = ds.assign_coords(reduced_frequency=("reduced_frequency", n, {"units": "1"}))
    ds["psd_u"] = (dims, psd_u, {"units": "1"})
    ds["psd_v"] = (dims, psd_v, {"units": "1"})
    ds["csd_uv_real"] = (dims, cross.real, {"units": "1"})
    ds["csd_uv_imag"] = (dims, cross.imag, {"units": "1"})
    ds.to_netcdf(path)
    return path


def cases(folder) -> dict:
    """The regression cases: name → (case, speeds)."""
    stats = str(smooth_statistics(Path(folder) / "smooth_stats.nc"))
    field_section = copy.deepcopy(SECTION)
    field_section["turbulence"] = {"spectrum": "field", "field": stats}
    field_span = copy.deepcopy(SUBSPAN)
    field_span["turbulence"] = {"spectrum": "field", "field": stats,
                                "coherence_decay_u": 10.0, "coherence_decay_v": 8.0}
    return {"section": (SECTION, SPEEDS), "subspan": (SUBSPAN, SPEEDS),
            "field_section": (field_section, FIELD_SPEEDS),
            "field_subspan": (field_span, FIELD_SPEEDS)}


def compute(folder) -> dict:
    """The numbers the reference stores, by the public API of the package on the path."""
    import wakeflutter as wf

    out = {}
    for name, (case, speeds) in cases(folder).items():
        m = wf.response_map(case, speeds, x=XS, y=YS)
        one = wf.buffeting_response(case, XS[0], YS[1], speeds=speeds)
        entry = {"map_rms": m["displacement_rms"].values.tolist(),
                 "rms": one["displacement_rms"].values.tolist(),
                 # every 40th frequency of the base grid (the file stays small)
                 "psd": one["displacement_psd"].values[:, ::40].tolist()}
        if "displacement_rms_along_span" in one:
            entry["along"] = one["displacement_rms_along_span"].values.tolist()
        out[name] = entry
    return out


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    # the nodes of the reference's time: no start of the log nodes below 1e-4 f_n for
    # a narrow input bandwidth (added later, response.BANDWIDTH_SHARE; it moves the
    # field subspan at 0.15 m/s by 1e-11, its coherence being resolved better, and is
    # tested against its own independent reference in tests/test_response_bandwidth.py)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(response, "BANDWIDTH_SHARE", math.inf)
        return compute(tmp_path_factory.mktemp("regression"))


@pytest.mark.parametrize("name", ["section", "subspan", "field_section", "field_subspan"])
def test_response_unchanged_by_the_speed_up(computed, name):
    # 1e-12 relative to each value (the speed-ups only reorder sums)
    assert_matches_reference(json.loads(DATA.read_text())[name], computed[name], name,
                             rtol=1e-12)


if __name__ == "__main__":      # write the reference (with the *old* code on the path)
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        values = compute(tmp)
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps(values, allow_nan=True))
    print(f"wrote {DATA} ({len(values)} cases)", file=sys.stderr)
