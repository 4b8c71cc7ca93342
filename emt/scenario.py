"""Scenarios: a named parameter set of one device (built-in TOML or any TOML file) plus
overrides.

A scenario file has an optional ``[scenario]`` table (``name``, ``description`` and
``device``, the ``kind`` of a device in ``emt/devices``; ``"dfig"`` when absent), one
table per parameter group of that device (the DFIG's: ``[machine]``, ``[rsc]``, ``[gsc]``,
``[dclink]``, ``[pll]``, ``[grid]``, ``[operating]``, ``[solver]``) and a ``[notes]`` table
of strings that document each assumption (printed by ``apsam linearize``). Missing fields
take the device's defaults. Overrides are strings ``"group.field=value"``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from . import parameters, seam
from .errors import InputError


def builtin_scenarios() -> tuple[str, ...]:
    """Names of the built-in scenarios (the TOML files in ``emt/scenarios/``)."""
    files = resources.files("emt").joinpath("scenarios").iterdir()
    return tuple(sorted(f.name[:-5] for f in files if f.name.endswith(".toml")))


#: Built-in scenarios (files in emt/scenarios/).
BUILTIN = builtin_scenarios()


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
    kind : str
        Device kind (:func:`emt.seam.device_modules`).
    background : tuple of (float, float, float)
        A distorted grid (the file's optional ``[background]`` table): ``(frequency Hz,
        magnitude pu of rated voltage, phase deg)`` tones on the source of the sweep's
        runs, frequencies signed in the stationary frame (:func:`parse_background`).
    """

    name: str
    params: Any
    notes: Mapping[str, str] = dataclasses.field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    description: str = ""
    kind: str = seam.DEFAULT_KIND
    background: tuple[tuple[float, float, float], ...] = ()

    @property
    def device(self) -> seam.Device:
        """The device model behind the seam."""
        return seam.device(self.kind)

    def with_overrides(self, overrides: Iterable[str]) -> Scenario:
        """A copy with more ``"group.field=value"`` overrides applied."""
        overrides = tuple(overrides)
        params = apply_overrides(self.params, overrides, self.device.aliases)
        return dataclasses.replace(self, params=params,
                                   overrides=self.overrides + overrides)

    def meta(self) -> dict:
        """JSON-ready provenance (for file metadata)."""
        out = {"scenario": self.name, "overrides": list(self.overrides)}
        if self.kind != seam.DEFAULT_KIND:
            out["device"] = self.kind
        return out


def parse_override(text: str, params_type: type | None = None,
                   aliases: Mapping = {}) -> tuple[str, float]:
    """``"group.field=value"`` -> ``("group.field", value)``.

    ``params_type`` (a device's parameter dataclass; default the DFIG's) checks the key.

    Raises
    ------
    InputError
        Malformed text, unknown group or field, or a value that is not a number.
    """
    key, sep, value = str(text).partition("=")
    key = key.strip()
    if not sep or "." not in key:
        raise InputError(f"override {text!r} must look like group.field=value")
    if params_type is None:
        dfig = seam.device(seam.DEFAULT_KIND)
        params_type, aliases = dfig.params_type, dfig.aliases
    try:
        parameters.resolve_key(params_type, key, aliases)
    except InputError as exc:
        raise InputError(f"{exc} in override {text!r}") from None
    try:
        number = float(value)
    except ValueError:
        raise InputError(f"override {key}: value {value.strip()!r} is not a number") from None
    return key, number


def apply_overrides(params, overrides: Iterable[str], aliases: Mapping = {}):
    """Apply ``"group.field=value"`` strings in order (an alias such as the DFIG's
    ``rsc.kp`` sets several fields)."""
    for text in overrides:
        key, value = parse_override(text, type(params), aliases)
        params = parameters.replace_field(params, key, value, aliases)
    return params


def list_scenarios() -> tuple[str, ...]:
    """Names of the built-in scenarios."""
    return BUILTIN


#: What a single-device command says of a network scenario (:mod:`emt.farm`).
_NETWORK_ONLY = ("{} is a network scenario (several devices on a network): apsam linearize, "
                 "simulate, sweep (--device, --network-at) and validate take it; this command "
                 "needs a single-device scenario")


