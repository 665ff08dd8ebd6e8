"""scripts/laminar_wake_confidence.py, the field-confidence study of the laminar default
wake (data/README.md): its window import and comparison helpers against closed forms of a
synthetic series (a steady field, a drift linear in time and a harmonic of a whole number
of periods in each half)."""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import laminar_wake_confidence as lwc  # noqa: E402

PERIOD = 5.0        # [D/U]: 27 whole periods in each half of t = 70…340 sampled every 0.2
DRIFT = 1e-3        # [1 per D/U]: du/dt of the drift


def _steady(x, y):
    return 1.0 - 0.6 * np.exp(-y**2) * np.exp(-(x - 2.0) / 5.0), 0.05 * y * np.exp(-y**2)


def _write_series(path: Path) -> None:
    """u, v [m s-1] on (time, y, x) as openfoam_wake.py's collect_series writes them, on a
    cloud wider than the study's x = 2…25, y = −4…4 D, from t = 60 (before the window,
    with a spin-up value the window must leave out) to 340 every 0.2."""
    t = np.round(np.arange(60.0, 340.0 + 1e-9, 0.2), 6)
    x = np.round(np.arange(1.7, 2.65, 0.1), 6)
    y = np.round(np.arange(-4.3, 4.35, 0.1), 6)
    gx, gy = np.meshgrid(x, y)
    u0, v0 = _steady(gx, gy)
    tt = t[:, None, None]
    u = u0 + DRIFT * (tt - 205.0) + 0.3 * np.sin(2 * np.pi * tt / PERIOD + gx)
    v = v0 + 0.4 * np.cos(2 * np.pi * tt / PERIOD + gx) * np.exp(-gy**2)
    u = np.where(tt < 70.0 - 1e-9, 5.0, u)
    ds = xr.Dataset({"u": (("time", "y", "x"), u.astype(np.float32), {"units": "m s-1"}),
                     "v": (("time", "y", "x"), v.astype(np.float32), {"units": "m s-1"})},
                    coords={"time": ("time", t, {"units": "s"}), "y": ("y", y, {"units": "m"}),
                            "x": ("x", x, {"units": "m"})})
    ds.to_netcdf(path)


def test_window_mean_and_halves_of_a_synthetic_series(tmp_path):
    """Over t = 70…340 (1351 snapshots: 54 whole periods and the end point t = 340) the
    drift's mean is zero and the harmonic leaves only the end point's value over 1351:
    the mean is the steady field plus 0.3 sin(x)/1351 in u (0.4 cos(x) e^−y²/1351 in v);
    the halves (snapshots 1–675 and 676–1350: 27 whole periods each, mean times 137.4 and
    272.4) are the steady field plus DRIFT (t̄ − 205): −0.0676 and +0.0674. Tolerance
    1e-5: the float32 storage of values near 1 (6e-8) averaged over 1351 snapshots and the
    harmonic's sum over whole periods, zero only in exact arithmetic."""
    series = tmp_path / "series.nc"
    _write_series(series)
    ds = lwc.window_field(series, tmp_path / "w.nc", spectra=False)
    assert ds.attrs["statistics_snapshots"] == 1351
    np.testing.assert_allclose(ds.x, np.round(np.arange(2.0, 2.65, 0.1), 6), atol=1e-9)
    np.testing.assert_allclose(ds.y, np.round(np.arange(-4.0, 4.05, 0.1), 6), atol=1e-9)
    gx, gy = np.meshgrid(ds.x.values, ds.y.values)
    u0, v0 = _steady(gx, gy)
    end_u, end_v = 0.3 * np.sin(gx), 0.4 * np.cos(gx) * np.exp(-gy**2)
    np.testing.assert_allclose(ds.phi_x, u0 + end_u / 1351, atol=1e-5)
    np.testing.assert_allclose(ds.phi_y, v0 + end_v / 1351, atol=1e-5)
    np.testing.assert_allclose(ds.phi_x_half1, u0 + DRIFT * (137.4 - 205.0), atol=1e-5)
    np.testing.assert_allclose(ds.phi_x_half2, u0 + DRIFT * (272.4 - 205.0), atol=1e-5)
    np.testing.assert_allclose(ds.phi_y_half1, v0, atol=1e-5)
    halves = [ds.assign(phi_x=ds[f"phi_x_half{k}"], phi_y=ds[f"phi_y_half{k}"])
              for k in (1, 2)]
    d = lwc.max_difference(*halves)
    assert d["phi_x"]["max"] == pytest.approx(DRIFT * 135.0, abs=2e-5)
    assert d["phi_y"]["max"] < 2e-5
    # a later window: its own halves
    later = lwc.window_field(series, None, (205.0, 340.0), spectra=False)
    assert later.attrs["statistics_snapshots"] == 676
    np.testing.assert_allclose(later.phi_x, u0 + DRIFT * 67.5 + end_u / 676, atol=1e-5)


