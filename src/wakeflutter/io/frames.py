"""The order of a sequence's snapshot files from their names: one number that changes
between names alike, a frame number (B00001.txt, B00002.txt, ...) or a time with decimals
or an exponent (OpenFOAM-style U_0.5.csv, U_1.csv, U_5e-05.csv, ... or time folders
0.5/U.csv, 1/U.csv, 5e-05/U.csv, ...)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import FieldError

_INTEGER = re.compile(r"(\d+)")
# a time as OpenFOAM names it: 0.5, 1, 0.00015 or 5e-05
_DECIMAL = re.compile(r"(\d+(?:\.\d+)?(?:[eE][-+]?\d+)?)")
#: relative deviation of the names' time step from a sampling interval given tolerated
_STEP_TOLERANCE = 1e-3


def frame_order(paths: list[Path], where: str, *, listed: bool = False,
                sampling_interval: float | None = None
                ) -> tuple[list[Path], np.ndarray | None]:
    """The files in time order and their times [s] where the names give them.

    Names whose one changing number has a decimal point in at least one of them (a time)
    are ordered by its value and return those times (evenly spaced or not: the sequence
    reader checks the spacing and names two files); other names by the one frame number
    that changes, checked to be evenly spaced (times None). Names without such a number
    keep their order if they were listed, and are refused if they came from a glob
    (their sorted order is not a time order).

    An explicit ``sampling_interval`` [s] wins over times in the names that it does not
    match, where the names are frame numbers as well (run2.1.csv … run2.9.csv: frames 1 …
    9 of run 2, not times 2.1 … 2.9 s): then the frame order and no times; names that
    can only be times (U_0.5.csv, U_1.csv, ...) at another step are refused, naming both.

    Raises
    ------
    FieldError
        Names not alike (a stray file, two runs), more than one number changing, two
        files at one frame number or time, frame numbers not evenly spaced.
    """
    if len(paths) < 2:
        return paths, None
    times = _time_values(paths)
    if times is not None:
        order = np.argsort(times, kind="stable")
        times, paths = times[order], [paths[i] for i in order]
        same = np.flatnonzero(np.diff(times) == 0)
        if sampling_interval is not None and not _same_step(times, sampling_interval):
            return _as_frames(paths, times, where, float(sampling_interval)), None
        if not same.size:
            return paths, times
        try:               # run2.1.csv ... run2.10.csv: frames 1 ... 10 of run 2
            return _frame_number_order(paths, where, listed=listed), None
        except FieldError:
            i = int(same[0])
            raise FieldError(f"{where}: {paths[i]} and {paths[i + 1]} name the same time "
                             f"{times[i]:g}; one snapshot per time") from None
    return _frame_number_order(paths, where, listed=listed), None


def _same_step(times: np.ndarray, dt: float) -> bool:
    steps = np.diff(times)
    if not steps.size or (steps <= 0).any():
        return False
    step = float(np.median(steps))
    return abs(step - dt) <= _STEP_TOLERANCE * step


def _as_frames(paths: list[Path], times: np.ndarray, where: str, dt: float) -> list[Path]:
    """The names as frame numbers, where the sampling interval given contradicts their
    times; refused naming both where they can only be times."""
    try:
        return _frame_number_order(paths, where, listed=False)
    except FieldError:
        steps = np.diff(times)
        what = (f"are {float(np.median(steps)):g} s apart" if steps.size and
                (steps > 0).all() else "repeat")
        raise FieldError(f"{where}: sampling_interval {dt:g} s given, but the source's "
                         f"times {what} (named by the files: {paths[0].name} at "
                         f"{times[0]:g} s, {paths[1].name} at {times[1]:g} s; names that "
                         "cannot be frame numbers): give the names' interval or none"
                         ) from None


def named_times(paths: list[Path]) -> bool:
    """Whether file names carry their times (:func:`frame_order`: a number with a decimal
    point in some of them)."""
    return len(paths) > 1 and _time_values([Path(p) for p in paths]) is not None


def _time_values(paths: list[Path]) -> np.ndarray | None:
    """The times of names alike but for one number with a decimal point or an exponent in
    some of them (the others whole: 0.5, 1, 1.5, ...; 5e-05, 0.0001, ...); None for any
    other names."""
    parts = [_DECIMAL.split(str(p)) for p in paths]
    if not _alike(parts):
        return None
    tokens = np.array([p[1::2] for p in parts])
    varying = [k for k in range(tokens.shape[1]) if np.unique(tokens[:, k]).size > 1]
    if len(varying) != 1 or not any("." in t or "e" in t.lower()
                                    for t in tokens[:, varying[0]]):
        return None
    return np.array([float(t) for t in tokens[:, varying[0]]])


def _alike(parts: list[list[str]]) -> bool:
    """Names split at their numbers are alike: the same text between the same count of
    numbers (at least one)."""
    return len({len(p) for p in parts}) == 1 and len(parts[0]) >= 2 and all(
        p[0::2] == parts[0][0::2] for p in parts)


def _frame_number_order(paths: list[Path], where: str, *, listed: bool) -> list[Path]:
    parts = [_INTEGER.split(str(p)) for p in paths]
    same_shape = len({len(p) for p in parts}) == 1 and all(
        p[0::2] == parts[0][0::2] for p in parts)
    varying = []
    if same_shape and len(parts[0]) >= 2:
        numbers = np.array([[int(d) for d in p[1::2]] for p in parts])
        varying = [k for k in range(numbers.shape[1]) if np.unique(numbers[:, k]).size > 1]
    if len(varying) != 1:
        if listed:
            return paths
        decimal = [_DECIMAL.split(str(p)) for p in paths]
        if not same_shape and _alike(decimal):     # r1_0.5, r2_0.5, r1_1, ...: times
            parts, same_shape = decimal, True
            varying = [k for k in range(len(parts[0]) // 2)
                       if len({p[2 * k + 1] for p in parts}) > 1]
        raise FieldError(f"{where}: cannot put the {len(paths)} files in frame order: "
                         f"{_order_problem(paths, parts, same_shape, varying)}; the "
                         "pattern must match one run's frames, named alike with one frame "
                         "number (B00001.txt, B00002.txt, ...) or time (U_0.5.csv, "
                         "U_1.csv, ...), or give the files as a list in time order")
    frame = numbers[:, varying[0]]
    order = np.argsort(frame, kind="stable")
    frame = frame[order]
    paths = [paths[i] for i in order]
    steps = np.diff(frame)
    if (steps == 0).any():
        i = int(np.flatnonzero(steps == 0)[0])
        raise FieldError(f"{where}: {paths[i]} and {paths[i + 1]} have the same frame "
                         f"number {frame[i]}")
    step = int(np.min(steps))
    bad = np.flatnonzero(steps != step)
    if bad.size:
        i = int(bad[0])
        raise FieldError(f"{where}: frame numbers not evenly spaced: {paths[i].name} then "
                         f"{paths[i + 1].name} (a step of {steps[i]}, expected {step}): a "
                         "missing snapshot? Give the frames at one sampling interval")
    return paths


def _order_problem(paths, parts, same_shape, varying) -> str:
    """Why names cannot be put in frame order, naming two files."""
    if not same_shape:
        first = paths[0].name
        other = next(p.name for p, q in zip(paths, parts, strict=True)
                     if len(q) != len(parts[0]) or q[0::2] != parts[0][0::2])
        return f"{first} and {other} are not named alike (another run or a stray file?)"
    if not varying:
        return f"the names ({paths[0].name}, {paths[1].name}, ...) hold no frame number"
    return (f"more than one number changes between the names ({paths[0].name}, "
            f"{paths[-1].name})")
