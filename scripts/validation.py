#!/usr/bin/env python3
"""Figures of docs/validation.md. Each ``figure_*`` function computes the numbers a figure
shows and returns them (tests/test_validation.py checks them); ``main`` draws the PNGs
into docs/figures/.

    python scripts/validation.py [--out docs/figures]
"""

from __future__ import annotations

import argparse
import copy
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import flow_lag_study  # noqa: E402
import turbulent_wake_figure  # noqa: E402
import wakeflutter as wf  # noqa: E402
from wakeflutter.core import aero, stability  # noqa: E402
from wakeflutter.core.fields import GaussianWake, Sink  # noqa: E402
from wakeflutter.core.sections import Circular, ParkinsonSmithSquare  # noqa: E402
from wakeflutter.core.structure import spring_supported  # noqa: E402
from wakeflutter.maps import stability_map  # noqa: E402

RHO = 1.225
DRAKE = {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
         "damping_ratios": [0.005, 0.005], "axis_angle": 10.0, "drag_coefficient": 1.0}
GAUSS = {"title": "Gaussian wake", "conductor": DRAKE,
         "field": {"model": "gaussian-wake", "drag_coefficient": 1.0},
         "map": {"speed_max": 60.0, "x": {"start": 4, "stop": 24, "num": 81},
                 "y": {"start": -3.5, "stop": 3.5, "num": 57}}}


def _case(**tables):
    c = copy.deepcopy(GAUSS)
    for t, v in tables.items():
        c.setdefault(t, {}).update(v)
    return c


def figure_flow_b(n=60, seed=1):
    """Critical speed of Flow B against Eq. 36 for random parameters."""
    rng = np.random.default_rng(seed)
    rows = []
    for _ in range(n):
        m, fx, fy = rng.uniform(0.3, 5), rng.uniform(0.3, 5), rng.uniform(0.3, 5)
        q, a, cd, b = rng.uniform(0.5, 5), rng.uniform(3, 30), rng.uniform(0.5, 2), 0.03
        st = spring_supported(m, [fx, fy], [0.01, 0.01])
        lin = aero.linearise(Sink(q, a).evaluate(np.zeros(1), np.zeros(1)), Circular(cd),
                             diameter=b, wake_diameter=b)
        sysm = stability.assemble(st, lin, RHO, b)
        c0 = 0.5 * RHO * b * cd
        v36 = math.sqrt(m * (2 * math.pi * fx) ** 2 * (a * b) ** 3 / (2 * c0 * (q * b) ** 2))
        on = stability.critical_speed(sysm, 2 * v36, 2 * math.pi * fx)
        rows.append((v36, float(on.critical_speed[0])))
    return np.array(rows)


def figure_parkinson_smith(zetas=None):
    """Galloping onset of the square prism against 4 m ζ ω / (ρ b A1)."""
    zetas = np.linspace(0.001, 0.02, 20) if zetas is None else zetas
    m, f, b = 1.0, 2.0, 0.05
    out = []
    for z in zetas:
        st = spring_supported(m, [f], [z], dofs="y")
        lin = aero.linearise(wf.fields.Uniform().evaluate(np.zeros(1), np.zeros(1)),
                             ParkinsonSmithSquare(), diameter=b, wake_diameter=b)
        on = stability.critical_speed(stability.assemble(st, lin, RHO, b), 100.0,
                                      2 * math.pi * f)
        out.append((z, 4 * m * z * 2 * math.pi * f / (RHO * b * 2.69),
                    float(on.critical_speed[0])))
    return np.array(out)


def figure_default_map():
    """The built-in default case (OpenFOAM wake) — what `make demo` draws."""
    from wakeflutter.case import default_case_path

    return stability_map(default_case_path())


def figure_gaussian_map():
    return stability_map(GAUSS)


