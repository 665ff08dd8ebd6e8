"""Task results through host-local shared memory (wakeflutter.io.shared), in-process: a
block written and read back is the same bytes as the arrays written (NaN payloads,
every dtype the maps use, empty and non-contiguous arrays); every reason to send the
arrays instead (another host, the run's directory gone, no space, not arrays) gives
None and leaves no file; the directory goes with whatever is in it."""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from wakeflutter.io import shared
from wakeflutter.io.shared import SharedTarget, read_block, shared_directory, write_block


def _results():
    rng = np.random.default_rng(7)
    crit = rng.normal(size=(5, 7))
    # NaNs with distinct payloads: a copy through floats would keep them as NaN but
    # could change the bits
    crit.view(np.uint64)[0, :3] = [0x7FF8000000000001, 0x7FF8DEADBEEF0000, 0xFFF8000000000000]
    return [{"critical_speed": crit, "instability": rng.integers(0, 4, (5, 7)).astype(np.int8),
             "onset_frequency": np.asfortranarray(rng.normal(size=(5, 7))),   # not C order
             "no_data_reason": np.zeros((0, 7), np.int8)},                    # empty
            {"critical_speed": rng.normal(size=(3, 4, 2))[:, ::2],             # a strided view
             "flags": np.arange(9, dtype=np.int16).reshape(3, 3)}]


def _same_bytes(a, b):
    assert a.dtype == b.dtype and a.shape == b.shape
    assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes()


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setattr(shared, "SHARED_ROOTS", (str(tmp_path),))
    return tmp_path


def test_block_round_trip_is_the_same_bytes(root):
    results = _results()
    with shared_directory() as target:
        assert target is not None and os.path.dirname(target.directory) == str(root)
        block = write_block(target, results)
        assert block is not None
        assert len(os.listdir(target.directory)) == 1
        back = read_block(target, block)
        assert os.listdir(target.directory) == []      # unlinked once mapped
        assert len(back) == len(results)
        for got, want in zip(back, results, strict=True):
            assert list(got) == list(want)
            for k in want:
                _same_bytes(got[k], want[k])
                assert not got[k].flags.writeable or got[k].size == 0
    assert list(root.iterdir()) == []
    # the arrays stay readable after the file and its directory are gone
    _same_bytes(back[0]["critical_speed"], results[0]["critical_speed"])


def test_every_fallback_gives_none_and_leaves_no_file(root, monkeypatch):
    results = _results()
    with shared_directory() as target:
        elsewhere = SharedTarget(target.directory, "another-host:boot")
        assert write_block(elsewhere, results) is None
        assert write_block(None, results) is None
        assert write_block(target, [None]) is None                 # not dicts of arrays
        assert write_block(target, [{"a": 1.0}]) is None
        gone = SharedTarget(os.path.join(target.directory, "removed"), target.host)
        assert write_block(gone, results) is None

        def full(fd, offset, length):
            raise OSError(errno.ENOSPC, "No space left on device")

        monkeypatch.setattr(os, "posix_fallocate", full)
        assert write_block(target, results) is None
        assert os.listdir(target.directory) == []
    assert list(root.iterdir()) == []


def test_no_shared_root_or_disabled_means_none(tmp_path, monkeypatch):
    monkeypatch.setattr(shared, "SHARED_ROOTS", (str(tmp_path / "missing"),))
    with shared_directory() as target:
        assert target is None
    monkeypatch.setattr(shared, "SHARED_ROOTS", (str(tmp_path),))
    with shared_directory(enabled=False) as target:
        assert target is None
    assert list(tmp_path.iterdir()) == []


def test_directory_removed_with_its_files_on_error_and_interrupt(root):
    for exc in (ValueError, KeyboardInterrupt):
        with pytest.raises(exc), shared_directory() as target:
            write_block(target, _results())
            with open(os.path.join(target.directory, "left.bin"), "wb") as fh:
                fh.write(b"x")
            raise exc
        assert list(root.iterdir()) == []


