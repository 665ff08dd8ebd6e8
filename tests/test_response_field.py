"""Response to the wake's own fluctuations (issue #18 items 2 and 5) and a frequency
quadrature that resolves narrow input-spectrum bands.

The references are closed forms: a narrow band of v′ (and u′) of variance a²/2 at f0 is,
to second order in its width, a harmonic forcing, whose steady response is solved here
from the model's exposed system matrices, (−ω²M + iωC(V) + K(V)) X = F — not from the
code's frequency response, force spectra or quadrature.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from wakeflutter import build_model
from wakeflutter.engine import linear_system
from wakeflutter.response import buffeting_response

from .helpers import DRAKE_CONDUCTOR_TOML, section_matrices

# the Drake section and position of tests/test_response.py
from .test_response import SECTION, X, Y


def _harmonic_rms(case, x, y, speed, f0, w_amplitude):
    """RMS displacement of a section under w′(t) = Re(W e^{iωt}) [m s-1], W = (W_u, W_v):
    the load is −½ρb V0 B[:, :2] w′ (the linearised quasi-static force), the steady
    response X = (−ω²M + iωC + K)⁻¹ F, and the RMS of Re(X e^{iωt}) is |X| / √2."""
    m, c, k, q, b = section_matrices(build_model(case), x, y, speed)
    force = -q * b @ np.asarray(w_amplitude, dtype=complex)
    w = 2 * math.pi * np.atleast_1d(np.asarray(f0, dtype=float))[:, None, None]
    rhs = np.broadcast_to(force[:, None], (w.shape[0], force.size, 1))
    amp = np.linalg.solve(-w * w * m + 1j * w * c + k, rhs)[..., 0]
    out = np.abs(amp) / math.sqrt(2)
    return out if np.ndim(f0) else out[0]


# --- item 1: a narrow band of a [turbulence] table ----------------------------------------

def _box_table(path, f0, width, variance, edge=1e-7):
    """psd_v a box of ``width`` [Hz] at f0 holding ``variance`` (trapezoid of the rows,
    ramps of ``edge`` Hz included), psd_u zero."""
    lo, hi = f0 - width / 2, f0 + width / 2
    f = np.array([0.0, lo - edge, lo, hi, hi + edge, 10.0])
    height = variance / (width + edge)
    s_v = np.array([0.0, 0.0, height, height, 0.0, 0.0])
    np.savetxt(path, np.column_stack([f, 0 * f, s_v]), delimiter=",",
               header="frequency [Hz],psd_u,psd_v", comments="")


@pytest.mark.parametrize("f0, width, edge", [(3.0, 0.01, 1e-7), (0.45, 0.002, 1e-7),
                                            (1.0, 0.004, 1e-7), (3.0, 0.01, 0.005)])
def test_narrow_table_band_is_integrated_exactly(tmp_path, f0, width, edge):
    # a band of v′ of variance σ² (the table's rows linearly interpolated: a box with ramps
    # of ``edge`` Hz): the response variance is ∫ S_v(f) |X₁(f)|² df with X₁ the steady
    # response to a unit harmonic v′, solved here from the system matrices and integrated
    # by a 40001-point trapezoid over the band with nodes at the rows (|H|² is smooth on
    # its ≤ 2.5e-7 Hz steps: (h/σ)²/12 < 1e-9 even on the resonance at 1 Hz, σ = 5e-3 Hz)
    table = tmp_path / "band.csv"
    sigma = 0.1
    _box_table(table, f0, width, sigma**2, edge=edge)
    case = copy.deepcopy(SECTION)
    case["turbulence"] = {"spectrum": "table", "table": str(table), "table_speed": 4.0}
    rms = buffeting_response(case, X, Y, speeds=[4.0])["displacement_rms"].values[0]
    rows = np.loadtxt(table, delimiter=",", skiprows=1)
    fs = np.linspace(f0 - width / 2 - edge, f0 + width / 2 + edge, 40001)
    fs = np.union1d(fs, rows[(rows[:, 0] >= fs[0]) & (rows[:, 0] <= fs[-1]), 0])
    s_v = np.interp(fs, rows[:, 0], rows[:, 2])
    x1_sq = 2 * _harmonic_rms(case, X, Y, 4.0, fs, [0.0, 1.0]) ** 2
    var = np.sum(0.5 * np.diff(fs)[:, None] * (s_v[:-1, None] * x1_sq[:-1]
                                              + s_v[1:, None] * x1_sq[1:]), axis=0)
    # the quadrature has nodes at every row (measured ≤ 1e-11 relative); before the nodes
    # at the rows the four cases were off by −100 %, +76 %, +0.4 % and −100 %
    np.testing.assert_allclose(rms, np.sqrt(var), rtol=1e-9)


# --- item 4: free-stream turbulence gives the numbers it gave before ------------------------

def test_free_stream_spectra_unchanged():
    # regression guard: values computed with the code of main BEFORE the field spectra and
    # the breakpoint quadrature (model spectra keep the same nodes: equal to rounding)
    r = buffeting_response(SECTION, X, Y, speeds=[2.0, 5.0])["displacement_rms"].values
    np.testing.assert_allclose(r, [[1.2180349513556685e-04, 5.6182889085465201e-05],
                                   [9.9259093687546307e-04, 4.9838131010442803e-04]],
                               rtol=1e-12)
    kaimal = copy.deepcopy(SECTION)
    kaimal["turbulence"]["spectrum"] = "kaimal"
    r = buffeting_response(kaimal, X, Y, speeds=[3.0])["displacement_rms"].values
    np.testing.assert_allclose(r, [[0.00035286157495324, 0.00018277400481142]], rtol=1e-12)
    span = copy.deepcopy(SECTION)
    del span["conductor"]["frequencies"]
    span["span"] = {"length": 60.0, "tension": 28000.0, "modes": 2, "points": 8,
                    "frequency_ratio": 1.1}
    span["turbulence"].update({"coherence_decay_u": 10.0, "coherence_decay_v": 8.0})
    ds = buffeting_response(span, X, Y, speeds=[4.0])
    np.testing.assert_allclose(ds["displacement_rms"].values,
                               [[0.00027385080960924, 0.00013501774549473]], rtol=1e-12)
    np.testing.assert_allclose(ds["displacement_rms_along_span"].values[0, [10, 20]],
                               [[2.0162467938871813e-04, 9.8878660200320232e-05],
                                [2.7385080960924012e-04, 1.3501774549472688e-04]],
                               rtol=1e-12)


# --- items 2 and 5: the wake's own spectra ------------------------------------------------

GRID_X = np.linspace(4.0, 8.0, 9)
GRID_Y = np.linspace(-2.0, 1.0, 13)
STROUHAL = 0.2


def _band_rows(n0, width, edge):
    """Reduced frequencies of a box band at n0 and the box's profile (1 inside)."""
    lo, hi = n0 - width / 2, n0 + width / 2
    n = np.array([0.0, lo - edge, lo, hi, hi + edge, 4 * n0])
    return n, np.array([0.0, 0.0, 1.0, 1.0, 0.0, 0.0])


