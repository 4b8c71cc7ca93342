"""Improper devices (issue 25, items 2 and 5): a converter with a shunt capacitance at its
terminals on an inductive grid, the exact zeros of D known by construction.

Truth: :mod:`apsam.synthetic.filters` (the closed loop's eigenvalues, checked here against
``det(I + Z Y)`` itself). Families: the grid-L / device-C resonance stable or unstable,
inside the data (200-600 Hz dq, data to +-1000 Hz MSD at 2 Hz) or beyond them (1200-3000 Hz);
clean data and 0.5 % / 2 % relative noise (seeded, undeclared: the assessment estimates it).

What must hold (minimums, measured values in the comments):

* never "D has RHP poles" (every device here is stable by construction: its admittance's
  poles are the converter's, all in the LHP, and a passive RC), never a confident wrong
  verdict;
* LC resonance inside the data: resolved and right in at least :data:`MIN_RESOLVED` of each
  family, the critical pole reported being the LC zero, within 3 of its reported
  uncertainties of the exact one in every resolved case (the unstable family: count 2);
* beyond the data: never resolved, always naming a frequency to scan to past the data's end.
"""

import functools
import re
import warnings

import numpy as np
import pytest

from apsam.assess import assess
from apsam.grid import SeriesRLC
from apsam.model.improper import GROWTH_SLOPE, end_growth
from apsam.model.realisation import series_rlc_admittance, transmission_zeros
from apsam.model.route import model_route
from apsam.model.vector_fit import StateSpace
from apsam.msd import A_MSD, A_MSD_INV
from apsam.response import FrequencyResponse
from apsam.synthetic import cases as sc
from apsam.synthetic import devices as sy
from apsam.synthetic import filters as sf

GRID = SeriesRLC(sf.R_OHM, sf.L_H)
F1 = sf.F1_HZ
TWO_PI = 2.0 * np.pi
N_IN, N_BEYOND = 10, 5

#: At 2 % noise only the first cases of each family: there the local critical-pole estimate
#: (one local fit per crossing, ~340 crossings of the noisy path near the LC dip) costs ~2 s
#: CPU a case, 85 % of the assessment.
N_NOISY = {"-in": 6, "-beyond": 3}
NOISES = (0.0, 0.005, 0.02)

#: Resolved-and-right share required where the LC zero lies inside the data, per family and
#: noise level. Measured (2026-12-22, 10 cases each): clean 10/10 in both; 0.5 % 8/10 (stable)
#: and 9/10 (unstable); 2 % 0/10 (stable: the LC zero's -30 to -60 1/s is within 3 of its
#: 18-40 1/s uncertainties, the data do not suffice) and 6/10 (unstable, +100 to +400 1/s;
#: 4 of the 6 cases tested).
MIN_RESOLVED = {("stable-in", 0.0): 0.9, ("stable-in", 0.005): 0.8, ("stable-in", 0.02): 0.0,
                ("unstable-in", 0.0): 0.9, ("unstable-in", 0.005): 0.8,
                ("unstable-in", 0.02): 0.5}

#: Share of the cases (resolved or not) whose reported critical pole is the LC zero within 3
#: of its reported uncertainties. Measured: 10/10 clean and at 0.5 %; at 2 % 7/10 (stable:
#: the others' critical pole is another, insignificant zero, so the case is unresolved) and
#: 10/10 (unstable). Of the 6 stable cases tested at 2 %: 4 with this machine's kernels, 3
#: with OpenBLAS's Sandybridge kernels and numba's generic CPU (which of the insignificant
#: zeros is rightmost in an unresolved case is decided by rounding), so the floor is one case
#: below the lower: 2 of 6. A resolved case must name the LC zero whatever the machine (the
#: assertion in the loop).
MIN_FOUND = {("stable-in", 0.0): 0.9, ("stable-in", 0.005): 0.8, ("stable-in", 0.02): 0.3,
             ("unstable-in", 0.0): 0.9, ("unstable-in", 0.005): 0.8,
             ("unstable-in", 0.02): 0.6}


