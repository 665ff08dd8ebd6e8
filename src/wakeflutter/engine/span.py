"""Spans: the modal system of a subspan, cable or pipe at its spacer-end positions.

The strips of the span's :class:`~wakeflutter.model.SpanModel` are linearised in the
field along the rest (or deflected) profile and projected onto the modes; the critical
speed is found by the exact engine mode by mode where no two spanwise modes couple, by
the certified march of the state matrix's eigenvalues otherwise (docs/theory.md §14).
"""

from __future__ import annotations

import numpy as np

from ..core import certified, stability
from ..core import span as core_span
from ..errors import CaseError
from ..model import Model, SpanModel
from .linear import Linearised, linearise_model, screen_flow
from .reasons import NoData
from .results import Evaluation
from .static import StaticProblem, newton_solve, static_continuation


def strip_positions(span: SpanModel, x, y):
    """Rest positions [D] of every strip, shape (N, P), for spacer-end positions (N,)."""
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    return x[:, None] + span.offset_x[None, :], y[:, None] + span.offset_y[None, :]


def span_system(model: Model, x, y, displacement=None, trial: bool = False) -> Linearised:
    """Modal system matrices at spacer-end positions (x, y) [D].

    Parameters
    ----------
    model : Model
        With ``model.span``.
    x, y : ndarray, shape (N,)
    displacement : ndarray, shape (N, d N), optional
        Modal static displacements [m]: the strips are linearised about the deflected
        shape instead of the rest profile.
    trial : bool
        A Newton trial iterate: a coefficient table is extrapolated instead of screened
        (only a converged shape is checked against the table).

    Returns
    -------
    Linearised
        ``system``: the (d N)-DOF matrices of the batch; ``reason`` (int8, (N,)): the
        no-data reason of the first strip that has one (0 where every strip has data);
        ``lin``: the strips' linearisation, (N P, ...); ``flow``: the strips' flow.
    """
    span = model.span
    xs, ys = strip_positions(span, x, y)
    if displacement is not None:
        du, dv = strip_displacement(span, displacement)
        xs = xs + du / model.wake_diameter
        ys = ys + dv / model.wake_diameter
    n, p = xs.shape
    flow = model.field.evaluate(xs.ravel(), ys.ravel())
    reason_strip, safe = screen_flow(model, flow)
    if trial:
        reason_strip = np.where(reason_strip == NoData.TABLE, NoData.NONE, reason_strip)
        safe = {k: np.where(reason_strip == NoData.NONE, flow[k], v) for k, v in safe.items()}
    reason_strip = reason_strip.reshape(n, p)
    bad = reason_strip != NoData.NONE
    first = np.argmax(bad, axis=1)
    reason = np.where(bad.any(axis=1), reason_strip[np.arange(n), first], NoData.NONE)
    lin = linearise_model(model, safe, xs.ravel(), ys.ravel(), extrapolate=trial)
    idx = np.asarray(model.structure.index)
    q = 0.5 * model.density * model.conductor_diameter

    def modal(mat):
        sub = mat[:, idx[:, None], idx[None, :]].reshape(n, p, idx.size, idx.size)
        return core_span.modal_matrix(sub, span.basis, span.weights)

    valid = lin.valid.reshape(n, p).all(axis=1) & (reason == NoData.NONE)
    a_mod = modal(np.where(np.isfinite(lin.A), lin.A, 0.0))
    b_mod = modal(np.where(np.isfinite(lin.B), lin.B, 0.0))
    system = stability.SystemMatrices(
        mass=span.mass_matrix, damping0=span.damping_matrix, damping_per_speed=-q * b_mod,
        stiffness0=span.stiffness_matrix, stiffness_per_speed2=-q * a_mod)
    reason = np.where(valid | (reason != NoData.NONE), reason, NoData.OUTSIDE)
    return Linearised(system, reason.astype(np.int8), lin, flow)


def strip_displacement(span: SpanModel, modal_displacement: np.ndarray):
    """Displacements (u, v) [m] at the strips, each (N, P), from modal amplitudes (N, d N)."""
    disp = np.einsum("pik,nk->npi", span.basis, modal_displacement)   # (N, P, d)
    return _to_xy(span, disp)


def _to_xy(span, disp):
    """Split DOF-space displacements (..., d) into u and v by the structure's DOFs."""
    if span.dofs == "xy":
        return disp[..., 0], disp[..., 1]
    zero = np.zeros(disp.shape[:-1])
    return (disp[..., 0], zero) if span.dofs == "x" else (zero, disp[..., 0])