def _amplitudes(x, y):
    """a_u², a_v² [1] (of w′/V0) linear in x and y, and a_u ∝ a_v so that the
    cross-spectrum ∝ a_u a_v is linear too: bilinear interpolation is exact for all three."""
    av2 = 4e-4 * (1.0 - 0.1 * (x - X) + 0.2 * (y - Y))
    return 0.25 * av2, av2


def _write_statistics(path, *, phase=math.pi / 3, width=1e-6, with_phi=True,
                      drop=None, file_diameter=1.0):
    """A canonical field file whose u′, v′ are the sinusoids a_u cos(ωt),
    a_v cos(ωt + phase) at n0 = St, as box bands of relative width ``width``."""
    from wakeflutter.fields import field_from_config
    from wakeflutter.io.fields import canonical_field

    xx, yy = np.meshgrid(GRID_X, GRID_Y)
    phi = field_from_config({"model": "gaussian-wake"}).evaluate(xx.ravel(), yy.ravel())
    ds = canonical_field(GRID_X, GRID_Y, phi["phi_x"].reshape(xx.shape),
                         phi["phi_y"].reshape(xx.shape), diameter=file_diameter,
                         reference_speed=1.0)
    if not with_phi:
        ds = ds.drop_vars(["phi_x", "phi_y"])
    dn = width * STROUHAL
    n, box = _band_rows(STROUHAL, dn, 1e-3 * dn)
    box = box / (dn + 1e-3 * dn)                     # ∫ box dn = 1 (ramps included)
    au2, av2 = _amplitudes(xx, yy)
    # mean of a² cos² is a²/2; the cross-spectrum E[conj(U) V] of the two cosines is
    # a_u a_v e^{i phase} / 2 (scipy.signal.csd's convention, checked below)
    cross = np.sqrt(au2 * av2) * np.exp(1j * phase) / 2
    dims = ("reduced_frequency", "y", "x")
    ds = ds.assign_coords(reduced_frequency=("reduced_frequency", n, {"units": "1"}))
    ds["psd_u"] = (dims, box[:, None, None] * au2 / 2, {"units": "1"})
    ds["psd_v"] = (dims, box[:, None, None] * av2 / 2, {"units": "1"})
    ds["csd_uv_real"] = (dims, box[:, None, None] * cross.real, {"units": "1"})
    ds["csd_uv_imag"] = (dims, box[:, None, None] * cross.imag, {"units": "1"})
    if drop:
        ds = ds.drop_vars(drop)
    ds.to_netcdf(path)
    return path


