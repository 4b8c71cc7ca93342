r"""Estimation of the critical zero of D(s) from sampled frequency responses (seed II-C-2, V-B-2).

Derivation of the seed's eq. ``damping``
----------------------------------------
Near a simple zero ``z_o = sigma_o + j w_o`` the determinant is, to first order (eq. ``D_de``),
``D(s) = (s - z_o) (a + j b)`` with the constant ``a + j b = dD/ds``. On the axis ``s = j w``::

    D(jw) = (-sigma_o + j (w - w_o)) (a + j b)
    Re D  = (w_o - w) b - sigma_o a,        Im D = (w - w_o) a - sigma_o b     (eq. ex_Re_Im)

so ``dRe D/dw = -b`` and ``dIm D/dw = a`` (eq. ``cal_a_b``: ``a`` and ``b`` are per rad/s).
Solving the linear model for the zero at any axis point gives ``z_o = jw - D(jw)/(a + j b)``
(:func:`linear_model_zero`). At a zero crossing of ``Im D`` the second equation gives
``w_o = w - sigma_o b / a`` and, put into the first, ``Re D = -sigma_o (a^2 + b^2) / a``,
hence (eq. ``damping``, :func:`damping_zero`)::

    sigma_o = -Re D a / (a^2 + b^2),        w_o = w - sigma_o b / a.

Both are exact when D is exactly linear in s (tested).

Consistency of the seed's tables with eq. ``damping``
-----------------------------------------------------
Each row's own ``(f, Re D, a, b)`` (``w = 2 pi f``, f in Hz) was put into eq. ``damping``
and compared with the row's ``z_o``, allowing for the rounding of every printed digit
(``tests/test_critical_pole.py::test_seed_tables_against_eq_damping``). "w_o sign" says which
sign of the correction reproduces the printed w_o: the printed ``w - sigma_o b/a`` ("eq"),
``w + sigma_o b/a`` ("flipped"), or both (the correction is below the rounding of f):

==========================  ========  ===================  ==================  ==========
table                       row       sigma eq. / seed     w_o eq. / seed      w_o sign
==========================  ========  ===================  ==================  ==========
tab_omega_damp_simulation   Krp .15   -0.0396 / -0.1579 x  348.673 / 348.89    either
tab_omega_damp_simulation   Krp .1    0.2630 / 0.26387 ~   346.403 / 345.99    flipped
tab_omega_damp              1000 uF   -0.2622 / -0.262     21.652 / 22.556     flipped
tab_omega_damp              800 uF    1.4569 / 1.456       31.832 / 28.475     flipped
tab_omega_damp              600 uF    2.7466 / 2.747       38.789 / 34.579     flipped
mis_cri_z                   with      0.0133 / 0.013       344.394 / 344.4     either
mis_cri_z                   without   -0.0138 / -0.014     343.426 / 343.4     either
imp_cri_z                   Krp .15   -0.1424 / -0.1430 ~  348.070 / 348.08    either
imp_cri_z                   Krp .1    0.2168 / 0.2518 x    347.563 / 347.6     either
==========================  ========  ===================  ==================  ==========

``x``: sigma disagrees (factor 4 and 14 %); ``~``: sigma agrees to 0.3-0.4 % but not to the
printed digits (probably computed from unrounded inputs). All four HIL/simulation rows whose
w_o correction exceeds the rounding were computed with the opposite sign of ``b`` in it
(``w + sigma_o b/a``), i.e. with ``b = +dRe D/dw``; the seed's estimates in ``tab_com_do``
(800/600 uF, "piecewise linear") are those rows of ``tab_omega_damp``. We follow the derived
(printed) eq. ``damping``, which is exact on exactly linear D (tested).

Estimators
----------
``"linear"``, ``"cubic"``, ``"lagrange"`` (the seed's three "frequency response processing"
options, :func:`seed_estimate`): D samples in a window of ``2 * SEED_HALF_WINDOW + 1`` samples
centred on the sample of least ``|D|`` are resampled every 0.1 Hz by piecewise-linear
interpolation, a least-squares cubic in f (Re and Im separately), or the Lagrange polynomial
through all the window's samples; the ``Im D`` zero crossing of the resampled curve nearest
the least-``|D|`` sample is the anchor; ``a, b`` are the forward differences of eq. ``slope``
over the 0.1 Hz step holding it; eq. ``damping`` gives the zero. The window width is our
reading: the seed does not state it.

``"yfit"`` (the default, :func:`local_fit_estimate`): the grid is white box, so only the
device admittance is modelled. Over the ``k = 8`` samples nearest a candidate frequency the
four entries of ``Y_DFIG`` are fitted by least squares with a rational function in s with a
common denominator (numerator degree 4, denominator degree 3; Sanathanan-Koerner iteration,
:func:`rational_fit`), ``D(s) = det(I + Z(s) Y(s))`` (or the impedance form) is evaluated *off
the axis* with the exact ``Z(s)`` (``grid.impedance_at``; a measured grid is fitted like Y),
and a damped Newton iteration finds the root (on ``D(s) prod (s - p)``, the grid's known axis
poles p near the window divided out, so a zero just beside the series C's pole is reachable).
The window is re-centred on the root until it stops moving. Why this design:

* D is far from linear over a 1-2 Hz sample interval when the critical zero sits next to a
  lightly damped device pole (the usual case: the critical mode is a device mode moved by the
  grid). Eq. ``damping`` and any polynomial model of D (or of Y) then fail; a low-order
  rational model holds that pole exactly (tested: a polynomial Y fit gave errors of several
  1/s where the rational one gives 1e-5).
* The grid's 1/s poles at 0 Hz and ``2 f1`` (series C) stay out of the fit: they enter only
  through the exact Z. A local model of D itself is poor there (the seed's HIL zero near
  5 Hz sits next to the 0 Hz pole).
* The root is found where it is, off the axis, not extrapolated from one axis point.

Finding the right zero. The seed's least-``|D|`` rule can pick a neighbour of the true
near-zero or another near-axis loop of the trajectory when samples are coarse. ``"yfit"``
instead starts a local root search from *every* candidate: every interval where ``Re D`` or
``Im D`` changes sign (or the given crossings' intervals) and every local minimum of ``|D|``.
A root is kept only if its local model is valid: Newton converged, the root's frequency lies
inside the fitted window, ``|sigma|`` is at most half the window's half-width ``h`` (rad/s:
11 1/s at 1 Hz spacing, 22 1/s at 2 Hz; farther zeros are not "critical" and are outside
what eight samples on the axis can resolve), and a lower-order fit (degrees 3/2) agrees on it
to within ``0.1 h``. Among the valid roots the one with the largest real part (the dominant
mode) is the critical zero; near ties (a zero and its MSD mirror ``sigma + j(2 w1 - w)``,
within their order sensitivities) go to the root where ``|D|`` on the axis is least, as in
the seed. No valid root gives ``None``.

Uncertainty of ``"yfit"`` (1 sigma each of real and imaginary part): the root's sensitivity
to the real and imaginary part of every fitted sample (finite differences through fit and
Newton, :func:`root_jacobian`), propagated linearly for independent noise of standard
deviation ``level * |Y_ij|`` on each part, where ``level`` is the larger of ``noise_rel``
(relative noise ``Y (1 + e)``, ``Re e``, ``Im e`` each of standard deviation ``noise_rel``)
and the relative noise level implied by the fit residual; combined in quadrature with the
difference between the main and the lower-order fit's roots (model-order sensitivity). A
measured grid's own noise is not included.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from .determinant import FORMS, det2, determinant, return_difference_det
from .errors import InputError
from .results import CriticalPole, Crossing

#: The seed's interpolation step for the frequency response processing, Hz.
SEED_STEP_HZ = 0.1
#: Samples each side of the least-|D| sample used by the seed-style estimators.
SEED_HALF_WINDOW = 3

TWO_PI = 2.0 * np.pi


# --------------------------------------------------------------------------------------------
# The linear model of D (eqs. D_de, ex_Re_Im, damping, cal_a_b)
# --------------------------------------------------------------------------------------------
def linear_model_zero(omega, d, a, b):
    """Zero of the linear model ``D(s) = (s - z_o)(a + jb)`` through ``D(j omega) = d``.

    Parameters
    ----------
    omega : float or ndarray
        Axis point, rad/s.
    d : complex or ndarray
        D at ``j omega`` (dimensionless).
    a, b : float or ndarray
        ``a = dIm D/d omega``, ``b = -dRe D/d omega``, per rad/s.

    Returns
    -------
    complex or ndarray
        ``z_o = j omega - d / (a + j b)``, rad/s.
    """
    return 1j * np.asarray(omega) - np.asarray(d) / (np.asarray(a) + 1j * np.asarray(b))


def damping_zero(omega, re_d, a, b):
    """The seed's eq. ``damping``: the zero from an ``Im D = 0`` crossing.

    Parameters
    ----------
    omega : float or ndarray
        Crossing frequency, rad/s.
    re_d : float or ndarray
        Re D at the crossing.
    a, b : float or ndarray
        Slopes of eq. ``cal_a_b``, per rad/s.

    Returns
    -------
    complex or ndarray
        ``sigma_o + j w_o`` with ``sigma_o = -re_d a/(a^2+b^2)`` (1/s) and
        ``w_o = omega - sigma_o b/a`` (rad/s).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    sigma = -np.asarray(re_d) * a / (a**2 + b**2)
    return sigma + 1j * (np.asarray(omega) - sigma * b / a)


