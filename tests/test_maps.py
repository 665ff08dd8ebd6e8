"""Stability maps: contract of the output, agreement with one-point analysis and with an
independent check, static equilibrium, sweeps, and the shape the literature reports."""

import math

import numpy as np
import pytest
import xarray as xr

import wakeflutter as wf
from wakeflutter.core import stability
from wakeflutter.maps import stability_map, summarize, write_map

from .helpers import drake_case

CASE = drake_case()


def with_(base, **tables):
    import copy

    c = copy.deepcopy(base)
    for t, v in tables.items():
        c.setdefault(t, {}).update(v)
    return c


@pytest.fixture(scope="module")
def gmap():
    return stability_map(CASE)


def test_map_contract(gmap, tmp_path):
    ds = gmap
    assert ds.critical_speed.dims == ("y", "x")
    assert ds.critical_speed.attrs["units"] == "m s-1"
    assert ds.onset_frequency.attrs["units"] == "Hz"
    assert ds.instability.dtype == np.int8
    # issue #11: galloping (one translation DOF) is flag 4, appended so 0-3 keep meaning
    assert list(ds.instability.attrs["flag_values"]) == [0, 1, 2, 3, 4]
    assert ds.instability.attrs["flag_meanings"] == \
        "stable flutter divergence no-data galloping"
    assert "axis_angle = 10.0" in ds.attrs["case_toml"]
    assert ds.attrs["wakeflutter_version"] == wf.__version__
    assert "history" in ds.attrs
    stable = ds.instability.values == 0
    assert np.isnan(ds.critical_speed.values[stable]).all()
    unstable = np.isin(ds.instability.values, (1, 2))
    np.testing.assert_allclose(ds.reduced_velocity.values[unstable],
                               ds.critical_speed.values[unstable] / (0.95 * 0.0281))
    p = tmp_path / "m.nc"
    write_map(ds, p)
    back = xr.open_dataset(p)
    np.testing.assert_array_equal(back.instability.values, ds.instability.values)
    back.close()


def test_map_equals_point_analysis(gmap):
    rng = np.random.default_rng(3)
    for _ in range(8):
        i, j = rng.integers(gmap.sizes["x"]), rng.integers(gmap.sizes["y"])
        x, y = float(gmap.x[i]), float(gmap.y[j])
        res = wf.analyze_point(CASE, x, y)
        code = int(gmap.instability.values[j, i])
        assert res.instability == stability.INSTABILITY_NAMES[code]
        if res.critical_speed is not None:
            assert gmap.critical_speed.values[j, i] == pytest.approx(res.critical_speed,
                                                                    rel=1e-12)


def test_explicit_position_lists_and_outside_field():
    ds = stability_map(CASE, x=[-2.0, 10.0], y=[0.0, 1.0])
    # x = -2 D is upstream of the Gaussian wake's virtual origin: no data, never an error
    assert (ds.instability.sel(x=-2.0) == stability.NO_DATA).all()
    assert (ds.no_data_reason.sel(x=-2.0) == 1).all()
    s = summarize(ds)
    assert s["counts"]["no-data"] == 2
    assert s["no_data_reasons"]["outside_field_or_missing_data"] == 2


def test_literature_shape(gmap):
    """Unstable bands off the centreline near the wake half-width, not on the centreline
    nor outside the wake — outside meaning a deficit below 0.1 % of the centreline value,
    |y| > b √(log2 1000) ≈ 3.15 b (at 2.7 b, deficit 1 %, high-speed flutter still
    occurs, and rightly: the gradients are not yet zero)."""
    from wakeflutter.core.fields import GaussianWake

    ds = gmap
    unstable = np.isin(ds.instability.values, (1,))
    b = GaussianWake(1.0).half_width(ds.x.values)          # half width per x
    y = ds.y.values[:, None]
    outside = np.abs(y) > math.sqrt(math.log2(1000.0)) * b[None, :]
    assert not unstable[outside].any()
    band = (np.abs(y) > 0.3 * b[None, :]) & (np.abs(y) < 2.0 * b[None, :])
    assert unstable[band].mean() > 0.3
    centre = np.abs(ds.y.values) < 1e-9
    assert not unstable[centre].any()
    # lowest critical speed sits in the band
    low = summarize(ds)["lowest_critical_speed"]
    bx = float(GaussianWake(1.0).half_width(low["x"]))
    assert 0.3 * bx < abs(low["y"]) < 2.0 * bx


def test_no_flutter_with_equal_frequencies_untilted():
    ds = stability_map(with_(CASE, conductor={"frequencies": [1.0, 1.0], "axis_angle": 0.0}))
    assert (ds.instability.values != stability.FLUTTER).all()


