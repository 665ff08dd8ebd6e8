"""Crashes, hangs and misleading outputs of the command line found by an attacker, as
regressions (each failed before its fix)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from wakeflutter.cli.main import main

WINDWARD_CASE = """\
title = "Drake conductor in a Gaussian far wake, with a moving windward conductor"
[conductor]
diameter = 0.0281
mass = 1.628
frequencies = [1.0, 1.1]
damping_ratios = [0.005, 0.005]
axis_angle = 10.0
drag_coefficient = 1.0
[field]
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
