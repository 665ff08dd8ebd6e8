"""Crashes, hangs and misleading outputs of the command line found by an attacker, as
regressions (each failed before its fix)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from wakeflutter import analyze_point
from wakeflutter.case import load_case
from wakeflutter.cli.main import main
from wakeflutter.core.fields import CircularForceField, GaussianWake
from wakeflutter.errors import CaseError
from wakeflutter.io.fields import sample_force_field
from wakeflutter.response_map import response_map_speeds
from wakeflutter.simulate import simulate

from .helpers import DRAKE_CONDUCTOR_TOML

WINDWARD_CASE = """\
title = "Drake conductor in a Gaussian far wake, with a moving windward conductor"
""" + DRAKE_CONDUCTOR_TOML + """[field]
model = "gaussian-wake"
drag_coefficient = 1.0
[map]
speed_max = 60.0
x = { start = 4, stop = 24, num = 21 }
y = { start = -3.5, stop = 3.5, num = 15 }
[windward]
wake_convection = 1.0
"""


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_point_text_output_with_a_windward_conductor(tmp_path, capsys):
    """The text output of ``point`` with a [windward] table printed its results, then
    failed on the windward degrees of freedom of the mode shape (KeyError 'x_windward',
    exit 1). Its numbers must be those of ``--json`` of the same position."""
    case = _write(tmp_path / "ww.toml", WINDWARD_CASE)
    argv = ["point", str(case), "--x", "4", "--y", "-0.625"]
    assert main([*argv, "--json"]) == 0
    ref = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert ref["instability"] == "flutter"
    speed = float(re.search(r"critical speed\s+(\S+) m/s", out).group(1))
    freq = float(re.search(r"frequency\s+(\S+) Hz", out).group(1))
    # the text prints 6 significant digits
    assert speed == pytest.approx(ref["critical_speed"], rel=1e-5)
    assert freq == pytest.approx(ref["frequency"], rel=1e-5)
    shape = dict(re.findall(r"^\s{4}(\w+)\s+([-+0-9.]+\s+[-+0-9.]+) deg$", out, re.M))
    names = {"x": "u", "y": "v", "x_windward": "u_windward", "y_windward": "v_windward"}
    assert set(shape) == {names[d] for d in ref["mode_shape"]}
    for dof, val in ref["mode_shape"].items():
        amp, phase = map(float, shape[names[dof]].split())
        assert amp == pytest.approx(val["amplitude"], abs=1e-4)   # printed to 4 decimals
        assert phase == pytest.approx(val["phase_deg"], abs=0.01)
    roots = re.findall(r"^\s{4}([-+][0-9.e+-]+) ([-+][0-9.e+-]+)j", out, re.M)
    assert len(roots) == len(ref["eigenvalues"]) == 8
    for (re_txt, im_txt), (re_ref, im_ref) in zip(roots, ref["eigenvalues"], strict=True):
        assert complex(float(re_txt), float(im_txt)) == pytest.approx(
            complex(re_ref, im_ref), abs=1e-6 * math.hypot(re_ref, im_ref))


# --- simulate: a bounded integration ---------------------------------------------------

SECTION_CASE = """\
title = "Drake conductor in a Gaussian far wake"
""" + DRAKE_CONDUCTOR_TOML + """[field]
{field}
[map]
speed_max = 60.0
x = {{ start = 4, stop = 8, num = 3 }}
y = {{ start = -1, stop = 1, num = 3 }}
"""


def _gaussian_csv(path: Path, x_min: float) -> Path:
    """The Gaussian far wake (CD = 1, k1 = 0.25, deficit √(1/x) exp(-ln2 y²/b²)) in
    closed form on a grid from ``x_min`` to 12 D, |y| ≤ 6 D, step 0.1 D, normalised."""
    x, y = np.meshgrid(np.arange(x_min, 12.0 + 1e-9, 0.1), np.arange(-6.0, 6.0 + 1e-9, 0.1))
    b2 = 0.25 ** 2 * x
    g = np.sqrt(1.0 / x) * np.exp(-math.log(2.0) * y * y / b2)
    np.savetxt(path, np.column_stack([x.ravel(), y.ravel(), (1 - g).ravel(),
                                      (-0.5 * y * g / x).ravel()]),
               delimiter=",", header="x [D],y [D],u,v", comments="")
    return path


@pytest.mark.timeout(120)
def test_simulate_starting_outside_the_field_is_refused(tmp_path, capsys):
    """--amplitude 40 D along the mode at (6, 0) D starts the conductor at x < 0, upstream
    of the wake's origin where the Gaussian wake is not defined: the forces were NaN, and
    the integration never ended (its first step was NaN). Now a usage error."""
    case = _write(tmp_path / "g.toml", SECTION_CASE.format(
        field='model = "gaussian-wake"\ndrag_coefficient = 1.0'))
    argv = ["simulate", str(case), "--x", "6", "--y", "0", "--speed", "5", "--duration", "10"]
    assert main([*argv, "--amplitude", "40"]) == 2
    err = capsys.readouterr().err
    assert "outside the field" in err and "--amplitude 40 D" in err
    assert main([*argv, "--amplitude", "100"]) == 2
    assert "--amplitude must be < 100" in capsys.readouterr().err


@pytest.mark.timeout(120)
def test_simulate_stops_where_the_orbit_leaves_the_field(tmp_path, capsys):
    """A flutter orbit (V0 = 10 m/s at (4, -0.625) D, the onset 5.5 m/s) grows from 0.1 D
    towards a limit cycle (down to x = 1.5 D in 12 s). In the analytic wake (defined for x > 0) it
    runs to the end; in the same wake sampled from x = 2 D it leaves the field, where the
    old code's steps were rejected until it failed or never ended. It must stop with one
    line naming the time: when the analytic run's orbit first reaches x = 2 D (linear
    interpolation between its samples, 1/44 s apart; 0.01 s: half a sample)."""
    analytic = _write(tmp_path / "a.toml", SECTION_CASE.format(
        field='model = "gaussian-wake"\ndrag_coefficient = 1.0'))
    ds = simulate(analytic, 4.0, -0.625, 10.0, 12.0, amplitude=0.1)
    x = ds.attrs["equilibrium_x"] + ds["u"].values / 0.0281   # u about the equilibrium
    assert x.min() < 2.0 < x[0]
    i = int(np.argmax(x < 2.0))
    t = ds["time"].values
    t_cross = t[i - 1] + (2.0 - x[i - 1]) / (x[i] - x[i - 1]) * (t[i] - t[i - 1])
    _gaussian_csv(tmp_path / "g.csv", 2.0)
    sampled = _write(tmp_path / "s.toml", SECTION_CASE.format(
        field='file = "g.csv"\ndiameter = 0.0281\nreference_speed = 1.0'))
    code = main(["simulate", str(sampled), "--x", "4", "--y", "-0.625", "--speed", "10",
                 "--duration", "12", "--amplitude", "0.1", "-o", str(tmp_path / "s.nc")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and "\n" not in err
    assert "left the field" in err
    m = re.search(r"at t = (\S+) s, at x = (\S+), y = (\S+) D", err)
    assert float(m.group(1)) == pytest.approx(t_cross, abs=0.01)
    assert float(m.group(2)) == pytest.approx(2.0, abs=1e-6)   # the event's root
    assert not (tmp_path / "s.nc").exists()


# --- map --scheduler: the address's form ---------------------------------------------

@pytest.mark.parametrize("address", ["localhost", "bogus", "tcp://localhost", "inproc://x",
                                     "ucx://127.0.0.1:8786", "tls://127.0.0.1:8786",
                                     "tcp://127.0.0.1:0", "tcp://127.0.0.1:70000"])
def test_a_scheduler_address_dask_cannot_use_is_a_usage_error(tmp_path, capsys, address):
    """Dask raised ValueError or TypeError for these (an internal error, exit 1); they are
    usage errors saying the form expected. Refused before any connection is tried."""
    pytest.importorskip("distributed")
    case = _write(tmp_path / "g.toml", SECTION_CASE.format(
        field='model = "gaussian-wake"\ndrag_coefficient = 1.0'))
    code = main(["map", str(case), "-o", str(tmp_path / "m.nc"), "--scheduler", address,
                 "--scheduler-timeout", "1"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "expected tcp://HOST:PORT" in err and "internal error" not in err
    assert not (tmp_path / "m.nc").exists()


# --- response: tiny speeds, and the verdict printed from the file ------------------------

TURBULENT_CASE = SECTION_CASE.format(
    field='model = "gaussian-wake"\ndrag_coefficient = 1.0') + """\
