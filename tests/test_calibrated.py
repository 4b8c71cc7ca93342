"""The calibrated scenario (issue 10 items 2-3) and the structural switch it uses.

``rsc.gain_base`` (the per-unit base of the rotor-side gains) is a packing change: it must act
exactly as scaling Krp, Kri and Krd, leave the literal scenarios alone (default 1), and keep
the linearisation, the sweep and the ringdown consistent. ``paper-sim-calibrated`` must keep
every value the seed gives and meet the acceptance of issue 10 on its reference modes.
"""

import dataclasses
import math

import numpy as np
import pytest

import emt
from emt.devices.dfig import model as m
from emt.devices.dfig.packing import pack

#: The seed's reference modes (issue 10: Table_f_jiange, row "reference"), stationary frame.
SEED = {0.15: complex(-0.167, 348.818), 0.1: complex(0.261, 345.987)}
#: Acceptance of issue 10: |d sigma| <= 0.02 1/s, |d omega| <= 0.5 rad/s.
TOL_SIGMA, TOL_OMEGA = 0.02, 0.5
CAL = "paper-sim-calibrated"


def _critical(sc):
    """The critical oscillatory pole (stationary frame, f1 + f_dq image) of a scenario."""
    res = emt.closed_loop_eigen(sc)
    lam = np.asarray(res.eigenvalues)
    lam = lam[lam.imag > 1e-6]
    top = lam[np.argmax(lam.real)]
    return complex(top.real, 2 * math.pi * res.f1_hz + top.imag)


def test_gain_base_default_leaves_packing_unchanged():
    sc = emt.load_scenario("paper-sim")
    assert sc.params.rsc.gain_base == 1.0
    one = pack(sc.with_overrides(["rsc.gain_base=1.0"]).params)
    np.testing.assert_array_equal(pack(sc.params), one)  # bit-identical, not close


def test_gain_base_scales_exactly_the_rotor_side_gains():
    k = 0.7
    base = emt.load_scenario("paper-sim", ["rsc.kp=0.15"])
    on = pack(base.with_overrides([f"rsc.gain_base={k!r}"]).params)
    off = pack(base.params)
    scaled = [m.P_KRP_D, m.P_KRP_Q, m.P_KRI, m.P_KRD]
    # one product per entry: relative round-off 1e-15
    np.testing.assert_allclose(on[scaled], k * off[scaled], rtol=1e-15)
    rest = np.setdiff1d(np.arange(m.N_PARAMS), scaled)
    np.testing.assert_array_equal(on[rest], off[rest])
    # the same system as the gains scaled by hand (eigenvalues: FD linearisation of the
    # same packed numbers up to round-off in the products, 1e-9 of |lambda|)
    p = base.params.rsc
    by_hand = base.with_overrides([f"rsc.kp={0.15 * k!r}", f"rsc.ki={p.ki * k!r}",
                                   f"rsc.kd={p.kd * k!r}"])
    a = np.sort_complex(np.asarray(emt.closed_loop_eigen(
        base.with_overrides([f"rsc.gain_base={k!r}"])).eigenvalues))
    b = np.sort_complex(np.asarray(emt.closed_loop_eigen(by_hand).eigenvalues))
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9 * np.max(np.abs(b)))


def test_calibrated_keeps_every_seed_value():
    lit = emt.load_scenario("paper-sim").params
    cal = emt.load_scenario(CAL).params
    changed = []
    for gf in dataclasses.fields(lit):
        g_lit, g_cal = getattr(lit, gf.name), getattr(cal, gf.name)
        for f in dataclasses.fields(g_lit):
            if getattr(g_lit, f.name) != getattr(g_cal, f.name):
                assert not f.metadata["source"].startswith("seed"), f"{gf.name}.{f.name}"
                changed.append(f"{gf.name}.{f.name}")
    assert "rsc.gain_base" in changed and len(changed) >= 2


@pytest.mark.parametrize("krp", sorted(SEED))
def test_calibrated_meets_the_acceptance(krp):
    pole = _critical(emt.load_scenario(CAL, [f"rsc.kp={krp!r}"]))
    assert abs(pole.real - SEED[krp].real) <= TOL_SIGMA, pole
    assert abs(pole.imag - SEED[krp].imag) <= TOL_OMEGA, pole


def test_calibrated_sweep_reproduces_the_exact_admittance():
    from apsam.app import models
    from sweep import run_sweep, scenario_rig
    from sweep.plan import explicit_plan

    rig = scenario_rig(CAL, ["rsc.kp=0.15"])
    # the calibrated DC link (kp 0.41 pu) leaves a device mode at -2.35 +- j39.5 1/s (56.3
    # and 43.7 Hz): after the device's default 1.5 s its start transient is e^-3.5 = 3 % and
    # costs 1.2e-2 of ||Y|| at 44 and 56 Hz; 4 s single-tone runs leave 9e-5 (measured;
    # multitone runs add the transients of their tones: 2e-3 at 4 s)
    resp = run_sweep(rig, explicit_plan("-95,8,44,56,140", 50), workers=1, settle_s=4.0,
                     multitone=False)
    y = models.device_admittance(rig.device, resp.freq_hz).matrix
    err = np.abs(resp.matrix - y).max(axis=(1, 2)) / np.linalg.norm(y, 2, axis=(1, 2))
    # 1e-3 of ||Y||: the EMT sweep's accuracy on paper-sim is ~1e-4 .. 3e-4 (sweep/rig.py;
    # tests/test_sweep_emt.py); the gain base changes only packed numbers
    assert err.max() <= 1e-3, err


