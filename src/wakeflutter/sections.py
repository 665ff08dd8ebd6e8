"""Section coefficient curves (public namespace); see :mod:`wakeflutter.core.sections`."""

from .core.sections import (
    SECTION_MODELS,
    Circular,
    ParkinsonSmithSquare,
    Section,
    Tabulated,
    body_to_wind,
    wind_to_body,
)

__all__ = ["SECTION_MODELS", "Circular", "ParkinsonSmithSquare", "Section", "Tabulated",
           "body_to_wind", "wind_to_body"]
