"""Buffeting response (issue #7): spectra, the spectral method and its Monte-Carlo check.

The time-domain reference integrates the full nonlinear quasi-static forces with the
turbulence in the relative velocity (simulate.simulate_buffeting): it shares no code with
the spectral method's H(ω), force spectra or quadrature.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from wakeflutter.core import turbulence
from wakeflutter.errors import CaseError
from wakeflutter.response import buffeting_response
from wakeflutter.simulate import simulate_buffeting

SECTION = {
    "conductor": {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
                  "damping_ratios": [0.005, 0.005], "axis_angle": 10.0,
                  "drag_coefficient": 1.0},
    "field": {"model": "gaussian-wake"},
    "map": {"speed_max": 60.0},
    "turbulence": {"intensity_u": 0.03, "intensity_v": 0.03, "length_scale": 5.0},
}
X, Y = 6.0, -0.5


# --- spectra -------------------------------------------------------------------------

@settings(max_examples=25, deadline=None)
@given(sigma=st.floats(0.05, 5.0), length=st.floats(0.5, 300.0), speed=st.floats(1.0, 60.0),
       model=st.sampled_from(["von-karman", "kaimal"]), comp=st.sampled_from(["u", "v"]))
def test_spectra_integrate_to_the_variance(sigma, length, speed, model, comp):
    psd = turbulence.PSD_MODELS[model]
    scale = speed / length                   # integrate in the reduced frequency n
    val, err = quad(lambda n: psd(n * scale, sigma, length, speed, comp) * scale, 0, np.inf,
                    limit=400, epsabs=0, epsrel=1e-11)
    # quad's own error estimate is < 1e-10 relative on these algebraic tails
    assert abs(val - sigma**2) <= 1e-9 * sigma**2 + 2 * err


def test_von_karman_constant_is_esdu_70_8():
    assert abs(turbulence.VON_KARMAN_A - 70.8) < 0.03     # ESDU 85020 rounds it to 70.8


def test_synthesis_has_the_spectrum_exactly_over_one_period():
    # a single point: the variance over the period 1/Δf is Σ S(f_k) Δf whatever the phases
    n_t, dt = 4096, 0.05
    df = 1 / (n_t * dt)
    fk = df * np.arange(1, 1500)
    s = turbulence.von_karman_psd(fk, 1.3, 20.0, 10.0)
    x = turbulence.synthesize(s, df, n_t, dt, np.random.default_rng(3), members=3)
    np.testing.assert_allclose(x.var(axis=-1), np.sum(s) * df, rtol=1e-12)
    np.testing.assert_allclose(x.mean(axis=-1), 0.0, atol=1e-12)


def test_synthesis_coherence_in_expectation():
    n_t, dt = 2048, 0.05
    df = 1 / (n_t * dt)
    fk = df * np.arange(1, 400)
    s = turbulence.kaimal_psd(fk, 1.0, 10.0, 8.0)
    z = np.array([0.0, 3.0])
    coh = turbulence.davenport_coherence(fk, z[:, None] - z[None, :], 8.0, 10.0)
    x = turbulence.synthesize(s, df, n_t, dt, np.random.default_rng(5), coherence=coh,
                              members=400)
    cov = np.mean(np.sum(x[:, 0] * x[:, 1], axis=-1) / n_t)
    expected = np.sum(coh[:, 0, 1] * s) * df
    # each member's covariance is Σ_k c_k cos(θ_1k − θ_2k)-type sums: its standard error
    # over 400 members, estimated from the members themselves
    per = np.sum(x[:, 0] * x[:, 1], axis=-1) / n_t
    se = per.std(ddof=1) / math.sqrt(per.size)
    assert abs(cov - expected) < 4 * se


# --- the spectral method ---------------------------------------------------------------

def test_rms_is_finite_below_and_unbounded_at_the_critical_speed():
    ds = buffeting_response(SECTION, X, Y, speeds=[2.0, 4.0])
    vc = ds.attrs["critical_speed"]
    assert ds.attrs["instability"] == "flutter" and 5 < vc < 10
    near = vc * (1 - np.array([1e-2, 1e-3, 1e-4, 1e-5]))
    ds2 = buffeting_response(SECTION, X, Y, speeds=[*near, 1.001 * vc])
    rms = ds2["displacement_rms"].sel(component="v").values
    assert np.all(np.isfinite(rms[:-1])) and np.isnan(rms[-1])
    assert ds2["stable"].values.tolist() == [1, 1, 1, 1, 0]
    assert np.all(np.diff(rms[:-1]) > 0)
    # the aeroelastic damping vanishes linearly at V_cr and the resonant variance goes
    # as 1 / damping: RMS ∝ (V_cr − V)^(−1/2) as V → V_cr
    slope = np.diff(np.log(rms[:-1])) / np.diff(np.log(vc - near))
    # the next term of the expansion is O(V_cr − V): 1e-4 relative at the last pair
    assert abs(slope[-1] + 0.5) < 1e-3
    assert np.all(ds["displacement_rms"].values < ds2["displacement_rms"].values[0])


def test_frequency_quadrature_converges_up_to_the_critical_speed():
    vc = buffeting_response(SECTION, X, Y, speeds=[2.0]).attrs["critical_speed"]
    v = vc * (1 - np.array([0.5, 1e-2, 1e-4, 1e-6]))
    base = buffeting_response(SECTION, X, Y, speeds=v)
    finer = copy.deepcopy(SECTION)
    finer["response"] = {"frequencies": 8001}
    fine = buffeting_response(finer, X, Y, speeds=v)
    # Simpson in the peak-flattening variable converges as O(h⁴): 4× the nodes leaves
    # ~1e-8 (measured 4e-9), even at 1e-6 below the critical speed
    np.testing.assert_allclose(base["displacement_rms"].values,
                               fine["displacement_rms"].values, rtol=1e-7)
    # what the default frequency_max (4 × the highest natural frequency) leaves out: above
    # the resonances the response PSD falls as f^(−5/3 − 4), so the tail is
    # S(fmax) fmax / (14/3), and extending the range to 20 Hz adds just that
    finer["response"]["frequency_max"] = 20.0
    wide = buffeting_response(finer, X, Y, speeds=v)
    added = wide["displacement_rms"].values ** 2 - fine["displacement_rms"].values ** 2
    fmax = base.attrs["frequency_max"]
    tail = base["displacement_psd"].values[:, -1, :] * fmax / (14 / 3)
    np.testing.assert_allclose(added[:3], tail[:3], rtol=0.1)
    variance = fine["displacement_rms"].values ** 2
    assert np.all(np.abs(added) <= tail + 1e-7 * variance)
    assert np.all(tail < 1e-5 * variance)


def test_section_is_a_fully_coherent_one_mode_span_over_4_over_pi():
    # mode 1 of a taut string, φ = sin(πz/L), under a load uniform along it: the modal
    # force is (2L/π) f and the modal mass m L / 2, so the midspan response is (4/π) times
    # the response of a section with the same frequencies
    span = copy.deepcopy(SECTION)
    del span["conductor"]["frequencies"]
    span["span"] = {"length": 60.0, "tension": 28000.0, "modes": 1, "points": 24,
                    "frequency_ratio": 1.1}
    span["turbulence"].update({"coherence_decay_u": 0.0, "coherence_decay_v": 0.0})
    f1 = 0.5 / 60.0 * math.sqrt(28000.0 / 1.628)
    section = copy.deepcopy(SECTION)
    section["conductor"]["frequencies"] = [f1, 1.1 * f1]
    speeds = [1.0, 3.0, 5.0]
    r_span = buffeting_response(span, X, Y, speeds=speeds)
    r_sec = buffeting_response(section, X, Y, speeds=speeds)
    np.testing.assert_allclose(r_span["displacement_rms"].values,
                               4 / math.pi * r_sec["displacement_rms"].values, rtol=1e-9)
    # partial coherence can only lower the span's response
    partial = copy.deepcopy(span)
    partial["turbulence"].update({"coherence_decay_u": 10.0, "coherence_decay_v": 10.0})
    r_part = buffeting_response(partial, X, Y, speeds=speeds)
    assert np.all(r_part["displacement_rms"].values < r_span["displacement_rms"].values)


def test_table_spectrum_scales_with_speed():
    # a von Kármán table taken at 10 m/s, used at 4 m/s, is the von Kármán spectrum at
    # 4 m/s (fixed intensity and length scale): same RMS within the table's linear
    # interpolation error on 4000 log-spaced rows (measured ~1e-5)
    import tempfile
    from pathlib import Path

    f = np.geomspace(1e-5, 200.0, 4000)
    s_u = turbulence.von_karman_psd(f, 0.03 * 10, 5.0, 10.0, "u")
    s_v = turbulence.von_karman_psd(f, 0.03 * 10, 5.0, 10.0, "v")
    with tempfile.TemporaryDirectory() as tmp:
        table = Path(tmp) / "spectrum.csv"
        np.savetxt(table, np.column_stack([f, s_u, s_v]), delimiter=",",
                   header="frequency [Hz],psd_u [m2 s-2 Hz-1],psd_v", comments="")
        case = copy.deepcopy(SECTION)
        case["turbulence"] = {"spectrum": "table", "table": str(table), "table_speed": 10.0}
        r_table = buffeting_response(case, X, Y, speeds=[4.0])
    r_model = buffeting_response(SECTION, X, Y, speeds=[4.0])
    np.testing.assert_allclose(r_table["displacement_rms"].values,
                               r_model["displacement_rms"].values, rtol=1e-3)


def test_response_needs_turbulence():
    case = copy.deepcopy(SECTION)
    del case["turbulence"]
    with pytest.raises(CaseError, match=r"\[turbulence\]"):
        buffeting_response(case, X, Y, speeds=[3.0])


# --- Monte Carlo: the spectral RMS against nonlinear time-domain simulations -------------

def _band_budget(ds, sim, comp):
    """Variance the simulation cannot contain: below its first and above its last
    synthesised frequency (from the spectral response itself, a small correction)."""
    from scipy.integrate import trapezoid

    f = ds["frequency"].values
    s = ds["displacement_psd"].sel(component=comp).values[0]
    lo, hi = sim.attrs["frequency_band"]
    out = (f < lo) | (f > hi)
    return trapezoid(np.where(out, s, 0.0), f)


def _assert_monte_carlo_agrees(ds, sim, sharp):
    for comp in ("u", "v"):
        var_spec = float(ds["displacement_rms"].sel(component=comp)[0]) ** 2
        var_td = sim.attrs[f"variance_{comp}"]
        se = sim.attrs[f"variance_{comp}_standard_error"]
        # 4 standard errors of the ensemble mean (estimated from the members), the band
        # the synthesis leaves out, and the O(I²) = 1e-3 relative second-order force terms
        budget = 4 * se + _band_budget(ds, sim, comp) + 1e-3 * var_spec
        assert abs(var_td - var_spec) < budget, (comp, var_td, var_spec, budget)
        assert se < sharp * var_spec         # the check is sharp: a few % standard error


@pytest.mark.slow
def test_monte_carlo_matches_spectral_rms_section():
    speed = 4.0
    ds = buffeting_response(SECTION, X, Y, speeds=[speed])
    sim = simulate_buffeting(SECTION, X, Y, speed, 400.0, members=64, seed=11)
    _assert_monte_carlo_agrees(ds, sim, sharp=0.03)


@pytest.mark.slow
def test_monte_carlo_matches_spectral_rms_span_with_coherence():
    case = copy.deepcopy(SECTION)
    del case["conductor"]["frequencies"]
    case["span"] = {"length": 60.0, "tension": 28000.0, "modes": 1, "points": 8,
                    "frequency_ratio": 1.1}
    case["turbulence"] = {"intensity_u": 0.03, "intensity_v": 0.03, "length_scale": 5.0,
                          "coherence_decay_u": 10.0, "coherence_decay_v": 8.0}
    speed = 4.0
    ds = buffeting_response(case, X, Y, speeds=[speed])
    sim = simulate_buffeting(case, X, Y, speed, 300.0, members=48, seed=5)
    _assert_monte_carlo_agrees(ds, sim, sharp=0.04)


@pytest.mark.parametrize("f_max", [1e-9, 0.5, 1.6])
def test_a_frequency_max_below_the_resonances_is_refused(f_max):
    # [response] frequency_max = 1e-9 gave 7.1e-5 D of RMS at 20 m/s against 1.19 D
    # (reviewer's attack), exit 0: a range that cuts the resonances off is refused, naming
    # the key and the natural frequencies (1.0 and 1.1 Hz here: at least 1.65 Hz)
    case = copy.deepcopy(SECTION)
    case["response"] = {"frequency_max": f_max}
    with pytest.raises(CaseError, match=r"\[response\] frequency_max .*1\.1 Hz"):
        buffeting_response(case, X, Y, speeds=[20.0])


def test_a_frequency_max_above_the_resonances_still_integrates_them():
    # at 1.7 f_n (just above the limit) the RMS is within the tail's share of the
    # default's: the resonances are inside the range, what is left out is the high-frequency
    # tail, which falls as f^(-5/3 - 4) beyond them (the estimate of the test above)
    case = copy.deepcopy(SECTION)
    case["response"] = {"frequency_max": 1.7 * 1.1}
    short = buffeting_response(case, X, Y, speeds=[2.0])["displacement_rms"].values
    full = buffeting_response(SECTION, X, Y, speeds=[2.0])["displacement_rms"].values
    assert np.all(short <= full * (1 + 1e-12)) and np.all(short >= 0.9 * full)
