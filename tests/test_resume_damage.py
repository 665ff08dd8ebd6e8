"""--resume over a damaged part file is refused before anything is computed or published.

A truncated classic-netCDF part reads back zeros past its end: the resume published
deflections of 0 D at unstable positions (a static sweep) and `stable` = 0,
`critical_speed` = 0 everywhere (a response map), exit 0, because only the done rows'
`instability`/`no_data_reason` were checked against the "not done" fill. Now the state
records the part's size and a digest of every chunk's slab as written."""

from __future__ import annotations

import os

import numpy as np
import pytest

from wakeflutter.errors import DataError
from wakeflutter.runner import run_map, run_response_map

from .helpers import drake_case
from .test_response_map import SPEEDS, turbulent


def _static_sweep():
    case = drake_case("resume damage", nx=11, ny=9, x=(4, 24))
    case["map"]["static_equilibrium"] = True
    case["sweep"] = {"field.k1": [0.2, 0.25], "conductor.axis_angle": [0.0, 10.0]}
    return case


def _truncate(path, keep):
    size = path.stat().st_size
    with open(path, "r+b") as fh:
        fh.truncate(int(size * keep))


@pytest.mark.parametrize("damage", ["truncated", "slab-overwritten"])
def test_a_damaged_sweep_part_is_refused(tmp_path, damage):
    case = _static_sweep()
    out = tmp_path / "s.nc"
    assert run_map(case, out, chunk_size=20, stop_after=6) is None
    part = tmp_path / ".s.nc.part"
    if damage == "truncated":
        _truncate(part, 0.5)
        words = "bytes"
    else:
        # the same size, the values of a done chunk changed (a deflection zeroed)
        import netCDF4
        with netCDF4.Dataset(part, "r+") as nc:
            var = nc.variables["deflected_x"]
            var[0, 0, :] = np.zeros(var.shape[-1])
        words = "does not hold what was written"
    with pytest.raises(DataError, match=words):
        run_map(case, out, chunk_size=20, resume=True)
    assert not out.exists()


def test_an_undamaged_resume_still_gives_the_uninterrupted_bits(tmp_path):
    case = _static_sweep()
    full = run_map(case, tmp_path / "full.nc", chunk_size=20)
    assert run_map(case, tmp_path / "s.nc", chunk_size=20, stop_after=6) is None
    resumed = run_map(case, tmp_path / "s.nc", chunk_size=20, resume=True)
    for name in full.data_vars:
        np.testing.assert_array_equal(full[name].values, resumed[name].values, err_msg=name)


def test_a_truncated_response_map_part_is_refused(tmp_path):
    c = turbulent()
    out = tmp_path / "rms.nc"
    assert run_response_map(c, out, SPEEDS, chunk_size=4, stop_after=2) is None
    _truncate(tmp_path / ".rms.nc.part", 0.3)
    with pytest.raises(DataError, match="bytes"):
        run_response_map(c, out, SPEEDS, chunk_size=4, resume=True)
    assert not out.exists()
    assert os.path.exists(tmp_path / ".rms.nc.part")      # left for the user to look at
