"""wakeflutter: quasi-static stability of bodies in non-uniform cross-flow.

Public API
----------
load_case, analyze_point, root_locus
    Case files and one-position analysis.
fields, sections
    Analytic flow fields and section coefficient curves.
"""

from . import fields, sections
from ._version import __version__
from .analysis import analyze_point, build_model, root_locus
from .case import Case, load_case
from .errors import (
    CaseError,
    CoefficientError,
    ComputationError,
    DataError,
    FieldError,
    UsageError,
    WakeflutterError,
)
from .io.coefficients import read_coefficients
from .io.fields import InterpolatedField, open_field, read_field, write_field

__all__ = [
    "__version__", "fields", "sections", "load_case", "Case", "analyze_point", "root_locus",
    "build_model", "read_field", "open_field", "write_field", "read_coefficients",
    "InterpolatedField", "WakeflutterError", "UsageError", "CaseError", "DataError", "FieldError",
    "CoefficientError", "ComputationError",
]
