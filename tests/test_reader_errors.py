"""Bad inputs of the readers, in one table: what the user brought, the exit code and the
words the single line must contain (through the real CLI, in-process; no traceback, no
raw numpy warning). Then the cases that need a real process: pipes, FIFOs, devices."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from wakeflutter.cli.main import main

ROOT = Path(__file__).parents[1]
FIELD = ["--length-unit", "D", "--reference-speed", "1"]


def _grid(nx=11, ny=9):
    gx, gy = np.meshgrid(np.linspace(2, 12, nx), np.linspace(-2, 2, ny))
    return gx, gy


def _csv(path, sep=",", extra_field=False, **cols):
    gx, gy = _grid()
    data = {"x": gx.ravel(), "y": gy.ravel(), "u": np.ones(gx.size), "v": np.zeros(gx.size)}
    data.update({k: (v(gx, gy) if callable(v) else v) for k, v in cols.items()})
    lines = [sep.join(data)]
    for row in zip(*(np.broadcast_to(v, gx.size) for v in data.values()), strict=True):
        lines.append(sep.join(f"{a:g}" for a in row) + (sep + "0" if extra_field else ""))
    path.write_text("\n".join(lines) + "\n")


def _nc(path, px=None, x=None, y=None):
    gx, gy = _grid()
    px = np.ones(gx.shape) if px is None else px
    xr.Dataset({"phi_x": (("y", "x"), px), "phi_y": (("y", "x"), np.zeros(gx.shape))},
               coords={"x": ("x", gx[0] if x is None else x, {"units": "1"}),
                       "y": ("y", gy[:, 0] if y is None else y, {"units": "1"})}
               ).to_netcdf(path)


def _extreme(d):
    gx, _ = _grid()
    px = np.ones(gx.shape)
    px[0, 0] = 1e300
    _nc(d / "big.nc", px)


def _fields_with_decimal_comma(d):
    gx, gy = _grid()
    lines = ["x,y,u,v"] + [",".join(f"{a:.2f}".replace(".", ",") for a in r)
                           for r in zip(gx.ravel(), gy.ravel(), np.ones(gx.size),
                                        np.zeros(gx.size), strict=True)]
    (d / "dc.csv").write_text("\n".join(lines) + "\n")


ROWS = [
    # class 7: text tables read shifted
    ("field rows one field longer than the header",
     lambda d: _csv(d / "s.csv", extra_field=True),
     ["field", "info", "{d}/s.csv", *FIELD], 1, ["data row 1", "5 fields", "header", "4"]),
    ("field decimal commas with a comma separator", _fields_with_decimal_comma,
     ["field", "info", "{d}/dc.csv", *FIELD], 1, ["fields", "header", "decimal commas"]),
    ("coefficient table rows one field longer",
     lambda d: (d / "c.csv").write_text("alpha,cd,cl\n" + "".join(
         f"{a},1.2,0.1,9\n" for a in range(0, 50, 10))),
     ["library"], None, ["data row 1", "4 fields"]),
    ("spectrum table rows one field longer (0.05 Hz read as 5 Hz before)",
     lambda d: (d / "t.csv").write_text("frequency,psd_u,psd_v\n0,05,1.0,1.0\n0,10,1.0,1.0\n"
                         "0,20,1.0,1.0\n0,40,1.0,1.0\n0,80,1.0,1.0\n"),
     ["library"], None, ["data row 1", "4 fields", "header"]),
    # class 8: extreme values, non-finite coordinates, all missing
    ("a node of 1e300", _extreme, ["field", "info", "{d}/big.nc"], 1,
     ["1 value(s) of phi_x beyond", "fill value"]),
    ("all-NaN field", lambda d: _nc(d / "nan.nc", np.full(_grid()[0].shape, np.nan)),
     ["field", "info", "{d}/nan.nc"], 1, ["every value", "missing"]),
    ("NaN coordinate in a CSV",
     lambda d: _csv(d / "nx.csv", x=lambda gx, gy: np.where((gx == 2) & (gy == -2), np.nan,
                                                            gx).ravel()),
     ["field", "info", "{d}/nx.csv", *FIELD], 1, ["data row 1", "finite x"]),
    ("infinite coordinate in a CSV",
     lambda d: _csv(d / "ix.csv", y=lambda gx, gy: np.where((gx == 12) & (gy == 2), np.inf,
                                                            gy).ravel()),
     ["field", "info", "{d}/ix.csv", *FIELD], 1, ["data row 99", "finite y"]),
    ("NaN coordinate in a netCDF grid",
     lambda d: _nc(d / "nc.nc", x=np.r_[np.linspace(2, 11, 10), np.nan]),
     ["field", "info", "{d}/nc.nc"], 1, ["non-finite x coordinate", "index 10"]),
    ("coordinate of 1e300 in a CSV",
     lambda d: _csv(d / "fx.csv", x=lambda gx, gy: np.where((gx == 12) & (gy == 2), 1e300,
                                                            gx).ravel()),
     ["field", "info", "{d}/fx.csv", *FIELD], 1, ["beyond", "D of the body", "1e+300"]),
    # class 9: what an input may be
    ("a character device as the field", None,
     ["field", "info", "{chardev}", *FIELD], 1, ["character device", "regular file"]),
    ("a folder that is no OpenFOAM case", lambda d: (d / "empty").mkdir(),
     ["field", "info", "{d}/empty"], 1, ["not an OpenFOAM case"]),
    ("an unknown binary file", lambda d: (d / "b.bin").write_bytes(b"\x00\x01\x02" * 100),
     ["field", "info", "{d}/b.bin"], 1, ["not a field format", "formats"]),
    # options
    ("field name for a CSV", lambda d: _csv(d / "g.csv"),
     ["field", "info", "{d}/g.csv", *FIELD, "--field-name", "UMean"], 2,
     ["field_name does not apply", "text table"]),
    ("OpenFOAM field that is not there",
     lambda d: _openfoam(d), ["field", "info", "{d}/of", "--diameter", "1",
                              "--reference-speed", "12", "--field-name", "UPrime"], 1,
     ["no time folder holds 'UPrime'", "field-name"]),
    ("OpenFOAM time that is not there",
     lambda d: _openfoam(d), ["field", "info", "{d}/of", "--diameter", "1",
                              "--reference-speed", "12", "--time", "7"], 1,
     ["time folder 7", "340"]),
    ("mesh-less OpenFOAM case in binary",
     lambda d: _openfoam_meshless_binary(d), ["field", "info", "{d}/ofb", "--diameter", "1",
                                              "--reference-speed", "12"], 1,
     ["format binary", "constant/polyMesh", "cfd"]),
    ("Tecplot zone without a velocity",
     lambda d: (d / "p.dat").write_text('TITLE = "t"\nVARIABLES = "x", "y", "p"\n'
                                        'ZONE I=4, J=4, F=POINT\n' + "".join(
                                            f"{i % 4} {i // 4} 1\n" for i in range(16))),
     ["field", "info", "{d}/p.dat", *FIELD], 1, ["Tecplot ASCII", "no velocity array", "p"]),
    ("truncated Tecplot zone",
     lambda d: (d / "t.dat").write_text('VARIABLES = "x", "y", "u", "v"\n'
                                        'ZONE I=40, J=40, F=POINT\n1 2 3 4\n'),
     ["field", "info", "{d}/t.dat", *FIELD], 1, ["Tecplot ASCII", "truncated"]),
    ("3-D points without a z plane",
     lambda d: _csv(d / "z.csv", z=lambda gx, gy: np.where(gx > 6, 1.0, 0.0).ravel()),
     ["field", "info", "{d}/z.csv", *FIELD], 1, ["2 z levels", "--z-plane"]),
    ("VTK file without a velocity", lambda d: _vtk_no_velocity(d),
     ["field", "info", "{d}/p.vtr", *FIELD], 1, ["no velocity array", "pressure"]),
    # EnSight Gold
    ("EnSight case without its geometry file",
     lambda d: _ensight(d, drop="wake.0.00000.geo"),
     ["field", "info", "{d}/wake.0.case", *FIELD], 1,
     ["EnSight Gold", "geometry file wake.0.00000.geo is missing", "next to the case"]),
    ("EnSight time that is not there", lambda d: _ensight(d),
     ["field", "info", "{d}/wake.0.case", *FIELD, "--time", "7"], 1,
     ["EnSight Gold", "no time 7", "times: 0, 1"]),
    ("EnSight time that is no number", lambda d: _ensight(d),
     ["field", "info", "{d}/wake.0.case", *FIELD, "--time", "latest"], 1,
     ["EnSight Gold", "time='latest'", "expected a number"]),
    ("EnSight case of a different geometry file",
     lambda d: (_ensight(d), (d / "other.case").write_text(
         "FORMAT\ntype: ensight gold\nGEOMETRY\nmodel: wake.0.00000_c.BlockId\n")),
     ["field", "info", "{d}/other.case", *FIELD], 1,
     ["EnSight Gold", "no points", "re-export"]),
    ("EnSight 6 case", lambda d: (d / "e6.case").write_text(
        "FORMAT\ntype: ensight\nGEOMETRY\nmodel: e6.geo\n"),
     ["field", "info", "{d}/e6.case", *FIELD], 1, ["EnSight 6", "only EnSight Gold"]),
    ("EnSight case without a velocity", lambda d: _ensight(d, scalar=True),
     ["field", "info", "{d}/p.0.case", *FIELD], 1,
     ["EnSight Gold", "no velocity array", "pressure"]),
    ("EnSight variable that is not there", lambda d: _ensight(d),
     ["field", "info", "{d}/wake.0.case", *FIELD, "--field-name", "U"], 1,
     ["no array 'U'", "UMean_n"]),
    # DaVis (lvpyio)
    ("DaVis image saved as .vc7", lambda d: _davis(d, "image"),
     ["field", "info", "{d}/img.vc7", *FIELD], 1,
     ["DaVis .vc7", "an image", "not a vector field"]),
    ("DaVis vector field in pixels", lambda d: _davis(d, "pixel"),
     ["field", "info", "{d}/px.vc7", *FIELD], 1,
     ["DaVis .vc7", "'pixel'", "uncalibrated", "calibrate"]),
    ("a .vc7 that is no DaVis file",
     lambda d: (_davis(d, None), (d / "bad.vc7").write_bytes(b"\x00\x01" * 300)),
     ["field", "info", "{d}/bad.vc7", *FIELD], 1, ["DaVis .vc7", "lvpyio cannot read it"]),
    ("DaVis set of several fields", lambda d: _davis(d, "set"),
     ["field", "info", "{d}/two.set", *FIELD], 1,
     ["DaVis .set", "a set of 2 buffers", "two/B00001.vc7", "--time-mean"]),
    ("z plane for a DaVis field", lambda d: _davis(d, "pixel"),
     ["field", "info", "{d}/px.vc7", *FIELD, "--z-plane", "0"], 2,
     ["z_plane does not apply", "DaVis"]),
    # 3-D points that are not in layers: the nearest z level was taken, a strip of 4 of the
    # 41 x columns, as if it were the plane (regression)
    ("3-D points not in z layers, with a z plane", lambda d: _warped_layers(d),
     ["field", "info", "{d}/w.csv", *FIELD, "--z-plane", "0.05"], 1,
     ["not in z layers", "z = 0.05", "of 3444 points", "Slice"]),
    # OpenFOAM 3-D
    ("3-D OpenFOAM case without a z plane", lambda d: _openfoam(d, layers=3),
     ["field", "info", "{d}/of", "--diameter", "1", "--reference-speed", "12"], 1,
     ["3 z levels", "-0.1, 0, 0.1", "--z-plane"]),
]


def _warped_layers(d):
    """Four layers of cell centres whose z follows 0.03 sin(2 pi x / 5) (a mesh that is
    not extruded along z): no z level is a plane."""
    gx, gy = np.meshgrid(np.linspace(2, 12, 41), np.linspace(-2, 2, 21))
    rows = [np.column_stack([gx.ravel(), gy.ravel(),
                             (zc + 0.03 * np.sin(2 * np.pi * gx / 5)).ravel(),
                             np.full(gx.size, 1.0 + k), np.zeros(gx.size)])
            for k, zc in enumerate((-0.15, -0.05, 0.05, 0.15))]
    np.savetxt(d / "w.csv", np.concatenate(rows), delimiter=",", header="x,y,z,u,v",
               comments="")


def _samples():
    sys.path.insert(0, str(ROOT / "scripts"))
    import make_reader_samples as samples

    return samples


def _uniform():
    gx, gy = _grid()
    return xr.Dataset({"phi_x": (("y", "x"), np.ones(gx.shape)),
                       "phi_y": (("y", "x"), np.zeros(gx.shape))},
                      coords={"x": gx[0], "y": gy[:, 0]})


def _openfoam(d, layers=1):
    _samples().openfoam_case(_uniform(), d, name="of", layers=layers)


def _ensight(d, drop=None, scalar=False):
    """VTK's EnSight Gold writer: the two-step sample, or a case holding only a scalar."""
    if not scalar:
        _samples().ensight_case(_uniform(), d)
    else:
        import pyvista as pv
        from vtkmodules.vtkIOParallel import vtkEnSightWriter

        g = pv.RectilinearGrid(np.linspace(2, 12, 11), np.linspace(-2, 2, 9),
                               np.array([0.0])).cast_to_unstructured_grid()
        g.point_data["pressure"] = np.zeros(g.n_points)
        g.cell_data["BlockId"] = np.ones(g.n_cells, dtype=np.int32)
        w = vtkEnSightWriter()
        w.SetPath(str(d))
        w.SetBaseName("p")
        w.SetInputData(g)
        w.Write()
        w.WriteCaseFile(1)
    if drop:
        (d / drop).unlink()


