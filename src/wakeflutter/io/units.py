"""Which length unit a field's coordinates are in: the file's own, or the option's."""

from __future__ import annotations

from ..errors import FieldError
from .gridding import LENGTH_UNITS


def length_unit_of(option, stated, where):
    """The coordinates' unit: the one the file states, or ``length_unit`` where it states
    none (or one not known here). Both known and different is an error: one of them
    would be silently ignored (``x [m]`` read as D)."""
    opt, own = str(option or "").strip(), str(stated or "").strip()
    if opt and own and opt in LENGTH_UNITS and own in LENGTH_UNITS and \
            LENGTH_UNITS[opt] != LENGTH_UNITS[own]:
        raise FieldError(f"{where}: the file states its coordinates in '{stated}' but "
                         f"length_unit = '{option}' was given; remove length_unit (the "
                         "file's unit is used) or correct the file")
    return option or stated
