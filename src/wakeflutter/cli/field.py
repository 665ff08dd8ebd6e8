"""``wakeflutter field import|info|plot SOURCE``: flow fields in, checked and drawn."""

from __future__ import annotations

import argparse
import glob
import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from ..errors import UsageError
from ..io.fields import read_field, write_field
from ..io.frames import named_times
from ..io.report import field_report, format_report
from ..io.sequence import is_sequence, sequence_inputs
from ..io.statistics import import_sequence, statistics_info
from ..plot.maps import plot_field
from .common import (
    RAW,
    Parser,
    add_debug,
    checked_outputs,
    count_of_at_least,
    finite_float,
    json_text,
    positive_float,
)

FORMATS = """input formats:
  netCDF (NETCDF3 or NETCDF4)  phi_x/phi_y or velocity components on a (y, x) grid, or
                               scattered points; CF standard names or --u-variable ...
  CSV / whitespace text        one point per row: x, y, u, v columns (header names)
  OpenFOAM case folder         sampled sets or a time folder's vector field (--field-name)
lengths in m, mm, cm or D (--length-unit), velocities in m/s (--reference-speed) or over V0"""


EXAMPLES = {
    "field": "example:\n  wakeflutter field info data/cylinder_wake_re100.nc",
    "field import": "example:\n  wakeflutter field import data/openfoam_cylinder_re100/"
                    "sample_UMean.csv --diameter 1 --reference-speed 1 -o out/field.nc",
    "field info": "example:\n  wakeflutter field info data/cylinder_wake_re100.nc",
    "field plot": "example:\n  wakeflutter field plot data/cylinder_wake_re100.nc "
                  "-o out/field.png",
}


def add_command(sub) -> None:
    """Register ``field`` and its actions."""
    fp = sub.add_parser("field", help="import, inspect and plot flow fields",
                        description="Import, inspect and plot flow fields.\n\n" + FORMATS,
                        epilog=EXAMPLES["field"], formatter_class=RAW)
    fsub = fp.add_subparsers(dest="field_command", metavar="ACTION", parser_class=Parser)
    imp = fsub.add_parser("import", help="read a field into the canonical netCDF form",
                          description=FORMATS, epilog=EXAMPLES["field import"], formatter_class=RAW)
    imp.add_argument("source", help="netCDF, CSV/text file or OpenFOAM case folder; with "
                     "--time-mean also a sequence: a netCDF with a time dimension, an "
                     "OpenFOAM case with time folders, or a quoted glob of snapshot files")
    imp.add_argument("-o", "--output", required=True, help="canonical netCDF to write")
    _field_options(imp)
    seq = imp.add_argument_group("sequences of snapshots (with --time-mean)")
    seq.add_argument("--sampling-interval", type=positive_float, metavar="DT",
                     help="time between snapshots [s] (a glob of files; netCDF and OpenFOAM "
                          "give their own times)")
    seq.add_argument("--time-range", type=finite_float, nargs=2, metavar=("T0", "T1"),
                     help="use the snapshots with T0 <= t <= T1 [s]")
    seq.add_argument("--segment-length", type=count_of_at_least(2), metavar="N",
                     help="Welch segment length [snapshots] (default: a power of two <= N/4)")
    seq.add_argument("--max-reduced-frequency", type=positive_float, metavar="F",
                     help="keep the spectra up to f D / V0 = F (smaller files)")
    seq.add_argument("--single-precision", action="store_true",
                     help="store the spectra and coherence as 32-bit floats (half the size)")
    seq.add_argument("--whole-periods", action="store_true",
                     help="average over whole shedding periods only: keep the longest "
                          "window from the first snapshot whose halves are whole periods "
                          "of v' (a periodic, e.g. laminar or 2-D, wake)")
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
    p.add_argument("--length-unit", choices=("m", "mm", "cm", "D"), help="unit of the coordinates")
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
    p.add_argument("--spacing", type=positive_float,
                   help="regridding spacing [D] (> 0; scattered points only)")
    p.add_argument("--region", type=finite_float, nargs=4, metavar=("X0", "X1", "Y0", "Y1"),
                   help="keep only this window [D] (x from X0 to X1, y from Y0 to Y1)")
    p.add_argument("--time", help="OpenFOAM time folder or EnSight time value "
                   "(default the latest)")
    p.add_argument("--field-name", help="OpenFOAM vector field (default UMean), VTK array "
                   "or EnSight variable")
    p.add_argument("--z-plane", type=finite_float, help="z of the plane to take from 3-D data "
                   "(source units; the nearest level)")
    p.add_argument("--flow-direction", type=finite_float, metavar="DEG",
                   help="free-stream direction in the file's frame [deg, from +x towards +y]")
    p.add_argument("--fill-value", type=finite_float, help="velocity value meaning 'no data'")
    p.add_argument("--no-fill", action="store_true",
                   help="keep small gaps missing (default: fill holes of <= 4 nodes)")
    p.add_argument("--no-check", action="store_true",
                   help="accept a field whose outer rows are not near the free stream "
                        "(a window lying entirely inside a wake; default: refused)")
    add_debug(p)