def _openfoam_meshless_binary(d):
    """A binary case whose mesh was not copied: only C and UMean in the time folders."""
    import shutil

    sys.path.insert(0, str(ROOT / "scripts"))
    import make_reader_samples as samples

    gx, gy = _grid()
    ds = xr.Dataset({"phi_x": (("y", "x"), np.ones(gx.shape)),
                     "phi_y": (("y", "x"), np.zeros(gx.shape))},
                    coords={"x": gx[0], "y": gy[:, 0]})
    samples.openfoam_case(ds, d, fmt="binary", name="ofb")
    shutil.rmtree(d / "ofb" / "constant")


def _vtk_no_velocity(d):
    import pyvista as pv

    gx, _ = _grid()
    g = pv.RectilinearGrid(np.linspace(2, 12, 11), np.linspace(-2, 2, 9), np.array([0.0]))
    g.point_data["pressure"] = np.zeros(gx.size)
    g.save(d / "p.vtr")


def _davis(d, kind):
    """Files written by LaVision's lvpyio: an image buffer saved as .vc7, an uncalibrated
    vector field (pixel scales), a set of two calibrated fields."""
    lv = pytest.importorskip("lvpyio", reason="DaVis files need the 'davis' extra")
    if kind == "image":
        lv.write_buffer(lv.arrays_to_buffer(np.ones((8, 8), dtype=np.uint16)), str(d / "img.vc7"))
    elif kind == "pixel":
        vec = np.ma.empty((8, 8), dtype=lv.vec2c)
        vec["u"], vec["v"] = 1.0, 0.0
        vec.mask = np.zeros((8, 8), dtype=bool)
        lv.write_buffer(lv.arrays_to_buffer(vec), str(d / "px.vc7"))
    elif kind == "set":
        _samples().davis_set(_uniform(), d, scales=(0.5, 1.0), name="two")


