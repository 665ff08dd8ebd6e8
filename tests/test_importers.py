"""Importers: analytic round trips through every format, convergence of the interpolated
values (≥ h³) and gradients (≥ h²), missing data, coefficient tables."""

import math
import warnings

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from scipy.interpolate import RectBivariateSpline

import wakeflutter as wf
from wakeflutter.core.fields import FIELD_KEYS, GaussianWake, Sink
from wakeflutter.errors import CoefficientError, FieldError
from wakeflutter.io.coefficients import write_coefficients

WAKE = GaussianWake(1.2, virtual_origin=-1.0)
SINK = Sink(3.0, 16.0)   # the sink lies outside the sampled region
RNG = np.random.default_rng(7)
QX = RNG.uniform(5.0, 11.0, 400)
QY = RNG.uniform(-1.5, 1.5, 400)


def sample(field, h):
    x = np.arange(4.0, 12.0 + h / 2, h)
    y = np.arange(-2.0, 2.0 + h / 2, h)
    gx, gy = np.meshgrid(x, y)
    f = field.evaluate(gx, gy)
    return x, y, gx, gy, f["phi_x"], f["phi_y"]


def write_netcdf(tmp, field, h):
    x, y, _, _, px, py = sample(field, h)
    ds = wf.io.fields.canonical_field(x, y, px, py, diameter=0.03, reference_speed=10.0,
                                      source="analytic")
    p = tmp / f"f{h}.nc"
    wf.write_field(ds, p)
    return p, {}


def write_csv_mm_dimensional_shuffled_descending(tmp, field, h):
    """Millimetres, velocities in m/s at V0 = 12 m/s, rows in descending then shuffled
    order, origin moved: the body centre at (100 mm, -50 mm) in source coordinates."""
    x, y, gx, gy, px, py = sample(field, h)
    d_mm, v0 = 30.0, 12.0
    xs = gx * d_mm + 100.0
    ys = gy * d_mm - 50.0
    df = pd.DataFrame({"x [mm]": xs.ravel()[::-1], "y [mm]": ys.ravel()[::-1],
                       "U:0": px.ravel()[::-1] * v0, "U:1": py.ravel()[::-1] * v0})
    df = df.iloc[RNG.permutation(len(df))]
    p = tmp / f"f{h}.csv"
    df.to_csv(p, index=False)
    return p, {"diameter": 0.03, "origin": (100.0, -50.0), "reference_speed": v0}


def write_whitespace_paraview_names(tmp, field, h):
    x, y, gx, gy, px, py = sample(field, h)
    p = tmp / f"f{h}.txt"
    with open(p, "w") as fh:
        fh.write("# Points:0 Points:1 Points:2 U:0 U:1 U:2\n")
        for a, b, c, d in zip(gx.ravel(), gy.ravel(), px.ravel(), py.ravel(), strict=True):
            fh.write(f"{a:.17g} {b:.17g} 0 {c:.17g} {d:.17g} 0\n")
    return p, {"length_unit": "D", "reference_speed": 1.0}


def write_netcdf_descending_xy_order(tmp, field, h):
    """Descending coordinates, variables stored on (x, y), NETCDF3, CF standard names."""
    x, y, _, _, px, py = sample(field, h)
    ds = xr.Dataset(
        {"u": (("x", "y"), px[::-1, ::-1].T, {"standard_name": "x_wind", "units": "1"}),
         "v": (("x", "y"), py[::-1, ::-1].T, {"standard_name": "y_wind", "units": "1"})},
        coords={"x": ("x", x[::-1], {"axis": "X", "units": "1"}),
                "y": ("y", y[::-1], {"axis": "Y", "units": "1"})})
    p = tmp / f"d{h}.nc"
    ds.to_netcdf(p, format="NETCDF3_64BIT")
    return p, {}


WRITERS = [write_netcdf, write_csv_mm_dimensional_shuffled_descending,
           write_whitespace_paraview_names, write_netcdf_descending_xy_order]


def errors(field, opened):
    exact = field.evaluate(QX, QY)
    got = opened.evaluate(QX, QY)
    val = max(np.abs(got[k] - exact[k]).max() for k in ("phi_x", "phi_y"))
    grad = max(np.abs(got[k] - exact[k]).max() for k in FIELD_KEYS[2:])
    return val, grad


