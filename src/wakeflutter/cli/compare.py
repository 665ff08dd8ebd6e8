"""``wakeflutter compare A.nc B.nc``: map B against map A."""

from __future__ import annotations

from pathlib import Path

from ..compare import compare_maps, format_comparison, transitions, write_comparison
from ..io.mapfile import read_map
from ..plot.compare import check_comparison_plottable, plot_comparison
from .common import RAW, add_debug, checked_outputs, json_text, map_inputs

EXAMPLE = """example:
  wakeflutter map examples/gaussian.toml -o out/a.nc
  wakeflutter map damped.toml -o out/b.nc
  wakeflutter compare out/a.nc out/b.nc -o out/compare.nc --plot out/compare.png"""


def add_command(sub) -> None:
    """Register ``compare``."""
    p = sub.add_parser("compare", help="compare two stability maps (B against A)",
                       description="Ratio and difference of the critical speed of map B "
                       "over map A, the positions whose kind of instability changes and "
                       "the change of the lowest critical speed, at A's positions: B's "
                       "grid must hold them (the same grid or a refinement; B is never "
                       "interpolated, exit 2 otherwise); maps of different sweeps are "
                       "refused.", epilog=EXAMPLE,
                       formatter_class=RAW)
    p.add_argument("map_a", metavar="A.nc", help="the reference map")
    p.add_argument("map_b", metavar="B.nc", help="the map compared with A")
    p.add_argument("-o", "--output", metavar="OUT.nc",
                   help="write the comparison (netCDF) to this file")
    p.add_argument("--plot", metavar="PNG", help="draw the ratio and difference maps")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_debug(p)
    p.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    # both maps, their cases and the files those name are inputs no output may replace
    inputs = [*map_inputs(args.map_a), *map_inputs(args.map_b)]
    with checked_outputs({"-o": args.output, "--plot": args.plot}, inputs,
                         netcdf=("-o",), figures=("--plot",)):
        a, b = read_map(args.map_a), read_map(args.map_b)
        if args.plot:       # before computing, and before -o is written
            check_comparison_plottable(a)
        cmp = compare_maps(a, b)
        if args.output:
            write_comparison(cmp, args.output)
        if args.plot:
            plot_comparison(cmp, args.plot)
    if args.json:
        at = cmp.attrs
        print(json_text({
            "note": at["comparison_note"], "lowest_a": float(at["lowest_a"]),
            "lowest_b": float(at["lowest_b"]), "lowest_change": float(at["lowest_change"]),
            "lowest_ratio": float(at["lowest_ratio"]),
            "speed_ratio_median": float(at["speed_ratio_median"]),
            "positions": at["positions"],
            "positions_kind_changed": at["positions_kind_changed"],
            "transitions": transitions(cmp),
            "output": str(Path(args.output).resolve()) if args.output else None,
            "plot": str(Path(args.plot).resolve()) if args.plot else None}))
        return 0
    print(f"A                {args.map_a}")
    print(f"B                {args.map_b}")
    print(format_comparison(cmp))
    for what, p in (("output", args.output), ("plot", args.plot)):
        if p:
            print(f"{what:17s}{Path(p).resolve()}")
    return 0
