"""The nonlinear strip model of a section or span in the time domain: its strips, modal
matrices and RK4 integration under the quasi-static strip forces (the buffeting Monte
Carlo and the span flutter check of :mod:`wakeflutter.simulate`)."""

from __future__ import annotations

import math

import numpy as np

from ..core import aero
from ..core.structure import DOF_INDEX
from ..errors import ComputationError
from .forces import MAX_DISPLACEMENT, SHORTER, plus_wake_lift, stopped_error
from .span import strip_positions


def strip_forces(model, xs, ys, disp, rates, speed):
    """Nonlinear quasi-static forces (fx, fy, moment) at strips (any broadcast shape)."""
    if model.route == "force-field":
        return aero.force_field_forces(
            model.field, model.forces, xs, ys, disp, rates, speed, density=model.density,
            diameter=model.conductor_diameter, wake_diameter=model.wake_diameter,
            frame=model.force_frame)
    f = aero.quasi_static_forces(
        model.field, model.section, xs, ys, disp, rates, speed, density=model.density,
        diameter=model.conductor_diameter, wake_diameter=model.wake_diameter,
        orientation=model.orientation, rotation_radius=model.rotation_radius)
    if model.wake_lift is not None:
        f = plus_wake_lift(model, f, xs, ys, disp, rates, speed)
    return f


def strip_model(model, x, y, response_z: float = 0.5) -> dict:
    """Strips, modal basis and modal M, C, K of a section (one strip, Φ = I) or a span;
    a span's output is its displacement at ``response_z`` [fraction of L]."""

    if model.span is None:
        n = model.structure.n
        st = model.structure
        return {"basis": np.eye(n)[None], "weights": np.ones(1),
                "xs": np.array([float(x)]), "ys": np.array([float(y)]),
                "mass": st.mass_matrix, "damping": st.damping_matrix,
                "stiffness": st.stiffness_matrix, "out_map": np.eye(n), "z": None,
                "dofs": st.dofs}
    sp = model.span
    zr = response_z * sp.modes.length
    xs, ys = (a[0] for a in strip_positions(sp, [x], [y]))
    return {"basis": sp.basis, "weights": sp.weights, "xs": xs, "ys": ys,
            "mass": sp.mass_matrix, "damping": sp.damping_matrix,
            "stiffness": sp.stiffness_matrix,
            "out_map": sp.basis_at(zr)[0],
            "z": sp.z, "dofs": sp.dofs}


def time_step(strips, steps_per_period):
    w2 = np.linalg.eigvals(np.linalg.solve(strips["mass"], strips["stiffness"]))
    f_top = float(np.sqrt(np.max(w2.real))) / (2 * math.pi)
    return 1.0 / (steps_per_period * f_top), f_top


def strip_displacement(strips, q):
    """Displacements (u, v, θ) [m, m, rad] at the strips, each (R, P), of the modal
    coordinates q (R, n) of R members."""
    disp = np.einsum("pik,rk->rpi", strips["basis"], q)
    full = [np.zeros(disp.shape[:2])] * 3
    for j, d in enumerate(strips["dofs"]):
        full[DOF_INDEX[d]] = disp[..., j]
    return full


def outside_strip(model, strips, disp, forces):
    """The position (x, y) [D] of the first strip whose forces are not finite, or None."""
    bad = ~np.all([np.isfinite(np.broadcast_to(f, disp[0].shape)) for f in forces], axis=0)
    if not bad.any():
        return None
    r, p = np.argwhere(bad)[0]
    return (float(strips["xs"][p] + disp[0][r, p] / model.wake_diameter),
            float(strips["ys"][p] + disp[1][r, p] / model.wake_diameter))


