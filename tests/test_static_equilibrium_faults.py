"""Regression tests for the static-equilibrium and kind faults of issue 11, each against a
value derived independently: a closed form, or the reference of tests/reference_model.py
(nonlinear forces, its own Newton equilibrium with the twist, complex-step linearisation,
eigenvalue scan)."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import wakeflutter

from . import reference_model as rm

RHO = 1.225


def _toml(mapping: dict) -> str:
    """A case mapping (tables of scalars, strings and lists) as TOML text."""
    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return repr(float(v)) if isinstance(v, float) else str(v)

    out = []
    for table, keys in mapping.items():
        out.append(f"[{table}]")
        out += [f"{k} = {value(v)}" for k, v in keys.items()]
    return "\n".join(out) + "\n"


# --- fault 1: the static twist enters the angle of attack ------------------------------------

C0, C1, C2 = 0.02, 0.3, 0.5            # cm = c0 + c1 α + c2 α², α in rad
J, F_THETA, B = 5e-4, 2.0, 0.03


def _torsion_model(half_range=30.0, step=1.0):
    return rm.Model(
        x0=0.0, y0=0.0, field=rm.UniformFlow(), dofs="t", diameter=B, mass=2.0,
        frequencies=(1.0,), damping_ratios=(0.01,), inertia=J, torsion_frequency=F_THETA,
        torsion_damping_ratio=0.01,
        section=rm.PolynomialSection(cd=(1.2,), cl=(0.0,), cm=(C0, C1, C2),
                                     half_range=half_range, step=step),
        speed_max=40.0, static_equilibrium=True)


def torsion_fold_speed():
    """Kθ θ = q CM(θ), q = ½ρb²V0², Kθ = J (2π fθ)² (uniform flow: β = 0, α = θ, and a
    positive CM turns the section counter-clockwise, raising α). The quadratic
    c2 q θ² + (c1 q − Kθ) θ + c0 q = 0 loses its real roots (the branch from θ = 0 folds)
    where (Kθ − c1 q)² = 4 c0 c2 q², i.e. q = Kθ / (c1 + 2√(c0 c2)); the fold is at
    θ = √(c0/c2) = 0.2 rad."""
    k_theta = J * (2 * math.pi * F_THETA) ** 2
    q = k_theta / (C1 + 2 * math.sqrt(C0 * C2))
    return math.sqrt(q / (0.5 * RHO * B * B))


def test_closed_form_fold_speed_is_16_925():
    assert torsion_fold_speed() == pytest.approx(16.925, abs=5e-4)


def test_reference_finds_the_closed_form_fold():
    """The reference itself against the closed form (1e-8: its bisection is 1e-10)."""
    on = rm.onset(_torsion_model())
    assert on.kind == "divergence"
    assert on.critical_speed == pytest.approx(torsion_fold_speed(), rel=1e-8)
    assert on.state[0] == pytest.approx(math.sqrt(C0 / C2), rel=1e-3)


def test_torsion_only_fold_is_a_divergence(tmp_path):
    """Issue 11, fault 1: `point` said 12.0 m/s, flutter, 1.67 Hz."""
    res = wakeflutter.analyze_point(rm.case_mapping(_torsion_model(), tmp_path), x=0.0, y=0.0)
    assert res.instability == "divergence"
    assert res.critical_speed == pytest.approx(torsion_fold_speed(), rel=1e-6)
    assert res.frequency == 0.0


def _coupled_twist_model():
    """Heave and twist in uniform flow, static equilibrium: the twist changes α and so the
    lift and moment slopes about which the section is linearised."""
    return rm.Model(
        x0=0.0, y0=0.0, field=rm.UniformFlow(), dofs="yt", diameter=0.03, mass=2.0,
        frequencies=(1.0,), damping_ratios=(0.005,), inertia=4e-4, torsion_frequency=1.6,
        torsion_damping_ratio=0.005, orientation=0.0, rotation_radius=0.0,
        section=rm.PolynomialSection(cd=(1.2, 0.0, 0.4), cl=(0.0, -1.5, 0.0, 2.0),
                                     cm=(0.03, 0.1, 0.8)),
        speed_max=60.0, static_equilibrium=True)


def test_coupled_twist_onset_matches_the_reference(tmp_path):
    model = _coupled_twist_model()
    ref = rm.onset(model)
    assert ref.critical_speed is not None          # the case is built to have an onset
    res = wakeflutter.analyze_point(rm.case_mapping(model, tmp_path), x=0.0, y=0.0)
    assert res.instability == ref.kind
    assert res.critical_speed == pytest.approx(ref.critical_speed, rel=1e-6)


def test_simulate_linear_growth_rate_is_the_equilibrium_eigenvalue(tmp_path):
    """`wakeflutter simulate` reports the least stable eigenvalue about the static
    equilibrium (with its twist) as linear_growth_rate: it must be the reference's (1e-6),
    and the growth it measures from its own nonlinear response must agree with it (10 %:
    an envelope fit over a finite record of a lightly damped pair)."""
    model = _coupled_twist_model()
    ref = rm.onset(model)
    speed = float(0.8 * ref.critical_speed)
    q = np.zeros(2)
    for v in np.linspace(speed / 50, speed, 50):       # continued from rest, as the reference
        q = model.newton(v, q)
    lam = model.eigenvalues(q[None], np.array([speed]))[0]
    growth = float(lam.real.max())
    case = rm.case_mapping(model, tmp_path)
    path = tmp_path / "case.toml"
    path.write_text(_toml(case))
    out = tmp_path / "sim.nc"
    subprocess.run([sys.executable, "-m", "wakeflutter", "simulate", str(path), "--x", "0",
                    "--y", "0", "--speed", str(speed), "--duration", "120", "-o", str(out)],
                   check=True, capture_output=True)
    with xr.open_dataset(out) as ds:
        attrs = dict(ds.attrs)
    assert attrs["linear_growth_rate"] == pytest.approx(growth, rel=1e-6)
    assert attrs["measured_growth_rate"] == pytest.approx(growth, rel=0.1)


# --- fault 2: a loss of equilibrium is a divergence (Flow B, static equilibrium) ---------------

FLOW_B_Y = np.linspace(-2.0, 2.0, 11)


def _flow_b_model(y0):
    return rm.Model(x0=0.0, y0=float(y0), field=rm.SinkFlow(2.0, 5.0), dofs="xy",
                    diameter=0.03, mass=2.0, frequencies=(1.0, 1.2),
                    damping_ratios=(0.01, 0.01), axis_angle=0.0,
                    section=rm.PolynomialSection(cd=(1.1,)), speed_max=400.0,
                    static_equilibrium=True)


@pytest.mark.parametrize("y0", FLOW_B_Y)
def test_flow_b_static_equilibrium_kinds(y0, tmp_path):
    """examples/flow_b.toml with static equilibrium along x = 0: the kind and onset of the
    reference at every position (where the blown-back equilibrium folds, a divergence)."""
    model = _flow_b_model(y0)
    ref = rm.onset(model)
    res = wakeflutter.analyze_point(rm.case_mapping(model, tmp_path), x=0.0, y=float(y0))
    assert res.instability == ref.kind, (ref.critical_speed, res.critical_speed, res.frequency)
    assert res.critical_speed == pytest.approx(ref.critical_speed, rel=1e-6)
    if res.instability == "flutter":
        # never flutter where the re-solve just above the onset is stable
        unstable, _, _ = rm._unstable(model, res.critical_speed * (1 + 1e-6), ref.state)
        assert unstable


# --- fault 3: a Newton trial step outside the table is not an error -----------------------------


def test_trial_step_outside_a_narrow_table_does_not_abort(tmp_path):
    """The torsion fold case with a table of ±14 deg only: the equilibrium reaches
    √(c0/c2) = 0.2 rad = 11.46 deg at the fold (inside), but Newton's iterates near the fold,
    where its Jacobian is singular, and beyond it, where there is no root, go anywhere. The
    answer is the closed-form fold (divergence), not 'outside the table'."""
    model = _torsion_model(half_range=14.0, step=0.5)
    assert math.degrees(math.sqrt(C0 / C2)) < 14.0
    ref = rm.onset(model)
    assert ref.critical_speed == pytest.approx(torsion_fold_speed(), rel=1e-8)
    res = wakeflutter.analyze_point(rm.case_mapping(model, tmp_path), x=0.0, y=0.0)
    assert res.instability == "divergence"
    assert res.critical_speed == pytest.approx(torsion_fold_speed(), rel=1e-6)


def _lift_model(half_range=10.0):
    """Strong mean lift near a sink (Flow B): the lift blows the conductor across the flow,
    which turns β, so the equilibrium's angle of attack grows with V0."""
    return rm.Model(x0=0.0, y0=0.0, field=rm.SinkFlow(2.0, 8.0), dofs="xy", diameter=0.03,
                    mass=2.0, frequencies=(1.0, 1.1), damping_ratios=(0.01, 0.01),
                    axis_angle=0.0,
                    section=rm.PolynomialSection(cd=(1.2, 0.0, 0.5), cl=(0.8, 0.5),
                                                 half_range=half_range, step=0.5),
                    speed_max=200.0, static_equilibrium=True)