@functools.cache
def family(name):
    return tuple(sf.cases(name, N_IN if name.endswith("-in") else N_BEYOND))


def noisy(case, rel, i):
    f = sf.plan(2.0)
    y = case.response(f).matrix
    if rel:
        rng = np.random.default_rng([25, int(rel * 1e4), list(sf.FAMILIES).index(case.name), i])
        eps = rng.standard_normal(y.shape) + 1j * rng.standard_normal(y.shape)
        y = y * (1 + rel * eps / np.sqrt(2))
    return FrequencyResponse(f, y, F1)


def run(case, rel, i):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return assess(noisy(case, rel, i), GRID)


def claims_rhp_poles(a):
    return any("D has RHP poles" in w for w in a.warnings)


# -- the generator's truth ------------------------------------------------------------------

@pytest.mark.parametrize("name", list(sf.FAMILIES))
def test_generator_zeros_are_zeros_of_d(name):
    # independent of the eigenvalue problem: D(z) from the transfer, a Newton step from each
    # exact zero below 1e-7 of its modulus (the eigenvalues are good to rounding, ~1e-12)
    for case in family(name)[:4]:
        for z in case.zeros:
            h = 1e-6 * abs(z)
            d0 = sf.determinant_at(case.device, np.array([z]))[0]
            dd = (sf.determinant_at(case.device, np.array([z + h]))[0]
                  - sf.determinant_at(case.device, np.array([z - h]))[0]) / (2 * h)
            assert abs(d0 / dd) <= 1e-7 * abs(z)
        # D ~ c s^4: zeros = device poles (converter and damping branch) + 4
        n_poles = case.device.conv.a.shape[0] + (2 if case.device.r_d is not None else 0)
        assert case.zeros.size == n_poles + 4
        assert np.all(case.device.conv.poles_dq().real < 0)


def exact_msd_model(dev):
    """The generator's device as an MSD state space with the s E term (no fit)."""
    w1 = TWO_PI * F1
    a, b, c = dev.conv.a, dev.conv.b, dev.conv.c
    d = dev.c_f * w1 * sy.J2
    if dev.r_d is not None:
        g, cd = 1.0 / dev.r_d, dev.c_d
        n = a.shape[0]
        a = np.block([[a, np.zeros((n, 2))], [np.zeros((2, n)), -w1 * sy.J2 - g / cd * np.eye(2)]])
        b = np.vstack([b, g / cd * np.eye(2)])
        c = np.hstack([c, -g * np.eye(2)])
        d = d + g * np.eye(2)
    e = dev.c_f * np.eye(2)
    n = a.shape[0]
    return StateSpace(a + 1j * w1 * np.eye(n), b @ A_MSD_INV, A_MSD @ c,
                      A_MSD @ (d - 1j * w1 * e) @ A_MSD_INV, A_MSD @ e @ A_MSD_INV)


@pytest.mark.parametrize("name", ["stable-in", "unstable-beyond"])
def test_descriptor_pencil_gives_the_exact_zeros(name):
    # the improper device closed with the grid's states: a descriptor pencil whose finite
    # eigenvalues are the exact zeros (to 1e-8 relative: rounding of two eigenproblems)
    for case in family(name)[:4]:
        dev = exact_msd_model(case.device)
        s = 1j * TWO_PI * np.array([-700.0, 133.0, 910.0])
        assert np.allclose(dev.transfer(s), case.device.admittance_msd_at(s, F1), rtol=1e-12)
        z = transmission_zeros(dev + series_rlc_admittance(sf.R_OHM, sf.L_H, None, F1))
        assert z.size == case.zeros.size
        for zt in case.zeros:
            assert np.min(np.abs(z - zt)) <= 1e-8 * abs(zt)


@pytest.mark.parametrize("name", ["stable-in", "unstable-in"])
def test_improper_fit_recovers_the_exact_zeros(name):
    # clean data: the model is improper and its zeros (in the data band) are the exact ones to
    # 1e-6 relative (exact data are fitted to ~1e-15; measured error ~1e-10)
    f = sf.plan(2.0)
    for case in family(name)[:3]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            m = model_route(f, case.response(f).matrix, F1, GRID, 1e-12)
        assert m.improper and m.converged
        zs = np.array([z.zero for z in m.zeros])
        for zt in case.zeros[np.abs(case.zeros.imag / TWO_PI) < 1000.0]:
            assert np.min(np.abs(zs - zt)) <= 1e-6 * abs(zt)


