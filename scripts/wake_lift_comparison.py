"""Maps of the velocity-field route with and without the body-size corrections of
``[conductor] wake_lift``, beside the force-field route on the same Gaussian wake.

The force-field data are sampled on a 0.05 D grid from the velocity route's own static
forces (``CircularForceField``: drag CD0|φ|φ, no lift toward the centre) and, for the
second set, with the wake lift added (``WakeLiftField``). Each force-field map should then
equal its velocity-route counterpart up to the bicubic interpolation of the data.

    python scripts/wake_lift_comparison.py [--coefficients 0.5 1.0] [--step 2]
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import tomllib
from pathlib import Path

import numpy as np

import wakeflutter as wf
from wakeflutter.core import stability
from wakeflutter.core.fields import CircularForceField, GaussianWake, WakeLiftField
from wakeflutter.io.fields import sample_force_field
from wakeflutter.maps import stability_map

ROOT = Path(__file__).resolve().parents[1]


class _Summed:
    def __init__(self, *parts):
        self.parts = parts

    def evaluate(self, x, y):
        out = None
        for p in self.parts:
            v = p.evaluate(x, y)
            out = dict(v) if out is None else {k: out[k] + v[k] for k in out}
        return out


def _summary(name, ds, ref=None):
    vc = ds.critical_speed.values
    unstable = np.isin(ds.instability.values, (stability.FLUTTER, stability.DIVERGENCE))
    i = np.unravel_index(np.nanargmin(np.where(unstable, vc, np.nan)), vc.shape)
    line = (f"{name:42s} lowest {vc[i]:7.3f} m/s at ({float(ds.x[i[1]]):5.2f}, "
            f"{float(ds.y[i[0]]):5.2f}) D   unstable {unstable.sum():5d}/{vc.size}")
    if ref is not None:
        r_vc = ref.critical_speed.values
        r_un = np.isin(ref.instability.values, (stability.FLUTTER, stability.DIVERGENCE))
        both = unstable & r_un
        rel = np.abs(vc[both] / r_vc[both] - 1)
        line += (f"   vs ref: |dV/V| median {np.median(rel):.2e} max {rel.max():.2e}, "
                 f"verdict differs at {(unstable != r_un).sum()}")
    print(line, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coefficients", type=float, nargs="+", default=[0.5, 1.0])
    ap.add_argument("--step", type=int, default=2, help="take every n-th map position")
    args = ap.parse_args(argv)
    with open(ROOT / "examples" / "gaussian.toml", "rb") as fh:
        data = tomllib.load(fh)
    xs = np.linspace(4, 24, 81)[:: args.step]
    ys = np.linspace(-3.5, 3.5, 57)[:: args.step]
    wake = GaussianWake(1.0)
    b_over_d = 1.0          # a twin bundle: the windward body is the same conductor

    print("peak wake-lift coefficient |CL_w| per unit a_L (b = D), Gaussian wake CD = 1:")
    yy = np.linspace(-4, 4, 801)
    for x0 in (5.0, 10.0, 20.0):
        cl = WakeLiftField(wake, 1.0, 0.5 * b_over_d).evaluate(np.full_like(yy, x0), yy)["lift"]
        print(f"  x = {x0:4.1f} D: {np.abs(cl).max():.3f} at |y| = {abs(yy[np.argmax(cl)]):.2f} D")

    def vmap(**conductor):
        d = copy.deepcopy(data)
        d["conductor"].update(conductor)
        return stability_map(d, xs, ys)

    gx = np.arange(2.0, 26.0001, 0.05)
    gy = np.arange(-4.5, 4.5001, 0.05)
    with tempfile.TemporaryDirectory() as tmp:
        def fmap(forces):
            p = Path(tmp) / f"forces{np.random.default_rng().integers(1 << 30)}.nc"
            wf.write_field(sample_force_field(forces, gx, gy, diameter=0.0281), p)
            d = copy.deepcopy(data)
            d["map"].update({"route": "force-field", "force_field": str(p)})
            d["conductor"].pop("drag_coefficient", None)    # the force data give the forces
            return stability_map(d, xs, ys)

        point = vmap()
        _summary("velocity route, point flow (today)", point)
        _summary("force-field route, CircularForceField", fmap(CircularForceField(wake, 1.0)),
                 point)
        _summary("velocity route, diameter-average", vmap(wake_lift="diameter-average"),
                 point)
        for a in args.coefficients:
            lifted = vmap(wake_lift="blevins", wake_lift_coefficient=a)
            _summary(f"velocity route, blevins a_L = {a:g}", lifted, point)
            data_lift = _Summed(CircularForceField(wake, 1.0),
                                WakeLiftField(wake, a, 0.5 * b_over_d))
            _summary(f"force-field route, same lift a_L = {a:g}", fmap(data_lift), lifted)


if __name__ == "__main__":
    main()
