"""Critical-zero estimation (apsam.critical_pole.estimate) against exact references.

References: (i) D that is exactly linear in s, whose zero is known; (ii) exact synthetic
device + grid cases, whose zeros are eigenvalues of the closed loop
(:func:`apsam.synthetic.devices.closed_loop_zeros_msd`), independent of any frequency sampling.
"""

from __future__ import annotations

import itertools
import json
from decimal import Decimal
from pathlib import Path

import numpy as np
import pytest

from apsam.critical_pole import estimate as cp
from apsam.errors import InputError
from apsam.grid import MeasuredGrid, SeriesRLC
from apsam.response import FrequencyResponse
from apsam.results import Crossing
from apsam.synthetic import devices as sy

F1 = 50.0
TWO_PI = 2.0 * np.pi
SEED_TABLES = Path(__file__).resolve().parents[1] / ".." / "shared" / "reference" / (
    "seed_tables.json")


# ------------------------------------------------------------------------------------------
# eq. damping on exactly linear D
# ------------------------------------------------------------------------------------------
def linear_d(omega, z_o, slope):
    """D(jw) = (jw - z_o) * slope, exactly linear in s."""
    return (1j * omega - z_o) * slope


@pytest.mark.parametrize("z_o", [-0.3 + 348.0j, 0.26 + 31.0j, -2.0 + 600.0j])
@pytest.mark.parametrize("slope", [0.116 - 0.129j, -0.985 + 1.131j, 3.0 + 0.2j])
def test_damping_exact_on_linear_d(z_o, slope):
    a, b = slope.real, slope.imag
    # the Im D = 0 crossing of the linear model, solved by hand: (w - w_o) a = sigma_o b
    w_cross = z_o.imag + z_o.real * b / a
    d = linear_d(w_cross, z_o, slope)
    assert abs(d.imag) <= 1e-12 * abs(slope) * abs(z_o)
    # rounding only: relative 1e-12 of |z_o|
    assert abs(cp.damping_zero(w_cross, d.real, a, b) - z_o) <= 1e-12 * abs(z_o)
    # the general form holds at any axis point
    for w in (z_o.imag - 7.0, z_o.imag + 3.0):
        assert abs(cp.linear_model_zero(w, linear_d(w, z_o, slope), a, b) - z_o) <= (
            1e-12 * abs(z_o))
    # eq. cal_a_b recovers a and b from two axis samples (exact for a linear D)
    w0, w1 = 300.0, 300.0 + TWO_PI * 0.1
    a_fd, b_fd = cp.slopes_ab(w0, linear_d(w0, z_o, slope), w1, linear_d(w1, z_o, slope))
    assert np.allclose([a_fd, b_fd], [a, b], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("method", ["linear", "cubic", "lagrange"])
def test_seed_options_exact_on_linear_d(method):
    # every resampling reproduces a linear function, so the whole seed chain is exact
    z_o, slope = 0.26 + 1j * TWO_PI * 30.3, 0.3 - 0.7j
    f = np.arange(20.0, 41.0, 1.0)
    est = cp.seed_estimate(f, linear_d(TWO_PI * f, z_o, slope), method)
    # rounding of the 0.1 Hz resampling and a fit: 1e-9 relative to |z_o|
    assert abs(est.zero - z_o) <= 1e-9 * abs(z_o)
    assert np.isclose(est.a, slope.real, rtol=1e-9) and np.isclose(est.b, slope.imag, rtol=1e-9)


# ------------------------------------------------------------------------------------------
# The seed's tables against eq. damping
# ------------------------------------------------------------------------------------------
#: Which rows of the seed's critical-pole tables agree with eq. damping applied to their own
#: (f, Re D, a, b), allowing for the rounding of every printed digit (the numbers are in the
#: docstring of apsam.critical_pole.estimate). sigma: "agrees" (within the rounding), "within 1 %"
#: (not within the rounding: probably computed from unrounded inputs), "disagrees".
#: w_o: which sign of the correction ``-/+ sigma_o b / a`` reproduces it within the rounding:
#: "eq" (the printed ``w - sigma_o b/a``), "flipped" (``w + sigma_o b/a``), "either", "neither".
RECORDED_VERDICTS = {
    ("tab_omega_damp_simulation", "0.15"): ("disagrees", "either"),
    ("tab_omega_damp_simulation", "0.1"): ("within 1 %", "flipped"),
    ("tab_omega_damp", "1000"): ("agrees", "flipped"),
    ("tab_omega_damp", "800"): ("agrees", "flipped"),
    ("tab_omega_damp", "600"): ("agrees", "flipped"),
    ("mis_cri_z", "with off-diagonal admittance"): ("agrees", "either"),
    ("mis_cri_z", "without off-diagonal admittance"): ("agrees", "either"),
    ("imp_cri_z", "0.15"): ("within 1 %", "either"),
    ("imp_cri_z", "0.1"): ("disagrees", "either"),
}


def half_ulp(text: str) -> float:
    """Half a unit in the last printed digit of a decimal string."""
    return 0.5 * float(Decimal(1).scaleb(Decimal(text).as_tuple().exponent))


def eq_damping_range(f_txt, re_txt, a_txt, b_txt, flip=False):
    """Range of (sigma, w_o) over the rounding box of the printed inputs (all corners)."""
    centre = [float(t) for t in (f_txt, re_txt, a_txt, b_txt)]
    halves = [half_ulp(t) for t in (f_txt, re_txt, a_txt, b_txt)]
    sig, w_o = [], []
    for signs in itertools.product((-1.0, 0.0, 1.0), repeat=4):
        f, re, a, b = (c + s * h for c, s, h in zip(centre, signs, halves, strict=True))
        z = cp.damping_zero(TWO_PI * f, re, a, -b if flip else b)
        sig.append(z.real)
        w_o.append(z.imag)
    return (min(sig), max(sig)), (min(w_o), max(w_o))


def within(value_txt, rng):
    v, h = float(value_txt), half_ulp(value_txt)
    return rng[0] - h <= v <= rng[1] + h


def verdict(row):
    _, f, re, a, b, (sig_txt, w_txt) = row
    s_rng, w_rng = eq_damping_range(f, re, a, b)
    _, w_rng_flip = eq_damping_range(f, re, a, b, flip=True)
    if within(sig_txt, s_rng):
        sigma = "agrees"
    elif abs(float(sig_txt) - np.mean(s_rng)) <= 0.01 * abs(float(sig_txt)):
        sigma = "within 1 %"
    else:
        sigma = "disagrees"
    w_eq, w_flip = within(w_txt, w_rng), within(w_txt, w_rng_flip)
    w_o = {(True, True): "either", (True, False): "eq", (False, True): "flipped",
           (False, False): "neither"}[(w_eq, w_flip)]
    return sigma, w_o


def test_seed_tables_against_eq_damping():
    if not SEED_TABLES.exists():
        pytest.skip(f"seed tables not found at {SEED_TABLES} (not part of the repository)")
    # keep the printed digits: numbers are read as strings
    tables = json.loads(SEED_TABLES.read_text(), parse_float=str, parse_int=str)
    found = {}
    for name in ("tab_omega_damp_simulation", "tab_omega_damp", "mis_cri_z", "imp_cri_z"):
        for row in tables[name]["rows"]:
            found[(name, str(row[0]))] = verdict(row)
    assert found == RECORDED_VERDICTS


# ------------------------------------------------------------------------------------------
# Exact synthetic cases
# ------------------------------------------------------------------------------------------
R_OHM, L_H = 0.05, 1e-3
SIGMAS = (-0.3, -0.15, -0.05, 0.05, 0.26)
#: name -> (device seed, random_device options, grid capacitance F, band Hz)
CASES = {
    "RL": (0, {}, None, (-50.0, 150.0)),
    "RLC": (0, {}, 5e-3, (-50.0, 150.0)),
    # a lightly damped zero near 4.3 Hz, next to the capacitor's pole at 0 Hz, like the
    # seed's HIL case; the band stops below f1 so that zero (not its 95.7 Hz mirror) counts
    "RLC-5Hz": (16, {"conductance": 0.1, "mode_hz": (40.0, 50.0)}, 2.8e-3, (1.0, 45.0)),
}


def build_case(name, sigma, spacing_hz):
    """(device response, grid, exact zeros of D (both MSD mirrors)) for a case."""
    seed, options, c_f, (f_lo, f_hi) = CASES[name]
    device = sy.random_device(np.random.default_rng(seed), **options)
    device, zero = sy.place_critical_zero(device, F1, R_OHM, L_H, c_f, sigma)
    grid = SeriesRLC(R_OHM, L_H, c_f)
    f = np.arange(f_lo, f_hi + 1e-9, spacing_hz)
    leave_out = [F1, *grid.axis_poles_hz(F1)]
    f = f[np.all(np.abs(f[:, None] - np.array(leave_out)[None, :]) > 1e-9, axis=1)]
    truths = np.array([zero, complex(zero.real, 2 * TWO_PI * F1 - zero.imag)])
    return sy.admittance_response(device, f, F1), grid, device, truths


def error(est, truths):
    """|d sigma|, |d omega| to the nearest exact zero."""
    t = truths[np.argmin(np.abs(truths - est.zero))]
    return abs(est.real - t.real), abs(est.imag - t.imag)


def test_hil_like_case_is_near_5hz_and_lightly_damped():
    resp, _, _, truths = build_case("RLC-5Hz", -0.05, 1.0)
    in_band = truths[(truths.imag / TWO_PI > resp.freq_hz[0])
                     & (truths.imag / TWO_PI < resp.freq_hz[-1])]
    assert len(in_band) == 1 and 3.0 < in_band[0].imag / TWO_PI < 6.0


@pytest.mark.parametrize("spacing_hz", [1.0, 2.0])
@pytest.mark.parametrize("sigma", SIGMAS)
@pytest.mark.parametrize("case", list(CASES))
def test_default_estimator_accuracy(case, sigma, spacing_hz):
    resp, grid, _, truths = build_case(case, sigma, spacing_hz)
    est = cp.estimate_critical_pole(resp, grid)
    assert est is not None and est.estimator == cp.DEFAULT
    d_sigma, d_omega = error(est, truths)
    # the brief's acceptance: 0.01 1/s and 0.2 rad/s (asked at 1 Hz; we hold it at 2 Hz too)
    assert d_sigma <= 0.01 and d_omega <= 0.2
    # on exact data the reported uncertainty must cover the error (3 sigma)
    assert d_sigma <= 3 * est.uncertainty[0] and d_omega <= 3 * est.uncertainty[1]
    # the seed's three options, for the record: the default must beat each of them
    for name in ("linear", "cubic", "lagrange"):
        other = cp.estimate_critical_pole(resp, grid, estimator=name)
        if other is not None:
            o_sigma, o_omega = error(other, truths)
            assert np.hypot(d_sigma, d_omega) < np.hypot(o_sigma, o_omega), name


def test_least_norm_sample_on_another_loop():
    # found by scanning seeds: with this series-compensated case the sample of least |D| sits
    # on another near-axis loop, so the seed's rule anchors far from the critical zero; the
    # candidate search of "yfit" still finds it
    seed, c_f = 15, 5e-3
    device = sy.random_device(np.random.default_rng(seed))
    device, zero = sy.place_critical_zero(device, F1, R_OHM, L_H, c_f, -0.05)
    grid = SeriesRLC(R_OHM, L_H, c_f)
    f = np.arange(-50.0, 151.0, 1.0)
    f = f[(np.abs(f - F1) > 1e-9) & (np.abs(f) > 1e-9) & (np.abs(f - 2 * F1) > 1e-9)]
    resp = sy.admittance_response(device, f, F1)
    truths = np.array([zero, complex(zero.real, 2 * TWO_PI * F1 - zero.imag)])
    seed_way = cp.estimate_critical_pole(resp, grid, estimator="linear")
    # "far": more than 10 rad/s from both exact zeros (the loops are ~100 rad/s apart)
    assert np.min(np.abs(truths - seed_way.zero)) > 10.0
    d_sigma, d_omega = error(cp.estimate_critical_pole(resp, grid), truths)
    assert d_sigma <= 0.01 and d_omega <= 0.2


def test_zero_next_to_capacitor_pole():
    # found by scanning seeds: the critical zero sits 0.2 Hz from the series C's pole of D at
    # 2 f1 (and its mirror 0.2 Hz from the 0 Hz pole); with samples 2 Hz apart Newton needs
    # the known poles divided out (LocalModel.regular) to reach it
    device = sy.random_device(np.random.default_rng(15))
    device, zero = sy.place_critical_zero(device, F1, R_OHM, L_H, 5e-3, 0.26)
    assert abs(zero.imag / TWO_PI - 2 * F1) < 0.5
    grid = SeriesRLC(R_OHM, L_H, 5e-3)
    f = np.arange(-50.0, 151.0, 2.0)
    f = f[(np.abs(f - F1) > 1e-9) & (np.abs(f) > 1e-9) & (np.abs(f - 2 * F1) > 1e-9)]
    resp = sy.admittance_response(device, f, F1)
    truths = np.array([zero, complex(zero.real, 2 * TWO_PI * F1 - zero.imag)])
    d_sigma, d_omega = error(cp.estimate_critical_pole(resp, grid), truths)
    assert d_sigma <= 0.01 and d_omega <= 0.2


def test_reported_columns_follow_eq_damping():
    resp, grid, device, _ = build_case("RL", -0.05, 1.0)
    est = cp.estimate_critical_pole(resp, grid)
    assert est.to_json()["estimator"] == "yfit"
    # the anchor is an Im D = 0 crossing; check it and the slopes on the exact D
    w = TWO_PI * est.freq_hz
    step = 1e-4  # rad/s; central difference of an analytic D, truncation ~1e-9 relative
    d_exact = sy.determinant_at(device, 1j * np.array([w, w - step, w + step]), F1, R_OHM,
                                L_H)
    slope = (d_exact[2] - d_exact[1]) / (2 * step)  # dD/dw = -b + j a
    # the fit error at 1 Hz spacing is ~1e-5 relative (the zero is found to ~1e-5 rad/s),
    # so Im D at the anchor is below 1e-4 rad/s times the slope
    assert abs(d_exact[0].imag) <= 1e-4 * abs(slope)
    assert abs(est.re_d - d_exact[0].real) <= 1e-4 * abs(slope)
    assert abs(est.a - slope.imag) <= 1e-4 * abs(slope)
    assert abs(est.b + slope.real) <= 1e-4 * abs(slope)
    # eq. damping on those columns gives the linear-model zero, within the curvature of D
    # over |sigma| (0.05 1/s, 0.5 rad/s for this near-axis zero)
    z_lin = cp.damping_zero(w, est.re_d, est.a, est.b)
    assert abs(z_lin.real - est.real) < 0.05 and abs(z_lin.imag - est.imag) < 0.5


@pytest.mark.parametrize("case", ["RL", "RLC"])
def test_noise_within_reported_uncertainty(case):
    resp, grid, _, truths = build_case(case, -0.05, 1.0)
    noise_rel = 1e-3
    for draw in range(3):
        rng = np.random.default_rng(1000 + draw)
        y = resp.matrix * (1 + noise_rel * (rng.standard_normal(resp.matrix.shape)
                                            + 1j * rng.standard_normal(resp.matrix.shape)))
        est = cp.estimate_critical_pole(resp.replace(matrix=y), grid, noise_rel=noise_rel)
        d_sigma, d_omega = error(est, truths)
        # 3 reported sigmas (the brief's "~3 uncertainties")
        assert d_sigma <= 3 * est.uncertainty[0] and d_omega <= 3 * est.uncertainty[1]
        # and the uncertainty is informative: 0.1 % noise moves this zero by ~0.01 1/s, so
        # a 1-sigma above 0.05 1/s would be an inflated (useless) estimate
        assert est.uncertainty[0] < 0.05 and est.uncertainty[1] < 0.05


def test_measured_grid_and_impedance_form():
    resp, grid, _, truths = build_case("RLC", 0.05, 1.0)
    measured = MeasuredGrid(grid.response(resp.freq_hz, F1))
    for g, form in ((measured, "admittance"), (grid, "impedance"), (measured, "impedance")):
        est = cp.estimate_critical_pole(resp, g, form=form)
        d_sigma, d_omega = error(est, truths)
        assert d_sigma <= 0.01 and d_omega <= 0.2, (type(g).__name__, form)


def test_given_crossings_and_d_are_used():
    resp, grid, device, truths = build_case("RL", -0.15, 1.0)
    d = sy.determinant_at(device, TWO_PI * 1j * resp.freq_hz, F1, R_OHM, L_H)
    f_true = truths[0].imag / TWO_PI
    i = int(np.searchsorted(resp.freq_hz, f_true)) - 1
    crossings = [Crossing(freq_hz=f_true, type=1, level=1, interval=i)]
    est = cp.estimate_critical_pole(resp, grid, d=d, crossings=crossings)
    d_sigma, d_omega = error(est, truths)
    assert d_sigma <= 0.01 and d_omega <= 0.2


def test_non_finite_d_samples_are_left_out():
    resp, grid, device, truths = build_case("RL", -0.05, 1.0)
    d = sy.determinant_at(device, TWO_PI * 1j * resp.freq_hz, F1, R_OHM, L_H)
    d[::7] = np.inf  # as at a sample on an axis pole of D
    d_sigma, d_omega = error(cp.estimate_critical_pole(resp, grid, d=d), truths)
    assert d_sigma <= 0.01 and d_omega <= 0.2


def test_device_without_frequency_coupling():
    # the seed's mis_cri_z case: Y12 = Y21 = 0 exactly, so D = (1 + Z1 Y11)(1 + Z2 Y22);
    # the reference is the exact zero of that analytic D (Newton on the exact functions),
    # and the zero off-diagonal entries must not break the uncertainty
    resp, grid, device, _ = build_case("RL", -0.05, 1.0)
    y = np.array(resp.matrix)
    y[:, 0, 1] = y[:, 1, 0] = 0.0
    est = cp.estimate_critical_pole(resp.replace(matrix=y), grid)

    def d_exact(s):
        ye = sy.admittance_msd_at(device, np.atleast_1d(s), F1)
        ze = grid.impedance_at(np.atleast_1d(s), F1)
        return ((1 + ze[:, 0, 0] * ye[:, 0, 0]) * (1 + ze[:, 1, 1] * ye[:, 1, 1]))[0]

    s = est.zero
    for _ in range(30):
        slope = (d_exact(s + 1e-6) - d_exact(s - 1e-6)) / 2e-6
        s -= d_exact(s) / slope
    assert abs(d_exact(s)) < 1e-9  # Newton on the exact D converged
    assert abs(est.real - s.real) <= 0.01 and abs(est.imag - s.imag) <= 0.2
    assert est.uncertainty is not None and np.all(np.isfinite(est.uncertainty))


def test_no_near_axis_zero_gives_none():
    # a constant conductance on an R-L branch: the only zero of D is
    # s = -(1 + G R)/(G L) ~ -2000 1/s (+ j w1 shift for the mirror), far from the axis
    f = np.arange(-50.0, 151.0, 1.0)
    f = f[np.abs(f - F1) > 1e-9]
    resp = FrequencyResponse(f, np.broadcast_to(0.5 * np.eye(2), (f.size, 2, 2)), F1)
    assert cp.estimate_critical_pole(resp, SeriesRLC(R_OHM, L_H)) is None


def test_bad_input():
    resp, grid, _, _ = build_case("RL", -0.05, 2.0)
    with pytest.raises(InputError, match="estimator"):
        cp.estimate_critical_pole(resp, grid, estimator="magic")
    with pytest.raises(InputError, match="form"):
        cp.estimate_critical_pole(resp, grid, form="other")
    with pytest.raises(InputError, match="noise_rel"):
        cp.estimate_critical_pole(resp, grid, noise_rel=-1.0)


def test_estimator_names():
    assert {"linear", "cubic", "lagrange", cp.DEFAULT} <= set(cp.ESTIMATORS)


def test_a_zero_and_its_exact_mirror_go_to_the_one_above_f1():
    """Two roots tied in real part whose |D(j Im z)| differ only by rounding (a zero and its
    MSD mirror): the choice is the one above f1 whichever is a few ulp smaller, so the
    reported anchor does not move with the machine's BLAS kernels (measured: 44.2 Hz with
    one kernel set, its mirror 55.8 Hz with another)."""
    import types

    from apsam.critical_pole.estimate import select_root

    w1 = 2 * np.pi * 50.0
    z_low, z_high = complex(-3.21, 2 * w1 - 352.84), complex(-3.21, 352.84)

    def root(z, d_abs):
        model = types.SimpleNamespace(det=lambda s: np.array([d_abs]))  # |D| at j Im z
        return types.SimpleNamespace(zero=z, zero_lower=z + 1e-3, model=model)

    for eps_low, eps_high in ((0.0, 1e-13), (1e-13, 0.0)):
        roots = [root(z_low, 0.5551 * (1 + eps_low)), root(z_high, 0.5551 * (1 + eps_high))]
        for order in (roots, roots[::-1]):
            assert select_root(order).zero == z_high
    # a |D| smaller by more than the tie still decides
    roots = [root(z_low, 0.5), root(z_high, 0.6)]
    assert select_root(roots).zero == z_low


def _sk_reference(x, values, num_degree, den_degree, iterations=8):
    """The Sanathanan-Koerner fit written here in plain NumPy (Levy's first step, then
    weights ``1/|q_prev|``; one least squares per iteration for all unknowns at once, not the
    kernel's separable projection): ``(num (n+1, ne), den (m,))``."""
    k, ne = values.shape
    n1, m = num_degree + 1, den_degree
    pn = x[:, None] ** np.arange(n1)[None, :]
    pm = x[:, None] ** np.arange(1, m + 1)[None, :]
    w = np.ones(k)
    for _ in range(iterations):
        mat = np.zeros((k * ne, n1 * ne + m), dtype=complex)
        rhs = np.zeros(k * ne, dtype=complex)
        for e in range(ne):
            rows = slice(e * k, (e + 1) * k)
            mat[rows, e * n1:(e + 1) * n1] = pn * w[:, None]
            mat[rows, n1 * ne:] = -(values[:, e] * w)[:, None] * pm
            rhs[rows] = values[:, e] * w
        scale = np.linalg.norm(mat, axis=0)
        scale[scale == 0] = 1.0
        sol = np.linalg.lstsq(mat / scale, rhs, rcond=None)[0] / scale
        den = sol[n1 * ne:]
        num = sol[:n1 * ne].reshape(ne, n1).T
        w = 1.0 / np.maximum(np.abs(1.0 + pm @ den), 1e-12)
    return num, den


def test_compiled_rational_fit_is_the_least_squares_iteration():
    """The compiled fit (:func:`apsam.critical_pole.local_fit.rational_fit`) against the
    iteration written in NumPy here (one least squares for all unknowns: another algebra):
    the fitted functions agree on and off the window to 1e-9 relative (the two least-squares
    routes round differently; the windows' conditioning reaches 1e5), on 900 windows of rational
    data, exact and at 0.1 % and 1 % noise, for the degrees the search uses."""
    from apsam.critical_pole.local_fit import rational_fit

    rng = np.random.default_rng(7)
    x = 1j * np.linspace(-1.0, 1.0, 8)
    at = 0.3 + 1j * np.linspace(-1.5, 1.5, 31)
    worst = 0.0
    for trial in range(300):
        poles = rng.normal(size=3) * 0.3 + 1j * rng.normal(size=3)
        vals = np.stack([sum(rng.normal() / (x - p) for p in poles) + rng.normal()
                         for _ in range(4)], axis=1)
        vals = vals * (1 + (0.0, 1e-3, 1e-2)[trial % 3] * rng.normal(size=vals.shape))
        for nd, md in ((4, 3), (3, 2), (4, 0)):
            fit = rational_fit(x, vals, nd, md)
            num, den = _sk_reference(x, vals, nd, md)
            ref = (at[:, None] ** np.arange(nd + 1)[None, :]) @ num / (
                1.0 + (at[:, None] ** np.arange(1, md + 1)[None, :]) @ den)[:, None]
            worst = max(worst, float(np.max(np.abs(fit(at) - ref)) / np.max(np.abs(ref))))
    print(f"largest relative difference {worst:.1e}")
    assert worst <= 1e-9, worst
