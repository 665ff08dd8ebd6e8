"""`wakeflutter report` describes the field file the map was made from, wherever it runs.

A map recorded its case file by the relative name it was given; the report looked for the
case's field file relative to the folder it ran in first, so that run from another folder
holding a file of the same name it described that other field as the map's (silently
wrong). The map now records each input's absolute path and SHA-256 (``input_files``), and
the report describes a file only when its contents are the recorded ones.
"""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

import pytest
import xarray as xr

from wakeflutter.cli.main import main

from .helpers import DRAKE_CONDUCTOR_TOML

ROOT = Path(__file__).parents[1]
LAMINAR = ROOT / "data" / "cylinder_wake_re100.nc"
URANS = ROOT / "data" / "cylinder_wake_urans_re3e4.nc"

CASE = """title = "P1 laminar"
""" + DRAKE_CONDUCTOR_TOML + """[field]
file = "field.nc"
[map]
speed_max = 60.0
x = { start = 4, stop = 24, num = 4 }
y = { start = -3, stop = 3, num = 3 }
"""


def _grid_line(path: Path) -> str:
    with xr.open_dataset(path) as f:
        return f"grid             {f.sizes['y']} (y) x {f.sizes['x']} (x)"


def _field_page(pdf: Path) -> str:
    pypdf = pytest.importorskip("pypdf")
    return pypdf.PdfReader(pdf).pages[2].extract_text()


@pytest.fixture
def two_folders(tmp_path, monkeypatch):
    """p1: the case and its (laminar) field, the map made there with a relative case
    name; p2: another field under the same name (the URANS one), the report run there."""
    p1, p2 = tmp_path / "p1", tmp_path / "p2"
    p1.mkdir()
    p2.mkdir()
    (p1 / "case.toml").write_text(CASE)
    shutil.copy(LAMINAR, p1 / "field.nc")
    shutil.copy(URANS, p2 / "field.nc")
    assert _grid_line(LAMINAR) != _grid_line(URANS)   # the test can tell them apart
    monkeypatch.chdir(p1)
    assert main(["map", "case.toml", "-o", "map.nc", "--no-plot"]) == 0
    monkeypatch.chdir(p2)
    return p1, p2


def test_the_report_describes_the_maps_field_not_the_one_here(two_folders):
    p1, p2 = two_folders
    assert main(["report", "../p1/map.nc", "-o", "r.pdf"]) == 0
    page = _field_page(p2 / "r.pdf")
    assert _grid_line(LAMINAR) in page and _grid_line(URANS) not in page
    assert "verified" in page and "not verified" not in page


def test_the_map_records_each_inputs_path_and_digest(two_folders):
    p1, _ = two_folders
    with xr.open_dataset(p1 / "map.nc") as ds:
        entries = {e["key"]: e for e in json.loads(ds.attrs["input_files"])}
    for key, path in (("case file", p1 / "case.toml"), ("[field] file", p1 / "field.nc")):
        assert Path(entries[key]["path"]) == path
        assert entries[key]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert entries["[field] file"]["name"] == "field.nc"


def test_a_field_file_changed_since_the_map_is_not_described(two_folders):
    p1, p2 = two_folders
    shutil.copy(URANS, p1 / "field.nc")      # same name, beside the case: other contents
    assert main(["report", "../p1/map.nc", "-o", "r.pdf"]) == 0
    page = _field_page(p2 / "r.pdf")
    assert "differ" in page and "NOT described" in page
    assert _grid_line(URANS) not in page and _grid_line(LAMINAR) not in page


def test_a_map_without_digests_still_reports_and_says_not_verified(two_folders):
    p1, p2 = two_folders
    with xr.open_dataset(p1 / "map.nc") as ds:
        old = ds.load()
    del old.attrs["input_files"]              # as a map made before they were recorded
    old.to_netcdf(p1 / "old.nc")
    assert main(["report", "../p1/old.nc", "-o", "r.pdf"]) == 0
    page = _field_page(p2 / "r.pdf")
    assert _grid_line(LAMINAR) in page          # beside the map's case, not here
    assert re.search(r"not\s+verified", page)


def test_field_on_the_command_line_is_checked_against_the_digest(two_folders):
    p1, p2 = two_folders
    assert main(["report", "../p1/map.nc", "-o", "r.pdf", "--field", "field.nc"]) == 0
    assert "NOT the file the map's case names" in _field_page(p2 / "r.pdf")
    shutil.copy(LAMINAR, p2 / "copy.nc")
    assert main(["report", "../p1/map.nc", "-o", "r.pdf", "--field", "copy.nc"]) == 0
    page = _field_page(p2 / "r.pdf")
    assert "NOT the file" not in page and "verified" in page


@pytest.mark.parametrize("target", ["../p1/field.nc", "../p1/case.toml"])
def test_report_from_elsewhere_never_writes_onto_the_maps_inputs(two_folders, target,
                                                                capsys):
    """The inputs protected were found from the relative case name, here: run from
    another folder, the map's own field and case files were not known as its inputs
    (only the output's suffix, not a figure's, kept them)."""
    p1, _ = two_folders
    before = {p.name: p.read_bytes() for p in p1.iterdir() if p.is_file()}
    capsys.readouterr()
    assert main(["report", "../p1/map.nc", "-o", target]) == 2
    assert "is an input of this run" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in p1.iterdir() if p.is_file()} == before


# --- every output of a case records its inputs, not only maps ----------------------------

TURBULENT = CASE + """[turbulence]
intensity_u = 0.1
intensity_v = 0.05
length_scale = 60.0
"""


@pytest.mark.parametrize("command", ["response", "response-map", "simulate"])
def test_responses_and_simulations_record_their_input_files(tmp_path, monkeypatch, command):
    """The file records the case file and the field file it names, each by its absolute
    path and the SHA-256 of its bytes (computed here with hashlib, apart from the code),
    in the form ``report`` reads (:func:`wakeflutter.report.recorded_inputs`)."""
    from wakeflutter.report import recorded_inputs

    shutil.copy(LAMINAR, tmp_path / "field.nc")
    (tmp_path / "case.toml").write_text(TURBULENT)
    monkeypatch.chdir(tmp_path)              # the case given by a relative name
    out = tmp_path / "out.nc"
    args = {"response": ["--x", "8", "--y", "0.5", "--speeds", "4", "--no-progress"],
            "response-map": ["--speeds", "4", "--no-progress"],
            "simulate": ["--x", "8", "--y", "0.5", "--speed", "4", "--duration", "2"]}
    assert main([command, "case.toml", "-o", str(out), *args[command]]) == 0
    with xr.open_dataset(out) as ds:
        entries = recorded_inputs(ds)
    assert entries is not None, "no input_files recorded"
    want = {str(tmp_path / name): hashlib.sha256((tmp_path / name).read_bytes()).hexdigest()
            for name in ("case.toml", "field.nc")}
    assert {e["path"]: e["sha256"] for e in entries} == want
    assert [e["key"] for e in entries] == ["case file", "[field] file"]
    assert [e["name"] for e in entries] == ["case.toml", "field.nc"]
