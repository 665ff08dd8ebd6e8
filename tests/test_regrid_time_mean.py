"""A time mean of regridded snapshots keeps the regridding's attributes (session 9): the
mean written by ``field import SEQ --time-mean`` of scattered clouds said
``regridded_from_points`` but dropped the method and the held-out error that `field
info` reports, so the mean field looked exact. The reference is each snapshot read on
its own (``read_field``), pooled here by hand."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from wakeflutter.cli.main import main
from wakeflutter.io.fields import read_field

from .test_regrid_accuracy import random_cloud


@pytest.mark.timeout(300)
def test_time_mean_of_scattered_snapshots_carries_the_regrid_error(tmp_path, capsys):
    x, y, px, py = random_cloud(3000)
    paths = []
    for k, scale in enumerate((1.0, 1.02, 0.97)):      # three different snapshots
        p = tmp_path / f"snap_{k}.csv"
        pd.DataFrame({"x": x, "y": y, "u": px * scale, "v": py * scale}).to_csv(p,
                                                                               index=False)
        paths.append(p)
    out = tmp_path / "mean.nc"
    code = main(["field", "import", str(tmp_path / "snap_*.csv"), "--time-mean",
                 "--sampling-interval", "0.01", "--length-unit", "D",
                 "--reference-speed", "1", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    one = [read_field(p, length_unit="D", reference_speed=1.0).attrs for p in paths]
    with xr.open_dataset(out) as ds:
        a = dict(ds.attrs)
    assert a["regridded_from_points"] == 3000
    assert a["regrid_method"] == one[0]["regrid_method"]
    n = [o["regrid_error_samples"] for o in one]
    assert a["regrid_error_samples"] == sum(n) > 0
    pooled = math.sqrt(sum(k * o["regrid_error_rms"] ** 2 for k, o in zip(n, one,
                                                                          strict=True))
                       / sum(n))
    assert a["regrid_error_rms"] == pytest.approx(pooled, rel=1e-12)
    assert a["regrid_error_max"] == max(o["regrid_error_max"] for o in one)
    assert "3 snapshots" in a["regrid_error_of"]
    # what field info prints of the mean file: its held-out error, not "not estimated"
    capsys.readouterr()
    assert main(["field", "info", str(out)]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines()
                if ln.startswith("regridded"))
    assert "held-out" in line and f"{a['regrid_error_rms']:.2g}" in line
    assert np.isfinite(a["regrid_error_rms"])


@pytest.mark.timeout(300)
def test_a_lazily_read_series_says_its_regrid_error_is_the_first_snapshots(tmp_path):
    # read lazily only the first snapshot is regridded up front, and its error was
    # labelled "the 1 snapshots pooled" for a series of 3
    pytest.importorskip("dask")
    from wakeflutter.io.sequence import read_sequence

    x, y, px, py = random_cloud(1500)
    for k, scale in enumerate((1.0, 1.02, 0.97)):
        pd.DataFrame({"x": x, "y": y, "u": px * scale, "v": py * scale}).to_csv(
            tmp_path / f"snap_{k}.csv", index=False)
    ds = read_sequence(str(tmp_path / "snap_*.csv"), sampling_interval=0.01, lazy=True,
                       length_unit="D", reference_speed=1.0)
    first = read_field(tmp_path / "snap_0.csv", length_unit="D", reference_speed=1.0).attrs
    assert ds.attrs["regrid_error_rms"] == pytest.approx(first["regrid_error_rms"],
                                                         rel=1e-12)
    assert "first snapshot only" in ds.attrs["regrid_error_of"]
    assert "of 3" in ds.attrs["regrid_error_of"]
