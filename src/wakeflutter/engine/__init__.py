"""The engine: a :class:`~wakeflutter.model.Model` and rest positions → stability arrays.

:func:`evaluate` is the one place that chooses between a section and a span, at rest or
statically deflected; every product (maps, points, responses, streamed and Dask runs)
calls it or :func:`position_system`. Results are :class:`Evaluation` objects; why a
position has no result is a :class:`NoData` reason.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..core import stability
from ..model import Model
from .confidence import CONFIDENCE_MEANINGS, field_confidence_arrays
from .linear import Linearised, linearise_model, screen_flow
from .reasons import (
    NO_DATA_MEANINGS,
    QUASI_STEADY_MEANINGS,
    NoData,
    QuasiSteady,
    no_data_name,
)
from .results import NOT_DONE, RESULT_VARS, VARIABLE_DTYPES, Evaluation, map_variables
from .section import (
    evaluate_sections,
    evaluate_sections_static,
    evaluate_sections_structures,
    section_system,
)
from .span import evaluate_spans, evaluate_spans_static, span_system
from .windward import WINDWARD_DOFS, evaluate_windward, windward_position

__all__ = [
    "CONFIDENCE_MEANINGS", "Evaluation", "Linearised", "NOT_DONE", "NO_DATA_MEANINGS", "NoData",
    "QUASI_STEADY_MEANINGS", "QuasiSteady", "RESULT_VARS", "VARIABLE_DTYPES", "WINDWARD_DOFS",
    "evaluate", "evaluate_structures", "linear_system", "linearise_model", "map_arrays",
    "map_arrays_structures", "map_variables", "no_data_name", "position_system",
    "quasi_steady_flags", "reduced_velocity", "screen_flow", "shares_linearisation",
    "windward_position",
]


def evaluate(model: Model, x: np.ndarray, y: np.ndarray) -> Evaluation:
    """Stability at flat rest positions ``x``, ``y`` [D] by the model's method.

    A section or a span, linearised about the rest position or the static equilibrium at
    each speed; oscillatory onsets of one-translation-DOF systems are named galloping.
    The one evaluation that serial, chunked, resumed and Dask runs share.
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if model.windward is not None:         # a section at rest (build_windward refuses others)
        res = evaluate_windward(model, x, y)
    elif model.span is not None:
        res = (evaluate_spans_static if model.static_equilibrium else evaluate_spans)(
            model, x, y)
    else:
        res = (evaluate_sections_static if model.static_equilibrium else evaluate_sections)(
            model, x, y)
    return res.labelled(model.structure.dofs)


def map_arrays(model: Model, x, y) -> dict[str, np.ndarray]:
    """The map variables (:func:`map_variables`) at flat positions ``x``, ``y`` [D].

    :func:`evaluate`'s, and with sub-average fields (``[map] field_confidence``) the
    same evaluation on a model whose field is each sub-average, compared by
    :func:`~wakeflutter.engine.confidence.field_confidence_arrays`. Every value depends on
    its position only (chunk independence).
    """
    out = evaluate(model, x, y).map_arrays()
    if model.sub_average_fields:
        subs = [evaluate(replace(model, field=f, wake_lift=w, sub_average_fields=(),
                                 sub_average_wake_lifts=()), x, y)
                for f, w in zip(model.sub_average_fields, model.sub_average_wake_lifts,
                                strict=True)]
        out.update(field_confidence_arrays(subs, model.confidence_threshold))
    return out


def shares_linearisation(model: Model) -> bool:
    """Whether structures can be swapped under one linearisation of the model's flow
    (:func:`evaluate_structures`): a section linearised at rest, quasi-static, without
    sub-average fields, no moving windward conductor. (A span's modal structure, a static
    equilibrium, which depends on the stiffness, the flow lag and a ``[windward]`` twin,
    whose defaults follow ``[conductor]``, are evaluated one structure at a time.)"""
    return (model.span is None and not model.static_equilibrium and model.time_lag == 0
            and not model.sub_average_fields and model.windward is None)


def evaluate_structures(model: Model, structures, x, y) -> Evaluation:
    """:func:`evaluate` of ``replace(model, structure=s)`` for every ``s`` of
    ``structures`` at the flat positions ``x``, ``y`` [D], with the flow linearised once
    per position (:func:`~wakeflutter.engine.section.evaluate_sections_structures`;
    :func:`shares_linearisation` must hold). Rows are structure-major
    (``len(structures) * x.size``); the values equal the per-structure evaluation bit for
    bit."""
    if not shares_linearisation(model):
        raise ValueError("evaluate_structures: the model's structure cannot be swapped "
                         "under one linearisation (a span, static equilibrium, flow lag or "
                         "sub-average fields); evaluate one model per structure")
    structures = list(structures)
    res = evaluate_sections_structures(model, structures, x, y)
    return res.labelled(structures[0].dofs)


def map_arrays_structures(model: Model, structures, x, y) -> dict[str, np.ndarray]:
    """:func:`map_arrays` of every structure of ``structures`` at flat positions ``x``,
    ``y`` [D], each array of shape (len(structures), x.size) (see
    :func:`evaluate_structures`)."""
    structures = list(structures)
    n_pos = np.asarray(x).size
    out = evaluate_structures(model, structures, x, y).map_arrays()
    return {k: v.reshape(len(structures), n_pos) for k, v in out.items()}


def linear_system(model: Model, x, y) -> Linearised:
    """The linearised system at rest positions (x, y) [D]: the section's, or for a span
    its modal system (x, y the spacer-end position)."""
    x = np.atleast_1d(np.asarray(x, dtype=float))
    y = np.atleast_1d(np.asarray(y, dtype=float))
    if model.span is not None:
        return span_system(model, x, y)
    return section_system(model, x, y)


def position_system(model: Model, x, y) -> stability.SystemMatrices:
    """The system matrices of :func:`linear_system`."""
    return linear_system(model, x, y).system


def reduced_velocity(model: Model, critical_speed) -> np.ndarray:
    """The reduced velocity V/(f1 D) [1] of critical speeds [m s-1]: the one expression a
    map's ``reduced_velocity`` and its quasi-steady flags are computed from, in the client
    or on a Dask worker (so both give the same bits)."""
    f1 = model.structure.reference_frequency
    return np.asarray(critical_speed) / (f1 * model.conductor_diameter)


def quasi_steady_flags(model: Model, x, y, reduced_velocity) -> np.ndarray:
    """Bit flags (:class:`QuasiSteady`, int8) of results outside quasi-steady theory.

    ``LOW_REDUCED_VELOCITY`` where an onset's V/(f1 D) is below the model's
    ``quasi_steady_min_reduced_velocity``; ``NEAR_WAKE`` where the position (x, y) [D] is
    closer than ``near_wake_distance`` to a wake-making body (docs/theory.md §15).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    rv = np.asarray(reduced_velocity, dtype=float)
    flags = np.zeros(np.broadcast_shapes(x.shape, y.shape, rv.shape), dtype=np.int8)
    with np.errstate(invalid="ignore"):
        low = np.isfinite(rv) & (rv < model.quasi_steady_min_reduced_velocity)
    flags[low] |= QuasiSteady.LOW_REDUCED_VELOCITY
    for bx, by in model.wake_bodies:
        flags[np.hypot(x - bx, y - by) < model.near_wake_distance] |= QuasiSteady.NEAR_WAKE
    return flags
