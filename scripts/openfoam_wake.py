#!/usr/bin/env python3
"""Regenerate the OpenFOAM cylinder wake at Re = 100 in data/ (not run by CI or the tests).

Writes a 2-D laminar case — a cylinder of D = 1 m in a free stream U = 1 m s-1 at
Re = U D / ν = 100, O-grid from blockMesh, pimpleFoam with a fieldAverage of U and a
sample of U every 0.2 D/U over the averaging window — runs it, and exports:

- ``data/openfoam_cylinder_re100/sample_UMean.csv``: OpenFOAM's own CSV sample of
  fieldAverage's UMean on a regular cloud of points (columns x,y,z,UMean_0,UMean_1,
  UMean_2); the readers' test data;
- ``data/openfoam_cylinder_re100/case/``: the case's ASCII cell-centre field ``C`` and
  ``UMean`` in the last time folder, readable as an OpenFOAM case folder;
- ``WORKDIR/cylinder_re100_series.nc``: the sampled snapshots (174 MB, not kept);
- ``data/cylinder_wake_re100.nc`` (and its copy in the package): the default case's wake,
  the snapshots' mean over **whole shedding periods** (``field import --time-mean
  --whole-periods`` on x = 2…25, y = −4…4 D) with the two half-window means, the rms and
  the Strouhal number (the spectra are left out to keep the file small).

Needs Debian's ``openfoam`` package (``scripts/install_openfoam.sh``). Run:

    python scripts/openfoam_wake.py [--end-time 340] [--average-from 70] [--workdir DIR]
                                    [--snapshots 0.2] [--data-dir DIR]
    python scripts/openfoam_wake.py --from-series WORKDIR/cylinder_re100_series.nc

(the second form redoes only the default wake's import from a kept series). The data in
data/ were made with the defaults; about an hour on one core.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
BASHRC = "/usr/share/openfoam/etc/bashrc"

R, S, XU, XD, H = 0.5, 2.0, -6.0, 30.0, 10.0
NT, NR = 40, 30            # cells along a square side / radially in the O-grid
NX0, NX2, NY0 = 20, 233, 24
NU = 0.01                  # Re = 100

#: the sampling cloud [D]: x = 2…25, y = −5…5 at 0.1 D
SAMPLE_X = np.round(np.arange(2.0, 25.0 + 1e-9, 0.1), 6)
SAMPLE_Y = np.round(np.arange(-5.0, 5.0 + 1e-9, 0.1), 6)
HEADER = """FoamFile
{{
    version 2.0;
    format ascii;
    class {cls};
    object {obj};
}}
"""


def block_mesh_dict(nt: int = NT, nr: int = NR, nx0: int = NX0, nx2: int = NX2,
                    ny0: int = NY0, radial: float = 8.0) -> str:
    """The O-grid blockMeshDict: ``nt`` cells along a side of the inner square, ``nr``
    radially (first/last cell ``radial``), ``nx0`` upstream, ``nx2`` downstream, ``ny0``
    above and below; the defaults are the Re = 100 mesh of data/."""
    xs = [XU, -S, S, XD]
    ys = [-H, -S, S, H]
    pts = []
    gidx = {}
    for i, x in enumerate(xs):
        for j, y in enumerate(ys):
            gidx[i, j] = len(pts)
            pts.append((x, y))
    c = R / math.sqrt(2)
    circle = [(c, -c), (c, c), (-c, c), (-c, -c)]
    cidx = []
    for p in circle:
        cidx.append(len(pts))
        pts.append(p)
    n = len(pts)
    verts = [f"    ({x:.10g} {y:.10g} 0)" for x, y in pts] + \
            [f"    ({x:.10g} {y:.10g} 1)" for x, y in pts]
    q0, q1, q2, q3 = gidx[2, 1], gidx[2, 2], gidx[1, 2], gidx[1, 1]
    c0, c1, c2, c3 = cidx

    def hexa(a, b, cc, d, cells, grading):
        return (f"    hex ({a} {b} {cc} {d} {a + n} {b + n} {cc + n} {d + n}) "
                f"({cells[0]} {cells[1]} 1) simpleGrading ({grading[0]} {grading[1]} 1)")

    blocks = []
    for a, b, cc, d in ((c0, q0, q1, c1), (c1, q1, q2, c2), (c2, q2, q3, c3), (c3, q3, q0, c0)):
        blocks.append(hexa(a, b, cc, d, (nr, nt), (radial, 1)))
    nx = [nx0, nt, nx2]
    ny = [ny0, nt, ny0]
    gx = [0.25, 1, 1]
    gy = [0.25, 1, 4]
    for i in range(3):
        for j in range(3):
            if (i, j) == (1, 1):
                continue
            blocks.append(hexa(gidx[i, j], gidx[i + 1, j], gidx[i + 1, j + 1], gidx[i, j + 1],
                               (nx[i], ny[j]), (gx[i], gy[j])))
    arcs = []
    for (a, b), (mx, my) in (((c0, c1), (R, 0)), ((c1, c2), (0, R)), ((c2, c3), (-R, 0)),
                             ((c3, c0), (0, -R))):
        arcs.append(f"    arc {a} {b} ({mx} {my} 0)")
        arcs.append(f"    arc {a + n} {b + n} ({mx} {my} 1)")

    def face(a, b):
        return f"            ({a} {b} {b + n} {a + n})"

    inlet = [face(gidx[0, j + 1], gidx[0, j]) for j in range(3)]
    outlet = [face(gidx[3, j], gidx[3, j + 1]) for j in range(3)]
    top = [face(gidx[i + 1, 3], gidx[i, 3]) for i in range(3)]
    bottom = [face(gidx[i, 0], gidx[i + 1, 0]) for i in range(3)]
    cyl = [face(c1, c0), face(c2, c1), face(c3, c2), face(c0, c3)]

    def patch(name, typ, faces):
        return f"    {name}\n    {{\n        type {typ};\n        faces\n        (\n" + \
            "\n".join(faces) + "\n        );\n    }"

    return (HEADER.format(cls="dictionary", obj="blockMeshDict") + "convertToMeters 1;\n"
            "vertices\n(\n" + "\n".join(verts) + "\n);\nblocks\n(\n" + "\n".join(blocks) +
            "\n);\nedges\n(\n" + "\n".join(arcs) + "\n);\nboundary\n(\n" +
            "\n".join([patch("inlet", "patch", inlet), patch("outlet", "patch", outlet),
                       patch("top", "symmetryPlane", top),
                       patch("bottom", "symmetryPlane", bottom),
                       patch("cylinder", "wall", cyl)]) +
            "\n);\ndefaultPatch\n{\n    name frontAndBack;\n    type empty;\n}\n")


def sample_points() -> list[tuple[float, float]]:
    pts = []
    for j in range(81):
        y = -4.0 + 0.1 * j
        for i in range(231):
            x = 2.0 + 0.1 * i
            pts.append((x, y))
    return pts


def snapshots_dict(average_from: float, sample_interval: float) -> str:
    pts = "\n".join(f"            ({x:.4f} {y:.4f} 0.5)" for y in SAMPLE_Y for x in SAMPLE_X)
    return f"""snapshots
{{
    type sets;
    libs ("libsampling.so");
    timeStart {average_from:g};
    writeControl adjustableRunTime;
    writeInterval {sample_interval:g};
    interpolationScheme cellPoint;
    setFormat raw;
    fields (U);
    sets
    (
        grid
        {{
            type cloud;
            axis xyz;
            points
            (
{pts}
            );
        }}
    );
}}
"""


def collect_series(case: Path, out: Path, interval: float, title: str, source: str) -> int:
    """The sampled snapshots of ``case`` as one netCDF time series at ``out``."""
    import pandas as pd
    import xarray as xr

    folders = sorted(((float(p.name), p) for p in (case / "postProcessing" / "snapshots")
                      .iterdir() if p.is_dir()), key=lambda t: t[0])
    # the function object also fires on the step before timeStart: keep the uniform samples
    steps = np.array([t for t, _ in folders]) / interval
    folders = [f for f, s in zip(folders, steps, strict=True) if abs(s - round(s)) < 1e-3]
    nx, ny = SAMPLE_X.size, SAMPLE_Y.size
    times, us, vs = [], [], []
    for t, folder in folders:
        f = folder / "grid_U.xy"
        if not f.exists():
            continue
        a = pd.read_csv(f, sep=r"\s+", header=None, comment="#").to_numpy()
        if a.shape[0] != nx * ny:
            sys.exit(f"{f}: expected {nx * ny} sample points, found {a.shape[0]}")
        i = np.rint((a[:, 0] - SAMPLE_X[0]) / 0.1).astype(int)
        j = np.rint((a[:, 1] - SAMPLE_Y[0]) / 0.1).astype(int)
        u = np.full((ny, nx), np.nan, np.float32)
        v = np.full((ny, nx), np.nan, np.float32)
        u[j, i] = a[:, 3]
        v[j, i] = a[:, 4]
        times.append(t)
        us.append(u)
        vs.append(v)
    ds = xr.Dataset(
        {"u": (("time", "y", "x"), np.stack(us), {"units": "m s-1",
                                                   "long_name": "x velocity"}),
         "v": (("time", "y", "x"), np.stack(vs), {"units": "m s-1",
                                                   "long_name": "y velocity"})},
        coords={"time": ("time", np.asarray(times), {"units": "s"}),
                "y": ("y", SAMPLE_Y, {"units": "m"}), "x": ("x", SAMPLE_X, {"units": "m"})},
        attrs={"title": title, "source": source,
               "comment": "cylinder of D = 1 m at the origin, U = 1 m/s along +x"})
    enc = {k: {"zlib": True, "complevel": 1} for k in ("u", "v")}
    ds.to_netcdf(out, encoding=enc)
    return len(times)


def write_case(case: Path, end_time: float, average_from: float,
               snapshots: float | None = None) -> None:
    (case / "system").mkdir(parents=True, exist_ok=True)
    (case / "constant").mkdir(exist_ok=True)
    (case / "0").mkdir(exist_ok=True)
    (case / "system" / "blockMeshDict").write_text(block_mesh_dict())
    include = '    #include "snapshots"\n' if snapshots else ""
    (case / "system" / "controlDict").write_text(
        HEADER.format(cls="dictionary", obj="controlDict") + f"""
