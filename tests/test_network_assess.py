"""APSAM on n ports (apsam.network): the description's Z_net, the n-port D, the assessment.

References, each independent of the code under test:

* ``Z_net`` of the simulator's wind-farm network with every device a port
  (:func:`emt.farm.network_port.network_ports`: the exact linearisation of the kernel, dq);
* the zeros of D: eigenvalues of the whole's real dq state matrix, written here from the
  network's R, L, C and the devices' (A, B, C, D) with the rotating frame's ``w1 J`` terms
  (:func:`_exact_zeros`; no MSD, no pencil, no nodal solve), shifted by ``j w1``;
* the single-port determinant (:func:`apsam.determinant.determinant_from_matrices`);
* Sylvester's identity ``det(I + Z 1 1^T (x) Y) = det(I + Z N Y)`` for units at one bus.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from apsam.determinant import determinant_from_matrices
from apsam.errors import InputError
from apsam.grid import SeriesRLC
from apsam.model.vector_fit import StateSpace
from apsam.msd import A_MSD, A_MSD_INV
from apsam.network import realisation as rl
from apsam.network.assess import assess_network, prepare_network
from apsam.network.description import load_network, network_from_mapping
from apsam.network.determinant import network_determinant
from apsam.network.share import device_shares
from apsam.synthetic import devices as sy

F1 = 50.0
W1 = 2 * np.pi * F1
J2 = np.array([[0.0, -1.0], [1.0, 0.0]])


def _mapping(n_dev=3, c_series=None, counts=None, same_bus=False):
    """A grid -- pcc -- feeders network, a device port per feeder bus (or all at ``b0``)."""
    buses = [{"name": "grid", "infinite": True}, {"name": "pcc", "c_shunt_f": 4e-6}]
    branches = [{"from": "grid", "to": "pcc", "r_ohm": 0.02, "l_h": 1e-3}]
    if c_series:
        branches[0]["c_series_f"] = c_series
    ports = []
    for k in range(n_dev):
        if not same_bus or k == 0:
            buses.append({"name": f"b{k}", "c_shunt_f": 2e-6, "g_shunt_s": 0.01})
            branches.append({"from": "pcc", "to": f"b{k}", "r_ohm": 0.01 * (k + 1),
                             "l_h": 0.2e-3 * (k + 1)})
        ports.append({"name": f"d{k}", "bus": "b0" if same_bus else f"b{k}",
                      "count": 1 if counts is None else counts[k]})
    return {"network": {"name": "test", "f_hz": F1}, "bus": buses, "branch": branches,
            "port": ports}


def _exact_zeros(m, devs) -> np.ndarray:
    """Zeros of D from the whole's real dq state matrix (module docstring), rightmost first.
    Every non-infinite bus has a shunt C (its voltage a state), every branch an L."""
    nodes = [b["name"] for b in m["bus"] if not b.get("infinite")]
    bus = {b["name"]: b for b in m["bus"]}
    caps = [k for k, b in enumerate(m["branch"]) if "c_series_f" in b]
    nd = [d.a.shape[0] for d in devs]
    o_v = sum(nd)
    o_i = o_v + 2 * len(nodes)
    o_c = o_i + 2 * len(m["branch"])
    a = np.zeros((o_c + 2 * len(caps),) * 2)
    eye = np.eye(2)

    def vi(name):
        return o_v + 2 * nodes.index(name)

    for k, br in enumerate(m["branch"]):
        ell, r = br["l_h"], br["r_ohm"]
        row = o_i + 2 * k
        a[row:row + 2, row:row + 2] = -r / ell * eye - W1 * J2     # L di/dt = ... - w1 L J i
        for name, inc in ((br["from"], 1.0), (br["to"], -1.0)):
            if name in nodes:
                a[row:row + 2, vi(name):vi(name) + 2] += inc / ell * eye
                a[vi(name):vi(name) + 2, row:row + 2] -= inc / bus[name]["c_shunt_f"] * eye
        if k in caps:
            c = o_c + 2 * caps.index(k)
            a[row:row + 2, c:c + 2] = -eye / ell
            a[c:c + 2, row:row + 2] = eye / br["c_series_f"]
            a[c:c + 2, c:c + 2] = -W1 * J2
    for name in nodes:
        cb, g = bus[name]["c_shunt_f"], bus[name].get("g_shunt_s", 0.0)
        a[vi(name):vi(name) + 2, vi(name):vi(name) + 2] += -g / cb * eye - W1 * J2
    off = 0
    for d, p in zip(devs, m["port"], strict=True):
        n, v, cb = d.a.shape[0], vi(p["bus"]), bus[p["bus"]]["c_shunt_f"]
        a[off:off + n, off:off + n] = d.a
        a[off:off + n, v:v + 2] = d.b
        a[v:v + 2, off:off + n] -= p["count"] * d.c / cb
        a[v:v + 2, v:v + 2] -= p["count"] * d.d / cb
        off += n
    z = np.linalg.eigvals(a) + 1j * W1
    return z[np.argsort(-z.real, kind="stable")]


def _devices(rng, n_dev):
    """Seed-type devices (a lightly damped mode at 4-6.5 Hz dq, as apsam.synthetic.cases'
    seed-sim), each 0.5 S."""
    return [sy.modal_device(rng, [(rng.uniform(4.0, 6.5), rng.uniform(0.03, 0.12)),
                                  (rng.uniform(15, 80), rng.uniform(0.5, 0.7)),
                                  (rng.uniform(100, 300), 0.6)]) for _ in range(n_dev)]


def _tune(m, devs, sigma):
    """Every device's dynamic part scaled by one gain, bisected for the rightmost exact
    zero's real part ``sigma`` with its frequency at 52-60 Hz (or the mirror); None if no
    gain brackets it."""
    g0 = np.linspace(0.05, 6.0, 30)
    gains = np.concatenate([-g0[::-1], g0])

    def right(g):
        return _exact_zeros(m, [d.scaled(g) for d in devs])[0]

    vals = np.array([right(g).real - sigma for g in gains])
    for k in np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:])):
        lo, hi, f_lo = gains[k], gains[k + 1], vals[k]
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            f_mid = right(mid).real - sigma
            lo, hi, f_lo = (mid, hi, f_mid) if np.sign(f_mid) == np.sign(f_lo) else (lo, mid,
                                                                                     f_lo)
        fz = right(0.5 * (lo + hi)).imag / (2 * np.pi)
        if 52.0 <= fz <= 60.0 or 52.0 <= 2 * F1 - fz <= 60.0:
            return [d.scaled(0.5 * (lo + hi)) for d in devs]
    return None


def _msd_ss(d) -> StateSpace:
    """The exact MSD state space of a real dq device (for the pencil and share checks)."""
    n = d.a.shape[0]
    return StateSpace(d.a.astype(complex) + 1j * W1 * np.eye(n), d.b @ A_MSD_INV, A_MSD @ d.c,
                      A_MSD @ d.d @ A_MSD_INV)


@functools.cache
def _cases():
    """Exact synthetic n-port cases: 3 devices on R-L feeders (seeds 0-2) and 2 devices
    behind a series-compensated line (seeds 3-4), sigma +-0.1, +-0.3 1/s."""
    out = []
    for n_dev, c_f, wanted in ((3, None, 3), (2, 2.5e-3, 2)):
        m = _mapping(n_dev, c_series=c_f)
        found, seed = 0, 0
        while found < wanted and seed < 20:
            base = _devices(np.random.default_rng(seed), n_dev)
            tuned = [(s, _tune(m, base, s)) for s in (0.3, 0.1, -0.1, -0.3)]
            if all(d is not None for _, d in tuned):
                out += [(f"{n_dev}dev-seed{seed}-s{s}", m, d, _exact_zeros(m, d))
                        for s, d in tuned]
                found += 1
            seed += 1
    return tuple(out)


def _assess(m, devs, kind=1.0, **kw):
    net = network_from_mapping(m)
    f = sy.sweep_frequencies(kind, F1, 1.0 if "c_series_f" in m["branch"][0] else None)
    return net, assess_network([sy.admittance_response(d, f, F1) for d in devs], net, **kw)


def test_synthetic_cases_counts_poles_and_shares():
    """Clean 1 Hz plans: never a confident wrong count; resolved and right at >= 95 % of
    the cases with |sigma| >= 0.1 (all 20 here: the minimum is 19); the critical pole within
    0.01 1/s and 0.2 rad/s of the exact rightmost zero (or its MSD mirror: the report takes
    the member above f1); each device's share of the critical mode (:mod:`apsam.network.share`)
    within 1e-3 of the exact devices' at the exact zero, and those equal to 1e-4 a finite
    difference of the exact D under a 1e-7 relative change of each device (the definition)."""
    cases = _cases()
    assert len(cases) == 20, [c[0] for c in cases]
    right = 0
    for label, m, devs, zeros in cases:
        net, a = _assess(m, devs)
        truth = int(np.sum(zeros.real > 0))
        if a.resolved:
            assert a.rhp_zeros == truth, (label, a.notes)       # never a confident wrong count
            right += 1
        else:
            continue
        z0 = zeros[0]
        pole = a.critical_pole.zero
        assert abs(pole.real - z0.real) <= 0.01, (label, pole, z0)
        assert min(abs(pole.imag - z0.imag), abs(pole.imag - (2 * W1 - z0.imag))) <= 0.2, \
            (label, pole, z0)
        exact = device_shares(net, [_msd_ss(d) for d in devs], net.counts, z0)
        got = np.array([a.shares[p.name] for p in net.ports])
        assert np.max(np.abs(got - exact)) <= 1e-3, (label, got, exact)
        # the definition: |dD / d eps_i| at the zero, from the exact D by finite differences
        at = np.array([z0])
        ys = [sy.admittance_msd_at(d, at, F1) for d in devs]
        zn = net.impedance_msd_at(at)
        d0 = network_determinant(zn, ys, net.counts)[0]
        fd = np.array([abs(network_determinant(
            zn, [y * (1 + 1e-7) if j == i else y for j, y in enumerate(ys)], net.counts)[0]
            - d0) for i in range(len(ys))])
        assert np.max(np.abs(exact - fd / fd.sum())) <= 1e-4, (label, exact, fd / fd.sum())
    assert right >= math.ceil(0.95 * len(cases)), right


def test_noisy_scans_are_right_or_unresolved():
    """1 % noise on every scan (declared): a resolved count is the truth and its critical pole
    within three of its uncertainties of the exact one; at least 2 of the 4 cases resolved
    (measured 3: the fourth's critical zero, 0.111 +- 0.038 1/s, is rightly not significant):
    an all-unresolved route would check nothing."""
    rng = np.random.default_rng(7)
    resolved = 0
    for label, m, devs, zeros in _cases()[::5]:
        net = network_from_mapping(m)
        f = sy.sweep_frequencies(1.0, F1, 1.0 if "c_series_f" in m["branch"][0] else None)
        scans = []
        for d in devs:
            r = sy.admittance_response(d, f, F1)
            eps = (rng.standard_normal(r.matrix.shape) + 1j * rng.standard_normal(
                r.matrix.shape)) / np.sqrt(2)
            scans.append(r.replace(matrix=r.matrix * (1 + 0.01 * eps)))
        a = assess_network(scans, net, noise_rel=0.01)
        if a.resolved:
            resolved += 1
            assert a.rhp_zeros == int(np.sum(zeros.real > 0)), (label, a.notes)
            cp = a.critical_pole
            assert abs(cp.zero.real - zeros[0].real) <= 3 * cp.uncertainty[0], (label, cp)
    assert resolved >= 2


def test_pencil_zeros_are_the_whole_eigenvalues_and_z_net_the_nodal_one():
    """The realisation (apsam.network.realisation) with the exact devices: its zeros equal
    the dq eigenvalues to 1e-7 rad/s (both exact: rounding of two eigensolvers on 40 states
    with SI entries up to 1e6, measured 4e-8), its Z_net the nodal solve to 1e-12 relative,
    and the series capacitor's axis poles are 0 Hz and 2 f1."""
    m = _mapping(3, c_series=2.5e-3)
    for b in m["bus"][2:]:
        b["g_shunt_s"] = 0.0      # no path to ground at DC but through the series C
    net = network_from_mapping(m)
    devs = _devices(np.random.default_rng(0), 3)
    got = rl.closed_loop_zeros(net, [_msd_ss(d) for d in devs], net.counts)
    ref = _exact_zeros(m, devs)
    assert got.size == ref.size
    assert np.max(np.min(np.abs(got[:, None] - ref[None]), axis=1)) < 1e-7
    f = np.array([-310.0, 3.3, 44.9, 57.2, 640.0])
    z = net.impedance(f)
    zp = rl.msd_pencil(net).transfer(2j * np.pi * f)
    assert np.max(np.abs(zp - z)) <= 1e-12 * np.max(np.abs(z))
    assert rl.axis_poles_hz(net) == (0.0, 100.0)


def test_single_port_determinant_is_the_single_port_one():
    """p = 1: the n-port D is apsam.determinant's bit for bit on the same matrices; the
    description's Z of one series branch is apsam.grid.SeriesRLC's to 1e-14 relative (a
    nodal solve, 1 / (1 / z)); the assessment's verdict and critical pole are the single
    port's (count equal, pole to 1e-6)."""
    from apsam.assess import assess
    data = _mapping(1)
    data["bus"] = [*data["bus"][:1], {"name": "b0"}]
    data["branch"] = [{"from": "grid", "to": "b0", "r_ohm": 0.05, "l_h": 1e-3}]
    net = network_from_mapping(data)
    f = sy.sweep_frequencies(1.0, F1)
    dev = sy.random_device(np.random.default_rng(3), 6)
    y = sy.admittance_msd(dev, f, F1)
    z = net.impedance(f)
    assert np.array_equal(network_determinant(z, [y], [1]), determinant_from_matrices(z, y))
    zs = SeriesRLC(0.05, 1e-3).impedance(f, F1)
    assert np.max(np.abs(z - zs) / np.abs(zs).max(axis=(1, 2))[:, None, None]) < 1e-14
    a1 = assess(sy.admittance_response(dev, f, F1), SeriesRLC(0.05, 1e-3))
    an = assess_network([sy.admittance_response(dev, f, F1)], net)
    assert an.resolved and a1.resolved and an.rhp_zeros == a1.rhp_zeros
    z1 = complex(a1.critical_pole.real, a1.critical_pole.imag)
    zn = an.critical_pole.zero
    assert min(abs(zn - z1), abs(zn - (z1.real + 1j * (2 * W1 - z1.imag)))) < 1e-6


def test_identical_units_aggregate_exactly():
    """N = 3 identical units at one bus as three ports equal one port with count 3: D to
    1e-12 relative (Sylvester's identity; rounding only), the same verdict and critical pole
    (1e-6). Behind their own transformers (R_t, L_t each) the detailed D is the aggregate's
    (one unit behind R_t / N, L_t / N, count N) times det(I + Z_t Y)^(N-1), the units' own
    differential modes (to 1e-10 relative)."""
    dev = next(d[0] for d in (_tune(_mapping(1, counts=[3]), _devices(
        np.random.default_rng(seed), 1), 0.1) for seed in range(10)) if d is not None)
    f = sy.sweep_frequencies(1.0, F1)
    scan = sy.admittance_response(dev, f, F1)
    detailed = network_from_mapping(_mapping(3, same_bus=True))
    aggregate = network_from_mapping(_mapping(1, counts=[3]))
    dd = prepare_network([scan] * 3, detailed).d
    da = prepare_network([scan], aggregate).d
    assert np.max(np.abs(dd - da) / np.abs(da)) < 1e-12
    a3, a1 = assess_network([scan] * 3, detailed), assess_network([scan], aggregate)
    assert a3.resolved and a1.resolved and a3.rhp_zeros == a1.rhp_zeros
    assert abs(a3.critical_pole.zero - a1.critical_pole.zero) < 1e-6
    # behind transformers: 3 port buses off b0, each through (R_t, L_t)
    m = _mapping(1)
    m["bus"] += [{"name": f"t{k}"} for k in range(3)]
    m["branch"] += [{"from": "b0", "to": f"t{k}", "r_ohm": 0.003, "l_h": 5e-5} for k in range(3)]
    m["port"] = [{"name": f"u{k}", "bus": f"t{k}"} for k in range(3)]
    ma = _mapping(1, counts=[3])
    ma["bus"] += [{"name": "t"}]
    ma["branch"] += [{"from": "b0", "to": "t", "r_ohm": 0.001, "l_h": 5e-5 / 3}]
    ma["port"] = [{"name": "u", "bus": "t", "count": 3}]
    y = scan.matrix
    zt = SeriesRLC(0.003, 5e-5).impedance(f, F1)
    own = determinant_from_matrices(zt, y) ** 2
    d_det = prepare_network([scan] * 3, network_from_mapping(m)).d
    d_agg = prepare_network([scan], network_from_mapping(ma)).d
    assert np.max(np.abs(d_det - d_agg * own) / np.abs(d_det)) < 1e-10


def test_wind_farm_z_net_is_the_simulators():
    """Every device of the wind farm a port (the reduced network is then passive): Z_net
    equals emt.farm.network_port.network_ports(...).impedance to 1e-9 of ||Z|| per
    frequency (both exact; off 0 and 100 Hz, where the series capacitor puts Z's poles), with
    the simulator's port labels."""
    from apsam.app.farm_assessment import assessment_network
    from emt.farm.network_port import network_ports
    from emt.farm.report import solve_network

    fp, op, _ = solve_network("wind-farm")
    net = assessment_network(fp)
    ref_ports = network_ports(fp, op, list(range(10)))
    assert net.port_labels() == ref_ports.port_labels()
    f = np.array([-987.3, -310.0, -40.1, 3.3, 17.0, 44.9, 57.2, 96.5, 160.0, 640.0])
    z, ref = net.impedance(f), ref_ports.impedance(f)
    worst = max(np.abs(z[k] - ref[k]).max() / np.linalg.norm(ref[k], 2) for k in range(f.size))
    assert worst < 1e-9, worst
    assert rl.axis_poles_hz(net) == (0.0, 100.0)


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["bus"][0].pop("infinite"), "[[bus]]: exactly one bus"),
    (lambda d: d["branch"][1].update(to="nowhere"), "[[branch]] #2: to = 'nowhere'"),
    (lambda d: d["branch"][0].update(l_h=-1.0), "[[branch]] #1: l_h must be >= 0"),
    (lambda d: d["port"][0].update(count=0), "[[port]] #1: count must be"),
    (lambda d: d["bus"][1].update(c_shunt=1.0), "[[bus]] #2: unknown key 'c_shunt'"),
    (lambda d: d["network"].pop("f_hz"), "[network]: f_hz"),
])
def test_bad_description_is_one_line_naming_file_table_key(edit, message, tmp_path):
    data = _mapping(2)
    edit(data)
    lines = []
    for sec in ("bus", "branch", "port"):
        for row in data[sec]:
            lines.append(f"[[{sec}]]")
            lines += [f"{k} = {v!r}".replace("True", "true").replace("'", '"')
                      for k, v in row.items()]
    head = "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in data["network"].items())
    path = tmp_path / "net.toml"
    path.write_text("[network]\n" + head + "\n" + "\n".join(lines) + "\n")
    with pytest.raises(InputError) as exc:
        load_network(path)
    text = str(exc.value)
    assert "\n" not in text and str(path) in text and message.replace('"', "'") in text, text
