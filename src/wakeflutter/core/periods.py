"""The period of a periodic signal from its upward zero crossings, and the longest
averaging window of whole periods.

A strictly periodic flow (a laminar or two-dimensional vortex street) averaged over a
window that is not a whole number of its periods keeps, in the mean, the footprint of the
fractional period: of order amplitude × (fraction of a period) / (window length). A map
differentiates the mean field, so that footprint becomes spurious stiffness, and the two
halves of such a window carry different fractions, so they disagree (docs/theory.md,
"Averaging over whole periods"). :func:`whole_period_window` gives the longest window,
from the first sample, whose two halves are whole periods each.

Pure numpy; time is axis 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

#: the band ±(this × rms) the signal must leave between two crossings: crossings of
#: noise riding on the zero line are not cycles
HYSTERESIS = 0.5
#: largest |interval / period − 1| of any one cycle for the signal to count as periodic
MAX_INTERVAL_DEVIATION = 0.25
#: fewest whole cycles (crossing intervals) the estimate needs
MIN_CYCLES = 4


@dataclass(frozen=True)
class PeriodEstimate:
    """The period of a sampled signal.

    Attributes
    ----------
    period : float
        Least-squares period [units of the sampling interval] of the crossing times
        against their cycle number.
    crossings : numpy.ndarray
        The upward zero crossings [same units], linearly interpolated between samples.
    deviation : float
        Largest |interval / period − 1| over the cycles [1].
    """

    period: float
    crossings: np.ndarray
    deviation: float


def upward_crossings(signal: np.ndarray, sampling_interval: float,
                     hysteresis: float = HYSTERESIS) -> np.ndarray:
    """The times of the upward zero crossings of ``signal − mean(signal)``.

    A crossing counts once per cycle: between two counted crossings the signal must fall
    below −h and rise above +h, h = ``hysteresis`` × its rms (a Schmitt trigger), so that
    noise on the zero line does not add cycles. Of the zero crossings between the fall
    below −h and the rise above +h, the last one is taken, interpolated linearly.

    Parameters
    ----------
    signal : numpy.ndarray
        Finite samples, equally spaced [any unit].
    sampling_interval : float
        Time between samples [any unit; the result is in it].
    hysteresis : float
        Half-width of the dead band [fraction of the rms].

    Returns
    -------
    numpy.ndarray
        Crossing times from the first sample (t = 0).
    """
    s = np.asarray(signal, dtype=float)
    s = s - s.mean()
    h = hysteresis * float(np.sqrt(np.mean(s**2)))
    n = s.size
    idx = np.arange(n)
    last_low = np.maximum.accumulate(np.where(s < -h, idx, -1))
    last_high = np.maximum.accumulate(np.where(s > h, idx, -1))
    k = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    armed = last_low[k] > last_high[k]                 # came from below -h
    next_high = np.minimum.accumulate(np.where(s > h, idx, n)[::-1])[::-1]
    next_low = np.minimum.accumulate(np.where(s < -h, idx, n)[::-1])[::-1]
    rises = (next_high[k + 1] < n) & (next_high[k + 1] < next_low[k + 1])  # goes above +h
    k = k[armed & rises]
    # one crossing per excursion below -h: the last zero crossing before the rise above +h
    if k.size:
        keep = np.r_[last_low[k[1:]] != last_low[k[:-1]], True]
        k = k[keep]
    return (k + s[k] / (s[k] - s[k + 1])) * sampling_interval


def signal_period(signal: np.ndarray, sampling_interval: float) -> PeriodEstimate:
    """The period of a periodic signal from its upward zero crossings.

    Parameters
    ----------
    signal : numpy.ndarray
        Finite, equally spaced samples [any unit].
    sampling_interval : float
        Time between samples (> 0).

    Returns
    -------
    PeriodEstimate

    Raises
    ------
    ParameterError
        Fewer than :data:`MIN_CYCLES` cycles, or a cycle deviating from the period by
        more than :data:`MAX_INTERVAL_DEVIATION`: the signal is not periodic enough for a
        window of whole periods to mean anything.
    """
    s = np.asarray(signal, dtype=float)
    if not (np.isfinite(sampling_interval) and sampling_interval > 0):
        raise ParameterError(f"sampling interval must be finite and > 0, got "
                             f"{sampling_interval!r}")
    if s.ndim != 1 or not np.isfinite(s).all():
        raise ParameterError("the signal must be one finite series")
    if not np.ptp(s) > 0:
        raise ParameterError("the signal is constant: it has no period")
    t = upward_crossings(s, sampling_interval)
    cycles = t.size - 1
    if cycles < MIN_CYCLES:
        raise ParameterError(f"{max(cycles, 0)} whole cycle(s) found; a period needs at "
                             f"least {MIN_CYCLES}")
    number = np.arange(t.size, dtype=float)
    period = float(np.polyfit(number, t, 1)[0])
    deviation = float(np.max(np.abs(np.diff(t) / period - 1.0)))
    if deviation > MAX_INTERVAL_DEVIATION:
        raise ParameterError(
            f"the cycles are not regular: one lasts {100 * deviation:.0f} % more or less "
            f"than the mean period {period:.4g} (at most "
            f"{100 * MAX_INTERVAL_DEVIATION:.0f} % for a periodic signal)")
    return PeriodEstimate(period=period, crossings=t, deviation=deviation)


def whole_period_window(samples: int, sampling_interval: float,
                        period: float) -> tuple[int, int]:
    """The longest window from the first sample whose two halves are whole periods each.

    Each sample stands for one sampling interval of time, so that N samples average over
    N Δt. The window is the even N ≤ ``samples`` nearest to n periods, n the largest even
    number of periods that fits: each half, N/2 samples, then lasts n/2 periods to within
    half a sampling interval.

    Parameters
    ----------
    samples : int
        Samples available.
    sampling_interval : float
        Δt (> 0), in the unit of ``period``.
    period : float
        The period (> 0).

    Returns
    -------
    tuple of int
        (N, n): the samples to keep from the first, and the whole periods they span.

    Raises
    ------
    ParameterError
        When the record is shorter than two periods.
    """
    if not (period > 0 and sampling_interval > 0):
        raise ParameterError("period and sampling interval must be > 0")
    n = 2 * int(np.floor(samples * sampling_interval / (2 * period) + 1e-9))
    if n < 2:
        raise ParameterError(f"{samples} samples of {sampling_interval:.4g} last less than "
                             f"two periods of {period:.4g}")
    kept = 2 * int(np.rint(n * period / (2 * sampling_interval)))
    return min(kept, samples - samples % 2), n      # even, and no more than there are
