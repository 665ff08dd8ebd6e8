"""The nonlinear strip model of a section or span in the time domain: its strips, modal
matrices and RK4 integration under the quasi-static strip forces (the buffeting Monte
Carlo and the span flutter check of :mod:`wakeflutter.simulate`)."""

from __future__ import annotations

import math

import numpy as np

from ..core import aero
from ..core.structure import DOF_INDEX
from ..errors import ComputationError
from .forces import plus_wake_lift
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


def integrate_strips(model, strips, speed, h, steps, a, da, turb_u, turb_v, first):
    """RK4 of M ä + C ȧ + K a = Q(a, ȧ, w′) − Q(0, 0, 0) for a batch of members.

    Q are the generalised nonlinear strip forces; w′ (members, P, 2 steps + 1) sampled at
    half steps (None: no turbulence). Returns the output displacements (steps − first,
    members, components) after step ``first``.
    """
    basis, weights = strips["basis"], strips["weights"]
    xs, ys = strips["xs"], strips["ys"]
    damp, stiff = strips["damping"], strips["stiffness"]
    minv = np.linalg.inv(strips["mass"])
    out_map = strips["out_map"]
    members = a.shape[0]
    p = xs.size
    comp_index = [DOF_INDEX[d] for d in strips["dofs"]]

    def to_dof(q):          # (R, nd) → three (R, P) arrays u, v, θ
        disp = np.einsum("pik,rk->rpi", basis, q)
        full = [np.zeros((members, p))] * 3
        for j, ci in enumerate(comp_index):
            full[ci] = disp[..., j]
        return full

    def generalised(fx, fy, mz):
        f = (fx, fy, mz)
        fd = np.stack([np.broadcast_to(f[ci], (members, p)) for ci in comp_index], axis=-1)
        return np.einsum("p,pik,rpi->rk", weights, basis, fd)

    zero = [np.zeros((members, p))] * 3
    q0 = generalised(*strip_forces(model, xs, ys, zero, zero, speed))

    def rhs(q, dq, j):
        disp = to_dof(q)
        vel = to_dof(dq)
        if turb_u is not None:
            vel[0] = vel[0] - turb_u[:, :, j]
            vel[1] = vel[1] - turb_v[:, :, j]
        force = generalised(*strip_forces(model, xs, ys, tuple(disp), tuple(vel), speed))
        return dq, (force - q0 - dq @ damp.T - q @ stiff.T) @ minv.T

    record = np.empty((steps - first, members, out_map.shape[0]))
    for step in range(steps):
        j = 2 * step
        k1a, k1v = rhs(a, da, j)
        k2a, k2v = rhs(a + 0.5 * h * k1a, da + 0.5 * h * k1v, j + 1)
        k3a, k3v = rhs(a + 0.5 * h * k2a, da + 0.5 * h * k2v, j + 1)
        k4a, k4v = rhs(a + h * k3a, da + h * k3v, j + 2)
        a = a + h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        da = da + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if step + 1 > first:
            record[step - first] = a @ out_map.T
        if not np.all(np.isfinite(a)):
            raise ComputationError(f"time integration diverged at t = {step * h:g} s")
    return record
