"""The turbulent (Re = 3e4, 2-D URANS k-ω SST) cylinder wake made with OpenFOAM
(data/README.md, docs/validation.md §12), against references that are not the code's own:
the literature's Strouhal number, the run's own lift force (OpenFOAM's integration of the
wall pressure, a separate signal from the sampled velocities), the momentum theorem with
the run's drag, and Schlichting's far-wake law."""

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import wakeflutter as wf
from wakeflutter.case import BUILTIN_CASES, default_case_path, load_case
from wakeflutter.errors import CaseError
from wakeflutter.io.statistics import has_statistics, import_sequence

ROOT = Path(__file__).parents[1]
DATA = ROOT / "data" / "cylinder_wake_urans_re3e4.nc"
BUILTIN = ROOT / "src" / "wakeflutter" / "cases" / "cylinder_wake_urans_re3e4.nc"
SAMPLE = ROOT / "data" / "openfoam_cylinder_re3e4" / "series_1D.nc"


@pytest.fixture(scope="module")
def wake():
    with xr.open_dataset(DATA) as ds:
        return ds.load()


def _st(report):
    line = next(s for s in report["statistics"] if s.startswith("strouhal"))
    return float(line.split("St = ")[1].split()[0])


def test_shipped_file_is_canonical_with_statistics(wake):
    """0.2 D grid on x = 2…25, y = −4…4 D in D and V0 units, the statistics present, the
    spectra 32-bit, and the file small."""
    ds = wf.read_field(DATA)
    np.testing.assert_allclose(ds.x, np.round(np.arange(2.0, 25.001, 0.2), 9), atol=1e-9)
    np.testing.assert_allclose(ds.y, np.round(np.arange(-4.0, 4.001, 0.2), 9), atol=1e-9)
    assert ds.attrs["diameter"] == 1.0 and ds.attrs["reference_speed"] == 1.0
    assert has_statistics(wake)
    assert wake.psd_v.dtype == np.float32 and wake.phi_x.dtype == np.float64
    assert np.isfinite(wake.phi_x).all() and np.isfinite(wake.psd_v).all()
    assert DATA.stat().st_size < 4e6 and BUILTIN.stat().st_size < 1e6
    # the built-in copy is the same mean field (and halves), without the spectra
    with xr.open_dataset(BUILTIN) as b:
        for v in ("phi_x", "phi_y", "phi_x_half1", "phi_y_half2", "rms_v"):
            np.testing.assert_array_equal(b[v].values, wake[v].values)
        assert "psd_v" not in b


