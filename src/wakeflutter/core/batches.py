"""The batch of linearised systems a speed scan works on, prepared once."""

from __future__ import annotations

import numpy as np


def batch_matrices(system, valid=None):
    """M⁻¹, the number of positions N, the rows with finite matrices (and ``valid``), and
    C0, Cv, K0, Kv as float arrays (each (n, n) shared or (N, n, n)) of a
    :class:`~wakeflutter.core.stability.SystemMatrices`, for the scans over V0."""
    minv = np.linalg.inv(system.mass)
    mats = tuple(np.asarray(a, dtype=float) for a in (
        system.damping0, system.damping_per_speed, system.stiffness0,
        system.stiffness_per_speed2))
    n_pos = max(a.shape[0] if a.ndim == 3 else 1 for a in mats)
    ok = np.ones(n_pos, dtype=bool) if valid is None else np.asarray(valid, bool).ravel()
    for a in mats:
        if a.ndim == 3:
            ok &= np.isfinite(a).all(axis=(1, 2))
    return minv, n_pos, ok, mats
