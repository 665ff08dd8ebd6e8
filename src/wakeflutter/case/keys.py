"""The checks of single case-file values: numbers with bounds, lists, matrices, grid axes,
profiles. Each returns the value (normalised) or raises a :class:`CaseError` naming where."""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .. import limits
from ..errors import CaseError
from ..limits import check_size


@dataclass(frozen=True)
class Key:
    """One case-file key: its type check, default, and whether it is required."""

    check: Callable[[str, Any], Any]
    default: Any = None
    required: bool = False
    doc: str = ""


# no number of a case may exceed this magnitude: products of a few of them (stiffness
# m (2 pi f)^2, dynamic pressure ...) then stay far inside float64 (about 1.8e308)
MAX_MAGNITUDE = 1e15


def number(lo=None, hi=None, lo_open=False, hi_open=False, what=""):
    def check(where, value):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise CaseError(f"{where}: expected a number, got {type(value).__name__} {value!r}")
        try:
            v = float(value)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            raise CaseError(f"{where}: expected a finite number, got {value!r}")
        if abs(v) > MAX_MAGNITUDE and hi is None:
            raise CaseError(f"{where}: {value:.4g} is beyond any physical value "
                            f"(|value| <= {MAX_MAGNITUDE:g})")
        if hi is not None and what and v > hi:
            raise CaseError(f"{where}: {value:.4g} is outside the physical range of {what} "
                            f"(<= {hi:g})")
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise CaseError(f"{where}: must be {'>' if lo_open else '>='} {lo:g}, got {value!r}")
        if hi is not None and (v > hi or (hi_open and v == hi)):
            raise CaseError(f"{where}: must be {'<' if hi_open else '<='} {hi:g}, got {value!r}")
        return v

    return check


def positive(hi=None, what=""):
    return number(0.0, hi=hi, lo_open=True, what=what)


def integer(lo=1, hi=None, why=""):
    def check(where, value):
        if isinstance(value, bool) or not isinstance(value, int):
            raise CaseError(f"{where}: expected a whole number, got {value!r}")
        if value < lo:
            raise CaseError(f"{where}: must be >= {lo}, got {value}")
        if hi is not None and value > hi:
            raise CaseError(f"{where}: must be <= {hi}{why}, got {value}")
        if value > MAX_MAGNITUDE:
            raise CaseError(f"{where}: {value:.4g} is beyond any sensible count "
                            f"(<= {MAX_MAGNITUDE:g})")
        return int(value)

    return check


