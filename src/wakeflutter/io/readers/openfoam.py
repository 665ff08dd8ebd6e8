"""OpenFOAM case folders: a vector field (default ``UMean``) at its cell centres.

Two routes. With a mesh (``constant/polyMesh`` or ``processor*/constant/polyMesh``) the
case is read by VTK's OpenFOAM reader (the ``cfd`` extra): ASCII or binary, ``.gz``
compressed, reconstructed or decomposed, the cell centres computed from the mesh when no
``C`` field was written. Without a mesh — only the ``C`` field written by ``postProcess
-func writeCellCentres`` next to the vector field, as in the project's own example — the
small ASCII parser below reads both (kept as the fallback for that mesh-less form, which
VTK cannot open). Cell centres are points: a regular mesh is recognised as its grid, any
other is regridded. OpenFOAM works in SI units: coordinates in m, velocities in m s-1.
"""

from __future__ import annotations

import gzip
import math
import re
from pathlib import Path

import numpy as np

from ...errors import FieldError
from ..gridding import needs_slice, points_to_field, select_plane
from ._optional import quiet_vtk, require_pyvista
from .vtk import slice_blocks

_INTERNAL = re.compile(r"internalField\s+(uniform|nonuniform)\s*", re.S)


def time_folders(case: Path) -> list[tuple[float, Path]]:
    """Numeric time folders of an OpenFOAM case, in increasing time."""
    out = []
    for p in case.iterdir():
        if p.is_dir():
            try:
                out.append((float(p.name), p))
            except ValueError:
                continue
    return sorted(out)


def read_vector_field(path: Path, n_expected: int | None = None) -> np.ndarray:
    """The internal field of an ASCII volVectorField file as an (N, 3) array."""
    try:
        raw = path.read_bytes()
        if path.suffix == ".gz":
            raw = gzip.decompress(raw)
        text = raw.decode("utf-8", errors="replace")
    except (OSError, EOFError, gzip.BadGzipFile) as exc:
        raise FieldError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})"
                         ) from None
    header = text[:2000]
    fmt = re.search(r"format\s+(\w+)\s*;", header)
    if fmt and fmt.group(1) != "ascii":
        raise FieldError(f"{path}: format {fmt.group(1)}; without a mesh only ASCII fields "
                         "are read: copy the case's constant/polyMesh next to it (read by VTK, "
                         "the 'cfd' extra), or write ASCII (writeFormat ascii, "
                         "foamFormatConvert)")
    m = _INTERNAL.search(text)
    if not m:
        raise FieldError(f"{path}: no internalField entry (is this an OpenFOAM field file?)")
    rest = text[m.end():]
    if m.group(1) == "uniform":
        v = re.match(r"\(\s*([^)]*)\)", rest)
        if not v or n_expected is None:
            raise FieldError(f"{path}: uniform internalField needs the cell count")
        vec = np.array(v.group(1).split(), dtype=float)
        return np.tile(vec, (n_expected, 1))
    m2 = re.match(r"List<vector>\s*(\d+)\s*\(", rest)
    if not m2:
        raise FieldError(f"{path}: expected 'nonuniform List<vector> N (' after internalField")
    n = int(m2.group(1))
    body = rest[m2.end():]
    end = body.find(")\n;")
    if end < 0:
        end = body.find(");")
    if end < 0:
        raise FieldError(f"{path}: the internalField list is not closed (truncated file?)")
    numbers = body[:end + 1].replace("(", " ").replace(")", " ").split()
    try:
        arr = np.array(numbers, dtype=float)
    except ValueError:
        raise FieldError(f"{path}: non-numeric entries in the internalField list") from None
    if arr.size != 3 * n:
        raise FieldError(f"{path}: internalField declares {n} vectors but holds "
                         f"{arr.size / 3:g}")
    if n_expected is not None and n != n_expected:
        raise FieldError(f"{path}: {n} values, but the mesh has {n_expected} cells")
    return arr.reshape(n, 3)


NAME = "openfoam"


def guess_can_open(path: Path, head: bytes = b"") -> bool:
    """A folder with numeric time folders, a ``constant/polyMesh`` or ``processor*``."""
    if not path.is_dir():
        return False
    return bool(time_folders(path) or (path / "constant" / "polyMesh").is_dir()
                or any(path.glob("processor[0-9]*")))


