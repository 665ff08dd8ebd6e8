"""The fluctuation statistics of a canonical field file as local turbulence spectra.

A canonical field netCDF may carry, besides φ, the wake's own fluctuations in
dimensionless form (written by ``field import``): ``psd_u``, ``psd_v`` and the u′v′
cross-spectrum ``csd_uv_real``, ``csd_uv_imag`` on (reduced_frequency, y, x), the
one-sided spectra of w′/V0 in the reduced frequency n = f D / V0. Here they are read,
checked and interpolated (bilinearly in x, y) at the positions of a section or of a
span's strips, and carried to a speed by :func:`wakeflutter.core.turbulence.reduced_psd`.

The cross-spectrum follows ``scipy.signal.csd(u, v)``: csd_uv = E[conj(U) V] (U, V the
Fourier amplitudes), so its phase is the lead of v′ over u′.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.turbulence import reduced_cell_variance, reduced_psd
from ..errors import FieldError

REQUIRED = ("psd_u", "psd_v")
CROSS = ("csd_uv_real", "csd_uv_imag")
FREQUENCY = "reduced_frequency"


@dataclass(frozen=True)
class LocalSpectra:
    """Dimensionless spectra at P points and the diameter D [m] that scales them.

    ``psd_u``, ``psd_v`` (K, P) [1], ``csd_uv`` (K, P) complex [1] (zero when the file
    has none), on ``reduced_frequency`` (K,) [1].
    """

    reduced_frequency: np.ndarray
    psd_u: np.ndarray
    psd_v: np.ndarray
    csd_uv: np.ndarray
    diameter: float
    source: str
    has_cross_spectrum: bool

    def matrix(self, frequency, speed: float) -> np.ndarray:
        """S_p(f) at V0, shape (F, P, 2, 2) [m2 s-2 Hz-1], entries E[w_i w_j*]:
        S_uv = conj(csd_uv), S_vu = csd_uv."""
        args = (speed, self.diameter, self.reduced_frequency)
        s_u = reduced_psd(frequency, *args, self.psd_u)
        s_v = reduced_psd(frequency, *args, self.psd_v)
        s_vu = reduced_psd(frequency, *args, self.csd_uv)
        return np.stack([np.stack([s_u + 0j, s_vu.conj()], axis=-1),
                         np.stack([s_vu, s_v + 0j], axis=-1)], axis=-2)

    def cholesky(self, frequency, speed):
        """The factor L_p of S_p(f) = L_p L_pᴴ at nodes f [Hz], each at its own V0
        [m s-1] (arrays of shape (N,)): l11, l21 (complex), l22, each (N, P)
        [m s-1 Hz-1/2], the factor of
        :func:`~wakeflutter.core.response.force_psd_local` of :meth:`matrix`, with the
        three spectra interpolated in one pass."""
        parts = np.stack([self.psd_u, self.psd_v, self.csd_uv.real, self.csd_uv.imag], -1)
        s = reduced_psd(frequency, speed, self.diameter, self.reduced_frequency, parts)
        l11 = np.sqrt(np.maximum(s[..., 0], 0.0))
        s_vu = s[..., 2] + 1j * s[..., 3]
        with np.errstate(divide="ignore", invalid="ignore"):
            l21 = np.where(l11 > 0, s_vu / l11, 0.0)
        l22 = np.sqrt(np.maximum(s[..., 1] - np.abs(l21) ** 2, 0.0))
        return l11, l21, l22

    def cell_covariance(self, edges, speed: float) -> np.ndarray:
        """The spectral matrix integrated over frequency cells at V0: shape (K, P, 2, 2)
        [m2 s-2] for K + 1 edges [Hz] (exactly, :func:`reduced_cell_variance`); entries
        as :meth:`matrix`."""
        args = (speed, self.diameter, self.reduced_frequency)
        v_u = reduced_cell_variance(edges, *args, self.psd_u)
        v_v = reduced_cell_variance(edges, *args, self.psd_v)
        v_vu = reduced_cell_variance(edges, *args, self.csd_uv)
        return np.stack([np.stack([v_u + 0j, v_vu.conj()], axis=-1),
                         np.stack([v_vu, v_v + 0j], axis=-1)], axis=-2)

    def breakpoints(self, speed: float) -> np.ndarray:
        """The stored frequencies at V0 [Hz]: kinks of the interpolated spectra."""
        return self.reduced_frequency * speed / self.diameter

    def peak_frequency(self, speed: float) -> float:
        """Highest frequency [Hz] at V0 of the v′ spectrum's peak over the points."""
        n_peak = self.reduced_frequency[np.argmax(self.psd_v, axis=0)]
        return float(np.max(n_peak)) * speed / self.diameter


