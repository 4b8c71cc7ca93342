"""The network seen from device terminals (emt.farm.network_port, ``apsam sweep
--network-at``).

References, each independent of the code under test:

* nodal analysis of the passive network (every device taken out), written here from the
  network file's R, L, C values and the devices' unit-transformer parameters, in the MSD
  (``diag(y(s), y(s - 2 j w1))`` per element, the design's convention 4) and Kron-reduced to
  the ports: no state space, no kernel;
* the eigenvalues of the whole network's linearisation (:func:`emt.farm.linear.eigen`)
  against the zeros of ``det(I + Z_net Y_dev)`` with each port device's own terminal
  linearisation (:func:`emt.farm.linear.terminal_state_space`, not the reduced network).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from apsam.synthetic.devices import admittance_msd_at
from emt.farm import linear
from emt.farm.network_port import network_ports, port_indices
from emt.farm.report import solve_network

W1 = 2 * np.pi * 50.0


@functools.cache
def _farm(name: str = "wind-farm"):
    return solve_network(name)


def _kron(ports, p: complex) -> np.ndarray:
    """Port admittance (m, m) of the passive network, every device out, at Laplace ``p``
    (stationary, rad/s): nodal matrix of buses + port terminals, infinite bus grounded."""
    from emt.devices.dfig.packing import network_rlc

    fp, _, _ = _farm()
    net = fp.network
    nodes = [b.name for b in net.buses if not b.infinite] + [f"t:{k}" for k in ports]
    ix = {n: i for i, n in enumerate(nodes)}
    y = np.zeros((len(nodes), len(nodes)), dtype=complex)

    def branch(a, b, z, n):       # ideal ratio n on the a side, z on the b side
        for (u, v, val) in ((a, a, 1 / (n * n * z)), (b, b, 1 / z), (a, b, -1 / (n * z)),
                            (b, a, -1 / (n * z))):
            if u in ix and v in ix:
                y[ix[u], ix[v]] += val

    for br in net.branches:
        z = br.r_ohm + p * br.l_h + (1 / (p * br.c_series_f) if br.c_series_f else 0)
        vf = next(b.v_kv for b in net.buses if b.name == br.src)
        vt = next(b.v_kv for b in net.buses if b.name == br.dst)
        branch(br.src, br.dst, z, br.tap * vf / vt)
    for b in net.buses:
        if not b.infinite:
            y[ix[b.name], ix[b.name]] += p * b.c_shunt_f + b.g_shunt_s
    for k in ports:
        u, entry = fp.units[k], net.devices[k]
        r, ell, _ = network_rlc(u.scenario.params)
        vb = next(b.v_kv for b in net.buses if b.name == entry.bus)
        branch(entry.bus, f"t:{k}", (r + p * ell) / entry.count,
               vb * 1e3 / u.scenario.params.machine.v_rated_v)
    m = len(ports)
    pp, ii = slice(len(nodes) - m, None), slice(0, len(nodes) - m)
    return y[pp, pp] - y[pp, ii] @ np.linalg.solve(y[ii, ii], y[ii, pp])


def test_passive_network_matches_nodal_analysis():
    """Every device out (the three feeder buses named): Y_net equals the nodal analysis in
    the MSD, block-diagonal per component, to 1e-10 of ||Y|| (both exact; the nodal solve's
    rounding at the line's series resonance is the largest term, measured 3e-15)."""
    fp, op, _ = _farm()
    ports = port_indices(fp, ["feeder-a", "feeder-b", "feeder-c"])
    assert ports == list(range(10))
    net = network_ports(fp, op, ports)
    f = np.array([-987.3, -310.0, -40.1, 3.3, 17.0, 44.9, 57.2, 96.5, 160.0, 640.0])
    y = net.admittance(f)
    worst = 0.0
    for n, fk in enumerate(f):
        p = 2j * np.pi * fk
        ref = np.zeros((20, 20), dtype=complex)
        ref[0::2, 0::2] = _kron(ports, p)
        ref[1::2, 1::2] = _kron(ports, p - 2j * W1)
        worst = max(worst, np.abs(y[n] - ref).max() / np.linalg.norm(ref, 2))
    assert worst < 1e-10, worst
    # the impedance is its inverse (what the CLI writes)
    assert np.allclose(net.impedance(f[:1])[0] @ y[0], np.eye(20), atol=1e-9)


def _closure(fp, op, net, ports, s: complex) -> float:
    """``sigma_min / sigma_max`` of ``I + Z_net Y_dev`` at stationary ``s`` (0 at a zero)."""
    ydev = np.zeros((2 * len(ports),) * 2, dtype=complex)
    for j, k in enumerate(ports):
        ss = linear.terminal_state_space(fp, op, k)
        ydev[2 * j:2 * j + 2, 2 * j:2 * j + 2] = (
            fp.units[k].count * admittance_msd_at(ss, np.array([s]), 50.0)[0])
    zn = np.linalg.inv(net.admittance_at(np.array([s]))[0])
    sv = np.linalg.svd(np.eye(ydev.shape[0]) + zn @ ydev, compute_uv=False)
    return sv[-1] / sv[0]


@pytest.mark.parametrize("names", [["wt08"], ["feeder-c", "wt01"], ["wt01", "wt05"]])
def test_closed_loop_zeros_are_the_whole_networks_eigenvalues(names):
    """Every eigenvalue of the whole below 2 kHz (dq) is a zero of det(I + Z_net Y_dev):
    ``sigma_min/sigma_max < 1e-8`` at it (measured at most 1.2e-10: the eigenvalues' own
    rounding), in both MSD places ``lambda + j w1`` and ``conj(lambda) + j w1``; except where
    it may cancel, i.e. lies within 1e-4 relative of an eigenvalue of the reduced network or
    of a port device alone (identical units' difference modes, which the ports cannot see,
    and the near-copies of those clusters: there the ratio is only as small as the distance,
    measured 9e-9 at 1e-5). At least 30 of the 108 are checked (measured 30, 48, 32). The
    critical mode's zero is sharp: 1 1/s off it the ratio is above 1e-2 (measured 0.27-0.78)."""
    fp, op, e = _farm()
    ports = port_indices(fp, names)
    net = network_ports(fp, op, ports)
    cancel = np.concatenate([np.linalg.eigvals(net.a)] + [
        np.linalg.eigvals(linear.terminal_state_space(fp, op, k).a) for k in ports])
    checked = 0
    for lam in e.eigenvalues:
        if lam.imag < 0 or abs(lam) > 2 * np.pi * 2000:
            continue
        if np.min(np.abs(cancel - lam)) < 1e-4 * abs(lam):
            continue
        for s in (lam + 1j * W1, np.conj(lam) + 1j * W1):
            assert _closure(fp, op, net, ports, s) < 1e-8, (lam, s)
        checked += 1
    assert checked >= 30, checked
    crit = e.eigenvalues[e.critical_oscillatory()]
    assert _closure(fp, op, net, ports, crit + 1j * W1) < 1e-8
    assert _closure(fp, op, net, ports, crit + 1j * W1 + 1.0) > 1e-2


def test_port_names_and_bad_input():
    """A bus names every device at it; a name that is neither is one line with the lists."""
    from emt.errors import InputError

    fp, _, _ = _farm()
    assert port_indices(fp, ["feeder-c"]) == [7, 8, 9]
    assert port_indices(fp, ["wt09", "feeder-c", "wt01"]) == [0, 7, 8, 9]
    with pytest.raises(InputError, match="'hv' is neither a device") as exc:
        port_indices(fp, ["hv"])
    assert "\n" not in str(exc.value)


def test_cli_network_at_writes_multiport_and_native(tmp_path):
    """``apsam sweep --network-at ... --exact``: several ports -> the multi-port CSV (read
    back equal to the exact impedance to the CSV's 17 digits), one port -> the native 2x2
    impedance file; frequencies where Y_net is unbounded (0, 100 Hz: ports joined by the unit
    transformers' loss-free inductance) are left out and listed. (Without ``--exact`` the
    response is measured: ``tests/test_farm_network_measured.py``.)"""
    from apsam.app.cli.dispatch import main
    from apsam.formats.native import read_response
    from emt.farm.multiport_io import read_multiport_csv

    fp, op, _ = _farm()
    out = tmp_path / "net.csv"
    assert main(["sweep", "--scenario", "wind-farm", "--network-at", "feeder-c,wt01",
                 "--exact", "--freqs", "0,8,56,100,-300", "--quiet", "--out", str(out)]) == 0
    f, z, meta = read_multiport_csv(out)
    assert meta["ports"] == ["wt01", "wt08", "wt09", "wt10"] and meta["kind"] == "impedance"
    assert meta["left_out_hz"] == [0.0, 100.0] and list(f) == [-300.0, 8.0, 56.0]
    assert meta["source"].startswith("exact")
    ref = network_ports(fp, op, [0, 7, 8, 9]).impedance(f)
    assert np.abs(z - ref).max() <= 1e-14 * np.abs(ref).max()
    one = tmp_path / "one.csv"
    assert main(["sweep", "--scenario", "wind-farm", "--network-at", "wt08", "--exact",
                 "--freqs", "8,56", "--quiet", "--out", str(one)]) == 0
    r = read_response(one)
    assert r.kind == "impedance" and r.meta["ports"] == ["wt08"]
    assert np.allclose(r.matrix, network_ports(fp, op, [7]).impedance(r.freq_hz), rtol=1e-13,
                       atol=0)


@pytest.mark.parametrize("argv, message", [
    (["--scenario", "paper-sim", "--network-at", "wt01"], "applies to a network scenario"),
    (["--scenario", "wind-farm", "--network-at", "grid"], "neither a device nor a bus"),
    (["--scenario", "wind-farm", "--network-at", "wt01", "--device", "wt01"], "--device"),
    (["--scenario", "wind-farm", "--network-at", "wt01", "--noise", "0.01"], "--noise"),
    (["--scenario", "wind-farm", "--network-at", "wt01,wt02", "--out", "y.npz"], ".csv only"),
    (["--scenario", "wind-farm", "--network-at", "wt01", "--exact", "--noise", "0.01"],
     "--noise"),
    (["--scenario", "wind-farm", "--network-at", "wt01", "--executor", "dask"], "--executor"),
    (["--scenario", "wind-farm", "--device", "wt01", "--exact"], "--exact applies with"),
    (["--scenario", "paper-sim", "--exact"], "--exact applies with"),
])
def test_cli_network_at_bad_input_is_one_line(argv, message, tmp_path, capsys, monkeypatch):
    from apsam.app.cli.dispatch import main

    monkeypatch.chdir(tmp_path)
    out = [] if "--out" in argv else ["--out", "y.csv"]
    assert main(["sweep", *argv, "--freqs", "8", *out]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err
    assert not list(tmp_path.iterdir())


def test_closed_loop_with_units_in_parallel():
    """An entry of ``count = 3`` units as a port (its branch R/3, L/3 in the reduced network,
    its admittance 3 Y): the critical eigenvalue of that network is still a zero of
    det(I + Z_net Y_dev), ratio < 1e-8 (measured 4e-13), and 1 1/s off it > 1e-2."""
    import dataclasses

    from emt.farm.description import load_network
    from emt.farm.equilibrium import operating_point
    from emt.farm.packing import pack_network

    net0 = load_network("wind-farm")
    devs = list(net0.devices)
    devs[7] = dataclasses.replace(devs[7], count=3)
    fp = pack_network(dataclasses.replace(net0, devices=tuple(devs)))
    op = operating_point(fp)
    e = linear.eigen(fp, op.x0, op.pdev)
    net = network_ports(fp, op, [0, 7])
    assert net.counts == (1, 3)
    crit = e.eigenvalues[e.critical_oscillatory()]
    assert _closure(fp, op, net, [0, 7], crit + 1j * W1) < 1e-8
    assert _closure(fp, op, net, [0, 7], crit + 1j * W1 + 1.0) > 1e-2
