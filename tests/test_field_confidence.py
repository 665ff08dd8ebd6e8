"""How much of a map is the field's noise (issue #18 item 4): ``[map] field_confidence``.

The sequences are analytic: a Gaussian far wake (wf.fields.GaussianWake) sampled on a
grid, its second half of snapshots either the same as the first (halves identical) or
the same wake shifted across the stream. The reference for the flags is independent of
the confidence code: the two half-window mean fields are evaluated from the analytic
wake by the test itself, written as two ordinary canonical field files, mapped with the
public ``stability_map`` each, and compared by the rule the flags state (kind differs;
else (max - min) / min of the critical speeds beyond the threshold).
"""

import numpy as np
import pytest
import xarray as xr

import wakeflutter as wf
from wakeflutter.errors import CaseError
from wakeflutter.io.statistics import import_sequence, statistics_info
from wakeflutter.maps import stability_map, write_map
from wakeflutter.runner import run_map

D, V0 = 0.0281, 10.0                     # the Drake conductor: a twin bundle
GX = np.arange(2.0, 22.01, 0.25)         # field grid [D]
GY = np.arange(-3.0, 3.01, 0.125)
MX = [6.0, 8.0, 10.0, 12.0, 14.0, 16.0]  # map positions [D]
MY = [float(v) for v in np.round(np.arange(-1.5, 1.51, 0.25), 6)]
WAKE = wf.fields.GaussianWake(drag_coefficient=1.0)
SHIFT = 0.3                              # [D]: the second half's wake moved across
N = 32                                   # snapshots (16 per half)
DT = 0.01                                # [s]


def wake_phi(shift=0.0):
    gx, gy = np.meshgrid(GX, GY)
    ev = WAKE.evaluate(gx, gy - shift)
    return ev["phi_x"], ev["phi_y"]


