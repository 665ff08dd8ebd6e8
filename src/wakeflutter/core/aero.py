"""Quasi-static aerodynamic forces on a section in a non-uniform mean flow.

Nonlinear forces (the seed paper's Eqs. 3–6) and their exact linearisation (Eq. 7).
Notation (docs/theory.md derives every line):

- W = V0 φ(x0 + u/D, y0 + v/D) − (u̇, v̇), the velocity relative to the body [m s-1];
  D the diameter of the wake-making body, in which field coordinates are given;
- β = atan2(Wy, Wx), α = θ0 + θ − β − R θ̇ / |W| (θ0 the section's static orientation,
  R an optional radius for the rotation-rate term, 0 by default);
- with k = ½ρb: Fx = k|W|(CD Wx − CL Wy), Fy = k|W|(CD Wy + CL Wx), M = k b |W|² CM.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from . import compiled
from .fields import Field
from .sections import Section


def relative_velocity(flow: Mapping, speed, du, dv):
    """W = V0 φ − (u̇, v̇) [m s-1] from an evaluated flow at the body."""
    return speed * flow["phi_x"] - du, speed * flow["phi_y"] - dv


def quasi_static_forces(
    field: Field,
    section: Section,
    x0,
    y0,
    state,
    rates,
    speed,
    *,
    density: float,
    diameter: float,
    wake_diameter: float,
    orientation: float = 0.0,
    rotation_radius: float = 0.0,
):
    """Nonlinear quasi-static forces per unit length (Eqs. 3–6).

    Parameters
    ----------
    field : Field
        Mean flow φ(x, y), coordinates in D.
    section : Section
        Wind-axis coefficient curves.
    x0, y0 : array_like
        Rest position [D].
    state : tuple of array_like
        (u, v, θ): displacements [m], [m] and rotation [rad].
    rates : tuple of array_like
        (u̇, v̇, θ̇) [m s-1, m s-1, rad s-1].
    speed : array_like
        Free-stream speed V0 [m s-1].
    density : float
        ρ [kg m-3].
    diameter : float
        Reference dimension b of the section [m] (the conductor diameter).
    wake_diameter : float
        D, the length unit of the field's coordinates [m].
    orientation : float
        Static orientation θ0 of the section [rad].
    rotation_radius : float
        R [m] of the rotation-rate contribution −R θ̇/|W| to α.

    Returns
    -------
    fx, fy, moment : ndarray
        [N m-1, N m-1, N m m-1], broadcast over the inputs.
    """
    u, v, theta = (np.asarray(a, dtype=float) for a in state)
    du, dv, dtheta = (np.asarray(a, dtype=float) for a in rates)
    flow = field.evaluate(np.asarray(x0) + u / wake_diameter, np.asarray(y0) + v / wake_diameter)
    wx, wy = relative_velocity(flow, speed, du, dv)
    w = np.hypot(wx, wy)
    with np.errstate(divide="ignore", invalid="ignore"):
        alpha = orientation + theta - np.arctan2(wy, wx) - rotation_radius * dtheta / w
    coef = section.evaluate(alpha)
    k = 0.5 * density * diameter
    fx = k * w * (coef["cd"] * wx - coef["cl"] * wy)
    fy = k * w * (coef["cd"] * wy + coef["cl"] * wx)
    moment = k * diameter * w * w * coef["cm"]
    return fx, fy, moment


@dataclass(frozen=True)
class LinearAero:
    """Exact linearisation F ≈ q V0² (C + A q) + q V0 B q̇ about a rest state.

    With q = ½ρb, the forces F = (Fx, Fy, M) and the DOFs (u, v, θ):

    - ``mean`` (..., 3): C = (CD, CL, CT) of Eq. 8 [-, -, m] — mean loads over q V0²;
    - ``A`` (..., 3, 3): ∂F/∂(u, v, θ) = q V0² A [m-1 in the u, v columns];
    - ``B`` (..., 3, 3): ∂F/∂(u̇, v̇, θ̇) = q V0 B. This is the paper's B times V0, so that
      it does not depend on the speed.

    ``valid`` marks positions where the linearisation exists (finite flow, |φ| > 0).
    """

    mean: np.ndarray
    A: np.ndarray
    B: np.ndarray
    valid: np.ndarray
    alpha: np.ndarray


def linearise(
    flow: Mapping,
    section: Section,
    *,
    diameter: float,
    wake_diameter: float,
    orientation: float = 0.0,
    rotation_radius: float = 0.0,
) -> LinearAero:
    """Closed-form first derivatives of :func:`quasi_static_forces` at rest.

    Parameters
    ----------
    flow : mapping
        φ and its derivatives [per D] at the rest positions (from ``field.evaluate``).
    section : Section
        Wind-axis coefficient curves.
    diameter : float
        b [m].
    wake_diameter : float
        D [m], the field's length unit (its gradients are divided by D).
    orientation : float
        θ0 [rad].
    rotation_radius : float
        R [m].

    Returns
    -------
    LinearAero
    """
    px = np.asarray(flow["phi_x"], dtype=float)
    py = np.asarray(flow["phi_y"], dtype=float)
    w = np.hypot(px, py)
    valid = np.isfinite(w) & (w > 0)
    for key in ("dphi_x_dx", "dphi_x_dy", "dphi_y_dx", "dphi_y_dy"):
        valid &= np.isfinite(flow[key])
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.where(valid, px / w, 1.0)
        s = np.where(valid, py / w, 0.0)
    alpha = orientation - np.arctan2(s, c)
    coef = section.evaluate(alpha)
    cd, cl, cm = coef["cd"], coef["cl"], coef["cm"]
    dcd, dcl, dcm = coef["dcd"], coef["dcl"], coef["dcm"]
    b = diameter
    shape = w.shape
    if USE_KERNEL and w.size >= KERNEL_MIN_SIZE and compiled.enabled():
        return _linearise_compiled(flow, coef, w, c, s, valid, alpha, b, wake_diameter,
                                   rotation_radius)
    # J = ∂F/∂(Wx, Wy) / (q V0): rows Fx, Fy, M
    j = np.empty(shape + (3, 2))
    j[..., 0, 0] = w * (cd * (c * c + 1) - cl * s * c + s * c * dcd - s * s * dcl)
    j[..., 0, 1] = w * (s * c * cd - s * s * cl - c * c * dcd + s * c * dcl - cl)
    j[..., 1, 0] = w * (s * c * cd + c * c * cl + s * s * dcd + s * c * dcl + cl)
    j[..., 1, 1] = w * (s * s * cd + s * c * cl - s * c * dcd - c * c * dcl + cd)
    j[..., 2, 0] = b * w * (2 * c * cm + s * dcm)
    j[..., 2, 1] = b * w * (2 * s * cm - c * dcm)
    inv_d = 1.0 / wake_diameter
    g00, g01 = flow["dphi_x_dx"] * inv_d, flow["dphi_x_dy"] * inv_d
    g10, g11 = flow["dphi_y_dx"] * inv_d, flow["dphi_y_dy"] * inv_d
    w2 = w * w
    dtheta = np.stack([w2 * (dcd * c - dcl * s), w2 * (dcd * s + dcl * c), b * w2 * dcm], axis=-1)
    a_mat = np.empty(shape + (3, 3))
    # J ∇Φ / D written out: a batched matmul of 3x2 by 2x2 matrices is slow in numpy
    for i in range(3):
        a_mat[..., i, 0] = j[..., i, 0] * g00 + j[..., i, 1] * g10
        a_mat[..., i, 1] = j[..., i, 0] * g01 + j[..., i, 1] * g11
    a_mat[..., :, 2] = dtheta
    b_mat = np.empty(shape + (3, 3))
    b_mat[..., :, :2] = -j
    with np.errstate(divide="ignore", invalid="ignore"):
        b_mat[..., :, 2] = -rotation_radius * dtheta / np.where(valid, w, 1.0)[..., None]
    mean = np.stack([w2 * (cd * c - cl * s), w2 * (cd * s + cl * c), b * w2 * cm], axis=-1)
    nan = ~valid
    if np.any(nan):
        a_mat[nan] = np.nan
        b_mat[nan] = np.nan
        mean[nan] = np.nan
    return LinearAero(mean=mean, A=a_mat, B=b_mat, valid=valid, alpha=alpha)


#: Use the compiled arithmetic (core/aero_kernel.py) when numba is available and the batch
#: has at least :data:`KERNEL_MIN_SIZE` positions; ``False`` (or ``WAKEFLUTTER_KERNEL=0``)
#: keeps the numpy expressions above, which the tests compare it with bit for bit.
USE_KERNEL = True
KERNEL_MIN_SIZE = 256


def _linearise_compiled(flow, coef, w, c, s, valid, alpha, b, wake_diameter,
                        rotation_radius) -> LinearAero:
    """The arithmetic of :func:`linearise` in one compiled pass (same operations)."""
    from . import aero_kernel  # here: it imports numba (optional, slow) on first use

    shape = w.shape
    flat = [np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), shape))
            .reshape(-1) for v in (w, c, s, coef["cd"], coef["cl"], coef["cm"], coef["dcd"],
                                   coef["dcl"], coef["dcm"], flow["dphi_x_dx"],
                                   flow["dphi_x_dy"], flow["dphi_y_dx"], flow["dphi_y_dy"])]
    n = w.size
    mean, a_mat, b_mat = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3, 3))
    aero_kernel.fill_linear(*flat[:3], np.ascontiguousarray(valid).reshape(-1), *flat[3:],
                            float(b), 1.0 / wake_diameter, float(rotation_radius), mean,
                            a_mat, b_mat)
    return LinearAero(mean=mean.reshape(shape + (3,)), A=a_mat.reshape(shape + (3, 3)),
                      B=b_mat.reshape(shape + (3, 3)), valid=valid, alpha=alpha)


def add_linear(first: LinearAero, second: LinearAero) -> LinearAero:
    """The linearisation of the sum of two force models at the same rest state (e.g. the
    velocity route and a wake lift): means, A and B added, valid where both are."""
    return LinearAero(mean=first.mean + second.mean, A=first.A + second.A,
                      B=first.B + second.B, valid=first.valid & second.valid,
                      alpha=first.alpha)


# --- force-field route (Price) ---------------------------------------------------------

FORCE_KEYS = ("drag", "lift", "ddrag_dx", "ddrag_dy", "dlift_dx", "dlift_dy")


def _static_force(flow, coef, frame):
    """Static force coefficients F̂ = F / (½ρV0²b) in fixed axes, with their gradients."""
    px, py = np.asarray(flow["phi_x"], float), np.asarray(flow["phi_y"], float)
    w = np.hypot(px, py)
    with np.errstate(divide="ignore", invalid="ignore"):
        c, s = px / w, py / w
    cd, cl = np.asarray(coef["drag"], float), np.asarray(coef["lift"], float)
    g = {k: np.asarray(coef[k], float) for k in FORCE_KEYS[2:]}
    if frame == "free-stream":
        fx, fy = cd, cl
        grad = [[g["ddrag_dx"], g["ddrag_dy"]], [g["dlift_dx"], g["dlift_dy"]]]
    elif frame == "local-flow":
        fx, fy = cd * c - cl * s, cd * s + cl * c
        with np.errstate(divide="ignore", invalid="ignore"):
            dbeta = [(c * flow["dphi_y_dx"] - s * flow["dphi_x_dx"]) / w,
                     (c * flow["dphi_y_dy"] - s * flow["dphi_x_dy"]) / w]
        grad = [[None, None], [None, None]]
        for j, d in enumerate(("dx", "dy")):
            dcd, dcl = g[f"ddrag_{d}"], g[f"dlift_{d}"]
            grad[0][j] = dcd * c - dcl * s + dbeta[j] * (-cd * s - cl * c)
            grad[1][j] = dcd * s + dcl * c + dbeta[j] * (cd * c - cl * s)
    else:
        raise ValueError(f"force frame must be 'free-stream' or 'local-flow', got {frame!r}")
    return fx, fy, grad, w, c, s


def linearise_force_field(flow: Mapping, coef: Mapping, *, wake_diameter: float,
                          frame: str = "free-stream") -> LinearAero:
    """Exact linearisation of Price's quasi-steady force-field model.

    The measured static force F̂(x, y) (coefficients referenced to ½ρV0²b, drag along +x
    and lift along +y for ``frame = "free-stream"``, or along and across the local mean
    flow for ``"local-flow"``) scales with |W|²/|W0|² and turns with the direction of the
    relative velocity W = W0 − q̇ (W0 = V0 φ the local mean flow):

        F = ½ρb |W|² / w̃² · R(β − β0) F̂.

    Displacements change F̂ (stiffness from its gradients); rates change |W| and β
    (damping). In the normalisation of :class:`LinearAero`:

        A[:, :2] = ∇F̂ / D,
        B[:, 0] = (−2 c F̂ + s J F̂) / w̃,   B[:, 1] = (−2 s F̂ − c J F̂) / w̃,

    with (c, s) the local flow direction, w̃ = |φ|, J F̂ = (−F̂y, F̂x). No moment: the
    θ row and column are zero.
    """
    fx, fy, grad, w, c, s = _static_force(flow, coef, frame)
    valid = np.isfinite(w) & (w > 0) & np.isfinite(fx) & np.isfinite(fy)
    for row in grad:
        for gij in row:
            valid &= np.isfinite(gij)
    shape = np.shape(w)
    a_mat = np.zeros(shape + (3, 3))
    b_mat = np.zeros(shape + (3, 3))
    for i in range(2):
        for j in range(2):
            a_mat[..., i, j] = grad[i][j] / wake_diameter
    with np.errstate(divide="ignore", invalid="ignore"):
        jf = (-fy, fx)
        f = (fx, fy)
        for i in range(2):
            b_mat[..., i, 0] = (-2 * c * f[i] + s * jf[i]) / w
            b_mat[..., i, 1] = (-2 * s * f[i] - c * jf[i]) / w
    mean = np.stack([fx, fy, np.zeros(shape)], axis=-1)
    bad = ~valid
    if np.any(bad):
        a_mat[bad] = np.nan
        b_mat[bad] = np.nan
        mean[bad] = np.nan
    return LinearAero(mean=mean, A=a_mat, B=b_mat, valid=valid,
                      alpha=-np.arctan2(np.asarray(flow["phi_y"], float),
                                        np.asarray(flow["phi_x"], float)))


def force_field_forces(field: Field, forces, x0, y0, state, rates, speed, *, density: float,
                       diameter: float, wake_diameter: float, frame: str = "free-stream"):
    """Nonlinear forces of the force-field route: F = ½ρb|W|²/w̃² R(β − β0) F̂ [N m-1]."""
    u, v, _theta = (np.asarray(a, dtype=float) for a in state)
    du, dv, _ = (np.asarray(a, dtype=float) for a in rates)
    xq = np.asarray(x0) + u / wake_diameter
    yq = np.asarray(y0) + v / wake_diameter
    flow = field.evaluate(xq, yq)
    fx, fy, _, w, c, s = _static_force(flow, forces.evaluate(xq, yq), frame)
    wx, wy = relative_velocity(flow, speed, du, dv)
    ratio = (wx * wx + wy * wy) / (speed * speed * w * w)
    # rotation by β − β0: cos and sin from the two unit vectors
    wn = np.hypot(wx, wy)
    cr = (wx * c + wy * s) / wn
    sr = (wy * c - wx * s) / wn
    k = 0.5 * density * diameter * speed * speed
    fxx = k * ratio * (cr * fx - sr * fy)
    fyy = k * ratio * (sr * fx + cr * fy)
    return fxx, fyy, np.zeros(np.shape(fxx))
