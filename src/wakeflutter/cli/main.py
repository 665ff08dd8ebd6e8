"""Command-line interface: ``wakeflutter SUBCOMMAND ...``.

Exit codes: 0 done, 1 data or computation error, 2 usage error, 130 interrupted. Errors
print one line on stderr; ``--debug`` shows the traceback instead. Every command runs as
one transaction over its outputs (:func:`wakeflutter.io.atomic.run_outputs`): destinations
are checked before computing and published together at the end.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import warnings
from pathlib import Path

from .._version import __version__
from ..errors import UsageError, WakeflutterError


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # usage errors: one line, exit 2
        raise UsageError(f"{self.prog}: {message}")


def finite_float(text: str) -> float:
    """An argparse type: a finite number (nan, inf and overflowing values are usage errors)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    if abs(v) > 1e15:       # the bound the case file puts on every number
        raise argparse.ArgumentTypeError(f"expected |value| <= 1e15, got {text!r}")
    return v


def warn_if_sweep(case, command: str) -> None:
    """One-position commands use the case's base values: say so when it has a [sweep]."""
    from ..case import load_case

    if load_case(case).data.get("sweep"):
        warnings.warn(f"{command} ignores the case's [sweep] and uses its base values; run "
                      "'wakeflutter map' for the swept results", UserWarning, stacklevel=2)


def case_inputs(case) -> list:
    """The case file and every file it names: what no output of the run may replace."""
    from ..case import case_files, load_case

    if case is None:
        return []
    return [case, *case_files(load_case(case)).values()]


def map_inputs(path) -> list:
    """A map file and, when its case file is still at hand, that case and every file it
    names: what an output of ``compare`` or ``report`` may not replace."""
    out = [path]
    try:
        import xarray as xr

        with xr.open_dataset(path) as ds:
            case_file = str(ds.attrs.get("case_file", ""))
    except Exception:  # an unreadable map is the command's own error, reported there
        return out
    if case_file and case_file != "<mapping>" and Path(case_file).is_file():
        try:
            out += case_inputs(case_file)
        except WakeflutterError:
            out.append(case_file)
    return out


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="wakeflutter",
                description="Quasi-static stability of conductors, cables and pipes in "
                            "non-uniform cross-flow.",
                epilog="example:\n  wakeflutter map examples/gaussian.toml -o out/map.nc "
                       "--plot out/map.png",
                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"wakeflutter {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    pt = sub.add_parser("point", help="stability of one rest position",
                        description="Critical speed, kind, frequency, eigenvalues and mode "
                        "shape at one rest position.",
                        epilog="example:\n  wakeflutter point examples/flow_b.toml --x 0 "
                        "--y 0 --plot out/locus.png",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    pt.add_argument("case", help="TOML case file")
    pt.add_argument("--x", type=finite_float, required=True, help="rest position x [D]")
    pt.add_argument("--y", type=finite_float, required=True, help="rest position y [D]")
    pt.add_argument("--json", action="store_true", help="print one JSON object")
    pt.add_argument("--plot", metavar="PNG", help="write the root locus to this PNG")
    pt.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                    help=argparse.SUPPRESS)
    pt.set_defaults(func=cmd_point)

    from . import compare, extra, report

    extra.add_commands(sub)
    compare.add_command(sub)
    report.add_command(sub)
    return p


def _fmt(v, unit="", fmt="{:.6g}"):
    return "-" if v is None else fmt.format(v) + (f" {unit}" if unit else "")