def slopes_ab(omega0, d0, omega1, d1):
    """Eq. ``cal_a_b``: ``(a, b)`` per rad/s from D at two axis points (rad/s)."""
    step = omega1 - omega0
    return (np.imag(d1) - np.imag(d0)) / step, -(np.real(d1) - np.real(d0)) / step


# --------------------------------------------------------------------------------------------
# Candidates on the sampled trajectory
# --------------------------------------------------------------------------------------------
def sign_change_intervals(x: np.ndarray) -> np.ndarray:
    """Indices ``i`` where the real array ``x`` changes sign between samples ``i`` and ``i+1``
    (a zero sample counts as a change on both sides)."""
    s = np.sign(np.asarray(x, dtype=float))
    return np.flatnonzero((s[:-1] * s[1:]) <= 0)


def local_minima(x: np.ndarray) -> np.ndarray:
    """Indices of the interior local minima of ``x`` (and its end samples if lower than their
    neighbour)."""
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        return np.arange(x.size)
    left = np.concatenate([[np.inf], x[:-1]])
    right = np.concatenate([x[1:], [np.inf]])
    return np.flatnonzero((x <= left) & (x <= right))


def candidate_indices(freq_hz: np.ndarray, d: np.ndarray,
                      crossings: list[Crossing] | None = None) -> np.ndarray:
    """Sample indices from which to start a local root search: every axis-crossing interval
    (from ``crossings`` when given, else from the sign changes of Re D and Im D, both ends)
    and every local minimum of ``|D|``; sorted by ``|D|``."""
    if crossings is not None:
        idx = [c.interval if c.interval >= 0 else
               int(np.clip(np.searchsorted(freq_hz, c.freq_hz) - 1, 0, len(freq_hz) - 2))
               for c in crossings]
        starts = np.asarray(idx, dtype=int)
    else:
        starts = np.concatenate([sign_change_intervals(d.real), sign_change_intervals(d.imag)])
    idx = np.concatenate([starts, starts + 1, local_minima(np.abs(d))])
    idx = np.unique(np.clip(idx, 0, len(freq_hz) - 1))
    return idx[np.argsort(np.abs(d[idx]), kind="stable")]


