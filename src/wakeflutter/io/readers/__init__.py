"""The reader table: one module per format family, each with ``guess_can_open``.

:func:`choose` tries the readers in order — the first whose ``guess_can_open(path,
head)`` accepts the file (its extension and its first bytes) reads it, as xarray picks
its backends. Every reader takes explicit keyword options; :func:`read` passes each only
the options it knows and refuses an option given for a format it does not apply to.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from pathlib import Path

from ...errors import FieldError, FieldOptionError
from ..source import input_kind
from . import davis, ensight, netcdf, openfoam, text, vtk


@dataclass(frozen=True)
class Reader:
    """One entry of the table: a name for messages, the sniffer and the reader."""

    name: str
    format: str
    guess_can_open: object
    read: object
    library: str


READERS = (
    Reader("openfoam", "OpenFOAM case folder", openfoam.guess_can_open, openfoam.read_openfoam,
           "VTK (vtkOpenFOAMReader) with a mesh; wakeflutter's ASCII parser without"),
    Reader("netcdf", "netCDF (classic or netCDF-4)", netcdf.guess_can_open,
           netcdf.read_netcdf_field, "xarray + netCDF4"),
    Reader("vtk", "VTK (.vtk, .vtr, .vts, .vtu, .vtm, .pvd)", vtk.guess_can_open,
           vtk.read_vtk_field, "VTK via pyvista (cfd extra)"),
    Reader("tecplot", "Tecplot ASCII", vtk.guess_tecplot, vtk.read_tecplot_field,
           "VTK vtkTecplotReader via pyvista (cfd extra)"),
    Reader("ensight", "EnSight Gold case (.case)", ensight.guess_can_open,
           ensight.read_ensight_field, "VTK vtkGenericEnSightReader via pyvista (cfd extra)"),
    Reader("davis", "DaVis vector field (.vc7, .set)", davis.guess_can_open,
           davis.read_davis_field, "LaVision lvpyio (davis extra)"),
    Reader("text", "text table (CSV, TSV, ParaView, Fluent, PIVlab, DaVis)",
           text.guess_can_open, text.read_text_field, "pandas"),
)

#: every option any reader takes, with the value meaning "not given"
OPTION_DEFAULTS = {
    "diameter": None, "origin": None, "length_unit": None, "reference_speed": None,
    "x_variable": None, "y_variable": None, "u_variable": None, "v_variable": None,
    "valid_variable": None, "time_mean": False, "grid": "auto", "spacing": None,
    "region": None, "z_plane": None, "time": None, "field_name": None, "check": True,
    "flow_direction": None, "fill": True, "fill_value": None,
}


def choose(path: Path) -> Reader:
    """The reader for ``path`` (a file or a folder), by extension and content."""
    kind = input_kind(path, "field file or OpenFOAM case folder", FieldError)
    if kind == "dir":
        try:
            is_case = openfoam.guess_can_open(path)
        except OSError as exc:
            raise FieldError(f"{path}: cannot read the folder ({exc.strerror or exc})") from None
        if is_case:
            return READERS[0]
        raise FieldError(f"{path}: a folder, but not an OpenFOAM case (no numeric time "
                         "folders, constant/polyMesh or processor* folders)")
    if kind == "pipe":
        return READERS[-1]
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise FieldError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if not head:
        raise FieldError(f"{path}: the file is empty")
    for reader in READERS[1:]:
        if reader.guess_can_open(path, head):
            return reader
    raise FieldError(f"{path}: not a field format wakeflutter reads (binary data, starts "
                     f"with {head[:8]!r}); formats: "
                     f"{'; '.join(r.format for r in READERS)}")


def read(path, **options):
    """Read ``path`` with the reader the table chooses; the options checked against it."""
    from difflib import get_close_matches

    path = Path(path)
    unknown = [k for k in options if k not in OPTION_DEFAULTS]
    if unknown:
        hint = get_close_matches(unknown[0], OPTION_DEFAULTS, n=1)
        raise FieldError(f"read_field: unknown option '{unknown[0]}'"
                         f"{f' (did you mean {hint[0]!r}?)' if hint else ''}; options: "
                         f"{', '.join(OPTION_DEFAULTS)}")
    reader = choose(path)
    accepted = inspect.signature(reader.read).parameters
    if reader.name == "tecplot":
        accepted = inspect.signature(vtk.read_vtk_field).parameters
    given = {k: v for k, v in options.items() if v is not None and v != OPTION_DEFAULTS[k]}
    wrong = [k for k in given if k not in accepted]
    if wrong:
        raise FieldOptionError(f"{path}: option {wrong[0]} does not apply to a {reader.format} "
                               f"(its options: {', '.join(k for k in accepted if k != 'path')})")
    ds = reader.read(path, **{k: v for k, v in options.items() if k in accepted})
    ds.attrs.setdefault("source_format", reader.format)
    ds.attrs.setdefault("source_reader", reader.library)
    ds.attrs["reader"] = reader.name
    return ds
