"""The ``"yfit"`` local model of D: a rational fit of the device admittance, the exact grid.

Over a window of samples the four entries of the device's MSD admittance are fitted with a
common-denominator rational function (:func:`rational_fit`, Sanathanan-Koerner), and D is
evaluated off the axis with the exact (or locally fitted) grid impedance
(:class:`LocalModel`). Why this design: ``docs/critical_pole.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..determinant import det2, return_difference_det

TWO_PI = 2.0 * np.pi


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
    fails) once for all four entries. The numerators' unknowns appear in one block per
    entry with the same weighted basis, so they are projected out exactly (separable least
    squares): first the shared denominator from the projected equations (columns
    equilibrated: the powers of x differ in scale), then each numerator. Compiled
    (:func:`.sk_kernel.sk_fit`: the search fits hundreds of windows per noisy scan).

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
    from .sk_kernel import sk_fit  # numba: loaded with the first fit, not with apsam

    x = np.ascontiguousarray(x, dtype=complex)
    values = np.ascontiguousarray(values, dtype=complex)
    num = np.empty((num_degree + 1, values.shape[1]), dtype=complex)
    den = np.empty(den_degree, dtype=complex)
    sk_fit(x, values, num_degree + 1, den_degree, int(iterations), num, den)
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