# --------------------------------------------------------------------------------------------
# The seed's three estimators
# --------------------------------------------------------------------------------------------
def resample(freq_hz: np.ndarray, values: np.ndarray, f_new: np.ndarray,
             method: str) -> np.ndarray:
    """Resample complex ``values`` (at ``freq_hz``, Hz) at ``f_new`` (Hz).

    ``method`` is ``"linear"`` (piecewise linear), ``"cubic"`` (least-squares cubic in f,
    real and imaginary parts separately) or ``"lagrange"`` (the interpolating polynomial
    through all the points, barycentric form).
    """
    f = np.asarray(freq_hz, dtype=float)
    v = np.asarray(values, dtype=complex)
    if method == "linear":
        return np.interp(f_new, f, v.real) + 1j * np.interp(f_new, f, v.imag)
    # centre and scale f for a well-conditioned polynomial
    fc, fs = 0.5 * (f[0] + f[-1]), 0.5 * (f[-1] - f[0])
    x, xn = (f - fc) / fs, (np.asarray(f_new) - fc) / fs
    if method == "cubic":
        coef = np.polynomial.polynomial.polyfit(x, np.column_stack([v.real, v.imag]), 3)
        fit = np.polynomial.polynomial.polyval(xn, coef)
        return fit[0] + 1j * fit[1]
    if method == "lagrange":
        w = np.array([1.0 / np.prod(xi - np.delete(x, i)) for i, xi in enumerate(x)])
        diff = xn[:, None] - x[None, :]
        exact = np.isclose(diff, 0.0, atol=1e-14)
        diff[exact] = 1.0
        kern = w[None, :] / diff
        out = (kern @ v) / kern.sum(axis=1)
        rows, cols = np.nonzero(exact)
        out[rows] = v[cols]
        return out
    raise InputError(f"unknown resampling method {method!r}")


@dataclasses.dataclass(frozen=True)
class AnchorEstimate:
    """A zero from eq. ``damping`` at an ``Im D = 0`` anchor.

    Attributes
    ----------
    zero : complex
        sigma (1/s) + j omega (rad/s), stationary frame.
    freq_hz : float
        Anchor frequency, Hz.
    re_d, a, b : float
        Re D at the anchor; slopes of eq. ``cal_a_b`` per rad/s.
    """

    zero: complex
    freq_hz: float
    re_d: float
    a: float
    b: float


def seed_estimate(freq_hz: np.ndarray, d: np.ndarray, method: str, *,
                  step_hz: float = SEED_STEP_HZ,
                  half_window: int = SEED_HALF_WINDOW) -> AnchorEstimate | None:
    """The seed's critical-zero estimate (II-C-2 with V-B-2's data processing).

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Sample frequencies, Hz, increasing.
    d : ndarray, shape (n,)
        D at those frequencies.
    method : {"linear", "cubic", "lagrange"}
        Resampling of the window (see :func:`resample`).
    step_hz : float
        Resampling step, Hz (the seed's 0.1 Hz).
    half_window : int
        Samples each side of the least-|D| sample that are resampled.

    Returns
    -------
    AnchorEstimate or None
        None when the resampled window has no ``Im D`` zero crossing.
    """
    f = np.asarray(freq_hz, dtype=float)
    d = np.asarray(d, dtype=complex)
    k = int(np.argmin(np.abs(d)))
    lo, hi = max(0, k - half_window), min(len(f), k + half_window + 1)
    if hi - lo < 2 or (method == "cubic" and hi - lo < 4):
        return None
    fw, dw = f[lo:hi], d[lo:hi]
    n_fine = int(np.floor((fw[-1] - fw[0]) / step_hz + 1e-9)) + 1
    f_fine = fw[0] + step_hz * np.arange(n_fine)
    d_fine = resample(fw, dw, f_fine, method)
    cross = sign_change_intervals(d_fine.imag)
    if cross.size == 0:
        return None
    j = int(cross[np.argmin(np.abs(f_fine[cross] - f[k]))])
    if j + 1 >= n_fine:
        j -= 1
    # crossing inside the fine step by linear interpolation of Im D
    im0, im1 = d_fine[j].imag, d_fine[j + 1].imag
    t = 0.0 if im0 == im1 else im0 / (im0 - im1)
    f_cross = f_fine[j] + t * step_hz
    re_cross = d_fine[j].real + t * (d_fine[j + 1].real - d_fine[j].real)
    w0, w1 = TWO_PI * f_fine[j], TWO_PI * f_fine[j + 1]
    a, b = slopes_ab(w0, d_fine[j], w1, d_fine[j + 1])
    if a == 0.0:
        return None
    z = damping_zero(TWO_PI * f_cross, re_cross, a, b)
    return AnchorEstimate(complex(z), float(f_cross), float(re_cross), float(a), float(b))


