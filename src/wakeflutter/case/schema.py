"""The case-file schema: every table and key, its check and default (stated here once).
:func:`wakeflutter.case.validate` applies it, then the rules between keys
(:mod:`wakeflutter.case.rules`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from ..errors import CaseError
from .keys import (
    Key,
    axis_angle_profile,
    boolean,
    damping,
    grid_axis,
    integer,
    matrix,
    number,
    number_list,
    origin,
    positive,
    profile,
    string,
    suggest_key,
)

SCHEMA: dict[str, dict[str, Key] | Key] = {
    "title": Key(string(), default=""),
    "fluid": {
        "density": Key(positive(1e5, "a fluid density [kg m-3]"), default=1.225,
                       doc="kg m-3"),
    },
    "conductor": {
        "diameter": Key(positive(100.0, "a conductor diameter [m]"), required=True,
                        doc="m"),
        "mass": Key(positive(1e6, "a mass per length [kg m-1]"),
                    doc="kg m-1, required unless mass_matrix… are given"),
        "frequencies": Key(number_list((1, 2), positive(1e4, "a natural frequency [Hz]")),
                           doc="Hz"),
        "damping_ratios": Key(number_list((1, 2), damping), default=[0.0, 0.0]),
        "axis_angle": Key(number(), default=0.0, doc="deg"),
        "section": Key(string(("circular", "square")), default="circular"),
        "drag_coefficient": Key(positive(), doc="circular section CD"),
        "coefficients": Key(string(), doc="path to a coefficient table"),
        "coefficient_frame": Key(string(("wind", "body")), doc="override the table's frame"),
        "extrapolate": Key(boolean, default=False),
        "orientation": Key(number(), default=0.0, doc="deg"),
        "degrees_of_freedom": Key(string(("xy", "x", "y", "xyt", "yt", "xt", "t")),
                                  doc="default xy, or xyt with torsion"),
        "inertia": Key(positive(), doc="kg m"),
        "torsion_frequency": Key(positive(), doc="Hz"),
        "torsion_damping_ratio": Key(damping, default=0.0),
        "rotation_radius": Key(number(0.0), default=0.0, doc="m"),
        "mass_matrix": Key(matrix),
        "damping_matrix": Key(matrix),
        "stiffness_matrix": Key(matrix),
        "wake_lift": Key(string(("none", "diameter-average", "blevins")), default="none",
                         doc="body-size correction of the velocity-field route"),
        "wake_lift_coefficient": Key(positive(100.0, "a wake-lift coefficient a_L"),
                                     doc="a_L of wake_lift = \"blevins\""),
        "wake_lift_points": Key(integer(1, 64, " (a Gauss rule of 64 points is exact for "
                                           "polynomials of degree 127; more only costs: "
                                           "each point is a field evaluation per strip)"),
                                default=4,
                                doc="Gauss points across the diameter (diameter-average)"),
    },
    "field": {
        "model": Key(string(("uniform", "shear", "sink", "gaussian-wake"))),
        "file": Key(string()),
        "strength": Key(number()),
        "distance": Key(number()),
        "drag_coefficient": Key(positive()),
        "virtual_origin": Key(number()),
        "k1": Key(positive()),
        "k2": Key(positive()),
        "k3": Key(positive()),
        "speed_ratio": Key(number()),
        "angle": Key(number()),
        "diameter": Key(positive(), doc="m, of the wake-making body"),
        "origin": Key(origin),
        "length_unit": Key(string(("m", "mm", "cm", "D"))),
        "reference_speed": Key(lambda w, v: v if v == "auto" else positive()(w, v)),
        "x_variable": Key(string()),
        "y_variable": Key(string()),
        "u_variable": Key(string()),
        "v_variable": Key(string()),
        "smoothing": Key(number(0.0)),
        # reader options (the same as `wakeflutter field` options, docs/inputs.md)
        "valid_variable": Key(string(), doc="mask column/array: 0 or false marks invalid"),
        "time_mean": Key(boolean, doc="average a time dimension (netCDF)"),
        "grid": Key(string(("auto", "regular", "scattered"))),
        "spacing": Key(lambda w, v: number_list((1, 2), positive())(w, v)
                       if isinstance(v, list) else positive()(w, v), doc="D, regridding"),
        "region": Key(lambda w, v: _window(w, number_list(4)(w, v)),
                      doc="[x0, x1, y0, y1] in D, x0 < x1, y0 < y1"),
        "z_plane": Key(number(), doc="z of the plane of 3-D data, source units"),
        "time": Key(lambda w, v: str(v) if isinstance(v, int | float) and
                    not isinstance(v, bool) else string()(w, v),
                    doc="OpenFOAM time folder (default the latest)"),
        "field_name": Key(string(), doc="OpenFOAM vector field or VTK array"),
        "flow_direction": Key(number(), doc="deg, free stream in the file's frame"),
        "fill": Key(boolean, doc="fill holes of <= 4 nodes (default true)"),
        "fill_value": Key(number(), doc="velocity value meaning no data"),
        "check": Key(boolean, doc="refuse a field whose outer rows are not near the free "
                                  "stream (default true; false for a window inside a wake)"),
        "wakes": Key(lambda w, v: _wakes(w, v), doc="[[field.wakes]]: several wakes, summed"),
    },
    "windward": {
        "mass": Key(positive(what="a mass per length [kg m-1]"),
                    doc="kg m-1, default the conductor's (1e12: a fixed windward conductor)"),
        "frequencies": Key(number_list(2, positive(1e4, "a natural frequency [Hz]")),
                           doc="Hz, default the conductor's"),
        "damping_ratios": Key(number_list((1, 2), damping), doc="default the conductor's"),
        "axis_angle": Key(number(), doc="deg, default the conductor's"),
        "wake_convection": Key(positive(100.0, "a convection speed ratio c"), default=1.0,
                               doc="c: the wake follows the windward conductor with the "
                                   "delay x / (c V0)"),
        "coupling_stiffness": Key(number_list(2, number(0.0)), default=[0.0, 0.0],
                                  doc="N m-2 along x, y: spacers smeared as springs "
                                      "between the conductors"),
    },
    "aerodynamics": {
        "time_lag": Key(number(0.0, 1e3), default=0.0,
                        doc="mu: displacement-dependent forces lag by mu b / |W0| "
                            "(Price & Paidoussis; 0: quasi-static)"),
    },
    "map": {
        "speed_max": Key(positive(1e4, "a wind speed [m s-1]"), default=100.0,
                         doc="m s-1"),
        "x": Key(grid_axis),
        "y": Key(grid_axis),
        "route": Key(string(("velocity-field", "force-field")), default="velocity-field"),
        "static_equilibrium": Key(boolean, default=False),
        "force_field": Key(string(), doc="gridded drag/lift coefficients (force-field route)"),
        "force_frame": Key(string(("free-stream", "local-flow")), default="free-stream"),
        "contours": Key(number_list(None, positive())),
        "quasi_steady_min_reduced_velocity": Key(
            number(0.0), default=20.0,
            doc="onsets below this V/(f1 D) are flagged outside quasi-steady theory"),
        "near_wake_distance": Key(number(0.0), default=3.0,
                                  doc="D: positions closer to a wake-making body are flagged"),
        "field_confidence": Key(boolean, default=False,
                                doc="also map each half-window mean field of the [field] "
                                    "file and flag positions that change (field_confidence)"),
        "confidence_threshold": Key(number(0.0, 10.0, lo_open=True), default=0.05,
                                    doc="relative change of the critical speed between the "
                                        "half-window maps beyond which a position is flagged"),
    },
    "span": {
        "length": Key(positive(), required=True, doc="m"),
        "tension": Key(number(0.0), default=0.0, doc="N"),
        "bending_stiffness": Key(number(0.0), default=0.0, doc="N m2"),
        "boundary": Key(string(("pinned", "clamped", "cantilever")), default="pinned"),
        "modes": Key(integer(1), doc="modes per plane (default 3, or all of modes_file)"),
        "modes_file": Key(string(), doc="CSV of z [m] and mode shapes (e.g. from FE)"),
        "mode_frequencies": Key(number_list(None, positive()),
                                doc="Hz, one per column of modes_file"),
        "modal_masses": Key(number_list(None, positive()),
                            doc="kg, generalised masses of modes_file (default ∫ m φ² dz)"),
        "mode_damping_ratios": Key(number_list(None, damping),
                                   doc="per mode of modes_file (default damping_ratios)"),
        "points": Key(integer(2, 1024, " (strips of a Gauss rule: 1024 resolve mode shapes "
                                       "far beyond any sensible modes; more only cost "
                                       "memory, refused before allocating it)"),
                      default=24, doc="Gauss strips along the span"),
        "frequency_ratio": Key(positive(), default=1.0,
                               doc="plane-2 over plane-1 frequencies of every mode"),
        "axial_stiffness": Key(positive(), doc="EA [N]: plane 2 gets the sagged cable's "
                                                "in-plane modes (Irvine)"),
        "profile": Key(lambda w, v: profile(w, v)),
        "axis_angle_profile": Key(lambda w, v: axis_angle_profile(w, v),
                                  doc="deg: the principal axes turned along z (a twist)"),
    },
    "turbulence": {
        "spectrum": Key(string(("von-karman", "kaimal", "table", "field")),
                        default="von-karman"),
        "intensity_u": Key(number(0.0), doc="sigma_u / V0 along x"),
        "intensity_v": Key(number(0.0), doc="sigma_v / V0 along y"),
        "length_scale": Key(positive(), doc="m, both components"),
        "length_scale_u": Key(positive(), doc="m"),
        "length_scale_v": Key(positive(), doc="m"),
        "coherence_decay_u": Key(number(0.0), default=10.0, doc="Davenport decay factor"),
        "coherence_decay_v": Key(number(0.0), default=10.0, doc="Davenport decay factor"),
        "table": Key(string(), doc="CSV of frequency [Hz], psd_u, psd_v [m2 s-2 Hz-1]"),
        "table_speed": Key(positive(), doc="m s-1, the mean speed the table was taken at"),
        "field": Key(string(), doc="netCDF with the fluctuation statistics for spectrum = "
                                    "\"field\" (default the [field] file)"),
    },
    "response": {
        "speeds": Key(grid_axis, doc="m s-1: { start, stop, num } or a list"),
        "frequency_max": Key(positive(), doc="Hz, default 4 x the highest natural frequency"),
        "frequencies": Key(integer(16), default=2000, doc="base frequency points"),
        "z": Key(number(0.0, 1.0), default=0.5, doc="fraction of the span length"),
    },
}


# tables that exist only when the case has them (no defaults filled in otherwise)
OPTIONAL_TABLES = ("span", "turbulence", "response", "windward")
# an empty table of these is the same as none: a validated case stores an absent optional
# table as {}, and validating that case's tables again must not fill in the defaults of a
# table that was never given (an explicit twin windward conductor: wake_convection = 1)
EMPTY_MEANS_ABSENT = ("windward",)


def _torsion(c: Mapping) -> bool:
    return "t" in c["degrees_of_freedom"] and "mass_matrix" not in c


def _rotates(c: Mapping) -> bool:
    return "t" in c["degrees_of_freedom"]


def _with_coefficients(c: Mapping) -> bool:
    return "coefficients" in c


def _force_field_route(m: Mapping) -> bool:
    return m["route"] == "force-field"


_TORSION = ("degrees_of_freedom", _torsion,
            "without a torsional degree of freedom (or with mass_matrix, which holds the "
            "torsion itself)", "set degrees_of_freedom with \"t\" (e.g. \"xyt\")")
_COEFFICIENTS = ("coefficients", _with_coefficients, "without a coefficient table",
                 "set coefficients = \"table.csv\"")
_FORCE_FIELD = ("route", _force_field_route, "without route = \"force-field\"",
                "set route = \"force-field\"")

#: keys read only where another key of their table has a given value: (that key, whether
#: this one is in effect, when it is not, what to set). Given where they have no effect
#: they are refused (a silently ignored input is a wrong result); their defaults are
#: dropped there (:func:`wakeflutter.case.rules.check_in_effect`).
def _window(where, region):
    """``[x0, x1, y0, y1]`` with x0 < x1 and y0 < y1 (a reversed pair kept no point)."""
    for name, a, b in (("x", region[0], region[1]), ("y", region[2], region[3])):
        if not a < b:
            raise CaseError(f"{where}: {name}0 = {a:g} must be below {name}1 = {b:g} "
                            "(the window is [x0, x1, y0, y1])")
    return region


IN_EFFECT_ONLY: dict[tuple[str, str], tuple[str, Callable[[Mapping], bool], str, str]] = {
    ("map", "confidence_threshold"): (
        "field_confidence", lambda m: m["field_confidence"] is True,
        "without field_confidence = true", "set field_confidence = true"),
    ("conductor", "wake_lift_points"): (
        "wake_lift", lambda c: c["wake_lift"] == "diameter-average",
        "without wake_lift = \"diameter-average\"", "set wake_lift = \"diameter-average\""),
    ("conductor", "coefficient_frame"): _COEFFICIENTS,
    ("conductor", "extrapolate"): _COEFFICIENTS,
    ("conductor", "inertia"): _TORSION,
    ("conductor", "torsion_frequency"): _TORSION,
    ("conductor", "torsion_damping_ratio"): _TORSION,
    # R θ̇ / |W| in the angle of attack: nothing without a rotation θ
    ("conductor", "rotation_radius"): (
        "degrees_of_freedom", _rotates, "without a torsional degree of freedom (its term "
        "is R θ̇ / |W|)", "set degrees_of_freedom with \"t\" (e.g. \"xyt\")"),
    ("map", "force_field"): _FORCE_FIELD,
    ("map", "force_frame"): _FORCE_FIELD,
    # a circle with a constant drag and no lift is the same turned by any angle
    ("conductor", "orientation"): (
        "section", lambda c: c["section"] != "circular" or "coefficients" in c,
        "with the circular section (a constant drag coefficient and no lift at every angle)",
        "give coefficients = \"table.csv\" or section = \"square\""),
    ("field", "spacing"): (
        "grid", lambda f: f.get("grid") != "regular",
        "with grid = \"regular\" (a grid is kept as it is; spacing is the step of "
        "regridding scattered points)", "set grid = \"scattered\" to regrid"),
    ("span", "boundary"): (
        "modes_file", lambda s: "modes_file" not in s,
        "with modes_file (the file's shapes hold the end conditions)", "remove modes_file"),
}


FIELD_MODEL_KEYS = {
    "uniform": ("speed_ratio", "angle"),
    "shear": ("distance",),
    "sink": ("strength", "distance"),
    "gaussian-wake": ("drag_coefficient", "virtual_origin", "k1", "k2", "k3"),
}


FIELD_FILE_KEYS = ("diameter", "origin", "length_unit", "reference_speed", "x_variable",
                   "y_variable", "u_variable", "v_variable", "smoothing", "valid_variable",
                   "time_mean", "grid", "spacing", "region", "z_plane", "time", "field_name",
                   "flow_direction", "fill", "fill_value", "check")


WAKE_ENTRY_KEYS = ("offset",)


def _wakes(where, value):
    """``[[field.wakes]]``: a list of field tables, each with an ``offset`` [D]."""
    if not isinstance(value, list) or not value or \
            not all(isinstance(e, Mapping) for e in value):
        raise CaseError(f"{where}: expected one or more [[field.wakes]] tables, each with "
                        "model = \"...\" or file = \"...\" and offset = [x, y] [D]")
    spec = SCHEMA["field"]
    out = []
    for i, entry in enumerate(value):
        at = f"{where}[{i}]"
        checked = {}
        for key, v in entry.items():
            if key == "offset":
                checked[key] = origin(f"{at} offset", v)
            elif key == "wakes" or key not in spec:
                raise CaseError(f"{at}: unknown key '{key}'"
                                f"{suggest_key(key, [*WAKE_ENTRY_KEYS, *spec])}")
            else:
                checked[key] = spec[key].check(f"{at} {key}", v)
        if "offset" not in checked:
            raise CaseError(f"{at}: missing 'offset' = [x, y] [D], where this wake's body "
                            "stands in the map's frame")
        check_field(at, {k: v for k, v in checked.items() if k != "offset"}, entry=True)
        out.append(checked)
    diameters = {e["diameter"] for e in out if "diameter" in e}
    if len(diameters) > 1:
        raise CaseError(f"{where}: the wakes give different diameter values "
                        f"{sorted(diameters)}; the map has one length unit D")
    return out


def check_wake_diameters(where, field, conductor):
    """Refuse ``[[field.wakes]]`` whose entries stand for different diameters D: a file
    entry without ``diameter`` and every analytic entry are in the conductor's."""
    if "wakes" not in field:
        return
    own = conductor["diameter"]
    implied = [(i, e["diameter"], "gives") if "diameter" in e else
               (i, own, "gives none, so takes the conductor's" if "file" in e
                else "is analytic, in the conductor's")
               for i, e in enumerate(field["wakes"])]
    first = implied[0]
    for entry in implied[1:]:
        if entry[1] != first[1]:
            a, b = sorted((first, entry), key=lambda e: e[2] != "gives")   # the giver first
            raise CaseError(
                f"{where}: [field] wakes[{a[0]}] {a[2]} diameter = {a[1]:g} m but "
                f"wakes[{b[0]}] {b[2]} diameter = {b[1]:g} m; the map has one length unit D: "
                "give every file entry the same diameter, or none (the conductor's)")


