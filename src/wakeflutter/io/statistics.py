"""The mean field and the fluctuation statistics of a sequence of snapshots, as one
canonical field file (docs/inputs.md, "Sequences of snapshots and fluctuation
statistics").

:func:`field_statistics` turns the canonical series of :func:`~wakeflutter.io.sequence.
read_sequence` into the canonical field (the time-mean φ) plus the dimensionless
statistics: Welch PSDs ``psd_u``, ``psd_v`` and the cross-spectrum ``csd_uv_real``,
``csd_uv_imag`` on (reduced_frequency, y, x), ``rms_u``, ``rms_v``, ``strouhal_number``
on (y, x), the coherence of v′ across y ``coherence_v`` on (reduced_frequency,
separation), and the averaging convergence (the means of the two halves of the series
compared). :func:`import_sequence` reads and writes it in one call; :func:`statistics_info`
gives the lines ``field info`` shows for such a file.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import xarray as xr

from ..core.periods import signal_period, whole_period_window
from ..core.statistics import (
    MIN_SAMPLES,
    coherence_across_rows,
    fluctuation_statistics,
    series_moments,
)
from ..errors import FieldError, ParameterError
from ..limits import check_size
from .fields import write_field
from .gridding import canonical_field, check_wake
from .regrid import REGRID_KEYS
from .sequence import read_sequence

#: largest series (values of one component) held in memory for the statistics
MAX_SEQUENCE_VALUES = 2 * 10**8
#: default largest separation [rows] of the coherence across y
COHERENCE_SEPARATIONS = 32
#: the points whose rms_v is at least this fraction of its maximum give the reported St
STROUHAL_CORE = 0.5
#: |d phi| between the halves' means beyond which a grid point counts as not converged
#: in ``field info`` (1 % of V0)
HALVES_TOLERANCE = 0.01
#: the spectral variables on (reduced_frequency, y, x)
SPECTRAL_VARIABLES = ("psd_u", "psd_v", "csd_uv_real", "csd_uv_imag")
#: the canonical attributes carried from the series to the mean field
_CARRIED = ("source_format", "source_reader", "reader", "source_columns", "title",
            "institution", "references", "comment", "regridded_from_points",
            "flow_direction", "fill_method", "source_diameter", *REGRID_KEYS)


def field_statistics(seq: xr.Dataset, *, spectra="auto", segment_length: int | None = None,
                     overlap: float = 0.5, window: str = "hann", detrend: str = "constant",
                     coherence_separations: int | None = None,
                     max_reduced_frequency: float | None = None,
                     single_precision: bool = False, whole_periods: bool = False,
                     check: bool = True) -> xr.Dataset:
    """The time-mean canonical field of ``seq`` with its fluctuation statistics.

    Parameters
    ----------
    seq : xarray.Dataset
        A canonical series (``phi_x``, ``phi_y`` on (time, y, x), attribute
        ``sampling_interval_reduced`` = Δt V0 / D), as :func:`read_sequence` returns.
    spectra : {"auto", True, False}
        The spectral statistics (PSDs, cross-spectrum, Strouhal number, coherence): True
        requires them (an error says why they cannot be formed), "auto" forms them when
        the series allows (a known Δt V0 / D and at least 16 snapshots) and otherwise
        warns and writes the mean, rms and covariance only, False leaves them out.
    segment_length : int, optional
        Welch segment length [samples]; default the largest power of two not above a
        quarter of the series (at least 16).
    overlap : float
        Overlap of the segments [fraction], default 0.5.
    window : str
        Window of the segments (a scipy.signal window name), default "hann".
    detrend : {"constant", "linear"}
        What is removed from each segment before its transform.
    coherence_separations : int, optional
        Largest separation across y [rows] of ``coherence_v`` (default
        min(ny - 1, 32); 0 leaves the coherence out).
    max_reduced_frequency : float, optional
        Keep the spectra only up to this f D / V0 (smaller files); default all bins up
        to the Nyquist frequency.
    single_precision : bool
        Store the spectral variables (``psd_*``, ``csd_uv_*``, ``coherence_v``) as 32-bit
        floats: half the size, 7 significant digits (far finer than a Welch estimate's
        own scatter of 1/√segments). Default False (64-bit).
    whole_periods : bool
        Average over whole shedding periods: keep, from the first snapshot, the longest
        window whose two halves are whole periods each of v′ at the point where v′ is
        strongest (period from its upward zero crossings, :mod:`wakeflutter.core.
        periods`), and drop the rest. A periodic wake then leaves no footprint of a
        fractional period in the mean or in its halves. An error says why when v′ there
        is not periodic (turbulent or noisy data: give ``time_range`` instead). Default
        False (every snapshot).
    check : bool
        Warn about mean φ values that make no sense for a wake.

    Returns
    -------
    xarray.Dataset
        The canonical field (mean ``phi_x``, ``phi_y`` on (y, x)) and the statistics of
        the contract, all dimensionless; also ``phi_x_rms``, ``phi_y_rms`` and
        ``phi_xy_covariance`` as the netCDF ``--time-mean`` import writes them.
    """
    for v in ("phi_x", "phi_y"):
        if v not in seq or seq[v].dims != ("time", "y", "x"):
            raise FieldError(f"field_statistics: expected {v} on (time, y, x), found "
                             f"{seq[v].dims if v in seq else 'no such variable'}")
    nt, ny, nx = (seq.sizes[d] for d in ("time", "y", "x"))
    where = str(seq.attrs.get("sequence_source", seq.attrs.get("source", "<sequence>")))
    dt_r = float(seq.attrs.get("sampling_interval_reduced", np.nan))
    reason = None
    if not (np.isfinite(dt_r) and dt_r > 0):
        reason = ("the sampling interval is unknown (give sampling_interval [s], "
                  "--sampling-interval)" if not np.isfinite(float(seq.attrs.get(
                      "sampling_interval", np.nan))) else
                  "the reduced sampling interval dt V0 / D is unknown (give diameter and "
                  "reference_speed)")
    elif nt < MIN_SAMPLES:
        reason = f"{nt} snapshots; spectra need at least {MIN_SAMPLES}"
    if spectra not in ("auto", True, False):
        raise FieldError(f"field_statistics: spectra must be 'auto', True or False, got "
                         f"{spectra!r}")
    if reason is not None and spectra is True:
        raise FieldError(f"{where}: no spectra: {reason}")
    if reason is not None and spectra == "auto":
        warnings.warn(f"{where}: spectra not computed, only the mean, rms and covariance: "
                      f"{reason}", stacklevel=2)
    do_spectra = spectra is not False and reason is None
    check_size(where, nt * ny * nx, MAX_SEQUENCE_VALUES, "values",
               "use fewer snapshots (time_range) or a smaller region", error=FieldError)
    px = np.asarray(seq["phi_x"].values, dtype=float)     # computes a lazy series once
    py = np.asarray(seq["phi_y"].values, dtype=float)
    periods = None
    if whole_periods:
        periods = _whole_periods(seq, py, dt_r, where)
        px, py, nt = px[:periods["samples"]], py[:periods["samples"]], periods["samples"]
    st = None
    if do_spectra:
        try:
            st = fluctuation_statistics(px, py, dt_r, segment_length=segment_length,
                                        overlap=overlap, window=window, detrend=detrend)
        except ValueError as exc:
            raise FieldError(f"{where}: {nt} snapshots: {exc}") from None
        moments = (st.mean_u, st.mean_v, st.rms_u, st.rms_v, st.covariance_uv)
        _warn_if_few_segments(st.segments, where)
    else:
        moments = series_moments(px, py)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)    # all-NaN points: NaN means
        mean_x, mean_y = np.nanmean(px, axis=0), np.nanmean(py, axis=0)
        half = nt // 2
        halves = {(name, k): np.nanmean(a[k * half:(k + 1) * half], axis=0)
                  for name, a in (("phi_x", px), ("phi_y", py)) for k in (0, 1)}
        dphi = [np.abs(halves[name, 0] - halves[name, 1]) for name in ("phi_x", "phi_y")]
    a = seq.attrs
    ds = canonical_field(seq["x"].values, seq["y"].values, mean_x, mean_y,
                         diameter=_finite_or_none(a.get("diameter")),
                         reference_speed=_finite_or_none(a.get("reference_speed")),
                         origin=np.asarray(a.get("source_origin", (0.0, 0.0)), dtype=float),
                         source=str(a.get("source", where)))
    for key in _CARRIED:
        if key in a:
            ds.attrs[key] = a[key]
    ds.attrs["masked_samples"] = int(a.get("masked_samples", 0))
    ds.attrs["filled_nodes"] = int(a.get("filled_nodes", 0))
    if "snapshot_counts_of" in a:
        ds.attrs["snapshot_counts_of"] = a["snapshot_counts_of"]
    ds.attrs["missing_nodes"] = int((~(np.isfinite(mean_x) & np.isfinite(mean_y))).sum())
    ds.attrs["time_mean_of"] = f"{nt} samples along 'time'"
    if periods is not None:
        ds.attrs.update({f"statistics_{k}": v for k, v in periods.items() if k != "samples"})
    one = {"units": "1"}
    point = ("y", "x")
    _, _, rms_u, rms_v, cov = moments
    for name, data, long in (
            ("rms_u", rms_u, "rms of the streamwise velocity fluctuation over V0"),
            ("rms_v", rms_v, "rms of the cross-stream velocity fluctuation over V0"),
            ("phi_x_rms", rms_u, "rms of the streamwise velocity over V0"),
            ("phi_y_rms", rms_v, "rms of the cross-stream velocity over V0"),
            ("phi_xy_covariance", cov,
             "covariance of the two velocity fluctuations over V0 squared")):
        ds[name] = (point, data, dict(one, long_name=long))
    ds.attrs.update({
        "statistics_snapshots": int(nt),
        "statistics_sampling_interval": float(a.get("sampling_interval", np.nan)),
        "statistics_sampling_interval_units": "s",
        "statistics_sampling_interval_reduced": dt_r,
    })
    if st is not None:
        keep = _add_spectra(ds, st, max_reduced_frequency, where)
    else:
        ds.attrs["statistics_spectra"] = f"not computed: {reason or 'spectra=False'}"
    _add_convergence(ds, dphi, half)
    _add_halves(ds, halves, half, nt)
    if st is not None:
        _add_coherence(ds, py, dt_r, coherence_separations, keep, segment_length, overlap,
                       window, detrend, where)
        if single_precision:
            for name in (*SPECTRAL_VARIABLES, "coherence_v"):
                if name in ds:
                    ds[name] = ds[name].astype(np.float32)
            ds.attrs["statistics_precision"] = "spectra and coherence stored as 32-bit floats"
    if check:
        check_wake(ds, where)
    return ds


def _whole_periods(seq: xr.Dataset, py: np.ndarray, dt_r: float, where: str) -> dict:
    """The window of whole periods (``whole_periods``): the snapshots kept and the
    attributes that say how it was chosen."""
    if not (np.isfinite(dt_r) and dt_r > 0):
        raise FieldError(f"{where}: whole_periods (--whole-periods) needs the snapshots' "
                         "times and the scaling (a known dt V0 / D: give the sampling "
                         "interval, diameter and reference speed)")
    finite = np.isfinite(py).all(axis=0)
    if not finite.any():
        raise FieldError(f"{where}: whole_periods: no point has a complete series of v")
    rms = np.where(finite, np.std(np.where(finite, py, 0.0), axis=0), -1.0)
    j, i = np.unravel_index(np.argmax(rms), rms.shape)
    x, y = float(seq["x"].values[i]), float(seq["y"].values[j])
    try:
        est = signal_period(py[:, j, i], dt_r)
        samples, periods = whole_period_window(py.shape[0], dt_r, est.period)
    except ParameterError as exc:
        raise FieldError(f"{where}: whole_periods (--whole-periods): v' at x = {x:g}, "
                         f"y = {y:g} D, where it is strongest, is not periodic enough: "
                         f"{exc}; average over a chosen window instead (time_range, "
                         "--time-range)") from None
    out = {"samples": samples, "whole_periods": int(periods),
           "period_reduced": est.period,
           "period_at": np.array([x, y]),
           "period_max_cycle_deviation": est.deviation,
           "snapshots_dropped": int(py.shape[0] - samples),
           "whole_periods_method": (
               "the longest window from the first snapshot whose two halves are whole "
               "periods each: period T (statistics_period_reduced, in D / V0) from a "
               "least-squares fit of the upward zero crossings of v' at "
               "statistics_period_at (where rms v' is largest), the window the even "
               "number of snapshots nearest to statistics_whole_periods periods")}
    if "time" in seq.coords and seq["time"].size >= samples:
        t = seq["time"].values
        if np.issubdtype(t.dtype, np.number):
            out["time_range"] = np.array([float(t[0]), float(t[samples - 1])])
    return out


def _add_spectra(ds, st, max_reduced_frequency, where) -> np.ndarray:
    """The spectral variables and their settings; the frequency bins kept."""
    freq = st.frequency
    keep = np.ones(freq.size, dtype=bool)
    if max_reduced_frequency is not None:
        keep = freq <= float(max_reduced_frequency)
        if keep.sum() < 2:
            raise FieldError(f"{where}: max_reduced_frequency {max_reduced_frequency:g} keeps "
                             f"fewer than 2 bins (bin width {st.frequency_resolution:.4g})")
    one = {"units": "1"}
    ds.coords["reduced_frequency"] = ("reduced_frequency", freq[keep], dict(
        one, long_name="frequency times D / V0 (one-sided Welch bins)"))
    spectral = ("reduced_frequency", "y", "x")
    for name, data, long in (
            ("psd_u", st.psd_u, "one-sided PSD of u' over V0 D (S_uu(f) / (V0 D))"),
            ("psd_v", st.psd_v, "one-sided PSD of v' over V0 D (S_vv(f) / (V0 D))"),
            ("csd_uv_real", st.csd_uv.real,
             "real part of the one-sided cross-spectrum E[conj(U') V'] over V0 D"),
            ("csd_uv_imag", st.csd_uv.imag,
             "imaginary part of the one-sided cross-spectrum E[conj(U') V'] over V0 D")):
        ds[name] = (spectral, data[keep], dict(one, long_name=long))
    ds["strouhal_number"] = (("y", "x"), st.dominant_frequency_v, dict(
        one, long_name="dominant reduced frequency f D / V0 of v' (peak of psd_v)"))
    seg = st.segments
    ds.attrs.update({
        "statistics_spectra": "Welch (scipy.signal.welch / csd)",
        "statistics_window": seg.window,
        "statistics_segment_length": int(seg.segment_length),
        "statistics_overlap": float(seg.overlap),
        "statistics_segments": int(seg.segments),
        "statistics_frequency_resolution_reduced": float(st.frequency_resolution),
        "statistics_detrend": seg.detrend,
        "statistics_scaling": "Welch, one-sided density: S(f) = V0 D psd(f D / V0); "
                              "integral of psd over reduced_frequency = rms**2",
        "statistics_cross_spectrum": "E[conj(U') V']: phase +2 pi f tau when u' lags v' "
                                     "by tau",
        "statistics_dominant_frequency": "peak bin of psd_v above 0, refined by a parabola "
                                         "through log psd_v at the peak and its neighbours",
    })
    return keep


def _finite_or_none(v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if np.isfinite(f) else None


def _add_convergence(ds, dphi, half) -> None:
    """max |Δφ| between the means of the series' two halves, and where."""
    x, y = ds["x"].values, ds["y"].values
    for name, d in zip(("phi_x", "phi_y"), dphi, strict=True):
        if np.isfinite(d).any():
            j, i = np.unravel_index(np.nanargmax(d), d.shape)
            value, at = float(d[j, i]), [float(x[i]), float(y[j])]
        else:
            value, at = np.nan, [np.nan, np.nan]
        ds.attrs[f"statistics_halves_max_abs_d{name}"] = value
        ds.attrs[f"statistics_halves_max_abs_d{name}_at"] = np.asarray(at)
    ds.attrs["statistics_halves"] = (f"means of snapshots 1-{half} and {half + 1}-{2 * half} "
                                     "compared (max |difference| over the grid, and where)")


