"""``apsam study`` on a network scenario: one device entry's terminal sweep, assessed on the
network seen from its terminal, against the eigenvalues of the whole.

A point is the network scenario with the point's overrides (:func:`apply_overrides`, key
syntax in :data:`KEY_SYNTAX`), solved; the chosen entry alone at its terminal operating point
(:func:`emt.farm.terminal.device_at_terminal`: the scenario ``apsam sweep --scenario NETWORK
--device NAME`` sweeps, so a study point's sweep is that command's); and as its grid the
network seen from that terminal (:class:`NetworkGrid`: :func:`emt.farm.network_port.
network_ports` for the one entry, exact, the other devices inside it). With ``truth`` the
eigenvalues of the whole (:func:`emt.farm.linear.eigen`).

Contract: the assessment's ``D = det(I + Z_grid Y_unit)`` with ``Z_grid = count Z_net`` in
the device's own frame has the zeros of ``det(I + Z_net count Y_unit)``, i.e. the eigenvalues
of the whole (``docs/models/networks.md``) unless a pole of ``Z_net`` cancels one; the
verdict is checked against them, never assumed.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from apsam.errors import InputError

#: What ``--grid-param`` / ``--set`` keys reach on a network scenario (docs/tutorial.md).
KEY_SYNTAX = ("device.NAME.count (units in parallel, integer), device.NAME.GROUP.FIELD (the "
              "entry's scenario value, wind.speed_m_s included), bus.NAME.FIELD "
              "(v_kv, c_shunt_f, g_shunt_s, v_pu), branch.FROM:TO.FIELD (r_ohm, l_h, "
              "c_series_f, tap)")
BUS_FIELDS = ("v_kv", "c_shunt_f", "g_shunt_s", "v_pu")
BRANCH_FIELDS = ("r_ohm", "l_h", "c_series_f", "tap")
#: |Re| (1/s) below which a pole of Z_net (a zero of Y_net) counts as on the jw-axis: the
#: eigen-solver's rounding on the reduced network's ~170 states is ~1e-9 of its 2e4 rad/s
#: spread; 1e-6 is far above it and far below any damping the assessment resolves.
AXIS_TOL = 1e-6


def _target(data: dict, key: str):
    """``(table, field path, kind)`` that override ``key`` sets in the parsed network;
    InputError (one line, naming the key and the syntax) when it reaches nothing."""
    kind, _, rest = key.partition(".")
    bad = f"--grid-param/--set {key!r}: not a key of this network ({KEY_SYNTAX})"
    if kind == "device":
        for t in data.get("device", []):
            name = str(t.get("name", ""))
            if rest.startswith(name + "."):
                field = rest[len(name) + 1:]
                if field == "count":
                    return t, ("count",), "count"
                if field.count(".") == 1:
                    return t, ("set", *field.split(".")), "set"
        names = ", ".join(str(t.get("name")) for t in data.get("device", []))
        raise InputError(f"{bad}; devices: {names}")
    if kind == "bus":
        for t in data.get("bus", []):
            name = str(t.get("name", ""))
            if rest.startswith(name + ".") and rest[len(name) + 1:] in BUS_FIELDS:
                return t, (rest[len(name) + 1:],), "number"
        raise InputError(f"{bad}; buses: "
                         + ", ".join(str(t.get("name")) for t in data.get("bus", [])))
    if kind == "branch":
        ends, _, field = rest.rpartition(".")
        hits = [t for t in data.get("branch", [])
                if f"{t.get('from')}:{t.get('to')}" == ends]
        if len(hits) == 1 and field in BRANCH_FIELDS:
            return hits[0], (field,), "number"
        if len(hits) > 1:
            raise InputError(f"--grid-param/--set {key!r}: {len(hits)} branches {ends}; "
                             "a parallel branch cannot be named")
        raise InputError(f"{bad}; branches: " + ", ".join(
            f"{t.get('from')}:{t.get('to')}" for t in data.get("branch", [])))
    raise InputError(bad)


def apply_overrides(scenario: str, overrides: Sequence[str]):
    """The :class:`emt.farm.description.Network` of ``scenario`` with ``overrides``
    (``KEY=value``, :data:`KEY_SYNTAX`) applied to its file's values, in order.

    Raises
    ------
    InputError
        For a key that reaches nothing (one line naming it), a count that is not a positive
        integer, or a value the network's own checks refuse.
    """
    from emt.farm.description import network_from_mapping, read_network_mapping

    data, where = read_network_mapping(scenario)
    data = copy.deepcopy(data)
    for item in overrides:
        key, _, text = str(item).partition("=")
        table, path, kind = _target(data, key.strip())
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"{key}={text}: the value must be a number") from None
        if kind == "count":
            if not (value.is_integer() and value >= 1):
                raise InputError(f"{key}: count must be a positive integer, got {text}")
            value = int(value)
        for p in path[:-1]:
            table = table.setdefault(p, {})
        table[path[-1]] = value
    return network_from_mapping(data, where + (" with overrides" if overrides else ""))


def check_study(scenario: str, device: str | None, overrides: Sequence[str],
                axes: Sequence[tuple[str, Sequence[str]]]) -> str:
    """Refuse, before any point runs (one line, :class:`InputError`), a key that reaches
    nothing, a value the network refuses, a device setting its scenario does not have, or a
    ``device`` not in the network; returns the device's scenario kind (e.g. ``"dfig"``)."""
    import emt

    if not device:
        names = ", ".join(d.name for d in apply_overrides(scenario, ()).devices)
        raise InputError(f"--scenario {scenario} is a network scenario: name one of its "
                         f"devices with --device NAME (devices: {names})")
    for key, values in axes:
        for v in values:
            apply_overrides(scenario, [*overrides, f"{key}={v}"])
    net = apply_overrides(scenario, [*overrides, *(f"{k}={v[0]}" for k, v in axes)])
    names = [d.name for d in net.devices]
    if device not in names:
        raise InputError(f"network {net.name!r} has no device {device!r} (devices: "
                         f"{', '.join(names)})")
    for entry in net.devices:
        # the entry's scenario checks its own group.field names (wind is the network's)
        try:
            emt.load_scenario(entry.scenario, list(entry.overrides))
        except emt.InputError as exc:
            raise InputError(f"device.{entry.name}: {exc}") from None
    return emt.load_scenario(net.devices[names.index(device)].scenario).kind