def _field_case(tmp_path, **kw):
    path = _write_statistics(tmp_path / "stats.nc", **kw)
    case = copy.deepcopy(SECTION)
    case["turbulence"] = {"spectrum": "field", "field": str(path)}
    return case


def test_csd_convention_is_scipys():
    # the cross-spectrum stored above, E[conj(U) V] = a_u a_v e^{i phase}/2 for
    # u = a_u cos ωt, v = a_v cos(ωt + phase), is the one scipy.signal.csd(u, v) estimates
    from scipy.signal import csd

    t = np.arange(2**14) * 0.01
    f0, phase = 6.25, math.radians(60.0)             # on a bin of 256-sample segments
    u, v = 0.3 * np.cos(2 * math.pi * f0 * t), 0.5 * np.cos(2 * math.pi * f0 * t + phase)
    f, p = csd(u, v, fs=100.0, nperseg=256, window="boxcar")
    k = np.argmax(np.abs(p))
    assert f[k] == f0
    np.testing.assert_allclose(p[k] * (f[1] - f[0]), 0.3 * 0.5 * np.exp(1j * phase) / 2,
                               rtol=1e-9)


@pytest.mark.parametrize("speed", [0.1405, 0.3, 1.5])
def test_sinusoidal_wake_gives_the_harmonic_response(tmp_path, speed):
    # v′ = a_v cos(ωt + 60°), u′ = a_u cos ωt at f0 = St V0 / D (D the case's wake
    # diameter, the conductor's here; the file's own diameter 1 m is the CFD body's):
    # V0 = 0.1405 m/s puts f0 on the first resonance (1 Hz), 0.3 and 1.5 m/s above both
    case = _field_case(tmp_path)
    ds = buffeting_response(case, X, Y, speeds=[speed])
    d = SECTION["conductor"]["diameter"]
    f0 = STROUHAL * speed / d
    au2, av2 = _amplitudes(X, Y)
    w = speed * np.array([math.sqrt(au2), math.sqrt(av2) * np.exp(1j * math.radians(60.0))])
    expected = _harmonic_rms(case, X, Y, speed, f0, w)
    # the band is 1e-6 St wide: |H|² varies across it by < (δf/σ)² ~ 1e-7 even on the
    # resonance (half-width σ = ζ f = 5e-3 Hz, δf = 1.4e-7 Hz); the quadrature has nodes
    # at its edges: agreement to 1e-6
    np.testing.assert_allclose(ds["displacement_rms"].values[0], expected, rtol=1e-6)
    assert ds.attrs["turbulence_cross_spectrum"] == 1


