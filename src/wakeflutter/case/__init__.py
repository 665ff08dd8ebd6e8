"""Case files: one TOML document describing a study, validated on load.

:func:`load_case` returns a :class:`Case`: the validated tables with defaults filled in,
the folder relative to which paths resolve, and the original text (stored in outputs).
Every problem raises :class:`~wakeflutter.errors.CaseError` with the file, the key and what
would be right; unknown keys get the nearest valid key suggested.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ..errors import CaseError, DataError
from .keys import Key, suggest_key
from .rules import (
    check_conductor,
    check_in_effect,
    check_sizes,
    check_span,
    check_structure_keys,
    check_sweep,
    check_turbulence,
    check_twist,
    check_unused_across,
    check_wake_lift,
    uses_section,
)
from .schema import EMPTY_MEANS_ABSENT, OPTIONAL_TABLES, SCHEMA, check_field, check_wake_diameters
from .toml import to_toml

__all__ = ["BUILTIN_CASES", "SCHEMA", "Case", "Key", "case_files", "default_case_path", "load_case",
           "named_case_files", "to_toml", "uses_section", "validate"]


# --- the case ------------------------------------------------------------------------


@dataclass
class Case:
    """A validated study.

    Attributes
    ----------
    data : dict
        Tables with defaults filled in.
    source : str
        The case file's path, or ``"<mapping>"``.
    base_dir : Path
        Folder relative to which paths in the case resolve.
    text : str
        TOML text of the case (the file itself, or a rendering of the mapping).
    """

    data: dict
    source: str = "<mapping>"
    base_dir: Path = field(default_factory=Path.cwd)
    text: str = ""

    def __getitem__(self, key):
        return self.data[key]

    def option(self, table: str, key: str):
        """``[table] key`` of the case, else the schema's default (None without one): the
        one place a default is stated, for the tables filled in only when present."""
        value = (self.data.get(table) or {}).get(key)
        return SCHEMA[table][key].default if value is None else value

    def resolve(self, path: str) -> Path:
        """A path from the case, relative to the case file's folder."""
        p = Path(path).expanduser()
        return p if p.is_absolute() else (self.base_dir / p)

    @property
    def conductor(self) -> dict:
        return self.data["conductor"]

    @property
    def speed_max(self) -> float:
        return self.data["map"]["speed_max"]

    @property
    def density(self) -> float:
        return self.data["fluid"]["density"]

    def with_updates(self, updates: Mapping) -> Case:
        """A copy with ``{"table.key": value}`` updates applied and validated again."""
        data = copy.deepcopy(self.data)
        data.pop("sweep", None)
        for name in OPTIONAL_TABLES:
            if not data.get(name):
                data.pop(name, None)
        for dotted, value in updates.items():
            if dotted == "conductor.frequency_ratio" and data.get("span"):
                data["span"]["frequency_ratio"] = value
                continue
            if dotted == "conductor.frequency_ratio":
                f = data["conductor"]["frequencies"]
                data["conductor"]["frequencies"] = [f[0], f[0] * value]
                continue
            if dotted == "conductor.damping_ratio":
                data["conductor"]["damping_ratios"] = [value] * len(
                    data["conductor"]["damping_ratios"])
                continue
            table, _, key = dotted.rpartition(".")
            target = data.setdefault(table, {}) if table else data
            target[key] = value
        # the case itself was checked, its sweep included: a combination that switches a
        # given key off (a swept field_confidence = false) drops it without refusing
        return validate(data, source=self.source, base_dir=self.base_dir, text=self.text,
                        refuse_unused=False)


# keys whose value names an input file, resolved relative to the case file
FILE_KEYS = (("field", "file"), ("conductor", "coefficients"), ("map", "force_field"),
             ("span", "modes_file"), ("turbulence", "table"), ("turbulence", "field"))


def case_files(case: Case) -> dict[str, Path]:
    """Every input file a case names (sweep values included), by ``[table] key``."""
    return {label: path for label, (_, path) in named_case_files(case).items()}


def named_case_files(case: Case) -> dict[str, tuple[str, Path]]:
    """Every input file a case names (sweep values included), by ``[table] key``: the
    name as written in the case and the path it resolves to."""
    files = {}
    for table, key in FILE_KEYS:
        value = case.data.get(table, {}).get(key)
        if isinstance(value, str):
            files[f"[{table}] {key}"] = (value, case.resolve(value))
        for i, v in enumerate((case.data.get("sweep") or {}).get(f"{table}.{key}", [])):
            if isinstance(v, str):
                files[f"[sweep] {table}.{key}[{i}]"] = (v, case.resolve(v))
    # each [[field.wakes]] entry's own file (missed: an output could replace it, and a
    # --resume did not see it change)
    for i, entry in enumerate(case.data.get("field", {}).get("wakes") or ()):
        if isinstance(entry.get("file"), str):
            files[f"[[field.wakes]][{i}] file"] = (entry["file"], case.resolve(entry["file"]))
    return files


