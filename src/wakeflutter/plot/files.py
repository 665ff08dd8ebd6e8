"""Figure files: the format a file name asks for (checked before any computation) and the
atomic write in that format."""

from __future__ import annotations

from pathlib import Path

from ..errors import UsageError
from ..io.atomic import atomic_path, is_discard


def figure_formats() -> tuple[str, ...]:
    """The suffixes (without the dot) matplotlib writes here: its canvas's file types but
    ``pgf``, which needs a LaTeX installation."""
    from matplotlib.backend_bases import FigureCanvasBase

    return tuple(sorted(set(FigureCanvasBase.get_supported_filetypes()) - {"pgf"}))


def figure_format(path, label: str = "--plot") -> str:
    """The format of a figure file by its suffix (``png``, ``pdf``, ``svg`` ...).

    Raises
    ------
    UsageError
        A suffix matplotlib cannot write, or none: the file would hold another format than
        its name says (every figure was a PNG whatever the name, before).
    """
    if is_discard(path):
        return "png"
    suffix = Path(path).suffix.lower().lstrip(".")
    formats = figure_formats()
    if suffix not in formats:
        found = f".{suffix} is not a figure format" if suffix else "no suffix"
        others = ", ".join(f".{f}" for f in formats if f != "png")
        raise UsageError(f"{label} {path}: {found}; expected a figure name ending in .png "
                         f"(or {others})")
    return suffix


def save_figure(fig, path, dpi: int = 150) -> None:
    """Write a figure atomically in the format its name's suffix asks for, and close it."""
    import matplotlib.pyplot as plt

    fmt = figure_format(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    plt.close(fig)