def _char_device() -> str:
    """A character device of this machine (/dev/zero unless something replaced it)."""
    import stat

    for p in ("/dev/zero", "/dev/urandom", "/dev/full", "/dev/null"):
        if os.path.exists(p) and stat.S_ISCHR(os.stat(p).st_mode):
            return p
    pytest.skip("no character device to test with")


@pytest.mark.parametrize("name, setup, argv, code, words", ROWS, ids=[r[0] for r in ROWS])
def test_reader_bad_input(tmp_path, capsys, name, setup, argv, code, words):
    if setup is not None:
        setup(tmp_path)
    if argv[0] == "library":
        return _through_library(tmp_path, name, words)
    args = [a.replace("{d}", str(tmp_path)).replace("{chardev}", _char_device())
            for a in argv]
    assert main(args) == code
    err = capsys.readouterr().err.strip()
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "RuntimeWarning" not in err
    for w in words:
        assert w.lower() in err.lower(), (w, err)


def _through_library(d, name, words):
    """Coefficient and spectrum tables through their readers (the same strict loader)."""
    from wakeflutter.errors import DataError
    from wakeflutter.io.coefficients import read_coefficients
    from wakeflutter.io.spectra import read_turbulence_table

    path = d / ("c.csv" if name.startswith("coefficient") else "t.csv")
    reader = read_coefficients if name.startswith("coefficient") else read_turbulence_table
    with pytest.raises(DataError) as info:
        reader(path)
    for w in words:
        assert w.lower() in str(info.value).lower(), (w, str(info.value))


