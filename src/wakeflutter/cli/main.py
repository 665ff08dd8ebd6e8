"""Command-line interface: ``wakeflutter SUBCOMMAND ...``.

Exit codes: 0 done, 1 data or computation error, 2 usage error, 130 interrupted (Ctrl-C),
143 and 129 terminated (SIGTERM: ``timeout``, a batch system's wall time; SIGHUP). Errors
print one line on stderr; ``--debug`` shows the traceback instead. Every command runs as
one transaction over its outputs (:func:`wakeflutter.io.atomic.run_outputs`): destinations
are checked before computing and published together at the end.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import signal
import sys
import threading
import warnings

import numpy as np

from .._version import __version__
from ..errors import WakeflutterError
from ..io.atomic import check_text
from . import compare, field, point, report, response, response_map, simulate
from . import map as map_command
from .common import Parser
from .manners import StdoutError, guard_stdout, one_line_warnings

#: the commands in the order ``wakeflutter --help`` lists them
COMMANDS = (point, map_command, simulate, response, response_map, field, compare, report)


def build_parser() -> argparse.ArgumentParser:
    """The ``wakeflutter`` parser with every command's subparser."""
    p = Parser(prog="wakeflutter",
               description="Quasi-static stability of conductors, cables and pipes in "
                           "non-uniform cross-flow.",
               epilog="example:\n  wakeflutter map examples/gaussian.toml -o out/map.nc "
                      "--plot out/map.png",
               formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"wakeflutter {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS:
        command.add_command(sub)
    return p


def _check_argv(argv) -> None:
    for i, a in enumerate(argv):
        check_text(f"argument {i + 1}", a, "file names must be UTF-8")


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """Warnings of the package as one line each; library warnings (numpy's floating-point
    RuntimeWarnings, deprecations) never reach the user as raw text."""
    if not issubclass(category, UserWarning):
        return
    text = " ".join(str(message).split())
    try:
        print(f"wakeflutter: warning: {text}", file=sys.stderr, flush=True)
    except OSError:
        # a standard error that cannot be written (2> /dev/full) must not turn a finished
        # run into a failure and discard its result: the warning is lost, not the run
        pass


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread like Ctrl-C so that a run cleans up
    as it does when interrupted (temporary and shared-memory files removed, a map's part
    file kept for ``--resume``); Python's default would end the process at once."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _raise_terminated(signum, frame):
    raise Terminated(signum)


def _terminating_signals():
    """Install :func:`_raise_terminated` for SIGTERM and SIGHUP (main thread only) and
    return a function restoring the previous handlers."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    saved = {}
    for name in ("SIGTERM", "SIGHUP"):
        number = getattr(signal, name, None)
        if number is not None:
            with contextlib.suppress(ValueError, OSError):
                saved[number] = signal.signal(number, _raise_terminated)

    def restore():
        for number, handler in saved.items():
            with contextlib.suppress(ValueError, OSError, TypeError):
                signal.signal(number, handler)
    return restore


def _run(args) -> int:
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.showwarning = _show_warning
        warnings.simplefilter("default")
        code = int(args.func(args) or 0)
        sys.stdout.flush()
    return code


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    debug = "--debug" in argv
    restore_warnings = one_line_warnings()
    restore_stdout = guard_stdout()
    restore_signals = _terminating_signals()
    stdout_failed = False
    try:
        _check_argv(argv)
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit:             # --help, --version: their text must reach stdout
            sys.stdout.flush()
            raise
        if not getattr(args, "command", None):
            parser.print_help(sys.stderr)
            return 2
        return _run(args)
    except BrokenPipeError:
        # the reader of stdout went away (``--json | head``): outputs are already
        # published; leave quietly (no second error while flushing at exit)
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), sys.stdout.fileno())
        return 1
    except WakeflutterError as exc:
        stdout_failed = isinstance(exc, StdoutError)
        if debug:
            raise
        print(f"wakeflutter: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except MemoryError:
        if debug:
            raise
        print("wakeflutter: error: out of memory; make the request smaller", file=sys.stderr)
        return 1
    except OSError as exc:
        if debug:
            raise
        print(f"wakeflutter: error: {_os_error(exc)}", file=sys.stderr)
        return 1
    except Terminated as exc:
        if debug:
            raise
        print(f"wakeflutter: terminated ({signal.Signals(exc.signum).name})", file=sys.stderr)
        return 128 + exc.signum
    except KeyboardInterrupt:
        if debug:
            raise
        print("wakeflutter: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: say so in one line, traceback with --debug
        if debug:
            raise
        print(f"wakeflutter: internal error: {type(exc).__name__}: {exc} "
              "(rerun with --debug for the traceback)", file=sys.stderr)
        return 1
    finally:
        restore_signals()
        restore_warnings()
        restore_stdout(stdout_failed)


def _os_error(exc: OSError) -> str:
    """One line for an operating-system error on a file: the file, the cause, the fix."""
    name = exc.filename if exc.filename is not None else ""
    hint = {errno.EISDIR: "; expected a file, found a folder",
            errno.ENOTDIR: "; a component of the path is a file, not a folder",
            errno.EACCES: "; check its permissions",
            errno.ENOENT: "",
            errno.ENOSPC: "; free some space",
            errno.EFBIG: "; the file-size limit (ulimit -f) or the file system's",
            errno.ENAMETOOLONG: "; use a shorter name"}.get(exc.errno, "")
    cause = exc.strerror or type(exc).__name__
    return f"{name}: {cause.lower()}{hint}" if name else f"{cause.lower()}{hint}"