@dataclasses.dataclass(frozen=True)
class NetworkGrid:
    """The grid one unit of a network's device entry sees: ``count Z_net`` in the device's
    own dq frame (``Z_net``: :class:`emt.farm.network_port.NetworkPorts` of that one port).

    ``count`` units in parallel share the terminal: ``det(I + Z_net count Y_unit) =
    det(I + (count Z_net) Y_unit)``. The sweep measures in the frame of the device's own
    scenario, rotated by ``-rotation_rad`` from the network's
    (:func:`emt.farm.terminal.msd_to_network_frame`). Exact at any complex ``s``.
    """

    ports: object
    rotation_rad: float
    count: int
    device: str
    network: str

    def _rotated(self, y_net: np.ndarray) -> np.ndarray:
        from emt.farm.terminal import msd_to_network_frame

        return self.count * msd_to_network_frame(np.linalg.inv(y_net), -self.rotation_rad)

    def impedance(self, freq_hz, f1_hz: float) -> np.ndarray:
        """MSD impedance at ``freq_hz`` (Hz), ``(n, 2, 2)``, ohm."""
        return self._rotated(self.ports.admittance(np.atleast_1d(freq_hz)))

    def impedance_at(self, s, f1_hz: float) -> np.ndarray:
        """MSD impedance at complex stationary-frame ``s`` (rad/s), ``(n, 2, 2)``, ohm."""
        return self._rotated(self.ports.admittance_at(np.atleast_1d(s)))

    def poles(self) -> np.ndarray:
        """Poles of ``Z_net`` (zeros of ``Y_net = C (sI - A)^-1 B``), dq frame, 1/s: the
        finite generalised eigenvalues of the Rosenbrock pencil."""
        import scipy.linalg

        a, b, c = self.ports.a, self.ports.b, self.ports.c
        n, m = a.shape[0], b.shape[1]
        big = np.block([[a, b], [c, np.zeros((m, m))]])
        e = np.zeros_like(big)
        e[:n, :n] = np.eye(n)
        z = scipy.linalg.eigvals(big, e)
        return z[np.isfinite(z)]

    def axis_poles_hz(self, f1_hz: float) -> tuple[float, ...]:
        """Stationary frequencies (Hz) of the poles of ``Z_net`` on the jw-axis."""
        z = self.poles()
        on = z[np.abs(z.real) < AXIS_TOL]
        return tuple(sorted(float(q.imag / (2 * math.pi) + f1_hz) for q in on))

    def describe(self) -> str:
        return (f"network {self.network} seen from {self.device} (x{self.count}), exact "
                f"linearisation, {self.ports.a.shape[0]} states")


