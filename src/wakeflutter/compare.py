"""Two stability maps side by side: ratio and difference of the critical speed, the
positions whose kind of instability changes, and the change of the lowest critical speed.

For "a CFD field against the Gaussian model", "before and after a damper", "3 spanwise
modes against 5": the second map (B) is compared with the first (A) at A's positions,
which B's grid must hold (the same grid or a refinement): B is never interpolated.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._version import __version__
from .errors import DataError, UsageError
from .io.cf import cf_globals, write_cf
from .io.mapfile import PER_COMBINATION, flag_codes, value_text
from .maps import summarize

GRID_RTOL = 1e-9        # coordinates equal to this relative tolerance: the same grid


def _lowest(ds: xr.Dataset) -> dict | None:
    return summarize(ds)["lowest_critical_speed"]


def _same_axis(a: np.ndarray, b: np.ndarray) -> bool:
    scale = max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0), 1.0)
    return a.shape == b.shape and bool(np.all(np.abs(a - b) <= GRID_RTOL * scale))


def _held_nodes(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """For each of ``a``'s coordinates the index of ``b``'s equal to it to rounding
    (:data:`GRID_RTOL` of the axis's scale), −1 where ``b`` has none."""
    scale = max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0), 1.0)
    dist = np.abs(b[None, :] - a[:, None])
    near = dist.argmin(axis=1)
    return np.where(dist[np.arange(a.size), near] <= GRID_RTOL * scale, near, -1)


def align(a: xr.Dataset, b: xr.Dataset, names=("A", "B")) -> tuple[xr.Dataset, str]:
    """B at A's positions, and a note saying how.

    The swept dimensions (all but y, x) must be the same, with the same values: a
    comparison of different studies is refused. B's grid must hold every node of A's, to
    rounding (the same grid, or a refinement of it): B is then taken at A's nodes, its
    own results there. A B that only covers A's positions is refused (UsageError):
    interpolating a map across changes of kind and steep gradients reports the
    interpolation error as a change (the same case on a grid offset by half a spacing
    showed a 6 % change of the lowest critical speed and 33 kind changes).
    """
    na, nb = names
    da, db = a["critical_speed"].dims, b["critical_speed"].dims
    sa = [d for d in da if d not in ("y", "x")]
    sb = [d for d in db if d not in ("y", "x")]
    if sa != sb:
        raise DataError(f"{nb} is swept over {sb or 'nothing'} but {na} over "
                        f"{sa or 'nothing'}: expected maps of the same swept parameters")
    for d in sa:
        if not _same_axis(np.asarray(a[d].values, float), np.asarray(b[d].values, float)):
            raise DataError(f"{nb}'s {d} values {list(b[d].values)} differ from {na}'s "
                            f"{list(a[d].values)}: expected the same sweep values")
    if _same_axis(a.x.values, b.x.values) and _same_axis(a.y.values, b.y.values):
        return b.assign_coords(x=a.x, y=a.y), "same grid"
    for ax in ("x", "y"):
        lo, hi = float(a[ax].min()), float(a[ax].max())
        blo, bhi = float(b[ax].min()), float(b[ax].max())
        tol = GRID_RTOL * max(abs(lo), abs(hi), 1.0)
        if blo > lo + tol or bhi < hi - tol:
            raise DataError(f"{nb}'s {ax} range {blo:g}..{bhi:g} D does not cover {na}'s "
                            f"{lo:g}..{hi:g} D: expected {nb}'s grid to hold {na}'s "
                            "(the same grid or a refinement of it)")
    index = {}
    for ax in ("x", "y"):
        av, bv = np.asarray(a[ax].values, float), np.asarray(b[ax].values, float)
        index[ax] = _held_nodes(av, bv)
        lost = np.flatnonzero(index[ax] < 0)
        if lost.size:
            v = av[lost[0]]
            gap = float(np.abs(bv - v).min())
            raise UsageError(
                f"{nb}'s grid does not hold {na}'s positions: {lost.size} of {av.size} "
                f"{ax} values of {na} are not {nb}'s (first {ax} = {v:g} D, {gap:.3g} D "
                f"from {nb}'s nearest); interpolating {nb} across changes of kind and steep "
                f"gradients would report the interpolation error as a change. Map {nb} on "
                f"{na}'s grid ([map] x and y as in {na}'s case) or on a refinement of it "
                "(the same start and stop, num - 1 a whole multiple of A's)")
    out = b.isel(x=xr.DataArray(index["x"], dims="x"), y=xr.DataArray(index["y"], dims="y"))
    out = out.assign_coords(x=a.x, y=a.y)
    note = (f"{nb} at {na}'s nodes (its grid, {b.sizes['y']} (y) x {b.sizes['x']} (x), holds "
            f"{na}'s): {nb}'s own results there, nothing interpolated")
    return out, note