[turbulence]
spectrum = "von-karman"
intensity_u = 0.10
intensity_v = 0.05
length_scale = 40.0
"""


def test_response_refuses_a_speed_whose_spectra_underflow(tmp_path, capsys):
    """At 1e-300 m/s the RMS underflowed to NaN and the printout said "unstable" while the
    file said stable = 1 (minimum damping 0.005): now refused below 1e-6 m/s (exit 2)."""
    case = _write(tmp_path / "t.toml", TURBULENT_CASE)
    argv = ["response", str(case), "--x", "6", "--y", "0", "-o", str(tmp_path / "r.nc")]
    assert main([*argv, "--speeds", "1e-300"]) == 2
    assert "at least 1e-06 m s-1, found 1e-300" in capsys.readouterr().err
    assert not (tmp_path / "r.nc").exists()
    assert main([*argv, "--speeds", "1e-6"]) == 0
    ds = xr.load_dataset(tmp_path / "r.nc")
    assert ds["stable"].values.tolist() == [1]
    assert np.all(ds["displacement_rms"].values > 0)


def test_response_prints_unstable_where_the_file_says_so(tmp_path, capsys):
    """The printed verdict is the file's `stable` (the divergence at 51.2 m/s: 55 m/s is
    unstable, 3 m/s is not), and the printed RMS / D the file's."""
    case = _write(tmp_path / "t.toml", TURBULENT_CASE)
    assert main(["response", str(case), "--x", "6", "--y", "0", "--speeds", "3", "55",
                 "-o", str(tmp_path / "r.nc")]) == 0
    out = capsys.readouterr().out
    ds = xr.load_dataset(tmp_path / "r.nc")
    assert ds["stable"].values.tolist() == [1, 0]
    rows = re.findall(r"^\s+(3|55)\s+(.+)$", out, re.M)
    assert [r[0] for r in rows] == ["3", "55"]
    assert rows[1][1].split() == ["unstable", "unstable"]
    printed = [float(v) for v in rows[0][1].split()]
    np.testing.assert_allclose(printed, ds["displacement_rms"].values[0] / 0.0281, rtol=1e-3)


