"""Task results through host-local shared memory instead of the Dask connection.

A Dask worker on the client's own host (a ``LocalCluster``, or a worker started on the
login node) would otherwise pickle its results, send them over a socket to the client,
which receives and unpickles them: ~19 bytes per position, two copies and a socket on
each side. Here the client makes a private directory in a RAM file system
(:data:`SHARED_ROOTS`, ``/dev/shm`` on Linux); a worker that finds it, on the same host
(:func:`host_id`), writes the arrays of its task into a file of its own there and returns
only the file's name and layout (:class:`SharedBlock`); the client maps the file, unlinks
it at once (the mapping keeps the pages until the arrays are gone) and reads the arrays
in place. A worker on another host, or one that cannot reserve the space (a full
``/dev/shm``), returns its arrays as before: the results are the same bytes either way.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import os
import shutil
import socket
import tempfile
import time
import uuid
from dataclasses import dataclass

import numpy as np

#: RAM file systems a shared directory may be made in, the first usable one taken.
SHARED_ROOTS = ("/dev/shm",)

#: Byte alignment of every array in a shared file (a cache line).
ALIGN = 64


def host_id() -> str:
    """This host's identity: its name and, on Linux, the kernel's boot id (two
    containers of one host share the boot id but, unless it is shared, not ``/dev/shm``,
    which the file test then catches)."""
    boot = ""
    with contextlib.suppress(OSError):
        with open("/proc/sys/kernel/random/boot_id") as fh:
            boot = fh.read().strip()
    return f"{socket.gethostname()}:{boot}"


@dataclass(frozen=True)
class SharedTarget:
    """Where a task may put its results: the client's shared directory on ``host``."""

    directory: str
    host: str


@dataclass(frozen=True)
class SharedBlock:
    """A task's results in the shared file ``name`` of the target's directory: for each
    result (a dict of arrays), ``(key, dtype, shape, offset [bytes])`` of each array."""

    name: str
    layout: tuple


def shared_root() -> str | None:
    """The first of :data:`SHARED_ROOTS` that is a writable directory (None: none, and
    results travel over the connection). ``posix_fallocate`` is needed too: without it
    the space of a file cannot be reserved before it is mapped, and a full RAM file
    system would kill the writing worker (SIGBUS) instead of refusing."""
    if not hasattr(os, "posix_fallocate"):
        return None
    for root in SHARED_ROOTS:
        if os.path.isdir(root) and os.access(root, os.W_OK | os.X_OK):
            return root
    return None


@contextlib.contextmanager
def shared_directory(enabled: bool = True):
    """A :class:`SharedTarget` of a new private directory (mode 0700) in the shared root,
    removed with whatever is in it when the block ends (success, error or
    KeyboardInterrupt); None if disabled or there is no shared root."""
    root = shared_root() if enabled else None
    if root is None:
        yield None
        return
    remove_orphans(root)
    try:
        directory = tempfile.mkdtemp(prefix=f"{PREFIX}{_owner()}-", dir=root)
    except OSError:
        yield None
        return
    # a last resort should the run's generator never be closed (an interpreter exit)
    cleanup = functools.partial(remove_directory, directory)     # this directory only
    atexit.register(cleanup)
    try:
        yield SharedTarget(directory, host_id())
    finally:
        atexit.unregister(cleanup)
        remove_directory(directory)


#: The shared directories' names: PREFIX, the owner (:func:`_owner`), "-", a random part.
PREFIX = "wakeflutter-results-"


def _owner() -> str:
    """``<pid namespace>.<pid>`` of this process: a process id means something only in its
    own namespace (two containers may share ``/dev/shm`` but not their process ids)."""
    try:
        namespace = os.stat("/proc/self/ns/pid").st_ino
    except OSError:
        namespace = 0
    return f"{namespace}.{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True                  # another user's process, or cannot tell: keep
    return True


def remove_orphans(root: str) -> list[str]:
    """Remove this user's shared directories in ``root`` whose owning process is gone (a
    client killed with SIGKILL, or by a signal that ends it before it can clean up), and
    return their paths. Only directories of this process-id namespace are judged; one
    whose process id now belongs to another process is kept: removing a live run's
    results would be worse than leaving some RAM in use."""
    removed = []
    namespace_here = _owner().partition(".")[0]
    with contextlib.suppress(OSError):
        for entry in os.scandir(root):
            rest = entry.name[len(PREFIX):] if entry.name.startswith(PREFIX) else ""
            namespace, _, pid = rest.partition("-")[0].partition(".")
            if namespace != namespace_here or not pid.isdigit() \
                    or not entry.is_dir(follow_symlinks=False):
                continue
            with contextlib.suppress(OSError):
                if entry.stat(follow_symlinks=False).st_uid != os.getuid():
                    continue
                if int(pid) != os.getpid() and not _alive(int(pid)):
                    remove_directory(entry.path)
                    removed.append(entry.path)
    return removed


def remove_directory(directory: str) -> None:
    """Remove ``directory`` and its files; once more after a moment if a worker's task
    (cancelled but still running: Dask cannot stop a running thread) added a file
    between the listing and the removal."""
    for attempt in range(3):
        shutil.rmtree(directory, ignore_errors=True)
        if not os.path.exists(directory):
            return
        time.sleep(0.05 * (attempt + 1))