def figure_tilt_and_ratio():
    """Unstable fraction of the Gaussian-wake map against tilt and frequency ratio."""
    case = _case(sweep={"conductor.axis_angle": [-20.0, -10.0, 0.0, 10.0, 20.0],
                        "conductor.frequency_ratio": [1.0, 1.05, 1.1, 1.2, 1.3]})
    case["map"] = {**case["map"], "x": {"start": 4, "stop": 24, "num": 41},
                   "y": {"start": -3.5, "stop": 3.5, "num": 57}}
    ds = stability_map(case)
    frac = (ds.instability == stability.FLUTTER).mean(["x", "y"])
    vmin = ds.critical_speed.where(ds.instability == stability.FLUTTER).min(["x", "y"])
    return ds, frac, vmin


def figure_damping():
    """Lowest flutter speed of the Gaussian-wake map against damping ratio."""
    case = _case(sweep={"conductor.damping_ratio": [0.0025, 0.005, 0.01, 0.02, 0.04]})
    ds = stability_map(case)
    return ds, ds.critical_speed.where(ds.instability == stability.FLUTTER).min(["x", "y"])


def figure_routes(tmp: Path):
    """Velocity-field and force-field routes on the same (Gaussian) wake."""
    from wakeflutter.core.fields import CircularForceField
    from wakeflutter.io.fields import sample_force_field

    x = np.arange(2.0, 26.0001, 0.05)
    y = np.arange(-4.0, 4.0001, 0.05)
    ds = sample_force_field(CircularForceField(GaussianWake(1.0), 1.0), x, y, diameter=0.0281)
    p = tmp / "forces.nc"
    wf.write_field(ds, p)
    v = stability_map(GAUSS)
    forces = _case(map={"route": "force-field", "force_field": str(p)})
    del forces["conductor"]["drag_coefficient"]       # the force data give the forces
    f = stability_map(forces)
    return v, f


def figure_cfd_vs_gaussian(x_stations=(5.0, 10.0, 20.0)):
    """φx profiles of the OpenFOAM wake and of the Gaussian model fitted to it."""
    ds = wf.read_field(ROOT / "data" / "cylinder_wake_re100.nc")
    field = wf.open_field(ds)
    y = np.linspace(-4, 4, 161)
    prof = {xs: field.evaluate(np.full_like(y, xs), y)["phi_x"] for xs in x_stations}
    # Gaussian model with the same momentum deficit at the farthest station
    fit = fit_gaussian(ds)
    model = GaussianWake(*fit)
    mprof = {xs: model.evaluate(np.full_like(y, xs), y)["phi_x"] for xs in x_stations}
    return y, prof, mprof, fit


def fit_gaussian(ds):
    """Least-squares (CD, virtual origin) of the Gaussian model to φx for x ≥ 6 D."""
    from scipy.optimize import least_squares

    sub = ds.sel(x=slice(6.0, None))
    gx, gy = np.meshgrid(sub.x.values, sub.y.values)
    target = sub.phi_x.values

    def resid(p):
        r = GaussianWake(p[0], p[1]).evaluate(gx, gy)["phi_x"] - target
        return np.nan_to_num(r.ravel(), nan=1.0)

    sol = least_squares(resid, [1.0, 0.0], bounds=([0.05, -20.0], [5.0, 5.5]))
    return float(sol.x[0]), float(sol.x[1])


def figure_time_domain():
    """Growth rates of the nonlinear simulation at 0.95 and 1.05 of a critical speed."""
    from wakeflutter.simulate import simulate

    res = wf.analyze_point(GAUSS, 10.0, -1.0)
    out = []
    for f in (0.95, 1.05):
        ds = simulate(GAUSS, 10.0, -1.0, f * res.critical_speed, 300.0)
        out.append((f, ds.attrs["linear_growth_rate"], ds.attrs["measured_growth_rate"], ds))
    return res.critical_speed, out


SUBSPAN_CASE = ROOT / "examples" / "subspan.toml"


def _subspan(**span):
    from wakeflutter.case import load_case

    case = load_case(SUBSPAN_CASE)
    return case.with_updates({f"span.{k}": v for k, v in span.items()}) if span else case


