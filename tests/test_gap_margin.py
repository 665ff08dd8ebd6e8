"""A gap filled for the spline fit must not change the field where there is data.

The bound (docs/theory.md §11): where the interpolated field answers, the filled nodes
weigh at most GAP_INFLUENCE_LIMIT = 1e-3 in φ and in h × ∂φ. The fill (nearest valid
value) and the true values both lie within the true field's range R over the grid, so
the fill is off by at most R at every filled node, and the holed field may differ from
the complete one by at most 1e-3 R in φ and 1e-3 R / h in a gradient. The reference is
FITPACK's interpolating spline through the complete analytic nodes, built here directly.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RectBivariateSpline

import wakeflutter as wf
from wakeflutter.cli.main import main
from wakeflutter.engine.reasons import NoData
from wakeflutter.errors import FieldError
from wakeflutter.io import interpolate
from wakeflutter.io.report import field_report, format_report

LIMIT = 1e-3          # the documented limit, restated (not imported) so that a change shows


def _wake(x, y):
    """The attack's field: a Gaussian deficit and a linear cross-flow."""
    gx, gy = np.meshgrid(x, y)
    u = 1.0 - 0.5 * np.exp(-gy**2 / (0.1 * gx)) / np.sqrt(gx / 2.0)
    return gx, gy, u, 0.05 * gy / gx


X_NODES, Y_NODES = np.arange(2.0, 41.0), np.arange(-8.0, 8.01, 0.5)   # [D], h = 1, 0.5


def _holed(x=X_NODES, y=Y_NODES, smoothing=None):
    gx, gy, u, v = _wake(x, y)
    hole = (gx >= 5) & (gx <= 11) & (np.abs(gy) <= 1.5)
    uh = np.where(hole, np.nan, u)
    ds = wf.io.fields.canonical_field(x, y, uh, v, diameter=0.03, reference_speed=1.0)
    return x, y, u, v, hole, wf.open_field(ds, smoothing=smoothing)


def _points(x, y):
    px, py = np.meshgrid(np.arange(x[0], x[-1], 0.25) + 0.125,
                         np.arange(y[0], y[-1], 0.125) + 0.0625)
    return px.ravel(), py.ravel()


def test_filled_gap_stays_below_the_bound_wherever_the_field_answers():
    x, y, u, v, _, field = _holed()
    px, py = _points(x, y)
    got = field.evaluate(px, py)
    answered = np.isfinite(got["phi_x"])
    assert answered.mean() > 0.5                    # the margin is not the whole field
    h = {"dx": 1.0, "dy": 0.5}
    for comp, truth in (("x", u), ("y", v)):
        ref = RectBivariateSpline(y, x, truth, kx=3, ky=3, s=0)
        r = np.ptp(truth)
        for key, dy, dx, tol in ((f"phi_{comp}", 0, 0, LIMIT * r),
                                 (f"dphi_{comp}_dx", 0, 1, LIMIT * r / h["dx"]),
                                 (f"dphi_{comp}_dy", 1, 0, LIMIT * r / h["dy"])):
            want = ref.ev(py, px, dx=dy, dy=dx)
            assert np.isfinite(got[key]).tolist() == answered.tolist()
            err = np.abs(got[key][answered] - want[answered])
            assert err.max() <= tol, (key, err.max(), tol)


def test_positions_near_a_gap_are_no_data_far_ones_answer():
    x, y, _, _, _, field = _holed()
    # the attack's position, two nodes past the gap: was 6.8 % off in V_cr
    near = field.evaluate(np.array([13.0, 12.5, 4.0, 8.0]), np.array([-1.5, 0.0, 0.0, 2.5]))
    for key, a in near.items():
        assert np.isnan(a).all(), key
    # 12 nodes past the gap along x, 12 nodes (6 D) beside it along y: the bound decays
    # like 0.27 per node, so these answer (with at most 1e-3 of the fill error)
    far = field.evaluate(np.array([23.5, 8.0, 30.0]), np.array([0.0, 7.6, -7.0]))
    for key, a in far.items():
        assert np.isfinite(a).all(), key
    assert field.no_data_cells.shape == (y.size - 1, x.size - 1)


