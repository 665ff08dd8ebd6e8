"""Nonlinear quasi-static forces at one position for the time-domain products."""

from __future__ import annotations

import numpy as np

from ..core import aero
from ..core.fields import Uniform
from ..model import Model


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
