"""Units stated per column must agree with each other and with ``length_unit``.

A careless user's header ``x [mm];y [m]`` was read with both columns in mm (y a thousand
times off), ``x [MM]`` with ``--length-unit m`` was read as m although the same header
without the option is refused as an unknown unit. Both are refused now, naming the
columns and the units found.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from wakeflutter import read_field
from wakeflutter.cli.main import main
from wakeflutter.errors import FieldError
from wakeflutter.io.sequence import read_sequence

DATA = Path(__file__).resolve().parents[1] / "data"
PIV = DATA / "piv_wake_mm.csv"
HEADER = "x [mm];y [mm];u [m/s];v [m/s]"
OPTS = {"diameter": 0.0281, "origin": (100.0, -50.0), "reference_speed": 12.0}


def _with_header(tmp_path: Path, header: str) -> Path:
    text = PIV.read_text(encoding="utf-8")
    assert HEADER in text
    out = tmp_path / "hdr.csv"
    out.write_text(text.replace(HEADER, header), encoding="utf-8")
    return out


@pytest.mark.parametrize("header, found", [
    ("x [mm];y [m];u [m/s];v [m/s]", r"x in 'mm', y in 'm'"),
    ("x [m];y [mm];u [m/s];v [m/s]", r"x in 'm', y in 'mm'"),
    ("x [mm];y [mm];u [m/s];v [mm/s]", r"u in 'm/s', v in 'mm/s'"),
    ("x [mm];y [mm];u [mm/s];v [m/s]", r"u in 'mm/s', v in 'm/s'"),
])
def test_mixed_units_in_a_csv_header_are_refused(tmp_path, header, found):
    src = _with_header(tmp_path, header)
    with pytest.raises(FieldError, match=found):
        read_field(src, **OPTS)
    assert main(["field", "info", str(src), "--diameter", "0.0281", "--origin", "100", "-50",
                 "--reference-speed", "12"]) == 1


def test_two_spellings_of_one_unit_agree(tmp_path):
    """``m s-1`` and ``m/s``, ``mm`` and ``millimetre`` are the same unit: read exactly as
    the file with one spelling (the reference)."""
    ref = read_field(PIV, **OPTS)
    got = read_field(_with_header(tmp_path, "x [mm];y [millimetre];u [m s-1];v [m/s]"),
                     **OPTS)
    np.testing.assert_array_equal(got.phi_x.values, ref.phi_x.values)
    np.testing.assert_array_equal(got.y.values, ref.y.values)


# MM (ambiguous) and millimetres (accepted): tests/test_ambiguous_inputs.py
@pytest.mark.parametrize("unit", ["inch", "px", "µm"])
@pytest.mark.parametrize("option", ["m", "mm"])
def test_an_unknown_header_unit_is_not_overridden_by_length_unit(tmp_path, unit, option):
    src = _with_header(tmp_path, f"x [{unit}];y [{unit}];u [m/s];v [m/s]")
    with pytest.raises(FieldError, match=rf"coordinates in '{unit}' \(x, y\).*not known"):
        read_field(src, length_unit=option, **OPTS)
    with pytest.raises(FieldError, match=rf"unknown length unit '{unit}'"):
        read_field(src, **OPTS)
    assert main(["field", "info", str(src), "--length-unit", option, "--diameter", "0.0281",
                 "--origin", "100", "-50", "--reference-speed", "12"]) == 1


def _netcdf(path: Path, x_units="mm", y_units="mm", u_units="m s-1", v_units="m s-1",
            times=None) -> Path:
    """A Gaussian wake of a 28.1 mm body at the origin on a grid in mm, V0 = 12 m/s."""
    x = np.linspace(100.0, 800.0, 15)
    y = np.linspace(-120.0, 120.0, 13)
    u = 12.0 * (1 - 0.3 * np.exp(-(y[:, None] / 40.0) ** 2)) + 0 * x
    v = 0.0 * u
    dims = ("y", "x")
    if times is not None:
        u, v, dims = np.stack([u] * len(times)), np.stack([v] * len(times)), ("time", *dims)
    ds = xr.Dataset({"u": (dims, u, {"units": u_units}), "v": (dims, v, {"units": v_units})},
                    coords={"x": ("x", x, {"units": x_units}),
                            "y": ("y", y, {"units": y_units})})
    if times is not None:
        ds = ds.assign_coords(time=("time", np.asarray(times, float), {"units": "s"}))
    ds.to_netcdf(path)
    return path


def test_mixed_units_in_a_netcdf_are_refused(tmp_path):
    ok = read_field(_netcdf(tmp_path / "ok.nc"), diameter=0.0281, reference_speed=12.0)
    # the reference: 800 mm / 28.1 mm
    assert float(ok.x[-1]) == pytest.approx(800.0 / 28.1, rel=1e-12)
    src = _netcdf(tmp_path / "xy.nc", y_units="m")
    with pytest.raises(FieldError, match=r"length units .*x in 'mm', y in 'm'"):
        read_field(src, diameter=0.0281, reference_speed=12.0)
    with pytest.raises(FieldError, match=r"x in 'mm', y in 'm'"):
        read_field(src, diameter=0.0281, reference_speed=12.0, length_unit="m")
    with pytest.raises(FieldError, match=r"velocity units .*u in 'm s-1', v in 'mm/s'"):
        read_field(_netcdf(tmp_path / "uv.nc", v_units="mm/s"), diameter=0.0281,
                   reference_speed=12.0)


def test_mixed_units_in_a_netcdf_time_series_are_refused(tmp_path):
    ok = read_sequence(_netcdf(tmp_path / "ok.nc", times=[0, 1, 2]), diameter=0.0281,
                       reference_speed=12.0)
    assert ok.sizes["time"] == 3
    with pytest.raises(FieldError, match=r"x in 'mm', y in 'm'"):
        read_sequence(_netcdf(tmp_path / "xy.nc", y_units="m", times=[0, 1, 2]),
                      diameter=0.0281, reference_speed=12.0)
    # the file's own unit against a different length_unit, as for one field
    with pytest.raises(FieldError, match=r"states its coordinates in 'mm'"):
        read_sequence(_netcdf(tmp_path / "ok2.nc", times=[0, 1, 2]), diameter=0.0281,
                      reference_speed=12.0, length_unit="m")
