"""Coefficient tables: CD, CL (and CM) against angle, from balance tests.

CSV (or whitespace) text with an angle column and ``cd``, ``cl`` and optionally ``cm``
columns; headers are case-insensitive and may carry units in brackets
(``alpha [deg]``, ``angle (rad)``). The angle is in degrees unless the header or the
``angle_unit`` option says radians (both, disagreeing: refused); a coefficient column
may state no unit, ``[1]`` or ``[-]`` (``cd [N]``, ``cd [%]`` are refused).
``frame = "body"`` tables hold body-axis force coefficients (``cx``, ``cy`` columns are
accepted as well) and are converted to wind axes through α. Rows may come in any order;
duplicated angles are averaged with a warning; a table spanning the full circle is
treated as periodic.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from ..core.sections import Tabulated, wind_to_body
from ..errors import CoefficientError
from .atomic import atomic_path
from .names import split_unit
from .tables import read_table

ANGLE_NAMES = ("alpha", "angle", "aoa", "angle_of_attack", "a", "theta", "beta")
CD_NAMES = ("cd", "c_d", "drag", "drag_coefficient")
CL_NAMES = ("cl", "c_l", "lift", "lift_coefficient")
CM_NAMES = ("cm", "c_m", "moment", "moment_coefficient")
CX_NAMES = ("cx", "c_x", "cfx")
CY_NAMES = ("cy", "c_y", "cfy")
MIN_ANGLES = 4


def read_coefficients(path, *, frame=None, angle_unit=None, extrapolate=False,
                      smoothing=None) -> Tabulated:
    """Read a coefficient table into a :class:`~wakeflutter.sections.Tabulated` section.

    Parameters
    ----------
    path : str or Path
        CSV or whitespace-separated text.
    frame : {"wind", "body"}, optional
        Axes of the tabulated forces; default: "body" if the table has ``cx``/``cy``
        columns and no ``cd``/``cl``, else "wind".
    angle_unit : {"deg", "rad"}, optional
        Overrides the header's unit (default degrees).
    extrapolate : bool
        Allow queries outside the tabulated range (default: an error naming the range).
    smoothing : float, optional
        Smoothing parameter λ of :func:`scipy.interpolate.make_smoothing_spline` for
        noisy tables (None: the interpolating cubic spline).

    Returns
    -------
    Tabulated
    """
    path = Path(path)
    where = str(path)
    known = {n.replace("_", "") for n in (*ANGLE_NAMES, *CD_NAMES, *CL_NAMES, *CM_NAMES,
                                           *CX_NAMES, *CY_NAMES)}
    table = read_table(path, "coefficient table", known=known, error=CoefficientError)
    columns = {}
    for col in table.columns:
        name, unit = split_unit(str(col))
        columns[name.lower()] = (col, unit)

    def find(names):
        return next((n for n in names if n in columns), None)

    an = find(ANGLE_NAMES)
    if an is None:
        raise CoefficientError(f"{where}: no angle column (expected one of "
                               f"{', '.join(ANGLE_NAMES)}); columns found: "
                               f"{', '.join(map(str, table.columns))}")
    stated = columns[an][1]
    if angle_unit and stated and _angle_factor(angle_unit, where, "angle_unit") != \
            _angle_factor(stated, where, str(columns[an][0])):
        raise CoefficientError(f"{where}: the angle column '{columns[an][0]}' states "
                               f"'{stated}' but angle_unit = '{angle_unit}' was given; remove "
                               "angle_unit (the header's unit is used) or correct the header")
    factor = _angle_factor(angle_unit or stated or "deg", where, str(columns[an][0]))
    alpha = table.numeric(columns[an][0]) * factor
    suspect = None
    if angle_unit is None and not columns[an][1]:
        suspect = _refuse_radians_as_degrees(where, str(columns[an][0]), alpha / factor)
    wind = find(CD_NAMES), find(CL_NAMES)
    body = find(CX_NAMES), find(CY_NAMES)
    if frame is None:
        frame = "body" if (wind[0] is None and body[0] is not None) else "wind"
    if frame not in ("wind", "body"):
        raise CoefficientError(f"{where}: frame must be 'wind' or 'body', got {frame!r}")
    first, second = (wind if frame == "wind" or wind[0] is not None else body)
    if first is None or second is None:
        raise CoefficientError(f"{where}: need drag and lift columns (cd, cl; or cx, cy for "
                               f"body axes); columns found: {', '.join(map(str, table.columns))}")
    for name in (first, second, find(CM_NAMES)):
        if name is not None:
            _dimensionless(where, *columns[name])
    c1 = table.numeric(columns[first][0])
    c2 = table.numeric(columns[second][0])
    mn = find(CM_NAMES)
    cm = (table.numeric(columns[mn][0]) if mn
          else np.zeros_like(alpha))
    for name, arr in (("angle", alpha), (first, c1), (second, c2), ("cm", cm)):
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise CoefficientError(f"{where}: data row {i + 1}: {name} is missing or not finite")
    order = np.argsort(alpha, kind="stable")
    alpha, c1, c2, cm = alpha[order], c1[order], c2[order], cm[order]
    alpha, (c1, c2, cm), n_dup = _average_duplicates(alpha, (c1, c2, cm))
    if n_dup:
        warnings.warn(f"{where}: {n_dup} duplicated angle(s) averaged", stacklevel=2)
    if alpha.size < MIN_ANGLES:
        raise CoefficientError(f"{where}: {alpha.size} distinct angle(s); a cubic spline with "
                               f"its derivative needs at least {MIN_ANGLES}")
    if frame == "body":
        # body-axis (Cx, Cy) -> wind axes: CD = Cx cos α − Cy sin α, CL = Cx sin α + Cy cos α
        cd = c1 * np.cos(alpha) - c2 * np.sin(alpha)
        cl = c1 * np.sin(alpha) + c2 * np.cos(alpha)
    else:
        cd, cl = c1, c2
    nonpos = cd <= 0
    if nonpos.any():
        i = int(np.flatnonzero(nonpos)[0])
        raise CoefficientError(f"{where}: drag coefficient must be > 0; at angle "
                               f"{math.degrees(alpha[i]):.4g} deg it is {cd[i]:.4g} "
                               f"({int(nonpos.sum())} such row(s))")
    span = alpha[-1] - alpha[0]
    periodic = False
    if span >= 2 * math.pi - 1e-9:
        # a full circle: drop a closing row equal to the first (α0 + 360°)
        if abs(span - 2 * math.pi) < 1e-9:
            if not (np.isclose(cd[0], cd[-1]) and np.isclose(cl[0], cl[-1])
                    and np.isclose(cm[0], cm[-1])):
                raise CoefficientError(f"{where}: the rows at {math.degrees(alpha[0]):g} and "
                                       f"{math.degrees(alpha[-1]):g} deg are the same angle "
                                       "but have different coefficients")
            alpha, cd, cl, cm = alpha[:-1], cd[:-1], cl[:-1], cm[:-1]
            periodic = True
        else:
            raise CoefficientError(f"{where}: the angles span {math.degrees(span):.4g} deg, "
                                   "more than a full circle")
    elif _is_periodic_grid(alpha):
        periodic = True
    if suspect:                # a table otherwise accepted: one warning, not before an error
        warnings.warn(suspect, stacklevel=2)
    return Tabulated(alpha=alpha, cd=cd, cl=cl, cm=cm, periodic=periodic,
                     extrapolate=extrapolate, source=where, smoothing=smoothing)


#: the units a coefficient column may state: it is a number (CD = F / (q D))
DIMENSIONLESS = ("1", "-", "")


def _angle_factor(unit: str, where: str, column: str) -> float:
    """Radians per unit of an angle: deg (degree(s), °) or rad (radian(s))."""
    text = str(unit).strip().lower()
    if text in ("deg", "degree", "degrees", "°"):
        return math.pi / 180
    if text in ("rad", "radian", "radians"):
        return 1.0
    raise CoefficientError(f"{where}: unknown angle unit '{unit}' ({column}); expected deg "
                           "or rad")


def _dimensionless(where: str, column: str, unit) -> None:
    """A force or moment coefficient column whose header states a unit other than 1:
    refused (``cd [N]`` is a force, ``cd [%]`` a hundredth; neither is read as CD)."""
    if unit is not None and str(unit).strip() not in DIMENSIONLESS:
        raise CoefficientError(f"{where}: column '{column}' states the unit '{unit}', but a "
                               "force or moment coefficient is dimensionless (a force "
                               "divided by q D, a moment by q D²): expected no unit, [1] or "
                               "[-]; give the coefficients, not forces or percentages")


#: a unit-less angle column whose |α| never exceeds this is refused as ambiguous: π/2 rad
#: (a section's usual table in radians) or a balance test within ±1.57 degrees
AMBIGUOUS_ANGLE_BOUND = math.pi / 2 * (1 + 1e-3)
#: ... and one within ±2π (≈ ±6.28) is read in degrees with a warning
SUSPECT_ANGLE_BOUND = 2 * math.pi * (1 + 1e-3)


def _refuse_radians_as_degrees(where: str, column: str, raw) -> str | None:
    """A column without a unit is in degrees; one spanning π/2, π or 2π "degrees" is a
    table in radians read 57 times too fine (a silently wrong section): refused. So is one
    whose |α| never exceeds π/2 (radians or a ±1.6° table: ambiguous); within ±2π it is
    read in degrees with a warning (returned here, given once the table is read)."""
    finite = raw[np.isfinite(raw)]
    if finite.size < 2:
        return None
    span = float(np.ptp(finite))
    fix = "name the unit in its header ('alpha [rad]' or 'alpha [deg]')"
    for name, ref in (("pi/2", math.pi / 2), ("pi", math.pi), ("2 pi", 2 * math.pi)):
        if abs(span - ref) <= 1e-3 * ref:
            raise CoefficientError(
                f"{where}: the angle column '{column}' has no unit and spans {span:.6g}, "
                f"{name}: radians? A column without a unit is read in degrees; {fix}")
    largest = float(np.abs(finite).max())
    if largest <= AMBIGUOUS_ANGLE_BOUND:
        raise CoefficientError(
            f"{where}: the angle column '{column}' has no unit and |angle| <= {largest:.6g} "
            "(never beyond pi/2): radians or a table within ±1.6 degrees? "
            f"The unit cannot be told from the numbers; {fix}")
    if largest <= SUSPECT_ANGLE_BOUND:
        return (f"{where}: the angle column '{column}' has no unit and |angle| <= "
                f"{largest:.6g} (within 2 pi): read in degrees; if these are radians, {fix}")
    return None


def _is_periodic_grid(alpha) -> bool:
    """A uniform grid that closes the circle with one more step (e.g. 0, 10, …, 350 deg)."""
    d = np.diff(alpha)
    return bool(alpha.size > 8 and np.allclose(d, d[0], rtol=1e-6)
                and abs(alpha[-1] + d[0] - alpha[0] - 2 * math.pi) < 1e-6)


def _average_duplicates(alpha, arrays):
    keys = np.round(alpha, 12)
    uniq, inv, counts = np.unique(keys, return_inverse=True, return_counts=True)
    n_dup = int((counts > 1).sum())
    if not n_dup:
        return alpha, arrays, 0
    out = []
    for a in arrays:
        s = np.zeros(uniq.size)
        np.add.at(s, inv, a)
        out.append(s / counts)
    a_mean = np.zeros(uniq.size)
    np.add.at(a_mean, inv, alpha)
    return a_mean / counts, tuple(out), n_dup


def write_coefficients(path, alpha_deg, cd, cl, cm=None, frame="wind") -> None:
    """Write a coefficient table (degrees) in the format :func:`read_coefficients` reads."""
    alpha_deg = np.asarray(alpha_deg, dtype=float)
    a = np.radians(alpha_deg)
    cols = [alpha_deg]
    if frame == "body":
        cx, cy = wind_to_body(np.asarray(cd), np.asarray(cl), a)
        header, cols = "alpha [deg],cx,cy", [alpha_deg, cx, cy]
    else:
        header, cols = "alpha [deg],cd,cl", [alpha_deg, np.asarray(cd), np.asarray(cl)]
    if cm is not None:
        header += ",cm"
        cols.append(np.asarray(cm))
    with atomic_path(path) as tmp:
        np.savetxt(tmp, np.column_stack(cols), delimiter=",", header=header, comments="",
                   fmt="%.17g")


