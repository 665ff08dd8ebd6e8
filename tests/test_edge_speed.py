"""A field whose outer rows are not near the free stream is refused: the reference speed or
the velocities' unit is wrong.

``reference_speed = 120`` for a 12 m/s measurement gave critical speeds 10 × too high
(exit 0, no warning: only φx > 1.5 warned), and velocities in φ labelled m/s, divided by
12 m/s, gave a map 12 × off. After scaling, the median |φ| on the outermost cross-stream
rows (the statistic ``reference_speed = "auto"`` takes) must lie in [0.5, 2]; a window
that lies entirely inside a wake is accepted with ``[field] check = false``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import wakeflutter as wf
from wakeflutter.cli.main import main
from wakeflutter.errors import FieldError
from wakeflutter.maps import stability_map

from .helpers import drake_case

ROOT = Path(__file__).parents[1]
REF = xr.load_dataset(ROOT / "data" / "cylinder_wake_re100.nc")
V0 = 12.0          # [m s-1], the free stream the test's measurement is made at
D = 0.0281         # [m]


def _csv(path: Path, ds: xr.Dataset, speed_factor: float, unit: str = "m/s") -> Path:
    """The field as a PIV export: x, y [mm] about the body, u, v = φ · speed_factor."""
    gx, gy = np.meshgrid(ds.x.values * D * 1e3, ds.y.values * D * 1e3)
    np.savetxt(path, np.column_stack([gx.ravel(), gy.ravel(),
                                      ds.phi_x.values.ravel() * speed_factor,
                                      ds.phi_y.values.ravel() * speed_factor]),
               delimiter=",", header=f"x [mm],y [mm],u [{unit}],v [{unit}]", comments="",
               fmt="%.17g")
    return path


def _read(path, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # the phi_x > 1.5 warning of a 10x error
        return wf.read_field(path, diameter=D, **kw)


def test_the_right_reference_speed_is_accepted_and_gives_phi(tmp_path):
    ds = _read(_csv(tmp_path / "w.csv", REF, V0), reference_speed=V0)
    np.testing.assert_allclose(ds.phi_x, REF.phi_x, rtol=1e-12)


@pytest.mark.parametrize("reference_speed, found", [(120.0, "0.1"), (1.2, "10.3")])
def test_a_reference_speed_ten_times_off_is_refused(tmp_path, reference_speed, found):
    path = _csv(tmp_path / "w.csv", REF, V0)
    with pytest.raises(FieldError) as info:
        _read(path, reference_speed=reference_speed)
    msg = str(info.value)
    assert str(path) in msg and f"is {found}" in msg
    assert f"reference_speed = {reference_speed:g} m s-1" in msg
    assert "12.39 m s-1" in msg          # the rows' own speed: the free stream + blockage
    assert "check = false" in msg and "unit of the velocities" in msg


def test_velocities_already_phi_but_labelled_m_per_s_are_refused(tmp_path):
    path = _csv(tmp_path / "w.csv", REF, 1.0)             # φ written as "m/s"
    with pytest.raises(FieldError, match=r"is 0\.08\d* with reference_speed = 12 m s-1"):
        _read(path, reference_speed=V0)


def test_km_per_h_labelled_m_per_s_is_refused_and_mm_per_s_is_read(tmp_path):
    """Numbers in km/h (× 3.6) under an m/s label: the edge at 3.7, refused (mm/s under
    an m/s label is refused already, as φ beyond 1000)."""
    with pytest.raises(FieldError, match=r"is 3\.7\d* with reference_speed = 12 m s-1"):
        _read(_csv(tmp_path / "a.csv", REF, V0 * 3.6), reference_speed=V0)
    ds = _read(_csv(tmp_path / "b.csv", REF, V0 * 1e3, "mm/s"), reference_speed=V0)
    np.testing.assert_allclose(ds.phi_x, REF.phi_x, rtol=1e-12)


def _case(path, **field):
    case = drake_case(nx=5, ny=4, x=(2.2, 3.0), y=(-0.25, 0.25))
    case["field"] = {"file": str(path), "diameter": D, "reference_speed": V0, **field}
    return case


def test_a_window_inside_the_wake_needs_check_false(tmp_path, capsys):
    """x from 2 to 3 D, |y| <= 0.3 D: the window's edges are in the wake's core (median
    |φ| 0.39 there), a legitimate field that only the explicit escape accepts."""
    inside = REF.sel(x=slice(2.0, 3.0), y=slice(-0.3, 0.3))
    path = _csv(tmp_path / "core.csv", inside, V0)
    with pytest.raises(FieldError, match=r"is 0\.39"):
        stability_map(_case(path))
    ds = stability_map(_case(path, check=False))
    assert (ds.no_data_reason == 0).all()     # every position has flow data
    args = ["field", "info", str(path), "--diameter", str(D), "--reference-speed", "12"]
    assert main(args) == 1
    assert "check = false" in capsys.readouterr().err
    assert main([*args, "--no-check"]) == 0
