"""Terminal manners of the CLI: warnings as one line each."""

from __future__ import annotations

import sys
import warnings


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