def evaluate_spans(model: Model, x, y) -> Evaluation:
    """Critical speed, kind, frequency and unstable mode at spacer-end positions.

    Returns
    -------
    Evaluation
        With ``mode`` (int8, 1-based spanwise mode number, 0 where stable or no data) and
        ``vector``, the complex modal amplitudes of the growing mode at onset, (N, d N).
    """
    if model.time_lag > 0:
        raise CaseError(f"{model.case.source}: [aerodynamics] time_lag > 0 is not "
                        "implemented for spans; expected time_lag = 0 with a [span] table")
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    system, reason, _, _ = span_system(model, x, y)
    ok = reason == NoData.NONE
    n = x.size
    span = model.span
    decoupled = ok & uncoupled_modes(system, span.n_planes)
    vc = np.full(n, np.nan)
    kind = np.where(ok, stability.STABLE, stability.NO_DATA).astype(np.int8)
    freq = np.full(n, np.nan)
    mode = np.zeros(n, dtype=np.int8)
    vector = np.full((n, system.mass.shape[0]), np.nan, dtype=complex)
    rows = np.flatnonzero(ok & ~decoupled)
    if rows.size:       # coupled modes: the certified march (no window missed)
        onset = certified.critical_speed(system.subset(rows), model.speed_max)
        vc[rows], kind[rows], freq[rows] = (onset.critical_speed, onset.instability,
                                            onset.frequency)
        vector[rows] = onset.vector
        has = np.isin(onset.instability, (stability.FLUTTER, stability.DIVERGENCE))
        mode[rows[has]] = core_span.dominant_mode(onset.vector[has], span.modal_masses,
                                                  span.n_planes)
    rows = np.flatnonzero(decoupled)
    if rows.size:       # every mode on its own: the exact engine, block by block
        blocks = _mode_blocks(span)
        best = np.full(rows.size, np.inf)
        for j, dofs in enumerate(blocks):
            sub = system.subset(rows).restrict(dofs)
            omega = 2 * np.pi * span.natural_frequencies[dofs[0]]
            on = stability.critical_speed(sub, model.speed_max, omega)
            v = np.where(np.isin(on.instability, (stability.FLUTTER, stability.DIVERGENCE)),
                         on.critical_speed, np.inf)
            take = v < best
            best = np.where(take, v, best)
            idx = rows[take]
            vc[idx], kind[idx], freq[idx] = (on.critical_speed[take], on.instability[take],
                                             on.frequency[take])
            mode[idx] = j + 1
        unstable = rows[np.isfinite(best)]
        if unstable.size:
            vector[unstable] = stability.growing_mode(system.subset(unstable),
                                                      vc[unstable])[1]
    reason = np.where((kind == stability.NO_DATA) & (reason == NoData.NONE),
                      NoData.OUTSIDE, reason).astype(np.int8)
    return Evaluation(vc, kind.astype(np.int8), freq, reason, mode=mode, vector=vector)


UNCOUPLED_TOL = 1e-13   # relative size of the modal coupling terms treated as rounding


def _mode_blocks(span) -> list:
    """The DOFs (plane-major indices) of each spanwise mode j: [j, N + j, ...]."""
    n_modes = span.modes.n
    return [[k * n_modes + j for k in range(span.n_planes)] for j in range(n_modes)]


def uncoupled_modes(system, n_planes: int) -> np.ndarray:
    """Positions whose modal matrices couple no two spanwise modes (beyond rounding).

    Then the system is a set of independent d-DOF blocks, one per mode, and the exact
    polynomial engine applies to each: a span whose rest position does not vary along
    it, with shapes orthogonal in the uniform mass (sines, beam modes), is such a system.
    """
    nd = system.mass.shape[0]
    n_modes = nd // n_planes
    mode_of = np.tile(np.arange(n_modes), n_planes)
    cross = mode_of[:, None] != mode_of[None, :]
    out = np.ones(np.shape(system.damping_per_speed)[0], dtype=bool)
    for mat in (system.mass, system.damping0, system.stiffness0, system.damping_per_speed,
                system.stiffness_per_speed2):
        a = np.abs(np.asarray(mat))
        if a.ndim == 2:     # shared by the batch
            if a[cross].max(initial=0.0) > UNCOUPLED_TOL * a.max():
                return np.zeros_like(out)
            continue
        scale = a.reshape(a.shape[0], -1).max(axis=1)
        out &= a[:, cross].max(axis=1, initial=0.0) <= UNCOUPLED_TOL * scale
    return out


