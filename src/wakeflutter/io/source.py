"""What an input path may be, and bounded reads of it.

Inputs are regular files, folders (an OpenFOAM case) or pipes (``cat f.csv | wakeflutter
field info /dev/stdin``). Anything else — a character device such as ``/dev/zero``, a
socket — is refused from its ``stat`` before a byte is read; a named pipe is opened
without blocking (no writer: an empty input, not a hang) and read once, to a size limit
named in the message, so that nothing is read twice and no first bytes are lost.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import DataError

#: largest text input read [bytes]; a 10^6-point CSV is about 60 MB
MAX_TEXT_BYTES = 1 << 30


def input_kind(path: Path, what: str, error=DataError) -> str:
    """``"file"``, ``"dir"`` or ``"pipe"``; anything else raises ``error`` naming it."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what} ({exc.strerror or exc})") from None
    if stat.S_ISREG(st.st_mode):
        return "file"
    if stat.S_ISDIR(st.st_mode):
        return "dir"
    if stat.S_ISFIFO(st.st_mode):
        return "pipe"
    kind = ("a character device" if stat.S_ISCHR(st.st_mode) else
            "a block device" if stat.S_ISBLK(st.st_mode) else
            "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
    raise error(f"{path}: is {kind}; expected a regular file (a {what})")


def read_bytes(path, what: str, *, limit: int = MAX_TEXT_BYTES, error=DataError) -> bytes:
    """The whole content of a regular file or pipe, at most ``limit`` bytes.

    A larger input is refused with the limit in the message, never read to the end.
    """
    path = Path(path)
    kind = input_kind(path, what, error)
    if kind == "dir":
        raise error(f"{path}: is a directory; expected a {what}")
    if kind == "file" and path.stat().st_size > limit:
        raise error(f"{path}: {path.stat().st_size} bytes, more than the {limit} bytes a "
                    f"{what} may have")
    try:
        fd = os.open(path, os.O_RDONLY | (os.O_NONBLOCK if kind == "pipe" else 0))
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        if kind == "pipe":
            os.set_blocking(fd, True)    # no writer: read() returns at once with EOF
        chunks, total = [], 0
        while True:
            block = os.read(fd, min(1 << 20, limit + 1 - total))
            if not block:
                break
            chunks.append(block)
            total += len(block)
            if total > limit:
                raise error(f"{path}: more than the {limit} bytes a {what} may have "
                            "(stopped reading there)")
    except OSError as exc:
        raise error(f"{path}: cannot read ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    return b"".join(chunks)
