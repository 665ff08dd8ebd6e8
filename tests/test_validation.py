"""The numbers behind docs/validation.md, computed by the same functions that draw its
figures (scripts/validation.py)."""

import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "scripts"))
import validation as v  # noqa: E402
from wakeflutter.core import stability  # noqa: E402


def test_flow_b_figure():
    rows = v.figure_flow_b(n=20)
    np.testing.assert_allclose(rows[:, 1], rows[:, 0], rtol=1e-9)


def test_parkinson_smith_figure():
    ps = v.figure_parkinson_smith(np.array([0.002, 0.01]))
    np.testing.assert_allclose(ps[:, 2], ps[:, 1], rtol=1e-6)


def test_tilt_and_ratio_figure():
    ds, frac, vmin = v.figure("tilt_and_ratio")
    # no flutter of this kind with equal frequencies (any tilt; untilted in particular)
    assert float(frac.sel(frequency_ratio=1.0).max()) == 0.0
    # strong dependence on tilt: at f2/f1 = 1.1 tilting by 10° multiplies the unstable area
    assert float(frac.sel(axis_angle=10.0, frequency_ratio=1.1)) > \
        5 * float(frac.sel(axis_angle=0.0, frequency_ratio=1.1))
    # mirror symmetry: ±γ give the same fraction on a map symmetric in y
    np.testing.assert_allclose(frac.sel(axis_angle=-20.0), frac.sel(axis_angle=20.0))


def test_damping_figure():
    _, vmin = v.figure("damping")
    assert np.all(np.diff(vmin.values) > 0)


def test_routes_figure(tmp_path):
    vel, force = v.figure("routes")
    both = np.isfinite(vel.critical_speed) & np.isfinite(force.critical_speed)
    assert (vel.instability == force.instability).mean() > 0.99
    rel = np.abs(force.critical_speed - vel.critical_speed) / vel.critical_speed
    # the force data are gridded at 0.05 D and interpolated: agreement within 1 %
    assert float(rel.where(both).median()) < 1e-3
    assert float(rel.where(both).quantile(0.95)) < 1e-2


def test_cfd_vs_gaussian_figure():
    _, prof, mprof, fit = v.figure("cfd_vs_gaussian")
    assert 0.3 < fit[0] < 2.0
    for xs in prof:                                   # same deficit within 0.07 on the axis
        c = len(prof[xs]) // 2
        assert abs(prof[xs][c] - mprof[xs][c]) < 0.07


@pytest.mark.slow
def test_time_domain_figure():
    vc, sims = v.figure("time_domain")
    for f, lin, meas, _ in sims:
        assert (lin < 0) == (f < 1)
        assert meas == pytest.approx(lin, rel=0.02)


@pytest.mark.slow
def test_time_domain_agreement_is_quoted_as_a_bound():
    # docs/validation.md §6 quotes "below 1e-4": the envelope fit's sampling noise is ~1e-5
    assert v.number("time_domain.max_rel") < 1e-4


def test_default_map_figure():
    ds = v.figure("default_map")
    kinds = ds.instability.values
    assert (kinds == stability.FLUTTER).any()
    # with the 10° tilt the low-speed flutter band is on the y < 0 side of the wake: the
    # lowest flutter speed there is under half the lowest on the y > 0 side (where the
    # CFD mean's residual shedding pattern gives scattered high-speed patches)
    vc = ds.critical_speed.where(ds.instability == stability.FLUTTER)
    low_neg = float(vc.where(ds.y < 0).min())
    low_pos = float(vc.where(ds.y > 0).min())
    assert low_neg < 0.5 * low_pos


def test_span_convergence_figure():
    by_modes, by_points = v.figure("span_convergence")
    ref_m = by_modes[9]
    assert abs(by_modes[1] - ref_m) / ref_m > 5e-7          # the coupling is visible
    assert abs(by_modes[7] - ref_m) / ref_m < 1e-9
    assert abs(by_points[12] - by_points[48]) / by_points[48] < 1e-11


