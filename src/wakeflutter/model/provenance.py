"""The provenance every output of a model carries as global attributes."""

from __future__ import annotations

from .._version import __version__
from ..case import named_case_files
from ..io.cf import input_files_attr


def provenance(model) -> dict:
    """Global attributes naming what an output was computed from: ``case_toml`` (the case
    as run, TOML text), ``case_file``, ``input_files`` (JSON: the absolute path and the
    SHA-256 of the case file and of every file it names,
    :func:`wakeflutter.io.cf.input_files_attr`), ``wakeflutter_version``, and the
    descriptions of the flow field (``field``) and of the section's aerodynamics
    (``section``). Maps, responses, response maps and simulations alike."""
    case = model.case
    return {"case_toml": case.text, "case_file": case.source,
            "input_files": input_files_attr(case.source, named_case_files(case)),
            "wakeflutter_version": __version__,
            "field": model.field.describe(),
            "section": model.section.describe() if model.section is not None else
            "none: the force-field route's data give the forces"}
