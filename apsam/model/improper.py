"""Responses that grow at the data's ends (a device measured with its filter capacitor):
the choice between a proper and an improper device fit, and the evidence for RHP poles of
the device admittance itself.

A converter measured at its terminals with its filter has ``Y ~ s C`` at high frequency: the
model route (:mod:`apsam.model.route`) then fits ``D + s E`` terms (:func:`device_fit`), and
"D has RHP poles" is said only where a fit free to place them fits markedly better with one
inside the data's reach (:func:`rhp_pole_evidence`). Evidence and measured cases:
``docs/method/global_model.md``.
"""

from __future__ import annotations

import numpy as np

from ..msd import msd_to_dq
from ..winding.idta import end_slopes
from .order import RESIDUAL_FLOOR, RESIDUAL_TARGET, fit_device
from .vector_fit import fit_response

TWO_PI = 2.0 * np.pi

#: An end's log-log slope of ``||Y||`` above this makes the improper fit a candidate
#: (:func:`device_fit`): a proper device tends to a constant (slope 0) or ``1/s`` (-1); a
#: shunt capacitor's ``s C`` gives +1 once it dominates (measured on
#: :mod:`apsam.synthetic.filters`: 0.23-1.05, lowest where a converter mode near the LC
#: resonance still dominates the last samples).
GROWTH_SLOPE = 0.2


def end_growth(freq_hz: np.ndarray, y_msd: np.ndarray, f1_hz: float) -> tuple[float, float]:
    """Log-log slopes of ``||Y||`` (Frobenius) against ``|f - f1|`` at the two ends
    (:func:`apsam.winding.idta.end_slopes`)."""
    y = np.asarray(y_msd, dtype=complex)
    norms = np.linalg.norm(y.reshape(y.shape[0], -1), axis=1)
    return end_slopes(freq_hz, norms, f1_hz)


def grows(slopes: tuple[float, float]) -> bool:
    """Whether ``||Y||`` grows at either end, from its two end slopes (:func:`end_growth`):
    both known and one above :data:`GROWTH_SLOPE`, where the improper fit is a candidate."""
    lo, hi = slopes
    return bool(np.isfinite(lo) and np.isfinite(hi) and max(lo, hi) > GROWTH_SLOPE)


def per_point_inputs(y_msd: np.ndarray, uncertainty: np.ndarray | None, noise_rel: float):
    """``(weight, rho, level)`` for a device fit: without per-point errors no weights, no
    per-sample level and the level ``max(noise_rel, RESIDUAL_FLOOR)``; with them
    (``uncertainty`` (n, 2, 2)) the weights :func:`apsam.noise.fit_weights`, each sample's
    level ``rho`` (:func:`apsam.response.sample_level`) and the level per sample, floored.
    What the single port's model route and the network's device fits both take."""
    if uncertainty is None:
        return None, None, max(noise_rel, RESIDUAL_FLOOR)
    from ..noise import fit_weights
    from ..response import sample_level

    rho = sample_level(y_msd, uncertainty)
    return fit_weights(y_msd, uncertainty, noise_rel), rho, np.maximum(rho, RESIDUAL_FLOOR)


