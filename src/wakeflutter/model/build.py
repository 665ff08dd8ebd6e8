"""From a validated :class:`~wakeflutter.case.Case` to the :class:`Model` the engine uses.

The field, section and structure named in the case are chosen here (analytic models by
registry name, files through :mod:`wakeflutter.io`); the engine then reads only the
model's typed attributes, never the case's tables.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

from ..case import Case, load_case, uses_section
from ..core.fields import (
    DiameterAveraged,
    Field,
    ForceCoefficientField,
    Translated,
    WakeLiftField,
    field_from_config,
    superpose_wakes,
)
from ..core.sections import SECTION_MODELS, Circular, Section
from ..core.structure import Structure, from_matrices, spring_supported
from ..errors import CaseError, FieldError, ParameterError
from ..io.coefficients import read_coefficients
from ..io.fields import HALF_VARIABLES, open_field, open_force_field
from .span import SpanModel, build_span, plane_modes_of


@dataclass(frozen=True)
class Windward:
    """``[windward]``: the moving wake-making conductor (docs/theory.md §18).

    Attributes
    ----------
    structure : Structure
        Its M, C, K in its two translations (x, y).
    convection : float
        c: the wake at the leeward position follows the windward displacement with the
        delay x / (c V0).
    coupling : tuple of float
        (kx, ky) [N m-2]: springs per length between the two conductors' translations.
    """

    structure: Structure
    convection: float
    coupling: tuple = (0.0, 0.0)


@dataclass(frozen=True)
class Model:
    """Everything the engine needs for one study, built from a case.

    Attributes
    ----------
    case : Case
        The case it was built from (for the products' provenance; the engine does not
        read it).
    field : Field
        The mean flow φ(x, y), coordinates in D.
    section : Section or None
        Coefficient curves of the leeward body; None on the force-field route without
        ``[windward]`` (the force data give the forces; a case there gives no section).
    structure : Structure
        M, C, K of the section (of a span: of its first mode per plane).
    wake_diameter : float
        D [m], the length unit of positions and field coordinates.
    conductor_diameter : float
        b [m], the leeward body's reference dimension.
    density : float
        ρ [kg m-3].
    speed_max : float
        Highest V0 [m s-1] searched.
    orientation : float
        θ0 [rad].
    rotation_radius : float
        R [m] of the rotation-rate term.
    route : {"velocity-field", "force-field"}
    forces : ForceCoefficientField or None
        The force-field route's coefficients.
    force_frame : {"free-stream", "local-flow"}
    span : SpanModel or None
        The modal model of ``[span]``.
    static_equilibrium : bool
        Linearise about the static equilibrium at each speed (Price).
    wake_bodies : tuple of (float, float)
        Positions [D] of the wake-making bodies.
    quasi_steady_min_reduced_velocity : float
        Onsets below this V/(f1 D) are flagged.
    near_wake_distance : float
        Positions closer than this [D] to a wake-making body are flagged.
    wake_lift : WakeLiftField or None
        ``[conductor] wake_lift = "blevins"``: the lift toward the wake centre added to
        the velocity-field route's forces (with ``"diameter-average"`` the ``field`` itself
        is the field averaged across the conductor's diameter).
    sub_average_fields : tuple of Field
        With ``[map] field_confidence``: the field of each independent sub-average of
        the field file's averaging window (its two halves), mapped like ``field``.
    sub_average_wake_lifts : tuple of (WakeLiftField or None)
        The ``wake_lift`` of each sub-average (its own lift with ``"blevins"``).
    confidence_threshold : float
        Relative change [1] of the critical speed between sub-averages that flags a
        position.
    time_lag : float
        μ of ``[aerodynamics] time_lag``: the displacement-dependent forces act with the
        delay μ b / |W0| (0: the quasi-static model).
    windward : Windward or None
        ``[windward]``: the wake-making conductor moves too (None: the fixed wake).
    """

    case: Case
    field: Field
    section: Section | None
    structure: Structure
    wake_diameter: float
    conductor_diameter: float
    density: float
    speed_max: float
    orientation: float
    rotation_radius: float
    route: str = "velocity-field"
    forces: object = None
    force_frame: str = "free-stream"
    span: SpanModel | None = None
    static_equilibrium: bool = False
    wake_bodies: tuple = ()
    quasi_steady_min_reduced_velocity: float = 20.0
    near_wake_distance: float = 3.0
    wake_lift: WakeLiftField | None = None
    sub_average_fields: tuple = ()
    sub_average_wake_lifts: tuple = ()
    confidence_threshold: float = 0.05
    time_lag: float = 0.0
    windward: Windward | None = None

    @property
    def omega_ref(self) -> float:
        return 2 * math.pi * self.structure.reference_frequency


@contextlib.contextmanager
def _named(case: Case, table: str):
    """A core :class:`ParameterError` as a :class:`CaseError` naming the case and table."""
    try:
        yield
    except ParameterError as exc:
        raise CaseError(f"{case.source}: [{table}] {exc}") from None


def build_structure(case: Case) -> Structure:
    """The structure of ``[conductor]``.

    With ``[span]``, the section equivalent of the span's first mode: the first
    frequency of each plane, which also set the reference frequency.
    """
    with _named(case, "conductor"):
        return _structure(case)


def _structure(case: Case) -> Structure:
    c = case.conductor
    axis_angle = case.option("conductor", "axis_angle")   # dropped where it has no effect
    if case["span"]:
        planes = plane_modes_of(case)
        firsts = [float(m.frequencies[0]) for m in planes]
        per_mode = getattr(planes[0], "damping_ratios", None)
        # the first mode's own damping where the modes carry theirs (mode_damping_ratios)
        zeta = c["damping_ratios"] if per_mode is None else [float(per_mode[0])] * 2
        return spring_supported(mass=c["mass"], frequencies=firsts * (2 // len(firsts)),
                                damping_ratios=zeta, axis_angle=axis_angle,
                                dofs=c["degrees_of_freedom"])
    if "mass_matrix" in c:
        return from_matrices(c["mass_matrix"], c["damping_matrix"], c["stiffness_matrix"],
                             dofs=c["degrees_of_freedom"],
                             reference_frequency=c.get("frequencies", [None])[0])
    return spring_supported(
        mass=c["mass"], frequencies=c["frequencies"],
        damping_ratios=c.get("damping_ratios", ()),      # none without a translation
        axis_angle=axis_angle, dofs=c["degrees_of_freedom"],
        inertia=c.get("inertia"), torsion_frequency=c.get("torsion_frequency"),
        torsion_damping_ratio=case.option("conductor", "torsion_damping_ratio"),
    )


def build_section(case: Case) -> Section:
    """The section of ``[conductor]``: a coefficient table, the square prism, or circular."""
    c = case.conductor
    if "coefficients" in c:
        return read_coefficients(case.resolve(c["coefficients"]),
                                 frame=c.get("coefficient_frame"),
                                 extrapolate=case.option("conductor", "extrapolate"))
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
        parts = [Translated(_one_field(case, e), *e["offset"]) for e in f["wakes"]]
        given = [e["diameter"] for e in f["wakes"] if "diameter" in e]
        return superpose_wakes(*parts), float(given[0] if given else conductor_d)
    return _one_field(case, f), float(f.get("diameter", conductor_d)) if "file" in f \
        else conductor_d


def _one_field(case: Case, f: dict) -> Field:
    """One analytic or file field of a ``[field]`` table or ``[[field.wakes]]`` entry."""
    if "model" in f:
        with _named(case, "field"):
            return field_from_config(f)
    options = {k: v for k, v in f.items() if k not in ("file", "offset")}
    return open_field(case.resolve(f["file"]), **options)


def build_sub_average_fields(case: Case) -> tuple[Field, Field]:
    """The ``[field]`` built from each half-window mean of its field file(s).

    The same reader options (origin, diameter, smoothing, ...) and, for ``[[field.wakes]]``,
    the same offsets and superposition as :func:`build_field`, with the file's velocities
    replaced by ``phi_x_half{k}``, ``phi_y_half{k}`` (written by ``field import SEQ
    --time-mean``); analytic wakes of a superposition are the same in both.
    """
    f = case["field"]
    entries = f["wakes"] if "wakes" in f else [f]
    if not any("file" in e for e in entries):
        raise CaseError(f"{case.source}: [map] field_confidence = true needs a [field] file "
                        "with the two half-window mean fields (written by 'wakeflutter field "
                        "import SEQ --time-mean'); an analytic field has no averaging noise")
    halves = []
    for k in (1, 2):
        parts = [_half_field(case, e, k) if "file" in e else _one_field(case, e)
                 for e in entries]
        if "wakes" in f:
            parts = [Translated(p, *e["offset"]) for p, e in zip(parts, entries, strict=True)]
            halves.append(superpose_wakes(*parts))
        else:
            halves.append(parts[0])
    return tuple(halves)


def _half_field(case: Case, f: dict, k: int) -> Field:
    path = case.resolve(f["file"])
    u, v = HALF_VARIABLES[2 * (k - 1)], HALF_VARIABLES[2 * (k - 1) + 1]
    options = {key: val for key, val in f.items()
               if key not in ("file", "offset", "u_variable", "v_variable", "time_mean",
                              "check")}
    try:
        return open_field(path, **options, u_variable=u, v_variable=v, check=False)
    except FieldError as exc:
        raise CaseError(f"{case.source}: [map] field_confidence = true needs the half-window "
                        f"mean fields {', '.join(HALF_VARIABLES)} in the [field] file, as "
                        f"'wakeflutter field import SEQ --time-mean' writes them ({exc})") \
            from None


def wake_bodies(case: Case) -> list[tuple[float, float]]:
    """Positions [D] of the wake-making bodies of a case's field (for the near-wake flag).

    A Gaussian wake or a field file has its body at the origin; each ``[[field.wakes]]``
    entry of those kinds at its offset; uniform, shear and sink flows have none.
    """
    f = case["field"]
    entries = f["wakes"] if "wakes" in f else [{**f, "offset": [0.0, 0.0]}]
    return [tuple(e["offset"]) for e in entries
            if "file" in e or e.get("model") == "gaussian-wake"]


def build_forces(case: Case, wake_diameter: float | None = None):
    """The force-coefficient field of the force-field route (``[map] force_field``): in D,
    or in m, mm, cm divided by the file's own ``diameter`` attribute (netCDF), else by
    the study's D, ``wake_diameter`` [m] (default that of :func:`build_field`: ``[field]
    diameter``, else the conductor's); a ``[field] diameter`` overrides the attribute, as
    on the velocity-field route."""
    f = case["field"]
    given = "diameter" in f or any("diameter" in e for e in f.get("wakes", []))
    path = case.resolve(case["map"]["force_field"])
    if wake_diameter is None:
        wake_diameter = build_field(case)[1]
    return ForceCoefficientField(open_force_field(path, wake_diameter, prefer_file=not given))


def build_model(case) -> Model:
    """Build the :class:`Model` of a case (path, mapping or :class:`Case`)."""
    case = load_case(case)
    fld, wake_d = build_field(case)
    c = case.conductor
    route = case["map"]["route"]
    forces = build_forces(case, wake_d) if route == "force-field" else None
    structure = build_structure(case)
    if route == "force-field" and "t" in structure.dofs:
        raise CaseError(f"{case.source}: the force-field route gives no moment; use "
                        "degrees_of_freedom without torsion, or route = \"velocity-field\"")
    m = case["map"]
    time_lag = float(case["aerodynamics"]["time_lag"])
    if time_lag > 0 and (case["span"] or m["static_equilibrium"]):
        raise CaseError(f"{case.source}: [aerodynamics] time_lag = {time_lag:g} is "
                        "implemented for sections linearised at rest; expected no [span] "
                        "table and [map] static_equilibrium = false, or time_lag = 0")
    windward = build_windward(case)
    fld, wake_lift = body_size_correction(case, fld, wake_d)
    # each sub-average is corrected for the body's size as the full mean is
    subs = tuple(body_size_correction(case, f, wake_d) for f in (
        build_sub_average_fields(case) if m["field_confidence"] else ()))
    return Model(
        case=case, field=fld, structure=structure,
        section=build_section(case) if uses_section(case.data) else None,
        wake_diameter=wake_d, conductor_diameter=c["diameter"], density=case.density,
        speed_max=case.speed_max, orientation=math.radians(case.option("conductor", "orientation")),
        rotation_radius=case.option("conductor", "rotation_radius"), route=route, forces=forces,
        force_frame=case.option("map", "force_frame"),
        span=build_span(case) if case["span"] else None,
        static_equilibrium=bool(m["static_equilibrium"]),
        wake_bodies=tuple(wake_bodies(case)),
        quasi_steady_min_reduced_velocity=float(m["quasi_steady_min_reduced_velocity"]),
        near_wake_distance=float(m["near_wake_distance"]), wake_lift=wake_lift,
        sub_average_fields=tuple(f for f, _ in subs),
        sub_average_wake_lifts=tuple(w for _, w in subs),
        confidence_threshold=float(case.option("map", "confidence_threshold")),
        time_lag=time_lag, windward=windward,
    )


def build_windward(case: Case) -> Windward | None:
    """``[windward]`` (None without the table): defaults those of ``[conductor]``, a twin.

    Refused (one line naming the key) where the moving wake is not implemented: with
    ``[span]``, ``[map] static_equilibrium = true``, ``[[field.wakes]]`` (which wake would
    move?), or a leeward structure without both translations.
    """
    w = case["windward"]
    if not w:
        return None
    c = case.conductor
    refuse = [("[span]", bool(case["span"])),
              ("[map] static_equilibrium = true", bool(case["map"]["static_equilibrium"])),
              ("[[field.wakes]]", "wakes" in case["field"]),
              (f"[conductor] degrees_of_freedom = '{c['degrees_of_freedom']}'",
               not {"x", "y"} <= set(c["degrees_of_freedom"]))]
    for what, bad in refuse:
        if bad:
            raise CaseError(f"{case.source}: [windward] is not implemented with {what}; "
                            "expected a section with both translations at rest in one wake, "
                            "or no [windward] table")
    values = {}
    for key in ("mass", "frequencies", "damping_ratios", "axis_angle"):
        if key in w:
            values[key] = w[key]
        elif key in c:
            values[key] = c[key]
        else:
            raise CaseError(f"{case.source}: [windward] missing key '{key}' (the default is "
                            f"the conductor's, which has none: [conductor] {key})")
    z = list(values["damping_ratios"])
    with _named(case, "windward"):
        f = list(values["frequencies"])
        structure = spring_supported(mass=values["mass"], frequencies=f * (2 // len(f)),
                                     damping_ratios=z * (2 // len(z)),
                                     axis_angle=values["axis_angle"], dofs="xy")
    return Windward(structure, float(w["wake_convection"]),
                    tuple(float(k) for k in w["coupling_stiffness"]))


def body_size_correction(case: Case, fld: Field, wake_d: float):
    """``[conductor] wake_lift``: the field the conductor feels and the added wake lift.

    ``"diameter-average"``: the field averaged across the conductor's diameter b (half
    width b / 2D); ``"blevins"``: the point field and a :class:`WakeLiftField`.
    """
    c = case.conductor
    model = c["wake_lift"]
    half = 0.5 * c["diameter"] / wake_d
    with _named(case, "conductor"):
        if model == "diameter-average":
            return DiameterAveraged(fld, half, int(c["wake_lift_points"])), None
        if model == "blevins":
            return fld, WakeLiftField(fld, float(c["wake_lift_coefficient"]), half)
    return fld, None
