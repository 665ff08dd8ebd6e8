"""The units in the headers of a ``[turbulence] table`` and a coefficient table are read,
not ignored.

``frequency [kHz]``, ``[rad/s]``, ``[rpm]``, ``psd_u [cm2 s-2 Hz-1]`` and ``psd_u [1]``
all gave the RMS of ``frequency [Hz], psd_u`` (exit 0); ``cd [N]`` and ``cd [%]`` were
read as coefficients. Now the units that say the same thing in other words are converted
and the others refused, naming the file, the column, the unit and those accepted.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from wakeflutter.core import turbulence
from wakeflutter.errors import CoefficientError, DataError
from wakeflutter.io.coefficients import read_coefficients
from wakeflutter.io.spectra import read_turbulence_table
from wakeflutter.response import buffeting_response

# the Drake section and position of tests/test_response.py
from .test_response import SECTION, X, Y

F = np.geomspace(1e-5, 200.0, 4000)                          # [Hz]
S_U = turbulence.von_karman_psd(F, 0.03 * 10, 5.0, 10.0, "u")  # [m2 s-2 Hz-1]
S_V = turbulence.von_karman_psd(F, 0.03 * 10, 5.0, 10.0, "v")


def _write(path, header, f, su, sv):
    np.savetxt(path, np.column_stack([f, su, sv]), delimiter=",", header=header,
               comments="", fmt="%.17g")
    return path


def _rms(tmp_path, header, f, su, sv):
    case = copy.deepcopy(SECTION)
    table = _write(tmp_path / "spectrum.csv", header, f, su, sv)
    case["turbulence"] = {"spectrum": "table", "table": str(table), "table_speed": 10.0}
    return buffeting_response(case, X, Y, speeds=[4.0])["displacement_rms"].values


def test_a_spectrum_in_rad_per_s_gives_the_rms_of_the_same_spectrum_in_hz(tmp_path):
    """The same spectrum converted by hand (ω = 2π f, S(ω) = S(f) / (2π)): the RMS of
    the von Kármán model it samples (tolerance 1e-3: the table's interpolation, as for
    the Hz table in test_response), and that of the Hz table to rounding (1e-9)."""
    hz = _rms(tmp_path, "frequency [Hz],psd_u [m2 s-2 Hz-1],psd_v [m2 s-2 Hz-1]",
              F, S_U, S_V)
    w = 2 * math.pi * F
    rad = _rms(tmp_path, "frequency [rad/s],psd_u [m2 s-2 (rad/s)-1],"
               "psd_v [m^2/s^2/(rad/s)]", w, S_U / (2 * math.pi), S_V / (2 * math.pi))
    model = buffeting_response(SECTION, X, Y, speeds=[4.0])["displacement_rms"].values
    np.testing.assert_allclose(rad, model, rtol=1e-3)
    np.testing.assert_allclose(rad, hz, rtol=1e-9)
    # without the conversion the variance would be 2π off: sqrt(2π) = 2.5 in the RMS
    assert not np.allclose(rad, hz * math.sqrt(2 * math.pi), rtol=0.1)


@pytest.mark.parametrize("header, f_scale, s_scale", [
    ("frequency [kHz],psd_u [m2 s-2 kHz-1],psd_v [m2 s-2 kHz-1]", 1e-3, 1e3),
    ("frequency [Hz],psd_u [cm2 s-2 Hz-1],psd_v [(cm/s)^2/Hz]", 1.0, 1e4),
    ("frequency [rpm],psd_u [m2 s-2 Hz-1],psd_v [m2/s]", 60.0, 1.0),
    ("f [1/s],psd_u [mm2 s-2 Hz-1],psd_v [mm²/s²/Hz]", 1.0, 1e6),
])
def test_other_units_of_the_same_dimension_are_converted(tmp_path, header, f_scale,
                                                          s_scale):
    """Numbers written in kHz (f / 1000, S per kHz: S · 1000), cm2 (S · 10^4), rpm
    (f · 60) or mm2: read back as the Hz, m2 s-2 Hz-1 spectrum (rounding of %.17g)."""
    data, meta = read_turbulence_table(_write(tmp_path / "t.csv", header, F * f_scale,
                                              S_U * s_scale, S_V * s_scale))
    np.testing.assert_allclose(data["frequency"], F, rtol=1e-14)
    np.testing.assert_allclose(data["psd_u"], S_U, rtol=1e-14)
    np.testing.assert_allclose(data["psd_v"], S_V, rtol=1e-14)


@pytest.mark.parametrize("header, expect", [
    ("frequency [1],psd_u,psd_v", ["'frequency [1]'", "'1'", "rad/s"]),
    ("frequency [m/s],psd_u,psd_v", ["not a frequency unit", "Hz, kHz"]),
    ("frequency [Hz],psd_u [1],psd_v [1]", ["'psd_u [1]'", "m2 s-2 Hz-1"]),
    ("frequency [Hz],psd_u [m2 s-2],psd_v", ["'psd_u [m2 s-2]'", "spectral density"]),
    ("frequency [Hz],psd_u [m2 s-2 Hz-1],psd_v [furlong]", ["psd_v", "furlong"]),
    ("frequency [MHz],psd_u,psd_v", ["MHz", "Hz, kHz"]),
    # a spectrum without a unit over rad/s: per Hz or per rad/s cannot be told (2π)
    ("frequency [rad/s],psd_u,psd_v", ["'psd_u' states no unit", "per rad/s"]),
    ("frequency [kHz],psd_u,psd_v", ["'psd_u' states no unit", "per kHz"]),
    ("frequency,psd_u [m2 s-2 (rad/s)-1],psd_v", ["per radian", "states no unit"]),
])
def test_units_of_another_dimension_or_unknown_are_refused(tmp_path, header, expect):
    path = _write(tmp_path / "t.csv", header, F[:50], S_U[:50], S_V[:50])
    with pytest.raises(DataError) as info:
        read_turbulence_table(path)
    assert str(path) in str(info.value)
    for text in expect:
        assert text in str(info.value)


def _coefficients(path, header):
    a = np.arange(-12.0, 12.25, 0.25)
    np.savetxt(path, np.column_stack([a, 1.2 + 0.01 * a**2, -0.07 * a, 0 * a]),
               delimiter=",", header=header, comments="")
    return path


@pytest.mark.parametrize("header, column", [
    ("alpha [deg],cd [N],cl [N],cm [N m]", "cd [N]"),
    ("alpha [deg],cd [%],cl,cm", "cd [%]"),
    ("alpha [deg],cd,cl [N/m],cm", "cl [N/m]"),
    ("alpha [deg],cd,cl,cm [N m]", "cm [N m]"),
])
def test_a_coefficient_column_with_a_unit_is_refused(tmp_path, header, column):
    path = _coefficients(tmp_path / "c.csv", header)
    with pytest.raises(CoefficientError, match="dimensionless") as info:
        read_coefficients(path)
    assert str(path) in str(info.value) and f"'{column}'" in str(info.value)


def test_dimensionless_coefficient_units_and_the_angle_are_read(tmp_path):
    table = read_coefficients(_coefficients(tmp_path / "c.csv",
                                            "alpha [deg],cd [1],cl [-],cm"))
    np.testing.assert_allclose(table.alpha[[0, -1]], np.radians([-12.0, 12.0]), rtol=1e-15)
    np.testing.assert_allclose(table.cd[0], 1.2 + 0.01 * 144, rtol=1e-15)


def test_an_angle_unit_option_that_contradicts_the_header_is_refused(tmp_path):
    path = _coefficients(tmp_path / "c.csv", "alpha [deg],cd,cl,cm")
    with pytest.raises(CoefficientError, match=r"states 'deg' but angle_unit = 'rad'"):
        read_coefficients(path, angle_unit="rad")
    assert read_coefficients(path, angle_unit="degrees").alpha[0] == pytest.approx(
        math.radians(-12.0), rel=1e-15)