def test_other_fills_give_the_same_field_where_it_answers(monkeypatch):
    """Independently of the argument above: replace the fill by random values within
    the data's range; where the field answers it moves by at most 1e-3 of the range."""
    x, y, u, v, hole, field = _holed()
    px, py = _points(x, y)
    base = field.evaluate(px, py)
    rng = np.random.default_rng(3)

    def random_fill(a, missing):
        out = np.array(a, dtype=float)
        lo, hi = np.nanmin(a[~missing]), np.nanmax(a[~missing])
        out[missing] = rng.uniform(lo, hi, int(missing.sum()))
        return out

    monkeypatch.setattr(interpolate, "_fill_missing", random_fill)
    ds = wf.io.fields.canonical_field(x, y, np.where(hole, np.nan, u), v, diameter=0.03,
                                      reference_speed=1.0)
    other = wf.open_field(ds).evaluate(px, py)
    for key in base:
        ok = np.isfinite(base[key])
        r = np.ptp(u) if "phi_x" in key else np.ptp(v)
        h = 0.5 if key.endswith("_dy") else 1.0
        tol = LIMIT * r / (h if key.startswith("dphi") else 1.0)
        assert np.abs(other[key][ok] - base[key][ok]).max() <= tol, key


def test_smoothing_with_a_gap_is_refused():
    """A smoothing fit takes the filled values into its least-squares problem and its
    knot choice: refitting with the fill shifted moved every cell by more than 1e-3 of
    the shift, so there is no honest margin; refused, naming the count and the ways out."""
    with pytest.raises(FieldError, match=r"smoothing = 0.001 with 49 missing node\(s\).*region"):
        _holed(smoothing=1e-3)
    x, y, u, v, _, field = _holed(smoothing=0.0)      # 0: interpolation, gaps allowed
    assert np.isnan(field.evaluate(np.array([13.0]), np.array([-1.5]))["phi_x"]).all()


def test_field_info_reports_the_cells_without_data():
    """The report's share equals the share of cell centres where the field is NaN."""
    x, y, u, v, hole, field = _holed()
    ds = wf.io.fields.canonical_field(x, y, np.where(hole, np.nan, u), v, diameter=0.03,
                                      reference_speed=1.0)
    gx, gy = np.meshgrid(0.5 * (x[:-1] + x[1:]), 0.5 * (y[:-1] + y[1:]))
    share = np.isnan(field.evaluate(gx, gy)["phi_x"]).mean()
    report = field_report(ds)
    assert report["no_data_cell_fraction"] == pytest.approx(share, abs=1e-12)
    assert 0.05 < share < 0.9
    assert "no data " in format_report(report)


def _write_csv(path, x, y, u, v):
    gx, gy = np.meshgrid(x, y)
    rows = np.column_stack([gx.ravel(), gy.ravel(), u.ravel(), v.ravel()])
    np.savetxt(path, rows, delimiter=",", header="x,y,u,v", comments="")


def test_map_marks_the_margin_no_data_and_import_says_so(tmp_path, capsys):
    """The attack's case on a grid large enough to have positions beyond the margin: the
    position two nodes past the gap (V_cr was 6.8 % off) is no data for lack of data;
    one far away has the complete field's result; 'field import' names the cost."""
    x, y, u, v, hole, _ = _holed()
    _write_csv(tmp_path / "holes.csv", x, y, np.where(hole, np.nan, u), v)
    _write_csv(tmp_path / "full.csv", x, y, u, v)
    conductor = {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
                 "damping_ratios": [0.005, 0.005], "axis_angle": 10.0, "drag_coefficient": 1.0}
    maps = {}
    for name in ("holes", "full"):
        case = {"conductor": conductor,
                "field": {"file": str(tmp_path / f"{name}.csv"), "length_unit": "D",
                          "reference_speed": 1.0},
                "map": {"speed_max": 60.0, "x": [13.0, 30.0], "y": [-1.5]}}
        maps[name] = wf.stability_map(case)
    holes, full = maps["holes"], maps["full"]
    reason = holes.no_data_reason.sel(x=13.0, y=-1.5).item()
    assert reason == NoData.OUTSIDE
    assert np.isnan(holes.critical_speed.sel(x=13.0, y=-1.5).item())
    # 19 nodes past the gap the bound is ~1e-3 x 0.27^10 of the fill error: same result
    far, ref = (m.critical_speed.sel(x=30.0, y=-1.5).item() for m in (holes, full))
    assert np.isfinite(ref) and far == pytest.approx(ref, rel=1e-6)
    capsys.readouterr()
    assert main(["field", "import", str(tmp_path / "holes.csv"), "--length-unit", "D",
                 "--reference-speed", "1", "-o", str(tmp_path / "h.nc")]) == 0
    assert f"{int(hole.sum())} node(s) missing" in capsys.readouterr().out