@pytest.mark.parametrize("writer", WRITERS, ids=lambda w: w.__name__)
@pytest.mark.parametrize("field", [WAKE, SINK], ids=["gaussian-wake", "sink"])
def test_round_trip_converges(tmp_path, writer, field):
    """Halving h must cut the value error by ≥ 8 (h³) and the gradient error by ≥ 4 (h²).
    The not-a-knot bicubic spline is O(h⁴) / O(h³), so these floors hold with margin;
    they would fail for a linear interpolant (h², h) or a wrong unit or origin (O(1))."""
    errs = []
    # the sink's flow is no wake: its outer rows run at 0.36 of the free stream, which the
    # wake-edge check refuses (a wrong reference speed, for a wake): check=False
    check = field is not SINK
    for h in (0.4, 0.2, 0.1):
        path, opts = writer(tmp_path, field, h)
        errs.append(errors(field, wf.open_field(path, **opts, check=check)))
    (v1, g1), (v2, g2), (v3, g3) = errs
    assert v1 / v2 >= 8 and v2 / v3 >= 8, errs
    assert g1 / g2 >= 4 and g2 / g3 >= 4, errs
    assert v3 < 1e-4 and g3 < 1e-3


def test_all_formats_give_the_same_field(tmp_path):
    opened = []
    for w in WRITERS:
        path, opts = w(tmp_path, WAKE, 0.2)
        opened.append(wf.open_field(path, **opts))
    ref = opened[0].evaluate(QX, QY)
    for other in opened[1:]:
        got = other.evaluate(QX, QY)
        for k in FIELD_KEYS:
            np.testing.assert_allclose(got[k], ref[k], rtol=1e-9, atol=1e-11)


def test_scattered_points_are_regridded_within_linear_error(tmp_path):
    """Scattered samples (4000 random points, mean spacing 0.09 D) are regridded.
    Even linear interpolation on a triangle of edge h errs by at most h²/8 · max|φ''|; the
    Delaunay triangles of a random scatter have edges up to ≈ 0.2 D and the wake has
    |∂²φx/∂y²| ≤ 1.4 per D² at x = 5 D, so that bound is ≈ 7e-3: we assert 1e-2 on values,
    which the local cubic regridding meets a fortiori (its orders, and its gradients, are
    tested in tests/test_regrid_accuracy.py)."""
    n = 4000
    x = RNG.uniform(4.0, 12.0, n)
    y = RNG.uniform(-2.0, 2.0, n)
    f = WAKE.evaluate(x, y)
    p = tmp_path / "scattered.csv"
    pd.DataFrame({"x": x, "y": y, "u": f["phi_x"], "v": f["phi_y"]}).to_csv(p, index=False)
    ds = wf.read_field(p, length_unit="D", reference_speed=1.0)
    assert ds.attrs["regridded_from_points"] == n
    opened = wf.open_field(ds)
    got = opened.evaluate(QX, QY)
    exact = WAKE.evaluate(QX, QY)
    ok = np.isfinite(got["phi_x"])
    assert ok.mean() > 0.9
    assert np.abs(got["phi_x"][ok] - exact["phi_x"][ok]).max() < 1e-2


def test_regridding_leaves_far_nodes_missing(tmp_path):
    gx, gy = np.meshgrid(np.linspace(0, 10, 41), np.linspace(-3, 3, 25))
    keep = ~((gx > 4) & (gx < 6))          # a 2 D wide gap with no samples
    x, y = gx[keep] + RNG.normal(0, 0.01, keep.sum()), gy[keep]
    p = tmp_path / "gap.csv"
    pd.DataFrame({"x": x, "y": y, "u": np.ones_like(x), "v": np.zeros_like(x)}).to_csv(
        p, index=False)
    ds = wf.read_field(p, length_unit="D", reference_speed=1.0, grid="scattered",
                       spacing=0.25)
    mid = ds.phi_x.sel(x=slice(4.6, 5.4))
    assert np.isnan(mid.values).all()
    assert np.isfinite(ds.phi_x.sel(x=slice(0.5, 3.0)).values).all()


