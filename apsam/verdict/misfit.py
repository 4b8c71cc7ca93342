"""Local misfit: a feature of the data that the global model does not follow.

A lightly damped, weakly coupled device mode between two samples can carry a zero of D on
either side of the axis while it bends only the samples beside it, by little more than the
noise; a global fit (:mod:`apsam.model.route`) that leaves it out shows nothing wrong.
:func:`local_misfit` looks where such a mode shows: the model's relative residual per sample
(:func:`residual_energy`) is summed over windows of :data:`WINDOWS` neighbouring dq-frame
frequencies, each with its MSD mirror, and compared with the tail of the noise-only sum
(Gamma, scale and shape from the quartiles of the residuals, :func:`noise_shape`), with a
false-flag probability :data:`FALSE_ALARM` per scan and window length. A window is flagged
only above :data:`MISFIT_FLOOR` and when its departure could hide a zero of D more than
:data:`REACH_FLOOR` right of its pole (:func:`hidden_reach`).

Derivation and measured cases: ``docs/method/misfit.md``.
"""

from __future__ import annotations

import numpy as np
import scipy.stats

from ..determinant import return_difference_det
from ..model.route import ModelRoute
from .evidence import Suspect, model_admittance, relative_residual

#: Window lengths, in dq-frame frequencies (each with its mirror sample).
WINDOWS = (1, 2)

#: Probability of a false flag per scan and window length, for noise-only residuals.
FALSE_ALARM = 1e-3

#: A departure that could hide a zero of D no farther than this right of its pole (1/s) is
#: not flagged (:func:`hidden_reach`; ``docs/method/misfit.md``).
REACH_FLOOR = 0.01

TWO_PI = 2.0 * np.pi

#: Relative residual below which nothing is flagged (about a hundred times the fit's
#: rounding floor, :data:`apsam.model.route.RESIDUAL_FLOOR`).
MISFIT_FLOOR = 1e-6


def _mirror_index(f: np.ndarray, f1_hz: float) -> np.ndarray:
    """Index of each sample's MSD mirror ``2 f1 - f`` (-1 where the scan has none)."""
    target = 2.0 * f1_hz - f
    j = np.clip(np.searchsorted(f, target), 0, f.size - 1)
    jm = np.clip(j - 1, 0, f.size - 1)
    best = np.where(np.abs(f[jm] - target) < np.abs(f[j] - target), jm, j)
    tol = 1e-6 * np.maximum(np.abs(target), 1.0)
    return np.where(np.abs(f[best] - target) <= tol, best, -1)


def residual_energy(model: ModelRoute, freq_hz: np.ndarray, y_msd: np.ndarray,
                    y_model: np.ndarray | None = None) -> np.ndarray:
    """``e_k = ||Y_k - Y_model,k||^2 / ||Y_k||^2`` per sample (``docs/method/misfit.md``);
    ``y_model`` the model's admittance at ``freq_hz`` when already at hand."""
    r = relative_residual(model, freq_hz, y_msd, y_model)
    return np.sum(np.abs(r) ** 2, axis=1)


def noise_shape(e: np.ndarray) -> tuple[float, float]:
    """``(s2, k)``: the scale and the Gamma shape of the per-sample residual energies ``e``,
    from their quartiles (robust to the few samples a feature bends).

    Noise-only ``e_k`` is a weighted sum of the four entries' chi-square terms: Gamma(k, s2/k)
    to a good approximation, ``k`` = 4 for four equal entries, 1 when one dominates (an
    exponential, the heaviest tail). ``k`` is matched to the quartile ratio q75/q25 and clipped
    to [1, 4]; ``s2`` is then the mean that the median implies.
    """
    q25, q50, q75 = np.quantile(e, [0.25, 0.5, 0.75])
    if not q25 > 0:
        return float(max(q50, 0.0)), 1.0
    ratio = q75 / q25

    def gamma_ratio(k):
        return scipy.stats.gamma.ppf(0.75, k) / scipy.stats.gamma.ppf(0.25, k)

    lo, hi = 1.0, 4.0
    if ratio >= gamma_ratio(lo):
        k = lo
    elif ratio <= gamma_ratio(hi):
        k = hi
    else:
        for _ in range(30):     # the ratio falls with k
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if gamma_ratio(mid) > ratio else (lo, mid)
        k = 0.5 * (lo + hi)
    return float(q50 / scipy.stats.gamma.median(k, scale=1.0 / k)), float(k)