def _options(args) -> dict:
    if args.region is not None:
        x0, x1, y0, y1 = args.region
        for name, a, b in (("x", x0, x1), ("y", y0, y1)):
            if not a < b:
                raise UsageError(f"--region {x0:g} {x1:g} {y0:g} {y1:g}: {name}0 = {a:g} "
                                 f"must be below {name}1 = {b:g} (the window is X0 X1 Y0 Y1)")
    if args.spacing is not None and args.grid == "regular":
        raise UsageError("--spacing has no effect with --grid regular: a grid is kept as it "
                         "is, --spacing is the step of regridding scattered points; drop "
                         "--spacing or use --grid scattered")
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
    if args.no_check:
        opts["check"] = False
    return opts


def _read(args):
    return read_field(args.source, **_options(args))


def cmd_field_import(args) -> int:
    if args.time_range is not None and not args.time_range[0] < args.time_range[1]:
        t0, t1 = args.time_range
        raise UsageError(f"--time-range {t0:g} {t1:g}: T0 must be below T1 (the snapshots "
                         "with T0 <= t <= T1 are used)")
    opts = _options(args)
    if is_sequence(args.source, **opts):
        return _import_sequence(args, opts)
    given = [name for name, val in (("--sampling-interval", args.sampling_interval),
                                    ("--time-range", args.time_range),
                                    ("--segment-length", args.segment_length),
                                    ("--max-reduced-frequency", args.max_reduced_frequency),
                                    ("--whole-periods", args.whole_periods or None))
             if val is not None]
    if given:
        raise UsageError(f"{args.source}: {', '.join(given)} are for a sequence of snapshots; "
                         "this is one field")
    with checked_outputs({"-o": args.output}, [args.source], lock=("-o",), netcdf=("-o",)):
        _warn_if_statistics_dropped(args.source)
        ds = _read(args)
        write_field(ds, args.output)
    print(f"wrote {args.output}: {ds.sizes['y']} x {ds.sizes['x']} grid, "
          f"x {float(ds.x[0]):g}..{float(ds.x[-1]):g} D, "
          f"y {float(ds.y[0]):g}..{float(ds.y[-1]):g} D")
    _print_gap_note(ds)
    return 0


def _print_gap_note(ds: xr.Dataset) -> None:
    """Say what missing nodes cost: their stencils and the margin where the spline's fill
    of them still weighs (docs/theory.md §11), as ``field info`` reports it."""
    missing = int((~(np.isfinite(ds["phi_x"].values) & np.isfinite(ds["phi_y"].values))).sum())
    if missing:
        print(f"{missing} node(s) missing: positions within about 6 to 9 nodes of a gap are "
              "no data; 'wakeflutter field info' gives the share of cells without data")


