"""A moving windward conductor (``[windward]``): the leeward section and its wake-maker as
one delay system of n + 2 DOFs (docs/theory.md §18).

DOFs: the leeward structure's (its order, e.g. u, v) then the windward conductor's
translations (u_w, v_w) [m]. The leeward conductor sees the field at its position relative
to the windward one as it was τc = x D / (c V0) ago; its displacement forces (with flow
lag μ: τ later still) therefore act on the windward DOFs with the opposite sign of their
u, v columns. The windward conductor feels the free-stream quasi-static forces.
"""

from __future__ import annotations

import numpy as np

from ..core import aero, delay, stability
from ..model import Model
from .linear import linearise_model, screen_flow
from .reasons import NoData
from .results import Evaluation, onset_evaluation

#: names of the windward conductor's DOFs (mode shapes, time series)
WINDWARD_DOFS = ("x_windward", "y_windward")


def free_stream_matrices(model: Model):
    """(Cv, Kv) [per V0, per V0²] of the windward conductor's free-stream forces (2 × 2).

    The section's quasi-static forces in the uniform stream φ = (1, 0) linearised about
    rest (diameter D = the field's length unit): for a circular section
    Cv = ½ρD CD diag(2, 1) (the relative-velocity damping) and Kv = 0 — a translation in
    a uniform stream changes no force.
    """
    one = np.ones(1)
    zero = np.zeros(1)
    flow = {"phi_x": one, "phi_y": zero, "dphi_x_dx": zero, "dphi_x_dy": zero,
            "dphi_y_dx": zero, "dphi_y_dy": zero}
    lin = aero.linearise(flow, model.section, diameter=model.wake_diameter,
                         wake_diameter=model.wake_diameter, orientation=model.orientation)
    q = 0.5 * model.density * model.wake_diameter
    return -q * lin.B[0, :2, :2], -q * lin.A[0, :2, :2]


def windward_system(model: Model, flow: dict, lin: aero.LinearAero, x):
    """The (n + 2)-DOF system and its :class:`~wakeflutter.core.delay.Delays` at
    linearised positions (``x`` [D] the streamwise separation from the windward conductor).

    Kv = [[Kv_L, −Kv_L[:, uv]], [0, Kv_W]]: the leeward part acts with the flow lag
    s = μ b/|φ| (at once when μ = 0), the coupling with s + x D / c, the windward part at
    once. The damping is not coupled: the windward velocity does not enter the leeward
    forces (the displaced wake's fluid moves with it only at the convection speed, §18).
    """
    w = model.windward
    s_l = model.structure
    n_l = s_l.n
    n = n_l + 2
    lee = stability.assemble(s_l, lin, model.density, model.conductor_diameter)
    nb = np.shape(lee.stiffness_per_speed2)[0]
    cv_w, kv_w = free_stream_matrices(model)
    ws = w.structure
    mass = np.zeros((n, n))
    c0 = np.zeros((n, n))
    k0 = np.zeros((n, n))
    for a, left, right in ((mass, s_l.mass_matrix, ws.mass_matrix),
                           (c0, s_l.damping_matrix, ws.damping_matrix),
                           (k0, s_l.stiffness_matrix, ws.stiffness_matrix)):
        a[:n_l, :n_l] = left
        a[n_l:, n_l:] = right
    # spacers as springs between the translations: k (u_L − u_W) on each
    lee_uv = [s_l.dofs.index("x"), s_l.dofs.index("y")]
    for j, k in enumerate(w.coupling):
        i_l, i_w = lee_uv[j], n_l + j
        k0[i_l, i_l] += k
        k0[i_w, i_w] += k
        k0[i_l, i_w] -= k
        k0[i_w, i_l] -= k
    cv = np.zeros((nb, n, n))
    cv[:, :n_l, :n_l] = lee.damping_per_speed
    cv[:, n_l:, n_l:] = cv_w
    own = np.zeros((nb, n, n))
    own[:, :n_l, :n_l] = lee.stiffness_per_speed2
    coupling = np.zeros((nb, n, n))
    coupling[:, :n_l, n_l:] = -lee.stiffness_per_speed2[:, :, lee_uv]
    kv = own + coupling
    kv[:, n_l:, n_l:] = kv_w
    system = stability.SystemMatrices(mass, c0, cv, k0, kv)
    s_c = np.asarray(x, dtype=float) * model.wake_diameter / w.convection
    if model.time_lag > 0:
        s_lag = delay.lag_length(model.time_lag, model.conductor_diameter, flow["phi_x"],
                                 flow["phi_y"])
        return system, delay.Delays((own, coupling), (s_lag, s_lag + s_c))
    return system, delay.Delays((coupling,), (s_c,))


def windward_position(model: Model, x, y):
    """(system, delays, flow, linearised aerodynamics, no-data reason) at rest positions."""
    x = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    y = np.atleast_1d(np.asarray(y, dtype=float)).ravel()
    flow = model.field.evaluate(x, y)
    reason, safe = screen_flow(model, flow)
    lin = linearise_model(model, safe, x, y)
    system, delays = windward_system(model, safe, lin, x)
    return system, delays, safe, lin, reason


def evaluate_windward(model: Model, x: np.ndarray, y: np.ndarray) -> Evaluation:
    """Critical speeds of the leeward section with its moving windward conductor.

    The lowest crossing of the (n + 2)-DOF delay system (:func:`delay.critical_speed`);
    positions upstream of the windward conductor (x ≤ 0: no convected wake) and those the
    flow screening rejects get no data.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    system, delays, _, lin, reason = windward_position(model, x, y)
    reason[(reason == NoData.NONE) & ~(x > 0)] = NoData.OUTSIDE
    ok = reason == NoData.NONE
    onset = delay.critical_speed(system, delays, model.speed_max, model.omega_ref,
                                 valid=ok & lin.valid)
    return onset_evaluation(onset, ok, reason)