def test_nan_hole_marks_the_stencil_and_the_margin_of_every_gap():
    x, y, _, _, px, py = sample(WAKE, 0.25)
    ref = RectBivariateSpline(y, x, px, kx=3, ky=3, s=0)     # the complete nodes
    px = px.copy()
    holes = [(7, 10), (8, 10), (3, 20)]
    for j, i in holes:
        px[j, i] = np.nan
    ds = wf.io.fields.canonical_field(x, y, px, py, diameter=0.03, reference_speed=1.0)
    opened = wf.open_field(ds)
    xc, yc = 0.5 * (x[:-1] + x[1:]), 0.5 * (y[:-1] + y[1:])
    gx, gy = np.meshgrid(xc, yc)
    got = opened.evaluate(gx, gy)["phi_x"]
    # every cell whose 4x4 node stencil (i-1 .. i+2, j-1 .. j+2) holds a hole is NaN
    stencil = np.zeros(gx.shape, dtype=bool)
    for j, i in holes:
        stencil[max(j - 2, 0):j + 2, max(i - 2, 0):i + 2] = True
    assert np.isnan(got[stencil]).all()
    # beyond it the spline answers only where the fill (within the range R of φx) moves
    # it by at most 1e-3 R (tests/test_gap_margin.py), and cells 10 nodes away answer
    ok = np.isfinite(got)
    spread = np.nanmax(px) - np.nanmin(px)
    assert np.abs(got[ok] - ref.ev(gy[ok], gx[ok])).max() <= 1e-3 * spread
    far = np.ones(gx.shape, dtype=bool)
    for j, i in holes:
        far[max(j - 10, 0):j + 10, max(i - 10, 0):i + 10] = False
    assert far.any() and ok[far].all()
    # outside the grid: NaN, never extrapolated
    assert np.isnan(opened.evaluate(np.array([x[0] - 0.01, x[-1] + 0.01]),
                                    np.array([0.0, 0.0]))["phi_x"]).all()


def test_netcdf_variants(tmp_path):
    """(x, y) order, a time dimension averaged on request, a length-1 z, CF names,
    NETCDF3, masked values."""
    x, y, _, _, px, py = sample(WAKE, 0.25)
    t = np.arange(3)
    u = np.stack([px * 10.0 + d for d in (-0.1, 0.0, 0.1)])[:, None, :, :]  # time, z, y, x
    v = np.stack([py * 10.0] * 3)[:, None, :, :]
    raw = xr.Dataset(
        {"wind_u": (("time", "z", "y_pos", "x_pos"), u,
                    {"standard_name": "x_wind", "units": "m s-1"}),
         "wind_v": (("time", "z", "y_pos", "x_pos"), v,
                    {"standard_name": "y_wind", "units": "m s-1"})},
        coords={"x_pos": ("x_pos", x * 0.03, {"axis": "X", "units": "m"}),
                "y_pos": ("y_pos", y * 0.03, {"axis": "Y", "units": "m"}),
                "time": t, "z": [0.0]},
        attrs={"reference_speed": 10.0},
    ).transpose("time", "z", "x_pos", "y_pos")
    p = tmp_path / "raw3.nc"
    raw.to_netcdf(p, format="NETCDF3_64BIT")
    with pytest.raises(FieldError, match="time_mean"):
        wf.read_field(p, diameter=0.03)
    ds = wf.read_field(p, diameter=0.03, time_mean=True)
    np.testing.assert_allclose(ds.phi_x.values, px, rtol=1e-12)
    np.testing.assert_allclose(ds.phi_y.values, py, rtol=1e-12, atol=1e-15)
    assert ds.attrs["reference_speed"] == 10.0


def test_missing_variables_are_listed(tmp_path):
    p = tmp_path / "bad.nc"
    xr.Dataset({"temperature": (("y", "x"), np.zeros((5, 5)))},
               coords={"x": np.arange(5.0), "y": np.arange(5.0)}).to_netcdf(p)
    with pytest.raises(FieldError, match="temperature"):
        wf.read_field(p, length_unit="D")


def test_reference_speed_auto_warns_with_value(tmp_path):
    x, y, gx, gy, px, py = sample(WAKE, 0.25)
    p = tmp_path / "dim.csv"
    pd.DataFrame({"x": gx.ravel(), "y": gy.ravel(), "u": 8.0 * px.ravel(),
                  "v": 8.0 * py.ravel()}).to_csv(p, index=False)
    with pytest.raises(FieldError, match="reference_speed"):
        wf.read_field(p, length_unit="D")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        ds = wf.read_field(p, length_unit="D", reference_speed="auto")
    assert any("estimated" in str(m.message) for m in w)
    # the edge of a wake 2 D off its axis is within 1 % of the free stream
    assert ds.attrs["reference_speed"] == pytest.approx(8.0, rel=0.01)


