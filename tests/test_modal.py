"""Tests of emt.modal: ringdown fits against signals built from known poles.

Every reference here is independent of the code under test: the signals are sums of damped
exponentials with chosen poles, and the noise tolerances come from the closed-form
single-mode Cramer-Rao bound (CRB) below, not from emt.modal's own uncertainty.

Tolerances:
- Noise-free: poles to 1e-6 relative (|ds| <= 1e-6 |s|). The pencil is exact in exact
  arithmetic; measured errors are 1e-13..1e-10 (rounding amplified by the Vandermonde
  conditioning), so 1e-6 leaves ample margin yet catches any algorithmic error.
- Noisy: |d sigma| and |d omega| <= 4 CRB. Over 30 seeded trials per SNR the pencil's RMS
  errors were 0.91-1.15 x CRB at 40 dB and 20 dB (benchmarks/bench_modal.py), so 4 CRB is a
  3.5-sigma bound of the estimator (seeds are fixed, so the tests are deterministic).
- Reported uncertainty: the one-sigma std must agree with the independent CRB within 25 %
  (the noise level is estimated from ~1000 residual samples, a few % error, and the pencil's
  efficiency is ~1.1), and over seeded trials err/std must have RMS in [0.7, 1.5] with at least
  85 % of |err| <= 2 std (95 % for an exactly calibrated Gaussian estimator).
"""

from __future__ import annotations

import numpy as np
import pytest

from emt import modal
from emt.errors import InputError

TWO_PI = 2.0 * np.pi
F_345 = 345.0 / TWO_PI  # the seed's ~55 Hz critical mode, Hz


def damped_cosines(t, modes, dc=0.0):
    """``dc + sum a e^{sigma t} cos(2 pi f t + phi)`` for modes ``(sigma, f, a, phi)``."""
    x = np.full(t.shape, dc, dtype=float)
    for sigma, f, a, phi in modes:
        x += a * np.exp(sigma * t) * np.cos(TWO_PI * f * t + phi)
    return x


def crb_std(t, sigma, amp, noise_var):
    """Single-mode CRB std of sigma (1/s), equal to that of omega (rad/s).

    For ``a e^{st}`` (complex ``a``, ``s``) in circular white noise of variance ``N0 = E|w|^2``,
    inverting the Fisher information of (s, a) gives var(sigma) = var(omega) =
    N0 / (2 |a|^2 (S2 - S1^2 / S0)) with S_k = sum t^k e^{2 sigma t}. A real damped cosine of
    amplitude A in real noise of variance N0 has the same bound with |a| = A/2 (the cross terms
    at 2 omega average out), so pass ``amp = A/2`` for real signals.
    """
    w = np.exp(2.0 * sigma * t)
    s0, s1, s2 = w.sum(), (t * w).sum(), (t * t * w).sum()
    return float(np.sqrt(noise_var / (2.0 * amp**2 * (s2 - s1 * s1 / s0))))


def near(fit, freq_hz, tol_hz=1.0):
    """Most energetic mode within ``tol_hz`` of ``freq_hz`` (signed for complex fits)."""
    cands = [m for m in fit.modes if abs(m.freq_hz - freq_hz) < tol_hz]
    assert cands, f"no mode near {freq_hz} Hz in {[round(m.freq_hz, 3) for m in fit.modes]}"
    return max(cands, key=lambda m: m.energy)


# Reference ringdown: a lightly damped 5 Hz mode, the seed's -3 1/s mode near 55 Hz,
# a fast-decaying 120 Hz mode and a DC operating point.
RINGDOWN = ((-0.23, 5.0, 1.0, 0.3), (-3.0, F_345, 0.5, -1.0), (-40.0, 120.0, 0.8, 2.0))
FS, T_END = 400.0, 1.5


def ringdown(fs=FS, t_end=T_END):
    t = np.arange(round(fs * t_end)) / fs
    return t, damped_cosines(t, RINGDOWN, dc=2.0)


def noisy(x, snr_db, seed, dc=2.0):
    """Add white Gaussian noise at ``snr_db`` against the AC power; returns (y, noise_var)."""
    noise_var = np.mean((x - dc) ** 2) / 10 ** (snr_db / 10)
    rng = np.random.default_rng(seed)
    return x + rng.standard_normal(x.shape) * np.sqrt(noise_var), noise_var


