"""A network description: buses, series branches, devices at buses (a network scenario file).

A network scenario is a TOML file (every number in SI with its unit in the key's name, its
source in ``[notes]``): ``[scenario]`` (``network``, ``description``, ``f_hz``, the
fundamental every device must share); one ``[[bus]]`` per bus (``name``, ``v_kv`` line-line
rms; the single infinite bus ``infinite = true`` with ``v_pu``, every other bus
``c_shunt_f`` > 0 and optionally ``g_shunt_s``); one ``[[branch]]`` per series R-L(-C)
(``from``, ``to``, ``r_ohm`` and ``l_h`` on the 'to' bus's level, optional ``c_series_f``
and off-nominal ``tap``: a transformer is a branch between two levels); one ``[[device]]``
per device entry (``name``, ``bus``, ``scenario``, ``count`` identical units in parallel
sharing one state set, ``set`` overrides of that scenario, where ``wind.speed_m_s`` sets
the DFIG's operating point by MPPT, :mod:`emt.devices.dfig.wind`). A device attaches through
its own scenario's ``[grid]`` branch, the bus voltage referred to its side by
``v_rated / v_kv(bus)``. :func:`load_network` reads a built-in name or a file into a
:class:`Network`.

The annotated file layout, and why every bus but the infinite one needs a shunt capacitance:
``docs/models/networks.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from emt.errors import InputError


@dataclasses.dataclass(frozen=True)
class Bus:
    """A bus: nominal voltage, shunt elements; or the infinite bus (fixed voltage).

    Attributes: ``name``; ``v_kv`` nominal line-line rms, kV; ``c_shunt_f``, F;
    ``g_shunt_s``, S; ``infinite``; ``v_pu``, pu of ``v_kv`` (infinite bus only).
    """

    name: str
    v_kv: float
    c_shunt_f: float = 0.0
    g_shunt_s: float = 0.0
    infinite: bool = False
    v_pu: float = 1.0

    @property
    def v_peak(self) -> float:
        """Nominal space-vector peak (peak phase) voltage, V."""
        return self.v_kv * 1e3 * math.sqrt(2.0 / 3.0)


@dataclasses.dataclass(frozen=True)
class Branch:
    """Series R-L(-C) from bus ``src`` to bus ``dst`` (SI on the ``dst`` level), behind an
    ideal ratio ``tap * v_kv(src) / v_kv(dst)`` on the ``src`` side."""

    src: str
    dst: str
    r_ohm: float
    l_h: float
    c_series_f: float = 0.0
    tap: float = 1.0


@dataclasses.dataclass(frozen=True)
class DeviceEntry:
    """``count`` identical devices of ``scenario`` with ``overrides`` at bus ``bus``."""

    name: str
    bus: str
    scenario: str
    count: int = 1
    overrides: tuple[str, ...] = ()
    wind_m_s: float | None = None


@dataclasses.dataclass(frozen=True)
class Network:
    """A network scenario: buses, branches, devices, notes."""

    name: str
    f_hz: float
    buses: tuple[Bus, ...]
    branches: tuple[Branch, ...]
    devices: tuple[DeviceEntry, ...]
    description: str = ""
    notes: Mapping[str, str] = dataclasses.field(default_factory=dict)

    def bus_index(self, name: str) -> int:
        return [b.name for b in self.buses].index(name)


def builtin_networks() -> tuple[str, ...]:
    """Names of the built-in network scenarios (``emt/farm/scenarios/*.toml``)."""
    files = resources.files("emt.farm").joinpath("scenarios").iterdir()
    return tuple(sorted(f.name[:-5] for f in files if f.name.endswith(".toml")))


def is_network_file(name_or_path: str) -> bool:
    """True for a built-in network name or a TOML file whose ``[scenario]`` has ``network``."""
    if name_or_path in builtin_networks():
        return True
    path = Path(name_or_path)
    if not (path.suffix == ".toml" and path.is_file()):
        return False
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
        return False
    return isinstance(data.get("scenario"), Mapping) and "network" in data["scenario"]


def _number(where: str, table: Mapping, key: str, default=None, *, positive=False,
            nonneg=False) -> float:
    if key not in table:
        if default is None:
            raise InputError(f"{where}: missing {key}")
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: {key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"{where}: {key} must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise InputError(f"{where}: {key} must be >= 0, got {value!r}")
    return float(value)


def _known(where: str, table: Mapping, keys: tuple[str, ...]) -> None:
    bad = [k for k in table if k not in keys]
    if bad:
        raise InputError(f"{where}: unknown key {bad[0]!r} (keys: {', '.join(keys)})")


def _bus(where: str, t: Mapping) -> Bus:
    _known(where, t, ("name", "v_kv", "c_shunt_f", "g_shunt_s", "infinite", "v_pu"))
    name = str(t.get("name", ""))
    if not name:
        raise InputError(f"{where}: missing name")
    infinite = t.get("infinite", False)
    if not isinstance(infinite, bool):
        raise InputError(f"{where}: infinite must be true or false")
    c = _number(where, t, "c_shunt_f", 0.0, nonneg=True)
    if not infinite and c <= 0:
        raise InputError(f"{where}: bus {name!r} needs c_shunt_f > 0 F (its voltage is a "
                         "state; only the infinite bus has none)")
    return Bus(name=name, v_kv=_number(where, t, "v_kv", positive=True), c_shunt_f=c,
               g_shunt_s=_number(where, t, "g_shunt_s", 0.0, nonneg=True), infinite=infinite,
               v_pu=_number(where, t, "v_pu", 1.0, positive=True))


def _branch(where: str, t: Mapping, names: set) -> Branch:
    _known(where, t, ("from", "to", "r_ohm", "l_h", "c_series_f", "tap"))
    src, dst = str(t.get("from", "")), str(t.get("to", ""))
    for end in (src, dst):
        if end not in names:
            raise InputError(f"{where}: unknown bus {end!r} (buses: {', '.join(sorted(names))})")
    if src == dst:
        raise InputError(f"{where}: from and to are the same bus {src!r}")
    return Branch(src=src, dst=dst, r_ohm=_number(where, t, "r_ohm", nonneg=True),
                  l_h=_number(where, t, "l_h", positive=True),
                  c_series_f=_number(where, t, "c_series_f", 0.0, nonneg=True),
                  tap=_number(where, t, "tap", 1.0, positive=True))


def _flatten(where: str, table: Mapping, prefix: str = "") -> dict:
    out = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(where, value, f"{name}."))
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"{where}: set {name} must be a number, got {value!r}")
        else:
            out[name] = float(value)
    return out


def _device(where: str, t: Mapping, names: set, k: int) -> DeviceEntry:
    _known(where, t, ("name", "bus", "scenario", "count", "set"))
    bus = str(t.get("bus", ""))
    if bus not in names:
        raise InputError(f"{where}: unknown bus {bus!r} (buses: {', '.join(sorted(names))})")
    count = t.get("count", 1)
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise InputError(f"{where}: count must be a positive integer, got {count!r}")
    sets = t.get("set", {})
    if not isinstance(sets, Mapping):
        raise InputError(f"{where}: set must be a table of group.field = number")
    flat = _flatten(where, sets)
    wind = flat.pop("wind.speed_m_s", None)
    return DeviceEntry(name=str(t.get("name", f"device{k + 1}")), bus=bus,
                       scenario=str(t.get("scenario", "")) or "paper-sim", count=count,
                       overrides=tuple(f"{key}={val!r}" for key, val in flat.items()),
                       wind_m_s=wind)


def _tables(data: Mapping, key: str, where: str) -> list:
    rows = data.get(key, [])
    if not isinstance(rows, list) or not all(isinstance(r, Mapping) for r in rows):
        raise InputError(f"{where}: [[{key}]] must be an array of tables")
    return rows


def network_from_mapping(data: Mapping, where: str) -> Network:
    """Build a :class:`Network` from a parsed network TOML (``docs/models/networks.md``)."""
    _known(where, data, ("scenario", "bus", "branch", "device", "notes"))
    info = data.get("scenario", {})
    if not isinstance(info, Mapping) or "network" not in info:
        raise InputError(f"{where}: [scenario] needs network = \"name\"")
    buses = tuple(_bus(f"{where}: [[bus]] {k + 1}", t)
                  for k, t in enumerate(_tables(data, "bus", where)))
    names = {b.name for b in buses}
    if len(names) != len(buses):
        raise InputError(f"{where}: two buses share a name")
    if sum(b.infinite for b in buses) != 1:
        raise InputError(f"{where}: exactly one bus must have infinite = true")
    branches = tuple(_branch(f"{where}: [[branch]] {k + 1}", t, names)
                     for k, t in enumerate(_tables(data, "branch", where)))
    devices = tuple(_device(f"{where}: [[device]] {k + 1}", t, names, k)
                    for k, t in enumerate(_tables(data, "device", where)))
    if not devices:
        raise InputError(f"{where}: no [[device]]")
    if len({d.name for d in devices}) != len(devices):
        raise InputError(f"{where}: two devices share a name")
    notes = data.get("notes", {})
    if not isinstance(notes, Mapping) or not all(isinstance(v, str) for v in notes.values()):
        raise InputError(f"{where}: [notes] must hold strings")
    return Network(name=str(info["network"]),
                   f_hz=_number(f"{where}: [scenario]", info, "f_hz", 50.0, positive=True),
                   buses=buses, branches=branches, devices=devices,
                   description=str(info.get("description", "")), notes=dict(notes))


def load_network(name_or_path: str) -> Network:
    """Load a built-in network scenario (:func:`builtin_networks`) or a network TOML file."""
    return network_from_mapping(*read_network_mapping(name_or_path))


def read_network_mapping(name_or_path: str) -> tuple[dict, str]:
    """The parsed TOML of a built-in network scenario or a network file, and where it came
    from (the name for errors): what :func:`network_from_mapping` builds from, kept as a
    mapping for callers that override values first."""
    name = str(name_or_path)
    if name in builtin_networks():
        text = resources.files("emt.farm").joinpath("scenarios", f"{name}.toml").read_text()
        where = name
    else:
        path = Path(name)
        if not path.is_file():
            raise InputError(f"unknown network scenario {name!r}: not a built-in "
                             f"({', '.join(builtin_networks())}) and no such file")
        text, where = path.read_text(), str(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where}: invalid TOML ({exc})") from None
    return data, where