def compare_maps(a: xr.Dataset, b: xr.Dataset, names=("A", "B")) -> xr.Dataset:
    """The comparison of map B with map A on A's grid.

    Returns
    -------
    xarray.Dataset
        ``speed_ratio`` [1] = V_cr,B / V_cr,A and ``speed_difference`` [m s-1] =
        V_cr,B − V_cr,A (NaN where either is stable or has no data);
        ``instability_a``, ``instability_b`` (the kinds, flags as in the maps);
        ``kind_changed`` (1 where the kind differs); attributes with the lowest critical
        speed of each (``lowest_a``/``lowest_b`` [m s-1] and where) and its change, the
        counts, and ``comparison_note`` (same grid or interpolated).
    """
    sa, sb = _speed_max(a), _speed_max(b)
    differ = None if sa is None or sb is None or sa.shape != sb.shape else \
        np.flatnonzero(sa.ravel() != sb.ravel())
    if differ is not None and differ.size:       # else align refuses different sweeps
        k = differ[0]
        raise DataError(f"the maps searched different speed ranges ({names[0]}: up to "
                        f"{sa.ravel()[k]:g} m/s, {names[1]}: up to {sb.ravel()[k]:g} m/s): a "
                        "position stable in one may be unstable above the other's limit; map "
                        "both with the same [map] speed_max")
    b_on_a, note = align(a, b, names)
    vca = a["critical_speed"]
    vcb = b_on_a["critical_speed"]
    ka = a["instability"]
    kb = b_on_a["instability"].astype(np.int8)
    flags = {k: ka.attrs[k] for k in ("flag_values", "flag_meanings") if k in ka.attrs}
    changed = (ka != kb).astype(np.int8)
    out = xr.Dataset({
        "speed_ratio": (vcb / vca).assign_attrs(
            units="1", long_name=f"critical speed of {names[1]} over that of {names[0]}"),
        "speed_difference": (vcb - vca).assign_attrs(
            units="m s-1", long_name=f"critical speed of {names[1]} minus that of "
                                     f"{names[0]}"),
        "instability_a": ka.assign_attrs(long_name=f"kind of instability in {names[0]}",
                                         **flags),
        "instability_b": kb.assign_attrs(long_name=f"kind of instability in {names[1]}",
                                         **flags),
        "kind_changed": changed.assign_attrs(
            long_name="the kind of instability differs", flag_values=np.array([0, 1], np.int8),
            flag_meanings="same changed"),
    })
    for c in out.coords:
        out[c].attrs = dict(a[c].attrs)
    low_a = _lowest(a)
    low_b = _lowest(b_on_a)
    attrs = {"comparison_note": note, "map_a": a.attrs.get("title", ""),
             "map_b": b.attrs.get("title", ""),
             "positions": int(ka.size), "positions_kind_changed": int(changed.sum()),
             "speed_ratio_median": float(np.nanmedian(out["speed_ratio"].values))
             if np.isfinite(out["speed_ratio"].values).any() else np.nan}
    for tag, low in (("a", low_a), ("b", low_b)):
        attrs[f"lowest_{tag}"] = low["speed"] if low else np.nan
        attrs[f"lowest_{tag}_units"] = "m s-1"
        if low:
            # only where: the coordinates and the sweep's values (not the flags, the mode)
            keys = ["x", "y"] + [k for k in low if k in ka.dims and k not in ("x", "y")]
            attrs[f"lowest_{tag}_at"] = ", ".join(f"{k} = {value_text(low[k])}" for k in keys)
            # the values themselves (a bool as 0/1): what a reader selects the panel by
            attrs.update({f"lowest_{tag}_{k}": float(low[k])
                          for k in ("x", "y", *ka.dims) if k in low})
    attrs["lowest_change"] = attrs["lowest_b"] - attrs["lowest_a"]
    attrs["lowest_change_units"] = "m s-1"
    attrs["lowest_ratio"] = attrs["lowest_b"] / attrs["lowest_a"] \
        if np.isfinite(attrs["lowest_a"]) else np.nan
    out.attrs.update(attrs)
    out.attrs.update(_provenance(a, b, names))
    return cf_globals(out, title=f"comparison of {names[1]} with {names[0]}")


