"""Every kind of bad input, in one table: what the user typed or brought, the exit code,
and words the single-line message must contain. Run through the real CLI entry point
(in-process), which must print one line on stderr and no traceback."""

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xarray as xr

from wakeflutter.cli.main import main
from wakeflutter.errors import UsageError

from .helpers import CASE_TOML

GOOD_CASE = CASE_TOML
# the same with [span]: the span's modes give the frequencies ([conductor] frequencies
# is refused there as having no effect)
SPAN_CASE = GOOD_CASE.replace("frequencies = [1.0, 1.1]\n", "")


def _grid_csv(path, **cols):
    gx, gy = np.meshgrid(np.linspace(2, 12, 11), np.linspace(-2, 2, 9))
    data = {"x": gx.ravel(), "y": gy.ravel(), "u": np.ones(gx.size), "v": np.zeros(gx.size)}
    data.update({k: (v(gx, gy) if callable(v) else v) for k, v in cols.items()})
    pd.DataFrame(data).to_csv(path, index=False)


def _good_nc(path):
    gx, gy = np.meshgrid(np.linspace(2, 12, 11), np.linspace(-2, 2, 9))
    xr.Dataset({"phi_x": (("y", "x"), np.ones(gx.shape)),
                "phi_y": (("y", "x"), np.zeros(gx.shape))},
               coords={"x": ("x", gx[0], {"units": "1"}),
                       "y": ("y", gy[:, 0], {"units": "1"})}).to_netcdf(path)


def _replace(old, new):
    return lambda d: (d / "case.toml").write_text(GOOD_CASE.replace(old, new))


def _case_file(d):
    (d / "case.toml").write_text(GOOD_CASE)


def _case_on_field(d):
    _good_nc(d / "f.nc")
    (d / "case.toml").write_text(GOOD_CASE.replace('[field]\nmodel = "gaussian-wake"',
                                                   '[field]\nfile = "f.nc"'))


def _case_with_previous(d):
    """A good case and the previous run's outputs, which a refused run must keep."""
    _case_file(d)
    (d / "m.nc").write_bytes(b"previous map")
    (d / "m.png").write_bytes(b"previous plot")


def _device(path, minor):
    """A private node of a memory device (1, minor): 3 null, 5 zero, 7 full. The tests never
    aim at the system's /dev (a regression would replace it, as root)."""
    import stat

    try:
        os.mknod(path, stat.S_IFCHR | 0o666, os.makedev(1, minor))
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot create a device node here ({exc.strerror})")


def _socket(path):
    import socket

    s = socket.socket(socket.AF_UNIX)
    s.bind(str(path))
    s.close()


def _overclaimed_state(d):
    """A resumable run whose state then claims chunks done that the part never got (a
    crash between the two writes, or a hand edit): the resume published them as no-data
    with no reason, exit 0."""
    import json

    from wakeflutter.runner import run_map

    _case_file(d)
    run_map(d / "case.toml", d / "m.nc", chunk_size=3, stop_after=1)
    state = json.loads((d / ".m.nc.part.json").read_text())
    state["done"] = [0, 1]
    (d / ".m.nc.part.json").write_text(json.dumps(state))


def _damaged_part(d):
    """A resumable run whose part file was then overwritten with junk."""
    from wakeflutter.runner import run_map

    _case_file(d)
    run_map(d / "case.toml", d / "m.nc", chunk_size=3, stop_after=1)
    (d / ".m.nc.part").write_bytes(b"CDF\x02" + b"\x00" * 40)


SPAN = "[span]\nlength = 60.0\ntension = 2e4\n"


def _append(text):
    return lambda d: (d / "case.toml").write_text(GOOD_CASE + text)


def _append_span(text):
    return lambda d: (d / "case.toml").write_text(SPAN_CASE + text)


def _case_with_field(field_table):
    def make(d):
        text = GOOD_CASE.replace('[field]\nmodel = "gaussian-wake"', field_table)
        (d / "case.toml").write_text(text)
    return make