def _add_halves(ds, halves, half, nt) -> None:
    """The two half-window mean fields, for the map's field confidence (``[map]
    field_confidence``): the same canonical grid and scaling as ``phi_x``, ``phi_y``."""
    if half < 1:
        return
    spans = ((1, half), (half + 1, 2 * half))
    for k, (first, last) in enumerate(spans):
        for name, what in (("phi_x", "streamwise"), ("phi_y", "cross-stream")):
            ds[f"{name}_half{k + 1}"] = (("y", "x"), halves[name, k], {
                "units": "1",
                "long_name": f"time-mean {what} velocity over V0 of snapshots {first}-{last} "
                             f"({'first' if k == 0 else 'second'} half of the averaging "
                             "window)",
                "comment": f"the mean of {half} of the {nt} snapshots; phi_{name[-1]}_half1 "
                           f"and phi_{name[-1]}_half2 are independent sub-averages when the "
                           "window is much longer than the flow's correlation time"})


def _add_coherence(ds, py, dt_r, separations, keep, segment_length, overlap, window,
                   detrend, where) -> None:
    y = ds["y"].values
    ny = y.size
    kmax = min(ny - 1, COHERENCE_SEPARATIONS) if separations is None else int(separations)
    if kmax <= 0:
        ds.attrs["coherence_model"] = "not computed (coherence_separations = 0)"
        return
    if kmax > ny - 1:
        raise FieldError(f"{where}: coherence_separations {kmax} exceeds the {ny - 1} row "
                         "offsets the grid has across y")
    dy = np.diff(y)
    if not np.allclose(dy, dy[0], rtol=1e-6, atol=0):
        ds.attrs["coherence_model"] = ("not computed: the y spacing is not uniform (the "
                                       "separations would differ along y)")
        return
    _, coh, pairs = coherence_across_rows(py, dt_r, kmax, segment_length=segment_length,
                                          overlap=overlap, window=window, detrend=detrend)
    sep = np.arange(kmax + 1) * float(dy[0])
    ds.coords["separation"] = ("separation", sep, {
        "units": "1", "long_name": "cross-stream separation of the two points over D"})
    ds["coherence_v"] = (("reduced_frequency", "separation"), coh[keep], {
        "units": "1", "long_name": "magnitude-squared coherence of v' between points a "
                                   "separation apart across y (mean over all such pairs)"})
    ds["coherence_v_pairs"] = ("separation", pairs, {
        "units": "1", "long_name": "number of point pairs averaged in coherence_v"})
    ds.attrs["coherence_model"] = (
        "measured: Welch magnitude-squared coherence |S_ab|^2 / (S_aa S_bb) of v' between "
        "grid points (x, y) and (x, y + separation), averaged over every such pair whose v' "
        "is not constant; bias about 1 / statistics_segments for incoherent points")


