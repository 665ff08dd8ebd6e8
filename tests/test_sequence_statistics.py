"""Sequences of snapshots and their fluctuation statistics (issue #18 item 1, #14 item 6).

References are closed forms of the synthetic series the tests build: the rms of a
sinusoid over whole periods, its frequency, the phase of a known delay, Parseval's
identity (exact for whole periods per Welch segment with the Hann window, and for a
boxcar window without overlap as the law of total variance), and the coherence of a
common plus an independent signal. The same physical series is written as a netCDF with a
time dimension, as OpenFOAM time folders (ASCII without a mesh, and with a mesh through
VTK) and as a glob of CSV files: all give the same statistics.
"""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

from wakeflutter.cli.main import main
from wakeflutter.core.statistics import (
    coherence_across_rows,
    fluctuation_statistics,
    welch_segments,
)
from wakeflutter.errors import FieldError
from wakeflutter.io.sequence import read_sequence
from wakeflutter.io.statistics import field_statistics, import_sequence, statistics_info

ROOT = Path(__file__).parents[1]

D, V0 = 0.03, 10.0                      # body diameter [m], free stream [m s-1]
X = np.arange(2.0, 9.5, 1.0)            # [D], 8 columns
Y = np.arange(-1.5, 1.6, 0.5)           # [D], 7 rows
ST0 = 0.21                              # Strouhal number of the synthetic street
F0 = ST0 * V0 / D                       # 70 Hz
DT = 1.0 / (16 * F0)                    # 16 samples per period


def physical_series(n, *, dt=DT, f0=F0, a=1.5, b=0.8, tau=None, v0=V0, noise=0.0, seed=0):
    """u, v [m s-1] on (time, y, x) of a convected street: v′ = a e^{-y²} sin(2π f0 t + φ(x)),
    u′ the same shape with amplitude b delayed by ``tau`` (default a quarter period)."""
    tau = 0.25 / f0 if tau is None else tau
    t = np.arange(n) * dt
    gx, gy = np.meshgrid(X, Y)
    env = np.exp(-gy**2)
    phase = -2 * np.pi * f0 * gx * D / (0.8 * v0)
    arg = 2 * np.pi * f0 * t[:, None, None] + phase
    v = a * env * np.sin(arg)
    u = v0 * (1 - 0.3 * env) + b * env * np.sin(arg - 2 * np.pi * f0 * tau)
    if noise:
        rng = np.random.default_rng(seed)
        u = u + noise * rng.standard_normal(u.shape)
        v = v + noise * rng.standard_normal(v.shape)
    return t, u, v, env


def write_netcdf(path, t, u, v, d=D):
    ds = xr.Dataset({"u": (("time", "y", "x"), u, {"units": "m s-1"}),
                     "v": (("time", "y", "x"), v, {"units": "m s-1"})},
                    coords={"time": ("time", t, {"units": "s"}),
                            "x": ("x", X * d, {"units": "m"}), "y": ("y", Y * d, {"units": "m"})})
    ds.to_netcdf(path)
    return path


def write_csvs(folder, u, v, first=1):
    folder.mkdir(parents=True, exist_ok=True)
    gx, gy = np.meshgrid(X * D, Y * D)
    for k in range(u.shape[0]):
        rows = "\n".join(f"{a:.17g},{b:.17g},{c:.17g},{d:.17g}" for a, b, c, d in zip(
            gx.ravel(), gy.ravel(), u[k].ravel(), v[k].ravel(), strict=True))
        (folder / f"B{k + first:05d}.csv").write_text("x [m],y [m],u [m/s],v [m/s]\n" + rows)
    return folder


def _foam_vector(path, values):
    rows = "\n".join(f"({a:.17g} {b:.17g} {c:.17g})" for a, b, c in values)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("FoamFile { version 2.0; format ascii; class volVectorField; }\n"
                    f"internalField nonuniform List<vector>\n{len(values)}\n(\n{rows}\n)\n;\n")


def write_foam_ascii(case, t, u, v, *, initial=True):
    """A mesh-less case as the ASCII reader reads it: cell centres C [m] in constant/,
    each snapshot's U [m s-1] in a time folder named by its time; a uniform initial
    condition in 0/ (not a snapshot)."""
    gx, gy = np.meshgrid(X * D, Y * D)
    n = gx.size
    _foam_vector(case / "constant" / "C", np.column_stack([gx.ravel(), gy.ravel(), np.zeros(n)]))
    if initial:
        (case / "0").mkdir(parents=True)
        (case / "0" / "U").write_text("FoamFile { version 2.0; format ascii; class "
                                      "volVectorField; }\ninternalField uniform (10 0 0);\n")
    for k in range(u.shape[0]):
        _foam_vector(case / f"{t[k]:.12g}" / "U",
                     np.column_stack([u[k].ravel(), v[k].ravel(), np.zeros(n)]))
    return case


# --- the statistics against closed forms ----------------------------------------------------


def test_sinusoid_rms_strouhal_and_parseval_exact():
    """Whole periods in the record and in every segment (16 per 256-sample segment):
    rms_v = a e^{-y²} / (√2 V0) to rounding, the peak on the bin of f0 D / V0, and
    ∫ psd d(fD/V0) = rms² exactly (Hann's squared window is orthogonal to cos(2ωt) for
    ≥ 2 whole periods per segment)."""
    t, u, v, env = physical_series(1024)
    st_ = fluctuation_statistics(u / V0, v / V0, DT * V0 / D)
    assert st_.segments.segment_length == 256 and st_.segments.segments == 7
    np.testing.assert_allclose(st_.rms_v, 1.5 * env / (math.sqrt(2) * V0), rtol=1e-12)
    np.testing.assert_allclose(st_.rms_u, 0.8 * env / (math.sqrt(2) * V0), rtol=1e-12)
    np.testing.assert_allclose(st_.dominant_frequency_v, ST0, rtol=1e-9)
    df = st_.frequency_resolution
    assert df == pytest.approx(1 / (256 * DT * V0 / D), rel=1e-12)
    np.testing.assert_allclose(st_.psd_v.sum(axis=0) * df, st_.rms_v**2, rtol=1e-10)
    np.testing.assert_allclose(st_.psd_u.sum(axis=0) * df, st_.rms_u**2, rtol=1e-10)