def figure_span_convergence(x=6.0, y=-0.5, modes=(1, 3, 5, 7, 9), points=(6, 8, 12, 24, 48)):
    """Critical speed of the subspan example at one spacer-end position against the number
    of modes per plane (40 strips) and of strips (3 modes)."""
    from wakeflutter.engine.span import evaluate_spans

    def vc(**span):
        model = wf.build_model(_subspan(**span))
        return float(evaluate_spans(model, np.array([x]), np.array([y])).critical_speed[0])

    return ({m: vc(modes=m, points=40) for m in modes},
            {p: vc(modes=3, points=p) for p in points})


def figure_subspan_map():
    """The subspan example's map, and the section map at the subspan's midspan offset with
    the mode-1 frequencies (the single-section approximation of the same subspan)."""
    span = stability_map(_subspan())
    case = _subspan()
    f1 = float(span.attrs["span_natural_frequencies"][0])
    data = copy.deepcopy(case.data)
    for t in ("span", "turbulence", "response"):
        data.pop(t, None)
    data["conductor"]["frequencies"] = [f1, 1.1 * f1]
    section = stability_map(data, x=span.x.values, y=span.y.values - 0.3)
    return span, section


def figure_slanted_span(modes=(3, 5)):
    """A subspan whose ends sit 6 D apart across the stream (dy = −3 … +3 D along it):
    maps with 3 and 5 modes per plane, for the unstable mode and the modal convergence."""
    out = {}
    for m in modes:
        case = _subspan(modes=m, points=24,
                        profile={"z": [0.0, 1.0], "dy": [-3.0, 3.0], "dx": [0.0, 0.0],
                                 "interpolation": "linear"})
        out[m] = stability_map(case)
    return out


def figure_sagged_subspan(axial_stiffness=3.5e7):
    """The subspan example with its vertical modes from the cable's sag (Irvine, Drake
    EA ≈ 3.5e7 N) instead of the assumed frequency_ratio = 1.1."""
    data = copy.deepcopy(_subspan().data)
    for t in ("turbulence", "response"):
        data.pop(t, None)
    data["span"].pop("frequency_ratio")
    data["span"]["axial_stiffness"] = axial_stiffness
    return stability_map(data)


def figure_quad_bundle():
    """examples/quad_bundle.toml: a leeward subconductor in two superposed Gaussian wakes."""
    return stability_map(ROOT / "examples" / "quad_bundle.toml")


def figure_static_closed_forms():
    """Static-equilibrium onsets against closed forms: Flow B on the centreline (a fold at
    V² = 4 a³ k D / (27 C0 Q²)) and the rest-position divergence of Eq. 36 beside it."""
    import tomllib

    case = tomllib.loads((ROOT / "examples" / "flow_b.toml").read_text())
    c, f = case["conductor"], case["field"]
    k = c["mass"] * (2 * math.pi * c["frequencies"][0]) ** 2
    c0 = 0.5 * case["fluid"]["density"] * c["diameter"] * c["drag_coefficient"]
    q, a, d = f["strength"], f["distance"], c["diameter"]
    fold = math.sqrt(4 * a**3 * k * d / (27 * c0 * q**2))
    eq36 = math.sqrt(k * a**3 * d / (2 * c0 * q**2))
    rest = wf.analyze_point(case, 0.0, 0.0).critical_speed
    case["map"]["static_equilibrium"] = True
    static = wf.analyze_point(case, 0.0, 0.0)
    return {"fold": fold, "eq36": eq36, "rest": rest, "static": static.critical_speed,
            "static_kind": static.instability, "xi": static.deflected[0]}