application pimpleFoam;
startFrom startTime;
startTime 0;
stopAt endTime;
endTime {end_time};
deltaT 0.005;
writeControl adjustableRunTime;
writeInterval {end_time};
purgeWrite 0;
writeFormat ascii;
writePrecision 8;
timeFormat general;
runTimeModifiable false;
adjustTimeStep yes;
maxCo 0.8;
functions
{{
    fieldAverage1
    {{
        type fieldAverage;
        libs ("libfieldFunctionObjects.so");
        timeStart {average_from};
        writeControl writeTime;
        fields ( U {{ mean on; prime2Mean off; base time; }} );
    }}
{include}}}
""")
    if snapshots:
        (case / "system" / "snapshots").write_text(snapshots_dict(average_from, snapshots))
    (case / "system" / "fvSchemes").write_text(
        HEADER.format(cls="dictionary", obj="fvSchemes") + """
ddtSchemes { default backward; }
gradSchemes { default Gauss linear; }
divSchemes
{
    default none;
    div(phi,U) Gauss linearUpwind grad(U);
    div((nuEff*dev2(T(grad(U))))) Gauss linear;
}
laplacianSchemes { default Gauss linear corrected; }
interpolationSchemes { default linear; }
snGradSchemes { default corrected; }
""")
    (case / "system" / "fvSolution").write_text(
        HEADER.format(cls="dictionary", obj="fvSolution") + """
