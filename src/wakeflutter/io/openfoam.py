"""OpenFOAM case folders (ASCII): cell centres ``C`` and a vector field, 2-D cases.

The cell centres are those written by ``postProcess -func writeCellCentres``; the vector
field defaults to ``UMean`` (a ``fieldAverage`` function object) of the latest time.
Cells are scattered points and are regridded (:func:`~wakeflutter.io.fields.regrid`).
OpenFOAM works in SI units: coordinates in m, velocities in m s-1.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import FieldError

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
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise FieldError(f"{path}: cannot read ({exc.strerror or exc})") from None
    header = text[:2000]
    fmt = re.search(r"format\s+(\w+)\s*;", header)
    if fmt and fmt.group(1) != "ascii":
        raise FieldError(f"{path}: format {fmt.group(1)}; only ASCII fields are read "
                         "(set writeFormat ascii in system/controlDict, or run "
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


def read_openfoam(case, *, time=None, field_name="UMean", diameter=None, origin=None,
                  length_unit=None, reference_speed=None, spacing=None, region=None,
                  check=True, **_ignored):
    """Read a 2-D OpenFOAM case into the canonical field (see ``read_field``)."""
    from .fields import points_to_field

    case = Path(case)
    times = time_folders(case)
    if not times:
        raise FieldError(f"{case}: no time folders; expected an OpenFOAM case folder")
    if time is None:
        chosen = next((p for _, p in reversed(times) if (p / field_name).exists()), None)
        if chosen is None:
            raise FieldError(f"{case}: no time folder holds '{field_name}' (times: "
                             f"{', '.join(p.name for _, p in times)})")
    else:
        chosen = case / str(time)
        if not (chosen / field_name).exists():
            raise FieldError(f"{case}: no '{field_name}' in time folder {time}")
    centres = next((p / "C" for p in (chosen, case / "0", case / "constant")
                    if (p / "C").exists()), None)
    if centres is None:
        raise FieldError(f"{case}: no cell-centre field C in {chosen.name}, 0 or constant; "
                         "run 'postProcess -func writeCellCentres'")
    c = read_vector_field(centres)
    u = read_vector_field(chosen / field_name, n_expected=c.shape[0])
    z = c[:, 2]
    if np.ptp(z) > 1e-9 * max(1.0, np.abs(z).max()):
        levels = np.unique(np.round(z, 9))
        if levels.size > 1:
            raise FieldError(f"{case}: cells lie on {levels.size} z levels; a 2-D case "
                             "(one cell layer) is needed")
    where = f"{case} ({chosen.name}/{field_name})"
    ds = points_to_field(c[:, 0], c[:, 1], u[:, 0], u[:, 1], where=where, diameter=diameter,
                         origin=origin, length_unit=length_unit or "m", velocity_unit="m s-1",
                         names=("Ux", "Uy"), reference_speed=reference_speed,
                         grid="scattered", spacing=spacing, region=region, check=check)
    ds.attrs["source"] = where
    return ds
