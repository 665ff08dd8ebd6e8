"""Subcommands beyond ``point`` (map, field, simulate) register here."""

from __future__ import annotations


def add_commands(sub) -> None:
    """Add the remaining subcommands to the ``sub`` subparsers action."""
    return None
