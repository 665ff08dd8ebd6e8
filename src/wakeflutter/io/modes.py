"""Mode shapes along a span from a finite-element (or any) model: CSV tables.

One column ``z`` [m] (the position along the span, from 0 to its length; a header may
carry the unit in brackets) and one column per mode shape, in any order; the
frequencies come from the case (``[span] mode_frequencies``), so that the table holds
shapes only, as most FE post-processors write them. Rows may come in any order;
returns the arrays plus metadata, pvlib style.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError
from .tables import numeric_column, read_csv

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
    path = Path(path)
    df, names = read_csv(path, "mode-shape table of z and mode shapes")
    zcol = next((names[n] for n in Z_NAMES if n in names), None)
    if zcol is None:
        raise DataError(f"{path}: no 'z' column (found {', '.join(map(str, df.columns))}; "
                        "expected z [m] and one column per mode shape)")
    shape_cols = [c for c in df.columns if c != zcol]
    if not shape_cols:
        raise DataError(f"{path}: no mode-shape columns beside '{zcol}'")
    values = {c: numeric_column(path, df, c) for c in [zcol, *shape_cols]}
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
