"""``apsam study`` on a network scenario (apsam.app.network_study): one turbine's terminal
sweep assessed on the network seen from its terminal, against the whole's eigenvalues.

References, each independent of the code under test: the eigenvalues of the whole network
(:func:`emt.farm.linear.eigen` on the farm kernel's equilibrium, computed here from the
overridden network), never read by the sweep or the assessment; the exact device admittance
of the network's own linearisation at the terminal (:func:`emt.farm.linear.terminal_state_space`)
for the grid object's contract.

The study's points vary the line's series capacitor of ``wind-farm`` (600 uF in the file):
at 300 and 250 uF the whole's rightmost mode is the sub-synchronous one (-1.68 and -1.11 1/s
at 6.9 and 7.5 Hz, measured), the network without wt01 stable; at 200 uF the whole is
stable (-0.31 1/s) but the network without wt01 is not (its pole +0.36 1/s): outside the
criterion, which must give no verdict.
"""

from __future__ import annotations

import functools
import json
import math
import warnings

import numpy as np
import pytest

from apsam.app import study
from apsam.app.network_study import NetworkGrid, apply_overrides
from apsam.app.study import run_study, without_timing

KEY = "branch.grid:hv.c_series_f"
#: Initial spacing 16 Hz instead of 8 (half the runs; measured: 166 points in 6 runs, 9 s of
#: CPU a point, the estimate 3e-4 1/s from the eigenvalue); the asked tolerances as the CLI's.
SETTINGS = {"device": "wt01", "df0_hz": "16"}
TOL_SIGMA, TOL_OMEGA = 0.01, 0.2


@functools.cache
def _whole(overrides: tuple[str, ...]):
    from emt.farm.equilibrium import operating_point
    from emt.farm.linear import eigen
    from emt.farm.packing import pack_network

    fp = pack_network(apply_overrides("wind-farm", overrides))
    op = operating_point(fp)
    return fp, op, eigen(fp, op.x0, op.pdev)


def _nearest_eigenvalue(rec) -> complex:
    """The whole's eigenvalue (as a stationary pole, ``w1 +- w_dq``) nearest the estimate."""
    _, _, e = _whole(tuple(rec["overrides"]))
    w1 = 2 * math.pi * 50.0
    cands = [complex(z.real, w1 + s * abs(z.imag)) for z in e.eigenvalues for s in (1, -1)]
    return min(cands, key=lambda c: abs(c - complex(rec["sigma"], rec["omega"])))


def test_grid_is_the_network_seen_from_the_terminal():
    """det(I + Z_grid Y_unit) (Z_grid in the device's frame, times count) vanishes at the
    whole's critical eigenvalue: |D| there below 1e-6 of |D| 1 1/s beside it (an exact
    construction: ~1e-9 measured); and count scales it (count Z_net)."""
    import emt
    from emt.farm.network_port import network_ports
    from emt.farm.terminal import device_at_terminal

    fp, op, e = _whole(())
    dev = device_at_terminal(fp, op, 0)
    grid = NetworkGrid(network_ports(fp, op, [0]), dev.rotation_rad, 1, "wt01", "wind-farm")
    lam = e.eigenvalues[e.critical_oscillatory()]
    ss = emt.device_state_space(dev.scenario)

    def det_at(s_dq):
        s = s_dq + 2j * np.pi * 50.0    # stationary frame
        z = grid.impedance_at(np.array([s]), 50.0)[0]
        return abs(np.linalg.det(np.eye(2) + z @ _device_msd_at(ss, s)))

    assert det_at(lam) < 1e-6 * det_at(lam + 1.0)
    g2 = NetworkGrid(grid.ports, dev.rotation_rad, 2, "wt01", "wind-farm")
    f = np.array([7.0, 93.0])
    assert np.allclose(g2.impedance(f, 50.0), 2 * grid.impedance(f, 50.0), rtol=1e-14)
    assert grid.axis_poles_hz(50.0) == ()


def _device_msd_at(ss, s: complex) -> np.ndarray:
    """The device's MSD admittance at complex stationary ``s`` (rad/s) from its dq state
    space ``(A, B, C, D)``: ``T Y_dq(s - j w1) T^-1`` (apsam.msd's A_MSD)."""
    from apsam.msd import A_MSD

    a, b, c, d = (np.asarray(getattr(ss, k)) for k in ("a", "b", "c", "d"))
    sd = s - 2j * np.pi * 50.0
    y = c @ np.linalg.solve(sd * np.eye(a.shape[0]) - a, b) + d
    return A_MSD @ y @ np.linalg.inv(A_MSD)


@pytest.fixture(scope="module")
def network_study(tmp_path_factory):
    out = tmp_path_factory.mktemp("netstudy") / "s"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = run_study("wind-farm", [(KEY, ("0.0003", "0.00025", "0.0002"))], out,
                         tol_sigma=TOL_SIGMA, tol_omega=TOL_OMEGA, truth=True, workers=1,
                         sweep_settings=SETTINGS)
    return out, recs