def figure_buffeting(members=32, duration=300.0, fractions=(0.3, 0.55, 0.8), seed=2):
    """RMS against V0 by the spectral method for the subspan example at (6, −0.5) D, with
    Monte-Carlo points from the nonlinear time-domain simulation (section case of
    tests/test_response.py at the same position)."""
    from wakeflutter.response import buffeting_response
    from wakeflutter.simulate import simulate_buffeting

    section = {"title": "Drake section, Gaussian wake", "conductor": DRAKE,
               "field": {"model": "gaussian-wake"}, "map": {"speed_max": 60.0},
               "turbulence": {"intensity_u": 0.03, "intensity_v": 0.03, "length_scale": 5.0}}
    curve = buffeting_response(section, 6.0, -0.5)
    vc = curve.attrs["critical_speed"]
    mc = []
    for k, frac in enumerate(fractions):
        sim = simulate_buffeting(section, 6.0, -0.5, frac * vc, duration, members=members,
                                 seed=seed + k)
        mc.append((frac * vc, {c: (sim.attrs[f"variance_{c}"],
                                   sim.attrs[f"variance_{c}_standard_error"])
                               for c in ("u", "v")}))
    spectral = buffeting_response(section, 6.0, -0.5, speeds=[v for v, _ in mc])
    span = buffeting_response(_subspan(), 6.0, -0.5)
    return curve, mc, spectral, span


# --- the numbers docs/validation.md quotes ---------------------------------------------
# Each number quoted in docs/validation.md is followed by an HTML comment naming its key,
# e.g. ``8.64<!--n:time_domain.vc-->``; tests/test_validation.py recomputes every key it
# finds and checks the quoted digits, so a change of physics cannot leave the text behind.
# ``python scripts/validation.py`` also writes them to docs/validation_numbers.json.

_FIGURES: dict = {}


def figure_flow_lag():
    """Lowest onsets of an equal-frequency twin with and without flow lag (§11)."""
    return flow_lag_study.study()


def _lag(route, mu, zeta):
    def get():
        res = figure("flow_lag")["routes"][route][f"{mu:g}" if mu % 1 else f"{mu:.1f}"]
        return res[flow_lag_study.ZETAS.index(zeta)]["reduced_velocity"]
    return get


def figure(name: str):
    """The result of ``figure_<name>()``, computed once per process."""
    if name not in _FIGURES:
        if name == "routes":
            import tempfile

            with tempfile.TemporaryDirectory() as t:
                _FIGURES[name] = figure_routes(Path(t))
        else:
            _FIGURES[name] = globals()[f"figure_{name}"]()
    return _FIGURES[name]


def _summary(ds):
    from wakeflutter.maps import summarize

    return summarize(ds)


def _unstable(ds):
    return np.isin(ds.instability.values, stability.UNSTABLE_KINDS)


def _low(name, field):
    return lambda: _summary(figure(name))["lowest_critical_speed"][field]


def _count(name, kind):
    return lambda: _summary(figure(name))["counts"][kind]


def _pct_unstable(name):
    return lambda: 100 * _summary(figure(name))["fraction_unstable"]


def _tilt(quantity, angle, ratio):
    def get():
        _, frac, vmin = figure("tilt_and_ratio")
        arr = 100 * frac if quantity == "pct" else vmin
        return float(arr.sel(axis_angle=angle, frequency_ratio=ratio))
    return get


def _damping(zeta):
    return lambda: float(figure("damping")[1].sel(damping_ratio=zeta))


def _side_min(name, sign):
    def get():
        ds = figure(name)
        vc = ds.critical_speed.where(ds.instability == stability.FLUTTER)
        return float(vc.where(sign * ds.y > 0).min())
    return get


def _time_domain(which, factor=None):
    def get():
        vc, sims = figure("time_domain")
        if which == "vc":
            return vc
        row = next(r for r in sims if r[0] == factor)
        return row[1] if which == "linear" else row[2]
    return get


def _subspan_vs_section(what):
    def get():
        span, section = figure("subspan_map")
        a, b = span.critical_speed.values, section.critical_speed.values
        both = np.isfinite(a) & np.isfinite(b)
        ratio = a[both] / b[both]
        return {"both": both.sum(), "ratio_min": ratio.min(), "ratio_max": ratio.max(),
                "ratio_median": np.median(ratio),
                "only_span": (np.isfinite(a) & ~np.isfinite(b)).sum(),
                "only_section": (~np.isfinite(a) & np.isfinite(b)).sum()}[what]
    return get


