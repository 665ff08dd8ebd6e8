"""What every command shares: the parser class, argument types, the inputs a command
must not overwrite, and the one-position commands' [sweep] warning."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import warnings
from pathlib import Path

import xarray as xr

from ..case import case_files, load_case
from ..errors import UsageError, WakeflutterError
from ..io.atomic import is_discard, run_outputs
from ..io.members import member_files
from ..plot.files import figure_format

RAW = argparse.RawDescriptionHelpFormatter


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit status 2."""

    def error(self, message):
        # the top-level parser's name is already the message's prefix ("wakeflutter: ")
        raise UsageError(message if self.prog == "wakeflutter" else f"{self.prog}: {message}")


def json_text(obj) -> str:
    """``obj`` as JSON, every non-finite number written as null (NaN and Infinity are not
    JSON: a strict reader refuses the whole document); numpy scalars as numbers, numpy
    arrays as lists. Every ``--json`` output goes through here."""
    def clean(o):
        if hasattr(o, "tolist") and not isinstance(o, dict | list | tuple | str):
            o = o.tolist()                          # a numpy scalar or array
        if isinstance(o, float):
            return o if math.isfinite(o) else None
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [clean(v) for v in o]
        return o

    return json.dumps(clean(obj), allow_nan=False)


def add_debug(parser: argparse.ArgumentParser) -> None:
    """``--debug`` accepted after the command too (``wakeflutter map CASE --debug``)."""
    parser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help=argparse.SUPPRESS)


def finite_float(text: str) -> float:
    """An argparse type: a finite number (nan, inf and overflowing values are usage errors)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    if abs(v) > 1e15:       # the bound the case file puts on every number
        raise argparse.ArgumentTypeError(f"expected |value| <= 1e15, got {text!r}")
    return v


#: Dask protocols ``--scheduler`` cannot use from the command line, and why
_SCHEDULER_PROTOCOLS_REFUSED = {
    "inproc": "is a scheduler inside the same Python process, never a running cluster",
    "tls": "needs certificates, which the command line cannot pass",
    "wss": "needs certificates, which the command line cannot pass",
    "ucx": "needs the UCX transport (ucx-py), not installed with wakeflutter",
}


def check_scheduler(address: str) -> None:
    """``--scheduler``: ``tcp://HOST:PORT`` (or ``HOST:PORT``, ``ws://HOST:PORT``), else a
    :class:`UsageError` saying the expected form (Dask raised a ValueError or TypeError)."""
    text = address.strip()
    proto, sep, _ = text.partition("://")
    if sep and proto.lower() in _SCHEDULER_PROTOCOLS_REFUSED:
        raise UsageError(f"--scheduler {address!r}: the {proto}:// protocol "
                         f"{_SCHEDULER_PROTOCOLS_REFUSED[proto.lower()]}; expected "
                         "tcp://HOST:PORT, e.g. tcp://127.0.0.1:8786")
    host = r"(\[[0-9a-fA-F:]+\]|[A-Za-z0-9][\w.-]*)"
    m = re.fullmatch(rf"(?:(?:tcp|ws)://)?{host}:(\d{{1,5}})", text)
    if not m or not 0 < int(m.group(2)) < 65536:
        no_port = re.fullmatch(rf"(?:(?:tcp|ws)://)?{host}", text) is not None
        raise UsageError(f"--scheduler {address!r}: not a scheduler address"
                         f"{' (no port)' if no_port else ''}; expected tcp://HOST:PORT (the "
                         "port the scheduler listens on, 1-65535), e.g. tcp://127.0.0.1:8786")


def add_no_plot(parser: argparse.ArgumentParser) -> None:
    """``--no-plot`` beside a ``--plot``: no figure (refused together with ``--plot``)."""
    parser.add_argument("--no-plot", action="store_true",
                        help="do not draw a plot (refused with --plot)")


def check_plot_options(args) -> None:
    """``--plot`` with ``--no-plot`` contradict each other: a usage error, not a silence."""
    if getattr(args, "no_plot", False) and args.plot is not None:
        raise UsageError(f"--plot {args.plot} and --no-plot contradict each other; give one")


def check_resume_output(args) -> None:
    """``--resume`` into ``-o /dev/null``: nothing is kept to resume from, so no effect."""
    if args.resume and args.output is not None and is_discard(args.output):
        raise UsageError(f"--resume has no effect with -o {args.output} (a discarded output "
                         "keeps no part files to resume from); drop --resume or give a file")


def positive_float(text: str) -> float:
    """An argparse type: a finite number > 0."""
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number (> 0), got {text!r}")
    return v


def wind_speed(text: str) -> float:
    """An argparse type: a wind speed V0 [m s-1], > 0 and within the case file's bound."""
    v = positive_float(text)
    if v > 1e4:
        raise argparse.ArgumentTypeError(f"expected a wind speed <= 1e4 m/s, got {text!r}")
    return v


