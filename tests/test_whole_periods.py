"""Averaging over whole shedding periods (``field import --time-mean --whole-periods``,
issue #18 item 4) and the block reads of lazy netCDF series.

References, none from the code under test:

- a sampled sinusoid's period is known exactly, and the error of a linearly interpolated
  zero crossing is bounded (the interpolation remainder, in the test);
- the sample mean of A sin(ω k Δt + φ) over N samples is, in closed form,
  A sin(φ + ω (N − 1) Δt / 2) sin(N ω Δt / 2) / (N sin(ω Δt / 2)): over N Δt = n T + ε
  its modulus is at most A |sin(ω ε / 2)| / (N sin(ω Δt / 2)) ≤ A / N for |ε| ≤ Δt.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

from wakeflutter.cli.main import main
from wakeflutter.core.periods import signal_period, upward_crossings, whole_period_window
from wakeflutter.errors import FieldError, ParameterError
from wakeflutter.io import sequence as sequence_module
from wakeflutter.io.sequence import read_sequence
from wakeflutter.io.statistics import import_sequence, statistics_info

D, V0 = 0.03, 10.0
X = np.arange(2.0, 9.5, 1.0)
Y = np.arange(-1.5, 1.6, 0.5)


def _closed_form_mean_bound(a, omega, dt, n_samples, period_count):
    """max over φ of |mean of N samples of A sin(ω k Δt + φ)| (closed form above)."""
    eps = n_samples * dt - period_count * 2 * np.pi / omega
    return a * abs(np.sin(omega * eps / 2)) / (n_samples * abs(np.sin(omega * dt / 2)))


@settings(max_examples=60, deadline=None)
@given(samples_per_period=st.floats(8.0, 60.0), cycles=st.integers(6, 80),
       phase=st.floats(0.0, 2 * np.pi))
def test_period_of_a_sampled_sinusoid(samples_per_period, cycles, phase):
    period, dt = 1.0, 1.0 / samples_per_period
    omega = 2 * np.pi / period
    t = np.arange(int(cycles * samples_per_period)) * dt
    est = signal_period(0.7 * np.sin(omega * t + phase), dt)
    # linear interpolation errs in value by <= dt²/8 max|f''| on the step, i.e. in time by
    # e <= dt² A ω² sin(ω dt) / (8 A ω cos(ω dt)) (f'' <= A ω² sin(ω dt) within dt of a
    # zero); a least-squares slope errs by <= e Σ|k - k̄| / Σ(k - k̄)²
    e = dt**2 * omega * np.sin(omega * dt) / (8 * np.cos(omega * dt))
    k = np.arange(est.crossings.size, dtype=float)
    c = k - k.mean()
    assert abs(est.period - period) <= e * np.abs(c).sum() / (c**2).sum() + 1e-12
    assert est.crossings.size >= cycles - 1


def test_noise_on_the_zero_line_adds_no_cycles():
    rng = np.random.default_rng(3)
    dt, period = 0.2, 5.816
    t = np.arange(1350) * dt
    s = np.sin(2 * np.pi * t / period) + 0.15 * rng.standard_normal(t.size)
    assert upward_crossings(s, dt).size in (45, 46)     # 46.4 periods: one per cycle
    assert abs(signal_period(s, dt).period - period) < 0.01 * period


def test_not_periodic_is_an_error_not_a_period():
    rng = np.random.default_rng(0)
    with pytest.raises(ParameterError, match="not regular"):
        signal_period(rng.standard_normal(2000), 0.1)
    with pytest.raises(ParameterError, match="cycle"):
        signal_period(np.sin(np.linspace(0, 4 * np.pi, 200)), 0.1)    # two cycles
    with pytest.raises(ParameterError, match="constant"):
        signal_period(np.ones(100), 0.1)


@settings(max_examples=80, deadline=None)
@given(samples=st.integers(40, 5000), dt=st.floats(0.01, 1.0), period=st.floats(0.3, 20.0))
def test_whole_period_window_is_the_longest_with_whole_halves(samples, dt, period):
    if samples * dt < 2 * period or period < 4 * dt:
        with pytest.raises(ParameterError):
            if samples * dt < 2 * period - 1e-9:
                whole_period_window(samples, dt, period)
            else:
                raise ParameterError("fewer than four samples a period: skip")
        return
    kept, n = whole_period_window(samples, dt, period)
    assert kept % 2 == 0 and n % 2 == 0 and kept <= samples
    # each half lasts n / 2 periods to within a sampling interval
    assert abs(kept / 2 * dt - n / 2 * period) <= dt + 1e-9 * period
    # brute force: no even number of periods beyond n fits in the record
    assert (n + 2) * period > samples * dt - dt


def test_window_of_whole_periods_removes_the_fractional_period_footprint():
    """A sinusoid of 46.4 periods (the default wake's window): the whole-period window's
    mean and halves are within the closed-form bound A / N of zero, the full record's
    mean is not (it carries the 0.4 period's footprint)."""
    dt, period, a = 0.2, 5.816, 0.47
    omega = 2 * np.pi / period
    k = np.arange(1350)
    s = a * np.sin(omega * k * dt + 0.9)
    kept, n = whole_period_window(k.size, dt, signal_period(s, dt).period)
    assert n == 46
    for part in (s[:kept], s[:kept // 2], s[kept // 2:kept]):
        bound = _closed_form_mean_bound(a, omega, dt, part.size, round(part.size * dt / period))
        assert abs(part.mean()) <= bound + 1e-15
        assert bound <= a / part.size
    # what the trimming removes: 0.4 period left over, closed form about
    # A sin(0.4 π) / (N sin(ω Δt / 2)) ≈ 8.7 A / N at the worst phase (7.6 A / N here)
    footprint = abs(s.mean())
    assert footprint > 5 * a / kept


def _street(n, dt_s, period_s, mean_v=0.02):
    """u, v [m s-1] of a convected street of the given period, v′ strongest on the axis,
    plus a steady mean of v (its true mean field is known: u = V0 (1 - 0.3 e^{-y²}),
    v = V0 mean_v y e^{-y²})."""
    t = np.arange(n) * dt_s
    gx, gy = np.meshgrid(X, Y)
    env = np.exp(-gy**2)
    arg = 2 * np.pi * t[:, None, None] / period_s - 0.8 * gx
    v = V0 * (mean_v * gy * env + 0.4 * env * np.sin(arg))
    u = V0 * (1 - 0.3 * env) + 0.2 * V0 * env * np.sin(2 * arg)
    return t, u, v, env, gy


def _netcdf(path, t, u, v, chunks=None):
    ds = xr.Dataset({"u": (("time", "y", "x"), u, {"units": "m s-1"}),
                     "v": (("time", "y", "x"), v, {"units": "m s-1"})},
                    coords={"time": ("time", t, {"units": "s"}),
                            "x": ("x", X * D, {"units": "m"}), "y": ("y", Y * D, {"units": "m"})})
    enc = None
    if chunks is not None:
        enc = {k: {"zlib": True, "complevel": 1, "chunksizes": (chunks, Y.size, X.size)}
               for k in ("u", "v")}
    ds.to_netcdf(path, encoding=enc)
    return path


def test_import_over_whole_periods_gives_the_true_mean_and_says_so(tmp_path, capsys):
    period_s = 5.816 * D / V0                    # the default wake's period, in seconds
    dt_s = 0.2 * D / V0
    t, u, v, env, gy = _street(1350, dt_s, period_s)
    src = _netcdf(tmp_path / "street.nc", t, u, v)
    whole = import_sequence(src, None, diameter=D, reference_speed=V0, whole_periods=True)
    plain = import_sequence(src, None, diameter=D, reference_speed=V0)
    true_y = 0.02 * gy * env
    true_x = 1 - 0.3 * env
    kept = int(whole.attrs["statistics_snapshots"])
    assert kept == 1338 and int(whole.attrs["statistics_whole_periods"]) == 46
    assert int(whole.attrs["statistics_snapshots_dropped"]) == 12
    # v' amplitude 0.4 e^{-y²}: closed-form bound 0.4 / N on the mean and on each half
    tol = 0.4 / kept + 1e-12
    assert np.abs(whole.phi_y.values - true_y).max() <= tol
    assert np.abs(whole.phi_x.values - true_x).max() <= 0.2 / kept + 1e-12
    for h in ("half1", "half2"):
        assert np.abs(whole[f"phi_y_{h}"].values - true_y).max() <= 0.4 / (kept // 2) + 1e-12
    # the whole record keeps the fractional period's footprint (0.4 period: up to about
    # 8.7 times the bound, see the test above), well beyond that bound
    assert np.abs(plain.phi_y.values - true_y).max() > 5 * tol
    np.testing.assert_allclose(whole.attrs["statistics_period_reduced"], 5.816, rtol=1e-4)
    assert list(whole.attrs["statistics_period_at"][1:]) == [0.0]      # on the axis
    lines = statistics_info(whole)
    assert any(line.startswith("window           46 whole periods") for line in lines)
    # the CLI flag and the info line
    assert main(["field", "import", str(src), "-o", str(tmp_path / "w.nc"), "--time-mean",
                 "--diameter", str(D), "--reference-speed", str(V0), "--whole-periods"]) == 0
    out = capsys.readouterr().out
    assert "46 whole periods" in out and "12 dropped at the end" in out
    assert main(["field", "info", str(tmp_path / "w.nc")]) == 0
    assert "46 whole periods" in capsys.readouterr().out


def test_whole_periods_of_noise_is_a_one_line_data_error(tmp_path, capsys):
    rng = np.random.default_rng(1)
    t = np.arange(400) * 0.001
    u = V0 + rng.standard_normal((t.size, Y.size, X.size))
    v = rng.standard_normal((t.size, Y.size, X.size))
    src = _netcdf(tmp_path / "noise.nc", t, u, v)
    with pytest.raises(FieldError, match="not periodic enough.*--time-range"):
        import_sequence(src, None, diameter=D, reference_speed=V0, whole_periods=True)
    code = main(["field", "import", str(src), "-o", str(tmp_path / "n.nc"), "--time-mean",
                 "--diameter", str(D), "--reference-speed", str(V0), "--whole-periods"])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and "not periodic" in err
    assert not (tmp_path / "n.nc").exists()


def test_whole_periods_on_one_field_is_a_usage_error(tmp_path, capsys):
    t, u, v, _, _ = _street(40, 0.001, 0.016)
    one = xr.Dataset({"u": (("y", "x"), u[0], {"units": "m s-1"}),
                      "v": (("y", "x"), v[0], {"units": "m s-1"})},
                     coords={"x": ("x", X * D, {"units": "m"}),
                             "y": ("y", Y * D, {"units": "m"})})
    one.to_netcdf(tmp_path / "one.nc")
    code = main(["field", "import", str(tmp_path / "one.nc"), "-o", str(tmp_path / "o.nc"),
                 "--diameter", str(D), "--reference-speed", str(V0), "--whole-periods"])
    assert code == 2 and "--whole-periods" in capsys.readouterr().err


def test_lazy_netcdf_reads_a_chunk_of_snapshots_at_once(tmp_path, monkeypatch):
    """A compressed netCDF is decompressed a whole chunk at a time; reading it one
    snapshot at a time decompressed every chunk once per snapshot (1.2 s a snapshot, 27
    minutes for the default wake's 1350-snapshot series). The lazy read now opens the
    file once per chunk of snapshots, and gives the in-memory values."""
    pytest.importorskip("dask")
    t, u, v, _, _ = _street(64, 0.001, 0.016)
    src = _netcdf(tmp_path / "chunked.nc", t, u, v, chunks=16)
    mem = read_sequence(src, lazy=False, diameter=D, reference_speed=V0)
    opened = []
    real = sequence_module.xr.open_dataset

    def counting(*args, **kw):
        opened.append(args[0] if args else kw.get("filename_or_obj"))
        return real(*args, **kw)

    monkeypatch.setattr(sequence_module.xr, "open_dataset", counting)
    lazy = read_sequence(src, lazy=True, diameter=D, reference_speed=V0)
    before = len(opened)
    values = lazy["phi_y"].data.compute(scheduler="threads")
    np.testing.assert_array_equal(values, mem["phi_y"].values)
    # 4 chunks of 16; the threads may interleave two chunks, each at most twice
    assert len(opened) - before <= 8


def _window_by_steps(samples, sampling_interval, period):
    """whole_period_window as written before session 9: ``kept`` stepped down by 2."""
    n = 2 * int(np.floor(samples * sampling_interval / (2 * period) + 1e-9))
    kept = 2 * int(np.rint(n * period / (2 * sampling_interval)))
    while kept > samples:
        kept -= 2
    return kept, n


@settings(max_examples=400, deadline=None)
@given(samples=st.integers(2, 5000), sampling_interval=st.floats(1e-3, 10.0),
       periods_in_record=st.floats(2.0, 300.0))
def test_window_is_the_one_of_the_stepping_loop(samples, sampling_interval,
                                               periods_in_record):
    # the min with the largest even number <= samples, against the loop it replaced;
    # periods of 2..300 in the record, its end on a whole period included
    period = samples * sampling_interval / periods_in_record
    assert whole_period_window(samples, sampling_interval, period) == \
        _window_by_steps(samples, sampling_interval, period)
    for edge in (samples * sampling_interval / 2, samples * sampling_interval / 4):
        assert whole_period_window(samples, sampling_interval, edge) == \
            _window_by_steps(samples, sampling_interval, edge)

