#!/usr/bin/env python3
"""The figures and numbers of docs/validation.md §12: the turbulent (Re = 3e4, 2-D
URANS) wake made here against the Gaussian (Schlichting) model, and its map.

    python scripts/turbulent_wake_figure.py [--out docs/figures]

``NUMBERS`` (merged into scripts/validation.py's) gives each quoted number.
"""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "scripts"))

import turbulent_wake_data as twd  # noqa: E402
from wakeflutter.case import default_case_path  # noqa: E402
from wakeflutter.core.fields import GaussianWake  # noqa: E402
from wakeflutter.io.statistics import statistics_info  # noqa: E402
from wakeflutter.maps import stability_map, summarize  # noqa: E402

DATA = ROOT / "data" / twd.NAME
PROFILE_STATIONS = (5.0, 10.0, 20.0)


@functools.cache
def wake() -> xr.Dataset:
    with xr.open_dataset(DATA) as ds:
        return ds.load()


@functools.cache
def fit():
    """(CD, virtual origin, rms residual) of the Gaussian model fitted for x ≥ 6 D."""
    return twd.fit_gaussian(wake())


def drag_coefficient() -> float:
    """The run's mean CD from its forces (stored with the field)."""
    return float(wake().attrs["drag_coefficient_mean"])


@functools.cache
def profiles():
    """Centreline deficit and half-width at the stations: CFD, and the Gaussian model
    with the run's CD (no fit) and with the fit."""
    cfd = twd.axis_profiles(wake())
    cd, x0, _ = fit()
    return cfd, twd.gaussian(drag_coefficient()), twd.gaussian(cd, x0)


@functools.cache
def confidence_map():
    """The built-in turbulent case with ``[map] field_confidence`` (the halves' maps; the
    map itself is the case's own)."""
    import tomllib

    path = default_case_path("turbulent")
    data = tomllib.loads(path.read_text())
    data["map"]["field_confidence"] = True
    data["field"]["file"] = str(path.parent / data["field"]["file"])
    return stability_map(data)


def strouhal() -> float:
    return twd.strouhal(wake())


def _map_number(what):
    def get():
        s = summarize(confidence_map())
        low = s["lowest_critical_speed"]
        return {"pct": 100 * s["fraction_unstable"], "vmin": low["speed"],
                "xmin": low["x"], "ymin": low["y"], "fmin": low["frequency"]}[what]
    return get


def _flagged(kind=None):
    s = summarize(confidence_map())
    fc = s["field_confidence"]
    n = s["positions"] - fc["converged"] if kind is None else fc[kind]
    return 100 * n / s["positions"]


NUMBERS = {
    "turb.st": strouhal,
    "turb.cd": drag_coefficient,
    "turb.fit_cd": lambda: fit()[0],
    "turb.fit_origin": lambda: fit()[1],
    "turb.fit_rms": lambda: fit()[2],
    **{f"turb.{src}.{q}@{xs:g}": (lambda src=src, q=q, xs=xs: profiles()[
        {"cfd": 0, "gauss": 1, "fit": 2}[src]][f"{xs:g}"][q])
       for src in ("cfd", "gauss", "fit") for q in ("deficit", "half_width")
       for xs in twd.STATIONS},
    **{f"turb.cfd.edge_deficit@{xs:g}": (lambda xs=xs: profiles()[0][f"{xs:g}"][
        "edge_deficit"]) for xs in twd.STATIONS},
    **{f"turb.map.{k}": _map_number(k) for k in ("pct", "vmin", "xmin", "ymin", "fmin")},
    "turb.map.flagged_pct": _flagged,
    "turb.map.kind_changed_pct": lambda: _flagged("kind_changed"),
}


def main() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wakeflutter.plot.maps import map_figure, save_png

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    args = ap.parse_args()
    ds = wake()
    cd, x0, _ = fit()
    y = ds.y.values
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for k, xs in enumerate(PROFILE_STATIONS):
        c = f"C{k}"
        axes[0].plot(ds.phi_x.sel(x=xs).values, y, c, label=f"URANS x = {xs:g} D")
        for model, style in ((GaussianWake(drag_coefficient()), "--"),
                             (GaussianWake(cd, x0), ":")):
            axes[0].plot(model.evaluate(np.full_like(y, xs), y)["phi_x"], y, c + style)
    axes[0].plot([], [], "k--", label=f"Gaussian, CD = {drag_coefficient():.2f} (forces)")
    axes[0].plot([], [], "k:", label=f"Gaussian fit: CD = {cd:.2f}, x_v = {x0:.1f} D")
    axes[0].set_xlabel("φx (mean)")
    axes[0].set_ylabel("y / D")
    axes[0].legend(fontsize=7)
    cfd, gauss, fitted = profiles()
    xs = np.array(twd.STATIONS)
    key = [f"{x:g}" for x in xs]
    for ax, q, name in ((axes[1], "edge_deficit", "centreline deficit"),
                        (axes[2], "half_width", "half-width b / D")):
        ax.plot(xs, [cfd[k][q] for k in key], "ko-", label="URANS (full window)")
        for h in (1, 2):
            hp = twd.axis_profiles(ds.assign(phi_x=ds[f"phi_x_half{h}"]))
            ax.plot(xs, [hp[k][q] for k in key], "k+", ms=8,
                    label="URANS, each half window" if h == 1 else None)
        gq = "deficit" if q == "edge_deficit" else q
        ax.plot(xs, [gauss[k][gq] for k in key], "C3--", label="Gaussian (Schlichting), "
                "CD from forces")
        ax.plot(xs, [fitted[k][gq] for k in key], "C2:", label="Gaussian fitted x ≥ 6 D")
        ax.set_xlabel("x / D")
        ax.set_ylabel(name)
        ax.legend(fontsize=7)
    axes[1].set_title(f"St = {strouhal():.3f} (field info), Re = 3e4, 2-D URANS k-ω SST")
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "turbulent_wake_profiles.png", dpi=130)
    plt.close(fig)
    fig = map_figure(confidence_map(), contours=[10, 20, 30, 40],
                     title="Drake twin in the URANS Re = 3e4 wake (field confidence drawn)")
    save_png(fig, args.out / "turbulent_wake_map.png", dpi=130)
    for k in NUMBERS:
        print(k, f"{float(NUMBERS[k]()):.6g}")
    print("\n".join(statistics_info(ds)))


if __name__ == "__main__":
    main()
