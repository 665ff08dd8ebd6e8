"""Sections: one rigid section per rest position, at rest or statically deflected."""

from __future__ import annotations

import numpy as np

from ..core import delay, stability
from ..errors import CaseError
from ..model import Model
from .linear import Linearised, linearise_model, screen_flow
from .reasons import NoData
from .results import Evaluation, onset_evaluation
from .static import StaticProblem, characteristic_at, newton_solve, static_continuation


def section_system(model: Model, x, y, twist=0.0) -> Linearised:
    """The linearised section system at positions ``(x, y)`` [D], with a static ``twist``
    [rad] added to the orientation (the flow is linearised as it is: no screening)."""
    flow = model.field.evaluate(x, y)
    reason, _ = screen_flow(model, flow, twist=twist)
    lin = linearise_model(model, flow, x, y, twist=twist)
    system = stability.assemble(model.structure, lin, model.density, model.conductor_diameter)
    return Linearised(system, reason, lin, flow)


def section_lag(model: Model, flow: dict) -> np.ndarray:
    """s = μ b / |φ| [m] at evaluated flows: the lag of the displacement forces is s / V0."""
    return delay.lag_length(model.time_lag, model.conductor_diameter, flow["phi_x"],
                            flow["phi_y"])


def evaluate_sections(model: Model, x: np.ndarray, y: np.ndarray) -> Evaluation:
    """Critical speeds at flat arrays of rest positions ``x``, ``y`` [D] (one chunk).

    Positions outside the field, in reversed or stagnant flow (φx ≤ 1e-3), or whose rest
    angle of attack falls outside a (non-extrapolating) coefficient table get
    ``instability = no-data`` with the reason; nothing raises for a single position.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    flow = model.field.evaluate(x, y)
    reason, safe = screen_flow(model, flow)
    ok = reason == NoData.NONE
    lin = linearise_model(model, safe, x, y)
    system = stability.assemble(model.structure, lin, model.density, model.conductor_diameter)
    if model.time_lag > 0:
        onset = delay.critical_speed(system, section_lag(model, safe), model.speed_max,
                                     model.omega_ref, valid=ok & lin.valid)
    else:
        onset = stability.critical_speed(system, model.speed_max, model.omega_ref,
                                         valid=ok & lin.valid)
    return onset_evaluation(onset, ok, reason)


def evaluate_sections_structures(model: Model, structures, x: np.ndarray,
                                 y: np.ndarray) -> Evaluation:
    """:func:`evaluate_sections` for several structures at once, the flow linearised once.

    The flow, its screening and the aerodynamic linearisation depend on the position, not
    on the structure, so they are computed once for the batch of positions and paired
    with every structure of ``structures`` (each a
    :class:`~wakeflutter.core.structure.Structure` of the model's DOFs, e.g. one per
    ``[sweep]`` combination of damping, detuning and tilt). Every (structure, position)
    pair is then one row of a single call of the exact solver: no Python loop over the
    structures. Each value is the same, bit for bit, as :func:`evaluate_sections` of
    ``replace(model, structure=s)`` (rows are independent; ``tests/test_scale.py``).

    Returns
    -------
    Evaluation
        Of ``len(structures) * x.size`` rows, structure-major: row ``c * x.size + p`` is
        structure c at position p.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    structures = list(structures)
    n_pos, n_str = x.size, len(structures)
    if model.time_lag > 0:
        raise CaseError(f"{model.case.source}: several structures per linearisation are "
                        "implemented for the quasi-static model only (time_lag = 0)")
    flow = model.field.evaluate(x, y)
    reason, safe = screen_flow(model, flow)
    ok = reason == NoData.NONE
    lin = linearise_model(model, safe, x, y)
    aero = stability.assemble(structures[0], lin, model.density, model.conductor_diameter)
    n = aero.mass.shape[0]
    cv = np.broadcast_to(aero.damping_per_speed, (n_pos, n, n))
    kv = np.broadcast_to(aero.stiffness_per_speed2, (n_pos, n, n))
    valid = np.tile(ok & lin.valid, n_str)
    vc = np.empty(n_str * n_pos)
    kind = np.empty(n_str * n_pos, dtype=np.int8)
    freq = np.empty(n_str * n_pos)
    # the solver scales by one mass matrix and one reference frequency: a group each
    groups: dict[tuple, list[int]] = {}
    for c, s in enumerate(structures):
        if s.dofs != structures[0].dofs:
            raise CaseError(f"{model.case.source}: structures of one batch must share their "
                            f"degrees of freedom; expected '{structures[0].dofs}', found "
                            f"'{s.dofs}'")
        key = (np.asarray(s.mass_matrix, dtype=float).tobytes(), float(s.reference_frequency))
        groups.setdefault(key, []).append(c)
    for members in groups.values():
        first = structures[members[0]]
        rows = (np.asarray(members)[:, None] * n_pos + np.arange(n_pos)).ravel()
        g = len(members)
        system = stability.SystemMatrices(
            mass=first.mass_matrix,
            damping0=np.repeat(np.stack([structures[c].damping_matrix for c in members]),
                               n_pos, axis=0),
            damping_per_speed=np.tile(cv, (g, 1, 1)),
            stiffness0=np.repeat(np.stack([structures[c].stiffness_matrix for c in members]),
                                 n_pos, axis=0),
            stiffness_per_speed2=np.tile(kv, (g, 1, 1)))
        onset = stability.critical_speed(system, model.speed_max,
                                         2 * np.pi * first.reference_frequency,
                                         valid=valid[rows])
        vc[rows], kind[rows], freq[rows] = (onset.critical_speed, onset.instability,
                                            onset.frequency)
    ok_all = np.tile(ok, n_str)
    kind[~ok_all] = stability.NO_DATA
    vc = np.where(ok_all, vc, np.nan)
    freq = np.where(ok_all, freq, np.nan)
    reason = np.tile(reason, n_str)
    reason[(kind == stability.NO_DATA) & (reason == NoData.NONE)] = NoData.OUTSIDE
    return Evaluation(vc, kind, freq, reason)