# --------------------------------------------------------------------------------------------
# "yfit": local rational fit of the device admittance, exact grid, Newton off the axis
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RationalFit:
    """``N_e(x) / q(x)`` for several entries ``e`` sharing the denominator
    ``q(x) = 1 + q_1 x + ... + q_m x^m``.

    Attributes
    ----------
    num : ndarray, shape (n + 1, n_entries)
        Numerator coefficients, lowest power first (units of the fitted data).
    den : ndarray, shape (m,)
        Denominator coefficients ``q_1 .. q_m`` (dimensionless).
    """

    num: np.ndarray
    den: np.ndarray

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.atleast_1d(x)
        q = 1.0 + (x[:, None] ** np.arange(1, self.den.size + 1)[None, :]) @ self.den
        return ((x[:, None] ** np.arange(self.num.shape[0])[None, :]) @ self.num) / q[:, None]


def rational_fit(x: np.ndarray, values: np.ndarray, num_degree: int, den_degree: int, *,
                 iterations: int = 8) -> RationalFit:
    """Least-squares common-denominator rational fit (Sanathanan-Koerner iteration).

    Each iteration solves the linearised problem ``min sum_k |N_e(x_k) - q(x_k) v_ke|^2 /
    |q_prev(x_k)|^2`` (Levy's first step has ``q_prev = 1``), which converges to the
    rational least-squares fit when the data are close to rational. A shared denominator
    holds the device's poles near the window (lightly damped modes, where a polynomial
    fails) once for all four entries.

    Parameters
    ----------
    x : ndarray, shape (k,)
        Complex, scaled frequency variable (dimensionless, |x| <~ 1 on the data).
    values : ndarray, shape (k, n_entries)
        Complex data.
    num_degree, den_degree : int
        Degrees ``n`` and ``m``; ``n_entries (n + 1) + m <= n_entries k``.
    iterations : int
        Sanathanan-Koerner iterations.
    """
    k, ne = values.shape
    n1, m = num_degree + 1, den_degree
    powers_n = x[:, None] ** np.arange(n1)[None, :]
    powers_m = x[:, None] ** np.arange(1, m + 1)[None, :]
    weight = np.ones(k)
    den = np.zeros(m, dtype=complex)
    for _ in range(iterations):
        # The unknowns of the numerators appear in one block per entry with the same
        # (weighted) basis, so they are projected out exactly (separable least squares):
        # first the shared denominator from the projected equations, then each numerator.
        basis_q, basis_r = np.linalg.qr(powers_n * weight[:, None])
        wv = values * weight[:, None]

        def project(a, q=basis_q):
            return a - q @ (q.conj().T @ a)

        if m:
            mat = np.concatenate([project(-wv[:, e:e + 1] * powers_m) for e in range(ne)])
            rhs = project(wv).T.reshape(-1)
            # equilibrate the columns (powers of x differ in scale)
            scale = np.linalg.norm(mat, axis=0)
            scale[scale == 0] = 1.0
            den = np.linalg.lstsq(mat / scale, rhs, rcond=None)[0] / scale
        q_val = 1.0 + powers_m @ den
        num = np.linalg.solve(basis_r, basis_q.conj().T @ (wv * q_val[:, None]))
        weight = 1.0 / np.maximum(np.abs(q_val), 1e-12)
    return RationalFit(num, den)


@dataclasses.dataclass(frozen=True)
class FitSpec:
    """Settings of the "yfit" local model.

    Attributes
    ----------
    samples : int
        Samples per window.
    num_degree, den_degree : int
        Degrees of the main rational fit.
    lower : tuple of int
        Degrees (num, den) of the lower-order fit used for the model-order sensitivity.
    """

    samples: int = 8
    num_degree: int = 4
    den_degree: int = 3
    lower: tuple[int, int] = (3, 2)

    def lowered(self) -> FitSpec:
        return dataclasses.replace(self, num_degree=self.lower[0], den_degree=self.lower[1])


