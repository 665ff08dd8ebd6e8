"""The rules between case-file keys (what a table needs together, what excludes what),
sweeps and the size limits, applied after each key's own check."""

from __future__ import annotations

import datetime
import math
from collections.abc import Mapping

from .. import limits
from ..errors import CaseError
from ..limits import check_size
from .keys import Key, damping, positive, suggest_key
from .schema import IN_EFFECT_ONLY, SCHEMA


def check_conductor(where, c, span=False, section=True):
    """The rules within ``[conductor]``; ``section``: whether the case uses the section's
    coefficients (not on the force-field route without ``[windward]``, where the section
    keys are refused: :func:`check_structure_keys`)."""
    dofs = c.get("degrees_of_freedom")
    torsion = "inertia" in c or "torsion_frequency" in c
    if dofs is None:
        dofs = "xyt" if torsion else "xy"
        c["degrees_of_freedom"] = dofs
    matrices = [k for k in ("mass_matrix", "damping_matrix", "stiffness_matrix") if k in c]
    if matrices and len(matrices) != 3:
        raise CaseError(f"{where}: [conductor] give all of mass_matrix, damping_matrix, "
                        f"stiffness_matrix, or none (found {', '.join(matrices)})")
    if "mass" not in c and not matrices:
        raise CaseError(f"{where}: [conductor] missing required key 'mass' [kg m-1] "
                        "(or give mass_matrix, damping_matrix, stiffness_matrix)")
    if span:
        if matrices:
            raise CaseError(f"{where}: [span] builds the modal matrices itself: remove "
                            "[conductor] mass_matrix, damping_matrix, stiffness_matrix")
        if "t" in dofs:
            raise CaseError(f"{where}: [span] modes are translational: degrees_of_freedom "
                            f"must be x, y or xy, got '{dofs}'")
        need = 2 if dofs == "xy" else 1
        if len(c["damping_ratios"]) == 1:
            c["damping_ratios"] = c["damping_ratios"] * need
        if len(c["damping_ratios"]) < need:
            raise CaseError(f"{where}: [conductor] damping_ratios needs {need} values for "
                            f"degrees_of_freedom = '{dofs}', got {len(c['damping_ratios'])}")
    elif not matrices:
        if "frequencies" not in c:
            raise CaseError(f"{where}: [conductor] missing required key 'frequencies' [Hz] "
                            "(or give mass_matrix, damping_matrix, stiffness_matrix)")
        ntrans = sum(d in "xy" for d in dofs)
        need = max(ntrans, 1)
        for key in ("frequencies", "damping_ratios"):
            if len(c[key]) < need:
                raise CaseError(f"{where}: [conductor] {key} needs {need} values for "
                                f"degrees_of_freedom = '{dofs}', got {len(c[key])}")
        if len(c["damping_ratios"]) == 1 and len(c["frequencies"]) == 2:
            c["damping_ratios"] = c["damping_ratios"] * 2
        if "t" in dofs and ("inertia" not in c or "torsion_frequency" not in c):
            raise CaseError(f"{where}: [conductor] degrees_of_freedom '{dofs}' includes "
                            "torsion: give inertia [kg m] and torsion_frequency [Hz]")
    section_keys = [k for k in ("drag_coefficient", "coefficients") if k in c]
    if len(section_keys) == 2:
        raise CaseError(f"{where}: [conductor] give drag_coefficient (circular section) "
                        "or coefficients = \"table.csv\", not both")
    if section and c["section"] == "circular" and not section_keys:
        raise CaseError(f"{where}: [conductor] missing 'drag_coefficient' for the circular "
                        "section (or give coefficients = \"table.csv\", or section = \"square\")")