solvers
{
    p { solver GAMG; smoother GaussSeidel; tolerance 1e-7; relTol 0.01; }
    pFinal { $p; relTol 0; }
    U { solver smoothSolver; smoother symGaussSeidel; tolerance 1e-8; relTol 0.1; }
    UFinal { $U; relTol 0; }
}
PIMPLE { nOuterCorrectors 1; nCorrectors 2; nNonOrthogonalCorrectors 1; }
""")
    pts = "\n".join(f"            ({x:.4f} {y:.4f} 0.5)" for x, y in sample_points())
    (case / "system" / "sampleGrid").write_text(
        HEADER.format(cls="dictionary", obj="sampleGrid") + f"""
type sets;
libs ("libsampling.so");
interpolationScheme cellPoint;
setFormat csv;
fields (UMean);
sets
(
    grid
    {{
        type cloud;
        axis xyz;
        points
        (
{pts}
        );
    }}
);
""")
    (case / "constant" / "transportProperties").write_text(
        HEADER.format(cls="dictionary", obj="transportProperties") +
        f"transportModel Newtonian;\nnu {NU};\n")
    (case / "constant" / "turbulenceProperties").write_text(
        HEADER.format(cls="dictionary", obj="turbulenceProperties") +
        "simulationType laminar;\n")
    bc_common = """    top { type symmetryPlane; }
    bottom { type symmetryPlane; }
    frontAndBack { type empty; }
