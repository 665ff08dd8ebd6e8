"""Every reader family against the netCDF it was exported from: the same canonical
field (to the export's rounding) and the same map; validity masks, exact edges, small-gap
filling, the flow direction, z planes, and random text dialects.

The samples are the project's Re = 100 cylinder wake exported by
scripts/make_reader_samples.py (VTK files by VTK itself; the OpenFOAM cases written after
the documented file format, since OpenFOAM is not run by the tests)."""

import json
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

import wakeflutter as wf
from wakeflutter.cli.main import main
from wakeflutter.maps import stability_map

from .helpers import drake_case

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import make_reader_samples as samples  # noqa: E402

pyvista = pytest.importorskip("pyvista", reason="the VTK readers need the 'cfd' extra")

REF = xr.load_dataset(ROOT / "data" / "cylinder_wake_re100.nc")
# Tolerances on φ: text exports print 17 digits (rounding ~1e-16; the mm/origin/V0
# scalings add a few ulp); VTK's OpenFOAM and Tecplot readers return float32 arrays
# (relative rounding 6e-8 of |φ| ≤ 1.2), as EnSight Gold's C binary files and DaVis .vc7
# files store float32;
# VTK legacy ASCII prints about 10 digits.
EXACT, FLOAT32, LEGACY = 1e-12, 2e-7, 1e-8
# EnSight Gold ASCII prints %12.5e: half a unit in the fifth digit of |u| <= 1.2 V0 is
# 6e-6 of V0, plus float32 parsing
ASCII5 = 1e-5


def _export(name, folder):
    if name == "paraview_csv":
        return (*samples.paraview_csv(REF, folder), EXACT)
    if name == "piv_semicolon_csv":
        return (*samples.piv_semicolon_csv(REF, folder), EXACT)
    if name == "fluent_ascii":
        return (*samples.fluent_ascii(REF, folder), EXACT)
    if name.startswith("tecplot"):
        return (*samples.tecplot(REF, folder, name.split("_")[1].upper()), FLOAT32)
    if name.startswith("vtk_"):
        paths, opts = samples.vtk_files(REF, folder)
        ext = name.split("_")[1]
        return paths[ext], opts, LEGACY if ext == "vtk" else EXACT
    if name == "ensight":
        return (*samples.ensight_case(REF, folder), FLOAT32)
    if name == "ensight_ascii":
        return (*samples.ensight_ascii_case(REF, folder), ASCII5)
    if name.startswith("davis_"):
        pytest.importorskip("lvpyio", reason="DaVis files need the 'davis' extra")
        return (*getattr(samples, name)(REF, folder), FLOAT32)
    if name.startswith("openfoam"):
        kw = {"fmt": "binary" if "binary" in name else "ascii", "compress": "gz" in name,
              "decomposed": "decomposed" in name, "with_c": "noC" not in name}
        return (*samples.openfoam_case(REF, folder, **kw), FLOAT32)
    raise KeyError(name)


FAMILIES = ["paraview_csv", "piv_semicolon_csv", "fluent_ascii", "tecplot_point",
            "tecplot_block", "vtk_vtk", "vtk_vtr", "vtk_vts", "vtk_vtu", "vtk_vtm", "vtk_pvd",
            "ensight", "ensight_ascii", "davis_vc7", "davis_set",
            "openfoam_ascii", "openfoam_binary", "openfoam_ascii_gz",
            "openfoam_ascii_decomposed", "openfoam_binary_noC",
            "openfoam_binary_gz_decomposed_noC"]


