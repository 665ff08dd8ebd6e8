"""What a moving windward conductor does to the default case's map (docs/theory.md §18,
docs/validation.md §15).

The default case (Drake twin bundle, the OpenFOAM wake) on a coarser 21 × 29 grid: the
fixed wake against a moving twin windward conductor at wake_convection c = 0.5, 1, 2,
without and with spacer springs between the conductors (coupling_stiffness), and an
infinitely heavy windward conductor with the springs. Writes windward_study.png and
windward_study.json to --out. A few minutes.

    python scripts/windward_study.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
import copy
import json
import time
import tomllib
from pathlib import Path

import numpy as np

from wakeflutter.case import default_case_path
from wakeflutter.core import stability
from wakeflutter.engine import evaluate
from wakeflutter.model import build_model

ROOT = Path(__file__).resolve().parents[1]
SPRING = 40.0      # N m-2 per direction: 0.6 of the leeward conductor's own m (2π f1)²
XS = np.linspace(4.0, 24.0, 21)
YS = np.linspace(-3.5, 3.5, 29)


def base_case() -> dict:
    path = default_case_path()
    data = tomllib.loads(path.read_text())
    data["field"]["file"] = str(path.parent / data["field"]["file"])
    return data


def runs() -> dict:
    out = {"fixed wake": None}
    for c in (0.5, 1.0, 2.0):
        out[f"twin, c = {c:g}"] = {"wake_convection": c}
    for c in (0.5, 1.0, 2.0):
        out[f"twin + springs, c = {c:g}"] = {"wake_convection": c,
                                             "coupling_stiffness": [SPRING, SPRING]}
    out["heavy + springs, c = 1"] = {"mass": 1e12, "coupling_stiffness": [SPRING, SPRING]}
    return out


def main(out_dir: Path) -> None:
    gx, gy = (a.ravel() for a in np.meshgrid(XS, YS))
    results = {}
    grids = {}
    for label, windward in runs().items():
        case = copy.deepcopy(base_case())
        if windward is not None:
            case["windward"] = windward
        t0 = time.perf_counter()
        ev = evaluate(build_model(case), gx, gy)
        dt = time.perf_counter() - t0
        unstable = np.isin(ev.instability, (stability.FLUTTER, stability.DIVERGENCE))
        vc = np.where(unstable, ev.critical_speed, np.nan)
        i = int(np.nanargmin(vc))
        grids[label] = vc.reshape(YS.size, XS.size)
        results[label] = {"lowest": float(vc[i]), "x": float(gx[i]), "y": float(gy[i]),
                          "unstable": int(unstable.sum()), "positions": int(vc.size),
                          "seconds": round(dt, 1)}
        print(f"{label:28s} lowest {vc[i]:.3f} m/s at ({gx[i]:g}, {gy[i]:.2f}) D, "
              f"unstable {unstable.sum()}/{vc.size} ({dt:.0f} s)", flush=True)
    fixed = grids["fixed wake"]
    for label, g in grids.items():
        both = np.isfinite(g) & np.isfinite(fixed)
        results[label]["max_rel_change_vs_fixed"] = float(np.max(np.abs(g[both] / fixed[both]
                                                                        - 1)))
        results[label]["median_rel_change_vs_fixed"] = float(np.median(g[both] / fixed[both]
                                                                       - 1))
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "windward_study.json").write_text(json.dumps(results, indent=1) + "\n")
    figure(grids, out_dir / "windward_study.png")


def figure(grids: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    styles = {"fixed wake": ("k", "-", 2.5), "twin, c = 1": ("0.6", "--", 1.5),
              "twin + springs, c = 0.5": ("C0", "-", 1.2),
              "twin + springs, c = 1": ("C1", "-", 1.2),
              "twin + springs, c = 2": ("C2", "-", 1.2),
              "heavy + springs, c = 1": ("C3", ":", 1.5)}
    j = int(np.argmin(np.abs(XS - 10.0)))
    for label, (color, ls, lw) in styles.items():
        g = np.where(np.isfinite(grids[label]), grids[label], np.inf)
        low = np.min(g, axis=0)
        ax.plot(XS, np.where(np.isfinite(low), low, np.nan), color=color, ls=ls, lw=lw,
                label=label)
        bx.plot(YS, grids[label][:, j], color=color, ls=ls, lw=lw, label=label)
    ax.set_xlabel("x [D]")
    ax.set_ylabel("lowest onset over y [m/s]")
    ax.set_title("default case: moving windward conductor", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5)
    bx.set_xlabel("y [D]")
    bx.set_ylabel("onset [m/s]")
    bx.set_title(f"across the wake at x = {XS[j]:g} D", fontsize=9)
    bx.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    main(ap.parse_args().out)
