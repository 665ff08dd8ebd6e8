"""The engine's one result type, for sections and spans alike."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core import stability
from .reasons import NoData

#: the variables every map has (``reduced_velocity`` and the flags are derived from them)
RESULT_VARS = ("critical_speed", "instability", "onset_frequency", "no_data_reason")
#: with static equilibrium: the deflected position at onset
STATIC_VARS = ("deflected_x", "deflected_y")
#: of a span: the spanwise mode that goes unstable
SPAN_VARS = ("mode",)


#: with ``[map] field_confidence``: the flags of the sub-average maps
CONFIDENCE_VARS = ("field_confidence", "critical_speed_spread")
#: the dtype of every computed map variable (part files, Dask outputs)
VARIABLE_DTYPES = {"critical_speed": np.float64, "instability": np.int8,
                   "onset_frequency": np.float64, "no_data_reason": np.int8,
                   "deflected_x": np.float64, "deflected_y": np.float64, "mode": np.int8,
                   "field_confidence": np.int8, "critical_speed_spread": np.float64,
                   "quasi_steady_flags": np.int8}
#: the value of a variable not computed yet (a part file's fill); NaN for the others
NOT_DONE = {"instability": stability.NO_DATA, "no_data_reason": 0, "mode": 0,
            "field_confidence": 0}


def map_variables(static_equilibrium: bool, span: bool,
                  field_confidence: bool = False) -> tuple[str, ...]:
    """Names of the computed map variables of a study, in file order."""
    return (*RESULT_VARS, *(STATIC_VARS if static_equilibrium else ()),
            *(SPAN_VARS if span else ()), *(CONFIDENCE_VARS if field_confidence else ()))


@dataclass(frozen=True)
class Evaluation:
    """Stability at a flat batch of N rest positions.

    Attributes
    ----------
    critical_speed : ndarray, shape (N,)
        Lowest V0 [m s-1] with a growing eigenvalue; NaN where stable or no data.
    instability : ndarray of int8
        ``stability.INSTABILITY_NAMES`` codes.
    onset_frequency : ndarray
        Frequency [Hz] of the growing mode at onset (0 for divergence).
    no_data_reason : ndarray of int8
        :class:`~wakeflutter.engine.reasons.NoData` codes.
    deflected_x, deflected_y : ndarray or None
        With static equilibrium: the deflected position [D] at onset (of a span: its
        midspan).
    deflected_twist : ndarray or None
        With static equilibrium and torsion: the twist [rad] at onset.
    mode : ndarray of int8 or None
        Of a span: the 1-based spanwise mode number of the growing mode (0: none).
    vector : ndarray of complex, shape (N, n), or None
        Of a span at rest: the modal amplitudes of the growing mode at onset.
    """

    critical_speed: np.ndarray
    instability: np.ndarray
    onset_frequency: np.ndarray
    no_data_reason: np.ndarray
    deflected_x: np.ndarray | None = None
    deflected_y: np.ndarray | None = None
    deflected_twist: np.ndarray | None = None
    mode: np.ndarray | None = None
    vector: np.ndarray | None = None

    def labelled(self, dofs: str) -> Evaluation:
        """Oscillatory onsets of one-translation-DOF systems named galloping."""
        return replace(self, instability=stability.name_oscillatory(self.instability, dofs))

    def map_arrays(self) -> dict[str, np.ndarray]:
        """The map variables (:func:`map_variables`) of this evaluation."""
        out = {k: getattr(self, k) for k in RESULT_VARS}
        if self.deflected_x is not None:
            out["deflected_x"], out["deflected_y"] = self.deflected_x, self.deflected_y
        if self.mode is not None:
            out["mode"] = self.mode
        return out


def onset_evaluation(onset, ok: np.ndarray, reason: np.ndarray) -> Evaluation:
    """The :class:`Evaluation` of an onset search (``critical_speed``, ``instability``,
    ``frequency`` per row) where rows ``ok`` had flow data; a row the search itself found
    without data is outside the field (``reason`` is updated in place)."""
    kind = onset.instability.copy()
    kind[~ok] = stability.NO_DATA
    vc = np.where(ok, onset.critical_speed, np.nan)
    freq = np.where(ok, onset.frequency, np.nan)
    reason[(kind == stability.NO_DATA) & (reason == NoData.NONE)] = NoData.OUTSIDE
    return Evaluation(vc, kind.astype(np.int8), freq, reason)