def check_wake_lift(where, c, route):
    """The rules of ``[conductor] wake_lift`` (docs/theory.md §16)."""
    model = c["wake_lift"]
    if model == "blevins" and "wake_lift_coefficient" not in c:
        raise CaseError(f"{where}: [conductor] wake_lift = \"blevins\" needs "
                        "wake_lift_coefficient (a_L, the lift per unit difference of φx² "
                        "across the diameter; see the README)")
    if model != "blevins" and "wake_lift_coefficient" in c:
        raise CaseError(f"{where}: [conductor] wake_lift_coefficient is for wake_lift = "
                        f"\"blevins\" (found wake_lift = \"{model}\")")
    if model == "none":
        return
    if route != "velocity-field":
        raise CaseError(f"{where}: [conductor] wake_lift = \"{model}\" corrects the "
                        "velocity-field route; force-field data already hold the lift "
                        "(use wake_lift = \"none\")")
    if c["section"] != "circular" or "coefficients" in c:
        raise CaseError(f"{where}: [conductor] wake_lift = \"{model}\" is a model of a "
                        "circular conductor: it needs section = \"circular\" with "
                        "drag_coefficient, no coefficients table")


def check_span(where, sp, c):
    if "axis_angle_profile" in sp:
        if c["degrees_of_freedom"] != "xy":
            raise CaseError(f"{where}: [span] axis_angle_profile turns the two principal "
                            "axes: it needs degrees_of_freedom = \"xy\", got "
                            f"'{c['degrees_of_freedom']}'")
        if "axial_stiffness" in sp:
            raise CaseError(f"{where}: [span] axis_angle_profile cannot be combined with "
                            "axial_stiffness: the sag stiffens the vertical plane, which "
                            "does not turn with the bundle (use frequency_ratio)")
    if "modes_file" in sp:
        _check_span_file(where, sp)
    else:
        _check_span_analytic(where, sp, c)
    if sp["points"] < 2 * sp["modes"]:
        raise CaseError(f"{where}: [span] points = {sp['points']} is too few for "
                        f"modes = {sp['modes']}: use at least {2 * sp['modes']} strips")


def _check_span_file(where, sp):
    if "mode_frequencies" not in sp:
        raise CaseError(f"{where}: [span] modes_file needs mode_frequencies [Hz], one "
                        "per shape column")
    for key in ("tension", "bending_stiffness", "axial_stiffness"):
        if sp.get(key):
            raise CaseError(f"{where}: [span] {key} does not apply with modes_file "
                            "(the modes and their frequencies are given)")
    for key in ("modal_masses", "mode_damping_ratios"):
        if key in sp and len(sp[key]) != len(sp["mode_frequencies"]):
            raise CaseError(f"{where}: [span] {key} needs {len(sp['mode_frequencies'])} "
                            f"values (one per mode_frequencies), got {len(sp[key])}")
    sp.setdefault("modes", len(sp["mode_frequencies"]))
    if sp["modes"] > len(sp["mode_frequencies"]):
        raise CaseError(f"{where}: [span] modes = {sp['modes']} but only "
                        f"{len(sp['mode_frequencies'])} mode_frequencies are given")


def _check_span_analytic(where, sp, c):
    for key in ("mode_frequencies", "modal_masses", "mode_damping_ratios"):
        if key in sp:
            raise CaseError(f"{where}: [span] {key} needs modes_file (the shapes)")
    sp.setdefault("modes", 3)
    if "axial_stiffness" in sp:
        problems = [why for bad, why in (
            (sp["tension"] == 0, "tension [N] > 0"),
            (sp["bending_stiffness"] != 0, "bending_stiffness = 0"),
            (sp["boundary"] != "pinned", "boundary = \"pinned\""),
            (sp["frequency_ratio"] != 1.0, "no frequency_ratio (the sag sets plane 2)"),
            (c["degrees_of_freedom"] == "x", "degrees_of_freedom xy or y (the sag acts in "
                                              "the vertical plane)"))
            if bad]
        if problems:
            raise CaseError(f"{where}: [span] axial_stiffness (a sagged cable) needs "
                            + "; ".join(problems))
    if sp["tension"] == 0 and sp["bending_stiffness"] == 0:
        raise CaseError(f"{where}: [span] give tension [N] (a cable or subspan) and/or "
                        "bending_stiffness [N m2] (a beam or pipe); both are 0")
    if sp["boundary"] != "pinned" and sp["tension"] != 0:
        raise CaseError(f"{where}: [span] boundary = \"{sp['boundary']}\" is for beams "
                        "without tension; use boundary = \"pinned\" with tension")
    if sp["boundary"] != "pinned" and sp["bending_stiffness"] == 0:
        raise CaseError(f"{where}: [span] boundary = \"{sp['boundary']}\" needs "
                        "bending_stiffness [N m2]")


