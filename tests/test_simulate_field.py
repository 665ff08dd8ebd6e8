"""The Monte-Carlo check of the buffeting response to the wake's own fluctuations
(issue #18 item 5): ``simulate_buffeting`` with ``[turbulence] spectrum = "field"``.

The time-domain path synthesises u′, v′ from the stored auto- and cross-spectra (the
spectral representation, Cholesky factors per frequency line, random phases) and
integrates the *nonlinear* quasi-static equations; it shares no code with the spectral
path's frequency response, force spectra or quadrature. References:

- closed form: a field whose u′, v′ are one sinusoid pair (a band 1e-6 St wide) gives,
  after the transient, the steady harmonic response, solved in the test from the system
  matrices, (−ω²M + iωC + K) X = F, at the synthesis line that carries the band;
- statistics: for smooth spectra, the ensemble-mean variance against the spectral
  variance within 3 standard errors, the standard error stated from the number of
  independent averages, σ/var = 1 / √(members × T × B_s), with T the record length and
  B_s = (∫G df)² / ∫G² df the statistical bandwidth of the response spectrum G
  (Bendat & Piersol's mean-square estimate of a Gaussian record). The random-phase
  synthesis has deterministic line amplitudes, so its scatter is below the Gaussian one
  (measured 0.65–0.8 of it): the bound is conservative, and it is asserted sharp (< 3 %).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.integrate import trapezoid

from wakeflutter.response import buffeting_response
from wakeflutter.simulate import simulate_buffeting

from .test_response_field import STROUHAL, X, Y, _amplitudes, _field_case, _harmonic_rms
from .test_response_speed import SECTION as SMOOTH_SECTION
from .test_response_speed import SUBSPAN, smooth_statistics


@pytest.mark.slow
def test_sinusoidal_wake_gives_the_harmonic_response_in_the_time_domain(tmp_path):
    # u′ = a_u cos ωt, v′ = a_v cos(ωt + 60°) at f0 = St V0 / D = 2.14 Hz (above both
    # modes); the synthesis puts the band's whole variance a²/2 on the one line f_k of
    # its cell (k Δf, Δf = 1 / period of the synthesis): the response is harmonic at f_k
    case = _field_case(tmp_path)
    case["conductor"]["damping_ratios"] = [0.02, 0.02]
    speed = 0.3
    sim = simulate_buffeting(case, X, Y, speed, 60.0, members=2, seed=1)
    d = case["conductor"]["diameter"]
    df = sim.attrs["frequency_step"]
    f_line = round(STROUHAL * speed / d / df) * df
    au2, av2 = _amplitudes(X, Y)
    w = speed * np.array([math.sqrt(au2), math.sqrt(av2) * np.exp(1j * math.pi / 3)])
    expected = _harmonic_rms(case, X, Y, speed, f_line, w)
    for j, comp in enumerate(("u", "v")):
        rms = np.sqrt(sim[comp].values.var(axis=1))
        # budget 2e-3: the record is not a whole number of periods (±6e-4 in the
        # variance over 60 s), the transient left after 5 decay times (e^-5 of the free
        # response, decaying), RK4 at 19 steps per forcing period (~1e-4), the cubic
        # force terms O(I²) = 4e-4 (measured: 3e-4 to 8e-4)
        np.testing.assert_allclose(rms, expected[j], rtol=2e-3)
    assert sim.attrs["turbulence_spectrum"] == "field"


def _statistical_agreement(ds, sim, members):
    """|variance(MC) − variance(spectral)| within 3 σ, σ from B_s and T; σ sharp."""
    t = sim["time"].values
    record = t[-1] - t[0]
    f = ds["frequency"].values
    for comp in ("u", "v"):
        g = ds["displacement_psd"].sel(component=comp).values[0]
        b_s = trapezoid(g, f) ** 2 / trapezoid(g * g, f)
        var_spec = float(ds["displacement_rms"].sel(component=comp)[0]) ** 2
        sigma = var_spec / math.sqrt(members * record * b_s)
        var_mc = sim.attrs[f"variance_{comp}"]
        assert abs(var_mc - var_spec) < 3 * sigma, (comp, var_mc, var_spec, sigma)
        assert sigma < 0.03 * var_spec, (comp, sigma / var_spec)


@pytest.mark.slow
def test_monte_carlo_matches_the_spectral_rms_at_the_vortex_resonance(tmp_path):
    # smooth wake spectra: the v′ peak at St = 0.2 (width 0.1 St) meets the first mode at
    # V0 = f_1 D / St = 0.1405 m/s; u′ and v′ correlated (cross-spectrum of half the
    # coherent amplitude). Spectra scaled to rms w′/V0 = 0.5 %, where the second-order
    # force terms are ~1e-4 of the variance (at 5 % they added ~1 %: measured)
    stats = smooth_statistics(tmp_path / "wake.nc", scale=1e-2)
    case = copy.deepcopy(SMOOTH_SECTION)
    case["conductor"]["damping_ratios"] = [0.02, 0.02]
    case["turbulence"] = {"spectrum": "field", "field": str(stats)}
    case["response"] = {"frequencies": 4001}            # B_s from a fine base grid
    speed, members = 0.1405, 64
    ds = buffeting_response(case, 8.0, -0.5, speeds=[speed])
    sim = simulate_buffeting(case, 8.0, -0.5, speed, 300.0, members=members, seed=11)
    _statistical_agreement(ds, sim, members)


@pytest.mark.slow
def test_monte_carlo_matches_the_spectral_rms_along_a_span(tmp_path):
    # the same wake along a sagging subspan (8 strips, one mode): local spectra differ
    # from strip to strip, Davenport coherence 10 / 8 between them
    stats = smooth_statistics(tmp_path / "wake.nc", scale=1e-2)
    case = copy.deepcopy(SUBSPAN)
    case["conductor"]["damping_ratios"] = [0.02, 0.02]
    case["span"].update({"modes": 1, "points": 8})
    case["turbulence"] = {"spectrum": "field", "field": str(stats),
                          "coherence_decay_u": 10.0, "coherence_decay_v": 8.0}
    case["response"] = {"z": 0.5, "frequencies": 4001}
    speed, members = 0.1405, 32
    ds = buffeting_response(case, 8.0, -0.5, speeds=[speed])
    sim = simulate_buffeting(case, 8.0, -0.5, speed, 300.0, members=members, seed=5)
    _statistical_agreement(ds, sim, members)


def test_cell_variance_is_the_exact_integral_of_the_interpolated_spectrum():
    # the piecewise-linear spectrum's integral over cells, against scipy's quad of the
    # interpolant (the reduced_psd of the spectral path) on each cell
    from scipy.integrate import quad

    from wakeflutter.core.turbulence import reduced_cell_variance, reduced_psd

    n = np.array([0.05, 0.1, 0.1001, 0.3, 0.8])
    s = np.array([[2.0, 1.0], [3.0, 0.5], [0.2, 4.0], [1.0, 1.0], [0.5, 0.0]])
    speed, diameter = 3.0, 0.03
    edges = np.array([0.0, 2.0, 3.3, 3.34, 10.0, 30.0, 100.0])
    got = reduced_cell_variance(edges, speed, diameter, n, s)
    for c in range(2):
        for k in range(edges.size - 1):
            pts = [f for f in n * speed / diameter if edges[k] < f < edges[k + 1]]
            want = quad(lambda f, c=c: reduced_psd(np.array([f]), speed, diameter, n,
                                                   s[:, c])[0], edges[k], edges[k + 1],
                        points=pts or None, limit=200, epsabs=0, epsrel=1e-12)[0]
            np.testing.assert_allclose(got[k, c], want, rtol=1e-10, atol=1e-14)


def test_correlated_synthesis_has_the_cell_covariance():
    # one point, two components, over one period. u′ = Re Σ √2 l11 e^{iθ_u}: its variance
    # is exactly Σ V_uu. v′ adds l22 e^{iθ_v} to l21 e^{iθ_u}, so its variance and the
    # covariance have per line the random parts 2 l11 … of the phase difference; their
    # ensemble mean is V exactly, with the closed-form spread per line
    # var(cov_vv) = 2 |l21|² l22², var(cov_uv) = l11² l22² / 2 (θ_u − θ_v uniform)
    from wakeflutter.core.turbulence import synthesize_correlated

    n_t, dt, members = 1024, 0.01, 400
    df = 1.0 / (n_t * dt)
    rng = np.random.default_rng(2)
    k = 40
    v = np.zeros((k, 1, 2, 2), dtype=complex)
    v[:, 0, 0, 0] = np.linspace(1.0, 2.0, k)
    v[:, 0, 1, 1] = np.linspace(3.0, 0.5, k)
    v[:, 0, 1, 0] = 0.6 * np.sqrt(v[:, 0, 0, 0] * v[:, 0, 1, 1]).real * np.exp(0.7j)
    v[:, 0, 0, 1] = v[:, 0, 1, 0].conj()
    w = synthesize_correlated(v, df, n_t, dt, rng, members=members)[:, :, 0]
    cov = np.einsum("rit,rjt->rij", w, w) / n_t
    want = v.sum(axis=0)[0].real
    np.testing.assert_allclose(cov[:, 0, 0], want[0, 0], rtol=1e-10)
    l11 = np.sqrt(v[:, 0, 0, 0].real)
    l21 = v[:, 0, 1, 0] / l11
    l22 = np.sqrt(v[:, 0, 1, 1].real - np.abs(l21) ** 2)
    se_vv = math.sqrt(np.sum(2 * np.abs(l21) ** 2 * l22**2) / members)
    se_uv = math.sqrt(np.sum(l11**2 * l22**2 / 2) / members)
    assert abs(cov[:, 1, 1].mean() - want[1, 1]) < 4 * se_vv
    assert abs(cov[:, 0, 1].mean() - want[0, 1]) < 4 * se_uv
    # the lead of v′ over u′ is arg(V_vu) = 0.7 rad (the convention of the spectral path,
    # E[conj(U) V]); over 16000 line-members its mean is within 0.02 rad (±0.25 rad the
    # scatter of one at coherence 0.6: a conjugated convention gives −0.7)
    spec = np.fft.rfft(w, axis=-1)[:, :, 1:k + 1]
    cross = np.sum(spec[:, 1] * spec[:, 0].conj())
    assert abs(np.angle(cross) - 0.7) < 0.02


def test_cli_simulate_buffeting_with_field_spectra(tmp_path, capsys):
    # `wakeflutter simulate CASE --buffeting`: the same numbers as the Python API, the
    # histories written as CF netCDF; --plot and a single member are usage errors
    import xarray as xr

    from wakeflutter.case.toml import to_toml
    from wakeflutter.cli.main import main

    case = _field_case(tmp_path)
    case["conductor"]["damping_ratios"] = [0.05, 0.05]
    path = tmp_path / "case.toml"
    path.write_text(to_toml(case))
    out = tmp_path / "buffeting.nc"
    argv = ["simulate", str(path), "--x", str(X), "--y", str(Y), "--speed", "0.3",
            "--duration", "5", "--buffeting", "--members", "2", "--seed", "4"]
    assert main([*argv, "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "RMS u" in text and "RMS v" in text and "field" in text
    ref = simulate_buffeting(path, X, Y, 0.3, 5.0, members=2, seed=4)
    with xr.open_dataset(out) as ds:
        np.testing.assert_array_equal(ds["v"].values, ref["v"].values)
        assert ds.attrs["turbulence_spectrum"] == "field"
    assert main([*argv, "--plot", str(tmp_path / "p.png")]) == 2
    assert main([*argv[:-4], "--members", "1"]) == 2
    assert "--members must be at least 2" in capsys.readouterr().err
