"""Safe writing: every output goes to a private temporary file in the target folder, then is
renamed into place, so an error, Ctrl-C or kill leaves the previous file or none.

Three mechanisms, one per kind of fault (docs/reliability.md):

* :func:`check_destination` refuses, before anything is computed, a destination that cannot
  be a regular output file: an empty name, a name too long, a missing folder, a folder that
  is a file, a folder we cannot write, a directory, a FIFO, socket or device. ``/dev/null``
  is accepted and means *discard*: the output is written to a private temporary file (so
  write errors still show) and deleted; ``/dev/null`` itself is never opened or replaced.
* :func:`run_outputs` makes one run a transaction: its destinations are checked together
  (not an input of the run, not twice the same file), every :func:`atomic_path` inside it
  only writes its temporary file, and the files are renamed into place together when the
  whole run succeeded — a failure anywhere publishes nothing and replaces nothing.
* :func:`output_lock` holds an advisory lock (``flock``) beside an output for the whole run,
  so a second run into the same output refuses at once, naming the holder.

Temporary files are created with ``mkstemp`` (``O_CREAT | O_EXCL``, mode 0600): a symbolic
link planted at a predictable name is never followed.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import fcntl
import json
import os
import socket
import stat
import tempfile
import time
from pathlib import Path

from ..errors import DataError, UsageError

# write failures of the file system, reported as a data error naming the target
_WRITE_ERRNOS = {
    errno.ENOSPC: "no space left on the device (disk full)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EFBIG: "file too large for this file system or the file-size limit (ulimit -f)",
    errno.EROFS: "read-only file system",
    errno.EIO: "input/output error",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
}


# the longest companion file name of an output: ``.OUT.part.json`` (a map's resume state)
COMPANION_SUFFIX = ".part.json"


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _is_devnull(st: os.stat_result) -> bool:
    try:
        null = os.stat(os.devnull)
    except OSError:
        return False
    # any node of the null device (its device numbers), not only the one in /dev
    return stat.S_ISCHR(st.st_mode) and st.st_rdev == null.st_rdev


def is_discard(path) -> bool:
    """True when ``path`` is the null device: the output is computed and thrown away."""
    try:
        return _is_devnull(os.stat(path))
    except (OSError, ValueError):
        return False


def check_text(what: str, text: str, fix: str) -> None:
    """A path or argument must be UTF-8 without NUL bytes: else a usage error naming it."""
    if "\0" in text:
        raise UsageError(f"{what} contains a NUL byte")
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise UsageError(f"{what} {text.encode('utf-8', 'surrogateescape')!r} is not valid "
                         f"UTF-8 ({fix})") from None


def check_destination(path, label: str = "output", *, extra_name: int = 0) -> Path:
    """Check that ``path`` can receive an output file; return it as a Path.

    Parameters
    ----------
    path : path
        The destination the user gave.
    label : str
        How the user named it (``-o``, ``--plot``), for the message.
    extra_name : int
        Bytes that companion files add to the name (the ``.OUT.part.json`` of a map).

    Raises
    ------
    UsageError
        Anything that makes the destination impossible, with the cause and the fix.
    """
    text = os.fspath(path)
    if not text.strip():
        raise UsageError(f"{label}: empty file name; give a file name such as map.nc")
    check_text(f"{label}: file name", text, "rename it")
    target = Path(text)
    if text.endswith(os.sep) or target.name in ("", ".", ".."):
        raise UsageError(f"{label} {text}: names a folder; give a file name such as map.nc")
    target = _through_links(target, label)
    folder = target.parent
    if not folder.exists():
        above = folder
        while not above.exists() and above != above.parent:
            above = above.parent
        if above.exists() and not above.is_dir():
            raise UsageError(f"{label} {target}: {above} is a file, not a folder")
        raise UsageError(f"{label} {target}: folder {folder} does not exist; create it first")
    if not folder.is_dir():
        raise UsageError(f"{label} {target}: {folder} is not a folder")
    limit = _name_max(folder)
    if len(os.fsencode(target.name)) + extra_name > limit:
        raise UsageError(f"{label} {target.name[:40]}...: file name too long "
                         f"({len(os.fsencode(target.name))} bytes; at most "
                         f"{limit - extra_name} here)")
    if len(os.fsencode(os.path.abspath(text))) + extra_name >= 4096:
        raise UsageError(f"{label}: path too long (at most 4095 bytes)")
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise UsageError(f"{label} {target}: {exc.strerror}") from None
    if st is not None:
        if _is_devnull(st):
            return target
        if stat.S_ISDIR(st.st_mode):
            raise UsageError(f"{label} {target}: is a directory; give a file name inside it")
        if not stat.S_ISREG(st.st_mode):
            kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(st.st_mode) else
                    "a socket" if stat.S_ISSOCK(st.st_mode) else
                    "a character device" if stat.S_ISCHR(st.st_mode) else
                    "a block device" if stat.S_ISBLK(st.st_mode) else "not a regular file")
            raise UsageError(f"{label} {target}: is {kind}; outputs must be regular files "
                             f"({os.devnull} discards)")
    try:
        fd, probe = tempfile.mkstemp(prefix=".wf-", suffix=".probe", dir=folder)
    except OSError as exc:
        why = _WRITE_ERRNOS.get(exc.errno, exc.strerror)
        raise UsageError(f"{label} {target}: cannot create files in {folder} ({why})") from None
    os.close(fd)
    os.unlink(probe)
    return target


def _same_file(a: os.stat_result, b: os.stat_result) -> bool:
    return (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)


class _Run:
    """The destinations of one run and the temporary files waiting to be renamed."""

    def __init__(self):
        self.pending: dict[Path, str] = {}
        self.after_publish: list = []

    def publish(self) -> None:
        for target, tmp in list(self.pending.items()):
            _rename_into_place(tmp, target)
            del self.pending[target]
        for fn in self.after_publish:
            fn()

    def discard(self) -> None:
        for tmp in self.pending.values():
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self.pending.clear()


_RUN: contextvars.ContextVar[_Run | None] = contextvars.ContextVar("wakeflutter_run",
                                                                  default=None)


@contextlib.contextmanager
def run_outputs(outputs, inputs=(), lock=()):
    """One run as a transaction over its output files.

    Parameters
    ----------
    outputs : mapping of label to path or None
        The run's destinations (``{"-o": "map.nc", "--plot": "map.png"}``); None is skipped.
    inputs : iterable of paths
        Files the run reads (case file, files the case names, a field source): no output
        may be one of them, after symbolic and hard links.
    lock : iterable of labels
        Outputs to hold :func:`output_lock` on for the whole run (until published).

    Every :func:`atomic_path` inside the block writes only its temporary file; they are all
    renamed into place when the block ends without error, and all deleted otherwise.
    """
    seen: list[tuple[os.stat_result | None, str, str, Path]] = []
    for label, path in outputs.items():
        if path is None:
            continue
        # a locked output has companions: .OUT.lock, and for a map .OUT.part.json
        target = check_destination(path, label,
                                   extra_name=len(COMPANION_SUFFIX) + 1 if label in lock else 0)
        if is_discard(target):
            continue
        real = os.path.realpath(target)
        try:
            st = os.stat(target)
        except OSError:
            st = None
        for st2, real2, label2, target2 in seen:
            if real == real2 or (st is not None and st2 is not None and _same_file(st, st2)):
                raise UsageError(f"{label} {target} is the same file as {label2} {target2}; "
                                 "give each output its own name")
        seen.append((st, real, label, target))
    for inp in inputs:
        if inp is None:
            continue
        try:
            ist = os.stat(inp)
        except OSError:
            ist = None
        ireal = os.path.realpath(inp)
        for st, real, label, target in seen:
            if real == ireal or (st is not None and ist is not None and _same_file(st, ist)):
                raise UsageError(f"{label} {target} is an input of this run ({inp}); "
                                 "writing it would destroy the input: choose another name")
    with contextlib.ExitStack() as locks:
        for label in lock:
            if outputs.get(label) is not None:
                locks.enter_context(output_lock(outputs[label]))
        run = _Run()
        token = _RUN.set(run)
        try:
            yield run
            run.publish()
        finally:
            run.discard()
            _RUN.reset(token)


def when_published(fn) -> None:
    """Call ``fn`` once the outputs are in place (at once outside :func:`run_outputs`)."""
    run = _RUN.get()
    if run is None:
        fn()
    else:
        run.after_publish.append(fn)


SYSTEM_TREES = ("/dev", "/proc", "/sys")


def _through_links(target: Path, label: str) -> Path:
    """The file an output path really names: a symbolic link is written through (the link
    stays, its target is replaced), never replaced by a regular file; a path that is or
    leads into /dev, /proc or /sys (``/dev/stdout``, ``/proc/self/fd/1``) is refused, except
    the null device, which discards."""
    def system(p: str) -> bool:
        return any(p == t or p.startswith(t + os.sep) for t in SYSTEM_TREES)

    if is_discard(target):
        return target
    hops, p = 0, os.path.abspath(target)
    while True:
        if system(p):
            raise UsageError(f"{label} {target}: leads to the system file {p}; outputs must "
                             f"be regular files ({os.devnull} discards)")
        if not os.path.islink(p) or hops > 40:
            break
        p = os.path.normpath(os.path.join(os.path.dirname(p), os.readlink(p)))
        hops += 1
    real = os.path.realpath(target)
    if system(real):
        raise UsageError(f"{label} {target}: leads to the system file {real}; outputs must "
                         f"be regular files ({os.devnull} discards)")
    return Path(real) if os.path.islink(target) else target


def _rename_into_place(tmp: str, target: Path) -> None:
    # mkstemp makes the file private (0600); give it the mode a plain open() would,
    # or keep the mode of the file it replaces
    try:
        mode = os.stat(target).st_mode & 0o777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    os.chmod(tmp, mode)
    os.replace(tmp, target)


def private_temp(folder: Path, name: str, suffix: str = ".tmp") -> str:
    """A new private temporary file (O_EXCL, 0600) in ``folder``; its name fits NAME_MAX."""
    room = _name_max(folder) - len(suffix) - 12
    prefix = "." + name[:max(1, room)] + "."
    while len(os.fsencode(prefix)) > max(2, room):
        prefix = prefix[:-2] + "."
    fd, tmp = tempfile.mkstemp(prefix=prefix, suffix=suffix, dir=folder)
    os.close(fd)
    return tmp


def write_error(target, exc: BaseException) -> DataError | None:
    """A named error for a file-system failure while writing ``target``, or None."""
    code = getattr(exc, "errno", None)
    if code is None and isinstance(exc, RuntimeError):
        # netCDF4 reports the OS error by its text ("File too large")
        code = next((c for c in _WRITE_ERRNOS if os.strerror(c) in str(exc)), None)
    if code is None and isinstance(exc, RuntimeError):
        # the netCDF library reports a failed write as "NetCDF: HDF error" etc.; the
        # OS cause, if any, is the last failed call's errno
        code = _probe_space(target)
    if code in _WRITE_ERRNOS:
        return DataError(f"{target}: cannot write: {_WRITE_ERRNOS[code]} "
                         f"([Errno {code}] {errno.errorcode.get(code, '')}); nothing was replaced")
    if isinstance(exc, OSError):
        return DataError(f"{target}: cannot write: {exc.strerror or exc}; nothing was replaced")
    if isinstance(exc, RuntimeError) and str(exc).startswith("NetCDF:"):
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
        why = (f"the file-size limit (ulimit -f, {soft} bytes) is probably reached"
               if soft != resource.RLIM_INFINITY else "the disk may be full or failing")
        return DataError(f"{target}: cannot write ({exc}): {why}; nothing was replaced")
    return None


def _probe_space(target) -> int | None:
    folder = Path(target).parent
    try:
        s = os.statvfs(folder)
    except OSError:
        return None
    return errno.ENOSPC if s.f_bavail * s.f_frsize < 1 << 20 else None


@contextlib.contextmanager
def named_write_errors(target):
    """Turn a file-system failure while writing ``target`` into a named DataError."""
    try:
        yield
    except (OSError, RuntimeError) as exc:
        named = write_error(target, exc)
        if named is None:
            raise
        raise named from exc


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds.

    The temporary file is removed on any exception (including KeyboardInterrupt), and an
    existing ``path`` is only replaced when the block completed — inside
    :func:`run_outputs`, only when the whole run completed. A destination that cannot be a
    regular file is refused before the block runs (:func:`check_destination`);
    ``/dev/null`` discards.
    """
    target = check_destination(path)
    discard = is_discard(target)
    folder = Path(tempfile.gettempdir()) if discard else (target.parent
                                                          if str(target.parent) else Path("."))
    tmp = private_temp(folder, target.name, ".part")
    run = _RUN.get()
    try:
        try:
            yield tmp
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        except (OSError, RuntimeError) as exc:
            named = write_error(target, exc)
            if named is None:
                raise
            raise named from exc
        if discard:
            os.unlink(tmp)
        elif run is not None:
            old = run.pending.pop(target, None)
            if old is not None:
                with contextlib.suppress(OSError):
                    os.unlink(old)
            run.pending[target] = tmp
        else:
            _rename_into_place(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def output_lock(output):
    """Hold an exclusive advisory lock on ``.OUT.lock`` beside ``output`` for the block.

    A second holder refuses at once (no waiting) with a :class:`DataError` naming the
    first run (pid, host, start time). The lock file is opened without following symbolic
    links and removed when the run ends.
    """
    target = Path(output)
    if is_discard(target):
        yield
        return
    lock = target.with_name(f".{target.name}.lock")
    key = os.path.realpath(lock)
    if key in _HELD:            # this process holds it already (the CLI around run_map)
        yield
        return
    fd = -1
    for _attempt in range(20):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise DataError(f"{lock}: is a symbolic link; remove it (a lock file is never "
                                "followed)") from None
            raise DataError(f"{lock}: cannot create the lock file ({exc.strerror})") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise DataError(f"{lock}: is not a regular file; remove it")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fd)
            os.close(fd)
            raise DataError(f"{target}: another run is writing this output ({holder}); wait "
                            "for it to finish or choose another -o") from None
        # the previous holder may have removed the file between our open and lock
        try:
            same = _same_file(os.fstat(fd), os.stat(lock, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
        fd = -1
    if fd < 0:
        raise DataError(f"{lock}: could not take the lock (it kept being replaced)")
    info = {"pid": os.getpid(), "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    os.ftruncate(fd, 0)
    os.write(fd, json.dumps(info).encode())
    _HELD.add(key)
    try:
        yield
    finally:
        _HELD.discard(key)
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)


_HELD: set[str] = set()


def _read_holder(fd: int) -> str:
    try:
        info = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return (f"pid {int(info['pid'])} on {info['host']}, started {info['started']}")
    except (OSError, ValueError, KeyError, TypeError):
        return "holder unknown"
