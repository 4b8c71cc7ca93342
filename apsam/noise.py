"""The noise level of a scan, estimated from the data themselves.

Definition used everywhere in the project (sweep, assessment, critical pole): ``noise_rel``
is the root-mean-square of the complex relative error of an entry, ``Y_meas = Y (1 + noise_rel
eps)`` with ``E |eps|^2 = 1`` (so the real and the imaginary part of ``eps`` each have the
standard deviation ``1 / sqrt 2``). The sweep's ``--noise`` adds errors of that size relative
to the signal level (:func:`sweep.injection.add_noise`).

Estimate. A smooth response is locally rational of low order: over ``WINDOW`` neighbouring
samples the four entries are fitted with one shared denominator
(:func:`apsam.critical_pole.estimate.
rational_fit`, numerator degree 3, denominator degree 2), and the residual energy relative to
the data's energy, corrected for the fitted degrees of freedom, is that window's estimate of
``noise_rel**2``. The median over windows is robust to the few windows where the local model
is too simple (a sharp resonance, the gap at f1): those give large values that the median
ignores as long as they are fewer than half. On exact data the estimate is the local fit's own
error (1e-6 and below on the project's synthetic and simulated cases), a floor, not noise.

Per-point noise. Data may carry their own error bars, ``u`` of shape (n, 2, 2) in the same
definition (:attr:`apsam.response.FrequencyResponse.uncertainty`). Then the assessment uses
them in place of the one level (:func:`noise_model`; the rule for each use:
``docs/method/verdict.md``, "Per-point noise"): one reference level :func:`reference_level`
where a single number is needed (the fit's residual target), per-sample weights
:func:`fit_weights` that make the fit's weighted residual the same size everywhere, the
first-order noise of D per sample :func:`d_noise_per_point`, and the entries' levels
interpolated at a zero's frequency :func:`uncertainty_at`.
"""

from __future__ import annotations

import numpy as np

from .critical_pole.estimate import rational_fit
from .determinant import d_noise_std
from .response import sample_level

#: Samples per local window.
WINDOW = 9

#: Degrees (numerator, denominator) of the local model.
DEGREES = (3, 2)

#: Median of the window estimates over the true level for white relative noise on a smooth
#: response, measured over 3000 windows (0.934; 0.944 for the mean): the free denominator
#: absorbs a little more noise than its degrees of freedom account for. The estimate is divided
#: by it; on resonant synthetic devices it is then still ~6 % low.
MEDIAN_BIAS = 0.934

#: At most this many windows are fitted (spread evenly over the data): the median of 64
#: independent estimates is within a few per cent, and a dense scan costs no more.
MAX_WINDOWS = 64


def window_noise(freq_hz: np.ndarray, y: np.ndarray, start: int) -> float:
    """Estimate of ``noise_rel**2`` from the window of ``WINDOW`` samples from ``start``."""
    idx = np.arange(start, start + WINDOW)
    f = freq_hz[idx]
    centre, half = 0.5 * (f[0] + f[-1]), max(0.5 * (f[-1] - f[0]), 1e-12)
    x = 1j * (f - centre) / half
    data = y[idx].reshape(WINDOW, -1)
    energy = float(np.sum(np.abs(data) ** 2))
    if energy == 0 or not np.isfinite(energy):
        return np.nan
    fit = rational_fit(x, data, *DEGREES)
    resid = float(np.sum(np.abs(fit(x) - data) ** 2))
    n_eq = data.size
    n_par = data.shape[1] * (DEGREES[0] + 1) + DEGREES[1]
    return resid / energy * n_eq / (n_eq - n_par)


def estimate_noise_rel(freq_hz: np.ndarray, y: np.ndarray) -> float:
    """Estimated ``noise_rel`` of sampled 2x2 responses (module docstring).

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Strictly increasing frequencies, Hz.
    y : ndarray, shape (n, 2, 2)
        The responses (any units; the estimate is relative).

    Returns
    -------
    float
        The estimate (dimensionless), or NaN when there are fewer than ``WINDOW`` samples.
    """
    f = np.asarray(freq_hz, dtype=float)
    y = np.asarray(y, dtype=complex)
    if f.size < WINDOW:
        return float("nan")
    # non-overlapping windows: independent estimates
    starts = np.arange(0, f.size - WINDOW + 1, WINDOW)
    if starts.size > MAX_WINDOWS:
        starts = starts[np.linspace(0, starts.size - 1, MAX_WINDOWS).round().astype(int)]
    with np.errstate(all="ignore"):
        vals = np.array([window_noise(f, y, k) for k in starts])
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return float("nan")
    return float(np.sqrt(np.median(vals)) / MEDIAN_BIAS)



