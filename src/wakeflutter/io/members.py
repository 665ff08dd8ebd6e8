"""The other files a field file makes its reader open.

A ParaView collection (``.pvd``), a VTK multiblock (``.vtm``) or parallel file
(``.pvtu``, ``.pvtr``, ...), an EnSight Gold case (``.case``) and a DaVis set (``.set``)
are small index files naming the files that hold the data: the data can change while the
named file stays the same byte for byte. The digests that tell whether an input is still
the one a map was made from (``--resume``, ``input_files``, ``report``) cover these
member files too. An OpenFOAM case is a folder, whose every file is hashed already.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

#: VTK XML files naming others: collections, multiblocks and the parallel formats
VTK_INDEX_SUFFIXES = (".pvd", ".vtm", ".vtmb", ".pvtu", ".pvtr", ".pvts", ".pvti", ".pvtp")
ENSIGHT_SUFFIXES = (".case", ".encas")
_SECTION = re.compile(r"^\s*(FORMAT|GEOMETRY|VARIABLE|TIME|FILE|MATERIAL|BLOCK_CONTINUATION"
                      r"|SCRIPTS)\s*$", re.IGNORECASE)
_MAX_DEPTH = 8      # an index naming an index ... (a loop stops here)


def member_files(path) -> list[Path]:
    """The files besides ``path`` that reading it opens (or would open), sorted, each
    once; missing ones included (their absence is a change). Empty for a format that
    is one file, and for a folder (hashed whole)."""
    out: dict[Path, None] = {}
    _collect(Path(path), out, depth=0, seen={Path(path).absolute()})
    return sorted(out)


def _collect(path: Path, out: dict, depth: int, seen: set) -> None:
    if depth >= _MAX_DEPTH or not path.is_file():
        return
    suffix = path.suffix.lower()
    if suffix in VTK_INDEX_SUFFIXES:
        found = _vtk_members(path)
    elif suffix in ENSIGHT_SUFFIXES:
        found = _ensight_members(path)
    elif suffix == ".set":
        folder = path.with_suffix("")
        found = sorted(q for q in folder.rglob("*") if q.is_file()) if folder.is_dir() \
            else [folder]
    else:
        return
    for q in found:
        key = q.absolute()
        if key in seen:
            continue
        seen.add(key)
        out[q] = None
        _collect(q, out, depth + 1, seen)


def _vtk_members(path: Path) -> list[Path]:
    """``file`` of ``DataSet`` (collections, multiblocks) and ``Source`` of ``Piece``
    (parallel files), relative to the index file's folder."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return []                       # not XML: the reader's own error, not ours
    names = [e.get("file") for e in root.iter("DataSet")] + \
        [e.get("Source") for e in root.iter("Piece")]
    return [path.parent / n for n in names if n]


def _ensight_members(path: Path) -> list[Path]:
    """The files the GEOMETRY and VARIABLE lines of an EnSight case name (the last word
    of each line; ``*`` in a transient name stands for one digit of the step number),
    relative to the case file's folder."""
    try:
        text = path.read_text(encoding="latin-1")
    except OSError:
        return []
    section, out = "", []
    for line in text.splitlines():
        if _SECTION.match(line):
            section = line.strip().upper()
            continue
        if section not in ("GEOMETRY", "VARIABLE") or ":" not in line:
            continue
        head, _, rest = line.partition(":")
        words = [w for w in rest.split() if w not in ("change_coords_only", "cstep")]
        if not words or head.strip().lower().startswith("constant per case") and \
                "file" not in head.lower():
            continue                    # a constant given by value, not a file
        name = words[-1].strip("\"'")
        if "*" in name:
            out += sorted(path.parent.glob(name.replace("*", "[0-9]"))) or \
                [path.parent / name]
        else:
            out.append(path.parent / name)
    return out
