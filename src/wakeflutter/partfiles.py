"""The part files of a streamed run: ``.OUT.part`` (classic netCDF, every variable of
the final product, filled as "not done") and ``.OUT.part.json`` (the fingerprint and the
chunks done), created privately, resumed only when they match and hold what they claim,
and removed once the product is published (see :mod:`wakeflutter.runner`)."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import stat
from pathlib import Path

import netCDF4
import numpy as np

from .engine import NOT_DONE, VARIABLE_DTYPES, map_variables
from .errors import DataError, UsageError
from .io.atomic import (
    named_write_errors,
    private_temp,
    when_published,
)
from .maps import (
    map_dataset,
    write_map,
)


def result_vars(case) -> tuple[str, ...]:
    """The computed map variables of a case (without a sweep)."""
    return map_variables(bool(case["map"]["static_equilibrium"]), bool(case["span"]),
                         bool(case["map"]["field_confidence"]))


def _open_part(output, part: Path, state_path: Path, parts, fingerprint, n_chunks: int,
               resume: bool, stop_after, create):
    """The chunks already done (from a resumable part, else a new part made by ``create``),
    the chunks still to do, and the part file open for writing."""
    done = PartState()
    if resume and part.exists() and state_path.exists():
        done = _resume_state(output, part, state_path, parts, fingerprint, n_chunks)
    else:
        with named_write_errors(part):
            create()
            done.part_size = part.stat().st_size
            _write_state(state_path, fingerprint, done, parts)
    todo = [i for i in range(n_chunks) if i not in done]
    if stop_after is not None:
        todo = todo[:stop_after]
    try:
        nc = netCDF4.Dataset(part, "r+")
    except (OSError, RuntimeError) as exc:
        raise DataError(f"{part}: damaged part file ({exc}); rerun without --resume "
                        "to start over") from None
    return done, todo, nc


class PartState(set):
    """The chunks done (a set of chunk numbers), with the digest of each chunk's slab as
    written (:func:`slab_digest`) and the part file's size when the last chunk was
    recorded [bytes] (the library may pad the file as it writes, never shrink it): a
    resume checks both (a truncated or overwritten part file read back zeros as
    results)."""

    def __init__(self, done=(), digests=None, part_size=None):
        super().__init__(done)
        self.digests: dict[int, str] = dict(digests or {})
        self.part_size: int | None = part_size


def slab_digest(nc, index) -> str:
    """SHA-256 (first 16 hex digits) of every result variable of the open part file at
    ``index`` (a chunk's slab: the variables whose last dimensions are (y, x)), in name
    order, as stored."""
    h = hashlib.sha256()
    for name in sorted(nc.variables):
        var = nc.variables[name]
        if tuple(var.dimensions[-2:]) != ("y", "x"):
            continue
        h.update(name.encode())
        h.update(np.ascontiguousarray(np.asarray(var[index])).tobytes())
    return h.hexdigest()[:16]


def check_done_slabs(nc, part: Path, state_path: Path, done: PartState, where) -> None:
    """Refuse to resume when a chunk recorded done does not hold what was written (its
    slab's digest differs; ``where(i)`` is chunk i's index), before computing more."""
    for i in sorted(done):
        if slab_digest(nc, where(i)) != done.digests.get(i):
            raise DataError(f"{part}: damaged part file: chunk {i}, which {state_path.name} "
                            "records as done, does not hold what was written (the file was "
                            "truncated or changed); rerun without --resume to start over")


def _publish(ds, output, part: Path, state_path: Path, writer=write_map) -> None:
    """Write the finished map by ``writer``; its part files go once it is in place (inside
    a CLI run the map is published together with the plot, so the parts are kept till
    then)."""
    _check_complete(ds, part, state_path)
    writer(ds, output)

    def remove_parts():
        for p in (part, state_path):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(p)

    when_published(remove_parts)


def _check_complete(ds, part: Path, state_path: Path) -> None:
    """Refuse a map with positions still holding the part file's 'not done' fill (no
    data for no reason): the state recorded chunks done that the part does not hold."""
    if "no_data_reason" not in ds or "instability" not in ds:
        return
    blank = (ds["instability"] == NOT_DONE["instability"]) & (
        ds["no_data_reason"] == NOT_DONE["no_data_reason"])
    n = int(blank.sum())
    if n:
        raise DataError(f"{part}: damaged part file: {n} position(s) that {state_path.name} "
                        "records as done hold no result; rerun without --resume to start "
                        "over")


def _create_sweep_part(part: Path, variables: dict, shape) -> None:
    """A classic-netCDF part (combination, y, x) of ``variables`` ({name: dtype}), every
    value 'not done'."""
    dims = ("combination", "y", "x")
    _create_plain_part(part, dict(zip(dims, shape, strict=True)),
                       {k: (dtype, dims, NOT_DONE.get(k, np.nan))
                        for k, dtype in variables.items()})


def _create_plain_part(part: Path, dims: dict, variables: dict) -> None:
    """A classic-netCDF part file of ``dims`` {name: size} and ``variables`` {name:
    (dtype, dims, fill)}, every value its fill ('not done'), written one slice of the first
    dimension at a time (bounded memory), made privately and renamed into place."""
    tmp = private_temp(part.parent, part.name)
    try:
        with netCDF4.Dataset(tmp, "w", format="NETCDF3_64BIT_OFFSET") as nc:
            for dim, n in dims.items():
                nc.createDimension(dim, n)
            for k, (dtype, vdims, fill) in variables.items():
                var = nc.createVariable(k, dtype, vdims, fill_value=False)
                shape = tuple(dims[d] for d in vdims)
                for c in range(shape[0]):
                    var[c] = np.full(shape[1:], fill, dtype=dtype)
        os.replace(tmp, part)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _resume_state(output, part: Path, state_path: Path, parts: dict, fingerprint: str,
                  n_chunks: int) -> set[int]:
    """The chunks done by an interrupted run, after checking it is the same run."""
    for p in (part, state_path):
        st = os.lstat(p)
        if not stat.S_ISREG(st.st_mode) or st.st_uid != os.geteuid():
            raise DataError(f"{p}: not a regular file of this user (a link or someone "
                            "else's file); remove it and rerun without --resume")
    try:
        state = json.loads(state_path.read_text())
    except (OSError, ValueError) as exc:
        why = "not JSON" if isinstance(exc, ValueError) else (exc.strerror or "unreadable")
        raise DataError(f"{state_path}: damaged part state ({why}); rerun without --resume "
                        "to start over") from None
    try:
        done = {int(i) for i in state["done"]}
        old_fp = str(state["fingerprint"])
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{state_path}: damaged part state (expected a JSON object with "
                        "'done', a list of chunk numbers, and 'fingerprint'); rerun without "
                        "--resume to start over") from None
    if old_fp != fingerprint:
        old = state.get("parts") if isinstance(state.get("parts"), dict) else {}
        changed = sorted(k for k in set(old) | set(parts) if old.get(k) != parts.get(k))
        what = ", ".join(changed) if old else "the case, its files or the package version"
        raise UsageError(f"{output}: --resume found a partial run of a different case, grid "
                         f"or input ({what} changed since {part} was started); rerun without "
                         "--resume to start over")
    if any(i < 0 or i >= n_chunks for i in done):
        raise DataError(f"{state_path}: damaged part state (chunk numbers outside the plan); "
                        "rerun without --resume to start over")
    try:
        digests = {int(k): str(v) for k, v in state["digests"].items()}
        size = int(state["part_size"])
    except (KeyError, TypeError, ValueError, AttributeError):
        raise DataError(f"{state_path}: damaged part state (expected 'digests', one per "
                        "chunk done, and 'part_size'); rerun without --resume to start "
                        "over") from None
    if set(digests) != done:
        raise DataError(f"{state_path}: damaged part state (a digest for each chunk done "
                        "expected); rerun without --resume to start over")
    found = part.stat().st_size
    if found < size:
        raise DataError(f"{part}: damaged part file: {found} bytes, at least {size} "
                        "expected (its size when the last chunk was recorded: truncated); "
                        "rerun without --resume to start over")
    return PartState(done, digests, size)


def _check_part_shape(nc, part: Path, case, ny: int, nx: int) -> None:
    for k in (*result_vars(case), "quasi_steady_flags"):      # the flags: written per chunk
        if k not in nc.variables or nc.variables[k].shape != (ny, nx):
            raise DataError(f"{part}: damaged part file (variable {k} missing or of the wrong "
                            "shape); rerun without --resume to start over")


def _create_part(part: Path, case, model, xs, ys, static: bool) -> None:
    """A classic-netCDF file with every variable of the final map, filled as 'not done'."""
    shape = (ys.size, xs.size)
    names = map_variables(static, bool(case["span"]), bool(case["map"]["field_confidence"]))
    arrays = {k: np.full(shape, NOT_DONE.get(k, np.nan), dtype=VARIABLE_DTYPES[k])
              for k in names}
    ds = map_dataset(model, xs, ys, arrays)
    # reduced_velocity follows from critical_speed at the end; keep it out of the slabs
    ds = ds.drop_vars("reduced_velocity")
    enc = {k: {"_FillValue": None} for k in ds.variables}
    tmp = private_temp(part.parent, part.name)
    try:
        ds.to_netcdf(tmp, format="NETCDF3_64BIT", engine="netcdf4", encoding=enc)
        os.replace(tmp, part)     # replaces a link planted at the name, never follows it
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _write_state(path: Path, fingerprint: str, done: PartState,
                 parts: dict | None = None) -> None:
    tmp = private_temp(path.parent, path.name)
    try:
        with open(tmp, "w") as fh:
            json.dump({"fingerprint": fingerprint, "parts": parts or {},
                       "done": sorted(done), "part_size": done.part_size,
                       "digests": {str(i): done.digests[i] for i in sorted(done)}}, fh)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def read_part(part: Path, names) -> dict[str, np.ndarray]:
    """The variables ``names`` of a finished part file, whole, as arrays."""
    with netCDF4.Dataset(part) as nc:
        nc.set_auto_mask(False)
        return {k: np.array(nc.variables[k][:]) for k in names}
