"""``apsam assess-network`` and the multi-port files (apsam.network.files).

References, each independent of the code under test:

* the zeros of D: eigenvalues of the whole's real dq state matrix
  (``tests/test_network_assess.py``'s ``_exact_zeros``: no MSD, no pencil, no nodal solve);
* the single-port path (``apsam assess --r --l``) for a one-port network;
* the simulator's own multi-port reader (``emt.farm.multiport_io.read_multiport_csv``);
* a frame rotation written by hand here (``R^-1 Y R``) that the command must undo.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from apsam.app.cli.dispatch import main
from apsam.formats.native import read_response, write_response
from apsam.network.description import network_from_mapping
from apsam.network.files import MultiPortResponse, read_multiport, write_multiport
from apsam.synthetic import cases as cs
from apsam.synthetic import devices as sy

sys.path.insert(0, str(Path(__file__).parent))
from test_network_assess import F1, _devices, _exact_zeros, _mapping, _tune

W1 = 2 * np.pi * F1


def _toml(m: dict) -> str:
    """The TOML text of a description mapping (strings, numbers, booleans only)."""
    def val(v):
        return "true" if v is True else "false" if v is False else \
            json.dumps(v) if isinstance(v, str) else repr(v)
    out = ["[network]"] + [f"{k} = {val(v)}" for k, v in m["network"].items()]
    for table in ("bus", "branch", "port"):
        for row in m[table]:
            out += ["", f"[[{table}]]"] + [f"{k} = {val(v)}" for k, v in row.items()]
    return "\n".join(out) + "\n"


def _run(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


@functools.cache
def _two_device_cases():
    """Two seed-type devices on R-L feeders (seed 3 of tests/test_network_assess.py), the
    rightmost exact zero tuned to +0.3 and -0.3 1/s: (sigma, mapping, devices, zeros)."""
    m = _mapping(2)
    base = _devices(np.random.default_rng(3), 2)
    out = []
    for sigma in (0.3, -0.3):
        devs = _tune(m, base, sigma)
        assert devs is not None
        out.append((sigma, m, devs, _exact_zeros(m, devs)))
    return out


def _write_case(tmp_path, m, devs, rot_deg=None):
    """The TOML and one scan per port (1 Hz plan, exact); with ``rot_deg`` each scan in its
    device's own frame, ``R^-1 Y R`` with ``R = diag(e^{j t}, e^{-j t})``, and the rotation in
    its metadata (as ``apsam sweep --scenario NETWORK --device`` writes it)."""
    (tmp_path / "net.toml").write_text(_toml(m))
    f = sy.sweep_frequencies(1.0, F1, None)
    args = ["--network", tmp_path / "net.toml"]
    for k, (p, d) in enumerate(zip(m["port"], devs, strict=True)):
        r = sy.admittance_response(d, f, F1)
        if rot_deg is not None:
            r2 = np.exp(2j * np.radians(rot_deg[k]))
            y = np.array(r.matrix)
            y[:, 0, 1] /= r2
            y[:, 1, 0] *= r2
            r = r.replace(matrix=y, meta={"network_frame_rotation_deg": rot_deg[k]})
        path = tmp_path / f"{p['name']}.csv"
        write_response(r, path, overwrite=True)
        args += ["--device", f"{p['name']}={path}"]
    return args, f


def _check_pole(pole: dict, z0: complex):
    """Within 0.01 1/s and 0.2 rad/s of the exact zero or its MSD mirror (the issue's
    acceptance; the report takes one member of the pair)."""
    assert abs(pole["real"] - z0.real) <= 0.01, (pole, z0)
    assert min(abs(pole["imag"] - z0.imag), abs(pole["imag"] - (2 * W1 - z0.imag))) <= 0.2, \
        (pole, z0)


def test_two_devices_through_the_command_match_the_exact_zeros(tmp_path):
    """Exact scans written to files: resolved, the count the exact one (2 at +0.3: the mode
    and its MSD mirror; 0 at -0.3), the pole within the acceptance tolerance, the shares
    one per port and summing to 1 (their definition's normalisation); the text report
    names the verdict and every port."""
    for sigma, m, devs, zeros in _two_device_cases():
        args, _ = _write_case(tmp_path, m, devs)
        rc, out, err = _run(["assess-network", *args, "--json"])
        assert rc == 0, err
        res = json.loads(out)
        assert res["resolved"], res["warnings"]
        assert res["rhp_zeros"] == int(np.sum(zeros.real > 0)) == (2 if sigma > 0 else 0)
        assert res["stable"] is (sigma < 0)
        _check_pole(res["critical_pole"], zeros[0])
        assert set(res["shares"]) == {"d0", "d1"}
        assert abs(sum(res["shares"].values()) - 1.0) <= 1e-9
        rc, text, _ = _run(["assess-network", *args])
        assert rc == 0
        assert text.startswith(f"network 'test' (4 buses, 3 branches, ports d0, d1): "
                               f"{'STABLE' if sigma < 0 else 'UNSTABLE'}")
        assert "critical pole: " in text and "  d0  " in text and "  d1  " in text


def test_measured_network_scan_and_rotated_device_scans(tmp_path):
    """Z_net as a multi-port CSV with its ports in the other order, the device scans each in
    its own frame (different angles, named in their metadata and the network file's): the
    same count and pole as the plain case to 1e-6 (the same D samples up to rounding; both
    exact). Without the rotation the two ports' coupling through the pcc is misaligned and
    the pole moves by more than the acceptance tolerance (so the check can fail). A network
    file whose rotation contradicts a device scan's is refused."""
    _sigma, m, devs, zeros = _two_device_cases()[0]
    plain, f = _write_case(tmp_path, m, devs)
    _, out, _ = _run(["assess-network", *plain, "--json"])
    ref = json.loads(out)
    rot = [17.0, -41.0]
    args, _ = _write_case(tmp_path, m, devs, rot_deg=rot)
    z = network_from_mapping(m).impedance(f)[:, [2, 3, 0, 1]][:, :, [2, 3, 0, 1]]
    scan = MultiPortResponse(f, z, "impedance", F1, ("d1", "d0"),
                             {"port_frame_rotation_deg": [rot[1], rot[0]],
                              "port_counts": [1, 1]})
    write_multiport(tmp_path / "znet.csv", scan)
    rc, out, err = _run(["assess-network", *args, "--network-scan", tmp_path / "znet.csv",
                         "--json"])
    assert rc == 0, err
    res = json.loads(out)
    assert res["resolved"] and res["rhp_zeros"] == ref["rhp_zeros"] == 2
    for key in ("real", "imag"):
        assert abs(res["critical_pole"][key] - ref["critical_pole"][key]) <= 1e-6
    assert res["network_scan"]["ports"] == ["d1", "d0"]
    assert res["network_scan"]["max_rel_difference_to_description"] <= 1e-12
    # the same scans with their rotation metadata stripped: in the wrong frames
    for name in ("d0", "d1"):
        r = read_response(tmp_path / f"{name}.csv")
        write_response(r.replace(meta={}), tmp_path / f"{name}.csv", overwrite=True)
    _, out, _ = _run(["assess-network", *args, "--json"])
    wrong = json.loads(out)
    moved = wrong["critical_pole"] is None or wrong["rhp_zeros"] != 2 or abs(
        wrong["critical_pole"]["real"] - zeros[0].real) > 0.01 or min(
        abs(wrong["critical_pole"]["imag"] - v) for v in (zeros[0].imag,
                                                            2 * W1 - zeros[0].imag)) > 0.2
    assert moved, wrong["critical_pole"]
    # a network file contradicting the device scans' frames
    _write_case(tmp_path, m, devs, rot_deg=[10.0, -41.0])
    rc, _, err = _run(["assess-network", *args, "--network-scan", tmp_path / "znet.csv"])
    assert rc == 2 and "port 'd0' is 17 deg from its device's frame" in err
    assert err.count("\n") == 1


def test_single_port_network_gives_the_single_port_answer(tmp_path):
    """A one-port network (an R-L branch to the infinite bus) through assess-network: the
    verdict, count and critical pole of ``apsam assess --r --l`` on the same file (the pole
    to 1e-6 1/s and rad/s, up to the MSD mirror the two reports may pick differently: both
    fit exact data to rounding, by different fit code, so not bit for bit; measured 4e-13)."""
    m = {"network": {"name": "one", "f_hz": F1},
         "bus": [{"name": "grid", "infinite": True}, {"name": "pcc"}],
         "branch": [{"from": "grid", "to": "pcc", "r_ohm": cs.R_OHM, "l_h": cs.L_H}],
         "port": [{"name": "dev", "bus": "pcc"}]}
    (tmp_path / "one.toml").write_text(_toml(m))
    cases = cs.cases("seed-sim", 2, seed=0)
    assert len(cases) == 2
    for k, case in enumerate(cases):
        path = tmp_path / f"one{k}.csv"
        write_response(case.response(cs.plan(1.0)), path)
        rc, out, err = _run(["assess-network", "--network", tmp_path / "one.toml",
                             "--device", f"dev={path}", "--json"])
        assert rc == 0, err
        net = json.loads(out)
        rc, out, err = _run(["assess", path, "--r", cs.R_OHM, "--l", cs.L_H, "--json"])
        one = json.loads(out)
        assert (net["stable"], net["rhp_zeros"], net["resolved"]) == \
            (one["stable"], one["rhp_zeros"], one["resolved"]) == (False, case.truth, True)
        a, b = net["critical_pole"], one["critical_pole"]
        assert abs(a["real"] - b["real"]) <= 1e-6
        assert min(abs(a["imag"] - b["imag"]), abs(a["imag"] - (2 * W1 - b["imag"]))) <= 1e-6


def test_simulator_multiport_file_and_round_trips(tmp_path):
    """The simulator's multi-port CSV (``apsam sweep --scenario wind-farm --network-at
    wt08,wt09 --exact``) read as the simulator's own reader reads it, bit for bit, its ports
    and rotations from its metadata; our CSV and NPZ written and read back bit for bit; a
    native one-port file through :func:`read_multiport` is ``read_response``'s bit for bit."""
    from emt.farm.multiport_io import read_multiport_csv

    path = tmp_path / "nw.csv"
    rc, _, err = _run(["sweep", "--scenario", "wind-farm", "--network-at", "wt08,wt09",
                       "--exact", "--freqs", "-310,7.5,33,61", "--out", path, "--quiet"])
    assert rc == 0, err
    got = read_multiport(path)
    f, mat, meta = read_multiport_csv(path)
    assert got.ports == ("wt08", "wt09") and got.kind == "impedance" and got.f1_hz == 50.0
    assert np.array_equal(got.freq_hz, f) and np.array_equal(got.matrix, mat)
    assert got.matrix.shape == (4, 4, 4)
    assert got.rotations_deg() == meta["port_frame_rotation_deg"]
    for ext in ("csv", "npz"):
        back = read_multiport(write_multiport(tmp_path / f"rt.{ext}", got))
        assert np.array_equal(back.matrix, got.matrix) and back.ports == got.ports
        assert np.array_equal(back.freq_hz, got.freq_hz)
        assert back.meta["port_frame_rotation_deg"] == meta["port_frame_rotation_deg"]
    one = cs.cases("seed-sim", 1, seed=0)[0].response(cs.plan(5.0))
    for ext in ("csv", "npz"):
        write_response(one, tmp_path / f"one.{ext}")
        a, b = read_multiport(tmp_path / f"one.{ext}"), read_response(tmp_path / f"one.{ext}")
        assert a.ports == (None,) and np.array_equal(a.matrix, b.matrix)
        assert np.array_equal(a.freq_hz, b.freq_hz)


@pytest.mark.parametrize("edit, message", [
    (lambda a, t: [*a, "--device", "d9=" + str(t / "d0.csv")], "--device d9: no [[port]]"),
    (lambda a, t: a[:-2], "[[port]] 'd1' has no scan"),
    (lambda a, t: [*a, "--device", "d0"], "--device 'd0': expected NAME=FILE"),
    (lambda a, t: [*a[:-1], "d1=" + str(t / "nope.csv")], "nope.csv: no such file"),
    (lambda a, t: [*a[:-1], "d1=" + str(t / "coarse.csv")], "its frequencies differ"),
    (lambda a, t: [*a, "--network-scan", t / "wrongports.csv"],
     "its ports (d0, x1) are not the network's [[port]]s (d0, d1)"),
    (lambda a, t: [*a, "--network-scan", t / "short.csv"], "no sample at"),
    (lambda a, t: [*a, "--noise", "-1"], "--noise must be a number >= 0"),
])
def test_bad_input_is_one_line_exit_2(edit, message, tmp_path):
    """Unknown port, missing scan, bad option, missing file, mismatched frequencies, a
    network scan of other ports or lacking a frequency: one line on stderr, exit 2."""
    _, m, devs, _ = _two_device_cases()[0]
    args, f = _write_case(tmp_path, m, devs)
    write_response(sy.admittance_response(devs[1], f[::2], F1), tmp_path / "coarse.csv")
    z = network_from_mapping(m).impedance(f)
    write_multiport(tmp_path / "wrongports.csv",
                    MultiPortResponse(f, z, "impedance", F1, ("d0", "x1"), {}))
    write_multiport(tmp_path / "short.csv",
                    MultiPortResponse(f[1:], z[1:], "impedance", F1, ("d0", "d1"), {}))
    rc, out, err = _run(["assess-network", *edit(args, tmp_path)])
    assert rc == 2 and out == ""
    assert message in err and err.count("\n") == 1, err


def test_device_scan_is_rotated_into_the_network_frame_as_the_simulator_defines_it(tmp_path):
    """``apsam sweep --scenario wind-farm --device wt08`` (its own frame, the rotation in its
    metadata; 4 frequencies) through :func:`in_network_frame` equals the exact terminal
    admittance in the infinite bus's frame (``emt.farm.linear.terminal_state_space``) to 1e-3
    per frequency (||dY||_2/||Y||_2; the sweep's own error, measured 1e-5 to 9e-5); as read,
    unrotated, it is off by more than 1e-2 (measured 1.2e-2 to 0.14): the check can fail."""
    from apsam.network.files import in_network_frame
    from emt.farm.linear import terminal_state_space
    from emt.farm.report import solve_network
    from emt.farm.terminal import device_index

    path = tmp_path / "wt08.csv"
    rc, _, err = _run(["sweep", "--scenario", "wind-farm", "--device", "wt08", "--freqs",
                       "7.5,33,61,-40", "--out", path, "--quiet"])
    assert rc == 0, err
    fp, op, _ = solve_network("wind-farm")
    ss = terminal_state_space(fp, op, device_index(fp, "wt08"))
    scan = read_response(path)
    exact = sy.admittance_response(sy.StateSpaceDQ(ss.a, ss.b, ss.c, ss.d), scan.freq_hz,
                                   F1).matrix

    def err_of(y):
        return max(np.linalg.norm(y[i] - exact[i], 2) / np.linalg.norm(exact[i], 2)
                   for i in range(exact.shape[0]))

    rotated, note = in_network_frame(scan, "wt08")
    assert "rotated by 16.99 deg" in note
    assert err_of(rotated.matrix) <= 1e-3
    assert err_of(scan.matrix) > 1e-2


# -- Z-tool's multi-port files ----------------------------------------------------------------

J = np.array([[0.0, -1.0], [1.0, 0.0]])


def _write_ztool(path, names, f, matrices):
    """Z-tool's layout (its ``read_admittance``: whitespace-separated, header ``f`` and the
    signal names, rows of ``1 + n^2`` complex literals, row-major); our own numbers."""
    data = np.c_[np.asarray(f, dtype=complex), matrices.reshape(len(f), -1)]
    np.savetxt(path, data, delimiter="\t", header="\t".join(["f", *names]), comments="")
    return path


def test_ztool_two_port_line_admittance_reads_into_the_msd(tmp_path):
    """A 4x4 two-port admittance in Z-tool's layout, built here in dq from the branches
    (``Z = (R + s L) I + w1 L J`` per branch, q leading, then q flipped to Z-tool's lagging q;
    nodal admittance, current into the network): read into the MSD it equals the inverse of
    the description's ``Z_net`` (nodal in the sequence components, another construction)
    to 1e-12 relative per frequency, on both sides of f1 (the mirror completion), its ports
    named by the blocks. A one-port Z-tool file gives the single-port reader's MSD bit for
    bit."""
    from apsam.formats.detect import ScanOptions, read_scan_file

    br = {"ga": (0.05, 1e-3), "gb": (0.08, 1.5e-3), "ab": (0.02, 0.4e-3)}
    m = {"network": {"name": "line", "f_hz": F1},
         "bus": [{"name": "grid", "infinite": True}, {"name": "a"}, {"name": "b"}],
         "branch": [{"from": "grid", "to": "a", "r_ohm": br["ga"][0], "l_h": br["ga"][1]},
                    {"from": "grid", "to": "b", "r_ohm": br["gb"][0], "l_h": br["gb"][1]},
                    {"from": "a", "to": "b", "r_ohm": br["ab"][0], "l_h": br["ab"][1]}],
         "port": [{"name": "g1-1", "bus": "a"}, {"name": "MMC1-2", "bus": "b"}]}
    f = np.arange(1.0, 301.0, 1.0)
    s = 2j * np.pi * f

    def y(key):
        r, ell = br[key]
        z = (r + s[:, None, None] * ell) * np.eye(2) + W1 * ell * J
        return np.linalg.inv(z)

    ya, yb, yab = y("ga"), y("gb"), y("ab")
    ydq = np.block([[ya + yab, -yab], [-yab, yb + yab]])
    lag = np.diag([1.0, -1.0, 1.0, -1.0])
    path = _write_ztool(tmp_path / "case#Y_AC#g1-1#MMC1-2#.txt",
                        ["g1-1_d", "g1-1_q", "MMC1-2_d", "MMC1-2_q"], f, lag @ ydq @ lag)
    got = read_multiport(path, f1_hz=F1)
    assert got.ports == ("g1-1", "MMC1-2") and got.kind == "admittance"
    assert got.freq_hz.size == 2 * f.size
    assert got.freq_hz[0] < 0 < F1 < got.freq_hz[-1]
    ref = np.linalg.inv(network_from_mapping(m).impedance(got.freq_hz))
    rel = np.linalg.norm(got.matrix - ref, 2, axis=(1, 2)) / np.linalg.norm(ref, 2,
                                                                            axis=(1, 2))
    assert rel.max() <= 1e-12, rel.max()
    with pytest.raises(Exception, match="give f1_hz"):
        read_multiport(path)
    # a DC terminal is refused in one line
    dc = _write_ztool(tmp_path / "acdc.txt", ["1DC-1_dc", "MMC1-1_d", "MMC1-1_q"], f[:3],
                      np.ones((3, 3, 3), dtype=complex))
    with pytest.raises(Exception, match="with a DC terminal") as err:
        read_multiport(dc, f1_hz=F1)
    assert "\n" not in str(err.value)
    # one port: the single-port reader's MSD, bit for bit
    one = _write_ztool(tmp_path / "PCC-1.txt", ["PCC-1_d", "PCC-1_q"], f,
                       np.ascontiguousarray(ydq[:, :2, :2]))
    a = read_multiport(one, f1_hz=F1)
    b = read_scan_file(one, ScanOptions(f1_hz=F1))
    assert a.ports == ("PCC-1",)
    assert np.array_equal(a.freq_hz, b.freq_hz) and np.array_equal(a.matrix, b.matrix)


def test_ztool_network_scan_through_the_command(tmp_path):
    """The two-device case's ``Y_net`` written as Z-tool's 4x4 (dq, q lagging; from the
    description's MSD by ``A^-1 Y A`` at ``fp - f1``): the command's count and pole are the
    plain case's (the pole to 1e-6: the same D up to rounding)."""
    from apsam.msd import A_MSD, A_MSD_INV

    _, m, devs, _ = _two_device_cases()[0]
    args, fdev = _write_case(tmp_path, m, devs)
    _, out, _ = _run(["assess-network", *args, "--json"])
    ref = json.loads(out)
    f = np.arange(0.0, fdev.max() + 2 * F1 + 1.0, 1.0)        # dq f >= 0 covers fp and mirror
    y = np.linalg.inv(network_from_mapping(m).impedance(f + F1))
    a, ai = np.kron(np.eye(2), A_MSD), np.kron(np.eye(2), A_MSD_INV)
    lag = np.diag([1.0, -1.0, 1.0, -1.0])
    path = _write_ztool(tmp_path / "net#Y_AC#d0#d1#.txt", ["d0_d", "d0_q", "d1_d", "d1_q"], f,
                        lag @ (ai @ y @ a) @ lag)
    rc, out, err = _run(["assess-network", *args, "--network-scan", path, "--json"])
    assert rc == 0, err
    res = json.loads(out)
    assert res["resolved"] and res["rhp_zeros"] == ref["rhp_zeros"] == 2
    for key in ("real", "imag"):
        assert abs(res["critical_pole"][key] - ref["critical_pole"][key]) <= 1e-6
    assert res["network_scan"]["max_rel_difference_to_description"] <= 1e-9


def test_per_point_noise_model_takes_each_scans_bars(tmp_path):
    """``--noise-model per-point``: scans carrying per-point errors (``u11..u22``) are
    assessed with them. The case: the two devices at +0.3 and -0.3 1/s with noise whose level
    differs 100-fold across the band (1e-2 relative beyond 400 Hz, 1e-4 below), the bars
    the true levels: resolved and right, the pole within the acceptance tolerance, the model
    reported as per-point; scans without bars fall back to the estimated level (reported
    so)."""
    rng = np.random.default_rng(11)
    for sigma, m, devs, zeros in _two_device_cases():
        args, f = _write_case(tmp_path, m, devs)
        level = np.where(np.abs(f) > 400.0, 1e-2, 1e-4)
        u = np.broadcast_to(level[:, None, None], (f.size, 2, 2)).copy()
        for a in args[3::2]:
            path = Path(a.split("=", 1)[1])
            r = read_response(path)
            eps = (rng.normal(size=r.matrix.shape) + 1j * rng.normal(size=r.matrix.shape))
            noisy = r.matrix * (1 + u * eps / np.sqrt(2))
            write_response(r.replace(matrix=noisy, uncertainty=u), path, overwrite=True)
        rc, out, err = _run(["assess-network", *args, "--noise-model", "per-point", "--json"])
        assert rc == 0, err
        res = json.loads(out)
        assert res["noise"]["model"] == "per-point"
        assert res["resolved"], res["warnings"]
        assert res["rhp_zeros"] == (2 if sigma > 0 else 0)
        _check_pole(res["critical_pole"], zeros[0])
    args, _ = _write_case(tmp_path, m, devs)  # exact scans, no bars
    rc, out, err = _run(["assess-network", *args, "--noise-model", "per-point", "--json"])
    assert rc == 0, err
    assert json.loads(out)["noise"]["model"] == "estimated"


def test_convert_writes_a_ztool_multiport_scan_as_ours(tmp_path):
    """``apsam convert`` on Z-tool's 4x4 (two AC ports): our multi-port CSV and NPZ in the
    MSD, its ports and matrix those of ``read_multiport`` on the Z-tool file itself (the CSV
    to 1e-15 relative: decimal text; the NPZ bit for bit), f1 from ``--f1``, else 50 Hz with a
    warning; a MAT output or another frame is refused in one line."""
    f = np.arange(1.0, 41.0, 1.0)
    rng = np.random.default_rng(2)
    y = rng.normal(size=(f.size, 4, 4)) + 1j * rng.normal(size=(f.size, 4, 4))
    src = _write_ztool(tmp_path / "line.txt", ["a-1_d", "a-1_q", "b-2_d", "b-2_q"], f, y)
    ref = read_multiport(src, f1_hz=F1)
    rc, out, err = _run(["convert", src, tmp_path / "line.csv", "--f1", "50", "--json"])
    assert rc == 0, err
    summary = json.loads(out)
    assert summary["ports"] == ["a-1", "b-2"] and summary["warnings"] == []
    got = read_multiport(tmp_path / "line.csv")
    assert got.ports == ref.ports and np.array_equal(got.freq_hz, ref.freq_hz)
    assert np.max(np.abs(got.matrix - ref.matrix) / np.abs(ref.matrix)) <= 1e-15
    rc, out, err = _run(["convert", src, tmp_path / "line.npz"])
    assert rc == 0 and "warning: Z-tool's files do not record f1" in out, (out, err)
    assert np.array_equal(read_multiport(tmp_path / "line.npz").matrix, ref.matrix)
    for extra, says in ((["--to", "dq"], "--to dq: a multi-port scan is written in the MSD"),
                        ([], "a multi-port scan (2 ports) is written as CSV or NPZ")):
        target = tmp_path / ("x.csv" if extra else "x.mat")
        rc, _, err = _run(["convert", src, target, *extra])
        assert rc == 2 and says in err and err.count("\n") == 1, err
