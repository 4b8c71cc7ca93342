"""The ``"yfit"`` critical-zero search: local roots of D from every candidate, the critical one.

Candidates on the sampled trajectory (:func:`candidate_indices`), a damped Newton iteration on
the local model (:func:`newton_root`), the validity tests of a root (:func:`local_root`), the
choice of the critical root (:func:`select_root`) and its uncertainty
(:func:`root_uncertainty`). The method and its reasons: ``docs/critical_pole.md``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..results import Crossing
from .local_fit import FitSpec, GridData, LocalModel, fit_local_model
from .seed import TWO_PI, local_minima, sign_change_intervals


# --------------------------------------------------------------------------------------------
# Candidates on the sampled trajectory
# --------------------------------------------------------------------------------------------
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
# Local roots
# --------------------------------------------------------------------------------------------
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
    eps = 1e-6 * model.h  # the central difference of :func:`complex_derivative`

    def value_and_slope(z: complex) -> tuple[complex, complex]:
        # D and dD/ds at z from one evaluation of three points: a trial point accepted by
        # the line search brings the slope of the next step with it (one call per step)
        v = model.regular(np.array([z, z + eps, z - eps]))
        return complex(v[0]), complex((v[1] - v[2]) / (2 * eps))

    s = complex(s0)
    val, deriv = value_and_slope(s)
    for _ in range(max_iter):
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
            trial_val, trial_deriv = value_and_slope(trial)
            if np.isfinite(trial_val) and abs(trial_val) < abs(val):
                break
            step *= 0.5
        else:
            # |D| cannot decrease any more: at a zero if only rounding is left (1e-7 h
            # is far below any fit error), stuck otherwise
            return s, newton <= 1e-7 * model.h
        s, val, deriv = trial, trial_val, trial_deriv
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
        Whether the local model supports the root (``docs/critical_pole.md``).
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
                     spec: FitSpec, noise_rel: float,
                     uncertainty: np.ndarray | None = None) -> tuple[float, float] | None:
    """1-sigma uncertainty (real 1/s, imag rad/s) of a :class:`LocalRoot`, or None where the
    sensitivities cannot be computed (the method: ``docs/critical_pole.md``).

    The noise level is the larger of ``noise_rel`` and the relative residual of the fit;
    ``level`` is the RMS of the complex relative error of an entry (:mod:`apsam.noise`), so
    each real and imaginary part of each sample has standard deviation ``level * |y| / sqrt 2``
    (entries that are exactly zero stay zero: they carry no relative noise).

    With per-point errors ``uncertainty`` (``(n, 2, 2)``, :mod:`apsam.noise`) each entry of the
    window has its own level ``u_ij``, raised by the factor ``level_fit / u_win`` where the
    fit's relative residual exceeds the window's RMS level ``u_win`` (the local model's own
    error acts as noise, as above).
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
    if uncertainty is None:
        level = max(noise_rel, float(level_fit))
        scale2 = (level * np.abs(yw)) ** 2 / 2.0
    else:
        uw = np.asarray(uncertainty, dtype=float)[r.idx]
        u_win = float(np.sqrt(np.mean(uw[nonzero] ** 2))) if nonzero.any() else 0.0
        inflate = max(1.0, float(level_fit) / u_win) if u_win > 0 else 1.0
        scale2 = (inflate * uw * np.abs(yw)) ** 2 / 2.0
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
                       noise_rel: float = 0.0, spec: FitSpec | None = None,
                       uncertainty: np.ndarray | None = None):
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
    uncertainty : ndarray, shape (n, 2, 2), optional
        Per-point relative errors of ``y`` (:func:`root_uncertainty`); replaces ``noise_rel``.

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
    return best, root_uncertainty(freq_hz, y, grid, best, spec, noise_rel, uncertainty)


#: Relative difference of ``|D(j Im z)|`` below which two tied roots count as equal in
#: :func:`select_root` (a zero and its exact MSD mirror have equal ``|D|``: rounding alone
#: would choose between them).
MIRROR_TIE = 0.01


def select_root(roots: list[LocalRoot]) -> LocalRoot:
    """The critical root: the largest real part; near ties (a zero and its MSD mirror,
    within the two roots' order sensitivity) go to the one of least ``|D(j Im z)|``, and
    where those agree to :data:`MIRROR_TIE` to the one above f1 (the larger ``Im z``):
    measured, the impedance form of paper-sim took the crossing at 44.2 Hz with one BLAS
    kernel set and its mirror at 55.8 Hz with another."""
    best = max(roots, key=lambda r: r.zero.real)

    def spread(r):
        return abs(r.zero_lower - r.zero)

    ties = [r for r in roots if best.zero.real - r.zero.real <= spread(best) + spread(r)]
    d_abs = [abs(r.model.det(1j * r.zero.imag)[0]) for r in ties]
    least = min(d_abs)
    equal = [r for r, d in zip(ties, d_abs, strict=True) if d <= (1.0 + MIRROR_TIE) * least]
    return max(equal, key=lambda r: r.zero.imag)
