"""Shared pieces of the small CSV readers (mode shapes, turbulence spectra)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import DataError


def read_csv(path: Path, what: str):
    """A CSV table as a DataFrame and its columns by bare lower-case name (units dropped).

    ``what`` names the expected content for the messages ("mode-shape table", ...).
    """
    import pandas as pd

    try:
        df = pd.read_csv(path, comment="#", skipinitialspace=True)
    except FileNotFoundError:
        raise DataError(f"{path}: no such {what}") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not a CSV {what} ({exc})") from None
    names = {re.sub(r"\s*[\[(].*$", "", str(c)).strip().lower(): c for c in df.columns}
    return df, names


def numeric_column(path: Path, df, column) -> np.ndarray:
    """A column as finite floats; the first bad cell is named by its file row."""
    import pandas as pd

    values = pd.to_numeric(df[column], errors="coerce").to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise DataError(f"{path}: row {bad[0] + 2}, column '{column}': expected a finite "
                        f"number, got {df[column].iloc[bad[0]]!r}")
    return values