def test_strouhal_off_bin_with_noise_within_half_a_bin():
    """f0 between bins (16.37 periods per segment) and noise of 0.1 a: the dominant
    frequency within half a bin width of f0 D / V0 (the nearest bin of a Hann-windowed
    sinusoid is its largest; the refinement only moves towards f0), and rms_v within
    the closed-form bound of a sinusoid over a non-whole number of periods plus 5
    standard errors of the noise's sample variance."""
    f0 = F0 * (1 + 0.37 / 16)
    n, a, sn = 1024, 1.5, 0.15
    t, u, v, env = physical_series(n, f0=f0, a=a, noise=sn, seed=4)
    dt_r = DT * V0 / D
    st_ = fluctuation_statistics(u / V0, v / V0, dt_r)
    df = st_.frequency_resolution
    err = np.abs(st_.dominant_frequency_v - f0 * D / V0)
    assert err.max() <= df / 2
    assert np.median(err) <= df / 4    # the refinement does help
    theta = 2 * np.pi * f0 * DT
    amp2 = (a * env) ** 2
    # |mean(sin²) - 1/2| <= 1/(2 N |sin θ|); mean(sin)² <= 1/(N |sin θ/2|)²
    bound = amp2 / 2 / (n * abs(math.sin(theta))) + amp2 / (n * math.sin(theta / 2)) ** 2
    var_noise_se = 5 * sn**2 * math.sqrt(2 / n)
    expected = amp2 / 2 + sn**2
    assert np.all(np.abs((st_.rms_v * V0) ** 2 - expected) <= bound + var_noise_se
                  + 2 * a * env * sn * 5 / math.sqrt(n))


def test_boxcar_without_overlap_integrates_to_the_within_segment_variance():
    """Parseval for any series: with a boxcar window, no overlap and the segment means
    removed, ∫ psd df is the mean of the segments' own variances (law of total variance:
    numpy's var of the reshaped series, not the code's intermediates)."""
    rng = np.random.default_rng(7)
    x = rng.standard_normal((4096, 5)) * np.array([1, 2, 3, 0.5, 0.1])
    st_ = fluctuation_statistics(x, x, 0.01, segment_length=512, overlap=0.0,
                                 window="boxcar")
    within = x.reshape(8, 512, 5).var(axis=1).mean(axis=0)
    np.testing.assert_allclose(st_.psd_u.sum(axis=0) * st_.frequency_resolution, within,
                               rtol=1e-10)