#: Welch segments wanted at least: the estimate's variance about 1/7 of one periodogram's
MIN_SEGMENTS = 7


def _warn_if_few_segments(seg, where) -> None:
    """Warn when Welch averages fewer than :data:`MIN_SEGMENTS` segments (a short series or
    a long ``segment_length``): the spectra then scatter by about 1/√segments."""
    if seg.segments >= MIN_SEGMENTS:
        return
    step = seg.segment_length - seg.overlap_samples
    needed = seg.segment_length + (MIN_SEGMENTS - 1) * step
    warnings.warn(f"{where}: the spectra average only {seg.segments} Welch segment(s) of "
                  f"{seg.segment_length} samples ({seg.samples} snapshots): each bin scatters "
                  f"by about {1 / np.sqrt(seg.segments):.0%} of its value; for "
                  f"{MIN_SEGMENTS} segments use at least {needed} snapshots (a wider "
                  "time_range, --time-range, or a longer record) or a shorter "
                  "segment_length (--segment-length, coarser frequency resolution)",
                  stacklevel=3)


def import_sequence(source, output=None, *, sampling_interval: float | None = None,
                    time_range=None, spectra="auto", segment_length: int | None = None,
                    overlap: float = 0.5,
                    window: str = "hann", detrend: str = "constant",
                    coherence_separations: int | None = None,
                    max_reduced_frequency: float | None = None, lazy: bool | None = None,
                    single_precision: bool = False, whole_periods: bool = False,
                    check: bool = True, **options) -> xr.Dataset:
    """Read a sequence of snapshots and write its mean field and statistics.

    ``wakeflutter field import SEQ -o OUT.nc --time-mean …`` in one call: ``source`` and
    ``sampling_interval``/``time_range``/``lazy`` as :func:`read_sequence`, the Welch
    options and ``whole_periods`` as :func:`field_statistics`, ``options`` the reader
    options (``diameter``, ``origin``, ``length_unit``, ``reference_speed``, … as the
    CLI's ``_options`` dict holds them, ``time_mean`` included and ignored). ``output``
    (a path) is written atomically as CF netCDF-4 (:func:`~wakeflutter.io.fields.
    write_field`); None writes nothing. Returns the dataset written.
    """
    seq = read_sequence(source, sampling_interval=sampling_interval, time_range=time_range,
                        lazy=lazy, check=check, **options)
    ds = field_statistics(seq, spectra=spectra, segment_length=segment_length,
                          overlap=overlap, window=window,
                          detrend=detrend, coherence_separations=coherence_separations,
                          max_reduced_frequency=max_reduced_frequency,
                          single_precision=single_precision,
                          whole_periods=whole_periods, check=check)
    if output is not None:
        write_field(ds, Path(output))
    return ds


