"""Text tables of points: generic CSV/TSV, ParaView CSV, Fluent ASCII, PIVlab, DaVis.

One point per row; the dialect is sniffed by :func:`~wakeflutter.io.tables.read_table`
and the columns' roles come from :data:`~wakeflutter.io.names.COLUMN_ROLES` (their
names, never their position). A validity column (``vtkValidPointMask``, ``isValid``,
PIVlab's ``vector type``) makes the rows it marks 0 missing.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import xarray as xr

from ...errors import FieldError, FieldOptionError
from ..gridding import points_to_field, select_plane
from ..names import find_role, normalise, split_unit
from ..tables import read_table
from ..units import common_unit, length_unit_of

NAME = "text"
EXTENSIONS = (".csv", ".tsv", ".txt", ".dat", ".xy", ".asc", ".ascii", "")


def guess_can_open(path: Path, head: bytes) -> bool:
    """Text (no NUL byte in the first KiB) that is not a Tecplot or VTK legacy file."""
    if b"\x00" in head[:1024]:
        return False
    text = head[:4096].decode("latin-1").lstrip("\ufeff\xef\xbb\xbf").lstrip()
    if re.match(r"(?i)(title\s*=|variables\s*=|# vtk datafile)", text):
        return False
    return path.suffix.lower() in EXTENSIONS or bool(text)


def detect_format(columns, meta) -> str:
    """A human name of the text export, from its columns and preamble."""
    keys = {normalise(c) for c in columns}
    preamble = " ".join(meta.get("preamble", [])).lower()
    if "pivlab" in preamble or "vectortype" in keys or "typevector" in keys:
        return "PIVlab text export"
    if "isvalid" in keys or "davis" in preamble:
        return "DaVis text export"
    if keys & {"points0", "vtkvalidpointmask"}:
        return "ParaView CSV"
    if "xcoordinate" in keys and keys & {"nodenumber", "cellnumber"}:
        return "Fluent ASCII export"
    if meta.get("header_line") and meta.get("commented_header"):
        return "OpenFOAM sample"
    sep = {",": "CSV", ";": "CSV (;)", "\t": "TSV"}.get(meta.get("separator"), "text")
    return f"{sep} table" + (", decimal commas" if meta.get("decimal") == "," else "")


def read_text_field(path, *, diameter=None, origin=None, length_unit=None,
                    reference_speed=None, x_variable=None, y_variable=None, u_variable=None,
                    v_variable=None, valid_variable=None, grid="auto", spacing=None,
                    region=None, z_plane=None, check=True, flow_direction=None, fill=True,
                    fill_value=None) -> xr.Dataset:
    """Read point data, one point per row (see :func:`~wakeflutter.read_field`)."""
    path = Path(path)
    where = str(path)
    table = read_table(path, "field table (one point per row)", error=FieldError)

    def pick(explicit, role, what):
        if explicit:
            found = next((c for c in table.columns if c == explicit
                          or split_unit(c)[0] == explicit), None)
            if found is None:
                raise FieldError(f"{where}: no column '{explicit}' ({what}); columns found: "
                                 f"{', '.join(map(str, table.columns))}")
            return found
        return find_role(table.columns, role)

    cols = {"x": pick(x_variable, "x", "x coordinate"), "y": pick(y_variable, "y", "y coordinate"),
            "u": pick(u_variable, "u", "x velocity"), "v": pick(v_variable, "v", "y velocity")}
    missing = [k for k, c in cols.items() if c is None]
    fmt = detect_format(table.columns, table.meta)
    if missing:
        raise FieldError(f"{where} ({fmt}): no column for {', '.join(missing)}; columns found: "
                         f"{', '.join(map(str, table.columns))} (expected e.g. x, y, u, v or "
                         "Points:0, Points:1, U:0, U:1 — the table in docs/inputs.md; or name "
                         "them with x_variable= …)")
    values = {k: table.numeric(c) for k, c in cols.items()}
    valid_col = pick(valid_variable, "valid", "validity")
    valid = table.numeric(valid_col) if valid_col is not None else None
    if valid is not None:
        valid = np.where(np.isfinite(valid), valid, 0.0)
    keep = np.ones(len(table), dtype=bool)
    zc = find_role(table.columns, "z")
    if zc is not None:
        keep = select_plane(table.numeric(zc), z_plane, where, values["x"], values["y"])
    elif z_plane is not None:
        raise FieldOptionError(f"{where}: z_plane = {float(z_plane):g} has no effect: the table "
                               "has no z column (2-D data); drop z_plane (--z-plane)")
    named = {k: split_unit(str(c)) for k, c in cols.items()}
    lunit = common_unit({named[k][0]: named[k][1] for k in "xy"}, where, "length")
    vunit = common_unit({named[k][0]: named[k][1] for k in "uv"}, where, "velocity")
    ds = points_to_field(values["x"][keep], values["y"][keep], values["u"][keep],
                         values["v"][keep], where=where, diameter=diameter, origin=origin,
                         length_unit=length_unit_of(length_unit, lunit, where,
                                                    f"{named['x'][0]}, {named['y'][0]}"),
                         velocity_unit=vunit,
                         names=(split_unit(cols["u"])[0], split_unit(cols["v"])[0]),
                         reference_speed=reference_speed, grid=grid, spacing=spacing,
                         region=region, check=check,
                         valid=valid[keep] if valid is not None else None, fill=fill,
                         fill_value=fill_value, flow_direction=flow_direction)
    ds.attrs["source_format"] = fmt
    ds.attrs["source_columns"] = ", ".join(f"{k}={c}" for k, c in cols.items()) + (
        f", valid={valid_col}" if valid_col else "")
    return ds


def stated_length_unit(path) -> str | None:
    """The length unit a table's x and y column headers state (``x [mm]``), or None."""
    where = str(path)
    table = read_table(Path(path), "field table (one point per row)", error=FieldError)
    named = {k: split_unit(str(c)) for k in "xy"
             if (c := find_role(table.columns, k)) is not None}
    return common_unit({n: u for n, u in named.values()}, where, "length")