#: A sample's relative level is taken at least this fraction of the reference level in the
#: fit's weights (:func:`fit_weights`): a point declared exact would otherwise get an infinite
#: weight.
WEIGHT_FLOOR = 1e-3


def reference_level(matrix: np.ndarray, uncertainty: np.ndarray) -> float:
    """One level for per-point errors: ``sqrt(sum (u |Y|)^2 / sum |Y|^2)`` over all samples and
    entries, the expected relative RMS residual (:attr:`apsam.model.vector_fit.VectorFit.
    rms_rel`'s definition) of a model that is exact, so a fit's residual target stays
    ``RESIDUAL_TARGET`` times it (dimensionless)."""
    mag2 = np.abs(np.asarray(matrix)) ** 2
    den = float(np.sum(mag2))
    if den == 0:
        return 0.0
    return float(np.sqrt(np.sum(np.asarray(uncertainty) ** 2 * mag2) / den))


def fit_weights(matrix: np.ndarray, uncertainty: np.ndarray, level: float) -> np.ndarray:
    """Per-sample weights ``level / (rho_k ||Y_k||)`` for the global fit, ``(n,)``.

    ``rho_k`` is the sample's relative level (:func:`apsam.response.sample_level`, floored at
    :data:`WEIGHT_FLOOR` ``* level``). The default relative weights ``1 / ||Y_k||`` leave a
    weighted error of size ``rho_k``; these leave ``level`` at every sample, so the least
    squares is the maximum-likelihood fit for the declared errors, and the fit's covariance
    (:class:`apsam.model.covariance.FitCovariance`) and whiteness test apply with the one
    level. ``||Y_k||`` is the Frobenius norm, the same in the MSD and the dq frame (the
    transform is unitary).
    """
    m = np.asarray(matrix)
    rho = np.maximum(sample_level(m, uncertainty), WEIGHT_FLOOR * max(level, 1e-300))
    norms = np.linalg.norm(m.reshape(m.shape[0], -1), axis=1)
    return level / np.maximum(rho * norms, 1e-300)


def d_noise_per_point(z_grid: np.ndarray, y_dfig: np.ndarray, form: str,
                      uncertainty: np.ndarray) -> np.ndarray:
    """Standard deviation of D per sample for per-entry relative errors ``u`` (first order).

    As :func:`apsam.determinant.d_noise_std` (``std(D) = sqrt(sum_ij |G_ij Y_ij|^2)`` for unit
    relative noise), each entry's term weighted by its own level:
    ``sqrt(sum_ij |G_ij Y_ij u_ij|^2)`` (independent entries). Same units as D, ``(n,)``.
    """
    return d_noise_std(z_grid, y_dfig, form, uncertainty)


def uncertainty_at(freq_hz: np.ndarray, uncertainty: np.ndarray, at_hz) -> np.ndarray:
    """Per-entry levels at frequencies ``at_hz`` (Hz), linear in frequency between samples and
    held beyond the ends, ``(len(at_hz), 2, 2)``."""
    f = np.asarray(freq_hz, dtype=float)
    at = np.atleast_1d(np.asarray(at_hz, dtype=float))
    u = np.asarray(uncertainty, dtype=float).reshape(f.size, 4)
    out = np.stack([np.interp(at, f, u[:, k]) for k in range(4)], axis=1)
    return out.reshape(-1, 2, 2)


def per_point_summary(uncertainty: np.ndarray) -> dict:
    """``{"per_point_median_rel", "per_point_max_rel"}`` over all entries of ``u``."""
    u = np.asarray(uncertainty, dtype=float)
    return {"per_point_median_rel": float(np.median(u)), "per_point_max_rel": float(np.max(u))}
