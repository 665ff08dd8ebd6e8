#!/usr/bin/env python3
"""Compute a turbulent circular-cylinder wake at Re = 3e4 with OpenFOAM (not run by CI).

A 2-D URANS case — a cylinder of D = 1 m in a free stream U = 1 m s-1, ν = U D / 3e4,
k-ω SST with wall functions (``--model sst``) or k-ω SST with the Langtry-Menter γ-Reθt
transition model on a wall-resolved grid (``--model sstlm``: the boundary layer stays
laminar to separation, as on a subcritical cylinder), inlet turbulence intensity 1 %
(νt/ν = 5 at the inlet),
pimpleFoam (PISO mode, adjustable time step at Courant ≤ ``--max-co``) on the O-grid of
``scripts/openfoam_wake.py`` (its mesh code, imported) — runs it, and writes:

- ``WORKDIR/<name>/postProcessing/snapshots/<t>/grid_U.xy``: OpenFOAM's samples of the
  instantaneous U on a regular cloud (0.1 D, x = 2…25 D, y = −5…5 D) every
  ``--sample-interval`` over the averaging window;
- ``WORKDIR/<name>_series.nc``: those samples as one netCDF time series (u, v [m s-1] on
  (time, y, x), x, y [m], time [s]), the input of
  ``wakeflutter field import SERIES --time-mean``;
- the force coefficients (``postProcessing/forceCoeffs1``) and y+ (log of ``yPlus``).

Run (the data in data/ were made with these; see data/README.md for wall times):

    python scripts/openfoam_turbulent_wake.py --name fine --end-time 480
    python scripts/openfoam_turbulent_wake.py --name coarse --coarsen 2 --end-time 480

(the shipped run went to t = 150 first and was continued with ``--continue-to 480``,
which restarts from the latest written time with its old-time fields). ``--model sstlm``
is the transition-model variant compared in data/README.md.

``--smoke`` runs a few time units to measure the cost. Needs Debian's ``openfoam``
package (``scripts/install_openfoam.sh``).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from openfoam_wake import (  # noqa: E402
    BASHRC,
    HEADER,
    block_mesh_dict,
    collect_series,
    run,
    snapshots_dict,
)

RE = 3.0e4
NU = 1.0 / RE                      # U = D = 1
INTENSITY = 0.01                   # inlet turbulence intensity
VISCOSITY_RATIO = 5.0              # inlet νt / ν
K_IN = 1.5 * INTENSITY**2
OMEGA_IN = K_IN / (VISCOSITY_RATIO * NU)
#: the fine grid's cells (the O-grid of openfoam_wake.py, a little coarser than its Re = 100
#: mesh so that the run fits an hour on one core): along a side of the inner square,
#: radially, upstream, downstream, above and below
MESH = {"nt": 32, "nr": 30, "nx0": 20, "nx2": 190, "ny0": 20}
#: ``--model sstlm`` (Langtry-Menter transition, a resolved wall): 50 cells radially, the
#: last 600 times the first (first cell 3.1e-4 D: y+ < 1 at Re = 3e4)
MESH_LM = dict(MESH, nr=50)
RADIAL_LM = 600.0
#: the Langtry-Menter inlet transition-onset momentum-thickness Reynolds number for the
#: inlet intensity Tu [%] <= 1.3: 1173.51 - 589.428 Tu + 0.2196 / Tu^2
RETHETAT_IN = 1173.51 - 589.428 * (100 * INTENSITY) + 0.2196 / (100 * INTENSITY) ** 2


def control_dict(end_time: float, average_from: float, sample_interval: float,
                 max_co: float) -> str:
    return HEADER.format(cls="dictionary", obj="controlDict") + f"""