def test_modes_file_row_count_mismatch(tmp_path):
    from wakeflutter.errors import DataError
    from wakeflutter.io.modes import read_modes

    p = tmp_path / "m.csv"
    p.write_text("z,mode1\n" + "".join(f"{z},{np.sin(z)},0\n" for z in range(6)))
    with pytest.raises(DataError, match=r"data row 1 \(line 2\) has 3 fields, the header"):
        read_modes(p)


def test_bom_and_notes_do_not_hide_or_become_columns(tmp_path):
    """A BOM before the first column name and free-text notes above the header: the
    table is read as written (the first column is found; the notes are not a header)."""
    from wakeflutter.io.coefficients import read_coefficients
    from wakeflutter.io.spectra import read_turbulence_table

    c = tmp_path / "c.csv"
    c.write_bytes(b"\xef\xbb\xbf# balance test, run 4\n# wind axes\nalpha [deg],cd,cl\n"
                  + b"".join(f"{a},{1.2 + a / 100},0.1\n".encode() for a in range(0, 50, 10)))
    t = read_coefficients(c)
    assert t.evaluate(np.radians(20.0))["cd"] == pytest.approx(1.4)
    s = tmp_path / "s.csv"
    s.write_bytes(b"\xef\xbb\xbf# measured 3 m above ground, psd in m2/s2/Hz\n"
                  b"frequency [Hz],psd_u,psd_v\n0.05,1,2\n0.1,1,2\n0.2,1,2\n")
    data, _ = read_turbulence_table(s)
    np.testing.assert_array_equal(data["frequency"], [0.05, 0.1, 0.2])


