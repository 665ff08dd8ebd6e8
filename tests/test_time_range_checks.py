"""``--time-range`` T0 > T1 is a usage error, and a range leaving too few snapshots for
the Welch averaging the docs promise (at least 7 segments) warns."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from wakeflutter.cli.main import main
from wakeflutter.errors import FieldError
from wakeflutter.io.sequence import read_sequence
from wakeflutter.io.statistics import import_sequence


def _series(path: Path, n: int, dt: float = 0.01) -> Path:
    """n snapshots of a Gaussian wake (mm grid, V0 = 12 m/s) with a shedding-like v."""
    x = np.linspace(100.0, 800.0, 8)
    y = np.linspace(-120.0, 120.0, 7)
    t = np.arange(n) * dt
    u = 12.0 * (1 - 0.3 * np.exp(-(y[:, None] / 40.0) ** 2)) + 0 * x
    u = np.broadcast_to(u, (n, *u.shape)).copy()
    v = 0.5 * np.sin(2 * np.pi * 17.0 * t)[:, None, None] * np.exp(-(y[:, None] / 40.0) ** 2)
    v = np.broadcast_to(v, u.shape).copy()
    xr.Dataset({"u": (("time", "y", "x"), u, {"units": "m s-1"}),
                "v": (("time", "y", "x"), v, {"units": "m s-1"})},
               coords={"time": ("time", t, {"units": "s"}), "x": ("x", x, {"units": "mm"}),
                       "y": ("y", y, {"units": "mm"})}).to_netcdf(path)
    return path


OPTS = {"diameter": 0.0281, "reference_speed": 12.0}


def test_a_reversed_time_range_is_a_usage_error(tmp_path, capsys):
    src = _series(tmp_path / "s.nc", 40)
    code = main(["field", "import", str(src), "-o", str(tmp_path / "o.nc"), "--time-mean",
                 "--diameter", "0.0281", "--reference-speed", "12", "--time-range", "0.3",
                 "0.1"])
    assert code == 2
    assert "T0 must be below T1" in capsys.readouterr().err
    assert not (tmp_path / "o.nc").exists()
    with pytest.raises(FieldError, match="t0 must be below t1"):
        read_sequence(src, time_range=(0.3, 0.1), **OPTS)


def test_too_few_snapshots_for_seven_welch_segments_warn(tmp_path):
    src = _series(tmp_path / "s.nc", 100)
    # 0 … 0.2 s: 21 snapshots; default segment 16 with overlap 8: 1 + (21 - 16) // 8 = 1
    with pytest.warns(UserWarning, match=r"only 1 Welch segment\(s\) of 16 samples \(21 "
                                         r"snapshots\).*at least 64 snapshots"):
        ds = import_sequence(src, time_range=(0.0, 0.2), **OPTS)
    assert int(ds.attrs["statistics_segments"]) == 1
    # 64 snapshots: 1 + (64 - 16) // 8 = 7 segments, no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = import_sequence(src, time_range=(0.0, 0.635), **OPTS)
    assert int(ds.attrs["statistics_segments"]) == 7
