"""Output names must say what is written (a careless user's trial: ``map CASE -o x.png``
wrote netCDF into x.png, and every figure was a PNG whatever its name): a netCDF output
needs .nc (.nc4, .netcdf, .cdf), a figure a suffix matplotlib writes, the report .pdf;
anything else is a one-line usage error (exit 2) before any computation."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from wakeflutter.cli.main import main

ROOT = Path(__file__).parents[1]
FIELD = str(ROOT / "data" / "cylinder_wake_re100.nc")


@pytest.fixture()
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    text = (ROOT / "examples" / "gaussian.toml").read_text()
    Path("g.toml").write_text(text.replace("num = 81", "num = 5").replace("num = 57",
                                                                          "num = 4"))
    shutil.copy(ROOT / "examples" / "subspan.toml", "s.toml")
    return tmp_path


POINT = ["--x", "10", "--y", "-1"]
REFUSED = [
    (["map", "g.toml", "-o", "x.png", "--no-plot"], "-o x.png", "writes netCDF"),
    (["map", "g.toml", "-o", "x", "--no-plot"], "-o x", "no suffix"),
    (["map", "g.toml", "-o", "m.nc", "--plot", "m.nc4"], "--plot m.nc4",
     ".nc4 is not a figure format"),
    (["map", "g.toml", "-o", "m.nc", "--plot", "m.txt"], "--plot m.txt", "figure"),
    (["point", "g.toml", *POINT, "--plot", "locus.nc"], "--plot locus.nc", "figure"),
    (["point", "g.toml", *POINT, "--plot", "locus.pgf"], "--plot locus.pgf", "figure"),
    (["simulate", "g.toml", *POINT, "--speed", "9", "--duration", "50", "-o", "s.csv"],
     "-o s.csv", "writes netCDF"),
    (["simulate", "g.toml", *POINT, "--speed", "9", "--duration", "50", "--plot", "s"],
     "--plot s", "no suffix"),
    (["response", "s.toml", *POINT, "-o", "r.png"], "-o r.png", "writes netCDF"),
    (["response", "s.toml", *POINT, "-o", "r.nc", "--plot", "r.doc"], "--plot r.doc",
     "figure"),
    (["response-map", "s.toml", "-o", "rm.json"], "-o rm.json", "writes netCDF"),
    (["response-map", "s.toml", "-o", "rm.nc", "--plot", "rm.hdf"], "--plot rm.hdf", "figure"),
    (["compare", "a.nc", "b.nc", "-o", "c.png"], "-o c.png", "writes netCDF"),
    (["compare", "a.nc", "b.nc", "--plot", "c.h5"], "--plot c.h5", "figure"),
    (["field", "import", FIELD, "-o", "f.png"], "-o f.png", "writes netCDF"),
    (["field", "plot", FIELD, "-o", "f.nc"], "-o f.nc", "figure"),
    (["report", "a.nc", "-o", "r.png"], "-o r.png", "expected a name ending in .pdf"),
]


@pytest.mark.parametrize(("argv", "names", "says"), REFUSED, ids=[" ".join(a[0][:1] + a[0][-2:])
                                                                  for a in REFUSED])
def test_an_output_whose_name_says_another_format_is_refused(here, capsys, argv, names, says):
    before = sorted(p.name for p in here.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and names in err and says in err, err
    assert sorted(p.name for p in here.iterdir()) == before      # nothing written


def test_a_figure_is_written_in_the_format_its_name_asks_for(here):
    assert main(["field", "plot", FIELD, "-o", "f.svg"]) == 0
    assert b"<svg" in Path("f.svg").read_bytes()[:400]
    assert main(["map", "g.toml", "-o", "m.NC", "--plot", "m.pdf"]) == 0
    assert Path("m.pdf").read_bytes()[:5] == b"%PDF-"
    assert Path("m.NC").read_bytes()[:3] in (b"CDF", b"\x89HD")  # netCDF classic or HDF5
    assert main(["point", "g.toml", *POINT, "--plot", "l.jpg"]) == 0
    assert Path("l.jpg").read_bytes()[:3] == b"\xff\xd8\xff"     # JPEG
    assert main(["map", "g.toml", "-o", "/dev/null", "--plot", "/dev/null"]) == 0