def hidden_reach(model: ModelRoute, freq_hz: np.ndarray, y_msd: np.ndarray,
                 y_model: np.ndarray | None = None) -> np.ndarray:
    """Per sample, how far right of its pole (1/s) a zero of D could sit in a doublet that the
    sample's departure from the model would show (``docs/method/misfit.md``):
    ``|D_k - D_model,k| / |D_model,k|`` times half the local sample spacing (rad/s).
    ``y_model`` as for :func:`residual_energy`."""
    f = np.asarray(freq_hz, dtype=float)
    z = model.z_at(1j * TWO_PI * f)
    if y_model is None:
        y_model = model_admittance(model, f)
    d_data = return_difference_det(z, np.asarray(y_msd, dtype=complex))
    d_model = return_difference_det(z, y_model)
    spacing = np.gradient(f) if f.size > 1 else np.ones(1)
    return np.abs(d_data - d_model) / np.maximum(np.abs(d_model), 1e-300) * np.pi * spacing


def local_misfit(model: ModelRoute, freq_hz: np.ndarray, y_msd: np.ndarray) -> list[Suspect]:
    """Intervals where the model misfits the samples beyond their noise, by enough to hide a
    zero of D more than :data:`REACH_FLOOR` right of the axis (``docs/method/misfit.md``).

    Parameters
    ----------
    model : ModelRoute
    freq_hz : ndarray, shape (n,)
        Hz, increasing (the mirror-completed scan).
    y_msd : ndarray, shape (n, 2, 2)
        Device admittance, MSD, S.

    Returns
    -------
    list of Suspect
        Kind ``"misfit"``, one per run of flagged windows, with its mirror interval named.

    With per-point errors (:attr:`apsam.model.route.ModelRoute.per_point`) the energies are
    divided by the square of :meth:`~apsam.model.route.ModelRoute.noise_scale` first.
    """
    f = np.asarray(freq_hz, dtype=float)
    y_model = model_admittance(model, f)
    e = residual_energy(model, f, y_msd, y_model)
    if model.per_point:
        # per-point errors: each sample's energy over its own level's share, so the noise-only
        # energies have one scale and the Gamma tail applies (a region of larger declared
        # errors is no misfit)
        e = e / model.noise_scale(f) ** 2
    s2, k = noise_shape(e)
    s2 = max(s2, MISFIT_FLOOR ** 2)
    reach = hidden_reach(model, f, y_msd, y_model)
    mirror = _mirror_index(f, model.f1_hz)
    # one entry per dq-frame frequency: the samples at and above f1 with their mirrors, and
    # the samples below f1 that have none
    upper = np.flatnonzero((f >= model.f1_hz) | (mirror < 0))
    has_mirror = mirror[upper] >= 0
    pair_e = e[upper] + np.where(has_mirror, e[np.maximum(mirror[upper], 0)], 0.0)
    pair_reach = np.maximum(reach[upper], np.where(has_mirror,
                                                   reach[np.maximum(mirror[upper], 0)], 0.0))
    pair_n = 1 + has_mirror
    order = np.argsort(np.abs(f[upper] - model.f1_hz), kind="stable")
    upper, pair_e, pair_n, pair_reach = (upper[order], pair_e[order], pair_n[order],
                                         pair_reach[order])
    flagged = np.zeros(upper.size, dtype=bool)
    for m in WINDOWS:
        if upper.size < m:
            continue
        kernel = np.ones(m)
        sums = np.convolve(pair_e / s2, kernel, "valid")
        counts = np.convolve(pair_n, kernel, "valid")
        limit = scipy.stats.gamma.isf(FALSE_ALARM / sums.size, k * counts, scale=1.0 / k)
        for j in np.flatnonzero(sums > limit):
            # the reach where the window departs most: a hidden mode bends its nearest
            # samples most, and a significant departure elsewhere says nothing of its reach
            if pair_reach[j + int(np.argmax(pair_e[j:j + m]))] > REACH_FLOOR:
                flagged[j:j + m] = True
    return _intervals(f, upper[flagged], mirror, model.f1_hz, reach)


def _intervals(f: np.ndarray, idx: np.ndarray, mirror: np.ndarray, f1_hz: float,
               reach: np.ndarray) -> list[Suspect]:
    """Runs of flagged samples as :class:`Suspect` intervals, one sample interval wider on
    each side (the feature lies between samples)."""
    if idx.size == 0:
        return []
    idx = np.sort(idx)
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    out = []
    for run in runs:
        a = float(f[max(run[0] - 1, 0)])
        b = float(f[min(run[-1] + 1, f.size - 1)])
        has_mirror = bool(np.all(mirror[run] >= 0))
        members = np.concatenate([run, mirror[run][mirror[run] >= 0]])
        worst = float(np.max(reach[members]))
        where = f"[{a:g}, {b:g}] Hz" + (f" and its mirror [{2 * f1_hz - b:g}, "
                                        f"{2 * f1_hz - a:g}] Hz" if has_mirror else "")
        out.append(Suspect(a, b, "misfit",
                           f"the global model misses a feature of the data in {where} (the "
                           "samples depart from it beyond their noise): a device resonance "
                           "narrower than the sampling may hide a zero of D there, up to "
                           f"{worst:.2g} 1/s right of its pole; add samples in {where}"))
    return out
