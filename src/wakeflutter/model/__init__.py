"""Case → Model: everything the engine needs for one study, as typed objects."""

from .build import (
    Model,
    Windward,
    build_field,
    build_forces,
    build_model,
    build_section,
    build_structure,
    build_sub_average_fields,
    build_windward,
    wake_bodies,
)
from .provenance import provenance
from .span import SpanModel, build_span, plane_modes_of, profile_offsets, span_modes_of

__all__ = [
    "Model", "SpanModel", "Windward", "build_field", "build_forces", "build_model",
    "build_section", "build_span", "build_structure", "build_sub_average_fields",
    "build_windward", "plane_modes_of", "profile_offsets", "provenance", "span_modes_of",
    "wake_bodies",
]