@pytest.mark.parametrize("phase_deg", [60.0, -60.0, 150.0])
def test_the_cross_spectrum_phase_is_applied(tmp_path, phase_deg):
    # with a conjugated cross-spectrum the response to +60° would be the one to −60°. Off
    # resonance H is nearly real and the sign of the phase hardly matters; on the
    # resonance (V0 = 0.1405 m/s) v differs by 33–76 % between ±phase (measured)
    speed, phase = 0.1405, math.radians(phase_deg)
    case = _field_case(tmp_path, phase=phase)
    rms = buffeting_response(case, X, Y, speeds=[speed])["displacement_rms"].values[0]
    d = SECTION["conductor"]["diameter"]
    au2, av2 = _amplitudes(X, Y)
    w = speed * np.array([math.sqrt(au2), math.sqrt(av2) * np.exp(1j * phase)])
    expected = _harmonic_rms(case, X, Y, speed, STROUHAL * speed / d, w)
    wrong = _harmonic_rms(case, X, Y, speed, STROUHAL * speed / d, w.conj())
    np.testing.assert_allclose(rms, expected, rtol=1e-6)
    assert np.abs(wrong / expected - 1)[1] > 0.3


def test_vortex_resonance_peak_where_the_shedding_meets_a_natural_frequency(tmp_path):
    # sweeping V0, the RMS has a peak wherever St V0 / D is a damped natural frequency of
    # the aeroelastic system at that V0 (from the test's own eigenvalues of M, C(V0), K(V0))
    case = _field_case(tmp_path)
    speeds = np.linspace(0.12, 0.17, 201)
    ds = buffeting_response(case, X, Y, speeds=speeds)
    var = np.sum(ds["displacement_rms"].values ** 2, axis=1)
    model = build_model(case)
    system = linear_system(model, np.array([X]), np.array([Y])).system
    n = system.mass.shape[0]
    d = SECTION["conductor"]["diameter"]
    v_res = np.array([1.0, 1.1]) * d / STROUHAL
    for _ in range(3):                       # f_d depends (weakly) on V0 through C′, K′
        for r in range(2):
            c, k = (np.asarray(a).reshape(n, n) for a in system.at_speed(v_res[r]))
            state = np.block([[np.zeros((n, n)), np.eye(n)],
                              [-np.linalg.solve(system.mass, k),
                               -np.linalg.solve(system.mass, c)]])
            f_d = np.sort(np.abs(np.linalg.eigvals(state).imag))[::2] / (2 * math.pi)
            v_res[r] = f_d[r] * d / STROUHAL
    peaks = np.flatnonzero((var[1:-1] > var[:-2]) & (var[1:-1] > var[2:])) + 1
    top = np.sort(speeds[peaks[np.argsort(var[peaks])[-2:]]])
    step = speeds[1] - speeds[0]
    # the forcing grows as V0², which moves a peak by far less than a step (ζ = 0.005)
    np.testing.assert_allclose(top, v_res, atol=step)
    assert var.max() > 100 * var[0]