@dataclasses.dataclass(frozen=True)
class GridData:
    """The grid side of D, as the local models need it.

    Attributes
    ----------
    form : str
        "admittance" or "impedance" (which D, :mod:`apsam.determinant`).
    z_at : callable or None
        Exact grid MSD impedance at complex s (rad/s), ``(n,) -> (n, 2, 2)`` ohm.
    z_samples : ndarray or None
        Grid MSD impedance samples (n, 2, 2), ohm, at the device's frequencies, fitted
        locally when ``z_at`` is None.
    axis_poles_s : tuple of complex
        Known poles of D on the axis, rad/s: ``j 2 pi f`` of ``grid.axis_poles_hz`` in the
        admittance form, none in the impedance form.
    """

    form: str = "admittance"
    z_at: Callable | None = None
    z_samples: np.ndarray | None = None
    axis_poles_s: tuple[complex, ...] = ()


def complex_derivative(fun: Callable, s: complex, h: float) -> complex:
    """Derivative of an analytic ``fun`` (array -> array) at ``s``. Analytic, so a central
    difference along the real axis of s is its complex derivative; the step 1e-6 h balances
    truncation (~1e-12 relative) and rounding (~1e-10 relative) for a function that varies
    on the scale h (rad/s)."""
    eps = 1e-6 * h
    v = fun(np.array([s + eps, s - eps]))
    return complex((v[0] - v[1]) / (2 * eps))


@dataclasses.dataclass(frozen=True)
class LocalModel:
    """D(s) near the axis from a local rational fit of the device (and of a measured grid).

    Attributes
    ----------
    s_c : complex
        Centre of the window, ``j w_c``, rad/s.
    h : float
        Scale of the fit variable ``x = (s - s_c)/h``: half the window width, rad/s.
    y_fit : RationalFit
        ``Y_11, Y_12, Y_21, Y_22`` (S).
    z_fit : RationalFit or None
        Fitted grid impedance (ohm) when the grid has no exact ``z_at``.
    grid : GridData
    poles : tuple of complex
        The known axis poles of D within ``3 h`` of the window centre, rad/s.
    """

    s_c: complex
    h: float
    y_fit: RationalFit
    z_fit: RationalFit | None
    grid: GridData
    poles: tuple[complex, ...] = ()

    def y(self, s) -> np.ndarray:
        return self.y_fit((np.atleast_1d(s) - self.s_c) / self.h).reshape(-1, 2, 2)

    def z(self, s) -> np.ndarray:
        s = np.atleast_1d(s)
        if self.grid.z_at is not None:
            return self.grid.z_at(s)
        return self.z_fit((s - self.s_c) / self.h).reshape(-1, 2, 2)

    def det(self, s) -> np.ndarray:
        """D at complex ``s`` (rad/s). The impedance form is computed as
        ``det(I + Z Y) / (det Z det Y)`` (equal to ``det(I + Y^-1 Z^-1)``), which gives inf
        rather than an exception where a fitted matrix is singular off the data."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        z, y = self.z(s), self.y(s)
        d = return_difference_det(z, y)
        if self.grid.form == "impedance":
            with np.errstate(divide="ignore", invalid="ignore"):
                d = d / (det2(z) * det2(y))
        return d

    def regular(self, s) -> np.ndarray:
        """``D(s) prod (s - p)/h`` over the known nearby axis poles p: same zeros, but no
        pole for Newton's method to be thrown off by (a zero 0.2 Hz from the series C's
        pole at 2 f1 is otherwise out of reach from samples 2 Hz apart)."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        out = self.det(s)
        for p in self.poles:
            out = out * ((s - p) / self.h)
        return out

    def ddet(self, s: complex) -> complex:
        """dD/ds at ``s`` (rad/s)."""
        return complex_derivative(self.det, s, self.h)


def fit_local_model(freq_hz: np.ndarray, y: np.ndarray, idx: np.ndarray, spec: FitSpec,
                    grid: GridData) -> LocalModel:
    """Fit a :class:`LocalModel` over the samples ``idx`` of ``y`` (n, 2, 2) S at
    ``freq_hz`` (n,) Hz (and of ``grid.z_samples`` when the grid has no exact ``z_at``)."""
    f = freq_hz[idx]
    w_c = TWO_PI * 0.5 * (f[0] + f[-1])
    h = max(TWO_PI * 0.5 * (f[-1] - f[0]), 1e-12)
    x = (1j * TWO_PI * f - 1j * w_c) / h
    y_fit = rational_fit(x, y[idx].reshape(-1, 4), spec.num_degree, spec.den_degree)
    z_fit = None
    if grid.z_at is None:
        z_fit = rational_fit(x, grid.z_samples[idx].reshape(-1, 4), spec.num_degree,
                             spec.den_degree)
    poles = tuple(p for p in grid.axis_poles_s if abs(p - 1j * w_c) <= 3.0 * h)
    return LocalModel(1j * w_c, h, y_fit, z_fit, grid, poles)