#: the built-in cases shipped inside the package, by name (``wakeflutter map --builtin``):
#: ``default`` (the laminar Re = 100 OpenFOAM wake) and ``turbulent`` (the 2-D URANS
#: Re = 3e4 wake, data/README.md)
BUILTIN_CASES = ("default", "turbulent")


def default_case_path(name: str = "default") -> Path:
    """A built-in case shipped inside the package: ``default`` (``wakeflutter map``
    without a case) or another of :data:`BUILTIN_CASES` by name."""
    if name not in BUILTIN_CASES:
        raise CaseError(f"no built-in case {name!r}; expected one of "
                        f"{', '.join(BUILTIN_CASES)}")
    return Path(str(resources.files("wakeflutter") / "cases" / f"{name}.toml"))


def load_case(path_or_mapping) -> Case:
    """Read and validate a case.

    Parameters
    ----------
    path_or_mapping : str, Path, Mapping or Case
        A TOML case file, or the same tables as a mapping.

    Returns
    -------
    Case

    Raises
    ------
    CaseError
        Syntax errors (with line and column), unknown keys (with a suggestion), missing
        keys, wrong types or non-physical values.
    DataError
        The file cannot be read.
    """
    if isinstance(path_or_mapping, Case):
        return path_or_mapping
    if isinstance(path_or_mapping, Mapping):
        return validate(copy.deepcopy(dict(path_or_mapping)), source="<mapping>",
                        base_dir=Path.cwd(), text=to_toml(path_or_mapping))
    path = Path(path_or_mapping)
    if path.is_dir():
        raise DataError(f"{path}: is a directory; expected a TOML case file")
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{path}: no such case file") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot read case file ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataError(f"{path}: not UTF-8 text (byte {exc.start}); case files are TOML "
                        "in UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CaseError(f"{path}: TOML syntax error: {exc}") from None
    except RecursionError:
        raise CaseError(f"{path}: TOML nested too deep (arrays or tables inside each other "
                        "beyond what a case file needs)") from None
    return validate(data, source=str(path), base_dir=path.resolve().parent, text=text)


def validate(data: dict, source: str = "<mapping>", base_dir: Path | None = None,
             text: str = "", refuse_unused: bool = True) -> Case:
    """Check every table and key of a parsed case and fill in defaults.

    ``refuse_unused``: refuse a key given where another key switches its use off
    (:data:`~wakeflutter.case.schema.IN_EFFECT_ONLY`); False drops it instead.
    """
    where0 = source
    out: dict[str, Any] = {}
    for key in data:
        if key not in SCHEMA and key != "sweep":
            raise CaseError(f"{where0}: unknown table or key '{key}'"
                            f"{suggest_key(key, [*SCHEMA, 'sweep'])}")
    for name, spec in SCHEMA.items():
        if isinstance(spec, Key):
            value = data.get(name, spec.default)
            out[name] = spec.check(f"{where0}: {name}", value) if name in data else value
            continue
        if name in OPTIONAL_TABLES and (name not in data or (
                name in EMPTY_MEANS_ABSENT and data[name] == {})):
            out[name] = {}
            continue
        table = data.get(name, {})
        if not isinstance(table, Mapping):
            raise CaseError(f"{where0}: [{name}] must be a table, got {table!r}")
        checked = {}
        for key, value in table.items():
            if key not in spec:
                raise CaseError(f"{where0}: [{name}] unknown key '{key}'{suggest_key(key, spec)}")
            checked[key] = spec[key].check(f"{where0}: [{name}] {key}", value)
        for key, k in spec.items():
            if key not in checked:
                if k.required:
                    raise CaseError(f"{where0}: [{name}] missing required key '{key}'"
                                    + (f" [{k.doc}]" if k.doc else ""))
                if k.default is not None:
                    checked[key] = copy.deepcopy(k.default)
        out[name] = checked
    check_conductor(where0, out["conductor"], span=bool(out["span"]),
                    section=uses_section(out))
    if out["span"]:
        check_span(where0, out["span"], out["conductor"])
    if out["turbulence"]:
        check_turbulence(where0, out["turbulence"])
    check_field(where0, out["field"])
    check_wake_diameters(where0, out["field"], out["conductor"])
    check_wake_lift(where0, out["conductor"], out["map"]["route"])
    if out["map"]["route"] == "force-field" and "force_field" not in out["map"]:
        raise CaseError(f"{where0}: [map] route = \"force-field\" needs force_field = "
                        "\"forces.nc\" (gridded drag_coefficient, lift_coefficient)")
    if "sweep" in data:
        out["sweep"] = check_sweep(where0, data["sweep"], out)
    check_in_effect(where0, data, out, strict=refuse_unused)
    check_structure_keys(where0, data, out, strict=refuse_unused)
    if refuse_unused:
        check_unused_across(where0, data, out)
    if refuse_unused and out["span"]:
        check_twist(where0, out)
    check_sizes(where0, out)
    return Case(data=out, source=source, base_dir=base_dir or Path.cwd(), text=text)