application pimpleFoam;
startFrom latestTime;
startTime 0;
stopAt endTime;
endTime {end_time:g};
deltaT 0.002;
writeControl adjustableRunTime;
writeInterval 50;
purgeWrite 2;
writeFormat binary;
writePrecision 8;
timeFormat general;
timePrecision 8;
runTimeModifiable false;
adjustTimeStep yes;
maxCo {max_co:g};
maxDeltaT 0.05;
functions
{{
    fieldAverage1
    {{
        type fieldAverage;
        libs ("libfieldFunctionObjects.so");
        timeStart {average_from:g};
        writeControl writeTime;
        fields ( U {{ mean on; prime2Mean on; base time; }} );
    }}
    forceCoeffs1
    {{
        type forceCoeffs;
        libs ("libforces.so");
        writeControl timeStep;
        writeInterval 1;
        patches (cylinder);
        rho rhoInf;
        rhoInf 1;
        liftDir (0 1 0);
        dragDir (1 0 0);
        CofR (0 0 0);
        pitchAxis (0 0 1);
        magUInf 1;
        lRef 1;
        Aref 1;
    }}
    yPlus1
    {{
        type yPlus;
        libs ("libfieldFunctionObjects.so");
        writeControl writeTime;
    }}
    #include "snapshots"
}}
"""


FV_SCHEMES = HEADER.format(cls="dictionary", obj="fvSchemes") + """
ddtSchemes { default backward; }
gradSchemes { default Gauss linear; grad(U) cellLimited Gauss linear 1; }
divSchemes
{
    default none;
    div(phi,U) Gauss linearUpwind grad(U);
    div(phi,k) Gauss limitedLinear 1;
    div(phi,omega) Gauss limitedLinear 1;
    div(phi,gammaInt) Gauss limitedLinear 1;
    div(phi,ReThetat) Gauss limitedLinear 1;
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}
laplacianSchemes { default Gauss linear limited 0.5; }
interpolationSchemes { default linear; }
snGradSchemes { default limited 0.5; }
wallDist { method meshWave; }
"""

FV_SOLUTION = HEADER.format(cls="dictionary", obj="fvSolution") + """
solvers
{
    p { solver GAMG; smoother GaussSeidel; tolerance 1e-6; relTol 0.01; }
    pFinal { $p; relTol 0; }
    "(U|k|omega|gammaInt|ReThetat)"
    { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-8; relTol 0.1; }
    "(U|k|omega|gammaInt|ReThetat)Final" { $U; relTol 0; }
}
PIMPLE { nOuterCorrectors 1; nCorrectors 2; nNonOrthogonalCorrectors 1; }
"""

BC_COMMON = """    top { type symmetryPlane; }
    bottom { type symmetryPlane; }
    frontAndBack { type empty; }
"""


def scalar_field(name: str, dims: str, value: float, inlet: str, outlet: str,
                 wall: str) -> str:
    return HEADER.format(cls="volScalarField", obj=name) + f"""
