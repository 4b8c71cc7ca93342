"""A small farm assessed from its devices' admittances and its network
(:mod:`apsam.app.farm_assessment`), against the eigenvalues of the whole.

References, each independent of the code under test:

* the eigenvalues of the whole (:func:`emt.farm.linear.eigen`: the kernel's exact Jacobian,
  no MSD, no Z_net, no determinant);
* the simulator's own Z_net at the device terminals (:func:`emt.farm.network_port.
  network_ports`, its own linearisation of the network with the devices taken out).

The devices' admittances are the exact linearisations at their terminals
(:func:`emt.farm.linear.terminal_state_space`), not sweeps: cheap, and what the rig measures
to 1e-4 (``tests/test_farm_terminal.py``); but for the last test, the farm study of the
aggregated farm from its own sweep (``apsam study --scenario wind-farm-aggregated``; the
detailed farm's, ten sweeps, is in the closing note and ``docs/network.md``).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from apsam.app.farm_assessment import (
    OMEGA_TOL,
    SIGMA_TOL,
    assessment_network,
    compare,
    exact_device_scans,
)
from apsam.network import assess_network


#: Plan of these tests: 2 Hz over [-1000, 1000] Hz and 0.1 Hz within 2 Hz of 0, f1, 2 f1,
#: where the turbines' slow modes (-2.1 1/s at f1, -4 to -10 1/s pairs 0.3-1 Hz from 0,
#: f1 and 2 f1) lie; measured resolved on every case here.
def _plan() -> np.ndarray:
    from sweep.plan import make_plan, parse_freqs

    freqs = set(parse_freqs("-1000:1000:2"))
    for c in (0.0, 50.0, 100.0):
        freqs |= set(parse_freqs(f"{c - 2:g}:{c + 2:g}:1/10"))
    return np.array(make_plan(sorted(freqs), 50, "test").freq_hz, dtype=float)


def _mapping(devices, c_factor=1.0):
    """wind-farm's line, park transformer and two of its feeders, the line and transformer
    scaled to 3 turbines (x 10/3 ohm and H, the series C / (10/3)) so its sub-synchronous
    mode stays near the axis; ``c_factor`` scales the series C (0.5: more compensation,
    the mode unstable). ``devices``: ``(name, bus, wind m/s, count)``."""
    k = 10.0 / 3.0
    return {"scenario": {"network": "small-farm", "f_hz": 50.0},
            "bus": [{"name": "grid", "v_kv": 110.0, "infinite": True},
                    {"name": "hv", "v_kv": 110.0, "c_shunt_f": 0.1e-6},
                    {"name": "hub", "v_kv": 35.0, "c_shunt_f": 1.0e-6},
                    {"name": "fa", "v_kv": 35.0, "c_shunt_f": 1.0e-6},
                    {"name": "fb", "v_kv": 35.0, "c_shunt_f": 1.0e-6}],
            "branch": [{"from": "grid", "to": "hv", "r_ohm": 15.8 * k, "l_h": 1.01 * k,
                        "c_series_f": 600e-6 / k * c_factor},
                       {"from": "hv", "to": "hub", "r_ohm": 0.049 * k, "l_h": 0.0156 * k},
                       {"from": "hub", "to": "fa", "r_ohm": 1.0, "l_h": 4e-3},
                       {"from": "hub", "to": "fb", "r_ohm": 1.0, "l_h": 4e-3}],
            "device": [{"name": n, "bus": b, "scenario": "paper-hil", "count": c,
                        "set": {"grid": {"r_line_ohm": 0.0, "l_line_h": 0.0, "cs": 0.0},
                                "wind": {"speed_m_s": w}}} for n, b, w, c in devices]}


@functools.cache
def _case(devices, c_factor=1.0):
    """``(fp, op, eigen, assessment network, assessment, compare dict)``."""
    from emt.farm.description import network_from_mapping
    from emt.farm.equilibrium import operating_point
    from emt.farm.linear import eigen
    from emt.farm.packing import pack_network

    fp = pack_network(network_from_mapping(_mapping(devices, c_factor), "small-farm"))
    op = operating_point(fp)
    e = eigen(fp, op.x0, op.pdev)
    net = assessment_network(fp)
    a = assess_network(exact_device_scans(fp, op, _plan()), net)
    return fp, op, e, net, a, compare(a, net, e)


TWO = (("w1", "fa", 11.0, 1), ("w2", "fb", 7.0, 1))
THREE = (("u1", "fa", 9.0, 1), ("u2", "fa", 9.0, 1), ("u3", "fa", 9.0, 1))
ONE_X3 = (("u", "fa", 9.0, 3),)


@pytest.mark.parametrize("c_factor, rhp", [(1.0, 0), (0.5, 2)])
def test_two_turbines_count_and_pole_are_the_whole_eigenvalues(c_factor, rhp):
    """Two turbines (11 and 7 m/s) on two feeders: resolved (the minimum: an unresolved
    answer checks nothing), the count that of the whole's RHP eigenvalues (0 stable; 2 with
    the series C halved: the sub-synchronous pair in the MSD), and the critical pole within
    the issue's 0.01 1/s, 0.2 rad/s of the whole's rightmost eigenvalue, which here is the
    oscillatory sub-synchronous mode (measured ~1e-9: exact admittances, the rest is the
    fit's rounding); the shares sum to 1."""
    a, r = _case(TWO, c_factor)[4:]
    assert a.resolved, a.notes
    assert r["eigen_rhp"] == rhp and a.rhp_zeros == rhp
    assert r["verdict"] == ("stable" if rhp == 0 else "unstable")
    lam = np.array(r["eigenvalue_dq"])
    assert abs(lam[1]) > 200.0, lam            # the sub-synchronous mode (~4.5-5.5 Hz)
    assert r["d_sigma"] <= SIGMA_TOL and r["d_omega"] <= OMEGA_TOL, r
    sub = r["subsynchronous"]
    assert sub["within_tolerance"] and sub["eigenvalue_dq"] == r["eigenvalue_dq"]
    assert abs(sum(a.shares.values()) - 1.0) < 1e-9


def test_identical_units_equal_one_entry_with_count():
    """Three identical turbines at one bus vs one entry with count 3: the whole's critical
    sub-synchronous eigenvalue equal to 1e-3 1/s (the issue's bound; measured ~1e-12: the
    units' common mode is the aggregate's exactly, their differential modes are extra) and
    the assessment's sub-synchronous pole of each within 0.01 1/s, 0.2 rad/s of it, both
    resolved; the aggregate's Z_net is one port with count 3."""
    net3, a3, r3 = _case(THREE)[3:]
    net1, a1, r1 = _case(ONE_X3)[3:]
    assert a3.resolved and a1.resolved and a3.rhp_zeros == a1.rhp_zeros == 0
    assert net1.counts == (3,) and net3.counts == (1, 1, 1)
    l3, l1 = np.array(r3["subsynchronous"]["eigenvalue_dq"]), np.array(
        r1["subsynchronous"]["eigenvalue_dq"])
    assert abs(l3[0] - l1[0]) <= 1e-3 and abs(l3[1] - l1[1]) <= 1e-3, (l3, l1)
    for r in (r3, r1):
        assert r["subsynchronous"]["within_tolerance"], r["subsynchronous"]
    p3, p1 = r3["subsynchronous"]["pole"], r1["subsynchronous"]["pole"]
    assert abs(p3["real"] - p1["real"]) <= 1e-3 and abs(p3["imag"] - p1["imag"]) <= 1e-3
    # the detailed farm's rightmost eigenvalue is a differential mode the aggregate lacks:
    # its critical pole still matches its own whole (a check that can fail on the detailed)
    assert r3["within_tolerance"] and r1["within_tolerance"]


def test_assessment_network_is_the_simulators_z_net_with_counts():
    """assessment_network with a count of 3 (R / 3, L / 3 behind the entry's bus) and two
    ports: Z_net equals emt.farm.network_port.network_ports' to 1e-9 of ||Z|| per
    frequency (both exact; off 0 and 100 Hz, the series capacitor's poles)."""
    from emt.farm.description import network_from_mapping
    from emt.farm.equilibrium import operating_point
    from emt.farm.network_port import network_ports
    from emt.farm.packing import pack_network

    devs = (("u", "fa", 9.0, 3), ("w2", "fb", 7.0, 1))
    fp = pack_network(network_from_mapping(_mapping(devs), "small-farm"))
    op = operating_point(fp)
    net = assessment_network(fp)
    ref = network_ports(fp, op, [0, 1])
    assert net.port_labels() == ref.port_labels() and net.counts == (3, 1)
    f = np.array([-987.3, -40.1, 3.3, 17.0, 44.9, 57.2, 96.5, 640.0])
    z, zr = net.impedance(f), ref.impedance(f)
    worst = max(np.abs(z[k] - zr[k]).max() / np.linalg.norm(zr[k], 2) for k in range(f.size))
    assert worst < 1e-9, worst


def test_aggregation_figure_draws_the_given_data():
    """plot_aggregation_error: on a given ax it returns that ax's figure and draws the
    data as given (no computing: the plotted sigma are the input's)."""
    from matplotlib.figure import Figure

    from apsam.plots.aggregation import plot_aggregation_error

    data = {"spread_m_s": [0.0, 1.0], "detailed": {"sigma": [-3.0, -3.2], "omega": [283.5, 283.4]},
            "aggregate": {"sigma": [-3.0, -3.1], "omega": [283.5, 283.3]}}
    ax = Figure().add_subplot()
    assert plot_aggregation_error(data, ax) is ax.figure
    assert [list(line.get_ydata()) for line in ax.get_lines()[:2]] == [[-3.0, -3.2],
                                                                       [-3.0, -3.1]]
    assert len(plot_aggregation_error(data).axes) == 2


def test_the_aggregated_farm_from_its_own_sweep_is_the_whole_eigenvalues(tmp_path, capsys):
    """``apsam study --scenario wind-farm-aggregated`` (the farm study): its turbine swept
    by the rig at its terminal as a campaign would (amplitude chosen by the linearity check,
    the default checks' per-point bars), assessed on the network with those bars, against
    the whole's eigenvalues (independent: the kernel's Jacobian). Resolved (the minimum: an
    unresolved answer checks nothing), stable as the eigenvalues say, the critical pole (the
    turbine's real dq mode at f1, -2.10 1/s, f1 itself not in the plan) and the
    sub-synchronous mode within the issue's 0.01 1/s and 0.2 rad/s (measured 7.8e-3 / 6e-14
    and 4.8e-6 / 4.8e-7), each error within 3 of the pole's own stated uncertainty (the bars
    say how far the pole can be trusted). A second run into the same directory is refused."""
    import json

    from apsam.app.cli import main

    out = tmp_path / "farm"
    assert main(["study", "--scenario", "wind-farm-aggregated", "--workers", "1", "--quiet",
                 "--out", str(out)]) == 0
    assert "wind-farm-aggregated   stable" in capsys.readouterr().out
    (r,) = json.loads((out / "farm.json").read_text())
    assert (out / "farm.txt").read_text().startswith("network")
    assert r["source"] == "terminal sweeps (rig)"
    assert r["resolved"] and r["verdict"] == "stable" and r["rhp_zeros"] == 0, r["warnings"]
    assert r["eigen_rhp"] == 0
    assert r["d_sigma"] <= SIGMA_TOL and r["d_omega"] <= OMEGA_TOL, r
    assert r["d_sigma"] <= 3 * r["critical_pole"]["sigma_unc"], r["critical_pole"]
    sub = r["subsynchronous"]
    assert sub["within_tolerance"], sub
    assert sub["d_sigma"] <= 3 * sub["pole"]["sigma_unc"], sub
    assert main(["study", "--scenario", "wind-farm-aggregated", "--out", str(out)]) == 2
    assert "holds a farm study" in capsys.readouterr().err
