"""wakeflutter against an independent reference (tests/reference_model.py) on seeded random
configurations: every DOF set (xy, xyt, yt, t, x, y), both routes, circular and tabulated
sections, with and without ``[map] static_equilibrium``, random tilt, frequency ratio,
damping, orientation and position.

The reference works from the nonlinear forces only (its own fields and sections, Newton
equilibrium with the twist, complex-step linearisation, eigenvalue scan and bisection to
1e-10); the package is called through ``wakeflutter.analyze_point`` alone. Agreement
required: critical speed to 1e-6 relative — the package refines its static-equilibrium
onset to 1e-9 and its polynomial onset to rounding, the reference to 1e-10, and on the
force-field route the reference's central differences (step 1e-5 of D and of V0 D) carry a
truncation error ~1e-10 and a rounding error ~1e-11 of the matrices — the kind exactly, and
the onset frequency to 1e-5 relative (it follows the speed, with the eigenvalue's own
sensitivity).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

import wakeflutter

from . import reference_model as rm

# (dofs, route, section, static equilibrium); 36 configurations
SPECS = (
    [(d, "velocity-field", "table", s) for d in ("xy", "xyt", "yt", "t", "x", "y")
     for s in (False, True)]
    + [(d, "velocity-field", "circular", s) for d in ("xy", "x", "y") for s in (False, True)]
    + [(d, "velocity-field", "table", s) for d in ("xy", "xyt", "yt", "t") for s in (False, True)]
    + [(d, "force-field", "circular", s) for d in ("xy", "x", "y") for s in (False, True)]
    + [("xy", "velocity-field", "circular", False), ("xy", "velocity-field", "table", True),
       ("xyt", "velocity-field", "table", True), ("xy", "force-field", "circular", True)]
)


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _field(rng, dofs, route):
    if route == "force-field":
        # the force data are given on x in [2, 62], y in [-6, 6] D; the lift varies near y = 0
        flow = (rm.UniformFlow(_u(rng, 0.8, 1.2), _u(rng, -8, 8)) if rng.integers(2)
                else rm.GaussianWakeFlow(_u(rng, 0.9, 1.3), _u(rng, -2, 1)))
        return flow, (_u(rng, 3, 8), _u(rng, -0.5, 0.5))
    if dofs == "x":
        # uniform and shear flows do not depend on x: an along-wind DOF is always stable there
        kinds = ("gaussian", "sink")
    else:
        kinds = ("uniform", "gaussian", "sink", "shear", "gaussian")
    kind = kinds[int(rng.integers(len(kinds)))]
    if kind == "uniform":
        return rm.UniformFlow(_u(rng, 0.8, 1.2), _u(rng, -8, 8)), (0.0, 0.0)
    if kind == "shear":
        return rm.ShearFlow(_u(rng, 5, 20)), (0.0, _u(rng, -2, 2))
    if kind == "sink":
        return rm.SinkFlow(_u(rng, 1, 3), _u(rng, 4, 8)), (_u(rng, -2, 0), _u(rng, -1.5, 1.5))
    return (rm.GaussianWakeFlow(_u(rng, 0.9, 1.3), _u(rng, -2, 1)),
            (_u(rng, 6, 20), _u(rng, -2, 2)))


def _section(rng, kind, dofs):
    if kind == "circular":
        return rm.PolynomialSection(cd=(_u(rng, 0.9, 1.3),))
    # a single across-wind DOF gallops where CL' - CD > 0 (our α): make that common
    lift_slope = (-2.5, 2.5) if dofs != "y" else (0.5, 4.0)
    while True:
        sec = rm.PolynomialSection(
            cd=(_u(rng, 0.9, 1.5), _u(rng, -0.3, 0.3), _u(rng, 0, 0.8), _u(rng, -0.3, 0.3)),
            cl=(_u(rng, -0.3, 0.3), _u(rng, *lift_slope), _u(rng, -0.5, 0.5), _u(rng, -0.5, 0.5)),
            cm=(_u(rng, -0.05, 0.05), _u(rng, -0.4, 0.4), _u(rng, -0.3, 0.3),
                _u(rng, -0.2, 0.2)))
        if np.all(sec(np.radians(sec.table_angles()))[0] > 0.2):
            return sec


def draw(index: int, attempt: int = 0) -> rm.Model:
    dofs, route, section, static = SPECS[index]
    rng = np.random.default_rng([20261214, index, attempt])
    fld, (x0, y0) = _field(rng, dofs, route)
    # Price's force data are measured over a limited region: stiffer, heavier conductors
    # there, so that the static deflection stays inside it
    f1 = _u(rng, 0.8, 1.5) if route == "velocity-field" else _u(rng, 1.5, 2.5)
    mass = _u(rng, 1.0, 3.0) if route == "velocity-field" else _u(rng, 2.0, 4.0)
    model = rm.Model(
        x0=x0, y0=y0, field=fld, section=_section(rng, section, dofs), dofs=dofs,
        diameter=_u(rng, 0.02, 0.04), mass=mass,
        frequencies=(f1, f1 * _u(rng, 0.85, 1.25)),
        damping_ratios=(_u(rng, 0.002, 0.02), _u(rng, 0.002, 0.02)),
        axis_angle=_u(rng, -45, 45), inertia=_u(rng, 2e-4, 1e-3),
        torsion_frequency=_u(rng, 1.5, 4.0), torsion_damping_ratio=_u(rng, 0.005, 0.02),
        orientation=_u(rng, -10, 10), rotation_radius=_u(rng, 0.0, 0.01),
        speed_max=_u(rng, 40, 120), static_equilibrium=static, route=route)
    if route == "force-field":
        # lift away from the centre line (cl1 < 0) and drag rising downstream: data with
        # a divergence or a flutter within reach of the draw's speeds
        model.force_data = rm.ForceData(cd0=_u(rng, 1.0, 1.4), cd1=_u(rng, 0.3, 0.9),
                                        cl1=-_u(rng, 0.3, 1.5), width=_u(rng, 0.6, 1.2),
                                        decay=_u(rng, 3, 10))
    return model


def _admissible(model: rm.Model, on: rm.Onset) -> bool:
    """The reference's branch up to the onset stays where the package has data: inside the
    table (with a 5 deg margin), the field grid and a forward flow."""
    speeds, states = on.branch
    if not len(speeds):
        return True
    full = model._full(states)
    x = model.x0 + full[:, 0] / model.diameter
    y = model.y0 + full[:, 1] / model.diameter
    px, py = model.field(x, y)
    if not np.all(np.isfinite(px)) or np.min(px) < 0.05:
        return False
    if model.route == "force-field":
        fd = model.force_data
        return bool(np.all((x > fd.x_grid[0] + 0.5) & (x < fd.x_grid[1] - 0.5)
                           & (y > fd.y_grid[0] + 0.5) & (y < fd.y_grid[1] - 0.5)))
    if model.section.is_circular:
        return True
    alpha = np.degrees(model.angle_of_attack(full, speeds))
    return bool(np.abs(alpha).max() < model.section.half_range - 5)


def _scan(model):
    return rm.onset(model, num=300 if model.static_equilibrium else 2000)


def _reference(index, folder):
    """A draw whose reference branch is admissible, and its onset. A draw stable up to its
    speed_max is scanned to 3 speed_max (except the slow force-field ones with static
    equilibrium); an onset there moves speed_max to 1.2–1.8 times it, so that most draws
    have an onset. An onset within 3 % of speed_max is redrawn, so that the range end
    decides nothing."""
    for attempt in range(20):
        model = draw(index, attempt)
        if model.route == "force-field":
            rm.attach_forces(model, folder)
        try:
            on = _scan(model)
        except rm.NoData:
            continue
        if on.critical_speed is None and not (model.route == "force-field"
                                              and model.static_equilibrium):
            try:
                wide = _scan(replace(model, speed_max=3 * model.speed_max))
            except rm.NoData:
                wide = on
            if wide.critical_speed is not None:
                factor = np.random.default_rng([index, attempt]).uniform(1.2, 1.8)
                model.speed_max = float(factor * wide.critical_speed)
                try:
                    on = _scan(model)
                except rm.NoData:
                    continue
        if on.critical_speed is not None and on.critical_speed > 0.97 * model.speed_max:
            continue
        if _admissible(model, on):
            return model, on
    raise AssertionError(f"no admissible draw for configuration {index}")


_CACHE: dict = {}


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    folder = tmp_path_factory.mktemp("reference")

    def get(index):
        if index not in _CACHE:
            try:
                _CACHE[index] = _reference(index, folder)
            except AssertionError as exc:
                _CACHE[index] = exc
        if isinstance(_CACHE[index], AssertionError):
            raise _CACHE[index]
        return _CACHE[index]

    get.folder = folder
    return get


@pytest.mark.parametrize("index", range(len(SPECS)),
                         ids=[f"{i}-{'-'.join(map(str, s))}" for i, s in enumerate(SPECS)])
def test_package_agrees_with_the_independent_reference(index, references):
    model, ref = references(index)
    case = rm.case_mapping(model, references.folder)
    res = wakeflutter.analyze_point(case, x=model.x0, y=model.y0)
    where = (f"{SPECS[index]}: reference {ref.kind} at {ref.critical_speed} m/s "
             f"({ref.frequency} Hz); package {res.instability} at {res.critical_speed} m/s "
             f"({res.frequency} Hz)")
    assert res.instability == ref.kind, where
    if ref.critical_speed is None:
        assert res.critical_speed is None, where
        return
    assert res.critical_speed == pytest.approx(ref.critical_speed, rel=1e-6), where
    assert res.frequency == pytest.approx(ref.frequency, rel=1e-5, abs=1e-9), where


def test_draws_cover_the_required_combinations(references):
    """≥ 30 configurations over every DOF set, route, section kind and both settings of
    static equilibrium; most with an onset below speed_max, of every kind."""
    assert len(SPECS) >= 30
    assert {s[0] for s in SPECS} == {"xy", "xyt", "yt", "t", "x", "y"}
    assert {s[1] for s in SPECS} == {"velocity-field", "force-field"}
    assert {s[2] for s in SPECS} == {"table", "circular"}
    assert {s[3] for s in SPECS} == {False, True}
    kinds = [references(i)[1].kind for i in range(len(SPECS))]
    assert sum(k != "stable" for k in kinds) >= 0.6 * len(SPECS), kinds
    assert {"flutter", "divergence", "galloping"} <= set(kinds), kinds


# --- the reference itself against closed forms (no package code involved) -------------------


def test_reference_flow_b_divergence_is_eq36():
    """Paper Eq. 36 with Q, a in D: V² = m ωx² a³ D / (2 C0 Q²), C0 = ½ρbCD (b = D)."""
    m, f, q, a, b, cd = 2.0, 1.0, 2.0, 5.0, 0.03, 1.1
    model = rm.Model(0.0, 0.0, rm.SinkFlow(q, a), rm.PolynomialSection(cd=(cd,)), dofs="xy",
                     diameter=b, mass=m, frequencies=(f, 1.2 * f), speed_max=100.0)
    c0 = 0.5 * 1.225 * b * cd
    expected = math.sqrt(m * (2 * math.pi * f) ** 2 * a**3 * b / (2 * c0 * q * q))
    on = rm.onset(model)
    assert on.kind == "divergence"
    assert on.critical_speed == pytest.approx(expected, rel=1e-9)


def test_reference_den_hartog_galloping():
    """One across-wind DOF in uniform flow, CL = c1 α, constant CD: the damping
    2mζω − ½ρbV0 (c1 − CD) vanishes at V0 = 4mωζ / (ρb (c1 − CD)), at the structural
    frequency (no aerodynamic stiffness)."""
    m, f, zeta, b, cd, c1 = 1.5, 1.3, 0.004, 0.025, 1.1, 3.0
    model = rm.Model(0.0, 0.0, rm.UniformFlow(), rm.PolynomialSection(cd=(cd,), cl=(0.0, c1)),
                     dofs="y", diameter=b, mass=m, frequencies=(f,), damping_ratios=(zeta,),
                     speed_max=50.0)
    on = rm.onset(model)
    assert on.kind == "galloping"
    assert on.critical_speed == pytest.approx(
        4 * m * 2 * math.pi * f * zeta / (1.225 * b * (c1 - cd)), rel=1e-9)
    assert on.frequency == pytest.approx(f, rel=1e-9)


def test_reference_central_differences_match_the_complex_step():
    """The force-field route's central differences (step 1e-5 of D and of V0 D) against the
    complex step on the same velocity-route forces: 1e-8 of the matrix scale (truncation
    h² f‴/6 ~ 1e-10, rounding ε f / h ~ 1e-11, with margin for the field's curvature)."""
    model = draw(0)
    speeds = np.array([10.0, 30.0])
    qs = np.array([[0.3, -0.2], [1.0, 0.5]]) * model.diameter
    exact = model.jacobians(qs, speeds)
    n = len(model.dofs)
    sq, sr = model.scales(qs, speeds)
    zero = np.zeros_like(qs)
    for which, (scale, jac) in enumerate(((sq, exact[0]), (sr, exact[1]))):
        for j in range(n):
            h = rm.H_CENTRAL * scale[..., j:j + 1] * np.eye(n)[j]
            args = ((qs + h, zero), (qs - h, zero)) if which == 0 else ((qs, h), (qs, -h))
            fd = (model.forces(*args[0], speeds) - model.forces(*args[1], speeds)) \
                / (2 * rm.H_CENTRAL * scale[..., j:j + 1])
            np.testing.assert_allclose(fd, jac[..., j], rtol=0,
                                       atol=1e-8 * np.abs(jac).max())