def newton_root(model: LocalModel, s0: complex, *, max_iter: int = 60,
                max_dist: float | None = None) -> tuple[complex, bool]:
    """Damped Newton's method on ``model.regular`` (the zeros of D) from ``s0`` (rad/s).

    Near a lightly damped device pole D is far from linear over a sample interval and a
    plain Newton step can jump out of the window. Steps are therefore limited to 0.2 h and
    halved until ``|D|`` decreases (the Newton direction of an analytic function is a descent
    direction of ``|D|``, so this converges to a zero, never to a pole). Gives up when the
    iterate leaves a disc of radius ``max_dist`` (rad/s, default 3 h) around the window
    centre. Returns ``(root, converged)``.
    """
    max_dist = 3.0 * model.h if max_dist is None else max_dist
    s = complex(s0)
    val = complex(model.regular(s)[0])
    for _ in range(max_iter):
        deriv = complex_derivative(model.regular, s, model.h)
        if deriv == 0 or not np.isfinite(deriv):
            return s, False
        step = val / deriv
        newton = abs(step)
        # converged to rounding: 1e-11 of the window scale (~1e-10 rad/s)
        if newton <= 1e-11 * model.h:
            return s - step, True
        if abs(step) > 0.2 * model.h:
            step *= 0.2 * model.h / abs(step)
        for _ in range(30):
            trial = s - step
            trial_val = complex(model.regular(trial)[0])
            if np.isfinite(trial_val) and abs(trial_val) < abs(val):
                break
            step *= 0.5
        else:
            # |D| cannot decrease any more: at a zero if only rounding is left (1e-7 h
            # is far below any fit error), stuck otherwise
            return s, newton <= 1e-7 * model.h
        s, val = trial, trial_val
        if abs(s - model.s_c) > max_dist:
            return s, False
        if val == 0:
            return s, True
    return s, False


def window_indices(freq_hz: np.ndarray, f_hz: float, k: int) -> np.ndarray:
    """The ``k`` samples nearest ``f_hz`` (sorted)."""
    return np.sort(np.argsort(np.abs(freq_hz - f_hz), kind="stable")[:k])


@dataclasses.dataclass(frozen=True)
class LocalRoot:
    """A root of a local model.

    Attributes
    ----------
    zero : complex
        Root of the main fit, rad/s.
    zero_lower : complex
        Root of the lower-order fit from the same window (nan if it did not converge).
    model : LocalModel
    idx : ndarray of int
        The window's sample indices.
    valid : bool
        Whether the local model supports the root (module docstring).
    """

    zero: complex
    zero_lower: complex
    model: LocalModel
    idx: np.ndarray
    valid: bool


def local_root(freq_hz: np.ndarray, y: np.ndarray, grid: GridData, f_start_hz: float,
               spec: FitSpec, max_recentre: int = 4) -> LocalRoot | None:
    """Root of the local model started at ``f_start_hz`` (Hz); the window is re-centred on
    the root's frequency until it stops moving. None when Newton does not converge."""
    idx = window_indices(freq_hz, f_start_hz, spec.samples)
    s0 = 1j * TWO_PI * f_start_hz
    for _ in range(max_recentre):
        model = fit_local_model(freq_hz, y, idx, spec, grid)
        root, ok = newton_root(model, s0)
        if not ok:
            return None
        s0 = root
        new_idx = window_indices(freq_hz, root.imag / TWO_PI, spec.samples)
        if np.array_equal(new_idx, idx):
            break
        idx = new_idx
    lower = fit_local_model(freq_hz, y, idx, spec.lowered(), grid)
    root_lower, ok_lower = newton_root(lower, root)
    f = freq_hz[idx]
    inside = f[0] - 1e-9 <= root.imag / TWO_PI <= f[-1] + 1e-9
    near_axis = abs(root.real) <= 0.5 * model.h
    agree = ok_lower and abs(root_lower - root) <= 0.1 * model.h
    return LocalRoot(root, root_lower if ok_lower else complex(np.nan, np.nan), model, idx,
                     bool(inside and near_axis and agree))


def root_jacobian(freq_hz: np.ndarray, y: np.ndarray, grid: GridData, r: LocalRoot,
                  spec: FitSpec) -> tuple[np.ndarray, np.ndarray]:
    """Sensitivity of the root to the window's samples, by finite differences through fit and
    Newton: ``dz/dRe y`` and ``dz/dIm y``, complex arrays of shape (k, 2, 2), rad/s per S.
    The step is 1e-6 of the sample's largest entry (fit and root are smooth in the data;
    this keeps both truncation and rounding below 1e-5 relative; an entry that is exactly
    zero, e.g. a model without frequency coupling, gets a finite step too)."""
    dz_re = np.zeros((len(r.idx), 2, 2), dtype=complex)
    dz_im = np.zeros_like(dz_re)
    for m, row in enumerate(r.idx):
        step = 1e-6 * max(float(np.max(np.abs(y[row]))), 1e-300)
        for i in range(2):
            for j in range(2):
                for unit, out in ((1.0, dz_re), (1j, dz_im)):
                    yp = y.copy()
                    yp[row, i, j] += unit * step
                    model = fit_local_model(freq_hz, yp, r.idx, spec, grid)
                    root, ok = newton_root(model, r.zero)
                    out[m, i, j] = (root - r.zero) / step if ok else np.nan
    return dz_re, dz_im