def test_a_response_map_refuses_the_same_speeds(tmp_path):
    case = load_case(_write(tmp_path / "t.toml", TURBULENT_CASE))
    with pytest.raises(CaseError, match="at least 1e-06 m s-1, found 1e-200"):
        response_map_speeds(case, [1.0, 1e-200])
    assert response_map_speeds(case, [1e-6, 2.0]).tolist() == [1e-6, 2.0]


# --- compare: where the lowest speed is --------------------------------------------------

def test_compare_says_where_the_lowest_speed_is_by_its_coordinates_only(tmp_path, capsys):
    """The location of the lowest critical speed named `quasi_steady_flags = 0` among the
    coordinates (text and attributes): only x, y and the swept values belong there. The
    expected place is found by brute force over map A's own arrays."""
    text = SECTION_CASE.format(field='model = "gaussian-wake"\ndrag_coefficient = 1.0')
    text = text.replace("num = 3 }", "num = 5 }") + \
        '[sweep]\n"conductor.damping_ratio" = [0.005, 0.02]\n'
    a = _write(tmp_path / "a.toml", text)
    b = _write(tmp_path / "b.toml", text.replace("axis_angle = 10.0", "axis_angle = 20.0"))
    for case, out in ((a, "a.nc"), (b, "b.nc")):
        assert main(["map", str(case), "-o", str(tmp_path / out), "--no-plot",
                     "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "a.nc"), str(tmp_path / "b.nc"),
                 "-o", str(tmp_path / "c.nc")]) == 0
    out = capsys.readouterr().out
    ma = xr.load_dataset(tmp_path / "a.nc")
    assert "quasi_steady_flags" in ma
    vc = ma["critical_speed"]
    i = np.unravel_index(int(np.nanargmin(vc.values)), vc.shape)
    where = {d: float(vc[d].values[k]) for d, k in zip(vc.dims, i, strict=True)}
    expect = (f"x = {where['x']:g}, y = {where['y']:g}, "
              f"damping_ratio = {where['damping_ratio']:g}")
    cmp = xr.load_dataset(tmp_path / "c.nc")
    assert cmp.attrs["lowest_a_at"] == expect
    assert f"lowest A         {float(vc.values[i]):.4g} m/s at {expect}" in out
    assert "quasi_steady_flags" not in out
    assert not [k for k in cmp.attrs if "flags" in k and k.startswith("lowest")]
    assert cmp.attrs["lowest_a_damping_ratio"] == where["damping_ratio"]