def test_unknown_option_is_an_error_with_a_suggestion(tmp_path):
    import wakeflutter as wf
    from wakeflutter.errors import FieldError

    _csv(tmp_path / "g.csv")
    with pytest.raises(FieldError, match=r"unknown option 'diamter' \(did you mean 'diameter'"):
        wf.read_field(tmp_path / "g.csv", diamter=2.0)


def test_missing_cfd_extra_names_it(tmp_path, monkeypatch):
    import wakeflutter as wf
    from wakeflutter.errors import FieldError

    _vtk_no_velocity(tmp_path)
    monkeypatch.setitem(sys.modules, "pyvista", None)      # import pyvista -> ImportError
    with pytest.raises(FieldError, match=r"install the 'cfd' extra"):
        wf.read_field(tmp_path / "p.vtr", length_unit="D", reference_speed=1.0)


def test_missing_davis_extra_names_it(tmp_path, monkeypatch):
    import wakeflutter as wf
    from wakeflutter.errors import FieldError

    _davis(tmp_path, "pixel")
    monkeypatch.setitem(sys.modules, "lvpyio", None)        # import lvpyio -> ImportError
    with pytest.raises(FieldError, match=r"install the 'davis' extra.*Tecplot"):
        wf.read_field(tmp_path / "px.vc7", length_unit="D", reference_speed=1.0)


