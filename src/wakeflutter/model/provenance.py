"""The provenance every output of a model carries as global attributes."""

from __future__ import annotations

from .._version import __version__


def provenance(model) -> dict:
    """Global attributes naming what an output was computed from: ``case_toml`` (the case
    as run, TOML text), ``case_file``, ``wakeflutter_version``, and the descriptions of the
    flow field (``field``) and of the section's aerodynamics (``section``)."""
    case = model.case
    return {"case_toml": case.text, "case_file": case.source,
            "wakeflutter_version": __version__,
            "field": model.field.describe(), "section": model.section.describe()}
