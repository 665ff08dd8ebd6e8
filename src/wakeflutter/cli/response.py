"""``wakeflutter response CASE --x --y``: the buffeting response against V0."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..plot.response import plot_response
from ..response import buffeting_response, write_response
from .common import (
    RAW,
    add_debug,
    add_no_plot,
    case_inputs,
    check_plot_options,
    checked_outputs,
    finite_float,
    json_text,
    wind_speed,
)

EXAMPLE = ("example:\n  wakeflutter response examples/subspan.toml --x 6 --y -0.5 "
           "-o out/response.nc --plot out/response.png")


def add_command(sub) -> None:
    """Register ``response``."""
    rp = sub.add_parser("response", help="buffeting response to turbulence against V0",
                        description="RMS displacements and response spectra against V0 "
                        "at one position (needs [turbulence] in the case).",
                        epilog=EXAMPLE, formatter_class=RAW)
    rp.add_argument("case", help="TOML case file with [turbulence]")
    rp.add_argument("--x", type=finite_float, required=True, help="position x [D]")
    rp.add_argument("--y", type=finite_float, required=True, help="position y [D]")
    rp.add_argument("--speeds", type=wind_speed, nargs="+", metavar="V",
                    help="speeds V0 [m/s] (default [response] speeds, else up to V_cr)")
    rp.add_argument("-o", "--output", default="response.nc",
                    help="netCDF output (default response.nc)")
    rp.add_argument("--plot", metavar="PNG", nargs="?", const="response.png",
                    help="also plot (default response.png when given without a name)")
    add_no_plot(rp)
    rp.add_argument("--json", action="store_true", help="print the RMS curve as JSON")
    rp.add_argument("--no-progress", action="store_true",
                    help="no progress bar (shown on a terminal otherwise)")
    add_debug(rp)
    rp.set_defaults(func=cmd_response)


def cmd_response(args) -> int:
    check_plot_options(args)
    with checked_outputs({"-o": args.output, "--plot": args.plot}, case_inputs(args.case),
                         netcdf=("-o",), figures=("--plot",)):
        ds = buffeting_response(args.case, args.x, args.y, speeds=args.speeds,
                                progress=False if args.no_progress else None)
        write_response(ds, args.output)
        if args.plot:
            plot_response(ds, args.plot)
    vc = ds.attrs["critical_speed"]
    comps = [str(c) for c in ds["component"].values]
    if args.json:
        rms = ds["displacement_rms"].values
        print(json_text({
            "x": args.x, "y": args.y, "critical_speed": vc,
            "speed": ds["speed"].values.tolist(),
            "displacement_rms": {c: rms[:, j].tolist() for j, c in enumerate(comps)},
            "output": str(Path(args.output).resolve()),
            "plot": str(Path(args.plot).resolve()) if args.plot else None}))
        return 0
    d = ds.attrs["conductor_diameter"]
    print(f"position         x = {args.x:g} D, y = {args.y:g} D")
    print("critical speed   " + (f"{vc:.6g} m/s ({ds.attrs['instability']})"
                                 if vc == vc else "none up to speed_max"))
    print("speed [m/s]  " + "  ".join(f"RMS {c} / D" for c in comps))
    for i, v in enumerate(ds["speed"].values):
        vals = ds["displacement_rms"].values[i] / d
        # the verdict is the file's `stable`, never read from a missing value
        missing = "  unstable" if not ds["stable"].values[i] else "        -"
        print(f"{v:10.4g}  " + "  ".join(
            (missing if not np.isfinite(x) else f"{x:10.4g}") for x in vals))
    print(f"response         {Path(args.output).resolve()}")
    if args.plot:
        print(f"plot             {Path(args.plot).resolve()}")
    return 0