def deflected_state(model: Model, x, y, q):
    """Position [D] and twist [rad] of sections at rest positions (x, y) displaced by q.

    ``q`` (N, n) holds the structure's DOFs (u, v [m], θ [rad]) in its order.
    """
    dofs = model.structure.dofs
    d = model.wake_diameter
    xq = x + (q[:, dofs.index("x")] / d if "x" in dofs else 0.0)
    yq = y + (q[:, dofs.index("y")] / d if "y" in dofs else 0.0)
    twist = q[:, dofs.index("t")] if "t" in dofs else np.zeros(np.shape(x))
    return xq, yq, twist


def _section_scale(model: Model):
    dofs = model.structure.dofs
    is_angle = np.array([d == "t" for d in dofs])

    def scale(q):
        return np.where(is_angle, np.maximum(1.0, np.abs(q)),
                        np.maximum(model.wake_diameter, np.abs(q)))
    return scale


def _finite_flow(flow):
    shape = np.shape(flow["phi_x"])
    finite = np.ones(shape, dtype=bool)
    for v in flow.values():
        finite &= np.isfinite(v)
    finite &= np.hypot(flow["phi_x"], flow["phi_y"]) > 0
    return finite, {k: np.where(finite, v, 1.0 if k == "phi_x" else 0.0)
                    for k, v in flow.items()}