@pytest.mark.parametrize("fitter", [modal.matrix_pencil, modal.prony])
def test_noise_free_real_signal(fitter):
    t, x = ringdown()
    fit = fitter(x, 1 / FS)
    # 3 oscillating pairs + the DC left after removing the mean (a real pole at s = 0).
    assert fit.order == 7
    assert fit.residual < 1e-8
    for sigma, f, a, phi in RINGDOWN:
        m = near(fit, f)
        s_true = complex(sigma, TWO_PI * f)
        assert abs(m.s - s_true) <= 1e-6 * abs(s_true)
        # Amplitude convention: contribution Re(A e^{st}), A = a e^{j phi} at t0 = 0.
        assert abs(m.amplitude[0] - a * np.exp(1j * phi)) <= 1e-6 * a
    dc_mode = [m for m in fit.modes if m.is_dc]
    assert len(dc_mode) == 1 and abs(dc_mode[0].sigma) < 1e-6
    assert np.allclose(fit.reconstruct(t)[:, 0], x, atol=1e-8)
    assert abs(sum(m.share for m in fit.modes) - 1.0) < 1e-12


def test_offset_none_fits_dc_as_zero_frequency_mode():
    _, x = ringdown()
    fit = modal.matrix_pencil(x, 1 / FS, offset="none")
    dc_mode = [m for m in fit.modes if m.is_dc]
    assert len(dc_mode) == 1
    assert abs(dc_mode[0].sigma) < 1e-8 and abs(dc_mode[0].amplitude[0] - 2.0) < 1e-8
    assert np.all(fit.offset == 0.0)


@pytest.mark.parametrize("snr_db", [40.0, 20.0])
def test_noisy_real_signal_within_crb_bound(snr_db):
    t, x = ringdown()
    for seed in range(3):
        y, noise_var = noisy(x, snr_db, seed)
        fit = modal.matrix_pencil(y, 1 / FS)
        for sigma, f, a, _ in RINGDOWN[:2]:
            m = near(fit, f)
            crb = crb_std(t, sigma, a / 2, noise_var)
            assert abs(m.sigma - sigma) <= 4 * crb
            assert abs(m.omega - TWO_PI * f) <= 4 * crb
            # The reported std is the CRB at the estimate: compare with the closed form.
            assert 0.75 <= m.sigma_std / crb <= 1.25
            assert 0.75 <= m.omega_std / crb <= 1.25
        # The residual is the noise: relative RMS ~ 10^(-snr/20) against the AC power.
        assert fit.residual == pytest.approx(10 ** (-snr_db / 20), rel=0.2)


def test_uncertainty_covers_error_over_seeded_trials():
    _, x = ringdown()
    z = []
    for seed in range(100, 124):
        y, _ = noisy(x, 40.0, seed)
        fit = modal.matrix_pencil(y, 1 / FS)
        for sigma, f, _, _ in RINGDOWN[:2]:
            m = near(fit, f)
            z += [(m.sigma - sigma) / m.sigma_std, (m.omega - TWO_PI * f) / m.omega_std]
    z = np.abs(np.array(z))
    assert 0.7 <= np.sqrt(np.mean(z**2)) <= 1.5
    assert np.mean(z <= 2.0) >= 0.85


def test_pencil_beats_prony_under_noise():
    """Equal order (30, over-modelled so that Prony works at all): the pencil's subspace
    truncation removes most of the noise that biases least-squares Prony. Measured over 30
    trials at 40 dB: pencil 0.9-1.1 CRB, Prony 2.3-4.4 CRB (benchmarks/bench_modal.py)."""
    _, x = ringdown()
    err_mp, err_pr = [], []
    for seed in range(8):
        y, _ = noisy(x, 40.0, seed)
        for fitter, errs in ((modal.matrix_pencil, err_mp), (modal.prony, err_pr)):
            m = near(fitter(y, 1 / FS, order=30), F_345)
            errs.append(m.sigma + 3.0)
    assert np.sqrt(np.mean(np.square(err_mp))) < np.sqrt(np.mean(np.square(err_pr)))