def span_static_shape(model, x, y, speed, a0):
    """Vectorised Newton for K̃ a = ½ρb V0² ∫ Φᵀ C(x(z) + u(z)/D) dz.

    Returns the modal displacements a [m] (N, d N), a converged mask (converged with every
    strip in the data), and the system linearised about them.
    """
    problem = span_problem(model, np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    rows = np.arange(np.size(x))
    a, conv, reason = problem.solve(rows, np.asarray(speed, dtype=float), a0)
    return a, conv & (reason == NoData.NONE), problem.system(rows, a)


def span_problem(model: Model, x, y) -> StaticProblem:
    """The :class:`~wakeflutter.engine.static.StaticProblem` of spans at spacer-end positions."""
    span = model.span
    idx = np.asarray(model.structure.index)
    q = 0.5 * model.density * model.conductor_diameter

    def scale(a):
        return np.maximum(model.wake_diameter, np.abs(a))

    def solve(rows, speeds, a0):
        kq = q * np.asarray(speeds, dtype=float) ** 2

        def evaluate(sub, a):
            system, reason, lin, _ = span_system(model, x[rows[sub]], y[rows[sub]],
                                              displacement=a, trial=True)
            m, p = sub.size, span.z.size
            mean = lin.mean[:, idx].reshape(m, p, idx.size)
            force = core_span.modal_vector(np.where(np.isfinite(mean), mean, 0.0),
                                           span.basis, span.weights)
            resid = a @ span.stiffness_matrix.T - kq[sub, None] * force
            jac = span.stiffness_matrix[None] + kq[sub, None, None] \
                * system.stiffness_per_speed2 / q
            finite = (reason == NoData.NONE) & np.isfinite(resid).all(axis=1) \
                & np.isfinite(jac).all(axis=(1, 2))
            return resid, jac, finite

        a, conv = newton_solve(evaluate, a0, scale)
        reason = np.full(rows.size, NoData.NO_EQUILIBRIUM, dtype=np.int8)
        if conv.any():
            reason[conv] = span_system(model, x[rows[conv]], y[rows[conv]],
                                       displacement=a[conv]).reason
        return a, conv, reason

    def system(rows, a):
        return span_system(model, x[rows], y[rows],
                           displacement=np.where(np.isfinite(a), a, 0.0))[0]

    def stable(rows, speeds, a):
        c, k = system(rows, a).at_speed(speeds)
        return ~stability.growth_is_positive(np.linalg.inv(span.mass_matrix), c, k)

    return StaticProblem(solve=solve, stable=stable, system=system, scale=scale)


def evaluate_spans_static(model: Model, x, y) -> Evaluation:
    """Critical speeds of spans linearised about their static shape at each speed.

    As :func:`~wakeflutter.engine.section.evaluate_sections_static`, with the modal
    equilibrium continued and classified by :func:`static_continuation`. The
    :class:`Evaluation` has the unstable ``mode`` and, as ``deflected_x``,
    ``deflected_y``, the midspan position at onset [D].
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    base = evaluate_spans(model, x, y)       # no-data reasons at rest
    n = x.size
    ok = base.instability != stability.NO_DATA
    onsets = static_continuation(span_problem(model, x, y), ok,
                                 model.span.mass_matrix.shape[0], model.speed_max)
    idx = onsets.rows
    vc = np.full(n, np.nan)
    kind = np.where(ok, stability.STABLE, stability.NO_DATA).astype(np.int8)
    reason = base.no_data_reason.copy()
    freq = np.full(n, np.nan)
    mode = np.zeros(n, dtype=np.int8)
    x_mid, y_mid = np.full(n, np.nan), np.full(n, np.nan)
    if idx.size:
        has = onsets.kind != stability.NO_DATA
        vc[idx] = np.where(has, onsets.speed, np.nan)
        kind[idx] = onsets.kind
        reason[idx] = onsets.reason
        lam, vec, _ = stability.growing_mode(onsets.system, onsets.speed)
        flutter = onsets.kind == stability.FLUTTER
        freq[idx] = np.where(flutter, np.abs(lam.imag) / (2 * np.pi),
                             np.where(has, 0.0, np.nan))
        good = np.isfinite(vec).all(axis=1)
        m = core_span.dominant_mode(np.where(good[:, None], vec, 0.0),
                                    model.span.modal_masses, model.span.n_planes)
        mode[idx] = np.where(has, np.where(good, m, 1), 0)
        xm, ym = midspan_position(model, x[idx], y[idx], onsets.state)
        x_mid[idx] = np.where(has, xm, np.nan)
        y_mid[idx] = np.where(has, ym, np.nan)
    return Evaluation(vc, kind, freq, reason, deflected_x=x_mid, deflected_y=y_mid, mode=mode)


def midspan_position(model, x, y, modal_displacement):
    """Position [D] of the midspan section, deflected by modal amplitudes [m]."""
    span = model.span
    dx, dy = span.midspan_offset
    basis = span.basis_at(0.5 * span.modes.length)
    disp = np.einsum("pik,nk->npi", basis, np.where(np.isfinite(modal_displacement),
                                                     modal_displacement, 0.0))
    u, v = _to_xy(span, disp)
    return (x + dx + u[:, 0] / model.wake_diameter,
            y + dy + v[:, 0] / model.wake_diameter)