def test_openfoam_csv_sample_on_its_grid_and_the_differences(tmp_path):
    """An OpenFOAM CSV sample (x,y,z,UMean_0,UMean_1,UMean_2, rows x fastest) of a known
    field is read back on its grid; a bump of 0.01 at one node is found there, with the
    rms 0.01/√N."""
    x = np.round(np.arange(2.0, 3.01, 0.1), 6)
    y = np.round(np.arange(-1.0, 1.01, 0.1), 6)
    gx, gy = np.meshgrid(x, y)
    u0, v0 = _steady(gx, gy)
    frame = pd.DataFrame({"x": gx.ravel(), "y": gy.ravel(), "z": 0.5, "UMean_0": u0.ravel(),
                          "UMean_1": v0.ravel(), "UMean_2": 0.0})
    frame.to_csv(tmp_path / "s.csv", index=False, float_format="%.8g")
    ds = lwc.sample_grid(tmp_path / "s.csv")
    np.testing.assert_allclose(ds.phi_x, u0, rtol=1e-7)
    np.testing.assert_allclose(ds.phi_y, v0, rtol=1e-7, atol=1e-12)
    bumped = ds.copy(deep=True)
    bumped["phi_y"][5, 7] += 0.01
    d = lwc.max_difference(bumped, ds)
    assert d["phi_x"]["max"] == 0.0
    assert d["phi_y"]["max"] == pytest.approx(0.01, rel=1e-9)
    assert d["phi_y"]["at"] == pytest.approx([x[7], y[5]])
    assert d["phi_y"]["rms"] == pytest.approx(0.01 / np.sqrt(x.size * y.size), rel=1e-9)
    assert d["phi_y"]["nodes"] == x.size * y.size
    # grids equal to rounding only are compared node by node
    shifted = ds.assign_coords(x=ds.x + 1e-12, y=ds.y - 1e-12)
    assert lwc.max_difference(bumped, shifted)["phi_y"]["nodes"] == x.size * y.size
    # x_min leaves the bump out
    assert lwc.max_difference(bumped, ds, x_min=2.8)["phi_y"]["max"] == 0.0


def test_shedding_period_and_a_window_of_whole_periods(tmp_path):
    """The synthetic v′ has period 5 D/U: its upward zero crossings are 5 apart (sampled
    25 times a period, every crossing's interpolation error is the same and cancels in
    the spacing); within t = 70…333 the longest window of two equal halves of whole
    periods is the 1300 snapshots t = 70…329.8 (each standing for 0.2 D/U: 2 × 26
    periods), whose halves then carry no harmonic: each is the steady field plus the
    drift at its mean time (snapshots 1–650, 651–1300: t̄ = 134.9, 264.9). (The script's
    own estimate before session 9 ended at 330, one snapshot more.)"""
    series = tmp_path / "series.nc"
    _write_series(series)
    assert lwc.shedding_period(series, at=(2.0, 0.0)) == pytest.approx(PERIOD, rel=1e-6)
    t0, t1 = lwc.whole_periods(series, (70.0, 333.0), at=(2.0, 0.0))
    assert (t0, t1) == pytest.approx((70.0, 329.8), abs=1e-9)
    ds = lwc.window_field(series, None, (t0, t1), spectra=False)
    gx, gy = np.meshgrid(ds.x.values, ds.y.values)
    u0, _ = _steady(gx, gy)
    np.testing.assert_allclose(ds.phi_x_half1, u0 + DRIFT * (134.9 - 205.0), atol=1e-5)
    np.testing.assert_allclose(ds.phi_x_half2, u0 + DRIFT * (264.9 - 205.0), atol=1e-5)
