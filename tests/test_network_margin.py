"""Stability margins on networks (``apsam margin --network``, :mod:`apsam.network.margin`).

Independent references:

* the whole farm's eigenvalues (:func:`emt.farm.linear.eigen`, the kernel's Jacobian) with
  its series capacitor changed and the operating point solved again at every value: the
  compensation boundary of ``wind-farm-aggregated``;
* the zeros of D from the whole's real dq state matrix (``tests/test_network_assess.py``'s
  ``_exact_zeros``: no MSD, no nodal solve) for the units online of a port.

The scans are exact (the devices' linearisations), so what is tested is the margin's own
search: the boundary within 1e-4 of the compensation level (measured 2e-7: the devices are
fixed as scanned while the whole re-solves its operating point, and the fits' rounding),
the locus within 1e-6 1/s of the exact zeros (measured ~1e-9).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from apsam.errors import InputError
from apsam.network.description import network_from_mapping
from apsam.network.margin import network_family, network_margin
from apsam.synthetic import devices as sy

sys.path.insert(0, str(Path(__file__).parent))
from test_network_assess import F1, _devices, _exact_zeros, _mapping
from test_network_cli import _run, _toml

W1 = 2 * np.pi * F1


@functools.cache
def _farm():
    """wind-farm-aggregated: its assessment network and exact scans on the farm plan."""
    from apsam.app.farm_assessment import assessment_network, exact_device_scans, farm_plan
    from emt.farm.description import load_network
    from emt.farm.equilibrium import operating_point
    from emt.farm.packing import pack_network

    net = load_network("wind-farm-aggregated")
    fp = pack_network(net)
    op = operating_point(fp)
    f = np.array(farm_plan(50.0).freq_hz, dtype=float)
    return net, assessment_network(fp), exact_device_scans(fp, op, f)


def _whole_sigma(net, k: float) -> float:
    """The whole farm's largest eigenvalue real part with the line compensated at ``k``."""
    from emt.farm.equilibrium import operating_point
    from emt.farm.linear import eigen
    from emt.farm.packing import pack_network

    br = net.branches[0]
    c = 1.0 / (k * W1 * W1 * br.l_h)
    rows = (dataclasses.replace(br, c_series_f=c), *net.branches[1:])
    fp = pack_network(dataclasses.replace(net, branches=rows))
    op = operating_point(fp)
    return float(np.max(eigen(fp, op.x0, op.pdev).eigenvalues.real))


def test_compensation_boundary_of_the_farm_is_the_whole_eigenvalues():
    from scipy.optimize import brentq

    net, anet, scans = _farm()
    fam = network_family(anet, "k")
    assert fam.operating == pytest.approx(1.0 / (W1 * W1 * net.branches[0].l_h
                                                 * net.branches[0].c_series_f))
    m = network_margin(scans, anet, "k", 0.0, 0.08, points=9)
    assert m.resolved.all() and list(m.rhp[:5]) == [0] * 5 and list(m.rhp[-2:]) == [2, 2]
    (b,) = m.boundaries
    assert (b.rhp_below, b.rhp_above, b.method) == (0, 2, "critical pole")
    truth = brentq(lambda k: _whole_sigma(net, k), 0.04, 0.06, xtol=1e-8)
    assert abs(b.value - truth) <= 1e-4, (b.value, truth)
    assert b.uncertainty is not None and b.slope > 0
    out = m.to_json()
    assert out["parameter"] == "k" and out["operating"]["boundary"] == pytest.approx(b.value)
    assert len(out["locus"]["p"]) == 9


def test_units_online_locus_is_the_exact_zeros():
    """Two devices (seed-type, tests/test_network_assess.py seed 5) on R-L feeders, the units
    online at port d0 from 1 to 4: at each count the critical pole is the rightmost exact
    zero of the whole with that count."""
    devs = _devices(np.random.default_rng(5), 2)
    m0 = _mapping(2)
    f = sy.sweep_frequencies(1.0, F1, None)
    scans = [sy.admittance_response(d, f, F1) for d in devs]
    m = network_margin(scans, network_from_mapping(m0), "d0.count", 1, 4, points=4)
    assert list(m.p) == [1, 2, 3, 4] and m.unit == "units"
    for n, re, im, ok in zip(m.p, m.real, m.imag, m.resolved, strict=True):
        assert ok
        mm = dict(m0, port=[dict(m0["port"][0], count=int(n)), m0["port"][1]])
        z = _exact_zeros(mm, devs)
        near = z[np.argmin(np.abs(z - complex(re, im)))]
        assert abs(near.real - re) <= 1e-6 and abs(near.imag - im) <= 1e-6, (n, near, re, im)
        assert abs(re - z[0].real) <= 1e-6  # the rightmost


def _cli_case(tmp_path) -> list:
    """The two-device network's TOML and exact scans in files: the margin's arguments."""
    from apsam.formats.native import write_response

    (tmp_path / "net.toml").write_text(_toml(_mapping(2)))
    devs = _devices(np.random.default_rng(5), 2)
    f = sy.sweep_frequencies(1.0, F1, None)
    args = ["margin", "--network", tmp_path / "net.toml"]
    for k, d in enumerate(devs):
        path = tmp_path / f"d{k}.csv"
        write_response(sy.admittance_response(d, f, F1), path, overwrite=True)
        args += ["--device", f"d{k}={path}"]
    return args


def test_cli_network_margin(tmp_path):
    rc, out, err = _run([*_cli_case(tmp_path), "--vary", "d0.count=1:3", "--json"])
    assert rc == 0, err
    res = json.loads(out)
    assert res["parameter"] == "d0.count" and res["locus"]["p"] == [1.0, 2.0, 3.0]
    assert all(res["locus"]["resolved"]) and res["network_file"] == str(tmp_path / "net.toml")
    rc, text, err = _run([*_cli_case(tmp_path), "--vary", "d0.count=1:3"])
    assert rc == 0 and "network 'test'" in text, err


@pytest.mark.parametrize("vary, says", [
    ("k=0:0.5", "--vary k: the network needs exactly one series-compensated branch"),
    ("count=1:3", "--vary count: the network has 2 ports; name one: PORT.count"),
    ("dx.count=1:3", "--vary dx.count: no port 'dx'"),
    ("d0.count=1:2.5", "--vary d0.count: a count takes whole numbers"),
    ("r=0:1", "--vary r: with --network the parameter is k, count or PORT.count"),
])
def test_cli_network_margin_bad_input_is_one_line_exit_2(tmp_path, vary, says):
    rc, _, err = _run([*_cli_case(tmp_path), "--vary", vary])
    assert rc == 2 and err.count("\n") == 1 and says in err, err
    rc, _, err = _run([*_cli_case(tmp_path), "--vary", "k=0:1", "--r", "1"])
    assert rc == 2 and "--network takes no --r" in err, err
    with pytest.raises(InputError, match="--points must be >= 3"):
        network_margin([], network_from_mapping(_mapping(2)), "k", 0, 1, points=2)
