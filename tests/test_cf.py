"""Every output kind is CF-1.10 clean by the IOOS compliance checker (an independent
implementation of the conventions): no errors; warnings only as documented in
docs/outputs-cf.md."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

pytest.importorskip("compliance_checker")

EX = Path(__file__).parents[1] / "examples"
DATA = Path(__file__).parents[1] / "data"

# a checker heuristic, not a CF rule: any dimension named "time" must be a calendar time
# (standard_name time, units "<unit> since <epoch>"); a simulation's time is elapsed
# simulated time and stays in seconds (docs/outputs-cf.md)
ALLOWED = {"Coordinate variable 'time' should have standard_name='time', found: 'None'"}


def check(path, tmp_path) -> tuple[list, list]:
    """(errors, warnings) of ``compliance-checker --test cf:1.10`` on one file."""
    from compliance_checker.runner import CheckSuite, ComplianceChecker

    CheckSuite.load_all_available_checkers()
    out = tmp_path / f"{Path(path).stem}.json"
    ComplianceChecker.run_checker(str(path), ["cf:1.10"], 0, "normal",
                                  output_filename=str(out), output_format="json")
    report = json.loads(out.read_text())["cf:1.10"]
    errors = [m for item in report["high_priorities"] for m in item["msgs"]]
    warnings = [m for item in report["medium_priorities"] for m in item["msgs"]]
    return errors, warnings


def test_map_and_sweep_map_are_cf_clean(tmp_path, monkeypatch):
    from wakeflutter.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["map", str(EX / "gaussian.toml"), "-o", "m.nc", "--no-plot"]) == 0
    assert main(["map", str(EX / "sweep.toml"), "-o", "s.nc", "--no-plot"]) == 0
    for f in ("m.nc", "s.nc"):
        errors, warnings = check(tmp_path / f, tmp_path)
        assert errors == [] and warnings == [], (f, errors, warnings)
    with xr.open_dataset(tmp_path / "s.nc") as ds:
        assert ds["axis_angle"].attrs["units"] == "degree"
        assert ds.attrs["institution"].strip()
        for v in ds.variables:
            assert "long_name" in ds[v].attrs, v


def test_span_map_and_response_are_cf_clean(tmp_path):
    import wakeflutter as wf
    from wakeflutter.maps import write_map
    from wakeflutter.response import write_response

    ds = wf.stability_map(EX / "subspan.toml", x=np.linspace(4, 12, 5), y=np.linspace(-2, 2, 5))
    write_map(ds, tmp_path / "span.nc")
    resp = wf.buffeting_response(EX / "subspan.toml", 6.0, -0.5, speeds=[2.0, 5.0])
    write_response(resp, tmp_path / "resp.nc")
    for f in ("span.nc", "resp.nc"):
        errors, warnings = check(tmp_path / f, tmp_path)
        assert errors == [] and warnings == [], (f, errors, warnings)
    with xr.open_dataset(tmp_path / "resp.nc") as back:
        # the character-array label reads back as the strings it was written from
        assert [str(c) for c in back["component"].values] == ["u", "v"]
        np.testing.assert_array_equal(back["displacement_rms"].values,
                                      resp["displacement_rms"].values)


def test_simulation_is_cf_clean(tmp_path, monkeypatch):
    from wakeflutter.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(EX / "gaussian.toml"), "--x", "10", "--y", "-1", "--speed",
                 "8.8", "--duration", "5", "-o", "sim.nc"]) == 0
    errors, warnings = check(tmp_path / "sim.nc", tmp_path)
    assert set(errors) <= ALLOWED and warnings == [], (errors, warnings)


def test_field_is_cf_clean(tmp_path, monkeypatch):
    from wakeflutter.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["field", "import", str(DATA / "cylinder_wake_re100.nc"), "-o", "f.nc"]) == 0
    errors, warnings = check(tmp_path / "f.nc", tmp_path)
    assert errors == [] and warnings == [], (errors, warnings)


def test_field_has_no_unfit_standard_names(tmp_path, monkeypatch):
    from wakeflutter.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["field", "import", str(DATA / "cylinder_wake_re100.nc"), "-o", "f.nc"]) == 0
    errors, _ = check(tmp_path / "f.nc", tmp_path)
    assert not [e for e in errors if "canonical units" in e], errors


def test_torsion_component_goes_to_its_own_variables():
    """A theta component is written as rotation_rms/psd [rad] (one unit per variable)."""
    from wakeflutter.response import file_form

    rms = np.arange(9.0).reshape(3, 3)
    ds = xr.Dataset(
        {"displacement_rms": (("speed", "component"), rms, {"units": "m"}),
         "displacement_psd": (("speed", "frequency", "component"),
                              np.arange(36.0).reshape(3, 4, 3), {"units": "m2 Hz-1"})},
        coords={"speed": [1.0, 2.0, 3.0], "frequency": [0.0, 1.0, 2.0, 3.0],
                "component": ("component", np.array(["u", "v", "theta"]), {})})
    out = file_form(ds)
    assert list(out["component"].values) == ["u", "v"]
    np.testing.assert_array_equal(out["rotation_rms"].values, rms[:, 2])
    np.testing.assert_array_equal(out["displacement_rms"].values, rms[:, :2])
    assert out["rotation_rms"].attrs["units"] == "rad"
    assert out["rotation_psd"].attrs["units"] == "rad2 Hz-1"


def test_flattened_sweep_for_three_dimension_viewers(tmp_path, monkeypatch):
    """flatten_sweep folds the swept dimensions into one (the last fastest, as numpy's
    C-order reshape does): values and per-case parameters match, 3-D, CF clean."""
    from wakeflutter.cli.main import main
    from wakeflutter.maps import flatten_sweep, write_map

    monkeypatch.chdir(tmp_path)
    assert main(["map", str(EX / "sweep.toml"), "-o", "s.nc", "--no-plot"]) == 0
    with xr.open_dataset(tmp_path / "s.nc") as ds:
        ds = ds.load()
    flat = flatten_sweep(ds)
    vc = ds["critical_speed"].values
    assert flat["critical_speed"].dims == ("sweep_case", "y", "x")
    np.testing.assert_array_equal(flat["critical_speed"].values,
                                  vc.reshape(-1, *vc.shape[-2:]))
    k = 7
    i, j, m = np.unravel_index(k, vc.shape[:3])
    assert float(flat["axis_angle"][k]) == float(ds["axis_angle"][i])
    assert float(flat["frequency_ratio"][k]) == float(ds["frequency_ratio"][j])
    assert float(flat["damping_ratio"][k]) == float(ds["damping_ratio"][m])
    write_map(flat, tmp_path / "flat.nc")
    errors, warnings = check(tmp_path / "flat.nc", tmp_path)
    assert errors == [] and warnings == [], (errors, warnings)
