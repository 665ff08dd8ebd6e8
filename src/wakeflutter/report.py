"""A study report: a multi-page PDF made from a map file alone (its ``case_toml`` and
attributes), for attaching to a design note.

Pages: a summary (lowest critical speed and where, kinds and no-data reasons counted);
the case as a table; the field and its quality report when the field file is at hand;
the map (or, for a sweep, its small multiples and design curves); versions and history.
"""

from __future__ import annotations

import filecmp
import json
import tomllib
from pathlib import Path

import numpy as np
import xarray as xr

from ._version import __version__
from .errors import DataError
from .io.atomic import atomic_path
from .io.cf import file_digest
from .io.fields import read_field
from .io.mapfile import map_attr_values, read_map, scalar, value_text
from .io.report import field_report, format_report
from .maps import format_summary, summarize
from .plot.maps import (
    check_plottable,
    declutter,
    draw_map,
    legend_handles,
    map_figure,
    nice_levels,
    panel_at,
    sweep_dims,
    sweep_figures,
)

PAGE = (8.27, 11.69)     # A4 portrait [in]
LANDSCAPE = (11.69, 8.27)


def _flatten(d: dict, prefix: str = "") -> list:
    rows = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and not ({"start", "stop", "num"} >= set(v) and v):
            rows += _flatten(v, key + ".")
        else:
            rows.append((key, _short(v)))
    return rows


def _short(v, width: int = 70) -> str:
    if isinstance(v, dict):
        text = "{ " + ", ".join(f"{k} = {w}" for k, w in v.items()) + " }"
    elif isinstance(v, list):
        text = "[" + ", ".join(f"{w:g}" if isinstance(w, float) else str(w) for w in v) + "]"
    else:
        text = str(v)
    return text if len(text) <= width else text[:width - 1] + "…"


def case_rows(ds: xr.Dataset) -> list:
    """(key, value) rows of the case the map was made from (its ``case_toml``)."""
    text = ds.attrs.get("case_toml", "")
    if not text:
        return [("(no case_toml attribute in the map)", "")]
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        return [("(case_toml is not valid TOML)", str(exc))]
    return _flatten(data)


def find_field_file(ds: xr.Dataset, map_path, field=None):
    """The field file of the case (``[field] file``) when it can be found: ``field`` if
    given, else where the map recorded it (``input_files``), beside the case file named
    in the map, beside the map, or here — the first whose contents are those the map was
    made from (SHA-256 in ``input_files``). A file found by name whose contents differ is
    not described (the page says so); a map without the record is "not verified".
    Returns (path or None, the [field] options, a note)."""
    try:
        f = tomllib.loads(ds.attrs.get("case_toml", "")).get("field", {})
    except tomllib.TOMLDecodeError:
        f = {}
    options = {k: v for k, v in f.items() if k not in ("file", "smoothing", "model")}
    recorded = recorded_inputs(ds)
    if field is not None:
        named = [str(f["file"])] if "file" in f else [
            str(w["file"]) for w in f.get("wakes", []) if isinstance(w, dict) and "file" in w]
        digests = {e["sha256"] for e in recorded or () if e.get("name") in named}
        if named and digests:
            if file_digest(field) not in digests:
                return Path(field), options, (
                    f"{field}, given on the command line; NOT the file the map's case names "
                    f"({', '.join(named)}; its SHA-256 differs from the one the map "
                    "recorded): this page describes another field than the map's")
            return Path(field), options, ("given on the command line; verified: the "
                                          "contents the map was made from (SHA-256)")
        if named and not any(_same_file(Path(field), Path(n),
                                        _locate(Path(n), ds, map_path)[0]) for n in named):
            return Path(field), options, (
                f"{field}, given on the command line; NOT the file the map's case names "
                f"({', '.join(named)}): this page describes another field than the map's")
        return Path(field), options, "given on the command line" + (
            "; not verified (the map records no digest of its input files)" if named else "")
    if "file" not in f and f.get("wakes"):
        files = [str(w["file"]) for w in f["wakes"] if isinstance(w, dict) and "file" in w]
        return None, options, ("several wakes ([[field.wakes]]), summed; their files: "
                               f"{', '.join(files) or 'none (analytic models)'}; give one "
                               "with --field to see its quality report")
    if "file" not in f:
        return None, options, f"analytic field model {f.get('model', '?')!r}: no file"
    rel = Path(f["file"])
    p, status = _locate(rel, ds, map_path)
    if p is None:
        return None, options, f"field file {rel} not found where the map recorded it, " \
                              "beside the case, the map or here"
    if status == "differs":
        return None, options, (
            f"field file {rel}: found at {p}, but its contents differ from those the map "
            "was made from (SHA-256): NOT described here; give the right file with --field")
    if status == "verified":
        return p, options, f"found at {p}; verified: the contents the map was made from " \
                           "(SHA-256)"
    return p, options, f"found at {p}; not verified (the map records no digest of its " \
                       "input files)"


