"""``wakeflutter point CASE --x X --y Y``: one rest position, with its root locus."""

from __future__ import annotations

import math

from ..errors import DataError
from ..plot.locus import plot_root_locus
from ..point import analyze_point, root_locus
from .common import (
    RAW,
    add_debug,
    case_inputs,
    checked_outputs,
    finite_float,
    json_text,
    warn_if_sweep,
)


def add_command(sub) -> None:
    """Register ``point``."""
    pt = sub.add_parser("point", help="stability of one rest position",
                        description="Critical speed, kind, frequency, eigenvalues and mode "
                        "shape at one rest position.",
                        epilog="example:\n  wakeflutter point examples/flow_b.toml --x 0 "
                        "--y 0 --plot out/locus.png",
                        formatter_class=RAW)
    pt.add_argument("case", help="TOML case file")
    pt.add_argument("--x", type=finite_float, required=True, help="rest position x [D]")
    pt.add_argument("--y", type=finite_float, required=True, help="rest position y [D]")
    pt.add_argument("--json", action="store_true", help="print one JSON object")
    pt.add_argument("--plot", metavar="PNG", help="write the root locus to this PNG")
    add_debug(pt)
    pt.set_defaults(func=cmd_point)


#: printed names of the degrees of freedom (the windward cylinder's as in ``simulate``)
_DOF_NAMES = {"x": "u", "y": "v", "t": "theta", "x_windward": "u_windward",
              "y_windward": "v_windward"}


def _fmt(v, unit="", fmt="{:.6g}"):
    return "-" if v is None else fmt.format(v) + (f" {unit}" if unit else "")


def cmd_point(args) -> int:

    with checked_outputs({"--plot": args.plot}, case_inputs(args.case), figures=("--plot",)):
        warn_if_sweep(args.case, "point")
        res = analyze_point(args.case, args.x, args.y)
        if args.plot:

            if res.instability == "no-data":
                raise DataError(f"no root locus at x = {args.x:g}, y = {args.y:g} D: "
                                f"{(res.reason or 'no data').replace('_', ' ')}")
            locus = root_locus(args.case, args.x, args.y)
            plot_root_locus(locus, args.plot, critical_speed=res.critical_speed)
    if args.json:
        print(json_text(res.to_dict()))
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
        names = {d: _DOF_NAMES.get(d, d) for d in res.mode_shape}
        width = max(5, *map(len, names.values()))
        for d, (amp, ph) in res.mode_shape.items():
            print(f"    {names[d]:{width}s} {amp:.4f}  {ph:+8.2f} deg")
    if args.plot:
        print(f"root locus      {args.plot}")
    return 0

