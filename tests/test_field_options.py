"""Field reader options that were crashes or silently ignored: ``spacing`` <= 0 (an
internal IndexError or OverflowError), a reversed ``region`` (said "the grid has 0
distinct x value(s)"), ``spacing`` on points that form a grid (kept as they are: the
spacing had no effect), ``z_plane`` on 2-D data (no effect). The README's rule: an
option without effect is an error. Through the CLI (one line, exit 2 for what the
command line alone decides, 1 for what the data decide) and the API."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import wakeflutter as wf
from wakeflutter.cli.main import main
from wakeflutter.errors import CaseError, FieldError

from .helpers import CASE_TOML

FIELD = ["--length-unit", "D", "--reference-speed", "1"]


def _grid_csv(path: Path, z=None) -> Path:
    """A regular 11 x 9 grid of points (x, y, u, v), optionally with a z column."""
    gx, gy = np.meshgrid(np.linspace(2, 12, 11), np.linspace(-2, 2, 9))
    cols = {"x": gx.ravel(), "y": gy.ravel()}
    if z is not None:
        cols["z"] = np.full(gx.size, z)
    cols |= {"u": 1.0 - 0.1 * np.exp(-gy.ravel() ** 2), "v": np.zeros(gx.size)}
    lines = [",".join(cols)] + [",".join(f"{c[i]:.17g}" for c in cols.values())
                                for i in range(gx.size)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _one_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert "internal error" not in lines[0] and "Traceback" not in lines[0]
    return lines[0]


@pytest.mark.parametrize("command", [["info"], ["import", "-o", "{d}/o.nc"]])
@pytest.mark.parametrize("extra, code, words", [
    (["--grid", "scattered", "--spacing", "-1"], 2, ["--spacing", "> 0"]),
    (["--grid", "scattered", "--spacing", "0"], 2, ["--spacing", "> 0"]),
    (["--region", "10", "5", "-1", "1"], 2, ["x0 = 10 must be below x1 = 5"]),
    (["--region", "3", "9", "1", "-1"], 2, ["y0 = 1 must be below y1 = -1"]),
    (["--grid", "regular", "--spacing", "0.5"], 2, ["--spacing has no effect",
                                                    "--grid regular"]),
    (["--spacing", "0.5"], 2, ["spacing has no effect", "regular grid", "9 (y) x 11 (x)"]),
    (["--z-plane", "0"], 2, ["z_plane = 0 has no effect", "no z column"]),
])
def test_field_options_refused_with_one_line(tmp_path, capsys, command, extra, code, words):
    src = _grid_csv(tmp_path / "f.csv")
    argv = ["field", *(a.format(d=tmp_path) for a in command), str(src), *FIELD, *extra]
    assert main(argv) == code
    line = _one_line(capsys)
    for w in words:
        assert w in line, line
    assert not (tmp_path / "o.nc").exists()


def test_z_plane_on_one_z_level_is_refused(tmp_path, capsys):
    src = _grid_csv(tmp_path / "f.csv", z=0.0)
    assert main(["field", "info", str(src), *FIELD, "--z-plane", "0.5"]) == 2
    assert "one z level" in _one_line(capsys)
    assert main(["field", "info", str(src), *FIELD]) == 0       # without it: read


@pytest.mark.parametrize("options, match", [
    ({"grid": "scattered", "spacing": -1.0}, "spacing must be"),
    ({"grid": "scattered", "spacing": 0.0}, "spacing must be"),
    ({"grid": "scattered", "spacing": (0.5, float("nan"))}, "spacing must be"),
    ({"region": (10.0, 5.0, -1.0, 1.0)}, "x0 = 10 must be below x1 = 5"),
    ({"grid": "scattered", "region": (3.0, 9.0, 1.0, 1.0)}, "y0 = 1 must be below"),
    ({"spacing": 0.5}, "spacing has no effect"),
    ({"grid": "regular", "spacing": 0.5}, "spacing has no effect"),
    ({"z_plane": 0.0}, "z_plane = 0 has no effect"),
])
def test_read_field_refuses_the_same(tmp_path, options, match):
    src = _grid_csv(tmp_path / "f.csv")
    with pytest.raises(FieldError, match=match):
        wf.read_field(src, length_unit="D", reference_speed=1.0, **options)


def test_a_too_fine_spacing_is_refused_before_the_grid_is_made(tmp_path):
    """1e-9 D over 10 x 4 D would be 10^19 nodes: refused by count, not by running out of
    memory (it ended in 'out of memory')."""
    src = _grid_csv(tmp_path / "f.csv")
    with pytest.raises(FieldError, match=r"regridding to 10000000001 x 4000000001 nodes"):
        wf.read_field(src, length_unit="D", reference_speed=1.0, grid="scattered",
                      spacing=1e-9)


def test_regridding_with_a_valid_spacing_still_works(tmp_path):
    """The nodes are x0, x0 + h, ... x1 (reference: numpy's linspace), and where a node
    is a sample (every 2nd in x, every one in y) the regridded value is the sample's,
    u = 1 - 0.1 exp(-y^2) (closed form; 1e-12: the CSV holds 17 digits)."""
    src = _grid_csv(tmp_path / "f.csv")
    ds = wf.read_field(src, length_unit="D", reference_speed=1.0, grid="scattered",
                       spacing=0.5, region=(2.0, 12.0, -2.0, 2.0))
    np.testing.assert_allclose(ds.x.values, np.linspace(2, 12, 21), atol=1e-12)
    np.testing.assert_allclose(ds.y.values, np.linspace(-2, 2, 9), atol=1e-12)
    on = ds.phi_x.isel(x=slice(0, None, 2)).values
    np.testing.assert_allclose(on, 1.0 - 0.1 * np.exp(-ds.y.values[:, None] ** 2)
                               * np.ones((1, 11)), atol=1e-12)


def _case(tmp_path, field_lines: str) -> Path:
    _grid_csv(tmp_path / "f.csv")
    text = CASE_TOML.replace('[field]\nmodel = "gaussian-wake"',
                             '[field]\nfile = "f.csv"\nlength_unit = "D"\n'
                             'reference_speed = 1.0\n' + field_lines)
    (tmp_path / "case.toml").write_text(text)
    return tmp_path / "case.toml"


@pytest.mark.parametrize("lines, error, match", [
    ("spacing = 0.5", FieldError, "spacing has no effect"),
    ("z_plane = 0.0", FieldError, "z_plane = 0 has no effect"),
    ('grid = "regular"\nspacing = 0.5', CaseError, r"\[field\] spacing has no effect"),
    ("region = [10.0, 5.0, -1.0, 1.0]", CaseError, r"\[field\] region.*x0 = 10 must be"),
])
def test_case_keys_without_effect_are_refused(tmp_path, lines, error, match):
    case = _case(tmp_path, lines)
    with pytest.raises(error, match=match):
        wf.stability_map(case)
