"""Every ``--json`` output is JSON as the standard defines it: a NaN or an infinity in a
summary is written as null (``map`` and ``response-map`` wrote ``NaN`` / ``Infinity``,
which a strict reader refuses whole; ``point`` raised on them and the CLI said "internal
error"), numpy scalars and arrays as numbers and lists."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import wakeflutter.cli.map
import wakeflutter.cli.point
import wakeflutter.cli.response_map
from wakeflutter.case.toml import to_toml
from wakeflutter.cli.common import json_text
from wakeflutter.cli.main import main

from .helpers import CASE_TOML, drake_case


def strict_json(text: str):
    """JSON as the standard defines it: NaN / Infinity refused (Python's reader takes
    them by default)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_json_text_writes_non_finite_numbers_as_null():
    text = json_text({"a": math.nan, "b": [1.0, -math.inf, np.float64(np.inf)],
                      "c": np.array([[1.5, np.nan]]), "d": np.int64(3), "e": (np.nan, "x")})
    assert strict_json(text) == {"a": None, "b": [1.0, None, None], "c": [[1.5, None]],
                                 "d": 3, "e": [None, "x"]}


def _with_non_finite(real, path):
    """``real``'s summary with NaN at ``path`` (keys) and an infinity beside it."""
    def summary(*args, **kwargs):
        out = real(*args, **kwargs)
        node = out
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = math.nan
        node["extra_infinity"] = math.inf
        return out
    return summary


def test_map_json_writes_null_for_a_nan(tmp_path, capsys, monkeypatch):
    """A NaN in the summary (e.g. the onset frequency of a flutter whose closed form has
    no real root) reaches ``--json`` as null, not ``NaN``."""
    (tmp_path / "case.toml").write_text(CASE_TOML)
    monkeypatch.setattr(wakeflutter.cli.map, "summarize", _with_non_finite(
        wakeflutter.cli.map.summarize, ["lowest_critical_speed", "frequency"]))
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--no-plot", "--json"]) == 0
    out = strict_json(capsys.readouterr().out)
    low = out["lowest_critical_speed"]
    assert low["frequency"] is None and low["extra_infinity"] is None
    assert low["speed"] > 0


def test_response_map_json_writes_null_for_a_nan(tmp_path, capsys, monkeypatch):
    c = drake_case("json", f1=1.0, f2=1.1, nx=2, ny=2, x=(6, 9))
    c["turbulence"] = {"intensity_u": 0.1, "intensity_v": 0.05, "length_scale": 60.0}
    (tmp_path / "case.toml").write_text(to_toml(c))
    monkeypatch.setattr(wakeflutter.cli.response_map, "summarize_response_map",
                        _with_non_finite(wakeflutter.cli.response_map.summarize_response_map,
                                         ["lowest_critical_speed"]))
    assert main(["response-map", str(tmp_path / "case.toml"), "--speeds", "4", "-o",
                 str(tmp_path / "r.nc"), "--json", "--no-progress"]) == 0
    out = strict_json(capsys.readouterr().out)
    assert out["lowest_critical_speed"] is None and out["extra_infinity"] is None
    assert out["speeds"][0]["speed"] == 4.0


def test_point_json_writes_null_for_a_nan(tmp_path, capsys, monkeypatch):
    (tmp_path / "case.toml").write_text(CASE_TOML)
    real = wakeflutter.cli.point.analyze_point

    def nan_flow(*args, **kwargs):
        res = real(*args, **kwargs)
        res.flow = {**res.flow, "phi_x": math.nan}
        return res

    monkeypatch.setattr(wakeflutter.cli.point, "analyze_point", nan_flow)
    assert main(["point", str(tmp_path / "case.toml"), "--x", "8", "--y", "0",
                 "--json"]) == 0
    assert strict_json(capsys.readouterr().out)["flow"]["phi_x"] is None


@pytest.mark.parametrize("command", ["map", "compare", "response"])
def test_other_json_outputs_are_strict_json(tmp_path, capsys, command):
    """The outputs of real runs (stable positions: null critical speeds) parse strictly."""
    c = drake_case("json", f1=1.0, f2=1.1, nx=2, ny=2, x=(6, 9))
    c["turbulence"] = {"intensity_u": 0.1, "intensity_v": 0.05, "length_scale": 60.0}
    (tmp_path / "case.toml").write_text(to_toml(c))
    case = str(tmp_path / "case.toml")
    if command == "map":
        args = ["map", case, "-o", str(tmp_path / "m.nc"), "--no-plot", "--json"]
    elif command == "compare":
        for name in ("a", "b"):
            assert main(["map", case, "-o", str(tmp_path / f"{name}.nc"), "--no-plot"]) == 0
        capsys.readouterr()
        args = ["compare", str(tmp_path / "a.nc"), str(tmp_path / "b.nc"), "--json"]
    else:
        args = ["response", case, "--x", "12", "--y", "3", "--speeds", "4", "--no-progress",
                "-o", str(tmp_path / "r.nc"), "--json"]
    assert main(args) == 0
    assert isinstance(strict_json(capsys.readouterr().out), dict)