def test_span_fully_coherent_wake_is_4_over_pi_of_the_section(tmp_path):
    # mode 1 of a taut string under a uniform, fully coherent harmonic load: the midspan
    # response is (4/π) times the section's with the same frequencies (as for free-stream
    # turbulence); here the load is the wake's sinusoid, the same at every strip
    stats = _write_statistics(tmp_path / "stats.nc")
    span = copy.deepcopy(SECTION)
    del span["conductor"]["frequencies"]
    span["span"] = {"length": 60.0, "tension": 28000.0, "modes": 1, "points": 24,
                    "frequency_ratio": 1.1}
    span["turbulence"] = {"spectrum": "field", "field": str(stats),
                          "coherence_decay_u": 0.0, "coherence_decay_v": 0.0}
    f1 = 0.5 / 60.0 * math.sqrt(28000.0 / 1.628)
    section = copy.deepcopy(SECTION)
    section["conductor"]["frequencies"] = [f1, 1.1 * f1]
    section["turbulence"] = {"spectrum": "field", "field": str(stats)}
    speeds = [0.2, f1 * 0.0281 / STROUHAL, 0.5]
    r_span = buffeting_response(span, X, Y, speeds=speeds)
    r_sec = buffeting_response(section, X, Y, speeds=speeds)
    np.testing.assert_allclose(r_span["displacement_rms"].values,
                               4 / math.pi * r_sec["displacement_rms"].values, rtol=1e-8)
    # (the span's and the section's nodes differ a little: each is within 1e-9 of the
    # closed form, test_sinusoidal_wake_gives_the_harmonic_response)
    partial = copy.deepcopy(span)
    partial["turbulence"].update({"coherence_decay_u": 10.0, "coherence_decay_v": 10.0})
    r_part = buffeting_response(partial, X, Y, speeds=speeds)
    assert np.all(r_part["displacement_rms"].values < r_span["displacement_rms"].values)


def test_field_file_route_and_relative_path(tmp_path):
    # the statistics in the case's own [field] file (φ interpolated from it too), and a
    # [turbulence] field given relative to the case file
    _write_statistics(tmp_path / "wake.nc")
    text = """
""" + DRAKE_CONDUCTOR_TOML + """[field]
file = "wake.nc"
[map]
speed_max = 60.0
[turbulence]
spectrum = "field"
"""
    (tmp_path / "own.toml").write_text(text)
    (tmp_path / "other.toml").write_text(
        text.replace('file = "wake.nc"', 'model = "gaussian-wake"')
        + 'field = "wake.nc"\n')
    for name in ("own.toml", "other.toml"):
        path = tmp_path / name
        ds = buffeting_response(path, X, Y, speeds=[0.3])
        au2, av2 = _amplitudes(X, Y)
        w = 0.3 * np.array([math.sqrt(au2), math.sqrt(av2) * np.exp(1j * math.pi / 3)])
        expected = _harmonic_rms(path, X, Y, 0.3, STROUHAL * 0.3 / 0.0281, w)
        np.testing.assert_allclose(ds["displacement_rms"].values[0], expected, rtol=1e-6)
        assert ds.attrs["turbulence_spectrum"] == "field"
        assert ds.attrs["turbulence_field"].endswith("wake.nc")


def test_field_spectrum_errors(tmp_path):
    from wakeflutter.errors import CaseError, FieldError

    path = _write_statistics(tmp_path / "nostats.nc", drop=["psd_v"])
    case = copy.deepcopy(SECTION)
    case["turbulence"] = {"spectrum": "field", "field": str(path)}
    with pytest.raises(FieldError, match=r"nostats\.nc.*'psd_v' is missing"):
        buffeting_response(case, X, Y, speeds=[1.0])
    half = _write_statistics(tmp_path / "half.nc", drop=["csd_uv_imag"])
    case["turbulence"]["field"] = str(half)
    with pytest.raises(FieldError, match=r"half\.nc.*'csd_uv_real' without 'csd_uv_imag'"):
        buffeting_response(case, X, Y, speeds=[1.0])
    case = _field_case(tmp_path)
    case["map"]["speed_max"] = 60.0
    with pytest.raises(FieldError, match=r"stats\.nc: no fluctuation statistics at x = 9"):
        buffeting_response(case, 9.0, Y, speeds=[1.0])
    case = copy.deepcopy(SECTION)
    case["turbulence"] = {"spectrum": "field"}
    with pytest.raises(CaseError, match=r"needs a \[field\] file"):
        buffeting_response(case, X, Y, speeds=[1.0])
    from wakeflutter.case import load_case
    from wakeflutter.response import turbulence_spectra

    with pytest.raises(CaseError, match="varies with the position"):
        turbulence_spectra(load_case(case))


