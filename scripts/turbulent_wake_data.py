#!/usr/bin/env python3
"""The turbulent (Re = 3e4, 2-D URANS) cylinder wake of data/ from the OpenFOAM runs of
``scripts/openfoam_turbulent_wake.py``, and the numbers of data/README.md.

    python scripts/turbulent_wake_data.py --fine WORK/fine --coarse WORK/coarse [--json OUT]

Reads ``WORK/<name>_series.nc`` (0.1 D samples) and the force coefficients of each run,
keeps every second node (0.2 D) on x = 2…25 D, y = −4…4 D, imports that series with
``wakeflutter.import_sequence`` (the Python form of ``wakeflutter field import SERIES
--time-mean --diameter 1 --reference-speed 1 --segment-length 256
--max-reduced-frequency 0.6 --single-precision``) into
``data/cylinder_wake_urans_re3e4.nc`` (and the built-in copy, the mean fields only),
and prints/writes the convergence numbers: centreline deficit and half-width at several
x, St, Cd, for the full window, its two halves and the coarse grid.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import wakeflutter as wf  # noqa: E402
from wakeflutter.io.cf import history_line  # noqa: E402
from wakeflutter.io.statistics import import_sequence, statistics_info  # noqa: E402

NAME = "cylinder_wake_urans_re3e4.nc"
#: the decimated raw series kept in data/ so that the import is reproducible in a test
SAMPLE = "openfoam_cylinder_re3e4/series_1D.nc"
STATIONS = (3.0, 5.0, 10.0, 15.0, 20.0, 25.0)
SEGMENT = 256
MAX_FREQUENCY = 0.6
#: the mean-field variables the built-in copy keeps (no spectra: the package stays small)
MEAN_VARIABLES = ("phi_x", "phi_y", "phi_x_half1", "phi_y_half1", "phi_x_half2",
                  "phi_y_half2", "rms_u", "rms_v", "strouhal_number")
#: the averaging windows' starts [D/U] and the smoothings σ of φ tried for the map's
#: [map] field_confidence (the shipped choice is documented in data/README.md)
#: (start, end) [D/U] of the other windows tried (None: the run's end); the first row of
#: the table is the whole window at each smoothing
STUDY_WINDOWS = ((70.0, None), (40.0, 150.0))
STUDY_SMOOTHINGS = (0.0, 0.001, 0.002, 0.005)


def decimated_series(series: Path, out: Path, *, time_range=None, step: int = 2) -> Path:
    """Every ``step``-th node of the 0.1 D series on x = 2…25, y = −4…4 D (the laminar
    study, ``scripts/laminar_wake_confidence.py``, keeps every node: ``step = 1``)."""
    with xr.open_dataset(series) as ds:
        sub = ds.sel(x=slice(1.99, 25.01), y=slice(-4.01, 4.01)).isel(
            x=slice(None, None, step), y=slice(None, None, step))
        if time_range is not None:
            sub = sub.sel(time=slice(*time_range))
        sub = sub.load()
    sub.to_netcdf(out)
    return out


#: how each RAS model of scripts/openfoam_turbulent_wake.py is described in the file
MODEL_DESCRIPTIONS = {
    "kOmegaSST": ("k-omega SST", "k-omega SST with wall functions"),
    "kOmegaSSTLM": ("k-omega SST-LM", "k-omega SST with the Langtry-Menter gamma-ReThetat "
                                      "transition model on a wall-resolved grid (y+ < 2)"),
}


def turbulence_model(case: Path) -> str:
    """The RAS model a run's ``constant/turbulenceProperties`` names."""
    for line in (case / "constant" / "turbulenceProperties").read_text().splitlines():
        words = line.replace(";", " ").split()
        if words[:1] == ["RASModel"]:
            return words[1]
    raise SystemExit(f"{case}: no RASModel in constant/turbulenceProperties")