def recorded_inputs(ds: xr.Dataset) -> list | None:
    """The map's ``input_files`` entries (dicts with name, path, sha256), or None for a
    map without them (made before they were recorded) or with an unreadable record."""
    text = ds.attrs.get("input_files")
    if not isinstance(text, str):
        return None
    try:
        entries = json.loads(text)
    except ValueError:
        return None
    if not isinstance(entries, list) or not all(
            isinstance(e, dict) and all(isinstance(e.get(k), str)
                                        for k in ("name", "path", "sha256")) for e in entries):
        return None
    return entries


def _locate(rel: Path, ds: xr.Dataset, map_path) -> tuple[Path | None, str]:
    """A case's field file and whether its contents are those the map recorded:
    ``"verified"``, ``"differs"`` (found only files with other contents) or
    ``"not verified"`` (no record). Looked for where the map recorded it, beside the case
    file named in the map (a relative name is taken relative to the map's folder, never
    to the folder this runs in), beside the map, and here."""
    recorded = recorded_inputs(ds)
    entries = [e for e in recorded or () if e["name"] == str(rel)]
    candidates = [Path(e["path"]) for e in entries]
    case_path = next((Path(e["path"]) for e in recorded or () if e.get("key") == "case file"),
                     None)
    case_file = str(ds.attrs.get("case_file", ""))
    if case_path is None and case_file and not case_file.startswith("<"):
        case_path = Path(case_file) if Path(case_file).is_absolute() else \
            Path(map_path).parent / case_file
    bases = [case_path.parent] if case_path is not None else []
    bases.append(Path(map_path).parent)
    if case_file and not case_file.startswith("<"):   # an old map run from its folder
        bases.append(Path(case_file).parent)
    bases.append(Path.cwd())
    candidates += [rel if rel.is_absolute() else base / rel for base in bases]
    found = [p for p in candidates if p.exists()]
    if not found:
        return None, "not verified"
    if not entries:
        return found[0], "not verified"
    digests = {e["sha256"] for e in entries}
    for p in found:
        if file_digest(p) in digests:
            return p, "verified"
    return found[0], "differs"


def _same_file(given: Path, named: Path, found: Path | None) -> bool:
    """Whether ``given`` is the case's field file ``named`` (for a map without recorded
    digests): the same bytes as the file found for it, or the same name where it cannot
    be found."""
    if found is None:
        return given.name == named.name
    try:
        return filecmp.cmp(given, found, shallow=False)
    except OSError:
        return False


def _wrap(lines: list, width: int = 92) -> list:
    """Lines folded to ``width`` characters, continuations under the value column."""
    import textwrap

    out = []
    for line in lines:
        indent = " " * 17 if len(line) > 17 and line[:17].rstrip() != line[:17] else "  "
        out += textwrap.wrap(line, width, subsequent_indent=indent,
                             drop_whitespace=False) or [""]
    return out


def text_figure(title: str, lines: list, fontsize: float = 9.0):
    """An A4 page of monospaced lines under a title (a report page)."""
    import matplotlib.pyplot as plt

    lines = _wrap(lines)
    fig = plt.figure(figsize=PAGE)
    fig.text(0.07, 0.95, title, fontsize=14, weight="bold", va="top")
    fig.text(0.07, 0.91, "\n".join(lines), fontsize=fontsize, va="top", family="monospace")
    return fig


def _text_page(pdf, title: str, lines: list, fontsize: float = 9.0) -> None:
    import matplotlib.pyplot as plt

    fig = text_figure(title, lines, fontsize)
    pdf.savefig(fig)
    plt.close(fig)