def count_of_at_least(minimum: int):
    """An argparse type: a whole number >= ``minimum``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") \
                from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, "
                                             f"got {text!r}")
        return v
    return parse


#: the suffixes of a netCDF output: those the readers take for netCDF (docs/inputs.md)
NETCDF_SUFFIXES = (".nc", ".nc4", ".netcdf", ".cdf")


def netcdf_output(path, label: str = "-o"):
    """``path`` if its name says netCDF (or it is the null device), else a usage error: a
    netCDF file named ``x.png`` is found by no reader and opened by no viewer."""
    if path is not None and not is_discard(path):
        suffix = Path(path).suffix
        if suffix.lower() not in NETCDF_SUFFIXES:
            found = f"'{suffix}'" if suffix else "no suffix"
            raise UsageError(f"{label} {path}: writes netCDF, but the name has {found}; "
                             "expected a name ending in .nc (or .nc4, .netcdf, .cdf)")
    return path


def figure_output(path, label: str = "--plot", formats: tuple[str, ...] | None = None):
    """``path`` if matplotlib writes the format its suffix names (``formats``: only
    those), else a usage error before any computation."""
    if path is not None and not is_discard(path):
        fmt = figure_format(path, label)
        if formats is not None and fmt not in formats:
            raise UsageError(f"{label} {path}: expected a name ending in "
                             f"{' or '.join('.' + f for f in formats)}, found '.{fmt}'")
    return path


@contextlib.contextmanager
def checked_outputs(outputs: dict, inputs=(), lock=(), *, netcdf=(), figures=(), pdf=()):
    """:func:`~wakeflutter.io.atomic.run_outputs`, and then, still before anything is
    computed, the outputs labelled in ``netcdf``, ``figures`` and ``pdf`` checked to be
    named for what they get (:func:`netcdf_output`, :func:`figure_output`); the
    destination's own problems (an input, a device, a missing folder) are named first."""
    with run_outputs(outputs, inputs, lock=lock) as run:
        for label in netcdf:
            netcdf_output(outputs.get(label), label)
        for label in figures:
            figure_output(outputs.get(label), label)
        for label in pdf:
            figure_output(outputs.get(label), label, formats=("pdf",))
        yield run


def warn_if_sweep(case, command: str) -> None:
    """One-position commands use the case's base values: say so when it has a [sweep]."""
    if load_case(case).data.get("sweep"):
        warnings.warn(f"{command} ignores the case's [sweep] and uses its base values; run "
                      "'wakeflutter map' for the swept results", UserWarning, stacklevel=2)


def case_inputs(case) -> list:
    """The case file, every file it names and the files those name (a ``.pvd``'s
    datasets): what no output of the run may replace."""
    if case is None:
        return []
    named = list(case_files(load_case(case)).values())
    return [case, *named, *(q for p in named for q in member_files(p))]


def map_inputs(path) -> list:
    """A map file and, when its case file is still at hand, that case and every file it
    names: what an output of ``compare`` or ``report`` may not replace."""
    out = [path]
    try:
        with xr.open_dataset(path) as ds:
            case_file = str(ds.attrs.get("case_file", ""))
            recorded = ds.attrs.get("input_files")
    except Exception:  # an unreadable map is the command's own error, reported there
        return out
    try:                # where the map recorded its inputs (absolute: wherever this runs)
        out += [e["path"] for e in json.loads(recorded) if isinstance(e.get("path"), str)]
    except (TypeError, ValueError, AttributeError):
        pass
    if case_file and case_file != "<mapping>" and Path(case_file).is_file():
        try:
            out += case_inputs(case_file)
        except WakeflutterError:
            out.append(case_file)
    return out