def test_growing_mode_before_saturation():
    # The seed's unstable case: +0.32 1/s at 343.43 rad/s, with a decaying 5 Hz mode, 1.5 s.
    modes = ((0.32, 343.43 / TWO_PI, 0.05, 0.0), (-0.23, 5.0, 1.0, 1.0))
    t = np.arange(600) / 400.0
    x = damped_cosines(t, modes, dc=1.0)
    y, noise_var = noisy(x, 40.0, seed=7, dc=1.0)
    fit = modal.matrix_pencil(y, 1 / 400.0)
    crit = modal.critical_mode(fit, band_hz=(40.0, 70.0), min_share=1e-3)
    crb = crb_std(t, 0.32, 0.05 / 2, noise_var)
    assert abs(crit.sigma - 0.32) <= 4 * crb
    assert abs(crit.omega - 343.43) <= 4 * crb
    assert crit.damping_ratio < 0.0 and crit.time_constant_s < 0.0
    assert modal.dominant_mode(fit).freq_hz == pytest.approx(5.0, abs=0.01)


def test_multichannel_shares_poles_and_keeps_units():
    t, _ = ringdown()
    gains = (1.0, 1e3, 0.3)  # channel 2 in other units (e.g. mA), channel 3 weaker
    phases = (0.0, 0.7, -2.0)
    x = np.stack(
        [
            damped_cosines(t, [(s, f, g * a, p + ph) for s, f, a, p in RINGDOWN], dc=g)
            for g, ph in zip(gains, phases, strict=True)
        ],
        axis=1,
    )
    fit = modal.matrix_pencil(x, 1 / FS)
    assert fit.channels == 3 and fit.residual < 1e-8
    for sigma, f, a, phi in RINGDOWN:
        m = near(fit, f)
        assert abs(m.s - complex(sigma, TWO_PI * f)) <= 1e-6 * abs(complex(sigma, TWO_PI * f))
        want = np.array(
            [g * a * np.exp(1j * (phi + ph)) for g, ph in zip(gains, phases, strict=True)]
        )
        assert np.all(np.abs(m.amplitude - want) <= 1e-6 * np.abs(want))


def test_multichannel_noise_averages():
    """Three channels with independent noise of equal SNR: the Fisher information adds, so
    the CRB of the shared pole is that of one channel / sqrt(3) (amplitudes per channel are
    nuisance parameters, which for one well-separated mode does not change the bound)."""
    t, x1 = ringdown()
    sigma, f, a, _ = RINGDOWN[0]
    chans, var = [], None
    for seed in (1, 2, 3):
        y, var = noisy(x1, 30.0, seed)
        chans.append(y)
    fit = modal.matrix_pencil(np.stack(chans, axis=1), 1 / FS)
    single = modal.matrix_pencil(chans[0], 1 / FS)
    crb3 = crb_std(t, sigma, a / 2, var) / np.sqrt(3.0)
    m = near(fit, f)
    assert abs(m.sigma - sigma) <= 4 * crb3 and abs(m.omega - TWO_PI * f) <= 4 * crb3
    assert 0.75 <= m.sigma_std / crb3 <= 1.25
    assert m.sigma_std < near(single, f).sigma_std


def complex_ringdown(t):
    # Space vector: +5 Hz and -5 Hz with different amplitudes (a real dq-frame mode seen in a
    # complex vector), the seed's -3 1/s mode at +345 rad/s, and a complex DC.
    poles = (complex(-0.23, TWO_PI * 5.0), complex(-0.23, -TWO_PI * 5.0), complex(-3.0, 345.0))
    amps = (1.0 * np.exp(0.4j), 0.3 * np.exp(-1.2j), 0.5)
    x = (1.0 + 0.5j) + sum(a * np.exp(p * t) for p, a in zip(poles, amps, strict=True))
    return x, poles, amps