def device_fit(freq_hz: np.ndarray, y_msd: np.ndarray, f1_hz: float, noise_rel: float,
               weight: np.ndarray | None = None):
    """The device fit (:func:`apsam.model.order.fit_device`), proper or with the ``s E``
    term, chosen by the data.

    Only where ``||Y||`` grows at an end (:func:`end_growth` above :data:`GROWTH_SLOPE`)
    is the improper fit tried at all (so a proper scan's model is what it was). It is
    kept when it reaches the noise target with no more poles than the proper fit, or
    reaches it where the proper fit does not, or (both short of it) fits as well or better:
    a proper model follows the growth only with a spare resonance past the data's end, which
    asserts ``Y -> const`` beyond it where the data show ``Y ~ s``; at the noise both fit
    the samples alike, and the growth the data show is the evidence between them.
    Measured (:mod:`apsam.synthetic.filters`, 2 Hz plans): on exact data the improper fit
    reaches 1e-15 where the proper one of the same order stops at 1e-5 to 1e-2, and its zeros
    are the exact ones to 1e-9 relative; at 0.5-2 % noise both fit to the noise and place an
    LC zero inside the data alike, beyond the data neither places it (``tests/
    test_improper_devices.py``).

    Why not a fit of ``Z = Y^-1`` (strictly proper where ``Y`` grows like ``s C``): the
    zeros of ``det Y`` are poles of ``Z``, in the RHP for a non-minimum-phase device (the
    EMT DFIG has one right of f1; so have 32 of the 40 devices of
    :mod:`apsam.synthetic.filters`' families, whose converter has a negative conductance near
    the resonance), and a vector fit reflects RHP poles (:mod:`apsam.model.vector_fit`), so such a
    ``Z`` model would be wrong exactly where D's count depends on it; the grid side,
    ``Z_grid = R + s L``, would then be the improper term.

    ``weight``: per-sample weights of every fit (:func:`apsam.model.order.fit_device`).

    Returns
    -------
    (best, companion, converged) : as :func:`apsam.model.order.fit_device`
    improper : bool
    choice : str
        The evidence for the choice, in words (empty when no growth was seen).
    """
    lo, hi = end_growth(freq_hz, y_msd, f1_hz)
    if not grows((lo, hi)):
        return fit_device(freq_hz, y_msd, f1_hz, noise_rel, weight=weight), False, ""
    imp = fit_device(freq_hz, y_msd, f1_hz, noise_rel, improper=True, weight=weight)
    # the proper fit only as far as the improper one's order: beyond it, it has lost anyway
    # (and exact growing data drive its rise to 40 poles: 2-20 s of CPU)
    proper = fit_device(freq_hz, y_msd, f1_hz, noise_rel, max_poles=imp[0].n_poles,
                        weight=weight)
    bp, bi = proper[0], imp[0]
    if imp[2] and proper[2]:
        take = bi.n_poles <= bp.n_poles
    else:
        take = imp[2] or (not proper[2] and bi.rms_rel <= bp.rms_rel)
    why = (f"|Y| grows like |f - f1|^{lo:.2f} and ^{hi:.2f} at the two ends; a fit with a "
           f"term s E reaches {bi.rms_rel:.2g} with {bi.n_poles} poles, a proper one "
           f"{bp.rms_rel:.2g} with {bp.n_poles}: the device model is "
           + ("improper (Y ~ s E at high frequency, a shunt capacitance)" if take else
              "proper"))
    return (imp if take else proper), bool(take), why


#: A fit free to place RHP poles is evidence for them when its residual is at most this
#: fraction of the stable fit's (or it reaches the noise target the stable fit misses).
RHP_EVIDENCE_GAIN = 0.5


def rhp_pole_evidence(freq_hz: np.ndarray, y_msd: np.ndarray, f1_hz: float,
                      model, noise_rel: float) -> tuple[str, bool]:
    """Whether the data show RHP poles of the device admittance: the evidence in words (""
    if none) and whether any fit, stable or not, follows the data to their noise (if none
    does, the data say nothing either way).

    The model route's fits reflect RHP poles (:mod:`apsam.model.vector_fit`). Here fits of the
    same kind (proper or improper as the model) and of up to the model's order are let
    place them: if one fits the data markedly better (:data:`RHP_EVIDENCE_GAIN`, or to the
    noise target the stable fit misses) with a pole in the RHP, that is the evidence that Y
    itself is unstable (then D has RHP poles and the winding counts zeros minus poles).
    """
    f = np.asarray(freq_hz, dtype=float)
    s_dq = 1j * TWO_PI * (f - f1_hz)
    h = msd_to_dq(np.asarray(y_msd, dtype=complex))
    improper = model.improper if model is not None else grows(end_growth(f, y_msd, f1_hz))
    top = model.order if model is not None else 4
    target = max(RESIDUAL_TARGET * noise_rel, RESIDUAL_FLOOR)
    follows = bool(model is not None and model.converged)
    reach = float(np.max(np.abs(s_dq)))
    for n in (2, 4, 6, 8, 10, 12, 16, 20):
        if n > max(top, 2) or 4 * n + 8 > 2 * h.size:
            break
        fit = fit_response(s_dq, h, n, improper=improper, reflect=False)
        stable = fit_response(s_dq, h, n, improper=improper)
        stable_rms = min(stable.rms_rel, model.fit_residual if model is not None else np.inf)
        follows = follows or min(fit.rms_rel, stable.rms_rel) <= target
        # only a pole within the data's reach: one far past it stands for the growth of the
        # response (a proper fit's stand-in for s E), not for an instability (measured: a
        # stable improper device, no model, a real pole at +4.7e5 1/s and a 1e-3 residual)
        rhp = fit.poles[(fit.poles.real > 0) & (np.abs(fit.poles) <= reach)]
        better = fit.rms_rel <= RHP_EVIDENCE_GAIN * stable_rms or (
            fit.rms_rel <= target < stable_rms)
        if rhp.size and better:
            # the pole in the MSD: dq p -> p + j w1 (and its pair's conjugate)
            shown = ", ".join(f"{p.real:.3g} {p.imag + TWO_PI * f1_hz:+.5g}j" for p in rhp[:2])
            return (f"a fit of the device admittance free to place poles in the RHP puts one "
                    f"at {shown} 1/s (MSD) and fits the data to {fit.rms_rel:.2g} (relative "
                    f"RMS), where the best stable fit reaches {stable_rms:.2g}"), True
    return "", follows