def test_without_cross_spectrum_u_and_v_are_uncorrelated(tmp_path):
    # no csd variables: the response variance is the sum of the two single-component ones
    case = _field_case(tmp_path, drop=["csd_uv_real", "csd_uv_imag"])
    speed = 0.1405
    ds = buffeting_response(case, X, Y, speeds=[speed])
    au2, av2 = _amplitudes(X, Y)
    f0 = STROUHAL * speed / 0.0281
    var = (_harmonic_rms(case, X, Y, speed, f0, [speed * math.sqrt(au2), 0]) ** 2
           + _harmonic_rms(case, X, Y, speed, f0, [0, speed * math.sqrt(av2)]) ** 2)
    np.testing.assert_allclose(ds["displacement_rms"].values[0], np.sqrt(var), rtol=1e-6)
    assert ds.attrs["turbulence_cross_spectrum"] == 0


def test_span_takes_the_statistics_along_its_rest_profile(tmp_path):
    # a span whose rest profile dips 1 D into the wake: the wake's sinusoid differs from
    # strip to strip (a_u², a_v² linear in y). Fully coherent (u′ in phase along the span),
    # the load is harmonic and the reference is assembled here strip by strip:
    # Q = Σ_p w_p Φ_pᵀ (−q V0 B_p[:, :2]) W_p with W_p the local amplitudes, X = H Q
    from wakeflutter.engine import linearise_model
    from wakeflutter.engine.span import span_system

    stats = _write_statistics(tmp_path / "stats.nc")
    span = copy.deepcopy(SECTION)
    del span["conductor"]["frequencies"]
    span["span"] = {"length": 60.0, "tension": 28000.0, "modes": 2, "points": 16,
                    "frequency_ratio": 1.1,
                    "profile": {"z": [0.0, 0.5, 1.0], "dy": [0.0, -1.0, 0.0]}}
    span["turbulence"] = {"spectrum": "field", "field": str(stats),
                          "coherence_decay_u": 0.0, "coherence_decay_v": 0.0}
    model = build_model(span)
    sp = model.span
    length = 60.0
    y_strip = Y + np.interp(sp.z / length, [0.0, 0.5, 1.0], [0.0, -1.0, 0.0])
    x_strip = np.full_like(y_strip, X)
    lin = linearise_model(model, model.field.evaluate(x_strip, y_strip), x_strip, y_strip)
    system = span_system(model, np.array([X]), np.array([Y])).system
    idx = np.asarray(model.structure.index)
    n = system.mass.shape[0]
    au2, av2 = _amplitudes(x_strip, y_strip)
    d = SECTION["conductor"]["diameter"]
    out = sp.basis_at(np.array([0.5 * length]))[0]                  # (components, n)
    for speed in (0.12, 0.25):
        w = speed * np.stack([np.sqrt(au2), np.sqrt(av2) * np.exp(1j * math.pi / 3)])
        q = 0.5 * model.density * model.conductor_diameter * speed
        load = -q * np.einsum("pik,kp->pi", lin.B[:, idx][:, :, :2], w)     # (P, d)
        force = np.einsum("p,pik,pi->k", sp.weights, sp.basis, load)
        c, k = (np.asarray(a).reshape(n, n) for a in system.at_speed(speed))
        om = 2 * math.pi * STROUHAL * speed / d
        amp = out @ np.linalg.solve(-om * om * system.mass + 1j * om * c + k, force)
        ds = buffeting_response(span, X, Y, speeds=[speed])
        # the band's width leaves < 1e-7, the quadrature 1e-9 (measured 2e-10)
        np.testing.assert_allclose(ds["displacement_rms"].values[0],
                                   np.abs(amp) / math.sqrt(2), rtol=1e-6)


def test_statistics_between_grid_nodes(tmp_path):
    # bilinear in x and y: exact for the linear a_u², a_v², a_u a_v of _amplitudes
    case = _field_case(tmp_path)
    x, y, speed = 6.2, -0.63, 0.25
    ds = buffeting_response(case, x, y, speeds=[speed])
    au2, av2 = _amplitudes(x, y)
    w = speed * np.array([math.sqrt(au2), math.sqrt(av2) * np.exp(1j * math.pi / 3)])
    expected = _harmonic_rms(case, x, y, speed, STROUHAL * speed / 0.0281, w)
    np.testing.assert_allclose(ds["displacement_rms"].values[0], expected, rtol=1e-6)