# --- field options that do not apply or have no effect: usage errors ---------------------

def _mean_field_nc(path: Path, time: int | None = None) -> Path:
    x, y = np.linspace(2.0, 10.0, 17), np.linspace(-3.0, 3.0, 13)
    g = np.sqrt(1 / x)[None, :] * np.exp(-math.log(2) * y[:, None] ** 2 / (0.0625 * x))
    u = 1 - g
    dims = ("y", "x")
    if time:
        u = np.stack([u * (1 + 0.01 * k) for k in range(time)])
        dims = ("time", "y", "x")
    ds = xr.Dataset({"u": (dims, u, {"units": "1"}), "v": (dims, 0 * u, {"units": "1"})},
                    coords={"x": ("x", x, {"units": "D"}), "y": ("y", y, {"units": "D"})},
                    attrs={"diameter": 0.0281})
    ds.to_netcdf(path)
    return path


def test_field_options_without_effect_are_usage_errors(tmp_path, capsys):
    """`--time-mean` on one field (no time dimension) was accepted with no effect; the
    "does not apply" and "has no effect" refusals exited 1 (a data error). All exit 2; a
    --time-mean over a real time dimension still averages it."""
    one = _mean_field_nc(tmp_path / "one.nc")
    out = str(tmp_path / "o.nc")
    assert main(["field", "import", str(one), "--time-mean", "-o", out]) == 2
    assert "time_mean (--time-mean) has no effect" in capsys.readouterr().err
    assert main(["field", "info", str(one), "--time", "3"]) == 2
    assert "option time does not apply" in capsys.readouterr().err
    series = _mean_field_nc(tmp_path / "series.nc", time=5)
    assert main(["field", "import", str(series), "--time-mean", "-o", out]) == 0
    mean = xr.load_dataset(out)
    raw = xr.load_dataset(series)
    # phi_x = u / U (units "1"): the mean of the 5 snapshots, 1 + 0.01 k (k = 0..4) x u0
    np.testing.assert_allclose(mean["phi_x"].values, raw["u"].values.mean(axis=0),
                               rtol=1e-12)


# --- --no-plot, --resume, report: consistent options ------------------------------------

def test_plot_and_resume_options_agree_across_commands(tmp_path, capsys):
    """`response` and `response-map` refused --no-plot that `map` takes; `map --plot X
    --no-plot` wrote no plot silently; `map -o /dev/null --resume` was accepted though a
    discarded output keeps nothing to resume; `report` called a response file a response
    map."""
    case = _write(tmp_path / "t.toml", TURBULENT_CASE)
    r = tmp_path / "r.nc"
    assert main(["response", str(case), "--x", "6", "--y", "0", "--speeds", "3", "-o", str(r),
                 "--no-plot"]) == 0
    assert r.exists() and not list(tmp_path.glob("*.png"))
    capsys.readouterr()
    for argv in (["response", str(case), "--x", "6", "--y", "0", "-o", str(r)],
                 ["response-map", str(case), "-o", str(tmp_path / "rm.nc")],
                 ["map", str(case), "-o", str(tmp_path / "m.nc")]):
        assert main([*argv, "--plot", str(tmp_path / "p.png"), "--no-plot"]) == 2
        assert "contradict" in capsys.readouterr().err
    for argv in (["map", str(case)], ["response-map", str(case)]):
        assert main([*argv, "-o", "/dev/null", "--resume"]) == 2
        assert "--resume has no effect with -o /dev/null" in capsys.readouterr().err
    assert main(["report", str(r), "-o", str(tmp_path / "r.pdf")]) == 1
    err = capsys.readouterr().err
    assert "a buffeting response at one position" in err and "response map" not in err
    assert not list(tmp_path.glob("*.png")) and not (tmp_path / "m.nc").exists()


# --- units: cm as --length-unit, d refused as ambiguous ----------------------------------

