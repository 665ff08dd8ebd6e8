"""Frame names that read as times (run2.1.csv … run2.9.csv: frames 1 … 9 of run 2, or
times 2.1 … 2.9 s?) and an explicit sampling interval: the interval given wins where the
names are frame numbers as well (it was refused, "the source's times are 0.1 s apart",
and could not be overridden); OpenFOAM's exponent names (U_5e-05.csv, 5e-05/U.csv) are
times (they were refused as "more than one number")."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np
import pytest

from wakeflutter.errors import FieldError
from wakeflutter.io.frames import frame_order
from wakeflutter.io.sequence import read_sequence

from .test_sequence_statistics import V0, D, physical_series, write_csvs


def _copy_as(folder: Path, names: list[str], frames: Path) -> list[Path]:
    out = []
    for k, name in enumerate(names):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text((frames / f"B{k + 1:05d}.csv").read_text())
        out.append(path)
    return out


def test_an_explicit_sampling_interval_wins_over_names_that_are_frame_numbers(tmp_path):
    t, u, v, _ = physical_series(9)
    frames = write_csvs(tmp_path / "piv", u, v)
    _copy_as(tmp_path / "run", [f"run2.{k}.csv" for k in range(1, 10)], frames)
    pattern = str(tmp_path / "run" / "run2.*.csv")
    opts = {"diameter": D, "reference_speed": V0}
    seq = read_sequence(pattern, sampling_interval=0.01, **opts)
    np.testing.assert_allclose(seq.time.values, np.arange(9) * 0.01, rtol=0, atol=1e-15)
    ref = read_sequence(str(frames / "B*.csv"), sampling_interval=0.01, **opts)
    np.testing.assert_array_equal(seq.phi_x.values, ref.phi_x.values)   # the same order
    # without the interval the names stay times (2.1 ... 2.9 s), as documented
    named = read_sequence(pattern, **opts)
    np.testing.assert_allclose(named.time.values, 2.1 + 0.1 * np.arange(9), rtol=1e-12)
    # an interval that matches the names keeps their times
    same = read_sequence(pattern, sampling_interval=0.1, **opts)
    np.testing.assert_allclose(same.time.values, named.time.values, rtol=1e-12)


def test_frame_numbers_that_are_no_decimal_order_win_with_an_interval():
    # frames 5, 10, 15 of run 2: as times 2.5, 2.10 = 2.1, 2.15 the order was wrong
    names = [Path(f"run2.{k}.csv") for k in (15, 5, 10)]
    order, times = frame_order(names, "glob", sampling_interval=0.02)
    assert [p.name for p in order] == ["run2.5.csv", "run2.10.csv", "run2.15.csv"]
    assert times is None


def test_names_that_can_only_be_times_at_another_step_are_refused_naming_both():
    names = [Path(n) for n in ("U_0.5.csv", "U_1.csv", "U_1.5.csv", "U_2.csv")]
    with pytest.raises(FieldError, match=r"sampling_interval 0\.1 s given, but the source's "
                                         r"times are 0\.5 s apart \(named by the files: "
                                         r"U_0\.5\.csv at 0\.5 s"):
        frame_order(names, "glob", sampling_interval=0.1)


@pytest.mark.parametrize("style", ["file", "folder"])
def test_openfoam_exponent_names_are_times(style):
    step = 5e-05
    texts = [f"{k * step:.6g}" for k in range(1, 13)]      # 5e-05, 0.0001, 0.00015, ...
    assert texts[0] == "5e-05"
    true = [Path("case") / (f"U_{t}.csv" if style == "file" else f"{t}/U.csv")
            for t in texts]
    listing = list(true)
    random.Random(3).shuffle(listing)
    order, times = frame_order(listing, "glob")
    assert order == true
    np.testing.assert_allclose(times, np.arange(1, 13) * step, rtol=1e-12)