def _has_field(folder: Path, field_name: str) -> bool:
    return (folder / field_name).is_file() or (folder / f"{field_name}.gz").is_file()


def read_openfoam(case, *, time=None, field_name=None, diameter=None, origin=None,
                  length_unit=None, reference_speed=None, grid="auto", spacing=None,
                  region=None, z_plane=None, check=True, flow_direction=None, fill=True,
                  fill_value=None):
    """Read an OpenFOAM case into the canonical field (see :func:`~wakeflutter.read_field`).

    ``time`` is a time folder's name (default: the latest holding the field);
    ``field_name`` the vector field (default ``UMean``); ``z_plane`` the z [m] of the
    cell layer to take from a 3-D case.
    """
    case = Path(case)
    field_name = field_name or "UMean"
    mesh = (case / "constant" / "polyMesh").is_dir()
    procs = sorted(case.glob("processor[0-9]*"))
    decomposed = not mesh and any((p / "constant" / "polyMesh").is_dir() for p in procs)
    if mesh or decomposed:
        c, u, label, route, cut = _read_with_vtk(case, time, field_name, decomposed,
                                                 z_plane)
    else:
        c, u, label = _read_ascii(case, time, field_name)
        route, cut = "wakeflutter ASCII C-field reader (no mesh)", False
    # a cut is the plane asked for: its one level is not a z_plane without effect
    keep = select_plane(c[:, 2], None if cut else z_plane, f"{case} ({label})", c[:, 0],
                        c[:, 1])
    where = f"{case} ({label})"
    ds = points_to_field(c[keep, 0], c[keep, 1], u[keep, 0], u[keep, 1], where=where,
                         diameter=diameter, origin=origin, length_unit=length_unit or "m",
                         velocity_unit="m s-1", names=("Ux", "Uy"),
                         reference_speed=reference_speed, grid=grid, spacing=spacing,
                         region=region, check=check, flow_direction=flow_direction, fill=fill,
                         fill_value=fill_value)
    ds.attrs["source"] = where
    ds.attrs["source_format"] = ("OpenFOAM case, decomposed" if decomposed else
                                 "OpenFOAM case")
    ds.attrs["source_reader"] = route
    return ds


def _read_ascii(case: Path, time, field_name):
    times = time_folders(case)
    if not times:
        raise FieldError(f"{case}: no time folders and no constant/polyMesh; expected an "
                         "OpenFOAM case folder")
    if time is None:
        chosen = next((p for _, p in reversed(times) if _has_field(p, field_name)), None)
        if chosen is None:
            raise FieldError(f"{case}: no time folder holds '{field_name}' (times: "
                             f"{', '.join(p.name for _, p in times)}); name the field with "
                             "field_name= (--field-name)")
    else:
        chosen = case / str(time)
        if not _has_field(chosen, field_name):
            raise FieldError(f"{case}: no '{field_name}' in time folder {time} (times: "
                             f"{', '.join(p.name for _, p in times)})")
    centres = next((p for p in (chosen, case / "0", case / "constant") if _has_field(p, "C")),
                   None)
    if centres is None:
        raise FieldError(f"{case}: no mesh (constant/polyMesh) and no cell-centre field C in "
                         f"{chosen.name}, 0 or constant: copy the case's constant/polyMesh "
                         "(read with the 'cfd' extra), or run 'postProcess -func "
                         "writeCellCentres'")
    c = read_vector_field(_field_file(centres, "C"))
    u = read_vector_field(_field_file(chosen, field_name), n_expected=c.shape[0])
    return c, u, f"{chosen.name}/{field_name}"


def _field_file(folder: Path, name: str) -> Path:
    return folder / name if (folder / name).is_file() else folder / f"{name}.gz"


