"""Analytic flow fields (public namespace); see :mod:`wakeflutter.core.fields`."""

from .core.fields import (
    FIELD_KEYS,
    FIELD_MODELS,
    Field,
    GaussianWake,
    Shear,
    Sink,
    SumField,
    Translated,
    Uniform,
    field_from_config,
    superpose_wakes,
)

__all__ = ["FIELD_KEYS", "FIELD_MODELS", "Field", "GaussianWake", "Shear", "Sink", "SumField",
           "Translated", "Uniform", "field_from_config", "superpose_wakes"]