def test_field_info_strouhal_is_in_the_literature_band_and_the_lift_force(capsys):
    """St of v′ (``field info``) within 0.19–0.28: experiments give 0.19–0.21 at Re ≈ 3e4
    (the subcritical plateau; e.g. Williamson 1996, Norberg 2003) and 2-D URANS is known
    to over-predict it; the band is the experiments' widened upward by a third for that
    bias (a check that the run sheds at the right order, not a validation of its St: it
    gives 0.266, data/README.md). And within one Welch bin of the run's own lift-force
    Strouhal number (a separate signal: OpenFOAM's integral of the wall pressure and
    shear, sampled every time step)."""
    from wakeflutter.cli.main import main

    assert main(["field", "info", str(DATA), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    st = _st(report)
    assert 0.19 <= st <= 0.28
    with xr.open_dataset(DATA) as ds:
        df = float(ds.attrs["statistics_frequency_resolution_reduced"])
        assert abs(st - float(ds.attrs["strouhal_number_lift"])) <= df


def test_momentum_deficit_gives_the_drag_of_the_forces(wake):
    """Momentum theorem on the channel between the inlet (U∞ = 1) and a station x: with the
    slip walls (no flux, no shear), mass conservation, Bernoulli outside the wake
    (p∞ − pe = ½ρ(φe² − 1)) and the thin-shear-layer pressure inside it (p = pe − ρσv²),
    CD = 2 ∫ [φx (1 − φx) + ½ (φe² − 1) + σv² − σu²] dy, the outer flow at φe beyond the
    sampled ±4 D adding only −½(φe − 1)² per D (< 1e-3 here). Against the CD OpenFOAM
    integrates on the wall, a separate computation. Tolerance 15 %: the thin-layer pressure
    is an approximation in the vortex street (its streamwise-gradient terms), the flow
    beyond ±4 D is not exactly uniform, and the profile is integrated by a 0.2 D
    trapezoid."""
    cd = float(wake.attrs["drag_coefficient_mean"])
    y = wake.y.values
    for xs in (5.0, 10.0, 15.0, 20.0, 25.0):
        s = wake.sel(x=xs)
        p, su, sv = s.phi_x.values, s.rms_u.values, s.rms_v.values
        pe = 0.5 * (p[0] + p[-1])
        integrand = p * (1 - p) + 0.5 * (pe**2 - 1) + sv**2 - su**2
        assert 2 * np.trapezoid(integrand, y) == pytest.approx(cd, rel=0.15), xs


def test_far_wake_half_width_against_schlichting(wake):
    """Schlichting's plane far wake b½ = 0.25 √(CD D x) (the Gaussian model's default
    constants, with the run's CD) at x = 15…25 D within 25 %: the law is asymptotic
    (x ≳ 50 CD D), its virtual origin at these x is unknown by a few D (±5 D moves b by
    ±12 % at 20 D), and 2-D URANS is known to give a narrower wake."""
    import sys

    sys.path.insert(0, str(ROOT / "scripts"))
    import turbulent_wake_data as twd

    cd = float(wake.attrs["drag_coefficient_mean"])
    prof = twd.axis_profiles(wake)
    for xs in (15.0, 20.0, 25.0):
        b = prof[f"{xs:g}"]["half_width"]
        assert b == pytest.approx(0.25 * np.sqrt(cd * xs), rel=0.25), xs


def test_committed_sample_reimports_to_the_shipped_file():
    """The decimated raw series in data/ (every 5th node of the 0.2 D series: 1 D) imports
    with the documented options to the shipped mean and St at those nodes."""
    ds = import_sequence(SAMPLE, None, diameter=1.0, reference_speed=1.0,
                         segment_length=256, max_reduced_frequency=0.6)
    with xr.open_dataset(DATA) as full:
        sub = full.sel(x=ds.x, y=ds.y, method="nearest")
        np.testing.assert_allclose(ds.phi_x, sub.phi_x, rtol=0, atol=1e-6)
        np.testing.assert_allclose(ds.rms_v, sub.rms_v, rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(ds.psd_v, sub.psd_v, rtol=1e-5, atol=1e-6 * float(
            sub.psd_v.max()))


def test_builtin_cases_by_name_and_the_turbulent_map_runs(tmp_path, capsys):
    """``--builtin turbulent`` loads the shipped case; a coarse map of it runs and finds
    the unstable band; an unknown name is a one-line usage error."""
    from wakeflutter.cli.main import main

    assert BUILTIN_CASES == ("default", "turbulent")
    assert default_case_path() == default_case_path("default")
    case = load_case(default_case_path("turbulent"))
    assert case.resolve(case.data["field"]["file"]).name == BUILTIN.name
    with pytest.raises(CaseError, match="expected one of default, turbulent"):
        default_case_path("laminar")
    data = tomllib.loads(default_case_path("turbulent").read_text())
    data["field"]["file"] = str(BUILTIN)
    data["map"]["x"] = {"start": 4.0, "stop": 24.0, "num": 6}
    data["map"]["y"] = {"start": -2.0, "stop": 2.0, "num": 5}
    ds = wf.stability_map(data)
    assert ds.critical_speed.shape == (5, 6)
    assert int((ds.instability.values == 0).sum()) < ds.instability.size   # some unstable
    assert main(["map", "--builtin", "nope", "-o", str(tmp_path / "m.nc")]) == 2
    assert main(["map", "x.toml", "--builtin", "turbulent", "-o", str(tmp_path / "m.nc")]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'nope'" in err and "not both" in err