def test_rows_placed_into_shared_arrays_and_their_fallbacks(root):
    """Rows written by place_rows land where a plain slice assignment puts them (the
    reference: an ordinary array filled the same way); another host, a missing variable,
    another dtype or row shape, rows past the end give False and write nothing."""
    rng = np.random.default_rng(3)
    shape, types = (10, 6), {"critical_speed": np.float64, "instability": np.int8}
    want = {"critical_speed": np.full(shape, np.nan), "instability": np.zeros(shape, np.int8)}
    with shared_directory() as target:
        placement, arrays = shared.shared_arrays(target, "map0", shape, types)
        assert {k: a.dtype for k, a in arrays.items()} == {k: np.dtype(t)
                                                          for k, t in types.items()}
        arrays["critical_speed"][...] = np.nan
        for j0, j1 in ((0, 3), (7, 10), (3, 7)):          # out of order
            rows = {"critical_speed": rng.normal(size=(j1 - j0, 6)),
                    "instability": rng.integers(0, 4, (j1 - j0, 6)).astype(np.int8)}
            assert shared.place_rows(placement, j0, rows)
            for k in want:
                want[k][j0:j1] = rows[k]
        before = {k: a.copy() for k, a in arrays.items()}
        bad = {"critical_speed": np.ones((2, 6)), "instability": np.ones((2, 6), np.int8)}
        elsewhere = shared.SharedArrays(SharedTarget(target.directory, "other:0"),
                                        placement.files)
        assert not shared.place_rows(elsewhere, 0, bad)
        assert not shared.place_rows(None, 0, bad)
        assert not shared.place_rows(placement, 0, {"critical_speed": bad["critical_speed"]})
        assert not shared.place_rows(placement, 0, {**bad, "instability": np.ones((2, 6))})
        assert not shared.place_rows(placement, 0, {**bad, "critical_speed": np.ones((2, 5))})
        assert not shared.place_rows(placement, 9, bad)
        for k in want:
            _same_bytes(arrays[k], before[k])
            _same_bytes(arrays[k], want[k])
    assert list(root.iterdir()) == []
    _same_bytes(arrays["critical_speed"], want["critical_speed"])     # still mapped


def test_no_room_for_the_shared_arrays_gives_none(root, monkeypatch):
    def full(fd, offset, length):
        raise OSError(errno.ENOSPC, "No space left on device")

    with shared_directory() as target:
        monkeypatch.setattr(os, "posix_fallocate", full)
        assert shared.shared_arrays(target, "map0", (4, 4), {"a": np.float64}) is None
        assert os.listdir(target.directory) == []
    assert shared.shared_arrays(None, "map0", (4, 4), {"a": np.float64}) is None


def test_orphaned_directories_of_dead_clients_are_removed(root):
    """A client killed by SIGKILL leaves its directory; the next shared directory removes
    it when its owner's process id is gone, and keeps a live owner's, another namespace's
    and other names. The dead process id is a real child that has exited and been reaped
    (the reference for "gone")."""
    import subprocess
    import sys

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    namespace = shared._owner().partition(".")[0]
    dead = root / f"{shared.PREFIX}{namespace}.{child.pid}-abc"
    live = root / f"{shared.PREFIX}{namespace}.{os.getppid()}-abc"
    other_namespace = root / f"{shared.PREFIX}1{namespace}.{child.pid}-abc"
    unrelated = root / "wakeflutter-results-notanowner"
    for d in (dead, live, other_namespace, unrelated):
        d.mkdir()
        (d / "block.bin").write_bytes(b"x" * 64)
    with shared_directory() as target:
        assert os.path.isdir(target.directory)
        assert os.path.basename(target.directory).startswith(
            f"{shared.PREFIX}{shared._owner()}-")
    assert not dead.exists()
    assert live.exists() and other_namespace.exists() and unrelated.exists()


def test_sigterm_removes_the_shared_directory(tmp_path):
    """SIGTERM (``timeout``, a batch system's wall time) in a process with the CLI's
    handlers unwinds like Ctrl-C: the shared directory is gone. Python's default would end
    the process on the spot and leave it (found by a careless-user attack)."""
    import signal
    import subprocess
    import sys

    script = f"""
import os, signal, sys, time
from wakeflutter.io import shared
from wakeflutter.cli.main import Terminated, _terminating_signals
shared.SHARED_ROOTS = ({str(tmp_path)!r},)
_terminating_signals()
try:
    with shared.shared_directory() as target:
        print(target.directory, flush=True)
        open(os.path.join(target.directory, "block.bin"), "wb").write(b"x" * 4096)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(30)
except Terminated as exc:
    sys.exit(128 + exc.signum)
"""
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 128 + signal.SIGTERM, r.stderr
    directory = r.stdout.strip()
    assert directory.startswith(str(tmp_path)) and not os.path.exists(directory)
