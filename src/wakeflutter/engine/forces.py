"""Nonlinear quasi-static forces at one position for the time-domain products."""

from __future__ import annotations

import numpy as np

from ..core import aero
from ..core.fields import Uniform
from ..errors import ComputationError
from ..model import Model

#: the largest displacement [D] from the static equilibrium a section simulation follows:
#: a bundle's sub-conductor spacing is 10-20 D, so beyond it the conductor has long struck
#: its neighbours (and a field without bounds, uniform or shear, would grow to overflow)
MAX_DISPLACEMENT = 100.0
#: what a stopped flutter simulation suggests
SHORTER = "a smaller --amplitude or a shorter --duration shows the growth up to there"


def section_forces(model: Model, x0, y0, q, dq, speed) -> np.ndarray:
    """Nonlinear quasi-static forces [N m-1, N m-1, N m m-1] on the section at rest
    position (x0, y0) [D] displaced by q (its DOFs) moving at q̇, at V0 = ``speed``;
    returned for the structure's DOFs."""
    full_q = np.zeros(3)
    full_dq = np.zeros(3)
    idx = model.structure.index
    full_q[idx] = q
    full_dq[idx] = dq
    if model.route == "force-field":
        f = aero.force_field_forces(
            model.field, model.forces, x0, y0, tuple(full_q), tuple(full_dq), speed,
            density=model.density, diameter=model.conductor_diameter,
            wake_diameter=model.wake_diameter,
            frame=model.force_frame)
    else:
        f = aero.quasi_static_forces(
            model.field, model.section, x0, y0, tuple(full_q), tuple(full_dq), speed,
            density=model.density, diameter=model.conductor_diameter,
            wake_diameter=model.wake_diameter,
            orientation=model.orientation, rotation_radius=model.rotation_radius)
        if model.wake_lift is not None:
            f = plus_wake_lift(model, f, x0, y0, tuple(full_q), tuple(full_dq), speed)
    return np.array([float(np.asarray(v)) for v in f])[idx]


def plus_wake_lift(model: Model, forces, x0, y0, state, rates, speed):
    """The velocity route's forces plus the wake lift (``[conductor] wake_lift``)."""
    extra = aero.force_field_forces(
        model.field, model.wake_lift, x0, y0, state, rates, speed, density=model.density,
        diameter=model.conductor_diameter, wake_diameter=model.wake_diameter)
    return tuple(a + b for a, b in zip(forces, extra, strict=True))


def free_stream_forces(model: Model, rates, speed) -> np.ndarray:
    """(Fx, Fy) [N m-1] on the windward conductor (diameter D, the case's section) in the
    free stream V0 = ``speed``, moving at (u̇_w, v̇_w) = ``rates``."""
    d = model.wake_diameter
    f = aero.quasi_static_forces(Uniform(), model.section, 0.0, 0.0, (0.0, 0.0, 0.0),
                                 (rates[0], rates[1], 0.0), speed, density=model.density,
                                 diameter=d, wake_diameter=d, orientation=model.orientation)
    return np.array([float(np.asarray(f[0])), float(np.asarray(f[1]))])


def displaced_position(model: Model, x0, y0, q) -> tuple[float, float]:
    """The conductor's position [D] at the displacement ``q`` [m, rad] from (x0, y0) [D]."""
    d = {c: q[i] for i, c in enumerate(model.structure.dofs)}
    return (x0 + d.get("x", 0.0) / model.wake_diameter,
            y0 + d.get("y", 0.0) / model.wake_diameter)