def test_size_limit_is_named(tmp_path, monkeypatch):
    from wakeflutter.errors import FieldError
    from wakeflutter.io import source
    from wakeflutter.io.readers import text

    _csv(tmp_path / "g.csv")
    monkeypatch.setattr(source, "MAX_TEXT_BYTES", 100)
    monkeypatch.setattr(source.read_bytes, "__kwdefaults__", {"limit": 100,
                                                              "error": source.DataError})
    with pytest.raises(FieldError, match=r"more than the 100 bytes"):
        text.read_text_field(tmp_path / "g.csv", length_unit="D", reference_speed=1.0)


def _cli(args, **kw):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.run([sys.executable, "-m", "wakeflutter", *args], capture_output=True,
                          text=True, env=env, timeout=60, **kw)


def test_fifo_without_writer_does_not_block(tmp_path):
    fifo = tmp_path / "f.csv"
    os.mkfifo(fifo)
    r = _cli(["field", "info", str(fifo), *FIELD])
    assert r.returncode == 1
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "no data rows" in r.stderr


def test_piped_csv_loses_no_bytes(tmp_path):
    """``cat f.csv | wakeflutter field info /dev/stdin`` reads the whole table: the same
    grid as the file itself (the first column's name and first row intact)."""
    _csv(tmp_path / "g.csv")
    text = (tmp_path / "g.csv").read_text()
    r = _cli(["field", "info", "/dev/stdin", *FIELD, "--json"], input=text)
    assert r.returncode == 0, r.stderr
    import json

    rep = json.loads(r.stdout)
    assert rep["grid"] == [9, 11] and rep["x_range"] == [2.0, 12.0]


def test_extreme_values_print_no_numpy_warning(tmp_path):
    _extreme(tmp_path)
    r = _cli(["field", "info", str(tmp_path / "big.nc")])
    assert r.returncode == 1
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "Warning" not in r.stderr


def test_csv_for_reader_with_semicolons_is_not_shifted(tmp_path):
    """The pandas default would take the extra first field as an index and shift every
    column by one: the reader refuses instead (class 7)."""
    p = tmp_path / "sh.csv"
    gx, gy = _grid()
    df = pd.DataFrame({"x": gx.ravel(), "y": gy.ravel(), "u": 1.0, "v": 0.0})
    p.write_text("x,y,u,v\n" + "".join(f"{i},{a},{b},{c},{e}\n" for i, (a, b, c, e)
                                       in enumerate(df.to_numpy())))
    assert main(["field", "info", str(p), *FIELD]) == 1


@pytest.mark.parametrize("text, words", [
    # an unclosed quote: pandas' ParserError used to escape as an internal error
    ('x,y,u,v\n"1,2,3,4\n1,2,3,4\n', "cannot be split into its 4 columns"),
    # a one-column table: a bare next() used to raise StopIteration
    ("abc\n1\n2\n", "expected at least two columns"),
])
def test_unparsable_tables_are_one_line_data_errors(tmp_path, capsys, text, words):
    """Found by the fuzz tests: both raised raw exceptions from inside the table loader."""
    path = tmp_path / "bad.csv"
    path.write_text(text)
    assert main(["field", "info", str(path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"wakeflutter: error: {path}:") and words in err
    assert "\n" not in err