def test_network_study_agrees_with_the_whole(network_study):
    """Verdicts as the whole's eigenvalues; the critical pole within the asked tolerances
    (0.01 1/s, 0.2 rad/s) of the nearest eigenvalue of the whole (measured 3e-4 1/s, 3e-4
    rad/s; the assessment's own stated uncertainty, 1e-4, understates its model error
    here: exact data on the same frequencies lands 3.4e-4 off too); at least two points
    resolved (the minimum: a study of unresolved points checks nothing)."""
    _, recs = network_study
    assert [r["status"] for r in recs] == ["ok"] * 3
    resolved = [r for r in recs if r["resolved"]]
    assert len(resolved) >= 2
    for r in resolved:
        _, _, e = _whole(tuple(r["overrides"]))
        stable = bool(np.all(e.eigenvalues.real < 0))
        assert r["stable"] == stable and r["truth_stable"] == stable
        assert r["outcome"] == "agree"
        ref = _nearest_eigenvalue(r)
        assert abs(r["sigma"] - ref.real) <= TOL_SIGMA
        assert abs(r["omega"] - ref.imag) <= TOL_OMEGA
        # it is the whole's rightmost oscillatory mode (the sub-synchronous one)
        osc = e.eigenvalues[e.critical_oscillatory()]
        assert abs(ref.real - osc.real) < 1e-9 and r["pole_is_rightmost_oscillatory"]
        assert r["network"]["network_device"] == "wt01"


def test_network_without_the_device_unstable_gives_no_verdict(network_study):
    """200 uF: Z_net has an RHP pole (the network without wt01 is unstable, measured
    +0.36 1/s), which the criterion does not count: no verdict, the outcome unresolved
    (never agreement), no sweep run; the whole itself is stable there."""
    out, recs = network_study
    r = recs[2]
    _, _, e = _whole(tuple(r["overrides"]))
    assert np.all(e.eigenvalues.real < 0) and r["truth_stable"] is True
    assert r["network"]["grid_rightmost_pole"][0] > 0.1
    assert r["stable"] is None and r["resolved"] is False and r["n_runs"] == 0
    assert r["outcome"] == "unresolved" and "unstable" in r["note"]
    assert "another mode" not in r["note"]     # no estimate: no mode it could follow
    s = json.loads((out / study.JSON_NAME).read_text())["summary"]
    assert (s["agree"], s["disagree"], s["unresolved_with_truth"]) == (2, 0, 1)


def test_network_study_resumes_without_recomputing(network_study, tmp_path):
    """A checkpoint holding the first two points: resume computes only the third (its
    records equal the full run's, the kept ones read back, wall times included)."""
    from sweep import checkpoint as ckpt

    out, recs = network_study
    doc = json.loads((out / study.JSON_NAME).read_text())
    header = {k: doc[k] for k in ("scenario", "overrides", "axes", "settings")}
    part = tmp_path / "r" / study.CHECKPOINT_NAME
    part.parent.mkdir()
    with ckpt.Checkpoint(part, ckpt.fingerprint(header), header, resume=False) as w:
        for rec in recs[:2]:
            w.append({k: v for k, v in rec.items() if k != "params"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        again = run_study("wind-farm", [(KEY, ("0.0003", "0.00025", "0.0002"))],
                          tmp_path / "r", tol_sigma=TOL_SIGMA, tol_omega=TOL_OMEGA,
                          truth=True, workers=1, sweep_settings=SETTINGS, resume=True)
    assert without_timing(again) == without_timing(recs)
    assert [r["wall_s"] for r in again[:2]] == [r["wall_s"] for r in recs[:2]]
    assert not part.exists()


@pytest.mark.parametrize("argv, says", [
    (["--device", "wt01", "--grid-param", "device.wt99.wind.speed_m_s=6,8"],
     "'device.wt99.wind.speed_m_s': not a key"),
    (["--device", "wt01", "--grid-param", "branch.grid:hx.c_series_f=1e-4"],
     "'branch.grid:hx.c_series_f': not a key"),
    (["--device", "wt01", "--grid-param", "device.wt01.rsc.kpp=1,2"], "'rsc.kpp'"),
    (["--device", "wt01", "--grid-param", "device.wt01.count=1:2:0.5"],
     "count must be a positive integer"),
    (["--grid-param", f"{KEY}=1e-4"], "--device NAME"),
    (["--device", "wt11", "--grid-param", f"{KEY}=1e-4"], "no device 'wt11'"),
])
def test_bad_key_is_one_line_exit_2(tmp_path, capsys, argv, says):
    from apsam.app.cli.dispatch import main

    rc = main(["study", "--scenario", "wind-farm", *argv, "--out", str(tmp_path / "o"),
               "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and says in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


def test_cli_network_point_and_overrides(tmp_path, capsys):
    """The command line's network path end to end on cheap points (175 uF: the network
    without wt01 unstable, no sweep):
    the device's count and wind reach the network (the device's terminal operating point
    moves), the result files are written, exit 0."""
    from apsam.app.cli.dispatch import main

    out = tmp_path / "c"
    rc = main(["study", "--scenario", "wind-farm", "--device", "wt01", "--set",
               "device.wt02.count=2", "--grid-param", f"{KEY}=1.75e-4", "--grid-param",
               "device.wt01.wind.speed_m_s=11,10", "--truth", "--workers", "1", "--quiet",
               "--json", "--no-plots", "--out", str(out)])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["points"] == 2 and s["unresolved_with_truth"] == 2 and s["agree"] == 0
    doc = json.loads((out / study.JSON_NAME).read_text())
    net = apply_overrides("wind-farm", doc["points"][0]["overrides"])
    assert net.devices[1].count == 2 and net.devices[0].wind_m_s == 11.0
    v = [p["network"]["network_v_terminal_pu"] for p in doc["points"]]
    assert v[0] != v[1]
