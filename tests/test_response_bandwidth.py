"""The buffeting quadrature resolves each speed's own input bandwidth (session 9).

At very low V0 the turbulence's bandwidth V0/L (and a span's coherence bandwidth
V0/(c Δz)) lies far below the structure's frequencies: at 1e-5 m/s the von Kármán knee
is near 1e-8 Hz, and quadrature nodes starting at 1e-4 f_n counted the variance 3×
(+194 % in RMS), while a field-spectra subspan's RMS changed by 1e-5 with the other
speeds requested (they set the default frequency_max). The reference here is
independent of the package's quadrature and spectra: scipy's adaptive ``quad`` of the
closed-form von Kármán spectra times |X(f)|², X the steady response to a unit harmonic
gust solved from the model's system matrices, (−ω²M + iωC(V) + K(V)) X = F.
"""

from __future__ import annotations

import copy
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad

from wakeflutter import build_model
from wakeflutter.response import buffeting_response

from .helpers import section_matrices
from .test_response_speed import SECTION as SPEED_SECTION
from .test_response_speed import SUBSPAN, smooth_statistics

# the Drake section of tests/test_response_speed.py, its spectrum named
SECTION = {**copy.deepcopy(SPEED_SECTION),
           "turbulence": {"spectrum": "von-karman", "intensity_u": 0.1, "intensity_v": 0.05,
                          "length_scale": 60.0}}
X, Y = 8.0, 0.5
# the constant written out: ∫₀^∞ 4 dn / (1 + a n²)^(5/6) = 1
A = (2 * math.sqrt(math.pi) * math.gamma(1 / 3) / math.gamma(5 / 6)) ** 2


def _von_karman(f, sigma, length, speed, comp):
    n = f * length / speed
    scale = sigma * sigma * length / speed
    if comp == "u":
        return scale * 4 / (1 + A * n * n) ** (5 / 6)
    return scale * 4 * (1 + 32 / 3 * A * n * n) / (1 + 4 * A * n * n) ** (11 / 6)


def _reference_rms(case, speed, f_max):
    """RMS of u, v [m]: Σ_c ∫₀^fmax S_c(f) |X_c(f)|² df by adaptive quadrature on pieces
    cut at log-spaced frequencies from 1e-4 V0/L and around each resonance."""
    m, c, k, q, b = section_matrices(build_model(case), X, Y, speed)
    t = case["turbulence"]
    sigma = {"u": t["intensity_u"] * speed, "v": t["intensity_v"] * speed}
    n = m.shape[0]
    state = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(m, k), -np.linalg.solve(m, c)]])
    lam = np.linalg.eigvals(state)
    lam = lam[lam.imag > 0]
    cuts = [0.0, *np.geomspace(1e-4 * speed / t["length_scale"], f_max, 60)]
    for f_r, s_r in zip(lam.imag / (2 * math.pi), -lam.real / (2 * math.pi), strict=True):
        cuts += list(f_r + s_r * np.array([-30, -10, -3, -1, 0, 1, 3, 10, 30]))
    cuts = np.unique(np.clip(cuts, 0.0, f_max))

    def gain(f, j, comp):
        w = 2 * math.pi * f
        force = -q * b[:, "uv".index(comp)]
        return abs(np.linalg.solve(-w * w * m + 1j * w * c + k, force)[j]) ** 2

    var = np.zeros(n)
    for j in range(n):
        for comp in "uv":
            def integrand(f, j=j, comp=comp):
                return _von_karman(f, sigma[comp], t["length_scale"], speed, comp) \
                    * gain(f, j, comp)
            var[j] += sum(quad(integrand, lo, hi, epsabs=0, epsrel=1e-12, limit=200)[0]
                          for lo, hi in zip(cuts[:-1], cuts[1:], strict=True))
    return np.sqrt(var)


@pytest.mark.parametrize("speed", [1e-5, 1e-3, 0.05, 20.0])
def test_section_rms_against_adaptive_quadrature_at_low_and_high_speeds(speed):
    # measured: 3e-11 at 1e-5 m/s (was +194 %), 1e-11 at 1e-3 (was 3e-3), 3e-12 at 0.05,
    # 1e-13 at 20 m/s; 1e-8 is the Simpson error bound the quadrature is held to
    # elsewhere (tests/test_response.py, 4× the nodes leave ~1e-8)
    ds = buffeting_response(SECTION, X, Y, [speed])
    ref = _reference_rms(build_model(SECTION).case, speed, ds.attrs["frequency_max"])
    np.testing.assert_allclose(ds["displacement_rms"].values[0], ref, rtol=1e-8)


def test_section_rms_does_not_depend_on_the_other_speeds():
    speeds = [1e-5, 1e-3, 0.05, 20.0]
    together = buffeting_response(SECTION, X, Y, speeds)["displacement_rms"].values
    for i, v in enumerate(speeds):
        alone = buffeting_response(SECTION, X, Y, [v])["displacement_rms"].values[0]
        np.testing.assert_allclose(together[i], alone, rtol=1e-12)


def test_field_subspan_rms_does_not_depend_on_the_other_speeds(tmp_path):
    # the other speeds set the default frequency_max (2 × the v′ peak at the highest
    # speed): at 1e-5 m/s the coherence bandwidth V0/(c Δz) ≈ 2e-8 Hz was not resolved
    # and the RMS moved by 1.05e-5 between fmax = 14 and 142 Hz; resolved, only the
    # quadrature error of the two node sets is left (measured < 1e-12; 1e-9 asserted)
    case = copy.deepcopy(SUBSPAN)
    case["turbulence"] = {"spectrum": "field",
                          "field": str(smooth_statistics(tmp_path / "stats.nc")),
                          "coherence_decay_u": 10.0, "coherence_decay_v": 8.0}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # the stored spectra end below f_n D / V0
        alone = buffeting_response(case, 6.0, -0.4, [1e-5])
        among = buffeting_response(case, 6.0, -0.4, [1e-5, 1e-3, 10.0])
    assert among.attrs["frequency_max"] > 5 * alone.attrs["frequency_max"]
    np.testing.assert_allclose(among["displacement_rms"].values[0],
                               alone["displacement_rms"].values[0], rtol=1e-9)