def bound_events(model: Model, x0, y0, speed, q_eq) -> list:
    """Terminal events (``scipy.integrate.solve_ivp``) of a section simulation about the
    static equilibrium ``q_eq``: the conductor leaves the field (its forces are not finite:
    -1 outside, +1 inside), or moves more than MAX_DISPLACEMENT D from ``q_eq``."""
    n = model.structure.n
    trans = [model.structure.dofs.index(c) for c in ("x", "y") if c in model.structure.dofs]
    bound = MAX_DISPLACEMENT * model.conductor_diameter

    def left_field(_t, z):
        inside = np.all(np.isfinite(section_forces(model, x0, y0, z[:n], z[n:], speed)))
        return 1.0 if inside else -1.0

    def too_far(_t, z):
        return bound - float(np.linalg.norm(z[trans] - q_eq[trans]))

    left_field.terminal = too_far.terminal = True
    return [left_field, too_far]


def stopped_error(kind: str, t: float, xs: float, ys: float,
                  advice: str = SHORTER) -> ComputationError:
    """The one-line error of a simulation that stopped at time t [s] and position
    (xs, ys) [D]: ``kind`` "field" (it left the field: no flow data there) or "far" (it
    moved more than MAX_DISPLACEMENT D from its static equilibrium)."""
    what = ("left the field (no flow data there)" if kind == "field" else
            f"moved more than {MAX_DISPLACEMENT:g} D from its static equilibrium (far "
            "beyond a bundle's sub-conductor spacing: the model no longer applies)")
    return ComputationError(f"simulate: the motion grew until the conductor {what} at "
                            f"t = {t:.6g} s, at x = {xs:.4g}, y = {ys:.4g} D; {advice}")


class FixedStepBounds:
    """The stops of a fixed-step integration, reported as :func:`bound_events` reports
    the adaptive one's: leaving the field (forces not finite at a stage of the step
    from :attr:`t`) and moving more than MAX_DISPLACEMENT D from the static equilibrium
    (checked at every step). ``relative`` maps the integrated state's displacement to
    the section's own (its DOFs, what the field sees); default the identity."""

    def __init__(self, model: Model, x0, y0, q_eq, relative=None):
        self.model, self.x0, self.y0 = model, x0, y0
        self.relative = relative or (lambda q: q)
        self.trans = [model.structure.dofs.index(c) for c in ("x", "y")
                      if c in model.structure.dofs]
        self.q_eq = np.asarray(self.relative(np.asarray(q_eq, dtype=float)))
        self.t = 0.0

    def check(self, t, q, _dq=None) -> None:
        """The step callback at time t [s] with the displacement q: remember t, stop
        beyond MAX_DISPLACEMENT D."""
        self.t = float(t)
        rel = np.asarray(self.relative(q))
        far = float(np.linalg.norm(rel[self.trans] - self.q_eq[self.trans]))
        if far > MAX_DISPLACEMENT * self.model.conductor_diameter:
            raise stopped_error("far", t, *displaced_position(self.model, self.x0,
                                                              self.y0, rel))

    def left(self, q) -> ComputationError:
        """The error of forces that are not finite at the section displacement q."""
        return stopped_error("field", self.t, *displaced_position(self.model, self.x0,
                                                                  self.y0, q))


def static_equilibrium_point(model, x0, y0, speed, q0=None, tol=1e-12, max_iter=50):
    """Displacement q_s [m, m, rad] where K q_s = F(q_s, 0) at ``speed`` (Newton)."""
    k = model.structure.stiffness_matrix
    n = model.structure.n
    q = np.zeros(n) if q0 is None else np.array(q0, dtype=float)
    dq0 = np.zeros(n)
    for _ in range(max_iter):
        r = k @ q - section_forces(model, x0, y0, q, dq0, speed)
        jac = np.zeros((n, n))
        h = 1e-7 * model.wake_diameter
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            jac[:, j] = (section_forces(model, x0, y0, q + e, dq0, speed)
                         - section_forces(model, x0, y0, q - e, dq0, speed)) / (2 * h)
        step = np.linalg.solve(k - jac, -r)
        q = q + step
        if np.abs(step).max() <= tol * max(1.0, np.abs(q).max()):
            return q
    raise ComputationError(f"no static equilibrium found at V0 = {speed:g} m/s from "
                           f"x = {x0:g}, y = {y0:g} D (Newton did not converge)")