def check_field(where, f, entry=False):
    label = where if entry else f"{where}: [field]"
    if "wakes" in f:
        extra = [k for k in f if k != "wakes"]
        if extra:
            raise CaseError(f"{label} with wakes takes no other keys; move "
                            f"{', '.join(extra)} into the [[field.wakes]] entries (a file "
                            "entry takes its own diameter)")
        return
    if ("model" in f) == ("file" in f):
        raise CaseError(f"{label} give exactly one of model = \"uniform|shear|sink|"
                        "gaussian-wake\", file = \"field.nc\" or [[field.wakes]] tables")
    if "model" in f:
        allowed = FIELD_MODEL_KEYS[f["model"]]
        for key in f:
            if key != "model" and key not in allowed:
                raise CaseError(f"{label} key '{key}' does not apply to model "
                                f"'{f['model']}' (its keys: {', '.join(allowed)})")
        required = {"shear": ("distance",), "sink": ("strength", "distance")}.get(f["model"], ())
        for key in required:
            if key not in f:
                raise CaseError(f"{label} model '{f['model']}' needs '{key}' [D]")
        if f["model"] == "shear" and f["distance"] == 0:
            raise CaseError(f"{label} distance must be non-zero for the shear model")
    else:
        for key in f:
            if key != "file" and key not in FIELD_FILE_KEYS:
                raise CaseError(f"{label} key '{key}' does not apply to a field file "
                                f"(its keys: {', '.join(FIELD_FILE_KEYS)})")
