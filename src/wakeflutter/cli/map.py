"""``wakeflutter map [CASE]``: the stability map, streamed, resumable, with its plots."""

from __future__ import annotations

from pathlib import Path

from ..case import BUILTIN_CASES, default_case_path
from ..errors import DataError, UsageError
from ..maps import DEFAULT_CHUNK, format_summary, map_positions, summarize
from ..parallel import check_scheduler_address
from ..plot.maps import check_plottable, plot_map
from ..runner import run_map
from .common import (
    RAW,
    add_debug,
    add_no_plot,
    case_inputs,
    check_plot_options,
    check_resume_output,
    check_scheduler,
    checked_outputs,
    finite_float,
    json_text,
)

EXAMPLE = "example:\n  wakeflutter map examples/gaussian.toml -o out/map.nc --plot out/map.png"


def add_command(sub) -> None:
    """Register ``map``."""
    mp = sub.add_parser("map", help="stability map over rest positions",
                        description="The critical speed over a grid of rest positions "
                        "(with [sweep]: one more dimension per swept parameter).",
                        epilog=EXAMPLE, formatter_class=RAW)
    mp.add_argument("case", nargs="?", help="TOML case file (default: the built-in case)")
    mp.add_argument("--builtin", choices=BUILTIN_CASES, metavar="NAME",
                    help="a built-in case by name instead of CASE: "
                         f"{', '.join(BUILTIN_CASES)} (default: default)")
    mp.add_argument("-o", "--output", default="map.nc", help="netCDF output (default map.nc)")
    mp.add_argument("--plot", metavar="PNG", nargs="?", const="map.png",
                    help="also draw the map (default map.png when given without a name)")
    add_no_plot(mp)
    mp.add_argument("--json", action="store_true", help="print the summary as JSON")
    mp.add_argument("--no-progress", action="store_true", help="no progress bar")
    where = mp.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, metavar="N",
                       help="compute on a local Dask cluster of N worker processes")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="compute on an existing Dask cluster (tcp://host:8786)")
    mp.add_argument("--scheduler-timeout", type=finite_float, default=None, metavar="S",
                    help="seconds to wait for --scheduler to answer (> 0, default 5; only "
                    "with --scheduler)")
    mp.add_argument("--worker-timeout", type=finite_float, default=None, metavar="S",
                    help="longest wait while the Dask cluster has no worker, before the "
                    "run ends with an error (> 0, default 60; only with --workers or "
                    "--scheduler)")
    mp.add_argument("--resume", action="store_true",
                    help="continue an interrupted run of the same case into the same output")
    mp.add_argument("--chunk-size", type=int, default=None, metavar="N",
                    help="positions per chunk (default 16384)")
    add_debug(mp)
    mp.set_defaults(func=cmd_map)


def cmd_map(args) -> int:
    check_plot_options(args)
    check_resume_output(args)
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise UsageError(f"--chunk-size must be >= 1, got {args.chunk_size}")
    if args.scheduler_timeout is not None and args.scheduler is None:
        raise UsageError("--scheduler-timeout is the wait for --scheduler to answer; without "
                         "--scheduler it has no effect (add --scheduler ADDRESS or drop "
                         "--scheduler-timeout)")
    if args.scheduler_timeout is None:
        args.scheduler_timeout = 5.0
    if args.scheduler_timeout <= 0:
        raise UsageError(f"--scheduler-timeout must be > 0, got {args.scheduler_timeout:g}")
    if args.worker_timeout is not None and args.scheduler is None and args.workers is None:
        raise UsageError("--worker-timeout is the wait for a Dask cluster's workers; without "
                         "--workers or --scheduler it has no effect (add one or drop "
                         "--worker-timeout)")
    if args.worker_timeout is not None and args.worker_timeout <= 0:
        raise UsageError(f"--worker-timeout must be > 0, got {args.worker_timeout:g}")
    if args.scheduler is not None:
        check_scheduler(args.scheduler)
        check_scheduler_address(args.scheduler)
    if args.case is not None and not args.case.strip():
        # an empty CASE is a script's unset variable, not a request for the built-in case
        raise UsageError("wakeflutter map: empty case path; give a case file, or no "
                         "argument for the built-in case")
    if args.case is not None and args.builtin is not None:
        raise UsageError("wakeflutter map: give a case file or --builtin NAME, not both")
    case = args.case or default_case_path(args.builtin or "default")
    png, pngs = None, []
    if not args.no_plot and (args.plot or not args.case):
        png = args.plot or "map.png"
    if png:
        xs, ys = map_positions(case)
        check_plottable(_Sizes(xs.size, ys.size))
    # every destination checked before computing; map and plots published together
    # the plot is locked too: two runs into different maps share the default map.png
    with checked_outputs({"-o": args.output, "--plot": png}, case_inputs(case),
                         lock=("-o", "--plot"), netcdf=("-o",), figures=("--plot",)):
        ds = run_map(case, args.output, workers=args.workers, scheduler=args.scheduler,
                     resume=args.resume, progress=False if args.no_progress else None,
                     chunk_size=args.chunk_size or DEFAULT_CHUNK,
                     scheduler_timeout=args.scheduler_timeout,
                     worker_timeout=args.worker_timeout)
        if png:
            contours = ds.attrs.get("contours")
            pngs = plot_map(ds, png, contours=list(contours) if contours is not None else None)
            png = pngs[0]
        summary = summarize(ds)
        if summary["positions"] and summary["counts"]["no-data"] == summary["positions"]:
            why = ", ".join(f"{k.replace('_', ' ')}: {v}"
                            for k, v in summary["no_data_reasons"].items())
            raise DataError(f"no position of the map has a result ({why}); check the field's "
                            "extent and origin with 'wakeflutter field info', and the [map] grid")
        if args.json:
            summary["output"] = str(Path(args.output).resolve())
            summary["plot"] = str(Path(png).resolve()) if png else None
            summary["plots"] = [str(Path(p).resolve()) for p in pngs]
            text = json_text(summary)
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

