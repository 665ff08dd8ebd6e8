"""Buffeting response of a section or a span to the oncoming turbulence (quasi-static).

The case's ``[turbulence]`` gives the spectra and coherence, ``[response]`` the speeds and
the frequency resolution; the result is an :class:`xarray.Dataset` of RMS displacements
against V0 and of response spectra, CF-annotated, with the critical speed of the same
position (where the RMS grows without bound).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ._version import __version__
from .core import response as core_response
from .core import stability
from .core.turbulence import PSD_MODELS, table_psd
from .engine import evaluate
from .engine.section import section_system
from .engine.span import span_system, strip_positions
from .errors import CaseError, DataError
from .io.cf import cf_globals, history_line, label_coordinate, write_cf
from .io.spectra import read_turbulence_table
from .io.wake_spectra import local_spectra
from .maps import grid_axis
from .model import build_model, provenance

COMPONENT_NAMES = {"x": "u", "y": "v", "t": "theta"}
#: the lowest response speed [m s-1]: the turbulence variance (I V0)² and the spectra's
#: f L / V0 leave the floating-point range below about 1e-150 m/s (the RMS came out 0,
#: then NaN, printed "unstable"); 1 µm/s keeps 100 decades of margin and is far below
#: any wind (air's own thermal convection is about 0.1 m/s)
MIN_RESPONSE_SPEED = 1e-6
SPAN_PROFILE_POINTS = 41


def turbulence_spectra(case):
    """The case's ``[turbulence]`` as a function (frequency [Hz], V0 [m s-1]) →
    [S_u, S_v], one-sided [m2 s-2 Hz-1]. A table is read once, here; its function has a
    ``breakpoints(V0)`` attribute, the rows' frequencies [Hz] at V0 (where the linearly
    interpolated spectrum has kinks: nodes of the quadrature)."""
    t = case["turbulence"]
    if t["spectrum"] == "field":
        raise CaseError(f"{case.source}: [turbulence] spectrum = \"field\" varies with the "
                        "position: its spectra are the field's statistics there "
                        "(field_spectra), not a free-stream function of frequency")
    if t["spectrum"] == "table":
        data, _ = read_turbulence_table(case.resolve(t["table"]))

        def from_table(frequency, speed):
            out = []
            for key in ("psd_u", "psd_v"):
                s = table_psd(frequency, data["frequency"], data[key], t["table_speed"],
                              speed)
                out.append(np.where(np.isnan(s), data[key][0] * speed / t["table_speed"], s))
            return out

        from_table.breakpoints = lambda speed: data["frequency"] * speed / t["table_speed"]
        return from_table
    model = PSD_MODELS[t["spectrum"]]

    def from_model(frequency, speed):
        return [model(frequency, t[f"intensity_{c}"] * speed, t[f"length_scale_{c}"], speed,
                      component=c) for c in ("u", "v")]

    return from_model


def _gains(model, x, y):
    """System matrices, buffeting gains G_c (n, P), strip z [m] and output map (k, n)."""
    idx = np.asarray(model.structure.index)
    xa, ya = np.atleast_1d(float(x)), np.atleast_1d(float(y))
    if model.span is None:
        system, _, lin, _ = section_system(model, xa, ya)
        if not lin.valid[0]:
            raise DataError(f"no flow data at x = {x:g}, y = {y:g} D: no response")
        b = lin.B[0][idx][:, :2]
        gains = [-b[:, [c]] for c in range(2)]
        return system.select(0), gains, None, np.eye(idx.size), model.structure.dofs
    span = model.span
    system, reason, lin, _ = span_system(model, xa, ya)
    if reason[0]:
        raise DataError(f"no flow data along the span at x = {x:g}, y = {y:g} D: no response")
    p = span.z.size
    b = lin.B.reshape(p, 3, 3)[:, idx][:, :, :2]                          # (P, d, 2)
    gains = [np.einsum("p,pik,pi->kp", span.weights, span.basis, -b[:, :, c])
             for c in range(2)]
    zr = model.case.option("response", "z") * span.modes.length
    out_map = span.basis_at(zr)[0]
    return system.select(0), gains, span.z, out_map, span.dofs


def check_speed_floor(case, speeds) -> None:
    """Refuse speeds below :data:`MIN_RESPONSE_SPEED` (``--speeds`` or ``[response]``)."""
    low = np.asarray(speeds)[np.asarray(speeds) < MIN_RESPONSE_SPEED]
    if low.size:
        raise CaseError(f"{case.source}: speeds (--speeds or [response] speeds) must be at "
                        f"least {MIN_RESPONSE_SPEED:g} m s-1, found {low[0]:g} (below it the "
                        "turbulence variance and spectra underflow)")


def default_speeds(model, critical: float | None) -> np.ndarray:
    """V0 [m s-1] for the RMS curve: 28 even steps from 5 % to 95 % of the critical speed
    (or speed_max when stable), then 11 closing in geometrically to 0.999 of it."""
    top = model.speed_max if critical is None else critical
    if critical is None:
        return top * np.linspace(0.05, 1.0, 40)
    return top * np.concatenate([np.linspace(0.05, 0.95, 28),
                                 1 - np.geomspace(0.05, 1e-3, 12)[1:]])


def buffeting_response(case, x: float, y: float, speeds=None, *,
                       progress: bool | None = False) -> xr.Dataset:
    """RMS displacements and response spectra against V0 at one position.

    Parameters
    ----------
    case : path, mapping or Case
        With ``[turbulence]``; ``[response]`` optional.
    x, y : float
        Rest position [D] (the spacer-end position for a span).
    speeds : array_like, optional
        V0 [m s-1]; default ``[response] speeds``, else 39 speeds up to 0.999 of the
        critical speed (or 40 up to speed_max when stable); with ``spectrum = "field"``
        also 21 within ± 2 % of each vortex resonance f_n D / St below that
        (:func:`vortex_resonance_speeds`).
    progress : bool or None
        Show a progress bar over the speeds on stderr (None: only on a terminal).

    Returns
    -------
    xarray.Dataset
        ``displacement_rms`` (speed, component) [m], ``displacement_psd`` (speed,
        frequency, component) [m2 Hz-1], ``minimum_damping_ratio`` (speed), ``stable``
        (speed); for a span also ``displacement_rms_along_span`` (speed, z, component).
        RMS values are NaN at speeds where the system is unstable.
    """
    model = build_model(case)
    case = model.case
    check_response_case(case)
    onset = evaluate(model, np.atleast_1d(float(x)), np.atleast_1d(float(y)))
    kind = int(onset.instability[0])
    critical = float(onset.critical_speed[0]) if kind in stability.UNSTABLE_KINDS else None
    t = case["turbulence"]
    defaulted = speeds is None and case.option("response", "speeds") is None
    if speeds is None:
        spec = case.option("response", "speeds")
        if spec is not None:
            speeds = grid_axis(spec, "speeds")
        else:
            speeds = default_speeds(model, critical)
    speeds = np.asarray(speeds, dtype=float).ravel()
    if speeds.size == 0 or np.any(speeds <= 0) or not np.all(np.isfinite(speeds)):
        raise CaseError(f"{case.source}: [response] speeds must be positive, got {speeds}")
    check_speed_floor(case, speeds)
    # the speed coordinate is sorted; a repeated speed would be a repeated coordinate value
    speeds, counts = np.unique(speeds, return_counts=True)
    if np.any(counts > 1):
        twice = ", ".join(f"{v:g}" for v in speeds[counts > 1])
        raise CaseError(f"{case.source}: speeds (--speeds): {twice} m s-1 given twice; give "
                        "each speed once (any order: they are sorted)")
    r = position_response(model, x, y, speeds, defaulted=defaulted, critical=critical,
                           progress=progress)
    speeds, f_base, comps, rms, psd = r.speeds, r.f_base, r.comps, r.rms, r.psd
    zeta_min, stable, spectra, f_max, z_out, along = (r.zeta_min, r.stable, r.spectra,
                                                      r.f_max, r.z_out, r.along)
    ds = _dataset(case, model, x, y, speeds, f_base, comps, rms, psd, zeta_min, stable,
                  critical, kind, f_max)
    if t["spectrum"] == "field":
        ds.attrs["turbulence_field"] = spectra.source
        ds.attrs["turbulence_diameter"] = spectra.diameter
        ds.attrs["turbulence_diameter_units"] = "m"
        ds.attrs["turbulence_cross_spectrum"] = int(spectra.has_cross_spectrum)
    if model.span is not None:
        ds["displacement_rms_along_span"] = (("speed", "z", "component"), along, {
            "units": "m", "long_name": "RMS buffeting displacement along the span"})
        ds = ds.assign_coords(z=("z", z_out, {"units": "m", "long_name": "position along "
                                               "the span"}))
        ds.attrs["response_z"] = float(case.option("response", "z")
                                       * model.span.modes.length)
        ds.attrs["response_z_units"] = "m"
    return ds


@dataclass(frozen=True)
class PositionResponse:
    """What :func:`position_response` computes at one position."""

    speeds: np.ndarray
    f_base: np.ndarray
    comps: list
    rms: np.ndarray
    psd: np.ndarray | None
    zeta_min: np.ndarray
    stable: np.ndarray
    spectra: object
    f_max: float
    z_out: np.ndarray | None
    along: np.ndarray | None


def position_response(model, x, y, speeds, *, defaulted=False, critical=None,
                       spectra=None, with_spectra=True, progress: bool | None = False,
                       warn_fluctuations: bool = True) -> PositionResponse:
    """RMS (and spectra) at one rest position (x, y) [D] and the given speeds [m s-1].

    ``spectra``: the input spectra when already at hand (a free-stream model or table, or
    a field's :class:`LocalSpectra` at this position), else formed here; ``defaulted``
    adds the vortex resonance speeds below ``critical`` (``spectrum = "field"``);
    ``with_spectra`` False skips the response spectra on the base grid and the RMS
    along a span (a map needs only the RMS at the response point); ``progress`` a bar
    over the speeds; ``warn_fluctuations`` False leaves the strong-fluctuation warning
    to the caller (a map says it once, see :func:`strong_fluctuations`). The
    eigenvalues of all speeds are one batch; each stable speed's resonances place its own
    quadrature nodes; the spectra at the nodes of all the
    speeds are batches of ~10⁴ nodes, projected on the outputs before the spanwise
    coherence is applied (k outputs, not n generalised coordinates).
    """
    case = model.case
    t = case["turbulence"]
    system, gains, z_strips, out_map, dofs = _gains(model, x, y)
    natural = _natural_frequencies(system)
    if t["spectrum"] == "field":
        if spectra is None:
            spectra = field_spectra(model, x, y)
        if defaulted:
            speeds = np.union1d(speeds, vortex_resonance_speeds(
                natural, spectra, model.speed_max if critical is None else critical))
        # the wake's own peak St V0/D can lie above the resonances: keep it in the range
        f_default = max(4.0 * natural.max(), 2.0 * spectra.peak_frequency(speeds.max()))
        _warn_beyond_stored(natural.min(), spectra, speeds)
        if warn_fluctuations:
            _warn_strong_fluctuations(spectra)
    else:
        if spectra is None:
            spectra = turbulence_spectra(case)
        f_default = 4.0 * natural.max()
    f_max = case["response"].get("frequency_max", f_default)
    if f_max < FREQUENCY_MAX_SHARE * natural.max():
        raise CaseError(
            f"{case.source}: [response] frequency_max = {f_max:g} Hz cuts off the "
            f"structure's resonances (natural frequencies {_hz(natural)} Hz): the RMS would "
            f"leave them out; give at least {FREQUENCY_MAX_SHARE:g} x {natural.max():.4g} Hz "
            f"= {FREQUENCY_MAX_SHARE * natural.max():.4g} Hz, or drop the key (default "
            f"{f_default:.4g} Hz)")
    n_base = case.option("response", "frequencies")
    f_base = np.concatenate([[0.0], np.geomspace(1e-4 * natural.min(), f_max, n_base - 1)])
    q = 0.5 * model.density * model.conductor_diameter
    n = system.mass.shape[0]
    comps = [COMPONENT_NAMES[d] for d in dofs]
    out_xy = out_map            # (components, n): generalised coordinates → u, v (, θ)
    rms = np.full((speeds.size, len(comps)), np.nan)
    psd = np.full((speeds.size, f_base.size, len(comps)), np.nan) if with_spectra else None
    z_out = along = None
    if model.span is not None:
        z_out = np.linspace(0.0, model.span.modes.length, SPAN_PROFILE_POINTS)
        along = np.full((speeds.size, z_out.size, len(comps)), np.nan)
        shapes_out = model.span.basis_at(z_out)
    minv = np.linalg.inv(system.mass)
    c_all, k_all = system.at_speed(speeds)                                # (S, n, n)
    lam_all = np.linalg.eigvals(stability.state_matrix(system.mass, c_all, k_all))
    with np.errstate(divide="ignore", invalid="ignore"):
        zeta_min = np.min(-lam_all.real / np.abs(lam_all), axis=-1)
    stable = (~stability.growth_is_positive(minv, c_all, k_all)
              & np.all(lam_all.real < 0, axis=-1)).astype(np.int8)
    ok = np.flatnonzero(stable == 1)
    bar = _speed_bar(progress, speeds.size)
    f_low = input_low_frequency(t, z_strips, speeds, f_base[1])
    quads = []
    for i in ok:        # each speed's resonances place its nodes (a few ms per speed)
        quads.append(_quadrature(spectra, lam_all[i], f_max, f_low[i], n_base, speeds[i]))
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.update(speeds.size - ok.size)
        bar.close()
    # every stable speed's nodes in batches of whole speeds: R S_a Rᴴ, Σ w per speed
    var = _covariance(system, gains, z_strips, t, spectra, quads, speeds[ok], q, out_xy)
    rms[ok] = np.sqrt(np.maximum(np.diagonal(var, axis1=-2, axis2=-1).real, 0.0))
    if with_spectra:
        for group in _node_groups([f_base.size] * ok.size):
            s_base = _node_psd(system, gains, z_strips, t, spectra,
                               np.tile(f_base, len(group)),
                               np.repeat(speeds[ok[group]], f_base.size), q, out_xy)
            psd[ok[group]] = np.diagonal(s_base, axis1=-2, axis2=-1).real.reshape(
                len(group), f_base.size, -1)
        if model.span is not None:      # the whole covariance of a, for the span profile
            cov = _covariance(system, gains, z_strips, t, spectra, quads, speeds[ok], q,
                              np.eye(n))
            var = np.einsum("zki,sij,zkj->szk", shapes_out, cov, shapes_out).real
            along[ok] = np.sqrt(np.maximum(var, 0.0))
    return PositionResponse(speeds, f_base, comps, rms, psd, zeta_min, stable, spectra,
                             f_max, z_out, along)


# --- the response map ------------------------------------------------------------------

#: positions per chunk of a response map (each position is a loop over its speeds)
RESPONSE_MAP_CHUNK = 64
def check_response_case(case) -> None:
    """The case rules every buffeting response shares (a map's too)."""
    if not case["turbulence"]:
        raise CaseError(f"{case.source}: the response needs a [turbulence] table "
                        "(intensity_u, intensity_v, length_scale; see the README)")
    if case.data.get("sweep"):
        raise CaseError(f"{case.source}: the response is computed for one case; remove "
                        "[sweep] (or run one case per value)")
    if case["map"]["static_equilibrium"]:
        raise CaseError(f"{case.source}: the buffeting response is linearised about the rest "
                        "position; set [map] static_equilibrium = false (or give the "
                        "deflected shape as [span.profile])")
    if case["aerodynamics"]["time_lag"] > 0:
        raise CaseError(f"{case.source}: the buffeting response with [aerodynamics] "
                        "time_lag > 0 is not implemented; expected time_lag = 0")
    if case["windward"]:
        raise CaseError(f"{case.source}: the buffeting response with a [windward] table "
                        "is not implemented; expected no [windward] table")


def _speed_bar(progress, n):
    import sys

    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=n, unit="speed", file=sys.stderr, desc="response")


def field_spectra(model, x: float, y: float):
    """The fluctuation statistics of ``[turbulence] field`` (default the ``[field] file``)
    at the rest position (x, y) [D], or along a span's rest profile (one point per strip),
    as a :class:`~wakeflutter.io.wake_spectra.LocalSpectra` scaled by the case's wake
    diameter D (the length the field's coordinates are in)."""
    case = model.case
    name = case["turbulence"].get("field") or case["field"].get("file")
    if name is None:
        raise CaseError(f"{case.source}: [turbulence] spectrum = \"field\" needs a [field] "
                        "file with fluctuation statistics, or [turbulence] field = "
                        "\"statistics.nc\"")
    xs, ys = np.atleast_1d(float(x)), np.atleast_1d(float(y))
    if model.span is not None:
        xs, ys = strip_positions(model.span, xs, ys)
    return local_spectra(case.resolve(name), xs.ravel(), ys.ravel(), model.wake_diameter)


def _warn_beyond_stored(f_natural: float, spectra, speeds) -> None:
    """Say where the lowest natural frequency lies above the stored spectra's end
    (f D/V0 beyond the field's reduced frequencies): the forcing there is taken as zero,
    so the response at those speeds is underestimated, not computed."""
    n_top = float(np.max(spectra.reduced_frequency))
    v_limit = f_natural * spectra.diameter / n_top
    low = np.asarray(speeds)[np.asarray(speeds) < v_limit]
    if low.size:
        warnings.warn(
            f"[turbulence] spectrum = \"field\": below V0 = {v_limit:.4g} m/s the lowest "
            f"natural frequency {f_natural:.4g} Hz lies above the stored spectra, which end "
            f"at f D/V0 = {n_top:.4g}; the forcing there is taken as zero, so the response "
            f"at {low.size} of the speeds ({low.min():.4g} ... {low.max():.4g} m/s) is "
            "underestimated (import the sequence without --max-reduced-frequency, or "
            "sample it faster)", UserWarning, stacklevel=3)


#: rms(w′)/V0 above which a field-spectra response warns that it is linear in w′. The
#: Monte Carlo checks with the nonlinear strip forces (docs/validation.md §13) found the
#: variance 1–5 % above the linear one at 0.07 and 61–66 % at 0.46 (the URANS wake at
#: (8, 0.5) D); scaling as (rms/V0)² that is ~10 % in variance (~5 % in RMS) at 0.2.
FLUCTUATION_LIMIT = 0.2


def fluctuation_rms(spectra) -> tuple[float, float]:
    """Largest rms(u′)/V0 and rms(v′)/V0 [1] over the points of ``spectra``."""
    n = spectra.reduced_frequency
    return tuple(float(np.sqrt(np.max(np.trapezoid(np.maximum(psd, 0.0), n, axis=0))))
                 for psd in (spectra.psd_u, spectra.psd_v))


_LINEAR_IN_FLUCTUATIONS = (
    "the response is linear in them and underestimates the nonlinear one (its variance "
    "by ~60 % at 0.46 V0, docs/validation.md §13): check it with `wakeflutter simulate "
    "--buffeting`")


def _warn_strong_fluctuations(spectra) -> None:
    """Say when the stored fluctuations are too strong for the linear response."""
    for name, rms in zip("uv", fluctuation_rms(spectra), strict=True):
        if rms > FLUCTUATION_LIMIT:
            warnings.warn(
                f"[turbulence] spectrum = \"field\": the wake's fluctuations reach rms "
                f"{name}′ ≈ {rms:.2g} V0 here (over {FLUCTUATION_LIMIT:g} V0); "
                + _LINEAR_IN_FLUCTUATIONS, UserWarning, stacklevel=3)


def strong_fluctuations(spectra_list) -> None:
    """One warning (the same text for every chunk of a map, so it is shown once) when any
    of the positions' spectra exceed :data:`FLUCTUATION_LIMIT`."""
    if any(s is not None and max(fluctuation_rms(s)) > FLUCTUATION_LIMIT
           for s in spectra_list):
        warnings.warn(
            "[turbulence] spectrum = \"field\": at some positions of this map the wake's "
            f"fluctuations exceed rms {FLUCTUATION_LIMIT:g} V0 (`wakeflutter response` "
            "at a position gives the value); " + _LINEAR_IN_FLUCTUATIONS, UserWarning,
            stacklevel=3)


def vortex_resonance_speeds(natural, spectra, top: float, points: int = 21) -> np.ndarray:
    """V0 [m s-1] around each vortex resonance V_r = f_n D / St (f_n [Hz] the natural
    frequencies, St the reduced frequency of the mean v′ spectrum's peak): ± 2 % in
    ``points`` steps (0.2 %: a resonance of ζ = 0.005 is 1 % wide in V0), below ``top``."""
    n = spectra.reduced_frequency
    st = n[np.argmax(np.mean(spectra.psd_v, axis=1))]
    if st <= 0:
        return np.zeros(0)
    v_r = np.unique(natural) * spectra.diameter / st
    v = (v_r[:, None] * (1 + 0.02 * np.linspace(-1.0, 1.0, points))).ravel()
    return v[(v > 0) & (v < top)]


#: the logarithmic nodes start at most this fraction of V0 / ℓ, the input's bandwidth
#: (ℓ its longest length: a model spectrum's L, a span's coherence c Δz): there the
#: integrand is still flat, so its knee lies among the log-spaced nodes (at 1e-5 m/s the
#: von Kármán bandwidth V0/L is 1e-7 Hz, and nodes from 1e-4 f_n on counted 3× the
#: variance; the RMS then changed with the quadrature's f_max, i.e. the other speeds)
BANDWIDTH_SHARE = 0.01

#: The lowest ``[response] frequency_max`` taken, as a multiple of the highest natural
#: frequency: below it the highest resonance's upper flank is cut (|H|² is still
#: 1 / (1 − 1.5²)² ≈ 0.64 of its static value at 1.5 f_n), and the RMS is silently short.
FREQUENCY_MAX_SHARE = 1.5


def _hz(frequencies) -> str:
    return ", ".join(f"{f:.4g}" for f in np.sort(np.asarray(frequencies)))


def input_low_frequency(turbulence, z_strips, speeds, f_low: float) -> np.ndarray:
    """Where each speed's logarithmic quadrature nodes start [Hz]: ``f_low`` (10⁻⁴ of
    the lowest natural frequency), or lower where the input's own bandwidth V0/ℓ is
    narrower (:data:`BANDWIDTH_SHARE`). ℓ [m] is the longest of the model spectrum's
    length scales and, for a span, the coherence decays times the strips' extent (the
    Davenport root-coherence exp(−c f Δz / V0) varies on f ~ V0 / (c Δz)). A table's or
    a field's spectra are resolved by their own breakpoints; their ℓ is the span's."""
    lengths = [0.0]
    if turbulence["spectrum"] in PSD_MODELS:
        lengths += [turbulence[f"length_scale_{c}"] for c in ("u", "v")]
    if z_strips is not None:
        extent = float(np.ptp(z_strips))
        lengths += [turbulence[f"coherence_decay_{c}"] * extent for c in ("u", "v")]
    ell = max(lengths)
    speeds = np.asarray(speeds, dtype=float)
    if ell <= 0:
        return np.full(speeds.shape, float(f_low))
    return np.minimum(float(f_low), BANDWIDTH_SHARE * speeds / ell)


def _quadrature(spectra, lam, f_max, f_low, n_base, speed):
    """Frequency nodes and weights: at the resonances, and at the input spectrum's own
    breakpoints when it has any (a table, a field's statistics)."""
    breaks = getattr(spectra, "breakpoints", None)
    if breaks is None:          # smooth model spectra: the resonances are all there is
        return core_response.resonance_quadrature(lam, f_max, f_low, n_base)
    return core_response.breakpoint_quadrature(lam, f_max, f_low, breaks(speed), n_base)


#: frequency nodes per batch of :func:`_node_psd` (whole speeds; ~20 MB per array)
NODE_BATCH = 8192


def _covariance(system, gains, z_strips, t, spectra, quads, speeds, q, outputs):
    """Σ_f w R S_a(f) Rᴴ at each speed (S, k, k) on its quadrature (nodes, weights)."""
    cov = np.zeros((len(quads), outputs.shape[0], outputs.shape[0]), dtype=complex)
    for group in _node_groups([f.size for f, _ in quads]):
        sizes = [quads[g][0].size for g in group]
        s_nodes = _node_psd(system, gains, z_strips, t, spectra,
                            np.concatenate([quads[g][0] for g in group]),
                            np.repeat(speeds[group], sizes), q, outputs)
        w = np.concatenate([quads[g][1] for g in group])
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        cov[group] = np.add.reduceat(w[:, None, None] * s_nodes, starts, axis=0)
    return cov


def _node_groups(sizes):
    """Consecutive indices of ``sizes`` in groups of at most NODE_BATCH nodes (at least
    one index per group)."""
    groups, current, total = [], [], 0
    for i, size in enumerate(sizes):
        if current and total + size > NODE_BATCH:
            groups.append(current)
            current, total = [], 0
        current.append(i)
        total += size
    if current:
        groups.append(current)
    return [np.array(g) for g in groups]


def _node_psd(system, gains, z_strips, t, spectra, f, v, q, outputs):
    """R S_a Rᴴ (N, k, k) of the outputs R (k, n) at N frequency nodes f [Hz], each at its
    own V0 v [m s-1]."""
    c, k = system.at_speed(v)                                             # (N, n, n)
    rh = core_response.output_transfer(system.mass, c, k, f, outputs)     # (N, k, n)
    # N small products: one (N k, n) @ (n, P) is BLAS-threaded, and much slower on a
    # loaded machine
    z_u, z_v = (rh @ np.asarray(g) for g in gains)                        # (N, k, P)
    if hasattr(spectra, "cholesky"):      # local spectra of a field, u′v′ correlated
        l11, l21, l22 = (a[:, None, :] for a in spectra.cholesky(f, v))   # (N, 1, P)
        factors, scales = [z_u * l11 + z_v * l21, z_v * l22], [None, None]
    else:
        factors, scales = [z_u, z_v], list(spectra(f, v))
    rates = [None, None] if z_strips is None else \
        [t[f"coherence_decay_{c}"] * f / v for c in ("u", "v")]
    return core_response.output_psd_nodes(factors, scales, z_strips, rates, q * v)


def _natural_frequencies(system) -> np.ndarray:
    w2 = np.linalg.eigvals(np.linalg.solve(system.mass, system.stiffness0)).real
    return np.sqrt(np.maximum(w2, 1e-30)) / (2 * math.pi)


def _dataset(case, model, x, y, speeds, f_base, comps, rms, psd, zeta_min, stable,
             critical, kind, f_max):
    t = case["turbulence"]
    units = {"u": "m", "v": "m", "theta": "rad"}
    ds = xr.Dataset(
        {
            "displacement_rms": (("speed", "component"), rms, {
                "units": "m", "long_name": "RMS buffeting displacement",
                "comment": "NaN where the linear system is unstable (unbounded)"}),
            "displacement_psd": (("speed", "frequency", "component"), psd, {
                "units": "m2 Hz-1",
                "long_name": "one-sided power spectral density of the displacement",
                "comment": "on the base frequency grid; the RMS is integrated on nodes "
                           "that resolve every resonance peak"}),
            "minimum_damping_ratio": ("speed", zeta_min, {
                "units": "1", "long_name": "smallest aeroelastic modal damping ratio"}),
            "stable": ("speed", stable, {
                "long_name": "linear system stable at this speed",
                "flag_values": np.array([0, 1], dtype=np.int8),
                "flag_meanings": "unstable stable"}),
        },
        coords={
            "speed": ("speed", speeds, {"units": "m s-1", "long_name": "free-stream speed"}),
            "frequency": ("frequency", f_base, {"units": "Hz",
                                                "long_name": "frequency of the spectra"}),
            "component": ("component", np.array(comps), {
                "long_name": "displacement component: u along x, v along y, theta rotation",
                "units_of_each": " ".join(units[c] for c in comps),
                "comment": "in a file, the theta component is held by rotation_rms and "
                           "rotation_psd [rad, rad2 Hz-1]"}),
        },
        attrs={
            "Conventions": "CF-1.10",
            "title": (case["title"] or "wakeflutter buffeting response"),
            "source": f"wakeflutter {__version__}",
            "history": history_line(),
            "references": "quasi-static buffeting theory (Davenport 1962) in a non-uniform "
                          "mean flow",
            **provenance(model),
            "x": float(x), "y": float(y),
            "critical_speed": float(critical) if critical is not None else np.nan,
            "critical_speed_units": "m s-1",
            "instability": stability.INSTABILITY_NAMES[kind],
            "speed_max": model.speed_max,
            "turbulence_spectrum": t["spectrum"],
            "frequency_max": float(f_max), "frequency_max_units": "Hz",
            "conductor_diameter": model.conductor_diameter,
        },
    )
    for key in ("intensity_u", "intensity_v", "length_scale_u", "length_scale_v",
                "coherence_decay_u", "coherence_decay_v"):
        if key in t:
            ds.attrs[f"turbulence_{key}"] = float(t[key])
    return ds


def file_form(ds: xr.Dataset) -> xr.Dataset:
    """The response as written: one unit per variable (CF). A torsional section's
    ``theta`` component moves from ``displacement_*`` [m] to ``rotation_rms`` [rad] and
    ``rotation_psd`` [rad2 Hz-1]; ``component`` is a character-array label."""
    out = ds.copy()
    comps = [str(c) for c in ds["component"].values]
    if "theta" in comps:
        theta = ds.sel(component="theta")
        out = ds.sel(component=[c for c in comps if c != "theta"])
        out["rotation_rms"] = theta["displacement_rms"].drop_vars("component")
        out["rotation_rms"].attrs = {"units": "rad", "long_name": "RMS buffeting rotation",
                                     "comment": "NaN where the linear system is unstable"}
        out["rotation_psd"] = theta["displacement_psd"].drop_vars("component")
        out["rotation_psd"].attrs = {
            "units": "rad2 Hz-1",
            "long_name": "one-sided power spectral density of the rotation"}
        if "displacement_rms_along_span" in ds:
            out["displacement_rms_along_span"] = out["displacement_rms_along_span"]
        out["component"].attrs["units_of_each"] = " ".join(
            "m" for c in comps if c != "theta")
    out["component"].attrs.pop("comment", None)
    label_coordinate(out, "component", "displacement component: u along x, v along y")
    return cf_globals(out, title="wakeflutter buffeting response")


def write_response(ds: xr.Dataset, path) -> None:
    """Write a response dataset to netCDF-4, atomically (in :func:`file_form`)."""
    write_cf(file_form(ds), path)
