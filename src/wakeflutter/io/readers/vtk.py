"""The VTK family through pyvista (the ``cfd`` extra): legacy ``.vtk``, XML ``.vtr``,
``.vts``, ``.vtu``, ``.vti``, ``.vtp``, multiblock ``.vtm`` and ParaView's ``.pvd``
collections (the last time step), with point or cell data; and Tecplot ASCII (``.dat``,
``.tec``, ``.plt`` text: ``VARIABLES = …``, ``ZONE I=…, J=…``, POINT or BLOCK packing,
as Fluent, DaVis and PIV tools write) through VTK's Tecplot reader.

Points (or cell centres, for cell data) become point samples: a structured 2-D grid is
recognised as its grid; a 3-D one needs ``z_plane``. A ``vtkValidPointMask`` or
``isValid`` array makes the points it marks 0 missing.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import xarray as xr

from ...errors import FieldError
from ..gridding import needs_slice, points_to_field, select_plane
from ..names import COLUMN_ROLES, normalise, split_unit
from ..units import common_unit, length_unit_of
from ._optional import quiet_vtk, require_pyvista

NAME = "vtk"
VTK_EXTENSIONS = (".vtk", ".vtr", ".vts", ".vtu", ".vti", ".vtp", ".vtm", ".vtmb", ".pvd")
TECPLOT_EXTENSIONS = (".dat", ".tec", ".plt", ".tp")
_VECTOR_PREFERENCE = ("umean", "meanu", "u", "velocity", "v", "vel", "uavg")


def guess_can_open(path: Path, head: bytes) -> bool:
    """A VTK extension, or a legacy VTK / XML VTKFile header."""
    if path.suffix.lower() in VTK_EXTENSIONS:
        return True
    return head.startswith(b"# vtk DataFile") or b"<VTKFile" in head[:512]


def guess_tecplot(path: Path, head: bytes) -> bool:
    """Tecplot ASCII: a ``TITLE =`` or ``VARIABLES =`` line at the top."""
    text = head[:4096].decode("latin-1").lstrip("\ufeff\xef\xbb\xbf").lstrip()
    return bool(re.match(r"(?i)(title\s*=[^\n]*\n\s*)?variables\s*=", text))


def leaves(block):
    """The non-empty data sets of a (nested) VTK multiblock, or the data set itself."""
    import pyvista as pv

    if isinstance(block, pv.MultiBlock):
        return [leaf for b in block if b is not None for leaf in leaves(b)]
    return [block] if block is not None and block.n_points else []


def _pick_array(arrays, explicit, where):
    """The velocity: named, else a 3- (or 2-) component array by the role table."""
    names = list(arrays.keys())
    if explicit:
        if explicit not in arrays:
            raise FieldError(f"{where}: no array '{explicit}' (arrays: {', '.join(names)})")
        return explicit
    vectors = [n for n in names if np.asarray(arrays[n]).ndim == 2
               and np.asarray(arrays[n]).shape[1] in (2, 3)]
    for pref in _VECTOR_PREFERENCE:
        hit = next((n for n in vectors if normalise(n) == pref), None)
        if hit:
            return hit
    return vectors[0] if len(vectors) == 1 else None


def _components(arrays, where):
    """Scalar arrays holding u and v (Tecplot, or VTK files with split components)."""
    keys = {normalise(n): n for n in arrays.keys()}
    u = next((keys[k] for k in COLUMN_ROLES["u"] if k in keys), None)
    v = next((keys[k] for k in COLUMN_ROLES["v"] if k in keys), None)
    return u, v


def _coordinate_arrays(arrays):
    keys = {normalise(n): n for n in arrays.keys() if np.asarray(arrays[n]).ndim == 1}
    return (next((keys[k] for k in COLUMN_ROLES["x"] if k in keys), None),
            next((keys[k] for k in COLUMN_ROLES["y"] if k in keys), None))


def read_vtk_field(path, *, diameter=None, origin=None, length_unit=None,
                   reference_speed=None, field_name=None, u_variable=None, v_variable=None,
                   grid="auto", spacing=None, region=None, z_plane=None, check=True,
                   flow_direction=None, fill=True, fill_value=None, tecplot=False
                   ) -> xr.Dataset:
    """Read a VTK-family or Tecplot file (see :func:`~wakeflutter.read_field`).

    ``field_name`` names the velocity array (default: ``UMean``, ``U``, ``velocity`` or
    the only vector array); ``u_variable``/``v_variable`` name scalar components.
    """
    path = Path(path)
    where = str(path)
    fmt = "Tecplot ASCII" if tecplot else f"VTK {path.suffix.lower() or 'legacy'}"
    pv = require_pyvista(f"{fmt} ({path})")
    try:
        with quiet_vtk():
            if tecplot:
                data = pv.TecplotReader(str(path)).read()
            else:
                data = pv.read(str(path))
    except Exception as exc:  # VTK raises bare Exceptions or returns nothing
        raise FieldError(f"{where} ({fmt}): VTK cannot read it ({type(exc).__name__}: "
                         f"{str(exc)[:160]})") from None
    return blocks_to_field(data, where, fmt, pv, diameter=diameter, origin=origin,
                           length_unit=length_unit, reference_speed=reference_speed,
                           field_name=field_name, u_variable=u_variable,
                           v_variable=v_variable, grid=grid, spacing=spacing, region=region,
                           z_plane=z_plane, check=check, flow_direction=flow_direction,
                           fill=fill, fill_value=fill_value)


def blocks_to_field(data, where, fmt, pv, *, diameter, origin, length_unit, reference_speed,
                    field_name, u_variable, v_variable, grid, spacing, region, z_plane, check,
                    flow_direction, fill, fill_value) -> xr.Dataset:
    """The canonical field of a VTK data set or multiblock ``data`` read from ``where``:
    the velocity (point data before cell data) and a validity array of every non-empty
    block, one z plane, through :func:`~wakeflutter.io.gridding.points_to_field`.

    A 3-D mesh whose z level nearest ``z_plane`` is not a layer (not extruded along z) is
    cut with the plane z = ``z_plane`` by VTK (:func:`slice_blocks`): point data are
    interpolated linearly onto the cut, cell data keep each cut cell's value.
    """
    blocks = leaves(data)
    if not blocks:
        raise FieldError(f"{where} ({fmt}): no points in the file")
    xyz, u, v, valid, chosen, units = _samples(blocks, field_name, u_variable, v_variable,
                                               where, fmt)
    cut = needs_slice(xyz[:, 0], xyz[:, 1], xyz[:, 2], z_plane)
    if cut:
        blocks = slice_blocks(blocks, z_plane, where, fmt, xyz[:, 2])
        xyz, u, v, valid, chosen, units = _samples(blocks, field_name, u_variable,
                                                   v_variable, where, fmt)
        # a validity mask interpolated onto the cut is valid only where all of it was
        valid = np.where(valid >= 1.0 - 1e-9, 1.0, 0.0)
    # a cut is the plane asked for: its one level is not a z_plane without effect
    keep = select_plane(xyz[:, 2], None if cut else z_plane, where, xyz[:, 0], xyz[:, 1])
    ds = points_to_field(xyz[keep, 0], xyz[keep, 1], u[keep], v[keep], where=where,
                         diameter=diameter, origin=origin,
                         length_unit=length_unit_of(length_unit, units["length"], where),
                         velocity_unit=units["speed"],
                         names=("u", "v"), reference_speed=reference_speed, grid=grid,
                         spacing=spacing, region=region, check=check, valid=valid[keep],
                         fill=fill, fill_value=fill_value, flow_direction=flow_direction)
    ds.attrs["source_format"] = f"{fmt}, {chosen[0]} data" + (
        f", cut at z = {float(z_plane):g}" if cut else "")
    ds.attrs["source_reader"] = (f"VTK {pv.vtk_version_info.major}."
                                 f"{pv.vtk_version_info.minor} via pyvista {pv.__version__}")
    ds.attrs["source_columns"] = f"velocity={chosen[1]}" + (
        f", valid={chosen[2]}" if chosen[2] else "")
    return ds


def slice_blocks(blocks, z_plane, where, fmt, z):
    """The blocks cut by the plane z = ``z_plane`` (VTK's cutter through pyvista's
    ``slice``); an error when the plane misses every block (``z``: the data's levels)."""
    with quiet_vtk():
        cut = [b.slice(normal="z", origin=(0.0, 0.0, float(z_plane))) for b in blocks]
    cut = [c for c in cut if c is not None and c.n_points]
    if not cut:
        raise FieldError(f"{where} ({fmt}): the plane z = {float(z_plane):g} misses the data "
                         f"(z from {np.nanmin(z):g} to {np.nanmax(z):g})")
    return cut


def _samples(blocks, field_name, u_variable, v_variable, where, fmt):
    """Points (or cell centres), u, v, validity of the velocity of every block; the kind,
    the array names and the units found."""
    pts, us, vs, valids = [], [], [], []
    chosen = None
    units = {"length": None, "speed": None}
    for b in blocks:
        for kind, arrays in (("point", b.point_data), ("cell", b.cell_data)):
            name = _pick_array(arrays, field_name, where) if not u_variable else None
            comps = (u_variable, v_variable) if u_variable else _components(arrays, where)
            if name is None and None in comps:
                continue
            xyz = np.asarray(b.points if kind == "point" else b.cell_centers().points,
                             dtype=float)
            cx, cy = _coordinate_arrays(arrays)
            if cx is not None and cy is not None and np.ptp(xyz[:, 0]) == 0:
                # Tecplot variables VTK did not take as coordinates ("x [mm]", …)
                xyz = np.column_stack([np.asarray(arrays[cx], dtype=float),
                                       np.asarray(arrays[cy], dtype=float),
                                       np.zeros(b.n_points if kind == "point" else b.n_cells)])
                units["length"] = common_unit(dict(split_unit(c) for c in (cx, cy)), where,
                                              "length")
            if comps[0] is not None:
                units["speed"] = common_unit(dict(split_unit(c) for c in comps if c), where,
                                             "velocity")
            if name is not None:
                a = np.asarray(arrays[name], dtype=float)
                u, v = a[:, 0], a[:, 1]
            else:
                u = np.asarray(arrays[comps[0]], dtype=float)
                v = np.asarray(arrays[comps[1]], dtype=float)
            mask_name = next((n for n in arrays.keys()
                              if normalise(n) in COLUMN_ROLES["valid"]), None)
            valid = (np.asarray(arrays[mask_name], dtype=float) if mask_name
                     else np.ones(u.size))
            pts.append(xyz)
            us.append(u)
            vs.append(v)
            valids.append(valid)
            chosen = (kind, name or f"{comps[0]}, {comps[1]}", mask_name)
            break
    if chosen is None:
        names = sorted({n for b in blocks for n in (*b.point_data.keys(), *b.cell_data.keys())})
        if not names:
            raise FieldError(f"{where} ({fmt}): VTK found points but no data arrays: a "
                             "truncated file (fewer values than the zone or grid declares) "
                             "or a dialect VTK's reader does not take; re-export it")
        raise FieldError(f"{where} ({fmt}): no velocity array found (arrays: "
                         f"{', '.join(names) or 'none'}); name it with field_name= "
                         "(--field-name) or u_variable=, v_variable=")
    return (np.concatenate(pts), np.concatenate(us), np.concatenate(vs),
            np.concatenate(valids), chosen, units)


def read_tecplot_field(path, **options) -> xr.Dataset:
    """Tecplot ASCII through VTK's reader; options as :func:`read_vtk_field`."""
    return read_vtk_field(path, tecplot=True, **options)
