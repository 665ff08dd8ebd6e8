#!/usr/bin/env python3
"""Figures of docs/validation.md §13: the response to the wake's own fluctuations.

    python scripts/wake_response.py [--field WAKE.nc] [--out docs/figures] [--prefix NAME_]
                                    [--quick]

Without ``--field`` the wake is SYNTHETIC: a vortex street written here as a sequence of
snapshots (u, v on (time, y, x), a netCDF with a time dimension) and imported with
``wakeflutter field import SEQ -o WAKE.nc --time-mean``, so that the figures go through
the same importer, Welch statistics and field file as measured or computed data. With
``--field`` a canonical field file with fluctuation statistics (``field import
--time-mean`` of CFD or PIV) is used instead, and the figures are labelled with its name.

The case is the Drake section of the other figures (1.0 / 1.1 Hz, ζ = 0.005, b = 0.0281 m)
with ``[field] file`` the wake and ``[turbulence] spectrum = "field"``. Three figures:

- wake_response_map.png: RMS v across the wake at three speeds (``response_map``);
- wake_vortex_resonance.png: RMS against V0 at one position, the peaks where
  St V0 / D meets a natural frequency, and the mean wake's smallest damping ratio;
- wake_monte_carlo.png: the spectral RMS against the nonlinear time-domain simulation
  driven by u′, v′ synthesised from the same stored spectra (``simulate_buffeting``),
  with ±3 σ, σ from the record length and the response's statistical bandwidth.
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import wakeflutter as wf  # noqa: E402
from wakeflutter.cli.main import main as cli  # noqa: E402
from wakeflutter.fields import field_from_config  # noqa: E402
from wakeflutter.simulate import simulate_buffeting  # noqa: E402

DRAKE = {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
         "damping_ratios": [0.005, 0.005], "axis_angle": 10.0, "drag_coefficient": 1.0}
POSITION = (8.0, 0.5)                 # [D]: off the centreline, where v′ is strong


def synthetic_sequence(path: Path, *, body=0.03, speed=10.0, strouhal=0.2, samples=8192,
                       seed=0) -> Path:
    """A synthetic vortex street as snapshots: mean φ of the Gaussian wake model, v′ a
    street at St = 0.2 whose phase wanders (a random walk: a peak ~4 % wide, as a real
    wake's), symmetric in y with a half-width growing as √x and decaying as x^-1/2; u′
    the same street a quarter period later, antisymmetric in y; 15 % broadband noise.
    Lengths in m (body diameter ``body``), velocities in m/s at ``speed``."""
    rng = np.random.default_rng(seed)
    xd = np.arange(2.0, 25.01, 1.0)
    yd = np.arange(-3.0, 3.01, 0.25)
    gx, gy = np.meshgrid(xd, yd)
    phi = field_from_config({"model": "gaussian-wake"}).evaluate(gx.ravel(), gy.ravel())
    ux, uy = (phi[k].reshape(gx.shape) for k in ("phi_x", "phi_y"))
    f0 = strouhal * speed / body
    dt = 1.0 / (16 * f0)
    t = np.arange(samples) * dt
    # phase random walk: Lorentzian line of half-width γ = D_phase / 2 [rad s-1]
    gamma = 2 * math.pi * 0.02 * f0
    psi = np.cumsum(rng.normal(0.0, math.sqrt(2 * gamma * dt), samples))
    half = 0.5 * np.sqrt(gx / 2.0)
    env = np.exp(-0.5 * (gy / half) ** 2) * (gx / 2.0) ** -0.5
    phase = -2 * math.pi * f0 * gx * body / (0.8 * speed)
    arg = 2 * math.pi * f0 * t[:, None, None] + psi[:, None, None] + phase
    v = speed * (uy + 0.25 * env * np.sin(arg))
    u = speed * (ux + 0.12 * env * (gy / half) * np.sin(arg - 0.5 * math.pi))
    noise = 0.15 * 0.25 * speed * env
    u = u + noise * rng.standard_normal(u.shape)
    v = v + noise * rng.standard_normal(v.shape)
    import xarray as xr

    ds = xr.Dataset({"u": (("time", "y", "x"), u.astype("f4"), {"units": "m s-1"}),
                     "v": (("time", "y", "x"), v.astype("f4"), {"units": "m s-1"})},
                    coords={"time": ("time", t, {"units": "s"}),
                            "x": ("x", xd * body, {"units": "m"}),
                            "y": ("y", yd * body, {"units": "m"})},
                    attrs={"title": "SYNTHETIC vortex street (scripts/wake_response.py)"})
    ds.to_netcdf(path)
    return path


def synthetic_wake(folder: Path) -> Path:
    """The synthetic street imported by ``field import --time-mean`` (the CLI)."""
    seq = synthetic_sequence(folder / "street_sequence.nc")
    out = folder / "street_wake.nc"
    code = cli(["field", "import", str(seq), "-o", str(out), "--time-mean",
                "--diameter", "0.03", "--reference-speed", "10", "--length-unit", "m"])
    if code:
        raise SystemExit(f"field import failed ({code})")
    return out


def case_for(wake: Path) -> dict:
    return {"title": f"Drake section in {wake.name}", "conductor": dict(DRAKE),
            "field": {"file": str(wake)}, "map": {"speed_max": 60.0},
            "turbulence": {"spectrum": "field"}}


def strouhal_of(wake: Path) -> float:
    """The reduced frequency of the peak of the v′ spectrum at POSITION (the St the
    vortex resonance V_r = f_n D / St uses)."""
    from wakeflutter.io.wake_spectra import local_spectra

    loc = local_spectra(wake, [POSITION[0]], [POSITION[1]], 1.0)
    return float(loc.reduced_frequency[np.argmax(loc.psd_v[:, 0])])


def figure_map(case, speeds, x, y):
    return wf.response_map(case, speeds, x=x, y=y, progress=None)


def figure_resonance(case, strouhal, num=241):
    d = DRAKE["diameter"]
    v_r = np.array(DRAKE["frequencies"]) * d / strouhal
    speeds = np.linspace(0.85 * v_r[0], 1.15 * v_r[1], num)
    return wf.buffeting_response(case, *POSITION, speeds=speeds), v_r


def figure_monte_carlo(case, speeds, members, duration, seed=3):
    from scipy.integrate import trapezoid

    mc_case = copy.deepcopy(case)
    mc_case["response"] = {"frequencies": 4001}      # B_s from a fine base grid
    rows = []
    for k, v in enumerate(speeds):
        spec = wf.buffeting_response(mc_case, *POSITION, speeds=[v])
        sim = simulate_buffeting(mc_case, *POSITION, float(v), duration, members=members,
                                 seed=seed + k)
        record = float(sim.time.values[-1] - sim.time.values[0])
        row = {"speed": float(v)}
        for c in ("u", "v"):
            g = spec["displacement_psd"].sel(component=c).values[0]
            f = spec["frequency"].values
            b_s = trapezoid(g, f) ** 2 / trapezoid(g * g, f)
            var = float(spec["displacement_rms"].sel(component=c)[0]) ** 2
            row[c] = {"spectral": var, "mc": sim.attrs[f"variance_{c}"],
                      "sigma": var / math.sqrt(members * record * b_s),
                      "se_members": sim.attrs[f"variance_{c}_standard_error"], "b_s": b_s}
        rows.append(row)
    return rows


def draw(out: Path, label: str, rmap, resonance, v_r, strouhal, mc,
         prefix: str = "wake_") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    speeds = rmap["speed"].values
    fig, axes = plt.subplots(1, speeds.size, figsize=(4.2 * speeds.size, 3.6),
                             constrained_layout=True)
    for ax, v in zip(np.atleast_1d(axes), speeds, strict=True):
        rms = rmap["displacement_rms"].sel(speed=v, component="v").values
        pc = ax.pcolormesh(rmap.x, rmap.y, rms / DRAKE["diameter"], shading="nearest",
                           cmap="viridis")
        fig.colorbar(pc, ax=ax, label="RMS v / b")
        ax.set(title=f"V0 = {v:.3g} m/s", xlabel="x [D]", ylabel="y [D]")
    fig.suptitle(f"RMS response across the wake — {label}")
    fig.savefig(out / f"{prefix}response_map.png", dpi=110)
    plt.close(fig)

    ds = resonance
    fig, ax = plt.subplots(figsize=(7.5, 4.2), constrained_layout=True)
    for c, style in (("u", "-"), ("v", "--")):
        ax.semilogy(ds.speed, ds["displacement_rms"].sel(component=c) / DRAKE["diameter"],
                    style, label=f"RMS {c} / b")
    for vr, fn in zip(v_r, DRAKE["frequencies"], strict=True):
        ax.axvline(vr, color="0.6", lw=0.8)
        ax.text(vr, ax.get_ylim()[1], f" f_n = {fn} Hz", va="top", fontsize=8)
    ax.set(xlabel="V0 [m/s]", ylabel="RMS / b",
           title=f"vortex resonance at x = {POSITION[0]:g}, y = {POSITION[1]:g} D "
                 f"(St = {strouhal:.3f}) — {label}")
    ax2 = ax.twinx()
    ax2.plot(ds.speed, ds["minimum_damping_ratio"], "k:", lw=1, label="ζ_min (mean wake)")
    ax2.set_ylabel("smallest damping ratio of the mean-wake system")
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8)
    fig.savefig(out / f"{prefix}vortex_resonance.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8), constrained_layout=True)
    for ax, c in zip(axes, ("u", "v"), strict=True):
        v = [r["speed"] for r in mc]
        spec = np.array([r[c]["spectral"] for r in mc])
        var = np.array([r[c]["mc"] for r in mc])
        sig = np.array([r[c]["sigma"] for r in mc])
        ax.plot(v, spec / spec, "k-", label="spectral")
        ax.errorbar(v, var / spec, yerr=3 * sig / spec, fmt="o", capsize=3,
                    label="Monte Carlo ± 3σ")
        ax.set(xlabel="V0 [m/s]", ylabel=f"variance of {c} / spectral",
               title=f"{c}: nonlinear time domain vs spectral")
        ax.legend(fontsize=8)
    fig.suptitle(f"Monte Carlo with the stored spectra — {label}")
    fig.savefig(out / f"{prefix}monte_carlo.png", dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--field", type=Path, help="canonical field file with fluctuation "
                    "statistics (default: the synthetic street, made here)")
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    ap.add_argument("--members", type=int, default=16)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--quick", action="store_true", help="coarse map, few MC members")
    ap.add_argument("--prefix", default="wake_", help="file-name prefix of the three "
                    "figures (default wake_: wake_response_map.png, ...)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        if args.field is None:
            wake = synthetic_wake(Path(tmp))
            label = "SYNTHETIC vortex street"
        else:
            wake = args.field.resolve()
            label = wake.name
        case = case_for(wake)
        st = strouhal_of(wake)
        d = DRAKE["diameter"]
        v_r = np.array(DRAKE["frequencies"]) * d / st
        step = 2.0 if args.quick else 1.0
        x = np.arange(4.0, 20.01, step)
        y = np.arange(-2.5, 2.51, step / 4)
        rmap = figure_map(case, [round(v_r[0], 4), 1.0, 5.0], x, y)
        resonance, v_r = figure_resonance(case, st, num=61 if args.quick else 241)
        mc_speeds = [0.97 * v_r[0], v_r[0], 0.5 * (v_r[0] + v_r[1])]
        mc = figure_monte_carlo(case, mc_speeds, 4 if args.quick else args.members,
                                60.0 if args.quick else args.duration)
        draw(args.out, label, rmap, resonance, v_r, st, mc, prefix=args.prefix)
    rms = resonance["displacement_rms"].values
    var = np.sum(rms**2, axis=1)
    i = int(np.nanargmax(var))
    print(f"wake: {label}; St at ({POSITION[0]:g}, {POSITION[1]:g}) D = {st:.4f}; "
          f"V_r = {v_r[0]:.4f}, {v_r[1]:.4f} m/s")
    print(f"peak of the RMS at V0 = {resonance.speed.values[i]:.4f} m/s: u = "
          f"{rms[i, 0]:.3e} m, v = {rms[i, 1]:.3e} m, zeta_min there = "
          f"{float(resonance['minimum_damping_ratio'][i]):.4f}")
    for row in mc:
        parts = [f"{c}: MC/spectral - 1 = {row[c]['mc'] / row[c]['spectral'] - 1:+.4f} "
                 f"(sigma {row[c]['sigma'] / row[c]['spectral']:.4f}, members' SE "
                 f"{row[c]['se_members'] / row[c]['spectral']:.4f}, B_s {row[c]['b_s']:.3g}"
                 " Hz)" for c in ("u", "v")]
        print(f"V0 = {row['speed']:.4f} m/s  " + "; ".join(parts))
    for v in rmap.speed.values:
        r = rmap["displacement_rms"].sel(speed=v, component="v").values
        print(f"map V0 = {v:g} m/s: RMS v max {np.nanmax(r):.3e} m at "
              f"{np.unravel_index(np.nanargmax(r), r.shape)} (y, x index), min "
              f"{np.nanmin(r):.3e} m")
    print(f"figures in {args.out}: " + ", ".join(
        f"{args.prefix}{a}.png" for a in ("response_map", "vortex_resonance", "monte_carlo")))


if __name__ == "__main__":
    main()
