"""Field files that name other files (a ParaView ``.pvd``, a VTK ``.vtm``, an EnSight
``.case``, a DaVis ``.set``): the digests that tell whether an input is still the one a
map was made from cover the files they name.

A ``--resume`` hashed only the ``.pvd`` the case names: after its ``wake_0.vtr`` was
replaced by another wake, the resumed map took its first rows from the old field and the
rest from the new one (exit 0), and ``report`` called the changed field "verified".
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import wakeflutter as wf
from wakeflutter.errors import UsageError
from wakeflutter.io.cf import file_digest
from wakeflutter.io.members import member_files
from wakeflutter.report import find_field_file

ROOT = Path(__file__).parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
import make_reader_samples as samples  # noqa: E402

pyvista = pytest.importorskip("pyvista", reason="the VTK readers need the 'cfd' extra")

REF = xr.load_dataset(ROOT / "data" / "cylinder_wake_re100.nc")

CASE = """title = "pvd"
[conductor]
diameter = 1.0
mass = 2061.9
frequencies = [1.0, 1.1]
damping_ratios = [0.005, 0.005]
axis_angle = 10.0
drag_coefficient = 1.0
[field]
file = "series.pvd"
diameter = 1.0
reference_speed = 12.0
[map]
speed_max = 2135.0
x = { start = 4, stop = 20, num = 5 }
y = { start = -3, stop = 3, num = 4 }
"""


def _files_below(folder: Path) -> set[Path]:
    return {q for q in folder.rglob("*") if q.is_file()}


def _replace_member(path: Path, scale: float) -> None:
    """The .vtr of the wake with its velocities times ``scale`` (another wake), written
    where the collection's one is."""
    scaled = REF.copy(deep=True)
    scaled["phi_x"] = REF.phi_x * scale
    scaled["phi_y"] = REF.phi_y * scale
    other = path.parent / "other"
    other.mkdir(exist_ok=True)
    out, _ = samples.vtk_files(scaled, other)
    os.replace(out["vtr"], path)


def test_each_index_format_lists_the_files_its_reader_opens(tmp_path):
    """The members found are the files the writers made for the index file (listed
    from the folders, independently of the code under test)."""
    vtk_dir, ens_dir, asc_dir = (tmp_path / n for n in ("vtk", "ens", "asc"))
    for d in (vtk_dir, ens_dir, asc_dir):
        d.mkdir()
    out, _ = samples.vtk_files(REF, vtk_dir)
    assert member_files(out["pvd"]) == [vtk_dir / "series_0.vtr"]
    assert set(member_files(out["vtm"])) == _files_below(vtk_dir / "blocks")
    assert member_files(out["vtr"]) == []
    case, _ = samples.ensight_case(REF, ens_dir)
    # VTK's writer names the geometry and the two steps of the velocity in the case
    # (``wake.0.*****_n.UMean``); its BlockId files are not named, not read
    assert member_files(case) == [ens_dir / n for n in (
        "wake.0.00000.geo", "wake.0.00000_n.UMean", "wake.0.00001_n.UMean")]
    case, _ = samples.ensight_ascii_case(REF, asc_dir)
    assert set(member_files(case)) == {asc_dir / "wake_ascii.geo", asc_dir / "wake_ascii.U"}
    assert member_files(tmp_path) == []       # a folder is hashed whole


def test_a_davis_set_lists_its_folder(tmp_path):
    pytest.importorskip("lvpyio", reason="DaVis files need the 'davis' extra")
    path, _ = samples.davis_set(REF, tmp_path)
    below = _files_below(tmp_path / "mean")
    assert below and set(member_files(path)) == below


def test_the_digest_of_an_index_file_changes_with_a_file_it_names(tmp_path):
    out, opts = samples.vtk_files(REF, tmp_path)
    plain = hashlib.sha256(out["vtr"].read_bytes()).hexdigest()
    assert file_digest(out["vtr"]) == plain            # a lone file: its plain SHA-256
    before = file_digest(out["pvd"])
    _replace_member(tmp_path / "series_0.vtr", 1.5)
    assert file_digest(out["pvd"]) != before
    # and the reader does read the replaced file: the change is one the map would see
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = wf.read_field(out["pvd"], **opts)
    np.testing.assert_allclose(ds.phi_x, 1.5 * REF.phi_x, rtol=0, atol=1e-12)
    (tmp_path / "series_0.vtr").unlink()
    assert file_digest(out["pvd"]) not in (before, plain)   # a missing member: a change


@pytest.fixture
def pvd_case(tmp_path):
    samples.vtk_files(REF, tmp_path)
    (tmp_path / "case.toml").write_text(CASE)
    return tmp_path


def test_resume_refuses_when_a_file_the_pvd_names_changed(pvd_case):
    from wakeflutter import runner

    out = pvd_case / "m.nc"
    assert runner.run_map(pvd_case / "case.toml", out, chunk_size=5, stop_after=1) is None
    _replace_member(pvd_case / "series_0.vtr", 0.5)
    with pytest.raises(UsageError, match="different case") as info:
        runner.run_map(pvd_case / "case.toml", out, chunk_size=5, resume=True)
    assert "series_0.vtr" in str(info.value)
    assert not out.exists()


def test_the_map_records_the_files_the_pvd_names_and_report_sees_a_change(pvd_case):
    from wakeflutter import runner

    out = pvd_case / "m.nc"
    runner.run_map(pvd_case / "case.toml", out, chunk_size=5)
    with xr.open_dataset(out) as ds:
        ds.load()
    entries = {e["name"]: e for e in json.loads(ds.attrs["input_files"])}
    member = pvd_case / "series_0.vtr"
    assert entries["series_0.vtr"]["path"] == str(member)
    assert entries["series_0.vtr"]["sha256"] == hashlib.sha256(member.read_bytes()).hexdigest()
    assert "verified" in find_field_file(ds, out)[2]
    _replace_member(member, 0.5)
    path, _, note = find_field_file(ds, out)
    assert path is None and "differ" in note and "NOT described" in note


def test_the_files_the_pvd_names_are_inputs_no_output_may_replace(pvd_case):
    from wakeflutter.cli.common import case_inputs

    inputs = {Path(p).absolute() for p in case_inputs(pvd_case / "case.toml")}
    assert (pvd_case / "series_0.vtr").absolute() in inputs
