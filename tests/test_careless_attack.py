"""A careless user's trial of features outside the fixes of the same round, as
regressions (each failed before its fix): a negative field diameter mirrored every
coordinate, a [[field.wakes]] file could be overwritten by the map and was not seen to
change on --resume, a coefficient table in radians without a unit was read in degrees,
and [span] points had no bound (out of memory after minutes)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from wakeflutter import analyze_point
from wakeflutter.case import load_case
from wakeflutter.cli.main import main
from wakeflutter.errors import CaseError, CoefficientError, FieldError, UsageError
from wakeflutter.io.coefficients import read_coefficients
from wakeflutter.io.fields import read_field
from wakeflutter.runner import run_map

ROOT = Path(__file__).parents[1]
FIELD = ROOT / "data" / "cylinder_wake_re100.nc"


def _csv_field(path: Path) -> Path:
    x, y = np.meshgrid(np.linspace(0.1, 0.5, 9), np.linspace(-0.1, 0.1, 5))
    u = 10 * (1 - 0.3 * np.exp(-(y / 0.03) ** 2))
    np.savetxt(path, np.column_stack([x.ravel(), y.ravel(), u.ravel(), 0 * u.ravel()]),
               delimiter=",", header="x [m],y [m],u [m/s],v [m/s]", comments="")
    return path


@pytest.mark.parametrize("diameter", [-0.03, 0.0])
def test_a_field_diameter_not_positive_is_refused(tmp_path, capsys, diameter):
    src = _csv_field(tmp_path / "f.csv")
    ok = read_field(src, diameter=0.03, reference_speed=10.0)
    assert float(ok.x.min()) == pytest.approx(0.1 / 0.03)   # x / D, D = 0.03 m
    with pytest.raises(FieldError, match=r"diameter must be a finite number > 0 \[m\]"):
        read_field(src, diameter=diameter, reference_speed=10.0)
    assert main(["field", "import", str(src), "--diameter", str(diameter),
                 "--reference-speed", "10", "-o", str(tmp_path / "o.nc")]) == 1
    assert "diameter must be a finite number > 0" in capsys.readouterr().err
    assert not (tmp_path / "o.nc").exists()


WAKES = """[conductor]
diameter = 0.0281
mass = 1.628
frequencies = [1.0, 1.1]
damping_ratios = [0.005, 0.005]
drag_coefficient = 1.0
[[field.wakes]]
file = "w1.nc"
offset = [0.0, 0.0]
[[field.wakes]]
model = "gaussian-wake"
drag_coefficient = 1.0
offset = [0.0, 3.0]
[map]
speed_max = 60.0
x = { start = 5, stop = 10, num = 4 }
y = { start = -1, stop = 1, num = 3 }
"""


def test_a_wake_entrys_file_is_an_input(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(FIELD, "w1.nc")
    Path("wk.toml").write_text(WAKES)
    before = Path("w1.nc").read_bytes()
    assert main(["map", "wk.toml", "-o", "w1.nc", "--no-plot"]) == 2
    assert Path("w1.nc").read_bytes() == before
    # --resume sees the wake file change (it mixed two fields' maps before)
    assert run_map("wk.toml", "m.nc", chunk_size=4, stop_after=1) is None
    with open("w1.nc", "r+b") as fh:               # another field: a byte of data changed
        fh.seek(len(before) - 8)
        fh.write(b"\x01" if before[-8:-7] != b"\x01" else b"\x02")
    with pytest.raises(UsageError, match=r"\[\[field\.wakes\]\]\[0\] file"):
        run_map("wk.toml", "m.nc", chunk_size=4, resume=True)


def _table(path: Path, rad, header: str, degrees: bool = False) -> Path:
    """cd, cl of the angles ``rad`` [rad], the angle column written in degrees or not."""
    angles = np.degrees(rad) if degrees else rad
    np.savetxt(path, np.column_stack([angles, 1.2 + 0 * rad, 0.3 * np.sin(2 * rad)]),
               delimiter=",", header=f"{header},cd,cl", comments="")
    return path


def test_a_table_in_radians_without_a_unit_is_refused(tmp_path):
    rad = np.radians(np.linspace(-180.0, 180.0, 73))
    deg = read_coefficients(_table(tmp_path / "d.csv", rad, "alpha [deg]", degrees=True))
    named = read_coefficients(_table(tmp_path / "r.csv", rad, "alpha [rad]"))
    np.testing.assert_allclose(named.alpha, deg.alpha, rtol=0, atol=1e-12)
    plain = read_coefficients(_table(tmp_path / "p.csv", rad, "alpha", degrees=True))
    np.testing.assert_allclose(plain.alpha, deg.alpha, rtol=0, atol=1e-12)  # degrees
    with pytest.raises(CoefficientError, match=r"'alpha' has no unit and spans 6\.28319, "
                                               r"2 pi: radians\?"):
        read_coefficients(_table(tmp_path / "u.csv", rad, "alpha"))
    half = np.linspace(-math.pi / 2, math.pi / 2, 37)
    with pytest.raises(CoefficientError, match="spans 3.14159, pi: radians"):
        read_coefficients(_table(tmp_path / "h.csv", half, "alpha"))
    assert read_coefficients(_table(tmp_path / "h2.csv", half, "alpha"),
                             angle_unit="rad") is not None


def test_span_points_are_bounded_before_allocation():
    case = {"conductor": {"diameter": 0.0281, "mass": 1.628, "damping_ratios": [0.005, 0.005],
                          "drag_coefficient": 1.0},
            "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
            "map": {"speed_max": 60.0},
            "span": {"length": 60.0, "tension": 28000.0, "frequency_ratio": 1.1}}
    with pytest.raises(CaseError, match=r"\[span\] points: must be <= 1024"):
        load_case({**case, "span": {**case["span"], "points": 10_000_000}})
    res = analyze_point({**case, "span": {**case["span"], "points": 1024}}, 8.0, 0.5)
    assert res.instability in ("stable", "flutter", "divergence")


def test_a_length_unit_against_the_files_own_is_refused(tmp_path):
    """``x [m]`` in the header and length_unit = "D": the option won silently (x/D 30
    times too small); the docs say the header's unit is used."""
    src = _csv_field(tmp_path / "f.csv")
    with pytest.raises(FieldError, match=r"states its coordinates in 'm' but length_unit "
                                         r"= 'D'"):
        read_field(src, length_unit="D", reference_speed=10.0)
    same = read_field(src, length_unit="m", diameter=0.03, reference_speed=10.0)
    ref = read_field(src, diameter=0.03, reference_speed=10.0)
    np.testing.assert_array_equal(same.x.values, ref.x.values)
    with pytest.raises(FieldError, match="states its coordinates in '1'"):
        read_field(FIELD, length_unit="mm", diameter=0.03)