def test_complex_signal_distinguishes_frequency_sign():
    t = np.arange(600) / 400.0
    x, poles, amps = complex_ringdown(t)
    fit = modal.matrix_pencil(x, 1 / 400.0)
    assert fit.is_complex and fit.residual < 1e-8
    for p, a in zip(poles, amps, strict=True):
        m = near(fit, p.imag / TWO_PI, tol_hz=0.5)
        assert abs(m.s - p) <= 1e-6 * abs(p)
        assert abs(m.amplitude[0] - a) <= 1e-6 * abs(a)
    # Noisy: complex circular noise, N0 = E|w|^2, against the AC power.
    rng = np.random.default_rng(11)
    n0 = np.mean(np.abs(x - (1.0 + 0.5j)) ** 2) / 1e4
    w = (rng.standard_normal(t.size) + 1j * rng.standard_normal(t.size)) * np.sqrt(n0 / 2)
    fit = modal.matrix_pencil(x + w, 1 / 400.0)
    for p, a in zip(poles, amps, strict=True):
        m = near(fit, p.imag / TWO_PI, tol_hz=0.5)
        crb = crb_std(t, p.real, abs(a), n0)
        assert abs(m.sigma - p.real) <= 4 * crb and abs(m.omega - p.imag) <= 4 * crb
        assert 0.75 <= m.sigma_std / crb <= 1.25


def abc_from_dq_mode(t, f1_hz, sigma, fd_hz):
    """Phase currents of a dq-frame operating point plus a real dq-frame mode (x_d, x_q real).

    x_dq = I0 + e^{sigma t} (a_d cos(w_d t + p_d) + j a_q cos(w_d t + p_q)); then
    x_ab = x_dq e^{j w1 t} and x_a = Re(x_ab), x_b = Re(x_ab / a), x_c = Re(x_ab / a^2), which
    is the inverse of the amplitude-invariant space vector of the README's Conventions.
    """
    wd = TWO_PI * fd_hz
    env = np.exp(sigma * t)
    x_dq = (0.8 - 0.3j) + env * (0.1 * np.cos(wd * t + 0.4) + 0.07j * np.cos(wd * t - 1.1))
    # Spectral amplitudes of e^{+j wd t} and e^{-j wd t} in x_dq at t = 0.
    a_pos = (0.1 * np.exp(0.4j) + 0.07j * np.exp(-1.1j)) / 2
    a_neg = (0.1 * np.exp(-0.4j) + 0.07j * np.exp(1.1j)) / 2
    x_ab = x_dq * np.exp(1j * TWO_PI * f1_hz * t)
    a = np.exp(2j * np.pi / 3)
    abc = np.stack([x_ab.real, (x_ab / a).real, (x_ab / a**2).real], axis=1)
    return abc, x_ab, a_pos, a_neg


def test_space_vector_and_synchronous_frame():
    t = np.arange(2000) * 50e-6
    abc, x_ab, _, _ = abc_from_dq_mode(t, 50.0, -0.23, 5.0)
    assert np.allclose(modal.space_vector(abc), x_ab, atol=1e-14)
    x_dq = modal.to_synchronous(abc, 50.0, t)
    assert np.allclose(x_dq, x_ab * np.exp(-1j * TWO_PI * 50.0 * t), atol=1e-14)
    assert np.allclose(modal.to_synchronous(x_ab, 50.0, t), x_dq, atol=1e-14)
    s = complex(-0.23, TWO_PI * 5.0)
    assert modal.stationary_pole(s, 50.0) == pytest.approx(complex(-0.23, TWO_PI * 55.0))
    assert modal.synchronous_pole(modal.stationary_pole(s, 50.0), 50.0) == pytest.approx(s)