def _branch_alpha(model, ref, speeds):
    """|α| [deg] of the reference's own equilibrium, followed densely from its last scan
    state up to (and including) ``speeds``."""
    q = ref.branch[1][-1]
    out = []
    for v in speeds:
        q = model.newton(v, q)
        out.append(abs(float(model.alpha_range(q[None], np.array([v]))[0])))
    return np.array(out)


def test_strong_mean_lift_with_a_wide_table_folds_inside_it(tmp_path):
    # ±15°: the branch stays inside the table up to its fold (|α| ≈ 10.5° there), so trial
    # iterates beyond the table's end must not abort the map and the fold is a divergence
    model = _lift_model(15.0)
    ref = rm.onset(model)
    assert ref.kind == "divergence" and ref.critical_speed is not None
    dense = np.linspace(ref.branch[0][-1], ref.critical_speed * (1 - 1e-9), 50)
    assert _branch_alpha(model, ref, dense).max() < 15.0
    res = wakeflutter.analyze_point(rm.case_mapping(model, tmp_path), x=0.0, y=0.0)
    assert res.instability == ref.kind
    assert res.critical_speed == pytest.approx(ref.critical_speed, rel=1e-6)


def test_strong_mean_lift_leaving_a_narrow_table_is_no_data(tmp_path):
    # ±10°: the reference's scan samples stop at 43.0 m/s (|α| = 9.69°) and its fold is at
    # 43.10 m/s, but followed densely the equilibrium crosses 10° first (about 43.06 m/s):
    # the converged equilibrium leaves the table before any onset, which is no-data
    # reason 3 (issue #11: only a converged equilibrium outside the table is reason 3)
    model = _lift_model(10.0)
    ref = rm.onset(model)
    dense = np.linspace(ref.branch[0][-1], ref.critical_speed * (1 - 1e-9), 200)
    alpha = _branch_alpha(model, ref, dense)
    assert alpha.max() > 10.0 > alpha[0]
    res = wakeflutter.analyze_point(rm.case_mapping(model, tmp_path), x=0.0, y=0.0)
    assert res.instability == "no-data"
    assert res.reason == "angle_outside_coefficient_table"