def test_more_damping_raises_critical_speed():
    low = stability_map(CASE)
    high = stability_map(with_(CASE, conductor={"damping_ratios": [0.02, 0.02]}))
    both = np.isfinite(low.critical_speed.values) & np.isfinite(high.critical_speed.values)
    assert both.any()
    assert (high.critical_speed.values[both] >= low.critical_speed.values[both]).all()
    assert np.isfinite(high.critical_speed.values).sum() <= np.isfinite(
        low.critical_speed.values).sum()


def test_sweep_adds_dimensions_equal_to_single_maps():
    case = with_(CASE, sweep={"conductor.axis_angle": [0.0, 20.0],
                              "conductor.frequency_ratio": [1.0, 1.2]})
    ds = stability_map(case)
    assert ds.critical_speed.dims == ("axis_angle", "frequency_ratio", "y", "x")
    one = stability_map(with_(CASE, conductor={"axis_angle": 20.0,
                                                "frequencies": [0.95, 0.95 * 1.2]}))
    np.testing.assert_array_equal(ds.instability.sel(axis_angle=20.0, frequency_ratio=1.2),
                                  one.instability)
    np.testing.assert_allclose(ds.critical_speed.sel(axis_angle=20.0, frequency_ratio=1.2),
                               one.critical_speed, rtol=0, atol=0)


def test_static_equilibrium_map_agrees_with_pointwise_newton():
    """Onset with static equilibrium, checked independently: at 1 ∓ 1e-6 of the reported
    speed the equilibrium (scalar Newton with finite-difference Jacobian) is stable and
    unstable according to plain eigenvalues of the state matrix."""
    from wakeflutter import build_model
    from wakeflutter.engine import linear_system
    from wakeflutter.simulate import static_equilibrium_point

    case = with_(CASE, map={"static_equilibrium": True})
    ds = stability_map(case, x=[10.0, 15.0], y=[-1.5, -1.0])
    assert "deflected_x" in ds
    model = build_model(case)
    checked = 0
    for j in range(ds.sizes["y"]):
        for i in range(ds.sizes["x"]):
            if ds.instability.values[j, i] != stability.FLUTTER:
                continue
            x, y = float(ds.x[i]), float(ds.y[j])
            vc = float(ds.critical_speed.values[j, i])
            growth = []
            for f in (1 - 1e-6, 1 + 1e-6):
                q = static_equilibrium_point(model, x, y, f * vc)
                system = linear_system(model, np.array([x + q[0] / 0.0281]),
                                       np.array([y + q[1] / 0.0281])).system
                c, k = system.at_speed(np.array([f * vc]))
                lam = np.linalg.eigvals(stability.state_matrix(system.mass, c[0], k[0]))
                growth.append(lam.real.max())
            assert growth[0] < 0 < growth[1]
            assert ds.deflected_x.values[j, i] > x       # blown downstream
            checked += 1
    assert checked >= 2


def test_static_equilibrium_lowers_or_shifts_but_stays_close():
    pts = dict(x=[10.0, 20.0], y=[-1.5, -1.0])
    a = stability_map(CASE, **pts)
    b = stability_map(with_(CASE, map={"static_equilibrium": True}), **pts)
    both = np.isfinite(a.critical_speed) & np.isfinite(b.critical_speed)
    rel = np.abs(b.critical_speed - a.critical_speed) / a.critical_speed
    assert float(rel.where(both).max()) < 0.3


def test_default_case_runs_from_anywhere(tmp_path, monkeypatch):
    from wakeflutter.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["map", "--no-progress"]) == 0
    assert (tmp_path / "map.nc").exists() and (tmp_path / "map.png").exists()
    ds = xr.open_dataset(tmp_path / "map.nc")
    assert (ds.instability.values == stability.FLUTTER).any()
    assert math.isfinite(float(ds.critical_speed.min()))
    ds.close()


def test_packaged_wake_is_the_data_file():
    from pathlib import Path

    root = Path(__file__).parents[1]
    shipped = root / "src" / "wakeflutter" / "cases" / "cylinder_wake_re100.nc"
    assert shipped.read_bytes() == (root / "data" / "cylinder_wake_re100.nc").read_bytes()


