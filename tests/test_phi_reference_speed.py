"""``reference_speed`` given for a field that is already φ is refused, not ignored.

A case giving ``reference_speed = 6`` for a canonical netCDF that records its own 12 m/s
mapped the 12 m/s field without a word (the key had no effect); so did one giving 12 for
a φ file that records none.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import wakeflutter as wf
from wakeflutter.errors import FieldError
from wakeflutter.maps import stability_map

from .helpers import drake_case

ROOT = Path(__file__).parents[1]
REF = xr.load_dataset(ROOT / "data" / "cylinder_wake_re100.nc")


def _canonical(path: Path, reference_speed) -> Path:
    ds = REF[["phi_x", "phi_y"]].copy()
    ds.attrs = {"diameter": 0.0281}
    if reference_speed is not None:
        ds.attrs["reference_speed"] = reference_speed
    ds.to_netcdf(path)
    return path


def test_a_reference_speed_other_than_the_files_own_is_refused(tmp_path):
    path = _canonical(tmp_path / "w.nc", 12.0)
    with pytest.raises(FieldError) as info:
        wf.read_field(path, reference_speed=6.0)
    msg = str(info.value)
    assert str(path) in msg and "already phi" in msg and "6.0 has no effect" in msg
    assert "own reference speed is 12 m s-1" in msg
    with pytest.raises(FieldError, match="'auto' has no effect"):
        wf.read_field(path, reference_speed="auto")
    same = wf.read_field(path, reference_speed=12.0)        # the file's own: no conflict
    alone = wf.read_field(path)
    assert same.attrs["reference_speed"] == alone.attrs["reference_speed"] == 12.0
    np.testing.assert_array_equal(alone.phi_x, REF.phi_x)


def test_a_reference_speed_for_a_phi_file_without_one_is_refused(tmp_path):
    path = _canonical(tmp_path / "w.nc", None)
    with pytest.raises(FieldError, match="records no reference speed"):
        wf.read_field(path, reference_speed=12.0)


def test_the_case_key_is_refused_for_a_phi_file(tmp_path):
    path = _canonical(tmp_path / "w.nc", 12.0)
    case = drake_case(nx=3, ny=3, x=(5, 10), y=(-1, 1))
    case["field"] = {"file": str(path), "reference_speed": 6.0}
    with pytest.raises(FieldError, match="own reference speed is 12"):
        stability_map(case)
    del case["field"]["reference_speed"]
    assert stability_map(case).sizes["x"] == 3
