"""Response maps: the RMS buffeting response over the map's positions at chosen speeds.

Each position is :func:`wakeflutter.response.position_response`, the same computation
as ``wakeflutter response`` (so a map position equals a single response there); the
runner (:func:`wakeflutter.runner.run_response_map`) streams and resumes it like a map.
"""

from __future__ import annotations

import sys

import numpy as np
import xarray as xr

from ._version import __version__
from .core import stability
from .engine import evaluate
from .engine.span import strip_positions
from .errors import CaseError, DataError, FieldError
from .io.cf import history_line, label_coordinate, write_cf
from .io.wake_spectra import local_spectra_rows, read_statistics
from .limits import (
    MAX_MAP_POSITIONS,
    MAX_RESPONSE_MAP_POSITIONS,
    RESPONSE_MAP_SECONDS_PER_POSITION,
    check_duration,
    check_size,
)
from .maps import grid_axis, map_positions, position_coords
from .model import build_model, provenance
from .response import (
    COMPONENT_NAMES,
    check_response_case,
    check_speed_floor,
    position_response,
    strong_fluctuations,
    turbulence_spectra,
)

#: positions per chunk of a response map
RESPONSE_MAP_CHUNK = 64


#: ``stable`` codes of a response map, in order (0, 1, 2)
RESPONSE_STABLE_MEANINGS = "unstable stable no_data"


def response_map_speeds(case, speeds=None) -> np.ndarray:
    """The speeds [m s-1] of a response map: ``speeds``, else ``[response] speeds``."""
    if speeds is None:
        spec = case.option("response", "speeds")
        if spec is None:
            raise CaseError(f"{case.source}: a response map needs its speeds: give --speeds "
                            "V [V ...] or [response] speeds")
        speeds = grid_axis(spec, "speeds")
    speeds = np.asarray(speeds, dtype=float).ravel()
    if speeds.size == 0 or np.any(speeds <= 0) or not np.all(np.isfinite(speeds)):
        raise CaseError(f"{case.source}: response map speeds must be positive and finite "
                        f"[m s-1], got {speeds}")
    check_speed_floor(case, speeds)
    if np.unique(speeds).size != speeds.size:
        raise CaseError(f"{case.source}: response map speeds repeat a value: {speeds}")
    return speeds


