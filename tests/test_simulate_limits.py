"""`simulate --buffeting` is refused before it allocates what it cannot hold, and the
simulate options are refused where they would have no effect or a meaningless one.

The buffeting path had no size estimate: ``--duration 1e7 --members 2`` ran to 21 GB of
resident memory. The estimate (:func:`wakeflutter.simulate._check_buffeting_size`) is
checked here against the peak memory the operating system reports for a real run.
"""

from __future__ import annotations

import re
import resource
import subprocess
import sys
from pathlib import Path

import pytest

import wakeflutter
from wakeflutter import limits
from wakeflutter.cli.main import main
from wakeflutter.errors import UsageError
from wakeflutter.simulate import simulate, simulate_buffeting

EX = Path(__file__).parents[1] / "examples"
SRC = Path(wakeflutter.__file__).parents[1]    # the package these tests import
TURBULENCE = ("\n[turbulence]\nintensity_u = 0.10\nintensity_v = 0.05\n"
              "length_scale = 40.0\n")


@pytest.fixture
def cases(tmp_path):
    text = (EX / "gaussian.toml").read_text()
    text = re.sub(r"x = \{[^}]*\}", "x = { start = 4, stop = 24, num = 6 }", text)
    text = re.sub(r"y = \{[^}]*\}", "y = { start = -3, stop = 3, num = 7 }", text)
    (tmp_path / "a.toml").write_text(text)
    (tmp_path / "t.toml").write_text(text + TURBULENCE)
    return tmp_path


def _run_limited(args, cwd, address_space=2 << 30, timeout=120):
    """The CLI in a child process held to ``address_space`` bytes: a request the
    estimate misses fails there (MemoryError, exit 1), not on the machine."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (address_space, address_space))

    return subprocess.run([sys.executable, "-m", "wakeflutter", *args], cwd=cwd,
                          env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"},
                          capture_output=True, text=True, timeout=timeout,
                          preexec_fn=limit)


@pytest.mark.parametrize("extra, words", [
    (["--duration", "1e7", "--members", "2"], ["values", "exceeds the limit", "GiB"]),
    (["--duration", "100", "--members", "100000000"], ["values", "fewer members"]),
    (["--duration", "10", "--members", str(10 ** 30)], ["values", "limit"]),
])
def test_huge_buffeting_requests_are_refused_up_front(cases, extra, words):
    r = _run_limited(["simulate", "t.toml", "--x", "8", "--y", "-1", "--speed", "6",
                      "--buffeting", *extra], cases)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_the_estimate_bounds_the_memory_of_a_real_run(cases, monkeypatch):
    """The peak of the memory a run allocates (tracemalloc, which numpy reports its
    arrays to) against the estimate the refusal uses: an estimate below the real need
    would let a too large request through. 60 s of record, 256 members (the estimate
    counts what grows with the request; a fixed ~8 MB, the model and its field, is not
    counted: measured 46 MiB allocated at the peak, 66 MiB estimated)."""
    import tracemalloc

    import wakeflutter.simulate as s

    seen = {}
    check = s.check_size

    def spy(where, count, limit, unit, hint, error=None):
        seen[unit] = count
        return check(where, count, limit, unit, hint, error=error)

    monkeypatch.setattr(s, "check_size", spy)
    tracemalloc.start()
    try:
        s.simulate_buffeting(cases / "t.toml", 8, -1, 6, 60.0, members=256, seed=1,
                             transient=1.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    estimate = seen["values"] * 8
    assert peak <= estimate, (peak, estimate)
    # and not so loose that it refuses what fits: within a factor of 4 of the need
    assert estimate <= 4 * peak, (peak, estimate)


def test_the_documented_subspan_example_fits_the_limit():
    """README: `simulate examples/subspan.toml ... --duration 300 --buffeting --members
    32`; its estimate (about 2.9 GB: measured 2.2 GB peak) must stay under the limit."""
    import wakeflutter.simulate as s

    seen = {}

    def spy(where, count, limit, unit, hint, error=None):
        seen[unit] = (count, limit)
        raise _Stop

    class _Stop(Exception):
        pass

    original = s.check_size
    s.check_size = spy
    try:
        with pytest.raises(_Stop):
            simulate_buffeting(EX / "subspan.toml", 6, -0.5, 4.0, 300.0, members=32)
    finally:
        s.check_size = original
    count, limit = seen["values"]
    assert limit == limits.MAX_BUFFETING_VALUES and count < limit


@pytest.mark.parametrize("extra, words", [
    (["--buffeting", "--seed", "-1"], ["--seed", ">= 0"]),
    (["--buffeting", "--members", "1"], ["--members", "at least 2"]),
    (["--buffeting", "--duration", "1e-9"], ["--duration", "at least two"]),
    (["--seed", "3"], ["--seed", "only with --buffeting"]),
    (["--members", "4"], ["--members", "only with --buffeting"]),
    (["--buffeting", "--amplitude", "0.01"], ["--amplitude", "drop --amplitude"]),
])
def test_simulate_options_without_effect_are_refused(cases, capsys, monkeypatch, extra,
                                                     words):
    monkeypatch.chdir(cases)
    argv = ["simulate", "t.toml", "--x", "8", "--y", "-1", "--speed", "6"]
    if "--duration" not in extra:
        argv += ["--duration", "10"]
    assert main(argv + extra) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    for w in words:
        assert w in err[0], err[0]


@pytest.mark.parametrize("amplitude", ["0", "-1e-3"])
def test_a_zero_or_negative_amplitude_is_refused(cases, capsys, monkeypatch, amplitude):
    monkeypatch.chdir(cases)
    assert main(["simulate", "a.toml", "--x", "8", "--y", "-1", "--speed", "6",
                 "--duration", "10", f"--amplitude={amplitude}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--amplitude must be > 0" in err[0]
    with pytest.raises(UsageError, match="amplitude"):
        simulate(cases / "a.toml", 8, -1, 6, 10, amplitude=float(amplitude))


@pytest.mark.parametrize("kwargs", [{"members": 1}, {"members": 2.5}, {"seed": -1},
                                    {"seed": True}])
def test_the_api_refuses_bad_members_and_seeds(cases, kwargs):
    with pytest.raises(UsageError):
        simulate_buffeting(cases / "t.toml", 8, -1, 6, 10.0, **kwargs)
