"""Parameter declarations shared by every device: fields with a unit, a meaning and a
source, validated on construction, grouped into one frozen dataclass per device.

A device's parameters are a frozen dataclass (``params_type``) whose fields are groups
(frozen dataclasses of numbers declared with :func:`param`). Overrides and scenario files
address a number as ``group.field``; the functions here work on any such dataclass.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

from .errors import InputError

#: Validation rules of :func:`param`.
CHECKS = ("positive", "nonneg", "any", "int_pos")


def param(default, unit: str, doc: str, source: str = "assumption", check: str = "positive"):
    """A dataclass field with ``unit``/``doc``/``source`` metadata and a validation rule.

    ``check`` is one of "positive" (> 0), "nonneg" (>= 0), "any" (finite) or "int_pos";
    ``source`` is a seed table label (e.g. "seed tab_2"), a file's section, or "assumption"
    (the reason then stands in the scenario file's ``[notes]``).
    """
    if check not in CHECKS:
        raise ValueError(f"check must be one of {CHECKS}, got {check!r}")
    return dataclasses.field(default=default, metadata={"unit": unit, "doc": doc,
                                                          "source": source, "check": check})


def validate(obj, group: str) -> None:
    """Check every field of a group against its rule (call from ``__post_init__``).

    Raises
    ------
    InputError
        Naming the field as ``group.field``.
    """
    for fld in dataclasses.fields(obj):
        value = getattr(obj, fld.name)
        check = fld.metadata.get("check", "any")
        name = f"{group}.{fld.name}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise InputError(f"{name} must be finite, got {value!r}")
        if check == "positive" and value <= 0:
            raise InputError(f"{name} must be > 0 {fld.metadata['unit']}, got {value!r}")
        if check == "nonneg" and value < 0:
            raise InputError(f"{name} must be >= 0 {fld.metadata['unit']}, got {value!r}")
        if check == "int_pos" and (value < 1 or int(value) != value):
            raise InputError(f"{name} must be a positive integer, got {value!r}")


def group_classes(params_type: type) -> dict[str, type]:
    """``{group name: group dataclass}`` of a device's parameter dataclass."""
    return {f.name: f.default_factory for f in dataclasses.fields(params_type)}


def field_names(group_cls: type) -> tuple[str, ...]:
    """Field names of a group."""
    return tuple(f.name for f in dataclasses.fields(group_cls))


def resolve_key(params_type: type, key: str,
                aliases: Mapping[tuple[str, str], tuple[str, ...]] = {}
                ) -> tuple[str, tuple[str, ...]]:
    """``"group.field"`` (or an alias) -> ``(group, field names it sets)``.

    Raises
    ------
    InputError
        Unknown group or field (the message lists the valid ones).
    """
    groups = group_classes(params_type)
    group, _, name = str(key).strip().partition(".")
    if group not in groups:
        raise InputError(f"unknown parameter group {group!r} in {key!r} "
                         f"(groups: {', '.join(groups)})")
    names = aliases.get((group, name), (name,))
    valid = field_names(groups[group])
    for n in names:
        if n not in valid:
            raise InputError(f"unknown parameter {key!r} (fields of {group}: "
                             f"{', '.join(valid)})")
    return group, tuple(names)


def replace_field(params, key: str, value: float,
                  aliases: Mapping[tuple[str, str], tuple[str, ...]] = {}):
    """A copy of ``params`` with ``group.field`` (or an alias) set; the group re-validates.

    Raises
    ------
    InputError
        Unknown group or field, or a value the group's validation rejects.
    """
    group, names = resolve_key(type(params), key, aliases)
    old = getattr(params, group)
    if all(f.metadata.get("check") == "int_pos" for f in dataclasses.fields(old)
           if f.name in names) and float(value) == int(value):
        value = int(value)
    new = dataclasses.replace(old, **{n: value for n in names})
    return dataclasses.replace(params, **{group: new})


def describe_fields(params) -> list[dict]:
    """Every field as ``{"key", "value", "unit", "doc", "source"}`` (for reports)."""
    rows = []
    for group in group_classes(type(params)):
        obj = getattr(params, group)
        for fld in dataclasses.fields(obj):
            rows.append({"key": f"{group}.{fld.name}", "value": getattr(obj, fld.name),
                         "unit": fld.metadata["unit"], "doc": fld.metadata["doc"],
                         "source": fld.metadata["source"]})
    return rows


def params_from_mapping(params_type: type, data: Mapping, where: str,
                        skip: tuple[str, ...] = ("scenario", "notes")):
    """Build a device's parameters from a parsed TOML mapping (unknown keys are errors).

    Raises
    ------
    InputError
        Unknown table or parameter, a non-numeric or non-physical value (naming the file
        and ``group.field``).
    """
    groups_cls = group_classes(params_type)
    groups = {}
    for key, table in data.items():
        if key in skip:
            continue
        if key not in groups_cls:
            raise InputError(f"{where}: unknown table [{key}] "
                             f"(tables: {', '.join(groups_cls)}, {', '.join(skip)})")
        if not isinstance(table, Mapping):
            raise InputError(f"{where}: {key} must be a table")
        fields = {f.name: f for f in dataclasses.fields(groups_cls[key])}
        kwargs = {}
        for name, value in table.items():
            if name not in fields:
                raise InputError(f"{where}: unknown parameter {key}.{name}")
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InputError(f"{where}: {key}.{name} must be a number, got {value!r}")
            is_int = fields[name].metadata.get("check") == "int_pos"
            kwargs[name] = value if is_int else float(value)
        try:
            groups[key] = groups_cls[key](**kwargs)
        except InputError as exc:
            raise InputError(f"{where}: {exc}") from None
    return params_type(**groups)
