"""``wakeflutter report MAP.nc -o REPORT.pdf``: a multi-page PDF of a study."""

from __future__ import annotations

from pathlib import Path

from ..report import write_report
from .common import RAW, add_debug, checked_outputs, map_inputs

EXAMPLE = """example:
  wakeflutter map examples/sweep.toml -o out/sweep.nc --no-plot
  wakeflutter report out/sweep.nc -o out/sweep-report.pdf"""


def add_command(sub) -> None:
    """Register ``report``."""
    p = sub.add_parser("report", help="a multi-page PDF report of a map file",
                       description="A PDF made from the map file alone (its case and "
                       "attributes): summary with the lowest critical speed, the case as a "
                       "table, the field quality report when the field file is at hand, "
                       "the map or the sweep figures, versions and history.",
                       epilog=EXAMPLE, formatter_class=RAW)
    p.add_argument("map", metavar="MAP.nc", help="a map from `wakeflutter map`")
    p.add_argument("-o", "--output", metavar="REPORT.pdf", required=True,
                   help="the PDF to write")
    p.add_argument("--field", metavar="FILE",
                   help="the field file, if it is not where the case says")
    add_debug(p)
    p.set_defaults(func=cmd_report)


def cmd_report(args) -> int:
    inputs = [*map_inputs(args.map), *([args.field] if args.field else [])]
    with checked_outputs({"-o": args.output}, inputs, pdf=("-o",)):
        out = write_report(args.map, args.output, field=args.field)
    low = out["lowest_critical_speed"]
    print(f"report           {Path(args.output).resolve()} ({out['pages']} pages)")
    print("lowest critical  " + (f"{low:.4g} m/s" if low is not None else "none"))
    return 0
