"""What every command shares: the parser class, argument types, the inputs a command
must not overwrite, and the one-position commands' [sweep] warning."""

from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

import xarray as xr

from ..case import case_files, load_case
from ..errors import UsageError, WakeflutterError

RAW = argparse.RawDescriptionHelpFormatter


class Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit status 2."""

    def error(self, message):
        # the top-level parser's name is already the message's prefix ("wakeflutter: ")
        raise UsageError(message if self.prog == "wakeflutter" else f"{self.prog}: {message}")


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


def warn_if_sweep(case, command: str) -> None:
    """One-position commands use the case's base values: say so when it has a [sweep]."""
    if load_case(case).data.get("sweep"):
        warnings.warn(f"{command} ignores the case's [sweep] and uses its base values; run "
                      "'wakeflutter map' for the swept results", UserWarning, stacklevel=2)


def case_inputs(case) -> list:
    """The case file and every file it names: what no output of the run may replace."""
    if case is None:
        return []
    return [case, *case_files(load_case(case)).values()]


def map_inputs(path) -> list:
    """A map file and, when its case file is still at hand, that case and every file it
    names: what an output of ``compare`` or ``report`` may not replace."""
    out = [path]
    try:
        with xr.open_dataset(path) as ds:
            case_file = str(ds.attrs.get("case_file", ""))
    except Exception:  # an unreadable map is the command's own error, reported there
        return out
    if case_file and case_file != "<mapping>" and Path(case_file).is_file():
        try:
            out += case_inputs(case_file)
        except WakeflutterError:
            out.append(case_file)
    return out