class ResponseMapper:
    """The RMS response of a case at fixed speeds, rows of a map at a time.

    Holds what every position shares (the model, the free-stream spectra, read once);
    :meth:`rows` is a pure function of the rows (chunk independence). Each position is
    :func:`buffeting_response`'s own computation (its speeds batched): the frequency
    nodes follow the eigenvalues of that position and speed (the resonances), so a
    position's ~10⁴ nodes are its batch, and the loop over a chunk's positions stays
    (a few ms of its ~0.1 s per position are Python); the onset is one batch.
    """

    def __init__(self, case, speeds):
        self.model = build_model(case)
        case = self.model.case
        check_response_case(case)
        self.speeds = response_map_speeds(case, speeds)
        self.field = case["turbulence"]["spectrum"] == "field"
        self.spectra = None if self.field else turbulence_spectra(case)
        if self.field:
            name = case["turbulence"].get("field") or case["field"].get("file")
            if name is None:
                raise CaseError(f"{case.source}: [turbulence] spectrum = \"field\" needs a "
                                "[field] file with fluctuation statistics, or [turbulence] "
                                "field = \"statistics.nc\"")
            # the file's variables checked once, here: a position outside its grid is then
            # that position's no-data, never a file error swallowed
            self.statistics = case.resolve(name)
            probe = read_statistics(self.statistics, np.zeros(1), np.zeros(1))
            self.cross_spectrum = probe["csd_uv"] is not None
        self.components = [COMPONENT_NAMES[d] for d in self.model.structure.dofs]

    def check_size(self, xs, ys) -> None:
        """Refuse, before allocating, a map of more RMS values than a stability map may
        have positions (speeds x components x positions)."""
        positions = np.size(xs) * np.size(ys)
        check_duration(f"{self.model.case.source}: response map of [map] x, y", positions,
                       MAX_RESPONSE_MAP_POSITIONS, "positions",
                       RESPONSE_MAP_SECONDS_PER_POSITION,
                       "split it into several runs (smaller regions or coarser num)",
                       error=CaseError)
        n = self.speeds.size * len(self.components) * positions
        check_size(f"{self.model.case.source}: response map (speeds x components x "
                   "positions)", n, MAX_MAP_POSITIONS, "values",
                   "fewer speeds or positions, or several runs", error=CaseError)

    def rows(self, xs, ys, j0: int, j1: int) -> dict[str, np.ndarray]:
        """Results of rows j0..j1: ``displacement_rms`` (speed, component, rows, x) [m],
        ``stable`` (speed, rows, x), ``critical_speed`` [m s-1] and ``instability``
        (rows, x)."""
        gx, gy = np.meshgrid(np.asarray(xs, float), np.asarray(ys, float)[j0:j1])
        fx, fy = gx.ravel(), gy.ravel()
        onset = evaluate(self.model, fx, fy)
        n_s, n_c, n_p = self.speeds.size, len(self.components), fx.size
        rms = np.full((n_s, n_c, n_p), np.nan)
        stable = np.full((n_s, n_p), 2, dtype=np.int8)
        spectra = [self.spectra] * n_p
        if self.field:              # the statistics of all the chunk's points, read once
            sx, sy = (fx[:, None], fy[:, None]) if self.model.span is None else \
                strip_positions(self.model.span, fx, fy)
            spectra = local_spectra_rows(self.statistics, sx, sy, self.model.wake_diameter)
            strong_fluctuations(spectra)
        for p in range(n_p):        # per position: its own resonances set its nodes
            if onset.instability[p] == stability.NO_DATA or spectra[p] is None:
                continue
            try:
                r = position_response(self.model, fx[p], fy[p], self.speeds,
                                       spectra=spectra[p], with_spectra=False,
                                       warn_fluctuations=False)
            except (DataError, FieldError):   # no flow data or no statistics here
                continue
            rms[:, :, p] = r.rms
            stable[:, p] = r.stable
        shape = gx.shape
        return {"displacement_rms": rms.reshape(n_s, n_c, *shape),
                "stable": stable.reshape(n_s, *shape),
                "critical_speed": onset.critical_speed.reshape(shape),
                "instability": onset.instability.astype(np.int8).reshape(shape)}


