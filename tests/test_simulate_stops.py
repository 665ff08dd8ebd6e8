"""The fixed-step simulations (flow lag, a moving windward conductor, a span) stop as the
adaptive section simulation does (tests/test_cli_faults.py): leaving the field, or moving
more than MAX_DISPLACEMENT D, is one line naming the time and the position, exit 1, no
file written; a start outside the field is a usage error (exit 2). They said "time
integration diverged" (the forces outside the field are NaN), and the windward path
started outside the field without a word."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from wakeflutter import build_model
from wakeflutter.cli.main import main
from wakeflutter.engine.forces import MAX_DISPLACEMENT, FixedStepBounds
from wakeflutter.errors import ComputationError

from .test_cli_faults import SECTION_CASE, _gaussian_csv

ANALYTIC = 'model = "gaussian-wake"\ndrag_coefficient = 1.0'
SAMPLED = 'file = "g.csv"\ndiameter = 0.0281\nreference_speed = 1.0'
SPAN = """[span]
length = 60.0
tension = 28000.0
modes = 3
points = 24
frequency_ratio = 1.1
"""
EXTRA = {"lag": "[aerodynamics]\ntime_lag = 1.0\n",
         "windward": "[windward]\nwake_convection = 1.0\n",
         "span": SPAN}


def _case(tmp_path: Path, kind: str, field: str) -> Path:
    text = SECTION_CASE.format(field=field) + EXTRA[kind]
    if kind == "span":          # the span's modes give the frequencies
        text = text.replace("frequencies = [1.0, 1.1]\n", "")
    path = tmp_path / f"{kind}.toml"
    path.write_text(text)
    return path


@pytest.mark.timeout(300)
@pytest.mark.parametrize("kind", ["lag", "windward", "span"])
def test_fixed_step_simulation_reports_leaving_the_field(tmp_path, capsys, kind):
    # the flutter orbit of tests/test_cli_faults.py (V0 = 10 m/s at (4, -0.625) D) in the
    # Gaussian wake sampled from x = 2 D: it reaches x < 2 D within 12 s (measured
    # 8.9-10.8 s); the position named is a stage's, within one step (~1/80 period) of
    # the edge: 0.1 D allows 10× that
    _gaussian_csv(tmp_path / "g.csv", 2.0)
    out = tmp_path / "s.nc"
    code = main(["simulate", str(_case(tmp_path, kind, SAMPLED)), "--x", "4", "--y",
                 "-0.625", "--speed", "10", "--duration", "12", "--amplitude", "0.1",
                 "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 1 and "\n" not in err, err
    assert "left the field" in err and "diverged" not in err
    m = re.search(r"at t = (\S+) s, at x = (\S+), y = (\S+) D", err)
    assert 0 < float(m.group(1)) < 12
    assert 1.9 < float(m.group(2)) < 2.0
    assert not out.exists()


@pytest.mark.parametrize("kind", ["windward", "span"])
def test_fixed_step_simulation_starting_outside_the_field_is_refused(tmp_path, capsys,
                                                                    kind):
    # --amplitude 40 D along the mode at (6, 0) D starts upstream of the wake's origin
    # (x < 0, where the Gaussian wake is not defined), as in tests/test_cli_faults.py
    out = tmp_path / "s.nc"
    code = main(["simulate", str(_case(tmp_path, kind, ANALYTIC)), "--x", "6", "--y", "0",
                 "--speed", "5", "--duration", "10", "--amplitude", "40", "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err, err
    assert "outside the field" in err and "--amplitude 40 D" in err
    assert not out.exists()


def test_fixed_step_bounds_stop_beyond_the_largest_displacement(tmp_path):
    # the check each fixed step makes: a displacement of MAX_DISPLACEMENT D (+1 %) from
    # the equilibrium stops it, naming the position; just inside it does not
    model = build_model(_case(tmp_path, "lag", ANALYTIC))
    d = model.conductor_diameter
    bounds = FixedStepBounds(model, 6.0, 0.0, np.array([0.001, 0.0]))
    bounds.check(1.5, np.array([0.001 + 0.99 * MAX_DISPLACEMENT * d, 0.0]))
    with pytest.raises(ComputationError, match=r"moved more than 100 D .* at t = 2\.5 s, "
                       r"at x = 107, y = 0 D"):
        bounds.check(2.5, np.array([0.001 + 1.01 * MAX_DISPLACEMENT * d, 0.0]))


TURBULENCE = ('[turbulence]\nspectrum = "von-karman"\nintensity_u = 0.4\nintensity_v = 0.4\n'
              'length_scale = 40.0\n')


@pytest.mark.timeout(120)
@pytest.mark.parametrize("kind,buffeting", [("section", False), ("lag", False),
                                            ("windward", False), ("span", False),
                                            ("section", True), ("span", True)])
def test_simulation_at_a_rest_position_outside_the_field_is_one_line(tmp_path, capsys,
                                                                     kind, buffeting):
    # the field is sampled from x = 2 D: the rest position x = 1.5 D has no flow data. The
    # buffeting run crashed (LinAlgError of the NaN linearisation, an "internal error")
    # and the windward one blamed --amplitude, which cannot help there
    _gaussian_csv(tmp_path / "g.csv", 2.0)
    text = (SECTION_CASE.format(field=SAMPLED) if kind == "section" else
            _case(tmp_path, kind, SAMPLED).read_text()) + (TURBULENCE if buffeting else "")
    (tmp_path / "c.toml").write_text(text)
    out = tmp_path / "s.nc"
    code = main(["simulate", str(tmp_path / "c.toml"), "--x", "1.5", "--y", "0.5",
                 "--speed", "10", "--duration", "3", "-o", str(out)]
                + (["--buffeting"] if buffeting else ["--amplitude", "0.01"]))
    err = capsys.readouterr().err.strip()
    assert code == 1 and "\n" not in err, err
    assert err == ("wakeflutter: error: no simulation at x = 1.5, y = 0.5 D: outside field "
                   "or missing data"), err
    assert not out.exists()
