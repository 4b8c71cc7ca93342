"""Modal identification of sampled waveforms: matrix pencil and Prony ringdown fits.

A ringdown after a small event is a sum of damped exponentials plus noise,

    x_c(t) = offset_c + sum_k A_kc exp(s_k (t - t0)),    s_k = sigma_k + j omega_k,

with the poles ``s_k`` shared by every channel ``c``. The fitters here estimate the poles
(``sigma`` in 1/s, ``omega`` in rad/s), the per-channel complex amplitudes, a relative fit
residual, and a standard uncertainty of every sigma and omega.

Frames. The fitters know nothing about frames: a pole is reported in the frame of the signal
given. Phase (abc) or stationary space-vector signals give stationary-frame poles; a
synchronous (dq) space vector from :func:`to_synchronous` gives dq-frame poles. A dq-frame
pole ``s_dq`` is the stationary-frame pole ``s_dq + j omega1`` (design.md, item 5); see
:func:`stationary_pole` and :func:`synchronous_pole`. A dq-frame oscillation at ``f_d``
therefore shows in a phase current at ``f1 + f_d`` and ``f1 - f_d``.

Real and complex signals. For a real signal the poles come in conjugate pairs; each physical
mode is reported once with ``omega >= 0`` and amplitude ``A`` such that the mode contributes
``Re(A exp(s (t - t0)))``. For a complex signal (a space vector) positive and negative
frequencies are different modes and the contribution is ``A exp(s (t - t0))``.

Samples are first along axis 0: ``signals`` has shape ``(n,)`` or ``(n, channels)``.

References: Y. Hua and T. K. Sarkar, "Matrix pencil method for estimating parameters of
exponentially damped/undamped sinusoids in noise", IEEE Trans. ASSP 38(5), 1990;
M. Gavish and D. L. Donoho, "The optimal hard threshold for singular values is 4/sqrt(3)",
IEEE Trans. IT 60(8), 2014.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.signal

from emt.errors import InputError

__all__ = [
    "ModalFit",
    "Mode",
    "critical_mode",
    "decimate",
    "decimation_factor",
    "dominant_mode",
    "hankel_singular_values",
    "matrix_pencil",
    "modal_signal",
    "prony",
    "select_order",
    "select_window",
    "space_vector",
    "stationary_pole",
    "synchronous_pole",
    "to_synchronous",
]

# A pole that grows or decays by more than exp(_MAX_LOG_GROWTH) across the window cannot be
# fitted in float64 (the Vandermonde column over- or underflows); such poles are noise.
_MAX_LOG_GROWTH = 600.0

_OFFSETS = ("mean", "none")


@dataclass(frozen=True, eq=False)
class Mode:
    """One identified mode (one pole, or one conjugate pair for a real signal).

    Parameters
    ----------
    sigma : float
        Real part of the pole, 1/s (negative: decaying).
    omega : float
        Imaginary part of the pole, rad/s, in the frame of the fitted signal. ``>= 0`` for
        real signals; either sign for complex signals.
    amplitude : numpy.ndarray
        Complex amplitude per channel at ``t = t0`` of the fit, in signal units, shape
        ``(channels,)``. The mode contributes ``Re(A exp(s (t - t0)))`` to a real signal and
        ``A exp(s (t - t0))`` to a complex one.
    energy : float
        Sum over channels of the integral of the mode's squared contribution over the fitted
        window, signal units squared times seconds.
    share : float
        ``energy`` divided by the sum of all modes' energies (cross terms ignored), 1.
    sigma_std, omega_std : float
        Standard (one-sigma) uncertainties of ``sigma`` (1/s) and ``omega`` (rad/s): the
        linearised least-squares covariance of the model with every pole and amplitude free,
        using the white-noise level estimated from the residual (the Cramer-Rao bound at the
        estimate). It does not include model mismatch or coloured noise.
    """

    sigma: float
    omega: float
    amplitude: np.ndarray
    energy: float
    share: float
    sigma_std: float
    omega_std: float

    @property
    def s(self) -> complex:
        """Pole ``sigma + j omega``, 1/s and rad/s."""
        return complex(self.sigma, self.omega)

    @property
    def freq_hz(self) -> float:
        """Frequency ``omega / (2 pi)``, Hz."""
        return self.omega / (2.0 * np.pi)

    @property
    def freq_std_hz(self) -> float:
        """Standard uncertainty of ``freq_hz``, Hz."""
        return self.omega_std / (2.0 * np.pi)

    @property
    def damping_ratio(self) -> float:
        """``-sigma / |s|``, 1 (1 for a decaying real pole, negative for a growing mode)."""
        mag = abs(self.s)
        return float(-self.sigma / mag) if mag > 0.0 else 0.0

    @property
    def time_constant_s(self) -> float:
        """Envelope time constant ``-1/sigma``, s (negative for a growing mode)."""
        return float(-1.0 / self.sigma) if self.sigma != 0.0 else float("inf")

    @property
    def is_dc(self) -> bool:
        """True for a non-oscillating (real) pole, omega = 0."""
        return self.omega == 0.0


@dataclass(frozen=True, eq=False)
class ModalFit:
    """Result of a ringdown fit.

    Parameters
    ----------
    modes : tuple of Mode
        Identified modes, by decreasing energy.
    order : int
        Number of complex poles in the model (a conjugate pair counts two).
    residual : float
        Relative RMS misfit ``||x - x_fit|| / ||x||`` over all channels, 1, where ``x`` is
        the fitted signal after the offset was removed.
    channels : int
        Number of channels fitted together.
    dt : float
        Sampling interval of the fitted samples, s (after any decimation).
    t0 : float
        Time of the first fitted sample, s: amplitudes refer to it.
    n_samples : int
        Samples per channel in the fit.
    is_complex : bool
        True if the signal was complex (space vector).
    offset : numpy.ndarray
        Per-channel offset removed before the fit (the mean, or zeros), signal units.
    noise_std : numpy.ndarray
        Per-channel RMS of the residual corrected for the fitted degrees of freedom, signal
        units: the noise level the uncertainties assume.
    singular_values : numpy.ndarray
        Singular values of the stacked Hankel matrix of the channels, each scaled to unit
        RMS (for order diagnostics), 1.
    method : str
        ``"matrix pencil"`` or ``"prony"``.
    frame : str
        Free text naming the frame of the signal (and so of every omega), as given by the
        caller.
    """

    modes: tuple[Mode, ...]
    order: int
    residual: float
    channels: int
    dt: float
    t0: float
    n_samples: int
    is_complex: bool
    offset: np.ndarray
    noise_std: np.ndarray
    singular_values: np.ndarray = field(repr=False)
    method: str = "matrix pencil"
    frame: str = "as given"

    def reconstruct(self, t: np.ndarray) -> np.ndarray:
        """Model signal at times ``t`` (s), shape ``(len(t), channels)``, offset included."""
        return modal_signal(self.modes, t, self.t0, self.is_complex) + self.offset[None, :]

    def poles(self) -> np.ndarray:
        """All reported poles ``sigma + j omega`` (1/s, rad/s), complex array, energy order."""
        return np.array([m.s for m in self.modes], dtype=complex)


# --------------------------------------------------------------------------------------------
# Frames and preprocessing
# --------------------------------------------------------------------------------------------


def space_vector(abc: np.ndarray) -> np.ndarray:
    """Stationary space vector ``(2/3)(x_a + a x_b + a^2 x_c)``, ``a = exp(j 2 pi / 3)``.

    Parameters
    ----------
    abc : numpy.ndarray
        Phase quantities, shape ``(n, 3)``, any unit.

    Returns
    -------
    numpy.ndarray
        Complex space vector, shape ``(n,)``, same unit (amplitude-invariant scaling).
    """
    abc = np.asarray(abc, dtype=float)
    if abc.ndim != 2 or abc.shape[1] != 3:
        raise InputError(f"abc signal must have shape (n, 3), got {abc.shape}")
    a = np.exp(2j * np.pi / 3.0)
    return (2.0 / 3.0) * (abc[:, 0] + a * abc[:, 1] + a * a * abc[:, 2])


def to_synchronous(x: np.ndarray, f1_hz: float, t: np.ndarray, theta0: float = 0.0) -> np.ndarray:
    """Rotate a stationary signal into the synchronous (dq) frame: ``x_ab exp(-j(w1 t + theta0))``.

    The fundamental becomes a DC operating point (remove it with ``offset="mean"`` in the
    fitters) and a stationary-frame pole ``s`` becomes the dq-frame pole ``s - j w1``, so a
    dq-frame mode at ``f_d`` that shows at ``f1 +- f_d`` in the phase currents is fitted at
    ``+-f_d``.

    Parameters
    ----------
    x : numpy.ndarray
        Phase quantities, shape ``(n, 3)``, or a complex stationary space vector, shape ``(n,)``.
    f1_hz : float
        Fundamental (frame) frequency, Hz.
    t : numpy.ndarray
        Sample times, s, shape ``(n,)``.
    theta0 : float
        Frame angle at ``t = 0``, rad (d axis on the reference phasor).

    Returns
    -------
    numpy.ndarray
        Complex dq-frame space vector ``x_d + j x_q``, shape ``(n,)``.
    """
    x = np.asarray(x)
    x_ab = space_vector(x) if x.ndim == 2 else x.astype(complex)
    t = np.asarray(t, dtype=float)
    if t.shape != x_ab.shape:
        raise InputError(f"t has shape {t.shape} but the signal has {x_ab.shape[0]} samples")
    return x_ab * np.exp(-1j * (2.0 * np.pi * f1_hz * t + theta0))


def stationary_pole(s_dq: complex, f1_hz: float) -> complex:
    """Stationary-frame pole ``s_dq + j 2 pi f1`` of a dq-frame pole (1/s, rad/s)."""
    return complex(s_dq) + 2j * np.pi * f1_hz


def synchronous_pole(s_ab: complex, f1_hz: float) -> complex:
    """dq-frame pole ``s_ab - j 2 pi f1`` of a stationary-frame pole (1/s, rad/s)."""
    return complex(s_ab) - 2j * np.pi * f1_hz


def select_window(
    t: np.ndarray, signals: np.ndarray, t_start: float, t_stop: float
) -> tuple[np.ndarray, np.ndarray]:
    """Samples with ``t_start <= t <= t_stop`` (s): the ringdown window.

    A ringdown must be cut, not tapered: multiplying by a taper window would change the
    poles. Start after the event has ended and stop before limits or saturation act.

    Returns
    -------
    (t_w, signals_w) : tuple of numpy.ndarray
        Times (s) and samples of the window.
    """
    t = np.asarray(t, dtype=float)
    keep = (t >= t_start) & (t <= t_stop)
    if keep.sum() < 8:
        raise InputError(f"window [{t_start}, {t_stop}] s holds fewer than 8 samples")
    return t[keep], np.asarray(signals)[keep]


def decimation_factor(dt: float, f_max_hz: float, oversample: float = 5.0) -> int:
    """Largest integer factor keeping the decimated rate at least ``oversample * f_max_hz``.

    :func:`decimate` passes a quarter of the new sampling rate undistorted, so ``oversample``
    must be at least 4; the default 5 keeps the highest mode of interest inside the pass band
    with margin, and the few hundred samples per second that remain are plenty for the
    pencil (decimating after a low-pass filter discards no in-band information).

    Parameters
    ----------
    dt : float
        Sampling interval, s.
    f_max_hz : float
        Highest |frequency| of interest, Hz (in the frame of the signal).
    oversample : float
        Minimum ratio of the decimated sampling rate to ``f_max_hz``, 1.
    """
    if not (dt > 0.0 and f_max_hz > 0.0 and oversample >= 4.0):
        raise InputError("decimation_factor needs dt > 0, f_max_hz > 0 and oversample >= 4")
    return max(1, int(np.floor(1.0 / (dt * oversample * f_max_hz))))


def decimate(
    signals: np.ndarray, dt: float, factor: int, *, atten_db: float = 80.0
) -> tuple[np.ndarray, float, float]:
    """Low-pass filter and keep every ``factor``-th sample, without edge transients.

    A linear-phase Kaiser FIR filter is applied and only the output samples that need no
    padding are kept. Its pass band reaches a quarter of the new sampling rate ``fs_new`` and
    its stop band starts at ``0.75 fs_new``: whatever lies in the transition folds onto
    frequencies above ``fs_new / 4``, never into the pass band, and the wide transition keeps
    the filter (and so the samples lost at each end) short. An exponential through an FIR
    filter is the same exponential times the filter's gain, so the poles are unchanged and
    pass-band amplitudes change by at most the ripple ``10**(-atten_db / 20)``.

    Parameters
    ----------
    signals : numpy.ndarray
        Samples, shape ``(n,)`` or ``(n, channels)``, real or complex.
    dt : float
        Sampling interval, s.
    factor : int
        Decimation factor, >= 1.
    atten_db : float
        Stop-band attenuation (and pass-band ripple), dB.

    Returns
    -------
    (y, dt_new, delay) : tuple
        Decimated samples (same number of dimensions), the new interval ``factor * dt`` (s),
        and the time of the first output sample relative to the first input sample (s).
    """
    x = np.asarray(signals)
    factor = int(factor)
    if factor < 1:
        raise InputError(f"decimation factor must be >= 1, got {factor}")
    if factor == 1:
        return x.copy(), float(dt), 0.0
    # Band edges as fractions of the input Nyquist frequency: pass 0.25 fs_new, stop 0.75 fs_new.
    f_pass, f_stop = 0.5 / factor, 1.5 / factor
    numtaps, beta = scipy.signal.kaiserord(atten_db, f_stop - f_pass)
    numtaps += 1 - numtaps % 2  # odd length: integer group delay
    h = scipy.signal.firwin(numtaps, 0.5 * (f_pass + f_stop), window=("kaiser", beta))
    n = x.shape[0]
    if n < numtaps + 8 * factor:
        raise InputError(f"signal of {n} samples is too short to decimate by {factor}")
    full = scipy.signal.upfirdn(h, x, down=factor, axis=0)
    # Output m is full-convolution index m*factor; it needs no padding when
    # numtaps - 1 <= m*factor <= n - 1, and then sits at input index m*factor - (numtaps-1)/2.
    m0 = -(-(numtaps - 1) // factor)
    m1 = (n - 1) // factor
    y = full[m0 : m1 + 1]
    delay = (m0 * factor - (numtaps - 1) // 2) * dt
    return y, factor * float(dt), float(delay)


# --------------------------------------------------------------------------------------------
# Order selection
# --------------------------------------------------------------------------------------------


def _as_channels(signals: np.ndarray, dt: float) -> tuple[np.ndarray, bool]:
    x = np.asarray(signals)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 8:
        raise InputError(
            f"signals must have shape (n,) or (n, channels) with n >= 8, got {x.shape}"
        )
    if not np.all(np.isfinite(x)):
        raise InputError("signals contain NaN or infinite samples")
    if not dt > 0.0:
        raise InputError(f"dt must be positive, got {dt}")
    is_complex = np.iscomplexobj(x)
    return (x.astype(complex) if is_complex else x.astype(float)), is_complex


def _stacked_hankel(x: np.ndarray, pencil: int) -> np.ndarray:
    """Vertically stacked Hankel matrices, one per channel, each ``(n - pencil, pencil + 1)``.

    Row ``i`` of channel ``c`` is ``x_c[i : i + pencil + 1]``: shifting one column multiplies
    every exponential by its ``z``, whatever the channel, so stacking keeps the poles common.
    """
    n = x.shape[0]
    return np.vstack(
        [scipy.linalg.hankel(x[: n - pencil, c], x[n - pencil - 1 :, c]) for c in range(x.shape[1])]
    )


def hankel_singular_values(signals: np.ndarray, pencil: int | None = None) -> np.ndarray:
    """Singular values of the stacked Hankel matrix of ``signals`` as given (no offset removal,
    no channel scaling; signal units), for order diagnostics and :func:`select_order`."""
    x, _ = _as_channels(signals, 1.0)
    pencil = _default_pencil(x.shape[0]) if pencil is None else int(pencil)
    return scipy.linalg.svd(_stacked_hankel(x, pencil), compute_uv=False)


def _default_pencil(n: int) -> int:
    # Hua & Sarkar: the pencil parameter between n/3 and n/2 gives the least pole variance
    # (close to the Cramer-Rao bound); n/3 also keeps the SVD smallest.
    return max(2, n // 3)


def select_order(
    singular_values: np.ndarray, shape: tuple[int, int], *, svd_tol: float, max_order: int
) -> int:
    """Number of singular values above the noise floor.

    The threshold is the larger of ``svd_tol * s_max`` (the floating-point floor for
    noise-free data) and the Gavish-Donoho optimal hard threshold for white noise of unknown
    level, ``omega(beta) * median(s)`` with ``beta`` the aspect ratio of the Hankel matrix.
    That threshold sits just above the edge of the noise singular values (for a Hankel matrix
    of pure white noise it retains no component), so every retained component stands out of
    the noise. Erring towards a few too many components is cheap in the matrix pencil (the
    spare poles absorb noise and carry little energy); too few biases the modes.

    Parameters
    ----------
    singular_values : numpy.ndarray
        Singular values in decreasing order.
    shape : tuple of int
        Shape (rows, columns) of the matrix they came from.
    svd_tol : float
        Relative floor, 1.
    max_order : int
        Upper limit on the order.

    Returns
    -------
    int
        Model order (number of complex poles), at least 1.
    """
    s = np.asarray(singular_values, dtype=float)
    if s[0] <= 0.0:
        raise InputError("signal is identically zero after removing the offset")
    beta = min(shape) / max(shape)
    omega_beta = 0.56 * beta**3 - 0.95 * beta**2 + 1.82 * beta + 1.43
    threshold = max(svd_tol * s[0], omega_beta * float(np.median(s)))
    order = int(np.count_nonzero(s > threshold))
    return int(np.clip(order, 1, min(max_order, s.size - 1)))


# --------------------------------------------------------------------------------------------
# Fitters
# --------------------------------------------------------------------------------------------


def _check_pencil(pencil: int | None, n: int) -> int:
    pencil = _default_pencil(n) if pencil is None else int(pencil)
    if not 1 <= pencil <= n - 2:
        raise InputError(f"pencil parameter must lie in [1, {n - 2}], got {pencil}")
    return pencil


def _prepare(signals, dt, offset):
    x, is_complex = _as_channels(signals, dt)
    if offset not in _OFFSETS:
        raise InputError(f"offset must be one of {_OFFSETS}, got {offset!r}")
    off = x.mean(axis=0) if offset == "mean" else np.zeros(x.shape[1], dtype=x.dtype)
    x = x - off[None, :]
    # Channels in different units must weigh alike in the shared pole estimate.
    scale = np.sqrt(np.mean(np.abs(x) ** 2, axis=0))
    scale[scale == 0.0] = 1.0
    return x, is_complex, off, scale


def matrix_pencil(
    signals: np.ndarray,
    dt: float,
    *,
    order: int | None = None,
    pencil: int | None = None,
    svd_tol: float = 1e-8,
    max_order: int = 40,
    offset: str = "mean",
    t0: float = 0.0,
    frame: str = "as given",
) -> ModalFit:
    """Fit damped exponentials sharing their poles across channels (matrix pencil method).

    The channels' Hankel matrices are stacked, the dominant right singular vectors ``V``
    span the signal's row space, and the poles are the eigenvalues ``z`` of
    ``pinv(V[:-1]) V[1:]`` (Hua & Sarkar's SVD-truncated pencil); ``s = log(z) / dt``.
    Amplitudes follow by least squares on the Vandermonde basis, and uncertainties from the
    linearised least-squares covariance (see :class:`Mode`).

    Parameters
    ----------
    signals : numpy.ndarray
        Samples, shape ``(n,)`` or ``(n, channels)``, real or complex, uniformly spaced.
    dt : float
        Sampling interval, s.
    order : int, optional
        Number of complex poles (a real oscillation needs two). Default: :func:`select_order`.
    pencil : int, optional
        Pencil parameter ``L`` (Hankel columns minus one), ``order <= L <= n - order``.
        Default ``n // 3``.
    svd_tol : float
        Relative singular-value floor for the order selection, 1.
    max_order : int
        Upper limit of the selected order.
    offset : {"mean", "none"}
        Remove each channel's mean first (the operating point). Any remaining constant is fitted
        as a zero-frequency mode (a real pole near 0 1/s); with ``"none"`` the whole DC is.
    t0 : float
        Time of the first sample, s (amplitudes refer to it).
    frame : str
        Free-text frame of the signal, stored in the result.

    Returns
    -------
    ModalFit
    """
    x, is_complex, off, scale = _prepare(signals, dt, offset)
    n = x.shape[0]
    pencil = _check_pencil(pencil, n)
    hank = _stacked_hankel(x / scale[None, :], pencil)
    _, sv, vh = scipy.linalg.svd(hank, full_matrices=False)
    if order is None:
        order = select_order(sv, hank.shape, svd_tol=svd_tol, max_order=max_order)
    order = int(order)
    if not 1 <= order <= min(pencil, hank.shape[0]):
        raise InputError(f"order must lie in [1, {min(pencil, hank.shape[0])}], got {order}")
    # Rows of the Hankel matrix are combinations of [1, z, z^2, ...] and of the rows of vh, so
    # the leading rows of vh (not conjugated) span the exponentials' shift-invariant space.
    v = vh[:order].T  # (pencil + 1, order)
    shift = np.linalg.lstsq(v[:-1], v[1:], rcond=None)[0]
    z = np.linalg.eigvals(shift)
    return _finish(x, z, dt, is_complex, off, sv, t0, frame, "matrix pencil")


def prony(
    signals: np.ndarray,
    dt: float,
    *,
    order: int | None = None,
    pencil: int | None = None,
    svd_tol: float = 1e-8,
    max_order: int = 40,
    offset: str = "mean",
    t0: float = 0.0,
    frame: str = "as given",
) -> ModalFit:
    """Least-squares Prony fit (linear prediction), same model and result as :func:`matrix_pencil`.

    The prediction coefficients ``x[n] = -sum_i a_i x[n - i]`` are shared by all channels and
    found by least squares; the poles are the roots of ``1 + sum_i a_i z^-i``. Unlike the
    pencil, classical Prony uses no subspace truncation, so noise biases its damping; it is
    here for comparison. The order is selected as for the pencil (same Hankel matrix), and
    ``pencil`` is only used for that.
    """
    x, is_complex, off, scale = _prepare(signals, dt, offset)
    n = x.shape[0]
    pencil = _check_pencil(pencil, n)
    hank = _stacked_hankel(x / scale[None, :], pencil)
    sv = scipy.linalg.svd(hank, compute_uv=False)
    if order is None:
        order = select_order(sv, hank.shape, svd_tol=svd_tol, max_order=max_order)
    order = int(order)
    if not 1 <= order <= n // 2:
        raise InputError(f"order must lie in [1, {n // 2}], got {order}")
    xs = x / scale[None, :]
    # Rows: [x[k+order-1], ..., x[k]] predict x[k+order], for every channel.
    lagged = np.vstack(
        [
            scipy.linalg.hankel(xs[: n - order, c], xs[n - order - 1 : n - 1, c])[:, ::-1]
            for c in range(x.shape[1])
        ]
    )
    target = np.concatenate([xs[order:, c] for c in range(x.shape[1])])
    coef = np.linalg.lstsq(lagged, target, rcond=None)[0]
    z = np.roots(np.concatenate([[1.0], -coef]))
    return _finish(x, z, dt, is_complex, off, sv, t0, frame, "prony")


# --------------------------------------------------------------------------------------------
# Amplitudes, residual, uncertainty
# --------------------------------------------------------------------------------------------


def _finish(x, z, dt, is_complex, off, sv, t0, frame, method) -> ModalFit:
    n, n_ch = x.shape
    z = z[np.abs(z) > 0.0].astype(complex)
    z = z[np.abs(np.log(np.abs(z))) * n < _MAX_LOG_GROWTH]
    if is_complex:
        osc = np.ones(z.size, dtype=bool)
    else:
        # The pencil (and the Prony polynomial) of a real signal is real: its eigenvalues are
        # real or come in exact conjugate pairs. Keep one per pair (Im z > 0) and the real
        # ones, which are self-conjugate: non-oscillating (z > 0, omega = 0) or at the
        # Nyquist frequency (z < 0); their amplitudes are real.
        self_conj = np.abs(z.imag) <= 1e-12 * np.abs(z)
        z = np.concatenate([z[(z.imag > 0.0) & ~self_conj], z[self_conj].real + 0j])
        osc = np.arange(z.size) < np.count_nonzero(z.imag > 1e-12 * np.abs(z))
    s = np.log(z) / dt
    if not is_complex:
        s = np.where(osc, s, s.real + 1j * np.where(z.real < 0.0, np.pi / dt, 0.0))
    tt = np.arange(n) * dt
    basis = np.exp(np.outer(tt, s))  # (n, k): exp(s_k t_n)
    if is_complex:
        design = basis
    else:
        # Real model: Re(A e^{st}) = Re(A) Re(e^{st}) - Im(A) Im(e^{st}), Im(A) only for pairs.
        design = np.hstack([basis.real, -basis[:, osc].imag])
    col = np.linalg.norm(design, axis=0)
    col[col == 0.0] = 1.0
    coef = np.linalg.lstsq(design / col, x, rcond=None)[0] / col[:, None]
    if is_complex:
        amp = coef
    else:
        amp = coef[: s.size].astype(complex)
        amp[osc] += 1j * coef[s.size :]
    model = _contributions(s, amp, tt, is_complex)  # (k, n, channels)
    resid = x - model.sum(axis=0)
    norm_x = np.linalg.norm(x)
    residual = float(np.linalg.norm(resid) / norm_x) if norm_x > 0.0 else 0.0

    # Noise variance per channel, corrected for the fitted real parameters.
    n_amp = 2 * s.size if is_complex else design.shape[1]
    n_pole = s.size + int(np.count_nonzero(osc))
    n_data = x.size * (2 if is_complex else 1)
    dof_fraction = max(n_data - n_amp * n_ch - n_pole, 1) / n_data
    noise_var = np.mean(np.abs(resid) ** 2, axis=0) / dof_fraction
    sig_std, om_std = _pole_std(s, amp, tt, is_complex, osc, noise_var)

    energy = np.sum(np.abs(model) ** 2, axis=(1, 2)) * dt
    total = energy.sum()
    modes = tuple(
        Mode(
            sigma=float(s[k].real),
            omega=float(s[k].imag),
            amplitude=amp[k].copy(),
            energy=float(energy[k]),
            share=float(energy[k] / total) if total > 0.0 else 0.0,
            sigma_std=float(sig_std[k]),
            omega_std=float(om_std[k]),
        )
        for k in np.argsort(-energy)
    )
    n_poles = s.size if is_complex else s.size + int(np.count_nonzero(osc))
    return ModalFit(
        modes=modes,
        order=int(n_poles),
        residual=residual,
        channels=n_ch,
        dt=float(dt),
        t0=float(t0),
        n_samples=n,
        is_complex=is_complex,
        offset=np.asarray(off),
        noise_std=np.sqrt(noise_var),
        singular_values=np.asarray(sv),
        method=method,
        frame=frame,
    )


def _contributions(s, amp, tt, is_complex) -> np.ndarray:
    """Per-mode contributions, shape ``(modes, n, channels)``."""
    wave = np.exp(np.outer(s, tt))[:, :, None] * amp[:, None, :]
    return wave if is_complex else wave.real


def _pole_std(s, amp, tt, is_complex, pair, noise_var):
    """One-sigma uncertainty of sigma and omega from the linearised least-squares covariance.

    Parameters are every pole's sigma and omega (omega only for oscillating modes of a real
    signal) and every channel's amplitude (real and imaginary parts). Each channel's rows are
    weighted by its estimated noise standard deviation; the covariance is ``inv(J^T J)`` of the
    weighted real Jacobian ``J`` (Gauss-Newton / Cramer-Rao at the estimate).
    """
    k = s.size
    n_ch = amp.shape[1]
    e = np.exp(np.outer(tt, s))  # (n, k)
    te = tt[:, None] * e
    blocks = []
    for c in range(n_ch):
        w = 1.0 / np.sqrt(noise_var[c]) if noise_var[c] > 0.0 else 0.0
        d_sigma = te * amp[:, c][None, :]  # derivative of A e^{st} w.r.t. sigma
        d_omega = 1j * d_sigma
        if is_complex:
            cols = [d_sigma, d_omega, e, 1j * e]
            jac_c = np.hstack(cols)
            # Circular noise: real and imaginary parts each carry half the variance.
            jac_c = np.vstack([jac_c.real, jac_c.imag]) * (w * np.sqrt(2.0))
        else:
            cols = [d_sigma.real, d_omega[:, pair].real, e.real, (1j * e[:, pair]).real]
            jac_c = np.hstack(cols) * w
        blocks.append(jac_c)
    # Pole columns are shared; amplitude columns belong to one channel: lay them out blockwise.
    n_pole = 2 * k if is_complex else k + int(np.count_nonzero(pair))
    n_amp = blocks[0].shape[1] - n_pole
    rows = []
    for c, jac_c in enumerate(blocks):
        amp_cols = np.zeros((jac_c.shape[0], n_amp * n_ch))
        amp_cols[:, c * n_amp : (c + 1) * n_amp] = jac_c[:, n_pole:]
        rows.append(np.hstack([jac_c[:, :n_pole], amp_cols]))
    jac = np.vstack(rows)
    r = np.linalg.qr(jac, mode="r")
    try:
        r_inv = scipy.linalg.solve_triangular(r, np.eye(r.shape[0]))
        var = np.sum(r_inv[:n_pole] ** 2, axis=1)
    except (np.linalg.LinAlgError, ValueError):
        var = np.full(n_pole, np.inf)
    sig_std = np.sqrt(var[:k])
    om_std = np.zeros(k)
    if is_complex:
        om_std[:] = np.sqrt(var[k : 2 * k])
    else:
        om_std[pair] = np.sqrt(var[k:n_pole])
    return sig_std, om_std


def modal_signal(modes, t: np.ndarray, t0: float, is_complex: bool) -> np.ndarray:
    """Sum of the modes' contributions at times ``t`` (s), shape ``(len(t), channels)``.

    Parameters
    ----------
    modes : sequence of Mode
        Modes to add (all with the same number of channels).
    t : numpy.ndarray
        Times, s.
    t0 : float
        Reference time of the amplitudes, s.
    is_complex : bool
        Complex model ``A e^{s(t-t0)}`` if True, else ``Re(A e^{s(t-t0)})``.
    """
    t = np.asarray(t, dtype=float)
    if not modes:
        raise InputError("no modes to evaluate")
    s = np.array([m.s for m in modes])
    amp = np.array([m.amplitude for m in modes])
    return _contributions(s, amp, t - t0, is_complex).sum(axis=0)


# --------------------------------------------------------------------------------------------
# Picking modes
# --------------------------------------------------------------------------------------------


def _in_band(mode: Mode, band_hz) -> bool:
    if band_hz is None:
        # Oscillating: frequency distinguishable from zero (a DC pole of a complex signal has
        # a small omega of either sign).
        return abs(mode.omega) > max(3.0 * mode.omega_std, 1e-6) and not mode.is_dc
    lo, hi = band_hz
    return lo <= mode.freq_hz <= hi


def dominant_mode(fit: ModalFit, band_hz: tuple[float, float] | None = None) -> Mode:
    """Most energetic mode with ``band_hz[0] <= freq_hz <= band_hz[1]`` (Hz, fit's frame).

    Without a band, the most energetic oscillating (omega != 0) mode. Frequencies are signed
    for complex signals.
    """
    for mode in fit.modes:  # already by decreasing energy
        if _in_band(mode, band_hz):
            return mode
    raise InputError(f"no mode of the fit lies in the band {band_hz} Hz")


def critical_mode(
    fit: ModalFit, band_hz: tuple[float, float] | None = None, min_share: float = 0.01
) -> Mode:
    """Least damped (largest sigma) mode in the band carrying at least ``min_share`` of energy.

    Spare poles of an over-estimated order carry little energy; ``min_share`` (1) keeps them
    from being mistaken for the critical mode.
    """
    cands = [m for m in fit.modes if _in_band(m, band_hz) and m.share >= min_share]
    if not cands:
        raise InputError(f"no mode in the band {band_hz} Hz with share >= {min_share}")
    return max(cands, key=lambda m: m.sigma)
