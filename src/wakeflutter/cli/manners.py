"""Terminal manners of the CLI: warnings as one line each, write errors on standard
output named as such."""

from __future__ import annotations

import os
import sys
import warnings

from ..errors import DataError


def _show(message, category, filename, lineno, file=None, line=None) -> None:
    text = " ".join(str(message).split())       # one line, whatever the message holds
    kind = "" if category in (UserWarning, RuntimeWarning) else f" ({category.__name__})"
    print(f"wakeflutter: warning: {text}{kind}", file=file or sys.stderr)


def one_line_warnings():
    """Print every warning as ``wakeflutter: warning: …`` on one line of stderr; returns
    a function that puts the previous warning printer back."""
    previous = warnings.showwarning
    warnings.showwarning = _show

    def restore() -> None:
        warnings.showwarning = previous

    return restore


class StdoutError(DataError):
    """Standard output cannot take what a command prints (``> /dev/full``: no space)."""


class GuardedStdout:
    """``sys.stdout`` whose write errors name standard output: an ``OSError`` without a
    file name (``no space left on device``) did not say which file failed, and a disk
    full under a netCDF output reads the same. A closed pipe stays a BrokenPipeError."""

    def __init__(self, stream):
        self._stream = stream

    def _guard(self, method, *args):
        try:
            return method(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            cause = (exc.strerror or type(exc).__name__).lower()
            raise StdoutError(f"standard output: cannot write ({cause}); any output "
                              "files are complete, what the command prints is lost: "
                              "redirect standard output elsewhere (or free some space)"
                              ) from None

    def write(self, text):
        return self._guard(self._stream.write, text)

    def flush(self):
        return self._guard(self._stream.flush)

    def __getattr__(self, name):
        return getattr(self._stream, name)


def guard_stdout():
    """Put a :class:`GuardedStdout` in place; returns a function that puts the stream
    back, discarding (to the null device) whatever it still holds unwritten after a
    :class:`StdoutError`, so that the interpreter's last flush at exit fails no more."""
    original = sys.stdout
    sys.stdout = GuardedStdout(original)

    def restore(failed: bool = False) -> None:
        sys.stdout = original
        if failed:
            try:
                with open(os.devnull, "w") as null:
                    os.dup2(null.fileno(), original.fileno())
            except (OSError, ValueError, AttributeError):
                pass                     # not a file (a test's capture): nothing to flush
    return restore