@pytest.mark.parametrize("snr_db", [None, 40.0])
def test_abc_current_with_dq_mode(snr_db):
    """An EMT-like record (dt = 50 us, 2 s) of phase currents carrying a dq-frame mode at
    5 Hz: in the dq frame it is fitted at +-5 Hz, in phase a at 50 +- 5 Hz (f1 +- f_d), both
    with the same sigma; the stationary poles are the dq poles + j w1."""
    f1, sigma, fd = 50.0, -0.23, 5.0
    dt = 50e-6
    t = np.arange(int(2.0 / dt)) * dt
    abc, _, a_pos, a_neg = abc_from_dq_mode(t, f1, sigma, fd)
    if snr_db is not None:
        rng = np.random.default_rng(5)
        # 40 dB against the oscillation in each phase (its power ~ (0.1^2 + 0.07^2)/4).
        noise_std = np.sqrt((0.1**2 + 0.07**2) / 4 / 10 ** (snr_db / 10))
        abc = abc + rng.standard_normal(abc.shape) * noise_std

    x_dq = modal.to_synchronous(abc, f1, t)
    y, dt_d, delay = modal.decimate(x_dq, dt, modal.decimation_factor(dt, 2 * fd))
    fit_dq = modal.matrix_pencil(y, dt_d, t0=delay, frame="synchronous dq, f1 = 50 Hz")
    y_a, dt_a, delay_a = modal.decimate(abc[:, 0], dt, modal.decimation_factor(dt, f1 + 2 * fd))
    fit_a = modal.matrix_pencil(y_a, dt_a, t0=delay_a, frame="stationary (phase a)")

    m_pos, m_neg = near(fit_dq, fd, 0.5), near(fit_dq, -fd, 0.5)
    m_hi, m_lo, m_f1 = near(fit_a, f1 + fd, 0.5), near(fit_a, f1 - fd, 0.5), near(fit_a, f1, 0.5)
    if snr_db is None:
        for m, s in ((m_pos, complex(sigma, TWO_PI * fd)), (m_neg, complex(sigma, -TWO_PI * fd))):
            assert abs(m.s - s) <= 1e-6 * abs(s)
            st = modal.stationary_pole(m.s, f1)
            assert abs(st - (s + 2j * np.pi * f1)) <= 1e-6 * abs(st)
        for m, s in (
            (m_hi, complex(sigma, TWO_PI * (f1 + fd))),
            (m_lo, complex(sigma, TWO_PI * (f1 - fd))),
        ):
            assert abs(m.s - s) <= 1e-6 * abs(s)
        assert abs(m_f1.sigma) < 1e-8 and abs(m_f1.freq_hz - f1) < 1e-8
        # Amplitudes refer to t0 = delay and pass the FIR with at most its 1e-4 ripple.
        decay = np.exp(complex(sigma, TWO_PI * fd) * delay)
        assert abs(m_pos.amplitude[0] - a_pos * decay) <= 2e-4 * abs(a_pos)
        assert abs(m_neg.amplitude[0] - a_neg * np.conj(decay)) <= 2e-4 * abs(a_neg)
    else:
        # Errors within 4 reported std (calibrated above) and within the project's target for
        # EMT ringdowns, |d sigma| <= 0.05 1/s and |d f| <= 0.1 Hz.
        for m, f_true in ((m_pos, fd), (m_neg, -fd), (m_hi, f1 + fd), (m_lo, f1 - fd)):
            assert abs(m.sigma - sigma) <= min(4 * m.sigma_std, 0.05)
            assert abs(m.freq_hz - f_true) <= min(4 * m.freq_std_hz, 0.1)


def test_decimate_keeps_exponentials():
    dt = 50e-6
    t = np.arange(40000) * dt
    factor = modal.decimation_factor(dt, 60.0)
    fs_new = 1 / (factor * dt)
    assert fs_new >= 5 * 60.0 and 1 / ((factor + 1) * dt) < 5 * 60.0
    s_in = complex(-3.0, TWO_PI * 55.0)  # inside the pass band (< fs_new / 4)
    s_out = complex(0.0, TWO_PI * 0.8 * fs_new)  # in the stop band (> 0.75 fs_new)
    y, dt_new, delay = modal.decimate(np.exp(s_in * t) + np.exp(s_out * t), dt, factor)
    tn = delay + np.arange(y.size) * dt_new
    assert dt_new == pytest.approx(factor * dt)
    # Pass-band ripple and stop-band leakage are both <= 10^(-80/20) = 1e-4.
    assert np.max(np.abs(y - np.exp(s_in * tn))) <= 2e-4
    y2, _, _ = modal.decimate(np.stack([t, 2 * t], axis=1), dt, factor)
    assert y2.shape[1] == 2


def test_order_selection_on_pure_noise_is_small():
    # The Gavish-Donoho threshold sits above the noise singular values: a pure-noise Hankel
    # matrix keeps (almost) nothing; min order is 1.
    for seed in range(3):
        w = np.random.default_rng(seed).standard_normal(600)
        sv = modal.hankel_singular_values(w)
        assert modal.select_order(sv, (400, 201), svd_tol=1e-8, max_order=40) <= 2