def _slanted(what):
    def get():
        maps_ = figure("slanted_span")
        five, three = maps_[5], maps_[3]
        unstable = _unstable(five)
        higher = five["mode"].values >= 2
        a, b = three.critical_speed.values, five.critical_speed.values
        both = np.isfinite(a) & np.isfinite(b)
        rel = np.abs(a[both] / b[both] - 1)
        vc_hi = five.critical_speed.values[higher]
        return {"pct": 100 * unstable.mean(), "unstable": unstable.sum(),
                "higher": higher.sum(), "mode2": (five["mode"].values == 2).sum(),
                "mode3": (five["mode"].values == 3).sum(),
                "lowest_higher": vc_hi.min(), "median_pct": 100 * np.median(rel),
                "p95_pct": 100 * np.quantile(rel, 0.95), "max_pct": 100 * rel.max(),
                "only_three": (np.isfinite(a) & ~np.isfinite(b)).sum()}[what]
    return get


def _sag(what):
    def get():
        ds = figure("sagged_subspan")
        f = ds.attrs["span_natural_frequencies"]
        low = _summary(ds)["lowest_critical_speed"]
        return {"ratio1": f[3] / f[0], "f1v": f[3], "f1h": f[0], "pct": 100 *
                _summary(ds)["fraction_unstable"], "vmin": low["speed"],
                "fmin": low["frequency"]}[what]
    return get


def _convergence(kind, n):
    def get():
        by_modes, by_points = figure("span_convergence")
        return (by_modes if kind == "modes" else by_points)[n]
    return get