def test_cross_spectrum_phase_of_a_delay():
    """u′ = v′ delayed by a quarter period: the cross-spectrum E[conj(U) V] at f0 has the
    phase +π/2 (= 2π f0 τ) and |S_uv| = √(S_uu S_vv) (fully coherent); an eighth-period
    delay gives phase π/4 and a co-spectrum integrating to the covariance a b cos(π/4)/2."""
    for tau, phase in ((0.25 / F0, np.pi / 2), (0.125 / F0, np.pi / 4)):
        t, u, v, env = physical_series(1024, tau=tau)
        st_ = fluctuation_statistics(u / V0, v / V0, DT * V0 / D)
        k = int(np.argmin(np.abs(st_.frequency - ST0)))
        c = st_.csd_uv[k]
        np.testing.assert_allclose(np.angle(c), phase, atol=1e-9)
        np.testing.assert_allclose(np.abs(c), np.sqrt(st_.psd_u[k] * st_.psd_v[k]), rtol=1e-9)
        cov = 1.5 * 0.8 * env**2 * math.cos(2 * np.pi * F0 * tau) / 2 / V0**2
        np.testing.assert_allclose(st_.csd_uv.real.sum(axis=0) * st_.frequency_resolution,
                                   cov, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(st_.covariance_uv, cov, rtol=1e-9, atol=1e-15)


def test_coherence_of_common_plus_independent_noise():
    """v = c(t) + n_p(t), c common to all points, n_p independent, equal variances: the
    true coherence between distinct points is (1/2)² = 0.25 at every frequency, 1 at zero
    separation. Welch's estimate with K ≈ 63 segments has a bias of about
    (1 − γ²)² / K_eff ≈ 0.01–0.02 (Carter, Knapp & Nuttall 1973); its average over ~128
    bins and hundreds of pairs has negligible scatter: 0.25 ± 0.03."""
    rng = np.random.default_rng(11)
    n = 8192
    common = rng.standard_normal((n, 1, 1))
    v = common + rng.standard_normal((n, 7, 40))
    f, coh, pairs = coherence_across_rows(v, 1.0, 4, segment_length=256)
    assert pairs.tolist() == [280, 240, 200, 160, 120]
    np.testing.assert_allclose(coh[:, 0], 1.0, rtol=1e-12)
    inner = coh[1:-1, 1:]
    assert abs(inner.mean() - 0.25) < 0.03
    assert np.all(np.abs(inner.mean(axis=0) - 0.25) < 0.03)


def test_coherence_of_one_pair_is_scipys():
    """For a single pair of rows, the coherence is scipy.signal.coherence of the two
    series (another implementation of the same Welch estimate)."""
    from scipy.signal import coherence

    rng = np.random.default_rng(3)
    c = rng.standard_normal(2048)
    v = np.stack([c + rng.standard_normal(2048), 0.5 * np.roll(c, 3)
                  + rng.standard_normal(2048)], axis=1)[:, :, None]
    f, coh, pairs = coherence_across_rows(v, 0.01, 1, segment_length=128, overlap=0.5)
    f_ref, ref = coherence(v[:, 0, 0], v[:, 1, 0], fs=100.0, nperseg=128, noverlap=64)
    np.testing.assert_allclose(f, f_ref, rtol=1e-12)
    np.testing.assert_allclose(coh[:, 1], ref, rtol=1e-9)
    assert pairs.tolist() == [2, 1]


@settings(max_examples=25, deadline=None)
@given(shift=st.floats(-5.0, 5.0), seed=st.integers(0, 2**16))
def test_statistics_do_not_see_a_constant_added_to_u(shift, seed):
    """Adding a constant to u changes its mean only (each segment's mean is removed)."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((128, 3))
    v = rng.standard_normal((128, 3))
    a = fluctuation_statistics(u, v, 0.1)
    b = fluctuation_statistics(u + shift, v, 0.1)
    scale = 1e-12 * (1 + abs(shift)) ** 2
    np.testing.assert_allclose(b.psd_u, a.psd_u, atol=scale * 128)
    np.testing.assert_allclose(b.csd_uv, a.csd_uv, atol=scale * 128)
    np.testing.assert_allclose(b.rms_u, a.rms_u, atol=scale * 10)
    np.testing.assert_allclose(b.mean_u, a.mean_u + shift, atol=scale * 10)


def test_dominant_frequency_skips_the_zero_bin_and_refines_a_gaussian_peak():
    """A peak exp(-(f - fp)²/2w²) sampled on bins: log psd is a parabola, so the vertex
    is fp exactly; a larger value in the zero bin (leakage of a drift) is not a peak."""
    from wakeflutter.core.statistics import dominant_frequency

    f = np.arange(40) * 0.05
    fp = np.array([0.5123, 1.2377, 0.2])
    psd = np.exp(-(f[:, None] - fp) ** 2 / (2 * 0.07**2))
    psd[0] = 10.0
    np.testing.assert_allclose(dominant_frequency(f, psd), fp, rtol=1e-12)


def test_welch_segmentation_rules():
    assert welch_segments(1024).segment_length == 256
    assert welch_segments(100).segment_length == 16
    assert welch_segments(16).segment_length == 16
    with pytest.raises(ValueError, match="at least 16"):
        welch_segments(10)
    with pytest.raises(ValueError, match="overlap"):
        welch_segments(64, overlap=1.0)


def test_a_nonfinite_sample_makes_that_point_nan_only():
    t, u, v, env = physical_series(256)
    v[10, 2, 3] = np.nan
    st_ = fluctuation_statistics(u / V0, v / V0, DT * V0 / D)
    assert np.isnan(st_.rms_v[2, 3]) and np.isnan(st_.psd_u[:, 2, 3]).all()
    assert np.isfinite(np.delete(st_.rms_v.ravel(), 2 * 8 + 3)).all()


# --- the file: scaling, contract, round trips -------------------------------------------------


def _stats_file(path, **kw):
    return import_sequence(path, None, diameter=D, reference_speed=V0, **kw)


def test_contract_variables_units_and_rescaling(tmp_path):
    """The same flow at two speeds and sizes (velocities × 2.5, time / 2.5 × D ratio)
    gives identical dimensionless statistics; the dimensional PSD V0 D psd(fD/V0)
    integrates to σ² [m² s-2] at each; every contract variable has units '1'."""
    t, u, v, env = physical_series(512)
    a = _stats_file(write_netcdf(tmp_path / "a.nc", t, u, v))
    k, d2 = 2.5, 0.05
    tb = t * (d2 / D) / k
    b = import_sequence(write_netcdf(tmp_path / "b.nc", tb, u * k, v * k, d=d2), None,
                        diameter=d2, reference_speed=V0 * k)
    _ascii_equal(a, b)
    np.testing.assert_allclose(b.x, a.x, rtol=1e-12)
    for name in ("psd_u", "psd_v", "csd_uv_real", "csd_uv_imag", "rms_u", "rms_v",
                 "strouhal_number", "coherence_v"):
        assert a[name].attrs["units"] == "1" and a[name].attrs["long_name"]
    np.testing.assert_allclose(b.reduced_frequency, a.reduced_frequency, rtol=1e-12)
    assert a["psd_v"].dims == ("reduced_frequency", "y", "x")
    assert a["coherence_v"].dims == ("reduced_frequency", "separation")
    for ds, v0, d in ((a, V0, D), (b, V0 * k, d2)):
        f = ds.reduced_frequency.values * v0 / d
        s = v0 * d * ds.psd_v.values
        np.testing.assert_allclose(s.sum(axis=0) * (f[1] - f[0]),
                                   (v * (k if ds is b else 1)).var(axis=0), rtol=1e-9)
    at = a.attrs
    assert at["statistics_snapshots"] == 512 and at["statistics_window"] == "hann"
    assert at["statistics_segment_length"] == 128 and at["statistics_overlap"] == 0.5
    assert at["statistics_sampling_interval"] == pytest.approx(DT, rel=1e-12)
    assert at["statistics_sampling_interval_reduced"] == pytest.approx(DT * V0 / D)
    assert at["statistics_frequency_resolution_reduced"] == pytest.approx(
        1 / (128 * DT * V0 / D))
    assert at["statistics_detrend"] == "constant"
    np.testing.assert_allclose(a.phi_x, 1 - 0.3 * env, rtol=1e-12)   # whole periods
    np.testing.assert_allclose(a.phi_x_rms, a.rms_u)


def _ascii_equal(a, b, rtol=1e-9):
    """The same statistics; the coherence compared where v′ has power (elsewhere, for a
    line spectrum, it is a ratio of rounding errors)."""
    for name in ("phi_x", "phi_y", "psd_u", "psd_v", "csd_uv_real", "csd_uv_imag", "rms_u",
                 "rms_v", "strouhal_number"):
        np.testing.assert_allclose(b[name], a[name], rtol=rtol, atol=1e-13, err_msg=name)
    power = a.psd_v.max(("y", "x")).values > 1e-6 * float(a.psd_v.max())
    assert power.sum() >= 1
    np.testing.assert_allclose(b.coherence_v.values[power], a.coherence_v.values[power],
                               rtol=rtol, err_msg="coherence_v")


def test_netcdf_openfoam_and_csv_glob_give_the_same_statistics(tmp_path):
    t, u, v, _ = physical_series(128)
    nc = _stats_file(write_netcdf(tmp_path / "s.nc", t, u, v), segment_length=32)
    # OpenFOAM times start at Δt (0/ is the initial condition and is skipped)
    case = write_foam_ascii(tmp_path / "case", t + DT, u, v)
    foam = _stats_file(case, segment_length=32)
    csv = _stats_file(str(write_csvs(tmp_path / "piv", u, v) / "B*.csv"),
                      sampling_interval=DT, segment_length=32)
    _ascii_equal(nc, foam)
    _ascii_equal(nc, csv)
    # a list of netCDF files, one snapshot each (PIV exports), in the order given
    files = []
    for k in range(t.size):
        files.append(tmp_path / "frames" / f"frame_{k:04d}.nc")
        files[-1].parent.mkdir(exist_ok=True)
        xr.Dataset({"u": (("y", "x"), u[k], {"units": "m s-1"}),
                    "v": (("y", "x"), v[k], {"units": "m s-1"})},
                   coords={"x": ("x", X * D, {"units": "m"}),
                           "y": ("y", Y * D, {"units": "m"})}).to_netcdf(files[-1])
    _ascii_equal(nc, _stats_file(files[::-1], sampling_interval=DT, segment_length=32))
    assert foam.attrs["statistics_snapshots"] == 128
    assert foam.attrs["statistics_sampling_interval"] == pytest.approx(DT, rel=1e-9)
    written = tmp_path / "out.nc"
    import_sequence(case, written, diameter=D, reference_speed=V0, segment_length=32,
                    time_mean=True)
    back = xr.load_dataset(written)
    _ascii_equal(nc, back)
    assert back["psd_v"].attrs["units"] == "1"
    lines = statistics_info(written)
    assert lines[0].startswith("statistics       128 snapshots")
    assert "St = 0.21 " in lines[1]
    assert lines[3].startswith("convergence")


def test_openfoam_case_with_a_mesh_through_vtk(tmp_path):
    """Time folders of a meshed case (read by VTK's OpenFOAM reader, the cfd extra): the
    same statistics as the netCDF of the same series, to VTK's float32 rounding of the
    velocities (6e-8 of |φ| ≈ 1, i.e. 1e-5 of the smallest fluctuation amplitude here,
    0.0084 in φ; the PSDs compared against 1e-4 of their largest value, as the rounding's
    white noise is far below that level everywhere)."""
    pytest.importorskip("pyvista", reason="a meshed OpenFOAM case needs the 'cfd' extra")
    sys.path.insert(0, str(ROOT / "scripts"))
    import make_reader_samples as samples

    t, u, v, _ = physical_series(32, dt=DT * 4, f0=F0 / 4 * 1.0)
    case = tmp_path / "meshed"
    samples._control_dict(case)
    sizes = samples._write_mesh(case, samples._vertices(X * D), samples._vertices(Y * D),
                                np.array([-0.05, 0.05]), "ascii", False,
                                {"frontAndBack": "empty"})
    for k in range(t.size):
        vel = np.column_stack([u[k].ravel(), v[k].ravel(), np.zeros(u[k].size)])
        samples._write_vector(case / f"{t[k] + 4 * DT:.12g}" / "U", vel, "ascii", False,
                              sizes, {"frontAndBack": "empty"}, "U", "[0 1 -1 0 0 0 0]")
    foam = _stats_file(case, segment_length=16)
    nc = _stats_file(write_netcdf(tmp_path / "s.nc", t, u, v), segment_length=16)
    for name in ("phi_x", "phi_y"):
        np.testing.assert_allclose(foam[name], nc[name], atol=2e-7)
    for name in ("rms_u", "rms_v", "strouhal_number"):
        np.testing.assert_allclose(foam[name], nc[name], rtol=1e-4, err_msg=name)
    for name in ("psd_u", "psd_v", "csd_uv_real", "csd_uv_imag"):
        np.testing.assert_allclose(foam[name], nc[name], rtol=0,
                                   atol=1e-4 * float(np.abs(nc[name]).max()), err_msg=name)
    assert foam.attrs["statistics_snapshots"] == 32


def test_lazy_reading_gives_the_in_memory_result(tmp_path):
    pytest.importorskip("dask")
    t, u, v, _ = physical_series(64)
    pattern = str(write_csvs(tmp_path / "piv", u, v) / "B*.csv")
    seq = read_sequence(pattern, sampling_interval=DT, lazy=True, diameter=D,
                        reference_speed=V0)
    assert type(seq["phi_x"].data).__module__.startswith("dask")
    mem = read_sequence(pattern, sampling_interval=DT, lazy=False, diameter=D,
                        reference_speed=V0)
    np.testing.assert_array_equal(seq["phi_x"].values, mem["phi_x"].values)
    _ascii_equal(field_statistics(mem), field_statistics(seq), rtol=0)
    # netCDF slices and OpenFOAM folders read by dask's threads
    for src in (write_netcdf(tmp_path / "s.nc", t, u, v),
                write_foam_ascii(tmp_path / "case", t + DT, u, v)):
        lazy = read_sequence(src, lazy=True, diameter=D, reference_speed=V0)
        assert type(lazy["phi_y"].data).__module__.startswith("dask")
        np.testing.assert_array_equal(lazy["phi_y"].values, mem["phi_y"].values)


def test_reference_speed_auto_is_taken_once(tmp_path):
    """'auto' is estimated on the first snapshot (median speed of the outermost rows) and
    used for every snapshot: φ = u / that one value throughout."""
    t, u, v, _ = physical_series(32)
    with pytest.warns(UserWarning, match="reference_speed estimated"):
        seq = read_sequence(write_netcdf(tmp_path / "s.nc", t, u, v), diameter=D,
                            reference_speed="auto")
    edge = np.r_[u[0, 0], u[0, -1]], np.r_[v[0, 0], v[0, -1]]
    v0 = float(np.median(np.hypot(*edge)))
    assert seq.attrs["reference_speed"] == pytest.approx(v0, rel=1e-12)
    np.testing.assert_allclose(seq.phi_x.values, u / v0, rtol=1e-12)


def test_lazy_without_dask_names_the_extra(tmp_path, monkeypatch):
    t, u, v, _ = physical_series(32)
    path = write_netcdf(tmp_path / "s.nc", t, u, v)
    monkeypatch.setitem(sys.modules, "dask", None)
    with pytest.raises(FieldError, match="distributed"):
        read_sequence(path, lazy=True, diameter=D, reference_speed=V0)
    assert read_sequence(path, diameter=D, reference_speed=V0).sizes["time"] == 32


def test_missing_nodes_filled_per_snapshot_or_nan(tmp_path):
    """An invalid vector in one snapshot is filled (counted in filled_nodes); with
    fill=False a node missing in a snapshot gets NaN statistics (and the mean of the
    others), the rest unchanged; field info's report reads the file."""
    from wakeflutter.io.fields import read_field
    from wakeflutter.io.report import field_report

    t, u, v, _ = physical_series(32)
    v[5, 3, 4] = np.nan
    path = write_netcdf(tmp_path / "s.nc", t, u, v)
    filled = _stats_file(path)
    assert filled.attrs["filled_nodes"] == 1 and filled.attrs["snapshot_counts_of"] == \
        "all snapshots"
    assert np.isfinite(filled.rms_v.values).all()
    holed = _stats_file(path, fill=False)
    assert np.isnan(holed.rms_v.values[3, 4]) and np.isnan(holed.psd_v.values[:, 3, 4]).all()
    assert np.isnan(holed.strouhal_number.values[3, 4])
    np.testing.assert_allclose(holed.phi_y.values[3, 4], np.nanmean(v[:, 3, 4]) / V0)
    ok = np.ones((7, 8), dtype=bool)
    ok[3, 4] = False
    np.testing.assert_allclose(holed.rms_v.values[ok], filled.rms_v.values[ok], rtol=1e-12)
    out = tmp_path / "out.nc"
    import_sequence(path, out, diameter=D, reference_speed=V0)
    assert xr.load_dataset(out).attrs["filled_nodes"] == 1
    report = field_report(read_field(out), source=str(out))
    assert report["grid"] == [7, 8] and report["missing_fraction"] == 0


def test_halves_convergence_and_info_of_a_drifting_mean(tmp_path):
    """A mean that steps by 0.02 V0 halfway through: the halves differ by 0.02 in φx."""
    t, u, v, _ = physical_series(64)
    u[32:] += 0.02 * V0
    ds = _stats_file(write_netcdf(tmp_path / "s.nc", t, u, v))
    assert ds.attrs["statistics_halves_max_abs_dphi_x"] == pytest.approx(0.02, rel=1e-9)
    assert "max |d phi_x| = 0.02" in statistics_info(ds)[-1]
    # a field without statistics adds no lines (the mean fields of the default wake alone)
    with xr.open_dataset(ROOT / "data" / "cylinder_wake_re100.nc") as f:
        f[["phi_x", "phi_y"]].to_netcdf(tmp_path / "mean_only.nc")
    assert statistics_info(tmp_path / "mean_only.nc") == []


# --- errors -------------------------------------------------------------------------------


def test_a_missing_openfoam_time_folder_is_named(tmp_path):
    t, u, v, _ = physical_series(32)
    case = write_foam_ascii(tmp_path / "case", t + DT, u, v)
    gone = f"{t[10] + DT:.12g}"
    for f in (case / gone).iterdir():
        f.unlink()
    (case / gone).rmdir()
    with pytest.raises(FieldError, match=r"unequal sampling intervals: .*"
                       + f"{t[11] + DT:.12g}".replace(".", r"\.") + ".* expected"):
        _stats_file(case)


def test_a_missing_frame_of_a_glob_is_named(tmp_path):
    t, u, v, _ = physical_series(32)
    folder = write_csvs(tmp_path / "piv", u, v)
    (folder / "B00007.csv").unlink()
    with pytest.raises(FieldError, match=r"B00006\.csv then B00008\.csv .*step of 2, "
                       "expected 1"):
        _stats_file(str(folder / "B*.csv"), sampling_interval=DT)


def test_a_glob_that_cannot_be_put_in_frame_order_is_refused(tmp_path):
    """A stray copy (frame_8b.csv) or a second run in the same glob made the files keep
    their alphabetical order (frame_1, frame_10, frame_11, ..., frame_2): a scrambled
    series whose spectra and Strouhal number were wrong, exit 0. The unpadded names alone
    are ordered by their number (the reference: the padded B*.csv glob)."""
    t, u, v, _ = physical_series(12)
    padded = write_csvs(tmp_path / "piv", u, v)
    loose = tmp_path / "loose"
    loose.mkdir()
    for k in range(12):
        (loose / f"frame_{k + 1}.csv").write_text((padded / f"B{k + 1:05d}.csv").read_text())
    a = _stats_file(str(padded / "B*.csv"), sampling_interval=DT)
    b = _stats_file(str(loose / "frame_*.csv"), sampling_interval=DT)
    np.testing.assert_array_equal(a.phi_x_rms.values, b.phi_x_rms.values)
    (loose / "frame_8b.csv").write_text((padded / "B00008.csv").read_text())
    with pytest.raises(FieldError, match=r"cannot put the 13 files in frame order: .*"
                       r"frame_8b\.csv are not named alike"):
        _stats_file(str(loose / "frame_*.csv"), sampling_interval=DT)
    (loose / "frame_8b.csv").unlink()
    for k in range(12):
        (loose / f"frame_{k + 1}.csv").rename(loose / f"run{'AB'[k // 6]}_{k % 6 + 1}.csv")
    with pytest.raises(FieldError, match=r"runA_1\.csv and runB_1\.csv are not named alike"):
        _stats_file(str(loose / "run*.csv"), sampling_interval=DT)
    for k in range(12):
        (loose / f"run{'AB'[k // 6]}_{k % 6 + 1}.csv").rename(
            loose / f"run{k // 6 + 1}_{k % 6 + 1}.csv")
    with pytest.raises(FieldError, match=r"more than one number changes"):
        _stats_file(str(loose / "run*.csv"), sampling_interval=DT)
    listed = sorted(loose.glob("run*.csv"))
    assert _stats_file(listed, sampling_interval=DT) is not None   # a list: the order given


@pytest.mark.parametrize("units, scale", [("milliseconds", 1e3), ("msec", 1e3),
                                          ("us", 1e6), ("nanoseconds since 2020-01-01", 1e9)])
def test_common_netcdf_time_units_give_the_statistics(tmp_path, units, scale):
    """Time units other than s/ms/min/h made `field import --time-mean` fall back to the
    single-field time mean: exit 0, no spectra, no half-window means. The reference is the
    same series with times in seconds."""
    t, u, v, _ = physical_series(64)
    ref = _stats_file(write_netcdf(tmp_path / "s.nc", t, u, v))
    path = write_netcdf(tmp_path / "t.nc", t, u, v)
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    ds["time"] = ("time", t * scale, {"units": units})
    ds.to_netcdf(tmp_path / "scaled.nc")
    got = _stats_file(tmp_path / "scaled.nc")
    # the times scaled and back differ from t by rounding (1e-16 relative): the spectra
    # agree to 1e-9 where they carry energy; the bins at the leakage floor (1e-35 of a
    # peak of order 1) differ by that rounding, hence the absolute 1e-12 of the peak
    peak = float(np.max(ref.psd_v.values))
    np.testing.assert_allclose(got.psd_v.values, ref.psd_v.values, rtol=1e-9,
                               atol=1e-12 * peak)
    out = tmp_path / "cli.nc"
    assert main(["field", "import", str(tmp_path / "scaled.nc"), "-o", str(out),
                 "--diameter", str(D), "--reference-speed", str(V0), "--time-mean"]) == 0
    assert "psd_v" in xr.load_dataset(out)


def test_unknown_netcdf_time_units_are_an_error_not_a_plain_mean(tmp_path, capsys):
    t, u, v, _ = physical_series(16)
    path = write_netcdf(tmp_path / "t.nc", t, u, v)
    with xr.open_dataset(path) as ds:
        ds = ds.load()
    ds["time"] = ("time", t, {"units": "fortnights"})
    ds.to_netcdf(tmp_path / "odd.nc")
    assert main(["field", "import", str(tmp_path / "odd.nc"), "-o", str(tmp_path / "o.nc"),
                 "--diameter", str(D), "--reference-speed", str(V0), "--time-mean"]) == 1
    assert "units 'fortnights'" in capsys.readouterr().err
    assert not (tmp_path / "o.nc").exists()


def test_a_gap_in_a_netcdf_time_coordinate_is_named(tmp_path):
    t, u, v, _ = physical_series(32)
    keep = np.delete(np.arange(32), 20)
    path = write_netcdf(tmp_path / "s.nc", t[keep], u[keep], v[keep])
    with pytest.raises(FieldError, match=r"time\[20\]\) is 0.00178571 s after .*time\[19\]\), "
                       r"expected 0.000892857 s"):
        _stats_file(path)


def test_a_snapshot_on_another_grid_is_named(tmp_path):
    t, u, v, _ = physical_series(32)
    folder = write_csvs(tmp_path / "piv", u, v)
    lines = (folder / "B00005.csv").read_text().splitlines()
    # drop the last column of points (x = 9 D): a 7 x 7 grid
    kept = [ln for ln in lines[1:] if not ln.startswith(f"{9.0 * D:.17g},")]
    (folder / "B00005.csv").write_text("\n".join([lines[0], *kept]))
    with pytest.raises(FieldError, match=r"B00005\.csv: 7 x 7 grid, x 2 … 8 D.*expected the "
                       r"grid of the first snapshot .*B00001\.csv \(7 x 8 grid, x 2 … 9 D"):
        _stats_file(str(folder / "B*.csv"), sampling_interval=DT)


def test_sequence_usage_errors(tmp_path):
    t, u, v, _ = physical_series(32)
    folder = write_csvs(tmp_path / "piv", u, v)
    with pytest.raises(FieldError, match="no spectra: the sampling interval is unknown "
                       r"\(give sampling_interval"):
        _stats_file(str(folder / "*.csv"), spectra=True)
    with pytest.raises(FieldError, match="no file matches"):
        _stats_file(str(folder / "*.txt"), sampling_interval=DT)
    with pytest.raises(FieldError, match="one file that is not netCDF holds one snapshot"):
        _stats_file(folder / "B00001.csv")
    with pytest.raises(FieldError, match="picks one snapshot"):
        _stats_file(str(folder / "*.csv"), sampling_interval=DT, time="0.1")
    with pytest.raises(FieldError, match="unknown option 'sampling_intervall'"):
        read_sequence(str(folder / "*.csv"), sampling_intervall=DT)
    nc = write_netcdf(tmp_path / "s.nc", t, u, v)
    with pytest.raises(FieldError, match="sampling_interval 0.002 s given, but the source's "
                       "times are 0.000892857 s apart"):
        _stats_file(nc, sampling_interval=0.002)
    with pytest.raises(FieldError, match="option z_plane does not apply to a netCDF time"):
        _stats_file(nc, z_plane=0.0)
    with pytest.raises(FieldError, match="11 snapshots; spectra need at least 16"):
        _stats_file(nc, time_range=(0, 10 * DT), spectra=True)
    with pytest.raises(FieldError, match=r"sampling_interval must be a finite number > 0 "
                       r"\[s\], got -1"):
        read_sequence(nc, diameter=D, reference_speed=V0, sampling_interval=-1.0)


def test_without_times_the_mean_and_rms_are_kept_with_a_warning(tmp_path):
    """No sampling interval (a netCDF time without units, as --time-mean always took): the
    mean, rms and covariance against numpy's of the same series, a one-line warning, no
    spectra; field info says so."""
    t, u, v, _ = physical_series(60, noise=0.3, seed=2)
    path = write_netcdf(tmp_path / "s.nc", t, u, v)
    with xr.open_dataset(path) as raw:
        bare = raw.load()
    del bare["time"].attrs["units"]
    bare.to_netcdf(tmp_path / "bare.nc")
    with pytest.warns(UserWarning, match="spectra not computed.*sampling interval is unknown"):
        ds = _stats_file(tmp_path / "bare.nc")
    assert "psd_v" not in ds and "strouhal_number" not in ds
    np.testing.assert_allclose(ds.phi_x, u.mean(axis=0) / V0, rtol=1e-12)
    np.testing.assert_allclose(ds.rms_u, u.std(axis=0) / V0, rtol=1e-10)
    np.testing.assert_allclose(ds.phi_y_rms, v.std(axis=0) / V0, rtol=1e-10)
    cov = ((u - u.mean(0)) * (v - v.mean(0))).mean(0)
    np.testing.assert_allclose(ds.phi_xy_covariance, cov / V0**2, rtol=1e-10)
    assert ds.attrs["time_mean_of"] == "60 samples along 'time'"
    lines = statistics_info(ds)
    assert lines[0].startswith("statistics       60 snapshots; spectra not computed")
    assert lines[1].startswith("rms") and lines[2].startswith("convergence")


def test_is_sequence(tmp_path):
    from wakeflutter.io.sequence import is_sequence

    t, u, v, _ = physical_series(16)
    assert is_sequence(write_netcdf(tmp_path / "s.nc", t, u, v))
    assert not is_sequence(ROOT / "data" / "cylinder_wake_re100.nc")
    assert not is_sequence(ROOT / "data" / "openfoam_cylinder_re100" / "case")
    assert is_sequence(write_foam_ascii(tmp_path / "case", t + DT, u, v))
    assert is_sequence(str(tmp_path / "piv" / "*.csv"))
    assert is_sequence([tmp_path / "a.csv", tmp_path / "b.csv"])
    assert not is_sequence(tmp_path / "s.nc", time="0.1")


def test_sequence_inputs(tmp_path):
    from wakeflutter.io.sequence import sequence_inputs

    t, u, v, _ = physical_series(3)
    folder = write_csvs(tmp_path / "piv", u, v)
    assert sequence_inputs(str(folder / "B*.csv")) == [folder / f"B0000{k}.csv"
                                                       for k in (1, 2, 3)]
    assert sequence_inputs(folder) == [folder]
    assert sequence_inputs(["a.csv", "b.csv"]) == [Path("a.csv"), Path("b.csv")]


def test_time_range_selects_snapshots(tmp_path):
    t, u, v, _ = physical_series(64)
    seq = read_sequence(write_netcdf(tmp_path / "s.nc", t, u, v), time_range=(t[8], t[39]),
                        diameter=D, reference_speed=V0)
    assert seq.sizes["time"] == 32
    np.testing.assert_allclose(seq.time, t[8:40])
    np.testing.assert_allclose(seq.phi_y.values, v[8:40] / V0, rtol=1e-12)


def test_statistics_file_is_cf_clean(tmp_path):
    """The IOOS compliance checker (cf:1.10) finds no error and no warning."""
    pytest.importorskip("compliance_checker")
    from .test_cf import check

    t, u, v, _ = physical_series(64)
    out = tmp_path / "stats.nc"
    import_sequence(write_netcdf(tmp_path / "s.nc", t, u, v), out, diameter=D,
                    reference_speed=V0)
    errors, warnings = check(out, tmp_path)
    assert errors == [] and warnings == [], (errors, warnings)


def test_single_precision_stores_float32_spectra_within_their_rounding(tmp_path):
    """``single_precision``: psd/csd/coherence are float32 in the file (the mean and rms stay
    float64), equal to the 64-bit ones within float32 rounding (2**-24 relative), and the
    file smaller."""
    t, u, v, _ = physical_series(512, noise=0.05)
    src = write_netcdf(tmp_path / "s.nc", t, u, v)
    a, b = tmp_path / "a.nc", tmp_path / "b.nc"
    import_sequence(src, a, diameter=D, reference_speed=V0)
    import_sequence(src, b, diameter=D, reference_speed=V0, single_precision=True)
    with xr.open_dataset(a) as da, xr.open_dataset(b) as db:
        for name in ("psd_u", "psd_v", "csd_uv_real", "csd_uv_imag", "coherence_v"):
            assert da[name].dtype == np.float64 and db[name].dtype == np.float32, name
            scale = float(np.abs(da[name]).max())
            np.testing.assert_allclose(db[name].values, da[name].values, rtol=2**-23,
                                       atol=2**-23 * scale, err_msg=name)
        for name in ("phi_x", "phi_y", "rms_v", "phi_x_half1"):
            assert db[name].dtype == np.float64
            np.testing.assert_array_equal(db[name].values, da[name].values)
        assert "32-bit" in db.attrs["statistics_precision"]
    assert b.stat().st_size < a.stat().st_size


def test_decomposed_openfoam_case_is_a_sequence_of_its_time_folders(tmp_path):
    """A decomposed case (processor*/ time folders, read by VTK): the project's sample
    writer puts UMean at t = 100 (scaled by 0.5) and t = 340: two snapshots, mean 0.75 φ;
    too few for spectra, which a warning says."""
    pytest.importorskip("pyvista", reason="a decomposed OpenFOAM case needs the 'cfd' extra")
    sys.path.insert(0, str(ROOT / "scripts"))
    import make_reader_samples as samples

    ref = xr.load_dataset(ROOT / "data" / "cylinder_wake_re100.nc").isel(
        x=slice(0, 40), y=slice(0, 30))
    case, opts = samples.openfoam_case(ref, tmp_path, decomposed=True)
    seq = read_sequence(case, field_name="UMean", **opts)
    assert seq.sizes["time"] == 2 and seq.attrs["sampling_interval"] == pytest.approx(240.0)
    with pytest.warns(UserWarning, match="2 snapshots; spectra need at least 16"):
        ds = field_statistics(seq, check=False)
    np.testing.assert_allclose(ds.phi_x, 0.75 * ref.phi_x, atol=2e-7)
    np.testing.assert_allclose(ds.rms_u, 0.25 * np.abs(ref.phi_x), atol=2e-7)


# --- the CLI: `field import SEQ -o OUT.nc --time-mean`, `field info OUT.nc` ---------------

def test_cli_imports_a_glob_and_an_openfoam_case_and_info_reports_the_strouhal_number(
        tmp_path, capsys):

    n = 256
    t, u, v, _ = physical_series(n)
    write_csvs(tmp_path / "piv", u, v)
    write_foam_ascii(tmp_path / "foam", t, u, v)
    common = ["--diameter", str(D), "--reference-speed", str(V0), "--length-unit", "m",
              "--time-mean"]
    glob = str(tmp_path / "piv" / "B*.csv")
    assert main(["field", "import", glob, "-o", str(tmp_path / "piv.nc"),
                 "--sampling-interval", repr(DT), *common]) == 0
    assert main(["field", "import", str(tmp_path / "foam"), "-o", str(tmp_path / "foam.nc"),
                 *common]) == 0
    out = capsys.readouterr().out
    assert out.count("strouhal") == 2
    for name in ("piv.nc", "foam.nc"):
        assert main(["field", "info", str(tmp_path / name), "--json"]) == 0
        report = json.loads(capsys.readouterr().out)
        line = next(s for s in report["statistics"] if s.startswith("strouhal"))
        st_found = float(line.split("St = ")[1].split()[0])
        # the street's own St = f0 D / V0, to half a Welch bin (16 samples a period,
        # 64-sample segments: df D/V0 = ST0 / 4)
        assert abs(st_found - ST0) <= 0.5 * ST0 / 4
        with xr.open_dataset(tmp_path / name) as ds:
            assert {"psd_u", "psd_v", "rms_v", "strouhal_number"} <= set(ds.data_vars)


def test_reimporting_a_statistics_file_says_the_statistics_are_dropped(tmp_path, capsys):
    """`field import STATS.nc -o OUT.nc` keeps the mean field only; it did so silently,
    and a later spectrum = "field" or field_confidence on OUT.nc failed far away."""
    t, u, v, _ = physical_series(64)
    stats = tmp_path / "stats.nc"
    _stats_file(write_netcdf(tmp_path / "s.nc", t, u, v)).to_netcdf(stats)
    assert main(["field", "import", str(stats), "-o", str(tmp_path / "re.nc")]) == 0
    err = capsys.readouterr().err
    assert "are not carried into the output" in err and "psd_u" in err
    assert "psd_u" not in xr.load_dataset(tmp_path / "re.nc")
    plain = tmp_path / "plain.nc"
    xr.load_dataset(tmp_path / "re.nc").to_netcdf(plain)
    assert main(["field", "import", str(plain), "-o", str(tmp_path / "re2.nc")]) == 0
    assert "not carried" not in capsys.readouterr().err


def test_cli_sequence_mistakes_are_one_line_usage_errors(tmp_path, capsys):

    t, u, v, _ = physical_series(32)
    write_csvs(tmp_path / "piv", u, v)
    glob = str(tmp_path / "piv" / "B*.csv")
    base = ["--diameter", str(D), "--reference-speed", str(V0), "--length-unit", "m"]
    # a sequence without --time-mean
    assert main(["field", "import", glob, "-o", str(tmp_path / "a.nc"), *base]) == 2
    assert "add --time-mean" in capsys.readouterr().err
    # --sampling-interval for one field
    one = str(tmp_path / "piv" / "B00001.csv")
    assert main(["field", "import", one, "-o", str(tmp_path / "b.nc"),
                 "--sampling-interval", "0.1", *base]) == 2
    assert "for a sequence" in capsys.readouterr().err
    # the output onto one of the snapshots is refused before anything is read
    before = (tmp_path / "piv" / "B00002.csv").read_bytes()
    assert main(["field", "import", glob, "-o", str(tmp_path / "piv" / "B00002.csv"),
                 "--sampling-interval", repr(DT), "--time-mean", *base]) == 2
    assert (tmp_path / "piv" / "B00002.csv").read_bytes() == before
    assert not (tmp_path / "a.nc").exists() and not (tmp_path / "b.nc").exists()
    # option values out of range are usage errors (they exited 1, as data errors)
    for opt, val in (("--segment-length", "0"), ("--segment-length", "-5"),
                     ("--segment-length", "1"), ("--sampling-interval", "0"),
                     ("--max-reduced-frequency", "-1")):
        extra = [] if opt == "--sampling-interval" else ["--sampling-interval", repr(DT)]
        assert main(["field", "import", glob, "-o", str(tmp_path / "c.nc"), "--time-mean",
                     opt, val, *extra, *base]) == 2, (opt, val)
        assert "expected a" in capsys.readouterr().err
    # without the files' times, --time-range counted frames as seconds (11 frames for
    # "0 10"), and --segment-length had nothing to apply to
    for opts in (["--time-range", "0", "10"], ["--segment-length", "8"]):
        assert main(["field", "import", glob, "-o", str(tmp_path / "c.nc"), "--time-mean",
                     *opts, *base]) == 2, opts
        assert "give --sampling-interval" in capsys.readouterr().err
    with pytest.raises(FieldError, match="time_range needs the snapshots' times"):
        _stats_file(glob, time_range=(0, 10))
    # spectral options on one field
    assert main(["field", "import", one, "-o", str(tmp_path / "b.nc"),
                 "--segment-length", "32", *base]) == 2
    assert "--segment-length are for a sequence" in capsys.readouterr().err
    assert not (tmp_path / "c.nc").exists() and not (tmp_path / "b.nc").exists()


def test_lazy_netcdf_snapshots_are_read_one_at_a_time(tmp_path):
    """dask's threads reading the slices of one netCDF file at once crashed the HDF5
    library of the wheels ("NetCDF: HDF error", then a segmentation fault: the CI failure
    of session 6, 1 run in 3 at 64 snapshots, every run at 20 repetitions here); the
    reads are serialised. 20 lazy reads of 64 snapshots compared with the in-memory read."""
    pytest.importorskip("dask")
    t, u, v, _ = physical_series(64)
    src = write_netcdf(tmp_path / "s.nc", t, u, v)
    mem = read_sequence(src, lazy=False, diameter=D, reference_speed=V0)
    for _ in range(20):
        lazy = read_sequence(src, lazy=True, diameter=D, reference_speed=V0)
        np.testing.assert_array_equal(lazy["phi_y"].data.compute(scheduler="threads"),
                                      mem["phi_y"].values)
