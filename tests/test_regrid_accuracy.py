"""Scattered samples regridded: the regridded φ and ∇φ against the analytic Gaussian wake,
the convergence orders of the local cubic least squares (values O(h⁴), gradients O(h³)),
the leave-one-out error estimate, and a stability map from scattered samples against the
map of the analytic field."""

from __future__ import annotations

import numpy as np
import pandas as pd
import xarray as xr

import wakeflutter as wf
from wakeflutter.cli.main import main
from wakeflutter.core.fields import GaussianWake
from wakeflutter.io.regrid import regrid_with_error

from .helpers import DRAKE_CONDUCTOR_TOML

WAKE = GaussianWake(drag_coefficient=1.0)
GRADIENTS = ("dphi_x_dx", "dphi_x_dy", "dphi_y_dx", "dphi_y_dy")


def random_cloud(n, seed=7, box=(3.0, 15.0, -3.0, 3.0)):
    rng = np.random.default_rng(seed)
    x = rng.uniform(box[0], box[1], n)
    y = rng.uniform(box[2], box[3], n)
    f = WAKE.evaluate(x, y)
    return x, y, f["phi_x"], f["phi_y"]


def node_error(n):
    """RMS |Δφ| at the regridded nodes inside x 4..14, |y| < 2.5 D (1 D off the cloud's
    edges), the node spacing and the leave-one-out estimate."""
    x, y, px, py = random_cloud(n)
    xs, ys, gpx, gpy, est = regrid_with_error(x, y, px, py)
    gx, gy = np.meshgrid(xs, ys)
    exact = WAKE.evaluate(gx, gy)
    inner = (gx > 4) & (gx < 14) & (np.abs(gy) < 2.5) & np.isfinite(gpx)
    err = np.hypot(gpx - exact["phi_x"], gpy - exact["phi_y"])[inner]
    return float(np.sqrt(np.mean(err**2))), float(xs[1] - xs[0]), est


def test_regridded_values_converge_at_least_as_h_cubed_and_the_estimate_is_honest():
    """Random (Poisson) clouds of 4000 and 16000 samples: the node spacing (the data's own)
    halves, 0.147 -> 0.073 D. A cubic least-squares fit errs by O(h⁴) (a factor 16);
    asserted ≥ 8 (h³), which linear interpolation (O(h²), a factor 4) fails. Measured: RMS
    8.3e-5 -> 7.4e-6 (factor 11; linear Delaunay: 1.8e-3 -> 4.3e-4, factor 4.3). The
    leave-one-out estimate (2000 held-out samples, the cloud's edges included) must neither
    hide the error (≥ 1/2 of it) nor exaggerate it more than 4-fold: measured 1.17 times
    the node RMS at 16000 samples."""
    e1, h1, _ = node_error(4000)
    e2, h2, est = node_error(16000)
    assert abs(h1 / h2 - 2.0) < 0.05
    assert e1 / e2 >= 8.0, (e1, e2)
    assert e2 < 2e-5
    assert est["samples"] == 2000 and est["ill_posed_nodes"] == 0
    assert 0.5 * e2 <= est["rms"] <= 4.0 * e2, (est, e2)


def jittered_field(h):
    """A grid of spacing h [D] with every sample moved by up to ±0.3 h in x and y:
    scattered (no two on a line), and without the voids of a Poisson cloud."""
    rng = np.random.default_rng(3)
    gx, gy = np.meshgrid(np.arange(3.0, 15.0 + 1e-9, h), np.arange(-3.0, 3.0 + 1e-9, h))
    x = (gx + rng.uniform(-0.3, 0.3, gx.shape) * h).ravel()
    y = (gy + rng.uniform(-0.3, 0.3, gy.shape) * h).ravel()
    f = WAKE.evaluate(x, y)
    return wf.io.gridding.points_to_field(x, y, f["phi_x"], f["phi_y"], where="jittered",
                                          length_unit="D", reference_speed=1.0,
                                          grid="scattered")


