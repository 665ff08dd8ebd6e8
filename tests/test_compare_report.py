"""`wakeflutter compare` and `wakeflutter report` against numbers taken directly from the
map files with numpy."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from wakeflutter.cli.main import main

EX = Path(__file__).parents[1] / "examples"


def small_case(tmp_path, name, damping, nx=11, ny=15, sweep=None):
    text = (EX / "gaussian.toml").read_text()
    text = text.replace("damping_ratios = [0.005, 0.005]",
                        f"damping_ratios = [{damping}, {damping}]")
    text = re.sub(r"x = \{[^}]*\}", f"x = {{ start = 4, stop = 24, num = {nx} }}", text)
    text = re.sub(r"y = \{[^}]*\}", f"y = {{ start = -3.5, stop = 3.5, num = {ny} }}", text)
    if sweep:
        text += "\n[sweep]\n" + sweep + "\n"
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    assert main(["map", str(p), "-o", str(tmp_path / f"{name}.nc"), "--no-plot"]) == 0
    return tmp_path / f"{name}.nc"


def lowest_from_file(path):
    """Lowest critical speed over positions whose kind is flutter or divergence (1, 2)."""
    with xr.open_dataset(path) as ds:
        vc = ds["critical_speed"].values
        kind = ds["instability"].values
    return float(np.min(vc[np.isin(kind, (1, 2))])) if np.isin(kind, (1, 2)).any() else None


def test_compare_same_grid(tmp_path, capsys):
    a = small_case(tmp_path, "a", 0.005)
    b = small_case(tmp_path, "b", 0.02)
    out = tmp_path / "cmp.nc"
    capsys.readouterr()
    assert main(["compare", str(a), str(b), "-o", str(out), "--plot",
                 str(tmp_path / "cmp.png"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db, xr.open_dataset(out) as c:
        va, vb = da["critical_speed"].values, db["critical_speed"].values
        np.testing.assert_array_equal(c["speed_ratio"].values, vb / va)
        np.testing.assert_array_equal(c["speed_difference"].values, vb - va)
        changed = da["instability"].values != db["instability"].values
        np.testing.assert_array_equal(c["kind_changed"].values == 1, changed)
        assert c.attrs["positions_kind_changed"] == int(changed.sum())
        assert c.attrs["comparison_note"] == "same grid"
    la, lb = lowest_from_file(a), lowest_from_file(b)
    assert summary["lowest_a"] == la and summary["lowest_b"] == lb
    assert summary["lowest_change"] == pytest.approx(lb - la, rel=1e-15)
    assert lb > la          # more damping, later flutter (physics sanity)
    assert (tmp_path / "cmp.png").stat().st_size > 20000


def test_compare_takes_a_finer_map_at_a_s_nodes(tmp_path):
    """B on a grid twice as fine holds every position of A: B's own values there (selected
    with numpy by index), nothing interpolated."""
    from wakeflutter.compare import compare_maps

    a = small_case(tmp_path, "a", 0.005, nx=11, ny=15)
    b = small_case(tmp_path, "b", 0.02, nx=21, ny=29)
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db:
        c = compare_maps(da.load(), db.load())
        vb = db["critical_speed"].values[::2, ::2]
        kb = db["instability"].values[::2, ::2]
        np.testing.assert_array_equal(c["speed_difference"].values,
                                      vb - da["critical_speed"].values)
        np.testing.assert_array_equal(c["instability_b"].values, kb)
        assert "nothing interpolated" in c.attrs["comparison_note"]


def test_compare_refuses_a_grid_offset_by_half_a_spacing(tmp_path, capsys):
    """The same case on a grid offset by half a spacing (x 3, 5, .. 25 against 4, 6, .. 24)
    does not hold A's positions: refused (exit 2, one line saying what to do), never
    interpolated (which reported a 6 % change of the lowest critical speed and 33 kind
    changes for the attack's analytic case)."""
    a = small_case(tmp_path, "a", 0.005)
    text = (tmp_path / "a.toml").read_text().replace("start = 4, stop = 24, num = 11",
                                                     "start = 3, stop = 25, num = 12")
    (tmp_path / "s.toml").write_text(text)
    assert main(["map", str(tmp_path / "s.toml"), "-o", str(tmp_path / "s.nc"),
                 "--no-plot"]) == 0
    capsys.readouterr()
    assert main(["compare", str(a), str(tmp_path / "s.nc"), "-o",
                 str(tmp_path / "c.nc")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "does not hold A's positions: 11 of 11 x values" in err
    assert "first x = 4 D, 1 D from B's nearest" in err and "Map B on A's grid" in err
    assert not (tmp_path / "c.nc").exists()


def test_compare_matches_grids_equal_to_rounding(tmp_path):
    """Grids that differ by 1e-14 (arange against linspace) are the same grid, and a finer
    grid off by 1e-14 still holds A's nodes: every position is compared (xarray's exact
    alignment would have matched almost none)."""
    from wakeflutter.compare import compare_maps

    a = small_case(tmp_path, "a", 0.005, nx=11, ny=15)
    b = small_case(tmp_path, "b", 0.02, nx=21, ny=29)
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db:
        da, db = da.load(), db.load()
    exact = compare_maps(da, db)
    off = db.assign_coords(x=db.x.values * (1 + 1e-14) + 1e-14, y=db.y.values + 1e-14)
    assert not np.array_equal(off.x.values[::2], da.x.values)
    got = compare_maps(da, off)
    np.testing.assert_array_equal(got["speed_difference"].values,
                                  exact["speed_difference"].values)
    assert got.attrs["positions"] == da["critical_speed"].size
    same = compare_maps(da, da.assign_coords(x=da.x.values + 1e-14))
    assert same.attrs["comparison_note"] == "same grid"
    assert same.attrs["positions_kind_changed"] == 0
    np.testing.assert_array_equal(np.isfinite(same["speed_ratio"].values),
                                  np.isfinite(da["critical_speed"].values))


def test_compare_refuses_different_studies(tmp_path, capsys):
    a = small_case(tmp_path, "a", 0.005)
    s = small_case(tmp_path, "s", 0.005, sweep='"conductor.damping_ratio" = [0.005, 0.02]')
    capsys.readouterr()
    assert main(["compare", str(a), str(s)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "swept over ['damping_ratio'] but A over nothing" in err
    text = (tmp_path / "a.toml").read_text().replace("stop = 24", "stop = 14")
    (tmp_path / "c.toml").write_text(text)
    assert main(["map", str(tmp_path / "c.toml"), "-o", str(tmp_path / "c.nc"),
                 "--no-plot"]) == 0
    capsys.readouterr()
    assert main(["compare", str(a), str(tmp_path / "c.nc")]) == 1
    assert "does not cover A's 4..24 D" in capsys.readouterr().err
    assert main(["compare", str(a), str(tmp_path / "missing.nc")]) == 1


def pdf_pages(path) -> int:
    """Pages counted in the raw bytes (independent of any PDF library)."""
    return len(re.findall(rb"/Type\s*/Page[^s]", Path(path).read_bytes()))


@pytest.mark.parametrize("sweep, pages", [(None, 5), ('"conductor.damping_ratio" = [0.005, 0.02]\n'
                                                      '"conductor.axis_angle" = [0.0, 20.0]\n'
                                                      '"conductor.frequency_ratio" = [1.1, 1.2]',
                                                      8)])
def test_report(tmp_path, capsys, sweep, pages):
    """Summary, case table, field page, the map (sweep: maps + design curves per damping
    ratio), versions; the lowest critical speed printed is the file's."""
    pypdf = pytest.importorskip("pypdf")
    m = small_case(tmp_path, "m", 0.005, sweep=sweep)
    pdf = tmp_path / "r.pdf"
    assert main(["report", str(m), "-o", str(pdf)]) == 0
    assert pdf_pages(pdf) == pages
    reader = pypdf.PdfReader(pdf)
    assert len(reader.pages) == pages
    low = lowest_from_file(m)
    text = reader.pages[0].extract_text()
    printed = re.search(r"LOWEST CRITICAL SPEED: ([0-9.eE+-]+) m/s", text)
    assert printed and float(printed.group(1)) == float(f"{low:.6g}")
    assert reader.metadata["/Keywords"] == f"lowest_critical_speed={low!r}"
    case_text = reader.pages[1].extract_text()
    assert "conductor.damping_ratios" in case_text and "gaussian-wake" in case_text


def test_report_with_field_file(tmp_path):
    """The built-in default case reads an OpenFOAM-made field: its quality report is on
    page 3, with the grid size read here from the field file."""
    pypdf = pytest.importorskip("pypdf")
    from wakeflutter.case import default_case_path

    case = default_case_path()
    text = case.read_text()
    text = re.sub(r"x = \{[^}]*\}", "x = { start = 4, stop = 24, num = 5 }", text)
    text = re.sub(r"y = \{[^}]*\}", "y = { start = -3, stop = 3, num = 5 }", text)
    text = text.replace('file = "', f'file = "{case.parent.as_posix()}/')
    (tmp_path / "d.toml").write_text(text)
    assert main(["map", str(tmp_path / "d.toml"), "-o", str(tmp_path / "d.nc"),
                 "--no-plot"]) == 0
    assert main(["report", str(tmp_path / "d.nc"), "-o", str(tmp_path / "d.pdf")]) == 0
    page = pypdf.PdfReader(tmp_path / "d.pdf").pages[2].extract_text()
    with xr.open_dataset(case.parent / "cylinder_wake_re100.nc") as f:
        ny, nx = f.sizes["y"], f.sizes["x"]
    assert f"grid             {ny} (y) x {nx} (x)" in page
    # --field with another field than the map's: it said "given on the command line" and
    # described that other field as if it were the map's; a byte-identical copy is fine
    shutil.copy(case.parent / "cylinder_wake_re100.nc", tmp_path / "copy.nc")
    with xr.open_dataset(case.parent / "cylinder_wake_re100.nc") as f:
        other = f.load()
    other["phi_x"] = other.phi_x * 0.9
    other.to_netcdf(tmp_path / "other.nc")
    for name, warned in (("copy.nc", False), ("other.nc", True)):
        assert main(["report", str(tmp_path / "d.nc"), "-o", str(tmp_path / "e.pdf"),
                     "--field", str(tmp_path / name)]) == 0
        page = pypdf.PdfReader(tmp_path / "e.pdf").pages[2].extract_text()
        assert ("NOT the file the map's case names" in page) == warned, name


def test_report_and_compare_refuse_a_response_map(tmp_path, capsys):
    """A response map has critical_speed and instability too: report failed with an
    internal KeyError (no_data_reason), compare would have compared its stability part."""
    ds = xr.Dataset({"displacement_rms": (("y", "x"), np.ones((2, 2))),
                     "critical_speed": (("y", "x"), np.ones((2, 2))),
                     "instability": (("y", "x"), np.zeros((2, 2), dtype=np.int8))},
                    coords={"x": [1.0, 2.0], "y": [0.0, 1.0]})
    ds.to_netcdf(tmp_path / "rm.nc")
    assert main(["report", str(tmp_path / "rm.nc"), "-o", str(tmp_path / "r.pdf")]) == 1
    err = capsys.readouterr().err
    assert "a response map" in err and len(err.strip().splitlines()) == 1
    assert main(["compare", str(tmp_path / "rm.nc"), str(tmp_path / "rm.nc"), "-o",
                 str(tmp_path / "c.nc")]) == 1
    assert "a response map" in capsys.readouterr().err


def test_compare_sweeps_of_the_same_parameters(tmp_path):
    """Two sweeps over the same values compare combination by combination."""
    from wakeflutter.compare import compare_maps
    from wakeflutter.plot.compare import plot_comparison

    sweep = '"conductor.axis_angle" = [0.0, 20.0]'
    a = small_case(tmp_path, "a", 0.005, sweep=sweep)
    b = small_case(tmp_path, "b", 0.02, sweep=sweep)
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db:
        c = compare_maps(da.load(), db.load())
        np.testing.assert_array_equal(c["speed_ratio"].values,
                                      db["critical_speed"].values / da["critical_speed"].values)
    assert c.attrs["lowest_a"] == lowest_from_file(a)
    out = plot_comparison(c, tmp_path / "c.png")
    assert Path(out[0]).stat().st_size > 20000
