"""Subspans, cables and pipes along their length: the case's ``[span]`` as a modal model.

The edge between the case and :mod:`wakeflutter.core.span`: builds the modes, the strips
and the rest-position profile, assembles the modal system at a batch of spacer-end
positions (x, y) and finds its critical speed with the any-n engine
(:func:`~wakeflutter.core.stability.scan_critical_speed`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .core import span as core_span
from .core import stability
from .core.span import SpanModes


@dataclass(frozen=True)
class SpanModel:
    """The modal description of a span (everything that does not depend on the position).

    Attributes
    ----------
    modes : SpanModes
        Shapes and frequencies of plane 1 (the span's reference modes).
    plane_modes : tuple
        The modes of every plane (plane 2: plane 1's with frequencies × frequency_ratio,
        or the sagged cable's in-plane modes).
    z, weights : ndarray, shape (P,)
        Gauss strips [m] and their weights [m].
    offset_x, offset_y : ndarray, shape (P,)
        Rest position of each strip relative to the spacer-end position [D].
    basis : ndarray, shape (P, d, d N)
        Φ at the strips.
    mass_matrix, damping_matrix, stiffness_matrix : ndarray, shape (d N, d N)
        Modal M̃ [kg], C̃ [kg s-1], K̃ [kg s-2].
    n_planes : int
        d: 2 for ``"xy"``, 1 for a single plane.
    planes : ndarray, shape (d, d)
        Plane unit vectors (columns) in the structure's DOF space.
    dofs : str
        ``"xy"``, ``"x"`` or ``"y"``.
    """

    modes: SpanModes
    plane_modes: tuple
    z: np.ndarray
    weights: np.ndarray
    offset_x: np.ndarray
    offset_y: np.ndarray
    basis: np.ndarray
    mass_matrix: np.ndarray
    damping_matrix: np.ndarray
    stiffness_matrix: np.ndarray
    n_planes: int
    planes: np.ndarray
    dofs: str = "xy"

    @property
    def natural_frequencies(self) -> np.ndarray:
        """Frequencies [Hz] of every modal coordinate, plane-major, shape (d N,)."""
        return np.concatenate([m.frequencies for m in self.plane_modes])

    @property
    def modal_masses(self) -> np.ndarray:
        """M_kj [kg] of every plane's modes, shape (d, N)."""
        return np.diag(self.mass_matrix).reshape(self.n_planes, -1)

    def basis_at(self, z) -> np.ndarray:
        """Φ at positions z [m]: shape (len(z), d, d N)."""
        z = np.atleast_1d(np.asarray(z, dtype=float))
        return core_span.modal_basis([m.shapes(z) for m in self.plane_modes], self.planes)


def plane_modes_of(case) -> tuple:
    """The modes of each plane of the case's ``[span]``.

    Plane 2 (axis 2: vertical when axis_angle = 0) has plane 1's shapes at
    ``frequency_ratio`` times the frequencies, or, with ``axial_stiffness``, the in-plane
    modes of the sagged cable (Irvine); a single ``y`` plane is the vertical one.
    """
    from dataclasses import replace

    sp = case["span"]
    dofs = case.conductor["degrees_of_freedom"]
    first = span_modes_of(case)
    if "axial_stiffness" in sp:
        sagged = core_span.sagged_cable_modes(sp["length"], case.conductor["mass"],
                                              sp["tension"], sp["axial_stiffness"],
                                              sp["modes"])
        return (sagged,) if dofs == "y" else (first, sagged)
    if dofs != "xy":
        return (first,)
    return (first, replace(first, frequencies=first.frequencies * sp["frequency_ratio"]))


def span_modes_of(case) -> SpanModes:
    """The plane-1 modes of the case's ``[span]``: analytic, or from ``modes_file``."""
    sp = case["span"]
    if "modes_file" in sp:
        return _file_modes(case)
    return core_span.span_modes(sp["length"], case.conductor["mass"], sp["modes"],
                                tension=sp["tension"], bending_stiffness=sp["bending_stiffness"],
                                boundary=sp["boundary"])


def _file_modes(case):
    from .errors import DataError
    from .io.modes import read_modes

    sp = case["span"]
    path = case.resolve(sp["modes_file"])
    data, meta = read_modes(path)
    freqs = np.asarray(sp["mode_frequencies"], dtype=float)
    if freqs.size != data["shapes"].shape[0]:
        raise DataError(f"{path}: {data['shapes'].shape[0]} shape columns "
                        f"({', '.join(meta['names'])}) but [span] mode_frequencies has "
                        f"{freqs.size} values")
    length = sp["length"]
    z = data["z"]
    if abs(z[0]) > 1e-9 * length or abs(z[-1] - length) > 1e-6 * length:
        raise DataError(f"{path}: z runs from {z[0]:g} to {z[-1]:g} m; expected 0 to the "
                        f"span length {length:g} m")
    order = np.argsort(freqs, kind="stable")[: sp["modes"]]
    extra = {}
    for key, attr in (("modal_masses", "masses"), ("mode_damping_ratios", "damping_ratios")):
        if key in sp:
            extra[attr] = np.asarray(sp[key], dtype=float)[order]
    return core_span.TabulatedModes(length=float(length), frequencies=freqs[order],
                                    z_grid=z, shape_grid=data["shapes"][order], **extra)


def profile_offsets(profile: dict | None, fraction: np.ndarray):
    """Offsets (dx, dy) [D] of the rest position at fractions z/L of the span."""
    if not profile:
        return np.zeros(fraction.shape), np.zeros(fraction.shape)
    zp = np.asarray(profile["z"], dtype=float)
    out = []
    for key in ("dx", "dy"):
        vals = np.asarray(profile[key], dtype=float)
        if profile["interpolation"] == "cubic" and zp.size >= 3:
            from scipy.interpolate import CubicSpline

            out.append(CubicSpline(zp, vals, bc_type="not-a-knot")(fraction))
        else:
            out.append(np.interp(fraction, zp, vals))
    return out[0], out[1]


def build_span(case) -> SpanModel:
    """The :class:`SpanModel` of a case with ``[span]``."""
    sp = case["span"]
    c = case.conductor
    plane_modes = plane_modes_of(case)
    z, w = core_span.gauss_points(sp["length"], sp["points"])
    dx, dy = profile_offsets(sp.get("profile"), z / sp["length"])
    dofs = c["degrees_of_freedom"]
    planes = core_span.plane_vectors(dofs, math.radians(c["axis_angle"]))
    n_planes = planes.shape[0]
    basis = core_span.modal_basis([m_.shapes(z) for m_ in plane_modes], planes)
    m, cc, k = core_span.modal_structure(plane_modes, c["mass"], c["damping_ratios"])
    return SpanModel(modes=plane_modes[0], plane_modes=plane_modes, z=z, weights=w,
                     offset_x=dx, offset_y=dy, basis=basis, mass_matrix=m,
                     damping_matrix=cc, stiffness_matrix=k, n_planes=n_planes,
                     planes=planes, dofs=dofs)


def strip_positions(span: SpanModel, x, y):
    """Rest positions [D] of every strip, shape (N, P), for spacer-end positions (N,)."""
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    return x[:, None] + span.offset_x[None, :], y[:, None] + span.offset_y[None, :]


def span_system(model, x, y, displacement=None, trial: bool = False):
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
    system : SystemMatrices
        (d N)-DOF matrices of the batch.
    reason : ndarray of int8, shape (N,)
        No-data reason of the first strip that has one (0 where every strip has data).
    lin : LinearAero
        The strips' linearisation, shape (N, P, ...).
    """
    from .analysis import linearise_model
    from .maps import NO_DATA_NONE, NO_DATA_OUTSIDE, NO_DATA_TABLE, screen_flow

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
        reason_strip = np.where(reason_strip == NO_DATA_TABLE, NO_DATA_NONE, reason_strip)
        safe = {k: np.where(reason_strip == NO_DATA_NONE, flow[k], v) for k, v in safe.items()}
    reason_strip = reason_strip.reshape(n, p)
    bad = reason_strip != NO_DATA_NONE
    first = np.argmax(bad, axis=1)
    reason = np.where(bad.any(axis=1), reason_strip[np.arange(n), first], NO_DATA_NONE)
    lin = linearise_model(model, safe, xs.ravel(), ys.ravel(), extrapolate=trial)
    idx = np.asarray(model.structure.index)
    q = 0.5 * model.density * model.chord

    def modal(mat):
        sub = mat[:, idx[:, None], idx[None, :]].reshape(n, p, idx.size, idx.size)
        return core_span.modal_matrix(sub, span.basis, span.weights)

    valid = lin.valid.reshape(n, p).all(axis=1) & (reason == NO_DATA_NONE)
    a_mod = modal(np.where(np.isfinite(lin.A), lin.A, 0.0))
    b_mod = modal(np.where(np.isfinite(lin.B), lin.B, 0.0))
    system = stability.SystemMatrices(
        mass=span.mass_matrix, damping0=span.damping_matrix, damping_per_speed=-q * b_mod,
        stiffness0=span.stiffness_matrix, stiffness_per_speed2=-q * a_mod)
    reason = np.where(valid | (reason != NO_DATA_NONE), reason, NO_DATA_OUTSIDE)
    return system, reason.astype(np.int8), lin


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


def evaluate_span_positions(model, x, y):
    """Critical speed, kind, frequency and unstable mode at spacer-end positions.

    Returns
    -------
    ChunkResult, mode, vector
        ``mode`` (int8, 1-based spanwise mode number, 0 where stable or no data) and the
        complex modal amplitudes of the growing mode at onset, (N, d N).
    """
    from .maps import NO_DATA_NONE, NO_DATA_OUTSIDE, ChunkResult

    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    system, reason, _ = span_system(model, x, y)
    ok = reason == NO_DATA_NONE
    n = x.size
    span = model.span
    decoupled = ok & uncoupled_modes(system, span.n_planes)
    vc = np.full(n, np.nan)
    kind = np.where(ok, stability.STABLE, stability.NO_DATA).astype(np.int8)
    freq = np.full(n, np.nan)
    mode = np.zeros(n, dtype=np.int8)
    vector = np.full((n, system.mass.shape[0]), np.nan, dtype=complex)
    rows = np.flatnonzero(ok & ~decoupled)
    if rows.size:       # coupled modes: the any-n eigenvalue scan
        onset = stability.scan_critical_speed(system.subset(rows), model.speed_max)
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
    reason = np.where((kind == stability.NO_DATA) & (reason == NO_DATA_NONE),
                      NO_DATA_OUTSIDE, reason).astype(np.int8)
    return ChunkResult(vc, kind.astype(np.int8), freq, reason), mode, vector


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
    for mat, shared in ((system.mass, True), (system.damping0, True),
                        (system.stiffness0, True), (system.damping_per_speed, False),
                        (system.stiffness_per_speed2, False)):
        a = np.abs(np.asarray(mat))
        if shared:
            if a[cross].max(initial=0.0) > UNCOUPLED_TOL * a.max():
                return np.zeros_like(out)
            continue
        scale = a.reshape(a.shape[0], -1).max(axis=1)
        out &= a[:, cross].max(axis=1, initial=0.0) <= UNCOUPLED_TOL * scale
    return out


# --- static equilibrium along the span: the mean drag blows the middle further -----------

def span_static_shape(model, x, y, speed, a0):
    """Vectorised Newton for K̃ a = ½ρb V0² ∫ Φᵀ C(x(z) + u(z)/D) dz.

    Returns the modal displacements a [m] (N, d N), a converged mask (converged with every
    strip in the data), and the system linearised about them.
    """
    problem = span_problem(model, np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    rows = np.arange(np.size(x))
    a, conv, reason = problem.solve(rows, np.asarray(speed, dtype=float), a0)
    return a, conv & (reason == 0), problem.system(rows, a)


def span_problem(model, x, y):
    """The :class:`~wakeflutter.maps.StaticProblem` of spans at spacer-end positions."""
    from .maps import NO_DATA_NO_EQUILIBRIUM, NO_DATA_NONE, StaticProblem, newton_solve

    span = model.span
    idx = np.asarray(model.structure.index)
    q = 0.5 * model.density * model.chord

    def scale(a):
        return np.maximum(model.wake_diameter, np.abs(a))

    def solve(rows, speeds, a0):
        kq = q * np.asarray(speeds, dtype=float) ** 2

        def evaluate(sub, a):
            system, reason, lin = span_system(model, x[rows[sub]], y[rows[sub]],
                                              displacement=a, trial=True)
            m, p = sub.size, span.z.size
            mean = lin.mean[:, idx].reshape(m, p, idx.size)
            force = core_span.modal_vector(np.where(np.isfinite(mean), mean, 0.0),
                                           span.basis, span.weights)
            resid = a @ span.stiffness_matrix.T - kq[sub, None] * force
            jac = span.stiffness_matrix[None] + kq[sub, None, None] \
                * system.stiffness_per_speed2 / q
            finite = (reason == NO_DATA_NONE) & np.isfinite(resid).all(axis=1) \
                & np.isfinite(jac).all(axis=(1, 2))
            return resid, jac, finite

        a, conv = newton_solve(evaluate, a0, scale)
        reason = np.full(rows.size, NO_DATA_NO_EQUILIBRIUM, dtype=np.int8)
        if conv.any():
            _, reason[conv], _ = span_system(model, x[rows[conv]], y[rows[conv]],
                                             displacement=a[conv])
        return a, conv, reason

    def system(rows, a):
        return span_system(model, x[rows], y[rows],
                           displacement=np.where(np.isfinite(a), a, 0.0))[0]

    def stable(rows, speeds, a):
        c, k = system(rows, a).at_speed(speeds)
        return ~stability.growth_is_positive(np.linalg.inv(span.mass_matrix), c, k)

    return StaticProblem(solve=solve, stable=stable, system=system, scale=scale)


def evaluate_span_static(model, x, y):
    """Critical speeds of spans linearised about their static shape at each speed.

    As :func:`wakeflutter.maps.evaluate_positions_static`, with the modal equilibrium
    continued and classified by :func:`wakeflutter.maps.static_continuation`. Returns the
    ChunkResult, the unstable mode, and the midspan position at onset (x, y) [D].
    """
    from .maps import ChunkResult, static_continuation

    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    base, _, _ = evaluate_span_positions(model, x, y)       # no-data reasons at rest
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
    res = ChunkResult(vc, kind, freq, reason)
    return res, mode, x_mid, y_mid


def midspan_position(model, x, y, modal_displacement):
    """Position [D] of the midspan section, deflected by modal amplitudes [m]."""
    span = model.span
    dx, dy = profile_offsets(model.case["span"].get("profile"), np.array([0.5]))
    basis = span.basis_at(0.5 * span.modes.length)
    disp = np.einsum("pik,nk->npi", basis, np.where(np.isfinite(modal_displacement),
                                                     modal_displacement, 0.0))
    u, v = _to_xy(span, disp)
    return (x + dx[0] + u[:, 0] / model.wake_diameter,
            y + dy[0] + v[:, 0] / model.wake_diameter)


def analyze_span_point(model, x: float, y: float):
    """:func:`wakeflutter.analysis.analyze_point` for a span (spacer-end position x, y [D]).

    Adds ``mode`` (the spanwise mode number that goes unstable) and ``span``: the natural
    frequencies, the energy share of every modal coordinate in the growing mode, and the
    deflected midspan position with static equilibrium.
    """
    from .analysis import PointResult
    from .maps import NO_DATA_MEANINGS

    xa, ya = np.atleast_1d(float(x)), np.atleast_1d(float(y))
    span = model.span
    static = model.case["map"]["static_equilibrium"]
    from .maps import label_kinds

    if static:
        res, mode, xm, ym = evaluate_span_static(model, xa, ya)
        vector = None
    else:
        res, mode, vector = evaluate_span_positions(model, xa, ya)
    res = label_kinds(model, res)
    kind = int(res.instability[0])
    vc = float(res.critical_speed[0])
    xs, ys = strip_positions(span, xa, ya)
    mid = np.argmin(np.abs(span.z - 0.5 * span.modes.length))
    flow = model.field.evaluate(xs[:, mid], ys[:, mid])
    out = PointResult(
        x=float(x), y=float(y), critical_speed=None,
        instability=stability.INSTABILITY_NAMES[kind], frequency=None,
        reduced_velocity=None, dofs=model.structure.dofs,
        flow={k: (float(v[0]) if np.isfinite(v[0]) else None) for k, v in flow.items()})
    info = {"natural_frequencies": [[float(f) for f in row] for row in
                                    span.natural_frequencies.reshape(span.n_planes, -1)],
            "planes": span.n_planes, "length": span.modes.length,
            "boundary": span.modes.boundary}
    if kind == stability.NO_DATA:
        out.reason = NO_DATA_MEANINGS.split()[int(res.no_data_reason[0])]
    elif kind in stability.UNSTABLE_KINDS:
        out.critical_speed = vc
        out.frequency = float(res.onset_frequency[0])
        out.reduced_velocity = vc / (model.structure.reference_frequency * model.chord)
        out.mode = int(mode[0])
        if static:
            out.deflected = (float(xm[0]), float(ym[0]))
        else:
            system, _, _ = span_system(model, xa, ya)
            one = system.select(0)
            out.eigenvalues = list(stability.eigenvalues(one, np.array([vc]))[0])
            vec = vector[0].reshape(span.n_planes, -1)
            share = np.abs(vec) ** 2 * span.modal_masses
            info["energy_share"] = [[float(v) for v in row] for row in share / share.sum()]
    else:
        system, _, _ = span_system(model, xa, ya)
        out.eigenvalues = list(stability.eigenvalues(system.select(0),
                                                     np.array([model.speed_max]))[0])
    out.span = info
    return out