def test_openfoam_csv_and_case_folder_agree():
    """The OpenFOAM example from its own CSV sample (OpenFOAM's cellPoint interpolation)
    and from the case folder (cell centres, regridded here by local cubic least squares)
    differ by the two interpolations only. Measured: RMS 5.5e-4 in φx over the whole
    sample; max 2.0e-3 from x = 3 D on (8.3e-4 in φy); 2.0e-2 on the sample's upstream
    edge x = 2 D, where the regridded cloud ends and the near wake is steepest (with the
    earlier linear regridding: 4.6e-4, 1.5e-3, 5.6e-4 and 1.8e-2 — the reference is
    itself OpenFOAM's cell-to-point interpolation, not the exact field, so these say the
    two routes agree, not which is nearer the truth). Asserted: RMS < 1e-3 and, from 3 D
    on, max < 3e-3 (under 1 % of the deficit) — numbers from this data, not tolerances to
    make it pass."""
    from pathlib import Path

    root = Path(__file__).parents[1] / "data" / "openfoam_cylinder_re100"
    a = wf.read_field(root / "sample_UMean.csv", diameter=1.0, reference_speed=1.0)
    b = wf.read_field(root / "case", diameter=1.0, reference_speed=1.0, spacing=0.1,
                      region=(2.0, 25.0, -4.0, 4.0))
    bi = b.interp(x=a.x, y=a.y)
    diff = np.abs(a.phi_x - bi.phi_x)
    assert float(np.sqrt((diff**2).mean())) < 1e-3
    assert float(diff.sel(x=slice(3.0, None)).max()) < 3e-3
    assert float(np.abs(a.phi_y - bi.phi_y).sel(x=slice(3.0, None)).max()) < 3e-3


def test_examples_run(tmp_path, monkeypatch):
    """What the README's example commands write, beyond their exit codes and pictures
    (tests/test_products.py::test_readme_commands_run_with_their_plots runs every README
    command as written, plots included, and then calls this check on its outputs), plus the
    commands the README does not list."""
    from pathlib import Path

    from wakeflutter.cli.main import main

    root = Path(__file__).parents[1]
    monkeypatch.chdir(tmp_path)
    assert main(["point", str(root / "examples" / "flow_b.toml"), "--x", "0", "--y", "0",
                 "--json"]) == 0
    assert main(["field", "import", str(root / "data" / "openfoam_cylinder_re100" /
                                        "sample_UMean.csv"), "-o", "imp.nc", "--diameter",
                 "1", "--reference-speed", "1"]) == 0


def check_readme_outputs(out):
    """The variables and dimensions of the README examples' files in the folder ``out``."""
    with xr.open_dataset(out / "sweep.nc") as ds:
        assert ds.critical_speed.dims == ("axis_angle", "frequency_ratio", "damping_ratio",
                                          "y", "x")
    with xr.open_dataset(out / "subspan.nc") as sub:
        assert sub["mode"].attrs["long_name"].startswith("spanwise mode number")
    with xr.open_dataset(out / "response.nc") as resp:
        assert resp["displacement_rms"].dims == ("speed", "component")
        assert resp["displacement_rms_along_span"].dims == ("speed", "z", "component")
        assert resp.attrs["critical_speed"] == pytest.approx(7.2998, rel=1e-4)
    assert (out / "response.png").stat().st_size > 10000


def test_readme_python_snippet_runs(monkeypatch):
    """The README's Python block, executed as written from the repository root."""
    from pathlib import Path

    root = Path(__file__).parents[1]
    text = (root / "README.md").read_text()
    block = text.split("```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(root)
    namespace: dict = {}
    exec(compile(block, "README.md", "exec"), namespace)   # noqa: S102 (our own docs)
    assert namespace["ds"]["critical_speed"].dims == ("y", "x")


def test_sweep_static_equilibrium_on_off():
    ds = stability_map(with_(CASE, sweep={"map.static_equilibrium": [False, True]}),
                       x=[10.0, 15.0], y=[-1.5, -1.0])
    assert ds.critical_speed.dims == ("static_equilibrium", "y", "x")
    assert np.isnan(ds.deflected_x.sel(static_equilibrium=False)).all()
    on = ds.sel(static_equilibrium=True)
    assert np.isfinite(on.deflected_x.where(on.instability == 1)).any()


def test_point_uses_static_equilibrium_like_the_map():
    case = with_(CASE, map={"static_equilibrium": True})
    ds = stability_map(case, x=[10.0], y=[-1.0])
    res = wf.analyze_point(case, 10.0, -1.0)
    assert res.critical_speed == float(ds.critical_speed.values[0, 0])
    assert res.deflected == pytest.approx((float(ds.deflected_x.values[0, 0]),
                                           float(ds.deflected_y.values[0, 0])))
    assert res.to_dict()["deflected_position"] is not None