def root_uncertainty(freq_hz: np.ndarray, y: np.ndarray, grid: GridData, r: LocalRoot,
                     spec: FitSpec, noise_rel: float) -> tuple[float, float] | None:
    """1-sigma uncertainty (real 1/s, imag rad/s) of a :class:`LocalRoot` (module docstring),
    or None where the sensitivities cannot be computed.

    The noise level is the larger of ``noise_rel`` and the relative residual of the fit;
    ``level`` is the RMS of the complex relative error of an entry (:mod:`apsam.noise`), so
    each real and imaginary part of each sample has standard deviation ``level * |y| / sqrt 2``
    (entries that are exactly zero stay zero: they carry no relative noise).
    """
    dz_re, dz_im = root_jacobian(freq_hz, y, grid, r, spec)
    if not (np.isfinite(dz_re).all() and np.isfinite(dz_im).all()):
        return None
    yw = y[r.idx]
    resid = r.model.y(1j * TWO_PI * freq_hz[r.idx]) - yw
    nonzero = np.abs(yw) > 0
    n_par = 4 * (spec.num_degree + 1) + spec.den_degree
    dof = max(int(nonzero.sum()) - n_par, 1)
    level_fit = np.sqrt(np.sum(np.abs(resid[nonzero] / yw[nonzero]) ** 2) / dof)
    level = max(noise_rel, float(level_fit))
    scale2 = (level * np.abs(yw)) ** 2 / 2.0
    var_re = np.sum(scale2 * (dz_re.real**2 + dz_im.real**2))
    var_im = np.sum(scale2 * (dz_re.imag**2 + dz_im.imag**2))
    order = r.zero_lower - r.zero if np.isfinite(r.zero_lower) else complex(np.inf, np.inf)
    return float(np.hypot(np.sqrt(var_re), order.real)), float(np.hypot(np.sqrt(var_im),
                                                                          order.imag))


def axis_anchor(model: LocalModel, w_guess: float) -> tuple[float, complex, float, float]:
    """The ``Im D = 0`` crossing of the model nearest ``w_guess`` (rad/s), by Newton on
    ``Im D(j w)``; falls back to ``w_guess`` if it leaves the window. Returns
    ``(w, D(jw), a, b)`` with the slopes of eq. ``cal_a_b`` per rad/s."""
    w = w_guess
    for _ in range(30):
        slope = 1j * model.ddet(1j * w)  # dD/dw = j dD/ds on the axis
        step = model.det(1j * w)[0].imag / slope.imag if slope.imag != 0 else 0.0
        w -= step
        if abs(w - model.s_c.imag) > model.h or not np.isfinite(w):
            w = w_guess
            break
        if abs(step) <= 1e-11 * model.h:
            break
    slope = 1j * model.ddet(1j * w)
    return w, complex(model.det(1j * w)[0]), float(slope.imag), float(-slope.real)


def local_fit_estimate(freq_hz: np.ndarray, y: np.ndarray, d: np.ndarray, *,
                       grid: GridData, candidates: np.ndarray | None = None,
                       noise_rel: float = 0.0, spec: FitSpec | None = None):
    """The ``"yfit"`` estimator on plain arrays.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Sample frequencies, Hz.
    y : ndarray, shape (n, 2, 2)
        Device MSD admittance samples, S.
    d : ndarray, shape (n,)
        D samples (for the default candidates).
    grid : GridData
        Form of D, exact or sampled grid impedance, known axis poles.
    candidates : ndarray of int, optional
        Start sample indices (default :func:`candidate_indices`).
    noise_rel : float
        Relative noise on the entries of ``y`` (dimensionless), for the uncertainty.
    spec : FitSpec, optional
        Window and degrees of the local fit.

    Returns
    -------
    (LocalRoot, (float, float) or None) or None
        The critical root and its 1-sigma uncertainty (1/s, rad/s; None if it cannot be
        computed), or None when no valid root is found.
    """
    spec = FitSpec() if spec is None else spec
    if len(freq_hz) < spec.samples:
        return None
    if candidates is None:
        candidates = candidate_indices(freq_hz, d)
    roots: list[LocalRoot] = []
    for i in candidates:
        r = local_root(freq_hz, y, grid, float(freq_hz[i]), spec)
        if r is None or not r.valid:
            continue
        if any(abs(r.zero - q.zero) <= 1e-6 * r.model.h for q in roots):
            continue
        roots.append(r)
    if not roots:
        return None
    best = select_root(roots)
    return best, root_uncertainty(freq_hz, y, grid, best, spec, noise_rel)


def select_root(roots: list[LocalRoot]) -> LocalRoot:
    """The critical root: the largest real part; near ties (a zero and its MSD mirror,
    within the two roots' order sensitivity) go to the one of least ``|D(j Im z)|``."""
    best = max(roots, key=lambda r: r.zero.real)

    def spread(r):
        return abs(r.zero_lower - r.zero)

    ties = [r for r in roots if best.zero.real - r.zero.real <= spread(best) + spread(r)]
    return min(ties, key=lambda r: abs(r.model.det(1j * r.zero.imag)[0]))