def response_map(case, speeds=None, x=None, y=None, *, chunk_size: int = RESPONSE_MAP_CHUNK,
                 progress: bool | None = False) -> xr.Dataset:
    """The map of RMS buffeting response over the ``[map]`` positions at chosen speeds.

    Parameters
    ----------
    case : path, mapping or Case
        With ``[turbulence]``; no ``[sweep]``, no static equilibrium.
    speeds : array_like, optional
        V0 [m s-1]; default ``[response] speeds``.
    x, y : array_like, optional
        Positions [D]; default the case's ``[map] x``, ``y``.
    chunk_size : int
        Positions per chunk (whole rows).
    progress : bool or None
        Progress bar on stderr (None: on a terminal).

    Returns
    -------
    xarray.Dataset
        :func:`response_map_dataset`: ``displacement_rms`` (speed, component, y, x) [m],
        NaN where unstable or no data, at each position the value
        :func:`buffeting_response` gives there at these speeds.
    """
    mapper = ResponseMapper(case, speeds)
    xs, ys = map_positions(mapper.model.case, x, y)
    mapper.check_size(xs, ys)
    rows = max(1, chunk_size // xs.size)
    bar = _position_bar(progress, xs.size * ys.size)
    parts = []
    for j0 in range(0, ys.size, rows):
        j1 = min(j0 + rows, ys.size)
        parts.append(mapper.rows(xs, ys, j0, j1))
        if bar is not None:
            bar.update((j1 - j0) * xs.size)
    if bar is not None:
        bar.close()
    arrays = {k: np.concatenate([p[k] for p in parts], axis=parts[0][k].ndim - 2)
              for k in parts[0]}
    return response_map_dataset(mapper, xs, ys, arrays)


def response_map_dataset(mapper: ResponseMapper, xs, ys, arrays: dict) -> xr.Dataset:
    """Response-map arrays (as :meth:`ResponseMapper.rows` gives them, on the whole grid)
    as a CF dataset. A torsional section's rotation is ``rotation_rms`` [rad]."""
    model, case = mapper.model, mapper.model.case
    comps = list(mapper.components)
    rms = arrays["displacement_rms"]
    trans = [i for i, c in enumerate(comps) if c != "theta"]
    stable_meanings = RESPONSE_STABLE_MEANINGS
    t = case["turbulence"]
    ds = xr.Dataset(
        {
            "displacement_rms": (("speed", "component", "y", "x"), rms[:, trans], {
                "units": "m", "long_name": "RMS buffeting displacement",
                "comment": "NaN where the linear system is unstable (unbounded) or the "
                           "position has no data"}),
            "stable": (("speed", "y", "x"), arrays["stable"].astype(np.int8), {
                "long_name": "linear system stable at this speed and position",
                "flag_values": np.array([0, 1, 2], dtype=np.int8),
                "flag_meanings": stable_meanings}),
            "critical_speed": (("y", "x"), arrays["critical_speed"], {
                "units": "m s-1", "long_name": "critical free-stream speed",
                "comment": "as the stability map; NaN where stable up to speed_max or no "
                           "data"}),
            "instability": (("y", "x"), arrays["instability"].astype(np.int8), {
                "long_name": "kind of instability at the critical speed",
                "flag_values": np.array(list(stability.INSTABILITY_NAMES), dtype=np.int8),
                "flag_meanings": " ".join(stability.INSTABILITY_NAMES.values())}),
        },
        coords={
            "speed": ("speed", np.asarray(mapper.speeds, dtype=float),
                      {"units": "m s-1", "long_name": "free-stream speed"}),
            "component": ("component", np.array([comps[i] for i in trans]), {
                "long_name": "displacement component: u along x, v along y"}),
            **position_coords(xs, ys),
        },
        attrs={
            "Conventions": "CF-1.10",
            "title": case["title"] or "wakeflutter buffeting response map",
            "source": f"wakeflutter {__version__}",
            "history": history_line(),
            "references": "quasi-static buffeting theory (Davenport 1962) in a non-uniform "
                          "mean flow",
            **provenance(model),
            "speed_max": model.speed_max, "speed_max_units": "m s-1",
            "turbulence_spectrum": t["spectrum"],
            "conductor_diameter": model.conductor_diameter,
            "conductor_diameter_units": "m",
            "response_quadrature": "per position and speed, as wakeflutter response: nodes "
                                   "at the resonances (and at the input spectrum's "
                                   "breakpoints), logarithmic from min(1e-4 f_n, "
                                   "0.01 V0 / l) (l the input's longest length)",
        },
    )
    if "theta" in comps:
        ds["rotation_rms"] = (("speed", "y", "x"), rms[:, comps.index("theta")], {
            "units": "rad", "long_name": "RMS buffeting rotation",
            "comment": "NaN where the linear system is unstable or the position has no data"})
    if model.span is not None:
        ds.attrs["response_z"] = float(case.option("response", "z") * model.span.modes.length)
        ds.attrs["response_z_units"] = "m"
        ds.attrs["position_meaning"] = "x, y are the spacer-end (span-end) positions"
    if mapper.field:        # the provenance `response` writes for the same spectra
        ds.attrs["turbulence_field"] = str(mapper.statistics)
        ds.attrs["turbulence_diameter"] = float(model.wake_diameter)
        ds.attrs["turbulence_diameter_units"] = "m"
        ds.attrs["turbulence_cross_spectrum"] = int(mapper.cross_spectrum)
    for key in ("intensity_u", "intensity_v", "length_scale_u", "length_scale_v",
                "coherence_decay_u", "coherence_decay_v"):
        if key in t:
            ds.attrs[f"turbulence_{key}"] = float(t[key])
    label_coordinate(ds, "component", "displacement component: u along x, v along y")
    return ds


def write_response_map(ds: xr.Dataset, path) -> None:
    """Write a response map to netCDF-4, atomically."""
    write_cf(ds, path, nan_fill=("displacement_rms", "rotation_rms", "critical_speed"))


def _position_bar(progress, n):

    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=n, unit="pos", file=sys.stderr, desc="response-map")
