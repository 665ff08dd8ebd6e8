"""The lowest onset of examples/subspan.toml with its principal axes twisted along the
subspan (``[span] axis_angle_profile``), against the untwisted span (docs/theory.md §12).

Also, at the untwisted map's lowest point, the effect of turning the subconductor's
*position* with the bundle (the separation from the windward conductor rotated along z,
given as a ``[span.profile]``), which the axes alone do not carry.

    python scripts/twist_comparison.py [--out docs/figures]

writes twist_comparison.png there (docs/validation.md §14): the lowest onset over y at
each x station, twisted against straight, and the onsets at the lowest point with the
position turned. About 30 s.
"""

from __future__ import annotations

import argparse
import copy
import tomllib
from pathlib import Path

import numpy as np

from wakeflutter.case import load_case
from wakeflutter.core import stability
from wakeflutter.engine import evaluate
from wakeflutter.model import build_model
from wakeflutter.model.span import profile_offsets

ROOT = Path(__file__).resolve().parents[1]


def main():
    with open(ROOT / "examples" / "subspan.toml", "rb") as fh:
        data = tomllib.load(fh)
    m = data["map"]
    xs = np.linspace(m["x"]["start"], m["x"]["stop"], m["x"]["num"])
    ys = np.linspace(m["y"]["start"], m["y"]["stop"], m["y"]["num"])
    gx, gy = (a.ravel() for a in np.meshgrid(xs, ys))

    curves, point = {}, {}

    def lowest(label, conductor=None, twist=None):
        d = copy.deepcopy(data)
        d["conductor"].update(conductor or {})
        if twist is not None:
            d["span"]["axis_angle_profile"] = {"z": [0.0, 1.0], "angle": list(twist)}
        ev = evaluate(build_model(d), gx, gy)
        unstable = np.isin(ev.instability, (stability.FLUTTER, stability.DIVERGENCE))
        vc = np.where(unstable, ev.critical_speed, np.nan)
        i = np.nanargmin(vc)
        grid = vc.reshape(ys.size, xs.size)
        with np.errstate(all="ignore"):
            curves[label] = np.where(np.isfinite(grid).any(axis=0), np.nanmin(
                np.where(np.isfinite(grid), grid, np.inf), axis=0), np.nan)
        print(f"{label:40s} lowest {vc[i]:.3f} m/s at ({gx[i]:.1f}, {gy[i]:.2f}) D, "
              f"unstable {unstable.sum()}/{vc.size}", flush=True)
        return gx[i], gy[i]

    x0, y0 = lowest("untwisted, axis_angle 10")
    base = evaluate(build_model(data), np.array([x0]), np.array([y0])).critical_speed[0]
    point["straight"] = base
    for angle in (-5.0, 25.0, 40.0):
        lowest(f"untwisted, axis_angle {angle:g}", {"axis_angle": angle})
    lowest("axes twisted 0 -> 30 (10 -> 40)", twist=(0.0, 30.0))
    lowest("axes twisted -15 -> 15 (-5 -> 25)", twist=(-15.0, 15.0))

    zf = np.linspace(0.0, 1.0, 11)
    sag = profile_offsets(load_case(data).data["span"]["profile"], zf)[1]   # the example's
    delta = np.radians(30.0 * zf)
    rx = x0 * np.cos(delta) - y0 * np.sin(delta)
    ry = x0 * np.sin(delta) + y0 * np.cos(delta)
    for label, axes in (("position turned 0 -> 30", False), ("position and axes 0 -> 30", True)):
        d = copy.deepcopy(data)
        d["span"]["profile"] = {"z": zf.tolist(), "dx": (rx - x0).tolist(),
                                "dy": (ry - y0 + sag).tolist(), "interpolation": "cubic"}
        if axes:
            d["span"]["axis_angle_profile"] = {"z": [0.0, 1.0], "angle": [0.0, 30.0]}
        ev = evaluate(build_model(d), np.array([x0]), np.array([y0]))
        print(f"at ({x0:g}, {y0:g}) D, {label:28s} {ev.critical_speed[0]:.3f} m/s")
        point[label] = ev.critical_speed[0]
    return xs, curves, (x0, y0), point


def figure(xs, curves, where, point, path: Path) -> None:
    """Left: the lowest onset over y at each x station; right: the onsets at the
    untwisted map's lowest point with the axes, the position, or both turned."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10.5, 4.2),
                                 gridspec_kw={"width_ratios": [1.6, 1.0]})
    styles = {"untwisted, axis_angle 10": ("k", "-", "straight, 10°"),
              "axes twisted 0 -> 30 (10 -> 40)": ("C3", "-", "axes twisted 10° → 40°"),
              "untwisted, axis_angle 25": ("C3", ":", "straight, 25° (the twist's mean)"),
              "untwisted, axis_angle 40": ("C3", "--", "straight, 40°"),
              "axes twisted -15 -> 15 (-5 -> 25)": ("C0", "-", "axes twisted −5° → 25°"),
              "untwisted, axis_angle -5": ("C0", "--", "straight, −5°")}
    for label, (color, ls, name) in styles.items():
        ax.plot(xs, curves[label], color=color, ls=ls, label=name)
    ax.set_xlabel("x [D]")
    ax.set_ylabel("lowest onset over y [m/s]")
    ax.set_title("examples/subspan.toml: principal axes twisted along the subspan",
                 fontsize=9)
    ax.legend(fontsize=7.5)
    ax.grid(alpha=0.3)
    names = ["straight", "position turned 0 -> 30", "position and axes 0 -> 30"]
    shown = ["straight", "position\nturned 0→30°", "position and\naxes 0→30°"]
    vals = [point[k] for k in names]
    bx.bar(shown, vals, color=["k", "C2", "C1"])
    for i, v in enumerate(vals):
        bx.text(i, v, f"{v:.1f}", ha="center", va="bottom", fontsize=8)
    bx.set_ylabel("onset [m/s]")
    bx.set_title(f"at the lowest point ({where[0]:g}, {where[1]:g}) D", fontsize=9)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    args = parser.parse_args()
    figure(*main(), args.out / "twist_comparison.png")