@pytest.mark.slow
def test_subspan_map_figure():
    span, section = v.figure("subspan_map")
    unstable = np.isin(span.instability.values, (1, 2))
    assert 0.25 < unstable.mean() < 0.4
    assert (span["mode"].values[unstable] == 1).all()
    a, b = span.critical_speed.values, section.critical_speed.values
    both = np.isfinite(a) & np.isfinite(b)
    ratio = a[both] / b[both]
    assert 0.95 < np.median(ratio) < 1.0
    assert ratio.min() < 0.85 and ratio.max() > 1.15     # a section is not a subspan


@pytest.mark.slow
def test_slanted_span_figure():
    maps = v.figure("slanted_span")
    five = maps[5]
    unstable = np.isin(five.instability.values, (1, 2))
    higher = five["mode"].values >= 2
    assert higher.sum() > 0.1 * unstable.sum()
    a, b = maps[3].critical_speed.values, five.critical_speed.values
    both = np.isfinite(a) & np.isfinite(b)
    rel = np.abs(a[both] / b[both] - 1)
    assert np.median(rel) < 1e-3 and rel.max() < 0.1


@pytest.mark.slow
def test_sagged_subspan_figure():
    ds = v.figure("sagged_subspan")
    f = ds.attrs["span_natural_frequencies"]
    assert 1.05 < f[3] / f[0] < 1.07                     # the sag stiffens mode 1 ...
    assert f[4] == pytest.approx(f[1], rel=1e-14)          # ... and not mode 2
    unstable = np.isin(ds.instability.values, (1, 2))
    assert 0.25 < unstable.mean() < 0.35
    # closer frequencies than the assumed f2/f1 = 1.1: a lower lowest critical speed
    assert float(ds.critical_speed.min()) < 5.0


# --- every number docs/validation.md quotes is the code's -------------------------------

ROOT = Path(__file__).parents[1]
DOCS = [ROOT / "docs" / "validation.md", ROOT / "README.md", ROOT / "docs" / "theory.md"]
QUOTED = re.compile(r"([−-]?\d+(?:\.\d+)?(?:e[−-]?\d+)?)<!--n:([\w.@-]+)-->")


def quoted_numbers(text: str):
    """(quoted string, key) pairs of the numbers marked ``NUMBER<!--n:key-->``."""
    return QUOTED.findall(text)


def half_unit(quoted: str) -> float:
    """Half a unit in the last quoted digit: the rounding a correct quote can carry."""
    mant, _, exp = quoted.replace("−", "-").partition("e")
    decimals = len(mant.partition(".")[2])
    return 0.5 * 10.0 ** (-decimals + (int(exp) if exp else 0))


def test_quote_parser_reads_marks():
    found = quoted_numbers("at 8.64<!--n:a.b--> m/s, −0.0333<!--n:c--> s⁻¹, 1e-9<!--n:d-->")
    assert found == [("8.64", "a.b"), ("−0.0333", "c"), ("1e-9", "d")]
    assert half_unit("8.64") == pytest.approx(0.005)
    assert half_unit("4617") == 0.5
    assert half_unit("9e-7") == pytest.approx(0.5e-7)


@pytest.mark.slow
def test_docs_quote_the_codes_numbers():
    """Recompute every marked number of the docs and README and check its quoted digits.

    A quote is right when it is the value rounded to the digits shown: the difference is
    at most half a unit in the last digit (plus 1e-9 relative for the rounding of the
    value itself)."""
    pairs = [p for doc in DOCS for p in quoted_numbers(doc.read_text())]
    assert len(pairs) >= 80, "the docs lost their number marks"
    unknown = sorted({k for _, k in pairs} - set(v.NUMBERS))
    assert not unknown, f"marks with no computation in scripts/validation.py: {unknown}"
    wrong = []
    for quoted, key in pairs:
        value = v.number(key)
        q = float(quoted.replace("−", "-"))
        if abs(q - value) > half_unit(quoted) + 1e-9 * abs(value):
            wrong.append(f"{key}: docs say {quoted}, the code gives {value:.6g}")
    assert not wrong, "the docs are behind the code:\n" + "\n".join(wrong)