@pytest.mark.parametrize("name", FAMILIES)
def test_family_reads_the_same_field(tmp_path, name):
    path, opts, tol = _export(name, tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = wf.read_field(path, **opts)
    assert ds.sizes == REF.sizes, "a complete grid must lose no row or column"
    # coordinates: float32 readers round them too (relative 6e-8 of up to 25 D)
    ctol = 2e-6 if tol in (FLOAT32, ASCII5) else 1e-9
    np.testing.assert_allclose(ds.x, REF.x, rtol=0, atol=ctol)
    np.testing.assert_allclose(ds.y, REF.y, rtol=0, atol=ctol)
    expect_x, expect_y = REF.phi_x.values.copy(), REF.phi_y.values.copy()
    if name == "paraview_csv":                  # vtkValidPointMask = 0 on 3 columns
        expect_x[:, :3] = np.nan
        expect_y[:, :3] = np.nan
    np.testing.assert_allclose(ds.phi_x, expect_x, rtol=0, atol=tol)
    np.testing.assert_allclose(ds.phi_y, expect_y, rtol=0, atol=tol)
    assert ds.attrs["reader"] in ("text", "vtk", "tecplot", "ensight", "davis", "openfoam")


def _map_case(path, opts):
    """The Drake case scaled to the export's body diameter D (conductor diameter D, mass
    ∝ D², speed_max ∝ D: the same mass ratio and reduced velocities), so that a field of a
    1 m CFD cylinder maps the twin-bundle situation of the default case."""
    case = drake_case(nx=9, ny=7, x=(4, 20), y=(-3, 3))
    k = opts["diameter"] / 0.0281
    case["conductor"].update(diameter=opts["diameter"], mass=1.628 * k**2)
    case["map"]["speed_max"] = 60.0 * k
    case["field"] = {"file": str(path), **{k: list(v) if isinstance(v, tuple) else v
                                           for k, v in opts.items()}}
    return case


@pytest.mark.parametrize("name", ["paraview_csv", "piv_semicolon_csv", "tecplot_point",
                                  "vtk_vtu", "ensight", "davis_vc7",
                                  "openfoam_binary_gz_decomposed_noC"])
def test_family_gives_the_same_map(tmp_path, name):
    """The map from the export equals the map from the netCDF it came from (the
    ParaView one with its masked columns missing in the reference too). Tolerance:
    exact exports 1e-9; the float32 files (Tecplot, OpenFOAM via VTK, EnSight, vc7) move φ and the
    nodes by ~1e-7, measured 1.0e-4 relative in one critical speed near speed_max (a
    shallow growth-rate crossing); asserted 1e-3."""
    path, opts, tol = _export(name, tmp_path)
    ref = REF.copy(deep=True)
    if name == "paraview_csv":
        ref["phi_x"][:, :3] = np.nan
        ref["phi_y"][:, :3] = np.nan
    ref.attrs["diameter"] = opts["diameter"]
    wf.write_field(ref, tmp_path / "ref.nc")
    ref_opts = {"diameter": opts["diameter"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = stability_map(_map_case(path, opts))
        b = stability_map(_map_case(tmp_path / "ref.nc", ref_opts))
    rtol = 1e-3 if tol == FLOAT32 else 1e-9
    np.testing.assert_allclose(a.critical_speed, b.critical_speed, rtol=rtol)
    np.testing.assert_array_equal(a.no_data_reason, b.no_data_reason)
    assert np.isfinite(b.critical_speed).sum() >= 10
    assert float(a.critical_speed.min()) == pytest.approx(float(b.critical_speed.min()),
                                                          rel=rtol)


def test_paraview_masked_points_are_missing_not_zero(tmp_path):
    """Regression: masked points (vtkValidPointMask = 0, velocity 0) were data."""
    path, opts, _ = _export("paraview_csv", tmp_path)
    ds = wf.read_field(path, **opts)
    assert np.isnan(ds.phi_x.values[:, :3]).all()
    assert ds.attrs["masked_samples"] == 3 * REF.sizes["y"]


def test_davis_isvalid_is_honoured_through_tecplot(tmp_path):
    """DaVis' isValid = 0 rows (velocities written as 0) are missing, not zero flow."""
    path, opts = samples.tecplot(REF, tmp_path, "POINT", invalid_rows=2)
    ds = wf.read_field(path, **opts)
    assert np.isnan(ds.phi_x.values[:2]).all() and not np.isnan(ds.phi_x.values[2:]).any()
    assert ds.attrs["masked_samples"] == 2 * REF.sizes["x"]


def test_meshless_openfoam_case_of_a_regular_mesh_loses_no_edge(tmp_path):
    """Regression: the cell centres of a regular mesh (the C-field route, no polyMesh)
    lost their last row and column to the regrid (1.7 % missing)."""
    case = tmp_path / "c"
    gx, gy = np.meshgrid(REF.x.values, REF.y.values)
    n = gx.size
    (case / "340").mkdir(parents=True)
    for name, arr in (("C", np.column_stack([gx.ravel(), gy.ravel(), np.full(n, 0.05)])),
                      ("UMean", np.column_stack([REF.phi_x.values.ravel(),
                                                 REF.phi_y.values.ravel(), np.zeros(n)]))):
        rows = "\n".join(f"({a:.17g} {b:.17g} {c:.17g})" for a, b, c in arr)
        (case / "340" / name).write_text(
            "FoamFile { version 2.0; format ascii; class volVectorField; }\n"
            f"internalField nonuniform List<vector>\n{n}\n(\n{rows}\n)\n;\n")
    ds = wf.read_field(case, diameter=1.0, reference_speed=1.0)
    assert ds.sizes == REF.sizes
    assert not np.isnan(ds.phi_x.values).any()
    np.testing.assert_allclose(ds.phi_x, REF.phi_x, atol=1e-12)


def test_a_grid_to_rounding_is_that_grid(tmp_path):
    """Points of a grid with relative noise 1e-13 (cell centres computed in floating
    point) are that grid, not a scattered cloud regridded with edge losses."""
    rng = np.random.default_rng(1)
    gx, gy = np.meshgrid(REF.x.values, REF.y.values)
    jx = gx * (1 + 1e-13 * rng.standard_normal(gx.shape))
    jy = gy + 1e-13 * rng.standard_normal(gy.shape)
    ds = wf.io.gridding.points_to_field(jx, jy, REF.phi_x.values, REF.phi_y.values,
                                        where="jittered", length_unit="D",
                                        reference_speed=1.0)
    assert ds.sizes == REF.sizes and "regridded_from_points" not in ds.attrs
    np.testing.assert_allclose(ds.phi_x, REF.phi_x, atol=1e-15)


def _analytic(h=0.1):
    from wakeflutter.core.fields import GaussianWake

    wake = GaussianWake(1.2, virtual_origin=-1.0)
    x = np.arange(4.0, 12.0 + h / 2, h)
    y = np.arange(-2.0, 2.0 + h / 2, h)
    gx, gy = np.meshgrid(x, y)
    f = wake.evaluate(gx, gy)
    return wake, x, y, gx, gy, f["phi_x"], f["phi_y"]


def test_small_gaps_are_filled_within_the_harmonic_error(tmp_path):
    """1 % of the interior nodes missing (PIV outliers): all filled, each within the
    leading error of harmonic inpainting, |h² ∇²φ / 4| ≤ h² max|∇²φ| / 4, taken here with
    a factor 2 for the rare 2–4-node clusters; ∇²φ of the analytic wake by central
    differences of the analytic field itself (step 1e-3 D), not of the grid."""
    wake, x, y, gx, gy, px, py = _analytic()
    rng = np.random.default_rng(5)
    holes = np.zeros(px.shape, dtype=bool)
    holes.ravel()[rng.choice(px.size, px.size // 100, replace=False)] = True
    holes[[0, -1], :] = holes[:, [0, -1]] = False
    ds = wf.io.fields.canonical_field(x, y, np.where(holes, np.nan, px),
                                      np.where(holes, np.nan, py), diameter=0.03,
                                      reference_speed=1.0)
    wf.write_field(ds, tmp_path / "h.nc")
    got = wf.read_field(tmp_path / "h.nc")
    assert got.attrs["filled_nodes"] == int(holes.sum()) and got.attrs["missing_nodes"] == 0
    e = 1e-3
    for comp, truth in (("phi_x", px), ("phi_y", py)):
        lap = sum(wake.evaluate(gx + dx, gy + dy)[comp] for dx, dy in
                  ((e, 0), (-e, 0), (0, e), (0, -e))) - 4 * truth
        bound = 2 * 0.1**2 * np.abs(lap / e**2).max() / 4
        err = np.abs(got[comp].values - truth)[holes]
        assert err.max() <= bound, (comp, err.max(), bound)
    kept = wf.read_field(tmp_path / "h.nc", fill=False)
    assert int(np.isnan(kept.phi_x.values).sum()) == int(holes.sum())
    assert kept.attrs["filled_nodes"] == 0


def test_large_holes_and_edge_holes_stay_missing(tmp_path):
    _, x, y, gx, gy, px, py = _analytic()
    px = px.copy()
    px[10:13, 10:13] = np.nan       # 9 nodes: larger than the 4 filled
    px[0, 30] = np.nan              # on the edge
    px[20, 40] = np.nan             # isolated interior: filled
    ds = wf.io.fields.canonical_field(x, y, px, py, diameter=0.03, reference_speed=1.0)
    wf.write_field(ds, tmp_path / "h.nc")
    got = wf.read_field(tmp_path / "h.nc")
    assert np.isnan(got.phi_x.values[10:13, 10:13]).all() and np.isnan(got.phi_x[0, 30])
    assert np.isfinite(got.phi_x[20, 40]) and got.attrs["filled_nodes"] == 1


def test_pivlab_one_percent_invalid_keeps_the_map(tmp_path):
    """PIVlab's masked vectors (vector type 0, 1 % of the interior) are filled, so the
    map keeps its data; before, every missing node took 16 cells' stencils with it."""
    path, opts, mask = samples.pivlab_txt(REF, tmp_path)
    ds = wf.read_field(path, **opts)
    assert ds.attrs["masked_samples"] == int((~mask).sum()) == ds.attrs["filled_nodes"]
    assert not np.isnan(ds.phi_x.values).any()
    field = wf.open_field(ds)
    gx, gy = np.meshgrid(np.linspace(4, 20, 33), np.linspace(-3, 3, 25))
    assert np.isfinite(field.evaluate(gx, gy)["phi_x"]).all()


@pytest.mark.parametrize("theta", [180.0, 90.0, -90.0])
def test_flow_direction_turns_the_field_into_wakeflutters_frame(tmp_path, theta):
    """The reference turned by θ (points and vectors), read with flow_direction = θ,
    is the reference again."""
    gx, gy = np.meshgrid(REF.x.values, REF.y.values)
    c, s = np.cos(np.radians(theta)), np.sin(np.radians(theta))
    px, py = REF.phi_x.values, REF.phi_y.values
    xs, ys = c * gx - s * gy, s * gx + c * gy
    us, vs = c * px - s * py, s * px + c * py
    lines = ["x,y,u,v"] + [f"{a:.17g},{b:.17g},{u:.17g},{v:.17g}" for a, b, u, v in
                           zip(xs.ravel(), ys.ravel(), us.ravel(), vs.ravel(), strict=True)]
    (tmp_path / "r.csv").write_text("\n".join(lines) + "\n")
    ds = wf.read_field(tmp_path / "r.csv", length_unit="D", reference_speed=1.0,
                       flow_direction=theta)
    assert ds.sizes == REF.sizes
    np.testing.assert_allclose(ds.phi_x, px, atol=1e-12)
    np.testing.assert_allclose(ds.phi_y, py, atol=1e-12)


def test_z_plane_picks_the_level(tmp_path):
    x, y = REF.x.values[:40], REF.y.values[:30]
    g = pyvista.RectilinearGrid(x, y, np.array([0.0, 0.5]))
    gx, gy = np.meshgrid(x, y)
    u = np.concatenate([np.full(gx.size, 1.0), np.full(gx.size, 0.8)])
    g.point_data["UMean"] = np.column_stack([u, 0 * u, 0 * u])
    g.save(tmp_path / "slab.vtr")
    ds = wf.read_field(tmp_path / "slab.vtr", length_unit="D", reference_speed=1.0,
                       z_plane=0.4)
    np.testing.assert_allclose(ds.phi_x, 0.8)


def test_field_info_names_format_and_reader(tmp_path, capsys):
    path, _, _ = _export("paraview_csv", tmp_path)
    assert main(["field", "info", str(path), "--diameter", "1", "--reference-speed", "12",
                 "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["format"] == "ParaView CSV" and rep["reader"] == "pandas"
    assert rep["masked_samples"] == 3 * REF.sizes["y"]
    assert main(["field", "info", str(path), "--diameter", "1", "--reference-speed", "12"]) == 0
    out = capsys.readouterr().out
    assert "format           ParaView CSV" in out and "reader           pandas" in out


# --- random text dialects -------------------------------------------------------------------

_GX, _GY = np.meshgrid(np.linspace(2.0, 6.0, 6), np.linspace(-1.0, 1.0, 5))
_PX = 1.0 - 0.3 * np.exp(-_GY**2) / _GX
_PY = 0.05 * _GY / _GX


@settings(max_examples=40, deadline=None)
@given(sep=st.sampled_from([",", ";", "\t", " "]), comma=st.booleans(), bom=st.booleans(),
       notes=st.lists(st.text(st.characters(blacklist_categories=("Cs", "Cc", "Zl", "Zp")),
                              max_size=30), max_size=3),
       unit=st.sampled_from(["mm", "m"]), style=st.sampled_from(["[{}]", "({})"]),
       order=st.permutations(range(4)), names=st.sampled_from(
           [("x", "y", "u", "v"), ("Points:0", "Points:1", "U:0", "U:1"),
            ("X", "Y", "Vx", "Vy"), ("x-coordinate", "y-coordinate", "x-velocity",
                                     "y-velocity")]))
def test_text_dialects_give_the_same_field(tmp_path_factory, sep, comma, bom, notes, unit,
                                           style, order, names):
    """Separators, decimal commas (with a non-comma separator), a BOM, free-text ``#``
    notes, units in the headers, any column order and naming: the same field as the
    arrays written (to 1e-12, the printed digits)."""
    comma = comma and sep != ","
    d_m, v0 = 0.03, 10.0
    scale = 1000.0 if unit == "mm" else 1.0
    cols = [_GX.ravel() * d_m * scale, _GY.ravel() * d_m * scale, _PX.ravel() * v0,
            _PY.ravel() * v0]
    units = [unit, unit, "m/s", "m/s"]
    header = [f"{names[i]} {style.format(units[i])}" for i in order]
    rows = [sep.join(f"{cols[i][k]:.17g}".replace(".", ",") if comma else f"{cols[i][k]:.17g}"
                     for i in order) for k in range(_GX.size)]
    text = "\n".join([f"# {n}".replace("\n", " ") for n in notes] + [sep.join(header)] + rows)
    p = tmp_path_factory.mktemp("dialect") / "t.csv"
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode() + b"\n")
    ds = wf.read_field(p, diameter=d_m, reference_speed=v0)
    np.testing.assert_allclose(ds.x, _GX[0], atol=1e-12)
    np.testing.assert_allclose(ds.y, _GY[:, 0], atol=1e-12)
    np.testing.assert_allclose(ds.phi_x, _PX, atol=1e-12)
    np.testing.assert_allclose(ds.phi_y, _PY, atol=1e-12)


def test_time_mean_keeps_rms_and_covariance(tmp_path):
    """A netCDF time series (m/s): --time-mean gives the mean φ and keeps the rms and the
    covariance of the fluctuations, against numpy's own mean/std/cov of the same series
    (population statistics, ddof = 0), divided by V0 (V0² for the covariance)."""
    rng = np.random.default_rng(11)
    x, y = np.linspace(2, 8, 13), np.linspace(-2, 2, 9)
    u = 10.0 + rng.normal(0, 0.8, (60, y.size, x.size))
    v = 0.3 * (u - 10.0) + rng.normal(0, 0.5, u.shape)
    xr.Dataset({"u": (("time", "y", "x"), u, {"units": "m s-1"}),
                "v": (("time", "y", "x"), v, {"units": "m s-1"})},
               coords={"x": ("x", x, {"units": "m"}), "y": ("y", y, {"units": "m"})}
               ).to_netcdf(tmp_path / "ts.nc")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = wf.read_field(tmp_path / "ts.nc", diameter=1.0, reference_speed=10.0,
                           time_mean=True)
    np.testing.assert_allclose(ds.phi_x, u.mean(axis=0) / 10.0, rtol=1e-12)
    np.testing.assert_allclose(ds.phi_x_rms, u.std(axis=0) / 10.0, rtol=1e-10)
    np.testing.assert_allclose(ds.phi_y_rms, v.std(axis=0) / 10.0, rtol=1e-10)
    cov = ((u - u.mean(0)) * (v - v.mean(0))).mean(0)
    np.testing.assert_allclose(ds.phi_xy_covariance, cov / 100.0, rtol=1e-10)
    wf.write_field(ds, tmp_path / "out.nc")
    with xr.open_dataset(tmp_path / "out.nc") as back:
        assert "phi_x_rms" in back and back.attrs["time_mean_of"] == "60 samples along 'time'"


def test_physical_units_example_maps_like_its_netcdf(tmp_path):
    """examples/piv_field.toml (a PIV-style CSV in mm and m/s, origin moved) maps like the
    same nodes of data/cylinder_wake_re100.nc given in D: the CSV was written from every
    second node of it with 12 significant digits, so φ agrees to ~1e-12 and the critical
    speeds to 1e-6 relative (asserted)."""
    import tomllib

    example = ROOT / "examples" / "piv_field.toml"
    sub = REF.isel(x=slice(None, None, 2), y=slice(None, None, 2))
    wf.write_field(sub, tmp_path / "sub.nc")
    case = tomllib.loads(example.read_text())
    case["field"] = {"file": str(tmp_path / "sub.nc"), "diameter": 0.0281}
    ref = stability_map(case)
    got = wf.stability_map(str(example))
    assert np.isfinite(ref.critical_speed).sum() >= 50
    np.testing.assert_allclose(got.critical_speed, ref.critical_speed, rtol=1e-6)
    np.testing.assert_array_equal(got.no_data_reason, ref.no_data_reason)
    # the example file is what the script writes
    path, _ = samples.example_piv_csv(REF, tmp_path / "again.csv")
    assert path.read_bytes() == (ROOT / "data" / "piv_wake_mm.csv").read_bytes()


@pytest.mark.parametrize("route", ["ascii_meshless_C", "binary_mesh", "binary_gz_decomposed"])
def test_openfoam_3d_case_gives_the_chosen_plane(tmp_path, route):
    """A 3-D OpenFOAM case (three cell layers at z = -0.1, 0, 0.1 m, layer k holding the
    wake times 1 + 0.1 k): ``z_plane`` takes the layer nearest it and ``region`` cuts it,
    the same canonical field as the netCDF of that layer's data (its nodes in the region
    selected by xarray) — by the C-field route without a mesh (ASCII, exact to the printed digits)
    and by VTK's reader with a mesh, reconstructed or decomposed (float32 rounding)."""
    import shutil

    kw = {"fmt": "ascii" if route.startswith("ascii") else "binary",
          "compress": "gz" in route, "decomposed": "decomposed" in route, "layers": 3}
    case, opts = samples.openfoam_case(REF, tmp_path, **kw)
    if route == "ascii_meshless_C":
        shutil.rmtree(case / "constant")
    tol = EXACT if route == "ascii_meshless_C" else FLOAT32
    plane = REF.copy(deep=True)
    plane["phi_x"] = plane.phi_x * samples.layer_factor(2)
    plane["phi_y"] = plane.phi_y * samples.layer_factor(2)
    plane.attrs["diameter"] = 1.0
    wf.write_field(plane, tmp_path / "plane.nc")
    for region in (None, [4.0, 10.0, -2.0, 2.0]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = wf.read_field(case, z_plane=0.08, region=region, **opts)
        ref = wf.read_field(tmp_path / "plane.nc")
        if region is not None:      # the netCDF's nodes within the region (inclusive)
            ref = ref.sel(x=slice(region[0] - 1e-9, region[1] + 1e-9),
                          y=slice(region[2] - 1e-9, region[3] + 1e-9))
        assert ds.sizes == ref.sizes
        if region is not None:
            assert ds.sizes["x"] < REF.sizes["x"] and float(ds.x.min()) >= 4.0
        np.testing.assert_allclose(ds.x, ref.x, rtol=0, atol=2e-6 if tol == FLOAT32 else 1e-9)
        np.testing.assert_allclose(ds.y, ref.y, rtol=0, atol=2e-6 if tol == FLOAT32 else 1e-9)
        np.testing.assert_allclose(ds.phi_x, ref.phi_x, rtol=0, atol=tol)
        np.testing.assert_allclose(ds.phi_y, ref.phi_y, rtol=0, atol=tol)
    bottom = wf.read_field(case, z_plane=-0.1, **opts)       # the other end: layer 0
    np.testing.assert_allclose(bottom.phi_x, REF.phi_x, rtol=0, atol=tol)
    from wakeflutter.errors import FieldError

    with pytest.raises(FieldError, match=r"3 z levels \(-0.1, 0, 0.1\).*z_plane"):
        wf.read_field(case, **opts)


def test_ensight_time_steps(tmp_path):
    """A transient EnSight Gold case (VTK's writer: step 0 the wake times 0.5, step 1 the
    wake): the last step by default, ``time=0`` the first."""
    path, opts = samples.ensight_case(REF, tmp_path)
    assert "time values" in path.read_text()
    last = wf.read_field(path, **opts)
    first = wf.read_field(path, time="0", **opts)
    np.testing.assert_allclose(last.phi_x, REF.phi_x, rtol=0, atol=FLOAT32)
    np.testing.assert_allclose(first.phi_x, 0.5 * REF.phi_x, rtol=0, atol=FLOAT32)
    assert last.attrs["source_format"] == "EnSight Gold, point data"


def test_davis_mask_and_sets(tmp_path, capsys):
    """DaVis (lvpyio's writer): masked vectors (velocities stored as 0) are missing, not
    zero flow; a set of two buffers is refused with the sequence route, and that route
    ('SET/B*.vc7' --time-mean) gives the mean of the two (0.5 and 1 times the wake)."""
    pytest.importorskip("lvpyio", reason="DaVis files need the 'davis' extra")
    path, opts = samples.davis_vc7(REF, tmp_path, invalid_rows=2)
    ds = wf.read_field(path, **opts)
    assert np.isnan(ds.phi_x.values[:2]).all() and not np.isnan(ds.phi_x.values[2:]).any()
    assert ds.attrs["masked_samples"] == 2 * REF.sizes["x"]
    two, opts = samples.davis_set(REF, tmp_path, scales=(0.5, 1.0), name="two")
    from wakeflutter.errors import FieldError

    with pytest.raises(FieldError, match=r"a set of 2 buffers.*B\*\.vc7' --time-mean"):
        wf.read_field(two, **opts)
    out = tmp_path / "mean.nc"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["field", "import", str(tmp_path / "two" / "B*.vc7"), "-o", str(out),
                     "--time-mean", "--diameter", "0.03", "--origin", "100", "-50",
                     "--reference-speed", "12", "--sampling-interval", "0.01"]) == 0
    capsys.readouterr()
    mean = xr.load_dataset(out)
    np.testing.assert_allclose(mean.phi_x, 0.75 * REF.phi_x, rtol=0, atol=FLOAT32)
    np.testing.assert_allclose(mean.phi_x_rms, 0.25 * np.abs(REF.phi_x), rtol=0, atol=FLOAT32)


def _warped_vtu(folder):
    """The layered wake (four cell layers 0.1 m thick, layer k the wake times 1 + 0.1 k)
    as a .vtu of hexahedra whose points are shifted in z by 0.03 sin(2 pi x / 5) m: cell
    data, the cells not in z layers."""
    xv, yv = samples._vertices(REF.x.values), samples._vertices(REF.y.values)
    zv = 0.1 * (np.arange(5) - 2.0)
    gx, gy, gz = np.meshgrid(xv, yv, zv, indexing="ij")
    mesh = pyvista.StructuredGrid(gx, gy, gz + samples.warp_z(gx, 0.03))
    # structured cells run x fastest, then y, then z
    px = np.stack([REF.phi_x.values * samples.layer_factor(k) for k in range(4)])
    py = np.stack([REF.phi_y.values * samples.layer_factor(k) for k in range(4)])
    mesh.cell_data["UMean"] = np.column_stack([px.ravel(), py.ravel(), 0 * px.ravel()]) * 12
    path = folder / "warped.vtu"
    mesh.cast_to_unstructured_grid().save(path)
    return path, {"diameter": 1.0, "reference_speed": 12.0}


@pytest.mark.parametrize("route", ["openfoam_mesh", "openfoam_decomposed", "vtu_cells"])
def test_3d_mesh_not_in_layers_is_cut_with_the_plane(tmp_path, route):
    """A 3-D mesh whose cells are not in z layers (four layers bent by 0.03 sin(2 pi x/5)
    m, so the cell centres' z vary along x and no z level is a plane): ``z_plane`` cuts
    the mesh with VTK's cutter. Every column's cut lies inside one cell of the layer
    holding z_plane (|bend| 0.03 < 0.05, the distance from the layer's mid-plane to its
    faces), so the cut gives that layer's data at the nodes: the netCDF of that layer to
    float32 rounding. Before, the nearest z level was a strip of a few x columns."""
    if route == "vtu_cells":
        case, opts = _warped_vtu(tmp_path)
    else:
        case, opts = samples.openfoam_case(REF, tmp_path, fmt="binary", layers=4, warp=0.03,
                                           with_c=False, decomposed="decomposed" in route)
    for z_plane, layer in ((0.05, 2), (-0.05, 1)):
        plane = REF.copy(deep=True)
        plane["phi_x"] = plane.phi_x * samples.layer_factor(layer)
        plane["phi_y"] = plane.phi_y * samples.layer_factor(layer)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = wf.read_field(case, z_plane=z_plane, **opts)
        assert ds.sizes == REF.sizes
        assert "cut at z" in ds.attrs["source_reader" if route != "vtu_cells"
                                      else "source_format"]
        np.testing.assert_allclose(ds.x, REF.x, rtol=0, atol=2e-6)
        np.testing.assert_allclose(ds.y, REF.y, rtol=0, atol=2e-6)
        np.testing.assert_allclose(ds.phi_x, plane.phi_x, rtol=0, atol=FLOAT32)
        np.testing.assert_allclose(ds.phi_y, plane.phi_y, rtol=0, atol=FLOAT32)


def test_cut_interpolates_point_data_and_keeps_masks(tmp_path):
    """Point data on a bent 3-D grid (the vertices of four layers shifted by 0.03
    sin(2 pi x/5) m), cut at z = 0.05 m: the plane crosses only the vertical edges, at the
    vertex columns, where VTK interpolates linearly — exact for the linear field
    u = 1 + 0.02 x + 0.05 y + 0.5 z, v = 0.1 z (checked to float32 rounding); a vertex
    with vtkValidPointMask = 0 below the plane makes its column's cut point missing
    (with fill=False), never a blend of data and a masked value."""
    x, y = np.linspace(2.0, 12.0, 21), np.linspace(-2.0, 2.0, 11)
    zv = 0.1 * (np.arange(5) - 2.0)
    gx, gy, gz = np.meshgrid(x, y, zv, indexing="ij")
    gz = gz + samples.warp_z(gx, 0.03)
    mesh = pyvista.StructuredGrid(gx, gy, gz)
    pts = np.asarray(mesh.points)
    u = 1 + 0.02 * pts[:, 0] + 0.05 * pts[:, 1] + 0.5 * pts[:, 2]
    mesh.point_data["U"] = np.column_stack([u, 0.1 * pts[:, 2], 0 * u])
    mask = np.ones(mesh.n_points)
    hit = np.flatnonzero(np.isclose(pts[:, 0], 7.0) & np.isclose(pts[:, 1], 0.0)
                         & (np.abs(pts[:, 2] - samples.warp_z(7.0, 0.03)) < 1e-9))
    assert hit.size == 1                       # the vertex (7, 0) on the layer face z = 0
    mask[hit] = 0
    mesh.point_data["vtkValidPointMask"] = mask
    mesh.save(tmp_path / "bent.vts")
    ds = wf.read_field(tmp_path / "bent.vts", z_plane=0.05, length_unit="D",
                       reference_speed=1.0, fill=False)
    assert ds.sizes == {"y": y.size, "x": x.size}
    ex, ey = np.meshgrid(x, y)
    expect = 1 + 0.02 * ex + 0.05 * ey + 0.5 * 0.05
    expect[np.isclose(ey, 0.0) & np.isclose(ex, 7.0)] = np.nan
    np.testing.assert_allclose(ds.phi_x, expect, rtol=0, atol=FLOAT32)
    np.testing.assert_allclose(ds.phi_y.values[~np.isnan(expect)], 0.005, rtol=0,
                               atol=FLOAT32)
    assert ds.attrs["masked_samples"] == 1


def test_field_info_of_an_imported_file_keeps_the_import_counts(tmp_path, capsys):
    """`field import` of a PIVlab export with 1 % invalid vectors fills them; the
    written file must still say so when it is read again (it said 0 before: the
    filled nodes are finite now, so a fresh read cannot see them)."""
    path, opts, mask = samples.pivlab_txt(REF, tmp_path)
    invalid = int((~mask).sum())
    assert invalid > 0
    args = ["field", "import", str(path), "-o", str(tmp_path / "piv.nc")]
    for key, val in opts.items():
        args += [f"--{key.replace('_', '-')}", str(val)]
    assert main(args) == 0
    capsys.readouterr()
    assert main(["field", "info", str(tmp_path / "piv.nc"), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["masked_samples"] == invalid and rep["filled_nodes"] == invalid
    again = wf.read_field(tmp_path / "piv.nc")
    assert again.attrs["filled_nodes"] == invalid
