"""Scenarios: a named parameter set (built-in TOML or any TOML file) plus overrides.

A scenario file has one table per parameter group (``[machine]``, ``[rsc]``, ``[gsc]``,
``[dclink]``, ``[pll]``, ``[grid]``, ``[operating]``, ``[solver]``), an optional
``[scenario]`` table (``name``, ``description``) and a ``[notes]`` table of strings that
document each assumption (printed by ``apsam linearize``). Missing fields take the defaults of
:mod:`emt.params`. Overrides are strings ``"group.field=value"``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from apsam.errors import InputError

from .params import GROUP_CLASSES, Params, field_names, replace_field

#: Built-in scenarios (files in emt/scenarios/).
BUILTIN = ("paper-sim", "paper-hil")


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A parameter set with its provenance.

    Attributes
    ----------
    name : str
        Built-in name or file path.
    params : Params
        Validated parameters (overrides applied).
    notes : Mapping[str, str]
        Assumptions and their reasons, from the file's ``[notes]`` table.
    overrides : tuple of str
        The ``"group.field=value"`` overrides applied, in order.
    description : str
        One line from the file's ``[scenario]`` table.
    """

    name: str
    params: Params
    notes: Mapping[str, str] = dataclasses.field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    description: str = ""

    def with_overrides(self, overrides: Iterable[str]) -> Scenario:
        """A copy with more ``"group.field=value"`` overrides applied."""
        overrides = tuple(overrides)
        params = apply_overrides(self.params, overrides)
        return dataclasses.replace(self, params=params,
                                   overrides=self.overrides + overrides)

    def meta(self) -> dict:
        """JSON-ready provenance (for file metadata)."""
        return {"scenario": self.name, "overrides": list(self.overrides)}


def parse_override(text: str) -> tuple[str, float]:
    """``"group.field=value"`` -> ``("group.field", value)``.

    Raises
    ------
    InputError
        Malformed text, unknown group or field, or a value that is not a number.
    """
    key, sep, value = str(text).partition("=")
    key = key.strip()
    if not sep or "." not in key:
        raise InputError(f"override {text!r} must look like group.field=value")
    group, _, name = key.partition(".")
    if group not in GROUP_CLASSES:
        raise InputError(f"unknown parameter group {group!r} in override {text!r}")
    if name not in field_names(group) and not (group == "rsc" and name == "kp"):
        raise InputError(f"unknown parameter {key!r} in override {text!r}")
    try:
        number = float(value)
    except ValueError:
        raise InputError(f"override {key}: value {value.strip()!r} is not a number") from None
    return key, number


def apply_overrides(params: Params, overrides: Iterable[str]) -> Params:
    """Apply ``"group.field=value"`` strings in order (``rsc.kp`` sets ``kp_d`` and ``kp_q``)."""
    for text in overrides:
        key, value = parse_override(text)
        if key == "solver.decimate":
            value = int(value) if value == int(value) else value
        params = replace_field(params, key, value)
    return params


def list_scenarios() -> tuple[str, ...]:
    """Names of the built-in scenarios."""
    return BUILTIN


def _read_toml(name_or_path: str) -> tuple[str, dict]:
    if name_or_path in BUILTIN:
        text = resources.files("emt").joinpath("scenarios", f"{name_or_path}.toml").read_text()
        where = name_or_path
    else:
        path = Path(name_or_path)
        if not path.is_file():
            raise InputError(f"unknown scenario {name_or_path!r}: not a built-in "
                             f"({', '.join(BUILTIN)}) and no such file")
        text = path.read_text()
        where = str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: invalid TOML ({exc})") from None
    return where, data


def params_from_mapping(data: Mapping, where: str) -> Params:
    """Build :class:`Params` from a parsed TOML mapping (unknown keys are errors)."""
    groups = {}
    for key, table in data.items():
        if key in ("scenario", "notes"):
            continue
        if key not in GROUP_CLASSES:
            raise InputError(f"{where}: unknown table [{key}] "
                             f"(tables: {', '.join(GROUP_CLASSES)}, scenario, notes)")
        if not isinstance(table, Mapping):
            raise InputError(f"{where}: {key} must be a table")
        valid = field_names(key)
        for name, value in table.items():
            if name not in valid:
                raise InputError(f"{where}: unknown parameter {key}.{name}")
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"{where}: {key}.{name} must be a number, got {value!r}")
        kwargs = {n: (float(v) if n != "decimate" else v) for n, v in table.items()}
        groups[key] = GROUP_CLASSES[key](**kwargs)
    return Params(**groups)


def load_scenario(name_or_path: str, overrides: Iterable[str] = ()) -> Scenario:
    """Load a built-in scenario or a TOML file and apply overrides.

    Parameters
    ----------
    name_or_path : str
        ``"paper-sim"``, ``"paper-hil"`` or the path of a TOML file of the same structure.
    overrides : iterable of str
        ``"group.field=value"`` strings, applied in order.

    Raises
    ------
    InputError
        Unknown scenario, unreadable file, unknown table/field, non-numeric or
        non-physical value (the message names the parameter).
    """
    where, data = _read_toml(str(name_or_path))
    params = params_from_mapping(data, where)
    notes = data.get("notes", {})
    if not isinstance(notes, Mapping) or not all(isinstance(v, str) for v in notes.values()):
        raise InputError(f"{where}: [notes] must hold strings")
    info = data.get("scenario", {})
    name = info.get("name", where) if where in BUILTIN else where
    scenario = Scenario(name=name, params=params, notes=dict(notes),
                        description=str(info.get("description", "")))
    overrides = tuple(overrides)
    return scenario.with_overrides(overrides) if overrides else scenario
