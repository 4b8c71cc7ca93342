"""The sweep's per-point error bars (issue 30) against the true error of exact models.

Independent references: the toy's exact MSD admittance (``apsam.synthetic.devices.
admittance_msd`` of its state space) and paper-sim's linearisation
(``models.device_admittance``); the sweep never reads either. Criterion (the issue's
acceptance): >= 95 % of the entries have a true relative error <= 2x their bar ``u`` and the
median bar is <= 10x the median true error; a minimum number of entries, and a true error
above the float floor, so that the check cannot pass on nothing.
"""

import numpy as np
import pytest

from apsam.synthetic.devices import admittance_msd
from emt.devices.toy.model import ToyParams, make_toy
from sweep import run_sweep, scenario_rig, toy_rig
from sweep.errors import InputError
from sweep.plan import explicit_plan
from sweep.uncertainty import CHECKS, resolve_checks

PLAN = explicit_plan("-1000,-150,-37,3,10.5,48,52,97,140,250,600,1000", 50)


def _calibration(resp, y):
    true = np.abs(resp.matrix - y) / np.abs(y)
    u = resp.uncertainty
    assert u.shape == resp.matrix.shape and np.isfinite(u).all()
    return true, u, float(np.mean(true <= 2 * u)), float(np.median(u) / np.median(true))


def test_checks_none_no_bars_and_checks_never_change_the_matrix():
    rig = toy_rig(make_toy())
    plan = explicit_plan("3,48,140", 50)
    none = run_sweep(rig, plan, workers=1, checks="none")
    assert none.uncertainty is None and "uncertainty" not in none.meta
    for checks in ("default", "full", ("windows", "step")):
        r = run_sweep(rig, plan, workers=1, checks=checks)
        # the windows check records earlier and the repeats are extra runs: the measured
        # matrix is bit for bit the one without checks
        assert np.array_equal(r.matrix, none.matrix)
        assert r.uncertainty.shape == (3, 2, 2)
        assert r.meta["runs"] == none.meta["runs"]
        assert set(r.meta["uncertainty"]["median"]) == set(resolve_checks(checks))
    # the free checks add no simulated second; the default's repeats stay within its budget
    # (a plan of one or two run pairs repeats at least one pair, so it may exceed it here)
    assert run_sweep(rig, plan, workers=1, checks="cheap").meta["uncertainty"]["cost"][
        "relative"] == 0.0
    assert run_sweep(rig, plan, workers=1).meta["uncertainty"]["checks"] == list(CHECKS)


def test_unknown_check_is_an_input_error():
    with pytest.raises(InputError, match="unknown check"):
        resolve_checks(["windows", "phase"])
    assert resolve_checks(None) == () and resolve_checks("full")[0] == "conditioning"


def test_nonlinear_toy_full_checks_calibrated_and_amplitude_check_sees_it():
    # the toy with its quadratic term: the third-order compression (2e-4 of Y) dominates
    # the error, which the half-amplitude repeat must find (4/3 of Y(a) - Y(a/2))
    dev = make_toy(ToyParams(nonlinear=0.01))
    r = run_sweep(toy_rig(dev), PLAN, workers=1, checks="full")
    true, _u, cover, ratio = _calibration(r, admittance_msd(dev.ss, r.freq_hz, dev.f1_hz))
    assert true.size >= 48 and np.median(true) > 1e-5  # a real error, far above rounding
    assert cover >= 0.95 and ratio <= 10, (cover, ratio)
    amp = r.meta["uncertainty"]["median"]["amplitude"]
    assert 0.5 <= amp / np.median(true) <= 2.0  # the check measures the error, not a bound
    cost = r.meta["uncertainty"]["cost"]
    assert cost["relative"] >= 1.0  # the half-amplitude repeat of every run is stated