def has_statistics(ds: xr.Dataset) -> bool:
    """Whether a canonical field carries the statistics of a sequence (at least the rms
    and the halves' convergence; the spectra when they could be formed)."""
    return "rms_v" in ds and "statistics_snapshots" in ds.attrs


def statistics_info(ds_or_path) -> list[str]:
    """The lines ``field info`` adds for a file with statistics ([] without them).

    The Strouhal number reported is the median of ``strouhal_number`` over the wake's
    energetic core, the points whose rms_v is at least half its maximum (in the free
    stream v′ is noise and its peak frequency means nothing).
    """
    if isinstance(ds_or_path, xr.Dataset):
        return _info_lines(ds_or_path)
    path = Path(ds_or_path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(4)
    except OSError:
        return []
    if head[:3] != b"CDF" and head != b"\x89HDF":
        return []
    with xr.open_dataset(path, engine="netcdf4") as ds:
        return _info_lines(ds.load()) if has_statistics(ds) else []


def _info_lines(ds: xr.Dataset) -> list[str]:
    if not has_statistics(ds):
        return []
    a = ds.attrs
    x, y = ds["x"].values, ds["y"].values
    rv, ru = ds["rms_v"].values, ds["rms_u"].values
    n = int(a.get("statistics_snapshots", 0))
    if "strouhal_number" in ds:
        lines = [
            f"statistics       {n} snapshots, dt V0/D = "
            f"{float(a.get('statistics_sampling_interval_reduced', np.nan)):.4g}; Welch "
            f"{a.get('statistics_window', '?')}, {int(a.get('statistics_segment_length', 0))}"
            f"-sample segments ({int(a.get('statistics_segments', 0))} averaged, "
            f"{100 * float(a.get('statistics_overlap', np.nan)):.0f} % overlap), "
            f"df D/V0 = {float(a.get('statistics_frequency_resolution_reduced', np.nan)):.3g}"]
        st = ds["strouhal_number"].values
        core = np.isfinite(rv) & np.isfinite(st)
        if core.any():
            core &= rv >= STROUHAL_CORE * np.nanmax(rv)
            lo, med, hi = np.percentile(st[core], [5, 50, 95])
            lines.append(f"strouhal         St = {med:.4g} (median over the {int(core.sum())} "
                         f"point(s) with rms_v >= {STROUHAL_CORE:g} x its max; 5-95 %: "
                         f"{lo:.4g} .. {hi:.4g})")
        else:
            lines.append("strouhal         - (no point with a finite series)")
    else:
        lines = [f"statistics       {n} snapshots; "
                 f"spectra {a.get('statistics_spectra', 'not computed')}"]
    if np.isfinite(ru).any() and np.isfinite(rv).any():
        ju, iu = np.unravel_index(np.nanargmax(ru), ru.shape)
        jv, iv = np.unravel_index(np.nanargmax(rv), rv.shape)
        lines.append(f"rms              rms_u {np.nanmin(ru):.3g} .. {np.nanmax(ru):.3g} (max at "
                     f"x = {x[iu]:g}, y = {y[ju]:g} D), rms_v {np.nanmin(rv):.3g} .. "
                     f"{np.nanmax(rv):.3g} (max at x = {x[iv]:g}, y = {y[jv]:g} D)")
    if "statistics_whole_periods" in a:
        at = np.asarray(a.get("statistics_period_at", [np.nan, np.nan]), dtype=float)
        period = float(a.get("statistics_period_reduced", np.nan))
        lines.append(f"window           {int(a['statistics_whole_periods'])} whole periods of "
                     f"v' at x = {at[0]:g}, y = {at[1]:g} D (period {period:.4g} D/V0, "
                     f"f D/V0 = {1 / period:.4g}); {n} snapshots kept, "
                     f"{int(a.get('statistics_snapshots_dropped', 0))} dropped at the end")
    dx = float(a.get("statistics_halves_max_abs_dphi_x", np.nan))
    dy = float(a.get("statistics_halves_max_abs_dphi_y", np.nan))
    at = np.asarray(a.get("statistics_halves_max_abs_dphi_x_at", [np.nan, np.nan]), dtype=float)
    line = (f"convergence      two halves of the series: max |d phi_x| = {dx:.3g} (at x = "
            f"{at[0]:g}, y = {at[1]:g} D), max |d phi_y| = {dy:.3g}")
    if all(f"{v}_half{k}" in ds for v in ("phi_x", "phi_y") for k in (1, 2)):
        d = np.fmax(*(np.abs(ds[f"{v}_half1"].values - ds[f"{v}_half2"].values)
                      for v in ("phi_x", "phi_y")))
        finite = np.isfinite(d)
        if finite.any():
            beyond = int((d[finite] > HALVES_TOLERANCE).sum())
            line += (f"; {100 * beyond / finite.sum():.1f} % of the {int(finite.sum())} "
                     f"grid points differ by more than {HALVES_TOLERANCE:g} (a map's "
                     "[map] field_confidence shows what that changes)")
    lines.append(line)
    return lines