def check_turbulence(where, t):
    if "field" in t and t["spectrum"] != "field":
        raise CaseError(f"{where}: [turbulence] field = \"{t['field']}\" is for spectrum = "
                        f"\"field\" (found spectrum = \"{t['spectrum']}\")")
    if t["spectrum"] == "field":
        model_keys = [k for k in ("intensity_u", "intensity_v", "length_scale",
                                  "length_scale_u", "length_scale_v", "table", "table_speed")
                      if k in t]
        if model_keys:
            raise CaseError(f"{where}: [turbulence] {', '.join(model_keys)} describe a "
                            "free-stream spectrum; spectrum = \"field\" takes the spectra "
                            "of the field's statistics: remove them")
        return                  # the file (and its statistics) is checked when it is read
    if t["spectrum"] != "table" and ("table" in t or "table_speed" in t):
        raise CaseError(f"{where}: [turbulence] table and table_speed are for spectrum = "
                        f"\"table\" (found spectrum = \"{t['spectrum']}\")")
    if t["spectrum"] == "table":
        if "table" not in t or "table_speed" not in t:
            raise CaseError(f"{where}: [turbulence] spectrum = \"table\" needs table = "
                            "\"spectrum.csv\" and table_speed [m s-1]")
        return
    for k in ("intensity_u", "intensity_v"):
        if k not in t:
            raise CaseError(f"{where}: [turbulence] missing '{k}' (sigma / V0, e.g. 0.1)")
    for comp in ("u", "v"):
        key = f"length_scale_{comp}"
        if key not in t:
            if "length_scale" not in t:
                raise CaseError(f"{where}: [turbulence] missing 'length_scale' [m] (or "
                                f"{key})")
            t[key] = t["length_scale"]


def check_in_effect(where, data, out, strict=True):
    """Refuse a key given where another key switches its use off (``IN_EFFECT_ONLY``), and
    drop the defaults of such keys there, so that a validated case holds no key without
    effect (validating its tables again then finds none either).

    A key is in effect if its table's controlling key, or one of that key's ``[sweep]``
    values, turns it on. ``strict=False`` (one combination of a checked sweep) only drops.
    """
    sweep = out.get("sweep") or {}
    for (name, key), (control, active, when, fix) in IN_EFFECT_ONLY.items():
        table = out.get(name)
        if not table or active(table) or any(
                active({**table, control: v}) for v in sweep.get(f"{name}.{control}", ())):
            continue
        raw = data.get(name)
        given = isinstance(raw, Mapping) and key in raw
        if strict and (given or f"{name}.{key}" in sweep):
            label = f"[{name}] {key}" if given else f"[sweep] {name}.{key}"
            raise CaseError(f"{where}: {label} has no effect {when}; {fix} or remove the "
                            "key")
        table.pop(key, None)


def check_unused_across(where, data, out):
    """Refuse keys whose use another table (or the number of DOFs) switches off, given in
    the case file or swept: the cross-table counterpart of :func:`check_in_effect`."""
    sweep = out.get("sweep") or {}
    raw = {name: (t if isinstance(t, Mapping) else {}) for name, t in data.items()}

    def given(name, key):
        return key in raw.get(name, {}) or f"{name}.{key}" in sweep

    def refuse(name, key, when, fix):
        label = f"[{name}] {key}" if key in raw.get(name, {}) else f"[sweep] {name}.{key}"
        raise CaseError(f"{where}: {label} has no effect {when}; {fix} or remove the key")

    span = out["span"]
    if not span:       # a swept key counts as given even where its table is absent
        for key in ("coherence_decay_u", "coherence_decay_v"):
            if (out["turbulence"] or f"turbulence.{key}" in sweep) and \
                    given("turbulence", key):
                refuse("turbulence", key, "without [span] (the coherence is along the "
                       "span's strips; a section is one point)", "add [span]")
        if (out.get("response") or "response.z" in sweep) and given("response", "z"):
            refuse("response", "z", "without [span] (the point along the span)",
                   "add [span]")


