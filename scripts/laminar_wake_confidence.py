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
Nothing in data/ changes.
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
                               max_reduced_frequency=0.6 if spectra else None,
                               single_precision=True)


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
    """Largest and rms |a − b| of φx and φy on the nodes both hold (x >= ``x_min``), and
    where the largest is."""
    if x_min is not None:
        a, b = a.sel(x=slice(x_min, None)), b.sel(x=slice(x_min, None))
    a, b = xr.align(a[["phi_x", "phi_y"]], b[["phi_x", "phi_y"]], join="inner")
    out = {}
    for name in ("phi_x", "phi_y"):
        d = np.abs(a[name].values - b[name].values)
        j, i = np.unravel_index(int(np.nanargmax(d)), d.shape)
        out[name] = {"max": float(d[j, i]), "rms": float(np.sqrt(np.nanmean(d**2))),
                     "at": [float(a.x[i]), float(a.y[j])]}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--series", type=Path, required=True,
                    help="WORK/cylinder_re100_series.nc of openfoam_wake.py --snapshots")
    ap.add_argument("--rerun", type=Path,
                    help="the rerun's --data-dir (its own fieldAverage sample and file)")
    ap.add_argument("--json", type=Path, help="write the numbers here")
    ap.add_argument("--keep", type=Path, help="also write the window's field file here")
    ap.add_argument("--no-study", action="store_true", help="only the mean comparison")
    args = ap.parse_args()
    numbers: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        full_path = args.keep or tmp / "window.nc"
        ds = window_field(args.series, full_path)
        numbers["snapshots"] = int(ds.attrs["statistics_snapshots"])
        numbers["info"] = statistics_info(ds)
        with xr.open_dataset(SHIPPED) as f:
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
            for k, h in enumerate(halves, start=1):
                p = tmp / f"half{k}.nc"
                wf.write_field(h[["phi_x", "phi_y"]], p)
                plan.append((f"half window {k}", p, 0.0, False))
            plan.append(("shipped file", SHIPPED, 0.0, False))
            numbers["study"] = confidence_study(plan, builtin="default", grid=None)
    text = json.dumps(numbers, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)


if __name__ == "__main__":
    main()