# --------------------------------------------------------------------------------------------
# The public entry point
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class EstimationData:
    """What every estimator receives (built by :func:`estimate_critical_pole`).

    Attributes
    ----------
    freq_hz : ndarray, shape (n,)
        Hz.
    y : ndarray, shape (n, 2, 2)
        Device MSD admittance, S.
    d : ndarray, shape (n,)
        D samples.
    grid : GridData
        Form of D and the grid side.
    noise_rel : float
        Relative noise on ``y``.
    candidates : ndarray of int
        Start sample indices for local root searches.
    """

    freq_hz: np.ndarray
    y: np.ndarray
    d: np.ndarray
    grid: GridData
    noise_rel: float
    candidates: np.ndarray


def _seed_method(method: str) -> Callable[[EstimationData], CriticalPole | None]:
    def run(data: EstimationData) -> CriticalPole | None:
        est = seed_estimate(data.freq_hz, data.d, method)
        if est is None:
            return None
        return CriticalPole(est.zero.real, est.zero.imag, est.freq_hz, est.re_d, est.a, est.b,
                            method, None)
    return run


def _yfit(data: EstimationData) -> CriticalPole | None:
    found = local_fit_estimate(data.freq_hz, data.y, data.d, grid=data.grid,
                               candidates=data.candidates, noise_rel=data.noise_rel)
    if found is None:
        return None
    root, unc = found
    w, d_anchor, a, b = axis_anchor(root.model, root.zero.imag)
    return CriticalPole(float(root.zero.real), float(root.zero.imag), float(w / TWO_PI),
                        float(d_anchor.real), a, b, "yfit", unc)


#: Estimator name -> function of the prepared data (see :func:`estimate_critical_pole`).
ESTIMATORS: dict[str, Callable[[EstimationData], CriticalPole | None]] = {
    "linear": _seed_method("linear"),
    "cubic": _seed_method("cubic"),
    "lagrange": _seed_method("lagrange"),
    "yfit": _yfit,
}
DEFAULT = "yfit"


def estimate_critical_pole(device, grid, *, form: str = "admittance", estimator: str = DEFAULT,
                           d: np.ndarray | None = None, crossings: list[Crossing] | None = None,
                           noise_rel: float = 0.0) -> CriticalPole | None:
    """Estimate the critical zero of D(s) (the closed loop's critical pole).

    Parameters
    ----------
    device : FrequencyResponse
        Device MSD response (an impedance is inverted), SI.
    grid : SeriesRLC, MeasuredGrid or similar
        Has ``impedance(freq_hz, f1_hz)``; ``impedance_at(s, f1_hz)`` (complex s, rad/s) is
        used when present, otherwise the grid's samples are fitted like the device's.
    form : {"admittance", "impedance"}
        Which D (see :mod:`apsam.determinant`).
    estimator : str
        A key of :data:`ESTIMATORS`.
    d : ndarray, shape (n,), optional
        D at ``device.freq_hz`` if already computed.
    crossings : list of Crossing, optional
        Axis crossings if already found (their intervals seed the "yfit" candidates).
    noise_rel : float
        Relative noise on the device entries, for the uncertainty (dimensionless, >= 0).

    Returns
    -------
    CriticalPole or None
        None when no critical zero can be estimated.
    """
    if estimator not in ESTIMATORS:
        raise InputError(f"unknown critical-pole estimator {estimator!r}; choose from "
                         f"{', '.join(ESTIMATORS)}")
    if form not in FORMS:
        raise InputError(f"form must be 'admittance' or 'impedance', got {form!r}")
    if not (np.isfinite(noise_rel) and noise_rel >= 0):
        raise InputError(f"noise_rel must be a number >= 0, got {noise_rel!r}")
    y = device if device.kind == "admittance" else device.inverted()
    if len(y) < 2:
        return None
    if d is None:
        d = determinant(y, grid, form)
    d = np.asarray(d, dtype=complex)
    if d.shape != y.freq_hz.shape:
        raise InputError(f"d has shape {d.shape}, expected {y.freq_hz.shape}")
    finite = np.isfinite(d)
    if not finite.all():
        # a sample on an axis pole of D (infinite Z): leave it out; crossings then locate
        # their interval by frequency, since the indices shift
        y, d = y.select(finite), d[finite]
        if crossings is not None:
            crossings = [dataclasses.replace(c, interval=-1) for c in crossings]
        if len(y) < 2:
            return None
    f1 = y.f1_hz
    exact = getattr(grid, "impedance_at", None)
    poles_hz = getattr(grid, "axis_poles_hz", lambda _: ())(f1)
    grid_data = GridData(
        form=form,
        z_at=None if exact is None else (lambda s: exact(s, f1)),
        z_samples=None if exact is not None else grid.impedance(y.freq_hz, f1),
        # Z's axis poles are poles of the admittance-form D only: in the impedance form
        # det(I + Z_DFIG Z^-1) tends to 1 there
        axis_poles_s=tuple(1j * TWO_PI * float(p) for p in poles_hz)
        if form == "admittance" else ())
    data = EstimationData(freq_hz=y.freq_hz, y=np.array(y.matrix), d=d, grid=grid_data,
                          noise_rel=float(noise_rel),
                          candidates=candidate_indices(y.freq_hz, d, crossings))
    return ESTIMATORS[estimator](data)
