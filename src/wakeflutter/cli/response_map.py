"""``wakeflutter response-map CASE --speeds V ...``: the RMS buffeting response over the
``[map]`` positions at chosen speeds, streamed and resumable like a map."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..maps import map_positions
from ..plot.maps import check_plottable
from ..plot.response import plot_response_map
from ..response_map import RESPONSE_MAP_CHUNK
from ..runner import run_response_map
from .common import (
    RAW,
    add_debug,
    add_no_plot,
    case_inputs,
    check_plot_options,
    check_resume_output,
    checked_outputs,
    json_text,
    wind_speed,
)

EXAMPLE = ("example:\n  wakeflutter response-map examples/subspan.toml --speeds 5 10 "
           "-o out/rms.nc --plot out/rms.png")


def add_command(sub) -> None:
    """Register ``response-map``."""
    rp = sub.add_parser("response-map", help="map of the RMS buffeting response at chosen "
                        "speeds", description="RMS displacements over the [map] grid of "
                        "rest positions at chosen speeds (needs [turbulence]); streamed to "
                        "disk chunk by chunk, resumable with --resume.",
                        epilog=EXAMPLE, formatter_class=RAW)
    rp.add_argument("case", help="TOML case file with [turbulence] and a [map] grid")
    rp.add_argument("--speeds", type=wind_speed, nargs="+", metavar="V",
                    help="speeds V0 [m/s] (default [response] speeds)")
    rp.add_argument("-o", "--output", default="response_map.nc",
                    help="netCDF output (default response_map.nc)")
    rp.add_argument("--plot", metavar="PNG", nargs="?", const="response_map.png",
                    help="also draw the map (default response_map.png without a name)")
    add_no_plot(rp)
    rp.add_argument("--json", action="store_true", help="print the summary as JSON")
    rp.add_argument("--no-progress", action="store_true",
                    help="no progress bar (shown on a terminal otherwise)")
    rp.add_argument("--resume", action="store_true",
                    help="continue an interrupted run of the same case into the same output")
    rp.add_argument("--chunk-size", type=int, default=None, metavar="N",
                    help=f"positions per chunk (default {RESPONSE_MAP_CHUNK})")
    add_debug(rp)
    rp.set_defaults(func=cmd_response_map)


def cmd_response_map(args) -> int:
    check_plot_options(args)
    check_resume_output(args)
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.speeds is not None:
        bad = [v for v in args.speeds if not v > 0]
        if bad:
            raise UsageError(f"--speeds: every speed must be > 0 m/s, got {bad[0]:g}")
        if len(set(args.speeds)) != len(args.speeds):
            raise UsageError(f"--speeds: a speed is given twice "
                             f"({' '.join(f'{v:g}' for v in args.speeds)})")
    if not args.case.strip():
        raise UsageError("wakeflutter response-map: empty case path; give a case file")
    if args.plot:
        xs, ys = map_positions(args.case)
        check_plottable(_Sizes(xs.size, ys.size))
    with checked_outputs({"-o": args.output, "--plot": args.plot}, case_inputs(args.case),
                         lock=("-o", "--plot"), netcdf=("-o",), figures=("--plot",)):
        ds = run_response_map(args.case, args.output, args.speeds, resume=args.resume,
                              progress=False if args.no_progress else None,
                              chunk_size=args.chunk_size or RESPONSE_MAP_CHUNK)
        if args.plot:
            plot_response_map(ds, args.plot)
    summary = summarize_response_map(ds)
    if args.json:
        summary["output"] = str(Path(args.output).resolve())
        summary["plot"] = str(Path(args.plot).resolve()) if args.plot else None
        print(json_text(summary))
        return 0
    d = ds.attrs["conductor_diameter"]
    print(f"case             {args.case}")
    print(f"positions        {ds.sizes['x'] * ds.sizes['y']} ({ds.sizes['x']} x "
          f"{ds.sizes['y']})")
    for row in summary["speeds"]:
        worst = row["max_displacement_rms"]
        text = ", ".join(f"max RMS {c} / D = {w['value'] / d:.4g} at x = {w['x']:g}, "
                         f"y = {w['y']:g} D" for c, w in worst.items() if w)
        print(f"V0 = {row['speed']:<8.4g}   {text or 'no stable position'}; unstable "
              f"{row['unstable']}, no data {row['no_data']}")
    print(f"response map     {Path(args.output).resolve()}")
    if args.plot:
        print(f"plot             {Path(args.plot).resolve()}")
    return 0


def summarize_response_map(ds) -> dict:
    """Per speed: the largest RMS of each component [m] and where, and the counts of
    unstable and no-data positions."""
    rows = []
    x, y = ds["x"].values, ds["y"].values
    for i, v in enumerate(ds["speed"].values):
        stable = ds["stable"].values[i]
        worst = {}
        for j, c in enumerate(str(c) for c in ds["component"].values):
            a = ds["displacement_rms"].values[i, j]
            if np.isfinite(a).any():
                jy, ix = np.unravel_index(int(np.nanargmax(a)), a.shape)
                worst[c] = {"value": float(a[jy, ix]), "x": float(x[ix]), "y": float(y[jy])}
            else:
                worst[c] = None
        rows.append({"speed": float(v), "max_displacement_rms": worst,
                     "unstable": int((stable == 0).sum()), "no_data": int((stable == 2).sum())})
    vc = ds["critical_speed"].values
    low = float(np.nanmin(vc)) if np.isfinite(vc).any() else None
    return {"positions": int(ds.sizes["x"] * ds.sizes["y"]), "speeds": rows,
            "lowest_critical_speed": None if low is None or not math.isfinite(low) else low}


class _Sizes:
    """The ``sizes`` of a map not computed yet (for the plot check)."""

    def __init__(self, nx: int, ny: int):
        self.sizes = {"x": nx, "y": ny}
