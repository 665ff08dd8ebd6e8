"""Unit spellings of field files and options (the third attack): units spelled out
(millimetres, Meters, METRES) were unknown; symbols in another case (MM, M) are not told
apart from mega (SI symbols are case-sensitive) and are refused as ambiguous, listing what
is accepted, never mapped silently."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wakeflutter import read_field
from wakeflutter.errors import FieldError

PIV = Path(__file__).resolve().parents[1] / "data" / "piv_wake_mm.csv"
HEADER = "x [mm];y [mm];u [m/s];v [m/s]"
OPTS = {"diameter": 0.0281, "origin": (100.0, -50.0), "reference_speed": 12.0}


def _with_header(tmp_path: Path, header: str) -> Path:
    text = PIV.read_text(encoding="utf-8")
    assert HEADER in text
    out = tmp_path / "hdr.csv"
    out.write_text(text.replace(HEADER, header), encoding="utf-8")
    return out


@pytest.mark.parametrize("length, speed", [
    ("millimetres", "m/s"), ("Millimeters", "metres per second"), ("MILLIMETRE", "m s-1"),
    ("mm", "Meters per second")])
def test_spelled_out_units_in_any_case_and_number_are_read_as_their_symbol(
        tmp_path, length, speed):
    """The reference is the shipped file with the symbols mm and m/s."""
    ref = read_field(PIV, **OPTS)
    got = read_field(_with_header(tmp_path, f"x [{length}];y [{length}];u [{speed}];"
                                            f"v [{speed}]"), **OPTS)
    np.testing.assert_array_equal(got.x.values, ref.x.values)
    np.testing.assert_array_equal(got.phi_x.values, ref.phi_x.values)


def test_metres_plural_with_length_unit_m_agree(tmp_path):
    text = PIV.read_text(encoding="utf-8")
    rows = text.split("\n")
    i = next(k for k, r in enumerate(rows) if r.startswith(HEADER))
    body = []
    for r in rows[i + 1:]:
        if r.strip():
            x, y, u, v = r.split(";")
            xm, ym = (repr(float(c.replace(",", ".")) / 1000).replace(".", ",")
                      for c in (x, y))           # the file's decimal commas
            body.append(f"{xm};{ym};{u};{v}")
    src = tmp_path / "m.csv"
    src.write_text("\n".join([*rows[:i], "x [meters];y [meters];u [m/s];v [m/s]", *body]),
                   encoding="utf-8")
    ref = read_field(PIV, **OPTS)
    opts = {**OPTS, "origin": (0.1, -0.05)}
    got = read_field(src, length_unit="m", **opts)
    np.testing.assert_allclose(got.x.values, ref.x.values, rtol=1e-12)
    np.testing.assert_allclose(got.phi_x.values, ref.phi_x.values, rtol=1e-12)


@pytest.mark.parametrize("unit", ["MM", "M", "Mm", "CM"])
@pytest.mark.parametrize("option", [None, "m", "mm"])
def test_a_symbol_in_another_case_is_refused_as_ambiguous(tmp_path, unit, option):
    src = _with_header(tmp_path, f"x [{unit}];y [{unit}];u [m/s];v [m/s]")
    with pytest.raises(FieldError, match=rf"length unit '{unit}' is ambiguous .*M is mega, "
                                         r"m metre.*write it as one of m, mm, cm, D"):
        read_field(src, **({"length_unit": option} if option else {}), **OPTS)


@pytest.mark.parametrize("unit", ["M/S", "MM/S"])
def test_a_velocity_symbol_in_another_case_is_refused_as_ambiguous(tmp_path, unit):
    src = _with_header(tmp_path, f"x [mm];y [mm];u [{unit}];v [{unit}]")
    with pytest.raises(FieldError, match=rf"velocity unit '{unit}' is ambiguous"):
        read_field(src, **OPTS)


def test_a_spelled_out_length_unit_option_is_accepted(tmp_path):
    src = _with_header(tmp_path, "x;y;u [m/s];v [m/s]")
    ref = read_field(PIV, **OPTS)
    got = read_field(src, length_unit="Millimetres", **OPTS)
    np.testing.assert_array_equal(got.x.values, ref.x.values)
    with pytest.raises(FieldError, match=r"length unit 'MM' is ambiguous"):
        read_field(src, length_unit="MM", **OPTS)