def _unitless_csv(path: Path, scale: float, header: str = "x,y,u,v") -> Path:
    """The Gaussian wake's φ on x = 2..8 D, |y| ≤ 3 D (D = 0.0281 m), lengths x D / scale."""
    x, y = np.meshgrid(np.linspace(2.0, 8.0, 13), np.linspace(-3.0, 3.0, 13))
    g = np.sqrt(1 / x) * np.exp(-math.log(2) * y * y / (0.0625 * x))
    np.savetxt(path, np.column_stack([(x * 0.0281 / scale).ravel(), (y * 0.0281 / scale).ravel(),
                                      (1 - g).ravel(), (0 * g).ravel()]),
               delimiter=",", header=header, comments="")
    return path


def test_length_unit_cm_is_accepted_as_the_unit_error_says(tmp_path, capsys):
    """The unit error listed cm as accepted, but --length-unit cm was refused. The field
    read in cm must be the one read in m (same positions in D, to rounding)."""
    opts = ["--diameter", "0.0281", "--reference-speed", "1"]
    for name, scale, unit in (("m.csv", 1.0, "m"), ("cm.csv", 1e-2, "cm")):
        src = _unitless_csv(tmp_path / name, scale)
        assert main(["field", "import", str(src), *opts, "--length-unit", unit,
                     "-o", str(tmp_path / f"{unit}.nc")]) == 0
    m, cm = (xr.load_dataset(tmp_path / f"{u}.nc") for u in ("m", "cm"))
    np.testing.assert_allclose(cm["x"].values, np.linspace(2.0, 8.0, 13), rtol=1e-12)
    np.testing.assert_allclose(cm["x"].values, m["x"].values, rtol=1e-12)
    np.testing.assert_allclose(cm["phi_x"].values, m["phi_x"].values, rtol=1e-12)


def test_a_lower_case_d_length_unit_is_refused_as_ambiguous(tmp_path, capsys):
    """A header x [d] was read as D; d is the day (or a typo): refused as ambiguous like
    the other wrong-case symbols (MM, M), exit 1; x [D] is read."""
    opts = ["--diameter", "0.0281", "--reference-speed", "1"]
    bad = _unitless_csv(tmp_path / "d.csv", 0.0281, "x [d],y [d],u,v")
    assert main(["field", "info", str(bad), *opts]) == 1
    err = capsys.readouterr().err
    assert "length unit 'd' is ambiguous" in err and "D the diameter" in err
    good = _unitless_csv(tmp_path / "D.csv", 0.0281, "x [D],y [D],u,v")
    assert main(["field", "info", str(good), *opts]) == 0


# --- a force field in mm -----------------------------------------------------------------

def test_a_force_field_in_mm_is_read_with_the_study_diameter(tmp_path):
    """A force-field file whose x, y state mm was refused with "length_unit = 'D' was
    given" though the case gives none (the route forced D). Its coordinates are now divided
    by the study's D ([field] diameter, else the conductor's), as the field readers do: the
    same data in D and in mm give the same onset (to the rounding of the coordinates)."""
    forces = CircularForceField(GaussianWake(1.0), 1.0)
    x, y = np.linspace(2.0, 14.0, 61), np.linspace(-4.0, 4.0, 41)
    in_d = sample_force_field(forces, x, y, diameter=0.0281)
    in_d.to_netcdf(tmp_path / "ff_D.nc")
    in_mm = in_d.assign_coords(x=("x", x * 28.1, {"units": "mm"}),
                               y=("y", y * 28.1, {"units": "mm"}))
    in_mm.to_netcdf(tmp_path / "ff_mm.nc")
    # the force-field route refuses the section's own drag_coefficient (it has no effect)
    base = SECTION_CASE.format(field='model = "gaussian-wake"\ndrag_coefficient = 1.0') \
        .replace("[map]\n", '[map]\nroute = "force-field"\nforce_field = "{ff}"\n') \
        .replace("axis_angle = 10.0\ndrag_coefficient = 1.0\n", "axis_angle = 10.0\n")
    results = {}
    for name in ("ff_D.nc", "ff_mm.nc"):
        case = _write(tmp_path / f"{name}.toml", base.replace("{ff}", name))
        results[name] = analyze_point(case, 8.0, -1.0)
    assert results["ff_D.nc"].critical_speed is not None
    assert results["ff_mm.nc"].critical_speed == pytest.approx(
        results["ff_D.nc"].critical_speed, rel=1e-9)
    assert results["ff_mm.nc"].instability == results["ff_D.nc"].instability