def _read_with_vtk(case: Path, time, field_name, decomposed, z_plane=None):
    """Cell centres and values of the internal mesh; a 3-D mesh whose cell centres are not
    in z layers is cut with the plane z = ``z_plane`` (each cut cell keeps its value, at
    the centre of its cut)."""
    pv = require_pyvista("an OpenFOAM case with a mesh")
    ctrl = case / "system" / "controlDict"
    if not ctrl.is_file():
        raise FieldError(f"{case}: no system/controlDict; VTK's OpenFOAM reader opens a case "
                         "through it (copy the case's system folder)")
    base = next(iter(sorted(case.glob("processor[0-9]*"))), case) if decomposed else case
    folders = time_folders(base)
    with_field = [(t, p) for t, p in folders if _has_field(p, field_name)]
    if time is None:
        if not with_field:
            raise FieldError(f"{case}: no time folder{' of ' + base.name if decomposed else ''}"
                             f" holds '{field_name}' (times: "
                             f"{', '.join(p.name for _, p in folders) or 'none'}); name the "
                             "field with field_name= (--field-name)")
        t, chosen = with_field[-1]
    else:
        match = [(t, p) for t, p in with_field if p.name == str(time)
                 or math.isclose(t, float(time), rel_tol=1e-12)]
        if not match:
            raise FieldError(f"{case}: no '{field_name}' in a time folder {time} (times with "
                             f"it: {', '.join(p.name for _, p in with_field) or 'none'})")
        t, chosen = match[0]
    from vtkmodules.vtkIOGeometry import vtkOpenFOAMReader
    from vtkmodules.vtkIOParallel import vtkPOpenFOAMReader

    with quiet_vtk():
        reader = vtkPOpenFOAMReader() if decomposed else vtkOpenFOAMReader()
        if decomposed:
            reader.SetCaseType(0)                 # 0: decomposed, 1: reconstructed
        reader.SetFileName(str(ctrl))
        reader.Use64BitFloatsOn()                 # the default reads float32
        reader.CreateCellToPointOff()
        reader.UpdateInformation()
        reader.DisableAllPatchArrays()
        reader.SetPatchArrayStatus("internalMesh", 1)
        reader.EnableAllCellArrays()
        reader.UpdateInformation()
        reader.UpdateTimeStep(t)
        out = pv.wrap(reader.GetOutput())
    blocks = _leaves(out)
    if not blocks:
        raise FieldError(f"{case}: VTK read no internal mesh (is constant/polyMesh complete?)")
    centres, values = _cell_values(blocks, case, chosen, field_name)
    c = np.concatenate(centres)
    cut = needs_slice(c[:, 0], c[:, 1], c[:, 2], z_plane)
    if cut:
        blocks = slice_blocks(blocks, z_plane, str(case), "OpenFOAM case", c[:, 2])
        centres, values = _cell_values(blocks, case, chosen, field_name, centres_only=True)
    route = f"VTK {pv.vtk_version_info.major}.{pv.vtk_version_info.minor} " \
            f"{'vtkPOpenFOAMReader' if decomposed else 'vtkOpenFOAMReader'}" + (
                f", the mesh cut at z = {float(z_plane):g} (vtkCutter)" if cut else "")
    return (np.concatenate(centres), np.concatenate(values), f"{chosen.name}/{field_name}",
            route, cut)


def _cell_values(blocks, case, chosen, field_name, centres_only=False):
    """Per block: the cell centres (the ``C`` field when written, unless
    ``centres_only``) and the vector field's values."""
    centres, values = [], []
    for grid in blocks:
        if field_name not in grid.cell_data:
            raise FieldError(f"{case}: no cell field '{field_name}' at time {chosen.name} "
                             f"(fields: {', '.join(grid.cell_data.keys()) or 'none'})")
        u = np.asarray(grid.cell_data[field_name], dtype=float)
        if u.ndim != 2 or u.shape[1] != 3:
            raise FieldError(f"{case}: '{field_name}' is not a vector field (shape {u.shape})")
        c = (np.asarray(grid.cell_data["C"], dtype=float)
             if "C" in grid.cell_data and not centres_only
             else np.asarray(grid.cell_centers().points, dtype=float))
        centres.append(c)
        values.append(u)
    return centres, values


def _leaves(block):
    """The non-empty meshes of a (nested) VTK multiblock."""
    import pyvista as pv

    if isinstance(block, pv.MultiBlock):
        return [leaf for b in block if b is not None for leaf in _leaves(b)]
    return [block] if block is not None and block.n_cells else []