def summary_figure(ds: xr.Dataset):
    """The report's first page: :func:`summary_lines` and the lowest critical speed."""
    low = summarize(ds)["lowest_critical_speed"]
    low_text = f"{low['speed']:.6g} m/s" if low else "none up to speed_max"
    fig = text_figure("Stability map: summary", summary_lines(ds)
                      + ["", f"LOWEST CRITICAL SPEED: {low_text}"])
    # the map (for a sweep: the panel holding the lowest critical speed) below the text
    sweep = [d for d in ds["critical_speed"].dims if d not in ("y", "x")]
    panel = panel_at(ds, {d: low[d] for d in sweep}) if (sweep and low) else \
        (ds.isel({d: 0 for d in sweep}) if sweep else ds)
    ax = fig.add_axes([0.09, 0.12, 0.8, 0.42])
    ax.set_anchor("N")
    vc = panel["critical_speed"].values
    levels = nice_levels(np.nanmin(vc), np.nanmax(vc)) if np.isfinite(vc).any() else None
    cf, texts = draw_map(ax, panel, levels, contours=None, label_size=6)
    if cf is not None:
        cax = ax.inset_axes([1.02, 0.0, 0.025, 1.0])
        fig.colorbar(cf, cax=cax, ticks=levels[::2]).set_label("V_cr [m/s]", fontsize=8)
    ax.set_xlabel("x / D")
    ax.set_ylabel("y / D")
    ax.legend(handles=legend_handles(panel), fontsize=6, loc="upper left", framealpha=0.9)
    where = ", ".join(f"{d} = {value_text(low[d])}" for d in sweep) if (sweep and low) else ""
    ax.set_title("the map" + (f" at {where} (where the lowest is)" if where else ""),
                 fontsize=9)
    declutter(fig, texts)
    return fig


def _table_pages(pdf, title: str, rows: list, per_page: int = 48) -> int:
    import matplotlib.pyplot as plt

    pages = 0
    for start in range(0, max(len(rows), 1), per_page):
        chunk = rows[start:start + per_page] or [("", "")]
        fig = plt.figure(figsize=PAGE)
        fig.text(0.07, 0.95, title + (" (continued)" if start else ""), fontsize=14,
                 weight="bold", va="top")
        ax = fig.add_axes([0.07, 0.05, 0.86, 0.86])
        ax.axis("off")
        table = ax.table(cellText=[list(r) for r in chunk], colLabels=["key", "value"],
                         colWidths=[0.35, 0.65], loc="upper left", cellLoc="left")
        table.auto_set_font_size(False)
        table.set_fontsize(8)
        table.scale(1, 1.25)
        pdf.savefig(fig)
        plt.close(fig)
        pages += 1
    return pages


def summary_lines(ds: xr.Dataset) -> list:
    """The summary page's lines: positions, kinds and no-data reasons counted, the lowest
    critical speed and where."""
    s = summarize(ds)
    a = ds.attrs
    lines = [f"title            {a.get('title', '')}",
             f"case file        {a.get('case_file', '')}",
             f"route            {a.get('route', '')}",
             f"field            {_short(_each(ds, 'field'), 60)}",
             f"section          {_short(_each(ds, 'section'), 60)}",
             f"speed_max        {_each(ds, 'speed_max', ' m/s')}",
             ""]
    lines += format_summary(s).splitlines()
    lines += ["", "kinds of instability (positions):"]
    lines += [f"  {k:12s} {v}" for k, v in s["counts"].items()]
    if s["no_data_reasons"]:
        lines += ["no-data reasons (positions):"]
        lines += [f"  {k.replace('_', ' '):36s} {v}" for k, v in s["no_data_reasons"].items()]
    sweep = [d for d in ds["critical_speed"].dims if d not in ("y", "x")]
    if sweep:
        lines += ["", "swept: " + ", ".join(
            f"{d} = [{', '.join(value_text(scalar(v)) for v in ds[d].values)}]"
            for d in sweep)]
    return lines


def _each(ds: xr.Dataset, key: str, unit: str = "") -> str:
    """A global attribute of the map as text; where a sweep changes it, every value (the
    panels say which is whose)."""
    values = map_attr_values(ds, key) or [""]
    text = " | ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in values)
    return text + unit + (" (per sweep combination)" if len(values) > 1 else "")


