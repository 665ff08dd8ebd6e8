"""CF-1.10 housekeeping shared by every netCDF output: global attributes, coordinate
encodings (no ``_FillValue`` on coordinates), label coordinates as character arrays."""

from __future__ import annotations

import datetime as dt
import functools
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np
import xarray as xr

from .._version import __version__
from .atomic import atomic_path
from .members import member_files

INSTITUTION_ENV = "WAKEFLUTTER_INSTITUTION"
REFERENCES = ("Simpson (1971) Proc. IEE 118(8), wake-induced flutter of circular conductors; "
              "Price (1975) J. Sound Vib. 39(2); Price & Piperni (1988); the wakeflutter "
              "documentation (docs/theory.md)")


def institution() -> str:
    """Who produced the file: the ``WAKEFLUTTER_INSTITUTION`` environment variable, else a
    non-empty placeholder that says how to set it (CF wants a non-empty string)."""
    return os.environ.get(INSTITUTION_ENV, "").strip() or \
        f"not given (set the {INSTITUTION_ENV} environment variable)"


def history_line(command: str | None = None) -> str:
    """A CF ``history`` entry: UTC time, version and the command line (or ``command``)."""
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    cmd = command or " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])
    return f"{now}: wakeflutter {__version__}: {cmd}"


def file_digest(path) -> str:
    """SHA-256 of a file's contents (of every file below it, for a folder) and of the
    files it names that its reader opens (:func:`~wakeflutter.io.members.member_files`:
    a ``.pvd``'s datasets, an EnSight case's geometry and variables, ...). A file that
    names none has the plain SHA-256 of its bytes."""
    p = Path(path)
    h = hashlib.sha256()
    try:
        files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
        for q in files:
            if p.is_dir():
                h.update(str(q.relative_to(p)).encode("utf-8", "surrogateescape") + b"\0")
            _hash_into(h, q)
        for name, q in member_names(p).items():
            h.update(b"\0member\0" + name.encode("utf-8", "surrogateescape") + b"\0")
            if q.is_file():
                _hash_into(h, q)
            else:
                h.update(b"\0missing\0")
    except OSError as exc:
        return f"unreadable: {exc.strerror}"
    return h.hexdigest()


def _hash_into(h, path: Path) -> None:
    with open(path, "rb") as fh:
        while block := fh.read(1 << 20):
            h.update(block)


def member_names(path) -> dict[str, Path]:
    """The member files of ``path`` (:func:`~wakeflutter.io.members.member_files`) by
    their names relative to its folder."""
    p = Path(path)
    if p.is_dir():
        return {}
    return {os.path.relpath(q, p.parent): q for q in member_files(p)}


def member_digests(path) -> dict[str, str]:
    """The SHA-256 of each member file of ``path`` by its name relative to ``path``'s
    folder (``"missing"`` for one that is not there): which of them changed."""
    return {name: file_digest(q) if q.is_file() else "missing"
            for name, q in member_names(path).items()}


def _signature(p: Path) -> tuple:
    """What changes when a file (every file below a folder, the files it names) changes:
    names, sizes, times."""
    files = sorted(q for q in p.rglob("*") if q.is_file()) if p.is_dir() else [p]
    files += [] if p.is_dir() else member_files(p)
    return tuple(_stat_key(q) for q in files)


def _stat_key(q: Path) -> tuple:
    try:
        st = q.stat()
    except FileNotFoundError:
        return (str(q), "missing")
    return (str(q), st.st_size, st.st_mtime_ns, st.st_ino)


@functools.lru_cache(maxsize=64)
def _cached_digest(path: str, signature: tuple) -> str:
    return file_digest(path)


def input_files_attr(case_source: str, named: dict) -> str:
    """The ``input_files`` attribute of an output: JSON, one entry per input file (the
    case file first), each with the key naming it, its ``name`` as written in the case,
    its absolute ``path`` and the ``sha256`` of its contents, so that a reader can find
    the file wherever it is run from and tell whether it still is the one used. The
    files such a file names (a ``.pvd``'s datasets, :func:`member_names`) follow it, each
    with its own entry (key ``"<label> member"``); the file's own digest covers them.

    ``named``: ``{label: (name as written, path)}``
    (:func:`wakeflutter.case.named_case_files`). A digest is computed once per unchanged
    file (a sweep builds one dataset per combination).
    """
    items = [("case file", case_source, Path(case_source))] if not \
        case_source.startswith("<") else []
    items += [(label, name, Path(path)) for label, (name, path) in named.items()]
    out = []
    for label, name, path in items:
        p = path.expanduser().absolute()
        try:
            digest = _cached_digest(str(p), _signature(p))
        except OSError as exc:
            digest = f"unreadable: {exc.strerror}"
        out.append({"key": label, "name": str(name), "path": str(p), "sha256": digest})
        for rel, q in member_names(p).items():
            q = q.absolute()
            try:
                member = _cached_digest(str(q), _signature(q)) if q.is_file() else "missing"
            except OSError as exc:
                member = f"unreadable: {exc.strerror}"
            out.append({"key": f"{label} member", "name": os.path.normpath(
                os.path.join(os.path.dirname(str(name)), rel)), "path": str(q), "sha256": member})
    return json.dumps(out)


def join_inputs(attrs) -> str:
    """The ``input_files`` of several datasets' attributes (a sweep's combinations, each
    maybe naming another file), each entry once."""
    out = []
    for a in attrs:
        for entry in json.loads(a.get("input_files", "[]")):
            if entry not in out:
                out.append(entry)
    return json.dumps(out)


def cf_globals(ds: xr.Dataset, *, title: str, references: str | None = None) -> xr.Dataset:
    """Add the CF global attributes a file lacks (keeps those already set, except an empty
    ``institution``): Conventions, title, institution, source, history, references."""
    a = ds.attrs
    a.setdefault("Conventions", "CF-1.10")
    a.setdefault("title", title)
    if not str(a.get("institution", "")).strip():
        a["institution"] = institution()
    a.setdefault("source", f"wakeflutter {__version__}")
    a.setdefault("history", history_line())
    a.setdefault("references", references or REFERENCES)
    return ds


def label_coordinate(ds: xr.Dataset, name: str, meaning: str) -> xr.Dataset:
    """Mark a string label coordinate for writing as a CF character array (``S1`` with a
    string-length dimension): checkers and netCDF-3 era readers handle these; xarray reads
    them back as strings."""
    ds[name].attrs.setdefault("long_name", meaning)
    ds[name].encoding["dtype"] = "S1"
    ds[name].encoding["char_dim_name"] = f"{name}_strlen"
    return ds


def netcdf_encoding(ds: xr.Dataset, *, nan_fill=(), compress: bool = True) -> dict:
    """Encoding for ``to_netcdf``: compressed data variables (``nan_fill`` ones with a NaN
    ``_FillValue``), and no ``_FillValue`` on any coordinate (CF 2.5.1)."""
    enc = {}
    for v in ds.data_vars:
        enc[v] = {"zlib": True, "complevel": 4} if compress else {}
        if v in nan_fill:
            enc[v]["_FillValue"] = np.nan
    for c in ds.coords:
        enc[c] = {"_FillValue": None}
        for key in ("dtype", "char_dim_name"):
            if key in ds[c].encoding:
                enc[c][key] = ds[c].encoding[key]
    return enc


def write_cf(ds: xr.Dataset, path, *, nan_fill=()) -> None:
    """Write ``ds`` to netCDF-4 atomically with :func:`netcdf_encoding`."""
    enc = netcdf_encoding(ds, nan_fill=nan_fill)
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, format="NETCDF4", engine="netcdf4", encoding=enc)