def _cfd(what):
    def get():
        _, prof, mprof, fit = figure("cfd_vs_gaussian")
        if what == "cd":
            return fit[0]
        if what == "origin":
            return fit[1]
        src, xs = what.split("@")
        p = (prof if src == "cfd" else mprof)[float(xs)]
        return p[len(p) // 2]
    return get


NUMBERS = {
    **turbulent_wake_figure.NUMBERS,
    **{f"lag.{r[0]}.{mu:g}.{z:g}": _lag(r, mu, z) for r in ("velocity-field", "force-field")
       for mu in flow_lag_study.MUS for z in flow_lag_study.ZETAS},
    **{f"lag.slope.{mu:g}": (lambda mu=mu: figure("flow_lag")["slopes"]["force-field"][
        f"{mu:g}" if mu % 1 else f"{mu:.1f}"]) for mu in flow_lag_study.MUS},
    "quad.pct": _pct_unstable("quad_bundle"),
    "quad.vmin": _low("quad_bundle", "speed"),
    "quad.xmin": _low("quad_bundle", "x"),
    "quad.ymin": _low("quad_bundle", "y"),
    **{f"static.{k}": (lambda k=k: figure("static_closed_forms")[k])
       for k in ("fold", "eq36", "rest", "static", "xi")},
    "default.positions": lambda: _summary(figure("default_map"))["positions"],
    "default.pct": _pct_unstable("default_map"),
    "default.flutter": _count("default_map", "flutter"),
    "default.divergence": _count("default_map", "divergence"),
    "default.vmin": _low("default_map", "speed"),
    "default.fmin": _low("default_map", "frequency"),
    "default.xmin": _low("default_map", "x"),
    "default.ymin": _low("default_map", "y"),
    "default.vmin_pos": _side_min("default_map", +1),
    "default.flagged": lambda: int((figure("default_map")["field_confidence"] > 0).sum()),
    "default.spread_max": lambda: 100 * float(
        (figure("default_map")["critical_speed_spread"]
         / figure("default_map")["critical_speed"]).max()),
    "gauss.pct": _pct_unstable("gaussian_map"),
    "gauss.flutter": _count("gaussian_map", "flutter"),
    "gauss.divergence": _count("gaussian_map", "divergence"),
    "gauss.vmin": _low("gaussian_map", "speed"),
    "gauss.fmin": _low("gaussian_map", "frequency"),
    "gauss.xmin": _low("gaussian_map", "x"),
    "gauss.ymin": _low("gaussian_map", "y"),
    **{f"tilt.{q}.{g:g}.{r:g}": _tilt(q, g, r) for q in ("pct", "vmin")
       for g in (0.0, 10.0, 20.0) for r in (1.05, 1.1, 1.2, 1.3)},
    **{f"damping.{z:g}": _damping(z) for z in (0.0025, 0.005, 0.01, 0.02, 0.04)},
    "cfd.cd": _cfd("cd"), "cfd.origin": _cfd("origin"),
    **{f"cfd.{src}@{xs:g}": _cfd(f"{src}@{xs}") for src in ("cfd", "model")
       for xs in (5.0, 10.0, 20.0)},
    "time_domain.vc": _time_domain("vc"),
    "time_domain.max_rel": lambda: max(abs(r[2] / r[1] - 1) for r in figure("time_domain")[1]),
    **{f"time_domain.{w}.{f:g}": _time_domain(w, f) for w in ("linear", "measured")
       for f in (0.95, 1.05)},
    "subspan.positions": lambda: _summary(figure("subspan_map")[0])["positions"],
    "subspan.pct": lambda: 100 * _summary(figure("subspan_map")[0])["fraction_unstable"],
    "subspan.flutter": lambda: _summary(figure("subspan_map")[0])["counts"]["flutter"],
    "subspan.divergence": lambda: _summary(figure("subspan_map")[0])["counts"]["divergence"],
    **{f"subspan.{k}": (lambda k=k: _summary(figure("subspan_map")[0])
                        ["lowest_critical_speed"][k])
       for k in ("speed", "frequency", "mode", "x", "y")},
    "section.pct": lambda: 100 * _summary(figure("subspan_map")[1])["fraction_unstable"],
    "section.flutter": lambda: _summary(figure("subspan_map")[1])["counts"]["flutter"],
    "section.divergence": lambda: _summary(figure("subspan_map")[1])["counts"]["divergence"],
    "section.vmin": lambda: _summary(figure("subspan_map")[1])["lowest_critical_speed"]
    ["speed"],
    **{f"span_vs_section.{k}": _subspan_vs_section(k) for k in
       ("both", "ratio_min", "ratio_max", "ratio_median", "only_span", "only_section")},
    **{f"convergence.modes.{m}": _convergence("modes", m) for m in (1, 3, 5, 7, 9)},
    **{f"convergence.points.{p}": _convergence("points", p) for p in (6, 8, 12, 24, 48)},
    **{f"sag.{k}": _sag(k) for k in ("ratio1", "f1v", "f1h", "pct", "vmin", "fmin")},
    **{f"slanted.{k}": _slanted(k) for k in
       ("pct", "unstable", "higher", "mode2", "mode3", "lowest_higher", "median_pct",
        "p95_pct", "max_pct", "only_three")},
}


def number(key: str) -> float:
    """The value behind a key quoted in docs/validation.md."""
    return float(NUMBERS[key]())



def main():

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from wakeflutter.plot.maps import plot_map, plot_simulation

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "figures")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)

    rows = figure("flow_b")
    fig, ax = plt.subplots(figsize=(5, 4.5), constrained_layout=True)
    ax.loglog(rows[:, 0], rows[:, 1], "o", ms=4)
    lim = [rows.min() * 0.8, rows.max() * 1.2]
    ax.plot(lim, lim, "k-", lw=0.8)
    ax.set_xlabel("Eq. 36 critical speed [m/s]")
    ax.set_ylabel("wakeflutter critical speed [m/s]")
    ax.set_title(f"Flow B, 60 random cases; max rel. diff "
                 f"{np.abs(rows[:, 1] / rows[:, 0] - 1).max():.1e}")
    fig.savefig(out / "flow_b.png", dpi=130)
    plt.close(fig)

    ps = figure("parkinson_smith")
    fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
    ax.plot(ps[:, 0], ps[:, 1], "k-", label="4 m ζ ω / (ρ b A1)")
    ax.plot(ps[:, 0], ps[:, 2], "o", ms=4, label="wakeflutter")
    ax.set_xlabel("damping ratio ζ")
    ax.set_ylabel("galloping onset U [m/s]")
    ax.legend()
    ax.set_title("Parkinson–Smith square prism, 1 DOF")
    fig.savefig(out / "parkinson_smith.png", dpi=130)
    plt.close(fig)

    flow_lag_study.figure(figure("flow_lag"), out / "flow_lag_study.png")
    plot_map(figure("default_map"), out / "default_map.png", contours=[10, 20, 30, 40])
    plot_map(figure("gaussian_map"), out / "gaussian_map.png", contours=[10, 20, 30, 40],
             title="Gaussian wake (CD = 1), Drake conductor, tilt 10°, f2/f1 = 1.1")

    ds, frac, vmin = figure("tilt_and_ratio")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for g in frac.axis_angle.values:
        a1.plot(frac.frequency_ratio, 100 * frac.sel(axis_angle=g), "o-", label=f"{g:g}°")
        a2.plot(vmin.frequency_ratio, vmin.sel(axis_angle=g), "o-", label=f"{g:g}°")
    a1.set_xlabel("f2 / f1")
    a1.set_ylabel("flutter positions [% of map]")
    a2.set_xlabel("f2 / f1")
    a2.set_ylabel("lowest flutter speed [m/s]")
    a1.legend(title="axis tilt")
    fig.suptitle("Gaussian wake: dependence on axis tilt and frequency ratio")
    fig.savefig(out / "tilt_ratio.png", dpi=130)
    plt.close(fig)

    _, vd = figure("damping")
    fig, ax = plt.subplots(figsize=(5, 4), constrained_layout=True)
    ax.plot(vd.damping_ratio, vd, "o-")
    ax.set_xlabel("damping ratio ζ (both axes)")
    ax.set_ylabel("lowest flutter speed on the map [m/s]")
    ax.set_title("More damping raises the critical speed")
    fig.savefig(out / "damping.png", dpi=130)
    plt.close(fig)

    v, f = figure("routes")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True, sharey=True)
    for ax, d, name in zip(axes, (v, f), ("velocity-field route", "force-field route"),
                           strict=True):
        cf = ax.contourf(d.x, d.y, d.critical_speed, levels=np.linspace(0, 60, 13),
                         cmap="viridis_r")
        ax.set_title(name)
        ax.set_xlabel("x / D")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y / D")
    fig.colorbar(cf, ax=axes, label="critical speed [m/s]")
    fig.savefig(out / "routes.png", dpi=130)
    plt.close(fig)

    y, prof, mprof, fit = figure("cfd_vs_gaussian")
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    for k, xs in enumerate(prof):
        ax.plot(y, prof[xs], color=f"C{k}", label=f"OpenFOAM x = {xs:g} D")
        ax.plot(y, mprof[xs], "--", color=f"C{k}", label=f"Gaussian x = {xs:g} D")
    ax.set_xlabel("y / D")
    ax.set_ylabel("φx")
    ax.set_title(f"Re = 100 CFD wake vs Gaussian (CD = {fit[0]:.2f}, x_v = {fit[1]:.2f} D)")
    ax.legend(fontsize=7)
    fig.savefig(out / "cfd_vs_gaussian.png", dpi=130)
    plt.close(fig)

    _, sims = figure("time_domain")
    plot_simulation(sims[1][3], out / "time_domain.png")

    by_modes, by_points = figure("span_convergence")
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    ref_m = list(by_modes.values())[-1]
    ms = list(by_modes)
    a1.semilogy(ms[:-1], [abs(by_modes[m] - ref_m) / ref_m for m in ms[:-1]], "o-")
    a1.set_xlabel("modes per plane (odd: a symmetric profile couples no even mode)")
    a1.set_ylabel(f"|V_cr − V_cr({ms[-1]} modes)| / V_cr")
    a1.set_title("modal convergence (40 strips)")
    ref_p = list(by_points.values())[-1]
    ps = list(by_points)
    a2.semilogy(ps[:-1], [max(abs(by_points[p] - ref_p) / ref_p, 1e-17) for p in ps[:-1]],
                "o-")
    a2.set_xlabel("Gauss strips along the span")
    a2.set_ylabel(f"|V_cr − V_cr({ps[-1]} strips)| / V_cr")
    a2.set_title("quadrature convergence (3 modes)")
    fig.suptitle("Subspan example at (6, −0.5) D: V_cr = " f"{ref_m:.6f} m/s")
    fig.savefig(out / "span_convergence.png", dpi=130)
    plt.close(fig)

    span_map, section_map = figure("subspan_map")
    plot_map(span_map, out / "subspan_map.png", contours=[10, 20, 30, 40],
             title="60 m subspan (3 modes per plane, midspan 0.3 D low), by spacer-end "
                   "position")
    fig, ax = plt.subplots(figsize=(6, 4.5), constrained_layout=True)
    a = span_map.critical_speed.values.ravel()
    b = section_map.critical_speed.values.ravel()
    ok = np.isfinite(a) & np.isfinite(b)
    ax.loglog(b[ok], a[ok], ".", ms=3)
    lim = [min(a[ok].min(), b[ok].min()) * 0.9, max(a[ok].max(), b[ok].max()) * 1.1]
    ax.plot(lim, lim, "k-", lw=0.8)
    ax.set_xlabel("section at the midspan position, mode-1 frequencies [m/s]")
    ax.set_ylabel("subspan (strip theory, 3 modes) [m/s]")
    ax.set_title("critical speeds: subspan against one section")
    fig.savefig(out / "subspan_vs_section.png", dpi=130)
    plt.close(fig)

    slanted = figure("slanted_span")
    plot_map(slanted[5], out / "slanted_span_map.png", contours=[10, 20, 30, 40],
             title="subspan across the wake (dy −3 … +3 D), 5 modes per plane")

    plot_map(figure("sagged_subspan"), out / "sagged_subspan_map.png",
             contours=[10, 20, 30, 40],
             title="the same subspan, vertical modes from its sag (EA = 3.5e7 N, λ² = 1.46)")

    plot_map(figure("quad_bundle"), out / "quad_bundle_map.png", contours=[10, 20, 30])

    curve, mc, _, span_resp = figure("buffeting")
    from wakeflutter.plot.response import plot_response

    plot_response(span_resp, out / "subspan_response.png")
    fig, ax = plt.subplots(figsize=(6.5, 4.5), constrained_layout=True)
    d = DRAKE["diameter"]
    for k, comp in enumerate(("u", "v")):
        ax.plot(curve.speed, curve.displacement_rms.sel(component=comp) / d, color=f"C{k}",
                label=f"spectral, {comp}")
        for v, res in mc:
            var, se = res[comp]
            lo, hi = math.sqrt(max(var - 2 * se, 0)), math.sqrt(var + 2 * se)
            ax.errorbar([v], [math.sqrt(var) / d], yerr=[[(math.sqrt(var) - lo) / d],
                                                        [(hi - math.sqrt(var)) / d]],
                        fmt="o", color=f"C{k}", ms=5, capsize=3)
    ax.axvline(curve.attrs["critical_speed"], color="C3", ls="--", label="critical speed")
    ax.set_yscale("log")
    ax.set_xlabel("V0 [m/s]")
    ax.set_ylabel("RMS displacement / D")
    ax.set_title("buffeting: spectral method (lines) vs nonlinear Monte Carlo\n"
                 "(points: 32 members × 300 s, ±2 standard errors)")
    ax.legend(fontsize=8)
    fig.savefig(out / "buffeting_mc.png", dpi=130)
    plt.close(fig)
    import json

    values = {k: number(k) for k in NUMBERS}
    (ROOT / "docs" / "validation_numbers.json").write_text(json.dumps(values, indent=1) + "\n")
    print(f"figures written to {out}; numbers to docs/validation_numbers.json")


if __name__ == "__main__":
    main()
