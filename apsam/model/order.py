"""The order of the global model: the fewest poles that fit the scan to its noise, with a
white residual.

The number of poles rises through :data:`ORDERS` until the fit residual is within
:data:`RESIDUAL_TARGET` times the scan's noise level (declared or estimated,
:mod:`apsam.noise`), and on a noisy scan until the residual is also white
(:func:`residual_structure`): a model that fits the data to their noise and no further
(:func:`fit_device`).
"""

from __future__ import annotations

import numpy as np

from ..msd import msd_to_dq
from .vector_fit import VectorFit, fit_response, initial_poles

#: Pole counts tried, in order.
ORDERS = (2, 4, 6, 8, 10, 12, 16, 20, 24, 32, 40)

#: An order step that lowers the residual by less than this fraction does not count as a gain.
PLATEAU_GAIN = 0.2

#: The fit is accepted when its relative residual is at most this many times the noise.
RESIDUAL_TARGET = 1.5

#: Samples per window of :func:`residual_structure`, and the structure (standard deviations
#: from white) a noisy scan's fit may leave (:func:`fit_device`).
WHITE_WINDOW = 8
WHITE_Z = 5.0

#: Relocation steps allowed to a fit at target whose residual is structured (its poles may
#: not have settled; :func:`fit_device`).
SETTLE_ITERATIONS = 50

#: A further order is only worth it while it divides the structure by more than this
#: (:func:`fit_device`).
STRUCTURE_GAIN = 0.5

#: Below this noise level a fit's residual is not tested for whiteness (:func:`fit_device`).
WHITE_NOISE_MIN = 1e-5

#: Residual accepted whatever the noise estimate (below it, exact data are fitted to rounding
#: of the fit's own linear algebra).
RESIDUAL_FLOOR = 1e-8

TWO_PI = 2.0 * np.pi


def all_poles(fit: VectorFit) -> np.ndarray:
    """The poles of a fit with the conjugates of its pairs (a start for :func:`fit_response`)."""
    pairs = fit.poles[fit.poles.imag != 0]
    return np.concatenate([fit.poles, np.conj(pairs)])


def residual_structure(s_dq: np.ndarray, h_dq: np.ndarray, fit: VectorFit) -> float:
    """How far a fit's residual is from white, in standard deviations (0: white).

    The relative residual ``(H_k - H_fit,k) / ||H_k||`` of each entry is cut into windows of
    ``W =`` :data:`WHITE_WINDOW` neighbouring samples. Per window and entry, the mean's
    energy ``W |mean|^2`` over the scatter about the mean ``sum |r - mean|^2 / (W - 1)`` is
    F(2, 2W - 2) distributed for white noise whatever its local level (a relative noise is
    heteroscedastic: an entry's share of ``||H||`` varies along the scan), while a misfit of
    the model's shape keeps the mean and raises the ratio. The statistic is the ratios' sum
    less its mean, over its standard deviation.
    """
    k = s_dq.size
    norms = np.maximum(np.linalg.norm(h_dq.reshape(k, -1), axis=1), 1e-300)
    r = (h_dq - fit.model.transfer(s_dq)).reshape(k, -1) / norms[:, None]
    w = WHITE_WINDOW
    n_win = k // w
    if n_win == 0:
        return 0.0
    win = r[:n_win * w].reshape(n_win, w, -1)
    mean = win.mean(axis=1)
    scatter = np.sum(np.abs(win - mean[:, None]) ** 2, axis=1) / (w - 1)
    ok = scatter > 0
    if not np.any(ok):
        return 0.0
    ratio = w * np.abs(mean[ok]) ** 2 / scatter[ok]
    d2 = 2.0 * (w - 1)           # F(2, d2): mean d2 / (d2 - 2), variance below
    f_mean = d2 / (d2 - 2.0)
    f_var = 2.0 * d2 ** 2 * d2 / (2.0 * (d2 - 2.0) ** 2 * (d2 - 4.0))
    return float((np.sum(ratio) - ratio.size * f_mean) / np.sqrt(ratio.size * f_var))


