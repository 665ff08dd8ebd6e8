"""Subcommands beyond ``point``: map, simulate, response, field (import, info, plot)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..io.atomic import run_outputs
from .main import case_inputs, finite_float, warn_if_sweep

RAW = argparse.RawDescriptionHelpFormatter


FORMATS = """input formats:
  netCDF (NETCDF3 or NETCDF4)  phi_x/phi_y or velocity components on a (y, x) grid, or
                               scattered points; CF standard names or --u-variable ...
  CSV / whitespace text        one point per row: x, y, u, v columns (header names)
  OpenFOAM case folder         sampled sets or a time folder's vector field (--field-name)
lengths in m, mm or D (--length-unit), velocities in m/s (--reference-speed) or over V0"""

EXAMPLES = {
    "map": "example:\n  wakeflutter map examples/gaussian.toml -o out/map.nc --plot out/map.png",
    "simulate": "example:\n  wakeflutter simulate examples/gaussian.toml --x 10 --y -1 "
                "--speed 8.8 --duration 200 --plot out/sim.png",
    "response": "example:\n  wakeflutter response examples/subspan.toml --x 6 --y -0.5 "
                "-o out/response.nc --plot out/response.png",
    "field": "example:\n  wakeflutter field info data/cylinder_wake_re100.nc",
    "field import": "example:\n  wakeflutter field import data/openfoam_cylinder_re100/"
                    "sample_UMean.csv --diameter 1 --reference-speed 1 -o out/field.nc",
    "field info": "example:\n  wakeflutter field info data/cylinder_wake_re100.nc",
    "field plot": "example:\n  wakeflutter field plot data/cylinder_wake_re100.nc "
                  "-o out/field.png",
}


def add_commands(sub) -> None:
    """Add ``map`` and ``field`` to the subcommands."""
    mp = sub.add_parser("map", help="stability map over rest positions",
                        description="The critical speed over a grid of rest positions "
                        "(with [sweep]: one more dimension per swept parameter).",
                        epilog=EXAMPLES["map"], formatter_class=RAW)
    mp.add_argument("case", nargs="?", help="TOML case file (default: the built-in case)")
    mp.add_argument("-o", "--output", default="map.nc", help="netCDF output (default map.nc)")
    mp.add_argument("--plot", metavar="PNG", nargs="?", const="map.png",
                    help="also draw the map (default map.png when given without a name)")
    mp.add_argument("--no-plot", action="store_true", help="do not draw a plot")
    mp.add_argument("--json", action="store_true", help="print the summary as JSON")
    mp.add_argument("--no-progress", action="store_true", help="no progress bar")
    where = mp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="compute on a local Dask cluster of N worker processes")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="compute on an existing Dask cluster (tcp://host:8786)")
    mp.add_argument("--scheduler-timeout", type=finite_float, default=5.0, metavar="S",
                    help="seconds to wait for --scheduler to answer (default 5)")
    mp.add_argument("--resume", action="store_true",
                    help="continue an interrupted run of the same case into the same output")
    mp.add_argument("--chunk-size", type=int, default=None, metavar="N",
                    help="positions per chunk (default 16384)")
    mp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                    help=argparse.SUPPRESS)
    mp.set_defaults(func=cmd_map)

    sm = sub.add_parser("simulate", help="time-domain check of the linear theory",
                        description="Integrate the nonlinear quasi-static equations from a "
                        "small perturbation along the least stable mode.",
                        epilog=EXAMPLES["simulate"], formatter_class=RAW)
    sm.add_argument("case", help="TOML case file")
    sm.add_argument("--x", type=finite_float, required=True, help="rest position x [D]")
    sm.add_argument("--y", type=finite_float, required=True, help="rest position y [D]")
    sm.add_argument("--speed", type=finite_float, required=True, help="V0 [m/s]")
    sm.add_argument("--duration", type=finite_float, required=True,
                    help="simulated time [s]")
    sm.add_argument("--amplitude", type=finite_float, default=1e-3,
                    help="initial perturbation along the least stable mode [D]")
    sm.add_argument("-o", "--output", help="netCDF output (none unless given)")
    sm.add_argument("--plot", metavar="PNG", help="draw the orbit and histories to this PNG")
    sm.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                    help=argparse.SUPPRESS)
    sm.set_defaults(func=cmd_simulate)

    rp = sub.add_parser("response", help="buffeting response to turbulence against V0",
                        description="RMS displacements and response spectra against V0 "
                        "at one position (needs [turbulence] in the case).",
                        epilog=EXAMPLES["response"], formatter_class=RAW)
    rp.add_argument("case", help="TOML case file with [turbulence]")
    rp.add_argument("--x", type=finite_float, required=True, help="position x [D]")
    rp.add_argument("--y", type=finite_float, required=True, help="position y [D]")
    rp.add_argument("--speeds", type=finite_float, nargs="+", metavar="V",
                    help="speeds V0 [m/s] (default [response] speeds, else up to V_cr)")
    rp.add_argument("-o", "--output", default="response.nc",
                    help="netCDF output (default response.nc)")
    rp.add_argument("--plot", metavar="PNG", nargs="?", const="response.png",
                    help="also plot (default response.png when given without a name)")
    rp.add_argument("--json", action="store_true", help="print the RMS curve as JSON")
    rp.add_argument("--no-progress", action="store_true",
                    help="no progress bar (shown on a terminal otherwise)")
    rp.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                    help=argparse.SUPPRESS)
    rp.set_defaults(func=cmd_response)

    fp = sub.add_parser("field", help="import, inspect and plot flow fields",
                        description="Import, inspect and plot flow fields.\n\n" + FORMATS,
                        epilog=EXAMPLES["field"], formatter_class=RAW)
    from .main import _Parser  # noqa: I001 - after the parsers it extends

    fsub = fp.add_subparsers(dest="field_command", metavar="ACTION", parser_class=_Parser)
    imp = fsub.add_parser("import", help="read a field into the canonical netCDF form",
                          description=FORMATS, epilog=EXAMPLES["field import"], formatter_class=RAW)
    imp.add_argument("source", help="netCDF, CSV/text file or OpenFOAM case folder")
    imp.add_argument("-o", "--output", required=True, help="canonical netCDF to write")
    _field_options(imp)
    imp.set_defaults(func=cmd_field_import)
    info = fsub.add_parser("info", help="data-quality report of a field",
                           description=FORMATS, epilog=EXAMPLES["field info"], formatter_class=RAW)
    info.add_argument("source", help="netCDF, CSV/text file or OpenFOAM case folder")
    info.add_argument("--json", action="store_true", help="print the report as JSON")
    _field_options(info)
    info.set_defaults(func=cmd_field_info)
    pl = fsub.add_parser("plot", help="φx contours with φy arrows",
                         description=FORMATS, epilog=EXAMPLES["field plot"], formatter_class=RAW)
    pl.add_argument("source", help="netCDF, CSV/text file or OpenFOAM case folder")
    pl.add_argument("-o", "--output", required=True, help="PNG to write")
    _field_options(pl)
    pl.set_defaults(func=cmd_field_plot)
    fp.set_defaults(func=_field_without_action)


def _field_without_action(args) -> int:
    raise UsageError("wakeflutter field: give an action: import, info or plot")


def _field_options(p) -> None:
    p.add_argument("--diameter", type=finite_float, help="D [m] of the wake-making body")
    p.add_argument("--origin", type=finite_float, nargs=2, metavar=("X", "Y"),
                   help="body centre in source coordinates")
    p.add_argument("--length-unit", choices=("m", "mm", "D"), help="unit of the coordinates")
    p.add_argument("--reference-speed", help="V0 [m/s], or 'auto'")
    p.add_argument("--x-variable", metavar="NAME",
                   help="name of the streamwise coordinate (default: found by name/axis)")
    p.add_argument("--y-variable", metavar="NAME",
                   help="name of the cross-stream coordinate (default: found by name/axis)")
    p.add_argument("--u-variable", metavar="NAME",
                   help="name of the streamwise velocity (default: found by standard name)")
    p.add_argument("--v-variable", metavar="NAME",
                   help="name of the cross-stream velocity (default: found by standard name)")
    p.add_argument("--time-mean", action="store_true", help="average over time (netCDF)")
    p.add_argument("--grid", choices=("auto", "regular", "scattered"), default="auto",
                   help="points on a regular grid, or scattered (regridded); default auto")
    p.add_argument("--spacing", type=finite_float, help="regridding spacing [D]")
    p.add_argument("--region", type=finite_float, nargs=4, metavar=("X0", "X1", "Y0", "Y1"),
                   help="keep only this window [D] (x from X0 to X1, y from Y0 to Y1)")
    p.add_argument("--time", help="OpenFOAM time folder (default the latest)")
    p.add_argument("--field-name", help="OpenFOAM vector field (default UMean) or VTK array")
    p.add_argument("--z-plane", type=finite_float, help="z of the plane to take from 3-D data "
                   "(source units; the nearest level)")
    p.add_argument("--flow-direction", type=finite_float, metavar="DEG",
                   help="free-stream direction in the file's frame [deg, from +x towards +y]")
    p.add_argument("--fill-value", type=finite_float, help="velocity value meaning 'no data'")
    p.add_argument("--no-fill", action="store_true",
                   help="keep small gaps missing (default: fill holes of <= 4 nodes)")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help=argparse.SUPPRESS)


def _options(args) -> dict:
    opts = {}
    for key in ("diameter", "origin", "length_unit", "x_variable", "y_variable",
                "u_variable", "v_variable", "spacing", "region", "time", "field_name",
                "z_plane", "flow_direction", "fill_value"):
        v = getattr(args, key, None)
        if v is not None:
            opts[key] = v
    if args.reference_speed is not None:
        if args.reference_speed == "auto":
            opts["reference_speed"] = "auto"
        else:
            try:
                opts["reference_speed"] = finite_float(args.reference_speed)
            except argparse.ArgumentTypeError:
                raise UsageError(f"--reference-speed: expected a number or 'auto', got "
                                 f"{args.reference_speed!r}") from None
    opts["grid"] = args.grid
    opts["time_mean"] = args.time_mean
    opts["fill"] = not args.no_fill
    return opts


def _read(args):
    from ..io.fields import read_field

    return read_field(args.source, **_options(args))


def cmd_field_import(args) -> int:
    from ..io.fields import write_field

    with run_outputs({"-o": args.output}, [args.source], lock=("-o",)):
        ds = _read(args)
        write_field(ds, args.output)
    print(f"wrote {args.output}: {ds.sizes['y']} x {ds.sizes['x']} grid, "
          f"x {float(ds.x[0]):g}..{float(ds.x[-1]):g} D, "
          f"y {float(ds.y[0]):g}..{float(ds.y[-1]):g} D")
    return 0


def cmd_field_info(args) -> int:
    from ..io.report import field_report, format_report

    report = field_report(_read(args), source=args.source)
    print(json.dumps(report) if args.json else format_report(report))
    return 0


def cmd_field_plot(args) -> int:
    from ..plot.maps import plot_field

    with run_outputs({"-o": args.output}, [args.source]):
        plot_field(_read(args), args.output)
    print(f"wrote {args.output}")
    return 0


def default_case_path() -> Path:
    """The built-in default case shipped inside the package."""
    from importlib.resources import files

    return Path(str(files("wakeflutter") / "cases" / "default.toml"))


def cmd_map(args) -> int:
    from ..maps import DEFAULT_CHUNK, format_summary, summarize
    from ..runner import run_map

    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.scheduler_timeout <= 0:
        raise UsageError(f"--scheduler-timeout must be > 0, got {args.scheduler_timeout:g}")
    if args.scheduler is not None:
        from ..runner import check_scheduler_address

        check_scheduler_address(args.scheduler)
    if args.case is not None and not args.case.strip():
        # an empty CASE is a script's unset variable, not a request for the built-in case
        raise UsageError("wakeflutter map: empty case path; give a case file, or no "
                         "argument for the built-in case")
    case = args.case or default_case_path()
    png, pngs = None, []
    if not args.no_plot and (args.plot or not args.case):
        png = args.plot or "map.png"
    if png:
        from ..maps import map_positions
        from ..plot.maps import check_plottable

        xs, ys = map_positions(case)
        check_plottable(_Sizes(xs.size, ys.size))
    # every destination checked before computing; map and plots published together
    with run_outputs({"-o": args.output, "--plot": png}, case_inputs(case), lock=("-o",)):
        ds = run_map(case, args.output, workers=args.workers, scheduler=args.scheduler,
                     resume=args.resume, progress=False if args.no_progress else None,
                     chunk_size=args.chunk_size or DEFAULT_CHUNK,
                     scheduler_timeout=args.scheduler_timeout)
        if png:
            from ..plot.maps import plot_map

            contours = ds.attrs.get("contours")
            pngs = plot_map(ds, png, contours=list(contours) if contours is not None else None)
            png = pngs[0]
        summary = summarize(ds)
        if summary["positions"] and summary["counts"]["no-data"] == summary["positions"]:
            from ..errors import DataError

            why = ", ".join(f"{k.replace('_', ' ')}: {v}"
                            for k, v in summary["no_data_reasons"].items())
            raise DataError(f"no position of the map has a result ({why}); check the field's "
                            "extent and origin with 'wakeflutter field info', and the [map] grid")
        if args.json:
            summary["output"] = str(Path(args.output).resolve())
            summary["plot"] = str(Path(png).resolve()) if png else None
            summary["plots"] = [str(Path(p).resolve()) for p in pngs]
            text = json.dumps(summary)
        else:
            text = "\n".join([f"case             {case}", format_summary(summary),
                              f"map              {Path(args.output).resolve()}"]
                             + [f"plot             {Path(p).resolve()}" for p in pngs])
    print(text)
    return 0


class _Sizes:
    """The ``sizes`` of a map not computed yet (for the plot check)."""

    def __init__(self, nx: int, ny: int):
        self.sizes = {"x": nx, "y": ny}


def cmd_simulate(args) -> int:
    from ..simulate import simulate, write_simulation

    if args.duration <= 0 or args.speed <= 0:
        raise UsageError("simulate: --speed and --duration must be > 0")
    with run_outputs({"-o": args.output, "--plot": args.plot}, case_inputs(args.case)):
        warn_if_sweep(args.case, "simulate")
        ds = simulate(args.case, args.x, args.y, args.speed, args.duration,
                      amplitude=args.amplitude)
        if args.output:
            write_simulation(ds, args.output)
        if args.plot:
            from ..plot.maps import plot_simulation

            plot_simulation(ds, args.plot)
    a = ds.attrs
    print(f"linear growth rate    {a['linear_growth_rate']:+.6g} 1/s "
          f"({a['linear_frequency']:.5g} Hz)")
    print(f"measured growth rate  {a['measured_growth_rate']:+.6g} 1/s (small amplitude)")
    print(f"final amplitude       {a['final_amplitude']:.4g} m "
          f"({a['final_amplitude'] / a['diameter']:.3g} D)")
    for what, path in (("output", args.output), ("plot", args.plot)):
        if path:
            print(f"{what:21s} {Path(path).resolve()}")
    return 0


def cmd_response(args) -> int:
    from ..response import buffeting_response, write_response

    with run_outputs({"-o": args.output, "--plot": args.plot}, case_inputs(args.case)):
        ds = buffeting_response(args.case, args.x, args.y, speeds=args.speeds,
                                progress=False if args.no_progress else None)
        write_response(ds, args.output)
        if args.plot:
            from ..plot.response import plot_response

            plot_response(ds, args.plot)
    vc = ds.attrs["critical_speed"]
    comps = [str(c) for c in ds["component"].values]
    if args.json:
        import math

        rms = ds["displacement_rms"].values
        print(json.dumps({
            "x": args.x, "y": args.y,
            "critical_speed": None if not math.isfinite(vc) else vc,
            "speed": ds["speed"].values.tolist(),
            "displacement_rms": {c: [None if not math.isfinite(v) else v for v in rms[:, j]]
                                 for j, c in enumerate(comps)},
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
        print(f"{v:10.4g}  " + "  ".join(
            ("  unstable" if not np.isfinite(x) else f"{x:10.4g}") for x in vals))
    print(f"response         {Path(args.output).resolve()}")
    if args.plot:
        print(f"plot             {Path(args.plot).resolve()}")
    return 0
