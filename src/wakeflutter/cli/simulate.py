"""``wakeflutter simulate CASE --x --y --speed --duration``: the nonlinear check."""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import UsageError
from ..plot.maps import plot_simulation
from ..simulate import simulate, simulate_buffeting, write_simulation
from .common import (
    RAW,
    add_debug,
    case_inputs,
    checked_outputs,
    finite_float,
    warn_if_sweep,
)

EXAMPLE = ("example:\n  wakeflutter simulate examples/gaussian.toml --x 10 --y -1 "
           "--speed 8.8 --duration 200 --plot out/sim.png\n"
           "  wakeflutter simulate examples/subspan.toml --x 6 --y -0.5 --speed 4 "
           "--duration 300 --buffeting --members 32 -o out/buffeting.nc")


def add_command(sub) -> None:
    """Register ``simulate``."""
    sm = sub.add_parser("simulate", help="time-domain check of the linear theory",
                        description="Integrate the nonlinear quasi-static equations from a "
                        "small perturbation along the least stable mode.",
                        epilog=EXAMPLE, formatter_class=RAW)
    sm.add_argument("case", help="TOML case file")
    sm.add_argument("--x", type=finite_float, required=True, help="rest position x [D]")
    sm.add_argument("--y", type=finite_float, required=True, help="rest position y [D]")
    sm.add_argument("--speed", type=finite_float, required=True, help="V0 [m/s]")
    sm.add_argument("--duration", type=finite_float, required=True,
                    help="simulated time [s]")
    sm.add_argument("--amplitude", type=finite_float, default=None,
                    help="initial perturbation along the least stable mode [D] (> 0, "
                    "default 1e-3; not with --buffeting)")
    sm.add_argument("--buffeting", action="store_true",
                    help="instead: the Monte-Carlo buffeting check, the nonlinear response "
                    "to synthetic turbulence of the case's [turbulence] (free-stream, a "
                    "table, or the wake's own spectra with spectrum = \"field\"); "
                    "--duration is the recorded time after the transient")
    sm.add_argument("--members", type=int, default=None,
                    help="with --buffeting: independent realisations (at least 2, "
                    "default 16)")
    sm.add_argument("--seed", type=int, default=None,
                    help="with --buffeting: seed of the random phases (>= 0, default 0)")
    sm.add_argument("-o", "--output", help="netCDF output (none unless given)")
    sm.add_argument("--plot", metavar="PNG", help="draw the orbit and histories to this PNG")
    add_debug(sm)
    sm.set_defaults(func=cmd_simulate)


def cmd_simulate(args) -> int:
    if args.duration <= 0 or args.speed <= 0:
        raise UsageError("simulate: --speed and --duration must be > 0")
    if args.buffeting:
        if args.amplitude is not None:
            raise UsageError("simulate --buffeting: --amplitude is the flutter simulation's "
                             "initial perturbation; the buffeting simulation starts at rest "
                             "(drop --amplitude)")
        return _cmd_buffeting(args)
    for name, value in (("--members", args.members), ("--seed", args.seed)):
        if value is not None:
            raise UsageError(f"simulate: {name} is used only with --buffeting (the flutter "
                             "simulation is deterministic, one run); add --buffeting or "
                             f"drop {name}")
    if args.amplitude is None:
        args.amplitude = 1e-3
    if args.amplitude <= 0:
        raise UsageError(f"simulate: --amplitude must be > 0 [D], found {args.amplitude:g} "
                         "(at zero the growth rate would be fitted to rounding noise)")
    with checked_outputs({"-o": args.output, "--plot": args.plot}, case_inputs(args.case),
                         netcdf=("-o",), figures=("--plot",)):
        warn_if_sweep(args.case, "simulate")
        ds = simulate(args.case, args.x, args.y, args.speed, args.duration,
                      amplitude=args.amplitude)
        if args.output:
            write_simulation(ds, args.output)
        if args.plot:
            plot_simulation(ds, args.plot)
    a = ds.attrs
    print(f"linear growth rate    {a['linear_growth_rate']:+.6g} 1/s "
          f"({a['linear_frequency']:.5g} Hz)")
    measured = a["measured_growth_rate"]
    if math.isfinite(measured):
        print(f"measured growth rate  {measured:+.6g} 1/s (small amplitude)")
    else:
        f = a["linear_frequency"]
        print("measured growth rate  not measurable: the envelope is fitted after 20 periods "
              "and over at least 5 more in the linear regime"
              + (f" (simulate at least {25 / f:.3g} s at {f:.3g} Hz)" if f > 0 else ""))
    print(f"final amplitude       {a['final_amplitude']:.4g} m "
          f"({a['final_amplitude'] / a['diameter']:.3g} D)")
    for what, path in (("output", args.output), ("plot", args.plot)):
        if path:
            print(f"{what:21s} {Path(path).resolve()}")
    return 0



def _cmd_buffeting(args) -> int:
    if args.plot:
        raise UsageError("simulate --buffeting: --plot draws a flutter simulation; write "
                         "the histories with -o instead")
    args.members = 16 if args.members is None else args.members
    args.seed = 0 if args.seed is None else args.seed
    if args.members < 2:
        raise UsageError(f"simulate --buffeting: --members must be at least 2 (a standard "
                         f"error needs two), found {args.members}")
    if args.seed < 0:
        raise UsageError(f"simulate --buffeting: --seed must be >= 0 (numpy's seed), found "
                         f"{args.seed}")
    with checked_outputs({"-o": args.output}, case_inputs(args.case), netcdf=("-o",)):
        warn_if_sweep(args.case, "simulate")
        ds = simulate_buffeting(args.case, args.x, args.y, args.speed, args.duration,
                                members=args.members, seed=args.seed)
        if args.output:
            write_simulation(ds, args.output)
    a = ds.attrs
    for comp in ("u", "v", "theta"):
        if f"variance_{comp}" in a:
            unit = "rad" if comp == "theta" else "m"
            var, se = a[f"variance_{comp}"], a[f"variance_{comp}_standard_error"]
            print(f"RMS {comp:5s}             {var ** 0.5:.5g} {unit} (variance {var:.5g} "
                  f"± {se:.2g}, {args.members} members)")
    print(f"turbulence            {a['turbulence_spectrum']}, synthesised "
          f"{a['frequency_band'][0]:.3g}-{a['frequency_band'][1]:.3g} Hz")
    if args.output:
        print(f"{'output':21s} {Path(args.output).resolve()}")
    return 0
