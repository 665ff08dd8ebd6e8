"""``wakeflutter response-map``: the RMS buffeting response over the [map] grid at chosen
speeds (issue #18 item 2).

References: at each position the map must equal ``buffeting_response`` there (the public
one-position API, its own model build and onset), for a section, a torsional section and
a span; a run stopped after a few chunks and resumed gives the same bits as the in-memory
map; careless command lines are one-line usage errors that leave the folder unchanged.
"""

import json

import numpy as np
import pytest
import xarray as xr

import wakeflutter as wf
from wakeflutter.case.toml import to_toml
from wakeflutter.cli.main import main
from wakeflutter.errors import CaseError, UsageError
from wakeflutter.response_map import ResponseMapper, response_map
from wakeflutter.runner import run_response_map

from .helpers import drake_case

SPEEDS = [4.0, 9.0, 16.0]
XS = [6.0, 9.0, 12.0, 15.0]
YS = [-1.5, -0.5, 0.0, 0.5]


def turbulent(case=None, **map_keys):
    c = case or drake_case("response map test", f1=1.0, f2=1.1, nx=4, ny=4, x=(6, 15))
    c = {k: (dict(v) if isinstance(v, dict) else v) for k, v in c.items()}
    c["turbulence"] = {"intensity_u": 0.1, "intensity_v": 0.05, "length_scale": 60.0}
    c["map"] = {**c["map"], "x": XS, "y": YS, **map_keys}
    return c


def assert_map_equals_points(m, case, speeds):
    n_checked = 0
    for x in m.x.values:
        for y in m.y.values:
            ref = wf.buffeting_response(case, float(x), float(y), speeds=speeds)
            comps = [c for c in ref.component.values if c != "theta"]
            got = m.displacement_rms.sel(x=x, y=y).transpose("speed", "component").values
            want = ref.displacement_rms.sel(component=comps).values
            np.testing.assert_array_equal(got, want, err_msg=f"x = {x}, y = {y}")
            np.testing.assert_array_equal(m.stable.sel(x=x, y=y).values, ref.stable.values)
            if "rotation_rms" in m:
                np.testing.assert_array_equal(m.rotation_rms.sel(x=x, y=y).values,
                                              ref.displacement_rms.sel(component="theta"))
            vc = m.critical_speed.sel(x=x, y=y).values
            assert (np.isnan(vc) and np.isnan(ref.attrs["critical_speed"])) or \
                vc == ref.attrs["critical_speed"]
            n_checked += 1
    return n_checked


def test_section_map_equals_the_one_position_response():
    c = turbulent()
    m = response_map(c, SPEEDS)
    assert m.displacement_rms.dims == ("speed", "component", "y", "x")
    assert m.displacement_rms.attrs["units"] == "m"
    assert assert_map_equals_points(m, c, SPEEDS) == 16
    # a map that can fail: some positions are unstable at the top speed (NaN), some not
    top = m.stable.sel(speed=16.0).values
    assert (top == 0).any() and (top == 1).any()
    assert np.isnan(m.displacement_rms.sel(speed=16.0).values[:, top == 0]).all()
    assert np.isfinite(m.displacement_rms.sel(speed=4.0).values).all()


def test_torsional_section_writes_the_rotation_apart():
    c = turbulent()
    c["conductor"].update(degrees_of_freedom="xyt", inertia=2e-4, torsion_frequency=2.0)
    m = response_map(c, [4.0, 9.0], x=[6.0, 12.0], y=[-0.5, 0.5])
    assert list(m.component.values) == ["u", "v"] and m.rotation_rms.attrs["units"] == "rad"
    assert assert_map_equals_points(m, c, [4.0, 9.0]) == 4


def test_span_map_equals_the_one_position_response():
    c = wf.load_case(wf.__path__[0] + "/../../examples/subspan.toml")
    m = response_map(c, [5.0, 12.0], x=[8.0, 14.0], y=[-1.0, 0.5])
    assert assert_map_equals_points(m, c, [5.0, 12.0]) == 4
    assert m.attrs["response_z_units"] == "m"


def test_positions_without_data_are_nan_and_flagged():
    c = turbulent()
    m = response_map(c, SPEEDS, x=[-3.0, 9.0], y=[0.0, 0.5])     # x < 0: no wake there
    assert (m.stable.sel(x=-3.0).values == 2).all()
    assert np.isnan(m.displacement_rms.sel(x=-3.0).values).all()
    assert np.isfinite(m.displacement_rms.sel(x=9.0, speed=4.0).values).all()