def test_seeded_noise_carried_by_the_conditioning_check():
    # the seeded spectral noise is the error here; the propagation through U^-1 must
    # carry it (Gaussian: |eps| <= 6 sigma everywhere at SAFETY 3, median ratio ~3.6)
    dev = make_toy()
    r = run_sweep(toy_rig(dev), PLAN, workers=1, noise=1e-3, seed=3)
    true, _u, cover, ratio = _calibration(r, admittance_msd(dev.ss, r.freq_hz, dev.f1_hz))
    assert np.median(true) > 1e-4
    assert cover >= 0.95 and 1.0 <= ratio <= 10, (cover, ratio)


def test_paper_sim_full_checks_calibrated_on_transient_and_nonlinearity():
    # paper-sim's error here is the slow loops' transient left after the 1.5 s settling
    # and, with few tones per run (each ~1/4 of the 1 % amplitude), the third-order
    # compression of the same size: the windows check alone covers 89 % of the entries
    # on this plan, the full set all of them
    from apsam.app import models

    rig = scenario_rig("paper-sim")
    r = run_sweep(rig, explicit_plan("-95,8,30,44,49,56,62,140,800", 50), workers=1,
                  checks="full")
    true, _u, cover, ratio = _calibration(r, models.device_admittance(rig.device,
                                                                     r.freq_hz).matrix)
    assert true.size >= 36 and np.median(true) > 1e-6
    assert cover >= 0.95 and ratio <= 10, (cover, ratio)
    med = r.meta["uncertainty"]["median"]
    assert med["windows"] > 1e-6 and med["amplitude"] > 1e-6  # both errors seen


def test_amplitude_auto_flags_and_avoids_the_nonlinear_case():
    # the toy's quadratic term at nonlinear = 0.02: at 2 % the third-order error is
    # 1.5e-2 of Y, at 0.5 % 8e-4 (a^2), at 5 % the run diverges; the linearity check must
    # flag the 2 % sweep, and the design, from 5 %, must come down until the
    # half-amplitude repeat's column error is below the target (the true error then is
    # about the check's, within 3x of the target)
    dev = make_toy(ToyParams(nonlinear=0.02))
    rig = toy_rig(dev)
    plan = explicit_plan("3,20,61,140", 50)
    y = admittance_msd(dev.ss, [float(f) for f in plan.freqs], dev.f1_hz)

    def col_err(r):
        return (np.linalg.norm(r.matrix - y, axis=1) / np.linalg.norm(y, axis=1)).max()

    fixed = run_sweep(rig, plan, workers=1, amplitude=0.02, checks=("amplitude",))
    assert col_err(fixed) > 1e-2 and fixed.uncertainty.max() > 1e-2  # flagged
    auto = run_sweep(rig, plan, workers=1, amplitude="auto", amplitude_max=0.05,
                     linear_target=1e-3)
    d = auto.meta["amplitude_design"]
    assert not d["above_target"] and len(d["rounds"]) >= 2
    assert max(d["amplitude_pu"].values()) < 0.05  # it did come down
    assert col_err(auto) <= 3e-3, col_err(auto)
    assert "amplitude" in auto.meta["uncertainty"]["checks"]
    with pytest.raises(InputError, match="auto"):
        run_sweep(rig, plan, workers=1, amplitude="big")


def test_budget_checks_within_sixty_percent_and_calibrated():
    # the budgeted set: the half-amplitude repeats of a few pairs only, the other points'
    # nonlinearity inferred from their run's injected power; on the nonlinear toy (the
    # compression dominates the error) the bars must still cover the true error
    dev = make_toy(ToyParams(nonlinear=0.01))
    r = run_sweep(toy_rig(dev), explicit_plan("-400:400:10", 50), workers=1, checks="budget")
    true, _u, cover, ratio = _calibration(r, admittance_msd(dev.ss, r.freq_hz, dev.f1_hz))
    assert true.size >= 300 and np.median(true) > 1e-5
    assert cover >= 0.95 and ratio <= 10, (cover, ratio)
    cost = r.meta["uncertainty"]["cost"]
    # every run's half-amplitude repeat alone would be 1.0: the inference did the rest
    assert cost["relative"] <= 0.6