"""
    (case / "0" / "U").write_text(
        HEADER.format(cls="volVectorField", obj="U") + """
dimensions [0 1 -1 0 0 0 0];
internalField uniform (1 0.05 0);
boundaryField
{
    inlet { type fixedValue; value uniform (1 0 0); }
    outlet { type inletOutlet; inletValue uniform (0 0 0); value uniform (1 0 0); }
    cylinder { type noSlip; }
""" + bc_common + "}\n")
    (case / "0" / "p").write_text(
        HEADER.format(cls="volScalarField", obj="p") + """
dimensions [0 2 -2 0 0 0 0];
internalField uniform 0;
boundaryField
{
    inlet { type zeroGradient; }
    outlet { type fixedValue; value uniform 0; }
    cylinder { type zeroGradient; }
""" + bc_common + "}\n")


def run(case: Path, *cmd: str) -> None:
    log = case / f"log.{cmd[0]}"
    full = f"source {BASHRC} >/dev/null 2>&1; cd '{case}' && " + " ".join(cmd)
    with open(log, "w") as fh:
        proc = subprocess.run(["bash", "-c", full], stdout=fh, stderr=subprocess.STDOUT)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed; see {log}")
    print(f"ran {' '.join(cmd)} (log: {log})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--end-time", type=float, default=340.0)
    ap.add_argument("--average-from", type=float, default=70.0)
    ap.add_argument("--workdir", type=Path, default=Path("/tmp/wakeflutter-openfoam"))
    ap.add_argument("--data-dir", type=Path, default=ROOT / "data",
                    help="where to write the exported data (default data/)")
    ap.add_argument("--snapshots", type=float, metavar="DT", default=0.2,
                    help="sample U every DT [D/U] over the averaging window on the 0.1 D "
                         "cloud into WORKDIR/cylinder_re100_series.nc, the source of the "
                         "default wake (default 0.2)")
    ap.add_argument("--from-series", type=Path, metavar="SERIES",
                    help="skip OpenFOAM: write only the default wake (data/"
                         "cylinder_wake_re100.nc and the package's copy) from this series")
    args = ap.parse_args()
    if args.from_series is not None:
        default_wake(args.from_series, args.data_dir, (args.average_from, args.end_time))
        return
    if not Path(BASHRC).exists():
        sys.exit("OpenFOAM not found; run scripts/install_openfoam.sh first")
    case = args.workdir / "cylinder_re100"
    if case.exists():
        shutil.rmtree(case)
    write_case(case, args.end_time, args.average_from, args.snapshots)
    run(case, "blockMesh")
    run(case, "checkMesh")
    run(case, "pimpleFoam")
    run(case, "postProcess", "-func", "writeCellCentres", "-latestTime")
    run(case, "postProcess", "-func", "sampleGrid", "-latestTime")
    series = args.workdir / "cylinder_re100_series.nc"
    n = collect_series(case, series, args.snapshots,
                       "Instantaneous U of a 2-D laminar cylinder wake at Re = 100",
                       "OpenFOAM v1912 pimpleFoam, laminar, scripts/openfoam_wake.py")
    print(f"wrote {series} ({n} snapshots)")
    export(case, args)
    default_wake(series, args.data_dir, (args.average_from, args.end_time))


#: what the default wake keeps of the statistics (no spectra: the package stays small)
DEFAULT_VARIABLES = ("phi_x", "phi_y", "phi_x_half1", "phi_y_half1", "phi_x_half2",
                     "phi_y_half2", "rms_u", "rms_v", "strouhal_number")


def default_wake(series: Path, data_dir: Path, time_range: tuple[float, float]) -> None:
    """The default case's wake: the series' mean over whole shedding periods within
    ``time_range`` [D/U] on x = 2…25, y = −4…4 D, written to ``data_dir`` and (when that
    is data/) to the package."""
    import tempfile

    sys.path.insert(0, str(ROOT / "src"))
    sys.path.insert(0, str(ROOT / "scripts"))
    import wakeflutter as wf
    from turbulent_wake_data import decimated_series
    from wakeflutter.io.statistics import import_sequence, statistics_info

    with tempfile.TemporaryDirectory() as tmp:
        cropped = decimated_series(series, Path(tmp) / "series.nc", time_range=time_range,
                                   step=1)
        ds = import_sequence(cropped, None, diameter=1.0, reference_speed=1.0,
                             whole_periods=True, segment_length=256,
                             max_reduced_frequency=0.6)
    t0, t1 = (float(t) for t in ds.attrs["statistics_time_range"])
    dt = float(ds.attrs["statistics_sampling_interval_reduced"])
    ds = ds[[v for v in DEFAULT_VARIABLES if v in ds]]
    ds = ds.drop_vars([c for c in ds.coords if c not in ("x", "y")])
    ds.attrs["title"] = "Mean wake of a circular cylinder, Re = 100, OpenFOAM pimpleFoam 2-D"
    ds.attrs["source"] = (
        f"OpenFOAM v1912 pimpleFoam, laminar, Re = 100: mean of "
        f"{int(ds.attrs['statistics_snapshots'])} snapshots of U every {dt:.3g} D/U, "
        f"t = {t0:.6g} .. {t1:.6g} D/U, {int(ds.attrs['statistics_whole_periods'])} whole "
        "shedding periods; scripts/openfoam_wake.py")
    ds.attrs["comment"] = ("psd_*, csd_* and coherence_v are left out (the file's size); "
                           "the statistics_* attributes describe the spectra the Strouhal "
                           "number was found from")
    data_dir.mkdir(parents=True, exist_ok=True)
    out = data_dir / "cylinder_wake_re100.nc"
    wf.write_field(ds, out)
    print(f"wrote {out}")
    if data_dir.resolve() == (ROOT / "data").resolve():
        builtin = ROOT / "src" / "wakeflutter" / "cases" / out.name
        shutil.copyfile(out, builtin)
        print(f"wrote {builtin}")
    print("\n".join(statistics_info(ds)))


def export(case: Path, args) -> None:
    times = sorted((float(p.name), p) for p in case.iterdir()
                   if p.is_dir() and p.name.replace(".", "").isdigit() and p.name != "0")
    last = times[-1][1]
    out = args.data_dir / "openfoam_cylinder_re100"
    if out.exists():
        shutil.rmtree(out)
    (out / "case" / last.name).mkdir(parents=True)
    for name in ("C", "UMean"):
        shutil.copy(last / name, out / "case" / last.name / name)
    (out / "case" / "system").mkdir()
    for name in ("controlDict", "blockMeshDict", "fvSchemes", "fvSolution"):
        shutil.copy(case / "system" / name, out / "case" / "system" / name)
    csvs = sorted((case / "postProcessing" / "sampleGrid").rglob("*.csv"))
    if not csvs:
        sys.exit("no CSV sample written")
    shutil.copy(csvs[-1], out / "sample_UMean.csv")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