def test_calibrated_ringdown_matches_the_eigenvalue():
    from apsam.app import validation as val

    sc = emt.load_scenario(CAL, ["rsc.kp=0.1"])
    res = val.run_validation(sc, disturb=emt.VoltageDip(1e-3, 0.5, 0.52))
    ring, eig = res.ringdown.pole, res.eigen
    # matrix pencil on a 0.1 % dip (a linear run): measured agreement ~1e-5 1/s and rad/s;
    # 0.01 leaves room for the fit window and still resolves the acceptance's 0.02 1/s
    assert abs(ring.real - eig.real) <= 0.01, (ring, eig)
    assert abs(ring.imag - eig.imag) <= 0.01, (ring, eig)
    assert abs(ring.real - SEED[0.1].real) <= TOL_SIGMA


# -- outer P/Q loops (rsc.kp_pq, rsc.ki_pq): off by default, exact when on --------------------
OUTER = ["rsc.kp=0.15", "rsc.kp_pq=0.3", "rsc.ki_pq=10.0", "rsc.t_pq_s=0.01"]


def test_outer_loops_off_add_no_state_and_ignore_their_filter():
    base = emt.load_scenario("paper-sim", ["rsc.kp=0.15"])
    a = emt.closed_loop_eigen(base)
    b = emt.closed_loop_eigen(base.with_overrides(["rsc.t_pq_s=0.003"]))
    assert not any(s in a.states for s in ("p_s_filt", "q_s_filt", "x_p_outer", "x_q_outer"))
    np.testing.assert_array_equal(np.asarray(a.eigenvalues), np.asarray(b.eigenvalues))
    p_only = emt.closed_loop_eigen(base.with_overrides(["rsc.kp_pq=0.3"]))
    assert "p_s_filt" in p_only.states and "x_p_outer" not in p_only.states


def test_outer_loops_keep_the_operating_point():
    off = emt.operating_point(emt.load_scenario("paper-sim", ["rsc.kp=0.15"]))
    on = emt.operating_point(emt.load_scenario("paper-sim", OUTER))
    # the loops hold the operating point's P and Q: the same equilibrium (Newton-polished
    # twice, 1e-9 of each state's scale), integrators at zero, filters at P and Q
    sc = emt.load_scenario("paper-sim", OUTER)
    from emt.devices.dfig.packing import state_scales

    scale = state_scales(sc.params)
    np.testing.assert_allclose(on.x0[:m.X_PF] / scale[:m.X_PF], off.x0[:m.X_PF]
                               / scale[:m.X_PF], atol=1e-9)
    assert abs(on.x0[m.X_XP]) < 1e-6 * scale[m.X_XP] and abs(on.x0[m.X_XQ]) < 1e-6 * scale[m.X_XQ]
    assert on.x0[m.X_PF] == pytest.approx(on.p_stator_w, rel=1e-9)
    assert on.x0[m.X_QF] == pytest.approx(on.q_stator_var, abs=1e-9 * sc.params.machine.s_rated_va)


def test_outer_loops_sweep_reproduces_the_exact_admittance():
    from apsam.app import models
    from sweep import run_sweep, scenario_rig
    from sweep.plan import explicit_plan

    rig = scenario_rig("paper-sim", OUTER)
    resp = run_sweep(rig, explicit_plan("-95,8,44,56,140", 50), workers=1, multitone=False)
    y = models.device_admittance(rig.device, resp.freq_hz).matrix
    err = np.abs(resp.matrix - y).max(axis=(1, 2)) / np.linalg.norm(y, 2, axis=(1, 2))
    # the same 1e-3 of ||Y|| as above, default settle (the loops' device modes are damped,
    # -8 1/s and faster): single tones measure 5e-5 .. 8e-5 here; the loops move Y by 0.4 %
    # .. 21 % of ||Y|| at these frequencies, so the check sees them (multitone runs of this
    # plan leave 8e-4 at 44/56 Hz with or without the loops)
    assert err.max() <= 1e-3, err


def test_outer_loops_ringdown_matches_the_eigenvalue():
    from apsam.app import validation as val

    sc = emt.load_scenario("paper-sim", [*OUTER, "rsc.kp=0.1"])
    res = val.run_validation(sc, disturb=emt.VoltageDip(1e-3, 0.5, 0.52))
    ring, eig = res.ringdown.pole, res.eigen
    # as the calibrated case: a linear run fitted by the matrix pencil
    assert abs(ring.real - eig.real) <= 0.01, (ring, eig)
    assert abs(ring.imag - eig.imag) <= 0.01, (ring, eig)