def check_structure_keys(where, data, out, strict=True):
    """Refuse ``[conductor]`` structure keys that the structure in use never reads, and
    drop their defaults there (a silently ignored input is a wrong result):

    - with ``[span]``: ``frequencies`` (the span's modes give them) and, with ``[span]
      mode_damping_ratios``, ``damping_ratios``;
    - with one translation (``x`` or ``y``, with or without ``t``): ``axis_angle`` (the
      letter is the direction of motion) and the second value of ``frequencies`` and
      ``damping_ratios``; with none (``t``): ``damping_ratios`` and ``axis_angle``
      (``frequencies[0]`` stays the reference frequency f1 of the reduced velocities);
    - with ``mass_matrix``…: ``mass``, ``damping_ratios``, ``axis_angle`` and a second
      ``frequencies`` value (``frequencies[0]`` is the optional reference frequency),
      unless ``[windward]`` takes them as its defaults;
    - with ``[map] route = "force-field"``: ``orientation`` (the force data are the forces);
      without ``[windward]`` also the section keys ``drag_coefficient``, ``coefficients``,
      ``coefficient_frame``, ``extrapolate`` and ``section`` (the section's coefficients
      act only on a windward conductor's free-stream forces).

    A key counts as given in the case file or swept (``conductor.frequency_ratio`` sets
    the second frequency, on a span the span's frequency_ratio; ``conductor.damping_ratio``
    every damping ratio).
    ``strict=False`` (one combination of a checked sweep) only drops.
    """
    c = out["conductor"]
    raw = data.get("conductor") if isinstance(data.get("conductor"), Mapping) else {}
    sweep = out.get("sweep") or {}
    windward = out.get("windward") or {}
    derived = {"frequencies": "conductor.frequency_ratio",
               "damping_ratios": "conductor.damping_ratio"}

    def swept(key, derived_too=True):
        names = (f"conductor.{key}", derived.get(key) if derived_too else None)
        return next((d for d in names if d in sweep), None)

    def unused(key, when, fix, derived_too=True):
        if windward and key not in windward:
            return                          # the windward conductor's default
        if strict and (key in raw or swept(key, derived_too)):
            label = f"[conductor] {key}" if key in raw else \
                f"[sweep] {swept(key, derived_too)}"
            raise CaseError(f"{where}: {label} has no effect {when}; {fix} or remove the "
                            "key")
        c.pop(key, None)

    def second_value(key, when, fix):
        if windward and key not in windward:
            return
        if strict and key in raw and len(raw[key]) > 1:
            raise CaseError(f"{where}: [conductor] {key} = {list(raw[key])}: the second "
                            f"value has no effect {when}; {fix}")
        if strict and key == "frequencies" and swept(key):
            raise CaseError(f"{where}: [sweep] {swept(key)} has no effect {when} (it sets "
                            "the second frequency); remove it")
        if key in c:
            c[key] = list(c[key])[:1]

    dofs = c["degrees_of_freedom"]
    ntrans = sum(d in "xy" for d in dofs)
    if out["map"]["route"] == "force-field":
        unused("orientation", "with route = \"force-field\" (the force data are the forces "
               "whatever the section's angle)", "use route = \"velocity-field\"")
        if not windward:
            for key in SECTION_KEYS:
                unused(key, "with route = \"force-field\" (the force data give the forces; "
                       "the section's coefficients act only on a [windward] conductor's "
                       "free-stream forces)", "use route = \"velocity-field\"")
    if out["span"]:
        unused("frequencies", "with [span] (the span's modes give the frequencies: tension, "
               "bending_stiffness or mode_frequencies, and frequency_ratio)",
               "set them in [span]",
               derived_too=False)      # a swept frequency_ratio sets the span's own
        if "mode_damping_ratios" in out["span"]:
            unused("damping_ratios", "with [span] mode_damping_ratios (every mode's own "
                   "damping ratio)", "set them in mode_damping_ratios")
    if "mass_matrix" in c:
        matrices = "with mass_matrix, damping_matrix, stiffness_matrix (they hold it)"
        for key in ("mass", "damping_ratios", "axis_angle"):
            unused(key, matrices, "put it in the matrices")
        second_value("frequencies", "with mass_matrix (frequencies[0] is the reference "
                     "frequency f1 of the reduced velocities)", "give one value")
        return
    one = f"with degrees_of_freedom = '{dofs}'"
    if ntrans == 1:
        unused("axis_angle", f"{one} (one translation: the letter x or y is the direction "
               "of motion; axis_angle turns the two principal axes of xy)",
               "set degrees_of_freedom = \"xy\"")
        for key in ("frequencies", "damping_ratios"):
            second_value(key, f"{one} (one translation: {key}[0] is its own)",
                         "give one value")
    elif ntrans == 0:
        no = f"{one} (no translation: torsion_damping_ratio damps the rotation)"
        unused("damping_ratios", no, "use torsion_damping_ratio")
        unused("axis_angle", f"{one} (no translation)", "set degrees_of_freedom = \"xyt\"")
        second_value("frequencies", f"{one} (frequencies[0] is only the reference "
                     "frequency f1 of the reduced velocities)", "give one value")


