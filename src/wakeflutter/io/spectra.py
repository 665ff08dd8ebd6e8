"""Measured turbulence spectra: CSV tables of frequency, psd_u and psd_v.

Headers are case-insensitive and may carry units in brackets (``frequency [Hz]``,
``psd_u [m2 s-2 Hz-1]``), which are converted (kHz, rad/s, rpm; cm2 s-2 Hz-1, per rad/s:
S(f) = 2π S(ω)) or refused (another dimension, an unknown symbol); frequencies must be
positive and increasing, spectra finite and non-negative. Returns the arrays in Hz and
m2 s-2 Hz-1 and metadata, pvlib style.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError
from .names import split_unit
from .tables import numeric_column, read_csv
from .units import SPECTRUM_PSD_ACCEPTED, parse_unit, spectrum_factor

FREQUENCY_NAMES = ("frequency", "f", "freq")


def read_turbulence_table(path) -> tuple[dict, dict]:
    """Read a one-sided turbulence spectrum table.

    Parameters
    ----------
    path : str or Path
        CSV text with columns ``frequency`` [Hz], ``psd_u`` and ``psd_v`` [m2 s-2 Hz-1]
        (or the units their headers state).

    Returns
    -------
    data : dict
        ``frequency``, ``psd_u``, ``psd_v`` as float arrays.
    meta : dict
        ``source`` (the path), ``rows``, ``sigma_u`` and ``sigma_v`` [m s-1] (the
        spectra's own trapezoidal integrals).

    Raises
    ------
    DataError
        Missing file or column, non-numeric or negative values, unsorted frequencies, a
        unit of another dimension or not known, a spectrum without a unit over a
        frequency column not in Hz.
    """
    path = Path(path)
    df, names = read_csv(path, "turbulence table of frequency, psd_u, psd_v")
    cols, units = {}, {}
    for key, options in (("frequency", FREQUENCY_NAMES), ("psd_u", ("psd_u", "su")),
                         ("psd_v", ("psd_v", "sv"))):
        found = next((names[o] for o in options if o in names), None)
        if found is None:
            raise DataError(f"{path}: no '{key}' column (found {', '.join(map(str, df.columns))};"
                            " expected frequency, psd_u, psd_v)")
        cols[key] = numeric_column(path, df, found)
        units[key] = (found, split_unit(str(found))[1] or None)
    _to_hz(path, cols, units)
    f = cols["frequency"]
    if f.size < 2:
        raise DataError(f"{path}: needs at least 2 rows, found {f.size}")
    if f[0] < 0 or np.any(np.diff(f) <= 0):
        raise DataError(f"{path}: frequency must be non-negative and increasing")
    for key in ("psd_u", "psd_v"):
        neg = np.flatnonzero(cols[key] < 0)
        if neg.size:
            raise DataError(f"{path}: row {neg[0] + 2}, {key} = {cols[key][neg[0]]:g}: a "
                            "spectral density cannot be negative")
    from scipy.integrate import trapezoid

    meta = {"source": str(path), "rows": int(f.size),
            "sigma_u": float(np.sqrt(trapezoid(cols["psd_u"], f))),
            "sigma_v": float(np.sqrt(trapezoid(cols["psd_v"], f)))}
    return cols, meta


def _to_hz(path: Path, cols: dict, units: dict) -> None:
    """The columns in Hz and m2 s-2 Hz-1, from the units their headers state
    (:func:`~wakeflutter.io.units.spectrum_factor`). A spectrum without a unit over a
    frequency column that states one other than Hz (``frequency [rad/s], psd_u``) is
    refused: per Hz or per rad/s cannot be told (a factor 2π in the variance); so is a
    spectrum per rad/s over a frequency column without a unit."""
    freq_col, freq_unit = units["frequency"]
    k_f = spectrum_factor(freq_unit, str(path), freq_col, "frequency", DataError)
    for key in ("psd_u", "psd_v"):
        col, unit = units[key]
        k_s = spectrum_factor(unit, str(path), col, "psd", DataError)
        if unit is None and k_f != 1.0:
            raise DataError(f"{path}: column '{col}' states no unit over '{freq_col}': per "
                            f"Hz or per {freq_unit}? Give the spectral density's unit "
                            f"(e.g. '{key} [m2 s-2 Hz-1]' or '{key} [m2 s-2 ({freq_unit})-1]'; "
                            f"accepted: {SPECTRUM_PSD_ACCEPTED})")
        if unit is not None and freq_unit is None and parse_unit(unit)[1][2] != 0:
            raise DataError(f"{path}: column '{col}' is per radian ('{unit}') but "
                            f"'{freq_col}' states no unit (read as Hz): give it "
                            f"('{freq_col} [rad/s]' or '{freq_col} [Hz]')")
        cols[key] = cols[key] * k_s
    cols["frequency"] = cols["frequency"] * k_f
