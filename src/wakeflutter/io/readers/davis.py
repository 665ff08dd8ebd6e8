"""LaVision DaVis vector fields (``.vc7``, and ``.set`` folders of them) through LaVision's
own reader, lvpyio (the ``davis`` extra).

A vector frame is a grid of interrogation windows: vector (i, j) sits at the window's
centre, x = offset + (i + 1/2) · grid · slope with the frame's x scale (and so for y, whose
slope is negative when the image's rows run downwards), as lvpyio places them. The
velocities are lvpyio's scaled components (intensity scale, signs of the axis slopes), the
units those of the frame's scales (usually mm and m/s). DaVis' mask and "disabled"
vectors make samples missing. A ``.set`` holding one vector field is that field; a set of
several is a sequence (``'SET/B*.vc7' --time-mean``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from ...errors import FieldError
from ..gridding import points_to_field
from ..units import common_unit, length_unit_of

NAME = "davis"
EXTENSIONS = (".vc7", ".set")


def guess_can_open(path: Path, head: bytes) -> bool:
    """A ``.vc7`` file, or a ``.set`` file (DaVis writes ``// set file`` at its top)."""
    suffix = path.suffix.lower()
    return suffix == ".vc7" or (suffix == ".set" and head.startswith(b"// set file"))


def _require_lvpyio(what: str):
    try:
        import lvpyio
    except ImportError:
        raise FieldError(f"reading {what} needs LaVision's lvpyio: install the 'davis' extra "
                         "(pip install 'wakeflutter[davis]'), or export the vector field "
                         "from DaVis as Tecplot .dat or text") from None
    return lvpyio


def read_davis_field(path, *, diameter=None, origin=None, length_unit=None,
                     reference_speed=None, grid="auto", spacing=None, region=None, check=True,
                     flow_direction=None, fill=True, fill_value=None) -> xr.Dataset:
    """Read a DaVis ``.vc7`` vector field or a one-field ``.set`` (see
    :func:`~wakeflutter.read_field`); lengths and velocities in the frame's own units
    unless ``length_unit`` says otherwise."""
    path = Path(path)
    fmt = f"DaVis {path.suffix.lower()}"
    where = f"{path} ({fmt})"
    lv = _require_lvpyio(str(where))
    try:
        if path.suffix.lower() == ".set":
            if lv.is_multiset(str(path)):
                raise FieldError(f"{where}: a multi-set (a set of sets); open one of its "
                                 "sets")
            dataset = lv.read_set(str(path))
            n = len(dataset)
            if n != 1:
                raise FieldError(f"{where}: a set of {n} buffers; read one field as "
                                 f"{path.with_suffix('')}/B00001.vc7, or average them all "
                                 f"with '{path.with_suffix('')}/B*.vc7' --time-mean")
            buffer = dataset[0]
        else:
            buffer = lv.read_buffer(str(path))
    except FieldError:
        raise
    except Exception as exc:  # lvpyio raises plain exceptions for unreadable files
        raise FieldError(f"{where}: lvpyio cannot read it ({type(exc).__name__}: "
                         f"{str(exc)[:160]})") from None
    if len(buffer) != 1:
        raise FieldError(f"{where}: {len(buffer)} frames (cameras) in the buffer; export "
                         "the one of the measurement plane")
    frame = buffer[0]
    if type(frame).__name__ != "VectorFrame":
        raise FieldError(f"{where}: an image ({type(frame).__name__}), not a vector field; "
                         "compute the vectors in DaVis first")
    if len(frame) != 1:
        raise FieldError(f"{where}: {len(frame)} planes (a volume); export the plane of "
                         "the wake as a 2-D vector field")
    vec = frame.as_masked_array(0)
    u = np.ma.getdata(vec["u"]).astype(float)
    v = np.ma.getdata(vec["v"]).astype(float)
    valid = ~(np.ma.getmaskarray(vec["u"]) | np.ma.getmaskarray(vec["v"]))
    ny, nx = u.shape
    sx, sy = frame.scales.x, frame.scales.y
    x = sx.offset + (np.arange(nx) + 0.5) * frame.grid.x * sx.slope
    y = sy.offset + (np.arange(ny) + 0.5) * frame.grid.y * sy.slope
    gx, gy = np.meshgrid(x, y)
    stated = common_unit({"x scale": _unit(sx.unit, "position", where),
                          "y scale": _unit(sy.unit, "position", where)}, where, "length")
    units = {"length": length_unit_of(length_unit, stated, where, "x, y scales"),
             "speed": _unit(frame.scales.i.unit, "velocity", where)}
    ds = points_to_field(gx, gy, u, v, where=where, diameter=diameter, origin=origin,
                         length_unit=units["length"], velocity_unit=units["speed"],
                         names=("u", "v"), reference_speed=reference_speed, grid=grid,
                         spacing=spacing, region=region, check=check, valid=valid, fill=fill,
                         fill_value=fill_value, flow_direction=flow_direction)
    ds.attrs["source_format"] = f"{fmt}, {'3' if frame.is_3c else '2'}-component vectors"
    ds.attrs["source_reader"] = f"lvpyio {lv.__version__}"
    ds.attrs["source_columns"] = (f"x scale {sx.slope:g} {sx.unit}/px, y scale "
                                  f"{sy.slope:g} {sy.unit}/px, grid {frame.grid.x} x "
                                  f"{frame.grid.y} px")
    return ds


def _unit(unit: str, what: str, where: str) -> str | None:
    """A frame scale's unit as gridding knows it; ``pixel`` (uncalibrated) refused."""
    unit = (unit or "").strip()
    if unit.lower() in ("pixel", "px", "pixel/dt", "px/dt", "counts"):
        raise FieldError(f"{where}: the {what} scale is in '{unit}' (an uncalibrated field); "
                         "calibrate it in DaVis, or export in mm and m/s")
    return unit or None