def forces(case: Path, t0: float, t1: float) -> dict:
    """Mean Cd, rms Cl and the lift's Strouhal number over t0…t1 (resampled uniformly)."""
    # a restarted run writes a folder per start time: join them, a later start superseding
    files = sorted((case / "postProcessing" / "forceCoeffs1").glob("*/coefficient.dat"),
                   key=lambda f: float(f.parent.name))
    parts = [np.loadtxt(f, comments="#", ndmin=2) for f in files]
    a = np.concatenate([q[q[:, 0] < (parts[k + 1][0, 0] if k + 1 < len(parts) else np.inf)]
                        for k, q in enumerate(parts)])
    t, cd, cl = a[:, 0], a[:, 1], a[:, 3]
    keep = (t >= t0) & (t <= t1)
    t, cd, cl = t[keep], cd[keep], cl[keep]
    dt = float(np.median(np.diff(t)))
    tu = np.arange(t[0], t[-1], dt)
    clu = np.interp(tu, t, cl) - np.interp(tu, t, cl).mean()
    spec = np.abs(np.fft.rfft(clu * np.hanning(clu.size)))**2
    freq = np.fft.rfftfreq(clu.size, dt)
    k = int(np.argmax(spec[1:])) + 1
    # parabola through log power at the peak bin and its neighbours
    lp = np.log(spec[k - 1:k + 2])
    shift = 0.5 * (lp[0] - lp[2]) / (lp[0] - 2 * lp[1] + lp[2])
    st = float(freq[k] + shift * (freq[1] - freq[0]))
    cdu = np.interp(tu, t, cd)
    return {"cd": float(cdu.mean()), "cl_rms": float(clu.std()), "st_lift": st,
            "t0": float(t[0]), "t1": float(t[-1])}


def axis_profiles(ds: xr.Dataset, vx="phi_x") -> dict:
    """Centreline deficit (1 − φx at the wake axis, y = 0), the deficit relative to the
    profile's edges (mean φx at |y| = 4 D) and the half-width b at half that deficit
    (mean of the two sides) at each station."""
    out = {}
    y = ds.y.values
    for xs in STATIONS:
        p = ds[vx].sel(x=xs, method="nearest").values
        edge = 0.5 * (p[0] + p[-1])
        j0 = int(np.argmin(np.abs(y)))
        d0 = edge - p[j0]
        half = []
        for side in (slice(j0, None), slice(j0, None, -1)):
            ys, w = np.abs(y[side]), edge - p[side]
            k = int(np.argmax(w < 0.5 * d0))
            half.append(float(np.interp(0.5 * d0, [w[k], w[k - 1]], [ys[k], ys[k - 1]])))
        out[f"{xs:g}"] = {"deficit": float(1.0 - p[j0]), "edge_deficit": float(d0),
                          "half_width": float(np.mean(half)), "edge_phi_x": float(edge)}
    return out


def gaussian(cd: float, x_origin: float = 0.0) -> dict:
    """The Gaussian (Schlichting) model's centreline deficit and half-width."""
    out = {}
    for xs in STATIONS:
        s = xs - x_origin
        out[f"{xs:g}"] = {"deficit": float(np.sqrt(cd / s)), "half_width": float(0.25 *
                                                                               np.sqrt(cd * s))}
    return out


def fit_gaussian(ds: xr.Dataset, x_min: float = 6.0):
    """Least-squares (CD, virtual origin) of the Gaussian model to φx for x ≥ x_min D."""
    from scipy.optimize import least_squares

    from wakeflutter.core.fields import GaussianWake

    sub = ds.sel(x=slice(x_min, None))
    gx, gy = np.meshgrid(sub.x.values, sub.y.values)
    target = sub.phi_x.values

    def resid(p):
        r = GaussianWake(p[0], p[1]).evaluate(gx, gy)["phi_x"] - target
        return np.nan_to_num(r.ravel(), nan=1.0)

    sol = least_squares(resid, [1.0, 0.0], bounds=([0.05, -20.0], [5.0, x_min - 0.5]))
    rms = float(np.sqrt(np.mean(resid(sol.x)**2)))
    return float(sol.x[0]), float(sol.x[1]), rms


def strouhal(ds: xr.Dataset) -> float:
    line = next(s for s in statistics_info(ds) if s.startswith("strouhal"))
    return float(line.split("St = ")[1].split()[0])


def halves(ds: xr.Dataset) -> list[xr.Dataset]:
    return [ds.assign(phi_x=ds[f"phi_x_half{k}"], phi_y=ds[f"phi_y_half{k}"]) for k in (1, 2)]