def section_problem(model: Model, x, y) -> StaticProblem:
    """The :class:`StaticProblem` of sections at rest positions x, y [D] (flat arrays).

    The equilibrium K q = ½ρb V0² C(x + q/D, θ0 + θ) includes the static twist θ in the
    angle of attack; its Jacobian is K(V0) of the linearised system. Trial iterates may
    leave a coefficient table (the table is extrapolated for them); only the converged
    equilibrium is screened.
    """
    s = model.structure
    idx = np.asarray(s.index)
    k_struct = s.stiffness_matrix

    def solve(rows, speeds, state0):
        kq = 0.5 * model.density * model.conductor_diameter * np.asarray(speeds, dtype=float) ** 2

        def evaluate(sub, q):
            xq, yq, tw = deflected_state(model, x[rows[sub]], y[rows[sub]], q)
            finite, flow = _finite_flow(model.field.evaluate(xq, yq))
            lin = linearise_model(model, flow, xq, yq, twist=tw, extrapolate=True)
            mean = lin.mean[:, idx]
            a = lin.A[:, idx[:, None], idx[None, :]]
            with np.errstate(all="ignore"):
                resid = q @ k_struct.T - kq[sub, None] * mean
                jac = k_struct[None] - kq[sub, None, None] * a
            finite &= np.isfinite(resid).all(axis=1) & np.isfinite(jac).all(axis=(1, 2))
            return resid, jac, finite

        q, conv = newton_solve(evaluate, state0, _section_scale(model))
        reason = np.full(rows.size, NoData.NO_EQUILIBRIUM, dtype=np.int8)
        if conv.any():
            xq, yq, tw = deflected_state(model, x[rows[conv]], y[rows[conv]], q[conv])
            reason[conv], _ = screen_flow(model, model.field.evaluate(xq, yq), twist=tw)
        return q, conv, reason

    def system(rows, q):
        q = np.where(np.isfinite(q), q, 0.0)
        xq, yq, tw = deflected_state(model, x[rows], y[rows], q)
        _, safe = screen_flow(model, model.field.evaluate(xq, yq), twist=tw)
        lin = linearise_model(model, safe, xq, yq, twist=tw)
        return stability.assemble(s, lin, model.density, model.conductor_diameter)

    def stable(rows, speeds, q):
        a = characteristic_at(system(rows, q), speeds, model.omega_ref)
        last, others = stability.hurwitz_conditions(a)
        good = np.isfinite(a).all(axis=(0, 1)) & (last[0] > 0)
        for c in others:
            good &= c[0] > 0
        return good

    return StaticProblem(solve=solve, stable=stable, system=system,
                         scale=_section_scale(model))


def equilibrium_at(model: Model, x, y, speed, state0=None):
    """Static equilibria q [m, m, rad] of sections at one speed each (no continuation).

    Returns q (N, n), the converged mask and the no-data reason at each equilibrium.
    """
    x = np.atleast_1d(np.asarray(x, dtype=float))
    y = np.atleast_1d(np.asarray(y, dtype=float))
    speed = np.broadcast_to(np.asarray(speed, dtype=float), x.shape)
    q0 = np.zeros((x.size, model.structure.n)) if state0 is None else np.atleast_2d(state0)
    return section_problem(model, x, y).solve(np.arange(x.size), speed, q0)


def evaluate_sections_static(model: Model, x: np.ndarray, y: np.ndarray) -> Evaluation:
    """Critical speeds when each speed is linearised about its static equilibrium.

    The equilibrium, twist included, is continued in V0 and its loss classified by
    :func:`static_continuation`. The :class:`Evaluation` has the deflected position at
    onset (x, y) [D] and its twist [rad].
    """
    if model.time_lag > 0:
        raise CaseError(f"{model.case.source}: [aerodynamics] time_lag > 0 is not "
                        "implemented with [map] static_equilibrium = true; expected "
                        "static_equilibrium = false or time_lag = 0")
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    base = evaluate_sections(model, x, y)        # no-data reasons at the rest position
    n = x.size
    ok = base.instability != stability.NO_DATA
    onsets = static_continuation(section_problem(model, x, y), ok, model.structure.n,
                                 model.speed_max)
    idx = onsets.rows
    vc = np.full(n, np.nan)
    kind = np.where(ok, stability.STABLE, stability.NO_DATA).astype(np.int8)
    reason = base.no_data_reason.copy()
    freq = np.full(n, np.nan)
    x_def, y_def, twist = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    if idx.size:
        has = onsets.kind != stability.NO_DATA
        vc[idx] = np.where(has, onsets.speed, np.nan)
        kind[idx] = onsets.kind
        reason[idx] = onsets.reason
        a = characteristic_at(onsets.system, onsets.speed, model.omega_ref)
        w_hat = stability.onset_frequency(a, np.ones(idx.size), onsets.kind)
        freq[idx] = np.where(onsets.kind == stability.FLUTTER,
                             w_hat * model.omega_ref / (2 * np.pi),
                             np.where(has, 0.0, np.nan))
        xd, yd, tw = deflected_state(model, x[idx], y[idx], onsets.state)
        x_def[idx] = np.where(has, xd, np.nan)
        y_def[idx] = np.where(has, yd, np.nan)
        twist[idx] = np.where(has, tw, np.nan)
    return Evaluation(vc, kind, freq, reason, deflected_x=x_def, deflected_y=y_def,
                      deflected_twist=twist)
