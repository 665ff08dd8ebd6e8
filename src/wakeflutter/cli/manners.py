"""Terminal manners of the CLI: warnings as one line each."""

from __future__ import annotations

import sys
import warnings


def _show(message, category, filename, lineno, file=None, line=None) -> None:
    text = " ".join(str(message).split())       # one line, whatever the message holds
    kind = "" if category in (UserWarning, RuntimeWarning) else f" ({category.__name__})"
    print(f"wakeflutter: warning: {text}{kind}", file=file or sys.stderr)


def one_line_warnings() -> None:
    """Print every warning as ``wakeflutter: warning: …`` on one line of stderr."""
    warnings.showwarning = _show
