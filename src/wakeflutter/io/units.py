"""Which units a field's coordinates and velocities are in: the file's own, or the option's."""

from __future__ import annotations

import math
import re

from ..errors import FieldError

#: metres per unit of the coordinates (None: already in D), by the symbols as written
LENGTH_UNITS = {"m": 1.0, "metre": 1.0, "meter": 1.0, "meters": 1.0, "metres": 1.0,
                "mm": 1e-3, "millimetre": 1e-3, "millimeter": 1e-3, "cm": 1e-2, "D": None,
                "diameter": None, "diameters": None, "1": None}
#: m s-1 per unit of the velocities (None: already φ)
SPEED_UNITS = {"m s-1": 1.0, "m/s": 1.0, "m s^-1": 1.0, "ms-1": 1.0, "m.s-1": 1.0,
               "mm/s": 1e-3, "mm s-1": 1e-3, "cm/s": 1e-2, "1": None, "": None, "-": None,
               # VTK's Tecplot reader turns '/' in a variable name into '_'
               "m_s": 1.0, "mm_s": 1e-3}
# unit names spelled out: unambiguous in any case and number (METRES, Millimeters)
_LENGTH_WORDS = {f"{prefix}{root}{plural}": symbol
                 for prefix, symbol in (("", "m"), ("milli", "mm"), ("centi", "cm"))
                 for root in ("metre", "meter") for plural in ("", "s")}
_LENGTH_WORDS.update(diameter="D", diameters="D")
_SPEED_WORDS = {f"{length} per second": f"{symbol}/s"
                for length, symbol in _LENGTH_WORDS.items() if symbol != "D"}
_LENGTH_ACCEPTED = "m, mm, cm, D (or spelled out: metre(s)/meter(s), millimetre(s), ...)"
_SPEED_ACCEPTED = "m/s, m s-1, mm/s, cm/s, 1 for φ (or metres per second, ...)"


def length_key(unit, where) -> str:
    """The key of :data:`LENGTH_UNITS` of a length unit as a file or option writes it:
    the symbols as SI writes them (m, mm, cm; D), or the unit's name in any case and
    number (Millimetres, METERS). A symbol in another case (M, MM, CM, Mm, d) is refused:
    SI symbols are case-sensitive (M is mega, m metre), so MM could be millimetres or
    megametres; an unknown unit is refused too, listing what is accepted."""
    return _unit_key(unit, where, "length", LENGTH_UNITS, _LENGTH_WORDS, _LENGTH_ACCEPTED,
                     "M is mega, m metre; MM could be millimetres or megametres; d is the "
                     "day, D the diameter")


def speed_key(unit, where) -> str:
    """The key of :data:`SPEED_UNITS` of a velocity unit (see :func:`length_key`): the
    symbols as written, or spelled out in any case (Metres per second); a symbol in another
    case (M/S, MM/S) is refused as ambiguous."""
    return _unit_key(unit, where, "velocity", SPEED_UNITS, _SPEED_WORDS, _SPEED_ACCEPTED,
                     "M is mega, m metre")


def _unit_key(unit, where, kind, symbols, words, accepted, why) -> str:
    """The symbol of ``unit``: itself when it is one of ``symbols``, the symbol of its
    words (any case, spaces collapsed) in ``words``; a symbol in another case is refused
    as ambiguous (``why``), anything else as unknown, both listing ``accepted``."""
    text = str(unit).strip()
    if text in symbols:
        return text
    spelled = " ".join(text.lower().split())
    if spelled in words:
        return words[spelled]
    if text.lower() in {k.lower() for k in symbols}:
        raise FieldError(f"{where}: {kind} unit '{unit}' is ambiguous (unit symbols are "
                         f"case-sensitive: {why}); write it as one of {accepted}")
    raise FieldError(f"{where}: unknown {kind} unit '{unit}' (expected one of {accepted})")


def length_unit_of(option, stated, where, column="x"):
    """The coordinates' unit: the one the file states (in ``column``), or ``length_unit``
    where it states none. Both given and different is an error: one of them would be
    silently ignored (``x [m]`` read as D); so is a stated unit not known here next to
    ``length_unit``, which then cannot be checked against it (``x [MM]``)."""
    opt, own = str(option or "").strip(), str(stated or "").strip()
    opt = length_key(opt, where) if opt else opt
    own = _known_length(own, where) if own else own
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
    return opt or own or option or stated


def _known_length(text, where):
    return _known(text, where, "length")


def _known(text, where, what):
    """``text`` as its table's key where it is one (spelled out in any case included); an
    ambiguous symbol (MM, M/S) is refused; an unknown unit is kept as written (the reader
    that needs it says so)."""
    table, key = (LENGTH_UNITS, length_key) if what == "length" else (SPEED_UNITS, speed_key)
    try:
        return key(text, where)
    except FieldError:
        if text.lower() in table:
            raise
        return text


def common_unit(stated, where, what):
    """The one unit the columns (or variables) in ``stated`` ({name: unit or None}) state;
    None when none states one. A column without a unit takes the others'. Two different
    units are refused rather than one column read in the other's unit: ``x [mm]; y [m]``
    would put y a thousand times too far off the axis.

    ``what`` is ``'length'`` or ``'velocity'``: spellings of the same unit (``m/s`` and
    ``m s-1``) agree."""
    table = LENGTH_UNITS if what == "length" else SPEED_UNITS
    given = {c: str(u).strip() for c, u in stated.items() if u is not None and str(u).strip()}
    # spelled-out names (millimetres, METERS) as their symbols; ambiguous ones refused
    given = {c: _known(u, f"{where} ({c})", what) for c, u in given.items()}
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