def test_regridded_gradients_converge_at_least_as_h_squared():
    """The field the maps use (regridded, then the bicubic spline) at 5151 points of
    x 4..14, |y| ≤ 2.5 D against the analytic gradients. Node values off by O(h⁴) make
    the spline's gradients off by O(h³) (a factor 8 per halving); asserted ≥ 4 (h²),
    which linear regridding (gradients O(h), a factor 2) fails. Measured RMS |∇φ error|
    8.4e-4 (h = 0.2 D) -> 1.1e-4 (0.1 D), factor 7.9; max 1.0e-3 at 0.1 D, asserted
    < 1 % of max |∇φ| = 0.71 per D (linear Delaunay: RMS 8.7e-3 -> 4.5e-3, factor 1.9,
    max 3.9e-2)."""
    qx, qy = np.meshgrid(np.linspace(4, 14, 101), np.linspace(-2.5, 2.5, 51))
    exact = WAKE.evaluate(qx.ravel(), qy.ravel())
    rms, peak = [], []
    for h in (0.2, 0.1):
        got = wf.open_field(jittered_field(h)).evaluate(qx.ravel(), qy.ravel())
        err = np.sqrt(sum((got[k] - exact[k]) ** 2 for k in GRADIENTS))
        ok = np.isfinite(err)
        assert ok.mean() > 0.6       # the cloud's edges and their gap margin excepted
        rms.append(float(np.sqrt(np.mean(err[ok] ** 2))))
        peak.append(float(err[ok].max()))
    scale = float(np.sqrt(sum(exact[k] ** 2 for k in GRADIENTS)).max())
    assert rms[0] / rms[1] >= 4.0, rms
    assert peak[1] < 0.01 * scale, (peak, scale)


def test_field_info_reports_the_regridding_error(tmp_path, capsys):
    x, y, px, py = random_cloud(16000)
    p = tmp_path / "cloud.csv"
    pd.DataFrame({"x": x, "y": y, "u": px, "v": py}).to_csv(p, index=False)
    capsys.readouterr()
    assert main(["field", "info", str(p), "--length-unit", "D",
                 "--reference-speed", "1"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.startswith("regridded"))
    assert "16000 points" in line and "held-out" in line


CASE = """title = "scattered"
""" + DRAKE_CONDUCTOR_TOML + """[field]
{field}
[map]
speed_max = 60.0
x = {{ start = 4, stop = 24, num = 21 }}
y = {{ start = -3.5, stop = 3.5, num = 15 }}
"""


def test_map_from_scattered_samples_agrees_with_the_analytic_map(tmp_path):
    """Exact Gaussian-wake samples at 30000 random points (own spacing 0.098 D) against
    the map of the analytic field itself (an independent route: no regridding, analytic
    gradients) at 315 positions. Measured: critical-speed ratio 0.966 .. 1.007 where both
    are unstable (95 positions; the 3.4 % at the steepest one, divergence on the wake's
    axis at x = 4 D, b = 0.5 D; elsewhere within 1 %), no position changing kind; linear
    (Delaunay) regridding gave 0.863 .. 1.263 and 9 kind changes. Asserted: within 5 %
    and at most 1 kind change (a position whose critical speed lies within a few % of
    speed_max may cross it)."""
    x, y, px, py = random_cloud(30000, seed=11, box=(2.0, 26.0, -5.0, 5.0))
    pd.DataFrame({"x [D]": x, "y [D]": y, "phi_x": px, "phi_y": py}).to_csv(
        tmp_path / "cloud.csv", index=False)
    (tmp_path / "a.toml").write_text(CASE.format(field='model = "gaussian-wake"\n'
                                                       "drag_coefficient = 1.0"))
    (tmp_path / "b.toml").write_text(CASE.format(field='file = "cloud.csv"\n'
                                                       "diameter = 0.0281"))
    for name in ("a", "b"):
        assert main(["map", str(tmp_path / f"{name}.toml"), "-o",
                     str(tmp_path / f"{name}.nc"), "--no-plot"]) == 0
    with xr.open_dataset(tmp_path / "a.nc") as a, xr.open_dataset(tmp_path / "b.nc") as b:
        ratio = (b["critical_speed"] / a["critical_speed"]).values
        changed = int((a["instability"] != b["instability"]).sum())
    assert np.isfinite(ratio).sum() > 80
    assert np.nanmax(np.abs(ratio - 1.0)) < 0.05, (np.nanmin(ratio), np.nanmax(ratio))
    assert changed <= 1, changed
