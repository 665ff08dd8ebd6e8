"""From a case to results: model building, one-position analysis and root loci.

This is the edge between the validated case and the array core: it chooses the field,
section and structure named in the case (by registry), linearises, and packages the
answers (dicts for one point, xarray for sweeps over speed).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace

import numpy as np
import xarray as xr

from ._version import __version__
from .case import Case, load_case
from .core import aero, stability
from .core.fields import Field, field_from_config
from .core.sections import SECTION_MODELS, Circular, Section
from .core.structure import Structure, from_matrices, spring_supported


@dataclass(frozen=True)
class Model:
    """Everything the core needs for one study, built from a case."""

    case: Case
    field: Field
    section: Section
    structure: Structure
    wake_diameter: float
    chord: float
    density: float
    speed_max: float
    orientation: float
    rotation_radius: float
    route: str = "velocity-field"
    forces: object = None
    force_frame: str = "free-stream"
    span: object = None

    @property
    def omega_ref(self) -> float:
        return 2 * math.pi * self.structure.reference_frequency


def build_structure(case: Case) -> Structure:
    """The structure of ``[conductor]``.

    With ``[span]``, the section equivalent of the span's first mode: the first
    frequency of each plane, which also set the reference frequency.
    """
    c = case.conductor
    if case["span"]:
        from .spans import plane_modes_of

        firsts = [float(m.frequencies[0]) for m in plane_modes_of(case)]
        return spring_supported(mass=c["mass"], frequencies=firsts * (2 // len(firsts)),
                                damping_ratios=c["damping_ratios"],
                                axis_angle=c["axis_angle"], dofs=c["degrees_of_freedom"])
    if "mass_matrix" in c:
        return from_matrices(c["mass_matrix"], c["damping_matrix"], c["stiffness_matrix"],
                             dofs=c["degrees_of_freedom"],
                             reference_frequency=c.get("frequencies", [None])[0])
    return spring_supported(
        mass=c["mass"], frequencies=c["frequencies"], damping_ratios=c["damping_ratios"],
        axis_angle=c["axis_angle"], dofs=c["degrees_of_freedom"],
        inertia=c.get("inertia"), torsion_frequency=c.get("torsion_frequency"),
        torsion_damping_ratio=c["torsion_damping_ratio"],
    )


def build_section(case: Case) -> Section:
    """The section of ``[conductor]``: a coefficient table, the square prism, or circular."""
    c = case.conductor
    if "coefficients" in c:
        from .io.coefficients import read_coefficients

        return read_coefficients(case.resolve(c["coefficients"]),
                                 frame=c.get("coefficient_frame"),
                                 extrapolate=c["extrapolate"])
    if c["section"] == "circular":
        return Circular(c["drag_coefficient"])
    cls = SECTION_MODELS[c["section"]]
    return cls(drag_coefficient=c["drag_coefficient"]) if "drag_coefficient" in c else cls()


def build_field(case: Case) -> tuple[Field, float]:
    """The ``[field]`` and the diameter D [m] of the wake-making body in this study.

    Field coordinates are in D. For analytic fields D is the conductor's diameter; for a
    field file it is ``[field] diameter`` if given (which also normalises a dimensional
    source), else the conductor's own diameter — a twin bundle, where the windward body
    is the same conductor. The file's own ``diameter`` attribute records the body it was
    measured or computed for (say a 1 m CFD cylinder) and is not the application's D.
    """
    f = case["field"]
    conductor_d = case.conductor["diameter"]
    if "wakes" in f:
        from .core.fields import Translated, superpose_wakes

        parts = [Translated(_one_field(case, e), *e["offset"]) for e in f["wakes"]]
        given = [e["diameter"] for e in f["wakes"] if "diameter" in e]
        return superpose_wakes(*parts), float(given[0] if given else conductor_d)
    return _one_field(case, f), float(f.get("diameter", conductor_d)) if "file" in f \
        else conductor_d


def _one_field(case: Case, f: dict) -> Field:
    """One analytic or file field of a ``[field]`` table or ``[[field.wakes]]`` entry."""
    if "model" in f:
        return field_from_config(f)
    from .io.fields import open_field

    options = {k: v for k, v in f.items() if k not in ("file", "offset")}
    return open_field(case.resolve(f["file"]), **options)


def wake_bodies(case: Case) -> list[tuple[float, float]]:
    """Positions [D] of the wake-making bodies of a case's field (for the near-wake flag).

    A Gaussian wake or a field file has its body at the origin; each ``[[field.wakes]]``
    entry of those kinds at its offset; uniform, shear and sink flows have none.
    """
    f = case["field"]
    entries = f["wakes"] if "wakes" in f else [{**f, "offset": [0.0, 0.0]}]
    return [tuple(e["offset"]) for e in entries
            if "file" in e or e.get("model") == "gaussian-wake"]


def build_forces(case: Case):
    """The force-coefficient field of the force-field route (``[map] force_field``)."""
    from .core.fields import ForceCoefficientField
    from .io.fields import open_field

    path = case.resolve(case["map"]["force_field"])
    interp = open_field(path, u_variable="drag_coefficient", v_variable="lift_coefficient",
                        length_unit="D", reference_speed=1.0, check=False)
    return ForceCoefficientField(interp)


def build_model(case) -> Model:
    """Build the :class:`Model` of a case (path, mapping or :class:`Case`)."""
    case = load_case(case)
    fld, wake_d = build_field(case)
    c = case.conductor
    route = case["map"]["route"]
    forces = build_forces(case) if route == "force-field" else None
    structure = build_structure(case)
    if route == "force-field" and "t" in structure.dofs:
        from .errors import CaseError

        raise CaseError(f"{case.source}: the force-field route gives no moment; use "
                        "degrees_of_freedom without torsion, or route = \"velocity-field\"")
    model = Model(
        case=case, field=fld, section=build_section(case), structure=structure,
        wake_diameter=wake_d, chord=c["diameter"], density=case.density,
        speed_max=case.speed_max, orientation=math.radians(c["orientation"]),
        rotation_radius=c["rotation_radius"], route=route, forces=forces,
        force_frame=case["map"]["force_frame"],
    )
    if case["span"]:
        from .spans import build_span

        model = replace(model, span=build_span(case))
    return model


def linearise_model(model: Model, flow, x, y, twist=0.0, extrapolate: bool = False):
    """The linearised aerodynamics of the model's route at positions (x, y) [D].

    ``twist`` [rad] (scalar or per position) is a static rotation added to the section's
    orientation θ0: the linearisation about a twisted equilibrium. ``extrapolate`` lets a
    coefficient table be evaluated beyond its range (Newton trial iterates only).
    """
    if model.route == "force-field":
        return aero.linearise_force_field(flow, model.forces.evaluate(x, y),
                                          wake_diameter=model.wake_diameter,
                                          frame=model.force_frame)
    section = extrapolating(model.section) if extrapolate else model.section
    return aero.linearise(flow, section, chord=model.chord,
                          wake_diameter=model.wake_diameter,
                          orientation=model.orientation + np.asarray(twist, dtype=float),
                          rotation_radius=model.rotation_radius)


@functools.lru_cache(maxsize=16)
def extrapolating(section: Section) -> Section:
    """The section with its table extrapolated beyond its range (itself if not a table)."""
    from .core.sections import Tabulated

    if isinstance(section, Tabulated) and not section.periodic and not section.extrapolate:
        return replace(section, extrapolate=True)
    return section


def linear_system(model: Model, x, y, twist=0.0):
    """Linearised aerodynamics and assembled matrices at positions ``(x, y)`` [D] (with a
    static ``twist`` [rad] added to the orientation)."""
    flow = model.field.evaluate(x, y)
    lin = linearise_model(model, flow, x, y, twist=twist)
    system = stability.assemble(model.structure, lin, model.density, model.chord)
    return flow, lin, system


def position_system(model: Model, x, y) -> stability.SystemMatrices:
    """The linearised system at rest positions (x, y) [D]: the section's, or for a span
    its modal system (x, y the spacer-end position)."""
    x, y = np.atleast_1d(np.asarray(x, dtype=float)), np.atleast_1d(np.asarray(y, dtype=float))
    if model.span is not None:
        from .spans import span_system

        return span_system(model, x, y)[0]
    return linear_system(model, x, y)[2]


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
    from .maps import (
        NO_DATA_MEANINGS,
        evaluate_positions,
        evaluate_positions_static,
        label_kinds,
    )

    model = build_model(case)
    if model.span is not None:
        from .spans import analyze_span_point

        return _with_quasi_steady(model, analyze_span_point(model, x, y))
    xa, ya = np.atleast_1d(float(x)), np.atleast_1d(float(y))
    # the map's own computation, so that `point` and `map` agree at every position
    deflected, twist = None, 0.0
    if model.case["map"]["static_equilibrium"]:
        chunk, xd, yd, td = evaluate_positions_static(model, xa, ya)
        if np.isfinite(xd[0]):
            deflected = (float(xd[0]), float(yd[0]))
            twist = float(td[0])
    else:
        chunk = evaluate_positions(model, xa, ya)
    chunk = label_kinds(model, chunk)
    # eigenvalues and mode shape about the position the onset is linearised at
    xl, yl = (np.array([deflected[0]]), np.array([deflected[1]])) if deflected else (xa, ya)
    flow, lin, system = linear_system(model, xl, yl, twist) if chunk.instability[0] != \
        stability.NO_DATA else (model.field.evaluate(xa, ya), None, None)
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
        result.reason = NO_DATA_MEANINGS.split()[int(chunk.no_data_reason[0])]
        result.flow = {k: (v if np.isfinite(v) else None) for k, v in result.flow.items()}
    if kind in stability.UNSTABLE_KINDS:
        result.critical_speed = vc
        result.frequency = freq
        result.reduced_velocity = vc / (model.structure.reference_frequency * model.chord)
        one = system.select(0)
        result.eigenvalues = list(stability.eigenvalues(one, np.array([vc]))[0])
        result.mode_shape = stability.mode_shape(one, vc, freq, model.structure.dofs)
        result.mode = 1   # a section moves as one: the single spanwise mode
    elif kind == stability.STABLE:
        one = system.select(0)
        result.eigenvalues = list(stability.eigenvalues(one, np.array([model.speed_max]))[0])
    return _with_quasi_steady(model, result)


def _static_locus(model: Model, x: float, y: float, speeds: np.ndarray) -> np.ndarray:
    """Eigenvalues about the static equilibrium at each speed, continued along ``speeds``
    (sorted); NaN from the first speed without an equilibrium in the data on (past a
    fold the branch has ended: the locus stops there)."""
    from .core.stability import SystemMatrices
    from .errors import UsageError
    from .maps import NO_DATA_NONE, section_problem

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
        if not (conv[0] and reason[0] == NO_DATA_NONE):
            break
        q = q_new
        c, k = problem.system(rows, q).at_speed(v)
        one = SystemMatrices(model.structure.mass_matrix, c[0], np.zeros_like(c[0]), k[0],
                             np.zeros_like(k[0]))
        out[i] = stability.eigenvalues(one, np.array([0.0]))[0]
    return out


def _with_quasi_steady(model: Model, result: PointResult) -> PointResult:
    """Attach the quasi-steady range check (``point --json`` key ``quasi_steady``)."""
    from .maps import QS_LOW_REDUCED_VELOCITY, QS_NEAR_WAKE, quasi_steady_flags

    rv = np.nan if result.reduced_velocity is None else result.reduced_velocity
    flags = int(quasi_steady_flags(model.case, result.x, result.y, rv))
    reasons = []
    if flags & QS_LOW_REDUCED_VELOCITY:
        reasons.append("reduced velocity below the quasi-steady minimum "
                       f"{model.case['map']['quasi_steady_min_reduced_velocity']:g}")
    if flags & QS_NEAR_WAKE:
        reasons.append("closer than "
                       f"{model.case['map']['near_wake_distance']:g} D to a wake-making body")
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
    if model.case["map"]["static_equilibrium"]:
        lam = _static_locus(model, float(x), float(y), speeds)
        keep = np.isfinite(lam).all(axis=1)      # the locus ends where the branch does
        speeds, lam = speeds[keep], lam[keep]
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
