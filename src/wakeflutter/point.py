"""One rest position: critical speed, kind, eigenvalues and mode shape; the root locus.

Built on the engine's own evaluation (:func:`wakeflutter.engine.evaluate`), so that
``point`` and ``map`` agree at every position.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import xarray as xr

from ._version import __version__
from .core import delay, stability
from .core.stability import SystemMatrices
from .engine import (
    WINDWARD_DOFS,
    NoData,
    QuasiSteady,
    evaluate,
    linear_system,
    no_data_name,
    position_system,
    quasi_steady_flags,
    windward_position,
)
from .engine.section import section_lag, section_problem, section_system
from .engine.span import span_system, strip_positions
from .errors import UsageError
from .model import Model, build_model


@dataclass
class PointResult:
    """Stability of one rest position."""

    x: float
    y: float
    critical_speed: float | None
    instability: str
    frequency: float | None
    reduced_velocity: float | None
    eigenvalues: list = field(default_factory=list)
    mode_shape: dict = field(default_factory=dict)
    flow: dict = field(default_factory=dict)
    mean_load: list = field(default_factory=list)
    dofs: str = "xy"
    reason: str | None = None
    deflected: tuple | None = None
    deflected_twist: float | None = None
    quasi_steady: dict | None = None
    mode: int | None = None
    span: dict | None = None

    def to_dict(self) -> dict:
        """JSON-ready mapping (the ``point --json`` output)."""
        return {
            "x": self.x, "y": self.y,
            "critical_speed": self.critical_speed,
            "instability": self.instability,
            "frequency": self.frequency,
            "reduced_velocity": self.reduced_velocity,
            "dofs": self.dofs,
            "eigenvalues": [[z.real, z.imag] for z in self.eigenvalues],
            "mode_shape": {k: {"amplitude": a, "phase_deg": p}
                           for k, (a, p) in self.mode_shape.items()},
            "flow": self.flow,
            "mean_load_coefficients": self.mean_load,
            "no_data_reason": self.reason,
            "deflected_position": list(self.deflected) if self.deflected else None,
            **({"deflected_twist": self.deflected_twist}
               if self.deflected_twist is not None else {}),
            "mode": self.mode,
            **({"span": self.span} if self.span is not None else {}),
            "quasi_steady": self.quasi_steady,
            "version": __version__,
        }


def analyze_point(case, x: float, y: float) -> PointResult:
    """Critical speed, kind, frequency and mode shape at one rest position.

    Parameters
    ----------
    case : path, mapping or Case
    x, y : float
        Rest position of the conductor [D].

    Returns
    -------
    PointResult
        ``critical_speed`` [m s-1] is None when stable up to ``speed_max``; ``frequency``
        [Hz] is 0 for divergence; ``reduced_velocity`` = critical_speed / (f1 D).
    """
    model = build_model(case)
    if model.span is not None:
        return _with_quasi_steady(model, analyze_span_point(model, x, y))
    xa, ya = np.atleast_1d(float(x)), np.atleast_1d(float(y))
    # the map's own computation, so that `point` and `map` agree at every position
    deflected, twist = None, 0.0
    chunk = evaluate(model, xa, ya)
    if model.static_equilibrium and np.isfinite(chunk.deflected_x[0]):
        deflected = (float(chunk.deflected_x[0]), float(chunk.deflected_y[0]))
        twist = float(chunk.deflected_twist[0])
    # eigenvalues and mode shape about the position the onset is linearised at
    xl, yl = (np.array([deflected[0]]), np.array([deflected[1]])) if deflected else (xa, ya)
    lag = None
    if chunk.instability[0] != stability.NO_DATA and model.windward is not None:
        system, delays, flow, lin, _ = windward_position(model, xl, yl)
        lag = delays.select(0)
    elif chunk.instability[0] != stability.NO_DATA:
        system, _, lin, flow = section_system(model, xl, yl, twist)
        if model.time_lag > 0:
            lag = float(section_lag(model, flow)[0])
    else:
        flow, lin, system = model.field.evaluate(xa, ya), None, None
    kind = int(chunk.instability[0])
    vc = float(chunk.critical_speed[0])
    freq = float(chunk.onset_frequency[0])
    result = PointResult(
        x=float(x), y=float(y), critical_speed=None, instability=stability.INSTABILITY_NAMES[kind],
        frequency=None, reduced_velocity=None, dofs=model.structure.dofs,
        flow={k: float(np.asarray(v).ravel()[0]) for k, v in flow.items()},
        mean_load=[float(v) for v in lin.mean[0]] if lin is not None else [],
    )
    result.deflected = deflected
    if deflected is not None and "t" in model.structure.dofs:
        result.deflected_twist = twist
    if kind == stability.NO_DATA:
        result.reason = no_data_name(chunk.no_data_reason[0])
        result.flow = {k: (v if np.isfinite(v) else None) for k, v in result.flow.items()}
    if kind in stability.UNSTABLE_KINDS:
        result.critical_speed = vc
        result.frequency = freq
        result.reduced_velocity = vc / (model.structure.reference_frequency
                                        * model.conductor_diameter)
        one = system.select(0)
        if lag is not None:
            names = model.structure.dofs if model.windward is None else \
                [*model.structure.dofs, *WINDWARD_DOFS]
            result.eigenvalues = list(delay.principal_roots(one, lag, [vc])[0])
            result.mode_shape = delay.mode_shape(one, lag, vc, freq, names)
        else:
            result.eigenvalues = list(stability.eigenvalues(one, np.array([vc]))[0])
            result.mode_shape = stability.mode_shape(one, vc, freq, model.structure.dofs)
        result.mode = 1   # a section moves as one: the single spanwise mode
    elif kind == stability.STABLE:
        one = system.select(0)
        if lag is not None:
            result.eigenvalues = list(delay.principal_roots(one, lag, [model.speed_max])[0])
        else:
            result.eigenvalues = list(stability.eigenvalues(one, np.array([model.speed_max]))[0])
    return _with_quasi_steady(model, result)


def analyze_span_point(model: Model, x: float, y: float) -> PointResult:
    """:func:`analyze_point` for a span (spacer-end position x, y [D]).

    Adds ``mode`` (the spanwise mode number that goes unstable) and ``span``: the natural
    frequencies, the energy share of every modal coordinate in the growing mode, and the
    deflected midspan position with static equilibrium.
    """
    xa, ya = np.atleast_1d(float(x)), np.atleast_1d(float(y))
    span = model.span
    static = model.static_equilibrium
    res = evaluate(model, xa, ya)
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
    rows = (span.natural_frequencies.reshape(span.n_planes, -1) if span.axis_twist is None
            else span.structural_frequencies[None, :])
    info = {"natural_frequencies": [[float(f) for f in row] for row in rows],
            "planes": span.n_planes, "length": span.modes.length,
            "boundary": span.modes.boundary}
    if kind == stability.NO_DATA:
        out.reason = no_data_name(res.no_data_reason[0])
    elif kind in stability.UNSTABLE_KINDS:
        out.critical_speed = vc
        out.frequency = float(res.onset_frequency[0])
        out.reduced_velocity = vc / (model.structure.reference_frequency
                                     * model.conductor_diameter)
        out.mode = int(res.mode[0])
        if static:
            out.deflected = (float(res.deflected_x[0]), float(res.deflected_y[0]))
        else:
            one = span_system(model, xa, ya).system.select(0)
            out.eigenvalues = list(stability.eigenvalues(one, np.array([vc]))[0])
            vec = res.vector[0].reshape(span.n_planes, -1)
            share = np.abs(vec) ** 2 * span.modal_masses
            info["energy_share"] = [[float(v) for v in row] for row in share / share.sum()]
    else:
        system = span_system(model, xa, ya).system
        out.eigenvalues = list(stability.eigenvalues(system.select(0),
                                                     np.array([model.speed_max]))[0])
    out.span = info
    return out


def _static_locus(model: Model, x: float, y: float, speeds: np.ndarray) -> np.ndarray:
    """Eigenvalues about the static equilibrium at each speed, continued along ``speeds``
    (sorted); NaN from the first speed without an equilibrium in the data on (past a
    fold the branch has ended: the locus stops there)."""
    if model.span is not None:
        raise UsageError("a root locus about the static shape of a span is not available; "
                         "set [map] static_equilibrium = false for the rest-profile locus")
    order = np.argsort(speeds)
    n = model.structure.n
    out = np.full((speeds.size, 2 * n), np.nan, dtype=complex)
    problem = section_problem(model, np.array([x]), np.array([y]))
    rows, q = np.array([0]), np.zeros((1, n))
    for i in order:      # one continuation along the speeds: sequential by nature
        v = np.array([speeds[i]])
        q_new, conv, reason = problem.solve(rows, v, q)
        if not (conv[0] and reason[0] == NoData.NONE):
            break
        q = q_new
        c, k = problem.system(rows, q).at_speed(v)
        one = SystemMatrices(model.structure.mass_matrix, c[0], np.zeros_like(c[0]), k[0],
                             np.zeros_like(k[0]))
        out[i] = stability.eigenvalues(one, np.array([0.0]))[0]
    return out


def _with_quasi_steady(model: Model, result: PointResult) -> PointResult:
    """Attach the quasi-steady range check (``point --json`` key ``quasi_steady``)."""
    rv = np.nan if result.reduced_velocity is None else result.reduced_velocity
    flags = int(quasi_steady_flags(model, result.x, result.y, rv))
    reasons = []
    if flags & QuasiSteady.LOW_REDUCED_VELOCITY:
        reasons.append("reduced velocity below the quasi-steady minimum "
                       f"{model.quasi_steady_min_reduced_velocity:g}")
    if flags & QuasiSteady.NEAR_WAKE:
        reasons.append("closer than "
                       f"{model.near_wake_distance:g} D to a wake-making body")
    result.quasi_steady = {"valid": flags == 0, "flags": flags, "reasons": reasons}
    return result


def root_locus(case, x: float, y: float, speeds=None, num: int = 401) -> xr.Dataset:
    """Eigenvalues of the linearised system against V0 at one position (a span: of its
    modal system, the position being the spacer-end position).

    Parameters
    ----------
    case : path, mapping or Case
    x, y : float
        Rest position [D].
    speeds : array_like, optional
        V0 values [m s-1]; default ``num`` values from 0 to speed_max.

    Returns
    -------
    xarray.Dataset
        ``growth_rate`` [s-1] (real part), ``frequency`` [Hz] (imaginary part / 2π) and
        ``damping_ratio`` [-] on dims (speed, eigenvalue).
    """
    model = build_model(case)
    if speeds is None:
        speeds = np.linspace(0.0, model.speed_max, num)
    speeds = np.asarray(speeds, dtype=float)
    if model.static_equilibrium:
        lam = _static_locus(model, float(x), float(y), speeds)
        keep = np.isfinite(lam).all(axis=1)      # the locus ends where the branch does
        speeds, lam = speeds[keep], lam[keep]
    elif model.windward is not None:
        system, delays, *_ = windward_position(model, float(x), float(y))
        lam = delay.principal_roots(system.select(0), delays.select(0), speeds)
    elif model.time_lag > 0:
        # the roots continuing the quasi-static ones (the delay's others lie far left)
        lin = linear_system(model, float(x), float(y))
        lam = delay.principal_roots(lin.system.select(0),
                                    float(section_lag(model, lin.flow)[0]), speeds)
    else:
        system = position_system(model, float(x), float(y))
        lam = stability.eigenvalues(system.select(0), speeds)
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta = -lam.real / np.abs(lam)
    ds = xr.Dataset(
        {
            "growth_rate": (("speed", "eigenvalue"), lam.real,
                            {"units": "s-1", "long_name": "real part of the eigenvalue"}),
            "frequency": (("speed", "eigenvalue"), lam.imag / (2 * np.pi),
                          {"units": "Hz", "long_name": "imaginary part of the eigenvalue / 2 pi"}),
            "damping_ratio": (("speed", "eigenvalue"), zeta,
                              {"units": "1", "long_name": "modal damping ratio"}),
        },
        coords={"speed": ("speed", speeds, {"units": "m s-1", "long_name": "free-stream speed"}),
                "eigenvalue": np.arange(lam.shape[-1])},
        attrs={"x": float(x), "y": float(y), "title": model.case["title"],
               "source": f"wakeflutter {__version__}"},
    )
    return ds