dimensions {dims};
internalField uniform {value:.8g};
boundaryField
{{
    inlet {{ {inlet} }}
    outlet {{ {outlet} }}
    cylinder {{ {wall} }}
""" + BC_COMMON + "}\n"


def write_case(case: Path, mesh: str, end_time: float, average_from: float,
               sample_interval: float, max_co: float, model: str = "sst") -> None:
    for d in ("system", "constant", "0"):
        (case / d).mkdir(parents=True, exist_ok=True)
    (case / "system" / "blockMeshDict").write_text(mesh)
    (case / "system" / "controlDict").write_text(
        control_dict(end_time, average_from, sample_interval, max_co))
    (case / "system" / "snapshots").write_text(snapshots_dict(average_from, sample_interval))
    (case / "system" / "fvSchemes").write_text(FV_SCHEMES)
    (case / "system" / "fvSolution").write_text(FV_SOLUTION)
    (case / "constant" / "transportProperties").write_text(
        HEADER.format(cls="dictionary", obj="transportProperties") +
        f"transportModel Newtonian;\nnu {NU:.10g};\n")
    (case / "constant" / "turbulenceProperties").write_text(
        HEADER.format(cls="dictionary", obj="turbulenceProperties") +
        "simulationType RAS;\nRAS\n{\n    RASModel "
        + ("kOmegaSSTLM" if model == "sstlm" else "kOmegaSST") + ";\n    turbulence on;\n"
        "    printCoeffs on;\n}\n")
    (case / "0" / "U").write_text(
        HEADER.format(cls="volVectorField", obj="U") + """
dimensions [0 1 -1 0 0 0 0];
internalField uniform (1 0.05 0);
boundaryField
{
    inlet { type fixedValue; value uniform (1 0 0); }
    outlet { type inletOutlet; inletValue uniform (0 0 0); value uniform (1 0 0); }
    cylinder { type noSlip; }
""" + BC_COMMON + "}\n")
    (case / "0" / "p").write_text(scalar_field(
        "p", "[0 2 -2 0 0 0 0]", 0.0, "type zeroGradient;",
        "type fixedValue; value uniform 0;", "type zeroGradient;"))
    (case / "0" / "k").write_text(scalar_field(
        "k", "[0 2 -2 0 0 0 0]", K_IN, f"type fixedValue; value uniform {K_IN:.8g};",
        f"type inletOutlet; inletValue uniform {K_IN:.8g}; value uniform {K_IN:.8g};",
        "type fixedValue; value uniform 0;" if model == "sstlm" else
        f"type kqRWallFunction; value uniform {K_IN:.8g};"))
    (case / "0" / "omega").write_text(scalar_field(
        "omega", "[0 0 -1 0 0 0 0]", OMEGA_IN,
        f"type fixedValue; value uniform {OMEGA_IN:.8g};",
        f"type inletOutlet; inletValue uniform {OMEGA_IN:.8g}; "
        f"value uniform {OMEGA_IN:.8g};",
        f"type omegaWallFunction; value uniform {OMEGA_IN:.8g};"))
    (case / "0" / "nut").write_text(scalar_field(
        "nut", "[0 2 -1 0 0 0 0]", 0.0, "type calculated; value uniform 0;",
        "type calculated; value uniform 0;",
        "type nutLowReWallFunction; value uniform 0;" if model == "sstlm" else
        "type nutkWallFunction; value uniform 0;"))
    if model == "sstlm":
        for name, value in (("gammaInt", 1.0), ("ReThetat", RETHETAT_IN)):
            (case / "0" / name).write_text(scalar_field(
                name, "[0 0 0 0 0 0 0]", value, f"type fixedValue; value uniform {value:.8g};",
                "type zeroGradient;", "type zeroGradient;"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", default="fine")
    ap.add_argument("--coarsen", type=int, default=1,
                    help="divide the cells in each direction by this (2: the coarse grid)")
    ap.add_argument("--end-time", type=float, default=150.0)
    ap.add_argument("--average-from", type=float, default=40.0)
    ap.add_argument("--sample-interval", type=float, default=0.2)
    ap.add_argument("--max-co", type=float, default=1.0)
    ap.add_argument("--model", choices=("sst", "sstlm"), default="sst",
                    help="kOmegaSST with wall functions, or kOmegaSSTLM (Langtry-Menter "
                         "transition) on a wall-resolved grid")
    ap.add_argument("--smoke", action="store_true",
                    help="a few time units only, no samples: the cost per time unit")
    ap.add_argument("--continue-to", type=float, metavar="T",
                    help="continue an existing run of --name from its latest time to T "
                         "(its controlDict's endTime set to T), then write the series")
    ap.add_argument("--collect-only", action="store_true",
                    help="only write the series of an existing run")
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/wakeflutter-openfoam"))
    args = ap.parse_args()
    if not Path(BASHRC).exists():
        sys.exit("OpenFOAM not found; run scripts/install_openfoam.sh first")
    case = args.workdir / args.name
    if args.continue_to is not None:
        control = case / "system" / "controlDict"
        if not control.exists():
            sys.exit(f"--continue-to: no run at {case}")
        lines = [f"endTime {args.continue_to:g};" if ln.startswith("endTime ") else ln
                 for ln in control.read_text().splitlines()]
        control.write_text("\n".join(lines) + "\n")
        t0 = time.time()
        run(case, "pimpleFoam")
        print(f"pimpleFoam: {time.time() - t0:.0f} s wall to t = {args.continue_to:g}",
              flush=True)
    elif not args.collect_only:
        if case.exists():
            shutil.rmtree(case)
        c = args.coarsen
        cells = MESH_LM if args.model == "sstlm" else MESH
        mesh = block_mesh_dict(**{k: -(-n // c) for k, n in cells.items()},
                               **({"radial": RADIAL_LM} if args.model == "sstlm" else {}))
        end, start = (args.end_time, args.average_from)
        if args.smoke:
            end, start = 4.0, 2.0
        write_case(case, mesh, end, start, args.sample_interval, args.max_co, args.model)
        run(case, "blockMesh")
        run(case, "checkMesh")
        t0 = time.time()
        run(case, "pimpleFoam")
        print(f"pimpleFoam: {time.time() - t0:.0f} s wall for t = 0 .. {end:g}", flush=True)
    n = collect_series(case, args.workdir / f"{args.name}_series.nc", args.sample_interval,
                       "Instantaneous U of a 2-D URANS cylinder wake at Re = 3e4",
                       "OpenFOAM v1912 pimpleFoam, "
                       + ("k-omega SST-LM (Langtry-Menter transition)" if args.model == "sstlm"
                          else "k-omega SST") + ", scripts/openfoam_turbulent_wake.py")
    print(f"wrote {args.workdir / f'{args.name}_series.nc'} ({n} snapshots)")


if __name__ == "__main__":
    main()