def test_select_window_and_picking():
    t, x = ringdown()
    tw, xw = modal.select_window(t, x, 0.25, 1.25)
    assert tw[0] >= 0.25 and tw[-1] <= 1.25 and xw.shape == tw.shape
    fit = modal.matrix_pencil(xw, 1 / FS, t0=tw[0])
    m = near(fit, 5.0)
    # Amplitude at t0: the reference mode evaluated at the window start.
    want = 1.0 * np.exp(0.3j) * np.exp(complex(-0.23, TWO_PI * 5.0) * tw[0])
    assert abs(m.amplitude[0] - want) <= 1e-6
    assert modal.dominant_mode(fit) is m
    assert modal.dominant_mode(fit, band_hz=(50.0, 60.0)).freq_hz == pytest.approx(F_345)
    assert modal.critical_mode(fit).freq_hz == pytest.approx(5.0)
    assert np.allclose(fit.reconstruct(tw)[:, 0], xw, atol=1e-8)


def test_bad_input_raises_input_error():
    t, x = ringdown()
    with pytest.raises(InputError):
        modal.matrix_pencil(x, 1 / FS, offset="linear")
    with pytest.raises(InputError):
        modal.matrix_pencil(x[:5], 1 / FS)
    with pytest.raises(InputError):
        modal.matrix_pencil(np.where(t > 1, np.nan, x), 1 / FS)
    with pytest.raises(InputError):
        modal.matrix_pencil(x, -1.0)
    with pytest.raises(InputError):
        modal.matrix_pencil(x, 1 / FS, order=10_000)
    with pytest.raises(InputError):
        modal.to_synchronous(np.zeros((10, 2)), 50.0, np.arange(10.0))
    with pytest.raises(InputError):
        modal.dominant_mode(modal.matrix_pencil(x, 1 / FS), band_hz=(500.0, 600.0))


@pytest.mark.slow
@pytest.mark.parametrize("krp", [0.15, 0.1])
def test_emt_ringdown_matches_linearised_eigenvalue(krp):
    """End to end on the DFIG EMT model (seed IV-A-2): after a 5 % voltage dip the phase
    currents ring down (Krp = 0.15) or grow (Krp = 0.1); the fitted dq-frame mode must match
    the rightmost oscillatory eigenvalue of the linearised model within the project's target
    |d sigma| <= 0.05 1/s, |d f| <= 0.1 Hz, in the dq frame (+-f_d) and in phase a (f1 +- f_d).
    Measured: |d sigma| ~ 1e-4 (0.15) and ~ 1e-3 (0.1, nonlinear harmonics), |d f| < 1e-3 Hz."""
    import emt

    scenario = emt.load_scenario("paper-sim", [f"rsc.kp_d={krp}", f"rsc.kp_q={krp}"])
    eig = emt.closed_loop_eigen(scenario).eigenvalues  # dq frame, 1/s and rad/s
    osc = eig[eig.imag > TWO_PI * 1.0]
    lam = osc[np.argmax(osc.real)]
    f1 = scenario.params.machine.f_rated_hz
    t_end = 2.2 if krp == 0.15 else 1.5  # the growing case is cut before it saturates
    run = emt.simulate(scenario, t_end, events=[emt.VoltageDip(0.05, 0.1, 0.15)])
    assert not run.diverged
    abc = np.stack([run.channels[k] for k in ("i_a", "i_b", "i_c")], axis=1)
    t, abc = modal.select_window(run.t, abc, 0.2, t_end)
    dt = t[1] - t[0]

    y, dt_d, delay = modal.decimate(
        modal.to_synchronous(abc, f1, t), dt, modal.decimation_factor(dt, 20.0)
    )
    fit_dq = modal.matrix_pencil(y, dt_d, t0=t[0] + delay, frame="synchronous dq")
    crit = modal.critical_mode(fit_dq, band_hz=(1.0, 20.0), min_share=0.05)
    y, dt_d, delay = modal.decimate(abc[:, 0], dt, modal.decimation_factor(dt, 120.0))
    fit_a = modal.matrix_pencil(y, dt_d, t0=t[0] + delay, frame="stationary, phase a")
    f_d = lam.imag / TWO_PI
    for m, f_true in (
        (crit, f_d),
        (near(fit_dq, -f_d, 0.5), -f_d),
        (near(fit_a, f1 + f_d, 0.5), f1 + f_d),
        (near(fit_a, f1 - f_d, 0.5), f1 - f_d),
    ):
        assert abs(m.sigma - lam.real) <= 0.05
        assert abs(m.freq_hz - f_true) <= 0.1