def read_statistics(path, x, y) -> dict:
    """The statistics variables of a canonical field file at points, checked.

    Only the grid cells around the points are read (a file's statistics can be large).

    Parameters
    ----------
    path : str or Path
    x, y : ndarray, shape (P,)
        Points [D].

    Returns
    -------
    dict
        ``reduced_frequency`` (K,), ``x`` (X,), ``y`` (Y,) [D], and ``psd_u``, ``psd_v``,
        ``csd_uv`` (complex; None when absent) bilinearly interpolated at the points,
        (K, P), NaN outside the grid.

    Raises
    ------
    FieldError
        Unreadable file, a missing statistics variable, wrong dimensions, a frequency axis
        that is not increasing, negative spectra.
    """
    import xarray as xr

    path = Path(path)
    try:
        ds = xr.open_dataset(path)
    except (OSError, ValueError) as exc:
        raise FieldError(f"{path}: cannot read the fluctuation statistics ({exc})") from exc
    with ds:
        for name in REQUIRED:
            if name not in ds.variables:
                raise FieldError(f"{path}: no fluctuation statistics: variable '{name}' is "
                                 f"missing (expected {', '.join(REQUIRED)} on "
                                 f"({FREQUENCY}, y, x), as written by field import with "
                                 "statistics)")
        present = [c for c in CROSS if c in ds.variables]
        if len(present) == 1:
            missing = next(c for c in CROSS if c not in present)
            raise FieldError(f"{path}: '{present[0]}' without '{missing}': the u′v′ "
                             "cross-spectrum needs both parts")
        n = ds[FREQUENCY].values.astype(float)
        gx, gy = ds["x"].values.astype(float), ds["y"].values.astype(float)
        if n.size < 2 or np.any(np.diff(n) <= 0) or n[0] < 0:
            raise FieldError(f"{path}: '{FREQUENCY}' must be non-negative and increasing "
                             f"with at least 2 values, found {n[:4]}...")
        ix, tx, out_x = _locate(gx, x)
        iy, ty, out_y = _locate(gy, y)
        out = {}
        for name in (*REQUIRED, *present):
            da = ds[name]
            if set(da.dims) != {FREQUENCY, "y", "x"}:
                raise FieldError(f"{path}: variable '{name}' has dimensions {da.dims}; "
                                 f"expected ({FREQUENCY}, y, x)")
            corners = [da.isel(y=xr.DataArray(iy + j, dims="p"), x=xr.DataArray(ix + i, dims="p"))
                       .transpose(FREQUENCY, "p").values.astype(float)
                       for j in (0, 1) for i in (0, 1)]
            v = (corners[0] * (1 - tx) * (1 - ty) + corners[1] * tx * (1 - ty)
                 + corners[2] * (1 - tx) * ty + corners[3] * tx * ty)
            out[name] = np.where(out_x | out_y, np.nan, v)
    for name in REQUIRED:
        if np.any(out[name] < 0):
            raise FieldError(f"{path}: '{name}' has negative values: a spectral density "
                             "cannot be negative")
    csd = out["csd_uv_real"] + 1j * out["csd_uv_imag"] if present else None
    return {FREQUENCY: n, "x": gx, "y": gy, "psd_u": out["psd_u"], "psd_v": out["psd_v"],
            "csd_uv": csd}


def local_spectra(path, x, y, diameter: float) -> LocalSpectra:
    """The statistics of ``path`` at points (x, y) [D], bilinear in x and y.

    Parameters
    ----------
    path : str or Path
        Canonical field netCDF with fluctuation statistics.
    x, y : array_like, shape (P,)
        Rest positions [D] (a section's, or a span's strips).
    diameter : float
        D [m] that carries the reduced frequencies and spectra to Hz and m2 s-2 Hz-1 (the
        wake-making body's diameter of the case).

    Raises
    ------
    FieldError
        Missing statistics, or a point outside the statistics' grid or where they are NaN.
    """
    xp = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    yp = np.atleast_1d(np.asarray(y, dtype=float)).ravel()
    at = read_statistics(path, xp, yp)
    gx, gy = at["x"], at["y"]
    bad = _missing(at)
    if np.any(bad):
        p = int(np.flatnonzero(bad)[0])
        raise FieldError(f"{path}: no fluctuation statistics at x = {xp[p]:g}, y = {yp[p]:g} D"
                         f" (the grid covers x = {gx[0]:g}…{gx[-1]:g}, y = {gy[0]:g}…"
                         f"{gy[-1]:g} D; NaN is a masked point)")
    return _local(at, slice(None), path, diameter)


def local_spectra_rows(path, x, y, diameter: float) -> list[LocalSpectra | None]:
    """:func:`local_spectra` of many positions read at once: for points (x, y) of shape
    (N, P) [D] (N positions of P strips each), one :class:`LocalSpectra` per position,
    None where a point has no statistics (outside the grid or masked). The values are
    those :func:`local_spectra` gives for each row alone (the same interpolation, point
    by point)."""
    xp = np.asarray(x, dtype=float)
    yp = np.asarray(y, dtype=float)
    n, p = xp.shape
    at = read_statistics(path, xp.ravel(), yp.ravel())
    bad = _missing(at).reshape(n, p).any(axis=1)
    return [None if bad[i] else _local(at, slice(i * p, (i + 1) * p), path, diameter)
            for i in range(n)]


def _missing(at: dict) -> np.ndarray:
    """Points (P,) where the interpolated statistics are not all finite."""
    bad = ~np.all(np.isfinite(at["psd_u"]) & np.isfinite(at["psd_v"]), axis=0)
    if at["csd_uv"] is not None:
        bad |= ~np.all(np.isfinite(at["csd_uv"]), axis=0)
    return bad


def _local(at: dict, cols: slice, path, diameter: float) -> LocalSpectra:
    cross = at["csd_uv"]
    psd_u = at["psd_u"][:, cols]
    return LocalSpectra(
        reduced_frequency=at[FREQUENCY], psd_u=psd_u, psd_v=at["psd_v"][:, cols],
        csd_uv=np.zeros_like(psd_u, dtype=complex) if cross is None else cross[:, cols],
        diameter=float(diameter), source=str(path), has_cross_spectrum=cross is not None)


def _locate(g, p):
    """Cell index i, fraction t in it and outside flag of points p on an increasing grid."""
    i = np.clip(np.searchsorted(g, p, side="right") - 1, 0, g.size - 2)
    t = (p - g[i]) / (g[i + 1] - g[i])
    return i, t, (p < g[0]) | (p > g[-1])