# (id, set-up writing files into the folder, CLI arguments, exit code, words in message)
ROWS = [
    # --- files --------------------------------------------------------------------------
    ("case missing", lambda d: None, ["point", "{d}/nope.toml", "--x", "5", "--y", "0"], 1,
     ["nope.toml", "no such"]),
    ("case is a directory", lambda d: (d / "dir.toml").mkdir(),
     ["point", "{d}/dir.toml", "--x", "5", "--y", "0"], 1, ["directory"]),
    ("case not UTF-8", lambda d: (d / "case.toml").write_bytes(b"title = \"\xff\xfe\"\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["UTF-8"]),
    ("field file missing", _case_with_field('[field]\nfile = "absent.nc"'),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["absent.nc", "no such"]),
    ("field file empty", lambda d: (d / "e.nc").write_bytes(b""),
     ["field", "info", "{d}/e.nc"], 1, ["empty"]),
    ("netCDF truncated", lambda d: (_good_nc(d / "g.nc"), (d / "t.nc").write_bytes(
        (d / "g.nc").read_bytes()[:300])),
     ["field", "info", "{d}/t.nc"], 1, ["t.nc", "netCDF"]),
    ("netCDF corrupt", lambda d: (d / "c.nc").write_bytes(b"CDF\x01" + os.urandom(400)),
     ["field", "info", "{d}/c.nc"], 1, ["c.nc"]),
    ("junk named .nc", lambda d: (d / "j.nc").write_bytes(b"hello world" * 10),
     ["field", "info", "{d}/j.nc"], 1, ["not a netCDF"]),
    ("binary junk named .csv", lambda d: (d / "b.csv").write_bytes(b"\x00\x01\x02" * 100),
     ["field", "info", "{d}/b.csv"], 1, ["binary"]),
    ("wrong encoding (UTF-16)", lambda d: (d / "u.csv").write_bytes(
        "x,y,u,v\n1,2,3,4\n".encode("utf-16")),
     ["field", "info", "{d}/u.csv"], 1, ["u.csv"]),
    ("directory as field", lambda d: (d / "fdir").mkdir(),
     ["field", "info", "{d}/fdir"], 1, ["fdir", "time folders"]),
    # --- fields -------------------------------------------------------------------------
    ("no velocity variables", lambda d: xr.Dataset(
        {"temperature": (("y", "x"), np.zeros((5, 5)))},
        coords={"x": np.arange(5.0), "y": np.arange(5.0)}).to_netcdf(d / "nv.nc"),
     ["field", "info", "{d}/nv.nc", "--length-unit", "D"], 1, ["temperature", "velocity"]),
    ("no coordinate columns", lambda d: (d / "nc.csv").write_text("a,b,u,v\n1,2,3,4\n" * 20),
     ["field", "info", "{d}/nc.csv"], 1, ["columns found", "a, b"]),
    ("non-numeric cell", lambda d: (_grid_csv(d / "n.csv"), (d / "n.csv").write_text(
        (d / "n.csv").read_text().replace("\n2.0,-2.0,1.0", "\n2.0,-2.0,oops", 1))),
     ["field", "info", "{d}/n.csv", "--length-unit", "D", "--reference-speed", "1"], 1,
     ["oops", "row"]),
    ("infinite value", lambda d: _grid_csv(d / "i.csv", u=lambda gx, gy: np.where(
        gx.ravel() > 11, np.inf, 1.0)),
     ["field", "info", "{d}/i.csv", "--length-unit", "D", "--reference-speed", "1"], 1,
     ["infinite"]),
    ("conflicting duplicate points", lambda d: (_grid_csv(d / "dup.csv"), open(
        d / "dup.csv", "a").write("2.0,-2.0,0.5,0.0\n")),
     ["field", "info", "{d}/dup.csv", "--length-unit", "D", "--reference-speed", "1"], 1,
     ["duplicated", "conflicting"]),
    ("single column of points", lambda d: pd.DataFrame(
        {"x": np.zeros(20), "y": np.linspace(0, 1, 20), "u": 1.0, "v": 0.0}).to_csv(
        d / "one.csv", index=False),
     ["field", "info", "{d}/one.csv", "--length-unit", "D", "--reference-speed", "1"], 1,
     ["at least 4"]),
    ("nearly regular grid", lambda d: _grid_csv(d / "nr.csv", x=lambda gx, gy: gx.ravel()
                                                + np.random.default_rng(0).normal(
                                                    0, 0.003, gx.size)),
     ["field", "info", "{d}/nr.csv", "--length-unit", "D", "--reference-speed", "1"], 1,
     ["almost a regular"]),
    ("non-monotonic coordinates", lambda d: xr.Dataset(
        {"phi_x": (("y", "x"), np.ones((5, 5))), "phi_y": (("y", "x"), np.zeros((5, 5)))},
        coords={"x": [0.0, 1.0, 3.0, 2.0, 4.0], "y": np.arange(5.0)}).to_netcdf(
        d / "nm.nc"),
     ["field", "info", "{d}/nm.nc", "--length-unit", "D"], 1, ["monotonic"]),
    ("unknown length unit", lambda d: (d / "uu.csv").write_text(
        "x [furlong],y [furlong],u,v\n" + "".join(f"{i % 5},{i // 5},1,0\n"
                                                   for i in range(25))),
     ["field", "info", "{d}/uu.csv", "--reference-speed", "1"], 1, ["furlong"]),
    ("dimensional velocities, no reference speed", lambda d: _grid_csv(d / "dv.csv"),
     ["field", "info", "{d}/dv.csv", "--length-unit", "D"], 1, ["reference_speed"]),
    # --- coefficient tables -------------------------------------------------------------
    ("too few angles", lambda d: ((d / "t.csv").write_text("alpha,cd,cl\n0,1,0\n5,1,0\n"),
                                  (d / "case.toml").write_text(GOOD_CASE.replace(
                                      "drag_coefficient = 1.0", 'coefficients = "t.csv"'))),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["at least 4"]),
    ("negative drag in table", lambda d: (
        (d / "t.csv").write_text("alpha,cd,cl\n-10,1,0\n0,-1,0\n5,1,0\n10,1,0\n"),
        (d / "case.toml").write_text(GOOD_CASE.replace("drag_coefficient = 1.0",
                                                       'coefficients = "t.csv"'))),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["drag coefficient", "0 deg"]),
    ("angle outside the table at a point", lambda d: (
        (d / "t.csv").write_text("alpha,cd,cl\n5,1,0\n6,1,0\n7,1,0\n8,1,0\n"),
        (d / "case.toml").write_text(GOOD_CASE.replace("drag_coefficient = 1.0",
                                                       'coefficients = "t.csv"'))),
     ["point", "{d}/case.toml", "--x", "8", "--y", "0.5"], 1, ["outside the table", "deg"]),
    # --- case files ---------------------------------------------------------------------
    ("TOML syntax error", lambda d: (d / "case.toml").write_text("title = \n[conductor\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["TOML", "line 1"]),
    ("unknown key with suggestion", _replace("mass = 1.628", "mas = 1.628"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["'mas'", "did you mean 'mass'"]),
    ("unknown table", lambda d: (d / "case.toml").write_text(GOOD_CASE + "\n[fluids]\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["fluids", "fluid"]),
    ("missing required key", _replace("diameter = 0.0281\n", ""),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["diameter", "missing"]),
    ("wrong type", _replace("mass = 1.628", 'mass = "heavy"'),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["mass", "number"]),
    ("mass <= 0", _replace("mass = 1.628", "mass = 0"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["mass", "> 0"]),
    ("diameter <= 0", _replace("diameter = 0.0281", "diameter = -1"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["diameter", "> 0"]),
    ("density <= 0", lambda d: (d / "case.toml").write_text(
        GOOD_CASE + "\n[fluid]\ndensity = 0.0\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["density", "> 0"]),
    ("frequency <= 0", _replace("frequencies = [1.0, 1.1]", "frequencies = [1.0, 0.0]"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["frequencies[1]", "> 0"]),
    ("damping < 0", _replace("[0.005, 0.005]", "[-0.1, 0.005]"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["damping_ratios[0]", ">= 0"]),
    ("damping >= 1", _replace("[0.005, 0.005]", "[0.005, 1.0]"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["damping_ratios[1]", "< 1"]),
    ("speed_max <= 0", _replace("speed_max = 60.0", "speed_max = 0.0"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["speed_max", "> 0"]),
    ("grid num < 1", _replace("num = 3 }\ny", "num = 0 }\ny"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["num", ">= 1"]),
    ("grid stop < start", _replace("start = 5, stop = 10", "start = 10, stop = 5"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["stop", "start"]),
    ("unknown field model", _replace('model = "gaussian-wake"', 'model = "gausian-wake"'),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["did you mean 'gaussian-wake'"]),
    ("relative path resolved to the case folder", lambda d: (
        (d / "sub").mkdir(), _good_nc(d / "sub" / "f.nc"),
        (d / "sub" / "case.toml").write_text(GOOD_CASE.replace(
            '[field]\nmodel = "gaussian-wake"', '[field]\nfile = "f.nc"'))),
     ["point", "{d}/sub/case.toml", "--x", "5", "--y", "0"], 0, []),
    # --- spans and turbulence (issue #7) -------------------------------------------------
    ("span without length", _append("[span]\ntension = 2e4\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["[span]", "length"]),
    ("span without stiffness", _append("[span]\nlength = 60.0\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["tension", "bending_stiffness"]),
    ("span with torsion", lambda d: (d / "case.toml").write_text(GOOD_CASE.replace(
        "drag_coefficient = 1.0\n", "drag_coefficient = 1.0\ndegrees_of_freedom = \"xyt\"\n"
        "inertia = 1e-4\ntorsion_frequency = 2.0\n", 1) + SPAN),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["translational", "xyt"]),
    ("span too few points", _append("[span]\nlength = 60.0\ntension = 2e4\nmodes = 5\n"
                                    "points = 6\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["points = 6", "at least 10"]),
    ("span profile not increasing", _append(SPAN + "[span.profile]\nz = [0.0, 0.6, 0.5]\n"
                                            "dy = [0, 1, 0]\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["profile.z", "increasing"]),
    ("span profile length mismatch", _append(SPAN + "[span.profile]\nz = [0.0, 1.0]\n"
                                             "dy = [0, 1, 0]\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["profile.dy", "2 values"]),
    ("clamped with tension", _append("[span]\nlength = 60.0\ntension = 2e4\n"
                                     "boundary = \"clamped\"\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["clamped", "without tension"]),
    ("modes file missing", _append_span("[span]\nlength = 60.0\nmodes_file = \"m.csv\"\n"
                                   "mode_frequencies = [1.0]\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["m.csv", "no such"]),
    ("modes file without z", lambda d: (
        (d / "m.csv").write_text("s_m,mode_1\n0,0\n1,1\n"),
        (d / "case.toml").write_text(SPAN_CASE + "[span]\nlength = 1.0\nmodes_file = "
                                     "\"m.csv\"\nmode_frequencies = [1.0]\n")),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["no 'z' column", "s_m"]),
    ("response without turbulence", lambda d: (d / "case.toml").write_text(GOOD_CASE),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["[turbulence]"]),
    ("turbulence without intensity", _append("[turbulence]\nlength_scale = 40.0\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["intensity_u"]),
    ("turbulence table missing", _append("[turbulence]\nspectrum = \"table\"\n"
                                         "table = \"s.csv\"\ntable_speed = 10.0\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["s.csv", "no such"]),
    ("turbulence table negative", lambda d: (
        (d / "s.csv").write_text("frequency,psd_u,psd_v\n0.1,1,1\n0.2,-1,1\n"),
        (d / "case.toml").write_text(GOOD_CASE + "[turbulence]\nspectrum = \"table\"\n"
                                     "table = \"s.csv\"\ntable_speed = 10.0\n")),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["row 3", "negative"]),
    ("response speeds not positive", _append("[turbulence]\nintensity_u = 0.1\n"
                                             "intensity_v = 0.1\nlength_scale = 40.0\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "--speeds", "0", "3"], 2,
     ["speeds", "positive"]),
    ("response with a sweep", _append("[turbulence]\nintensity_u = 0.1\nintensity_v = 0.1\n"
                                      "length_scale = 40.0\n[sweep]\n"
                                      "\"conductor.axis_angle\" = [0.0, 10.0]\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["[sweep]"]),
    ("sag with a frequency ratio", _append("[span]\nlength = 60.0\ntension = 2e4\n"
                                           "axial_stiffness = 3.5e7\nfrequency_ratio = 1.1\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["axial_stiffness",
                                                              "frequency_ratio"]),
    ("modes file with sag", _append("[span]\nlength = 1.0\nmodes_file = \"m.csv\"\n"
                                    "mode_frequencies = [1.0]\naxial_stiffness = 3.5e7\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["axial_stiffness",
                                                              "modes_file"]),
    ("modal masses count", _append("[span]\nlength = 1.0\nmodes_file = \"m.csv\"\n"
                                   "mode_frequencies = [1.0, 2.0]\nmodal_masses = [1.0]\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["modal_masses", "2 values"]),
    # --- usage --------------------------------------------------------------------------
    ("unknown option", lambda d: (d / "case.toml").write_text(GOOD_CASE),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0", "--frobnicate"], 2, ["frobnicate"]),
    ("missing --x", lambda d: (d / "case.toml").write_text(GOOD_CASE),
     ["point", "{d}/case.toml", "--y", "0"], 2, ["--x"]),
    ("bad --workers", lambda d: (d / "case.toml").write_text(GOOD_CASE),
     ["map", "{d}/case.toml", "--workers", "0", "-o", "{d}/m.nc"], 2, ["--workers"]),
    # more local worker processes than 4 per core: refused before any is started (1000
    # started 1000 processes, load average > 100)
    ("--workers 100000", lambda d: (d / "case.toml").write_text(GOOD_CASE),
     ["map", "{d}/case.toml", "--workers", "100000", "-o", "{d}/m.nc"], 2,
     ["--workers 100000", "core(s)", "--scheduler"]),
    ("bad --reference-speed", lambda d: _grid_csv(d / "g.csv"),
     ["field", "info", "{d}/g.csv", "--reference-speed", "fast"], 2, ["reference-speed"]),
    # --- issue #12 class 3: outputs never destroy inputs ---------------------------------
    ("-o is the case file", _case_file,
     ["map", "{d}/case.toml", "-o", "{d}/case.toml"], 2, ["input of this run", "case.toml"]),
    ("-o is the case's field file", _case_on_field,
     ["map", "{d}/case.toml", "-o", "{d}/f.nc"], 2, ["input of this run", "f.nc"]),
    ("-o is a symlink to the field file", lambda d: (_case_on_field(d),
                                                     (d / "l.nc").symlink_to(d / "f.nc")),
     ["map", "{d}/case.toml", "-o", "{d}/l.nc"], 2, ["input of this run"]),
    ("-o is a hard link to the field file", lambda d: (_case_on_field(d),
                                                       os.link(d / "f.nc", d / "h.nc")),
     ["map", "{d}/case.toml", "-o", "{d}/h.nc"], 2, ["input of this run"]),
    ("-o is the coefficient table", lambda d: (
        (d / "t.csv").write_text("alpha,cd,cl\n-10,1,0\n0,1,0\n5,1,0\n10,1,0\n"),
        (d / "case.toml").write_text(GOOD_CASE.replace("drag_coefficient = 1.0",
                                                       'coefficients = "t.csv"'))),
     ["map", "{d}/case.toml", "-o", "{d}/t.csv"], 2, ["input of this run", "t.csv"]),
    ("--plot equal to -o", _case_file,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--plot", "{d}/m.nc"], 2, ["same file"]),
    ("--plot is the case file", _case_file,
     ["point", "{d}/case.toml", "--x", "5", "--y", "0", "--plot", "{d}/case.toml"], 2,
     ["input of this run"]),
    ("field import onto its source", lambda d: _good_nc(d / "g.nc"),
     ["field", "import", "{d}/g.nc", "-o", "{d}/g.nc", "--length-unit", "D"], 2,
     ["input of this run", "g.nc"]),
    ("field plot onto its source", lambda d: _grid_csv(d / "x.csv"),
     ["field", "plot", "{d}/x.csv", "-o", "{d}/x.csv", "--length-unit", "D",
      "--reference-speed", "1"], 2, ["input of this run", "x.csv"]),
    ("simulate -o onto the case", _case_file,
     ["simulate", "{d}/case.toml", "--x", "5", "--y", "0", "--speed", "10", "--duration",
      "1", "-o", "{d}/case.toml"], 2, ["input of this run"]),
    # --- class 4: outputs onto non-regular files ------------------------------------------
    ("-o a character device", lambda d: (_case_file(d), _device(d / "zero", 5)),
     ["map", "{d}/case.toml", "-o", "{d}/zero"], 2, ["character device", "regular"]),
    ("-o a FIFO", lambda d: (_case_file(d), os.mkfifo(d / "fifo")),
     ["map", "{d}/case.toml", "-o", "{d}/fifo"], 2, ["FIFO"]),
    ("-o a socket", lambda d: (_case_file(d), _socket(d / "sock")),
     ["map", "{d}/case.toml", "-o", "{d}/sock"], 2, ["socket"]),
    ("-o a directory", lambda d: (_case_file(d), (d / "out.nc").mkdir()),
     ["map", "{d}/case.toml", "-o", "{d}/out.nc"], 2, ["is a directory"]),
    ("--plot a directory", lambda d: (_case_file(d), (d / "p").mkdir()),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--plot", "{d}/p"], 2, ["is a directory"]),
    ("field import -o a character device", lambda d: (_good_nc(d / "g.nc"),
                                                      _device(d / "full", 7)),
     ["field", "import", "{d}/g.nc", "-o", "{d}/full", "--length-unit", "D"], 2,
     ["character device"]),
    # --- class 6: every destination checked before computing -------------------------------
    ("-o folder missing", _case_with_previous,
     ["map", "{d}/case.toml", "-o", "{d}/nodir/m.nc"], 2, ["nodir", "does not exist"]),
    ("-o under a file", _case_with_previous,
     ["map", "{d}/case.toml", "-o", "{d}/case.toml/m.nc"], 2, ["case.toml", "not a folder"]),
    ("empty case path", _case_with_previous, ["map", "", "-o", "{d}/m.nc"], 2,
     ["empty case path"]),
    ("empty -o", _case_with_previous, ["map", "{d}/case.toml", "-o", ""], 2,
     ["empty file name"]),
    ("-o name too long", _case_with_previous,
     ["map", "{d}/case.toml", "-o", "{d}/" + "n" * 300 + ".nc"], 2, ["too long"]),
    ("-o name too long for its part files", _case_with_previous,
     ["map", "{d}/case.toml", "-o", "{d}/" + "n" * 250 + ".nc"], 2, ["too long", "at most"]),
    ("--plot folder missing keeps the map", _case_with_previous,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--plot", "{d}/nodir/m.png"], 2,
     ["nodir", "does not exist"]),
    ("-o a folder name", _case_with_previous, ["map", "{d}/case.toml", "-o", "{d}/"], 2,
     ["folder"]),
    ("simulate --plot folder missing", _case_with_previous,
     ["simulate", "{d}/case.toml", "--x", "5", "--y", "0", "--speed", "10", "--duration",
      "1", "-o", "{d}/m.nc", "--plot", "{d}/nodir/s.png"], 2, ["does not exist"]),
    ("response -o under a file", _append("[turbulence]\nintensity_u = 0.1\n"
                                         "intensity_v = 0.1\nlength_scale = 40.0\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "-o", "{d}/case.toml/r.nc"], 2,
     ["not a folder"]),
    ("non-UTF-8 byte in -o", _case_file, ["map", "{d}/case.toml", "-o", "{d}/\udcff.nc"], 2,
     ["not valid UTF-8"]),
    ("non-UTF-8 byte in the case path", _case_file,
     ["point", "{d}/\udcfe.toml", "--x", "5", "--y", "0"], 2, ["not valid UTF-8"]),
    # --- class 9: scheduler, exclusive options, sizes ---------------------------------------
    ("--workers with --scheduler", _case_file,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--workers", "2", "--scheduler",
      "tcp://127.0.0.1:8786"], 2, ["--scheduler", "not allowed with", "--workers"]),
    ("malformed scheduler address", _case_file,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--scheduler", "tcp://a b:x"], 2,
     ["not a scheduler address", "tcp://HOST:PORT"]),
    ("scheduler port out of range", _case_file,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--scheduler", "tcp://127.0.0.1:99999"], 2,
     ["not a scheduler address"]),
    ("bad --scheduler-timeout", _case_file,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--scheduler-timeout", "0", "--scheduler",
      "tcp://127.0.0.1:1"], 2, ["--scheduler-timeout", "> 0"]),
    ("[map] num = 10**9", _replace("num = 3 }\ny", "num = 1000000000 }\ny"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["1e+09 positions", "limit", "GiB"]),
    ("[map] 10**5 x 10**5 positions", _replace(
        "num = 3 }\ny = { start = -1, stop = 1, num = 3 }",
        "num = 100000 }\ny = { start = -1, stop = 1, num = 100000 }"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["1e+10 positions", "limit"]),
    ("[response] frequencies = 10**9", _append(
        "[turbulence]\nintensity_u = 0.1\nintensity_v = 0.1\nlength_scale = 40.0\n"
        "[response]\nfrequencies = 1000000000\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "-o", "{d}/r.nc"], 2,
     ["[response] frequencies", "limit"]),
    ("[response] 10**6 speeds", _append(
        "[turbulence]\nintensity_u = 0.1\nintensity_v = 0.1\nlength_scale = 40.0\n"
        "[response]\nspeeds = { start = 1, stop = 50, num = 1000000 }\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "-o", "{d}/r.nc"], 2,
     ["speeds x frequencies", "limit"]),
    ("[sweep] times the grid too large", lambda d: (d / "case.toml").write_text(
        GOOD_CASE.replace("num = 3 }\ny = { start = -1, stop = 1, num = 3 }",
                          "num = 300 }\ny = { start = -1, stop = 1, num = 300 }")
        + "[sweep]\n\"conductor.axis_angle\" = [" + ", ".join(str(i) for i in range(300))
        + "]\n"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["and [sweep]", "2.7e+07 positions"]),
    ("simulate --duration 1e10", _case_file,
     ["simulate", "{d}/case.toml", "--x", "5", "--y", "0", "--speed", "10", "--duration",
      "1e10"], 2, ["--duration", "samples", "limit"]),
    ("[sweep] of 10**6 combinations", _append(
        "[sweep]\n\"conductor.axis_angle\" = [" + ", ".join(str(i) for i in range(100))
        + "]\n\"conductor.mass\" = [" + ", ".join(str(1 + i) for i in range(100))
        + "]\n\"fluid.density\" = [" + ", ".join(str(1 + i / 100) for i in range(100))
        + "]\n"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["[sweep]", "combinations", "limit"]),
    # --- class 10: named errors ------------------------------------------------------------
    ("non-finite --x", _case_file, ["point", "{d}/case.toml", "--x", "nan", "--y", "0"], 2,
     ["--x", "finite"]),
    ("infinite --y", _case_file, ["point", "{d}/case.toml", "--x", "5", "--y", "inf"], 2,
     ["--y", "finite"]),
    ("overflowing --speed", _case_file,
     ["simulate", "{d}/case.toml", "--x", "5", "--y", "0", "--speed", "1e999",
      "--duration", "1"], 2, ["--speed", "finite"]),
    ("non-finite --duration", _case_file,
     ["simulate", "{d}/case.toml", "--x", "5", "--y", "0", "--speed", "10",
      "--duration=-inf"], 2, ["--duration", "finite"]),
    ("non-finite --speeds", _append("[turbulence]\nintensity_u = 0.1\nintensity_v = 0.1\n"
                                    "length_scale = 40.0\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "--speeds", "5", "nan"], 2,
     ["--speeds", "finite"]),
    ("mass = 1e308", _replace("mass = 1.628", "mass = 1e308"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["mass", "physical range"]),
    ("integer too large", _replace("mass = 1.628", "mass = 1" + "0" * 400),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["mass", "finite"]),
    ("infinite map coordinate", _replace("x = { start = 5, stop = 10, num = 3 }",
                                         "x = [5.0, inf]"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["x[1]", "finite"]),
    ("huge map coordinate", _replace("x = { start = 5, stop = 10, num = 3 }",
                                     "x = [5.0, 1e300]"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["x[1]", "physical"]),
    ("diameter of a planet", _replace("diameter = 0.0281", "diameter = 1e7"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["diameter", "physical range"]),
    ("TOML nested too deep", lambda d: (d / "case.toml").write_text(
        "x = " + "[" * 100000 + "]" * 100000 + "\n"),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 2, ["nested too deep"]),
    ("string values in [sweep]", _append("[sweep]\n\"conductor.section\" = "
                                         "[\"circular\", \"square\"]\n"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["section[0]", "expected a number"]),
    ("list values in [sweep]", _append("[sweep]\n\"conductor.frequencies\" = "
                                       "[[1.0, 1.1], [1.0, 1.2]]\n"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["frequencies[0]", "expected a number"]),
    ("modes file is a directory", lambda d: (
        (d / "m.csv").mkdir(), (d / "case.toml").write_text(
            SPAN_CASE + "[span]\nlength = 1.0\nmodes_file = \"m.csv\"\n"
            "mode_frequencies = [1.0]\n")),
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["m.csv", "directory"]),
    ("turbulence table is a directory", lambda d: (
        (d / "s.csv").mkdir(), (d / "case.toml").write_text(
            GOOD_CASE + "[turbulence]\nspectrum = \"table\"\ntable = \"s.csv\"\n"
            "table_speed = 10.0\n")),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "-o", "{d}/r.nc"], 1,
     ["s.csv", "directory"]),
    ("damaged .part.json on --resume", lambda d: (
        _case_file(d), _good_nc(d / ".m.nc.part"),
        (d / ".m.nc.part.json").write_text('{"fingerprint": "abc", "do')),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--resume"], 1,
     [".m.nc.part.json", "damaged", "without --resume"]),
    ("a .part.json of the wrong shape on --resume", lambda d: (
        _case_file(d), _good_nc(d / ".m.nc.part"),
        (d / ".m.nc.part.json").write_text('{"fingerprint": "abc"}')),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--resume"], 1,
     [".m.nc.part.json", "expected a JSON object with 'done'", "without --resume"]),
    ("field info of a pattern of snapshots", lambda d: None,
     ["field", "info", "{d}/B*.csv"], 2, ["a pattern of snapshot files", "--time-mean"]),
    ("a grid table without num", _replace("x = { start = 5, stop = 10, num = 3 }",
                                          "x = { start = 5, stop = 10 }"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2,
     ["missing num", "(expected { start = ..., stop = ..., num = ... })"]),
    ("a part state that claims chunks the part does not hold", _overclaimed_state,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--resume", "--chunk-size", "3"], 1,
     [".m.nc.part.json", "a digest for each chunk done", "without --resume"]),
    ("damaged .part on --resume", _damaged_part,
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--resume", "--chunk-size", "3"], 1,
     [".m.nc.part", "damaged", "without --resume"]),
    # accepted and ignored, or far too costly, before (a careless user's trial)
    ("wake_lift_points beyond any use", _replace(
        "drag_coefficient = 1.0\n", "drag_coefficient = 1.0\nwake_lift = \"diameter-average\"\n"
        "wake_lift_points = 20000\n"),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc"], 2, ["wake_lift_points", "must be <= 64"]),
    ("free-stream keys with spectrum = field", _append(
        "[turbulence]\nspectrum = \"field\"\nintensity_u = 0.1\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "-o", "{d}/r.nc"], 2,
     ["intensity_u", "free-stream spectrum", "remove them"]),
    ("table_speed with a von-karman spectrum", _append(
        "[turbulence]\nspectrum = \"von-karman\"\nintensity_u = 0.1\nintensity_v = 0.05\n"
        "length_scale = 50.0\ntable_speed = 10.0\n"),
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "-o", "{d}/r.nc"], 2,
     ["table_speed", "for spectrum = \"table\""]),
    ("response-map speed beyond 1e4 m/s", _append(
        "[turbulence]\nspectrum = \"von-karman\"\nintensity_u = 0.1\nintensity_v = 0.05\n"
        "length_scale = 50.0\n"),
     ["response-map", "{d}/case.toml", "-o", "{d}/r.nc", "--speeds", "1e5"], 2,
     ["--speeds", "<= 1e4 m/s"]),
    ("--resume of a part made before content fingerprints", lambda d: (
        _case_file(d), _good_nc(d / ".m.nc.part"),
        (d / ".m.nc.part.json").write_text('{"fingerprint": "abc", "done": [0]}')),
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--resume"], 2,
     ["different case", "without --resume"]),
]


@pytest.mark.parametrize("name, setup, argv, code, words", ROWS, ids=[r[0] for r in ROWS])
def test_bad_input(tmp_path, capsys, name, setup, argv, code, words):
    setup(tmp_path)
    before = _snapshot(tmp_path)
    args = [a.replace("{d}", str(tmp_path)) for a in argv]
    assert main(args) == code
    err = capsys.readouterr().err.strip()
    if code == 0:
        return
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for w in words:
        assert w.lower() in err.lower(), (w, err)
    # a refused or failed run publishes nothing and replaces nothing: every file as before,
    # no new file (the resumable part files of an interrupted run aside)
    assert _snapshot(tmp_path) == before


def _snapshot(folder):
    out = {}
    for p in sorted(Path(folder).rglob("*")):
        st = p.lstat()
        if p.is_symlink() or not p.is_file():
            out[str(p)] = (st.st_mode, os.readlink(p) if p.is_symlink() else None)
        else:
            out[str(p)] = (st.st_mode, hashlib.sha256(p.read_bytes()).hexdigest())
    return out


def test_edge_positions_are_no_data_with_reasons(tmp_path, capsys):
    """Outside the field, in reversed flow, outside the coefficient table: no-data in a
    map, counted by reason; never inf, never an exception."""
    gx, gy = np.meshgrid(np.linspace(0, 10, 21), np.linspace(-2, 2, 9))
    px = np.where((gx < 3) & (np.abs(gy) < 0.6), -0.2, 1.0)   # a recirculation bubble
    xr.Dataset({"phi_x": (("y", "x"), px), "phi_y": (("y", "x"), np.zeros(gx.shape))},
               coords={"x": ("x", gx[0], {"units": "1"}),
                       "y": ("y", gy[:, 0], {"units": "1"})}).to_netcdf(tmp_path / "f.nc")
    (tmp_path / "case.toml").write_text(GOOD_CASE.replace(
        '[field]\nmodel = "gaussian-wake"', '[field]\nfile = "f.nc"').replace(
        "x = { start = 5, stop = 10, num = 3 }", "x = [1.5, 5.0, 20.0]").replace(
        "y = { start = -1, stop = 1, num = 3 }", "y = [0.0, 1.0]"))
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--json"]) == 0
    import json

    summary = json.loads(capsys.readouterr().out)
    ds = xr.open_dataset(tmp_path / "m.nc")
    assert np.isfinite(ds.critical_speed.values[np.isfinite(ds.critical_speed.values)]).all()
    assert summary["no_data_reasons"]["reversed_or_stagnant_flow"] == 1
    assert summary["no_data_reasons"]["outside_field_or_missing_data"] == 2
    ds.close()


def test_wake_sanity_warning_names_count_and_place(tmp_path):
    _grid_csv(tmp_path / "w.csv", u=lambda gx, gy: np.where(gx.ravel() == 12, 3.0, 1.0))
    import wakeflutter as wf

    with pytest.warns(UserWarning, match=r"9 value\(s\) of phi_x.*first at x = 12 D"):
        wf.read_field(tmp_path / "w.csv", length_unit="D", reference_speed=1.0)


def test_failed_run_keeps_previous_output(tmp_path):
    out = tmp_path / "m.nc"
    out.write_bytes(b"previous result")
    (tmp_path / "case.toml").write_text(GOOD_CASE.replace("mass = 1.628", "mass = -1"))
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(out)]) == 2
    assert out.read_bytes() == b"previous result"
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".part")]


def test_interrupted_write_leaves_nothing(tmp_path, monkeypatch):
    from wakeflutter.io.atomic import atomic_path

    target = tmp_path / "out.nc"
    target.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(target) as tmp:
            Path(tmp).write_bytes(b"half")
            raise KeyboardInterrupt
    assert target.read_bytes() == b"old"
    assert list(tmp_path.iterdir()) == [target]


def test_inputs_are_never_modified(tmp_path):
    _good_nc(tmp_path / "f.nc")
    _grid_csv(tmp_path / "f.csv")
    (tmp_path / "case.toml").write_text(GOOD_CASE.replace(
        '[field]\nmodel = "gaussian-wake"', '[field]\nfile = "f.nc"'))
    before = {p.name: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
              for p in tmp_path.iterdir()}
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc")]) == 0
    assert main(["field", "info", str(tmp_path / "f.csv"), "--length-unit", "D",
                 "--reference-speed", "1"]) == 0
    after = {p.name: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
             for p in tmp_path.iterdir() if p.name in before}
    assert before == after


def test_no_pickle_eval_exec_in_readers():
    src = Path(__file__).parents[1] / "src" / "wakeflutter"
    for p in src.rglob("*.py"):
        text = p.read_text()
        for bad in ("import pickle", "pickle.load", "eval(", "exec("):
            assert bad not in text, (p, bad)


def test_debug_shows_the_traceback(tmp_path):
    with pytest.raises(Exception):  # noqa: B017 - any package error propagates with --debug
        main(["--debug", "point", str(tmp_path / "none.toml"), "--x", "0", "--y", "0"])


# --- issue #12: faults that need real processes, privileges or a full disk -----------------


SRC = str(Path(__file__).parents[1] / "src")


def _cli(*args, **kw):
    env = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "wakeflutter", *map(str, args)], env=env,
                          capture_output=True, text=True, timeout=300, **kw)


SLOW_CASE = GOOD_CASE.replace("speed_max = 60.0", "speed_max = 60.0\nstatic_equilibrium = true"
                              ).replace("num = 3 }\ny = { start = -1, stop = 1, num = 3 }",
                                        "num = 40 }\ny = { start = -2, stop = 2, num = 30 }")


def test_second_run_into_the_same_output_refuses_naming_the_holder(tmp_path):
    """Two real processes, one output: the second refuses at once (exit 1, one line with the
    first one's pid); the first finishes a complete map (before the lock, the second
    replaced the first's part file and a half-empty map was published with exit 0)."""
    (tmp_path / "case.toml").write_text(SLOW_CASE)
    out = tmp_path / "m.nc"
    env = {**os.environ, "PYTHONPATH": SRC}
    first = subprocess.Popen([sys.executable, "-m", "wakeflutter", "map",
                              str(tmp_path / "case.toml"), "-o", str(out), "--no-progress",
                              "--chunk-size", "60"], env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    lock = tmp_path / ".m.nc.lock"
    deadline = time.monotonic() + 60
    while not (lock.exists() and lock.stat().st_size) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert lock.exists(), first.stderr.read() if first.poll() is not None else "no lock"
    t0 = time.monotonic()
    second = _cli("map", tmp_path / "case.toml", "-o", out, "--no-progress")
    assert time.monotonic() - t0 < 30          # refuses at once, does not compute
    assert first.poll() is None, "the first run ended before the second was tried"
    assert second.returncode == 1
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "another run" in lines[0], second.stderr
    assert f"pid {first.pid}" in lines[0] and "started" in lines[0]
    assert first.wait(timeout=300) == 0, first.stderr.read()
    ds = xr.open_dataset(out)
    assert (ds.instability.values != 3).all()     # every position computed: no 'not done'
    ds.close()
    assert not lock.exists() and not list(tmp_path.glob(".m.nc.part*"))


def test_a_second_run_onto_the_same_plot_refuses(tmp_path):
    """Two maps into different netCDF files but one plot (the default map.png of two runs
    in one folder): the second refuses at once (exit 1, naming the plot's holder) instead
    of replacing the first run's figure with its own behind its back."""
    (tmp_path / "case.toml").write_text(SLOW_CASE)
    env = {**os.environ, "PYTHONPATH": SRC}
    plot = tmp_path / "shared.png"
    first = subprocess.Popen([sys.executable, "-m", "wakeflutter", "map",
                              str(tmp_path / "case.toml"), "-o", str(tmp_path / "a.nc"),
                              "--plot", str(plot), "--no-progress", "--chunk-size", "60"],
                             env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                             text=True)
    lock = tmp_path / ".shared.png.lock"
    deadline = time.monotonic() + 60
    while not (lock.exists() and lock.stat().st_size) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert lock.exists(), first.stderr.read() if first.poll() is not None else "no lock"
    second = _cli("map", tmp_path / "case.toml", "-o", tmp_path / "b.nc", "--plot", plot,
                  "--no-progress")
    assert first.poll() is None, "the first run ended before the second was tried"
    assert second.returncode == 1
    lines = second.stderr.strip().splitlines()
    assert len(lines) == 1 and "another run" in lines[0] and "shared.png" in lines[0], \
        second.stderr
    assert not (tmp_path / "b.nc").exists()
    assert first.wait(timeout=300) == 0, first.stderr.read()
    assert plot.exists() and not lock.exists()


def _resume_case(d):
    _good_nc(d / "f.nc")
    (d / "t.csv").write_text("alpha,cd,cl\n-90,1,0\n-10,1,0\n0,1,0\n10,1,0\n90,1,0\n")
    (d / "s.csv").write_text("frequency,psd_u,psd_v\n0.1,1,1\n0.2,1,1\n0.4,1,1\n")
    (d / "case.toml").write_text(GOOD_CASE.replace(
        '[field]\nmodel = "gaussian-wake"', '[field]\nfile = "f.nc"').replace(
        "drag_coefficient = 1.0", 'coefficients = "t.csv"\nextrapolate = true')
        + '[turbulence]\nspectrum = "table"\ntable = "s.csv"\ntable_speed = 10.0\n')


def _same_size_edit(path, old: bytes, new: bytes):
    st = path.stat()
    data = path.read_bytes()
    assert len(old) == len(new) and old in data
    path.write_bytes(data.replace(old, new, 1))
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns))   # size and mtime unchanged


def _edit_field(d):
    ds = xr.open_dataset(d / "f.nc").load()
    ds.close()
    ds["phi_x"][:] = 0.9
    st = (d / "f.nc").stat()
    ds.to_netcdf(d / "f.nc")
    os.utime(d / "f.nc", ns=(st.st_atime_ns, st.st_mtime_ns))


@pytest.mark.parametrize("change, what", [
    (_edit_field, "[field] file"),
    (lambda d: _same_size_edit(d / "t.csv", b"0,1,0\n10", b"0,2,0\n10"),
     "[conductor] coefficients"),
    (lambda d: _same_size_edit(d / "s.csv", b"0.2,1,1", b"0.2,3,1"), "[turbulence] table"),
    (None, "package version"),
    ("modes", "[span] modes_file"),
])
def test_resume_refuses_when_an_input_changed(tmp_path, monkeypatch, change, what):
    """The resume fingerprint covers the contents of every file the case names and the
    package version, not the case text only: a resume after a change refuses and says
    what changed (it used to mix the old and new inputs in one map, exit 0)."""
    from wakeflutter import runner

    if change == "modes":
        _modes_case(tmp_path)
        change = lambda d: _same_size_edit(d / "m.csv", b"0.5,1\n", b"0.5,2\n")  # noqa: E731
    else:
        _resume_case(tmp_path)
    out = tmp_path / "m.nc"
    assert runner.run_map(tmp_path / "case.toml", out, chunk_size=3, stop_after=1) is None
    if change is None:
        monkeypatch.setattr(runner, "__version__", "99.0")
    else:
        change(tmp_path)
    with pytest.raises(UsageError, match="different case") as info:
        runner.run_map(tmp_path / "case.toml", out, chunk_size=3, resume=True)
    assert what in str(info.value)
    assert not out.exists()


def test_resume_with_unchanged_inputs_still_works(tmp_path):
    from wakeflutter import runner

    _resume_case(tmp_path)
    out = tmp_path / "m.nc"
    runner.run_map(tmp_path / "case.toml", out, chunk_size=3, stop_after=1)
    ds = runner.run_map(tmp_path / "case.toml", out, chunk_size=3, resume=True)
    ref = runner.run_map(tmp_path / "case.toml", tmp_path / "ref.nc", chunk_size=3)
    for v in ref.data_vars:
        np.testing.assert_array_equal(ds[v].values, ref[v].values)


@pytest.mark.parametrize("names", [
    (".m.nc.part", ".m.nc.part.json"),          # the part files themselves
    (".m.nc.tmp", ".m.nc.part.tmp"),            # the old predictable temporary names
])
def test_planted_symlinks_are_never_followed(tmp_path, names):
    """A link planted at a predictable name beside the output must not make the run write
    through it (it used to truncate and overwrite the link's target)."""
    _case_file(tmp_path)
    victims = []
    for i, name in enumerate(names):
        victim = tmp_path / f"victim{i}.txt"
        victim.write_text("precious")
        (tmp_path / name).symlink_to(victim)
        victims.append(victim)
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc")]) == 0
    for v in victims:
        assert v.read_text() == "precious"
    assert xr.open_dataset(tmp_path / "m.nc").sizes == {"y": 3, "x": 3}


def test_planted_symlink_at_the_lock_is_refused(tmp_path, capsys):
    _case_file(tmp_path)
    (tmp_path / "victim").write_text("precious")
    (tmp_path / ".m.nc.lock").symlink_to(tmp_path / "victim")
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc")]) == 1
    assert "symbolic link" in capsys.readouterr().err
    assert (tmp_path / "victim").read_text() == "precious"
    assert not (tmp_path / "m.nc").exists()


def test_resume_refuses_part_files_that_are_links(tmp_path):
    from wakeflutter.errors import DataError
    from wakeflutter.runner import run_map

    _case_file(tmp_path)
    run_map(tmp_path / "case.toml", tmp_path / "m.nc", chunk_size=3, stop_after=1)
    part = tmp_path / ".m.nc.part"
    part.rename(tmp_path / "elsewhere.nc")
    part.symlink_to(tmp_path / "elsewhere.nc")
    before = (tmp_path / "elsewhere.nc").read_bytes()
    with pytest.raises(DataError, match="not a regular file"):
        run_map(tmp_path / "case.toml", tmp_path / "m.nc", chunk_size=3, resume=True)
    assert (tmp_path / "elsewhere.nc").read_bytes() == before


@pytest.mark.parametrize("argv", [
    ["map", "{d}/case.toml", "-o", "{d}/null", "--no-plot"],
    ["map", "{d}/case.toml", "-o", "{d}/null", "--plot", "{d}/null", "--json"],
    ["simulate", "{d}/case.toml", "--x", "5", "--y", "0", "--speed", "10", "--duration", "1",
     "-o", "{d}/null"],
])
def test_null_device_discards_and_stays_a_device(tmp_path, capsys, argv):
    """-o /dev/null computes and discards: exit 0, nothing written anywhere, the device is
    neither replaced nor written to (it used to be replaced by a regular file, as root).
    Tested on a private node of the null device, never on the system's."""
    _case_file(tmp_path)
    _device(tmp_path / "null", 3)
    before = os.stat(tmp_path / "null")
    assert main([a.replace("{d}", str(tmp_path)) for a in argv]) == 0
    after = os.stat(tmp_path / "null")
    assert (after.st_ino, after.st_rdev, after.st_mode) == (
        before.st_ino, before.st_rdev, before.st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml", "null"]


@pytest.mark.parametrize("where", ["plot", "summary"])
def test_failure_after_the_map_keeps_the_previous_outputs(tmp_path, monkeypatch, where):
    """Map and plot are published together at the end: a plot or summary that fails after
    the map was computed leaves the previous map and plot (it used to replace the map)."""
    import wakeflutter.cli.map

    def boom(*a, **k):
        raise ValueError("simulated failure")

    # the names the map command calls
    target = {"plot": (wakeflutter.cli.map, "plot_map"),
              "summary": (wakeflutter.cli.map, "summarize")}[where]
    monkeypatch.setattr(*target, boom)
    _case_with_previous(tmp_path)
    before = _snapshot(tmp_path)
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--plot", str(tmp_path / "m.png")]) == 1
    after = {k: v for k, v in _snapshot(tmp_path).items() if ".part" not in k}
    assert after == before


def test_interrupt_exits_130_and_publishes_nothing(tmp_path, monkeypatch, capsys):
    import wakeflutter.cli.map

    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(wakeflutter.cli.map, "plot_map", interrupt)
    _case_with_previous(tmp_path)
    assert main(["map", str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                 "--plot", str(tmp_path / "m.png")]) == 130
    assert (tmp_path / "m.nc").read_bytes() == b"previous map"
    assert capsys.readouterr().err.strip() == "wakeflutter: interrupted"


def test_numpy_warnings_never_reach_the_user(tmp_path, monkeypatch, capsys):
    """A floating-point warning inside a command is not printed as raw numpy text (with
    source paths); the package's own warnings come as one line each."""
    import warnings

    import wakeflutter.cli.point

    real = wakeflutter.cli.point.analyze_point

    def noisy(*a, **k):
        np.log(np.zeros(3))                     # divide-by-zero RuntimeWarning
        np.float64(1e308) * 10                  # overflow RuntimeWarning
        warnings.warn("Mean of empty slice", RuntimeWarning, stacklevel=1)
        warnings.warn("field has 3 odd\nvalues", UserWarning, stacklevel=1)
        return real(*a, **k)

    monkeypatch.setattr(wakeflutter.cli.point, "analyze_point", noisy)
    _case_file(tmp_path)
    assert main(["point", str(tmp_path / "case.toml"), "--x", "5", "--y", "0"]) == 0
    err = capsys.readouterr().err
    assert err == "wakeflutter: warning: field has 3 odd values\n"


def test_scheduler_that_does_not_answer_fails_fast_leaving_nothing(tmp_path):
    pytest.importorskip("dask.distributed")
    import socket

    with socket.socket() as s:              # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    _case_file(tmp_path)
    t0 = time.monotonic()
    r = _cli("map", tmp_path / "case.toml", "-o", tmp_path / "m.nc", "--scheduler",
             f"tcp://127.0.0.1:{port}", "--scheduler-timeout", "1")
    elapsed = time.monotonic() - t0
    assert r.returncode == 1, r.stderr
    assert "no Dask scheduler answered within 1 s" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert elapsed < 20       # interpreter and dask start-up plus the 1 s timeout
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml"]


def test_broken_stdout_pipe_exits_quietly(tmp_path):
    """``map --json | head -c 1``: no traceback, no 'internal error', no message at all."""
    _case_file(tmp_path)
    env = {**os.environ, "PYTHONPATH": SRC}
    proc = subprocess.Popen([sys.executable, "-m", "wakeflutter", "map",
                             str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc"),
                             "--json"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()                     # the reader is gone before anything is printed
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) in (0, 1)
    assert err == "", err
    assert (tmp_path / "m.nc").exists()     # the map itself was published


# --- permission cases: run without the capabilities that let root read anything ---------

SETPRIV = shutil.which("setpriv")


def _unprivileged(*args):
    """The CLI with CAP_DAC_OVERRIDE and CAP_DAC_READ_SEARCH dropped (so root obeys file
    modes, as CI runs as root), or as-is when not root."""
    env = {**os.environ, "PYTHONPATH": SRC}
    cmd = [sys.executable, "-m", "wakeflutter", *map(str, args)]
    if os.geteuid() == 0:
        if SETPRIV is None:
            pytest.skip("running as root without setpriv: mode-000 files stay readable")
        cmd = [SETPRIV, "--inh-caps", "-all", "--bounding-set",
               "-dac_override,-dac_read_search", *cmd]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)


def _modes_case(d):
    (d / "m.csv").write_text("z,mode_1\n0,0\n0.25,0.7071\n0.5,1\n0.75,0.7071\n1,0\n")
    (d / "case.toml").write_text(SPAN_CASE + "[span]\nlength = 1.0\nmodes_file = "
                                 "\"m.csv\"\nmode_frequencies = [1.0]\n")


def _turb_case(d):
    (d / "s.csv").write_text("frequency,psd_u,psd_v\n0.1,1,1\n0.2,1,1\n0.4,1,1\n")
    (d / "case.toml").write_text(GOOD_CASE + "[turbulence]\nspectrum = \"table\"\n"
                                 "table = \"s.csv\"\ntable_speed = 10.0\n")


def _foam_case(d):
    shutil.copytree(Path(__file__).parents[1] / "data" / "openfoam_cylinder_re100" / "case",
                    d / "foam")


@pytest.mark.parametrize("name, setup, locked, argv, code, words", [
    ("read-only output folder", _case_file, "out",
     ["map", "{d}/case.toml", "-o", "{d}/out/m.nc"], 2, ["cannot create files", "denied"]),
    ("read-only folder of --plot", _case_file, "out",
     ["map", "{d}/case.toml", "-o", "{d}/m.nc", "--plot", "{d}/out/m.png"], 2,
     ["cannot create files"]),
    ("unreadable case file", _case_file, "case.toml",
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["case.toml", "cannot read"]),
    ("unreadable field file", _case_on_field, "f.nc",
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["f.nc"]),
    ("unreadable modes file", _modes_case, "m.csv",
     ["point", "{d}/case.toml", "--x", "5", "--y", "0"], 1, ["m.csv", "permission"]),
    ("unreadable turbulence table", _turb_case, "s.csv",
     ["response", "{d}/case.toml", "--x", "5", "--y", "0", "-o", "{d}/r.nc"], 1,
     ["s.csv", "permission"]),
    ("unreadable OpenFOAM folder", _foam_case, "foam",
     ["field", "info", "{d}/foam", "--diameter", "1", "--reference-speed", "1"], 1,
     ["foam", "permission"]),
    ("unreadable OpenFOAM time folder", _foam_case, "foam/340",
     ["field", "info", "{d}/foam", "--diameter", "1", "--reference-speed", "1"], 1,
     ["340", "permission"]),
])
def test_permission_faults(tmp_path, name, setup, locked, argv, code, words):
    setup(tmp_path)
    (tmp_path / "out").mkdir()
    before = _snapshot(tmp_path)
    folder = (tmp_path / locked).is_dir()
    (tmp_path / locked).chmod(0o555 if locked == "out" else 0o000)
    try:
        r = _unprivileged(*[a.replace("{d}", str(tmp_path)) for a in argv])
    finally:
        (tmp_path / locked).chmod(0o755 if folder else 0o644)
    assert r.returncode == code, r.stderr
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "internal error" not in err
    for w in words:
        assert w.lower() in err.lower(), (w, err)
    assert _snapshot(tmp_path) == before


# --- a full disk and a file-size limit ------------------------------------------------------

def _can_mount_tmpfs() -> str | None:
    if not shutil.which("unshare"):
        return "no unshare"
    r = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=16k tmpfs /mnt"],
                       capture_output=True, text=True)
    return None if r.returncode == 0 else f"cannot mount a tmpfs here ({r.stderr.strip()})"


def test_disk_full_is_named_and_replaces_nothing(tmp_path):
    """A 16 KiB tmpfs in a private mount namespace: the map does not fit."""
    why = _can_mount_tmpfs()
    if why:
        pytest.skip(why)
    _case_file(tmp_path)
    full = tmp_path / "full"
    full.mkdir()
    script = (f"mount -t tmpfs -o size=16k tmpfs {full} && "
              f"printf 'previous' > {full}/m.nc && "
              f"PYTHONPATH={SRC} {sys.executable} -m wakeflutter map {tmp_path}/case.toml "
              f"-o {full}/m.nc --plot {full}/m.png; echo \"rc=$?\"; cat {full}/m.nc; echo; "
              f"ls -a {full}")
    r = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True,
                       timeout=300)
    err = r.stderr.strip()
    assert "rc=1" in r.stdout, (r.stdout, err)
    assert len(err.splitlines()) == 1 and "internal error" not in err, err
    assert "disk full" in err and "nothing was replaced" in err
    out = r.stdout.split("rc=1", 1)[1]
    assert "previous" in out and "m.png" not in out


def test_file_size_limit_is_named(tmp_path):
    """RLIMIT_FSIZE of 1000 bytes (EFBIG; Python ignores SIGXFSZ): a named error, exit 1."""
    import resource

    _case_file(tmp_path)
    env = {**os.environ, "PYTHONPATH": SRC}
    for size in (1000, 3000):        # the part file, then the final netCDF-4 write
        def limit(size=size):
            resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

        r = subprocess.run([sys.executable, "-m", "wakeflutter", "map",
                            str(tmp_path / "case.toml"), "-o", str(tmp_path / "m.nc")],
                           env=env, capture_output=True, text=True, preexec_fn=limit,
                           timeout=300)
        err = r.stderr.strip()
        assert r.returncode == 1, err
        assert len(err.splitlines()) == 1 and "internal error" not in err, err
        assert "file-size limit" in err
        assert not (tmp_path / "m.nc").exists()
        for p in tmp_path.glob(".m.nc.part*"):
            p.unlink()


def test_killed_holder_leaves_no_stale_lock(tmp_path):
    """The lock is the kernel's (flock): a killed run never leaves a stale lock."""
    (tmp_path / "case.toml").write_text(SLOW_CASE)
    env = {**os.environ, "PYTHONPATH": SRC}
    out = tmp_path / "m.nc"
    first = subprocess.Popen([sys.executable, "-m", "wakeflutter", "map",
                              str(tmp_path / "case.toml"), "-o", str(out), "--no-progress"],
                             env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    lock = tmp_path / ".m.nc.lock"
    deadline = time.monotonic() + 60
    while not (lock.exists() and lock.stat().st_size) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(first.pid, signal.SIGKILL)
    first.wait()
    assert lock.exists()                     # the file stays, the lock does not
    (tmp_path / "case.toml").write_text(GOOD_CASE)
    r = _cli("map", tmp_path / "case.toml", "-o", out)
    assert r.returncode == 0, r.stderr
    assert not lock.exists()


def test_simulate_too_short_to_measure_says_so(tmp_path, capsys):
    """A run shorter than the 20 + 5 periods the envelope fit needs printed
    'measured growth rate +nan 1/s'; it now says why and how long to simulate."""
    _case_file(tmp_path)
    assert main(["simulate", str(tmp_path / "case.toml"), "--x", "5", "--y", "0",
                 "--speed", "10", "--duration", "2"]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out and "not measurable" in out and "simulate at least" in out