def test_turbulence_field_key_needs_the_field_spectrum():
    from wakeflutter.case import load_case
    from wakeflutter.errors import CaseError

    case = copy.deepcopy(SECTION)
    case["turbulence"]["field"] = "stats.nc"
    with pytest.raises(CaseError, match=r'field = "stats.nc" is for spectrum = "field" '
                                        r'\(found spectrum = "von-karman"\)'):
        load_case(case)


def test_default_speeds_resolve_the_vortex_resonances(tmp_path):
    # without [response] speeds, a field spectrum adds speeds around V_r = f_n D / St
    # (1.0 and 1.1 Hz here: 0.1405 and 0.15455 m/s), far below the critical speed
    case = _field_case(tmp_path)
    ds = buffeting_response(case, X, Y)
    v = ds["speed"].values
    d = SECTION["conductor"]["diameter"]
    for f_n in (1.0, 1.1):
        v_r = f_n * d / STROUHAL
        # (St is the box's first row, St (1 − 5e-7): the ± 2 % ends move by that)
        near = v[np.abs(v / v_r - 1) <= 0.02 + 1e-5]
        assert near.size == 21 and np.max(np.diff(near)) <= 0.0021 * v_r
    # the variance's largest value is at one of those (the aerodynamic terms shift the
    # resonances by < 0.2 % at these speeds)
    var = np.sum(ds["displacement_rms"].values ** 2, axis=1)
    v_peak = v[np.nanargmax(var)]
    assert min(abs(v_peak / (f * d / STROUHAL) - 1) for f in (1.0, 1.1)) < 0.003
    assert ds["speed"].size == 39 + 42


def test_force_psd_local_model():
    # (13.5) without cross-spectrum and with the same S at every strip is (13.2); with a
    # cross-spectrum the strips' 2P × 2P matrix, formed here entry by entry from the
    # Cholesky factors, is Hermitian positive semi-definite and has S_p on its diagonal
    from wakeflutter.core import response as core
    from wakeflutter.core.turbulence import davenport_coherence

    rng = np.random.default_rng(4)
    n, p, f = 3, 5, np.array([0.1, 0.7, 2.0])
    g = [rng.normal(size=(n, p)), rng.normal(size=(n, p))]
    z = np.linspace(0.0, 40.0, p)
    coh = [davenport_coherence(f, z[:, None] - z[None, :], 5.0, c) for c in (10.0, 6.0)]
    s_u, s_v = np.array([1.0, 0.5, 0.1]), np.array([2.0, 0.3, 0.05])
    mat = np.zeros((3, p, 2, 2), dtype=complex)
    mat[..., 0, 0], mat[..., 1, 1] = s_u[:, None], s_v[:, None]
    np.testing.assert_allclose(core.force_psd_local(g, mat, coh, 2.0),
                               core.force_psd(g, [s_u, s_v], coh, 2.0), rtol=1e-12)
    # random local spectra with |S_uv|² ≤ S_uu S_vv
    su = rng.uniform(0.1, 2.0, (3, p))
    sv = rng.uniform(0.1, 2.0, (3, p))
    suv = np.sqrt(su * sv) * rng.uniform(0, 1, (3, p)) * np.exp(2j * np.pi * rng.uniform(
        size=(3, p)))
    mat = np.stack([np.stack([su + 0j, suv], -1), np.stack([suv.conj(), sv + 0j], -1)], -2)
    l11 = np.sqrt(su)
    l21 = suv.conj() / l11
    l22 = np.sqrt(sv - np.abs(l21) ** 2)
    big = np.zeros((3, 2 * p, 2 * p), dtype=complex)
    for i in range(p):
        for j in range(p):
            li, lj = (np.array([[l11[:, k], 0 * l11[:, k]], [l21[:, k], l22[:, k]]])
                      .transpose(2, 0, 1) for k in (i, j))
            dc = np.zeros((3, 2, 2))
            dc[:, 0, 0], dc[:, 1, 1] = coh[0][:, i, j], coh[1][:, i, j]
            blk = li @ dc @ lj.conj().transpose(0, 2, 1)
            for a in range(2):
                for b in range(2):
                    big[:, a * p + i, b * p + j] = blk[:, a, b]
    np.testing.assert_allclose(big, big.conj().transpose(0, 2, 1), atol=1e-14)
    assert np.all(np.linalg.eigvalsh(big) > -1e-12)
    for i in range(p):
        np.testing.assert_allclose(big[:, [i, p + i]][:, :, [i, p + i]], mat[:, i],
                                   atol=1e-14)
    # and the forces are G S_w Gᵀ with G = [G_u G_v] (n, 2P)
    gg = np.concatenate(g, axis=1)
    expected = 4.0 * np.einsum("ia,fab,jb->fij", gg, big, gg)
    np.testing.assert_allclose(core.force_psd_local(g, mat, coh, 2.0), expected, rtol=1e-10,
                               atol=1e-14)


