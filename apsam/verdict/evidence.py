"""What the data can and cannot settle: the blind spots of a scan and the model-refined path.

The winding of the sampled D(jw) decides where the samples show the path's every turn. It
cannot where something happens between two samples, and a scan has three such places by its
nature, besides the intervals that :func:`apsam.winding.crossings.ambiguous_intervals` finds:

* the gap around ``f1``, where no perturbation can be injected;
* lightly damped device resonances narrower than the local sample spacing (their -3 dB band,
  ``|sigma_p| / pi`` Hz, is less than one interval): D can make a small loop between two
  samples there (a pole-zero pair of D, the zero on either side of the axis);
* the data's ends: beyond them the closure assumes ``D ~ c s^k``; a zero just past the end
  (or a resonance the data only begin to show) is not seen. Two witnesses: a model zero at or
  past an end that is not clearly stable (:func:`beyond_range`; its uncertainty is the fit's
  covariance carried to the zero, :mod:`apsam.model.covariance`, which grows with the distance
  from the samples), and an end the model does not fit to the noise (:func:`end_misfit`:
  the response has not settled, and what the model left out may be such a zero).

Each is found here from the data and the global model (:mod:`apsam.model.route`) and comes
back as a :class:`Suspect` with the frequencies to add. For the first two, the model's
(resonant, rational) D is inserted into the sampled path at fine spacing
(:func:`hybrid_path`): the count of that path is what the data and the model say together,
and it is only trusted where the model's zeros nearby are significant (three uncertainties
from the axis, :func:`settled`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.order import RESIDUAL_FLOOR
from ..model.route import ModelRoute, ModelZero

TWO_PI = 2.0 * np.pi

#: Significance of a zero's side of the axis: ``|sigma| > SIGNIFICANCE * uncertainty``,
#: the verdict's one 3-sigma rule (:attr:`apsam.model.route.ModelZero.significant`).
SIGNIFICANCE = ModelZero.SIGNIFICANCE

#: Fewest and most model points inserted per suspect interval.
HYBRID_POINTS = 24
HYBRID_MAX_POINTS = 4000


@dataclasses.dataclass(frozen=True)
class Suspect:
    """A frequency interval the samples cannot settle on their own.

    Attributes
    ----------
    fmin_hz, fmax_hz : float
        The interval, Hz.
    kind : str
        ``"ambiguous"`` (path near the origin), ``"f1-gap"``, ``"narrow-resonance"``,
        ``"beyond-range"``.
    text : str
        What it is and where to measure, in words.
    """

    fmin_hz: float
    fmax_hz: float
    kind: str
    text: str


def f1_gap(freq_hz: np.ndarray, f1_hz: float) -> tuple[float, float] | None:
    """The sample interval holding ``f1`` (Hz), or None when ``f1`` is not inside the data."""
    f = np.asarray(freq_hz, dtype=float)
    i = int(np.searchsorted(f, f1_hz))
    if i == 0 or i == f.size:
        return None
    return float(f[i - 1]), float(f[i])


def local_spacing(freq_hz: np.ndarray, f_hz: float) -> float:
    """The width (Hz) of the sample interval holding ``f_hz`` (the end interval outside)."""
    f = np.asarray(freq_hz, dtype=float)
    i = int(np.clip(np.searchsorted(f, f_hz), 1, f.size - 1))
    return float(f[i] - f[i - 1])


def narrow_resonances(freq_hz: np.ndarray, model: ModelRoute, y_msd: np.ndarray) -> list[Suspect]:
    """Device resonances of the model narrower than the local sampling (module docstring).

    A fitted pole counts only where its resonance is visible in the model between samples:
    the model's ``||Y||`` at the pole frequency exceeds the larger of the two neighbouring
    samples' by more than the noise (a spurious pole of the fit, with a negligible residue,
    is no blind spot).
    """
    f = np.asarray(freq_hz, dtype=float)
    out = []
    lo, hi = model.band_hz
    norms = np.linalg.norm(np.asarray(y_msd).reshape(f.size, -1), axis=1)
    for p in model.device_poles:
        fp = p.imag / TWO_PI
        if not lo < fp < hi:
            continue
        df = local_spacing(f, fp)
        if abs(p.real) >= np.pi * df:
            continue
        i = int(np.clip(np.searchsorted(f, fp), 1, f.size - 1))
        peak = float(np.linalg.norm(model_admittance(model, np.array([fp]))[0]))
        neighbours = max(norms[i - 1], norms[i])
        if peak <= neighbours * (1.0 + max(10.0 * float(model.noise_at(fp)), 0.01)):
            continue
        a, b = float(f[i - 1]), float(f[i])
        out.append(Suspect(a, b, "narrow-resonance",
                           f"a lightly damped device resonance at {fp:.3f} Hz (sigma "
                           f"{p.real:.3g} 1/s, -3 dB width {abs(p.real) / np.pi:.2g} Hz) lies "
                           f"between the samples at {a:g} and {b:g} Hz: add samples in "
                           f"[{fp - 2 * abs(p.real) / np.pi:.3f}, "
                           f"{fp + 2 * abs(p.real) / np.pi:.3f}] Hz"))
    return out


def model_admittance(model: ModelRoute, freq_hz: np.ndarray) -> np.ndarray:
    """The fitted device admittance (S, MSD) at ``freq_hz`` (the fit itself,
    :attr:`ModelRoute.fitted`, where there is one)."""
    fit = model.device if model.fitted is None else model.fitted
    return fit.transfer(1j * TWO_PI * np.asarray(freq_hz, dtype=float))


def relative_residual(model: ModelRoute, freq_hz: np.ndarray, y_msd: np.ndarray,
                      y_model: np.ndarray | None = None) -> np.ndarray:
    """``(Y_k - Y_model,k) / ||Y_k||`` per sample, entries flattened: shape ``(n, 4)``;
    ``y_model`` the model's admittance at ``freq_hz`` (:func:`model_admittance`) when already
    at hand."""
    f = np.asarray(freq_hz, dtype=float)
    y = np.asarray(y_msd, dtype=complex).reshape(f.size, -1)
    ym = model_admittance(model, f) if y_model is None else np.asarray(y_model)
    return (y - ym.reshape(f.size, -1)) / np.maximum(np.linalg.norm(y, axis=1), 1e-300)[:, None]


def hybrid_path(freq_hz: np.ndarray, d: np.ndarray, intervals, d_model, fine_step_hz,
                axis_poles_hz=()) -> tuple[np.ndarray, np.ndarray]:
    """The sampled path with the model's D inserted in the given intervals.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Hz.
    d : ndarray, shape (n,)
        D samples (as the winding uses them: axis-pole factor applied).
    intervals : list of (float, float)
        Hz.
    d_model : callable
        ``freq_hz -> D`` from the model, treated the same way.
    fine_step_hz : callable
        ``(fmin_hz, fmax_hz) -> step`` (Hz) fine enough for the model's features there
        (:func:`feature_step_hz`).
    axis_poles_hz : sequence of float
        Poles of D on the axis (Hz; a series capacitor's at ``f1 +- 1 / (2 pi sqrt(L C))``):
        no point is inserted there. The grid's impedance is infinite at such a pole, so the
        model's D is too (NaN once the axis-pole factor's zero multiplies it), and the path
        is not defined there; the samples skip those frequencies for the same reason.
    """
    f = np.asarray(freq_hz, dtype=float)
    skip = np.concatenate([f, np.asarray(axis_poles_hz, dtype=float).ravel()])
    new_f = [f]
    new_d = [np.asarray(d, dtype=complex)]
    for a, b in intervals:
        n = int(np.clip((b - a) / max(fine_step_hz(a, b), 1e-12), HYBRID_POINTS,
                        HYBRID_MAX_POINTS))
        x = np.linspace(a, b, n + 2)[1:-1]
        x = x[np.min(np.abs(x[:, None] - skip[None, :]), axis=1) > 1e-9]
        if x.size:
            new_f.append(x)
            new_d.append(np.asarray(d_model(x), dtype=complex))
    fa, da = np.concatenate(new_f), np.concatenate(new_d)
    order = np.argsort(fa, kind="stable")
    fa, da = fa[order], da[order]
    # overlapping intervals insert the same points twice: keep one (the samples come first)
    keep = np.concatenate([[True], np.diff(fa) > 1e-9])
    return fa[keep], da[keep]


def feature_step_hz(model: ModelRoute, fmin_hz: float, fmax_hz: float) -> float:
    """A frequency step (Hz) that resolves the model's D in ``[fmin_hz, fmax_hz]``: a quarter
    of the -3 dB half-width ``|sigma| / 2 pi`` of the sharpest pole or zero of the model
    within one interval width of it (such a feature turns D by about half a turn over
    ``2 |sigma|`` rad/s)."""
    width = fmax_hz - fmin_hz
    sig = [abs(z.zero.real) for z in model.zeros
           if fmin_hz - width <= z.freq_hz <= fmax_hz + width]
    sig += [abs(p.real) for p in model.device_poles
            if fmin_hz - width <= p.imag / TWO_PI <= fmax_hz + width]
    if not sig:
        return width / HYBRID_POINTS
    return max(min(sig), 1e-6) / TWO_PI / 4.0


def zeros_near(model: ModelRoute, fmin_hz: float, fmax_hz: float, reach_hz: float):
    """The model's zeros whose frequency is within ``reach_hz`` of ``[fmin_hz, fmax_hz]`` and
    whose real part is within ``2 pi`` times the larger of ``reach_hz`` and the interval's
    width of the axis (those that shape the path there), stable doublets left out
    (:meth:`ModelRoute.is_doublet`)."""
    out = []
    for z in model.zeros:
        fz = z.freq_hz
        if fmin_hz - reach_hz <= fz <= fmax_hz + reach_hz and abs(z.zero.real) <= TWO_PI * \
                max(reach_hz, fmax_hz - fmin_hz) and not model.is_doublet(z):
            out.append(z)
    return out


def settled(model: ModelRoute, suspect: Suspect) -> tuple[bool, str]:
    """Whether the model's zeros near a suspect interval are on a definite side of the axis.

    Returns ``(True, "")`` when every such zero is more than :data:`SIGNIFICANCE` of its
    uncertainties from the axis (also when there is none), else ``(False, why)``.
    """
    width = suspect.fmax_hz - suspect.fmin_hz
    for z in zeros_near(model, suspect.fmin_hz, suspect.fmax_hz, max(width, 0.5)):
        if not z.significant:
            return False, (f"the model's zero {z.zero.real:.3g} {z.zero.imag:+.4g}j there is "
                           f"within {SIGNIFICANCE:g} uncertainties ({z.uncertainty[0]:.2g} 1/s) "
                           "of the axis")
    return True, ""


#: A stable zero within this fraction of a device-model pole's damping from it cancels it
#: (:func:`beyond_range`; measured: a spurious pair past the end at 1e-4, a poorly placed
#: resonance at 0.24).
CANCEL_FRACTION = 0.01


def _cancels(model: ModelRoute, zero) -> bool:
    if zero.zero.real > 0 or model.device_poles.size == 0:
        return False
    p = model.device_poles[np.argmin(np.abs(model.device_poles - zero.zero))]
    return bool(abs(p - zero.zero) < CANCEL_FRACTION * abs(p.real))


#: Below this damping ratio a zero of D past the data's ends is a resonance whose damping
#: the data do not settle when the device admittance grows there (:func:`beyond_range`): the
#: grid-L / device-C resonance of an improper device lies beyond the data, and its damping is
#: the device's conductance at that frequency, an extrapolation of the fit (measured on
#: :mod:`apsam.synthetic.filters` at 0.5 % noise: the LC zero -150 1/s at 2400-2800 Hz placed
#: at -350 to -1330, 4-7 of its uncertainties off).
GROWTH_DAMPING = 0.5


def damping_ratio(zero: complex, f1_hz: float) -> float:
    """``-sigma / |z - j w1|`` of an MSD zero (its dq-frame mode's damping ratio)."""
    dq = complex(zero) - 1j * TWO_PI * f1_hz
    return float(-dq.real / abs(dq)) if dq != 0 else 0.0


def beyond_range(model: ModelRoute, freq_hz: np.ndarray) -> list[Suspect]:
    """Zeros of the model past (or at) the data's ends that are not clearly stable.

    A zero whose frequency lies outside the data, or within two sample intervals of an end,
    and whose real part is not :data:`SIGNIFICANCE` uncertainties left of the axis: the data
    cannot exclude an RHP zero there; a stable zero that cancels a pole of the device model to
    :data:`CANCEL_FRACTION` of the pole's damping (a spurious pole the fit put past the end,
    with its zero: its uncertainty is the pole's, not the pair's) is left out. Not every
    doublet of :meth:`ModelRoute.is_doublet`: a zero past the end beside a pole (within a
    quarter of its damping, not cancelling it) is a resonance the data only begin to show, and
    its damping and its zero's side are not settled whatever the first-order uncertainty says
    (exact: the zero +1 1/s beside the pole -60; fit, 0.3 % noise: -196 +- 65 beside -253, a
    "significant" stable zero). The same for an RHP zero of a fit two poles richer
    (:attr:`ModelRoute.higher_rhp_zeros`): on noisy data the accepted order stops at the
    noise, and a resonance past the end that only bends the data's last samples may need the
    two poles more (measured on exact cases with the critical zero at 1100-1400 Hz, data to
    1000 Hz, 0.3 % noise: the richer fit found it in 5 of 5, and no such zero in 20 cases of
    the other classes). Where the device admittance grows at the ends
    (:attr:`ModelRoute.form_choice`), every zero past them with a damping ratio below
    :data:`GROWTH_DAMPING` is flagged whatever its uncertainty (:data:`GROWTH_DAMPING`).
    """
    f = np.asarray(freq_hz, dtype=float)
    lo, hi = f[0], f[-1]
    edge_lo, edge_hi = lo + 2 * (f[1] - f[0]), hi - 2 * (f[-1] - f[-2])
    out = []
    for z in model.higher_rhp_zeros:
        fz = z.imag / TWO_PI
        if edge_lo <= fz <= edge_hi:
            continue
        end = hi if fz > edge_hi else lo
        out.append(Suspect(min(fz, end), max(fz, end), "beyond-range",
                           f"a model with two more poles, which fits the data as well, puts an "
                           f"RHP zero at {z.real:.3g} {z.imag:+.5g}j ({fz:.1f} Hz) at or beyond "
                           f"the end of the data ({end:g} Hz): the data cannot exclude it; "
                           f"extend the scan to {end + 1.5 * (fz - end):.0f} Hz"))
    if out:
        return out
    for z in model.zeros:
        fz = z.freq_hz
        if edge_lo <= fz <= edge_hi:
            continue
        zeta = damping_ratio(z.zero, model.f1_hz)
        if model.form_choice and zeta < GROWTH_DAMPING:
            end = hi if fz > edge_hi else lo
            text = (f"the device admittance grows at the data's ends (a shunt capacitance), "
                    f"and the model puts a resonant zero of D (damping ratio {zeta:.2g} < "
                    f"{GROWTH_DAMPING:g}) at {z.zero.real:.3g} {z.zero.imag:+.5g}j "
                    f"({fz:.1f} Hz) beyond the end of the data ({end:g} Hz): the resonance "
                    "of the grid's inductance with that capacitance, whose damping is the "
                    "device's response there, which the data do not reach; extend the scan "
                    f"to {end + 1.5 * (fz - end):.0f} Hz")
            out.append(Suspect(min(fz, end), max(fz, end), "beyond-range", text))
            continue
        if _cancels(model, z) or (z.zero.real < -SIGNIFICANCE * z.uncertainty[0]
                                  and not model.is_doublet(z)):
            continue
        end = hi if fz > edge_hi else lo
        target = end + 1.5 * (fz - end) if abs(fz - end) > 0 else end
        out.append(Suspect(min(fz, end), max(fz, end), "beyond-range",
                           f"the model puts a zero at {z.zero.real:.3g} {z.zero.imag:+.5g}j "
                           f"({fz:.1f} Hz) at or beyond the end of the data ({end:g} Hz), "
                           f"{'right of' if z.zero.real > 0 else 'near'} the axis: extend the "
                           f"scan to {target:.0f} Hz"))
    return out


#: Share of the data's span at each end that :func:`end_misfit` looks at, and the number of
#: averaging windows there.
END_BAND = 0.1
END_WINDOWS = 4

#: Misfit significance at an end: the window averages' chi-square, in standard deviations
#: above its degrees of freedom.
END_Z = 5.0


def end_misfit(model: ModelRoute, freq_hz: np.ndarray, y_msd: np.ndarray,
               noise_rel: float) -> list[Suspect]:
    """The data's ends where the model does not fit the samples to their noise.

    The winding closes the curve past the ends by ``D ~ c s^k``, the model by its own
    rational continuation; both assume the response has settled. A resonance past the end
    (an RHP zero of D beside a lightly damped device pole) bends the last samples; a model
    that left it out fits them systematically worse than the noise, a misfit that averaging
    over neighbouring samples keeps while the noise averages out. The relative residual
    ``(Y - Y_model) / ||Y||`` over the outer :data:`END_BAND` of the span at each end is
    averaged over :data:`END_WINDOWS` windows; with the per-entry variance ``s^2 / 4`` (``s``
    the largest of the noise, the model's RMS residual over all samples and
    :data:`apsam.model.route.RESIDUAL_FLOOR`, below which exact data are fitted to the
    rounding of the fit's linear algebra, a misfit no noise test applies to) the window means'
    squares sum to a chi-square, significant at :data:`END_Z` standard deviations.

    Measured on the acceptance classes (:mod:`apsam.synthetic.cases`, 1 Hz, 0.1-1 % noise):
    the class with its critical zero 150-400 Hz past the end of the data, when the accepted
    fit left the resonance out (1 % noise), 17 to 270 standard deviations at an end; every
    other class between -3.3 and +1. With per-point errors the residual is divided by
    :meth:`apsam.model.route.ModelRoute.noise_scale` first.
    """
    f = np.asarray(freq_hz, dtype=float)
    r = relative_residual(model, f, y_msd)
    if model.per_point:
        # per-point errors: the residual in units of each sample's own level (times the one
        # reference level), the same noise everywhere (docs/method/verdict.md)
        r = r / model.noise_scale(f)[:, None]
    s2 = max(float(np.mean(np.sum(np.abs(r) ** 2, axis=1))), noise_rel ** 2,
             RESIDUAL_FLOOR ** 2) / r.shape[1]
    span = f[-1] - f[0]
    out = []
    for end, idx in ((f[0], np.flatnonzero(f <= f[0] + END_BAND * span)),
                     (f[-1], np.flatnonzero(f >= f[-1] - END_BAND * span))):
        m = idx.size // END_WINDOWS
        if m < 2:
            continue
        means = r[idx[:m * END_WINDOWS]].reshape(END_WINDOWS, m, -1).mean(axis=1)
        dof = 2 * means.size
        z = (float(np.sum(np.abs(means) ** 2)) * m / s2 - dof) / np.sqrt(2.0 * dof)
        if z <= END_Z:
            continue
        target = end + 0.5 * (end - model.f1_hz)
        out.append(Suspect(min(end, target), max(end, target), "beyond-range",
                           f"the global model does not fit the last samples before {end:g} Hz "
                           f"to their noise (a systematic misfit {z:.0f} standard deviations "
                           "above it): the response has not settled there, and a resonance or "
                           "zero past the end cannot be excluded; extend the scan to "
                           f"{target:.0f} Hz"))
    return out