def cmd_point(args) -> int:
    from ..analysis import analyze_point, root_locus
    from ..io.atomic import run_outputs

    with run_outputs({"--plot": args.plot}, case_inputs(args.case)):
        warn_if_sweep(args.case, "point")
        res = analyze_point(args.case, args.x, args.y)
        if args.plot:
            from ..errors import DataError
            from ..plot.locus import plot_root_locus

            if res.instability == "no-data":
                raise DataError(f"no root locus at x = {args.x:g}, y = {args.y:g} D: "
                                f"{(res.reason or 'no data').replace('_', ' ')}")
            locus = root_locus(args.case, args.x, args.y)
            plot_root_locus(locus, args.plot, critical_speed=res.critical_speed)
    if args.json:
        print(json.dumps(res.to_dict(), allow_nan=False,
                         default=lambda o: None if isinstance(o, float) and not math.isfinite(o)
                         else str(o)))
        return 0
    print(f"position        x = {res.x:g} D, y = {res.y:g} D")
    f = res.flow
    px, py = f.get("phi_x"), f.get("phi_y")
    at = " (at the deflected position)" if res.deflected else ""
    print("local flow      " + ("outside the field" if px is None or py is None
                                else f"phi = ({px:.6g}, {py:.6g}){at}"))
    print(f"instability     {res.instability}"
          + (f" ({res.reason.replace('_', ' ')})" if res.reason else ""))
    print(f"critical speed  {_fmt(res.critical_speed, 'm/s')}")
    if res.deflected:
        print(f"deflected to    x = {res.deflected[0]:.5g} D, y = {res.deflected[1]:.5g} D "
              "(static equilibrium at onset)")
    print(f"frequency       {_fmt(res.frequency, 'Hz')}")
    if res.span is not None:
        freqs = res.span["natural_frequencies"]
        print(f"span            L = {res.span['length']:g} m, {res.span['boundary']} ends; "
              "mode frequencies " + "; ".join(
                  ", ".join(f"{f:.4g}" for f in row) for row in freqs) + " Hz")
        if res.mode is not None:
            print(f"unstable mode   {res.mode} (spanwise, in order of natural frequency)")
        if "energy_share" in res.span:
            shares = res.span["energy_share"]
            print("energy share    " + "; ".join(
                "plane " + str(k + 1) + ": " + ", ".join(f"{v:.3f}" for v in row)
                for k, row in enumerate(shares)))
    print(f"reduced vel.    {_fmt(res.reduced_velocity)}  (V / (f1 D))")
    if res.quasi_steady and not res.quasi_steady["valid"]:
        print("warning         outside the quasi-steady range: "
              + "; ".join(res.quasi_steady["reasons"]) + " (not a design value)")
    if res.eigenvalues:
        label = "at onset" if res.critical_speed is not None else "at speed_max"
        print(f"eigenvalues {label} [1/s]:")
        for z in res.eigenvalues:
            print(f"    {z.real:+.6e} {z.imag:+.6e}j   ({z.imag / (2 * math.pi):.5g} Hz)")
    if res.mode_shape:
        print("mode shape (amplitude, phase):")
        for d, (amp, ph) in res.mode_shape.items():
            name = {"x": "u", "y": "v", "t": "theta"}[d]
            print(f"    {name:5s} {amp:.4f}  {ph:+8.2f} deg")
    if args.plot:
        print(f"root locus      {args.plot}")
    return 0


def _check_argv(argv) -> None:
    from ..io.atomic import check_text

    for i, a in enumerate(argv):
        check_text(f"argument {i + 1}", a, "file names must be UTF-8")


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings of the package as one line each; library warnings (numpy's floating-point
    RuntimeWarnings, deprecations) never reach the user as raw text."""
    if not issubclass(category, UserWarning):
        return
    text = " ".join(str(message).split())
    print(f"wakeflutter: warning: {text}", file=sys.stderr)


def _run(args) -> int:
    import numpy as np

    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.showwarning = _show_warning
        warnings.simplefilter("default")
        code = int(args.func(args) or 0)
        sys.stdout.flush()
    return code


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    from .manners import one_line_warnings

    restore_warnings = one_line_warnings()
    try:
        _check_argv(argv)
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help(sys.stderr)
            return 2
        return _run(args)
    except BrokenPipeError:
        # the reader of stdout went away (``--json | head``): outputs are already
        # published; leave quietly (no second error while flushing at exit)
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), sys.stdout.fileno())
        return 1
    except WakeflutterError as exc:
        if debug:
            raise
        print(f"wakeflutter: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except MemoryError:
        if debug:
            raise
        print("wakeflutter: error: out of memory; make the request smaller", file=sys.stderr)
        return 1
    except OSError as exc:
        if debug:
            raise
        print(f"wakeflutter: error: {_os_error(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        if debug:
            raise
        print("wakeflutter: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so in one line, traceback with --debug
        if debug:
            raise
        print(f"wakeflutter: internal error: {type(exc).__name__}: {exc} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return 1
    finally:
        restore_warnings()


def _os_error(exc: OSError) -> str:
    """One line for an operating-system error on a file: the file, the cause, the fix."""
    import errno

    name = exc.filename if exc.filename is not None else ""
    hint = {errno.EISDIR: "; expected a file, found a folder",
            errno.ENOTDIR: "; a component of the path is a file, not a folder",
            errno.EACCES: "; check its permissions",
            errno.ENOENT: "",
            errno.ENOSPC: "; free some space",
            errno.EFBIG: "; the file-size limit (ulimit -f) or the file system's",
            errno.ENAMETOOLONG: "; use a shorter name"}.get(exc.errno, "")
    cause = exc.strerror or type(exc).__name__
    return f"{name}: {cause.lower()}{hint}" if name else f"{cause.lower()}{hint}"
