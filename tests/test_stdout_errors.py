"""Standard output that cannot be written (``> /dev/full``): one line naming standard
output, exit 1 (a careless user's trial: "no space left on device; free some space",
which named no file and read like a full disk under the netCDF output; --version even
exited 0 with its text lost)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
@pytest.mark.parametrize("argv", [
    ["point", "examples/gaussian.toml", "--x", "10", "--y", "-1", "--json"],
    ["point", "examples/gaussian.toml", "--x", "10", "--y", "-1"],
    ["field", "info", "data/cylinder_wake_re100.nc", "--json"],
    ["--version"],
])
def test_a_full_stdout_is_one_line_naming_it_exit_1(argv):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    with open("/dev/full", "w") as full:
        run = subprocess.run([sys.executable, "-m", "wakeflutter", *argv], stdout=full,
                             stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env,
                             timeout=300)
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 1, run.stderr
    assert len(lines) == 1, run.stderr          # no second error at the exit's flush
    assert lines[0].startswith("wakeflutter: error: standard output: cannot write (no "
                               "space left on device)")


def test_a_closed_pipe_still_ends_quietly():
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    read, write = os.pipe()
    os.close(read)                               # nobody reads: EPIPE on the first write
    try:
        run = subprocess.run([sys.executable, "-m", "wakeflutter", "field", "info",
                              "data/cylinder_wake_re100.nc"], stdout=write,
                             stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env,
                             timeout=300)
    finally:
        os.close(write)
    assert run.returncode == 1 and "standard output" not in run.stderr


def test_a_warning_on_an_unwritable_stderr_does_not_fail_the_run(tmp_path):
    """`point` of a case with a [sweep] warns that it uses the base values; with standard
    error on /dev/full the result is still printed and the exit code is 0 (it was 1:
    printing the warning failed and ended the run)."""
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full here")
    case = tmp_path / "case.toml"
    case.write_text(
        "[conductor]\ndiameter = 0.0281\nmass = 1.628\nfrequencies = [1.0, 1.1]\n"
        "damping_ratios = [0.005, 0.005]\naxis_angle = 10.0\ndrag_coefficient = 1.0\n"
        "[field]\nmodel = \"gaussian-wake\"\ndrag_coefficient = 1.0\n"
        "[map]\nspeed_max = 60.0\n[sweep]\n\"conductor.axis_angle\" = [0.0, 10.0]\n")
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "wakeflutter", "point", str(case), "--x", "10", "--y",
             "-1", "--json"], stderr=full, stdout=subprocess.PIPE, text=True, timeout=300)
    assert proc.returncode == 0
    assert "critical_speed" in proc.stdout
