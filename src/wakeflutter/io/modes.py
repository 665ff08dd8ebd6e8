"""Mode shapes along a span from a finite-element (or any) model: CSV tables.

One column ``z`` [m] (the position along the span, from 0 to its length; a header may
carry the unit in brackets) and one column per mode shape, in any order; the
frequencies come from the case (``[span] mode_frequencies``), so that the table holds
shapes only, as most FE post-processors write them. Rows may come in any order;
returns the arrays plus metadata, pvlib style.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import DataError

Z_NAMES = ("z", "s", "position")


def read_modes(path) -> tuple[dict, dict]:
    """Read mode shapes on a z grid.

    Parameters
    ----------
    path : str or Path
        CSV text: a ``z`` column and one column per mode (any names).

    Returns
    -------
    data : dict
        ``z`` (G,) [m] ascending and ``shapes`` (N, G), in the file's column order.
    meta : dict
        ``source``, ``names`` (the shape columns), ``rows``.

    Raises
    ------
    DataError
        Missing file or z column, non-numeric cells, repeated z, fewer than 4 rows.
    """
    import pandas as pd

    path = Path(path)
    try:
        df = pd.read_csv(path, comment="#", skipinitialspace=True)
    except FileNotFoundError:
        raise DataError(f"{path}: no such mode-shape table") from None
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise DataError(f"{path}: not a CSV table of z and mode shapes ({exc})") from None
    names = {re.sub(r"\s*[\[(].*$", "", str(c)).strip().lower(): c for c in df.columns}
    zcol = next((names[n] for n in Z_NAMES if n in names), None)
    if zcol is None:
        raise DataError(f"{path}: no 'z' column (found {', '.join(map(str, df.columns))}; "
                        "expected z [m] and one column per mode shape)")
    shape_cols = [c for c in df.columns if c != zcol]
    if not shape_cols:
        raise DataError(f"{path}: no mode-shape columns beside '{zcol}'")
    values = {}
    for c in [zcol, *shape_cols]:
        col = pd.to_numeric(df[c], errors="coerce").to_numpy(dtype=float)
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise DataError(f"{path}: row {bad[0] + 2}, column '{c}': expected a finite "
                            f"number, got {df[c].iloc[bad[0]]!r}")
        values[c] = col
    z = values[zcol]
    if z.size < 4:
        raise DataError(f"{path}: needs at least 4 rows of z for cubic interpolation, "
                        f"found {z.size}")
    order = np.argsort(z, kind="stable")
    z = z[order]
    if np.any(np.diff(z) <= 0):
        raise DataError(f"{path}: repeated z = {z[np.flatnonzero(np.diff(z) <= 0)[0]]:g} m")
    shapes = np.array([values[c][order] for c in shape_cols])
    return {"z": z, "shapes": shapes}, {"source": str(path),
                                         "names": [str(c) for c in shape_cols],
                                         "rows": int(z.size)}