def integrate_strips(model, strips, speed, h, steps, a, da, turb_u, turb_v, first,
                     advice: str = SHORTER):
    """RK4 of M ä + C ȧ + K a = Q(a, ȧ, w′) − Q(0, 0, 0) for a batch of members.

    Q are the generalised nonlinear strip forces; w′ (members, P, 2 steps + 1) sampled at
    half steps (None: no turbulence). Returns the output displacements (steps − first,
    members, components) after step ``first``. A strip that leaves the field (its forces
    not finite) or moves more than MAX_DISPLACEMENT D from rest stops it with the
    one-line error of :func:`~wakeflutter.engine.forces.stopped_error` (``advice`` its
    suggestion), as the adaptive section simulation's events do.
    """
    basis, weights = strips["basis"], strips["weights"]
    xs, ys = strips["xs"], strips["ys"]
    damp, stiff = strips["damping"], strips["stiffness"]
    minv = np.linalg.inv(strips["mass"])
    out_map = strips["out_map"]
    members = a.shape[0]
    p = xs.size
    comp_index = [DOF_INDEX[d] for d in strips["dofs"]]
    bound = MAX_DISPLACEMENT * model.conductor_diameter
    # |u, v| at any strip <= √2 max|Φ| Σ_k |a_k| <= reach max|a|: the strips are looked
    # at only past it (one reduction a step on the hot path)
    reach = math.sqrt(2.0) * float(np.abs(basis).max()) * a.shape[1]

    def generalised(fx, fy, mz):
        f = (fx, fy, mz)
        fd = np.stack([np.broadcast_to(f[ci], (members, p)) for ci in comp_index], axis=-1)
        return np.einsum("p,pik,rpi->rk", weights, basis, fd)

    zero = [np.zeros((members, p))] * 3
    q0 = generalised(*strip_forces(model, xs, ys, zero, zero, speed))

    def rhs(q, dq, j, t_step=None):
        disp = strip_displacement(strips, q)
        vel = strip_displacement(strips, dq)
        if turb_u is not None:
            vel[0] = vel[0] - turb_u[:, :, j]
            vel[1] = vel[1] - turb_v[:, :, j]
        f = strip_forces(model, xs, ys, tuple(disp), tuple(vel), speed)
        if t_step is not None:        # a failed step taken again: which strip left?
            where = outside_strip(model, strips, disp, f)
            if where is not None:
                raise stopped_error("field", t_step, *where, advice)
        return dq, (generalised(*f) - q0 - dq @ damp.T - q @ stiff.T) @ minv.T

    def step_rk4(a, da, j, t_step=None):
        k1a, k1v = rhs(a, da, j, t_step)
        k2a, k2v = rhs(a + 0.5 * h * k1a, da + 0.5 * h * k1v, j + 1, t_step)
        k3a, k3v = rhs(a + 0.5 * h * k2a, da + 0.5 * h * k2v, j + 1, t_step)
        k4a, k4v = rhs(a + h * k3a, da + h * k3v, j + 2, t_step)
        return (a + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a),
                da + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))

    record = np.empty((steps - first, members, out_map.shape[0]))
    for step in range(steps):
        j = 2 * step
        new_a, new_da = step_rk4(a, da, j)
        if not np.isfinite(new_a).all():
            step_rk4(a, da, j, t_step=step * h)          # raises when a strip left
            raise ComputationError(f"time integration diverged at t = {step * h:g} s")
        a, da = new_a, new_da
        if step + 1 > first:
            record[step - first] = a @ out_map.T
        if reach * float(np.abs(a).max()) > bound:
            _check_reach(model, strips, a, bound, (step + 1) * h, advice)
    return record


def _check_reach(model, strips, a, bound, t, advice) -> None:
    """Stop when a strip has moved more than ``bound`` [m] from rest at time t [s]."""
    disp = strip_displacement(strips, a)
    far = np.hypot(disp[0], disp[1])
    if far.max() > bound:
        r, k = np.unravel_index(np.argmax(far), far.shape)
        raise stopped_error("far", t,
                            float(strips["xs"][k] + disp[0][r, k] / model.wake_diameter),
                            float(strips["ys"][k] + disp[1][r, k] / model.wake_diameter),
                            advice)