def write_report(map_path, output, field=None) -> dict:
    """Write the PDF report of a map file; returns what it wrote (pages, the lowest
    critical speed [m s-1] put on the summary page and in the PDF keywords)."""
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["pdf.fonttype"] = 42          # TrueType: text is searchable
    import matplotlib.pyplot as plt
    from matplotlib.backends.backend_pdf import PdfPages

    ds = read_map(map_path)
    check_plottable(ds, "a report", f"{Path(map_path).name} cannot be drawn; make the map "
                    "again from a case with at least 2 [map] x and 2 y positions")
    s = summarize(ds)
    low = s["lowest_critical_speed"]
    meta = {"Title": f"wakeflutter report: {ds.attrs.get('title', '')}",
            "Author": str(ds.attrs.get("institution", "")),
            "Subject": f"stability map {Path(map_path).name}",
            "Keywords": f"lowest_critical_speed={low['speed']!r}" if low else
                        "lowest_critical_speed=none",
            "Creator": f"wakeflutter {__version__}"}
    pages = 0
    with atomic_path(output) as tmp, PdfPages(tmp, metadata=meta) as pdf:
        fig = summary_figure(ds)
        pdf.savefig(fig)
        plt.close(fig)
        pages += 1
        pages += _table_pages(pdf, "The case (as written; defaults not listed)",
                              case_rows(ds))
        path, options, note = find_field_file(ds, map_path, field)
        field_lines = [f"field file: {note}"]
        if path is not None:
            try:
                fds = read_field(path, **options)
                field_lines += ["", *format_report(field_report(fds, source=str(path)))
                                .splitlines()]
            except (DataError, OSError, ValueError, TypeError) as exc:
                if field is not None:       # asked for by name: an error, not a note
                    raise DataError(f"--field {field}: cannot be read for the report "
                                    f"({exc})") from None
                field_lines += [f"could not read it: {exc}"]
                fds = None
        else:
            fds = None
        if fds is not None:
            fig, (ax_t, ax) = plt.subplots(2, 1, figsize=PAGE,
                                           gridspec_kw={"height_ratios": [1.2, 1]})
            ax_t.axis("off")
            ax_t.text(0, 1, "\n".join(field_lines), va="top", family="monospace",
                      fontsize=8)
            ax_t.set_title("The flow field and its quality report", loc="left",
                           fontsize=14, weight="bold")
            cf = ax.contourf(fds.x.values, fds.y.values, fds.phi_x.values, levels=21,
                             cmap="RdBu_r")
            fig.colorbar(cf, ax=ax, orientation="horizontal").set_label("φx = Vx / V0")
            ax.set_aspect("equal")
            ax.set_xlabel("x / D")
            ax.set_ylabel("y / D")
            pdf.savefig(fig)
            plt.close(fig)
        else:
            _text_page(pdf, "The flow field", field_lines)
        pages += 1
        contours = ds.attrs.get("contours")
        contours = list(np.atleast_1d(contours)) if contours is not None else None
        figures = ([fig for _, _, fig in sweep_figures(ds, contours=contours)]
                   if sweep_dims(ds) else [map_figure(ds, contours=contours)])
        for fig in figures:
            fig.set_size_inches(LANDSCAPE)
            pdf.savefig(fig)
            plt.close(fig)
            pages += 1
        import matplotlib as mpl
        import scipy

        hist = str(ds.attrs.get("history", "")).splitlines()
        _text_page(pdf, "Versions and history", [
            f"map made by       wakeflutter {ds.attrs.get('wakeflutter_version', '?')}",
            f"report made by    wakeflutter {__version__}, numpy {np.__version__}, "
            f"scipy {scipy.__version__}, xarray {xr.__version__}, matplotlib "
            f"{mpl.__version__}",
            f"map file          {Path(map_path).resolve()}",
            f"Conventions       {ds.attrs.get('Conventions', '')}",
            f"institution       {ds.attrs.get('institution', '')}",
            f"references        {_short(ds.attrs.get('references', ''), 60)}",
            "", "history:", *[f"  {h}" for h in hist]])
        pages += 1
    return {"pages": pages, "lowest_critical_speed": low["speed"] if low else None,
            "output": str(output)}