def test_natural_frequencies_above_the_stored_spectra_are_named(tmp_path):
    """Below V0 = f1 D / n_top the lowest natural frequency lies above the file's last
    reduced frequency (n_top = 4 St here): the forcing there is zero and the RMS silently
    fell (a careless user's trial: three-fold at one speed). Now a warning says so; on the
    resonance (0.1405 m/s, well inside the stored range) nothing is said."""
    import warnings

    case = _field_case(tmp_path)
    d = SECTION["conductor"]["diameter"]
    f1 = min(SECTION["conductor"]["frequencies"])
    v_limit = f1 * d / (4 * STROUHAL)
    with pytest.warns(UserWarning, match=r"lies above the stored spectra.*end at f D/V0 = 0\.8"):
        buffeting_response(case, X, Y, speeds=[0.5 * v_limit])
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        buffeting_response(case, X, Y, speeds=[0.1405])


def test_strong_wake_fluctuations_are_named(tmp_path):
    """rms(v′)/V0 = sqrt(∫ psd_v dn) = sqrt(k a_v² / 2) at (X, Y) (closed form of the
    stored box band): 0.0141 unscaled (no warning), 0.283 with the spectra ×400, above
    the 0.2 limit of the linear response (a warning naming v′ and 0.28)."""
    import warnings

    import xarray as xr

    case = _field_case(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        buffeting_response(case, X, Y, speeds=[0.3])
    path = tmp_path / "strong.nc"
    with xr.open_dataset(case["turbulence"]["field"]) as ds:
        strong = ds.load()
    for key in ("psd_u", "psd_v", "csd_uv_real", "csd_uv_imag"):
        strong[key] = strong[key] * 400.0
    strong.to_netcdf(path)
    case["turbulence"]["field"] = str(path)
    with pytest.warns(UserWarning, match=r"rms v′ ≈ 0\.28 V0 here \(over 0\.2 V0\)"):
        buffeting_response(case, X, Y, speeds=[0.3])


def test_a_map_on_the_turbulent_wake_warns_once_of_strong_fluctuations():
    """The shipped URANS wake reaches rms v′/V0 ≈ 0.46 near its axis: a response map says
    so in one warning, not one per position."""
    import warnings
    from pathlib import Path

    from wakeflutter.response_map import response_map

    wake = Path(__file__).parents[1] / "data" / "cylinder_wake_urans_re3e4.nc"
    case = {"conductor": {"diameter": 0.0281, "mass": 1.628, "frequencies": [1.0, 1.1],
                          "damping_ratios": [0.005, 0.005], "drag_coefficient": 1.0},
            "field": {"file": str(wake), "smoothing": 0.005}, "map": {"speed_max": 60.0},
            "turbulence": {"spectrum": "field"}}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        response_map(case, speeds=[5.0], x=[8.0, 9.0], y=[0.25, 0.5])
    texts = [str(w.message) for w in caught if "exceed rms 0.2 V0" in str(w.message)]
    assert len(texts) == 1
    assert not any("here (over" in str(w.message) for w in caught)