def _warn_if_statistics_dropped(source) -> None:
    """A field file from ``field import SEQ --time-mean`` holds fluctuation statistics and
    half-window means that a single-field import does not carry over: say so."""
    path = Path(str(source))
    if path.suffix.lower() not in (".nc", ".nc4", ".netcdf", ".cdf") or not path.is_file():
        return
    try:
        with xr.open_dataset(path, decode_times=False) as ds:
            kept = [v for v in ds.data_vars if v.startswith(("psd_", "csd_", "rms_"))
                    or v.startswith("phi_x_half") or v == "strouhal_number"]
    except (OSError, ValueError, RuntimeError):
        return                  # the reader names what is wrong with it
    if kept:
        warnings.warn(f"{path}: its fluctuation statistics and half-window means "
                      f"({', '.join(kept[:4])}{', ...' if len(kept) > 4 else ''}) are not "
                      "carried into the output, which holds the mean field only: "
                      "[turbulence] spectrum = \"field\" and [map] field_confidence need "
                      "the original file (or re-import the sequence)", UserWarning,
                      stacklevel=2)


def _import_sequence(args, opts: dict) -> int:
    """``field import SEQ --time-mean``: the mean field and its fluctuation statistics."""
    if not args.time_mean:
        raise UsageError(f"{args.source}: a sequence of snapshots; add --time-mean to write "
                         "its mean field and fluctuation statistics (docs/inputs.md)")
    files = isinstance(args.source, str) and any(c in args.source for c in "*?[") \
        and not Path(args.source).exists()
    if files and args.sampling_interval is None and not named_times(
            sorted(glob.glob(args.source))):
        needs = [name for name, val in (("--time-range", args.time_range),
                                        ("--segment-length", args.segment_length),
                                        ("--max-reduced-frequency",
                                         args.max_reduced_frequency),
                                        ("--whole-periods", args.whole_periods or None))
                 if val is not None]
        if needs:
            raise UsageError(f"{args.source}: {', '.join(needs)} need(s) the snapshots' "
                             "times, which these files' names do not carry (as "
                             "U_0.5.csv, U_1.csv, ... would): give "
                             "--sampling-interval DT [s]")
    with checked_outputs({"-o": args.output}, sequence_inputs(args.source), lock=("-o",),
                         netcdf=("-o",)):
        ds = import_sequence(args.source, args.output, sampling_interval=args.sampling_interval,
                             time_range=args.time_range, segment_length=args.segment_length,
                             max_reduced_frequency=args.max_reduced_frequency,
                             single_precision=args.single_precision,
                             whole_periods=args.whole_periods, **opts)
    print(f"wrote {args.output}: {ds.sizes['y']} x {ds.sizes['x']} grid, "
          f"x {float(ds.x[0]):g}..{float(ds.x[-1]):g} D, "
          f"y {float(ds.y[0]):g}..{float(ds.y[-1]):g} D; mean of a sequence")
    _print_gap_note(ds)
    for line in statistics_info(ds):
        print(line)
    return 0


def cmd_field_info(args) -> int:
    if isinstance(args.source, str) and any(c in args.source for c in "*?[") \
            and not Path(args.source).exists():
        raise UsageError(f"{args.source}: a pattern of snapshot files; `field info` reads one "
                         "field: import the sequence first (wakeflutter field import "
                         f"'{args.source}' -o OUT.nc --time-mean --sampling-interval DT) and "
                         "ask about OUT.nc, or name one snapshot")
    report = field_report(_read(args), source=args.source)
    stats = statistics_info(args.source)
    if args.json:
        report["statistics"] = stats
        print(json_text(report))
    else:
        print("\n".join([format_report(report), *stats]))
    return 0


def cmd_field_plot(args) -> int:
    with checked_outputs({"-o": args.output}, [args.source], figures=("-o",)):
        plot_field(_read(args), args.output)
    print(f"wrote {args.output}")
    return 0

