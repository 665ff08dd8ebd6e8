"""Measured turbulence spectra: CSV tables of frequency, psd_u and psd_v.

Headers are case-insensitive and may carry units in brackets (``frequency [Hz]``,
``psd_u [m2 s-2 Hz-1]``); frequencies must be positive and increasing, spectra finite and
non-negative. Returns the arrays and metadata, pvlib style.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError
from .tables import numeric_column, read_csv

FREQUENCY_NAMES = ("frequency", "f", "freq")


def read_turbulence_table(path) -> tuple[dict, dict]:
    """Read a one-sided turbulence spectrum table.

    Parameters
    ----------
    path : str or Path
        CSV text with columns ``frequency`` [Hz], ``psd_u`` and ``psd_v`` [m2 s-2 Hz-1].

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
        Missing file or column, non-numeric or negative values, unsorted frequencies.
    """
    path = Path(path)
    df, names = read_csv(path, "turbulence table of frequency, psd_u, psd_v")
    cols = {}
    for key, options in (("frequency", FREQUENCY_NAMES), ("psd_u", ("psd_u", "su")),
                         ("psd_v", ("psd_v", "sv"))):
        found = next((names[o] for o in options if o in names), None)
        if found is None:
            raise DataError(f"{path}: no '{key}' column (found {', '.join(map(str, df.columns))};"
                            " expected frequency, psd_u, psd_v)")
        cols[key] = numeric_column(path, df, found)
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
