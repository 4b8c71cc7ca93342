"""The network seen from device terminals, measured (sweep.multiport, ``apsam sweep
--network-at`` without ``--exact``) against its exact linearisation.

Reference: :meth:`emt.farm.network_port.NetworkPorts.admittance`, independent of the
measurement (no time-domain run, no FFT); it is itself checked against a nodal analysis of
the passive network and the whole network's eigenvalues in
``tests/test_farm_network_port.py``.

Tolerance, 1e-3 of ``||Y_net||_2`` per frequency: what the single-device sweep's accuracy
leaves at 0.01 pu tones (third-order products of the tones land on measured bins at about
amplitude^2 = 1e-4 of the response; the injection transient left after the 3 s settling of
the devices' scenarios; RK4's error at 40 steps per period of the highest tone, about
(2 pi / 40)^4 / 120 = 5e-6), with a margin. Measured 6e-6 (passive, every device out) and
5e-6 (one port, nine DFIGs running) at most. A sign, port-order or frame error is O(1).
RK4's error is amplified by the quality factor at the passive network's sharp resonances
(sigma = -4.5 1/s at 670.8 Hz, Q ~ 430): 1.8e-3 at 670 Hz with the 35.7 us step of a plan
ending at 700 Hz (40 points per cycle); the reduced network's step for the plan
(:func:`emt.farm.network_port.mode_step`) keeps it at its target, 2.5e-4
(:func:`test_step_resolves_the_resonance_in_the_plan`). The other tests' plan keeps away from
the resonances (its step, 50 us, is the rule's too).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from emt.farm.network_port import network_ports, port_indices
from emt.farm.report import solve_network

TOL = 1e-3
#: Direct (56, 77 Hz), mirrored (8, 33 Hz: measured at 92 and 67 Hz) and far (-300 Hz)
#: frequencies, one multitone group; 100 Hz is left out (unbounded for several ports).
FREQS = "-300,8,33,56,77"


@functools.cache
def _farm():
    return solve_network("wind-farm")


def _errors(y_meas, y_ref) -> np.ndarray:
    return np.array([np.linalg.norm(a - b, 2) / np.linalg.norm(b, 2)
                     for a, b in zip(y_meas, y_ref, strict=True)])


def test_passive_network_measured_from_every_device(tmp_path):
    """Every device entry a port (the three feeder buses): the reduced network is passive;
    ``apsam sweep --network-at`` measures its 20x20 MSD impedance (20 runs: 2 per port for
    the one tone group), 100 Hz left out and listed; Y = Z^-1 equals the exact one to TOL.
    At least one cross-port block is a large part of ||Y|| (so the port order and the
    columns of the injections are checked, not only the diagonal; measured 0.11-0.15)."""
    from apsam.app.cli.dispatch import main
    from emt.farm.multiport_io import read_multiport_csv

    fp, op, _ = _farm()
    out = tmp_path / "net.csv"
    assert main(["sweep", "--scenario", "wind-farm", "--network-at",
                 "feeder-a,feeder-b,feeder-c", "--freqs", FREQS + ",100", "--quiet",
                 "--out", str(out)]) == 0
    f, z, meta = read_multiport_csv(out)
    assert meta["source"].startswith("virtual multi-port sweep")
    assert meta["left_out_hz"] == [100.0] and list(f) == [-300.0, 8.0, 33.0, 56.0, 77.0]
    assert meta["runs"]["n_runs"] == 20 and meta["injections_per_frequency"] == 20
    ks = port_indices(fp, ["feeder-a", "feeder-b", "feeder-c"])
    y_ref = network_ports(fp, op, ks).admittance(f)
    y = np.linalg.inv(z)
    err = _errors(y, y_ref)
    assert err.max() < TOL, err
    cross = max(np.linalg.norm(yk[0:2, 2:4], 2) / np.linalg.norm(yk, 2) for yk in y_ref)
    assert cross > 0.1, cross


def test_one_port_measured_with_the_other_devices_running(tmp_path):
    """One port (wt08), the nine other DFIGs running inside the reduced network: the
    measured 2x2 impedance (the native file, the default of ``--network-at``) inverted
    equals the exact Y_net to TOL. The devices' dynamics are in it: with the other nine
    held at fixed voltages instead (wt08's diagonal block of the every-device-out Y_net)
    the response differs by more than 10 % of ||Y|| somewhere in the plan (measured
    0.19-0.82)."""
    from apsam.app.cli.dispatch import main
    from apsam.formats.native import read_response

    fp, op, _ = _farm()
    out = tmp_path / "one.csv"
    assert main(["sweep", "--scenario", "wind-farm", "--network-at", "wt08", "--freqs",
                 FREQS, "--quiet", "--out", str(out)]) == 0
    r = read_response(out)
    assert r.kind == "impedance" and r.meta["ports"] == ["wt08"]
    assert r.meta["source"].startswith("virtual multi-port sweep")
    y = np.linalg.inv(r.matrix)
    y_ref = network_ports(fp, op, [7]).admittance(r.freq_hz)
    err = _errors(y, y_ref)
    assert err.max() < TOL, err
    held = network_ports(fp, op, list(range(10))).admittance(r.freq_hz)[:, 14:16, 14:16]
    assert _errors(held, y_ref).max() > 0.1


def test_mirror_of_a_multiport_is_per_port():
    """``mirror_multiport`` swaps each port's two components and conjugates (P conj(Y) P
    per port pair): twice is the identity, and one port is ``sweep.result.mirror_pair``."""
    from sweep.multiport import mirror_multiport
    from sweep.result import mirror_pair

    rng = np.random.default_rng(1)
    y = rng.standard_normal((3, 6, 6)) + 1j * rng.standard_normal((3, 6, 6))
    assert np.array_equal(mirror_multiport(mirror_multiport(y)), y)
    assert np.array_equal(mirror_multiport(y[:, :2, :2]), mirror_pair(y[:, :2, :2]))
    assert mirror_multiport(y)[0, 0, 2] == np.conj(y[0, 1, 3])


def test_tones_only_on_fixed_voltage_buses():
    """A tone row naming a bus whose voltage is a state, or no bus, is refused."""
    from emt.farm.simulation import simulate

    fp, op, _ = _farm()
    with pytest.raises(ValueError, match="state"):
        simulate(fp, op, 1e-4, tones=np.array([[1.0, 60.0, 1.0, 0.0]]))
    with pytest.raises(ValueError, match="no bus"):
        simulate(fp, op, 1e-4, tones=np.array([[99.0, 60.0, 1.0, 0.0]]))


def test_step_resolves_the_resonance_in_the_plan():
    """Every device out (passive, the 670.8 Hz resonance: sigma = -4.5 1/s, Q 434), plan
    600:700:10 Hz (one tone group, 20 runs; about 5 s of CPU): the step the reduced network
    takes for the plan (21.7 us) is well below the plan's own 35.7 us (40 points per cycle
    of 700 Hz; at that step the error at 670 Hz is 1.8e-3 of ||Y||, above TOL), and the
    measured Y_net equals the exact one to TOL at every frequency, 670 Hz included. The
    error at 670 Hz is RK4's on the resonant mode: within 30 % of :func:`rk4_mode_error`'s
    prediction at the step taken (measured 2.51e-4, predicted 2.50e-4; the others' errors,
    about 1e-5, and the injection transient's are a few % of it), so the rule's derivation
    is checked, not only its outcome. The same plan without the rule's bound (only the
    devices' 50 us and RK4's stability) would take 35.7 us."""
    from emt.farm.network_port import STEP_ERROR_TARGET, reduced_network, rk4_mode_error
    from sweep.multiport import measure_network
    from sweep.plan import explicit_plan

    fp, op, _ = _farm()
    ks = port_indices(fp, ["feeder-a", "feeder-b", "feeder-c"])
    plan = explicit_plan("600:700:10", 50)
    red = reduced_network(fp, op, ks, freq_hz=plan.freq_hz)
    assert reduced_network(fp, op, ks).dt_max_s == pytest.approx(50e-6)
    assert red.dt_max_s < 0.7 / (40 * 700)
    res = measure_network(red, plan)
    dt = res.meta["runs"]["dt_s"]["max"]
    assert dt <= red.dt_max_s
    err = _errors(res.matrix, network_ports(fp, op, ks).admittance(plan.freq_hz))
    assert err.max() < TOL, err
    k = list(plan.freq_hz).index(670.0)
    w = 2 * np.pi * (670.0 - 50.0)
    predicted = float(np.max(rk4_mode_error(red.eigenvalues, [w, -w], dt)))
    assert 0.5 * STEP_ERROR_TARGET < predicted <= STEP_ERROR_TARGET
    assert abs(err[k] / predicted - 1) < 0.3, (err[k], predicted)