def fit_device(freq_hz: np.ndarray, y_msd: np.ndarray, f1_hz: float,
               noise_rel: float, *, improper: bool = False, max_poles: int | None = None,
               weight: np.ndarray | None = None) -> tuple[VectorFit, VectorFit, bool]:
    """The device model of the lowest order in :data:`ORDERS` that fits to the noise.

    The order rises until the residual reaches the target, or stops improving (two
    consecutive steps each gaining less than :data:`PLATEAU_GAIN`: the smallest order within
    it of the least residual is kept). A fit short of the target is compared only once its
    poles have settled (:data:`SETTLE_ITERATIONS`); the first order that does not settle ends
    the rise. At the target, a noisy scan's fit must also leave a white residual
    (:func:`residual_structure` at most :data:`WHITE_Z`, while each step divides it by more
    than :data:`STRUCTURE_GAIN`). Measured cases: ``docs/method/global_model.md``.

    Returns the accepted fit, a companion fit of the same order from logarithmically spaced
    starting poles (for the zeros' sensitivity to the fit), and whether the residual reached
    the target. With ``improper`` every fit has the ``s E`` term (a response that grows like
    ``s``: a device with a shunt capacitor, :mod:`apsam.model.route`); ``max_poles`` ends
    the rise there (a comparison with another fit of that order). ``weight`` (per sample,
    default relative ``1 / ||H_k||``) is every fit's (:func:`apsam.noise.fit_weights` for data
    with per-point errors).
    """
    s_dq = 1j * TWO_PI * (np.asarray(freq_hz, dtype=float) - f1_hz)
    h = msd_to_dq(np.asarray(y_msd, dtype=complex))
    target = max(RESIDUAL_TARGET * noise_rel, RESIDUAL_FLOOR)
    fits: list[VectorFit] = []
    structure: dict[int, float] = {}   # fit index -> residual_structure, for fits at target
    stalled = 0
    for n in ORDERS:
        if 4 * n + 8 > 2 * h.size:      # no more unknowns than real equations
            break
        if max_poles is not None and n > max_poles and fits:
            break
        fits.append(fit_response(s_dq, h, n, improper=improper, weight=weight))
        if fits[-1].rms_rel <= target:
            if noise_rel < WHITE_NOISE_MIN:
                break
            fits[-1], z_now = _whitest_at_target(s_dq, h, fits[-1], target, improper, weight)
            structure[len(fits) - 1] = z_now
            z = list(structure.values())
            if z[-1] <= WHITE_Z or (len(z) >= 2 and z[-1] > STRUCTURE_GAIN * z[-2]):
                break
            continue
        fits[-1] = _settled_short_of_target(s_dq, h, fits[-1], target, improper, weight)
        if not fits[-1].settled:
            # a relocation that does not settle is chaotic (Z-tool's scan at 24-40 poles:
            # poles moving by 10-90 % a step after 60 steps, 4-16 reflected from the RHP a
            # step): its residual moves by 30 % under a 1e-9 perturbation of the data, so it
            # is no gain to rise for, and no candidate (below); more poles have only more
            # freedom to wander
            break
        previous = [f for f in fits[:-1] if f.settled]
        if previous and fits[-1].rms_rel > (1.0 - PLATEAU_GAIN) * previous[-1].rms_rel:
            stalled += 1
            if stalled == 2:
                break
        else:
            stalled = 0
    best = _chosen(fits, structure, target)
    w_abs = np.abs(s_dq.imag)
    start = initial_poles(max(float(w_abs.min()), 1e-3), float(w_abs.max()),
                          max(best.n_poles // 2, 1), spacing="log")
    converged = bool(best.rms_rel <= target)
    # the companion from its own start settles like the accepted fit (an unsettled
    # companion's zeros differ by its stage of the iteration, not by what the data allow);
    # not for a scan no model of moderate order follows, where the poles never settle
    companion = fit_response(s_dq, h, best.n_poles, poles=start, improper=improper,
                             max_iterations=SETTLE_ITERATIONS if converged else None,
                             weight=weight)
    return best, companion, converged


def _whitest_at_target(s_dq, h, fit: VectorFit, target: float,
                       improper: bool = False, weight=None) -> tuple[VectorFit, float]:
    """A fit at target and its :func:`residual_structure`; when that is not white, the
    relocation may not have settled (a saddle of noisy data): it goes on from where it
    stopped before the order is blamed, and the continuation is kept if it is whiter."""
    z_now = residual_structure(s_dq, h, fit)
    if z_now > WHITE_Z:
        more = fit_response(s_dq, h, fit.n_poles, max_iterations=SETTLE_ITERATIONS,
                            poles=all_poles(fit), improper=improper, weight=weight)
        z_more = residual_structure(s_dq, h, more)
        if z_more < z_now and more.rms_rel <= target:
            return more, z_more
    return fit, z_now


def _settled_short_of_target(s_dq, h, fit: VectorFit, target: float,
                             improper: bool = False, weight=None) -> VectorFit:
    """A fit short of the target with its poles still moving, continued until they settle
    (up to :data:`SETTLE_ITERATIONS` steps in all) before its residual is compared: the
    residual of a transient is where the iteration stopped, not a function of the data."""
    if fit.settled:
        return fit
    more = fit_response(s_dq, h, fit.n_poles, iterations=1, poles=all_poles(fit),
                        max_iterations=SETTLE_ITERATIONS - fit.iterations, improper=improper,
                        weight=weight)
    return more if more.settled or more.rms_rel <= target else fit


def _chosen(fits: list[VectorFit], structure: dict[int, float], target: float) -> VectorFit:
    """The accepted fit among those :func:`fit_device` made (``structure``: fit index ->
    residual structure, for the fits at target)."""
    if structure:
        # the first order at target that is white, or after which the structure no longer
        # halves (the last order with a large gain)
        at_target = list(structure.items())
        if len(at_target) >= 2 and at_target[-1][1] > WHITE_Z:
            return fits[at_target[-2][0]]
        return fits[at_target[-1][0]]
    # settled fits and a fit at target (exact data: its spare poles need not settle); an
    # unsettled one short of it has a residual that is not a function of the data
    candidates = [f for f in fits if f.settled or f.rms_rel <= target] or fits
    least = min(f.rms_rel for f in candidates)
    return next(f for f in candidates
                if f.rms_rel <= max(least / (1.0 - PLATEAU_GAIN), target))
