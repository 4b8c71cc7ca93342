"""Sparse measured sets (issue 25, items 3 and 5): the assessment on bench-like scans.

Families (:mod:`apsam.synthetic.families`): 40/50/60 log-spaced dq frequencies over
0.1-1000 Hz, f1 50 or 60 Hz, no point at f1, noise 0 / 0.5 / 2 % (undeclared: estimated from
the data, as for a bench file), stable and unstable, |sigma| from 0.2 to 10 1/s. Truth: the
closed loop's eigenvalues (exact zeros of D), independent of the assessment.

Minimums: no confident wrong verdict on any family; clean plans with |sigma| >= 1 and the
critical zero inside the band resolved and right in >= 80 % (the issue's acceptance) on 50
and 60 points; noisy families at the minimums below (measured fractions, a little lower);
every unresolved verdict on 50/60 points names where to measure; no false "D has RHP poles"
claim on 50/60 points. The known defect is a strict xfail (a resonance past the end at
2 % called stable): it names its cause and turns into a failure when it is mended, so that the
marker
is removed and the minimum raised.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from apsam.frames import from_msd
from apsam.synthetic import devices as sy
from apsam.synthetic import families as sf

#: Cases per recipe here (the benchmark runs more): ~0.4 s per assessment, 3 noise levels;
#: about 70 s of CPU in all, split over two workers. The pooled clean test needs >= 15 cases
#: with 50/60 points in its domain (16 at these sizes).
SIZES = {"spread": 15, "small": 6, "low": 10, "high": 6, "beyond": 6, "series-c": 10}

#: Fewest resolved-and-right cases (fraction of the family, all plans) per recipe and noise.
#: Measured at these sizes on 2026-12-22 (issue 25 item 3; 15/6/10/6/6/10 cases):
#: spread 11, 7, 4 of 15; small 2, 0, 0 of 6; low 6, 4, 5 of 10; high 2, 0, 0 of 6; beyond
#: 1, 0, 0 of 6; series-c 6, 4, 3 of 10 (0, 0.5, 2 %). Each minimum is about one case below,
#: so that one verdict moved by rounding or by a neighbouring change does not fail the test
#: while a lost class of cases does (measured before the 40-point plans' end slopes were
#: mended; they are higher now). Why they are low: at 0.5-2 % noise most |sigma| <= 3
#: zeros on 50-60 points are within 3 uncertainties of the axis, a true "not significant"
#: (the assessment must not guess there); |sigma| <= 0.5 (small) and zeros where the plan's
#: spacing is tens of Hz (high) or past the data (beyond) are for "never wrong", not for
#: resolution.
MIN_RIGHT = {
    "spread": {0.0: 0.65, 0.005: 0.40, 0.02: 0.20},
    "small": {0.0: 0.15, 0.005: 0.0, 0.02: 0.0},
    "low": {0.0: 0.50, 0.005: 0.30, 0.02: 0.40},
    "high": {0.0: 0.15, 0.005: 0.0, 0.02: 0.0},
    "beyond": {0.0: 0.0, 0.005: 0.0, 0.02: 0.0},
    "series-c": {0.0: 0.50, 0.005: 0.30, 0.02: 0.20},
}

#: The one unresolved reason that names no frequency on 50/60 points today: the critical
#: pole's margin within 3 uncertainties (apsam.verdict.rules._check_pole gives no interval; see
#: test_not_significant_margins_name_where_to_measure).
NOT_SIGNIFICANT = "the margin is not significant"

#: Recipes whose every case has |sigma| >= 1 and its critical zero inside the band.
CLEAN_DOMAIN = ("spread", "low", "series-c")


@functools.cache
def family_cases(recipe: str) -> tuple:
    return tuple(sf.cases(recipe, SIZES[recipe]))


@functools.cache
def records(recipe: str) -> dict:
    """Every case of ``recipe`` at every noise level, read against the truth."""
    return {rel: [sf.assess_case(c, rel) for c in family_cases(recipe)] for rel in sf.NOISES}


def test_truth_is_exact_by_construction():
    """The zeros are zeros of D (evaluated directly, not through the assessment), the
    placed sigma is the rightmost real part, the device is stable, and the plan is the
    bench's: log-spaced, no point at f1, both sides of f1 in the MSD."""
    for recipe in sf.RECIPES:
        case = family_cases(recipe)[0]
        assert np.max(case.device.poles_dq().real) < 0  # stable on its own: D has no RHP pole
        z = case.zeros
        d0 = sy.determinant_at(case.device, z, case.f1_hz, sf.R_OHM, sf.L_H, case.c_f)
        # scale: |D| one unit off each zero (D is O(1) to O(100) there); the eigenvalues are
        # exact to ~1e-12 relative, D's slope makes that <= 1e-6 of the scale
        d1 = sy.determinant_at(case.device, z + 1.0, case.f1_hz, sf.R_OHM, sf.L_H, case.c_f)
        assert np.all(np.abs(d0) <= 1e-6 * np.abs(d1)), recipe
        sigmas = sf.SIGMAS[recipe]
        assert abs(case.sigma - sigmas[case.index % len(sigmas)]) < 1e-6, recipe
        assert case.truth == int(np.sum(z.real > 0))
        f = case.response().freq_hz
        assert f.size == 2 * case.dq_freq_hz().size
        assert np.min(np.abs(f - case.f1_hz)) >= sf.F_LO_HZ - 1e-9
        assert np.isclose(f[-1] - case.f1_hz, sf.F_HI_HZ) and np.isclose(
            case.f1_hz - f[0], sf.F_HI_HZ)