# --- the units of a spectrum table (frequency, PSD) --------------------------------------

#: the symbols a spectrum's units are built of: (scale to SI, exponents of m, s, rad);
#: a cycle (Hz = cycle/s, a revolution of rpm) is 1, a radian 1/(2π) of it
_ATOMS = {"m": (1.0, (1, 0, 0)), "cm": (1e-2, (1, 0, 0)), "mm": (1e-3, (1, 0, 0)),
          "km": (1e3, (1, 0, 0)), "s": (1.0, (0, 1, 0)), "min": (60.0, (0, 1, 0)),
          "Hz": (1.0, (0, -1, 0)), "hz": (1.0, (0, -1, 0)), "HZ": (1.0, (0, -1, 0)),
          "kHz": (1e3, (0, -1, 0)), "mHz": (1e-3, (0, -1, 0)), "rpm": (1 / 60, (0, -1, 0)),
          "rad": (1.0, (0, 0, 1)), "1": (1.0, (0, 0, 0))}
_SUPERSCRIPTS = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹", "-0123456789")
_TOKEN = re.compile(r"\s*(\*\*|[()/^*·.]|[A-Za-z]+|[-+]?\d+)")
SPECTRUM_FREQUENCY_ACCEPTED = "Hz, kHz, mHz, 1/s, rad/s, rpm"
SPECTRUM_PSD_ACCEPTED = ("m2 s-2 Hz-1 (m^2/s^2/Hz, (m/s)^2/Hz, m2/s), cm2 s-2 Hz-1, "
                         "mm2 s-2 Hz-1, or per rad/s: m2 s-2 (rad/s)-1")


def parse_unit(text: str) -> tuple[float, tuple[int, int, int]]:
    """A unit of a spectrum table as (scale to SI, exponents of m, s, rad): products by
    space, ``.``, ``*`` or ``·``; quotients by ``/`` (left to right, a product binding
    tighter: ``m2/s2 Hz`` is m2/(s2 Hz)); exponents as ``m2``, ``m^2``, ``m**2``, ``m²``,
    ``s-2``; brackets. ValueError for anything else."""
    tokens, pos, text = [], 0, text.translate(_SUPERSCRIPTS).strip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            raise ValueError(f"cannot read '{text[pos:]}'")
        tokens.append(m.group(1))
        pos = m.end()
    scale, dims, k = _quotient(tokens, 0)
    if k != len(tokens):
        raise ValueError(f"cannot read '{' '.join(tokens[k:])}'")
    return scale, dims


def _quotient(tokens, k):
    scale, dims, k = _product(tokens, k)
    while k < len(tokens) and tokens[k] == "/":
        s2, d2, k = _product(tokens, k + 1)
        scale, dims = scale / s2, tuple(a - b for a, b in zip(dims, d2, strict=True))
    return scale, dims, k


def _product(tokens, k):
    scale, dims = 1.0, (0, 0, 0)
    first = True
    while k < len(tokens) and tokens[k] not in ("/", ")"):
        if tokens[k] in ("*", "·", ".") and not first:
            k += 1
        s2, d2, k = _power(tokens, k)
        scale, dims = scale * s2, tuple(a + b for a, b in zip(dims, d2, strict=True))
        first = False
    if first:
        raise ValueError("a unit is missing")
    return scale, dims, k


def _power(tokens, k):
    if k >= len(tokens):
        raise ValueError("a unit is missing")
    t = tokens[k]
    if t == "(":
        scale, dims, k = _quotient(tokens, k + 1)
        if k >= len(tokens) or tokens[k] != ")":
            raise ValueError("a bracket is not closed")
        k += 1
    elif t in _ATOMS:
        scale, dims = _ATOMS[t]
        k += 1
    else:
        raise ValueError(f"unknown symbol '{t}'")
    if k < len(tokens) and tokens[k] in ("^", "**"):
        k += 1
    if k < len(tokens) and re.fullmatch(r"[-+]?\d+", tokens[k]) and tokens[k - 1] != "1":
        n = int(tokens[k])
        scale, dims, k = scale ** n, tuple(n * d for d in dims), k + 1
    return scale, dims, k


def spectrum_factor(unit, where: str, column: str, kind: str, error) -> float:
    """The factor turning a spectrum table's column into Hz (``kind = "frequency"``) or
    m2 s-2 Hz-1 (``kind = "psd"``), from the unit its header states (None: already
    those). A radian is 1/(2π) of a cycle: f = ω/(2π), S(f) = 2π S(ω). A unit of another
    dimension (``[1]``, ``[m/s]``) or one not read here is refused with ``error``, naming
    ``where``, ``column``, the unit and those accepted."""
    if unit is None or not str(unit).strip():
        return 1.0
    want, accepted = (((0, -1), SPECTRUM_FREQUENCY_ACCEPTED) if kind == "frequency" else
                      ((2, -1), SPECTRUM_PSD_ACCEPTED))
    try:
        scale, (length, time, angle) = parse_unit(str(unit))
    except ValueError as exc:
        raise error(f"{where}: column '{column}': unit '{unit}' not read ({exc}); expected "
                    f"one of {accepted}") from None
    if (length, time) != want or angle not in ((0, 1) if kind == "frequency" else (0, -1)):
        what = "frequency" if kind == "frequency" else "velocity spectral density"
        raise error(f"{where}: column '{column}' is in '{unit}', not a {what} unit (expected "
                    f"one of {accepted})")
    return scale * (2 * math.pi) ** (-angle)