def write_block(target: SharedTarget | None, results: list[dict]) -> SharedBlock | None:
    """On a worker: ``results`` (a list of dicts of arrays) into a new file of ``target``,
    and its :class:`SharedBlock`; None (send the results instead) if there is no target,
    the results are not dicts of arrays, the worker is on another host, the directory is
    not there (removed: the run ended), or the space cannot be reserved."""
    if target is None or target.host != host_id() or not all(
            isinstance(res, dict) and all(isinstance(v, np.ndarray) for v in res.values())
            for res in results):
        return None
    layout, size = [], 0
    for res in results:
        entries = []
        for key, value in res.items():
            arr = value
            entries.append((key, arr.dtype.str, arr.shape, size))
            size += -(-arr.nbytes // ALIGN) * ALIGN
        layout.append(tuple(entries))
    name = f"{uuid.uuid4().hex}.bin"
    path = os.path.join(target.directory, name)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError:
        return None
    try:
        try:
            if size:
                os.posix_fallocate(fd, 0, size)
        except OSError:
            os.close(fd)
            fd = -1
            with contextlib.suppress(OSError):
                os.unlink(path)
            return None
        if size:
            buf = np.memmap(path, dtype=np.uint8, mode="r+", shape=(size,))
            for res, entries in zip(results, layout, strict=True):
                for key, dtype, shape, offset in entries:
                    arr = res[key]
                    view = buf[offset:offset + arr.nbytes].view(dtype).reshape(shape)
                    view[...] = arr
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(path)
        raise
    finally:
        if fd >= 0:
            os.close(fd)
    return SharedBlock(name, tuple(layout))


def read_block(target: SharedTarget, block: SharedBlock) -> list[dict]:
    """On the client: the results of ``block`` as read-only arrays mapped from its file,
    which is unlinked at once (its pages stay until the arrays are freed)."""
    path = os.path.join(target.directory, block.name)
    try:
        size = os.path.getsize(path)
        buf = np.memmap(path, dtype=np.uint8, mode="r", shape=(size,)) if size else None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
    out = []
    for entries in block.layout:
        res = {}
        for key, dtype, shape, offset in entries:
            dt = np.dtype(dtype)
            count = int(np.prod(shape, dtype=np.int64))
            if count == 0 or buf is None:
                res[key] = np.empty(shape, dtype=dt)
            else:
                res[key] = np.asarray(buf[offset:offset + count * dt.itemsize]).view(
                    dt).reshape(shape)
        out.append(res)
    return out


@dataclass(frozen=True)
class SharedArrays:
    """Whole output arrays in files of ``target``'s directory that tasks on its host write
    rows of directly: ``files`` maps each variable to ``(file name, dtype, shape)``."""

    target: SharedTarget
    files: tuple


def shared_arrays(target: SharedTarget | None, prefix: str, shape: tuple,
                  dtypes: dict) -> tuple[SharedArrays, dict] | None:
    """On the client: an array of ``shape`` for each variable of ``dtypes``, each in a
    file of ``target``'s directory (its space reserved) mapped here; the
    :class:`SharedArrays` to give the tasks and the arrays; None if there is no target or
    no room (then the caller keeps its arrays in its own memory)."""
    if target is None:
        return None
    files, arrays = [], {}
    for key, dtype in dtypes.items():
        dt = np.dtype(dtype)
        name = f"{prefix}-{uuid.uuid4().hex}.bin"
        path = os.path.join(target.directory, name)
        size = int(np.prod(shape, dtype=np.int64)) * dt.itemsize
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_EXCL, 0o600)
            try:
                if size:
                    os.posix_fallocate(fd, 0, size)
            finally:
                os.close(fd)
        except OSError:
            with contextlib.suppress(OSError):
                os.unlink(path)
            return None
        arrays[key] = (np.asarray(np.memmap(path, dtype=dt, mode="r+", shape=shape))
                       if size else np.empty(shape, dtype=dt))
        files.append((key, name, dt.str, tuple(shape)))
    return SharedArrays(target, tuple(files)), arrays


def place_rows(placement: SharedArrays | None, j0: int, result: dict) -> bool:
    """On a worker: the rows of ``result`` (arrays of shape (rows, ...) for every variable
    of ``placement``) written from row ``j0`` on into its files; False (send them instead)
    if there is no placement, the worker is on another host, a file is not there, or a
    variable is missing or of another dtype or row shape."""
    if placement is None or placement.target.host != host_id():
        return False
    for key, _, dtype, shape in placement.files:
        value = result.get(key)
        if (not isinstance(value, np.ndarray) or value.dtype.str != dtype
                or value.shape[1:] != shape[1:] or j0 + value.shape[0] > shape[0]):
            return False
    for key, name, dtype, shape in placement.files:
        data = np.ascontiguousarray(result[key])
        row = int(np.prod(shape[1:], dtype=np.int64)) * np.dtype(dtype).itemsize
        try:
            fd = os.open(os.path.join(placement.target.directory, name), os.O_WRONLY)
        except OSError:
            return False           # the run ended (its directory removed): nobody reads
        try:
            view, offset = memoryview(data).cast("B"), j0 * row
            while view:
                n = os.pwrite(fd, view, offset)
                view, offset = view[n:], offset + n
        finally:
            os.close(fd)
    return True