@pytest.mark.parametrize("rel", [0.005, 0.02])
def test_noise_is_the_stated_level(rel):
    """The RMS complex relative error of the dq entries is ``rel`` (200 complex draws on 50
    points: the RMS is within ~5 % of its value at 1 sigma; 15 % allowed)."""
    case = next(c for c in family_cases("spread") if c.n_points == 50)
    f, y = from_msd(*_msd(case.response(rel)), "dq", case.f1_hz)
    exact = case.device.transfer(2j * np.pi * f)
    err = np.sqrt(np.mean(np.abs(y / exact - 1.0) ** 2))
    assert abs(err / rel - 1.0) < 0.15


def _msd(resp):
    return resp.freq_hz, resp.matrix


@pytest.mark.parametrize("recipe", sf.RECIPES)
def test_family(recipe):
    """No confident wrong verdict at any noise; resolved-and-right at least the minimum;
    every unresolved verdict on 50 or 60 points names a frequency to measure at."""
    recs = records(recipe)
    for rel, rs in recs.items():
        wrong = [(r.case.index, r.rhp_zeros, r.case.truth) for r in rs if r.outcome == "wrong"]
        assert not wrong, (recipe, rel, wrong)
        right = sum(r.outcome == "right" for r in rs) / len(rs)
        assert right >= MIN_RIGHT[recipe][rel], (recipe, rel, right)
        silent = [(r.case.index, r.first_reason) for r in rs if r.outcome == "unresolved"
                  and r.case.n_points != 40 and not r.names_where
                  and not any(NOT_SIGNIFICANT in w for w in r.notes)]
        assert not silent, (recipe, rel, silent)
    assert len(recs[0.0]) >= SIZES[recipe] - 1  # the recipe builds (nearly) all its cases


def test_clean_sparse_plans_with_sigma_above_one_are_resolved_and_right():
    """The issue's acceptance: clean 50/60-point plans, |sigma| >= 1, critical zero inside
    the band: >= 80 % resolved and right (pooled over the recipes of that domain)."""
    rs = [r for recipe in CLEAN_DOMAIN for r in records(recipe)[0.0]
          if r.case.n_points != 40 and abs(r.case.sigma) >= 1.0 and r.case.in_band]
    assert len(rs) >= 15
    right = sum(r.outcome == "right" for r in rs) / len(rs)
    assert right >= 0.8, right


def test_forty_point_plans_are_resolved():
    """40 log points over four decades hold one sample in the outer 20 % of each end: the
    end slopes read the outermost 3 (:data:`apsam.winding.idta.END_SAMPLES`), else the closure was a
    turn off and every such case unresolved (0 of 20 before; 18 of 20 clean cases right
    after, measured on the spread family)."""
    rs = [r for r in records("spread")[0.0] if r.case.n_points == 40]
    assert len(rs) >= 3
    assert sum(r.outcome == "right" for r in rs) / len(rs) >= 0.8
    assert not any(r.rhp_pole_claim for r in rs)


def test_no_false_rhp_pole_claims_on_fifty_and_sixty_points():
    """Every device is stable and every grid passive: "D has RHP poles" is false. Measured
    on 2026-12-22 before the closure's change in apsam.assess: claimed on a zero just past
    the data's end (beyond, case 4, dq 1068 Hz) and on a noisy path near f1 (spread, 2 %)."""
    rs = [r for recipe in ("spread", "beyond") for rel in sf.NOISES
          for r in records(recipe)[rel] if r.case.n_points != 40]
    assert len(rs) >= 30
    assert not any(r.rhp_pole_claim for r in rs)


def test_not_significant_margins_name_where_to_measure():
    rs = [r for rel in (0.005, 0.02) for r in records("spread")[rel]
          if r.outcome == "unresolved" and r.case.n_points != 40]
    assert all(r.names_where for r in rs)


@pytest.mark.xfail(strict=True, reason=(
    "a lightly damped resonance 40-50 % past the data's end (critical zero +1 and +3 1/s at "
    "dq 1430-1470 Hz, data to 1000 Hz): at 2 % noise on 60 points its effect on the band is "
    "within the noise (measured: the end misfit on 12 samples per end z ~ 0.5; the end slope "
    "of |D| 1.6-1.8 as in cases resolved right; a model with two more poles no further from "
    "the accepted one past the end than in right cases): resolved 'stable' for a truth of 2"))
def test_resonance_past_the_end_at_two_percent_is_not_called_stable():
    cases = {c.index: c for c in sf.cases("beyond", 23)}
    for index in (17, 22):
        r = sf.assess_case(cases[index], 0.02)
        assert r.outcome != "wrong", (index, r.rhp_zeros, r.case.truth)