def _speed_max(ds: xr.Dataset) -> np.ndarray | None:
    """``speed_max`` [m s-1] of each combination of a map (on its swept dimensions, the
    last fastest), None where the file does not say."""
    dims = [d for d in ds["critical_speed"].dims if d not in ("y", "x")]
    shape = tuple(ds.sizes[d] for d in dims)
    at = ds.attrs.get("speed_max")
    if "speed_max" in ds.coords or (isinstance(at, str) and at.startswith(PER_COMBINATION)):
        name = "speed_max" if "speed_max" in ds.coords else at[len(PER_COMBINATION):].split()[0]
        if name not in ds.variables:
            return None
        template = xr.DataArray(np.zeros(shape), dims=dims)
        return np.asarray(ds[name].broadcast_like(template).transpose(*dims).values, float)
    return None if at is None else np.full(shape, float(at))


def _provenance(a: xr.Dataset, b: xr.Dataset, names) -> dict:
    """What the comparison was made from: each map's ``case_toml``, ``case_file``,
    ``wakeflutter_version``, ``field`` and ``section`` (suffixed ``_a``, ``_b``), this
    package's version, and A's wake-making bodies and near-wake distance (drawn on the
    figure: the comparison is on A's grid), B's bodies and near-wake distance where they
    differ (``wake_bodies_b``, ``near_wake_distance_b``: B's near wake drawn too)."""
    out = {"wakeflutter_version": __version__}
    for tag, m in (("a", a), ("b", b)):
        for key in ("case_toml", "case_file", "wakeflutter_version", "field", "section"):
            if key in m.attrs:
                out[f"{key}_{tag}"] = m.attrs[key]
    out["map_names"] = f"{names[0]} (a), {names[1]} (b)"
    if "wake_bodies" in a.attrs:
        out["wake_bodies"] = a.attrs["wake_bodies"]
        out["wake_bodies_comment"] = f"[x, y] [D] of each wake-making body of {names[0]}"
    if "wake_bodies" in b.attrs and b.attrs["wake_bodies"] != a.attrs.get("wake_bodies"):
        out["wake_bodies_b"] = b.attrs["wake_bodies"]
    near_a, near_b = (m["quasi_steady_flags"].attrs.get("near_wake_distance")
                      if "quasi_steady_flags" in m else None for m in (a, b))
    if near_a is not None:
        out["near_wake_distance"] = near_a
        out["near_wake_distance_units"] = "1"
    if near_b is not None and ("wake_bodies_b" in out or str(near_b) != str(near_a)):
        out["near_wake_distance_b"] = near_b
        out["near_wake_distance_b_units"] = "1"
    return out


def transitions(cmp: xr.Dataset) -> dict:
    """Counts of kind changes ``"flutter -> stable": n`` among the compared positions."""
    names = {v: k for k, v in flag_codes(cmp["instability_a"]).items()}
    ka = cmp["instability_a"].values.ravel()
    kb = cmp["instability_b"].values.ravel()
    sel = ka != kb
    pairs, counts = np.unique(np.stack([ka[sel], kb[sel]]), axis=1, return_counts=True) \
        if sel.any() else (np.zeros((2, 0), int), [])
    return {f"{names.get(int(p), p)} -> {names.get(int(q), q)}": int(n)
            for (p, q), n in zip(pairs.T, counts, strict=True)}


def format_comparison(cmp: xr.Dataset) -> str:
    """Readable lines of a comparison."""
    a = cmp.attrs

    def low(tag):
        v = a[f"lowest_{tag}"]
        return "none (stable everywhere)" if not np.isfinite(v) else \
            f"{v:.4g} m/s at {a.get(f'lowest_{tag}_at', '')}"

    lines = [f"grid             {a['comparison_note']}",
             f"lowest A         {low('a')}",
             f"lowest B         {low('b')}"]
    if np.isfinite(a["lowest_change"]):
        lines.append(f"lowest change    {a['lowest_change']:+.4g} m/s "
                     f"(B / A = {a['lowest_ratio']:.4g})")
    r = cmp["speed_ratio"].values
    if np.isfinite(r).any():
        lines.append(f"speed ratio B/A  median {np.nanmedian(r):.4g}, range "
                     f"{np.nanmin(r):.4g} .. {np.nanmax(r):.4g} (where both unstable)")
    tr = transitions(cmp)
    lines.append(f"kind changed     {a['positions_kind_changed']} of {a['positions']} positions"
                 + (": " + ", ".join(f"{k}: {n}" for k, n in tr.items()) if tr else ""))
    return "\n".join(lines)


def write_comparison(cmp: xr.Dataset, path) -> None:
    """Write a comparison to CF netCDF-4, atomically."""
    write_cf(cmp, path, nan_fill=("speed_ratio", "speed_difference"))
