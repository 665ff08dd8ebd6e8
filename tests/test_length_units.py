"""Coordinates whose unit is not stated, or stated in a length, in a force field or a
netCDF field (session 9).

- A CSV force field with ``x [mm]`` was refused with "length_unit = 'D' was given",
  which nobody had given (the force-field route asks the reader for D): it is now
  read as the netCDF force field is, its millimetres divided by the study's D.
- A netCDF field whose x, y have no ``units`` attribute, next to a ``diameter``
  attribute, was read as metres: x = 10 became 356 D for D = 28.1 mm. A number in D and
  one in metres look alike, so it is an error naming the file, the variables and the
  two fixes.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from wakeflutter.cli.main import main
from wakeflutter.errors import FieldError
from wakeflutter.io.fields import open_force_field, read_field
from wakeflutter.io.statistics import import_sequence

D = 0.0281
ROOT = Path(__file__).parents[1]


def _coefficients(x, y):
    """A closed-form force field: cd = 1 − ½ e^{−y²}, cl = 0.1 y e^{−y²} (x only scales)."""
    g = np.exp(-y * y)
    return 1 - 0.5 * g * (1 + 0 * x), 0.1 * y * g


def _force_csv(path: Path, unit: str, metres_per_unit: float | None) -> Path:
    x, y = np.meshgrid(np.linspace(4, 12, 33), np.linspace(-3, 3, 49))
    cd, cl = _coefficients(x, y)
    scale = 1.0 if metres_per_unit is None else D / metres_per_unit   # D → the unit
    head = f"x [{unit}],y [{unit}]" if unit else "x,y"
    np.savetxt(path, np.column_stack([x.ravel() * scale, y.ravel() * scale, cd.ravel(),
                                      cl.ravel()]),
               delimiter=",", header=f"{head},drag_coefficient,lift_coefficient",
               comments="")
    return path


@pytest.mark.parametrize("unit, metres", [("mm", 1e-3), ("m", 1.0), ("cm", 1e-2),
                                          ("millimetres", 1e-3), ("D", None), ("", None)])
def test_csv_force_field_in_a_length_is_divided_by_the_study_diameter(tmp_path, unit,
                                                                      metres):
    # the same coefficients in every unit, against the closed form at off-grid points
    # (cubic interpolation on 0.125 D steps of a Gaussian of width 1: below 2e-4)
    field = open_force_field(_force_csv(tmp_path / "f.csv", unit, metres), D)
    xq, yq = np.array([5.3, 8.0, 10.7]), np.array([-1.1, 0.37, 2.2])
    got = field.evaluate(xq, yq)
    cd, cl = _coefficients(xq, yq)
    np.testing.assert_allclose(got["phi_x"], cd, atol=2e-4)
    np.testing.assert_allclose(got["phi_y"], cl, atol=2e-4)


def test_csv_force_field_in_an_unknown_unit_says_what_was_found(tmp_path):
    path = _force_csv(tmp_path / "f.csv", "inch", None)
    with pytest.raises(FieldError) as info:
        open_force_field(path, D)
    msg = str(info.value)
    assert str(path) in msg and "'inch'" in msg and "mm" in msg and "D" in msg
    assert "was given" not in msg and "length_unit = 'D'" not in msg


def _netcdf(path: Path, units: str | None) -> Path:
    x, y = np.linspace(4.0, 12.0, 9), np.linspace(-3.0, 3.0, 13)
    u = np.ones((y.size, x.size)) * 10.0
    coords = {"x": ("x", x, {} if units is None else {"units": units}),
              "y": ("y", y, {} if units is None else {"units": units})}
    ds = xr.Dataset({"u": (("y", "x"), u, {"units": "m s-1"}),
                     "v": (("y", "x"), 0 * u, {"units": "m s-1"})}, coords=coords,
                    attrs={"diameter": D, "reference_speed": 10.0})
    ds.to_netcdf(path)
    return path


def test_netcdf_without_coordinate_units_beside_a_diameter_is_refused(tmp_path):
    path = _netcdf(tmp_path / "w.nc", None)
    with pytest.raises(FieldError) as info:
        read_field(path)
    msg = str(info.value)
    assert str(path) in msg and "x and y" in msg and "units attribute" in msg
    assert "--length-unit" in msg and "0.0281" in msg
    with pytest.raises(FieldError, match="a diameter of 0.05 m"):
        read_field(path, diameter=0.05)


@pytest.mark.parametrize("attribute, option", [(True, None), (False, D), (True, D)])
def test_netcdf_series_without_coordinate_units_beside_a_diameter_is_refused(
        tmp_path, attribute, option):
    # the time-series reader (field import --time-mean) read such x, y as metres, exit 0
    x, y, t = np.linspace(4.0, 12.0, 9), np.linspace(-3.0, 3.0, 13), np.arange(6.0)
    u = np.ones((t.size, y.size, x.size)) * 10.0
    ds = xr.Dataset({"u": (("time", "y", "x"), u, {"units": "m s-1"}),
                     "v": (("time", "y", "x"), 0 * u, {"units": "m s-1"})},
                    coords={"time": ("time", t, {"units": "s"}), "x": x, "y": y},
                    attrs={"diameter": D} if attribute else {})
    path = tmp_path / "series.nc"
    ds.to_netcdf(path)
    with pytest.raises(FieldError) as info:
        import_sequence(path, None, diameter=option, reference_speed=10.0, spectra=False)
    msg = str(info.value)
    assert str(path) in msg and "units attribute" in msg and "--length-unit" in msg
    # stated in D it reads, x = 4..12 D
    mean = import_sequence(path, None, diameter=option, reference_speed=10.0, spectra=False,
                           length_unit="D")
    assert math.isclose(float(mean["x"].max()), 12.0, rel_tol=1e-12)


@pytest.mark.parametrize("units, option, x_max", [
    ("1", None, 12.0), ("D", None, 12.0), (None, "D", 12.0),
    (None, "m", 12.0 / D), ("m", None, 12.0 / D), ("mm", None, 12e-3 / D)])
def test_netcdf_coordinates_read_in_the_unit_they_state(tmp_path, units, option, x_max):
    ds = read_field(_netcdf(tmp_path / "w.nc", units), length_unit=option)
    assert math.isclose(float(ds["x"].max()), x_max, rel_tol=1e-12)


@pytest.mark.parametrize("name", ["cylinder_wake_re100.nc", "cylinder_wake_urans_re3e4.nc"])
def test_shipped_fields_still_read(name):
    # their x, y state units = "1" (D) next to diameter = 1
    ds = read_field(ROOT / "data" / name)
    assert float(ds["x"].max()) < 100 and np.isfinite(ds["phi_x"]).any()


def _force_nc(path: Path, metres_per_unit: float | None, diameter: float | None,
              own: bool = True) -> Path:
    """The closed-form coefficients on a netCDF grid: in D (``units`` '1'), or in a length
    unit of ``metres_per_unit`` m with the positions x D of a body of ``diameter`` [m]
    (with ``own``, stated as the file's ``diameter`` attribute)."""
    x, y = np.linspace(4, 12, 33), np.linspace(-3, 3, 49)
    cd, cl = _coefficients(*np.meshgrid(x, y))
    scale = 1.0 if metres_per_unit is None else diameter / metres_per_unit
    unit = "1" if metres_per_unit is None else {1e-3: "mm", 1.0: "m"}[metres_per_unit]
    ds = xr.Dataset({"drag_coefficient": (("y", "x"), cd),
                     "lift_coefficient": (("y", "x"), cl)},
                    coords={"x": ("x", x * scale, {"units": unit}),
                            "y": ("y", y * scale, {"units": unit})})
    if own and diameter is not None:
        ds.attrs["diameter"] = diameter
    ds.to_netcdf(path)
    return path


@pytest.mark.parametrize("metres", [1e-3, 1.0])
def test_force_field_in_a_length_uses_its_own_diameter_attribute(tmp_path, capsys, metres):
    # positions in mm (m) of a body of 2 D (the file's diameter attribute) were divided by
    # the study's D, stretching the field twice: 11.66 m/s at (8, -1) D instead of the
    # 11.24 m/s of the same coefficients written in D. The reference is that D file: the
    # same grid and values, so the interpolation is the same and only rounding differs
    case = ('title = "ff"\n[fluid]\ndensity = 1.225\n[conductor]\ndiameter = 0.0281\n'
            'mass = 1.628\nfrequencies = [1.0, 1.1]\ndamping_ratios = [0.005, 0.005]\n'
            'axis_angle = 10.0\n[field]\nmodel = "gaussian-wake"\ndrag_coefficient = 1.0\n'
            '[map]\nroute = "force-field"\nforce_field = "{f}"\nspeed_max = 60.0\n'
            'x = {{ start = 5, stop = 10, num = 3 }}\ny = {{ start = -1, stop = 1, num = 3 }}\n')
    _force_nc(tmp_path / "d.nc", None, None)
    _force_nc(tmp_path / "l.nc", metres, 2 * D)
    speeds = []
    for name in ("d", "l"):
        (tmp_path / f"{name}.toml").write_text(case.format(f=f"{name}.nc"))
        assert main(["point", str(tmp_path / f"{name}.toml"), "--x", "8", "--y", "-1",
                     "--json"]) == 0
        speeds.append(json.loads(capsys.readouterr().out)["critical_speed"])
    assert 11.0 < speeds[0] < 11.5
    assert speeds[1] == pytest.approx(speeds[0], rel=1e-9)
    # without prefer_file (a case's [field] diameter) the given D overrides the attribute:
    # the file's (4, -0.5) body diameters are then (8, -1) D
    field = open_force_field(tmp_path / "l.nc", D)
    np.testing.assert_allclose(field.evaluate(np.array([8.0]), np.array([-1.0]))["phi_y"],
                               _coefficients(4.0, -0.5)[1], atol=2e-4)
    # a dimensional file without the attribute is still divided by the study's D
    field = open_force_field(_force_nc(tmp_path / "n.nc", 1e-3, D, own=False), D,
                             prefer_file=True)
    np.testing.assert_allclose(field.evaluate(np.array([8.0]), np.array([-1.0]))["phi_y"],
                               _coefficients(8.0, -1.0)[1], atol=2e-4)