def test_proper_scans_never_try_the_improper_fit():
    # the acceptance classes (strictly proper or constant-conductance devices) keep their
    # model: the growth that makes the improper fit a candidate is not seen there
    for name in sc.CLASSES:
        for case in sc.cases(name, 2):
            f = sc.plan(1.0, case.c_f)
            lo, hi = end_growth(f, case.response(f).matrix, sc.F1_HZ)
            assert max(lo, hi) <= GROWTH_SLOPE


# -- the assessment -------------------------------------------------------------------------

def cases_at(name, rel):
    cases = family(name)
    return cases if rel < 0.02 else cases[:N_NOISY["-in" if name.endswith("-in") else "-beyond"]]


@pytest.mark.parametrize("rel", NOISES)
@pytest.mark.parametrize("name", ["stable-in", "unstable-in"])
def test_in_data_family(name, rel):
    right, found = 0, 0
    cases = cases_at(name, rel)
    for i, case in enumerate(cases):
        a = run(case, rel, i)
        assert not claims_rhp_poles(a), a.warnings
        cp = a.critical_pole
        ok = False
        if cp is not None and cp.uncertainty is not None:
            # the LC zero or its MSD mirror (the same dq mode); 1e-6 relative for clean data,
            # whose uncertainty is rounding
            exact = min((case.lc_zero, complex(case.lc_zero.real, 2 * TWO_PI * F1
                                               - case.lc_zero.imag)),
                        key=lambda z, cp=cp: abs(z - cp.zero))
            ok = (abs(cp.real - exact.real) <= 3 * cp.uncertainty[0] + 1e-6 * abs(exact)
                  and abs(cp.imag - exact.imag) <= 3 * cp.uncertainty[1] + 1e-6 * abs(exact))
        found += ok
        if not a.resolved:
            continue
        # never a confident wrong verdict, and a resolved one names the LC zero
        assert a.rhp_zeros == case.truth, (i, a.rhp_zeros, case.truth, a.warnings)
        assert ok, (i, cp, case.lc_zero)
        right += 1
    assert right / len(cases) >= MIN_RESOLVED[(name, rel)], (right, len(cases))
    assert found / len(cases) >= MIN_FOUND[(name, rel)], (found, len(cases))


SCAN_TO = re.compile(r"extend the scan to (-?\d+) Hz")


@pytest.mark.parametrize("rel", NOISES)
@pytest.mark.parametrize("name", ["stable-beyond", "unstable-beyond"])
def test_beyond_data_family(name, rel):
    for i, case in enumerate(cases_at(name, rel)):
        a = run(case, rel, i)
        assert not claims_rhp_poles(a), a.warnings
        assert not a.resolved, (i, a.rhp_zeros, case.truth)
        targets = [abs(int(x)) for w in a.warnings for x in SCAN_TO.findall(w)]
        assert targets and max(targets) > 1000, a.warnings


def test_counter_clockwise_without_evidence_is_no_rhp_pole_claim():
    # the old reading: the closure from the ends' slopes (no model) winds a stable improper
    # device counter-clockwise; that is said, with the closure in doubt, never "D has RHP poles"
    from apsam.assess import prepare, read_path

    seen = 0
    for i, case in enumerate(family("stable-beyond")):
        prep = prepare(noisy(case, 0.0, i), GRID, "admittance", "auto")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            path = read_path(prep, "admittance", 0.0, None)
        ccw = [w for w in path.hard if "counter-clockwise" in w]
        if ccw:
            seen += 1
            assert path.count is None
            assert "D has RHP poles" not in ccw[0] and "closure" in ccw[0], ccw[0]
    # measured: 5 of 5 (the bug of issue 25: "D winds 1 time net counter-clockwise")
    assert seen >= 3