def network_truth(e) -> dict:
    """The eigenvalues of the whole (:class:`emt.farm.linear.FarmEigen`, dq) in the form of
    :func:`apsam.app.study._truth`."""
    lam = e.eigenvalues
    crit = lam[int(np.argmax(lam.real))]
    osc = [z for z in lam if z.imag > 1e-6 * abs(z)]
    return {"stable": bool(np.all(lam.real < 0)), "sigma": float(crit.real),
            "osc_sigma": None if not osc else float(max(z.real for z in osc)),
            "omega_dq": float(abs(crit.imag)),
            # every oscillatory mode (the nearest to the estimate is compared): a network
            # has many more than a device alone
            "oscillatory": [[float(z.real), float(z.imag)] for z in osc]}


def network_point(scenario: str, overrides: Sequence[str], settings: dict):
    """``(rig, grid, truth or None, provenance, outside or None)`` of one network study
    point: the network with ``overrides``, solved; ``settings["device"]``'s entry alone at its
    terminal (its rig: the scenario ``apsam sweep --device`` sweeps); the network seen from
    it; ``outside`` says why the criterion does not apply (an unstable ``Z_net``)."""
    from emt.farm.equilibrium import operating_point
    from emt.farm.linear import eigen
    from emt.farm.network_port import network_ports
    from emt.farm.packing import pack_network
    from emt.farm.terminal import device_at_terminal, device_index
    from sweep.rig import as_rig

    fp = pack_network(apply_overrides(scenario, overrides))
    op = operating_point(fp)
    k = device_index(fp, settings["device"])
    dev = device_at_terminal(fp, op, k)
    grid = NetworkGrid(network_ports(fp, op, [k]), dev.rotation_rad, dev.count, dev.name,
                       fp.network.name)
    truth = network_truth(eigen(fp, op.x0, op.pdev)) if settings.get("truth") else None
    z = grid.poles()
    zr = z[np.argmax(z.real)]
    prov = {**dev.meta(fp.network.name), "device_scenario": dev.source,
            "device_overrides": list(dev.overrides),
            "grid_rightmost_pole": [float(zr.real), float(abs(zr.imag))]}
    outside = None
    if zr.real >= AXIS_TOL:
        # a pole of Z_net in the RHP: the network without this entry is unstable. D's
        # winding then counts the whole's RHP eigenvalues minus these poles, a count the
        # criterion does not take: no verdict (never guessed), and no sweep to pay for
        outside = (f"the network seen from {dev.name} (without it) is unstable: Z_net has a "
                   f"pole at {zr.real:.4g} +- j{abs(zr.imag):.4g} 1/s (dq), outside the "
                   "criterion's assumption of a stable grid")
    return as_rig(dev.source, dev.overrides), grid, truth, prov, outside
