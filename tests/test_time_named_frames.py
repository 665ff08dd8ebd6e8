"""Snapshot files named by their time, as OpenFOAM writes them (U_0.5.csv, U_1.csv, ...
or time folders 0.5/U.csv, 1/U.csv, ...): ordered by that time and sampled at its step
(a careless user's trial: they were refused, the names not alike or with "more than one
number"). The refusals of genuinely ambiguous globs stay (test_sequence_statistics)."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from wakeflutter.cli.main import main
from wakeflutter.errors import FieldError
from wakeflutter.io.frames import frame_order

from .test_sequence_statistics import DT, _stats_file, physical_series, write_csvs

STEPS = [0.001, 0.002, 0.005, 0.01, 0.02, 0.025, 0.05, 0.1, 0.125, 0.2, 0.25, 0.5, 1.5,
         2.5]


def _name(t: float, style: str) -> Path:
    text = f"{t:.6g}"              # OpenFOAM's default timePrecision: 6 significant digits
    return Path("case") / (f"U_{text}.csv" if style == "file" else f"{text}/U.csv")


@given(step=st.sampled_from(STEPS), first=st.integers(0, 5000), n=st.integers(2, 60),
       style=st.sampled_from(["file", "folder"]), seed=st.integers(0, 2**32 - 1))
def test_time_named_files_are_ordered_by_their_time(step, first, n, style, seed):
    # the reference times are whole multiples of the step, formatted as OpenFOAM does
    k = np.arange(first, first + n)
    true = [_name(i * step, style) for i in k]
    listing = list(true)
    random.Random(seed).shuffle(listing)
    order, times = frame_order(listing, "glob")
    assert order == true
    np.testing.assert_allclose(times, k * step, rtol=1e-5, atol=0)   # 6 digits, rounded
    np.testing.assert_allclose(np.diff(times), step, rtol=1e-2)


def _copy_as(folder: Path, names: list[str], frames: Path) -> None:
    for k, name in enumerate(names):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text((frames / f"B{k + 1:05d}.csv").read_text())


@pytest.mark.parametrize("style", ["file", "folder"])
def test_the_statistics_of_time_named_files_are_those_of_the_frames_at_their_step(
        tmp_path, style):
    t, u, v, _ = physical_series(32)
    frames = write_csvs(tmp_path / "piv", u, v)
    ref = _stats_file(str(frames / "B*.csv"), sampling_interval=DT)
    step = 0.5               # a step whose times need decimals: 0.5, 1, 1.5, ..., 16
    names = [str(_name((k + 1) * step, style)) for k in range(32)]
    _copy_as(tmp_path, names, frames)
    pattern = str(tmp_path / "case" / ("U_*.csv" if style == "file" else "*/U.csv"))
    got = _stats_file(pattern)                       # no sampling_interval: the names'
    assert got.attrs["statistics_sampling_interval"] == pytest.approx(step, rel=1e-12)
    np.testing.assert_array_equal(got.phi_x_rms.values, ref.phi_x_rms.values)
    assert got.attrs["statistics_snapshots"] == 32
    # the Strouhal number scales with the sampling: the same series at 0.5 s, not DT
    np.testing.assert_allclose(got.attrs.get("strouhal_number", np.nan) * step,
                               ref.attrs.get("strouhal_number", np.nan) * DT, rtol=1e-9)
    with pytest.raises(FieldError, match="sampling_interval 0.1 s given, but the source's "
                                         "times are 0.5 s apart"):
        _stats_file(pattern, sampling_interval=0.1)
    assert _stats_file(pattern, sampling_interval=0.5) is not None


def test_unevenly_spaced_times_are_refused_naming_two_files(tmp_path, capsys):
    t, u, v, _ = physical_series(4)
    frames = write_csvs(tmp_path / "piv", u, v)
    _copy_as(tmp_path, ["U_0.5.csv", "U_1.csv", "U_1.5.csv", "U_10.csv"], frames)
    with pytest.raises(FieldError, match=r"unequal sampling intervals: .*U_10\.csv is 8\.5 s "
                                         r"after .*U_1\.5\.csv"):
        _stats_file(str(tmp_path / "U_*.csv"))
    assert main(["field", "import", str(tmp_path / "U_*.csv"), "-o", str(tmp_path / "o.nc"),
                 "--time-mean", "--diameter", "0.03", "--reference-speed", "10"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "U_10.csv" in err and "U_1.5.csv" in err


def test_two_names_for_one_time_and_ambiguous_globs_are_refused(tmp_path):
    t, u, v, _ = physical_series(4)
    frames = write_csvs(tmp_path / "piv", u, v)
    _copy_as(tmp_path / "a", ["U_0.5.csv", "U_1.csv", "U_1.0.csv", "U_1.5.csv"], frames)
    with pytest.raises(FieldError, match=r"U_1(\.0)?\.csv and .*U_1(\.0)?\.csv name the same "
                                         r"time 1"):
        _stats_file(str(tmp_path / "a" / "U_*.csv"))
    _copy_as(tmp_path / "b", ["U_0.5.csv", "U_1.csv", "U_1.5.csv", "V_2.csv"], frames)
    with pytest.raises(FieldError, match="are not named alike"):
        _stats_file(str(tmp_path / "b" / "*_*.csv"))
    _copy_as(tmp_path / "c", ["r1_0.5.csv", "r2_0.5.csv", "r1_1.csv", "r2_1.csv"], frames)
    with pytest.raises(FieldError, match="more than one number changes"):
        _stats_file(str(tmp_path / "c" / "r*.csv"))


def test_the_cli_takes_the_time_range_from_the_names(tmp_path):
    t, u, v, _ = physical_series(32)
    frames = write_csvs(tmp_path / "piv", u, v)
    _copy_as(tmp_path, [f"{(k + 1) * 0.25:g}/U.csv" for k in range(32)], frames)
    out = tmp_path / "o.nc"
    assert main(["field", "import", str(tmp_path / "*" / "U.csv"), "-o", str(out),
                 "--time-mean", "--diameter", "0.03", "--reference-speed", "10",
                 "--time-range", "1", "6"]) == 0
    import xarray as xr

    with xr.open_dataset(out) as ds:
        assert ds.attrs["statistics_snapshots"] == 21           # t = 1, 1.25, ..., 6
        assert ds.attrs["statistics_sampling_interval"] == pytest.approx(0.25)