#: the [conductor] keys of the section's coefficients (in this order: a table's options
#: after the table)
SECTION_KEYS = ("drag_coefficient", "coefficients", "coefficient_frame", "extrapolate",
                "section")


def uses_section(out) -> bool:
    """Whether a validated case's forces read the section's coefficients: not on the
    force-field route, unless a ``[windward]`` conductor takes them in the free stream."""
    return out["map"]["route"] != "force-field" or bool(out.get("windward"))


def check_twist(where, out):
    """Refuse ``[span] axis_angle_profile`` where it cannot change anything: the two planes
    alike (frequency_ratio = 1, the default, and equal damping) have no principal axes to
    turn, and the twisted span would be the untwisted one, silently."""
    sp, c = out["span"], out["conductor"]
    twist = sp.get("axis_angle_profile")
    if not twist or not any(twist["angle"]) or "axial_stiffness" in sp:
        return
    swept = set(out.get("sweep") or ()) & {"span.frequency_ratio", "conductor.frequency_ratio",
                                            "conductor.damping_ratios"}
    same_damping = "mode_damping_ratios" in sp or len(set(c["damping_ratios"][:2])) == 1
    if sp["frequency_ratio"] == 1.0 and same_damping and not swept:
        raise CaseError(f"{where}: [span] axis_angle_profile has no effect with "
                        "frequency_ratio = 1 (the default) and equal damping in both planes: "
                        "alike planes have no principal axes to turn; set frequency_ratio "
                        "(plane-2 over plane-1 frequencies) or remove the key")


# derived sweep parameters: not case keys themselves, they set others
SWEEP_DERIVED = {
    "conductor.frequency_ratio": Key(positive(), doc="f2/f1: sets frequencies[1]"),
    "conductor.damping_ratio": Key(damping, doc="sets every damping ratio"),
}


def _axis_size(spec) -> int:
    if isinstance(spec, Mapping):
        return int(spec["num"])
    return len(spec) if isinstance(spec, list) else 1


def check_sizes(where, out):
    """Refuse, before any allocation, maps and spectra beyond the documented limits."""
    combos = math.prod(len(v) for v in (out.get("sweep") or {}).values())
    check_size(f"{where}: [sweep]", combos, limits.MAX_SWEEP_COMBINATIONS, "combinations",
               "split the sweep into several cases", error=CaseError)
    m = out["map"]
    positions = _axis_size(m.get("x")) * _axis_size(m.get("y")) * combos
    check_size(f"{where}: [map] x, y" + (" and [sweep]" if combos > 1 else ""), positions,
               limits.MAX_MAP_POSITIONS, "positions",
               "split the map into several runs (smaller regions or coarser num)",
               error=CaseError)
    resp = out.get("response") or {}
    n_freq = resp.get("frequencies", 0)
    check_size(f"{where}: [response] frequencies", n_freq, limits.MAX_RESPONSE_FREQUENCIES,
               "frequencies", "a few thousand resolve every resonance peak", error=CaseError)
    n_speed = _axis_size(resp["speeds"]) if "speeds" in resp else 1
    check_size(f"{where}: [response] speeds x frequencies", n_speed * max(n_freq, 1),
               limits.MAX_RESPONSE_FREQUENCIES * 100, "spectral points",
               "fewer speeds or frequencies", error=CaseError)