def test_almost_regular_grid_is_an_error(tmp_path):
    gx, gy = np.meshgrid(np.linspace(0, 10, 21), np.linspace(-3, 3, 13))
    gx = gx + RNG.normal(0, 0.002, gx.shape)
    p = tmp_path / "jitter.csv"
    pd.DataFrame({"x": gx.ravel(), "y": gy.ravel(), "u": 1.0, "v": 0.0}).to_csv(p, index=False)
    with pytest.raises(FieldError, match="almost a regular"):
        wf.read_field(p, length_unit="D", reference_speed=1.0)
    ds = wf.read_field(p, length_unit="D", reference_speed=1.0, grid="scattered")
    assert "regridded_from_points" in ds.attrs


def test_canonical_file_is_cf_and_atomic(tmp_path):
    x, y, _, _, px, py = sample(WAKE, 0.5)
    ds = wf.io.fields.canonical_field(x, y, px, py, diameter=0.03, reference_speed=10.0)
    p = tmp_path / "canon.nc"
    wf.write_field(ds, p)
    back = xr.open_dataset(p)
    assert back.attrs["Conventions"].startswith("CF")
    # positions over D are not spatial axes in CF's sense (no axis = "X"), and
    # coordinates carry no _FillValue (CF 2.5.1)
    assert "axis" not in back.x.attrs and back.phi_x.attrs["units"] == "1"
    assert "_FillValue" not in back.x.encoding
    assert "wakeflutter" in back.attrs["history"]
    assert back.phi_x.encoding.get("zlib")
    back.close()
    assert not list(tmp_path.glob("*.part"))


# --- coefficient tables -------------------------------------------------------------------

def _curves(alpha_deg):
    a = np.radians(alpha_deg)
    return 1.2 + 0.3 * np.sin(a) ** 2, 0.5 * np.sin(2 * a), 0.05 * np.sin(a)


def test_coefficient_tables_all_forms_agree(tmp_path):
    alpha = np.arange(-30.0, 30.1, 2.5)
    cd, cl, cm = _curves(alpha)
    forms = []
    write_coefficients(tmp_path / "wind.csv", alpha, cd, cl, cm)
    forms.append(wf.read_coefficients(tmp_path / "wind.csv"))
    write_coefficients(tmp_path / "body.csv", alpha, cd, cl, cm, frame="body")
    forms.append(wf.read_coefficients(tmp_path / "body.csv"))
    perm = RNG.permutation(alpha.size)
    pd.DataFrame({"Angle (rad)": np.radians(alpha)[perm], "CD": cd[perm], "CL": cl[perm],
                  "CM": cm[perm]}).to_csv(tmp_path / "rad.csv", index=False)
    forms.append(wf.read_coefficients(tmp_path / "rad.csv"))
    q = np.radians(np.linspace(-25, 25, 101))
    ref = forms[0].evaluate(q)
    for other in forms[1:]:
        got = other.evaluate(q)
        for k in ("cd", "cl", "cm", "dcd", "dcl", "dcm"):
            np.testing.assert_allclose(got[k], ref[k], rtol=1e-7, atol=1e-8)
    exact = _curves(np.degrees(q))
    np.testing.assert_allclose(ref["cd"], exact[0], atol=2e-5)


def test_coefficient_query_outside_range_names_it(tmp_path):
    alpha = np.arange(-10.0, 10.1, 2.0)
    write_coefficients(tmp_path / "t.csv", alpha, *_curves(alpha))
    tab = wf.read_coefficients(tmp_path / "t.csv")
    with pytest.raises(CoefficientError, match=r"\[-10, 10\] deg"):
        tab.evaluate(np.radians([12.0]))


def test_full_circle_table_is_periodic(tmp_path):
    alpha = np.arange(0.0, 360.0, 10.0)
    write_coefficients(tmp_path / "circle.csv", alpha, *_curves(alpha))
    tab = wf.read_coefficients(tmp_path / "circle.csv")
    assert tab.periodic
    a = tab.evaluate(np.radians([-5.0, 355.0, 715.0]))
    np.testing.assert_allclose(a["cd"], a["cd"][0], rtol=1e-12)


