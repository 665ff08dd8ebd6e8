#!/usr/bin/env python3
"""The field-confidence test of the laminar default wake (``data/cylinder_wake_re100.nc``)
from the snapshot series of ``scripts/openfoam_wake.py --snapshots 0.2``, and the numbers
of data/README.md ("The laminar default wake").

    python scripts/openfoam_wake.py --snapshots 0.2 --workdir WORK --data-dir WORK/data
    python scripts/laminar_wake_confidence.py --series WORK/cylinder_re100_series.nc \\
        [--rerun WORK/data] [--json OUT]

Imports the series over the shipped averaging window (t = 70…340 D/U, every node of the
0.1 D cloud on x = 2…25, y = −4…4 D) with ``wakeflutter.import_sequence`` (the Python form
of ``wakeflutter field import SERIES --time-mean --diameter 1 --reference-speed 1
--time-range 70 340``), compares its mean with the shipped one (and, to separate the
causes, with OpenFOAM's own sample of its ``fieldAverage`` and with the rerun's), then maps
the built-in default case on that file with ``[map] field_confidence`` for several
smoothings σ and a shorter window (the turbulent study's code, scripts/turbulent_wake_data.py).
Nothing in data/ changes. This is the study behind the default wake's window: since
session 8 the default wake is this series' mean over whole periods (``scripts/
openfoam_wake.py --from-series``); its numbers compare with the previous file
(``--previous``, from git history).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "scripts"))

import wakeflutter as wf  # noqa: E402
from turbulent_wake_data import confidence_study, decimated_series  # noqa: E402
from wakeflutter.core.periods import signal_period, whole_period_window  # noqa: E402
from wakeflutter.io.statistics import import_sequence, statistics_info  # noqa: E402

SHIPPED = ROOT / "data" / "cylinder_wake_re100.nc"
SHIPPED_SAMPLE = ROOT / "data" / "openfoam_cylinder_re100" / "sample_UMean.csv"
#: the shipped averaging window [D/U] (fieldAverage's timeStart and the run's endTime)
WINDOW = (70.0, 340.0)
#: the smoothings σ of φ tried (the default case ships none: 0)
SMOOTHINGS = (0.0, 0.002, 0.005, 0.01, 0.02)
#: later starts of a shorter window, unsmoothed
LATER_STARTS = (205.0,)


def window_field(series: Path, out: Path | None, time_range=WINDOW,
                 spectra: bool = True) -> xr.Dataset:
    """The canonical mean field, its two half-window means and (with ``spectra``) the
    statistics of the snapshots of ``series`` with t0 <= t <= t1, every node on x = 2…25,
    y = −4…4 D, written to ``out`` (None: not written)."""
    with tempfile.TemporaryDirectory() as tmp:
        cropped = decimated_series(series, Path(tmp) / "series.nc", time_range=time_range,
                                   step=1)
        return import_sequence(cropped, out, diameter=1.0, reference_speed=1.0,
                               spectra="auto" if spectra else False,
                               segment_length=256 if spectra else None,
                               max_reduced_frequency=0.6 if spectra else None,
                               single_precision=True, lazy=False)


def _probe(series: Path, at, time_range):
    """Times [D/U], the sampling interval and v at the node ``at`` within ``time_range``."""
    with xr.open_dataset(series) as ds:
        v = ds.v.sel(x=at[0], y=at[1], method="nearest").sel(time=slice(*time_range)).load()
    t = v.time.values
    return t, float(np.median(np.diff(t))), v.values


def shedding_period(series: Path, at=(10.0, 0.0), time_range=WINDOW) -> float:
    """The shedding period [D/U] of ``series`` at the node ``at``: the least-squares
    period of the upward zero crossings of v (``core.periods.signal_period``, the
    estimate of ``field import --whole-periods``)."""
    _, dt, v = _probe(series, at, time_range)
    return signal_period(v, dt).period


def whole_periods(series: Path, time_range=WINDOW, at=(10.0, 0.0)) -> tuple[float, float]:
    """The first and last snapshot times [D/U] of the longest window from t0 within
    ``time_range`` whose halves are whole shedding periods each (to the sampling step;
    ``core.periods.whole_period_window``, each snapshot standing for one step): a
    strictly periodic flow leaves no footprint in such a mean, nor in its halves."""
    t, dt, v = _probe(series, at, time_range)
    kept, _ = whole_period_window(t.size, dt, signal_period(v, dt).period)
    return float(t[0]), float(t[kept - 1])


def sample_grid(path: Path) -> xr.Dataset:
    """OpenFOAM's CSV sample (``x,y,z,UMean_0,UMean_1,…``) on its regular cloud as
    ``phi_x``, ``phi_y`` on (y, x) (U = 1, so φ is the velocity)."""
    a = pd.read_csv(path)
    x = np.round(np.sort(a["x"].unique()), 6)
    y = np.round(np.sort(a["y"].unique()), 6)
    i = np.searchsorted(x, np.round(a["x"].to_numpy(), 6))
    j = np.searchsorted(y, np.round(a["y"].to_numpy(), 6))
    out = {}
    for name, col in (("phi_x", "UMean_0"), ("phi_y", "UMean_1")):
        g = np.full((y.size, x.size), np.nan)
        g[j, i] = a[col].to_numpy()
        out[name] = (("y", "x"), g)
    return xr.Dataset(out, coords={"x": x, "y": y})


def max_difference(a: xr.Dataset, b: xr.Dataset, x_min: float | None = None) -> dict:
    """Largest and rms |a − b| of φx and φy on the nodes of ``a`` that ``b`` holds (to 1e-6
    D; x >= ``x_min``), the number of those nodes, and where the largest is."""
    if x_min is not None:
        a, b = a.sel(x=slice(x_min, None)), b.sel(x=slice(x_min, None))
    # the grids' coordinates agree only to rounding (2.1 written as 2.1000000000000001)
    b = b[["phi_x", "phi_y"]].reindex(x=a.x, y=a.y, method="nearest", tolerance=1e-6)
    out = {}
    for name in ("phi_x", "phi_y"):
        d = np.abs(a[name].values - b[name].values)
        j, i = np.unravel_index(int(np.nanargmax(d)), d.shape)
        out[name] = {"max": float(d[j, i]), "rms": float(np.sqrt(np.nanmean(d**2))),
                     "at": [float(a.x[i]), float(a.y[j])], "nodes": int(np.isfinite(d).sum())}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--series", type=Path, required=True,
                    help="WORK/cylinder_re100_series.nc of openfoam_wake.py --snapshots")
    ap.add_argument("--rerun", type=Path,
                    help="the rerun's --data-dir (its own fieldAverage sample and file)")
    ap.add_argument("--previous", type=Path, default=SHIPPED,
                    help="the file compared with (default data/cylinder_wake_re100.nc; the "
                         "study's numbers in data/README.md compare with the previous "
                         "default wake: git show 2e988b5:data/cylinder_wake_re100.nc)")
    ap.add_argument("--json", type=Path, help="write the numbers here")
    ap.add_argument("--keep", type=Path, help="also write the window's field file here")
    ap.add_argument("--no-study", action="store_true", help="only the mean comparison")
    ap.add_argument("--spectra", action="store_true",
                    help="also the window's spectra and coherence (St in 'info'; slow: "
                         "minutes of CPU for the 1350 snapshots)")
    args = ap.parse_args()
    numbers: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        full_path = args.keep or tmp / "window.nc"
        ds = window_field(args.series, full_path, spectra=args.spectra)
        numbers["snapshots"] = int(ds.attrs["statistics_snapshots"])
        numbers["info"] = statistics_info(ds)
        with xr.open_dataset(args.previous) as f:
            shipped = f.load()
        sample = sample_grid(SHIPPED_SAMPLE)
        numbers["series_vs_shipped"] = max_difference(ds, shipped)
        numbers["series_vs_shipped_x3"] = max_difference(ds, shipped, x_min=3.0)
        numbers["series_vs_shipped_sample"] = max_difference(ds, sample)
        numbers["shipped_sample_vs_shipped"] = max_difference(sample, shipped)
        if args.rerun is not None:
            rerun = sample_grid(args.rerun / "openfoam_cylinder_re100" / "sample_UMean.csv")
            numbers["series_vs_rerun_sample"] = max_difference(ds, rerun)
            numbers["rerun_sample_vs_shipped_sample"] = max_difference(rerun, sample)
            with xr.open_dataset(args.rerun / "cylinder_wake_re100.nc") as f:
                numbers["rerun_file_vs_shipped"] = max_difference(f.load(), shipped)
        halves = [ds.assign(phi_x=ds[f"phi_x_half{k}"], phi_y=ds[f"phi_y_half{k}"])
                  for k in (1, 2)]
        numbers["half1_vs_half2"] = max_difference(*halves)
        print(json.dumps(numbers, indent=1), flush=True)
        if not args.no_study:
            plan = [(f"t = {WINDOW[0]:g}..{WINDOW[1]:g}", full_path, s, True)
                    for s in SMOOTHINGS]
            for start in LATER_STARTS:
                p = tmp / f"window{start:g}.nc"
                window_field(args.series, p, (start, WINDOW[1]), spectra=False)
                plan.append((f"t = {start:g}..{WINDOW[1]:g}", p, 0.0, True))
            t0, t1 = whole_periods(args.series)
            numbers["shedding_period"] = shedding_period(args.series)
            p = tmp / "whole_periods.nc"
            window_field(args.series, p, (t0, t1), spectra=False)
            plan += [(f"t = {t0:g}..{t1:g} (whole periods)", p, s, True) for s in (0.0, 0.002)]
            for k, h in enumerate(halves, start=1):
                p = tmp / f"half{k}.nc"
                wf.write_field(h[["phi_x", "phi_y"]], p)
                plan.append((f"half window {k}", p, 0.0, False))
            plan.append(("shipped file", args.previous, 0.0, False))
            numbers["study"] = confidence_study(plan, builtin="default", grid=None)
    text = json.dumps(numbers, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)


if __name__ == "__main__":
    main()
