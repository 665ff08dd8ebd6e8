"""``response --speeds 6 4 4`` wrote the speed coordinate unsorted and repeated: a
repeated speed is a usage error naming it, and the speeds are sorted."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from wakeflutter.cli.main import main

CASE = Path(__file__).resolve().parents[1] / "examples" / "subspan.toml"


def test_repeated_speeds_are_a_usage_error(tmp_path, capsys):
    out = tmp_path / "r.nc"
    code = main(["response", str(CASE), "--x", "6", "--y", "-0.5", "--speeds", "6", "4", "4",
                 "-o", str(out), "--no-progress"])
    assert code == 2
    assert "4 m s-1 given twice" in capsys.readouterr().err
    assert not out.exists()


def test_speeds_are_sorted(tmp_path):
    out = tmp_path / "r.nc"
    assert main(["response", str(CASE), "--x", "6", "--y", "-0.5", "--speeds", "6", "4",
                 "-o", str(out), "--no-progress"]) == 0
    with xr.open_dataset(out) as ds:
        np.testing.assert_array_equal(ds["speed"].values, [4.0, 6.0])