def _check_sweep_order(where, dotted, values):
    """A swept key is a coordinate of the map: a value twice would be two slices with one
    label (a selection returns both, a design curve doubles back), and numbers out of
    order draw the design curves as zigzags; refused, naming the value."""
    for i, v in enumerate(values):
        if v in values[:i]:
            raise CaseError(f"{where}: [sweep] {dotted}: the value {v!r} is given twice "
                            f"(at [{values.index(v)}] and [{i}]); each value of a swept key "
                            "is one slice of the map")
    numbers = [v for v in values if not isinstance(v, bool)]
    for i in range(1, len(numbers)):
        if numbers[i] <= numbers[i - 1]:
            raise CaseError(f"{where}: [sweep] {dotted}: values must increase; got "
                            f"{numbers[i - 1]:g} then {numbers[i]:g} at [{i - 1}], [{i}] "
                            "(give them in increasing order)")


def check_sweep(where, sweep, out):
    if not isinstance(sweep, Mapping) or not sweep:
        raise CaseError(f"{where}: [sweep] must be a table of 'table.key = [values]'")
    checked = {}
    for dotted, values in sweep.items():
        if isinstance(values, Mapping):  # [sweep.conductor] axis_angle = [...]
            for key, vals in values.items():
                checked.update(check_sweep(where, {f"{dotted}.{key}": vals}, out))
            continue
        table, _, key = dotted.rpartition(".")
        if dotted in SWEEP_DERIVED:
            if not isinstance(values, list) or not values:
                raise CaseError(f"{where}: [sweep] {dotted}: expected a non-empty list")
            checked[dotted] = [SWEEP_DERIVED[dotted].check(f"{where}: [sweep] {dotted}[{i}]", v)
                               for i, v in enumerate(values)]
            continue
        if table not in SCHEMA or not isinstance(SCHEMA[table], dict) or key not in SCHEMA[table]:
            valid = [f"{t}.{k}" for t, s in SCHEMA.items() if isinstance(s, dict) for k in s]
            valid += list(SWEEP_DERIVED)
            raise CaseError(f"{where}: [sweep] unknown parameter '{dotted}'"
                            f"{suggest_key(dotted, valid)}")
        if not isinstance(values, list) or not values:
            raise CaseError(f"{where}: [sweep] {dotted}: expected a non-empty list of values")
        for i, v in enumerate(values):
            # a sweep value becomes a coordinate of the map: numbers and true/false only
            if isinstance(v, str | list | Mapping | datetime.date | datetime.time):
                raise CaseError(f"{where}: [sweep] {dotted}[{i}]: expected a number or "
                                f"true/false, got {type(v).__name__} {v!r}; sweeps take "
                                "numeric keys (run one case per text or list value)")
        checked[dotted] = [SCHEMA[table][key].check(f"{where}: [sweep] {dotted}[{i}]", v)
                           for i, v in enumerate(values)]
    for dotted, values in checked.items():
        _check_sweep_order(where, dotted, values)
    # a swept parameter is a dimension of the map named by its key without the table
    leaves: dict[str, str] = {}
    for dotted in checked:
        leaf = dotted.rpartition(".")[2]
        if leaf in leaves:
            raise CaseError(f"{where}: [sweep] {leaves[leaf]} and {dotted} would both be the "
                            f"map's dimension '{leaf}'; sweep one of them (run one case per "
                            "value of the other)")
        leaves[leaf] = dotted
    return checked