def test_resume_after_interruption_gives_identical_bits(tmp_path):
    c = turbulent()
    out = tmp_path / "rms.nc"
    assert run_response_map(c, out, SPEEDS, chunk_size=4, stop_after=2) is None
    assert not out.exists() and (tmp_path / ".rms.nc.part").exists()
    state = json.loads((tmp_path / ".rms.nc.part.json").read_text())
    assert state["done"] == [0, 1] and state["parts"]["product"] == "response-map"
    done = run_response_map(c, out, SPEEDS, chunk_size=4, resume=True)
    whole = response_map(c, SPEEDS)
    back = xr.load_dataset(out)
    for v in ("displacement_rms", "stable", "critical_speed", "instability"):
        np.testing.assert_array_equal(done[v].values, whole[v].values, err_msg=v)
        np.testing.assert_array_equal(back[v].values, whole[v].values, err_msg=v)
    assert list(back.component.values) == ["u", "v"]
    assert not (tmp_path / ".rms.nc.part").exists()
    # another speed list is a different run: a resume refuses, naming what changed
    assert run_response_map(c, tmp_path / "b.nc", SPEEDS, chunk_size=4, stop_after=1) is None
    with pytest.raises(UsageError, match="speeds"):
        run_response_map(c, tmp_path / "b.nc", [4.0, 9.0], chunk_size=4, resume=True)


def test_resume_of_a_stability_map_part_is_refused(tmp_path):
    from wakeflutter.runner import run_map

    c = turbulent()
    assert run_map(c, tmp_path / "x.nc", chunk_size=4, stop_after=1) is None
    with pytest.raises(UsageError, match="product"):
        run_response_map(c, tmp_path / "x.nc", SPEEDS, chunk_size=4, resume=True)


def test_cf_clean(tmp_path):
    pytest.importorskip("compliance_checker")
    from wakeflutter.response_map import write_response_map

    from .test_cf import check

    write_response_map(response_map(turbulent(), SPEEDS), tmp_path / "m.nc")
    errors, warnings = check(tmp_path / "m.nc", tmp_path)
    assert errors == [] and warnings == [], (errors, warnings)


def test_case_errors():
    with pytest.raises(CaseError, match="speeds"):
        response_map(turbulent())                                # no speeds anywhere
    with pytest.raises(CaseError, match="positive"):
        response_map(turbulent(), [5.0, -1.0])
    no_turb = drake_case("x", f1=1.0, f2=1.1, nx=2, ny=2, x=(6, 8))
    with pytest.raises(CaseError, match="turbulence"):
        response_map(no_turb, [5.0])
    c = turbulent()
    c["response"] = {"speeds": [3.0, 6.0]}
    assert list(response_map(c, x=[9.0], y=[0.0]).speed.values) == [3.0, 6.0]


# --- the command line ------------------------------------------------------------------


@pytest.fixture()
def case_file(tmp_path):
    path = tmp_path / "case.toml"
    path.write_text(to_toml(turbulent()))
    return path


