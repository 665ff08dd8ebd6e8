"""Which units a field's coordinates and velocities are in: the file's own, or the option's."""

from __future__ import annotations

from ..errors import FieldError
from .gridding import LENGTH_UNITS, SPEED_UNITS


def length_unit_of(option, stated, where, column="x"):
    """The coordinates' unit: the one the file states (in ``column``), or ``length_unit``
    where it states none. Both given and different is an error: one of them would be
    silently ignored (``x [m]`` read as D); so is a stated unit not known here next to
    ``length_unit``, which then cannot be checked against it (``x [MM]``)."""
    opt, own = str(option or "").strip(), str(stated or "").strip()
    if opt and own and own not in LENGTH_UNITS:
        raise FieldError(f"{where}: the file states its coordinates in '{stated}' ({column}), "
                         "a length unit not known here (expected m, mm, cm or D), so "
                         f"length_unit = '{option}' cannot be checked against it; correct the "
                         "unit in the file (or remove it there to use length_unit)")
    if opt and own and opt in LENGTH_UNITS and LENGTH_UNITS[opt] != LENGTH_UNITS[own]:
        raise FieldError(f"{where}: the file states its coordinates in '{stated}' but "
                         f"length_unit = '{option}' was given (the unit of {column} found in "
                         "the file); remove length_unit (the file's unit is used) or correct "
                         "the file")
    return option or stated


def common_unit(stated, where, what):
    """The one unit the columns (or variables) in ``stated`` ({name: unit or None}) state;
    None when none states one. A column without a unit takes the others'. Two different
    units are refused rather than one column read in the other's unit: ``x [mm]; y [m]``
    would put y a thousand times too far off the axis.

    ``what`` is ``'length'`` or ``'velocity'``: spellings of the same unit (``m/s`` and
    ``m s-1``) agree."""
    table = LENGTH_UNITS if what == "length" else SPEED_UNITS
    given = {c: str(u).strip() for c, u in stated.items() if u is not None and str(u).strip()}
    if not given:
        return None
    first = next(iter(given.values()))
    for unit in given.values():
        same = unit == first or (unit in table and first in table
                                 and table[unit] == table[first])
        if not same:
            found = ", ".join(f"{c} in '{u}'" for c, u in given.items())
            raise FieldError(f"{where}: different {what} units in one file ({found}); one "
                             "would be read in the other's unit: give both in the same unit")
    return first