def string(choices=None):
    def check(where, value):
        if not isinstance(value, str):
            raise CaseError(f"{where}: expected a string, got {type(value).__name__} {value!r}")
        if choices is not None and value not in choices:
            near = difflib.get_close_matches(value, choices, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else ""
            raise CaseError(f"{where}: must be one of {', '.join(choices)}; got '{value}'{hint}")
        return value

    return check


def boolean(where, value):
    if not isinstance(value, bool):
        raise CaseError(f"{where}: expected true or false, got {value!r}")
    return value


def number_list(length=None, item=None):
    item = item or number()

    def check(where, value):
        if not isinstance(value, list):
            raise CaseError(f"{where}: expected a list of numbers, got {value!r}")
        if length is not None and len(value) not in (length if isinstance(length, tuple)
                                                     else (length,)):
            raise CaseError(f"{where}: expected {length} values, got {len(value)}")
        return [item(f"{where}[{i}]", v) for i, v in enumerate(value)]

    return check


def matrix(where, value):
    if not isinstance(value, list) or not all(isinstance(r, list) for r in value):
        raise CaseError(f"{where}: expected a list of rows, e.g. [[1, 0], [0, 1]]")
    return [[number()(f"{where}[{i}][{j}]", v) for j, v in enumerate(r)]
            for i, r in enumerate(value)]


def grid_axis(where, value):
    if isinstance(value, list):
        if not value:
            raise CaseError(f"{where}: the list of positions is empty")
        out = [number()(f"{where}[{i}]", v) for i, v in enumerate(value)]
        for i in range(1, len(out)):
            if out[i] <= out[i - 1]:
                raise CaseError(f"{where}: positions must increase strictly; got {out[i - 1]:g} "
                                f"then {out[i]:g} at [{i - 1}], [{i}]")
        return out
    if isinstance(value, Mapping):
        allowed = ("start", "stop", "num")
        for k in value:
            if k not in allowed:
                raise CaseError(f"{where}: unknown key '{k}'{suggest_key(k, allowed)}")
        missing = [k for k in allowed if k not in value]
        if missing:
            raise CaseError(f"{where}: missing {', '.join(missing)} "
                            "(expected { start = ..., stop = ..., num = ... })")
        start = number()(f"{where}.start", value["start"])
        stop = number()(f"{where}.stop", value["stop"])
        num = integer(1)(f"{where}.num", value["num"])
        check_size(f"{where}.num", num, limits.MAX_MAP_POSITIONS, "positions",
                   "a map is limited in size; split it into several runs", error=CaseError)
        if stop < start:
            raise CaseError(f"{where}: stop ({stop:g}) must not be below start ({start:g})")
        if num == 1 and stop != start:
            raise CaseError(f"{where}: num = 1 is the single position start = {start:g}; "
                            f"stop = {stop:g} would be ignored: give stop = start for one "
                            "position, or num >= 2")
        if stop == start and num > 1:
            raise CaseError(f"{where}: start = stop = {start:g} with num = {num} repeats one "
                            "position; use num = 1 or a wider range")
        return {"start": start, "stop": stop, "num": num}
    raise CaseError(f"{where}: expected {{ start, stop, num }} or a list of positions, "
                    f"got {value!r}")


def origin(where, value):
    return number_list(2)(where, value)


damping = number(0.0, 1.0, hi_open=True)


def profile(where, value):
    """``[span.profile]``: offsets dx, dy [D] of the rest position at fractions z of L."""
    if not isinstance(value, Mapping):
        raise CaseError(f"{where}: expected a table {{ z = [...], dx = [...], dy = [...] }}")
    allowed = ("z", "dx", "dy", "interpolation")
    for k in value:
        if k not in allowed:
            raise CaseError(f"{where}: unknown key '{k}'{suggest_key(k, allowed)}")
    if "z" not in value:
        raise CaseError(f"{where}: missing z (fractions of the span length, 0 to 1)")
    z = number_list(None, number(0.0, 1.0))(f"{where}.z", value["z"])
    if len(z) < 2 or any(b <= a for a, b in zip(z, z[1:], strict=False)):
        raise CaseError(f"{where}.z: expected at least 2 increasing fractions in [0, 1], "
                        f"got {z}")
    out = {"z": z, "interpolation": string(("linear", "cubic"))(
        f"{where}.interpolation", value.get("interpolation", "linear"))}
    for k in ("dx", "dy"):
        vals = number_list(None)(f"{where}.{k}", value.get(k, [0.0] * len(z)))
        if len(vals) != len(z):
            raise CaseError(f"{where}.{k}: expected {len(z)} values (one per z), "
                            f"got {len(vals)}")
        out[k] = vals
    return out


def axis_angle_profile(where, value):
    """``[span] axis_angle_profile``: rotation [deg] of the principal axes from
    ``axis_angle`` at fractions z of L (a bundle twisted along the subspan)."""
    if not isinstance(value, Mapping):
        raise CaseError(f"{where}: expected a table {{ z = [...], angle = [...] }} "
                        "(fractions of the span length, degrees)")
    allowed = ("z", "angle", "interpolation")
    for k in value:
        if k not in allowed:
            raise CaseError(f"{where}: unknown key '{k}'{suggest_key(k, allowed)}")
    for k in ("z", "angle"):
        if k not in value:
            raise CaseError(f"{where}: missing {k} (z: fractions of the span length, 0 to 1;"
                            " angle: degrees from axis_angle)")
    z = number_list(None, number(0.0, 1.0))(f"{where}.z", value["z"])
    if len(z) < 2 or any(b <= a for a, b in zip(z, z[1:], strict=False)):
        raise CaseError(f"{where}.z: expected at least 2 increasing fractions in [0, 1], "
                        f"got {z}")
    angle = number_list(None, number(-360.0, 360.0))(f"{where}.angle", value["angle"])
    if len(angle) != len(z):
        raise CaseError(f"{where}.angle: expected {len(z)} values (one per z), "
                        f"got {len(angle)}")
    return {"z": z, "angle": angle, "interpolation": string(("linear", "cubic"))(
        f"{where}.interpolation", value.get("interpolation", "linear"))}


def suggest_key(key, valid):
    near = difflib.get_close_matches(key, list(valid), n=1, cutoff=0.5)
    return f" (did you mean '{near[0]}'?)" if near else f" (valid keys: {', '.join(valid)})"
