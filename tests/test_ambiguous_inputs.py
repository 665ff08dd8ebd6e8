"""Inputs whose meaning could not be told and were read one way silently (the third
attack): a coefficient table in radians without a unit spanning less than π/2 was read in
degrees (a 2.147 m/s divergence instead of the 2.726 m/s flutter)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from wakeflutter.errors import CoefficientError
from wakeflutter.io.coefficients import read_coefficients


def _table(path: Path, angles, header: str) -> Path:
    a = np.asarray(angles, dtype=float)
    np.savetxt(path, np.column_stack([a, 1.2 + 0 * a, -0.8 * a]), delimiter=",",
               header=f"{header},cd,cl", comments="")
    return path


def test_a_unit_less_table_within_half_pi_is_refused_asking_for_the_unit(tmp_path):
    rad = np.linspace(-0.6, 0.6, 25)              # radians spanning 1.2 < pi/2
    with pytest.raises(CoefficientError, match=r"'alpha' has no unit and \|angle\| <= 0\.6 "
                                               r".*name the unit in its header"):
        read_coefficients(_table(tmp_path / "u.csv", rad, "alpha"))
    # the unit named either way reads as said: radians, or a ±0.6 degree balance test
    named = read_coefficients(_table(tmp_path / "r.csv", rad, "alpha [rad]"))
    np.testing.assert_allclose(named.alpha, rad, rtol=0, atol=1e-15)
    deg = read_coefficients(_table(tmp_path / "d.csv", rad, "alpha [deg]"))
    np.testing.assert_allclose(deg.alpha, np.radians(rad), rtol=1e-15)
    assert read_coefficients(tmp_path / "u.csv", angle_unit="rad").alpha[0] == -0.6


def test_a_unit_less_table_within_two_pi_is_read_in_degrees_with_a_warning(tmp_path):
    small = np.linspace(-5.0, 5.0, 21)            # a ±5 degree test, or radians?
    with pytest.warns(UserWarning, match=r"no unit and \|angle\| <= 5 .*read in degrees"):
        got = read_coefficients(_table(tmp_path / "s.csv", small, "alpha"))
    np.testing.assert_allclose(got.alpha, np.radians(small), rtol=1e-15)


def test_a_unit_less_table_beyond_two_pi_is_degrees_as_before(tmp_path, recwarn):
    wide = np.linspace(-20.0, 20.0, 41)
    got = read_coefficients(_table(tmp_path / "w.csv", wide, "alpha"))
    np.testing.assert_allclose(got.alpha, np.radians(wide), rtol=1e-15)
    assert not [w for w in recwarn if "no unit" in str(w.message)]
    assert math.isclose(got.range_rad[1], math.radians(20.0), rel_tol=1e-15)