def test_duplicated_angles_are_averaged_with_warning(tmp_path):
    p = tmp_path / "dup.csv"
    p.write_text("alpha,cd,cl\n0,1.0,0.0\n0,1.2,0.0\n5,1.1,0.1\n10,1.2,0.2\n15,1.3,0.3\n")
    with pytest.warns(UserWarning, match="duplicated"):
        tab = wf.read_coefficients(p)
    assert tab.evaluate(np.array(0.0))["cd"] == pytest.approx(1.1)


@pytest.mark.parametrize("text, match", [
    ("alpha,cd,cl\n0,1,0\n5,1,0\n", "at least 4"),
    ("alpha,cd,cl\n0,1,0\n5,-1,0\n10,1,0\n15,1,0\n", "drag coefficient must be > 0"),
    ("angle,drag\n0,1\n", "lift"),
    ("foo,bar\n0,1\n", "no angle column"),
])
def test_bad_coefficient_tables(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(CoefficientError, match=match):
        wf.read_coefficients(p)


def test_galloping_table_matches_parkinson_smith():
    """data/square_prism_parkinson_smith.csv reproduces the model it tabulates."""
    from pathlib import Path

    from wakeflutter.core.sections import ParkinsonSmithSquare

    path = Path(__file__).parents[1] / "data" / "square_prism_parkinson_smith.csv"
    tab = wf.read_coefficients(path)
    q = np.radians(np.linspace(-10, 10, 41))
    got, exact = tab.evaluate(q), ParkinsonSmithSquare().evaluate(q)
    np.testing.assert_allclose(got["cl"], exact["cl"], atol=2e-3)
    assert got["dcl"][20] - got["cd"][20] == pytest.approx(2.69, rel=0.01)
    assert math.isfinite(float(got["cd"][0]))


@pytest.mark.parametrize("uniform, smoothing", [(True, None), (False, None), (True, 1e-3)],
                         ids=["uniform", "non-uniform", "smoothing"])
def test_fast_bicubic_equals_fitpack(uniform, smoothing):
    """The vectorised basis evaluation equals FITPACK's own ``ev`` to rounding (1e-12 of
    the value scale), values and both derivatives, on uniform grids (arithmetic cell
    index) and non-uniform ones (binary search), including queries exactly on nodes."""
    if uniform:
        x, y = np.linspace(2, 12, 41), np.linspace(-2, 2, 17)
    else:
        x = np.sort(np.concatenate([np.linspace(2, 12, 23), [2.37, 7.91]]))
        y = np.linspace(-2, 2, 17) ** 3 / 4
    gx, gy = np.meshgrid(x, y)
    f = WAKE.evaluate(gx, gy)
    ds = wf.io.fields.canonical_field(x, y, f["phi_x"], f["phi_y"], diameter=0.03,
                                      reference_speed=1.0)
    opened = wf.open_field(ds, smoothing=smoothing)
    qx = np.concatenate([RNG.uniform(2, 12, 500), x, np.full(y.size, x[-1])])
    qy = np.concatenate([RNG.uniform(-2, 2, 500), np.full(x.size, y[3]), y])
    got = opened.evaluate(qx, qy)
    for comp in ("x", "y"):
        sp = opened._splines[f"phi_{comp}"]
        for key, kw in ((f"phi_{comp}", {}), (f"dphi_{comp}_dx", {"dy": 1}),
                        (f"dphi_{comp}_dy", {"dx": 1})):
            ref = sp.ev(qy, qx, **kw)
            assert np.abs(got[key] - ref).max() <= 1e-12 * max(np.abs(ref).max(), 1.0)


def test_smoothing_reduces_noise_in_gradients():
    """With noise σ = 1e-3 on φ (a PIV-like level) the interpolating spline passes through
    the noise and its gradients carry O(σ/h); smoothing = σ (FITPACK s = n σ²) removes most
    of it: the gradient error must drop by at least a factor 3."""
    x, y, gx, gy, px, py = sample(WAKE, 0.1)
    rng = np.random.default_rng(11)
    noisy = [px + rng.normal(0, 1e-3, px.shape), py + rng.normal(0, 1e-3, py.shape)]
    ds = wf.io.fields.canonical_field(x, y, *noisy, diameter=0.03, reference_speed=1.0)
    exact = WAKE.evaluate(QX, QY)
    err = []
    for smoothing in (None, 1e-3):
        got = wf.open_field(ds, smoothing=smoothing).evaluate(QX, QY)
        err.append(np.sqrt(np.mean((got["dphi_x_dy"] - exact["dphi_x_dy"]) ** 2)))
    assert err[1] < err[0] / 3, err
