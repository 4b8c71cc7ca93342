"""What the n-port samples cannot settle, and the hybrid path that settles it with the model.

With several devices their lightly damped modes sit side by side (identical turbines share
theirs): a zero of D beside another device's pole makes D loop round the origin within one
sample interval (measured: three seed-type devices on a 1 Hz plan, two loops missed at 45
and 54 Hz, the samples' count 0 where the truth is 2). As the single port's rule 1
(:mod:`apsam.verdict.rules`), such intervals get the model's D inserted between the samples
(:func:`apsam.verdict.evidence.hybrid_path`): the suspects are the sample intervals holding a
device-model pole narrower than the sampling (``|sigma| < pi df``, its -3 dB width below the
step), a zero of the model hidden between samples
(:func:`apsam.verdict.rules.hidden_between_samples`), and the path's ambiguous intervals.
An interval counts as settled only where the model's zeros within one interval width of it
are significant (:attr:`apsam.model.route.ModelZero.significant`).
"""

from __future__ import annotations

import numpy as np

from ..results import UnresolvedInterval
from ..verdict.evidence import HYBRID_POINTS, hybrid_path, local_spacing
from ..verdict.rules import hidden_between_samples, path_count

TWO_PI = 2.0 * np.pi


def _interval(f: np.ndarray, f_hz: float) -> tuple[float, float]:
    i = int(np.clip(np.searchsorted(f, f_hz), 1, f.size - 1))
    return float(f[i - 1]), float(f[i])


def suspects(freq_hz: np.ndarray, zeros, device_poles: np.ndarray,
             ambiguous: list[UnresolvedInterval]) -> list[UnresolvedInterval]:
    """The intervals the samples cannot settle (module docstring), merged where they touch."""
    f = np.asarray(freq_hz, dtype=float)
    out = [(u.fmin_hz, u.fmax_hz, u.reason) for u in ambiguous]
    for p in device_poles:
        fp = p.imag / TWO_PI
        if f[0] < fp < f[-1] and abs(p.real) < np.pi * local_spacing(f, fp):
            a, b = _interval(f, fp)
            out.append((a, b, f"a device resonance at {fp:.3f} Hz ({p.real:.3g} 1/s) "
                              "narrower than the sampling"))
    for z in zeros:
        if z.in_band and hidden_between_samples(f, z):
            a, b = _interval(f, z.freq_hz)
            out.append((a, b, f"a zero of D at {z.freq_hz:.3f} Hz ({z.zero.real:.3g} 1/s) "
                              "between samples"))
    out.sort()
    merged: list[list] = []
    for a, b, why in out:
        if merged and a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
            if why not in merged[-1][2]:
                merged[-1][2] += "; " + why
        else:
            merged.append([a, b, why])
    return [UnresolvedInterval(a, b, why) for a, b, why in merged]


def settled(interval: UnresolvedInterval, zeros) -> bool:
    """Every model zero within one interval width of ``interval`` is significant."""
    width = interval.fmax_hz - interval.fmin_hz
    return all(z.significant for z in zeros
               if interval.fmin_hz - width <= z.freq_hz <= interval.fmax_hz + width)


def fine_step_hz(zeros, device_poles: np.ndarray, fmin_hz: float, fmax_hz: float) -> float:
    """A step (Hz) resolving the model's D in ``[fmin_hz, fmax_hz]``: a quarter of the
    half-width ``|sigma| / 2 pi`` of its sharpest pole or zero within one interval width (as
    :func:`apsam.verdict.evidence.feature_step_hz`)."""
    width = fmax_hz - fmin_hz
    sig = [abs(z.zero.real) for z in zeros if fmin_hz - width <= z.freq_hz <= fmax_hz + width]
    sig += [abs(p.real) for p in device_poles
            if fmin_hz - width <= p.imag / TWO_PI <= fmax_hz + width]
    if not sig:
        return width / HYBRID_POINTS
    return max(min(sig), 1e-6) / TWO_PI / 4.0


def hybrid_count(freq_hz: np.ndarray, d: np.ndarray, f1_hz: float, intervals, d_model,
                 zeros, device_poles: np.ndarray, axis_poles_hz, closure_rad) -> int | None:
    """RHP zeros by the winding of the samples with the model's D (``d_model``: Hz -> D,
    axis-pole factor applied) inserted in ``intervals``, closed as the samples' path
    (``closure_rad``, or the same end samples); None for a net counter-clockwise turn."""
    f_h, d_h = hybrid_path(freq_hz, d, [(u.fmin_hz, u.fmax_hz) for u in intervals], d_model,
                           lambda a, b: fine_step_hz(zeros, device_poles, a, b),
                           axis_poles_hz)
    count = path_count(f_h, d_h, f1_hz, closure_rad=closure_rad)[1].rhp_zeros
    return int(count) if count >= 0 else None