# --- fault 4: relative Newton tolerance (Flow A, huge deflections) ------------------------------


@pytest.mark.parametrize("y0", [0.0, 1.5])
def test_flow_a_untilted_static_equilibrium_is_stable_at_every_speed(y0, tmp_path):
    """Paper §5: with untilted springs Flow A gives M, C + C′ and K + K′ whose
    characteristic polynomial factors into two damped oscillators (K′ upper triangular),
    at every speed. The mean drag blows the conductor downstream by ½ρbV0²CD φx²/(mωx²),
    thousands of D at 1500 m/s, which does not change φ (φ depends on y only) nor the
    (zero) mean lift: still stable. The reference agrees."""
    model = rm.Model(x0=0.0, y0=y0, field=rm.ShearFlow(10.0), dofs="xy", diameter=0.03,
                     mass=2.0, frequencies=(1.0, 1.2), damping_ratios=(0.01, 0.01),
                     section=rm.PolynomialSection(cd=(1.1,)), speed_max=1500.0,
                     static_equilibrium=True)
    ref = rm.onset(model, num=300)
    assert ref.kind == "stable"
    res = wakeflutter.analyze_point(rm.case_mapping(model, tmp_path), x=0.0, y=y0)
    assert res.instability == "stable"
    assert res.critical_speed is None


# --- fault 5: a one-translation-DOF oscillatory onset is galloping ------------------------------


def _square_case(folder=None):
    return {"fluid": {"density": RHO},
            "conductor": {"diameter": 0.03, "mass": 2.0, "frequencies": [1.0],
                          "damping_ratios": [0.01], "section": "square",
                          "degrees_of_freedom": "y"},
            "field": {"model": "uniform"},
            "map": {"speed_max": 20.0, "x": [0.0], "y": [0.0]}}


def den_hartog_speed(mass=2.0, f=1.0, zeta=0.01, b=0.03, a1=2.69):
    """One across-wind DOF in uniform flow: Fy = k|W|(CD Wy + CL Wx), W = (V0, −v̇),
    α = −β ≈ v̇/V0, so ∂Fy/∂v̇ = k V0 (CL,α − CD) and the total damping
    2mζω − ½ρbV0 (CL,α − CD) vanishes at V0 = 4mωζ / (ρ b (CL,α − CD)). For the
    Parkinson–Smith square (body-axis CFx = 2, CFy = A1 tan α − …, referenced to ½ρU²b),
    CL = Cx sin α + Cy cos α gives CL,α(0) = CFx + A1 and CD(0) = CFx, so
    CL,α − CD = A1 (Den Hartog's dCL/dα + CD < 0 in his α, of the opposite sign)."""
    return 4 * mass * (2 * math.pi * f) * zeta / (RHO * b * a1)


def test_square_prism_gallops_at_the_den_hartog_speed():
    res = wakeflutter.analyze_point(_square_case(), x=0.0, y=0.0)
    assert res.instability == "galloping"
    assert res.critical_speed == pytest.approx(den_hartog_speed(), rel=1e-6)
    # no aerodynamic stiffness in uniform flow: the onset is at the structural frequency
    assert res.frequency == pytest.approx(1.0, rel=1e-9)


def test_square_prism_map_flags_galloping():
    ds = wakeflutter.stability_map(_square_case())
    flags = ds["instability"]
    assert int(flags.values.ravel()[0]) == 4
    meanings = flags.attrs["flag_meanings"].split()
    values = list(np.asarray(flags.attrs["flag_values"]).ravel())
    assert meanings[-1] == "galloping"
    assert dict(zip(values, meanings, strict=True))[4] == "galloping"
    assert float(ds["critical_speed"].values.ravel()[0]) == pytest.approx(den_hartog_speed(),
                                                                          rel=1e-6)
