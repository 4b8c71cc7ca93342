"""GNC cross-check: eigenvalues, branch tracking, encirclement counts vs exact zeros."""

import numpy as np
import pytest

from apsam import gnc as g
from apsam import synthetic as sy
from apsam.assess import axis_pole_alphas
from apsam.grid import SeriesRLC

F1 = 50.0


def test_eig2_matches_numpy():
    rng = np.random.default_rng(0)
    m = rng.standard_normal((50, 2, 2)) + 1j * rng.standard_normal((50, 2, 2))
    ours = np.sort_complex(g.eig2(m))
    ref = np.sort_complex(np.linalg.eigvals(m))
    # closed form vs LAPACK on O(1) matrices: agreement to rounding (1e-12 absolute)
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_tracking_undoes_random_swaps():
    t = np.linspace(0.0, 1.0, 400)
    # two smooth loci that pass close to each other (closest distance 0.05 at t = 0.5)
    a = np.exp(2j * np.pi * t) + 0.025j
    b = np.exp(2j * np.pi * t)[::-1].conj() - 0.025j
    loci = np.stack([a, b], axis=1)
    rng = np.random.default_rng(1)
    swap = rng.random(t.size) < 0.5
    mixed = np.where(swap[:, None], loci[:, ::-1], loci)
    tracked = g.track_branches(mixed)
    if abs(tracked[0, 0] - a[0]) > 1e-12:
        tracked = tracked[:, ::-1]
    np.testing.assert_array_equal(tracked, loci)


def exact_case(seed, c_f, sigma):
    dev = sy.random_device(np.random.default_rng(seed), damping=(0.3, 0.6))
    return sy.place_critical_zero(dev, F1, 0.05, 1e-3, c_f, sigma)[0]


@pytest.mark.parametrize("c_f", [None, 2e-3])
@pytest.mark.parametrize("sigma", [0.3, -0.15])
def test_gnc_counts_exact_rhp_zeros(c_f, sigma):
    seed = 0
    dev = exact_case(seed, c_f, sigma)
    grid = SeriesRLC(0.05, 1e-3, c_f)
    f = np.arange(-1000.0, 1000.25, 0.5)
    poles = grid.axis_poles_hz(F1)
    keep = np.abs(f - F1) > 1e-9
    for fp in poles:
        keep &= np.abs(f - fp) > 1e-9
    f = f[keep]
    res, converged = g.gnc(f, grid.impedance(f, F1), sy.admittance_msd(dev, f, F1), F1, poles,
                           axis_pole_alphas(f, poles))
    truth = int(np.sum(sy.closed_loop_zeros_msd(dev, F1, 0.05, 1e-3, c_f).real > 0))
    assert converged
    assert res.rhp_zeros == truth
    assert res.eigenloci.shape[1] == 2