def _read_toml(name_or_path: str) -> tuple[str, dict]:
    if name_or_path in BUILTIN:
        text = resources.files("emt").joinpath("scenarios", f"{name_or_path}.toml").read_text()
        where = name_or_path
    else:
        from .farm.description import builtin_networks

        if name_or_path in builtin_networks():
            raise InputError(_NETWORK_ONLY.format(name_or_path))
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
    if isinstance(data.get("scenario"), Mapping) and "network" in data["scenario"]:
        raise InputError(_NETWORK_ONLY.format(where))
    return where, data


def load_scenario(name_or_path: str, overrides: Iterable[str] = ()) -> Scenario:
    """Load a built-in scenario or a TOML file and apply overrides.

    Parameters
    ----------
    name_or_path : str
        A built-in name (:data:`BUILTIN`) or the path of a TOML file of the same structure.
    overrides : iterable of str
        ``"group.field=value"`` strings, applied in order.

    Raises
    ------
    InputError
        Unknown scenario, unreadable file, unknown table/field, non-numeric or
        non-physical value (the message names the parameter).
    """
    where, data = _read_toml(str(name_or_path))
    info = data.get("scenario", {})
    if not isinstance(info, Mapping):
        raise InputError(f"{where}: [scenario] must be a table")
    kind = str(info.get("device", seam.DEFAULT_KIND))
    try:
        device = seam.device(kind)
    except InputError as exc:
        raise InputError(f"{where}: [scenario] device: {exc}") from None
    params = parameters.params_from_mapping(device.params_type, data, where,
                                            skip=("scenario", "notes", "background"))
    notes = data.get("notes", {})
    if not isinstance(notes, Mapping) or not all(isinstance(v, str) for v in notes.values()):
        raise InputError(f"{where}: [notes] must hold strings")
    name = info.get("name", where) if where in BUILTIN else where
    background = (parse_background(data["background"], where, _f1_of(device, params))
                  if "background" in data else ())
    scenario = Scenario(name=name, params=params, notes=dict(notes),
                        description=str(info.get("description", "")), kind=kind,
                        background=background)
    overrides = tuple(overrides)
    return scenario.with_overrides(overrides) if overrides else scenario


def _f1_of(device, params) -> float:
    return float(device.rig_info(params).f1_hz)


def parse_background(table, where: str, f1_hz: float) -> tuple[tuple[float, float, float],
                                                                ...]:
    """The ``[background]`` table of a scenario file as ``(Hz, pu, deg)`` tones.

    ``harmonics = [[order, magnitude_pu, phase_deg], ...]``: order ``h`` at ``h f1``,
    with the sequence of a balanced distortion (``h = 3k + 1`` positive, ``3k + 2``
    negative, so the 5th is at ``-5 f1`` and the 7th at ``+7 f1``; ``3k`` is zero-sequence,
    absent from the space vector, refused); ``tones = [[hz, magnitude_pu, phase_deg],
    ...]``: any (inter)harmonic at a signed stationary-frame frequency.

    Raises
    ------
    InputError
        Unknown key, malformed entry, a zero-sequence order, a magnitude outside [0, 0.2].
    """
    if not isinstance(table, Mapping):
        raise InputError(f"{where}: [background] must be a table")
    out = []
    for key, rows in table.items():
        if key not in ("harmonics", "tones"):
            raise InputError(f"{where}: unknown key background.{key} (harmonics, tones)")
        if not isinstance(rows, list):
            raise InputError(f"{where}: background.{key} must be a list of [x, pu, deg]")
        for row in rows:
            if (not isinstance(row, list) or len(row) != 3
                    or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                               for x in row)):
                raise InputError(f"{where}: background.{key} entry {row!r} must be "
                                 "[number, magnitude pu, phase deg]")
            x, mag, ph = (float(v) for v in row)
            if not 0 <= mag <= 0.2:
                raise InputError(f"{where}: background magnitude {mag} pu not in [0, 0.2]")
            if key == "harmonics":
                h = int(x)
                if h != x or h < 2 or h % 3 == 0:
                    raise InputError(f"{where}: background harmonic order {x} must be an "
                                     "integer >= 2 and not a multiple of 3 (zero sequence)")
                x = h * f1_hz if h % 3 == 1 else -h * f1_hz
            out.append((x, mag, ph))
    return tuple(out)
