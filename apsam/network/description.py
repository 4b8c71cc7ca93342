"""The assessment's network description: buses, R-L(-C) branches, shunts, the infinite bus,
and the buses where device scans attach (ports); its MSD impedance at the ports.

The file is TOML, SI with the unit in every key's name (the simulator's network keys,
``docs/models/networks.md``, plus ``[[port]]``)::

    [network]
    name = "two-feeders"
    f_hz = 50.0                 # fundamental, Hz
    [[bus]]
    name = "grid"
    infinite = true             # exactly one: the small-signal ground
    [[bus]]
    name = "pcc"
    v_kv = 35.0                 # optional (default 1): sets a transformer branch's ratio
    c_shunt_f = 1e-6            # optional shunt capacitance to ground, F
    g_shunt_s = 0.0             # optional shunt conductance, S
    [[branch]]
    from = "grid"
    to = "pcc"
    r_ohm = 0.1                 # on the 'to' bus's level
    l_h = 1e-3
    c_series_f = 1e-3           # optional series capacitor, F
    tap = 1.0                   # optional: ratio tap v_kv(from) / v_kv(to) on the 'from' side
    [[port]]
    name = "wt1"                # the device scan's name
    bus = "pcc"
    count = 4                   # identical units behind the one scan (optional, 1)

Contract. A branch from ``a`` to ``b`` with ratio ``n`` carries ``i = y (v_a / n - v_b)``,
``y = 1 / (R + sL + 1/(sC))``, ``i / n`` leaving ``a`` (the simulator's kernel,
``emt/farm/kernel.py``). ``Z_net`` is the nodal impedance matrix (infinite bus grounded)
between the port buses: port ``i``'s voltage per unit current injected at port ``j``; it is
``Y_net^-1`` of ``docs/models/networks.md`` (currents from the ports into the network).
Several ports may share a bus. MSD layout ``[p1+, p1-, p2+, p2-, ...]`` (the simulator's
``port_labels``): ``+`` at ``f``, ``-`` at ``f - 2 f1`` (a passive balanced network is not
frequency-coupled: ``Z_net`` is block-diagonal in the two components, as
:func:`apsam.grid.series_rlc_msd`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import tomllib

from ..errors import InputError

TWO_PI = 2.0 * np.pi

BUS_KEYS = {"name", "v_kv", "infinite", "v_pu", "c_shunt_f", "g_shunt_s"}
BRANCH_KEYS = {"from", "to", "r_ohm", "l_h", "c_series_f", "tap"}
PORT_KEYS = {"name", "bus", "count"}


@dataclasses.dataclass(frozen=True)
class Bus:
    """A bus: ``v_kv`` (line-line rms, only ratios matter), ``infinite``, shunt ``c_shunt_f``
    (F) and ``g_shunt_s`` (S) to ground."""

    name: str
    v_kv: float = 1.0
    infinite: bool = False
    c_shunt_f: float = 0.0
    g_shunt_s: float = 0.0


@dataclasses.dataclass(frozen=True)
class Branch:
    """Series R-L(-C) from ``src`` to ``dst`` (ohm, H, F or None) behind the ideal ratio
    ``ratio`` on the ``src`` side (module docstring)."""

    src: str
    dst: str
    r_ohm: float
    l_h: float
    c_series_f: float | None
    ratio: float


@dataclasses.dataclass(frozen=True)
class Port:
    """Where a device scan attaches: ``bus``, ``count`` identical units."""

    name: str
    bus: str
    count: int = 1


@dataclasses.dataclass(frozen=True)
class AssessmentNetwork:
    """A network for the n-port assessment (module docstring).

    Attributes
    ----------
    name : str
    f1_hz : float
        Fundamental, Hz.
    buses, branches, ports : tuple
    source : str
        Where it was read from (for messages).
    """

    name: str
    f1_hz: float
    buses: tuple[Bus, ...]
    branches: tuple[Branch, ...]
    ports: tuple[Port, ...]
    source: str = "<mapping>"

    @property
    def nodes(self) -> tuple[str, ...]:
        """The non-infinite buses, in file order: the nodal unknowns."""
        return tuple(b.name for b in self.buses if not b.infinite)

    @property
    def counts(self) -> tuple[int, ...]:
        return tuple(p.count for p in self.ports)

    def port_labels(self) -> tuple[str, ...]:
        """Names of the ``2p`` MSD components, ``NAME+`` (at f) and ``NAME-`` (at f - 2 f1)."""
        return tuple(f"{p.name}{s}" for p in self.ports for s in "+-")

    def nodal_admittance(self, s: np.ndarray) -> np.ndarray:
        """Nodal admittance matrix of the non-infinite buses at complex ``s`` (rad/s, one
        component), ``(n, m, m)`` S; the infinite bus is ground."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        ix = {n: i for i, n in enumerate(self.nodes)}
        y = np.zeros((s.size, len(ix), len(ix)), dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            for br in self.branches:
                z = br.r_ohm + s * br.l_h
                if br.c_series_f is not None:
                    z = z + 1.0 / (s * br.c_series_f)
                yk = 1.0 / z
                n = br.ratio
                for a, b, val in ((br.src, br.src, yk / (n * n)), (br.dst, br.dst, yk),
                                  (br.src, br.dst, -yk / n), (br.dst, br.src, -yk / n)):
                    if a in ix and b in ix:
                        y[:, ix[a], ix[b]] += val
        for bus in self.buses:
            if not bus.infinite:
                y[:, ix[bus.name], ix[bus.name]] += s * bus.c_shunt_f + bus.g_shunt_s
        return y

    def impedance_at(self, s: np.ndarray) -> np.ndarray:
        """``Z_net`` of one MSD component at complex ``s`` (rad/s): ``(n, p, p)`` ohm, the
        nodal impedance between the port buses."""
        ix = {n: i for i, n in enumerate(self.nodes)}
        cols = [ix[p.bus] for p in self.ports]
        ybus = self.nodal_admittance(s)
        rhs = np.zeros((ybus.shape[1], len(cols)), dtype=complex)
        rhs[cols, np.arange(len(cols))] = 1.0
        return np.linalg.solve(ybus, np.broadcast_to(rhs, (ybus.shape[0], *rhs.shape)))[
            :, cols, :]

    def impedance_msd_at(self, s: np.ndarray) -> np.ndarray:
        """MSD ``Z_net`` at complex stationary-frame ``s`` (rad/s), ``(n, 2p, 2p)`` ohm, laid
        out ``[p1+, p1-, ...]``: ``+`` at ``s``, ``-`` at ``s - 2 j w1``."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        p = len(self.ports)
        out = np.zeros((s.size, 2 * p, 2 * p), dtype=complex)
        out[:, 0::2, 0::2] = self.impedance_at(s)
        out[:, 1::2, 1::2] = self.impedance_at(s - 2j * TWO_PI * self.f1_hz)
        return out

    def impedance(self, freq_hz: np.ndarray) -> np.ndarray:
        """MSD ``Z_net`` at ``freq_hz`` (Hz), ``(n, 2p, 2p)`` ohm (:meth:`impedance_msd_at`)."""
        return self.impedance_msd_at(1j * TWO_PI * np.asarray(freq_hz, dtype=float))

    def describe(self) -> str:
        return (f"network {self.name!r} ({len(self.buses)} buses, {len(self.branches)} "
                f"branches, ports {', '.join(p.name for p in self.ports)})")


def _number(where: str, table: dict, key: str, default=None, *, positive=False,
            nonneg=False):
    value = table.get(key, default)
    if value is None:
        if default is None and key in table:
            raise InputError(f"{where}: {key} must be a number")
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not np.isfinite(value):
        raise InputError(f"{where}: {key} must be a finite number, got {value!r}")
    if positive and value <= 0:
        raise InputError(f"{where}: {key} must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise InputError(f"{where}: {key} must be >= 0, got {value!r}")
    return float(value)


def _tables(src: str, data: dict, name: str, keys: set[str]) -> list[dict]:
    rows = data.get(name, [])
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise InputError(f"{src}: [[{name}]] must be an array of tables")
    for k, row in enumerate(rows):
        extra = sorted(set(row) - keys)
        if extra:
            raise InputError(f"{src}: [[{name}]] #{k + 1}: unknown key {extra[0]!r} (known: "
                             f"{', '.join(sorted(keys))})")
    return rows


def _buses(src: str, data: dict) -> tuple[Bus, ...]:
    out = []
    for k, row in enumerate(_tables(src, data, "bus", BUS_KEYS)):
        where = f"{src}: [[bus]] #{k + 1}"
        name = row.get("name")
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}: name must be a non-empty string")
        if any(b.name == name for b in out):
            raise InputError(f"{where}: name {name!r} is used twice")
        inf = row.get("infinite", False)
        if not isinstance(inf, bool):
            raise InputError(f"{where}: infinite must be true or false")
        out.append(Bus(name, _number(where, row, "v_kv", 1.0, positive=True), inf,
                       _number(where, row, "c_shunt_f", 0.0, nonneg=True),
                       _number(where, row, "g_shunt_s", 0.0, nonneg=True)))
    if sum(b.infinite for b in out) != 1:
        raise InputError(f"{src}: [[bus]]: exactly one bus must have infinite = true, "
                         f"got {sum(b.infinite for b in out)}")
    return tuple(out)


def _branches(src: str, data: dict, buses: dict[str, Bus]) -> tuple[Branch, ...]:
    out = []
    for k, row in enumerate(_tables(src, data, "branch", BRANCH_KEYS)):
        where = f"{src}: [[branch]] #{k + 1}"
        ends = []
        for key in ("from", "to"):
            if row.get(key) not in buses:
                raise InputError(f"{where}: {key} = {row.get(key)!r} is not a bus (buses: "
                                 f"{', '.join(buses)})")
            ends.append(row[key])
        if ends[0] == ends[1]:
            raise InputError(f"{where}: from and to are the same bus {ends[0]!r}")
        r = _number(where, row, "r_ohm", 0.0, nonneg=True)
        ell = _number(where, row, "l_h", 0.0, nonneg=True)
        c = _number(where, row, "c_series_f", None, positive=True) \
            if "c_series_f" in row else None
        if r == 0 and ell == 0 and c is None:
            raise InputError(f"{where}: r_ohm, l_h: a branch needs r_ohm > 0, l_h > 0 or "
                             "c_series_f (a short circuit is one bus)")
        tap = _number(where, row, "tap", 1.0, positive=True)
        ratio = tap * buses[ends[0]].v_kv / buses[ends[1]].v_kv
        out.append(Branch(ends[0], ends[1], r, ell, c, ratio))
    return tuple(out)


def _ports(src: str, data: dict, buses: dict[str, Bus]) -> tuple[Port, ...]:
    out = []
    rows = _tables(src, data, "port", PORT_KEYS)
    if not rows:
        raise InputError(f"{src}: [[port]]: at least one port (name, bus) is needed")
    for k, row in enumerate(rows):
        where = f"{src}: [[port]] #{k + 1}"
        name = row.get("name")
        if not isinstance(name, str) or not name or any(p.name == name for p in out):
            raise InputError(f"{where}: name must be a non-empty string used once")
        bus = row.get("bus")
        if bus not in buses or buses[bus].infinite:
            raise InputError(f"{where}: bus = {bus!r} is not a finite bus of the network")
        count = row.get("count", 1)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise InputError(f"{where}: count must be an integer >= 1, got {count!r}")
        out.append(Port(name, bus, count))
    return tuple(out)


def _check_grounded(net: AssessmentNetwork) -> None:
    """Every bus reaches the infinite bus through branches: else Z_net does not exist."""
    reach = {b.name for b in net.buses if b.infinite}
    grew = True
    while grew:
        grew = False
        for br in net.branches:
            if (br.src in reach) != (br.dst in reach):
                reach |= {br.src, br.dst}
                grew = True
    lost = [b.name for b in net.buses if b.name not in reach]
    if lost:
        raise InputError(f"{net.source}: [[branch]]: bus {lost[0]!r} has no path to the "
                         "infinite bus")


def network_from_mapping(data: dict, source: str = "<mapping>") -> AssessmentNetwork:
    """An :class:`AssessmentNetwork` from a parsed TOML mapping (module docstring).

    Raises
    ------
    InputError
        One line naming ``source``, the table and the key.
    """
    head = data.get("network")
    if not isinstance(head, dict):
        raise InputError(f"{source}: [network]: the table (name, f_hz) is missing")
    extra = sorted(set(head) - {"name", "f_hz", "description"})
    if extra:
        raise InputError(f"{source}: [network]: unknown key {extra[0]!r}")
    f1 = _number(f"{source}: [network]", head, "f_hz", None, positive=True)
    if f1 is None:
        raise InputError(f"{source}: [network]: f_hz (the fundamental, Hz) is missing")
    unknown = sorted(set(data) - {"network", "bus", "branch", "port", "notes"})
    if unknown:
        raise InputError(f"{source}: unknown table [{unknown[0]}]")
    buses = _buses(source, data)
    by_name = {b.name: b for b in buses}
    net = AssessmentNetwork(str(head.get("name", Path(source).stem)), f1, buses,
                            _branches(source, data, by_name), _ports(source, data, by_name),
                            source)
    _check_grounded(net)
    return net


def load_network(path) -> AssessmentNetwork:
    """Read a network description file (module docstring).

    Raises
    ------
    InputError
        Unreadable or invalid TOML, or a bad table or key (one line, naming the file).
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"{path}: cannot read the network file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    return network_from_mapping(data, str(path))