def test_cli_writes_map_plot_and_json(case_file, tmp_path, capsys):
    out, png = tmp_path / "rms.nc", tmp_path / "rms.png"
    assert main(["response-map", str(case_file), "--speeds", "4", "9", "16", "-o", str(out),
                 "--plot", str(png), "--json", "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    ds = xr.load_dataset(out)
    assert [r["speed"] for r in summary["speeds"]] == SPEEDS
    v = ds.displacement_rms.sel(speed=9.0, component="v").values
    assert summary["speeds"][1]["max_displacement_rms"]["v"]["value"] == np.nanmax(v)
    assert png.stat().st_size > 0
    assert main(["response-map", str(case_file), "--speeds", "4", "-o", str(out),
                 "--no-progress"]) == 0
    assert "max RMS v / D" in capsys.readouterr().out


def _folder(tmp_path):
    return {p.name: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}


@pytest.mark.parametrize("argv, message", [
    (["--speeds", "5", "-o", "{case}"], "case"),                   # output onto the case
    (["--speeds", "0", "-o", "{tmp}/a.nc"], "> 0"),
    (["--speeds", "-3", "-o", "{tmp}/a.nc"], "> 0"),
    (["--speeds", "nan", "-o", "{tmp}/a.nc"], "speeds"),
    (["--speeds", "five", "-o", "{tmp}/a.nc"], "speeds"),
    (["--speeds", "5", "5", "-o", "{tmp}/a.nc"], "twice"),
    (["--speeds", "-o", "{tmp}/a.nc"], "speeds"),                  # no value
    (["-o", "{tmp}/a.nc"], "speeds"),                              # none anywhere
    (["--speeds", "5", "-o", "{tmp}/a.nc", "--plot", "{case}"], "case"),
    (["--speeds", "5", "-o", "{tmp}/a.nc", "--plot", "{tmp}/a.nc"], "a.nc"),
    (["--speeds", "5", "-o", "{tmp}/missing/a.nc"], "missing"),
    (["--speeds", "5", "-o", "{tmp}/a.nc", "--chunk-size", "0"], "chunk"),
])
def test_careless_command_lines_are_one_line_errors(case_file, tmp_path, capsys, argv,
                                                    message):
    before = _folder(tmp_path)
    args = [a.format(case=case_file, tmp=tmp_path) for a in argv]
    code = main(["response-map", str(case_file), *args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    assert message in err, err
    assert _folder(tmp_path) == before


def test_wake_spectra_map_is_the_harmonic_response_at_each_position(tmp_path):
    """``spectrum = "field"``: a sinusoidal u', v' whose amplitudes vary over the wake
    (the statistics file of test_response_field); at each position of the map the RMS is
    the closed-form harmonic response solved from the system matrices there. A position
    outside the statistics' grid has no data (NaN, stable = 2), not an error."""
    from .test_response_field import STROUHAL, _amplitudes, _field_case, _harmonic_rms

    case = _field_case(tmp_path)
    speed = 0.3
    xs, ys = [5.0, 6.0, 7.5], [-1.5, -0.5, 0.5]
    m = response_map(case, [speed], x=[*xs, 9.5], y=ys)
    d = case["conductor"]["diameter"]
    for x in xs:
        for y in ys:
            au2, av2 = _amplitudes(x, y)
            w = speed * np.array([np.sqrt(au2), np.sqrt(av2) * np.exp(1j * np.pi / 3)])
            expected = _harmonic_rms(case, x, y, speed, STROUHAL * speed / d, w)
            # as test_response_field: a band 1e-6 St wide, nodes at its edges
            np.testing.assert_allclose(
                m.displacement_rms.sel(x=x, y=y, speed=speed).values, expected, rtol=1e-6)
    assert (m.stable.sel(x=9.5).values == 2).all()
    assert np.isnan(m.displacement_rms.sel(x=9.5).values).all()
    # the provenance `response` writes for the same spectra (the map had none)
    one = wf.buffeting_response(case, xs[0], ys[0], speeds=[speed])
    for key in ("turbulence_field", "turbulence_diameter", "turbulence_cross_spectrum"):
        assert m.attrs[key] == one.attrs[key], key


def test_progress_bar(capsys):
    """progress=True draws a bar over the positions on stderr; the default draws none."""
    response_map(turbulent(), [4.0], x=[6.0, 9.0], y=[0.0], progress=True)
    err = capsys.readouterr().err
    assert "response-map" in err and "2/2" in err
    response_map(turbulent(), [4.0], x=[6.0, 9.0], y=[0.0])
    assert capsys.readouterr().err == ""


def test_a_response_map_too_large_is_refused_before_allocation(tmp_path):
    c = turbulent()
    c["map"]["x"] = {"start": 4.0, "stop": 24.0, "num": 4000}
    c["map"]["y"] = {"start": -3.0, "stop": 3.0, "num": 1000}
    with pytest.raises(CaseError, match="exceeds the limit"):
        response_map(c, [5.0, 6.0, 7.0])
    with pytest.raises(CaseError, match="exceeds the limit"):
        run_response_map(c, tmp_path / "big.nc", [5.0, 6.0, 7.0])
    assert list(tmp_path.iterdir()) == []


def test_a_response_map_of_days_is_refused_naming_the_time(tmp_path, capsys):
    """3000 x 3000 positions at one speed (9e6 RMS values, under the memory limit) started
    without a word, days of work; now refused before any position with the least time
    it would take (9e6 / 28 positions/s, the fastest measured: 3.72 days)."""
    c = turbulent()
    c["map"]["x"] = {"start": 4.0, "stop": 24.0, "num": 3000}
    c["map"]["y"] = {"start": -3.0, "stop": 3.0, "num": 3000}
    days = (r"response map of \[map\] x, y: 9e\+06 positions would take at least "
            r"3\.72 days .*exceeds the limit of 500,000")
    mapper = ResponseMapper(c, [5.0])
    with pytest.raises(CaseError, match=days):          # the check, before any position
        mapper.check_size(np.linspace(4, 24, 3000), np.linspace(-3, 3, 3000))
    with pytest.raises(CaseError, match=days):
        run_response_map(c, tmp_path / "big.nc", [5.0])
    assert list(tmp_path.iterdir()) == []
    # at the limit it is accepted (the positions' check only; the run itself not made)
    mapper.check_size(np.linspace(4, 24, 1000), np.linspace(-3, 3, 500))
