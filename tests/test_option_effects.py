"""`map --scheduler-timeout` without `--scheduler` (accepted and ignored: an option without
effect is an error), and `field info` of a field whose diameter is unknown (``--json``
wrote ``"diameter": NaN``, which is not JSON; the text said "diameter nan m")."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wakeflutter.cli.main import main

from .helpers import CASE_TOML


def _strict_json(text: str):
    """JSON as the standard defines it: NaN / Infinity refused (Python's reader takes
    them by default)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_scheduler_timeout_without_scheduler_is_refused(tmp_path, capsys):
    (tmp_path / "case.toml").write_text(CASE_TOML)
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--no-plot", "--scheduler-timeout", "30"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--scheduler-timeout" in err[0] and "--scheduler" in err[0]
    assert "no effect" in err[0]
    assert not (tmp_path / "m.nc").exists()
    # without it the map runs (the default timeout is only the scheduler's)
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--no-plot"]) == 0


@pytest.fixture
def d_field(tmp_path):
    """A field in D with velocities over V0 given: no diameter anywhere."""
    gx, gy = np.meshgrid(np.linspace(2, 12, 11), np.linspace(-2, 2, 9))
    rows = ["x,y,u,v"] + [f"{a:.17g},{b:.17g},{1 - 0.1 * np.exp(-b * b):.17g},0"
                          for a, b in zip(gx.ravel(), gy.ravel(), strict=True)]
    (tmp_path / "f.csv").write_text("\n".join(rows) + "\n")
    return tmp_path / "f.csv"


def test_field_info_json_writes_null_for_an_unknown_diameter(d_field, capsys):
    assert main(["field", "info", str(d_field), "--length-unit", "D",
                 "--reference-speed", "1", "--json"]) == 0
    report = _strict_json(capsys.readouterr().out)
    assert report["diameter"] is None
    assert report["reference_speed"] == 1.0
    assert report["grid"] == [9, 11]


def test_field_info_text_says_the_diameter_is_unknown(d_field, capsys):
    assert main(["field", "info", str(d_field), "--length-unit", "D",
                 "--reference-speed", "1"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("diameter"))
    assert line.split() == ["diameter", "unknown,", "reference", "speed", "1", "m/s"]
    assert "nan" not in line


def test_field_info_with_a_known_diameter_keeps_it(tmp_path, capsys):
    gx, gy = np.meshgrid(np.linspace(0.05, 0.3, 11), np.linspace(-0.05, 0.05, 9))
    rows = ["x,y,u,v"] + [f"{a:.17g},{b:.17g},12,0"
                          for a, b in zip(gx.ravel(), gy.ravel(), strict=True)]
    (tmp_path / "m.csv").write_text("\n".join(rows) + "\n")
    assert main(["field", "info", str(tmp_path / "m.csv"), "--length-unit", "m",
                 "--diameter", "0.025", "--reference-speed", "12", "--json"]) == 0
    report = _strict_json(capsys.readouterr().out)
    assert report["diameter"] == 0.025 and report["reference_speed"] == 12.0