def write_sequence(path, second_shift):
    """u, v [m s-1] on (time, y, x): the wake plus a v' street of whole periods (8
    samples) in each half; the second half's wake shifted by ``second_shift`` [D]."""
    k = np.arange(N)
    street = np.tile(0.05 * np.sin(2 * np.pi * np.arange(8) / 8), N // 8)[:, None, None]
    u = np.empty((N, GY.size, GX.size))
    v = np.empty_like(u)
    for part, shift in ((slice(0, N // 2), 0.0), (slice(N // 2, N), second_shift)):
        px, py = wake_phi(shift)
        u[part] = V0 * px
        v[part] = V0 * (py + street[part])
    ds = xr.Dataset({"u": (("time", "y", "x"), u, {"units": "m s-1"}),
                     "v": (("time", "y", "x"), v, {"units": "m s-1"})},
                    coords={"time": ("time", k * DT, {"units": "s"}),
                            "x": ("x", GX * D, {"units": "m"}),
                            "y": ("y", GY * D, {"units": "m"})})
    ds.to_netcdf(path)
    return path


def write_canonical(path, shift):
    """The half-window mean of the test's own analytic wake as a plain canonical file."""
    px, py = wake_phi(shift)
    # the street's mean over 16 samples (2 whole periods) is 0 to rounding
    xr.Dataset({"phi_x": (("y", "x"), px, {"units": "1"}),
                "phi_y": (("y", "x"), py, {"units": "1"})},
               coords={"x": ("x", GX, {"units": "1"}), "y": ("y", GY, {"units": "1"})}
               ).to_netcdf(path)
    return path


def case(field_file, **map_keys):
    return {"title": "field confidence test",
            "conductor": {"diameter": D, "mass": 1.628, "frequencies": [1.0, 1.1],
                          "damping_ratios": [0.005, 0.005], "axis_angle": 10.0,
                          "drag_coefficient": 1.0},
            "field": {"file": str(field_file)},
            "map": {"speed_max": 60.0, "x": MX, "y": MY, **map_keys}}


@pytest.fixture(scope="module")
def shifted(tmp_path_factory):
    """The imported shifted sequence and its confidence map, and the two reference maps."""
    tmp = tmp_path_factory.mktemp("shifted")
    out = tmp / "wake.nc"
    import_sequence(write_sequence(tmp / "seq.nc", SHIFT), out, diameter=D,
                    reference_speed=V0)
    conf = stability_map(case(out, field_confidence=True))
    refs = [stability_map(case(write_canonical(tmp / f"half{k}.nc", s)))
            for k, s in ((1, 0.0), (2, SHIFT))]
    return tmp, out, conf, refs


def expected_flags(a, b, threshold):
    ka, kb = a["instability"].values, b["instability"].values
    va, vb = a["critical_speed"].values, b["critical_speed"].values
    unstable = np.isin(ka, (1, 2, 4)) & (ka == kb)
    lo, hi = np.fmin(va, vb), np.fmax(va, vb)
    rel = np.where(unstable, (hi - lo) / lo, 0.0)
    flags = np.where(ka != kb, 2, np.where(unstable & (rel > threshold), 1, 0))
    return flags, np.where(unstable, hi - lo, np.nan), rel


def test_shifted_half_flags_where_the_independent_half_maps_differ(shifted):
    _, _, conf, (a, b) = shifted
    flags, spread, rel = expected_flags(a, b, 0.05)
    # positions within rounding of the threshold could go either way: none here
    assert not np.any(np.abs(rel - 0.05) < 1e-6)
    np.testing.assert_array_equal(conf["field_confidence"].values, flags)
    # the two half means of the file equal the test's wakes to rounding (sums of 16
    # equal snapshots, velocities scaled by V0 and back): spreads to 1e-6 relative
    np.testing.assert_allclose(conf["critical_speed_spread"].values, spread, rtol=1e-6,
                               atol=1e-9)
    # a test that can fail: the shift makes each flag happen and leaves converged places
    counts = np.bincount(conf["field_confidence"].values.ravel(), minlength=3)
    assert counts[0] > 0 and counts[1] > 0 and counts[2] > 0, counts
    # the full-window map is the ordinary map of the file's mean field
    plain = stability_map(case(shifted[1]))
    np.testing.assert_array_equal(conf["critical_speed"].values, plain["critical_speed"].values)
    at = conf["field_confidence"].attrs
    assert at["flag_meanings"] == "converged critical_speed_changed kind_changed"
    assert at["confidence_threshold"] == 0.05
    assert conf["critical_speed_spread"].attrs["units"] == "m s-1"


def test_a_larger_threshold_flags_fewer_speed_changes(shifted):
    tmp, out, conf, (a, b) = shifted
    loose = stability_map(case(out, field_confidence=True, confidence_threshold=0.5))
    flags, _, _ = expected_flags(a, b, 0.5)
    np.testing.assert_array_equal(loose["field_confidence"].values, flags)
    assert (loose["field_confidence"].values == 1).sum() < \
        (conf["field_confidence"].values == 1).sum()


def test_identical_halves_are_converged_everywhere(tmp_path):
    out = tmp_path / "wake.nc"
    import_sequence(write_sequence(tmp_path / "seq.nc", 0.0), out, diameter=D,
                    reference_speed=V0)
    ds = xr.load_dataset(out)
    for v in ("phi_x", "phi_y"):
        np.testing.assert_array_equal(ds[f"{v}_half1"].values, ds[f"{v}_half2"].values)
        assert ds[f"{v}_half1"].attrs["units"] == "1"
    m = stability_map(case(out, field_confidence=True))
    assert (m["field_confidence"].values == 0).all()
    unstable = np.isin(m["instability"].values, (1, 2, 4))
    assert unstable.any()
    np.testing.assert_array_equal(m["critical_speed_spread"].values[unstable], 0.0)
    assert np.isnan(m["critical_speed_spread"].values[~unstable]).all()


def test_half_means_and_field_info(shifted):
    _, out, _, _ = shifted
    ds = xr.load_dataset(out)
    px1, _ = wake_phi(0.0)
    px2, _ = wake_phi(SHIFT)
    np.testing.assert_allclose(ds["phi_x_half1"].values, px1, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ds["phi_x_half2"].values, px2, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ds["phi_x"].values, 0.5 * (px1 + px2), rtol=0, atol=1e-14)
    d = np.fmax(np.abs(px1 - px2), np.abs(wake_phi(0.0)[1] - wake_phi(SHIFT)[1]))
    share = 100 * (d > 0.01).mean()
    assert f"; {share:.1f} % of the {d.size} grid points differ by more than 0.01" in \
        statistics_info(out)[-1]


def test_default_is_the_plain_map_and_an_analytic_field_is_refused(shifted, tmp_path):
    _, out, _, _ = shifted
    plain = stability_map(case(out))
    assert "field_confidence" not in plain and "critical_speed_spread" not in plain
    analytic = {**case(out, field_confidence=True),
                "field": {"model": "gaussian-wake", "drag_coefficient": 1.0}}
    with pytest.raises(CaseError, match="analytic field has no averaging noise"):
        stability_map(analytic)
    bare = write_canonical(tmp_path / "bare.nc", 0.0)        # no half-window means
    with pytest.raises(CaseError, match="phi_x_half1"):
        stability_map(case(bare, field_confidence=True))


def test_runner_streams_resumes_and_writes_the_flags(shifted, tmp_path):
    _, out, conf, _ = shifted
    c = case(out, field_confidence=True)
    target = tmp_path / "map.nc"
    assert run_map(c, target, chunk_size=12, stop_after=2) is None
    assert not target.exists()
    done = run_map(c, target, chunk_size=12, resume=True)
    back = xr.load_dataset(target)
    for v in ("field_confidence", "critical_speed_spread", "critical_speed", "instability"):
        np.testing.assert_array_equal(done[v].values, conf[v].values, err_msg=v)
        np.testing.assert_array_equal(back[v].values, conf[v].values, err_msg=v)
    assert back["field_confidence"].dtype == np.int8
    # a changed threshold is a different run: the resume refuses, naming the case
    assert run_map(c, tmp_path / "m2.nc", chunk_size=12, stop_after=1) is None
    with pytest.raises(wf.errors.UsageError, match="case"):
        run_map(case(out, field_confidence=True, confidence_threshold=0.1),
                tmp_path / "m2.nc", chunk_size=12, resume=True)


def test_map_file_and_plot_carry_the_flags(shifted, tmp_path):
    pytest.importorskip("matplotlib")
    from wakeflutter.plot.maps import plot_map

    _, _, conf, _ = shifted
    write_map(conf, tmp_path / "m.nc")
    back = xr.load_dataset(tmp_path / "m.nc")
    np.testing.assert_array_equal(back["field_confidence"].values,
                                  conf["field_confidence"].values)
    pngs = plot_map(back, tmp_path / "m.png")
    assert all(p.exists() for p in map(__import__("pathlib").Path, pngs))


def test_cli_import_info_map_json_and_plot(shifted, tmp_path, capsys):
    """The whole path by the CLI: import, info, a map with the flags (summary, JSON)."""
    import json

    from wakeflutter.case.toml import to_toml
    from wakeflutter.cli.main import main

    tmp, _, conf, _ = shifted
    wake = tmp_path / "wake.nc"
    assert main(["field", "import", str(tmp / "seq.nc"), "-o", str(wake), "--time-mean",
                 "--diameter", str(D), "--reference-speed", str(V0)]) == 0
    assert main(["field", "info", str(wake)]) == 0
    assert "grid points differ by more than 0.01" in capsys.readouterr().out
    c = case("wake.nc", field_confidence=True)
    (tmp_path / "case.toml").write_text(to_toml(c))
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"), "--plot",
                 str(tmp_path / "m.png"), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    flags = conf["field_confidence"].values
    assert summary["field_confidence"] == {
        "threshold": 0.05, "converged": int((flags == 0).sum()),
        "critical_speed_changed": int((flags == 1).sum()),
        "kind_changed": int((flags == 2).sum())}
    assert (tmp_path / "m.png").stat().st_size > 0
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m2.nc"),
                 "--no-progress"]) == 0
    assert "field confidence " in capsys.readouterr().out


def test_confidence_map_is_cf_clean(shifted, tmp_path):
    """The IOOS compliance checker (cf:1.10) finds no error and no warning in a map with
    the flags (flag_values / flag_meanings, units of the spread)."""
    pytest.importorskip("compliance_checker")
    from .test_cf import check

    write_map(shifted[2], tmp_path / "m.nc")
    errors, warnings = check(tmp_path / "m.nc", tmp_path)
    assert errors == [] and warnings == [], (errors, warnings)


@pytest.mark.timeout(300)    # a cluster that dies fails the test instead of hanging CI
def test_on_a_dask_cluster_the_flags_are_the_serial_ones(shifted, tmp_path):
    """The Dask paths (maps.stability_map over apply_ufunc blocks, runner chunks on a
    client) carry the sub-average fields with the model: the same bits."""
    distributed = pytest.importorskip("dask.distributed")
    _, out, conf, _ = shifted
    c = case(out, field_confidence=True)
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
    try:
        a = stability_map(c, chunk_size=20, scheduler=cluster.scheduler_address)
        b = run_map(c, tmp_path / "m.nc", chunk_size=20, scheduler=cluster.scheduler_address)
    finally:
        cluster.close()
    for ds in (a, b):
        for v in ("field_confidence", "critical_speed_spread", "critical_speed"):
            np.testing.assert_array_equal(ds[v].values, conf[v].values, err_msg=v)


def test_superposed_wakes_use_each_files_halves(shifted):
    """[[field.wakes]]: the file entry is replaced by its halves, the analytic entry kept;
    the reference maps superpose the test's own half files the same way."""
    tmp, out, _, _ = shifted

    def wakes(file):
        c = case(file)
        c["field"] = {"wakes": [{"file": str(file), "offset": [0.0, 0.0]},
                                {"model": "gaussian-wake", "drag_coefficient": 1.0,
                                 "offset": [0.0, 4.0]}]}
        return c

    conf = stability_map({**wakes(out), "map": {**wakes(out)["map"], "field_confidence": True}})
    a, b = (stability_map(wakes(tmp / f"half{k}.nc")) for k in (1, 2))
    flags, spread, _ = expected_flags(a, b, 0.05)
    np.testing.assert_array_equal(conf["field_confidence"].values, flags)
    np.testing.assert_allclose(conf["critical_speed_spread"].values, spread, rtol=1e-6,
                               atol=1e-9)
    assert (flags != 0).any() and (flags == 0).any()


def test_sweep_streams_and_resumes_the_flags(shifted, tmp_path):
    _, out, _, _ = shifted
    c = {**case(out, field_confidence=True), "sweep": {"conductor.axis_angle": [0.0, 10.0]}}
    whole = stability_map(c)
    assert whole["field_confidence"].dims == ("axis_angle", "y", "x")
    target = tmp_path / "s.nc"
    assert run_map(c, target, chunk_size=24, stop_after=3) is None
    done = run_map(c, target, chunk_size=24, resume=True)
    for v in ("field_confidence", "critical_speed_spread", "critical_speed"):
        np.testing.assert_array_equal(done[v].values, whole[v].values, err_msg=v)


@pytest.mark.parametrize("lift", [{"wake_lift": "diameter-average"},
                                  {"wake_lift": "blevins", "wake_lift_coefficient": 0.5}])
def test_sub_averages_get_the_body_size_correction_of_the_full_mean(shifted, lift):
    """With a wake_lift correction each half is mapped as the full mean is: its spread is
    that of the two halves' own maps with the same correction (each half's own lift)."""
    tmp, out, _, _ = shifted

    def with_lift(c):
        c["conductor"].update(lift)
        return c

    conf = stability_map(with_lift(case(out, field_confidence=True)))
    refs = [stability_map(with_lift(case(tmp / f"half{k}.nc"))) for k in (1, 2)]
    flags, spread, _ = expected_flags(*refs, 0.05)
    np.testing.assert_array_equal(conf["field_confidence"].values, flags)
    np.testing.assert_allclose(conf["critical_speed_spread"].values, spread, rtol=1e-6,
                               atol=1e-9)