#: the turbulent study's positions: every second one of the ``turbulent`` case's grid
STUDY_GRID = {"x": {"start": 4.0, "stop": 24.0, "num": 41},
              "y": {"start": -3.5, "stop": 3.5, "num": 29}}


def confidence_study(plan, builtin: str = "turbulent", grid: dict | None = STUDY_GRID) -> dict:
    """For each (label, field file, smoothing σ, confidence) of ``plan``, the map of the
    built-in case ``builtin`` on ``grid`` (``[map] x``, ``y``; None: the case's own):
    unstable share, lowest onset and, with ``confidence``, the share of positions
    ``[map] field_confidence`` flags."""
    import tomllib

    from wakeflutter.case import default_case_path
    from wakeflutter.maps import stability_map, summarize

    base = tomllib.loads(default_case_path(builtin).read_text())
    out = {}
    for label, path, sigma, confidence in plan:
        data = json.loads(json.dumps(base))
        data["field"] = {"file": str(path), **({"smoothing": sigma} if sigma else {})}
        data["map"].update(field_confidence=confidence, **(grid or {}))
        s = summarize(stability_map(data))
        low = s["lowest_critical_speed"] or {}
        row = {"unstable_pct": 100 * s["fraction_unstable"], "lowest": low.get("speed"),
               "at": [low.get("x"), low.get("y")], "kind": low.get("instability")}
        if confidence:
            fc = s["field_confidence"]
            row.update(flagged_pct=100 * (s["positions"] - fc["converged"]) / s["positions"],
                       kind_changed=fc["kind_changed"],
                       speed_changed=fc["critical_speed_changed"])
        out[f"{label}, sigma = {sigma:g}"] = row
        print(label, sigma, row, flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fine", type=Path, required=True, help="the fine run's case folder")
    ap.add_argument("--coarse", type=Path, help="the coarse run's case folder")
    ap.add_argument("--average-from", type=float, default=40.0)
    ap.add_argument("--end-time", type=float, default=150.0)
    ap.add_argument("--json", type=Path, help="write the numbers here")
    ap.add_argument("--segment-length", type=int, default=SEGMENT)
    ap.add_argument("--study", action="store_true",
                    help="also the field-confidence study of windows and smoothings")
    ap.add_argument("--data-dir", type=Path, default=ROOT / "data")
    ap.add_argument("--forces-only", action="store_true",
                    help="only print each run's model, mean CD, rms CL and lift St over the "
                         "window (e.g. to compare turbulence models); writes nothing")
    args = ap.parse_args()
    numbers: dict = {}
    t0, t1 = args.average_from, args.end_time
    if args.forces_only:
        for case in filter(None, (args.fine, args.coarse)):
            numbers[str(case)] = {"model": turbulence_model(case), **forces(case, t0, t1)}
        print(json.dumps(numbers, indent=1))
        return
    tm = 0.5 * (t0 + t1)
    seg = args.segment_length
    opts = dict(diameter=1.0, reference_speed=1.0, segment_length=seg,
                max_reduced_frequency=MAX_FREQUENCY, single_precision=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        fine = decimated_series(Path(f"{args.fine}_series.nc"), tmp / "fine.nc")
        out = args.data_dir / NAME
        ds = import_sequence(fine, None, **opts)
        fo = forces(args.fine, t0, t1)
        model = turbulence_model(args.fine)
        short, long = MODEL_DESCRIPTIONS[model]
        numbers["model"] = model
        ds.attrs.update({
            "title": "Mean wake and fluctuation statistics of a circular cylinder, Re = 3e4, "
                     f"OpenFOAM 2-D URANS {short}",
            "source": f"OpenFOAM v1912 pimpleFoam, 2-D URANS {long}, "
                      f"Re = 3e4, inlet turbulence 1 %; U sampled every 0.2 D/U "
                      f"over t = {t0:g} .. {t1:g} D/U on a 0.1 D cloud, every second node "
                      "kept; scripts/openfoam_turbulent_wake.py, "
                      "scripts/turbulent_wake_data.py (data/README.md)",
            "history": history_line("turbulent_wake_data.py --fine WORK/fine "
                                    "--coarse WORK/coarse"),
            "drag_coefficient_mean": fo["cd"], "lift_coefficient_rms": fo["cl_rms"],
            "strouhal_number_lift": fo["st_lift"],
            "forces_comment": f"OpenFOAM forceCoeffs on the cylinder over t = {t0:g} .. "
                              f"{t1:g} D/U: mean CD, rms CL and the peak frequency f D / U "
                              "of CL (per unit span, referenced to 1/2 rho U^2 D)"})
        wf.write_field(ds, out)
        sample = args.data_dir / SAMPLE
        sample.parent.mkdir(parents=True, exist_ok=True)
        with xr.open_dataset(fine) as f:
            sub = f.isel(x=slice(None, None, 5), y=slice(None, None, 5)).load()
        sub.attrs["comment"] = (sub.attrs.get("comment", "") + "; every 5th node (1 D) of "
                                "the 0.2 D series imported into " + NAME)
        sub.to_netcdf(sample, encoding={k: {"zlib": True, "complevel": 9} for k in ("u", "v")})
        numbers["sample_bytes"] = sample.stat().st_size
        numbers["file_bytes"] = out.stat().st_size
        builtin = ROOT / "src" / "wakeflutter" / "cases" / NAME
        mean = ds[[v for v in MEAN_VARIABLES if v in ds]]
        wf.write_field(mean.drop_vars([c for c in mean.coords if c not in ("x", "y")]),
                       builtin)
        numbers["builtin_bytes"] = builtin.stat().st_size
        numbers["snapshots"] = int(ds.attrs["statistics_snapshots"])
        numbers["info"] = statistics_info(ds)
        numbers["fine"] = {"st": strouhal(ds), "profiles": axis_profiles(ds), "forces": fo,
                           "fit": fit_gaussian(ds)}
        for k, (a, b) in enumerate(((t0, tm), (tm, t1)), start=1):
            h = import_sequence(decimated_series(Path(f"{args.fine}_series.nc"),
                                                 tmp / f"h{k}.nc", time_range=(a, b)),
                                None, **dict(opts, segment_length=seg // 2))
            numbers[f"half{k}"] = {"st": strouhal(h), "profiles": axis_profiles(h),
                                   "forces": forces(args.fine, a, b), "fit": fit_gaussian(h)}
        if args.coarse is not None:
            c = import_sequence(decimated_series(Path(f"{args.coarse}_series.nc"),
                                                 tmp / "coarse.nc"),
                                Path(f"{args.coarse}_stats.nc"), **opts)
            numbers["coarse"] = {"st": strouhal(c), "profiles": axis_profiles(c),
                                 "forces": forces(args.coarse, t0, t1), "fit": fit_gaussian(c)}
        if args.study:
            full, plan = {}, []
            for start, end in STUDY_WINDOWS:
                end = t1 if end is None else end
                if end > t1:
                    continue
                p = tmp / f"window{start:g}-{end:g}.nc"
                import_sequence(decimated_series(Path(f"{args.fine}_series.nc"), tmp /
                                                 f"w{start:g}-{end:g}.nc",
                                                 time_range=(start, end)),
                                p, diameter=1.0, reference_speed=1.0, spectra=False)
                full[start, end] = p
            plan += [(f"t = {t0:g}..{t1:g}", out, sigma, True) for sigma in STUDY_SMOOTHINGS]
            plan += [(f"t = {a:g}..{b:g}", path, sigma, True)
                     for (a, b), path in full.items() for sigma in (0.0, 0.005)]
            for k in (1, 2):
                h = xr.open_dataset(out).load()
                h = h.assign(phi_x=h[f"phi_x_half{k}"], phi_y=h[f"phi_y_half{k}"])
                wf.write_field(h[["phi_x", "phi_y"]], tmp / f"half{k}.nc")
                plan.append((f"half window {k}", tmp / f"half{k}.nc", 0.0, False))
            if args.coarse is not None:
                plan += [("coarse grid", Path(f"{args.coarse}_stats.nc"), sigma, True)
                         for sigma in (0.0, 0.005)]
            numbers["study"] = confidence_study(plan)
    cd = numbers["fine"]["forces"]["cd"]
    numbers["gaussian_cd"] = gaussian(cd)
    text = json.dumps(numbers, indent=1)
    print(text)
    if args.json:
        args.json.write_text(text)


if __name__ == "__main__":
    main()
